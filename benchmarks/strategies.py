"""The paper's strategy against the fast one under an actuator force bound (issue 23).

Prints, for every built-in example at one ``actuators.max_force``: the total time of the paper's plan and of the
fast plan, the bang-bang lower bound (``docs/strategies.md``), the ratios fast/paper and fast/bound, and the Monte
Carlo success of both plans run closed loop with gain errors of 5 % (radial, curl and push, gaussian) and a sensing
error of 2e-4, as ``benchmarks/feedback.py`` runs the closed loop (contact on, Wilson 95 % intervals).

    python benchmarks/strategies.py --force 5 --trials 400      # the table in docs/strategies.md
    python benchmarks/strategies.py --force 3 --trials 0        # times only
"""

from __future__ import annotations

import argparse
from collections import Counter
from dataclasses import replace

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


def closed_loop(problem, plan, trials: int, seed: int) -> str:
    """The closed loop's success over ``trials`` trials at 5 % gain errors, with its interval and causes."""
    if trials == 0 or not plan.feasible:
        return "–"
    spec = MonteCarloSpec(trials=trials, seed=seed, sensing_error=ErrorModel(SENSING), radial_error=ErrorModel(GAIN),
                          curl_error=ErrorModel(GAIN), push_error=ErrorModel(GAIN))
    feedback = FeedbackSettings(sensing=SensingModel("gaussian", SENSING, SENSING))
    success, causes = [], Counter()
    for a in range(0, trials, spec.chunk_size):
        batch = run_batch(problem, plan, draw_trials(problem, plan, spec, a, min(a + spec.chunk_size, trials)),
                          feedback=feedback, seed=seed)
        success.append(batch.success)
        causes.update(c for c in batch.failure_names() if c)
    ok = int(np.concatenate(success).sum())
    low, high = wilson_interval(ok, trials)
    cause = ", ".join(f"{c} {n}" for c, n in causes.most_common()) or "none"
    return f"{ok}/{trials} ({ok / trials:.1%}, [{low:.3f}, {high:.3f}]; {cause})"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--force", type=float, default=5.0, help="actuators.max_force of every example")
    ap.add_argument("--trials", type=int, default=400, help="closed-loop Monte Carlo trials per plan (0: none)")
    ap.add_argument("--seed", type=int, default=2026)
    args = ap.parse_args()
    print(f"max_force {args.force:g}; closed loop: gains {GAIN:.0%}, sensing {SENSING:g}, {args.trials} trials\n")
    print("| example | paper | fast | lower bound | fast / paper | fast / bound | paper closed loop | "
          "fast closed loop |")
    print("|---|---|---|---|---|---|---|---|")
    for name in list_examples():
        scenario = load_example(name)
        problem = scenario.to_problem()
        settings = replace(scenario.planner_settings(), max_force=args.force)
        plans = {s: plan_assembly(problem, replace(settings, strategy=s)) for s in ("paper", "fast")}
        paper, fast = plans["paper"], plans["fast"]

        def shown(plan) -> str:
            return f"{plan.total_duration:.1f}" + ("" if plan.feasible else " (not feasible)")

        bound = fast.lower_bound
        print(f"| {name} | {shown(paper)} | {shown(fast)} | {bound:.2f} | "
              f"{fast.total_duration / paper.total_duration:.2f} | {fast.total_duration / bound:.1f} | "
              f"{closed_loop(problem, paper, args.trials, args.seed)} | "
              f"{closed_loop(problem, fast, args.trials, args.seed)} |", flush=True)


if __name__ == "__main__":
    main()
