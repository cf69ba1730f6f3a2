"""The closed loop (issue 18): sensing between the stages and correcting with the stage planners' closed forms.

References: with every error zero the policy is the open-loop plan, bit for bit (the same stages run on the same
engines); the batch engine and the per-trial engine agree on closed-loop trials to the batch engine's tolerance
against the exact engine (1e-9, tests/test_montecarlo.py); a trial's corrections depend on its own draws only; a
corrective curl turns by the sensed error over the measured gain (eq. 15 inverted), so after one correction the
error is of the order of the sensing error, not of the gain error times the turn.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from fieldassembly.assembly.execution import execute
from fieldassembly.assembly.judge import assembly_errors
from fieldassembly.assembly.planning import CurlKind, plan_assembly
from fieldassembly.assembly.planning.policy import FeedbackSettings, SensingModel
from fieldassembly.assembly.problem import ROLES, Role
from fieldassembly.errors import PlanningError, ScenarioError
from fieldassembly.io.scenario import load_example, parse_scenario
from fieldassembly.studies.montecarlo.batch import run_batch
from fieldassembly.studies.montecarlo.sampling import (
    ErrorModel,
    MonteCarloSpec,
    draw_trials,
    trial_plan,
    trial_policy,
    trial_problem,
)

SENSING = 2e-4
GAINS = 0.05
FEEDBACK = FeedbackSettings(sensing=SensingModel("gaussian", SENSING, SENSING))


def _case(name: str = "rectangle_in_slot", contact: bool = False):
    sc = load_example(name)
    problem = sc.to_problem()
    if not contact:
        problem = problem.with_changes(contact=None)
    return problem, plan_assembly(problem, sc.planner_settings())


def _spec(n: int, seed: int = 1, gains: float = GAINS, sensing: float = SENSING) -> MonteCarloSpec:
    return MonteCarloSpec(trials=n, seed=seed, sensing_error=ErrorModel(sensing), radial_error=ErrorModel(gains),
                          curl_error=ErrorModel(gains), push_error=ErrorModel(gains))


def test_with_every_error_zero_the_policy_is_the_open_loop_plan():
    problem, plan = _case()
    silent = FeedbackSettings(sensing=SensingModel("gaussian", 0.0, 0.0))
    closed = execute(problem, plan, feedback=silent)
    open_ = execute(problem, plan)
    assert closed.feedback.correction_count == 0 and not closed.feedback.corrections
    assert [s.name for s in closed.stages] == [s.name for s in open_.stages]
    for a, b in zip(closed.stages, open_.stages):
        for r in ROLES:
            np.testing.assert_array_equal(a.end_poses[r].as_array(), b.end_poses[r].as_array())
            np.testing.assert_array_equal(a.trajectory.trajectories[r.index].states,
                                          b.trajectory.trajectories[r.index].states)
    # a sensing after every stage: without error it is the true pose plus the motion the stage still leaves to come
    # (the curl's remaining turn, eq. 12's free decay), so P2's estimate after the rotation is its assembly angle
    # while its true angle there is still a settle residual (below settle_fraction of the tolerance) short of it
    assert len(closed.feedback.sensings) >= len(plan.stages)
    after_rotation = next(s for s in closed.feedback.sensings if s["after"] == "rotation" and s["at"] == "end")
    target = plan.targets[Role.INSERTED].theta
    assert abs(after_rotation["true"]["inserted"][2] - target) > 1e-6
    assert after_rotation["sensed"]["inserted"][2] == pytest.approx(target, abs=1e-9)
    assert after_rotation["sensed"]["inserted"][:2] == after_rotation["true"]["inserted"][:2]


def test_with_every_error_zero_the_batch_engine_runs_the_open_loop_trials():
    problem, plan = _case()
    spec = MonteCarloSpec(trials=20, seed=3)
    trials = draw_trials(problem, plan, spec, 0, 20)
    silent = FeedbackSettings(sensing=SensingModel("gaussian", 0.0, 0.0))
    closed = run_batch(problem, plan, trials, feedback=silent, seed=spec.seed)
    open_ = run_batch(problem, plan, trials)
    assert not closed.corrections.any()
    for r in ROLES:
        np.testing.assert_array_equal(closed.final_poses[r], open_.final_poses[r])
    np.testing.assert_array_equal(closed.success, open_.success)


def test_batch_and_per_trial_engines_agree_on_closed_loop_trials():
    problem, plan = _case()
    n = 6
    spec = _spec(n)
    trials = draw_trials(problem, plan, spec, 0, n)
    batch = run_batch(problem, plan, trials, feedback=FEEDBACK, seed=spec.seed)
    assert batch.corrections.sum() > 0          # the gains are 5% off: the loop corrects
    for row in range(n):
        policy = trial_policy(plan, problem, trials.take([row]), FEEDBACK, spec.seed)
        ref = execute(trial_problem(problem, trials, row), trial_plan(plan, problem, trials, row), policy=policy)
        assert ref.feedback.correction_count == batch.corrections[row]
        assert ref.success == batch.success[row]
        for role in ROLES:
            # the batch engine's tolerance against the exact engine (tests/test_montecarlo.py)
            np.testing.assert_allclose(batch.final_poses[role][row], ref.final_poses[role].as_array(), atol=1e-9)


def test_a_trials_closed_loop_does_not_depend_on_the_trials_beside_it():
    problem, plan = _case()
    spec = _spec(12, seed=7)
    whole = run_batch(problem, plan, draw_trials(problem, plan, spec, 0, 12), feedback=FEEDBACK, seed=spec.seed)
    parts = [run_batch(problem, plan, draw_trials(problem, plan, spec, a, b), feedback=FEEDBACK, seed=spec.seed)
             for a, b in ((0, 5), (5, 6), (6, 12))]
    for r in ROLES:
        np.testing.assert_array_equal(np.concatenate([p.final_poses[r] for p in parts]), whole.final_poses[r])
    np.testing.assert_array_equal(np.concatenate([p.corrections for p in parts]), whole.corrections)


def test_a_corrective_curl_turns_by_the_sensed_error_over_the_measured_gain():
    problem, plan = _case()
    spec = MonteCarloSpec(trials=1, seed=2, curl_error=ErrorModel(0.05))
    trials = draw_trials(problem, plan, spec, 0, 1)
    exact = FeedbackSettings(sensing=SensingModel("gaussian", 0.0, 0.0), sense_after=("rotation",))
    policy = trial_policy(plan, problem, trials, exact, spec.seed)
    result = execute(trial_problem(problem, trials, 0), trial_plan(plan, problem, trials, 0), policy=policy)
    names = [s.name for s in result.stages]
    assert names.count("rotation correction") == 1       # one correction suffices when the gain is measured
    index = names.index("rotation correction")
    rotation = result.stages[index - 1].stage
    correction = result.stages[index].stage
    gain = float(trials.gain_curl[0])
    for role in ROLES:
        first = rotation.fields[rotation.side_of(role)]
        fix = correction.fields[correction.side_of(role)]
        assert isinstance(fix, CurlKind)
        # the sensed error after the first turn is (gain - 1) times it; corrected over the measured gain, the
        # correction commands that error / gain: a tiny turn, not the whole turn again
        planned = float(np.asarray(first.turn).reshape(-1)[0])
        commanded = float(np.asarray(fix.turn).reshape(-1)[0])
        expected = -(gain - 1.0) * planned / gain
        if role is Role.INSERTING:
            # P1's target follows P2, which turns in the same correction: its error is its own relative one
            continue
        assert commanded == pytest.approx(expected, rel=1e-3)
        assert abs(commanded) < 0.1 * abs(planned)
    # with exact sensing the relative angle ends within 1% of the tolerance: the measured gain is off only by the
    # gain error of the first turn's remaining coast (5% of a settle residual of 1e-4, over a turn of order 1)
    assert result.errors.orientation < 1e-2 * problem.tolerance.orientation


def test_before_a_seat_p1s_relative_angle_is_corrected_down_to_the_floor():
    # docs/feedback.md: before a seat P1 meets P2's face at its relative angle, turns flush about the contact and
    # shifts across the push by about its half-width times the angle, so P1 is turned beyond 0.2 tol (2e-4 rad)
    # instead of the 3e-4 of the capped threshold (sigma 2e-4: 3 sqrt(2) sigma = 8.5e-4, capped at 0.3 tol)
    for name, seated in (("rectangle_pair", True), ("rectangle_in_slot", False)):
        problem, plan = _case(name, contact=True)
        trials = draw_trials(problem, plan, _spec(3), 0, 3)
        policy = trial_policy(plan, problem, trials, FEEDBACK, seed=1)
        assert policy.seated is seated
        assert policy.thresholds.orientation == pytest.approx(3e-4)
        assert policy.thresholds.seat_orientation == pytest.approx(2e-4)
        targets = plan.targets
        policy.sensed = {r: np.tile([*problem.part(r).centroid_world(targets[r]), targets[r].theta], (3, 1))
                         for r in ROLES}
        policy.sensed[Role.INSERTING][:, 2] += [1.5e-4, 2.5e-4, 3.5e-4]   # P1 off by these, relative to P2
        rotation = next(s for s in plan.stages if s.kind.value == "rotation")
        correction = rotation.planner.correct(rotation, policy)
        turn = np.asarray(correction.fields[rotation.side_of(Role.INSERTING)].turn) * np.ones(3)
        expected = [False, seated, True]
        np.testing.assert_array_equal(turn != 0, expected)
        np.testing.assert_allclose(turn[np.array(expected)], -np.array([2.5e-4, 3.5e-4])[-sum(expected):], rtol=1e-12)


def test_the_push_direction_is_measured_on_the_vertical_push_and_commanded_against():
    # an array turned by delta turns every push by it; at the vertical push's checkpoint (its active phase over, the
    # alignment hold not yet on) P1 has moved along * tan(delta) across it, so delta is measured there to the noise
    # of two sensings over the travel, sqrt(2) sigma / along, and the final push is commanded at -delta
    problem, plan = _case("asymmetric_pair", contact=True)
    vertical = next(s for s in plan.stages if s.kind.value == "vertical push")
    assert vertical.checkpoint == pytest.approx(math.pi / 2 * vertical.acting(Role.INSERTING).tau)
    spec = MonteCarloSpec(trials=6, seed=4, sensing_error=ErrorModel(SENSING), push_direction_error=ErrorModel(0.02))
    trials = draw_trials(problem, plan, spec, 0, 6)
    measured = 0
    for row in range(6):
        policy = trial_policy(plan, problem, trials, FEEDBACK, spec.seed).take([row])
        result = execute(trial_problem(problem, trials, row), trial_plan(plan, problem, trials, row), policy=policy)
        true_turn = float(trials.push_angle[row])
        along = float(policy.gain_weight["push_angle"][0])   # the travel it was measured over (0: not measured)
        if along == 0.0:
            # kept only beyond 3 sqrt(2) sigma / along of noise (along about 0.2 here: 4e-3 rad)
            assert abs(true_turn) < 2 * 3 * math.sqrt(2) * SENSING / 0.15
        else:
            measured += 1
            assert policy.gain["push_angle"][0] == pytest.approx(true_turn, abs=4 * math.sqrt(2) * SENSING / along)
        final = next(s for s in result.stages if s.name == "horizontal push")
        commanded = float(np.asarray(final.stage.acting(Role.INSERTING).angle).reshape(-1)[0])
        nominal = float(plan.final_push.acting(Role.INSERTING).angle)
        # the stage run is perturbed by the array's own turn: commanded - measured + true
        assert commanded == pytest.approx(nominal - float(policy.gain["push_angle"][0]) + true_turn, abs=1e-12)
        assert result.success, result.failure
    assert measured >= 4


def test_a_push_that_moved_the_part_against_it_or_hardly_at_all_measures_no_gain():
    """A lateral correction that P1 could not follow (started anywhere, dovetail's P1 stopped against P2 after the
    separation: travel/commanded of -2.6e-5, 2.7e-5 and -1.1e-5 over 2.9 to 11.4) measured a push gain of about
    zero, and the next correction asked for a push of -1.2e5 per unit area (a PlanningError). A gain is measured
    only in ``GAIN_RANGE``; elsewhere the one before is kept."""
    from types import SimpleNamespace

    from fieldassembly.assembly.planning import PushKind, PushPlanner
    from fieldassembly.assembly.planning.policy import GAIN_RANGE

    travelled = np.array([-0.1, 1e-4, 0.4, 1.0, 1.03, 1.9, 2.5])       # along the push, of a commanded 1.0
    n = len(travelled)
    kind = PushKind(np.ones(n), 0.0, np.ones(n), 1.0)
    stage = SimpleNamespace(acting=lambda role: kind)
    before = {r: np.zeros((n, 3)) for r in ROLES}
    sensed = {r: np.zeros((n, 3)) for r in ROLES}
    sensed[Role.INSERTING][:, 0] = travelled
    run = SimpleNamespace(settings=SimpleNamespace(sensing=SensingModel("gaussian", 1e-4, 1e-4)), n=n, sensed=sensed,
                          gain={"push": np.full(n, 1.01)}, gain_weight={"push": np.zeros(n)},
                          active=np.ones(n, dtype=bool))
    PushPlanner().measure(stage, before, run)
    inside = (travelled >= GAIN_RANGE[0]) & (travelled <= GAIN_RANGE[1])
    np.testing.assert_array_equal(run.gain["push"], np.where(inside, travelled, 1.01))
    np.testing.assert_array_equal(run.gain_weight["push"], np.where(inside, 1.0, 0.0))


def test_a_free_space_overshoot_is_braked_at_the_checkpoint():
    problem, plan = _case()
    assert plan.final_push.checkpoint == pytest.approx(plan.final_push.acting(Role.INSERTING).tau * math.pi / 2)
    spec = MonteCarloSpec(trials=1, seed=0, initial_positions="nominal", push_error=ErrorModel(1e-9))
    trials = draw_trials(problem, plan, spec, 0, 1)
    hot = trials.take([0])
    object.__setattr__(hot, "gain_push", np.array([1.12]))   # 12% too strong: it would hit the slot's bottom
    exact = FeedbackSettings(sensing=SensingModel("gaussian", 0.0, 0.0), sense_after=("rotation", "push"))
    policy = trial_policy(plan, problem, hot, exact, spec.seed)
    result = execute(trial_problem(problem, hot, 0), trial_plan(plan, problem, hot, 0), policy=policy)
    push = next(s for s in result.stages if s.name == "horizontal push")
    assert push.duration == pytest.approx(plan.final_push.checkpoint)      # cut at the checkpoint
    assert any(s["at"] == "checkpoint" for s in result.feedback.sensings)
    assert result.success and result.overlap is None


@pytest.mark.parametrize("section, words", [
    ({"sense_after": ["centring"]}, "feedback.sense_after.0: input should be 'centering', 'rotation' or 'push'"),
    ({"sense_after": ["push", "push"]}, "feedback.sense_after: expected each of centering, rotation, push at most once"),
    ({"max_corrections": 11}, "feedback.max_corrections: expected an integer in [0, 10], got 11"),
    ({"max_corrections": 1.5}, "feedback.max_corrections: input should be a valid integer"),
    ({"sensing_error": {"position": -1e-4}}, "feedback.sensing_error.position: expected a finite number >= 0, got -0.0001"),
    ({"sensing_error": {"orientation": 4.0}}, "feedback.sensing_error.orientation: expected a number in [0, 3.14159], got 4.0"),
    ({"sensing_error": {"distribution": "laplace"}}, "feedback.sensing_error.distribution"),
    ({"threshold": 1e-4}, "feedback.threshold: unknown key"),
])
def test_a_bad_feedback_section_names_its_key(section, words):
    import yaml

    from fieldassembly.io.scenario import example_text

    data = yaml.safe_load(example_text("rectangle_in_slot"))
    data["feedback"] = section
    with pytest.raises(ScenarioError) as info:
        parse_scenario(data)
    assert words in str(info.value)


def test_feedback_settings_are_checked():
    with pytest.raises(PlanningError, match="feedback.sense_after: expected some of centering, rotation, push"):
        FeedbackSettings(sense_after=("dock",))
    with pytest.raises(PlanningError, match="feedback.sensing_error.orientation"):
        SensingModel("gaussian", 0.0, -1.0)
    # thresholds: 3 sqrt 2 sigma, capped at 0.3 and floored at 0.2 of the tolerance (docs/feedback.md)
    problem, _ = _case()
    tol = problem.tolerance
    for sigma, expected in ((0.0, 0.2), (5e-5, 3 * math.sqrt(2) * 5e-5 / 1e-3), (2e-4, 0.3)):
        th = FeedbackSettings(sensing=SensingModel("gaussian", sigma, sigma)).thresholds(problem)
        assert th.position == pytest.approx(expected * tol.position, rel=1e-12)
        assert th.orientation == pytest.approx(expected * tol.orientation, rel=1e-12)


def test_each_trial_draws_its_sensings_from_its_own_generator():
    problem, plan = _case()
    a = FEEDBACK.draw_errors(plan, 5, [3, 4])
    b = FEEDBACK.draw_errors(plan, 5, [4])
    np.testing.assert_array_equal(a[1], b[0])
    assert a.shape[1] == FEEDBACK.sensings(plan)
    # the spread is the model's (2e-4 in position and orientation)
    many = FEEDBACK.draw_errors(plan, 5, range(200))
    assert np.std(many) == pytest.approx(SENSING, rel=0.05)


def test_the_frames_a_sensing_averages_follow_the_lever_arm_formula():
    # hand derivation (docs/feedback.md): across the push P1's aim errs by s = sqrt((2 sp^2 + L^2 so^2) / k) for
    # estimates of k frames each; k is the least with s <= tol / 3.29. rectangle_pair: L = 3 exactly (P1's
    # assembled centroid 3 from P2's), tol 1e-3, sigma 2e-4 in both: (8e-8 + 3.6e-7) / (1e-3 / 3.29)^2 = 4.76 -> 5
    from fieldassembly.assembly.planning.policy import AIM_MISS_SIGMAS, aim_lever_arm

    problem, _ = _case("rectangle_pair")
    assert aim_lever_arm(problem) == pytest.approx(3.0, abs=1e-12)
    assert AIM_MISS_SIGMAS == pytest.approx(3.29, abs=0.005)   # a two-sided gaussian tail of 0.1 %
    assert FEEDBACK.frames(problem) == 5
    assert FeedbackSettings(sensing=SensingModel("gaussian", 2e-4, 2e-4), max_frames=3).frames(problem) == 3
    assert FeedbackSettings(sensing=SensingModel("gaussian", 0.0, 0.0)).frames(problem) == 0
    # a bound b is a standard deviation of b / sqrt 3: (8e-8 + 3.6e-7) / 3 / 9.24e-8 = 1.59 -> 2
    assert FeedbackSettings(sensing=SensingModel("bounded", 2e-4, 2e-4)).frames(problem) == 2
    # sigma 5e-4: 2.75e-6 / 9.24e-8 = 29.8, capped at the default 8
    assert FeedbackSettings(sensing=SensingModel("gaussian", 5e-4, 5e-4)).frames(problem) == 8


def test_a_sensing_averages_its_frames():
    # a sensing at a stage's end averages k frames of each part where the stage left it: the estimate is the mean
    # of its first frame and the table's frame rows (in the part's own column), and its spread falls as 1 / sqrt(k)
    problem, plan = _case("rectangle_pair")
    n = 4000
    trials = draw_trials(problem, plan, _spec(n), 0, n)
    policy = trial_policy(plan, problem, trials, FEEDBACK, seed=1)
    k = policy.frame_count
    points = FEEDBACK.sensing_points(plan)
    assert k == 5 and policy.frame_errors.shape[1:] == (points * (FEEDBACK.max_frames - 1), 2, 3)
    true = {r: np.tile([*plan.targets[r].as_array()[:2], plan.targets[r].theta], (n, 1)) for r in ROLES}
    centering = plan.stages[0]
    assert all(centering.acting(r).remaining(np.ones(n), 1.0, 1.0) is None for r in ROLES)   # nothing ahead
    policy._sense(true, np.ones(n, dtype=bool), centering)
    for r in ROLES:
        assert (policy.samples[r] == k).all() and (policy.frames_used[r] == k - 1).all()
        expected = (policy.errors[:, 0, r.index] + policy.frame_errors[:, :k - 1, r.index].sum(axis=1)) / k
        np.testing.assert_allclose(policy.sensed[r] - true[r], expected, atol=1e-12)
        assert np.std(policy.sensed[r] - true[r]) == pytest.approx(SENSING / math.sqrt(k), rel=0.05)
    # one frame per sensing (max_frames 1) is the estimate of the sensings alone: the first frame
    single = trial_policy(plan, problem, trials, replace(FEEDBACK, max_frames=1), seed=1)
    single._sense(true, np.ones(n, dtype=bool), centering)
    np.testing.assert_allclose(single.sensed[Role.INSERTED] - true[Role.INSERTED], single.errors[:, 0, 1], atol=1e-15)


def test_a_run_reports_how_many_frames_each_estimate_averages():
    problem, plan = _case("rectangle_pair")
    result = execute(problem, plan, feedback=FEEDBACK)
    ends = [s["averaged"] for s in result.feedback.sensings if s["at"] == "end"]
    assert ends and all(c["inserting"] >= 5 and c["inserted"] >= 5 for c in ends)
    # a sensing inside a stage (the checkpoint of a moving P1) is one frame
    assert all(s["averaged"]["inserting"] == 1 for s in result.feedback.sensings if s["at"] == "checkpoint")
    # P2 at rest through P1's stages is sensed again and again: one more frame each time, none wasted
    inserted = [c["inserted"] for c in ends]
    assert inserted[-1] > 5 and all(b - a in (0, 1) for a, b in zip(inserted[2:], inserted[3:]))


# ---- bad input on the command line (one line, exit 2, nothing written) -------------------------------

FEEDBACK_CASES = [
    ("an unknown sense point", "feedback: {sense_after: [dock]}\n", ["validate", "s.yaml"],
     "feedback.sense_after.0: input should be 'centering', 'rotation' or 'push'"),
    ("too many corrections", "feedback: {max_corrections: 50}\n", ["validate", "s.yaml"],
     "feedback.max_corrections: expected an integer in [0, 10], got 50"),
    ("too many frames", "feedback: {max_frames: 65}\n", ["validate", "s.yaml"],
     "feedback.max_frames: expected an integer in [1, 64], got 65"),
    ("no frame at all", "feedback: {max_frames: 0}\n", ["validate", "s.yaml"],
     "feedback.max_frames: expected an integer in [1, 64], got 0"),
    ("a NaN sensing error", "feedback: {sensing_error: {position: .nan}}\n", ["validate", "s.yaml"],
     "feedback.sensing_error.position: input should be a finite number"),
    ("feedback is not a mapping", "feedback: yes\n", ["validate", "s.yaml"], "feedback: input should be"),
    ("a push-direction error beyond a half turn", "monte_carlo: {push_direction_error: {scale: 4.0}}\n",
     ["validate", "s.yaml"], "monte_carlo.push_direction_error.scale: input should be less than or equal to"),
    ("a fractional max_corrections in a sweep", "feedback: {}\n",
     ["sweep", "s.yaml", "--grid", "max_corrections=0.5,1", "--trials", "2", "--out", "sw"],
     "--grid max_corrections: expected whole numbers, got 0.5"),
    ("a fractional max_frames in a sweep", "feedback: {}\n",
     ["sweep", "s.yaml", "--grid", "max_frames=1,2.5", "--trials", "2", "--out", "sw"],
     "--grid max_frames: expected whole numbers, got 2.5"),
    ("no frame in a sweep", "feedback: {}\n",
     ["sweep", "s.yaml", "--grid", "max_frames=0,2", "--trials", "2", "--out", "sw"], "--grid max_frames"),
    ("a feedback grid without feedback", "",
     ["sweep", "s.yaml", "--grid", "sensing_position=0,1e-4", "--trials", "2", "--out", "sw"],
     "the scenario has no feedback section to vary"),
]


@pytest.mark.parametrize("label, extra, argv, words", FEEDBACK_CASES, ids=[c[0] for c in FEEDBACK_CASES])
def test_bad_feedback_input_is_one_line_and_exit_2(scratch, capsys, label, extra, argv, words):
    from fieldassembly.cli import main
    from tests.conftest import open_loop_text, snapshot

    # the default example without its own feedback section, so that the case's section is the only one
    (scratch / "s.yaml").write_text(open_loop_text("rectangle_in_slot") + "contact: {enabled: false}\n" + extra)
    before = snapshot(scratch)
    assert main(argv) == 2
    captured = capsys.readouterr()
    lines = [line for line in captured.err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: ") and "Traceback" not in captured.err, captured.err
    assert words in lines[0], lines[0]
    assert snapshot(scratch) == before


def test_a_sweep_over_max_frames_sets_the_closed_loops_frames(tmp_path):
    # a point's closed loop averages at most that many frames per sensing; the sweep's rows name the value
    from fieldassembly.app.jobs.montecarlo import prepare_sweep, run_sweep
    from fieldassembly.studies.montecarlo.runner import parse_grid, point_context

    sc = load_example("rectangle_in_slot")
    grid = parse_grid("max_frames=1,8")
    job = prepare_sweep(sc, [grid], tmp_path / "sw", MonteCarloSpec(trials=4, seed=1, chunk_size=4))
    assert [point_context(job.context, {"max_frames": v}).feedback.max_frames for v in grid[1]] == [1, 8]
    rows = run_sweep(job).points
    assert sorted(r["max_frames"] for r in rows) == [1.0, 8.0]
    assert all(r["success_rate"] == 1.0 for r in rows)


def test_the_damping_is_measured_on_the_rotation_and_the_final_push_travels_its_distance():
    # a surface damped 12% less than planned makes every push travel 1/0.88 of its distance (eq. 17), which a push
    # gain measured at the vertical push's checkpoint does not see (rho/k = 3.3 against tau = 1: P1 moves on its
    # inertia there); the rotation's turn at its checkpoint over its whole turn measures k, and the final push is
    # then planned to travel its distance
    problem, plan = _case("realistic_array", contact=True)
    rotation = next(s for s in plan.stages if s.kind.value == "rotation")
    assert rotation.checkpoint == pytest.approx(math.pi / 2 * rotation.acting(Role.INSERTING).tau)
    for error in (-0.12, 0.1):
        spec = MonteCarloSpec(trials=1, seed=5, sensing_error=ErrorModel(SENSING),
                              damping_error=ErrorModel(abs(error), "bounded"))
        trials = draw_trials(problem, plan, spec, 0, 1)
        trials.damping[0] = problem.damping * (1.0 + error)
        policy = trial_policy(plan, problem, trials, FEEDBACK, spec.seed).take([0])
        result = execute(trial_problem(problem, trials, 0), trial_plan(plan, problem, trials, 0), policy=policy)
        # the noise of one frame at the checkpoint over P1's turn there (about 0.11 rad): k within 1%
        assert policy.damping[0] == pytest.approx(trials.damping[0], rel=0.01)
        # the push gain held for a whole travel: the array's own (1 here) times k_plan / k; measured at the checkpoint
        # under the plan's k it would be within 3% of 1 (the checkpoint's travel changes by 3% for 17% of k)
        assert policy.gain["push"][0] == pytest.approx(problem.damping / trials.damping[0], rel=0.015)
        assert result.success, result.failure


def test_a_jam_on_a_seat_is_backed_off_and_seated_again():
    # t_slot trial 58 of the closed-loop benchmark (benchmarks/feedback.py: seed 2026, gains 5 %, sensing 2e-4): the
    # seating push leaves P1 flush on the slot's floor but 1.3e-3 across it, held there by friction, with P2 pressed
    # on by 1e-3 and turned by 1e-3; the policy senses the jam, backs P1 out of the slot with P2 held, and the dock
    # seats it again in a corridor cut around P2's sensed pose
    problem, plan = _case("t_slot", contact=True)
    spec = _spec(59, seed=2026)
    trials = draw_trials(problem, plan, spec, 58, 59)
    policy = trial_policy(plan, problem, trials, FEEDBACK, spec.seed)
    result = execute(trial_problem(problem, trials, 0), trial_plan(plan, problem, trials, 0), policy=policy)
    names = [s.name for s in result.stages]
    seat = names.index("horizontal push")
    assert names[seat + 1:] == ["back-off", "re-seat"]
    tol = problem.tolerance.position
    assert assembly_errors(problem, result.stages[seat].end_poses).position > tol
    backed = result.stages[seat + 1]
    p1, p2 = (backed.end_poses[r].as_array() for r in ROLES)
    # backed off clear of P2 (its front a handover margin behind P2's rear) and P2 held near its target
    assert p1[0] < result.stages[seat].end_poses[Role.INSERTING].as_array()[0] - 1.0
    assert assembly_errors(problem, backed.end_poses).inserted_position < 2 * tol
    assert result.success, result.failure
    assert result.errors.position < 0.5 * tol
