"""Erdmann backprojection, the guarantee check, and the point-robot damper simulator."""

from __future__ import annotations

import math

import numpy as np
import pytest
from shapely import affinity
from shapely.geometry import Point, Polygon, box

from fieldassembly import Part, Pose, UncertaintyError
from fieldassembly.studies.uncertainty import (
    Backprojection,
    PointRobotWorld,
    UncertaintyModel,
    analyze_final_push,
    backproject,
    build_cspace,
    check_guarantee,
    compute_backprojection,
    direction_vector,
    sample_cone_directions,
    simulate_point_robot,
)

# ----------------------------------------------------------------------------------------------
# The analytic channel (acceptance 4)
# ----------------------------------------------------------------------------------------------

HALF_WIDTH = 1.0   # c
LENGTH = 12.0      # channel from the mouth at y = 0 to its closed end
GOAL_DEPTH = 1.0   # the goal fills the last GOAL_DEPTH of the channel
BLUNT = 6.0        # the blunt face reaches x = ±BLUNT around the mouth


def channel(c: float = HALF_WIDTH, length: float = LENGTH):
    """C-obstacle: two walls and an end cap; the walls' lower faces form the blunt face y = 0."""
    walls = box(-BLUNT, 0, -c, length).union(box(c, 0, BLUNT, length)).union(box(-BLUNT, length, BLUNT, length + 1))
    goal = box(-c, length - GOAL_DEPTH, c, length)
    return walls, goal


def entry_triangle(c: float, eps: float) -> Polygon:
    return Polygon([(-c, 0), (c, 0), (0, -c / math.tan(eps))])


@pytest.mark.parametrize("eps", [0.08, 0.25, 0.4, 0.7])
def test_channel_preimage_is_channel_plus_entry_triangle(eps):
    walls, goal = channel()
    pre = compute_backprojection(goal, walls, math.pi / 2, eps)
    # hand derivation: sliding walls lead every start in the channel to the goal; in front of the
    # mouth only points whose whole cone enters it are safe, a triangle of area c^2 / tan(eps)
    expected = 2 * HALF_WIDTH * LENGTH + HALF_WIDTH ** 2 / math.tan(eps)
    assert pre.area == pytest.approx(expected, rel=1e-9)
    exact = box(-HALF_WIDTH, 0, HALF_WIDTH, LENGTH).union(entry_triangle(HALF_WIDTH, eps))
    assert pre.symmetric_difference(exact).area <= 1e-9 * expected


def test_channel_preimage_does_not_depend_on_the_frame():
    walls, goal = channel()
    turn = 0.7
    eps = 0.3
    moved = [affinity.translate(affinity.rotate(g, turn, origin=(0, 0), use_radians=True), 3.0, -2.0)
             for g in (walls, goal)]
    pre = compute_backprojection(moved[1], moved[0], [math.cos(math.pi / 2 + turn), math.sin(math.pi / 2 + turn)],
                                 eps)
    expected = 2 * HALF_WIDTH * LENGTH + HALF_WIDTH ** 2 / math.tan(eps)  # as above, hand
    assert pre.area == pytest.approx(expected, rel=1e-9)


def test_direction_as_angle_or_vector_agree():
    walls, goal = channel()
    by_angle = compute_backprojection(goal, walls, math.pi / 2, 0.3)
    by_vector = compute_backprojection(goal, walls, (0.0, 5.0), 0.3)
    assert by_angle.symmetric_difference(by_vector).area == 0.0
    assert direction_vector(math.pi / 2) == pytest.approx([0.0, 1.0], abs=1e-16)


@pytest.mark.parametrize("eps", [0.15, 0.3, 0.5])
def test_friction_above_cot_eps_makes_the_walls_sticking(eps):
    walls, goal = channel()
    mu = 1.01 / math.tan(eps)
    bp = backproject(goal, walls, math.pi / 2, eps, friction=mu)
    wall_kinds = {e.kind for e in bp.edges if abs(e.normal[1]) < 1e-12 and e.start[1] < LENGTH}
    assert wall_kinds == {"sticking"}
    # hand: only points whose every straight motion reaches the goal's open edge before a wall
    # survive, the goal plus a triangle of area c^2 / tan(eps) below it (the channel is long enough)
    assert HALF_WIDTH / math.tan(eps) < LENGTH - GOAL_DEPTH
    expected = 2 * HALF_WIDTH * GOAL_DEPTH + HALF_WIDTH ** 2 / math.tan(eps)
    assert bp.preimage.area == pytest.approx(expected, rel=1e-9)
    frictionless = compute_backprojection(goal, walls, math.pi / 2, eps)
    assert bp.preimage.area < frictionless.area


def test_friction_below_cot_eps_keeps_the_walls_sliding():
    walls, goal = channel()
    eps = 0.3
    bp = backproject(goal, walls, math.pi / 2, eps, friction=0.99 / math.tan(eps))
    assert bp.preimage.area == pytest.approx(2 * HALF_WIDTH * LENGTH + HALF_WIDTH ** 2 / math.tan(eps), rel=1e-9)


def test_edge_classification_of_the_channel():
    walls, goal = channel()
    bp = backproject(goal, walls, math.pi / 2, 0.3)
    by_normal = {}
    for e in bp.edges:
        by_normal.setdefault((round(e.normal[0]), round(e.normal[1])), set()).add(e.kind)
    assert by_normal[(0, -1)] == {"sticking"}            # the blunt face: -n = d lies in the cone
    assert by_normal[(1, 0)] == by_normal[(-1, 0)] == {"sliding"}
    assert by_normal[(0, 1)] == {"non-contact"}          # upper faces: the cone leaves them
    slides = [e.slide_direction for e in bp.edges if e.kind == "sliding"]
    assert all(s == pytest.approx([0.0, 1.0]) for s in slides)


def test_boundary_pieces_are_labelled():
    walls, goal = channel()
    eps = 0.3
    bp = backproject(goal, walls, math.pi / 2, eps)
    kinds = {p.kind for p in bp.boundary}
    assert {"ray", "obstacle edge"} <= kinds
    rays = [p for p in bp.boundary if p.kind == "ray"]
    sources = {tuple(np.round(p.vertex, 12)) for p in rays}
    assert sources == {(-HALF_WIDTH, 0.0), (HALF_WIDTH, 0.0)}  # the mouth's corners
    walls_on_boundary = [p for p in bp.boundary if p.kind == "obstacle edge"]
    assert all(p.detail == "sliding obstacle edge" for p in walls_on_boundary)


def test_goal_without_obstacles_casts_a_triangle():
    goal = box(-1, 0, 1, 1)
    eps = 0.35
    pre = compute_backprojection(goal, None, math.pi / 2, eps)
    # hand: only points below the goal whose whole cone meets its lower edge
    assert pre.area == pytest.approx(2.0 + 1.0 / math.tan(eps), rel=1e-9)


def test_preimage_contains_the_goal_and_avoids_the_obstacle():
    walls, goal = channel()
    bp = backproject(goal, walls, math.pi / 2, 0.4)
    assert bp.preimage.buffer(1e-9).covers(goal)
    assert bp.preimage.intersection(walls).area <= 1e-12


# ----------------------------------------------------------------------------------------------
# Guarantee check
# ----------------------------------------------------------------------------------------------


def test_guarantee_inside_the_channel():
    walls, goal = channel()
    bp = backproject(goal, walls, math.pi / 2, 0.3)
    result = check_guarantee(bp, (0.0, 5.0), 0.3)
    # hand: the nearest boundary is a wall at distance c, so the margin is c - r
    assert result.guaranteed and result.inside
    assert result.margin == pytest.approx(HALF_WIDTH - 0.3, abs=1e-12)
    assert result.crossed_kind == "obstacle edge"


def test_guarantee_in_the_entry_triangle_names_the_ray():
    walls, goal = channel()
    eps = 0.3
    bp = backproject(goal, walls, math.pi / 2, eps)
    start = np.array([-0.3, -0.5])
    result = check_guarantee(bp, start, 0.05)
    # hand: distance to the left side of the triangle, the line through (-c, 0) along -v_left
    u = np.array([math.sin(eps), -math.cos(eps)])
    offset = start - np.array([-HALF_WIDTH, 0.0])
    distance = abs(offset[0] * u[1] - offset[1] * u[0])
    assert result.distance == pytest.approx(distance, rel=1e-12)
    assert result.margin == pytest.approx(distance - 0.05, rel=1e-12)
    assert result.crossed_kind == "ray"
    assert result.crossed.vertex == pytest.approx([-HALF_WIDTH, 0.0])


def test_guarantee_fails_outside_and_for_a_large_disk():
    walls, goal = channel()
    bp = backproject(goal, walls, math.pi / 2, 0.3)
    outside = check_guarantee(bp, (-3.0, -2.0), 0.1)
    assert not outside.guaranteed and not outside.inside and outside.margin < -0.1
    wide = check_guarantee(bp, (0.0, 5.0), 1.5)
    assert not wide.guaranteed and wide.margin == pytest.approx(HALF_WIDTH - 1.5, abs=1e-12)


def test_guarantee_on_a_bare_geometry():
    walls, goal = channel()
    pre = compute_backprojection(goal, walls, math.pi / 2, 0.3)
    result = check_guarantee(pre, (0.0, 5.0), 0.3, obstacles=walls)
    assert result.guaranteed and result.crossed_kind == "boundary"


# ----------------------------------------------------------------------------------------------
# Bad input
# ----------------------------------------------------------------------------------------------


@pytest.mark.parametrize("kwargs, words", [
    (dict(cone_half_angle=-0.1), ["cone_half_angle (eps)", ">= 0"]),
    (dict(cone_half_angle=math.pi / 2), ["cone_half_angle (eps)", "[0, pi/2)"]),
    (dict(cone_half_angle=2.0), ["pi/2 or wider"]),
    (dict(friction=-0.5), ["friction (mu)", ">= 0"]),
    (dict(direction=(0.0, 0.0)), ["direction", "non-zero vector"]),
    (dict(direction=(float("nan"), 1.0)), ["direction", "finite"]),
    (dict(direction=(1.0, 0.0, 0.0)), ["direction", "2-vector", "(3,)"]),
    (dict(goal=Polygon()), ["goal", "non-empty"]),
    (dict(goal=Polygon([[0, 0], [1, 1], [1, 0], [0, 1]])), ["goal", "valid polygon", "Self-intersection"]),
    (dict(goal=box(2, 1, 3, 2)), ["goal", "inside the C-obstacle"]),
    (dict(goal="box"), ["goal", "shapely Polygon", "str"]),
    (dict(obstacles=Polygon([[0, 0], [1, 1], [1, 0], [0, 1]])), ["obstacles", "valid polygon"]),
])
def test_bad_backprojection_input(kwargs, words):
    walls, goal = channel()
    args = dict(goal=goal, obstacles=walls, direction=math.pi / 2, cone_half_angle=0.3)
    args.update(kwargs)
    with pytest.raises(UncertaintyError) as info:
        compute_backprojection(**args)
    for word in words:
        assert word in str(info.value)


@pytest.mark.parametrize("start, radius, words", [
    ((3.0, 5.0), 0.1, ["start", "inside it at depth 2"]),  # walls span x in [1, 6]
    ((0.0, 5.0), -0.1, ["radius (r)", ">= 0"]),
    ((0.0, float("inf")), 0.1, ["start", "finite point"]),
])
def test_bad_guarantee_input(start, radius, words):
    walls, goal = channel()
    bp = backproject(goal, walls, math.pi / 2, 0.3)
    with pytest.raises(UncertaintyError) as info:
        check_guarantee(bp, start, radius)
    for word in words:
        assert word in str(info.value)


def test_point_robot_rejects_a_start_inside_the_obstacle():
    walls, goal = channel()
    with pytest.raises(UncertaintyError, match=r"start: expected a point outside the C-obstacle, got \(3, 5\)"):
        simulate_point_robot((3.0, 5.0), math.pi / 2, walls, goal)
    with pytest.raises(UncertaintyError, match=r"velocity: expected an angle or a non-zero 2-vector"):
        simulate_point_robot((0.0, 5.0), (0.0, 0.0), walls, goal)


# ----------------------------------------------------------------------------------------------
# The point-robot simulator
# ----------------------------------------------------------------------------------------------


def test_point_robot_slides_along_a_frictionless_wall_into_the_goal():
    walls, goal = channel()
    run = simulate_point_robot((0.0, 1.0), (0.2, 1.0), walls, goal)
    assert run.outcome == "goal"
    assert any("slide on edge" in e for e in run.events)
    assert run.end[1] == pytest.approx(LENGTH - GOAL_DEPTH, abs=1e-12)


def test_point_robot_sticks_head_on_and_with_friction():
    walls, goal = channel()
    head_on = simulate_point_robot((3.0, -1.0), math.pi / 2, walls, goal)
    assert head_on.outcome == "stuck" and head_on.end == pytest.approx([3.0, 0.0])
    # 0.2 rad off the wall's direction: the angle to -n is pi/2 - 0.2, inside the friction cone iff mu >= cot(0.2)
    angle = math.pi / 2 - 0.2
    sticky = simulate_point_robot((0.0, 1.0), angle, walls, goal, friction=1.01 / math.tan(0.2))
    assert sticky.outcome == "stuck"
    slippery = simulate_point_robot((0.0, 1.0), angle, walls, goal, friction=0.99 / math.tan(0.2))
    assert slippery.outcome == "goal"


def test_point_robot_slides_along_the_blunt_face():
    walls, goal = channel()
    # tilted outward: slides to the outer corner and flies off
    away = simulate_point_robot((3.0, -1.0), math.pi / 2 - 0.1, walls, goal)
    assert away.outcome == "escaped"
    assert away.path[2] == pytest.approx([BLUNT, 0.0])
    # tilted inward: slides to the mouth, enters the channel and slides up into the goal
    inward = simulate_point_robot((3.0, -1.0), math.pi / 2 + 0.1, walls, goal)
    assert inward.outcome == "goal"
    assert inward.path[2] == pytest.approx([HALF_WIDTH, 0.0])


def test_point_robot_jams_in_a_concave_corner():
    # a pocket: the goal is elsewhere, so sliding into the corner ends stuck
    obstacle = Polygon([[-2, 0], [2, 0], [2, 3], [1, 3], [1, 1], [-1, 1], [-1, 3], [-2, 3]])
    goal = box(-4, 4, -3, 5)
    run = simulate_point_robot((0.5, 2.5), (1.0, -1.0), obstacle, goal)
    assert run.outcome == "stuck" and run.end == pytest.approx([1.0, 1.0])


def test_cone_samples_stay_in_the_cone():
    rng = np.random.default_rng(3)
    dirs = sample_cone_directions(0.5, 0.2, 100, rng, include_extremes=True)
    angles = np.arctan2(dirs[:, 1], dirs[:, 0])
    assert angles[:2] == pytest.approx([0.3, 0.7])
    assert np.all(np.abs(angles - 0.5) <= 0.2 + 1e-15)


# ----------------------------------------------------------------------------------------------
# Acceptance 5: simulation agrees with the preimage (peg into slot)
# ----------------------------------------------------------------------------------------------

PEG = Part([[0, 0], [2, 0], [2, 0.5], [3, 0.5], [3, 1.5], [2, 1.5], [2, 2], [0, 2]], name="peg")
"""A 2x2 body with a 1x1 tab on its +x side."""
SLOT = Part([[0, 0], [4, 0], [4, 3], [0, 3], [0, 2.1], [1.5, 2.1], [1.5, 0.9], [0, 0.9]], name="slot")
"""A 4x3 block with a 1.2-wide, 1.5-deep slot opening to -x (clearance 0.1 on each side of the tab)."""


def peg_cspace(model: UncertaintyModel):
    # assembled: the body's face against the block's, the tab centred in the slot
    return build_cspace(PEG, SLOT, Pose(3.0, 0.0, 0.0), Pose(-2.0, 0.5, 0.0), model)


@pytest.mark.slow
def test_point_robot_agrees_with_the_preimage_of_a_peg_in_a_slot():
    model = UncertaintyModel(0.01, 0.01, 0.2)
    cs = peg_cspace(model)
    analysis = analyze_final_push(cs, 0.0)
    bp = analysis.backprojection
    assert isinstance(bp, Backprojection) and bp.preimage.area > 0
    world = PointRobotWorld(cs.c_obstacle, cs.goal_kernel, model.friction, bounds=bp.window.bounds)
    rng = np.random.default_rng(20240611)
    x0, y0, x1, y1 = bp.preimage.bounds
    inner = bp.preimage.buffer(-1e-9)
    inside = outside = failed_outside = 0
    while inside + outside < 2000:
        start = rng.uniform((x0 - 0.3, y0 - 0.4), (x1 + 0.05, y1 + 0.4))
        if cs.c_obstacle.contains(Point(start)):
            continue
        if inner.contains(Point(start)):
            inside += 1
            run = world.run(start, rng.uniform(-0.2, 0.2))
            assert run.reached_goal, (start, run.outcome, run.events)
        elif not bp.preimage.contains(Point(start)):
            outside += 1
            directions = sample_cone_directions(0.0, 0.2, 10, rng, include_extremes=True)
            if any(not world.run(start, v).reached_goal for v in directions):
                failed_outside += 1
    assert inside >= 200
    # starts outside the preimage can fail, and the sampled directions find a failure for nearly
    # all of them (measured: all; the rest would need a velocity that changes during the motion)
    assert failed_outside / outside >= 0.95, f"{failed_outside}/{outside} outside starts failed"


def test_final_push_analysis_reports_the_guarantee():
    model = UncertaintyModel(0.01, 0.01, 0.2)
    cs = peg_cspace(model)
    start = cs.assembly_reference - np.array([1.0, 0.0])  # on the axis, 1 before home
    analysis = analyze_final_push(cs, 0.0, start)
    assert analysis.guaranteed and "guaranteed" in analysis.reason
    assert analysis.guarantee.margin > 0
    far = analyze_final_push(cs, 0.0, cs.assembly_reference - np.array([2.0, 0.3]))
    assert not far.guaranteed and "not guaranteed" in far.reason


def test_final_push_analysis_of_an_infeasible_cspace():
    cs = peg_cspace(UncertaintyModel(0.5, 0.0, 0.2))
    analysis = analyze_final_push(cs, 0.0, cs.assembly_reference - np.array([1.0, 0.0]))
    assert not analysis.guaranteed and analysis.backprojection is None
    assert "goal kernel is empty" in analysis.reason
