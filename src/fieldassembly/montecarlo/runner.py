"""Monte Carlo runs and parameter sweeps: chunked, streamed to the store, resumable, distributable.

A run is split into chunks of consecutive trial indices. Workers compute chunks (they only read the
scenario); the coordinating process writes each finished chunk to the :class:`ResultStore` in one
transaction. Since every trial's draws depend only on ``(seed, trial)``, the results do not depend
on the chunking, the backend or the number of workers, and a resumed run equals an uninterrupted
one.

Backends: ``local`` (in-process for one worker, else a pool of local processes) and ``dask``
(a ``dask.distributed`` cluster at ``scheduler``, or a local one when no address is given). With
Dask, chunks are submitted with retries, and a worker lost mid-chunk has its chunks rerun
elsewhere; the store's chunk table makes a chunk computed twice count once.
"""

from __future__ import annotations

import contextlib
import hashlib
import itertools
import json
import math
import os
import signal
import time
from dataclasses import asdict, dataclass, replace
from functools import lru_cache
from multiprocessing import get_context
from pathlib import Path
from typing import Callable

import numpy as np

from fieldassembly.errors import ScenarioError
from fieldassembly.execution import FAILURE_CAUSES
from fieldassembly.montecarlo.batch import centroids_of, run_batch, seen_from_target
from fieldassembly.montecarlo.sampling import ROLES, ErrorModel, MonteCarloSpec, draw_trials
from fieldassembly.montecarlo.store import ResultStore
from fieldassembly.outputs import OutputClaim, claim_output_directory, record_outputs, write_json_atomic
from fieldassembly.planning import plan_assembly
from fieldassembly.planning import wrap_angle as wrap_angle_scalar

__all__ = ["compute_chunk", "prepare_montecarlo", "run_montecarlo", "prepare_sweep", "run_sweep", "parse_grid",
           "wilson_interval", "summarize", "stored_trials", "MonteCarloJob", "MonteCarloOutcome", "spec_to_dict", "spec_from_dict",
           "BACKENDS", "MAX_GRID_POINTS", "MAX_GRID_AXIS"]

BACKENDS = ("local", "dask")
MAX_GRID_POINTS = 10_000
"""Most points of one sweep (the product of its grids)."""
MAX_GRID_AXIS = 1000
"""Most values along one grid axis."""
STORE = "results.sqlite"
STORE_FILES = (STORE, STORE + "-journal")


def wilson_interval(successes: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """Wilson score interval for a binomial proportion (95% by default)."""
    if n == 0:
        return (0.0, 1.0)
    p = successes / n
    denom = 1.0 + z * z / n
    center = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return (max(0.0, center - half), min(1.0, center + half))


def spec_to_dict(spec: MonteCarloSpec) -> dict:
    return asdict(spec)


def spec_from_dict(data: dict) -> MonteCarloSpec:
    data = dict(data)
    for key, value in list(data.items()):
        if isinstance(value, dict):
            data[key] = ErrorModel(**value)
    return MonteCarloSpec(**data)


def _payload(scenario_data: dict, spec: MonteCarloSpec, overrides: dict) -> str:
    return json.dumps({"scenario": scenario_data, "spec": spec_to_dict(spec), "overrides": overrides},
                      sort_keys=True)


@lru_cache(maxsize=16)
def _context(payload: str):
    from fieldassembly.scenario import parse_scenario

    data = json.loads(payload)
    scenario_data = dict(data["scenario"])
    spec = spec_from_dict(data["spec"])
    for name, value in data["overrides"].items():
        if name == "damping":
            scenario_data["damping"] = float(value)
        else:
            spec = spec.with_value(name, float(value))
    scenario = parse_scenario(scenario_data)
    problem = scenario.to_problem()
    plan = plan_assembly(problem, scenario.planner_settings())
    goal = None
    if scenario.uncertainty is not None:
        goal = scenario.uncertainty_report(problem, plan).cspace.goal_region
    return problem, plan, spec, goal


def compute_chunk(payload: str, start: int, stop: int) -> dict:
    """Simulate trials ``start .. stop-1`` of a run; returns plain arrays for the store."""
    problem, plan, spec, goal = _context(payload)
    trials = draw_trials(problem, plan, spec, start, stop)
    res = run_batch(problem, plan, trials, actuator_pitch=spec.actuator_pitch, goal=goal)
    f1, f2 = res.final_poses["inserting"], res.final_poses["inserted"]
    starts = {r: np.column_stack([trials.centroid[r], trials.theta[r]]) for r in ROLES}
    return {
        "trial": res.index,
        "success": res.success.astype(float),
        "cause": np.array([c or "" for c in res.failure_names()], dtype=object),
        "position_error": res.errors["position"],
        "orientation_error": res.errors["orientation"],
        "inserted_position_error": res.errors["inserted_position"],
        "inserted_orientation_error": res.errors["inserted_orientation"],
        "violated": res.violated.astype(float),
        "overlapped": res.overlapped.astype(float),
        "overlap_area": res.overlap_area,
        "exact": res.exact.astype(float),
        "final_x1": f1[:, 0], "final_y1": f1[:, 1], "final_theta1": f1[:, 2],
        "final_x2": f2[:, 0], "final_y2": f2[:, 1], "final_theta2": f2[:, 2],
        "push_x1": res.push_start[:, 0], "push_y1": res.push_start[:, 1], "push_theta1": res.push_start[:, 2],
        "start_x1": starts["inserting"][:, 0], "start_y1": starts["inserting"][:, 1],
        "start_theta1": starts["inserting"][:, 2],
        "start_x2": starts["inserted"][:, 0], "start_y2": starts["inserted"][:, 1],
        "start_theta2": starts["inserted"][:, 2],
        "sensed_theta1": trials.sensed["inserting"], "sensed_theta2": trials.sensed["inserted"],
        "gain_radial": trials.gain_radial, "gain_curl": trials.gain_curl, "gain_push": trials.gain_push,
        "damping": trials.damping,
        "goal_first": res.goal_first.astype(float),
    }


@dataclass(frozen=True)
class _Task:
    point: int
    chunk: int
    start: int
    stop: int
    payload: str


def _ignore_sigint() -> None:
    """Worker initializer: Ctrl-C is the coordinator's to handle (it terminates the workers)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _compute_task(task: "_Task") -> tuple["_Task", dict]:
    return task, compute_chunk(task.payload, task.start, task.stop)


def _run_tasks(tasks: list[_Task], store: ResultStore, backend: str, workers: int, scheduler: str | None,
               on_chunk: Callable[[int, int], None] | None, retries: int = 3) -> None:
    """Compute tasks on the chosen backend; write each finished chunk as it arrives.

    On KeyboardInterrupt (Ctrl-C, or SIGTERM turned into it by the command line) the pending chunks
    are cancelled and the workers stopped at once — a local pool is terminated, Dask futures are
    cancelled — while every chunk already written stays in the store for ``--resume``.
    """
    def done(task: _Task, rows: dict) -> None:
        store.write_chunk(task.point, task.chunk, task.start, task.stop, rows)
        if on_chunk is not None:
            on_chunk(task.point, task.stop - task.start)

    if backend not in BACKENDS:
        raise ScenarioError(f"--backend: expected one of {', '.join(BACKENDS)}, got {backend!r}")
    if not tasks:
        return
    if backend == "local":
        if workers <= 1:
            for task in tasks:
                done(task, compute_chunk(task.payload, task.start, task.stop))
            return
        pool = get_context("spawn").Pool(processes=workers, initializer=_ignore_sigint)
        try:
            # results stream back one chunk at a time: a run of 10^6 trials never holds them all
            for task, rows in pool.imap_unordered(_compute_task, tasks):
                done(task, rows)
            pool.close()
        except BaseException:
            pool.terminate()
            raise
        finally:
            pool.join()
        return
    from dask.distributed import Client, LocalCluster, as_completed as dask_completed

    cluster = None
    if scheduler is None:
        cluster = LocalCluster(n_workers=max(1, workers), threads_per_worker=1, processes=True,
                               dashboard_address=None)
        client = Client(cluster)
    else:
        client = Client(scheduler)
    futures = {}
    try:
        for t in tasks:
            fut = client.submit(compute_chunk, t.payload, t.start, t.stop, retries=retries, pure=False,
                                key=f"fieldassembly-chunk-{t.point}-{t.chunk}-"
                                    f"{hashlib.sha1(t.payload.encode()).hexdigest()[:12]}")
            futures[fut.key] = (fut, t)
        for fut in dask_completed([f for f, _ in futures.values()]):
            _, task = futures.pop(fut.key)
            done(task, fut.result())
            fut.release()
    except BaseException:
        with contextlib.suppress(Exception):
            client.cancel([f for f, _ in futures.values()], force=True)
        raise
    finally:
        with contextlib.suppress(Exception):
            client.close(timeout=2)
        if cluster is not None:
            with contextlib.suppress(Exception):
                cluster.close(timeout=2)


SUMMARY_COLUMNS = ("success", "cause", "position_error", "orientation_error", "exact")
GUARANTEE_COLUMNS = ("success", "push_x1", "push_y1", "push_theta1", "final_x2", "final_y2", "final_theta2",
                     "goal_first")


def summarize(store: ResultStore, point: int = 0) -> dict:
    """Success rate with its Wilson 95% interval and the failure breakdown, from the store."""
    data = store.read(point, SUMMARY_COLUMNS)
    n = len(data["trial"])
    successes = int(np.sum(data["success"] > 0.5))
    causes = {name: int(np.sum(data["cause"] == name)) for name in FAILURE_CAUSES}
    lo, hi = wilson_interval(successes, n)
    pos, ori = data["position_error"], data["orientation_error"]
    return {
        "trials": n,
        "successes": successes,
        "success_rate": successes / n if n else 0.0,
        "wilson_95": [lo, hi],
        "failures": causes,
        "exact_fallback_trials": int(np.sum(data["exact"] > 0.5)),
        "position_error": _stats(pos),
        "orientation_error": _stats(ori),
    }


def _stats(values: np.ndarray) -> dict:
    if len(values) == 0:
        return {}
    return {"median": float(np.median(values)), "p95": float(np.percentile(values, 95)),
            "max": float(np.max(values))}


@dataclass(frozen=True)
class MonteCarloOutcome:
    """A finished run: where its store is, its summary, and the files written."""

    store_path: Path
    summary: dict
    files: tuple[Path, ...]


def run_settings(scenario_data: dict, spec: MonteCarloSpec, grid: list | None = None) -> dict:
    """Everything that decides a run's trials and their chunking; a resumed run must match it exactly."""
    from fieldassembly import __version__

    return json.loads(json.dumps({"scenario": scenario_data, "spec": spec_to_dict(spec), "grid": grid,
                                  "version": __version__}, sort_keys=True))


def plan_chunks(trials: int, chunk_size: int) -> list[tuple[int, int, int]]:
    return [(i, start, min(start + chunk_size, trials)) for i, start in enumerate(range(0, trials, chunk_size))]


@dataclass(frozen=True, eq=False)
class MonteCarloJob:
    """A checked Monte Carlo run or sweep, ready to compute: nothing has been written yet.

    Attributes
    ----------
    scenario : Scenario
    spec : MonteCarloSpec
        With trials, seed and chunk size taken from the store when resuming without them.
    claim : OutputClaim
        The output folder, checked for the command (:mod:`fieldassembly.outputs`).
    resume : bool
    grids : list of (name, values), or None for a single run
    settings : dict
        :func:`run_settings` of the job.
    stored : int
        Trials already in the store (when resuming).
    """

    scenario: object
    spec: MonteCarloSpec
    claim: OutputClaim
    resume: bool
    grids: list | None
    settings: dict
    stored: int

    @property
    def points(self) -> int:
        return 1 if self.grids is None else math.prod(len(v) for _, v in self.grids)

    @property
    def store_path(self) -> Path:
        return self.claim.path / STORE


def _stored_spec(path: Path, spec: MonteCarloSpec, given: dict) -> MonteCarloSpec:
    """Take trials, seed and chunk size from a store when the command line did not give them."""
    stored = ResultStore.read_settings(path)["spec"]
    keep = {k: stored[k] for k in ("trials", "seed", "chunk_size") if given.get(k) is None and k in stored}
    return replace(spec, **keep)


def stored_trials(path: Path) -> int:
    """Number of trials in a store (every point), read-only."""
    import sqlite3

    con = sqlite3.connect(f"file:{path}?mode=ro", uri=True, timeout=60.0)
    try:
        return int(con.execute("SELECT COUNT(*) FROM trials").fetchone()[0])
    finally:
        con.close()


def _prepare(scenario, out, command: str, grids, spec, trials, seed, chunk_size, resume: bool,
             overwrite: bool) -> MonteCarloJob:
    claim = claim_output_directory(out, command, overwrite=overwrite, resume=resume)
    given = {"trials": trials, "seed": seed, "chunk_size": chunk_size}
    if spec is None:
        spec = scenario.monte_carlo_spec(**given)
    else:
        spec = replace(spec, **{k: v for k, v in given.items() if v is not None})
        given = {k: getattr(spec, k) for k in given}
    store = claim.path / STORE
    stored = 0
    if resume:
        if not store.is_file():
            raise ScenarioError(f"--resume: there is no run to resume at {store}")
        spec = _stored_spec(store, spec, given)
    grid_desc = None if grids is None else [[n, list(map(float, v))] for n, v in grids]
    settings = run_settings(scenario.echo(), spec, grid_desc)
    if resume:
        ResultStore(store, settings, resume=True).close()
        stored = stored_trials(store)
    # plan every distinct problem now, so that a bad value is one line before anything is written
    overrides = [{}] if grids is None else [dict(zip([n for n, _ in grids], values))
                                            for values in itertools.product(*[v for _, v in grids])]
    seen = set()
    for point in overrides:
        key = tuple(sorted(point.items()))
        if key in seen:
            continue
        seen.add(key)
        try:
            _context(_payload(scenario.echo(), spec, {k: float(v) for k, v in point.items()}))
        except Exception as exc:
            where = ", ".join(f"{k}={v:g}" for k, v in point.items())
            if where and isinstance(exc, (ScenarioError, ValueError)):
                raise type(exc)(f"--grid {where}: {exc}") from None
            raise
    return MonteCarloJob(scenario, spec, claim, resume, grids, settings, stored)


def prepare_montecarlo(scenario, out: str | Path, spec: MonteCarloSpec | None = None, trials: int | None = None,
                       seed: int | None = None, chunk_size: int | None = None, resume: bool = False,
                       overwrite: bool = False) -> MonteCarloJob:
    """Check a Monte Carlo run before anything is computed or written.

    Parameters
    ----------
    scenario : Scenario
    out : path
        The output folder: new or empty, or this command's own earlier run with ``resume`` or
        ``overwrite`` (:func:`fieldassembly.outputs.claim_output_directory`).
    spec : MonteCarloSpec, optional
        The run's uncertainty model; by default the scenario's ``monte_carlo`` section.
    trials, seed, chunk_size : int, optional
        Override the spec's. Resuming takes those not given from the store, and refuses
        (:class:`~fieldassembly.errors.StoreError`) a store whose settings differ in anything.
    """
    return _prepare(scenario, out, "montecarlo", None, spec, trials, seed, chunk_size, resume, overwrite)


def _start(job: MonteCarloJob) -> ResultStore:
    """Replace earlier outputs when overwriting, record the store as ours, and open it."""
    if not job.resume:
        for rel in job.claim.previous:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(job.claim.path / rel)
    record_outputs(job.claim, list(STORE_FILES))
    return ResultStore(job.store_path, job.settings, job.resume)


def _check_complete(store: ResultStore, job: MonteCarloJob) -> None:
    for point in range(job.points):
        n = store.count(point)
        if n != job.spec.trials:
            raise ScenarioError(f"{job.store_path}: point {point} holds {n} trials, expected {job.spec.trials}; "
                                "the store is incomplete")


def run_montecarlo(job: MonteCarloJob, workers: int = 1, backend: str = "local", scheduler: str | None = None,
                   on_chunk: Callable[[int, int], None] | None = None, figures: bool = True) -> MonteCarloOutcome:
    """Run ``job.spec.trials`` trials of the scenario's plan into ``OUT/results.sqlite``.

    Also writes ``OUT/summary.json`` (success rate, Wilson 95% interval, failure breakdown) and
    ``OUT/histograms.png`` (final errors). An interrupted run keeps every finished chunk; the same
    command with ``--resume`` continues it.
    """
    if backend not in BACKENDS:
        raise ScenarioError(f"--backend: expected one of {', '.join(BACKENDS)}, got {backend!r}")
    scenario, spec, out = job.scenario, job.spec, job.claim.path
    store = _start(job)
    try:
        payload = _payload(scenario.echo(), spec, {})
        store.set_point(0, {})
        done = store.done_chunks(0)
        tasks = [_Task(0, c, a, b, payload) for c, a, b in plan_chunks(spec.trials, spec.chunk_size) if c not in done]
        started = time.perf_counter()
        _run_tasks(tasks, store, backend, workers, scheduler, on_chunk)
        elapsed = time.perf_counter() - started
        _check_complete(store, job)
        summary = summarize(store, 0)
        summary["seed"] = spec.seed
        summary["computed_this_session"] = int(sum(t.stop - t.start for t in tasks))
        summary["seconds_this_session"] = elapsed
        written = ["summary.json"]
        if scenario.uncertainty is not None:
            summary["guarantee"] = guarantee_check(scenario, store.read(0, GUARANTEE_COLUMNS), job.claim, store)
            written += [str(Path(p).relative_to(out)) for p in summary["guarantee"]["counterexamples"]]
        files = [out / STORE, write_json_atomic(out / "summary.json", summary)]
        if figures:
            from fieldassembly.viz.montecarlo import plot_error_histograms

            files.append(plot_error_histograms(store.read(0, ("success", "position_error", "orientation_error")),
                                               spec, out / "histograms.png",
                                               scenario.tolerance.position, scenario.tolerance.orientation))
            written.append("histograms.png")
        record_outputs(job.claim, list(STORE_FILES) + written)
        return MonteCarloOutcome(out / STORE, summary, tuple(files))
    finally:
        store.close()


def guarantee_check(scenario, data: dict, out: OutputClaim, store: ResultStore | None = None) -> dict:
    """Count the trials that started the final push inside the guaranteed disk, and whether they made it.

    A trial starts inside when, at the start of the final push and seen from P2 (mapped to P2's
    assembled pose), P1's centroid is within r of the nominal start, P1's relative angle within phi,
    and the push direction (off by P2's angle error) within the cone eps. It makes it when P1's
    centroid reaches the goal region before the parts first overlap: the execution has no part-part
    contact, so a flush fit started ahead of nominal reaches the goal and then runs on into P2 where a
    real contact would hold it (as in :func:`fieldassembly.uncertainty.assembly.verify_guarantee_by_simulation`).
    Failures inside are counterexamples, saved as scenario files in ``OUT/counterexamples`` (recorded
    as this command's outputs).
    """
    problem = scenario.to_problem()
    plan = plan_assembly(problem, scenario.planner_settings())
    report = scenario.uncertainty_report(problem, plan)
    x2, y2, th2 = data["final_x2"], data["final_y2"], data["final_theta2"]
    push = np.column_stack([data["push_x1"], data["push_y1"], data["push_theta1"]])
    start = seen_from_target(plan, centroids_of(problem.inserting, push), np.column_stack([x2, y2]), th2,
                             problem.inserted, frames=True)
    wanted_theta = plan.targets["inserting"].theta - plan.targets["inserted"].theta
    rel_theta = np.vectorize(wrap_angle_scalar)(data["push_theta1"] - th2 - wanted_theta)
    # seen from P2, the push direction is off by P2's own angle error: it must lie in the cone
    direction_error = np.vectorize(wrap_angle_scalar)(th2 - plan.targets["inserted"].theta)
    model = report.model
    inside = (np.hypot(*(start - report.start).T) <= model.position_uncertainty) & \
        (np.abs(rel_theta) <= model.orientation_uncertainty) & (np.abs(direction_error) <= model.velocity_uncertainty)
    made_it = data["goal_first"] > 0.5
    bad = np.flatnonzero(inside & ~made_it)
    saved = []
    if report.guaranteed and bad.size:
        from fieldassembly.outputs import write_text_atomic

        rows = store.read(0) if store is not None else data
        names = [f"counterexamples/trial_{int(data['trial'][row])}.yaml" for row in bad[:20]]
        record_outputs(out, list(STORE_FILES) + names)
        for name, row in zip(names, bad[:20]):
            saved.append(str(write_text_atomic(out.path / name, counterexample_yaml(scenario, rows, row))))
    return {
        "applies": bool(report.guaranteed),
        "model": report.to_dict()["model"],
        "margin": report.to_dict()["margin"],
        "inside": int(inside.sum()),
        "inside_succeeded": int((inside & made_it).sum()),
        "inside_within_tolerance": int((inside & (data["success"] > 0.5)).sum()),
        "outside_succeeded": int((~inside & made_it).sum()),
        "counterexamples": saved,
    }


def counterexample_yaml(scenario, data: dict, row: int) -> str:
    """A scenario file that starts from one trial's initial poses and sensed angles."""
    import yaml

    echo = scenario.echo()
    echo["name"] = f"{scenario.name}-trial-{int(data['trial'][row])}"
    echo["description"] = (f"Counterexample: trial {int(data['trial'][row])} started its final push inside the "
                           f"guaranteed disk but missed the goal. Field gains radial {data['gain_radial'][row]:.9g}, "
                           f"curl {data['gain_curl'][row]:.9g}, push {data['gain_push'][row]:.9g}; "
                           f"damping {data['damping'][row]:.9g}.")
    for key, suffix in (("inserting", "1"), ("inserted", "2")):
        part = echo["parts"][key]
        c = np.array([data[f"start_x{suffix}"][row], data[f"start_y{suffix}"][row]])
        theta = float(data[f"start_theta{suffix}"][row])
        built = scenario.build_part(key)
        pose = built.pose_from_centroid(c, theta)
        part["pose"] = [float(pose.x), float(pose.y), float(pose.theta)]
        part["sensed_theta"] = float(data[f"sensed_theta{suffix}"][row])
    echo.pop("monte_carlo", None)
    return yaml.safe_dump(echo, sort_keys=False)


SWEEP_PARAMETERS = ("damping", "sensing_sigma", "radial_error", "curl_error", "push_error", "damping_error",
                    "timing_jitter", "actuator_pitch")


GRID_RANGES = {
    "damping": (0.0, math.inf, False),
    "sensing_sigma": (0.0, math.pi, True),
    "radial_error": (0.0, 0.5, True),
    "curl_error": (0.0, 0.5, True),
    "push_error": (0.0, 0.5, True),
    "damping_error": (0.0, 0.5, True),
    "timing_jitter": (0.0, math.inf, True),
    "actuator_pitch": (0.0, math.inf, True),
}
"""Allowed values of each sweep parameter: (low, high, low included)."""


def parse_grid(text: str) -> tuple[str, np.ndarray]:
    """``NAME=START:STOP:COUNT`` (inclusive, evenly spaced) or ``NAME=v1,v2,...``.

    COUNT is a whole number in [1, :data:`MAX_GRID_AXIS`]; a comma list has at most that many values.
    """
    name, sep, rng = text.partition("=")
    name = name.strip()
    if not sep or name not in SWEEP_PARAMETERS:
        raise ScenarioError(f"--grid: expected NAME=START:STOP:COUNT with NAME one of {', '.join(SWEEP_PARAMETERS)}, "
                            f"got {text[:60]!r}")
    ranged = ":" in rng
    pieces = rng.split(":") if ranged else rng.split(",")
    if ranged and len(pieces) != 3:
        raise ScenarioError(f"--grid {name}: expected START:STOP:COUNT, got {rng[:60]!r}")
    if len(pieces) > MAX_GRID_AXIS:
        raise ScenarioError(f"--grid {name}: at most {MAX_GRID_AXIS} values, got {len(pieces)}")
    try:
        numbers = [float(v) for v in (pieces[:2] if ranged else pieces)]
    except ValueError:
        raise ScenarioError(f"--grid {name}: expected START:STOP:COUNT or a comma list of numbers, "
                            f"got {rng[:60]!r}") from None
    if ranged:
        count = pieces[2].strip()
        if not (count.isdigit() and 1 <= int(count) <= MAX_GRID_AXIS):
            raise ScenarioError(f"--grid {name}: COUNT must be a whole number in [1, {MAX_GRID_AXIS}], "
                                f"got {count[:20]!r}")
        values = np.linspace(numbers[0], numbers[1], int(count))
    else:
        values = np.array(numbers)
    if len(values) == 0 or not np.all(np.isfinite(values)):
        raise ScenarioError(f"--grid {name}: expected finite values, got {rng[:60]!r}")
    low, high, closed = GRID_RANGES[name]
    bad = values[(values < low) | (values > high) | ((values == low) & (not closed))]
    if bad.size:
        bound = f"{'[' if closed else '('}{low:g}, {high:g}]"
        raise ScenarioError(f"--grid {name}: expected values in {bound}, got {bad[0]:g}")
    return name, values


def prepare_sweep(scenario, grids: list[tuple[str, np.ndarray]], out: str | Path, spec: MonteCarloSpec | None = None,
                  trials: int | None = None, seed: int | None = None, chunk_size: int | None = None,
                  resume: bool = False, overwrite: bool = False) -> MonteCarloJob:
    """Check a sweep (grids, output folder, every point's plan) before anything is computed or written."""
    names = [g[0] for g in grids]
    if len(set(names)) != len(names):
        raise ScenarioError(f"--grid: each parameter may appear once, got {', '.join(names)}")
    points = math.prod(len(v) for _, v in grids)
    if points > MAX_GRID_POINTS:
        raise ScenarioError(f"--grid: {points} grid points; a sweep has at most {MAX_GRID_POINTS}")
    return _prepare(scenario, out, "sweep", grids, spec, trials, seed, chunk_size, resume, overwrite)


def run_sweep(job: MonteCarloJob, workers: int = 1, backend: str = "local", scheduler: str | None = None,
              on_chunk: Callable[[int, int], None] | None = None) -> MonteCarloOutcome:
    """Monte Carlo runs over a parameter grid; writes a robustness map and a table.

    Outputs in ``OUT``: ``results.sqlite`` (every trial, keyed by grid point), ``sweep.csv`` and
    ``sweep.json`` (one row per point: parameters, success rate, Wilson interval, failure causes,
    plan feasibility) and ``robustness_map.png``.
    """
    if backend not in BACKENDS:
        raise ScenarioError(f"--backend: expected one of {', '.join(BACKENDS)}, got {backend!r}")
    scenario, spec, grids, out = job.scenario, job.spec, job.grids, job.claim.path
    scenario_data = scenario.echo()
    names = [g[0] for g in grids]
    store = _start(job)
    try:
        points = list(itertools.product(*[v for _, v in grids]))
        tasks = []
        for p_index, values in enumerate(points):
            overrides = {n: float(v) for n, v in zip(names, values)}
            store.set_point(p_index, overrides)
            payload = _payload(scenario_data, spec, overrides)
            done = store.done_chunks(p_index)
            tasks += [_Task(p_index, c, a, b, payload) for c, a, b in plan_chunks(spec.trials, spec.chunk_size)
                      if c not in done]
        _run_tasks(tasks, store, backend, workers, scheduler, on_chunk)
        _check_complete(store, job)
        rows = []
        for p_index, values in enumerate(points):
            overrides = {n: float(v) for n, v in zip(names, values)}
            summary = summarize(store, p_index)
            plan = _context(_payload(scenario_data, spec, overrides))[1]
            rows.append({**overrides, "trials": summary["trials"], "success_rate": summary["success_rate"],
                         "wilson_lo": summary["wilson_95"][0], "wilson_hi": summary["wilson_95"][1],
                         "plan_feasible": plan.feasible, **{f"fail_{k.replace(' ', '_').replace('-', '_')}": v
                                                            for k, v in summary["failures"].items()}})
        header = list(rows[0])
        csv = "\n".join([",".join(header)] + [",".join(str(r[h]) for h in header) for r in rows]) + "\n"
        from fieldassembly.outputs import write_text_atomic
        from fieldassembly.viz.montecarlo import plot_robustness_map

        grid_desc = [[n, list(map(float, v))] for n, v in grids]
        files = [out / STORE, write_text_atomic(out / "sweep.csv", csv),
                 write_json_atomic(out / "sweep.json", {"grid": grid_desc, "points": rows, "seed": spec.seed,
                                                         "trials_per_point": spec.trials})]
        rates = np.array([r["success_rate"] for r in rows])
        files.append(plot_robustness_map([(n, v) for n, v in grids], rates, out / "robustness_map.png",
                                         f"{scenario.name}: success rate, {spec.trials} trials per point"))
        record_outputs(job.claim, list(STORE_FILES) + ["sweep.csv", "sweep.json", "robustness_map.png"])
        return MonteCarloOutcome(out / STORE, {"points": rows}, tuple(files))
    finally:
        store.close()
