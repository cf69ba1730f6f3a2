"""What every job shares: loading a scenario, validating it, listing and exporting examples, the run options' checks.

Conventions: ``docs/conventions.md``."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from fieldassembly.assembly.execution import ExecutionResult, execute
from fieldassembly.assembly.planning import STRATEGIES, AssemblyPlan, plan_assembly
from fieldassembly.assembly.problem import AssemblyProblem
from fieldassembly.errors import MonteCarloError, ScenarioError
from fieldassembly.geometry.shapes import make_shape
from fieldassembly.io.scenario import (
    DEFAULT_EXAMPLE,
    MAX_TRIALS,
    Scenario,
    load_example,
    load_scenario,
)
from fieldassembly.physics.dynamics import IntegratorSettings
from fieldassembly.studies.montecarlo import runner as mc
from fieldassembly.studies.montecarlo.sampling import MonteCarloSpec
from fieldassembly.studies.uncertainty.assembly import UncertaintyReport, analyze_section

__all__ = [
    "load",
    "plan_scenario",
    "compare_strategies",
    "ValidationOutcome",
    "validate_scenario",
    "shape_from_spec",
    "check_run_options",
    "scenario_uncertainty",
    "monte_carlo_spec",
]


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


def compare_strategies(scenario: Scenario) -> dict[str, AssemblyPlan]:
    """The scenario's problem planned by every strategy (``fieldassembly plan`` prints their total times)."""
    problem = scenario.to_problem()
    settings = scenario.planner_settings()
    return {name: plan_assembly(problem, settings, strategy) for name, strategy in STRATEGIES.items()}


def strategies_line(plans: dict[str, AssemblyPlan]) -> str:
    """One line: each strategy's total time, and the lower bound where the scenario has a force bound."""
    times = ", ".join(f"{name} {plan.total_duration:.3f}" + ("" if plan.feasible else " (not feasible)")
                      for name, plan in plans.items())
    first = next(iter(plans.values()))
    bound = ("no actuators.max_force, no lower bound" if first.bound is None else
             f"lower bound {first.lower_bound:.3f} at max_force {first.bound.max_force:.6g}")
    return f"total time by strategy: {times}; {bound}"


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


def plan_and_execute(scenario: Scenario, problem: AssemblyProblem, say) -> tuple[AssemblyPlan, ExecutionResult]:
    """Plan the scenario's problem and execute the plan (as a policy where the scenario has ``feedback``),
    telling ``say`` what it does: the one way ``run`` and ``view`` compute a run."""
    say("planning")
    plan = plan_assembly(problem, scenario.planner_settings())
    result = execute(problem, plan, _integrator(scenario, problem),
                     progress=lambda i, name: say(f"simulating stage {i + 1}: {name}"),
                     feedback=scenario.feedback_settings())
    return plan, result
