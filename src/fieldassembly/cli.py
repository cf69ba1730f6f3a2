"""The ``fieldassembly`` command: argument parsing only; the work is done by the library.

Exit codes (the contract, also in the README and tested for every command):

* 0 — success;
* 1 — a valid problem whose assembly fails (``run``), whose plan is not feasible (``plan``), or a
  Monte Carlo run below its ``--min-success`` threshold;
* 2 — bad input, bad usage or an environment problem (unreadable, unwritable, not UTF-8, too
  large, an output folder that holds a user's files); one line on stderr, nothing written;
* 3 — an internal error (a bug): one line saying so; ``--debug`` shows the traceback;
* 130 — interrupted (Ctrl-C or SIGTERM); one line, saying how to resume where that applies.

No traceback reaches the user unless ``--debug`` is given. Progress goes to stderr, so ``--json``
output on stdout stays machine-readable.
"""

from __future__ import annotations

import functools
import json
import math
import os
import signal
import sys
import traceback
import warnings
from pathlib import Path
from typing import Optional

import typer
from rich.console import Console
from typer.exceptions import TyperException

from fieldassembly.errors import FieldAssemblyError
from fieldassembly.outputs import to_jsonable

app = typer.Typer(
    name="fieldassembly",
    help="Plan, simulate and verify two-part assembly with programmable force fields.",
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
)
err = Console(stderr=True, highlight=False, soft_wrap=True)
out = Console(highlight=False, soft_wrap=True)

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


def _load(scenario: Optional[Path], example: Optional[str]):
    from fieldassembly.scenario import DEFAULT_EXAMPLE, load_example, load_scenario

    if scenario is not None and example is not None:
        raise UserError("give either a SCENARIO file or --example NAME, not both")
    if scenario is not None:
        return load_scenario(scenario)
    return load_example(example or DEFAULT_EXAMPLE)


def _status(message: str):
    return err.status(message, spinner="dots")


ScenarioArg = typer.Argument(None, help="Scenario file (.yaml, .yml or .toml). Omit to use the default example.",
                             show_default=False)
ExampleOpt = typer.Option(None, "--example", "-e", help="Use a built-in example instead of a file.")
JsonOpt = typer.Option(False, "--json", help="Print machine-readable JSON on stdout.")
OverwriteOpt = typer.Option(False, "--overwrite",
                            help="Replace this command's own earlier outputs in --out (never anything else).")


@_command
def run(scenario: Optional[Path] = ScenarioArg, example: Optional[str] = ExampleOpt,
        out_dir: Path = typer.Option(Path("out"), "--out", "-o", help="Output folder (new, empty, or --overwrite)."),
        overwrite: bool = OverwriteOpt,
        gif: bool = typer.Option(True, "--gif/--no-gif", help="Render assembly.gif."),
        as_json: bool = JsonOpt) -> None:
    """Plan, execute and write report.json, snapshots.png, fields.png, trajectory.png and assembly.gif."""
    from fieldassembly.outputs import claim_output_directory
    from fieldassembly.runner import run_assembly

    sc = _load(scenario, example)
    claim = claim_output_directory(out_dir, "run", overwrite=overwrite)
    with _status("starting") as status:
        outcome = run_assembly(sc, claim, gif=gif, progress=lambda m: status.update(m))
    if as_json:
        out.print_json(json.dumps(to_jsonable(outcome.report)))
    else:
        out.print(outcome.plan.table(), markup=False)
        res = outcome.result
        verdict = "SUCCESS" if res.success else f"FAILURE ({res.failure})"
        out.print(f"\nresult: {verdict}; final error {res.errors.position:.3e} (position), "
                  f"{res.errors.orientation:.3e} rad (orientation); tolerance "
                  f"{outcome.problem.tolerance.position:g} / {outcome.problem.tolerance.orientation:g}", markup=False)
        for w in outcome.report["warnings"]:
            out.print(f"warning: {w}", markup=False)
        out.print(f"wrote {', '.join(str(f) for f in outcome.files)}", markup=False)
    if not outcome.result.success:
        raise typer.Exit(EXIT_FAILED)


@_command
def plan(scenario: Optional[Path] = ScenarioArg, example: Optional[str] = ExampleOpt,
         as_json: bool = JsonOpt) -> None:
    """Print the plan as a table in the spirit of the paper's Table 1 (exit 1 when it is not feasible)."""
    from fieldassembly.planning import plan_assembly

    sc = _load(scenario, example)
    result = plan_assembly(sc.to_problem(), sc.planner_settings())
    if as_json:
        out.print_json(json.dumps(to_jsonable(result.to_dict())))
    else:
        out.print(result.table(), markup=False)
    if not result.feasible:
        raise typer.Exit(EXIT_FAILED)


@_command
def validate(scenario: Path = typer.Argument(..., help="Scenario file to check.")) -> None:
    """Check a scenario file: schema, polygons, half planes, overlaps, the workspace and the budgets."""
    from fieldassembly.planning import plan_assembly
    from fieldassembly.scenario import load_scenario

    sc = load_scenario(scenario)
    problem = sc.to_problem()
    result = plan_assembly(problem, sc.planner_settings())
    feasible = "feasible" if result.feasible else f"not feasible ({result.reason})"
    out.print(f"{scenario}: valid scenario '{sc.name}' (inserting part in the {problem.inserting_side} half plane); "
              f"plan {feasible}", markup=False)


@_command
def examples(export: Optional[str] = typer.Option(None, "--export", help="Write this example out as a file."),
             to: Optional[Path] = typer.Option(None, "--to", help="Where --export writes (default NAME.yaml); "
                                                                  "an existing file is never replaced."),
             as_json: bool = JsonOpt) -> None:
    """List the built-in examples, or export one to edit."""
    from fieldassembly.outputs import new_file_path, write_text_atomic
    from fieldassembly.scenario import DEFAULT_EXAMPLE, example_text, list_examples

    if export is not None:
        text = example_text(export)
        target = to or Path(f"{export}.yaml")
        if target.is_dir() and not target.is_symlink():
            target = target / f"{export}.yaml"
        write_text_atomic(new_file_path(target, "--to"), text, exclusive=True)
        out.print(f"wrote {target}", markup=False)
        return
    listing = list_examples()
    if as_json:
        out.print_json(json.dumps({"default": DEFAULT_EXAMPLE, "examples": listing}))
        return
    width = max(len(n) for n in listing)
    for name, desc in listing.items():
        mark = "*" if name == DEFAULT_EXAMPLE else " "
        out.print(f"{mark} {name.ljust(width)}  {desc}", markup=False)
    out.print("(* the default scenario)", markup=False)


def _nonnegative_option(name: str, value: Optional[float], upper: float = math.inf) -> None:
    if value is not None and not (math.isfinite(value) and 0 <= value < upper):
        bound = "" if upper == math.inf else f" and < {upper:g}"
        raise UserError(f"{name}: expected a finite number >= 0{bound}, got {value}")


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
    from fieldassembly.outputs import claim_output_directory
    from fieldassembly.runner import run_preimage

    sc = _load(scenario, example)
    claim = claim_output_directory(out_dir, "preimage", overwrite=overwrite)
    with _status("computing the preimage"):
        _, report, files = run_preimage(sc, claim, position_uncertainty=position_uncertainty,
                                        orientation_uncertainty=orientation_uncertainty,
                                        velocity_uncertainty=velocity_uncertainty, friction=friction)
    d = report.to_dict()
    if as_json:
        out.print_json(json.dumps(to_jsonable(d)))
        return
    m = d["model"]
    out.print(f"model: r = {m['position_uncertainty']:.4g}, phi = {m['orientation_uncertainty']:.4g}, "
              f"eps = {m['velocity_uncertainty']:.4g}, mu = {m['friction']:.4g}", markup=False)
    out.print(f"delta = {d['size_difference_rate']:.4g}: {d['classification']} assembly", markup=False)
    out.print(("GUARANTEED" if d["guaranteed"] else "NOT GUARANTEED") + f": {d['reason']}", markup=False)
    out.print(f"wrote {', '.join(str(f) for f in files)}", markup=False)


def _shape_from_spec(spec: str):
    """``NAME`` or ``NAME:key=value,key=value`` of the shape library."""
    from fieldassembly.shapes import make_shape

    name, _, rest = spec.partition(":")
    params = {}
    for item in filter(None, (p.strip() for p in rest.split(","))):
        key, sep, value = item.partition("=")
        if not sep:
            raise UserError(f"--shape: expected key=value in {item[:40]!r}")
        try:
            params[key.strip()] = float(value)
        except ValueError:
            raise UserError(f"--shape: expected a number for {key.strip()[:40]!r}, got {value[:40]!r}") from None
    return make_shape(name.strip(), **params)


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
    from fieldassembly.analysis import orientation_strategies, strategies_markdown
    from fieldassembly.outputs import claim_output_directory

    if not math.isfinite(target):
        raise UserError(f"--target: expected a finite angle in radians, got {target}")
    if not (math.isfinite(damping) and 1e-6 <= damping <= 1e6):
        raise UserError(f"--damping: expected a number in [1e-06, 1e+06], got {damping}")
    if shape is not None:
        if scenario is not None or example is not None:
            raise UserError("give either --shape or a scenario (file or --example), not both")
        part = _shape_from_spec(shape)
    else:
        if part_role not in ("inserting", "inserted"):
            raise UserError(f"--part: expected 'inserting' or 'inserted', got {part_role[:40]!r}")
        part = _load(scenario, example).build_part(part_role)
    claim = None if out_dir is None else claim_output_directory(out_dir, "orient", overwrite=overwrite)
    with _status(f"comparing strategies for {part.name}"):
        comparison = orientation_strategies(part, target, damping=damping)
    rows = [{"strategy": s.strategy, "reaches_target": s.reaches_target, "coverage": s.coverage,
             "outcomes": s.outcomes, "steps": s.steps, "duration": s.duration, "needs_sensing": s.needs_sensing,
             "from_orientations": [list(iv) for iv in s.from_orientations], "note": s.note}
            for s in comparison.strategies]
    files = []
    if claim is not None:
        from fieldassembly.outputs import output_directory, write_json_atomic, write_text_atomic
        from fieldassembly.viz.orientation import plot_orientation_landscapes

        with output_directory(claim) as tmp:
            write_text_atomic(tmp / "strategies.md", strategies_markdown({part.name: comparison}))
            write_json_atomic(tmp / "strategies.json", {"part": part.name, "target": target, "strategies": rows})
            plot_orientation_landscapes(part).savefig(tmp / "orientation.png")
        files = [claim.path / n for n in ("strategies.md", "strategies.json", "orientation.png")]
    if as_json:
        out.print_json(json.dumps(to_jsonable({"part": part.name, "target": target, "strategies": rows})))
        return
    out.print(f"{part.name}: symmetry {comparison.symmetry}, hull symmetry {comparison.hull_symmetry}, "
              f"squeeze period {comparison.squeeze_period:.4f} rad; target {target:.4g} rad", markup=False)
    for r in rows:
        duration = "-" if r["duration"] is None else f"{r['duration']:.2f}"
        out.print(f"  {r['strategy']:15s} reaches={str(r['reaches_target']):5s} coverage={100 * r['coverage']:5.1f}% "
                  f"outcomes={r['outcomes']} steps={r['steps']} time={duration} sensing={r['needs_sensing']}",
                  markup=False)
    if files:
        out.print(f"wrote {', '.join(str(f) for f in files)}", markup=False)


def _progress(total: int, label: str):
    from rich.progress import (BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn,
                               TimeRemainingColumn)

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


def _run_options(trials, seed, workers, oversubscribe, backend, chunk_size) -> int:
    """Check the Monte Carlo options before anything is computed or written; return the worker count."""
    from fieldassembly.montecarlo.runner import BACKENDS
    from fieldassembly.scenario import MAX_TRIALS

    if trials is not None and not 1 <= trials <= MAX_TRIALS:
        raise UserError(f"--trials: expected an integer in [1, {MAX_TRIALS}], got {trials}")
    if seed is not None and not 0 <= seed < 2 ** 63:
        raise UserError(f"--seed: expected an integer in [0, 2^63), got {seed}")
    if chunk_size is not None and not 1 <= chunk_size <= 1_000_000:
        raise UserError(f"--chunk-size: expected an integer in [1, 1000000], got {chunk_size}")
    if backend not in BACKENDS:
        raise UserError(f"--backend: expected one of {', '.join(BACKENDS)}, got {backend[:40]!r}")
    cpus = os.cpu_count() or 1
    if workers < 1:
        raise UserError(f"--workers: expected an integer >= 1, got {workers}")
    if workers > cpus and not oversubscribe:
        raise UserError(f"--workers: {workers} workers on {cpus} CPUs; use at most {cpus} or add --oversubscribe")
    if workers > 256:
        raise UserError(f"--workers: expected at most 256, got {workers}")
    return workers


def _interrupted_run(job, total: int) -> Interrupted:
    from fieldassembly.montecarlo.runner import stored_trials

    done = stored_trials(job.store_path) if job.store_path.is_file() else 0
    return Interrupted(f"interrupted: {done} of {total} trials are stored in {job.claim.path}; run the same command "
                       "with --resume to continue")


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
               as_json: bool = JsonOpt) -> None:
    """Monte Carlo trials of the plan: success rate (Wilson 95%), failure causes, error histograms."""
    from fieldassembly.montecarlo.runner import prepare_montecarlo, run_montecarlo

    workers = _run_options(trials, seed, workers, oversubscribe, backend, chunk_size)
    _nonnegative_option("--min-success", min_success, 1.0 + 1e-12)
    if resume and overwrite:
        raise UserError("give either --resume or --overwrite, not both")
    sc = _load(scenario, example)
    job = prepare_montecarlo(sc, out_dir, trials=trials, seed=seed, chunk_size=chunk_size, resume=resume,
                             overwrite=overwrite)
    progress, advance = _progress(job.spec.trials, "trials")
    progress.update(progress.task_ids[0], completed=job.stored)
    try:
        with progress:
            outcome = run_montecarlo(job, workers=workers, backend=backend, scheduler=scheduler, on_chunk=advance)
    except KeyboardInterrupt:
        raise _interrupted_run(job, job.spec.trials) from None
    summary = outcome.summary
    if as_json:
        out.print_json(json.dumps(to_jsonable(summary)))
    else:
        lo, hi = summary["wilson_95"]
        out.print(f"{summary['successes']} of {summary['trials']} trials succeeded: rate "
                  f"{summary['success_rate']:.4f} (Wilson 95% [{lo:.4f}, {hi:.4f}])", markup=False)
        for cause, count in summary["failures"].items():
            out.print(f"  {cause}: {count}", markup=False)
        if "guarantee" in summary:
            g = summary["guarantee"]
            out.print(f"  started inside the guaranteed disk: {g['inside']}, of which succeeded: "
                      f"{g['inside_succeeded']}", markup=False)
        out.print(f"wrote {', '.join(str(f) for f in outcome.files)}", markup=False)
    if min_success is not None and summary["success_rate"] < min_success:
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
    from fieldassembly.montecarlo.runner import parse_grid, prepare_sweep, run_sweep

    workers = _run_options(trials, seed, workers, oversubscribe, backend, chunk_size)
    if resume and overwrite:
        raise UserError("give either --resume or --overwrite, not both")
    grids = [parse_grid(g) for g in grid]
    if not 1 <= len(grids) <= 2:
        raise UserError(f"--grid: expected one or two grids, got {len(grids)}")
    sc = _load(scenario, example)
    job = prepare_sweep(sc, grids, out_dir, trials=trials, seed=seed, chunk_size=chunk_size, resume=resume,
                        overwrite=overwrite)
    total = job.spec.trials * job.points
    progress, advance = _progress(total, "sweep")
    progress.update(progress.task_ids[0], completed=job.stored)
    try:
        with progress:
            outcome = run_sweep(job, workers=workers, backend=backend, scheduler=scheduler, on_chunk=advance)
    except KeyboardInterrupt:
        raise _interrupted_run(job, total) from None
    rows = outcome.summary["points"]
    if as_json:
        out.print_json(json.dumps(to_jsonable(rows)))
        return
    names = [g[0] for g in grids]
    out.print("  ".join(f"{n:>14s}" for n in names) + "   success   wilson 95%", markup=False)
    for r in rows:
        out.print("  ".join(f"{r[n]:14.6g}" for n in names) +
                  f"   {r['success_rate']:.4f}   [{r['wilson_lo']:.3f}, {r['wilson_hi']:.3f}]", markup=False)
    out.print(f"wrote {', '.join(str(f) for f in outcome.files)}", markup=False)


def _one_line(message: str) -> str:
    text = " ".join(str(message).split())
    return text if len(text) <= MESSAGE_LIMIT else text[:MESSAGE_LIMIT] + "…"


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt


def main(argv: Optional[list[str]] = None) -> int:
    """Run the command line and return the exit code (see the module docstring for the contract)."""
    args = list(sys.argv[1:] if argv is None else argv)
    _state["debug"] = "--debug" in args
    previous = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    on_main_thread = True
    try:
        # Ctrl-C and SIGTERM both raise KeyboardInterrupt, even when the shell started us with SIGINT
        # ignored (a background job), so that every command stops, cleans up and says so
        signal.signal(signal.SIGINT, signal.default_int_handler)
        signal.signal(signal.SIGTERM, _raise_interrupt)
    except ValueError:
        on_main_thread = False
    try:
        with warnings.catch_warnings():
            # a numerical warning in this package's code is a bug to report, not a line of noise
            warnings.filterwarnings("error", category=RuntimeWarning, module="fieldassembly")
            result = app(args=args, prog_name="fieldassembly", standalone_mode=False)
        return result if isinstance(result, int) else EXIT_OK
    except typer.Exit as exc:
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
        print(f"error: {_one_line(str(exc))}", file=sys.stderr)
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
        if on_main_thread:
            for sig, handler in previous.items():
                signal.signal(sig, handler)


if __name__ == "__main__":
    sys.exit(main())
