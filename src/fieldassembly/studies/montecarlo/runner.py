"""Monte Carlo runs and parameter sweeps: chunked, streamed to the store, resumable, distributable.

Conventions: ``docs/conventions.md``. A run is split into chunks of consecutive trial indices.
Workers compute chunks (:func:`compute_chunk`) from a :class:`RunContext` — the problem, planner
settings, uncertainty model and goal region, all plain picklable values; the coordinating process
writes each finished chunk to the :class:`~fieldassembly.studies.montecarlo.store.ResultStore` in one
transaction. Since every trial's draws depend only on ``(seed, trial)``, the results do not depend
on the chunking, the backend or the number of workers, and a resumed run equals an uninterrupted
one.

Backends: ``local`` (in-process for one worker, else a pool of local processes) and ``dask``
(a ``dask.distributed`` cluster at ``scheduler``, or a local one when no address is given). With
Dask, chunks are submitted with retries, and a worker lost mid-chunk has its chunks rerun
elsewhere; the store's chunk table makes a chunk computed twice count once. Ctrl-C stops every
backend at once: pending chunks are cancelled, finished ones kept.

This module computes and stores; writing summaries and figures is the job layer's
(:mod:`fieldassembly.app.jobs`).
"""

from __future__ import annotations

import contextlib
import hashlib
import itertools
import json
import math
import pickle
import signal
from dataclasses import asdict, dataclass, replace
from functools import lru_cache
from multiprocessing import get_context
from pathlib import Path
from typing import Callable, Iterator

import numpy as np

from fieldassembly.assembly.judge import FAILURE_CAUSES
from fieldassembly.assembly.planning import AssemblyPlan, PlannerSettings, plan_assembly
from fieldassembly.assembly.planning.policy import FeedbackSettings
from fieldassembly.assembly.problem import ROLES, AssemblyProblem, Role
from fieldassembly.errors import MonteCarloError
from fieldassembly.geometry.pose import wrap_angles
from fieldassembly.interrupts import check_stop
from fieldassembly.studies.montecarlo.anywhere import run_anywhere
from fieldassembly.studies.montecarlo.batch import centroids_of, run_batch, seen_from_target
from fieldassembly.studies.montecarlo.sampling import ErrorModel, MonteCarloSpec, draw_trials
from fieldassembly.studies.montecarlo.store import ResultStore
from fieldassembly.version import __version__

__all__ = [
    "BACKENDS",
    "MAX_ACTUATOR_CELLS",
    "check_actuator_pitch",
    "MAX_GRID_POINTS",
    "MAX_GRID_AXIS",
    "SWEEP_PARAMETERS",
    "GRID_RANGES",
    "RunContext",
    "PointContext",
    "compute_chunk",
    "SCHEDULER_TIMEOUT",
    "check_scheduler",
    "compute_backend",
    "run_points",
    "plan_chunks",
    "run_settings",
    "stored_trials",
    "parse_grid",
    "check_grids",
    "grid_points",
    "spec_with",
    "wilson_interval",
    "MonteCarloSummary",
    "summarize",
    "GuaranteeCounts",
    "count_guarantee",
    "spec_to_dict",
    "spec_from_dict",
]

BACKENDS = ("local", "dask")
MAX_GRID_POINTS = 10_000
"""Most points of one sweep (the product of its grids)."""
MAX_GRID_AXIS = 1000
"""Most values along one grid axis."""

SWEEP_PARAMETERS = ("damping", "sensing_sigma", "radial_error", "curl_error", "push_error", "damping_error",
                    "timing_jitter", "actuator_pitch", "push_direction_error", "sensing_position",
                    "sensing_orientation", "max_corrections", "max_frames")
FEEDBACK_PARAMETERS = ("sensing_position", "sensing_orientation", "max_corrections", "max_frames")
"""Sweep parameters of the closed loop (``feedback``): its sensing error's scales, its corrections and frames."""
GRID_RANGES = {
    "damping": (0.0, math.inf, False),
    "sensing_sigma": (0.0, math.pi, True),
    "radial_error": (0.0, 0.5, True),
    "curl_error": (0.0, 0.5, True),
    "push_error": (0.0, 0.5, True),
    "damping_error": (0.0, 0.5, True),
    "timing_jitter": (0.0, math.inf, True),
    "actuator_pitch": (0.0, math.inf, True),
    "push_direction_error": (0.0, math.pi, True),
    "sensing_position": (0.0, math.inf, True),
    "sensing_orientation": (0.0, math.pi, True),
    "max_corrections": (0.0, 10.0, True),
    "max_frames": (1.0, 64.0, True),
}
"""Allowed values of each sweep parameter: (low, high, low included)."""
WHOLE_PARAMETERS = ("max_corrections", "max_frames")
"""Sweep parameters that take whole numbers only."""


MAX_ACTUATOR_CELLS = 40_000
"""Most cells of the actuator array of one half plane (``monte_carlo.actuator_pitch``)."""


def check_actuator_pitch(problem: AssemblyProblem, pitch: float) -> None:
    """Refuse an actuator pitch that is no array of the workspace, or one with too many cells.

    The arrays cover each half plane in whole square cells (:func:`~fieldassembly.studies.montecarlo.sampling.actuated_plan`):
    a cell must fit four times across the smaller side of a half plane, and a half plane may have at
    most :data:`MAX_ACTUATOR_CELLS` cells (docs/scenario.md, Limits).
    """
    ws = problem.workspace
    largest = min(ws.width / 2, ws.height) / 4
    if not (math.isfinite(pitch) and 0 < pitch <= largest):
        raise MonteCarloError(f"monte_carlo.actuator_pitch: expected a pitch in (0, {largest:.6g}] (a quarter of the "
                              f"smaller side of a half plane of the {ws.width:g} x {ws.height:g} workspace), got {pitch:g}")
    cells = math.ceil(ws.width / 2 / pitch - 1e-9) * 2 * math.ceil(ws.height / 2 / pitch - 1e-9)
    if cells > MAX_ACTUATOR_CELLS:
        smallest = math.sqrt(ws.width / 2 * ws.height / MAX_ACTUATOR_CELLS)
        raise MonteCarloError(f"monte_carlo.actuator_pitch: {pitch:g} makes {cells:.3g} cells per half plane; at most "
                              f"{MAX_ACTUATOR_CELLS} are allowed (a pitch of at least about {smallest:.3g} here)")


def wilson_interval(successes: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval for a binomial proportion (95% by default): scipy's ``binomtest`` interval.

    >>> [round(x, 4) for x in wilson_interval(95, 100)]
    [0.8882, 0.9785]
    """
    if n == 0:
        return (0.0, 1.0)
    from scipy.stats import binomtest

    ci = binomtest(int(successes), int(n)).proportion_ci(confidence_level=confidence, method="wilson")
    return (float(ci.low), float(ci.high))


def spec_to_dict(spec: MonteCarloSpec) -> dict:
    return asdict(spec)


def spec_from_dict(data: dict) -> MonteCarloSpec:
    data = dict(data)
    for key, value in list(data.items()):
        if isinstance(value, dict):
            data[key] = ErrorModel(**value)
    return MonteCarloSpec(**data)


# ----------------------------------------------------------------------------------------------
# What the workers need
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class RunContext:
    """Everything a Monte Carlo run computes from, as plain values the workers can unpickle.

    Attributes
    ----------
    problem : AssemblyProblem
    settings : PlannerSettings
    spec : MonteCarloSpec
    description : dict
        What identifies the run beyond these values (the scenario's echo), for the store's settings.
    """

    problem: AssemblyProblem
    settings: PlannerSettings
    spec: MonteCarloSpec
    description: dict | None = None
    feedback: FeedbackSettings | None = None


@dataclass(frozen=True, eq=False)
class PointContext:
    """One point of a run or sweep: the problem, its plan, the uncertainty model and the closed loop there."""

    problem: AssemblyProblem
    plan: AssemblyPlan
    spec: MonteCarloSpec
    feedback: FeedbackSettings | None = None


def _with_feedback(feedback: FeedbackSettings | None, name: str, value: float) -> FeedbackSettings:
    if feedback is None:
        raise MonteCarloError(f"--grid {name}: the scenario has no feedback section to vary (add 'feedback:')")
    if name in WHOLE_PARAMETERS:
        return replace(feedback, **{name: int(value)})   # whole numbers (check_grids)
    sensing = feedback.sensing
    key = "position" if name == "sensing_position" else "orientation"
    return replace(feedback, sensing=replace(sensing, **{key: float(value)}))


def point_context(context: RunContext, overrides: dict) -> PointContext:
    """The problem and plan at a sweep point: ``damping`` re-plans, a feedback name (:data:`FEEDBACK_PARAMETERS`)
    changes the closed loop, any other name sets an error scale."""
    problem, spec, feedback = context.problem, context.spec, context.feedback
    for name, value in overrides.items():
        if name == "damping":
            problem = problem.with_changes(damping=float(value))
        elif name in FEEDBACK_PARAMETERS:
            feedback = _with_feedback(feedback, name, float(value))
        else:
            spec = spec.with_value(name, float(value))
    return PointContext(problem, plan_assembly(problem, context.settings), spec, feedback)


@lru_cache(maxsize=16)
def _unpacked(blob: bytes) -> PointContext:
    context, overrides = pickle.loads(blob)
    return point_context(context, overrides)


def compute_chunk(blob: bytes, start: int, stop: int) -> dict:
    """Simulate trials ``start .. stop-1`` of one point; returns plain arrays for the store.

    ``blob`` is the pickled ``(RunContext, overrides)`` of the point (cached per worker).
    """
    point = _unpacked(blob)
    problem, plan, spec = point.problem, point.plan, point.spec
    trials = draw_trials(problem, plan, spec, start, stop)
    if spec.initial_positions == "anywhere":
        res = run_anywhere(problem, plan.settings, trials, feedback=point.feedback, seed=spec.seed).batch
    else:
        res = run_batch(problem, plan, trials, actuator_pitch=spec.actuator_pitch, feedback=point.feedback,
                        seed=spec.seed)
    f1, f2 = res.final_poses[Role.INSERTING], res.final_poses[Role.INSERTED]
    starts = {r: np.column_stack([trials.centroid[r], trials.theta[r]]) for r in ROLES}
    final = plan.final_push_index
    return {
        "trial": res.index,
        "success": res.success.astype(float),
        "cause": np.array([c or "" for c in res.failure_names()], dtype=object),
        "position_error": res.errors.position,
        "orientation_error": res.errors.orientation,
        "inserted_position_error": res.errors.inserted_position,
        "inserted_orientation_error": res.errors.inserted_orientation,
        "violated": res.violated.astype(float),
        "overlapped": res.overlapped.astype(float),
        "overlap_area": res.overlap_area,
        "exact": res.exact.astype(float),
        "final_x1": f1[:, 0], "final_y1": f1[:, 1], "final_theta1": f1[:, 2],
        "final_x2": f2[:, 0], "final_y2": f2[:, 1], "final_theta2": f2[:, 2],
        "push_x1": res.push_start[:, 0], "push_y1": res.push_start[:, 1], "push_theta1": res.push_start[:, 2],
        "start_x1": starts[Role.INSERTING][:, 0], "start_y1": starts[Role.INSERTING][:, 1],
        "start_theta1": starts[Role.INSERTING][:, 2],
        "start_x2": starts[Role.INSERTED][:, 0], "start_y2": starts[Role.INSERTED][:, 1],
        "start_theta2": starts[Role.INSERTED][:, 2],
        "sensed_theta1": trials.sensed[Role.INSERTING], "sensed_theta2": trials.sensed[Role.INSERTED],
        "gain_radial": trials.gain_radial, "gain_curl": trials.gain_curl, "gain_push": trials.gain_push,
        "damping": trials.damping,
        "contact": res.contact.astype(float),
        "contact_state": np.array(res.pair_names(), dtype=object),
        "penetration": res.penetration,
        "first_contact": res.first_contact,
        "corrections": res.corrections.astype(float),
        "correction_time": res.correction_time,
        "push_angle": np.zeros(len(res.index)) if trials.push_angle is None else np.asarray(trials.push_angle, float),
        "push_jitter": trials.durations[:, final] - float(plan.stages[final].duration),
    }


@dataclass(frozen=True)
class _Task:
    """Trials ``start .. stop-1`` of one point, a piece of its chunk ``chunk`` (``span``: the chunk's trials, whole
    when None; ``pieces``: how many pieces the chunk was cut into)."""

    point: int
    chunk: int
    start: int
    stop: int
    blob: bytes
    span: tuple[int, int] | None = None
    pieces: int = 1


def split_tasks(tasks: list, workers: int) -> list:
    """The tasks cut so that each of ``workers`` has some: where fewer chunks than workers are left, each chunk is
    cut into up to ``ceil(workers / chunks)`` runs of trials of nearly equal length. A trial's result does not
    depend on the trials computed beside it (each draws from its own generator), and the store still gets whole
    chunks (:func:`run_points` joins the pieces), so a run resumes the same with any number of workers."""
    if workers <= 1 or not tasks or len(tasks) >= workers:
        return list(tasks)
    per = -(-workers // len(tasks))
    out = []
    for t in tasks:
        count = min(per, t.stop - t.start)
        bounds = [t.start + (t.stop - t.start) * i // count for i in range(count + 1)]
        out += [replace(t, start=a, stop=b, span=(t.start, t.stop), pieces=count)
                for a, b in zip(bounds[:-1], bounds[1:])]
    return out


class _Compute:
    """A started backend: ``compute(tasks)`` iterates ``(task, rows)`` as tasks finish; ``workers`` it runs on."""

    def __init__(self, run: Callable[[list], Iterator[tuple]], workers: int) -> None:
        self._run, self.workers = run, workers

    def __call__(self, tasks: list) -> Iterator[tuple]:
        return self._run(tasks)


def plan_chunks(trials: int, chunk_size: int) -> list[tuple[int, int, int]]:
    return [(i, start, min(start + chunk_size, trials)) for i, start in enumerate(range(0, trials, chunk_size))]


def _ignore_sigint() -> None:
    """Worker initializer: Ctrl-C is the coordinator's to handle (it terminates the workers)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _compute_task(task: _Task) -> tuple[_Task, dict]:
    return task, compute_chunk(task.blob, task.start, task.stop)


SCHEDULER_TIMEOUT = 10.0
"""Seconds a Dask scheduler has to answer before ``--scheduler`` is refused (docs/montecarlo.md)."""


def check_scheduler(address: str, timeout: float | None = None) -> None:
    """Ask the Dask scheduler at ``address`` who it is, within ``timeout`` seconds; raise unless it answers.

    A refused connection, an address nothing answers at (a black hole, or a server that accepts TCP
    but says nothing), and one that answers in another protocol all end within the timeout, in one
    :class:`~fieldassembly.errors.MonteCarloError`. Nothing is written before this check.
    """
    import asyncio

    from distributed.comm import connect

    limit = SCHEDULER_TIMEOUT if timeout is None else float(timeout)
    where = f"--scheduler {address[:120]!r}"

    async def identity():
        # distributed retries a refused connection until its own timeout: half the limit, so that a refusal ends
        # as one (an OSError) before the whole exchange's limit, whatever the machine's load
        comm = await connect(address, timeout=0.5 * limit)
        try:
            await comm.write({"op": "identity"})
            return await comm.read()
        finally:
            comm.abort()

    try:
        reply = asyncio.run(asyncio.wait_for(identity(), limit))
    except (asyncio.TimeoutError, TimeoutError):
        raise MonteCarloError(f"{where}: no Dask scheduler answered within {limit:g} s") from None
    except ValueError as exc:
        raise MonteCarloError(f"{where}: not a Dask address ({str(exc)[:160]}); expected for example "
                              "tcp://host:8786") from None
    except OSError as exc:
        raise MonteCarloError(f"{where}: cannot connect to a Dask scheduler there ({str(exc)[:160]})") from None
    except (KeyboardInterrupt, SystemExit):
        raise
    except BaseException as exc:  # noqa: BLE001 - whatever answered, it did not speak Dask's protocol
        raise MonteCarloError(f"{where}: what answered there does not speak Dask's protocol "
                              f"({type(exc).__name__})") from None
    if not (isinstance(reply, dict) and reply.get("type") == "Scheduler"):
        raise MonteCarloError(f"{where}: what answered there is not a Dask scheduler")


@contextlib.contextmanager
def compute_backend(backend: str = "local", workers: int = 1, scheduler: str | None = None,
                    retries: int = 3) -> Iterator[Callable[[list], Iterator[tuple]]]:
    """Start the workers of a backend; yield ``compute(tasks)``, an iterator of ``(task, rows)`` as chunks finish.

    Everything that can fail on the way to the workers (an unknown backend, a Dask scheduler that
    does not answer, see :func:`check_scheduler`) fails here, before a result store is opened. On
    KeyboardInterrupt (Ctrl-C, or SIGTERM turned into it by the command line) the pending chunks are
    cancelled and the workers stopped at once — a local pool is terminated, Dask futures are
    cancelled. With Dask, chunks are submitted with ``retries``.
    """
    if backend not in BACKENDS:
        raise MonteCarloError(f"--backend: expected one of {', '.join(BACKENDS)}, got {backend[:40]!r}")
    if backend == "local" and workers <= 1:
        yield _Compute(lambda tasks: ((t, compute_chunk(t.blob, t.start, t.stop)) for t in tasks), 1)
        return
    if backend == "local":
        pool = get_context("spawn").Pool(processes=workers, initializer=_ignore_sigint)
        try:
            # results stream back one chunk at a time: a run of 10^6 trials never holds them all
            yield _Compute(lambda tasks: pool.imap_unordered(_compute_task, tasks) if tasks else iter(()), workers)
            pool.close()
        except BaseException:
            pool.terminate()
            raise
        finally:
            pool.join()
        return
    from dask.distributed import Client, LocalCluster

    cluster = None
    if scheduler is None:
        cluster = LocalCluster(n_workers=max(1, workers), threads_per_worker=1, processes=True,
                               dashboard_address=None)
        client = Client(cluster)
    else:
        check_scheduler(scheduler)
        try:
            client = Client(scheduler, timeout=SCHEDULER_TIMEOUT)
        except (OSError, ValueError) as exc:
            raise MonteCarloError(f"--scheduler {scheduler[:120]!r}: cannot connect ({str(exc)[:160]})") from None
    try:
        # the scheduler's workers, where it says (a cluster started here has ``workers``)
        count = workers if cluster is not None else max(1, len(client.scheduler_info().get("workers", {})))
        yield _Compute(lambda tasks: _dask_results(client, tasks, retries), count)
    finally:
        with contextlib.suppress(Exception):
            client.close(timeout=2)
        if cluster is not None:
            with contextlib.suppress(Exception):
                cluster.close(timeout=2)


def _dask_results(client, tasks: list, retries: int) -> Iterator[tuple]:
    from dask.distributed import as_completed as dask_completed

    futures = {}
    try:
        for t in tasks:
            fut = client.submit(compute_chunk, t.blob, t.start, t.stop, retries=retries, pure=False,
                                key=f"fieldassembly-chunk-{t.point}-{t.chunk}-{t.start}-{hashlib.sha1(t.blob).hexdigest()[:12]}")
            futures[fut.key] = (fut, t)
        for fut in dask_completed([f for f, _ in futures.values()]):
            _, task = futures.pop(fut.key)
            yield task, fut.result()
            fut.release()
    except BaseException:
        with contextlib.suppress(Exception):
            client.cancel([f for f, _ in futures.values()], force=True)
        raise


def run_settings(description: dict | None, spec: MonteCarloSpec, grid: list | None = None) -> dict:
    """Everything that decides a run's trials and their chunking; a resumed run must match it exactly."""
    return json.loads(json.dumps({"scenario": description, "spec": spec_to_dict(spec), "grid": grid,
                                  "version": __version__}, sort_keys=True))


def grid_points(grids: list[tuple[str, np.ndarray]] | None) -> list[dict]:
    """The overrides of every point of a grid (one empty point for a single run)."""
    if not grids:
        return [{}]
    names = [n for n, _ in grids]
    return [{n: float(v) for n, v in zip(names, values)} for values in itertools.product(*[v for _, v in grids])]


def run_points(context: RunContext, store: ResultStore, grids: list | None = None, workers: int = 1,
               backend: str = "local", scheduler: str | None = None,
               on_chunk: Callable[[int, int], None] | None = None, compute=None) -> int:
    """Compute every missing chunk of every point into ``store``; return the trials computed now.

    ``compute`` is a started backend (:func:`compute_backend`); without it one is started from
    ``backend``, ``workers`` and ``scheduler`` for this call.

    Raises
    ------
    MonteCarloError
        For an unknown backend, or a store left incomplete.
    """
    if compute is None:
        with compute_backend(backend, workers, scheduler) as started:
            return run_points(context, store, grids, on_chunk=on_chunk, compute=started)
    spec = context.spec
    tasks = []
    for p_index, overrides in enumerate(grid_points(grids)):
        store.set_point(p_index, overrides)
        blob = pickle.dumps((context, overrides))
        done = store.done_chunks(p_index)
        tasks += [_Task(p_index, c, a, b, blob) for c, a, b in plan_chunks(spec.trials, spec.chunk_size)
                  if c not in done]
    pieces: dict[tuple[int, int], list] = {}
    for task, rows in compute(split_tasks(tasks, getattr(compute, "workers", 1))):
        got = pieces.setdefault((task.point, task.chunk), [])
        got.append((task.start, rows))
        if len(got) == task.pieces:
            del pieces[(task.point, task.chunk)]
            got.sort(key=lambda piece: piece[0])
            whole = rows if task.pieces == 1 else {key: np.concatenate([r[key] for _, r in got]) for key in rows}
            start, stop = task.span or (task.start, task.stop)
            store.write_chunk(task.point, task.chunk, start, stop, whole)
        if on_chunk is not None:
            on_chunk(task.point, task.stop - task.start)
        check_stop()
    for p_index in range(len(grid_points(grids))):
        n = store.count(p_index)
        if n != spec.trials:
            raise MonteCarloError(f"{store.path}: point {p_index} holds {n} trials, expected {spec.trials}; "
                                  "the store is incomplete")
    return int(sum(t.stop - t.start for t in tasks))


def stored_trials(path: Path) -> int:
    """Number of trials in a store (every point), read-only."""
    import sqlite3

    con = sqlite3.connect(f"file:{path}?mode=ro", uri=True, timeout=60.0)
    try:
        return int(con.execute("SELECT COUNT(*) FROM trials").fetchone()[0])
    finally:
        con.close()


# ----------------------------------------------------------------------------------------------
# Grids
# ----------------------------------------------------------------------------------------------


def parse_grid(text: str) -> tuple[str, np.ndarray]:
    """``NAME=START:STOP:COUNT`` (inclusive, evenly spaced) or ``NAME=v1,v2,...``.

    COUNT is a whole number in [1, :data:`MAX_GRID_AXIS`]; a comma list has at most that many values.
    """
    name, sep, rng = text.partition("=")
    name = name.strip()
    if not sep or name not in SWEEP_PARAMETERS:
        raise MonteCarloError(f"--grid: expected NAME=START:STOP:COUNT with NAME one of "
                              f"{', '.join(SWEEP_PARAMETERS)}, got {text[:60]!r}")
    ranged = ":" in rng
    pieces = rng.split(":") if ranged else rng.split(",")
    if ranged and len(pieces) != 3:
        raise MonteCarloError(f"--grid {name}: expected START:STOP:COUNT, got {rng[:60]!r}")
    if len(pieces) > MAX_GRID_AXIS:
        raise MonteCarloError(f"--grid {name}: at most {MAX_GRID_AXIS} values, got {len(pieces)}")
    try:
        numbers = [float(v) for v in (pieces[:2] if ranged else pieces)]
    except ValueError:
        raise MonteCarloError(f"--grid {name}: expected START:STOP:COUNT or a comma list of numbers, "
                              f"got {rng[:60]!r}") from None
    if ranged:
        count = pieces[2].strip()
        if not (count.isdigit() and 1 <= int(count) <= MAX_GRID_AXIS):
            raise MonteCarloError(f"--grid {name}: COUNT must be a whole number in [1, {MAX_GRID_AXIS}], "
                                  f"got {count[:20]!r}")
        values = np.linspace(numbers[0], numbers[1], int(count))
    else:
        values = np.array(numbers)
    if len(values) == 0 or not np.all(np.isfinite(values)):
        raise MonteCarloError(f"--grid {name}: expected finite values, got {rng[:60]!r}")
    low, high, closed = GRID_RANGES[name]
    bad = values[(values < low) | (values > high) | ((values == low) & (not closed))]
    if bad.size:
        bound = f"{'[' if closed else '('}{low:g}, {high:g}]"
        raise MonteCarloError(f"--grid {name}: expected values in {bound}, got {bad[0]:g}")
    return name, values


def check_grids(grids: list[tuple[str, np.ndarray]]) -> None:
    """One or two grids, each parameter once, at most :data:`MAX_GRID_POINTS` points in all."""
    if not 1 <= len(grids) <= 2:
        raise MonteCarloError(f"--grid: expected one or two grids, got {len(grids)}")
    names = [g[0] for g in grids]
    if len(set(names)) != len(names):
        raise MonteCarloError(f"--grid: each parameter may appear once, got {', '.join(names)}")
    points = math.prod(len(v) for _, v in grids)
    if points > MAX_GRID_POINTS:
        raise MonteCarloError(f"--grid: {points} grid points; a sweep has at most {MAX_GRID_POINTS}")
    for name, values in grids:
        # checked before any point runs, so that a bad value late in the grid leaves no partial store
        if name not in WHOLE_PARAMETERS:
            continue
        fractional = [float(v) for v in np.asarray(values, dtype=float) if v != int(v)]
        if fractional:
            raise MonteCarloError(f"--grid {name}: expected whole numbers, got {fractional[0]:g}")


# ----------------------------------------------------------------------------------------------
# Summaries
# ----------------------------------------------------------------------------------------------

SUMMARY_COLUMNS = ("success", "cause", "position_error", "orientation_error", "exact", "contact", "contact_state",
                   "penetration", "corrections", "correction_time")
GUARANTEE_COLUMNS = ("success", "push_x1", "push_y1", "push_theta1", "final_x2", "final_y2", "final_theta2",
                     "gain_push", "gain_radial", "damping", "push_angle", "push_jitter")


@dataclass(frozen=True)
class ErrorStatistics:
    """Median, 95th percentile and largest value of a final error over the trials."""

    median: float
    p95: float
    max: float


@dataclass(frozen=True)
class MonteCarloSummary:
    """The outcome of the trials of one point.

    Attributes
    ----------
    trials, successes : int
    success_rate : float
    wilson_95 : (float, float)
        The Wilson score interval of the success rate.
    failures : dict
        Trials per failure cause (:data:`fieldassembly.assembly.judge.FAILURE_CAUSES`).
    exact_fallback_trials : int
        Trials run by the exact per-trial engine.
    position_error, orientation_error : ErrorStatistics or None
    contact_trials : int
        Trials that the contact engine finished (the parts came within the handover margin).
    pair_states : dict
        Trials per final state of the pair (``free``, ``seated``, ``wedged``, ``jammed``; ``none``
        where no contact model ran).
    max_penetration : float
        The largest penetration between the parts over all trials (length; 0 without contact).
    corrections : dict
        The closed loop's corrective stages per trial, ``mean`` and ``max``, and the time they took,
        ``mean_time`` and ``max_time`` (all 0 open loop).
    """

    trials: int
    successes: int
    success_rate: float
    wilson_95: tuple[float, float]
    failures: dict
    exact_fallback_trials: int
    position_error: ErrorStatistics | None
    orientation_error: ErrorStatistics | None
    contact_trials: int = 0
    pair_states: dict | None = None
    max_penetration: float = 0.0
    corrections: dict | None = None

    def to_dict(self) -> dict:
        out = asdict(self)
        out["wilson_95"] = list(self.wilson_95)
        for key in ("position_error", "orientation_error"):
            out[key] = out[key] or {}
        return out


def _stats(values: np.ndarray) -> ErrorStatistics | None:
    if len(values) == 0:
        return None
    return ErrorStatistics(float(np.median(values)), float(np.percentile(values, 95)), float(np.max(values)))


def summarize(store: ResultStore, point: int = 0) -> MonteCarloSummary:
    """Success rate with its Wilson 95% interval and the failure breakdown, from the store."""
    data = store.read(point, SUMMARY_COLUMNS)
    n = len(data["trial"])
    successes = int(np.sum(data["success"] > 0.5))
    causes = {name: int(np.sum(data["cause"] == name)) for name in FAILURE_CAUSES}
    states, counts = np.unique(np.asarray(data["contact_state"], dtype=str), return_counts=True)
    return MonteCarloSummary(n, successes, successes / n if n else 0.0, wilson_interval(successes, n), causes,
                             int(np.sum(data["exact"] > 0.5)), _stats(data["position_error"]),
                             _stats(data["orientation_error"]), int(np.sum(data["contact"] > 0.5)),
                             {str(k): int(v) for k, v in zip(states, counts)},
                             float(np.max(data["penetration"])) if n else 0.0,
                             {"mean": float(np.mean(data["corrections"])) if n else 0.0,
                              "max": int(np.max(data["corrections"])) if n else 0,
                              "mean_time": float(np.mean(data["correction_time"])) if n else 0.0,
                              "max_time": float(np.max(data["correction_time"])) if n else 0.0})


@dataclass(frozen=True, eq=False)
class GuaranteeCounts:
    """Trials that started the final push inside the guaranteed disk, and how they ended.

    Attributes
    ----------
    inside : (N,) bool array
        Per stored trial: the start of its final push lay within (r, phi, eps).
    made_it : (N,) bool array
        Per stored trial: the trial succeeded (:func:`fieldassembly.assembly.judge.judge`, the one meaning of success).
    modelled : (N,) bool array
        Per stored trial: its final push had none of the errors the guarantee does not model (see
        :func:`count_guarantee`).
    counterexamples : (K,) int array
        Rows (indices into the stored trials) that started inside, within the model, and did not make it.
    """

    inside: np.ndarray
    made_it: np.ndarray
    modelled: np.ndarray
    counterexamples: np.ndarray

    def to_dict(self) -> dict:
        inside, apart = self.inside & self.modelled, self.inside & ~self.modelled
        return {"inside": int(inside.sum()), "inside_succeeded": int((inside & self.made_it).sum()),
                "outside_succeeded": int((~self.inside & self.made_it).sum()),
                "inside_unmodelled": int(apart.sum()), "inside_unmodelled_succeeded": int((apart & self.made_it).sum())}


def count_guarantee(problem: AssemblyProblem, plan: AssemblyPlan, report, data: dict) -> GuaranteeCounts:
    """Which trials started the final push inside the guaranteed disk, and whether they made it.

    A trial starts inside when, at the start of the final push and seen from P2 (mapped to P2's
    assembled pose), P1's centroid is within r of the nominal start, P1's relative angle within phi,
    and the push direction (off by P2's angle error) within the cone eps. It makes it when the trial
    succeeded: the one success function (:func:`fieldassembly.assembly.judge.judge`) that the execution and
    :func:`fieldassembly.studies.uncertainty.assembly.verify_guarantee_by_simulation` use too.

    The guarantee models the start of the final push and the push's direction, nothing else: the push is the
    plan's (verified at its own gain, damping and duration). A trial whose final push had a push-gain, damping,
    timing or array-direction error (or, on a seat, a radial-gain error of its dock) lies outside that model
    whatever its start: it is counted apart (``inside_unmodelled``), never as a counterexample.

    Parameters
    ----------
    problem, plan : the nominal problem and plan
    report : UncertaintyReport
        Section 4 for the plan (:func:`fieldassembly.studies.uncertainty.assembly.analyze_uncertainty`).
    data : dict
        The store's :data:`GUARANTEE_COLUMNS` of the trials.
    """
    x2, y2, th2 = data["final_x2"], data["final_y2"], data["final_theta2"]
    push = np.column_stack([data["push_x1"], data["push_y1"], data["push_theta1"]])
    start = seen_from_target(plan, centroids_of(problem.inserting, push), np.column_stack([x2, y2]), th2,
                             problem.inserted, frames=True)
    wanted_theta = plan.targets[Role.INSERTING].theta - plan.targets[Role.INSERTED].theta
    rel_theta = wrap_angles(data["push_theta1"] - th2 - wanted_theta)
    # seen from P2, the push direction is off by P2's own angle error: it must lie in the cone
    direction_error = wrap_angles(th2 - plan.targets[Role.INSERTED].theta)
    model = report.model
    inside = (np.hypot(*(start - report.start).T) <= model.position_uncertainty) & \
        (np.abs(rel_theta) <= model.orientation_uncertainty) & (np.abs(direction_error) <= model.velocity_uncertainty)
    made_it = data["success"] > 0.5
    final = plan.stages[plan.final_push_index].acting(Role.INSERTING)
    modelled = (data["gain_push"] == 1.0) & (data["damping"] == problem.damping) & (data["push_angle"] == 0.0) & \
        (data["push_jitter"] == 0.0)
    if getattr(final, "dock", None) is not None:
        modelled &= data["gain_radial"] == 1.0
    inside, made_it, modelled = np.atleast_1d(inside), np.atleast_1d(made_it), np.atleast_1d(modelled)
    return GuaranteeCounts(inside, made_it, modelled, np.flatnonzero(inside & modelled & ~made_it))


def spec_with(spec: MonteCarloSpec, **values) -> MonteCarloSpec:
    """A copy of ``spec`` with ``trials``, ``seed`` or ``chunk_size`` set (None keeps the spec's)."""
    return replace(spec, **{k: v for k, v in values.items() if v is not None})
