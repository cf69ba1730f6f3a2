"""The main job: plan a scenario, execute the plan, and write the report and figures.

``fieldassembly run`` and ``make demo`` call :func:`run_assembly`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from fieldassembly.dynamics import IntegratorSettings
from fieldassembly.execution import ExecutionResult, execute
from fieldassembly.outputs import OutputClaim, as_claim, output_directory, write_json_atomic
from fieldassembly.planning import AssemblyPlan, AssemblyProblem, plan_assembly
from fieldassembly.scenario import Scenario

__all__ = ["RunOutcome", "run_assembly", "run_preimage", "OUTPUT_FILES"]

OUTPUT_FILES = ("report.json", "snapshots.png", "fields.png", "trajectory.png", "assembly.gif")


@dataclass(frozen=True, eq=False)
class RunOutcome:
    """What a run produced: the problem, the plan, the execution, the report and the files."""

    problem: AssemblyProblem
    plan: AssemblyPlan
    result: ExecutionResult
    report: dict
    files: tuple[Path, ...]


def build_report(scenario: Scenario, plan: AssemblyPlan, result: ExecutionResult) -> dict:
    """The content of ``report.json``: scenario echo, plan, stage end states, errors, success, warnings."""
    execution = result.to_dict()
    warnings = list(execution.pop("warnings"))
    warnings.extend(f"plan adjusted: {a}" for a in plan.adjustments)
    return {
        "scenario": scenario.echo(),
        "plan": plan.to_dict(),
        "execution": execution,
        "errors": execution["errors"],
        "success": result.success,
        "warnings": warnings,
    }


def run_preimage(scenario: Scenario, out: OutputClaim | str | Path | None, figure: bool = True,
                 **overrides) -> tuple:
    """Plan the scenario and run section 4 on its final push; write ``report.json`` and ``preimage.png``.

    ``out`` is an output folder (claimed for ``preimage``, see :mod:`fieldassembly.outputs`) or None.
    ``overrides`` are ``position_uncertainty``, ``orientation_uncertainty``, ``velocity_uncertainty``
    and ``friction`` (None: take the scenario's). Returns ``(plan, UncertaintyReport, files)``.
    """
    claim = None if out is None else as_claim(out, "preimage")
    problem = scenario.to_problem()
    plan = plan_assembly(problem, scenario.planner_settings())
    report = scenario.uncertainty_report(problem, plan, **overrides)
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
    return plan, report, tuple(files)


def run_assembly(scenario: Scenario, out: OutputClaim | str | Path | None, figures: bool = True, gif: bool = True,
                 progress: Callable[[str], None] | None = None) -> RunOutcome:
    """Plan, execute and (when ``out`` is given) write every output atomically into ``out``.

    Parameters
    ----------
    scenario : Scenario
    out : OutputClaim, path or None
        Output folder, claimed for ``run`` (see :mod:`fieldassembly.outputs`: a path must be new or
        empty); its files appear only once every one of them is written.
    figures, gif : bool
        Write the PNG figures and the GIF animation.
    progress : callable, optional
        Called with a short description before each step.
    """
    say = progress or (lambda message: None)
    claim = None if out is None else as_claim(out, "run")
    problem = scenario.to_problem()
    say("planning")
    plan = plan_assembly(problem, scenario.planner_settings())
    integrator = IntegratorSettings(rtol=scenario.integrator.rtol, atol=scenario.integrator.atol,
                                    overlap_tolerance=problem.tolerance.overlap)
    result = execute(plan, problem, integrator, progress=lambda i, name: say(f"simulating stage {i + 1}: {name}"))
    report = build_report(scenario, plan, result)
    uncertainty = None
    if scenario.uncertainty is not None:
        say("computing the preimage of the final push")
        uncertainty = scenario.uncertainty_report(problem, plan)
        report["uncertainty"] = uncertainty.to_dict()
    files: list[Path] = []
    if claim is not None:
        with output_directory(claim) as tmp:
            write_json_atomic(tmp / "report.json", report)
            names = ["report.json"]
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
