"""The Monte Carlo and sweep jobs: a run's store, its summary, histograms, counterexamples and the viewer pages of failed trials.

Conventions: ``docs/conventions.md``."""

from __future__ import annotations

import contextlib
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import yaml

from fieldassembly.app.jobs.common import _integrator, monte_carlo_spec, scenario_uncertainty
from fieldassembly.assembly.execution import execute
from fieldassembly.assembly.planning import plan_assembly
from fieldassembly.assembly.problem import ROLES
from fieldassembly.errors import MonteCarloError, OutputError
from fieldassembly.interrupts import check_stop
from fieldassembly.io.outputs import (
    OutputClaim,
    claim_output_directory,
    record_outputs,
    remove_previous_outputs,
    write_json_atomic,
    write_text_atomic,
)
from fieldassembly.io.scenario import (
    Scenario,
)
from fieldassembly.physics import kernels
from fieldassembly.studies.montecarlo import runner as mc
from fieldassembly.studies.montecarlo.sampling import MonteCarloSpec
from fieldassembly.studies.montecarlo.store import ResultStore, check_store_file
from fieldassembly.studies.uncertainty.assembly import UncertaintyReport

__all__ = [
    "MAX_FAILURE_PAGES",
    "MonteCarloJob",
    "MonteCarloOutcome",
    "SweepOutcome",
    "prepare_montecarlo",
    "run_montecarlo",
    "prepare_sweep",
    "run_sweep",
    "interrupted_message",
    "counterexample_yaml",
]


STORE = "results.sqlite"
STORE_FILES = (STORE, STORE + "-journal")


# ----------------------------------------------------------------------------------------------
# montecarlo and sweep
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class MonteCarloJob:
    """A checked Monte Carlo run or sweep, ready to compute: nothing has been written yet.

    Attributes
    ----------
    scenario : Scenario
    context : RunContext
        The problem, planner settings, spec (trials, seed and chunk size taken from the store when
        resuming without them) and goal region the workers compute from.
    claim : OutputClaim
        The output folder, checked for the command.
    resume : bool
    grids : list of (name, values), or None for a single run
    settings : dict
        The run's settings (:func:`fieldassembly.studies.montecarlo.runner.run_settings`).
    stored : int
        Trials already in the store (when resuming).
    report : UncertaintyReport or None
        Section 4 of the nominal plan, when the scenario has an ``uncertainty`` section.
    """

    scenario: Scenario
    context: mc.RunContext
    claim: OutputClaim
    resume: bool
    grids: list | None
    settings: dict
    stored: int
    report: UncertaintyReport | None

    @property
    def spec(self) -> MonteCarloSpec:
        return self.context.spec

    @property
    def points(self) -> int:
        return len(mc.grid_points(self.grids))

    @property
    def store_path(self) -> Path:
        return self.claim.path / STORE


def _prepare(scenario: Scenario, out, command: str, grids, spec, trials, seed, chunk_size, resume: bool,
             overwrite: bool) -> MonteCarloJob:
    claim = claim_output_directory(out, command, overwrite=overwrite, resume=resume)
    try:
        return _checked(scenario, claim, grids, spec, trials, seed, chunk_size, resume)
    except BaseException:
        claim.release()
        raise


def _checked(scenario: Scenario, claim: OutputClaim, grids, spec, trials, seed, chunk_size,
             resume: bool) -> MonteCarloJob:
    """Everything :func:`_prepare` checks once the folder is claimed (nothing is written)."""
    given = {"trials": trials, "seed": seed, "chunk_size": chunk_size}
    if spec is None:
        spec = monte_carlo_spec(scenario, **given)
    else:
        spec = mc.spec_with(spec, **given)
        given = {k: getattr(spec, k) for k in given}
    store = claim.path / STORE
    stored = 0
    if resume:
        check_store_file(store)
        if not store.is_file():
            raise MonteCarloError(f"--resume: there is no run to resume at {store}")
        kept = ResultStore.read_settings(store)["spec"]
        spec = mc.spec_with(spec, **{k: kept[k] for k in given if given[k] is None and k in kept})
    grid_desc = None if grids is None else [[n, list(map(float, v))] for n, v in grids]
    settings = mc.run_settings(scenario.echo(), spec, grid_desc)
    if resume:
        ResultStore(store, settings, resume=True).close()
        stored = mc.stored_trials(store)
    problem = scenario.to_problem()
    plan = plan_assembly(problem, scenario.planner_settings())
    report = scenario_uncertainty(scenario, problem, plan) if scenario.uncertainty is not None else None
    context = mc.RunContext(problem, scenario.planner_settings(), spec, scenario.echo(), scenario.feedback_settings())
    # plan every distinct point now, so that a bad value is one line before anything is written
    seen = set()
    for point in mc.grid_points(grids):
        pitch = point.get("actuator_pitch", spec.actuator_pitch)
        key = point.get("damping")
        try:
            if pitch is not None and pitch > 0:
                mc.check_actuator_pitch(problem, pitch)
            if key in seen:
                continue
            seen.add(key)
            mc.point_context(context, point)
        except ValueError as exc:
            if not point:
                raise
            where = ", ".join(f"{k}={v:g}" for k, v in point.items())
            raise type(exc)(f"--grid {where}: {exc}") from None
    return MonteCarloJob(scenario, context, claim, resume, grids, settings, stored, report)


def prepare_montecarlo(scenario: Scenario, out: str | Path, spec: MonteCarloSpec | None = None,
                       trials: int | None = None, seed: int | None = None, chunk_size: int | None = None,
                       resume: bool = False, overwrite: bool = False) -> MonteCarloJob:
    """Check a Monte Carlo run before anything is computed or written.

    Parameters
    ----------
    scenario : Scenario
    out : path
        The output folder: new or empty, or this command's own earlier run with ``resume`` or
        ``overwrite`` (:func:`fieldassembly.io.outputs.claim_output_directory`).
    spec : MonteCarloSpec, optional
        The run's uncertainty model; by default the scenario's ``monte_carlo`` section.
    trials, seed, chunk_size : int, optional
        Override the spec's. Resuming takes those not given from the store, and refuses
        (:class:`~fieldassembly.errors.StoreError`) a store whose settings differ in anything.
    """
    return _prepare(scenario, out, "montecarlo", None, spec, trials, seed, chunk_size, resume, overwrite)


def prepare_sweep(scenario: Scenario, grids: list[tuple[str, np.ndarray]], out: str | Path,
                  spec: MonteCarloSpec | None = None, trials: int | None = None, seed: int | None = None,
                  chunk_size: int | None = None, resume: bool = False, overwrite: bool = False) -> MonteCarloJob:
    """Check a sweep (grids, output folder, every point's plan) before anything is computed or written."""
    mc.check_grids(grids)
    return _prepare(scenario, out, "sweep", grids, spec, trials, seed, chunk_size, resume, overwrite)


def _start(job: MonteCarloJob) -> ResultStore:
    """Replace earlier outputs when overwriting, record the store as ours, and open it."""
    if not job.resume:
        remove_previous_outputs(job.claim)
    record_outputs(job.claim, list(STORE_FILES))
    return ResultStore(job.store_path, job.settings, job.resume)


@contextlib.contextmanager
def _running(job: MonteCarloJob, compute, backend: str, workers: int, scheduler: str | None):
    """The started backend (connected before anything is written) and the open store; both end with the block,
    and so does the claim on the output folder."""
    with job.claim, contextlib.ExitStack() as stack:
        if compute is None:
            compute = stack.enter_context(mc.compute_backend(backend, workers, scheduler))
        # numba and the batch engine's kernels, loaded with signals held before anything is written
        kernels.load()
        store = _start(job)
        try:
            yield compute, store
        finally:
            store.close()


@dataclass(frozen=True, eq=False)
class MonteCarloOutcome:
    """A finished Monte Carlo run: its summary, the guarantee counts, and the files written.

    Attributes
    ----------
    summary : MonteCarloSummary
    guarantee : dict or None
        Section 4's counts (``applies``, ``model``, ``margin``, ``inside``, ``inside_succeeded``,
        ``inside_unmodelled`` and ``inside_unmodelled_succeeded`` (started inside, with final-push errors the
        guarantee does not model: counted apart),
        ``counterexamples``, ...), when the scenario has an ``uncertainty`` section.
    seed, computed, seconds : the run's seed, the trials computed in this session and their time
    files : tuple of Path
        The store, summary.json and histograms.png.
    viewers : tuple of dict
        The viewer pages of failed trials and counterexamples: ``trial``, ``cause`` (the batch
        engine's), ``failure`` (the re-execution's, None when it succeeded), ``page`` (relative to
        the output folder).
    """

    store_path: Path
    summary: mc.MonteCarloSummary
    guarantee: dict | None
    seed: int
    computed: int
    seconds: float
    files: tuple[Path, ...]
    viewers: tuple[dict, ...] = ()

    def to_dict(self) -> dict:
        """What ``summary.json`` holds."""
        out = self.summary.to_dict()
        out.update({"seed": self.seed, "computed_this_session": self.computed,
                    "seconds_this_session": self.seconds, "viewers": list(self.viewers)})
        if self.guarantee is not None:
            out["guarantee"] = self.guarantee
        return out


def run_montecarlo(job: MonteCarloJob, workers: int = 1, backend: str = "local", scheduler: str | None = None,
                   on_chunk: Callable[[int, int], None] | None = None, figures: bool = True,
                   viewers: bool = True, compute=None) -> MonteCarloOutcome:
    """Run ``job.spec.trials`` trials of the scenario's plan into ``OUT/results.sqlite``.

    Also writes ``OUT/summary.json`` (success rate, Wilson 95% interval, failure breakdown),
    ``OUT/histograms.png`` (final errors) and, for a guaranteed plan, every counterexample as a
    scenario file in ``OUT/counterexamples``. With ``viewers``, each saved counterexample gets a
    viewer page beside its file (``counterexamples/trial_N.html``) and the first
    :data:`MAX_FAILURE_PAGES` failed trials of each failure cause get one in ``OUT/failed_trials``:
    at most 20 + 2 x 7 pages. An interrupted run keeps every finished chunk; the same command with
    ``--resume`` continues it. ``compute`` is a started backend (:func:`~fieldassembly.studies.montecarlo.runner.compute_backend`);
    without it one is started from ``backend``, ``workers`` and ``scheduler``, before anything is written.
    """
    scenario, spec, out = job.scenario, job.spec, job.claim.path
    with _running(job, compute, backend, workers, scheduler) as (compute, store):
        started = time.perf_counter()
        computed = mc.run_points(job.context, store, None, on_chunk=on_chunk, compute=compute)
        elapsed = time.perf_counter() - started
        summary = mc.summarize(store, 0)
        # every output is listed in the manifest before it is written (an interrupted run can resume)
        record_outputs(job.claim, list(STORE_FILES) + ["summary.json"] + (["histograms.png"] if figures else []))
        guarantee = None
        if job.report is not None:
            guarantee = _guarantee(job, store)
        pages = _trial_pages(job, store, guarantee) if viewers else []
        outcome = MonteCarloOutcome(out / STORE, summary, guarantee, spec.seed, computed, elapsed, (), tuple(pages))
        files = [out / STORE, write_json_atomic(out / "summary.json", outcome.to_dict())]
        if figures:
            from fieldassembly.app.viz.montecarlo import plot_error_histograms

            files.append(plot_error_histograms(store.read(0, ("success", "position_error", "orientation_error")),
                                               spec, out / "histograms.png",
                                               scenario.tolerance.position, scenario.tolerance.orientation))
        check_stop()
        return MonteCarloOutcome(out / STORE, summary, guarantee, spec.seed, computed, elapsed, tuple(files),
                                 tuple(pages))


MAX_FAILURE_PAGES = 2
"""Viewer pages ``montecarlo`` writes per failure cause (besides one per saved counterexample)."""


def _trial_pages(job: MonteCarloJob, store: ResultStore, guarantee: dict | None) -> list[dict]:
    """Viewer pages of the saved counterexamples and of the first failed trials of each cause.

    Each trial is re-executed alone, from its own draws (:func:`~fieldassembly.studies.montecarlo.sampling.trial_plan`),
    by the exact engine (with the contact model where the scenario has one), so a page shows that
    execution and, in its warnings, the batch engine's verdict. Runs on actuator arrays get no pages:
    the viewer draws affine fields only.
    """
    from fieldassembly.app.viz.viewer import build_viewer_data, render_viewer_html
    from fieldassembly.studies.montecarlo.sampling import draw_trials, trial_plan, trial_policy, trial_problem

    point = mc.point_context(job.context, {})
    if point.spec.actuator_pitch is not None:
        return []
    data = store.read(0, ("cause",))
    cause_of = {int(t): str(c) for t, c in zip(data["trial"], data["cause"]) if c}
    chosen = [(t, f"counterexamples/trial_{t}.html") for t in (guarantee or {}).get("counterexample_trials", [])]
    taken = {t for t, _ in chosen}
    count: dict[str, int] = {}
    for trial, cause in sorted(cause_of.items()):
        if trial not in taken and count.get(cause, 0) < MAX_FAILURE_PAGES:
            count[cause] = count.get(cause, 0) + 1
            chosen.append((trial, f"failed_trials/trial_{trial}_{cause.replace(' ', '_').replace('-', '_')}.html"))
    if not chosen:
        return []
    for folder in sorted({(job.claim.path / name).parent for _, name in chosen}):
        if folder.is_symlink():
            raise OutputError(f"--out {folder}: is a symbolic link where this command writes a folder; refusing to "
                              "write through it (remove the link, or choose another --out)")
    record_outputs(job.claim, list(STORE_FILES) + [name for _, name in chosen])
    pages = []
    for trial, name in chosen:
        trials = draw_trials(point.problem, point.plan, point.spec, trial, trial + 1)
        problem, plan = trial_problem(point.problem, trials, 0), trial_plan(point.plan, point.problem, trials, 0)
        policy = None if point.feedback is None else trial_policy(point.plan, point.problem, trials, point.feedback,
                                                                   point.spec.seed)
        result = execute(problem, plan, _integrator(job.scenario, problem), policy=policy)
        page = build_viewer_data(problem, plan, result)
        cause = cause_of.get(trial)
        page["name"] = f"{job.scenario.name} — Monte Carlo trial {trial}"
        page["outcome"]["warnings"][:0] = [
            f"Monte Carlo trial {trial} (seed {point.spec.seed}): the batch engine judged it "
            f"{'a success' if cause is None else repr(cause)}; this page re-executes it alone with the exact engine"
            + (" and the contact model" if problem.contact is not None else ""),
            f"the trial's draws: field gains radial {trials.gain_radial[0]:.9g}, curl {trials.gain_curl[0]:.9g}, "
            f"push {trials.gain_push[0]:.9g}; damping {trials.damping[0]:.9g}; the plan table lists the nominal "
            "magnitudes, the fields drawn are the trial's"]
        write_text_atomic(job.claim.path / name, render_viewer_html(page))
        pages.append({"trial": trial, "cause": cause, "failure": result.failure, "page": name})
    return pages


def _guarantee(job: MonteCarloJob, store: ResultStore) -> dict:
    """Section 4's counts over the stored trials; counterexamples saved as scenario files."""
    problem = job.context.problem
    plan = plan_assembly(problem, job.context.settings)
    data = store.read(0, mc.GUARANTEE_COLUMNS)
    counts = mc.count_guarantee(problem, plan, job.report, data)
    saved = []
    if job.report.guaranteed and counts.counterexamples.size:
        rows = store.read(0)
        chosen = counts.counterexamples[:20]
        names = [f"counterexamples/trial_{int(data['trial'][row])}.yaml" for row in chosen]
        record_outputs(job.claim, list(STORE_FILES) + names)
        for name, row in zip(names, chosen):
            saved.append(str(write_text_atomic(job.claim.path / name, counterexample_yaml(job.scenario, rows, row))))
    report = job.report.to_dict()
    return {"applies": bool(job.report.guaranteed), "model": report["model"], "margin": report["margin"],
            **counts.to_dict(), "counterexamples": saved,
            "counterexample_trials": [int(data["trial"][row]) for row in chosen] if saved else []}


def counterexample_yaml(scenario: Scenario, data: dict, row: int) -> str:
    """A scenario file that starts from one trial's initial poses and sensed angles."""
    echo = scenario.echo()
    echo["name"] = f"{scenario.name}-trial-{int(data['trial'][row])}"
    echo["description"] = (f"Counterexample: trial {int(data['trial'][row])} started its final push inside the "
                           f"guaranteed disk but failed. Field gains radial {data['gain_radial'][row]:.9g}, "
                           f"curl {data['gain_curl'][row]:.9g}, push {data['gain_push'][row]:.9g}; "
                           f"damping {data['damping'][row]:.9g}.")
    for role in ROLES:
        suffix = role.key
        part = echo["parts"][str(role)]
        c = np.array([data[f"start_x{suffix}"][row], data[f"start_y{suffix}"][row]])
        theta = float(data[f"start_theta{suffix}"][row])
        pose = scenario.build_part(role).pose_from_centroid(c, theta)
        part["pose"] = [float(pose.x), float(pose.y), float(pose.theta)]
        part["sensed_theta"] = float(data[f"sensed_theta{suffix}"][row])
    echo.pop("monte_carlo", None)
    return yaml.safe_dump(echo, sort_keys=False)


@dataclass(frozen=True, eq=False)
class SweepOutcome:
    """A finished sweep: one row per grid point, and the files written."""

    store_path: Path
    points: list
    files: tuple[Path, ...]


def run_sweep(job: MonteCarloJob, workers: int = 1, backend: str = "local", scheduler: str | None = None,
              on_chunk: Callable[[int, int], None] | None = None, compute=None) -> SweepOutcome:
    """Monte Carlo runs over a parameter grid; writes a robustness map and a table.

    Outputs in ``OUT``: ``results.sqlite`` (every trial, keyed by grid point), ``sweep.csv`` and
    ``sweep.json`` (one row per point: parameters, success rate, Wilson interval, failure causes,
    plan feasibility) and ``robustness_map.png``.
    """
    scenario, spec, grids, out = job.scenario, job.spec, job.grids, job.claim.path
    with _running(job, compute, backend, workers, scheduler) as (compute, store):
        mc.run_points(job.context, store, grids, on_chunk=on_chunk, compute=compute)
        rows = []
        for p_index, overrides in enumerate(mc.grid_points(grids)):
            summary = mc.summarize(store, p_index)
            plan = mc.point_context(job.context, overrides).plan
            rows.append({**overrides, "trials": summary.trials, "success_rate": summary.success_rate,
                         "wilson_lo": summary.wilson_95[0], "wilson_hi": summary.wilson_95[1],
                         "plan_feasible": plan.feasible, **{f"fail_{k.replace(' ', '_').replace('-', '_')}": v
                                                            for k, v in summary.failures.items()}})
        header = list(rows[0])
        csv = "\n".join([",".join(header)] + [",".join(str(r[h]) for h in header) for r in rows]) + "\n"
        from fieldassembly.app.viz.montecarlo import plot_robustness_map

        record_outputs(job.claim, list(STORE_FILES) + ["sweep.csv", "sweep.json", "robustness_map.png"])
        grid_desc = [[n, list(map(float, v))] for n, v in grids]
        files = [out / STORE, write_text_atomic(out / "sweep.csv", csv),
                 write_json_atomic(out / "sweep.json", {"grid": grid_desc, "points": rows, "seed": spec.seed,
                                                         "trials_per_point": spec.trials})]
        rates = np.array([r["success_rate"] for r in rows])
        files.append(plot_robustness_map([(n, v) for n, v in grids], rates, out / "robustness_map.png",
                                         f"{scenario.name}: success rate, {spec.trials} trials per point"))
        return SweepOutcome(out / STORE, rows, tuple(files))


def interrupted_message(job: MonteCarloJob) -> str:
    """The one line an interrupted Monte Carlo job ends with: what is stored and how to go on."""
    total = job.spec.trials * job.points
    done = mc.stored_trials(job.store_path) if job.store_path.is_file() else 0
    return (f"interrupted: {done} of {total} trials are stored in {job.claim.path}; run the same command with "
            "--resume to continue")
