"""The built-in shape library."""

from __future__ import annotations

import pytest
from shapely.geometry import Polygon

from fieldassembly import InvalidGeometryError
from fieldassembly.geometry.shapes import make_shape, shape_names


@pytest.mark.parametrize("name", shape_names())
def test_every_library_shape_is_a_valid_part(name):
    part = make_shape(name)
    assert part.area > 0 and Polygon(part.vertices_local).is_valid


def test_shape_areas():
    # hand derivations: body plus tab; block minus slot; trapezoid tail (1.6 + 1.0) / 2 * 1.5
    assert make_shape("peg", width=2, height=2, tab_width=1, tab_length=1.2).area == pytest.approx(4 + 1.2)
    assert make_shape("slot_block", width=4, height=3, slot_width=1.2, slot_depth=1.5).area == pytest.approx(12 - 1.8)
    assert make_shape("dovetail").area == pytest.approx(6 + 1.3 * 1.5)
    assert make_shape("t_slot").area == pytest.approx(20 - 3 - 2)
    assert make_shape("L", width=3, height=3, thickness=1).area == pytest.approx(5)


@pytest.mark.parametrize(
    "name, params, words",
    [
        ("blob", {}, "unknown library shape 'blob'"),
        ("peg", {"tab_width": 3.0}, "tab [-0.5, 2.5] must lie strictly within the body height"),
        ("slot_block", {"slot_depth": 5.0}, "slot_depth 5 must be less than width 4"),
        ("rectangle", {"width": -1.0}, "width: expected a finite number > 0, got -1.0"),
        ("rectangle", {"colour": 1.0}, "unknown parameter(s) colour"),
        ("t_slot", {"neck_width": 3.5}, "expected neck_width < head_width < height"),
    ],
)
def test_bad_shape_parameters(name, params, words):
    with pytest.raises(InvalidGeometryError) as info:
        make_shape(name, **params)
    assert words in str(info.value)
