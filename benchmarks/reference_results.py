"""A pinned reference of the examples' results: plans, executions and Monte Carlo trials.

Issue 17 (and 19), acceptance 1: every result stays unchanged through the restructuring. This script
records, for every built-in example (``fieldassembly examples``), what the package computes today:

* the plan: feasibility and its reason, the strategy, the total duration and magnitudes, and per
  stage its name, kind, profile, duration and magnitudes;
* the execution of the plan (with the scenario's contact model and integrator, as ``fieldassembly
  run`` does): success, failure, the final errors and both parts' final frame poses;
* a Monte Carlo run of the scenario's own ``monte_carlo`` section, but with
  :data:`DEFAULT_TRIALS` trials for the default example (a free-space target) and
  :data:`FLUSH_TRIALS` for each flush example (run with contact), through the job API in-process
  (one worker): the success count, the failure causes and pair states, and per trial its index,
  success, cause and both parts' final frame poses.

Run::

    python benchmarks/reference_results.py --write tests/data/reference_results.json   # ~45 CPU s (52bf5ae)
    python benchmarks/reference_results.py --check tests/data/reference_results.json   # same cost
    python benchmarks/reference_results.py --check REF --examples rectangle_in_slot --trials 100

``--check`` recomputes and prints a table, per example and quantity, of ``equal`` (bit-identical),
``close`` (within a tenth of the scenario's position / orientation tolerance, the bound of the
acceptance where arithmetic changed) or ``DIFFERENT``, with the largest deviation; it exits 1 when
anything is different. ``tests/test_reference_results.py`` pins a sample of the same file quickly.

Nothing here asserts wall-clock times; the per-example seconds are printed for information.
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import sqlite3
import subprocess
import sys
import tempfile
import time
from pathlib import Path

DEFAULT_TRIALS = 2000
"""Monte Carlo trials recorded for the default example (issue 17, acceptance 1)."""
FLUSH_TRIALS = 200
"""Monte Carlo trials recorded for each flush example (issue 17, acceptance 1)."""
POSE_COLUMNS = ("final_x1", "final_y1", "final_theta1", "final_x2", "final_y2", "final_theta2")
"""Per-trial final frame poses of the inserting (1) and the inserted (2) part, as the store names them."""
TRIAL_COLUMNS = ("trial", "success", "cause", *POSE_COLUMNS)
"""The columns of one recorded Monte Carlo trial (``cause`` is ``""`` for a success)."""
ROLE_NAMES = ("inserting", "inserted")


# ----------------------------------------------------------------------------------------------
# Computing
# ----------------------------------------------------------------------------------------------


def example_names() -> list[str]:
    """Every built-in example, the default first."""
    from fieldassembly.io.catalog import DEFAULT_EXAMPLE, list_examples

    return [DEFAULT_EXAMPLE] + [n for n in list_examples() if n != DEFAULT_EXAMPLE]


def default_trials(name: str) -> int:
    from fieldassembly.io.catalog import DEFAULT_EXAMPLE

    return DEFAULT_TRIALS if name == DEFAULT_EXAMPLE else FLUSH_TRIALS


def plan_record(plan: dict) -> dict:
    """The pinned part of ``AssemblyPlan.to_dict()`` (the plan section of report.json)."""
    return {
        "feasible": plan["feasible"],
        "reason": plan["reason"],
        "strategy": plan["strategy"],
        "total_duration": plan["total_duration"],
        "magnitudes": plan["magnitudes"],
        "stages": [{key: stage[key] for key in ("name", "kind", "profile", "duration", "magnitudes")}
                   for stage in plan["stages"]],
    }


def compute_plan_and_execution(name: str, execute: bool = True) -> dict:
    """The example's plan and (when ``execute``) its execution, as ``fieldassembly run`` computes them."""
    from fieldassembly.app.jobs.common import plan_scenario
    from fieldassembly.app.jobs.run import run_assembly
    from fieldassembly.io.outputs import to_jsonable
    from fieldassembly.io.scenario import load_example

    scenario = load_example(name)
    out = {"tolerance": {"position": scenario.tolerance.position, "orientation": scenario.tolerance.orientation}}
    if not execute:
        out["plan"] = plan_record(to_jsonable(plan_scenario(scenario).to_dict()))
        return out
    report = to_jsonable(run_assembly(scenario, None, figures=False, gif=False, viewer=False).report)
    execution = report["execution"]
    out["plan"] = plan_record(report["plan"])
    out["execution"] = {
        "success": execution["success"],
        "failure": execution["failure"],
        "errors": execution["errors"],
        "pair_state": (execution.get("contact") or {}).get("pair"),
        "final_poses": dict(zip(ROLE_NAMES, (execution["stages"][-1]["end_poses"][r] for r in ROLE_NAMES))),
    }
    return out


def compute_montecarlo(name: str, trials: int) -> dict:
    """Trials ``0 .. trials-1`` of the example's own Monte Carlo section, through the job API.

    The store is read with plain ``sqlite3`` (its documented table ``trials``), so the record does not
    depend on the store class.
    """
    from fieldassembly.app.jobs.montecarlo import prepare_montecarlo, run_montecarlo
    from fieldassembly.io.scenario import load_example

    scenario = load_example(name)
    with tempfile.TemporaryDirectory(prefix="fieldassembly-reference-") as tmp:
        job = prepare_montecarlo(scenario, Path(tmp) / "out", trials=trials)
        outcome = run_montecarlo(job, workers=1, figures=False, viewers=False)
        summary = outcome.summary.to_dict()
        con = sqlite3.connect(f"file:{outcome.store_path}?mode=ro", uri=True)
        try:
            query = f"SELECT {', '.join(TRIAL_COLUMNS)} FROM trials WHERE point = 0 ORDER BY trial"
            rows = con.execute(query).fetchall()
        finally:
            con.close()
    records = [[int(r[0]), bool(r[1] > 0.5), str(r[2] or ""), *map(float, r[3:])] for r in rows]
    return {
        "trials": trials,
        "seed": job.spec.seed,
        "successes": summary["successes"],
        "failures": {k: v for k, v in summary["failures"].items() if v},
        "pair_states": summary["pair_states"],
        "contact_trials": summary["contact_trials"],
        "exact_fallback_trials": summary["exact_fallback_trials"],
        "columns": list(TRIAL_COLUMNS),
        "records": records,
    }


def compute_example(name: str, trials: int | None = None, execute: bool = True) -> dict:
    """Everything recorded for one example; ``trials=0`` skips the Monte Carlo run."""
    started = time.process_time()
    out = compute_plan_and_execution(name, execute)
    trials = default_trials(name) if trials is None else trials
    if trials:
        out["montecarlo"] = compute_montecarlo(name, trials)
    out["cpu_seconds"] = round(time.process_time() - started, 1)
    return out


def provenance() -> dict:
    """What produced a record: the commit, the package and the numerical libraries, the machine."""
    import numpy
    import scipy
    import shapely

    import fieldassembly

    here = Path(__file__).parent
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True,
                                check=True).stdout.strip()
        # uncommitted changes under src/ make the commit an incomplete description of the code
        dirty = bool(subprocess.run(["git", "status", "--porcelain", "--", "../src"], cwd=here, capture_output=True,
                                    text=True, check=True).stdout.strip())
    except (OSError, subprocess.CalledProcessError):
        commit, dirty = None, None
    try:
        import pymunk

        pymunk_version = pymunk.version
    except ImportError:
        pymunk_version = None
    return {"commit": commit, "src_modified": dirty, "fieldassembly": fieldassembly.__version__, "python": platform.python_version(),
            "numpy": numpy.__version__, "scipy": scipy.__version__, "shapely": shapely.__version__,
            "pymunk": pymunk_version, "machine": platform.machine()}


# ----------------------------------------------------------------------------------------------
# Writing (one trial per line, so that a diff shows which trials changed)
# ----------------------------------------------------------------------------------------------


def dumps(reference: dict) -> str:
    placeholders = {}
    doc = json.loads(json.dumps(reference))
    for name, example in doc["examples"].items():
        mc = example.get("montecarlo")
        if mc:
            key = f"@@records:{name}@@"
            placeholders[json.dumps(key)] = mc["records"]
            mc["records"] = key
    text = json.dumps(doc, indent=1, allow_nan=False)
    for key, records in placeholders.items():
        rows = ",\n".join("    " + json.dumps(r, allow_nan=False) for r in records)
        text = text.replace(key, "[\n" + rows + "\n   ]")
    return text + "\n"


# ----------------------------------------------------------------------------------------------
# Checking
# ----------------------------------------------------------------------------------------------


class Comparison:
    """Rows of (example, quantity, verdict, largest deviation, detail)."""

    def __init__(self):
        self.rows: list[tuple[str, str, str, float, str]] = []

    def exact(self, example: str, quantity: str, recorded, computed) -> None:
        same = recorded == computed
        self.rows.append((example, quantity, "equal" if same else "DIFFERENT", 0.0 if same else math.nan,
                          "" if same else f"recorded {short(recorded)}, computed {short(computed)}"))

    def numbers(self, example: str, quantity: str, recorded: list[float], computed: list[float],
                bound: float, detail: str = "") -> None:
        """Equal when bit-identical, close within ``bound`` (absolute), else different."""
        if len(recorded) != len(computed):
            self.rows.append((example, quantity, "DIFFERENT", math.nan,
                              f"{len(recorded)} recorded values, {len(computed)} computed"))
            return
        deviations = [abs(a - b) for a, b in zip(recorded, computed)]
        worst = max(deviations, default=0.0)
        if all(a == b for a, b in zip(recorded, computed)):
            verdict = "equal"
        elif worst <= bound:
            verdict = "close"
        else:
            verdict = "DIFFERENT"
        changed = sum(a != b for a, b in zip(recorded, computed))
        self.rows.append((example, quantity, verdict, worst,
                          f"{changed} of {len(recorded)} values differ in any bit; bound {bound:g}{detail}"))

    @property
    def different(self) -> int:
        return sum(r[2] == "DIFFERENT" for r in self.rows)

    def table(self) -> str:
        header = ("example", "quantity", "verdict", "largest deviation", "detail")
        rows = [header] + [(e, q, v, f"{d:.3g}", t) for e, q, v, d, t in self.rows]
        widths = [max(len(r[i]) for r in rows) for i in range(4)]
        return "\n".join("  ".join(r[i].ljust(widths[i]) for i in range(4)) + "  " + r[4] for r in rows)


def short(value) -> str:
    text = json.dumps(value)
    return text if len(text) <= 120 else text[:117] + "..."


def pose_columns(records: list[list]) -> dict[str, list[float]]:
    """Positions and angles of the recorded trials, column by column."""
    index = {c: TRIAL_COLUMNS.index(c) for c in POSE_COLUMNS}
    return {c: [r[index[c]] for r in records] for c in POSE_COLUMNS}


def compare_example(cmp: Comparison, name: str, recorded: dict, computed: dict) -> None:
    """Plans and verdicts exactly; poses and errors within a tenth of the scenario's tolerance."""
    tol = recorded["tolerance"]
    position, orientation = 0.1 * tol["position"], 0.1 * tol["orientation"]
    rp, cp = recorded["plan"], computed["plan"]
    for key in ("feasible", "reason", "strategy"):
        cmp.exact(name, f"plan.{key}", rp[key], cp[key])
    cmp.exact(name, "plan.stages (name, kind, profile)", [(s["name"], s["kind"], s["profile"]) for s in rp["stages"]],
              [(s["name"], s["kind"], s["profile"]) for s in cp["stages"]])
    cmp.exact(name, "plan.magnitude names", sorted(rp["magnitudes"]), sorted(cp["magnitudes"]))
    if len(rp["stages"]) == len(cp["stages"]) and sorted(rp["magnitudes"]) == sorted(cp["magnitudes"]):
        numbers = lambda p: ([p["total_duration"]] + [p["magnitudes"][k] for k in sorted(p["magnitudes"])]
                             + [s["duration"] for s in p["stages"]]
                             + [v for s in p["stages"] for _, v in sorted(s["magnitudes"].items())])
        # plan numbers are closed forms of the scenario: they should stay bit-identical; "close" here
        # allows 1e-9 relative, "different" beyond it
        a, b = numbers(rp), numbers(cp)
        rel = [abs(x - y) / max(abs(x), 1e-300) for x, y in zip(a, b)]
        cmp.numbers(name, "plan numbers (relative)", [0.0] * len(a), rel, 1e-9, "")
    if "execution" in recorded and "execution" in computed:
        re_, ce = recorded["execution"], computed["execution"]
        for key in ("success", "failure", "pair_state"):
            cmp.exact(name, f"execution.{key}", re_[key], ce[key])
        for role in ROLE_NAMES:
            cmp.numbers(name, f"execution.{role} position", re_["final_poses"][role][:2], ce["final_poses"][role][:2],
                        position)
            cmp.numbers(name, f"execution.{role} angle", re_["final_poses"][role][2:], ce["final_poses"][role][2:],
                        orientation)
    if "montecarlo" in recorded and "montecarlo" in computed:
        rm, cm = recorded["montecarlo"], computed["montecarlo"]
        n = cm["trials"]
        head = rm["records"][:n]
        if n == rm["trials"]:
            for key in ("successes", "failures", "pair_states", "contact_trials"):
                cmp.exact(name, f"montecarlo.{key}", rm[key], cm[key])
        cmp.exact(name, f"montecarlo trials 0..{n - 1}: index, success, cause", [r[:3] for r in head],
                  [r[:3] for r in cm["records"]])
        a, b = pose_columns(head), pose_columns(cm["records"])
        for col in POSE_COLUMNS:
            bound = orientation if "theta" in col else position
            cmp.numbers(name, f"montecarlo {col}", a[col], b[col], bound)


def check(path: Path, names: list[str], trials: int | None) -> int:
    reference = json.loads(path.read_text())
    print(f"recorded at {reference['provenance']}")
    print(f"computing on {provenance()}")
    cmp = Comparison()
    for name in names:
        if name not in reference["examples"]:
            cmp.rows.append((name, "example", "DIFFERENT", math.nan, "not in the reference"))
            continue
        recorded = reference["examples"][name]
        n = None if trials is None else min(trials, recorded["montecarlo"]["trials"])
        computed = compute_example(name, n)
        compare_example(cmp, name, recorded, computed)
        print(f"  {name}: {computed['cpu_seconds']} CPU s", flush=True)
    print(cmp.table())
    print(f"{cmp.different} different of {len(cmp.rows)} compared")
    return 1 if cmp.different else 0


def write(path: Path, names: list[str], trials: int | None) -> int:
    made_by = provenance()  # before computing: the code that is loaded is the code of this moment
    examples = {}
    for name in names:
        examples[name] = compute_example(name, trials)
        print(f"  {name}: {examples[name]['cpu_seconds']} CPU s", flush=True)
    reference = {"about": "benchmarks/reference_results.py --write; pinned by tests/test_reference_results.py",
                 "provenance": made_by, "default_trials": DEFAULT_TRIALS, "flush_trials": FLUSH_TRIALS,
                 "examples": examples}
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(dumps(reference))
    print(f"wrote {path} ({path.stat().st_size / 1e3:.0f} kB)")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    mode = parser.add_mutually_exclusive_group(required=True)
    mode.add_argument("--write", type=Path, metavar="PATH", help="record today's results as JSON")
    mode.add_argument("--check", type=Path, metavar="PATH", help="recompute and compare with a record")
    parser.add_argument("--examples", nargs="+", metavar="NAME", help="only these examples (default: all)")
    parser.add_argument("--trials", type=int, help="Monte Carlo trials per example (default: 2000 for the "
                        "default example, 200 for each flush example; --check compares the first ones)")
    args = parser.parse_args(argv)
    names = args.examples or example_names()
    if args.write:
        return write(args.write, names, args.trials)
    return check(args.check, names, args.trials)


if __name__ == "__main__":
    sys.exit(main())
