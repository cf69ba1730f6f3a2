"""Monte Carlo with contact between the parts: throughput, flush-fit success, the dovetail guarantee.

Prints figures; asserts nothing. Run::

    python benchmarks/contact_montecarlo.py                     # every section
    python benchmarks/contact_montecarlo.py --section default   # one of default, flush, guarantee

Sections
--------
``default``
    The default example (``rectangle_in_slot``) with a gaussian push-gain error of 2 % (every other
    error zero, uniform initial positions), through :func:`fieldassembly.app.jobs.run_montecarlo` (local
    backend, SQLite store in a temporary folder, no figures) with 1 and 2 workers: trials/s, how many
    trials the contact engine finished, and where the time goes (a ``cProfile`` of one in-process
    chunk, split into the batch engine's closed forms, the exact per-trial engine and the contact
    engine).
``flush``
    Every flush example (the assembly pose is a seat) with a gaussian push-gain error of 2 %: success
    rate with its Wilson 95 % interval, failure causes, final pair states, the largest penetration;
    and, for comparison, the success rate of the same trials without a contact model.
``guarantee``
    The dovetail's section-4 guarantee with contact: ``--starts`` starts inside the guaranteed disk
    (split over the workers), judged by the one success function, then starts 10x and 60x the disk's
    radius away in 8 directions.
"""

from __future__ import annotations

import argparse
import cProfile
import math
import os
import pstats
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from fieldassembly.app.jobs.common import scenario_uncertainty
from fieldassembly.app.jobs.montecarlo import prepare_montecarlo, run_montecarlo
from fieldassembly.assembly.planning import plan_assembly
from fieldassembly.io.scenario import DEFAULT_EXAMPLE, load_example
from fieldassembly.physics import kernels
from fieldassembly.studies.montecarlo.batch import run_batch
from fieldassembly.studies.montecarlo.runner import wilson_interval
from fieldassembly.studies.montecarlo.sampling import ErrorModel, MonteCarloSpec, draw_trials
from fieldassembly.studies.uncertainty.assembly import probe_starts, verify_guarantee_by_simulation

FLUSH = ("asymmetric_pair", "dovetail", "figure1", "l_in_notch", "peg_in_hole", "rectangle_pair", "t_slot")
PUSH_ERROR = 0.02


def _spec(trials: int, seed: int, chunk: int = 250) -> MonteCarloSpec:
    return MonteCarloSpec(trials=trials, seed=seed, chunk_size=chunk, push_error=ErrorModel(PUSH_ERROR))


def _run(name: str, spec: MonteCarloSpec, workers: int):
    scenario = load_example(name)
    with tempfile.TemporaryDirectory(prefix="fa-bench-contact-") as tmp:
        t0 = time.perf_counter()
        outcome = run_montecarlo(prepare_montecarlo(scenario, Path(tmp) / "run", spec), workers=workers,
                                 figures=False, viewers=False)
        wall = time.perf_counter() - t0
    return outcome.summary, wall


def _profile_split(name: str, trials: int, seed: int) -> None:
    kernels.load()      # as a Monte Carlo run does before its trials: their load is not a trial's cost
    scenario = load_example(name)
    problem = scenario.to_problem()
    plan = plan_assembly(problem, scenario.planner_settings())
    batch = draw_trials(problem, plan, _spec(trials, seed), 0, trials)
    profiler = cProfile.Profile()
    t0 = time.perf_counter()
    profiler.enable()
    result = run_batch(problem, plan, batch)
    profiler.disable()
    wall = time.perf_counter() - t0
    stats = pstats.Stats(profiler)
    cumulative = {}
    for (filename, _, function), (_, _, _, ct, _) in stats.stats.items():
        key = (Path(filename).name, function)
        cumulative[key] = max(cumulative.get(key, 0.0), ct)

    def share(file: str, function: str) -> float:
        return cumulative.get((file, function), 0.0)

    total = share("batch.py", "run_batch") or wall
    exact = share("execution.py", "execute")
    contact = share("contact.py", "simulate_contact")
    print(f"  profile of one in-process chunk of {trials} trials ({wall:.2f} s under cProfile, "
          f"{int(result.contact.sum())} finished by the contact engine, {int(result.exact.sum())} by the exact "
          "engine):")
    print(f"    batch engine closed forms and judging  {100 * (total - exact) / total:5.1f} %")
    print(f"    per-trial execution of handed trials   {100 * exact / total:5.1f} %"
          f"   (of which the contact engine {100 * contact / total:.1f} %)")


def section_default(trials: int, seed: int) -> None:
    print(f"== default example ({DEFAULT_EXAMPLE}), gaussian push-gain error {PUSH_ERROR:.0%}, {trials} trials")
    for workers in (1, 2):
        summary, wall = _run(DEFAULT_EXAMPLE, _spec(trials, seed), workers)
        print(f"  {workers} worker(s): {trials / wall:8.0f} trials/s end to end ({wall:.2f} s), success "
              f"{summary.success_rate:.4f}, contact engine finished {summary.contact_trials} trials, pair states "
              f"{summary.pair_states}, largest penetration {summary.max_penetration:.2e}")
    _profile_split(DEFAULT_EXAMPLE, min(trials, 2000), seed)


def _without_contact(name: str, trials: int, seed: int) -> float:
    """Success rate of the paper's plan with no contact model (in-process batch engine)."""
    scenario = load_example(name)
    problem = scenario.to_problem().with_changes(contact=None)
    plan = plan_assembly(problem, scenario.planner_settings())
    result = run_batch(problem, plan, draw_trials(problem, plan, _spec(trials, seed), 0, trials))
    return float(result.success.mean())


def section_flush(trials: int, seed: int, workers: int) -> None:
    print(f"== flush examples, gaussian push-gain error {PUSH_ERROR:.0%}, {trials} trials each, {workers} workers")
    print("  without a contact model (the paper's plan, the same trials): "
          + ", ".join(f"{name} {_without_contact(name, trials, seed):.3f}" for name in FLUSH))
    for name in FLUSH:
        summary, wall = _run(name, _spec(trials, seed, chunk=max(1, trials // (4 * workers))), workers)
        low, high = summary.wilson_95
        failures = {k: v for k, v in summary.failures.items() if v}
        print(f"  {name:16s} success {summary.successes}/{summary.trials} = {summary.success_rate:.4f} "
              f"(Wilson 95 % [{low:.4f}, {high:.4f}]), failures {failures or 'none'}, pair states "
              f"{summary.pair_states}, contact trials {summary.contact_trials}, largest penetration "
              f"{summary.max_penetration:.2e}, {wall / trials:.2f} s/trial over {workers} workers")


def _guarantee_block(args: tuple[int, int, int]) -> dict:
    seed, first, count = args
    scenario = load_example("dovetail")
    problem = scenario.to_problem()
    plan = plan_assembly(problem, scenario.planner_settings())
    report = scenario_uncertainty(scenario, problem, plan)
    return verify_guarantee_by_simulation(problem, plan, report, starts=count, seed=seed, first=first)


def section_guarantee(starts: int, seed: int, workers: int) -> None:
    scenario = load_example("dovetail")
    problem = scenario.to_problem()
    plan = plan_assembly(problem, scenario.planner_settings())
    report = scenario_uncertainty(scenario, problem, plan)
    model = report.model
    print(f"== dovetail guarantee with contact: {starts} starts in the disk r = {model.position_uncertainty:g}, "
          f"phi = {model.orientation_uncertainty:g}, eps = {model.velocity_uncertainty:g}, mu = {model.friction:g}; "
          f"guaranteed: {report.guaranteed}")
    blocks = []
    size = math.ceil(starts / (4 * workers))
    for first in range(0, starts, size):
        blocks.append((seed, first, min(size, starts - first)))
    t0 = time.perf_counter()
    with ProcessPoolExecutor(workers) as pool:
        results = list(pool.map(_guarantee_block, blocks))
    wall = time.perf_counter() - t0
    succeeded = sum(r["succeeded"] for r in results)
    causes, pairs = {}, {}
    for r in results:
        for k, v in r["causes"].items():
            causes[k] = causes.get(k, 0) + v
        for k, v in r["pair_states"].items():
            pairs[k] = pairs.get(k, 0) + v
    low, high = wilson_interval(succeeded, starts)
    print(f"  inside the disk: {succeeded}/{starts} succeeded (Wilson 95 % [{low:.4f}, {high:.4f}]), failure causes "
          f"{causes or 'none'}, pair states {pairs}, {wall:.0f} s on {workers} workers "
          f"({wall * workers / starts:.2f} s per start)")
    for factor in (10, 60):
        distance = factor * model.position_uncertainty
        probes = probe_starts(problem, plan, report, distance)
        failed = [p for p in probes if not p["success"]]
        print(f"  {distance:g} from the nominal start ({factor} r), 8 directions: {len(failed)} fail "
              + ", ".join(f"[{math.degrees(p['direction']):.0f} deg: {p['cause']}, "
                          f"{'inside' if p['inside_preimage'] else 'outside'} the preimage]" for p in failed))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--section", choices=("default", "flush", "guarantee"), action="append")
    ap.add_argument("--trials", type=int, default=20_000, help="default-example trials (default 20000)")
    ap.add_argument("--flush-trials", type=int, default=200, help="trials per flush example (default 200)")
    ap.add_argument("--starts", type=int, default=1000, help="dovetail guarantee starts (default 1000)")
    ap.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1))
    ap.add_argument("--seed", type=int, default=2026)
    args = ap.parse_args()
    sections = args.section or ["default", "flush", "guarantee"]
    if "default" in sections:
        section_default(args.trials, args.seed)
    if "flush" in sections:
        section_flush(args.flush_trials, args.seed, args.workers)
    if "guarantee" in sections:
        section_guarantee(args.starts, args.seed, args.workers)


if __name__ == "__main__":
    main()
