"""The batch engine against the per-trial engine, reproducible draws, the store, resume and Dask."""

from __future__ import annotations

import math
import os
import signal
import sqlite3
import subprocess
import sys
import time
from dataclasses import replace

import numpy as np
import pytest

from fieldassembly.app.jobs.montecarlo import prepare_montecarlo, prepare_sweep, run_montecarlo, run_sweep
from fieldassembly.assembly.execution import execute
from fieldassembly.assembly.judge import contact_slop
from fieldassembly.assembly.planning import plan_assembly
from fieldassembly.errors import MonteCarloError, OutputError, StoreError
from fieldassembly.io.scenario import load_example
from fieldassembly.studies.montecarlo.batch import run_batch
from fieldassembly.studies.montecarlo.runner import parse_grid, run_settings, wilson_interval
from fieldassembly.studies.montecarlo.sampling import ErrorModel, MonteCarloSpec, draw_trials, trial_plan, trial_problem
from fieldassembly.studies.montecarlo.store import TRIAL_COLUMNS, ResultStore
from tests.conftest import contact_free_example


def _mc(scenario, spec, out, resume=False, overwrite=False, **options):
    """A Monte Carlo run through the library: check, then compute."""
    return run_montecarlo(prepare_montecarlo(scenario, out, spec, resume=resume, overwrite=overwrite), **options)


NOISY = MonteCarloSpec(trials=25, seed=11, sensing_error=ErrorModel(0.01), curl_error=ErrorModel(0.01),
                       push_error=ErrorModel(0.005), radial_error=ErrorModel(0.02), damping_error=ErrorModel(0.02),
                       timing_jitter=ErrorModel(0.05, "bounded"))


@pytest.mark.parametrize("example, first", [
    pytest.param("rectangle_in_slot", 0, marks=pytest.mark.slow),
    pytest.param("rectangle_in_slot", 13, marks=pytest.mark.slow),
    pytest.param("asymmetric_pair", 0, marks=pytest.mark.slow),
    pytest.param("asymmetric_pair", 13, marks=pytest.mark.slow),
    ("asymmetric_pair", 22)])  # make check: a block of the last 3 trials, of the two-push plan
def test_batch_engine_equals_per_trial_engine(example, first):
    """25 trials per example (50 in all, in blocks of 13 and 12) with every source of variation on.

    make check runs a block of 3 of them (trials 22-24 of the asymmetric pair).

    Without the contact model, so that both engines run every trial in closed form or exactly; the
    trials that reach the contact engine are compared below.
    """
    problem = load_example(example).to_problem().with_changes(contact=None)
    plan = plan_assembly(problem)
    trials = draw_trials(problem, plan, NOISY, first, min(first + 13, 25))
    batch = run_batch(problem, plan, trials)
    for row in range(len(trials)):
        ref = execute(trial_problem(problem, trials, row), trial_plan(plan, problem, trials, row))
        for role in ("inserting", "inserted"):
            np.testing.assert_allclose(batch.final_poses[role][row], ref.final_poses[role].as_array(), atol=1e-9,
                                       rtol=0)
        assert batch.success[row] == ref.success
        assert batch.violated[row] == bool(ref.violations)
        assert batch.overlapped[row] == (ref.overlap is not None)


@pytest.mark.parametrize("example, push_error, trials", [pytest.param("figure1", 0.02, 2, marks=pytest.mark.slow),
                                                         ("rectangle_in_slot", 0.1, 40)])
def test_batch_engine_hands_contact_trials_to_the_contact_engine_and_agrees(example, push_error, trials):
    """Trials that come near P2 are finished by the hybrid engine from the batch engine's state.

    figure1 is a flush fit: every trial seats, so every trial is handed over. On the slot with clearance
    a push-gain error of 10 % brings some trials into contact and leaves others free.
    """
    sc = load_example(example)
    problem = sc.to_problem()
    plan = plan_assembly(problem, sc.planner_settings())
    spec = MonteCarloSpec(trials=trials, seed=3, push_error=ErrorModel(push_error))
    drawn = draw_trials(problem, plan, spec, 0, trials)
    batch = run_batch(problem, plan, drawn)
    assert batch.contact.any()
    if example == "figure1":
        assert batch.contact.all() and batch.success.all()
    else:
        assert not batch.contact.all()
    # the batch engine hands a trial over a few slops before contact (studies/montecarlo/handover.py), the
    # per-trial run at the handover margin: the contact engine starts on another step grid, and the final
    # poses agree to a hundredth of the tolerance (measured: 1.4e-6 against 1e-3)
    agree = 0.01 * min(problem.tolerance.position, problem.tolerance.orientation)
    for row in np.flatnonzero(batch.contact)[:2]:
        ref = execute(trial_problem(problem, drawn, row), trial_plan(plan, problem, drawn, row))
        for role in ("inserting", "inserted"):
            np.testing.assert_allclose(batch.final_poses[role][row], ref.final_poses[role].as_array(), atol=agree,
                                       rtol=0)
        assert batch.success[row] == ref.success
        assert batch.pair_names()[row] == ref.contact.pair
        # the handed trial enters the contact engine at a closed-form sample, the per-trial run at its
        # distance event: the deepest contact agrees to a hundredth of the slop
        assert batch.penetration[row] == pytest.approx(ref.contact.max_penetration, abs=0.01 * contact_slop(problem))


def test_batch_engine_takes_straddling_trials_to_the_exact_engine():
    # the active-phase example with the push tau left at 1: the part straddles while pushed
    from fieldassembly.assembly.planning import PlannerSettings
    from tests.test_planning import close_to_line_problem

    problem = close_to_line_problem()
    plan = plan_assembly(problem, PlannerSettings(adjust=False))
    spec = MonteCarloSpec(trials=3, seed=2, initial_positions="nominal")
    trials = draw_trials(problem, plan, spec, 0, 3)
    batch = run_batch(problem, plan, trials)
    assert batch.exact.all() and batch.violated.all() and not batch.success.any()
    ref = execute(trial_problem(problem, trials, 0), trial_plan(plan, problem, trials, 0))
    np.testing.assert_allclose(batch.final_poses["inserting"][0], ref.final_poses["inserting"].as_array(), atol=1e-12)


def test_trial_draws_depend_only_on_seed_and_index():
    problem = load_example("rectangle_in_slot").to_problem()
    plan = plan_assembly(problem)
    block = draw_trials(problem, plan, NOISY, 0, 10)
    alone = draw_trials(problem, plan, NOISY, 7, 8)
    np.testing.assert_array_equal(block.centroid["inserting"][7], alone.centroid["inserting"][0])
    np.testing.assert_array_equal(block.gain_curl[7], alone.gain_curl[0])
    np.testing.assert_array_equal(block.durations[7], alone.durations[0])
    other = draw_trials(problem, plan, MonteCarloSpec(seed=12), 7, 8)
    assert not np.array_equal(other.centroid["inserting"], alone.centroid["inserting"])


def test_uniform_initial_positions_cover_the_allowed_region():
    from fieldassembly.assembly.problem import allowed_centroids

    problem = load_example("rectangle_in_slot").to_problem()
    plan = plan_assembly(problem)
    trials = draw_trials(problem, plan, MonteCarloSpec(seed=5), 0, 400)
    part = problem.inserting
    xmin, xmax, ymin, ymax = allowed_centroids(part, problem.inserting_pose.theta,
                                               problem.workspace.half_bounds("left"))
    c = trials.centroid["inserting"]
    assert c[:, 0].min() >= xmin and c[:, 0].max() <= xmax and c[:, 1].min() >= ymin and c[:, 1].max() <= ymax
    # uniform: the mean is near the box centre (4 sigma of the mean of a uniform on the box)
    assert abs(c[:, 0].mean() - (xmin + xmax) / 2) < 4 * (xmax - xmin) / np.sqrt(12 * 400)


def test_wilson_interval_reference_values():
    # reference: Wilson (1927) score interval, z = 1.96: 8/10 -> [0.4902, 0.9433]; 0/20 -> [0, 0.1611]
    lo, hi = wilson_interval(8, 10)
    assert lo == pytest.approx(0.4902, abs=1e-4) and hi == pytest.approx(0.9433, abs=1e-4)
    lo, hi = wilson_interval(0, 20)
    assert lo == 0.0 and hi == pytest.approx(0.1611, abs=1e-4)


@pytest.mark.slow
def test_run_writes_summary_store_and_histograms(tmp_path):
    sc = load_example("rectangle_in_slot").model_copy(update={"feedback": None})   # open loop (the derivation's)
    spec = MonteCarloSpec(trials=300, seed=1, chunk_size=100, sensing_error=ErrorModel(0.0004))
    outcome = _mc(sc, spec, tmp_path / "mc")
    s = outcome.to_dict()
    assert s["trials"] == 300 and sum(s["failures"].values()) + s["successes"] == 300
    # hand derivation: each part ends turned by minus its sensing error e (the turn is planned from the
    # sensed angle), so P1's angle relative to P2 is off by e1 - e2, and P1, placed where the assembly
    # puts it relative to P2's sensed pose, is off relative to P2 by the chord 2 L sin(|e2| / 2), L the
    # distance of the assembled centroids; the success rate is the chance that both are within 1e-3
    problem = sc.to_problem()
    targets = problem.target_poses()
    lever = np.hypot(*(problem.inserting.centroid_world(targets["inserting"])
                       - problem.inserted.centroid_world(targets["inserted"])))
    e = np.random.default_rng(0).normal(0.0, 0.0004, size=(2, 200_000))
    predicted = float(np.mean((np.abs(e[0] - e[1]) <= 1e-3) & (2 * lever * np.sin(np.abs(e[1]) / 2) <= 1e-3)))
    # within 4 binomial standard deviations of 300 trials (the settle residuals, 1e-4, are left out)
    assert abs(s["success_rate"] - predicted) <= 4 * np.sqrt(predicted * (1 - predicted) / 300)
    assert s["wilson_95"][0] < s["success_rate"] < s["wilson_95"][1]
    assert {p.name for p in outcome.files} == {"results.sqlite", "summary.json", "histograms.png"}
    import pandas as pd

    df = pd.read_sql("SELECT * FROM trials WHERE point = 0", sqlite3.connect(tmp_path / "mc" / "results.sqlite"))
    assert len(df) == 300 and df["trial"].is_unique
    assert int(df["success"].sum()) == s["successes"]
    with pytest.raises(OutputError, match="earlier outputs of 'fieldassembly montecarlo'; add --resume"):
        _mc(sc, spec, tmp_path / "mc")
    with pytest.raises(StoreError, match=r"other settings \(spec.seed differ\)"):
        _mc(sc, replace(spec, seed=2), tmp_path / "mc", resume=True)
    with pytest.raises(StoreError, match=r"spec.chunk_size differ"):
        _mc(sc, replace(spec, chunk_size=128), tmp_path / "mc", resume=True)


def _table(path):
    con = sqlite3.connect(path)
    rows = con.execute(f"SELECT point, trial, {', '.join(TRIAL_COLUMNS)} FROM trials ORDER BY point, trial").fetchall()
    con.close()
    return rows


@pytest.mark.slow
def test_killed_run_resumes_to_the_uninterrupted_result(tmp_path):
    scenario_args = [str(contact_free_example(tmp_path, "asymmetric_pair")), "--seed", "4", "--chunk-size", "50"]
    full = tmp_path / "full"
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    cmd = [sys.executable, "-m", "fieldassembly.app.cli", "montecarlo", *scenario_args]
    subprocess.run([*cmd, "--trials", "1500", "--out", str(full)], check=True, env=env, capture_output=True)
    killed = tmp_path / "killed"
    proc = subprocess.Popen([*cmd, "--trials", "1500", "--out", str(killed)], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    db = killed / "results.sqlite"
    deadline = time.time() + 120
    chunks = 0
    while time.time() < deadline and proc.poll() is None:
        if db.exists():
            try:
                chunks = sqlite3.connect(db, timeout=0.1).execute("SELECT COUNT(*) FROM chunks").fetchone()[0]
            except sqlite3.Error:
                chunks = 0
            if chunks >= 5:
                break
        time.sleep(0.02)
    assert proc.poll() is None, "the run finished before it could be killed"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    partial = sqlite3.connect(db).execute("SELECT COUNT(*) FROM trials").fetchone()[0]
    assert 0 < partial < 1500
    subprocess.run([*cmd, "--trials", "1500", "--out", str(killed), "--resume"], check=True, env=env,
                   capture_output=True)
    assert _table(killed / "results.sqlite") == _table(full / "results.sqlite")


@pytest.mark.slow
def test_closed_loop_trials_are_the_same_on_one_and_two_workers(tmp_path):
    # issue 18, acceptance 4: the default example runs closed loop, each trial's sensings from its own generator
    sc = load_example("rectangle_in_slot")
    assert sc.feedback is not None
    spec = MonteCarloSpec(trials=120, seed=3, chunk_size=30, sensing_error=ErrorModel(0.0002),
                          radial_error=ErrorModel(0.05), curl_error=ErrorModel(0.05), push_error=ErrorModel(0.05))
    _mc(sc, spec, tmp_path / "one", figures=False, viewers=False)
    _mc(sc, spec, tmp_path / "two", workers=2, figures=False, viewers=False)
    one = _table(tmp_path / "one" / "results.sqlite")
    assert one == _table(tmp_path / "two" / "results.sqlite")
    assert len(one) == 120


@pytest.mark.slow
def test_dask_backend_equals_local_even_after_a_killed_worker(tmp_path):
    from dask.distributed import Client, LocalCluster

    sc = load_example("rectangle_in_slot")
    spec = MonteCarloSpec(trials=600, seed=9, chunk_size=50, sensing_error=ErrorModel(0.0004),
                          push_error=ErrorModel(0.0001))
    _mc(sc, spec, tmp_path / "local", figures=False)
    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None)
    try:
        _mc(sc, spec, tmp_path / "dask", backend="dask", scheduler=cluster.scheduler_address, figures=False)
        assert _table(tmp_path / "dask" / "results.sqlite") == _table(tmp_path / "local" / "results.sqlite")
        client = Client(cluster)
        pids = list(client.run(os.getpid).values())
        killed = []

        def kill_one(point, n):
            if not killed:
                os.kill(pids[0], signal.SIGKILL)
                killed.append(pids[0])

        _mc(sc, spec, tmp_path / "dask_killed", backend="dask", scheduler=cluster.scheduler_address,
            on_chunk=kill_one, figures=False)
        client.close()
        assert killed
        assert _table(tmp_path / "dask_killed" / "results.sqlite") == _table(tmp_path / "local" / "results.sqlite")
    finally:
        cluster.close()


def test_sweep_writes_map_and_table(tmp_path):
    # open loop: the initial sensing error then shows in the success rate (the closed loop corrects it)
    sc = load_example("rectangle_in_slot").model_copy(update={"feedback": None})
    spec = MonteCarloSpec(trials=40, seed=3, chunk_size=40)
    grids = [parse_grid("damping=0.3:0.6:2"), parse_grid("sensing_sigma=0,0.002")]
    outcome = run_sweep(prepare_sweep(sc, grids, tmp_path / "sw", spec))
    rows = outcome.points
    assert len(rows) == 4
    assert {r["damping"] for r in rows} == {0.3, 0.6}
    exact = [r for r in rows if r["sensing_sigma"] == 0]
    assert all(r["success_rate"] == 1.0 for r in exact)
    noisy = [r for r in rows if r["sensing_sigma"] > 0]
    assert all(r["success_rate"] < 1.0 for r in noisy)  # 2e-3 rad sensing error vs 1e-3 tolerance
    assert {p.name for p in outcome.files} == {"results.sqlite", "sweep.csv", "sweep.json", "robustness_map.png"}


@pytest.mark.parametrize("text, words", [("speed=1:2:3", "NAME=START:STOP:COUNT"),
                                         ("damping=0:1:3", "expected values in (0, inf]"),
                                         ("damping=0.1:1:1e10", "COUNT must be a whole number"),
                                         ("damping=0.1:1:5000", "COUNT must be a whole number in [1, 1000]"),
                                         ("push_error=0:0.9:3", "expected values in [0, 0.5]"),
                                         ("damping=1:2", "START:STOP:COUNT"),
                                         ("damping=a:b:c", "comma list of numbers")])
def test_bad_grid(text, words):
    with pytest.raises(MonteCarloError) as info:
        parse_grid(text)
    assert words in str(info.value)


@pytest.mark.slow
def test_guaranteed_starts_all_succeed(tmp_path):
    # the default example has an uncertainty section whose guarantee holds (gross assembly);
    # its disk (r 5e-4, phi 5e-4, eps 2e-5) fits the tolerance: the one judge counts these runs as successes.
    # Bounded sensing errors of 4e-5 turn P2 by up to twice eps, which puts about half of the final
    # pushes outside the cone (the push direction seen from P2 is off by P2's angle error).
    sc = load_example("rectangle_in_slot")
    spec = MonteCarloSpec(trials=1000, seed=21, chunk_size=500, sensing_error=ErrorModel(4e-5, "bounded"))
    g = _mc(sc, spec, tmp_path / "g", figures=False, viewers=False).guarantee
    assert g["applies"]
    assert 200 < g["inside"] < 800
    assert g["inside_succeeded"] == g["inside"] and g["counterexamples"] == []


def test_trials_with_errors_the_guarantee_does_not_model_are_counted_apart(tmp_path):
    # issue 20: the guarantee models the start of the final push and its direction; a push 2 % off its gain misses
    # the default example's free-space target open loop, and such a trial inside the disk is no counterexample
    from fieldassembly.io.scenario import load_scenario

    sc = load_scenario(contact_free_example(tmp_path, "rectangle_in_slot"))
    assert sc.uncertainty is not None and sc.feedback is None
    spec = MonteCarloSpec(trials=200, seed=21, chunk_size=100, sensing_error=ErrorModel(4e-5, "bounded"),
                          push_error=ErrorModel(0.02))
    g = _mc(sc, spec, tmp_path / "apart", figures=False, viewers=False).guarantee
    assert g["applies"]
    assert g["inside"] == 0 and g["counterexamples"] == []
    assert g["inside_unmodelled"] > 40                     # about half start inside the disk (see above)
    assert g["inside_unmodelled_succeeded"] < g["inside_unmodelled"]   # they fail, and are counted apart


def test_a_store_without_todays_columns_is_refused_on_resume(tmp_path):
    sc = load_example("rectangle_in_slot")
    spec = MonteCarloSpec(trials=20, seed=1, chunk_size=10)
    _mc(sc, spec, tmp_path / "m", figures=False, viewers=False)
    con = sqlite3.connect(tmp_path / "m" / "results.sqlite")
    con.execute("ALTER TABLE trials DROP COLUMN push_jitter")    # as an earlier version wrote it
    con.execute("DELETE FROM chunks WHERE chunk = 1")
    con.commit()
    con.close()
    with pytest.raises(StoreError, match="no push_jitter column .written by an earlier version"):
        _mc(sc, spec, tmp_path / "m", resume=True, figures=False, viewers=False)


def test_counterexample_file_reproduces_a_trial(tmp_path):
    import yaml

    from fieldassembly.app.jobs.montecarlo import counterexample_yaml
    from fieldassembly.io.scenario import parse_scenario

    sc = load_example("rectangle_in_slot")
    _mc(sc, MonteCarloSpec(trials=5, seed=1, chunk_size=5), tmp_path / "c", figures=False)
    store = ResultStore(tmp_path / "c" / "results.sqlite",
                        run_settings(sc.echo(), MonteCarloSpec(trials=5, seed=1, chunk_size=5)), resume=True)
    data = store.read(0)
    store.close()
    again = parse_scenario(yaml.safe_load(counterexample_yaml(sc, data, 3)))
    problem = again.to_problem()
    start = problem.inserting.centroid_world(problem.inserting_pose)
    np.testing.assert_allclose(start, [data["start_x1"][3], data["start_y1"][3]], atol=1e-12)
    assert problem.inserting_sensed_theta == data["sensed_theta1"][3]


def _from_stage(problem, plan, index):
    """The problem started at stage ``index``'s planned start, and the plan from that stage on."""
    start = plan.stages[index - 1].predicted_end
    return (problem.with_changes(inserting_pose=start["inserting"], inserted_pose=start["inserted"]),
            replace(plan, stages=plan.stages[index:]))


def test_an_actuator_array_realizes_a_uniform_push_exactly():
    # hand derivation: a uniform push sampled at the cell centres is the same uniform push, and the
    # arrays are anchored on the dividing line (no cell straddles it), so the confined push is unchanged
    base = load_example("rectangle_pair").to_problem().with_changes(contact=None)
    problem, plan = _from_stage(base, plan_assembly(base), 2)
    assert [s.name for s in plan.stages] == ["horizontal push"]
    trials = draw_trials(problem, plan, MonteCarloSpec(trials=1, seed=0, initial_positions="nominal"), 0, 1)
    ideal = run_batch(problem, plan, trials, force_exact=True)
    for pitch in (0.5, 0.3):
        array = run_batch(problem, plan, trials, actuator_pitch=pitch)
        for role in ("inserting", "inserted"):
            np.testing.assert_allclose(array.final_poses[role], ideal.final_poses[role], atol=1e-12, rtol=0)


@pytest.mark.slow
def test_actuator_array_trials_equal_an_independently_built_array_plan():
    """Rotation and push on 0.5 arrays: the batch against the per-trial engine on arrays built here.

    Each half plane's array covers its half of the workspace in whole cells anchored on the dividing
    line (``actuated_plan``'s documented layout), and computes its resultants by clipping the part by
    every cell (``method="clip"``, the cross-check of the default edge integrals). The curl is not
    uniform, so the arrays change the outcome: by more than the assembly's tolerance at this pitch.
    """
    from fieldassembly.assembly.planning.kinds import ActuatedKind

    base = load_example("rectangle_pair").to_problem().with_changes(contact=None)
    problem, plan = _from_stage(base, plan_assembly(base), 1)
    trials = draw_trials(problem, plan, MonteCarloSpec(trials=1, seed=0, initial_positions="nominal"), 0, 1)
    pitch = 0.5
    arrays = run_batch(problem, plan, trials, actuator_pitch=pitch)
    ideal = run_batch(problem, plan, trials)
    assert arrays.exact.all() and not ideal.exact.any()
    ws = problem.workspace
    nx, ny = math.ceil(ws.width / 2 / pitch), math.ceil(ws.height / 2 / pitch)
    extent = {"left": (-nx * pitch, 0.0, -ny * pitch, ny * pitch), "right": (0.0, nx * pitch, -ny * pitch, ny * pitch)}
    nominal = trial_plan(plan, problem, trials, 0)
    clipped = replace(nominal, stages=tuple(
        stage.with_fields({side: ActuatedKind(f, pitch, extent[str(side)], method="clip")
                           for side, f in stage.fields.items()})
        for stage in nominal.stages))
    ref = execute(trial_problem(problem, trials, 0), clipped)
    for role in ("inserting", "inserted"):
        # the two resultants (edge integrals, clipping by every cell) are both exact to rounding, but the exact
        # engine restarts at every cell edge a vertex crosses (hundreds of times here), each restart with its own
        # step sequence at rtol 1e-11: the runs agree to 1.0e-9 (measured), so 5e-9 bounds them
        np.testing.assert_allclose(arrays.final_poses[role][0], ref.final_poses[role].as_array(), atol=5e-9, rtol=0)
    moved = np.hypot(*(arrays.final_poses["inserting"][0, :2] - ideal.final_poses["inserting"][0, :2]))
    assert moved > problem.tolerance.position




def test_a_run_with_fewer_chunks_than_workers_gives_every_worker_trials():
    # issue 19: 30 trials in one chunk of 500 on two workers used to leave one idle
    from fieldassembly.studies.montecarlo.runner import _Task, split_tasks

    one = [_Task(0, 0, 0, 30, b"")]
    pieces = split_tasks(one, 2)
    assert [(t.start, t.stop, t.span, t.pieces) for t in pieces] == [(0, 15, (0, 30), 2), (15, 30, (0, 30), 2)]
    three = [_Task(0, c, a, b, b"") for c, a, b in ((0, 0, 10), (1, 10, 20), (2, 20, 23))]
    cut = split_tasks(three, 8)     # ceil(8 / 3) = 3 pieces a chunk, at most one trial each
    assert [(t.chunk, t.start, t.stop) for t in cut][:4] == [(0, 0, 3), (0, 3, 6), (0, 6, 10), (1, 10, 13)]
    assert sum(t.stop - t.start for t in cut) == 23 and all(t.pieces == 3 for t in cut)
    assert split_tasks(three, 3) == three and split_tasks(three, 1) == three


@pytest.mark.slow
def test_a_chunk_cut_for_two_workers_stores_the_trials_of_one_worker(tmp_path):
    sc = load_example("rectangle_in_slot")
    spec = MonteCarloSpec(trials=30, seed=5, chunk_size=500, sensing_error=ErrorModel(0.0002),
                          push_error=ErrorModel(0.05), curl_error=ErrorModel(0.05))
    _mc(sc, spec, tmp_path / "one", figures=False, viewers=False)
    _mc(sc, spec, tmp_path / "two", workers=2, figures=False, viewers=False)
    assert _table(tmp_path / "two" / "results.sqlite") == _table(tmp_path / "one" / "results.sqlite")
    chunks = sqlite3.connect(tmp_path / "two" / "results.sqlite").execute("SELECT COUNT(*) FROM chunks").fetchone()[0]
    assert chunks == 1
