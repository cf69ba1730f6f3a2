"""The built-in library of parametric shapes.

Each shape is returned as a :class:`~fieldassembly.geometry.Part` in its own frame, with the frame
origin at the lower-left corner of the body (``docs/conventions.md``). Mating features face a
fixed side so that pairs read naturally: tabs, tails and stems point to **+x** (an inserting part
on the left), slots, sockets and notches open to **−x**. Turn a part with its pose.

Planar translation can only insert a feature whose cross-section does not widen inward. A
dovetail whose tip is wider than its root (``tail_tip > tail_root``) locks, so the planner will
report its approach path as blocked; the default dovetail is tapered.
"""

from __future__ import annotations

import inspect
import math
from typing import Callable

import numpy as np

from fieldassembly.errors import InvalidGeometryError
from fieldassembly.geometry.part import Part
from fieldassembly.validators import positive

__all__ = ["SHAPES", "make_shape", "shape_names", "reference_shapes"]


def _dimension(name: str, shape: str, value) -> float:
    """A shape parameter that is a length: a finite number > 0."""
    return positive(value, f"shape '{shape}': {name}", InvalidGeometryError)


def _require(cond: bool, shape: str, message: str) -> None:
    if not cond:
        raise InvalidGeometryError(f"shape '{shape}': {message}")


def rectangle(width: float = 3.0, height: float = 1.0) -> np.ndarray:
    w, h = _dimension("width", "rectangle", width), _dimension("height", "rectangle", height)
    return np.array([[0, 0], [w, 0], [w, h], [0, h]], dtype=float)


def peg(width: float = 2.0, height: float = 2.0, tab_width: float = 1.0, tab_length: float = 1.0,
        tab_offset: float = 0.0) -> np.ndarray:
    """A rectangular body with a rectangular tab on its +x side, centred at ``height/2 + tab_offset``."""
    w, h = _dimension("width", "peg", width), _dimension("height", "peg", height)
    tw, tl = _dimension("tab_width", "peg", tab_width), _dimension("tab_length", "peg", tab_length)
    lo, hi = h / 2 + tab_offset - tw / 2, h / 2 + tab_offset + tw / 2
    _require(lo > 0 and hi < h, "peg", f"tab [{lo:g}, {hi:g}] must lie strictly within the body height (0, {h:g})")
    return np.array([[0, 0], [w, 0], [w, lo], [w + tl, lo], [w + tl, hi], [w, hi], [w, h], [0, h]], dtype=float)


def slot_block(width: float = 4.0, height: float = 3.0, slot_width: float = 1.2, slot_depth: float = 1.5,
               slot_offset: float = 0.0) -> np.ndarray:
    """A block with a rectangular slot opening to −x, centred at ``height/2 + slot_offset``."""
    w, h = _dimension("width", "slot_block", width), _dimension("height", "slot_block", height)
    sw, sd = _dimension("slot_width", "slot_block", slot_width), _dimension("slot_depth", "slot_block", slot_depth)
    lo, hi = h / 2 + slot_offset - sw / 2, h / 2 + slot_offset + sw / 2
    _require(lo > 0 and hi < h, "slot_block", f"slot [{lo:g}, {hi:g}] must lie strictly within the height (0, {h:g})")
    _require(sd < w, "slot_block", f"slot_depth {sd:g} must be less than width {w:g}")
    return np.array([[0, 0], [w, 0], [w, h], [0, h], [0, hi], [sd, hi], [sd, lo], [0, lo]], dtype=float)


def l_shape(width: float = 3.0, height: float = 3.0, thickness: float = 1.0) -> np.ndarray:
    """An L: a bar of length ``width`` along +x and a leg of length ``height`` along +y."""
    w, h = _dimension("width", "L", width), _dimension("height", "L", height)
    t = _dimension("thickness", "L", thickness)
    _require(t < w and t < h, "L", f"thickness {t:g} must be less than width {w:g} and height {h:g}")
    return np.array([[0, 0], [w, 0], [w, t], [t, t], [t, h], [0, h]], dtype=float)


def notch_block(width: float = 4.0, height: float = 3.0, notch_width: float = 2.0,
                notch_depth: float = 1.0) -> np.ndarray:
    """A block with a rectangular notch cut from its upper −x corner (open to −x and +y)."""
    w, h = _dimension("width", "notch_block", width), _dimension("height", "notch_block", height)
    nw, nd = _dimension("notch_width", "notch_block", notch_width), _dimension("notch_depth", "notch_block", notch_depth)
    _require(nw < w and nd < h, "notch_block", f"notch {nw:g} x {nd:g} must be smaller than the block {w:g} x {h:g}")
    return np.array([[0, 0], [w, 0], [w, h], [nw, h], [nw, h - nd], [0, h - nd]], dtype=float)


def t_shape(bar_thickness: float = 1.0, bar_height: float = 3.0, stem_width: float = 1.0,
            stem_length: float = 2.0) -> np.ndarray:
    """A T: a bar along y (``bar_thickness`` wide in x) with a centred stem pointing to +x."""
    bt, bh = _dimension("bar_thickness", "T", bar_thickness), _dimension("bar_height", "T", bar_height)
    sw, sl = _dimension("stem_width", "T", stem_width), _dimension("stem_length", "T", stem_length)
    _require(sw < bh, "T", f"stem_width {sw:g} must be less than bar_height {bh:g}")
    lo, hi = bh / 2 - sw / 2, bh / 2 + sw / 2
    return np.array([[0, 0], [bt, 0], [bt, lo], [bt + sl, lo], [bt + sl, hi], [bt, hi], [bt, bh], [0, bh]],
                    dtype=float)


def t_slot(width: float = 5.0, height: float = 4.0, head_width: float = 3.0, head_depth: float = 1.0,
           neck_width: float = 1.0, neck_depth: float = 2.0) -> np.ndarray:
    """A block with a stepped T-slot opening to −x: a wide head recess, then a narrow neck.

    It receives a :func:`t_shape` stem first; the T's bar seats in the head recess.
    """
    w, h = _dimension("width", "t_slot", width), _dimension("height", "t_slot", height)
    hw, hd = _dimension("head_width", "t_slot", head_width), _dimension("head_depth", "t_slot", head_depth)
    nw, nd = _dimension("neck_width", "t_slot", neck_width), _dimension("neck_depth", "t_slot", neck_depth)
    _require(nw < hw < h, "t_slot", f"expected neck_width < head_width < height, got {nw:g}, {hw:g}, {h:g}")
    _require(hd + nd < w, "t_slot", f"head_depth + neck_depth = {hd + nd:g} must be less than width {w:g}")
    c = h / 2
    return np.array([[0, 0], [w, 0], [w, h], [0, h], [0, c + hw / 2], [hd, c + hw / 2], [hd, c + nw / 2],
                     [hd + nd, c + nw / 2], [hd + nd, c - nw / 2], [hd, c - nw / 2], [hd, c - hw / 2],
                     [0, c - hw / 2]], dtype=float)


def dovetail(width: float = 2.0, height: float = 3.0, tail_length: float = 1.5, tail_root: float = 1.6,
             tail_tip: float = 1.0) -> np.ndarray:
    """A body with a trapezoidal tail on its +x side: ``tail_root`` wide at the body, ``tail_tip`` at the end."""
    w, h = _dimension("width", "dovetail", width), _dimension("height", "dovetail", height)
    tl = _dimension("tail_length", "dovetail", tail_length)
    root, tip = _dimension("tail_root", "dovetail", tail_root), _dimension("tail_tip", "dovetail", tail_tip)
    _require(root < h and tip < h, "dovetail", f"tail widths {root:g}, {tip:g} must be less than height {h:g}")
    c = h / 2
    return np.array([[0, 0], [w, 0], [w, c - root / 2], [w + tl, c - tip / 2], [w + tl, c + tip / 2],
                     [w, c + root / 2], [w, h], [0, h]], dtype=float)


def dovetail_socket(width: float = 4.0, height: float = 3.0, depth: float = 1.5, mouth: float = 1.6,
                    bottom: float = 1.0) -> np.ndarray:
    """A block with a trapezoidal socket opening to −x: ``mouth`` wide at x = 0, ``bottom`` at ``depth``."""
    w, h = _dimension("width", "dovetail_socket", width), _dimension("height", "dovetail_socket", height)
    d = _dimension("depth", "dovetail_socket", depth)
    m, b = _dimension("mouth", "dovetail_socket", mouth), _dimension("bottom", "dovetail_socket", bottom)
    _require(m < h and b < h, "dovetail_socket", f"socket widths {m:g}, {b:g} must be less than height {h:g}")
    _require(d < w, "dovetail_socket", f"depth {d:g} must be less than width {w:g}")
    c = h / 2
    return np.array([[0, 0], [w, 0], [w, h], [0, h], [0, c + m / 2], [d, c + b / 2], [d, c - b / 2],
                     [0, c - m / 2]], dtype=float)


SHAPES: dict[str, Callable[..., np.ndarray]] = {
    "rectangle": rectangle,
    "peg": peg,
    "slot_block": slot_block,
    "L": l_shape,
    "notch_block": notch_block,
    "T": t_shape,
    "t_slot": t_slot,
    "dovetail": dovetail,
    "dovetail_socket": dovetail_socket,
}
"""Shape name -> vertex constructor. Keyword arguments are the shape's parameters."""


def shape_names() -> list[str]:
    return sorted(SHAPES)


def make_shape(library: str, density: float = 1.0, name: str | None = None, **params) -> Part:
    """Build a library shape as a :class:`Part`.

    Parameters
    ----------
    library : str
        One of :func:`shape_names`.
    density : float
        rho, > 0.
    **params
        The shape's parameters (see each constructor); unknown names raise.

    Raises
    ------
    InvalidGeometryError
        Unknown shape, unknown parameter, or parameters that do not make a simple polygon.

    >>> make_shape("rectangle", width=2, height=1).area
    2.0
    """
    if library not in SHAPES:
        raise InvalidGeometryError(f"unknown library shape {library!r}; expected one of {', '.join(shape_names())}")
    ctor = SHAPES[library]
    allowed = list(inspect.signature(ctor).parameters)
    unknown = sorted(set(params) - set(allowed))
    if unknown:
        raise InvalidGeometryError(
            f"shape '{library}': unknown parameter(s) {', '.join(unknown)}; expected {', '.join(allowed)}"
        )
    return Part(ctor(**params), density=density, name=name or library)


def reference_shapes() -> dict[str, Part]:
    """The small shape library the strategy table runs on, each a Part in its own frame (density 1).

    Rectangle 2 × 1, unit square, peg (1.6 × 1 body with a 0.6 × 0.4 tab), slot block (1.6 × 1.2
    with a 0.6 × 0.42 slot), L, T, T-slot block, dovetail tenon, dovetail socket, and an equilateral
    triangle of side 1.5: small parts for the orientation-strategy table (``docs/strategies.md``),
    drawn by hand rather than from :data:`SHAPES`, whose defaults are assembly-sized.
    """
    h = 1.5 * math.sqrt(3.0) / 2.0
    outlines = {
        "rectangle": [(0, 0), (2, 0), (2, 1), (0, 1)],
        "square": [(0, 0), (1, 0), (1, 1), (0, 1)],
        "peg": [(0, 0), (1.6, 0), (1.6, 0.3), (2.2, 0.3), (2.2, 0.7), (1.6, 0.7), (1.6, 1.0), (0, 1.0)],
        "slot_block": [(0, 0), (1.6, 0), (1.6, 1.2), (0, 1.2), (0, 0.81), (0.6, 0.81), (0.6, 0.39), (0, 0.39)],
        "L": [(0, 0), (2, 0), (2, 0.6), (0.6, 0.6), (0.6, 1.6), (0, 1.6)],
        "T": [(0.7, 0), (1.3, 0), (1.3, 1.2), (2.0, 1.2), (2.0, 1.7), (0, 1.7), (0, 1.2), (0.7, 1.2)],
        "T_slot": [(0, 0), (2.4, 0), (2.4, 1.6), (1.5, 1.6), (1.5, 1.1), (1.9, 1.1), (1.9, 0.6), (0.5, 0.6),
                   (0.5, 1.1), (0.9, 1.1), (0.9, 1.6), (0, 1.6)],
        "dovetail": [(0, 0), (1.2, 0), (1.2, 0.6), (0.85, 0.6), (1.05, 1.1), (0.15, 1.1), (0.35, 0.6), (0, 0.6)],
        "dovetail_socket": [(0, 0), (1.6, 0), (1.6, 1.0), (1.05, 1.0), (1.25, 0.5), (0.35, 0.5), (0.55, 1.0),
                            (0, 1.0)],
        "triangle": [(0, 0), (1.5, 0), (0.75, h)],
    }
    return {name: Part(np.asarray(v, dtype=float), name=name) for name, v in outlines.items()}
