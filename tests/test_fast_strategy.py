"""Issue 23: the actuator force bound, the bang-bang lower bound on the total time, and the fast strategy.

References: the lower bound against a discretized linear program in time (scipy.optimize.linprog, an independent
brute-force optimal control) and the bang-bang control simulated by solve_ivp; ``W = integral of |r|`` by
grid quadrature; the combined stage's drift against the exact engine (polygon integrals); the force bound by
evaluating every stage's world field over each part's area at every sample of an executed plan.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
import shapely
from scipy import integrate, optimize

from fieldassembly.app.cli import main
from fieldassembly.assembly.execution import execute
from fieldassembly.assembly.planning import (
    FAST_STRATEGY,
    PAPER_STRATEGY,
    PlannerSettings,
    StageKind,
    plan_assembly,
)
from fieldassembly.assembly.planning.bounds import bang_bang_time, radial_moment, total_time_lower_bound
from fieldassembly.assembly.planning.fast import coupling_bound, offset_response
from fieldassembly.assembly.problem import ROLES, Role, allowed_centroids
from fieldassembly.errors import PlanningError, ScenarioError
from fieldassembly.geometry.shapes import make_shape
from fieldassembly.io.catalog import example_text, list_examples
from fieldassembly.io.loading import parse_yaml
from fieldassembly.io.scenario import load_example, parse_scenario
from fieldassembly.physics.dynamics import simulate
from fieldassembly.physics.fields.affine import Curl, Radial
from fieldassembly.physics.fields.profiles import FadeOut

FORCE = 5.0
"""The bound of the comparison table (docs/strategies.md): every built-in example is feasible under it with both
strategies, and it caps the centering stiffness of every example."""


def _settings(name: str, strategy: str, force: float | None = FORCE) -> tuple:
    sc = load_example(name)
    return sc.to_problem(), replace(sc.planner_settings(), strategy=strategy, max_force=force)


# ----------------------------------------------------------------------------------------------
# the lower bound
# ----------------------------------------------------------------------------------------------


def _lp_least_time(distance: float, density: float, damping: float, bound: float, guess: float,
                   steps: int = 300) -> float:
    """The least horizon T for which piecewise-constant controls |u| <= bound on ``steps`` equal steps move
    ``rho x'' + k x' = u`` from rest at 0 to rest at ``distance`` (a feasibility LP per T, bisected on T).

    The step map is the exact zero-order hold: with a = k/rho and e = exp(-a h),
    ``v+ = e v + (1 - e) u / k`` and ``x+ = x + (1 - e) v / a + (h - (1 - e)/a) u / k``.
    """
    a = damping / density

    def feasible(horizon: float) -> bool:
        h = horizon / steps
        e = math.exp(-a * h)
        step = np.array([[1.0, (1.0 - e) / a], [0.0, e]])
        push = np.array([(h - (1.0 - e) / a) / damping, (1.0 - e) / damping])
        columns = np.empty((2, steps))
        carry = np.eye(2)
        for n in range(steps - 1, -1, -1):
            columns[:, n] = carry @ push
            carry = carry @ step
        res = optimize.linprog(np.zeros(steps), A_eq=columns, b_eq=[distance, 0.0],
                               bounds=[(-bound, bound)] * steps, method="highs")
        return res.status == 0

    low, high = 0.5 * guess, 2.0 * guess
    assert not feasible(low) and feasible(high)
    for _ in range(40):
        mid = 0.5 * (low + high)
        low, high = (low, mid) if feasible(mid) else (mid, high)
    return high


@pytest.mark.parametrize("shape, density, example", [
    (("peg", {"width": 1.5, "height": 1.5, "tab_width": 0.6, "tab_length": 1.0, "tab_offset": 0.3}), 1.0, "figure1"),
    (("dovetail_socket", {"width": 4, "height": 3, "depth": 1.5, "mouth": 1.7, "bottom": 1.1}), 2.5, "dovetail"),
])
def test_lower_bound_matches_a_discretized_optimal_control(shape, density, example):
    """Acceptance 3: the bang-bang times of a part's translation and of its turn equal the least time of a
    discretized LP in time (which can only be slower: its controls are a subset), to the LP's step."""
    problem = load_example(example).to_problem()
    name, params = shape
    part = make_shape(name, density=density, **params)
    k = problem.damping
    bound = total_time_lower_bound(problem, FORCE).parts[Role.INSERTED if example == "dovetail" else Role.INSERTING]
    cases = [(bound.distance, FORCE),                                                 # translation, |u| <= F
             (bound.turn, FORCE * radial_moment(part) / (part.inertia / part.density))]  # turn, |T/J| <= F W/J
    for distance, limit in cases:
        expected = bang_bang_time(distance, density, k, limit)
        lp = _lp_least_time(distance, density, k, limit, expected)
        # the LP's horizon is at least the continuous optimum and within a few of its steps of it
        assert expected <= lp * (1 + 1e-9)
        assert lp <= expected * (1 + 3.0 / 300)


def test_bang_bang_control_arrives_at_rest():
    """The switch times of :func:`bang_bang_time`, simulated (solve_ivp): +U then -U ends at rest at d."""
    d, rho, k, u = 3.7, 1.6, 0.3, 0.8
    total = bang_bang_time(d, rho, k, u)
    a = k / rho
    t1 = optimize.brentq(lambda s: s + math.log(2 - math.exp(-a * s)) / a - total, 0.0, total)

    def rhs(t, y):
        return [y[1], ((u if t < t1 else -u) - k * y[1]) / rho]

    sol = integrate.solve_ivp(rhs, (0.0, total), [0.0, 0.0], rtol=1e-12, atol=1e-14, max_step=total / 2000)
    assert sol.y[0, -1] == pytest.approx(d, rel=1e-6)
    assert abs(sol.y[1, -1]) < 1e-6 * d / total


def test_radial_moment_by_quadrature():
    """W = integral of |r| over an L (non-convex) part: a 1500 x 1500 midpoint grid."""
    part = make_shape("L", width=2.5, height=3, thickness=1)
    poly = part.polygon_world((0.0, 0.0, 0.0))
    x0, y0, x1, y1 = poly.bounds
    n = 1500
    xs = x0 + (np.arange(n) + 0.5) * (x1 - x0) / n
    ys = y0 + (np.arange(n) + 0.5) * (y1 - y0) / n
    gx, gy = np.meshgrid(xs, ys)
    inside = shapely.contains_xy(poly, gx, gy)
    c = part.centroid
    grid = float(np.sum(np.hypot(gx - c[0], gy - c[1])[inside])) * (x1 - x0) * (y1 - y0) / n ** 2
    assert radial_moment(part) == pytest.approx(grid, rel=2e-3)


def test_lower_bound_in_the_plan_and_the_report():
    problem, settings = _settings("figure1", "paper")
    plan = plan_assembly(problem, settings)
    report = plan.to_dict()
    assert report["lower_bound"] == pytest.approx(plan.bound.time) and report["lower_bound"] > 0
    assert report["lower_bound"] < report["total_duration"]
    assert report["max_force"] == FORCE
    unbounded = plan_assembly(problem, replace(settings, max_force=None))
    assert unbounded.lower_bound is None and unbounded.to_dict()["lower_bound"] is None


# ----------------------------------------------------------------------------------------------
# the force bound (acceptance 4)
# ----------------------------------------------------------------------------------------------


def _area_points(part, count: int = 12) -> np.ndarray:
    """Points covering a part in its own frame: its vertices, points along its edges and an interior grid."""
    poly = part.polygon_world((0.0, 0.0, 0.0))
    ring = np.asarray(poly.exterior.coords)
    edges = np.concatenate([ring[i] + np.linspace(0, 1, 8, endpoint=False)[:, None] * (ring[i + 1] - ring[i])
                            for i in range(len(ring) - 1)])
    x0, y0, x1, y1 = poly.bounds
    gx, gy = np.meshgrid(np.linspace(x0, x1, count), np.linspace(y0, y1, count))
    grid = np.stack([gx.ravel(), gy.ravel()], axis=1)
    grid = grid[shapely.contains_xy(poly, grid[:, 0], grid[:, 1])]
    return np.concatenate([edges, grid])


def _peak_force(problem, result) -> float:
    peak = 0.0
    for stage_result in result.stages:
        field = stage_result.stage.world_field()
        for trajectory in stage_result.trajectory.trajectories:
            local = _area_points(trajectory.part)
            for t, pose in zip(trajectory.times, trajectory.poses):
                c, s = math.cos(pose[2]), math.sin(pose[2])
                world = local @ np.array([[c, s], [-s, c]]) + pose[:2]
                f = field.force_density(world, float(t))
                peak = max(peak, float(np.max(np.hypot(f[:, 0], f[:, 1]))))
    return peak


FORCE_CASES = [(name, strategy, force) for name in list_examples() for strategy in ("paper", "fast")
               for force in (FORCE,)]
QUICK = {("figure1", "paper"), ("figure1", "fast"), ("rectangle_in_slot", "fast")}


@pytest.mark.parametrize("name, strategy, force", [
    pytest.param(*case, marks=() if case[:2] in QUICK else pytest.mark.slow) for case in FORCE_CASES])
def test_no_stage_asks_for_more_than_the_force_bound(name, strategy, force):
    """Acceptance 4: the executed plan's fields, evaluated over each part's area at every sample of every stage."""
    problem, settings = _settings(name, strategy, force)
    plan = plan_assembly(problem, settings)
    assert plan.feasible, plan.reason
    result = execute(problem, plan)
    assert result.success, result.failure
    peak = _peak_force(problem, result)
    assert 0.2 * force < peak <= force * (1 + 1e-9)


def test_the_bound_caps_the_papers_magnitudes():
    """Without a bound the paper's magnitudes exceed 1; with max_force 1.5 the paper's plan is scaled: the
    pushes and curls run longer (larger tau), and its total time grows."""
    problem, settings = _settings("rectangle_in_slot", "paper", None)
    free = plan_assembly(problem, settings)
    capped = plan_assembly(problem, replace(settings, max_force=1.5))
    assert free.magnitudes["gamma_x"] > 1.5 >= capped.magnitudes["gamma_x"] * (1 - 1e-12)
    assert capped.total_duration > free.total_duration
    assert any(c.name.startswith("force bound") and c.adjusted for c in capped.checks)


def test_a_bound_too_low_for_the_push_is_an_infeasible_plan():
    """At max_force 2 the L's push would need tau >= 2.3, and then P1 leaves its half plane while it is on."""
    problem, settings = _settings("l_in_notch", "paper", 2.0)
    plan = plan_assembly(problem, settings)
    assert not plan.feasible
    assert "max_force 2" in plan.reason and "active push phase" in plan.reason


# ----------------------------------------------------------------------------------------------
# the fast strategy
# ----------------------------------------------------------------------------------------------


def test_without_a_bound_the_default_is_the_papers_plan():
    problem = load_example("figure1").to_problem()
    default = plan_assembly(problem)
    explicit = PAPER_STRATEGY.plan(problem, PlannerSettings())
    assert default.strategy == "paper"
    assert [s.duration for s in default.stages] == [s.duration for s in explicit.stages]
    assert default.magnitudes == explicit.magnitudes


@pytest.mark.parametrize("name", ["figure1", "dovetail"])
def test_fast_strategy_merges_stages_and_is_shorter(name):
    problem, settings = _settings(name, "fast")
    fast = plan_assembly(problem, settings)
    paper = plan_assembly(problem, replace(settings, strategy="paper"))
    assert fast.strategy == "fast" and fast.feasible, fast.reason
    assert [s.name for s in fast.stages] == ["centering and rotation", "horizontal push"]
    assert fast.total_duration < paper.total_duration
    assert fast.lower_bound == pytest.approx(paper.lower_bound)
    names = {c.name for c in fast.checks}
    assert {"centering and rotation (inserting)", "centering and rotation (inserted)", "approach path"} <= names


def test_combined_stage_drift_and_turn_against_the_exact_engine():
    """A part started at the farthest corner its half plane allows, under the combined field of the fast plan:
    its centroid follows ``o + phi(t) z0`` and it turns by eq. 15 as if it were centred (exact engine)."""
    problem, settings = _settings("figure1", "fast")
    plan = plan_assembly(problem, settings)
    stage = plan.stages[0]
    part = problem.inserting
    kind = stage.fields[stage.side_of(Role.INSERTING)]
    theta0 = problem.sensed_theta(Role.INSERTING)
    bounds = problem.workspace.half_bounds(stage.side_of(Role.INSERTING))
    xmin, _, _, ymax = allowed_centroids(part, theta0, bounds)
    start = np.array([xmin, ymax])
    center = np.asarray(kind.center)
    field = (Curl(float(kind.beta), tuple(center), profile=FadeOut(tau=float(kind.tau)))
             + Radial(float(kind.hold_beta_r), tuple(center)))
    duration = 3.0 * float(kind.tau) * math.pi / 2
    traj = simulate(part, field, part.pose_from_centroid(start, theta0), problem.damping, duration)
    z0 = complex(*(start - center))
    phi = offset_response(part.density, problem.damping, float(kind.hold_beta_r), float(kind.beta), float(kind.tau),
                          traj.times)
    predicted = center + np.stack([(phi * z0).real, (phi * z0).imag], axis=1)
    assert np.max(np.hypot(*(traj.states[:, :2] - predicted).T)) < 1e-6 * abs(z0)
    # eq. 15's turn is independent of the offset: the same as the centred part's (first-order response)
    a = problem.damping / part.density
    beta = float(kind.beta)
    centred = integrate.solve_ivp(
        lambda t, y: [y[1], beta * max(1 - math.sin(t / kind.tau), 0) * (t <= kind.tau * math.pi / 2)
                      / part.density - a * y[1]], (0, duration), [0.0, 0.0], rtol=1e-12, atol=1e-14,
        t_eval=[duration], max_step=0.01)
    assert traj.states[-1, 2] - theta0 == pytest.approx(centred.y[0, -1], abs=1e-8)
    assert np.max(np.abs(phi)) <= coupling_bound(part.density, problem.damping, float(kind.hold_beta_r), beta,
                                                 float(kind.tau))


def test_coupling_bound_holds_for_a_strong_curl():
    """A curl far stronger than any plan asks for: |phi| grows above 1 and stays under the proven bound."""
    rho, k, beta_r, beta, tau = 1.0, 0.3, 0.4, 3.0, 2.0
    t = np.linspace(0.0, 40.0, 4001)
    phi = offset_response(rho, k, beta_r, beta, tau, t)
    assert np.max(np.abs(phi)) > 1.0
    assert np.max(np.abs(phi)) <= coupling_bound(rho, k, beta_r, beta, tau)


def test_asymmetric_pair_needs_no_vertical_push_in_the_fast_strategy():
    problem, settings = _settings("asymmetric_pair", "fast", None)
    plan = FAST_STRATEGY.plan(problem, settings)
    assert plan.feasible and plan.pushes == 1
    target = problem.inserting.centroid_world(plan.targets[Role.INSERTING])
    start = problem.inserting.centroid_world(plan.stages[0].predicted_end[Role.INSERTING])
    assert start[1] == pytest.approx(target[1], abs=1e-12)
    assert plan.stages[0].kind == StageKind.ROTATION
    assert all(plan.stages[0].fields[plan.stages[0].side_of(r)].hold_beta_r > 0 for r in ROLES)


# ----------------------------------------------------------------------------------------------
# scenario keys and the command line
# ----------------------------------------------------------------------------------------------


def _scenario(**sections) -> dict:
    data = parse_yaml(example_text("figure1"), "figure1")
    data.update(sections)
    return data


@pytest.mark.parametrize("value, shown", [(-1, "-1"), (0, "0"), (float("inf"), "inf"), ("2", "'2'"), (True, "True"),
                                          (None, None)])
def test_max_force_must_be_a_positive_finite_number(value, shown):
    data = _scenario(actuators={"max_force": value})
    if shown is None:
        assert parse_scenario(data).planner_settings().max_force is None
        return
    with pytest.raises(ScenarioError) as info:
        parse_scenario(data)
    assert str(info.value) == f"actuators.max_force: expected a positive finite number, got {shown}"


def test_unknown_actuator_key_and_strategy():
    with pytest.raises(ScenarioError, match=r"^actuators\.max_forse: unknown key"):
        parse_scenario(_scenario(actuators={"max_forse": 1.0}))
    with pytest.raises(ScenarioError, match=r"^planner\.strategy: input should be 'paper' or 'fast', got 'quick'"):
        parse_scenario(_scenario(planner={"strategy": "quick"}))
    with pytest.raises(PlanningError, match=r"planner\.max_force: expected a number in \(0, 1e\+100\], got -1"):
        PlannerSettings(max_force=-1.0)


def test_cli_plan_prints_both_strategies_and_the_lower_bound(tmp_path, capsys):
    import yaml

    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(_scenario(actuators={"max_force": FORCE})))
    assert main(["plan", str(path)]) == 0
    out = capsys.readouterr().out
    assert "lower bound" in out and "paper" in out and "fast" in out
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(_scenario(actuators={"max_force": -1})))
    assert main(["plan", str(bad)]) == 2
    err = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert err == ["error: actuators.max_force: expected a positive finite number, got -1"]
