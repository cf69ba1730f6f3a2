"""Monte Carlo of starts anywhere (issue 22): success, the share that needed a separation, causes, time cost.

Prints a table; asserts nothing. Run::

    python benchmarks/anywhere.py                    # 1000 trials of every built-in example
    python benchmarks/anywhere.py --trials 100 --examples figure1 dovetail

For each example: the scenario's own ``monte_carlo`` error model (its field, damping, sensing errors; zero where it
has none), uniform initial angles, contact on (the example's contact settings, or the default
:class:`~fieldassembly.physics.contact.ContactSettings`), and the closed loop on (the example's ``feedback``
section, or sensing errors of 2e-4 in position and angle with the default loop). The same trials are run twice:
``initial_positions: anywhere`` and ``uniform`` (one part per half plane); the CPU time of each gives the cost of
starting anywhere. The success rate carries its Wilson 95 % interval.
"""

from __future__ import annotations

import argparse
import collections
import time

import numpy as np

from fieldassembly.app.jobs.common import monte_carlo_spec
from fieldassembly.assembly.planning import plan_assembly
from fieldassembly.assembly.planning.policy import FeedbackSettings, SensingModel
from fieldassembly.errors import FieldAssemblyError
from fieldassembly.io.catalog import list_examples
from fieldassembly.io.scenario import load_example
from fieldassembly.physics.contact.settings import ContactSettings
from fieldassembly.studies.montecarlo.anywhere import run_anywhere
from fieldassembly.studies.montecarlo.batch import run_batch
from fieldassembly.studies.montecarlo.runner import spec_with, wilson_interval
from fieldassembly.studies.montecarlo.sampling import draw_trials

CHUNK = 100


def _setting(name: str):
    sc = load_example(name)
    problem = sc.to_problem()
    problem = problem.with_changes(contact=problem.contact or ContactSettings())
    feedback = sc.feedback_settings() or FeedbackSettings(sensing=SensingModel(position=2e-4, orientation=2e-4))
    return sc, problem, feedback


def run_example(name: str, trials: int, seed: int) -> dict:
    """The anywhere and uniform runs of one example: success, causes, separated share, CPU seconds."""
    sc, problem, feedback = _setting(name)
    settings = sc.planner_settings()
    plan = plan_assembly(problem, settings)
    out = {}
    for mode in ("uniform", "anywhere"):   # the uniform run first: it compiles the kernels for both
        spec = spec_with(monte_carlo_spec(sc), trials=trials, seed=seed)
        spec = type(spec)(**{**spec.__dict__, "initial_positions": mode, "initial_orientations": "uniform",
                              "actuator_pitch": None})
        success, causes, separated = 0, collections.Counter(), 0
        t0 = time.process_time()
        for start in range(0, trials, CHUNK):
            block = draw_trials(problem, plan, spec, start, min(trials, start + CHUNK))
            try:
                outcome = _run(mode, problem, settings, plan, block, feedback, seed)
            except FieldAssemblyError:
                # a block that raises is run trial by trial, and the trials that raise are counted by their error
                outcome = [0, 0, collections.Counter()]
                for row in range(len(block)):
                    try:
                        one = _run(mode, problem, settings, plan, block.take([row]), feedback, seed)
                    except FieldAssemblyError as exc:
                        print(f"  {name} {mode} trial {int(block.index[row])}: {type(exc).__name__}: {exc}", flush=True)
                        one = [0, 0, collections.Counter({f"error ({type(exc).__name__})": 1})]
                    outcome = [outcome[0] + one[0], outcome[1] + one[1], outcome[2] + one[2]]
            success += outcome[0]
            separated += outcome[1]
            causes.update(outcome[2])
        out[mode] = dict(success=success, causes=dict(causes), separated=separated,
                         cpu=time.process_time() - t0)
    return out


def _run(mode, problem, settings, plan, block, feedback, seed) -> list:
    """``[successes, separated, causes]`` of a block of trials."""
    if mode == "anywhere":
        res = run_anywhere(problem, settings, block, feedback=feedback, seed=seed)
        batch, separated = res.batch, int(res.separated.sum())
    else:
        batch, separated = run_batch(problem, plan, block, feedback=feedback, seed=seed), 0
    return [int(batch.success.sum()), separated, collections.Counter(c for c in batch.failure_names() if c)]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=22)
    parser.add_argument("--examples", nargs="*", default=sorted(list_examples()))
    args = parser.parse_args()
    print("| example | trials | success (anywhere) | Wilson 95 % | needed separation | failure causes | "
          "CPU s anywhere | CPU s one per half | success one per half |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name in args.examples:
        r = run_example(name, args.trials, args.seed)
        a, u = r["anywhere"], r["uniform"]
        lo, hi = wilson_interval(a["success"], args.trials)
        causes = ", ".join(f"{k} {v}" for k, v in sorted(a["causes"].items())) or "none"
        print(f"| {name} | {args.trials} | {a['success'] / args.trials:.1%} | [{lo:.1%}, {hi:.1%}] | "
              f"{a['separated'] / args.trials:.1%} | {causes} | {a['cpu']:.1f} | {u['cpu']:.1f} | "
              f"{u['success'] / args.trials:.1%} |", flush=True)


if __name__ == "__main__":
    np.seterr(all="ignore")
    main()
