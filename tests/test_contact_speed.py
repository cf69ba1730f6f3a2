"""The contact trials' fast paths against the slow ones: the located handover and the seated pair in closed form."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from scipy.linalg import expm

from fieldassembly.assembly.execution import execute
from fieldassembly.assembly.planning import plan_assembly
from fieldassembly.assembly.problem import ROLES, Role
from fieldassembly.geometry.pose import Pose
from fieldassembly.io.scenario import load_example
from fieldassembly.physics.contact import stepping
from fieldassembly.physics.contact.seated import propagator
from fieldassembly.physics.hybrid import handover_margin
from fieldassembly.studies.montecarlo import batch, handover
from fieldassembly.studies.montecarlo.sampling import ErrorModel, MonteCarloSpec, draw_trials, trial_plan, trial_problem


def _flush(name: str, trials: int):
    scenario = load_example(name)
    problem = scenario.to_problem()
    plan = plan_assembly(problem, scenario.planner_settings())
    spec = MonteCarloSpec(trials=trials, seed=2026, chunk_size=trials, push_error=ErrorModel(0.02))
    return problem, plan, draw_trials(problem, plan, spec, 0, trials)


@pytest.mark.parametrize("name", ["peg_in_hole", "t_slot"])
def test_the_handover_is_located_a_few_slops_before_contact_and_never_later(name, monkeypatch):
    """Along each trial's closed-form path up to its hand-over time the parts stay at least the hand-over gap
    apart (shapely's distance at 600 times, an independent check), and at that time they are at the gap itself, so
    that the per-trial engine starts the contact engine at once: the sampled bound alone handed peg_in_hole over at
    t ~ 14, 0.05 apart, for a contact at t ~ 91, and a search that stopped at the first piece its bound opened
    handed half the trials over 1e-7 before the gap, to an integrator segment that cost more than the search
    (issue 19)."""
    problem, plan, trials = _flush(name, 4)
    seen = {}

    def spy(parts, samples, stage, starts, a, rho, margin, gap, context):
        out = handover.locate_handover(parts, samples, stage, starts, a, rho, margin, gap, context)
        seen.update(parts=parts, stage=stage, starts=starts, a=a, rho=rho, margin=margin, gap=gap, out=out)
        return out

    monkeypatch.setattr(batch, "locate_handover", spy)
    sweep = batch._Sweep(problem, plan, trials, False)
    sweep.run()
    out, parts, gap, margin = seen["out"], seen["parts"], seen["gap"], seen["margin"]
    assert (out.index >= 0).all() and gap < margin == handover_margin(*parts.values())
    path = handover._Path(seen["stage"], seen["starts"], seen["a"], seen["rho"])
    rows = np.arange(len(trials))
    fine = path.at(rows, out.time[:, None] * np.linspace(0.0, 1.0, 600)[None, :])
    for row in rows:
        polys = {}
        for role in ROLES:
            m = fine[role]
            poses = handover.frame_poses(parts[role], m.c[row], m.th[row])
            polys[role] = [parts[role].polygon_world(Pose(*(float(v) for v in p))) for p in poses]
        d = shapely.distance(np.array(polys[Role.INSERTING]), np.array(polys[Role.INSERTED]))
        assert d.min() >= gap * (1 - 1e-9)
        assert d[-1] <= gap * (1 + 1e-9)
    # the trials then run on the per-trial engine from the handed state, and still succeed
    result = batch._finish(sweep, True, None)
    assert result.success.all()


@pytest.mark.parametrize("name", ["peg_in_hole", "rectangle_pair"])
def test_the_seated_pair_in_closed_form_equals_the_contact_engine(name, monkeypatch):
    """One flush trial run twice: with the seated pair finished in closed form, and stepped by the contact engine
    to the stage's end. At that end (a sample of the closed form) both parts' states agree to 1e-6 (measured: about
    1e-8; the closed form's own bound is a hundredth of the tolerance). The closed form then follows the pair until
    it has settled: at rest, P1 half the position tolerance past the seat and P2 pushed along by as much, the
    dock's designed rest (issue 20, point 1), with the verdict unchanged."""
    problem, plan, trials = _flush(name, 1)
    fast = execute(trial_problem(problem, trials, 0), trial_plan(plan, problem, trials, 0))
    traj = fast.stages[-1].trajectory
    run = traj.contact.runs[-1]
    assert run.status == "seated"
    assert len(run.times) < 0.6 * 330     # the contact engine stepped ~330 times to the end
    monkeypatch.setattr(stepping, "SEAT_STEPS", 10 ** 9)
    slow = execute(trial_problem(problem, trials, 0), trial_plan(plan, problem, trials, 0))
    slow_traj = slow.stages[-1].trajectory
    assert slow_traj.contact.runs[-1].status == "duration"
    end = slow_traj.times[-1]
    at_end = int(np.flatnonzero(np.isclose(traj.times, end, rtol=0, atol=1e-9))[0])
    for i in range(2):
        np.testing.assert_allclose(traj.trajectories[i].states[at_end], slow_traj.trajectories[i].states[-1],
                                   atol=1e-6)
    assert fast.success and slow.success
    # settled: what the pair would still move is below a hundredth of the tolerance, at the designed rest
    tol = problem.tolerance.position
    for i in range(2):
        assert np.hypot(*traj.trajectories[i].states[-1][3:5]) * problem.inserting.density / problem.damping < 0.01 * tol
    angle = plan.final_push.fields[plan.inserting_side].parameters["angle"]
    n = np.array([np.cos(angle), np.sin(angle)])
    for role, i in (("inserting", 0), ("inserted", 1)):
        part, target = problem.part(role), plan.targets[role]
        moved = traj.trajectories[i].states[-1][:2] - part.centroid_world(target)
        assert float(moved @ n) == pytest.approx(0.5 * tol, abs=0.02 * tol)


def test_a_pair_the_friction_cone_cannot_hold_is_stepped_on():
    """l_in_notch at a 2 % push-gain error: the wrench that would keep P2 moving with P1 leans 0.24 off the contact
    normal, beyond the friction coefficient 0.2, so the pair is not rigid and the engine steps to the end."""
    problem, plan, trials = _flush("l_in_notch", 1)
    result = execute(trial_problem(problem, trials, 0), trial_plan(plan, problem, trials, 0))
    assert result.stages[-1].trajectory.contact.runs[-1].status == "duration"
    assert result.success


def test_the_propagator_equals_scipys_expm():
    rng = np.random.default_rng(3)
    for scale in (1e-3, 0.3, 5.0, 40.0):
        a = rng.normal(size=(7, 7))
        np.testing.assert_allclose(propagator(a, scale), expm(a * scale), rtol=1e-11,
                                   atol=1e-13 * np.abs(expm(a * scale)).max())
