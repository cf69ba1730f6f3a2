"""The jobs: compute, write and plot. ``fieldassembly run``, ``preimage``, ``orient``, ``montecarlo``
and ``sweep`` each call one job here; the command line only parses and calls.

Conventions: ``docs/conventions.md``. Every job writes through :mod:`fieldassembly.outputs`: an
output folder is claimed for the job's command first (new, empty, or the same command's own earlier
outputs with ``overwrite``), files appear only when all of them are written, and nothing a user
made is ever deleted. Every check of the inputs happens before anything is written.

This is the only module that reads a :class:`~fieldassembly.scenario.Scenario` *and* drives the
studies and figures: the file format itself imports nothing above the planner.
"""

from __future__ import annotations

import json
import os
import stat
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import yaml

from fieldassembly.dynamics import IntegratorSettings
from fieldassembly.execution import ExecutionResult, execute
from fieldassembly.montecarlo import runner as mc
from fieldassembly.montecarlo.sampling import MonteCarloSpec
from fieldassembly.montecarlo.store import ResultStore
from fieldassembly.orientation import OrientationComparison, orientation_strategies, strategies_markdown
from fieldassembly.outputs import (
    OutputClaim,
    as_claim,
    claim_output_directory,
    output_directory,
    record_outputs,
    remove_previous_outputs,
    write_json_atomic,
    write_text_atomic,
)
from fieldassembly.planning import AssemblyPlan, plan_assembly
from fieldassembly.problem import ROLES, AssemblyProblem
from fieldassembly.errors import MonteCarloError, OutputError, ScenarioError, ViewerDataError
from fieldassembly.montecarlo.runner import parse_grid
from fieldassembly.outputs import new_file_path, to_jsonable
from fieldassembly.scenario import (
    DEFAULT_EXAMPLE,
    MAX_TRIALS,
    Scenario,
    example_text,
    list_examples,
    load_example,
    load_scenario,
    parse_scenario,
)
from fieldassembly.shapes import make_shape
from fieldassembly.uncertainty.assembly import UncertaintyReport, analyze_section

__all__ = [
    "load",
    "plan_scenario",
    "ValidationOutcome",
    "validate_scenario",
    "example_listing",
    "export_example",
    "shape_from_spec",
    "check_run_options",
    "claim_output_directory",
    "parse_grid",
    "to_jsonable",
    "OUTPUT_FILES",
    "RunOutcome",
    "build_report",
    "run_assembly",
    "ViewOutcome",
    "rebuild_viewer",
    "MAX_FAILURE_PAGES",
    "PreimageOutcome",
    "run_preimage",
    "OrientOutcome",
    "run_orient",
    "scenario_uncertainty",
    "monte_carlo_spec",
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

OUTPUT_FILES = ("report.json", "viewer.html", "snapshots.png", "fields.png", "trajectory.png", "assembly.gif")
VIEWER_PAGE = "viewer.html"
STORE = "results.sqlite"
STORE_FILES = (STORE, STORE + "-journal")


# ----------------------------------------------------------------------------------------------
# scenarios, examples and shapes
# ----------------------------------------------------------------------------------------------


def load(path: str | Path | None = None, example: str | None = None) -> Scenario:
    """A scenario file, or a built-in example (the default one when neither is given)."""
    if path is not None and example is not None:
        raise ScenarioError("give either a SCENARIO file or --example NAME, not both")
    if path is not None:
        return load_scenario(path)
    return load_example(example or DEFAULT_EXAMPLE)


def plan_scenario(scenario: Scenario) -> AssemblyPlan:
    """The scenario's plan (``fieldassembly plan``)."""
    return plan_assembly(scenario.to_problem(), scenario.planner_settings())


@dataclass(frozen=True, eq=False)
class ValidationOutcome:
    """A scenario that passed every check, its problem and its plan."""

    scenario: Scenario
    problem: AssemblyProblem
    plan: AssemblyPlan


def validate_scenario(path: str | Path) -> ValidationOutcome:
    """Schema, physical checks and the planner's budgets (``fieldassembly validate``); raises on bad input."""
    scenario = load_scenario(path)
    problem = scenario.to_problem()
    return ValidationOutcome(scenario, problem, plan_assembly(problem, scenario.planner_settings()))


def example_listing() -> tuple[str, dict[str, str]]:
    """The default example's name and every built-in example with its one-line description."""
    return DEFAULT_EXAMPLE, list_examples()


def export_example(name: str, to: str | Path | None = None) -> Path:
    """Write a built-in example's YAML to ``to`` (default ``NAME.yaml``; a folder gets ``NAME.yaml``).

    An existing file is never replaced.
    """
    text = example_text(name)
    target = Path(to) if to is not None else Path(f"{name}.yaml")
    if target.is_dir() and not target.is_symlink():
        target = target / f"{name}.yaml"
    write_text_atomic(new_file_path(target, "--to"), text, exclusive=True)
    return target


def shape_from_spec(spec: str):
    """A library shape from ``NAME`` or ``NAME:key=value,key=value`` (``fieldassembly orient --shape``)."""
    name, _, rest = spec.partition(":")
    params = {}
    for item in filter(None, (p.strip() for p in rest.split(","))):
        key, sep, value = item.partition("=")
        if not sep:
            raise ScenarioError(f"--shape: expected key=value in {item[:40]!r}")
        try:
            params[key.strip()] = float(value)
        except ValueError:
            raise ScenarioError(f"--shape: expected a number for {key.strip()[:40]!r}, got {value[:40]!r}") from None
    return make_shape(name.strip(), **params)


def check_run_options(trials, seed, workers: int, oversubscribe: bool, backend: str, chunk_size) -> None:
    """The Monte Carlo options' budgets (``docs/scenario.md``, Limits), before anything is computed."""
    if trials is not None and not 1 <= trials <= MAX_TRIALS:
        raise MonteCarloError(f"--trials: expected an integer in [1, {MAX_TRIALS}], got {trials}")
    if seed is not None and not 0 <= seed < 2 ** 63:
        raise MonteCarloError(f"--seed: expected an integer in [0, 2^63), got {seed}")
    if chunk_size is not None and not 1 <= chunk_size <= 1_000_000:
        raise MonteCarloError(f"--chunk-size: expected an integer in [1, 1000000], got {chunk_size}")
    if backend not in mc.BACKENDS:
        raise MonteCarloError(f"--backend: expected one of {', '.join(mc.BACKENDS)}, got {backend[:40]!r}")
    cpus = os.cpu_count() or 1
    if workers < 1:
        raise MonteCarloError(f"--workers: expected an integer >= 1, got {workers}")
    if workers > cpus and not oversubscribe:
        raise MonteCarloError(f"--workers: {workers} workers on {cpus} CPUs; use at most {cpus} or add --oversubscribe")
    if workers > 256:
        raise MonteCarloError(f"--workers: expected at most 256, got {workers}")


def scenario_uncertainty(scenario: Scenario, problem: AssemblyProblem, plan: AssemblyPlan,
                         **overrides) -> UncertaintyReport:
    """Section 4 for a scenario's plan; command-line values in ``overrides`` win over the file's."""
    section = None if scenario.uncertainty is None else scenario.uncertainty.model_dump()
    return analyze_section(problem, plan, section, **overrides)


def monte_carlo_spec(scenario: Scenario, **overrides) -> MonteCarloSpec:
    """The scenario's ``monte_carlo`` section as a spec, with ``trials``, ``seed``, ``chunk_size`` overrides."""
    return mc.spec_with(MonteCarloSpec.from_section(scenario.monte_carlo.model_dump()), **overrides)


def _integrator(scenario: Scenario, problem: AssemblyProblem) -> IntegratorSettings:
    return IntegratorSettings(rtol=scenario.integrator.rtol, atol=scenario.integrator.atol,
                              overlap_tolerance=problem.tolerance.overlap)


# ----------------------------------------------------------------------------------------------
# run and preimage
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class RunOutcome:
    """What a run produced: the problem, the plan, the execution, the report and the files."""

    problem: AssemblyProblem
    plan: AssemblyPlan
    result: ExecutionResult
    report: dict
    files: tuple[Path, ...]


def build_report(scenario: Scenario, plan: AssemblyPlan, result: ExecutionResult) -> dict:
    """The content of ``report.json``: scenario echo, plan, stage end states, errors, success, warnings.

    ``contact`` (also under ``execution``) is the contact engine's summary: first contact, impacts with
    points, normals and impulses, the deepest penetration, the pair's final state; None without a
    contact model.
    """
    execution = result.to_dict()
    warnings = list(execution.pop("warnings"))
    warnings.extend(f"plan adjusted: {a}" for a in plan.adjustments)
    return {
        "scenario": scenario.echo(),
        "plan": plan.to_dict(),
        "execution": execution,
        "errors": execution["errors"],
        "contact": execution["contact"],
        "success": result.success,
        "warnings": warnings,
    }


def run_assembly(scenario: Scenario, out: OutputClaim | str | Path | None, figures: bool = True, gif: bool = True,
                 progress: Callable[[str], None] | None = None, viewer: bool = True) -> RunOutcome:
    """Plan, execute and (when ``out`` is given) write every output into ``out``.

    Parameters
    ----------
    scenario : Scenario
    out : OutputClaim, path or None
        Output folder, claimed for ``run`` (a path must be new or empty); its files appear only once
        every one of them is written.
    figures, gif : bool
        Write the PNG figures and the GIF animation.
    progress : callable, optional
        Called with a short description before each step.
    viewer : bool
        Write ``viewer.html``, the interactive page of the run (:mod:`fieldassembly.viz.viewer`).
    """
    say = progress or (lambda message: None)
    claim = None if out is None else as_claim(out, "run")
    problem = scenario.to_problem()
    say("planning")
    plan = plan_assembly(problem, scenario.planner_settings())
    result = execute(problem, plan, _integrator(scenario, problem),
                     progress=lambda i, name: say(f"simulating stage {i + 1}: {name}"))
    report = build_report(scenario, plan, result)
    uncertainty = None
    if scenario.uncertainty is not None:
        say("computing the preimage of the final push")
        uncertainty = scenario_uncertainty(scenario, problem, plan)
        report["uncertainty"] = uncertainty.to_dict()
    files: list[Path] = []
    if claim is not None:
        with output_directory(claim) as tmp:
            write_json_atomic(tmp / "report.json", report)
            names = ["report.json"]
            if viewer:
                from fieldassembly.viz.viewer import build_viewer_data, write_viewer

                say(f"writing {VIEWER_PAGE}")
                write_viewer(build_viewer_data(problem, plan, result), tmp / VIEWER_PAGE)
                names.append(VIEWER_PAGE)
            if figures:
                from fieldassembly.viz.assembly import animate_assembly, plot_fields, plot_snapshots, plot_trajectory

                say("drawing snapshots.png")
                plot_snapshots(problem, plan, result, tmp / "snapshots.png")
                say("drawing fields.png")
                plot_fields(problem, plan, tmp / "fields.png")
                say("drawing trajectory.png")
                plot_trajectory(problem, plan, result, tmp / "trajectory.png")
                names += ["snapshots.png", "fields.png", "trajectory.png"]
                if uncertainty is not None:
                    from fieldassembly.viz.uncertainty import plot_figure6

                    say("drawing preimage.png")
                    plot_figure6(uncertainty, tmp / "preimage.png", f"{problem.name}: motion uncertainty at the final push")
                    names.append("preimage.png")
                if gif:
                    say("rendering assembly.gif")
                    animate_assembly(problem, plan, result, tmp / "assembly.gif")
                    names.append("assembly.gif")
        files = [claim.path / n for n in names]
    return RunOutcome(problem, plan, result, report, tuple(files))


MAX_REPORT_BYTES = 64 * 1024 * 1024
"""Largest report.json ``view`` reads (a run's report is some tens of kilobytes)."""

REPLAY_TOLERANCE = 1e-9
"""How closely ``view``'s re-execution must reproduce every stage end pose of the report: angles in
radians, positions relative to the workspace size (the same code gives the same numbers)."""


@dataclass(frozen=True, eq=False)
class ViewOutcome:
    """What ``fieldassembly view`` did: the run re-executed from its report, and the page written.

    Attributes
    ----------
    report_path : Path
    problem, plan, result
        The scenario's problem and plan, and their re-execution.
    difference : float
        Largest difference of a stage end pose from the report's (positions over the workspace size,
        angles in radians); at most :data:`REPLAY_TOLERANCE`.
    page : Path
        The viewer page written.
    """

    report_path: Path
    problem: AssemblyProblem
    plan: AssemblyPlan
    result: ExecutionResult
    difference: float
    page: Path


def _read_report(path: Path) -> dict:
    """A run's report.json: a regular UTF-8 JSON file with the scenario echo and the execution."""
    try:
        info = os.stat(path)
    except OSError as exc:
        raise ViewerDataError(f"{path}: cannot read the report ({exc.strerror or exc})") from None
    if not stat.S_ISREG(info.st_mode):
        raise ViewerDataError(f"{path}: is not a regular file; expected the report.json of 'fieldassembly run' "
                              "or the folder holding it")
    if info.st_size > MAX_REPORT_BYTES:
        raise ViewerDataError(f"{path}: is {info.st_size} bytes; a run report has at most {MAX_REPORT_BYTES}")
    try:
        report = json.loads(path.read_bytes().decode("utf-8"))
    except OSError as exc:
        raise ViewerDataError(f"{path}: cannot read the report ({exc.strerror or exc})") from None
    except (UnicodeDecodeError, ValueError) as exc:
        raise ViewerDataError(f"{path}: is not a JSON report ({str(exc)[:80]})") from None
    stages = report.get("execution", {}).get("stages") if isinstance(report, dict) else None
    if not (isinstance(report.get("scenario") if isinstance(report, dict) else None, dict)
            and isinstance(stages, list) and stages
            and all(isinstance(s, dict) and isinstance(s.get("end_poses"), dict) for s in stages)):
        raise ViewerDataError(f"{path}: is not a report of 'fieldassembly run' (expected the keys scenario and "
                              "execution.stages[].end_poses)")
    return report


def _replay_difference(path: Path, report: dict, problem: AssemblyProblem, result: ExecutionResult) -> float:
    """The largest difference of a re-executed stage end pose from the report's; raises beyond the tolerance."""
    stages = report["execution"]["stages"]
    names = [s.get("name") for s in stages]
    if names != [s.name for s in result.stages]:
        raise ViewerDataError(f"{path}: the report's stages {names} are not those its scenario plans now "
                              f"({[s.name for s in result.stages]}); run 'fieldassembly run' again")
    scale = max(problem.workspace.width, problem.workspace.height)
    worst = 0.0
    for i, (stage, ran) in enumerate(zip(stages, result.stages)):
        for role in ROLES:
            where = f"execution.stages[{i}].end_poses.{role}"
            try:
                recorded = np.asarray(stage["end_poses"][str(role)], dtype=float).reshape(3)
            except (KeyError, TypeError, ValueError):
                raise ViewerDataError(f"{path}: {where}: expected a pose [x, y, theta]") from None
            pose = ran.end_poses[role].as_array()
            difference = max(float(np.abs(pose[:2] - recorded[:2]).max()) / scale, abs(float(pose[2] - recorded[2])))
            if not difference <= REPLAY_TOLERANCE:
                raise ViewerDataError(f"{path}: {where}: the run re-executed from the report's scenario ends at "
                                      f"{pose.tolist()}, the report says {recorded.tolist()} (a difference of "
                                      f"{difference:.3g}, allowed {REPLAY_TOLERANCE:g}); the report comes from "
                                      "another version or was edited: run 'fieldassembly run' again")
            worst = max(worst, difference)
    return worst


def rebuild_viewer(source: str | Path, out: str | Path | None = None, overwrite: bool = False,
                   progress: Callable[[str], None] | None = None) -> ViewOutcome:
    """Rebuild a run's ``viewer.html`` from its outputs (``fieldassembly view``).

    The report records the scenario (its echo); the run is planned and executed again from it, and
    every stage end pose must equal the report's to :data:`REPLAY_TOLERANCE` before anything is
    written.

    Parameters
    ----------
    source : path
        A folder written by ``fieldassembly run``, or its ``report.json``.
    out : path, optional
        Where to write the page; it must not exist. By default ``viewer.html`` in the run's folder,
        which must be a folder of ``run``'s outputs (its manifest): the page is recorded there.
    overwrite : bool
        Replace the run folder's own earlier ``viewer.html`` (never anything else).
    progress : callable, optional
        Called with a short description before each step.

    Raises
    ------
    ViewerDataError
        Not a run report, or a report its re-execution does not reproduce.
    OutputError
        The page's place is refused (see :mod:`fieldassembly.outputs`).
    ScenarioError
        The report's scenario is not a valid scenario (the message has its key path).
    """
    say = progress or (lambda message: None)
    source = Path(source)
    path = source / "report.json" if source.is_dir() else source
    report = _read_report(path)
    claim = None
    if out is None:
        folder = path.parent
        try:
            claim = claim_output_directory(folder, "run", overwrite=True)
        except OutputError as exc:
            raise OutputError(f"{folder}: {VIEWER_PAGE} is written into a folder of 'fieldassembly run' outputs, and "
                              f"this one is refused ({exc}); give --out FILE.html to write the page elsewhere") from None
        page = folder / VIEWER_PAGE
        if (page.exists() or page.is_symlink()) and not overwrite:
            raise OutputError(f"{page}: already exists (this run's viewer page); add --overwrite to replace it")
    else:
        page = new_file_path(out, "--out")
    scenario = parse_scenario(report["scenario"], source=f"{path}: scenario")
    problem = scenario.to_problem()
    say("planning")
    plan = plan_assembly(problem, scenario.planner_settings())
    result = execute(problem, plan, _integrator(scenario, problem),
                     progress=lambda i, name: say(f"simulating stage {i + 1}: {name}"))
    difference = _replay_difference(path, report, problem, result)
    from fieldassembly.viz.viewer import build_viewer_data, render_viewer_html

    say(f"writing {page.name}")
    text = render_viewer_html(build_viewer_data(problem, plan, result))
    if claim is not None:
        record_outputs(claim, [VIEWER_PAGE])
        write_text_atomic(page, text)
    else:
        write_text_atomic(page, text, exclusive=True)
    return ViewOutcome(path, problem, plan, result, difference, page)


@dataclass(frozen=True, eq=False)
class PreimageOutcome:
    """What ``fieldassembly preimage`` produced: the plan, section 4's report, and the files."""

    plan: AssemblyPlan
    report: UncertaintyReport
    files: tuple[Path, ...]


def run_preimage(scenario: Scenario, out: OutputClaim | str | Path | None, figure: bool = True,
                 **overrides) -> PreimageOutcome:
    """Plan the scenario and run section 4 on its final push; write ``report.json`` and ``preimage.png``.

    ``out`` is an output folder (claimed for ``preimage``) or None. ``overrides`` are
    ``position_uncertainty``, ``orientation_uncertainty``, ``velocity_uncertainty`` and ``friction``
    (None: take the scenario's).
    """
    claim = None if out is None else as_claim(out, "preimage")
    problem = scenario.to_problem()
    plan = plan_assembly(problem, scenario.planner_settings())
    report = scenario_uncertainty(scenario, problem, plan, **overrides)
    files: list[Path] = []
    if claim is not None:
        with output_directory(claim) as tmp:
            write_json_atomic(tmp / "report.json", {"scenario": scenario.echo(), "plan": plan.to_dict(),
                                                    "uncertainty": report.to_dict()})
            names = ["report.json"]
            if figure:
                from fieldassembly.viz.uncertainty import plot_figure6

                plot_figure6(report, tmp / "preimage.png", f"{problem.name}: motion uncertainty at the final push")
                names.append("preimage.png")
        files = [claim.path / n for n in names]
    return PreimageOutcome(plan, report, tuple(files))


# ----------------------------------------------------------------------------------------------
# orient
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class OrientOutcome:
    """The comparison of orientation strategies for one part, its rows, and the files written."""

    comparison: OrientationComparison
    rows: list
    files: tuple[Path, ...]

    def to_dict(self) -> dict:
        return {"part": self.comparison.part.name, "target": self.comparison.target_theta, "strategies": self.rows}


def run_orient(part, target: float, damping: float, out: OutputClaim | str | Path | None) -> OrientOutcome:
    """Compare curl, squeeze, elliptic and radial plus gravity at orienting ``part``; write the table and figure."""
    claim = None if out is None else as_claim(out, "orient")
    comparison = orientation_strategies(part, target, damping=damping)
    rows = [{"strategy": s.strategy, "reaches_target": s.reaches_target, "coverage": s.coverage,
             "outcomes": s.outcomes, "steps": s.steps, "duration": s.duration, "needs_sensing": s.needs_sensing,
             "from_orientations": [list(iv) for iv in s.from_orientations], "note": s.note}
            for s in comparison.strategies]
    outcome = OrientOutcome(comparison, rows, ())
    if claim is None:
        return outcome
    from fieldassembly.viz.orientation import plot_orientation_landscapes

    with output_directory(claim) as tmp:
        write_text_atomic(tmp / "strategies.md", strategies_markdown({part.name: comparison}))
        write_json_atomic(tmp / "strategies.json", outcome.to_dict())
        plot_orientation_landscapes(part).savefig(tmp / "orientation.png")
    files = tuple(claim.path / n for n in ("strategies.md", "strategies.json", "orientation.png"))
    return OrientOutcome(comparison, rows, files)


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
        The run's settings (:func:`fieldassembly.montecarlo.runner.run_settings`).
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
    given = {"trials": trials, "seed": seed, "chunk_size": chunk_size}
    if spec is None:
        spec = monte_carlo_spec(scenario, **given)
    else:
        spec = mc.spec_with(spec, **given)
        given = {k: getattr(spec, k) for k in given}
    store = claim.path / STORE
    stored = 0
    if resume:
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
    context = mc.RunContext(problem, scenario.planner_settings(), spec, scenario.echo())
    # plan every distinct point now, so that a bad value is one line before anything is written
    seen = set()
    for point in mc.grid_points(grids):
        key = point.get("damping")
        if key in seen:
            continue
        seen.add(key)
        try:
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
        ``overwrite`` (:func:`fieldassembly.outputs.claim_output_directory`).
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


@dataclass(frozen=True, eq=False)
class MonteCarloOutcome:
    """A finished Monte Carlo run: its summary, the guarantee counts, and the files written.

    Attributes
    ----------
    summary : MonteCarloSummary
    guarantee : dict or None
        Section 4's counts (``applies``, ``model``, ``margin``, ``inside``, ``inside_succeeded``,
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
                   viewers: bool = True) -> MonteCarloOutcome:
    """Run ``job.spec.trials`` trials of the scenario's plan into ``OUT/results.sqlite``.

    Also writes ``OUT/summary.json`` (success rate, Wilson 95% interval, failure breakdown),
    ``OUT/histograms.png`` (final errors) and, for a guaranteed plan, every counterexample as a
    scenario file in ``OUT/counterexamples``. With ``viewers``, each saved counterexample gets a
    viewer page beside its file (``counterexamples/trial_N.html``) and the first
    :data:`MAX_FAILURE_PAGES` failed trials of each failure cause get one in ``OUT/failed_trials``:
    at most 20 + 2 x 7 pages. An interrupted run keeps every finished chunk; the same command with
    ``--resume`` continues it.
    """
    if backend not in mc.BACKENDS:
        raise MonteCarloError(f"--backend: expected one of {', '.join(mc.BACKENDS)}, got {backend!r}")
    scenario, spec, out = job.scenario, job.spec, job.claim.path
    store = _start(job)
    try:
        started = time.perf_counter()
        computed = mc.run_points(job.context, store, None, workers, backend, scheduler, on_chunk)
        elapsed = time.perf_counter() - started
        summary = mc.summarize(store, 0)
        written = ["summary.json"]
        guarantee = None
        if job.report is not None:
            guarantee = _guarantee(job, store)
            written += [str(Path(p).relative_to(out)) for p in guarantee["counterexamples"]]
        pages = _trial_pages(job, store, guarantee) if viewers else []
        written += [page["page"] for page in pages]
        outcome = MonteCarloOutcome(out / STORE, summary, guarantee, spec.seed, computed, elapsed, (), tuple(pages))
        files = [out / STORE, write_json_atomic(out / "summary.json", outcome.to_dict())]
        if figures:
            from fieldassembly.viz.montecarlo import plot_error_histograms

            files.append(plot_error_histograms(store.read(0, ("success", "position_error", "orientation_error")),
                                               spec, out / "histograms.png",
                                               scenario.tolerance.position, scenario.tolerance.orientation))
            written.append("histograms.png")
        record_outputs(job.claim, list(STORE_FILES) + written)
        return MonteCarloOutcome(out / STORE, summary, guarantee, spec.seed, computed, elapsed, tuple(files),
                                 tuple(pages))
    finally:
        store.close()


MAX_FAILURE_PAGES = 2
"""Viewer pages ``montecarlo`` writes per failure cause (besides one per saved counterexample)."""


def _trial_pages(job: MonteCarloJob, store: ResultStore, guarantee: dict | None) -> list[dict]:
    """Viewer pages of the saved counterexamples and of the first failed trials of each cause.

    Each trial is re-executed alone, from its own draws (:func:`~fieldassembly.montecarlo.sampling.trial_plan`),
    by the exact engine (with the contact model where the scenario has one), so a page shows that
    execution and, in its warnings, the batch engine's verdict. Runs on actuator arrays get no pages:
    the viewer draws affine fields only.
    """
    from fieldassembly.montecarlo.sampling import draw_trials, trial_plan, trial_problem
    from fieldassembly.viz.viewer import build_viewer_data, render_viewer_html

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
        result = execute(problem, plan, _integrator(job.scenario, problem))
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
              on_chunk: Callable[[int, int], None] | None = None) -> SweepOutcome:
    """Monte Carlo runs over a parameter grid; writes a robustness map and a table.

    Outputs in ``OUT``: ``results.sqlite`` (every trial, keyed by grid point), ``sweep.csv`` and
    ``sweep.json`` (one row per point: parameters, success rate, Wilson interval, failure causes,
    plan feasibility) and ``robustness_map.png``.
    """
    if backend not in mc.BACKENDS:
        raise MonteCarloError(f"--backend: expected one of {', '.join(mc.BACKENDS)}, got {backend!r}")
    scenario, spec, grids, out = job.scenario, job.spec, job.grids, job.claim.path
    store = _start(job)
    try:
        mc.run_points(job.context, store, grids, workers, backend, scheduler, on_chunk)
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
        from fieldassembly.viz.montecarlo import plot_robustness_map

        grid_desc = [[n, list(map(float, v))] for n, v in grids]
        files = [out / STORE, write_text_atomic(out / "sweep.csv", csv),
                 write_json_atomic(out / "sweep.json", {"grid": grid_desc, "points": rows, "seed": spec.seed,
                                                         "trials_per_point": spec.trials})]
        rates = np.array([r["success_rate"] for r in rows])
        files.append(plot_robustness_map([(n, v) for n, v in grids], rates, out / "robustness_map.png",
                                         f"{scenario.name}: success rate, {spec.trials} trials per point"))
        record_outputs(job.claim, list(STORE_FILES) + ["sweep.csv", "sweep.json", "robustness_map.png"])
        return SweepOutcome(out / STORE, rows, tuple(files))
    finally:
        store.close()


def interrupted_message(job: MonteCarloJob) -> str:
    """The one line an interrupted Monte Carlo job ends with: what is stored and how to go on."""
    total = job.spec.trials * job.points
    done = mc.stored_trials(job.store_path) if job.store_path.is_file() else 0
    return (f"interrupted: {done} of {total} trials are stored in {job.claim.path}; run the same command with "
            "--resume to continue")
