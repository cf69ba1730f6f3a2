"""The ``fieldassembly`` command: argument parsing only; every command calls one job of :mod:`fieldassembly.app.jobs`.

Exit codes (the contract, also in the README and tested for every command):

* 0 — success;
* 1 — a valid problem whose assembly fails (``run``), whose plan is not feasible (``plan``), or a
  Monte Carlo run below its ``--min-success`` threshold;
* 2 — bad input, bad usage or an environment problem (unreadable, unwritable, not UTF-8, too
  large, an output folder that holds a user's files); one line on stderr, nothing written;
* 3 — an internal error (a bug): one line saying so; ``--debug`` shows the traceback;
* 130 — interrupted (Ctrl-C, SIGTERM or SIGHUP); one line, saying how to resume where that applies.

No traceback reaches the user unless ``--debug`` is given. Progress goes to stderr, so ``--json``
output on stdout stays machine-readable. What reaches the terminal from user input (a part's name,
a path) has its control characters removed, and never passes through rich's markup. Numerical
warnings (overflow, invalid values) are collected and reported once, in one line: after the output,
or at the end of the error line.
"""

from __future__ import annotations

import atexit
import functools
import json
import math
import os
import re
import signal
import sys
import traceback
import warnings
from pathlib import Path
from typing import Optional

import typer
from rich.console import Console
from rich.text import Text
from typer.exceptions import TyperException

from fieldassembly.app import jobs
from fieldassembly.errors import FieldAssemblyError
from fieldassembly.interrupts import STOPPING_SIGNALS, clear_stop, request_stop

app = typer.Typer(
    name="fieldassembly",
    help="Plan, simulate and verify two-part assembly with programmable force fields.",
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
)
_CONTROL = re.compile("[\x00-\x08\x0b-\x1f\x7f-\x9f\u200e\u200f\u2028\u2029\u202a-\u202e\u2066-\u2069]")
"""Characters that move the cursor, recolour or reorder the terminal: C0 and C1 controls (tab and newline
excepted), DEL, and the bidirectional overrides."""


def clean(text: str) -> str:
    """``text`` without terminal control characters (:data:`_CONTROL`): user strings reach the terminal inert.

    >>> clean("peg\\x1b[31m\\r")
    'peg[31m'
    """
    return _CONTROL.sub("", text)


class _Console(Console):
    """A console whose printed text never carries control characters."""

    def print(self, *objects, **kwargs):  # type: ignore[override]
        super().print(*(clean(o) if isinstance(o, str) else o for o in objects), **kwargs)


err = _Console(stderr=True, highlight=False, soft_wrap=True)
out = _Console(highlight=False, soft_wrap=True)

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_USER_ERROR = 2
EXIT_INTERNAL = 3
EXIT_INTERRUPTED = 130
MESSAGE_LIMIT = 600


class UserError(Exception):
    """Bad usage found by the command line itself; one line and exit code 2."""


class Interrupted(Exception):
    """A command stopped by Ctrl-C or SIGTERM; its message says what was kept and how to go on."""


_state = {"debug": False}


def _command(func):
    """Register a command; Ctrl-C inside it ends in one line and exit 130 (see :func:`main`)."""
    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        try:
            return func(*args, **kwargs)
        except KeyboardInterrupt:
            raise Interrupted("interrupted; nothing was written") from None
    return app.command(name=func.__name__)(wrapper)


@app.callback()
def _options(debug: bool = typer.Option(False, "--debug", help="Show the traceback of any error.")) -> None:
    """Plan, simulate and verify two-part assembly with programmable force fields."""
    _state["debug"] = debug


def _status(message: str):
    return err.status(Text(clean(message)), spinner="dots")


def _show(status):
    """A progress callback that shows a job's message as plain text (never as rich markup)."""
    return lambda message: status.update(Text(clean(str(message))))


ScenarioArg = typer.Argument(None, help="Scenario file (.yaml, .yml or .toml). Omit to use the default example.",
                             show_default=False)
ExampleOpt = typer.Option(None, "--example", "-e", help="Use a built-in example instead of a file.")
JsonOpt = typer.Option(False, "--json", help="Print machine-readable JSON on stdout.")
OverwriteOpt = typer.Option(False, "--overwrite",
                            help="Replace this command's own earlier outputs in --out (never anything else).")
ViewerOpt = typer.Option(True, "--viewer/--no-viewer", help="Write the interactive viewer page(s), one HTML file each.")


def _print_json(data) -> None:
    out.print_json(json.dumps(jobs.to_jsonable(data)), ensure_ascii=True)


@_command
def run(scenario: Optional[Path] = ScenarioArg, example: Optional[str] = ExampleOpt,
        out_dir: Path = typer.Option(Path("out"), "--out", "-o", help="Output folder (new, empty, or --overwrite)."),
        overwrite: bool = OverwriteOpt,
        gif: bool = typer.Option(True, "--gif/--no-gif", help="Render assembly.gif."),
        viewer: bool = ViewerOpt,
        as_json: bool = JsonOpt) -> None:
    """Plan, execute and write report.json, viewer.html, snapshots.png, fields.png, trajectory.png and assembly.gif."""
    sc = jobs.load(scenario, example)
    claim = jobs.claim_output_directory(out_dir, "run", overwrite=overwrite)
    with _status("starting") as status:
        outcome = jobs.run_assembly(sc, claim, gif=gif, progress=_show(status), viewer=viewer)
    if as_json:
        _print_json(outcome.report)
    else:
        out.print(outcome.plan.table(), markup=False)
        res = outcome.result
        verdict = "SUCCESS" if res.success else f"FAILURE ({res.failure})"
        out.print(f"\nresult: {verdict}; final error {res.errors.position:.3e} (position), "
                  f"{res.errors.orientation:.3e} rad (orientation); tolerance "
                  f"{outcome.problem.tolerance.position:g} / {outcome.problem.tolerance.orientation:g}", markup=False)
        loop = res.feedback
        if loop is not None:
            names = ", ".join(c["name"] for c in loop.corrections) or "none"
            out.print(f"closed loop: {len(loop.sensings)} sensings, {loop.correction_count} corrections ({names}) "
                      f"taking {loop.correction_time:.4g} of the total {loop.total_time:.4g}", markup=False)
        for w in outcome.report["warnings"]:
            out.print(f"warning: {w}", markup=False)
        out.print(f"wrote {', '.join(str(f) for f in outcome.files)}", markup=False)
    if not outcome.result.success:
        raise typer.Exit(EXIT_FAILED)


@_command
def view(source: Path = typer.Argument(..., help="A folder written by 'fieldassembly run', or its report.json."),
         out_file: Optional[Path] = typer.Option(None, "--out", "-o", help="Write the page here instead (a new "
                                                                         "file) of viewer.html in the run's folder."),
         overwrite: bool = typer.Option(False, "--overwrite", help="Replace the run folder's own viewer.html.")) -> None:
    """Rebuild viewer.html from a run's outputs: re-executes the report's scenario and checks it matches."""
    with _status("starting") as status:
        outcome = jobs.rebuild_viewer(source, out_file, overwrite=overwrite, progress=_show(status))
    out.print(f"re-executed {outcome.report_path}: every stage end pose within {outcome.difference:.1e} of the "
              f"report; wrote {outcome.page}", markup=False)


@_command
def plan(scenario: Optional[Path] = ScenarioArg, example: Optional[str] = ExampleOpt,
         as_json: bool = JsonOpt) -> None:
    """Print the plan as a table in the spirit of the paper's Table 1 (exit 1 when it is not feasible)."""
    loaded = jobs.load(scenario, example)
    result = jobs.plan_scenario(loaded)
    plans = jobs.compare_strategies(loaded)
    if as_json:
        _print_json({**result.to_dict(), "strategies": {name: {"total_duration": p.total_duration,
                                                               "feasible": p.feasible}
                                                        for name, p in plans.items()}})
    else:
        out.print(result.table(), markup=False)
        out.print(jobs.strategies_line(plans), markup=False)
    if not result.feasible:
        raise typer.Exit(EXIT_FAILED)


@_command
def validate(scenario: Path = typer.Argument(..., help="Scenario file to check.")) -> None:
    """Check a scenario file: schema, polygons, half planes, overlaps, the workspace and the budgets."""
    checked = jobs.validate_scenario(scenario)
    feasible = "feasible" if checked.plan.feasible else f"not feasible ({checked.plan.reason})"
    out.print(f"{scenario}: valid scenario '{checked.scenario.name}' (inserting part in the "
              f"{checked.problem.inserting_side} half plane); plan {feasible}", markup=False)


@_command
def examples(export: Optional[str] = typer.Option(None, "--export", help="Write this example out as a file."),
             to: Optional[Path] = typer.Option(None, "--to", help="Where --export writes (default NAME.yaml); "
                                                                  "an existing file is never replaced."),
             as_json: bool = JsonOpt) -> None:
    """List the built-in examples, or export one to edit."""
    if export is not None:
        target = jobs.export_example(export, to)
        out.print(f"wrote {target}", markup=False)
        return
    default, listing = jobs.example_listing()
    if as_json:
        out.print_json(json.dumps({"default": default, "examples": listing}))
        return
    width = max(len(n) for n in listing)
    for name, desc in listing.items():
        mark = "*" if name == default else " "
        out.print(f"{mark} {name.ljust(width)}  {desc}", markup=False)
    out.print("(* the default scenario)", markup=False)


@_command
def preimage(scenario: Optional[Path] = ScenarioArg, example: Optional[str] = ExampleOpt,
             position_uncertainty: Optional[float] = typer.Option(None, "--position-uncertainty", "-r",
                                                                  help="r, radius of the position disk."),
             orientation_uncertainty: Optional[float] = typer.Option(None, "--orientation-uncertainty",
                                                                     help="phi, orientation half-width (rad)."),
             velocity_uncertainty: Optional[float] = typer.Option(None, "--velocity-uncertainty",
                                                                  help="eps, velocity cone half-angle (rad)."),
             friction: Optional[float] = typer.Option(None, "--friction", help="mu, Coulomb coefficient (0)."),
             out_dir: Path = typer.Option(Path("preimage"), "--out", "-o", help="Output folder."),
             overwrite: bool = OverwriteOpt,
             as_json: bool = JsonOpt) -> None:
    """Section 4: C-obstacle, goal kernel, Erdmann preimage of the final push, and the guarantee."""
    sc = jobs.load(scenario, example)
    claim = jobs.claim_output_directory(out_dir, "preimage", overwrite=overwrite)
    with _status("computing the preimage"):
        outcome = jobs.run_preimage(sc, claim, position_uncertainty=position_uncertainty,
                                    orientation_uncertainty=orientation_uncertainty,
                                    velocity_uncertainty=velocity_uncertainty, friction=friction)
    d = outcome.report.to_dict()
    if as_json:
        _print_json(d)
        return
    m = d["model"]
    out.print(f"model: r = {m['position_uncertainty']:.4g}, phi = {m['orientation_uncertainty']:.4g}, "
              f"eps = {m['velocity_uncertainty']:.4g}, mu = {m['friction']:.4g}", markup=False)
    out.print(f"delta = {d['size_difference_rate']:.4g}: {d['classification']} assembly", markup=False)
    out.print(("GUARANTEED" if d["guaranteed"] else "NOT GUARANTEED") + f": {d['reason']}", markup=False)
    out.print(f"wrote {', '.join(str(f) for f in outcome.files)}", markup=False)


@_command
def orient(scenario: Optional[Path] = typer.Argument(None, help="Scenario file whose part to orient.",
                                                     show_default=False),
           example: Optional[str] = ExampleOpt,
           part_role: str = typer.Option("inserting", "--part", help="inserting or inserted (with a scenario)."),
           shape: Optional[str] = typer.Option(None, "--shape", help="A library shape: NAME or NAME:key=value,..."),
           target: float = typer.Option(..., "--target", help="Target orientation of the part's frame (rad)."),
           damping: float = typer.Option(1.0, "--damping", help="Damping k for the comparison."),
           out_dir: Optional[Path] = typer.Option(None, "--out", "-o", help="Write orientation.png and strategies.md."),
           overwrite: bool = OverwriteOpt,
           as_json: bool = JsonOpt) -> None:
    """Compare curl, squeeze, elliptic and radial-plus-gravity fields at orienting one part."""
    if not math.isfinite(target):
        raise UserError(f"--target: expected a finite angle in radians, got {target}")
    if not (math.isfinite(damping) and 1e-6 <= damping <= 1e6):
        raise UserError(f"--damping: expected a number in [1e-06, 1e+06], got {damping}")
    if shape is not None:
        if scenario is not None or example is not None:
            raise UserError("give either --shape or a scenario (file or --example), not both")
        part = jobs.shape_from_spec(shape)
    else:
        if part_role not in ("inserting", "inserted"):
            raise UserError(f"--part: expected 'inserting' or 'inserted', got {part_role[:40]!r}")
        part = jobs.load(scenario, example).build_part(part_role)
    claim = None if out_dir is None else jobs.claim_output_directory(out_dir, "orient", overwrite=overwrite)
    with _status(f"comparing strategies for {part.name}"):
        outcome = jobs.run_orient(part, target, damping, claim)
    if as_json:
        _print_json(outcome.to_dict())
        return
    comparison = outcome.comparison
    out.print(f"{part.name}: symmetry {comparison.symmetry}, hull symmetry {comparison.hull_symmetry}, "
              f"squeeze period {comparison.squeeze_period:.4f} rad; target {target:.4g} rad", markup=False)
    for r in outcome.rows:
        duration = "-" if r["duration"] is None else f"{r['duration']:.2f}"
        out.print(f"  {r['strategy']:15s} reaches={str(r['reaches_target']):5s} coverage={100 * r['coverage']:5.1f}% "
                  f"outcomes={r['outcomes']} steps={r['steps']} time={duration} sensing={r['needs_sensing']}",
                  markup=False)
    if outcome.files:
        out.print(f"wrote {', '.join(str(f) for f in outcome.files)}", markup=False)


def _progress(total: int, label: str):
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    class Rate(TextColumn):
        def render(self, task):
            speed = task.finished_speed or task.speed
            return f"{speed:,.0f} trials/s" if speed else "… trials/s"

    progress = Progress(TextColumn(label), BarColumn(), MofNCompleteColumn(), Rate(""), TextColumn("eta"),
                        TimeRemainingColumn(), TimeElapsedColumn(), console=err, transient=False)
    task = progress.add_task(label, total=total)
    return progress, (lambda point, n: progress.advance(task, n))


MonteCarloOptions = dict(
    trials=typer.Option(None, "--trials", "-n", help="Number of trials (default: the scenario's monte_carlo.trials)."),
    seed=typer.Option(None, "--seed", help="Sweep seed >= 0 (default: monte_carlo.seed)."),
    workers=typer.Option(1, "--workers", "-w", help="Worker processes (local) or local Dask workers; at most the "
                                                    "CPU count unless --oversubscribe."),
    oversubscribe=typer.Option(False, "--oversubscribe", help="Allow more workers than CPUs."),
    backend=typer.Option("local", "--backend", help="local (processes) or dask."),
    scheduler=typer.Option(None, "--scheduler", help="Dask scheduler address, e.g. tcp://host:8786."),
    resume=typer.Option(False, "--resume", help="Continue an interrupted run in the same --out."),
    chunk=typer.Option(None, "--chunk-size", help="Trials per chunk (default: monte_carlo.chunk_size)."),
)


def _run_with_progress(job, total: int, label: str, call):
    progress, advance = _progress(total, label)
    progress.update(progress.task_ids[0], completed=job.stored)
    try:
        with progress:
            return call(advance)
    except KeyboardInterrupt:
        raise Interrupted(jobs.interrupted_message(job)) from None


@_command
def montecarlo(scenario: Optional[Path] = ScenarioArg, example: Optional[str] = ExampleOpt,
               trials: Optional[int] = MonteCarloOptions["trials"], seed: Optional[int] = MonteCarloOptions["seed"],
               out_dir: Path = typer.Option(..., "--out", "-o", help="Output folder."),
               overwrite: bool = OverwriteOpt,
               workers: int = MonteCarloOptions["workers"], oversubscribe: bool = MonteCarloOptions["oversubscribe"],
               backend: str = MonteCarloOptions["backend"],
               scheduler: Optional[str] = MonteCarloOptions["scheduler"], resume: bool = MonteCarloOptions["resume"],
               chunk_size: Optional[int] = MonteCarloOptions["chunk"],
               min_success: Optional[float] = typer.Option(None, "--min-success",
                                                           help="Exit 1 when the success rate is below this."),
               viewer: bool = ViewerOpt,
               as_json: bool = JsonOpt) -> None:
    """Monte Carlo trials of the plan: success rate (Wilson 95%), failure causes, error histograms."""
    jobs.check_run_options(trials, seed, workers, oversubscribe, backend, chunk_size)
    if min_success is not None and not (math.isfinite(min_success) and 0 <= min_success <= 1):
        raise UserError(f"--min-success: expected a number in [0, 1], got {min_success}")
    if resume and overwrite:
        raise UserError("give either --resume or --overwrite, not both")
    sc = jobs.load(scenario, example)
    job = jobs.prepare_montecarlo(sc, out_dir, trials=trials, seed=seed, chunk_size=chunk_size, resume=resume,
                                  overwrite=overwrite)
    # the workers start (and a Dask scheduler answers) before anything is written or the progress bar shows
    with jobs.compute_backend(backend, workers, scheduler) as compute:
        outcome = _run_with_progress(job, job.spec.trials, "trials", lambda advance: jobs.run_montecarlo(
            job, on_chunk=advance, viewers=viewer, compute=compute))
    summary = outcome.summary
    if as_json:
        _print_json(outcome.to_dict())
    else:
        lo, hi = summary.wilson_95
        out.print(f"{summary.successes} of {summary.trials} trials succeeded: rate "
                  f"{summary.success_rate:.4f} (Wilson 95% [{lo:.4f}, {hi:.4f}])", markup=False)
        for cause, count in summary.failures.items():
            out.print(f"  {cause}: {count}", markup=False)
        if summary.contact_trials:
            states = ", ".join(f"{k} {v}" for k, v in sorted(summary.pair_states.items()))
            out.print(f"  finished by the contact engine: {summary.contact_trials} (final pair: {states}; deepest "
                      f"penetration {summary.max_penetration:.2e})", markup=False)
        if outcome.guarantee is not None:
            g = outcome.guarantee
            out.print(f"  started inside the guaranteed disk: {g['inside']}, of which succeeded: "
                      f"{g['inside_succeeded']}", markup=False)
            if g["inside_unmodelled"]:
                out.print(f"  started inside it with final-push errors the guarantee does not model (counted apart): "
                          f"{g['inside_unmodelled']}, of which succeeded: {g['inside_unmodelled_succeeded']}",
                          markup=False)
        out.print(f"wrote {', '.join(str(f) for f in outcome.files)}", markup=False)
        if outcome.viewers:
            folders = sorted({str((job.claim.path / v["page"]).parent) for v in outcome.viewers})
            out.print(f"wrote {len(outcome.viewers)} viewer pages of failed trials in {', '.join(folders)}",
                      markup=False)
    if min_success is not None and summary.success_rate < min_success:
        raise typer.Exit(EXIT_FAILED)


@_command
def sweep(scenario: Optional[Path] = ScenarioArg, example: Optional[str] = ExampleOpt,
          grid: list[str] = typer.Option(..., "--grid", "-g", help="NAME=START:STOP:COUNT or NAME=v1,v2,...; "
                                                                   "give one or two."),
          trials: Optional[int] = MonteCarloOptions["trials"], seed: Optional[int] = MonteCarloOptions["seed"],
          out_dir: Path = typer.Option(Path("sweep"), "--out", "-o", help="Output folder."),
          overwrite: bool = OverwriteOpt,
          workers: int = MonteCarloOptions["workers"], oversubscribe: bool = MonteCarloOptions["oversubscribe"],
          backend: str = MonteCarloOptions["backend"],
          scheduler: Optional[str] = MonteCarloOptions["scheduler"], resume: bool = MonteCarloOptions["resume"],
          chunk_size: Optional[int] = MonteCarloOptions["chunk"], as_json: bool = JsonOpt) -> None:
    """Monte Carlo over a parameter grid: a robustness map (heatmap of the success rate) and a table."""
    jobs.check_run_options(trials, seed, workers, oversubscribe, backend, chunk_size)
    if resume and overwrite:
        raise UserError("give either --resume or --overwrite, not both")
    grids = [jobs.parse_grid(g) for g in grid]
    sc = jobs.load(scenario, example)
    job = jobs.prepare_sweep(sc, grids, out_dir, trials=trials, seed=seed, chunk_size=chunk_size, resume=resume,
                             overwrite=overwrite)
    with jobs.compute_backend(backend, workers, scheduler) as compute:
        outcome = _run_with_progress(job, job.spec.trials * job.points, "sweep", lambda advance: jobs.run_sweep(
            job, on_chunk=advance, compute=compute))
    rows = outcome.points
    if as_json:
        _print_json(rows)
        return
    names = [g[0] for g in grids]
    out.print("  ".join(f"{n:>14s}" for n in names) + "   success   wilson 95%", markup=False)
    for r in rows:
        out.print("  ".join(f"{r[n]:14.6g}" for n in names) +
                  f"   {r['success_rate']:.4f}   [{r['wilson_lo']:.3f}, {r['wilson_hi']:.3f}]", markup=False)
    out.print(f"wrote {', '.join(str(f) for f in outcome.files)}", markup=False)


def _one_line(message: str) -> str:
    text = " ".join(clean(str(message)).split())
    return text if len(text) <= MESSAGE_LIMIT else text[:MESSAGE_LIMIT] + "…"


def _numerical(caught: list) -> list:
    return [w for w in caught if issubclass(w.category, RuntimeWarning)]


def _warnings_note(caught: list) -> str:
    """`` (N numerical warnings, the first: ...)`` for the end of an error line, or nothing."""
    numerical = _numerical(caught)
    if not numerical:
        return ""
    first = numerical[0]
    return (f" ({len(numerical)} numerical warning{'s' if len(numerical) > 1 else ''} on the way, the first: "
            f"{_one_line(str(first.message))[:120]})")


def _report_warnings(caught: list) -> None:
    """One stderr line for the numerical warnings of a command that ended normally, if there were any."""
    numerical = _numerical(caught)
    if numerical:
        print(f"warning: {len(numerical)} numerical warning{'s' if len(numerical) > 1 else ''} (overflow or "
              f"invalid values) during the command, the first: {_one_line(str(numerical[0].message))[:120]} "
              f"({Path(numerical[0].filename).name}:{numerical[0].lineno}); check the results", file=sys.stderr)


def main(argv: Optional[list[str]] = None, *, process: bool = False) -> int:
    """Run the command line and return the exit code (see the module docstring for the contract).

    ``process`` is true where this is the process's entry point (:func:`entry`): once the command has
    ended, a stopping signal is ignored instead of the caller's handlers coming back, so that the process
    exits with the command's own code rather than by the signal's default action.
    """
    args = list(sys.argv[1:] if argv is None else argv)
    _state["debug"] = "--debug" in args
    previous = {sig: signal.getsignal(sig) for sig in STOPPING_SIGNALS}
    on_main_thread = True
    try:
        # Ctrl-C, SIGTERM and SIGHUP all raise KeyboardInterrupt, even when the shell started us with
        # SIGINT ignored (a background job), so that every command stops, cleans up and says so
        # (request_stop also records the signal, so that one whose exception a callback discarded still stops)
        clear_stop()
        for sig in STOPPING_SIGNALS:
            signal.signal(sig, request_stop)
    except ValueError:
        on_main_thread = False
    caught: list = []
    try:
        with warnings.catch_warnings(record=True) as caught:
            # numerical warnings (overflow, invalid values) are collected, and reported once at the end
            warnings.simplefilter("always", RuntimeWarning)
            result = app(args=args, prog_name="fieldassembly", standalone_mode=False)
        _report_warnings(caught)
        return result if isinstance(result, int) else EXIT_OK
    except typer.Exit as exc:
        _report_warnings(caught)
        return exc.exit_code
    except typer.Abort:
        print("interrupted; nothing was written", file=sys.stderr)
        return EXIT_INTERRUPTED
    except TyperException as exc:
        message = exc.format_message()
        if type(exc).__name__ == "NoArgsIsHelpError":
            # the help text has been printed already; no command is bad usage
            return EXIT_USER_ERROR
        command = getattr(getattr(exc, "ctx", None), "command_path", None) or "fieldassembly"
        print(f"error: {_one_line(message)} (see '{command} --help')", file=sys.stderr)
        return EXIT_USER_ERROR
    except (FieldAssemblyError, UserError) as exc:
        if _state["debug"]:
            traceback.print_exc()
        print(f"error: {_one_line(str(exc))}{_warnings_note(caught)}", file=sys.stderr)
        return EXIT_USER_ERROR
    except Interrupted as exc:
        print(_one_line(str(exc)), file=sys.stderr)
        return EXIT_INTERRUPTED
    except KeyboardInterrupt:
        print("interrupted; nothing was written", file=sys.stderr)
        return EXIT_INTERRUPTED
    except MemoryError:
        print("error: out of memory; the input is too large for this machine", file=sys.stderr)
        return EXIT_USER_ERROR
    except OSError as exc:
        if _state["debug"]:
            traceback.print_exc()
        where = f"{exc.filename}: " if getattr(exc, "filename", None) else ""
        print(f"error: {where}{_one_line(exc.strerror or str(exc))}", file=sys.stderr)
        return EXIT_USER_ERROR
    except Exception as exc:  # noqa: BLE001 - the contract: a bug prints one line and exits 3
        if _state["debug"]:
            traceback.print_exc()
        print(f"internal error ({type(exc).__name__}: {_one_line(str(exc))[:200]}); this is a bug in "
              "fieldassembly, please report it with the command and the scenario; --debug shows the traceback",
              file=sys.stderr)
        return EXIT_INTERNAL
    finally:
        if on_main_thread and process:
            for sig in STOPPING_SIGNALS:
                signal.signal(sig, signal.SIG_IGN)
        # the output folders' one-writer locks end with the command (the module is loaded if any was taken)
        outputs = sys.modules.get("fieldassembly.io.outputs")
        if outputs is not None:
            outputs.release_output_locks()
        if on_main_thread and not process:
            for sig, handler in previous.items():
                signal.signal(sig, handler)


def entry() -> None:
    """The ``fieldassembly`` command: :func:`main` as the process's entry point, its code the exit status."""
    try:
        code = main(process=True)
    except KeyboardInterrupt:
        # a stop before main took its handlers (during start-up): nothing was written
        print("interrupted; nothing was written", file=sys.stderr)
        code = EXIT_INTERRUPTED
    if code == EXIT_INTERRUPTED:
        # stopped, and cleaned up: every file closed, the workers gone, the locks released. The exit handlers
        # still run (multiprocessing's unlink the pool's semaphores, 0.4 ms), the interpreter's teardown of its
        # modules does not: with numba and llvmlite loaded it took 0.25-0.7 s after the last line was printed,
        # a third of the stop's time budget under load, and does nothing for the user
        atexit._run_exitfuncs()
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    sys.exit(code)


if __name__ == "__main__":
    entry()
