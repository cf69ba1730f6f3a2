"""The compiled resultant: a field whose evaluation plan is affine leaves only, evaluated by one numba call.

Conventions: ``docs/conventions.md``. :func:`~fieldassembly.physics.fields.base.resultant_floats` walks a
field's evaluation plan in Python (module docstring of :mod:`fieldassembly.physics.fields.base`): about
100 µs for a part that straddles a corridor's lines, two thirds of a contact-engine step. Where every
leaf of the plan is an affine law (radial, curl, push, dock; each with its profile and region lines),
:func:`compile_plan` flattens it into arrays (the six coefficients of each law, the keys of its lines,
the lines) and :meth:`CompiledPlan.evaluate` hands them, with the leaves' profile values at the time, to
:func:`fieldassembly.physics.polygon_kernels.affine_plan_kernel`: the same tests and the same arithmetic in the
same order (the part placed, each line tried on the centroid's disk and then on the shell's vertices,
straddling pieces clipped ring by ring by Sutherland–Hodgman and their moments summed by Green's
theorem), so the two agree to rounding (``tests/test_fields.py``). A plan with any other leaf is not
compiled (``compile_plan`` returns None) and stays on the Python path; so does a call whose clipped ring
outgrows the kernel's buffers (it returns nan).

The kernel is called directly, not through ``kernels._run``, which would enter ``deferred_signals`` per
call at a cost above the call's: only loading it calls back into Python from C (module docstring of
:mod:`fieldassembly.physics.kernels`), and that happens once per process, in :class:`CompiledPlan`'s first
call, with stopping signals held.
"""

from __future__ import annotations

import math

import numpy as np

from fieldassembly.interrupts import deferred_signals
from fieldassembly.physics import polygon_kernels
from fieldassembly.physics.fields.affine import _AffineNode
from fieldassembly.physics.fields.base import Field, _SumNode, resultant_floats

__all__ = ["CompiledPlan", "compile_plan", "fast_resultant"]


class CompiledPlan:
    """A field's affine evaluation plan as arrays, and the parts' constants as arrays (made on first use)."""

    def __init__(self, fld: Field, leaves: list):
        self.field = fld
        self.profiles = [leaf.profile for leaf in leaves]
        self.laws = np.array([leaf.law for leaf in leaves], dtype=float).reshape(-1, 6)
        keys = [() if leaf.keys is None else leaf.keys for leaf in leaves]
        self.key_start = np.cumsum([0] + [len(k) for k in keys]).astype(np.int64)
        self.keys = np.array([k for ks in keys for k in ks], dtype=np.int64)
        lines = leaves[0].lines if leaves else []
        self.lines = np.array(lines, dtype=float).reshape(-1, 3)
        self._parts: dict = {}
        self._kernel = None
        self._gain_time = math.nan
        self._gains = np.empty(0)

    def _part(self, part):
        data = self._parts.get(id(part))
        if data is None or data[0] is not part:
            f = part._floats
            xs = np.array([x for ring in f.rings for x, _ in ring], dtype=float)
            ys = np.array([y for ring in f.rings for _, y in ring], dtype=float)
            start = np.cumsum([0] + [len(ring) for ring in f.rings]).astype(np.int64)
            floats = np.array([f.centroid_x, f.centroid_y, f.jxx, f.jyy, f.jxy, f.area, f.radius, f.extent])
            data = (part, xs, ys, start, floats)
            self._parts[id(part)] = data
        return data

    def evaluate(self, part, x: float, y: float, theta: float, time: float) -> tuple[float, float, float]:
        """``resultant_floats(field, part, x, y, theta, time)``, compiled."""
        _, xs, ys, start, floats = self._part(part)
        if time != self._gain_time:
            # the profiles' values at this time, once for every part evaluated at it (an engine step asks for both)
            self._gains = np.array([p.value_at(time) for p in self.profiles], dtype=float)
            self._gain_time = time
        gains = self._gains
        args = (xs, ys, start, floats, float(x), float(y), float(theta), self.laws, gains, self.key_start, self.keys,
                self.lines)
        if self._kernel is None:
            with deferred_signals():
                self._kernel = polygon_kernels.affine_plan_kernel()
                out = self._kernel(*args)
        else:
            out = self._kernel(*args)
        if math.isnan(out[0]):
            return resultant_floats(self.field, part, x, y, theta, time)
        return out


def compile_plan(fld: Field) -> CompiledPlan | None:
    """The compiled form of ``fld``'s evaluation plan, or None where a leaf is not an affine law."""
    root = fld._evaluation_plan
    leaves = [root] if isinstance(root, _AffineNode) else list(getattr(root, "children", ())) \
        if isinstance(root, _SumNode) else None
    if not leaves or not all(isinstance(leaf, _AffineNode) for leaf in leaves):
        return None
    return CompiledPlan(fld, leaves)


def fast_resultant(fld: Field):
    """``resultant(part, x, y, theta, time) -> (Fx, Fy, T)`` for the engines' inner loops: the compiled plan's
    where the field has one, :func:`~fieldassembly.physics.fields.base.resultant_floats` otherwise."""
    plan = compile_plan(fld)
    if plan is not None:
        return plan.evaluate
    return lambda part, x, y, theta, time: resultant_floats(fld, part, x, y, theta, time)
