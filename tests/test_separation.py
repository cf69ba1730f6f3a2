"""The part separation (paper section 5): the separating line, the separation stage, starts anywhere."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import shapely
from hypothesis import given
from hypothesis import strategies as st

from fieldassembly.assembly.execution import execute
from fieldassembly.assembly.planning import (
    FAST_STRATEGY,
    CenteringPlanner,
    PushPlanner,
    RotationPlanner,
    StageKind,
    Strategy,
    WorkspaceCheck,
    needs_separation,
    plan_assembly,
    separating_lines,
)
from fieldassembly.assembly.planning.separation import goal_point, start_hulls
from fieldassembly.assembly.problem import PAPER_LINE, ROLES, Role, Side
from fieldassembly.errors import ScenarioError
from fieldassembly.geometry.pose import Pose
from fieldassembly.io.catalog import list_examples
from fieldassembly.io.scenario import load_example, parse_scenario
from fieldassembly.physics.contact.settings import ContactSettings
from tests.conftest import star_polygon

DATA = Path(__file__).resolve().parent / "data"
WITHOUT_SEPARATION = Strategy("paper", (WorkspaceCheck(), CenteringPlanner(), RotationPlanner(), PushPlanner()))


def left_start(name: str):
    """An example with both parts in the left half plane: P1 about (-W/4, H/4), P2 about (-W/4, -H/4), at the
    example's angles, with contact on (the example's own settings where it has them)."""
    sc = load_example(name)
    problem = sc.to_problem()
    ws = problem.workspace
    centres = {Role.INSERTING: (-ws.width / 4, ws.height / 4), Role.INSERTED: (-ws.width / 4, -ws.height / 4)}
    poses = {r: problem.part(r).pose_from_centroid(np.array(centres[r]), problem.pose(r).theta) for r in ROLES}
    return sc, problem.with_changes(
        inserting_pose=poses[Role.INSERTING], inserted_pose=poses[Role.INSERTED],
        inserting_sensed_theta=None, inserted_sensed_theta=None,
        contact=problem.contact or ContactSettings())


# ---- the separating line --------------------------------------------------------------------


convex = st.builds(lambda radii, phase: shapely.Polygon(star_polygon(radii, phase)).convex_hull,
                   st.lists(st.floats(0.3, 1.5), min_size=3, max_size=8), st.floats(0, 2 * math.pi))


@given(convex, convex, st.floats(0.05, 3.0), st.floats(-math.pi, math.pi))
def test_the_first_line_has_the_largest_margin_and_every_line_separates(a, b, gap, direction):
    # b moved clear of a along `direction` (its support distance plus `gap`)
    n = np.array([math.cos(direction), math.sin(direction)])
    pa, pb = np.asarray(a.exterior.coords), np.asarray(b.exterior.coords)
    shift = (pa @ n).max() - (pb @ n).min() + gap
    b = shapely.affinity.translate(b, *(shift * n))
    lines = separating_lines(a, b)
    assert lines
    # reference: GEOS's distance between the polygons; the hard-margin separator's margin is half of it
    assert lines[0][1] == pytest.approx(0.5 * a.distance(b), rel=1e-9, abs=1e-12)
    for line, margin in lines:
        assert margin <= lines[0][1] * (1 + 1e-12)
        da = line.signed_distance(np.asarray(a.exterior.coords))
        db = line.signed_distance(np.asarray(b.exterior.coords))
        assert da.max() == pytest.approx(-margin, abs=1e-9) and db.min() == pytest.approx(margin, abs=1e-9)


def test_intersecting_hulls_have_no_separating_line():
    assert separating_lines(shapely.box(0, 0, 2, 2), shapely.box(1, 1, 3, 3)) == []


def test_the_goal_keeps_the_hull_inside_its_regions_along_the_whole_path():
    _, problem = left_start("figure1")
    hulls = start_hulls(problem)
    ws = problem.workspace.polygon()
    sides = {Role.INSERTING: Side.LEFT, Role.INSERTED: Side.RIGHT}
    # the first line with a goal for both parts at the paper's stiffness (the overshoot ratio 0.62 in play)
    for line, _ in separating_lines(hulls[Role.INSERTING], hulls[Role.INSERTED]):
        goals = {r: goal_point(problem, r, problem.part(r).centroid_world(problem.pose(r)), hulls[r], line, sides[r],
                               PAPER_LINE, problem.side_of(r), 1.0) for r in ROLES}
        if None not in goals.values():
            break
    for role, line_side in sides.items():
        goal = goals[role]
        assert goal.overshoot > 0.6
        c0 = problem.part(role).centroid_world(problem.pose(role))
        # independent check with GEOS: the hull at the goal and at the first overshoot stays the LP's margin inside
        # the regions, and swept from the start to the first overshoot (the convex hull of the copies) inside them
        far = goal.center - goal.overshoot * (c0 - goal.center)
        at = {p: shapely.affinity.translate(hulls[role], *(np.asarray(p) - c0)) for p in (tuple(goal.center), tuple(far))}
        swept = shapely.union_all([hulls[role], *at.values()]).convex_hull
        half = _half_plane_polygon(line, line_side)
        inner = ws.intersection(half).buffer(-goal.margin * (1 - 1e-6))
        assert all(inner.contains(copy) for copy in at.values())
        assert ws.intersection(half).buffer(1e-9).contains(swept)
        paper = _half_plane_polygon(PAPER_LINE, problem.side_of(role))
        assert ws.intersection(half).intersection(paper).buffer(-goal.margin * (1 - 1e-6)).contains(
            at[tuple(goal.center)])


def _half_plane_polygon(line, side, size=1e3):
    """A half plane of a line as a large polygon (for GEOS containment tests)."""
    n = line.normal * Side(side).sign
    t = np.array([-n[1], n[0]])
    foot = n * line.offset * Side(side).sign
    return shapely.Polygon([foot + size * t, foot - size * t, foot - size * t - size * n, foot + size * t - size * n])


# ---- acceptance 1: both parts in the left half plane -----------------------------------------


@pytest.mark.parametrize("name", sorted(list_examples()))
def test_both_parts_in_the_left_half_plane_are_separated_and_assembled_with_contact(name):
    sc, problem = left_start(name)
    assert needs_separation(problem)
    plan = plan_assembly(problem, sc.planner_settings())
    assert plan.feasible, plan.reason
    assert plan.stages[0].kind == StageKind.SEPARATION and plan.stages[0].line != PAPER_LINE
    assert all(s.line == PAPER_LINE for s in plan.stages[1:])
    result = execute(problem, plan)
    assert result.success, result.failure
    assert not result.violations
    # the separation stage leaves each part wholly in its own half plane of x = 0
    for role in ROLES:
        poly = problem.part(role).polygon_world(result.stages[0].end_poses[role])
        assert PAPER_LINE.depth(np.asarray(poly.exterior.coords), problem.side_of(role)) < 0


def test_the_fast_strategy_separates_first_too():
    """``planner.strategy: fast`` (issue 23) from both parts in the left half plane: the same separation stage first,
    then its combined centering and rotation and the push, assembled with contact."""
    sc, problem = left_start("asymmetric_pair")
    plan = plan_assembly(problem, sc.planner_settings(), strategy=FAST_STRATEGY)
    assert plan.feasible, plan.reason
    assert [s.kind for s in plan.stages][0] == StageKind.SEPARATION and len(plan.stages) == 3
    result = execute(problem, plan)
    assert result.success, result.failure
    assert not result.violations


# ---- acceptance 4: one part per half plane plans exactly as before -----------------------------


def test_one_part_per_half_plane_plans_exactly_as_before_the_separation():
    # reference: report.json's plan of every example by the code before the separation stage (main at 92a495b)
    before = json.loads((DATA / "plans_one_per_half.json").read_text())
    assert sorted(before) == sorted(list_examples())
    for name, reference in before.items():
        sc = load_example(name)
        plan = plan_assembly(sc.to_problem(), sc.planner_settings())
        now = json.loads(json.dumps(plan.to_dict(), sort_keys=True,
                                    default=lambda o: o.item() if hasattr(o, "item") else repr(o)))
        # the keys of the force bound (issue 23), added since, are empty without one
        for key in ("lower_bound", "lower_bound_parts", "max_force"):
            assert now.pop(key) is None, (name, key)
        assert now == reference, name


@given(st.floats(-9.0, -3.0), st.floats(-3.0, 3.0), st.floats(3.0, 9.0), st.floats(-3.0, 3.0))
def test_one_per_half_starts_get_no_separation_stage(x1, y1, x2, y2):
    sc = load_example("rectangle_in_slot")
    problem = sc.to_problem()
    problem = problem.with_changes(
        inserting_pose=problem.part(Role.INSERTING).pose_from_centroid(np.array([x1, y1]), problem.pose("inserting").theta),
        inserted_pose=problem.part(Role.INSERTED).pose_from_centroid(np.array([x2, y2]), problem.pose("inserted").theta))
    plan = plan_assembly(problem)
    assert plan.to_dict() == WITHOUT_SEPARATION.plan(problem).to_dict()


# ---- acceptance 3 (refusals) and bad input ---------------------------------------------------


@pytest.mark.parametrize("name", ["rectangle_in_slot", "dovetail"])
def test_interlocked_parts_are_slid_apart_then_assembled_with_contact(name):
    # P1 half way out of its seat in P2 (the dovetail's tail slides out only along the socket): the parts are apart,
    # their convex hulls overlap, so no line separates them
    problem = load_example(name).to_problem()
    target = problem.target_poses()
    problem = problem.with_changes(inserting_pose=target[Role.INSERTING].compose(Pose(-0.5, 0.0, 0.0)),
                                   inserted_pose=target[Role.INSERTED], inserting_sensed_theta=None,
                                   inserted_sensed_theta=None, contact=problem.contact or ContactSettings())
    polys = {r: problem.part(r).polygon_world(problem.pose(r)) for r in ROLES}
    assert polys[Role.INSERTING].intersection(polys[Role.INSERTED]).area == 0
    assert polys[Role.INSERTING].convex_hull.intersection(polys[Role.INSERTED].convex_hull).area > 0
    plan = plan_assembly(problem)
    assert plan.feasible, plan.reason
    assert [s.name for s in plan.stages[:2]] == ["extraction", "separation"]
    result = execute(problem, plan)
    assert result.success, result.failure
    # the slide moved P1 only: P2 stays where it started until the separation stage
    start2 = problem.part(Role.INSERTED).centroid_world(problem.pose(Role.INSERTED))
    end2 = problem.part(Role.INSERTED).centroid_world(result.stages[0].end_poses[Role.INSERTED])
    assert np.hypot(*(end2 - start2)) < problem.tolerance.position


def test_a_part_enclosed_by_the_other_is_refused_with_the_reason():
    # P1, a unit square, inside the 4 x 4 hole of a 6 x 6 frame: no slide in the plane frees it
    from fieldassembly import Part

    problem = load_example("rectangle_pair").to_problem()
    frame = Part([[0, 0], [6, 0], [6, 6], [0, 6]], holes=[[[1, 1], [5, 1], [5, 5], [1, 5]]], name="frame")
    square = Part([[0, 0], [1, 0], [1, 1], [0, 1]], name="square")
    problem = problem.with_changes(inserting=square, inserted=frame, inserting_pose=Pose(-4.5, -0.5, 0.0),
                                   inserted_pose=Pose(-7.0, -3.0, 0.0), inserting_sensed_theta=None,
                                   inserted_sensed_theta=None)
    plan = plan_assembly(problem)
    assert not plan.feasible
    assert "no slide of either part out of the other clears them" in plan.reason


def test_a_start_without_room_to_separate_is_refused_with_the_reason():
    # two upright 3 x 1 bars side by side in the left half plane of a 20 x 5 workspace, P2 further left: P1 stays
    # left and P2 must reach the right half plane (the paper's arrangement), past P1. A separating line runs through
    # the 3-wide gap between the bars, so it is steep, and P2's side of it reaches x > 0 only in a corner lower than
    # the bar; two stages would stack the bars, and their heights add up to 6 > 5
    from fieldassembly.assembly.problem import Workspace

    problem = load_example("rectangle_pair").to_problem().with_changes(workspace=Workspace(20.0, 5.0))
    problem = problem.with_changes(
        inserting_pose=problem.part(Role.INSERTING).pose_from_centroid(np.array([-3.0, 0.0]), 0.5 * math.pi),
        inserted_pose=problem.part(Role.INSERTED).pose_from_centroid(np.array([-7.0, 0.0]), 0.5 * math.pi),
        inserting_sensed_theta=None, inserted_sensed_theta=None)
    assert problem.side_of(Role.INSERTING) is Side.LEFT
    plan = plan_assembly(problem)
    assert not plan.feasible
    assert "separating lines leaves room in the workspace" in plan.reason
    # the same bars with P1 further left are separated (one per half plane after one stage)
    swapped = problem.with_changes(inserting_pose=problem.inserted_pose, inserted_pose=problem.inserting_pose)
    assert plan_assembly(swapped).feasible


def test_an_overlapping_start_is_bad_input_naming_the_key():
    data = json.loads(json.dumps(_scenario_dict("rectangle_in_slot")))
    data["parts"]["inserting"]["pose"] = [-5.0, 0.0, 0.0]
    data["parts"]["inserted"]["pose"] = [-5.0, 0.0, 0.0]
    with pytest.raises(ScenarioError) as info:
        parse_scenario(data).to_problem()
    message = str(info.value)
    assert message.startswith("parts.inserted.pose: expected the inserted part clear of the inserting part")
    assert "got an overlap of area" in message


def test_a_scenario_with_both_parts_in_one_half_plane_is_accepted():
    data = _scenario_dict("rectangle_in_slot")
    data["parts"]["inserted"]["pose"] = [-5.0, -2.5, 0.0]
    data["parts"]["inserting"]["pose"] = [-5.0, 2.5, 0.0]
    problem = parse_scenario(data).to_problem()
    assert {problem.side_of(r) for r in ROLES} == {Side.LEFT, Side.RIGHT}
    assert plan_assembly(problem).stages[0].name == "separation"


def _scenario_dict(name: str) -> dict:
    import yaml

    from fieldassembly.io.catalog import example_text

    return yaml.safe_load(example_text(name))


# ---- Monte Carlo: initial_positions: anywhere --------------------------------------------------


def test_anywhere_draws_lie_in_the_workspace_never_overlap_and_repeat_by_index():
    from fieldassembly.studies.montecarlo.sampling import MonteCarloSpec, draw_trials, trial_problem

    problem = load_example("rectangle_in_slot").to_problem()
    plan = plan_assembly(problem)
    spec = MonteCarloSpec(trials=60, seed=3, initial_positions="anywhere", initial_orientations="uniform")
    block = draw_trials(problem, plan, spec, 0, 60)
    alone = draw_trials(problem, plan, spec, 41, 42)
    np.testing.assert_array_equal(block.centroid["inserted"][41], alone.centroid["inserted"][0])
    ws = problem.workspace.polygon().buffer(1e-9)
    sides = set()
    for row in range(60):
        trial = trial_problem(problem, block, row)
        polys = [trial.part(r).polygon_world(trial.pose(r)) for r in ROLES]
        assert all(ws.contains(p) for p in polys)
        assert polys[0].intersection(polys[1]).area == 0     # GEOS: the rejection left no overlap
        assert trial.side_of(Role.INSERTING) is Side.LEFT    # assembled from the scenario's half planes
        sides.add(needs_separation(trial))
    assert sides == {True, False}                         # both kinds of start occur in 60 draws


def test_anywhere_trials_separate_and_assemble():
    from fieldassembly.studies.montecarlo.anywhere import run_anywhere
    from fieldassembly.studies.montecarlo.sampling import MonteCarloSpec, draw_trials

    sc = load_example("rectangle_pair")
    problem = sc.to_problem()
    plan = plan_assembly(problem)
    spec = MonteCarloSpec(trials=6, seed=5, initial_positions="anywhere", initial_orientations="uniform")
    trials = draw_trials(problem, plan, spec, 0, 6)
    res = run_anywhere(problem, sc.planner_settings(), trials)
    assert res.separated.any() and not res.separated.all()
    assert res.batch.success.all(), res.batch.failure_names()
    assert (res.separation_time[res.separated] > 0).all() and (res.separation_time[~res.separated] == 0).all()


def test_anywhere_with_an_actuator_array_is_refused():
    from fieldassembly.errors import MonteCarloError
    from fieldassembly.studies.montecarlo.sampling import MonteCarloSpec

    with pytest.raises(MonteCarloError, match="anywhere runs on ideal fields only"):
        MonteCarloSpec(initial_positions="anywhere", actuator_pitch=0.5)
