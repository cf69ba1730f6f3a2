"""The closed loop against the open loop (issue 18): success rates, causes, corrections and cost.

Prints, for every built-in example (contact on) and the realistic preset, the Monte Carlo success of the
closed loop beside the same trials run open loop, with Wilson 95% intervals and the failure causes; a sweep of
the closed loop's success against the sensing error and against the gain error on one example; and the
throughput of closed-loop trials on one worker (contact-free and with contact).

    python benchmarks/feedback.py --trials 1000 --open-trials 200   # the acceptance tables (slow with contact)
    python benchmarks/feedback.py --trials 100 --quick              # the closed-loop table only
    python benchmarks/feedback.py --trials 2000 --only throughput   # the throughput alone
"""

from __future__ import annotations

import argparse
import time
from collections import Counter

import numpy as np

from fieldassembly.assembly.planning import plan_assembly
from fieldassembly.assembly.planning.policy import FeedbackSettings, SensingModel
from fieldassembly.io.catalog import list_examples
from fieldassembly.io.scenario import load_example
from fieldassembly.studies.montecarlo.batch import run_batch
from fieldassembly.studies.montecarlo.runner import wilson_interval
from fieldassembly.studies.montecarlo.sampling import ErrorModel, MonteCarloSpec, draw_trials

SENSING = 2e-4
GAIN = 0.05


def spec(trials: int, seed: int, gain: float = GAIN, sensing: float = SENSING, damping: float = 0.0,
         direction: float = 0.0) -> MonteCarloSpec:
    return MonteCarloSpec(trials=trials, seed=seed, sensing_error=ErrorModel(sensing),
                          radial_error=ErrorModel(gain), curl_error=ErrorModel(gain), push_error=ErrorModel(gain),
                          damping_error=ErrorModel(damping), push_direction_error=ErrorModel(direction))


def run(name: str, mc: MonteCarloSpec, feedback: FeedbackSettings | None, contact: bool = True):
    sc = load_example(name)
    problem = sc.to_problem()
    if not contact:
        problem = problem.with_changes(contact=None)
    plan = plan_assembly(problem, sc.planner_settings())
    start_cpu, start = time.process_time(), time.perf_counter()
    out = []
    # chunks of the scenario default (500 trials), as montecarlo runs them; the first call of a process also
    # loads the compiled kernels (physics/kernels.py), which the throughput section warms up before timing
    for a in range(0, mc.trials, mc.chunk_size):
        trials = draw_trials(problem, plan, mc, a, min(a + mc.chunk_size, mc.trials))
        out.append(run_batch(problem, plan, trials, feedback=feedback, seed=mc.seed))
    cpu, wall = time.process_time() - start_cpu, time.perf_counter() - start
    success = np.concatenate([b.success for b in out])
    causes = Counter(c for b in out for c in b.failure_names() if c)
    corrections = np.concatenate([b.corrections for b in out])
    contact_trials = int(sum(b.contact.sum() for b in out))
    return {"n": len(success), "ok": int(success.sum()), "causes": dict(causes), "cpu": cpu, "wall": wall,
            "corrections": corrections, "contact": contact_trials}


def rate(r: dict) -> str:
    lo, hi = wilson_interval(r["ok"], r["n"])
    return f"{r['ok']}/{r['n']} ({r['ok'] / r['n']:.1%}, [{lo:.3f}, {hi:.3f}])"


def causes(r: dict) -> str:
    return ", ".join(f"{k} {v}" for k, v in sorted(r["causes"].items())) or "none"


def table(header, rows) -> str:
    widths = [max(len(str(x)) for x in col) for col in zip(header, *rows)]
    line = "| " + " | ".join(str(h).ljust(w) for h, w in zip(header, widths)) + " |"
    sep = "|" + "|".join("-" * (w + 2) for w in widths) + "|"
    return "\n".join([line, sep] + ["| " + " | ".join(str(c).ljust(w) for c, w in zip(r, widths)) + " |"
                                    for r in rows])


def comparison(args, feedback, with_closed: bool, with_open: bool) -> None:
    """The closed loop beside the open loop on every example (contact on)."""
    print(f"## Closed loop against open loop: gains 5% (radial, curl, push), sensing 2e-4, contact on, "
          f"{args.trials} closed-loop and {args.open_trials or args.trials} open-loop trials each, seed {args.seed}\n")
    rows = []
    for name in args.examples.split(","):
        extra = {"damping": 0.05, "direction": 0.008727} if name == "realistic_array" else {}
        closed = run(name, spec(args.trials, args.seed, **extra), feedback) if with_closed else None
        open_ = run(name, spec(args.open_trials or args.trials, args.seed, **extra), None) if with_open else None
        c = None if closed is None else closed["corrections"]
        rows.append([name, "-" if closed is None else rate(closed), "-" if closed is None else causes(closed),
                     "-" if c is None else f"{c.mean():.2f} / {c.max()}",
                     "-" if closed is None else f"{closed['cpu'] / closed['n'] * 1e3:.1f}",
                     "-" if open_ is None else rate(open_), "-" if open_ is None else causes(open_)])
        print(f"  {name}: closed {rows[-1][1]} ({rows[-1][2]}); open {rows[-1][5]} ({rows[-1][6]})", flush=True)
    print()
    print(table(["example", "closed loop", "causes", "corrections mean / max", "CPU ms / trial", "open loop",
                 "open-loop causes"], rows))


def sweep(args, feedback, name: str = "rectangle_in_slot") -> None:
    """Success against the sensing error and against the gain error, closed loop."""
    print(f"\n## Where the closed loop stops helping ({name}, contact on, {args.trials} trials per point)\n")
    rows = []
    for sensing in (1e-5, 1e-4, 2e-4, 5e-4, 1e-3, 1e-2):
        fb = FeedbackSettings(sensing=SensingModel("gaussian", sensing, sensing))
        r = run(name, spec(args.trials, args.seed, sensing=sensing), fb)
        rows.append([f"{sensing:g}", f"{GAIN:.0%}", rate(r), causes(r), f"{r['corrections'].mean():.2f}"])
        print(f"  sensing {sensing:g}: {rate(r)}", flush=True)
    for gain in (0.0, 0.02, 0.05, 0.08, 0.10):
        r = run(name, spec(args.trials, args.seed, gain=gain), feedback)
        rows.append([f"{SENSING:g}", f"{gain:.0%}", rate(r), causes(r), f"{r['corrections'].mean():.2f}"])
        print(f"  gain {gain:.0%}: {rate(r)}", flush=True)
    print(table(["sensing sigma", "gain error", "closed loop", "causes", "corrections"], rows))


def throughput(args, feedback, name: str = "rectangle_in_slot") -> None:
    """Closed- and open-loop trials per CPU second on one worker, contact-free and with contact."""
    print(f"\n## Throughput of closed-loop trials ({name}), one worker (in process, CPU time)\n")
    run(name, spec(50, args.seed + 1), feedback, contact=True)
    rows = []
    for contact in (False, True):
        # with contact, the open loop's failed trials meet P2 and run on the contact engine: fewer trials
        n = args.trials if not contact else (args.open_trials or args.trials)
        r = run(name, spec(n, args.seed), feedback, contact=contact)
        o = run(name, spec(n, args.seed), None, contact=contact)
        rows.append(["contact on" if contact else "contact off", f"{r['n'] / r['cpu']:.0f}",
                     f"{o['n'] / o['cpu']:.0f}", f"{r['cpu'] / max(o['cpu'], 1e-9):.2f}", r["contact"], o["contact"]])
    print(table(["", "closed loop trials/s", "open loop trials/s", "closed / open cost", "contact trials (closed)",
                 "contact trials (open)"], rows))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=200)
    ap.add_argument("--seed", type=int, default=2026)
    ap.add_argument("--examples", default=",".join(list_examples()))
    ap.add_argument("--quick", action="store_true", help="the closed-loop table only (no open loop, no sweeps)")
    ap.add_argument("--open-trials", type=int, default=None,
                    help="trials of each open-loop run (default: --trials)")
    ap.add_argument("--only", choices=("open", "sweep", "throughput"), default=None,
                    help="one part only: the open-loop column, the sweep or the throughput")
    args = ap.parse_args()
    feedback = FeedbackSettings(sensing=SensingModel("gaussian", SENSING, SENSING))
    if args.only == "open":
        comparison(args, feedback, with_closed=False, with_open=True)
    elif args.only == "sweep":
        sweep(args, feedback)
    elif args.only == "throughput":
        throughput(args, feedback)
    else:
        comparison(args, feedback, with_closed=True, with_open=not args.quick)
        if not args.quick:
            sweep(args, feedback)
            throughput(args, feedback)


if __name__ == "__main__":
    main()
