"""Speed figures of issue 19, each as a ratio against a recorded baseline commit measured in the same run.

Prints one table; asserts nothing. Run::

    python benchmarks/speed.py                          # every section against BASELINE, 3 repeats
    python benchmarks/speed.py --section resultant --section contact --trials 10
    python benchmarks/speed.py --baseline 0899fbc --baseline-dir /tmp/speed-base   # an existing checkout

How it measures
---------------
Two checkouts: this one, and the baseline commit in a detached ``git worktree`` (made in a temporary
folder and removed afterwards, unless ``--baseline-dir`` names one). Each measurement runs in a fresh
interpreter (this one's, with the checkout's ``src`` first on ``PYTHONPATH``), so both see the same
packages and neither warms the other's caches. The repeats are interleaved (baseline, current,
baseline, current, ...); the table gives the min and the median of the repeats, CPU time
(``time.process_time``, the figure to compare on a shared machine) beside wall time, and the ratio
of the mins: how many times faster the current checkout is (> 1 is faster).

Sections
--------
``resultant``
    Per-call time of ``Field.wrench`` on posed parts, by case: an unconfined radial field; a curl
    confined to a half plane on a part inside it and on one straddling its line; and the final push
    of ``peg_in_hole`` (a ``FieldSum`` of a push and the dock's radial field confined to the corridor's
    convex pieces on both sides of the dividing line) on the peg inside a corridor piece, on the peg
    straddling the dividing line, and on the hole part straddling the corridor's walls.
``execute``
    The exact engine: :func:`~fieldassembly.assembly.execution.execute` of every built-in example's
    plan (contact as the example sets it): executions/s, and the resultant's time per call on the calls
    these executions make (recorded in a separate pass, then replayed through the entry point the
    engines use: ``resultant_floats`` where the checkout has it, else ``wrench`` on a pose built
    beforehand, which leaves the baseline's pose construction out of its figure).
``batch``
    Contact-free Monte Carlo trials per second on one worker (in-process ``run_batch`` in chunks of the default
    500 trials, the first chunk untimed), closed loop and open loop, gain errors 5 % and sensing 2e-4.
``contact``
    Monte Carlo trials with contact: every flush example, gaussian push-gain error 2 %, in-process
    ``run_batch`` (one worker, one untimed trial per example first); trials/s for all of them and per example,
    and the resultant's time per call on their calls (recorded from the first trial of each example, replayed as
    above).
``default``
    The default example as a user runs it: contact on (never reached), the default Monte Carlo spec, open and
    closed loop, chunks of 500 on one worker, the first chunk untimed.

Every section loads the compiled kernels first where the checkout has them (``kernels.load``, as a Monte Carlo
run does), so that neither checkout pays their load inside a timed loop.

Adding a section: write ``section_NAME(options) -> list[Figure]`` (it runs inside the measured
checkout, so it may use only the API both checkouts have) and add it to ``SECTIONS``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path

HERE = Path(__file__).resolve().parents[1]
BASELINE = "0899fbc"        # main before the resultant's fast path (issue 19)
FLUSH = ("asymmetric_pair", "dovetail", "figure1", "l_in_notch", "peg_in_hole", "rectangle_pair", "t_slot")
PUSH_ERROR = 0.02


@dataclass
class Figure:
    """One measured figure: ``wall`` and ``cpu`` in ``unit``; ``rate`` says whether larger is better."""

    section: str
    name: str
    unit: str
    wall: float
    cpu: float
    rate: bool = False


# ----------------------------------------------------------------------------------------------
# What runs inside a measured checkout
# ----------------------------------------------------------------------------------------------


def _clock():
    return time.perf_counter(), time.process_time()


def _per_call(fn, calls: int, repeat: int = 3) -> tuple[float, float]:
    """The fastest of ``repeat`` loops of ``calls`` calls, per call: (wall, cpu) seconds."""
    best_wall = best_cpu = math.inf
    for _ in range(repeat):
        w0, c0 = _clock()
        for _ in range(calls):
            fn()
        w1, c1 = _clock()
        best_wall, best_cpu = min(best_wall, (w1 - w0) / calls), min(best_cpu, (c1 - c0) / calls)
    return best_wall, best_cpu


def _warm() -> None:
    """Load the compiled kernels where the checkout has them (a Monte Carlo run does before its trials; the first
    call in a fresh process would otherwise pay their load, or their compilation, inside the timed loop)."""
    try:
        from fieldassembly.physics import kernels
    except ImportError:
        return
    load = getattr(kernels, "load", None)
    if load is not None:
        load()


def _example(name: str):
    from fieldassembly.assembly.planning import plan_assembly
    from fieldassembly.io.scenario import load_example

    scenario = load_example(name)
    problem = scenario.to_problem()
    return problem, plan_assembly(problem, scenario.planner_settings())


def section_resultant(options) -> list[Figure]:
    from fieldassembly import Part
    from fieldassembly.physics.fields.affine import Curl, Radial
    from fieldassembly.physics.fields.regions import HalfPlane

    l_part = Part([[0, 0], [3, 0], [3, 1], [1, 1], [1, 3], [0, 3]])
    curl = Curl(1.0).within(HalfPlane((1.0, 0.0), 0.0))
    radial = Radial(1.0)
    inside, straddling = l_part.pose_from_centroid((-4.0, 0.5), 0.3), l_part.pose_from_centroid((0.1, 0.2), 0.3)
    problem, plan = _example("peg_in_hole")
    dock = plan.stages[-1].world_field()
    peg, hole = problem.inserting, problem.inserted
    cases = [
        ("radial, no region, L", lambda: radial.wrench(l_part, inside, 0.0)),
        ("curl in a half plane, L inside", lambda: curl.wrench(l_part, inside, 0.0)),
        ("curl in a half plane, L straddling", lambda: curl.wrench(l_part, straddling, 0.0)),
    ]
    for label, part, centroid in (("peg inside a corridor piece", peg, (-3.0, 0.0)),
                                  ("peg straddling the dividing line", peg, (0.0, 0.0)),
                                  ("hole part straddling the walls", hole, (3.5, 0.0))):
        pose = part.pose_from_centroid(centroid, 0.0)
        cases.append((f"peg_in_hole dock FieldSum, {label}", lambda part=part, pose=pose: dock.wrench(part, pose, 20.0)))
    out = []
    for label, fn in cases:
        fn()        # builds whatever a field caches on first use
        wall, cpu = _per_call(fn, options.calls)
        out.append(Figure("resultant", label, "µs/call", 1e6 * wall, 1e6 * cpu))
    return out


class _Recorder:
    """Records the resultant calls the engines make (outermost calls only), for replaying them."""

    def __init__(self) -> None:
        self.calls: list = []
        self._depth = 0
        self._undo: list = []

    def install(self) -> None:
        import fieldassembly
        from fieldassembly.geometry.pose import Pose
        from fieldassembly.physics.fields.base import Field

        def wrap_method(cls, original):
            def wrench(field, part, pose, time_):
                if self._depth == 0:
                    p = Pose.coerce(pose)
                    self.calls.append((field, part, p.x, p.y, p.theta, time_))
                self._depth += 1
                try:
                    return original(field, part, pose, time_)
                finally:
                    self._depth -= 1
            return wrench

        def wrap_function(original):
            def resultant(field, part, x, y, theta, time_):
                if self._depth == 0:
                    self.calls.append((field, part, x, y, theta, time_))
                self._depth += 1
                try:
                    return original(field, part, x, y, theta, time_)
                finally:
                    self._depth -= 1
            return resultant

        stack, seen = [Field], set()
        while stack:
            cls = stack.pop()
            stack.extend(cls.__subclasses__())
            if "wrench" in cls.__dict__ and cls not in seen and not getattr(cls.wrench, "__isabstractmethod__", False):
                seen.add(cls)
                self._undo.append((cls, "wrench", cls.__dict__["wrench"]))
                setattr(cls, "wrench", wrap_method(cls, cls.__dict__["wrench"]))
        for name, module in list(sys.modules.items()):
            original = getattr(module, "resultant_floats", None) if name.startswith(fieldassembly.__name__) else None
            if callable(original):
                self._undo.append((module, "resultant_floats", original))
                setattr(module, "resultant_floats", wrap_function(original))

    def remove(self) -> None:
        for owner, name, original in reversed(self._undo):
            setattr(owner, name, original)
        self._undo.clear()


def _replay(calls: list, limit: int) -> tuple[float, float]:
    """Per-call (wall, cpu) of ``calls`` (an even sample of at most ``limit``) through the engines' entry."""
    from fieldassembly.geometry.pose import Pose
    from fieldassembly.physics.fields import base

    step = max(1, len(calls) // limit)
    sample = calls[::step][:limit]
    if not sample:
        return math.nan, math.nan
    entry = getattr(base, "resultant_floats", None)
    if entry is not None:
        def run():
            for field, part, x, y, theta, t in sample:
                entry(field, part, x, y, theta, t)
    else:
        posed = [(field, part, Pose(x, y, theta), t) for field, part, x, y, theta, t in sample]

        def run():
            for field, part, pose, t in posed:
                field.wrench(part, pose, t)
    wall, cpu = _per_call(run, 1)
    print(f"  replayed {len(sample)} of {len(calls)} recorded resultant calls", file=sys.stderr)
    return wall / len(sample), cpu / len(sample)


def section_execute(options) -> list[Figure]:
    from fieldassembly.assembly.execution import execute
    from fieldassembly.io.scenario import list_examples

    examples = [(name, *_example(name)) for name in list_examples()]
    w0, c0 = _clock()
    for _, problem, plan in examples:
        execute(problem, plan)
    w1, c1 = _clock()
    recorder = _Recorder()
    recorder.install()
    try:
        for _, problem, plan in examples:
            execute(problem, plan)
    finally:
        recorder.remove()
    wall, cpu = _replay(recorder.calls, options.replay)
    n = len(examples)
    return [Figure("execute", f"executions of the {n} examples", "1/s", n / (w1 - w0), n / (c1 - c0), rate=True),
            Figure("execute", "resultant per call, replayed", "µs/call", 1e6 * wall, 1e6 * cpu)]


def _contact_trials(name: str, trials: int):
    from fieldassembly.studies.montecarlo.sampling import ErrorModel, MonteCarloSpec, draw_trials

    problem, plan = _example(name)
    spec = MonteCarloSpec(trials=trials, seed=2026, chunk_size=max(trials, 1), push_error=ErrorModel(PUSH_ERROR))
    return problem, plan, draw_trials(problem, plan, spec, 0, trials)


def section_contact(options) -> list[Figure]:
    from fieldassembly.studies.montecarlo.batch import run_batch

    _warm()
    out, total_wall, total_cpu = [], 0.0, 0.0
    for name in FLUSH:
        problem, plan, batch = _contact_trials(name, options.trials)
        run_batch(problem, plan, _contact_trials(name, 1)[2])     # untimed: the example's first trial
        w0, c0 = _clock()
        run_batch(problem, plan, batch)
        w1, c1 = _clock()
        total_wall, total_cpu = total_wall + (w1 - w0), total_cpu + (c1 - c0)
        out.append(Figure("contact", f"  {name}", "trials/s", options.trials / (w1 - w0),
                          options.trials / (c1 - c0), rate=True))
    n = options.trials * len(FLUSH)
    out.insert(0, Figure("contact", f"{len(FLUSH)} flush examples, {options.trials} trials each", "trials/s",
                         n / total_wall, n / total_cpu, rate=True))
    recorder = _Recorder()
    recorder.install()
    try:
        for name in FLUSH:
            problem, plan, batch = _contact_trials(name, 1)
            run_batch(problem, plan, batch)
    finally:
        recorder.remove()
    wall, cpu = _replay(recorder.calls, options.replay)
    out.insert(1, Figure("contact", "resultant per call, replayed", "µs/call", 1e6 * wall, 1e6 * cpu))
    return out


def section_batch(options) -> list[Figure]:
    """Contact-free Monte Carlo trials per second on one worker, closed and open loop, in chunks of the default
    size (500), every gain error 5 % and sensing 2e-4 (the closed-loop acceptance of issue 18); the first chunk of
    each run warms the caches (and any compiled kernel) and is not timed."""
    from fieldassembly.assembly.planning.policy import FeedbackSettings, SensingModel
    from fieldassembly.studies.montecarlo.sampling import ErrorModel, MonteCarloSpec

    _warm()
    chunk, out = 500, []
    for name in options.batch_examples.split(","):
        problem, plan = _example(name)
        problem = problem.with_changes(contact=None)
        spec = MonteCarloSpec(trials=chunk * (options.chunks + 1), seed=2026, sensing_error=ErrorModel(2e-4),
                              radial_error=ErrorModel(0.05), curl_error=ErrorModel(0.05), push_error=ErrorModel(0.05))
        for label, feedback in (("closed", FeedbackSettings(sensing=SensingModel("gaussian", 2e-4, 2e-4))),
                                ("open", None)):
            out.append(_chunked("batch", f"{name}, {label} loop, contact off", problem, plan, spec, chunk, feedback))
    return out


def _chunked(section: str, name: str, problem, plan, spec, chunk: int, feedback) -> Figure:
    """Trials/s of ``run_batch`` over the spec's chunks, the first untimed."""
    from fieldassembly.studies.montecarlo.batch import run_batch
    from fieldassembly.studies.montecarlo.sampling import draw_trials

    chunks = [draw_trials(problem, plan, spec, a, a + chunk) for a in range(0, spec.trials, chunk)]
    run_batch(problem, plan, chunks[0], feedback=feedback, seed=spec.seed)
    w0, c0 = _clock()
    for trials in chunks[1:]:
        run_batch(problem, plan, trials, feedback=feedback, seed=spec.seed)
    w1, c1 = _clock()
    n = chunk * (len(chunks) - 1)
    return Figure(section, name, "trials/s", n / (w1 - w0), n / (c1 - c0), rate=True)


def section_default(options) -> list[Figure]:
    """The default example as a user runs it (acceptance 1 of issue 19): contact on but never reached, the default
    Monte Carlo spec (uniform initial positions, every error zero), open and closed loop (the example's feedback
    section), in chunks of 500 on one worker, the first chunk untimed."""
    from fieldassembly.io.scenario import DEFAULT_EXAMPLE, load_example
    from fieldassembly.studies.montecarlo.sampling import MonteCarloSpec

    _warm()
    scenario = load_example(DEFAULT_EXAMPLE)
    problem, plan = _example(DEFAULT_EXAMPLE)
    feedback = getattr(scenario, "feedback_settings", lambda: None)()
    chunk, out = 500, []
    spec = MonteCarloSpec(trials=chunk * (options.chunks + 1), seed=2026)
    for label, fb in (("open", None), ("closed", feedback)):
        if label == "closed" and fb is None:
            continue
        out.append(_chunked("default", f"{DEFAULT_EXAMPLE}, {label} loop, contact on, default spec", problem, plan,
                            spec, chunk, fb))
    return out


SECTIONS = {"resultant": section_resultant, "execute": section_execute, "contact": section_contact,
            "batch": section_batch, "default": section_default}


def _worker(options) -> None:
    figures = [f for name in options.section for f in SECTIONS[name](options)]
    Path(options.worker_out).write_text(json.dumps([asdict(f) for f in figures]))


# ----------------------------------------------------------------------------------------------
# The coordinator: checkouts, interleaved repeats, the table
# ----------------------------------------------------------------------------------------------


def _git(*args: str) -> str:
    return subprocess.run(["git", "-C", str(HERE), *args], check=True, capture_output=True, text=True).stdout.strip()


def _measure(checkout: Path, options, section: str) -> list[dict]:
    with tempfile.NamedTemporaryFile(suffix=".json") as out:
        env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(checkout / "src"), os.environ.get("PYTHONPATH", "")]),
                   MPLBACKEND="Agg")
        cmd = [sys.executable, str(Path(__file__).resolve()), "--worker-out", out.name, "--section", section,
               "--trials", str(options.trials), "--calls", str(options.calls), "--replay", str(options.replay),
               "--chunks", str(options.chunks), "--batch-examples", options.batch_examples]
        subprocess.run(cmd, check=True, env=env, cwd=str(checkout))
        return json.loads(Path(out.name).read_text())


def _row(base: list[dict], current: list[dict]) -> str:
    first = current[0]

    def stats(runs, key):
        values = [r[key] for r in runs]
        return min(values), statistics.median(values), max(values)

    cells = []
    for key in ("cpu", "wall"):
        if not base:
            # a figure the baseline cannot measure (a feature it lacks)
            c_min, c_med, c_max = stats(current, key)
            best_c = c_max if first["rate"] else c_min
            cells.append(f"{'-':>10s} {'-':>10s} {best_c:10.4g} {c_med:10.4g} {'-':>8s}")
            continue
        b_min, b_med, b_max = stats(base, key)
        c_min, c_med, c_max = stats(current, key)
        best_b, best_c = (b_max, c_max) if first["rate"] else (b_min, c_min)
        ratio = best_c / best_b if first["rate"] else best_b / best_c
        cells.append(f"{best_b:10.4g} {b_med:10.4g} {best_c:10.4g} {c_med:10.4g} {ratio:7.1f}x")
    return f"{first['section']:9s} {first['name'][:58]:58s} {first['unit']:8s} " + "  |".join(cells)


def _print_table(results: dict, baseline: str, current: str, options) -> None:
    print(f"\nbaseline {baseline} against current {current}; {options.repeats} interleaved repeats; best = min of "
          "times (max of rates); ratio = times faster than the baseline")
    head = f"{'best':>10s} {'median':>10s} {'best':>10s} {'median':>10s} {'ratio':>8s}"
    print(f"{'':9s} {'':58s} {'':8s} {'CPU: baseline / current':^51s}  |{'wall: baseline / current':^51s}")
    print(f"{'section':9s} {'figure':58s} {'unit':8s} {head}  |{head}")
    for key in results["current"]:
        print(_row(results["baseline"].get(key, []), results["current"][key]))


def _checkout_baseline(options) -> tuple[Path, bool]:
    if options.baseline_dir:
        return Path(options.baseline_dir), False
    folder = Path(tempfile.mkdtemp(prefix="fieldassembly-speed-base-"))
    _git("worktree", "add", "--detach", str(folder), options.baseline)
    return folder, True


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--section", choices=tuple(SECTIONS), action="append")
    ap.add_argument("--baseline", default=BASELINE, help=f"the baseline commit (default {BASELINE})")
    ap.add_argument("--baseline-dir", help="an existing checkout of the baseline (else a git worktree is made)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--trials", type=int, default=4, help="contact trials per flush example and repeat (default 4)")
    ap.add_argument("--calls", type=int, default=2000, help="calls per timing loop in the resultant section")
    ap.add_argument("--replay", type=int, default=5000, help="recorded resultant calls replayed, at most")
    ap.add_argument("--chunks", type=int, default=4, help="timed chunks of 500 trials per run in the batch section")
    ap.add_argument("--batch-examples", default="rectangle_in_slot",
                    help="the examples of the batch section (comma-separated)")
    ap.add_argument("--worker-out", help=argparse.SUPPRESS)
    options = ap.parse_args(argv)
    options.section = options.section or list(SECTIONS)
    if options.worker_out:
        _worker(options)
        return
    base_dir, made = _checkout_baseline(options)
    try:
        baseline = subprocess.run(["git", "-C", str(base_dir), "rev-parse", "--short", "HEAD"], check=True,
                                  capture_output=True, text=True).stdout.strip()
        current = _git("rev-parse", "--short", "HEAD") + ("+changes" if _git("status", "--porcelain", "--", "src") else "")
        results: dict = {"baseline": {}, "current": {}}
        for repeat in range(options.repeats):
            for label, checkout in (("baseline", base_dir), ("current", HERE)):
                for section in options.section:
                    t0 = time.perf_counter()
                    for figure in _measure(checkout, options, section):
                        results[label].setdefault((figure["section"], figure["name"]), []).append(figure)
                    print(f"repeat {repeat + 1}/{options.repeats} {label:8s} {section:9s} "
                          f"{time.perf_counter() - t0:6.1f} s", file=sys.stderr, flush=True)
        _print_table(results, baseline, current, options)
    finally:
        if made:
            _git("worktree", "remove", "--force", str(base_dir))


if __name__ == "__main__":
    main()
