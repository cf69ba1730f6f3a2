"""The run job: plan, execute, and write report.json, the figures and the viewer page.

Conventions: ``docs/conventions.md``."""

from __future__ import annotations

import contextlib
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from fieldassembly.app.jobs.common import plan_and_execute, scenario_uncertainty
from fieldassembly.assembly.execution import ExecutionResult
from fieldassembly.assembly.planning import AssemblyPlan
from fieldassembly.assembly.problem import AssemblyProblem
from fieldassembly.io.outputs import (
    OutputClaim,
    as_claim,
    output_directory,
    write_json_atomic,
)
from fieldassembly.io.scenario import (
    Scenario,
)

__all__ = ["OUTPUT_FILES", "RunOutcome", "build_report", "run_assembly"]


OUTPUT_FILES = ("report.json", "viewer.html", "snapshots.png", "fields.png", "trajectory.png", "assembly.gif")
VIEWER_PAGE = "viewer.html"


# ----------------------------------------------------------------------------------------------
# run and preimage
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class RunOutcome:
    """What a run produced: the problem, the plan, the execution, the report and the files."""

    problem: AssemblyProblem
    plan: AssemblyPlan
    result: ExecutionResult
    report: dict
    files: tuple[Path, ...]


def build_report(scenario: Scenario, plan: AssemblyPlan, result: ExecutionResult) -> dict:
    """The content of ``report.json``: scenario echo, plan, stage end states, errors, success, warnings.

    ``contact`` (also under ``execution``) is the contact engine's summary: first contact, impacts with
    points, normals and impulses, the deepest penetration, the pair's final state; None without a
    contact model.
    """
    execution = result.to_dict()
    warnings = list(execution.pop("warnings"))
    warnings.extend(f"plan adjusted: {a}" for a in plan.adjustments)
    return {
        "scenario": scenario.echo(),
        "plan": plan.to_dict(),
        "execution": execution,
        "errors": execution["errors"],
        "contact": execution["contact"],
        "success": result.success,
        "warnings": warnings,
    }


def run_assembly(scenario: Scenario, out: OutputClaim | str | Path | None, figures: bool = True, gif: bool = True,
                 progress: Callable[[str], None] | None = None, viewer: bool = True) -> RunOutcome:
    """Plan, execute and (when ``out`` is given) write every output into ``out``.

    Parameters
    ----------
    scenario : Scenario
    out : OutputClaim, path or None
        Output folder, claimed for ``run`` (a path must be new or empty); its files appear only once
        every one of them is written.
    figures, gif : bool
        Write the PNG figures and the GIF animation.
    progress : callable, optional
        Called with a short description before each step.
    viewer : bool
        Write ``viewer.html``, the interactive page of the run (:mod:`fieldassembly.app.viz.viewer`).
    """
    say = progress or (lambda message: None)
    claim = None if out is None else as_claim(out, "run")
    with claim or contextlib.nullcontext():
        problem = scenario.to_problem()
        plan, result = plan_and_execute(scenario, problem, say)
        report = build_report(scenario, plan, result)
        uncertainty = None
        if scenario.uncertainty is not None:
            say("computing the preimage of the final push")
            uncertainty = scenario_uncertainty(scenario, problem, plan)
            report["uncertainty"] = uncertainty.to_dict()
        files: list[Path] = []
        if claim is not None:
            with output_directory(claim) as tmp:
                write_json_atomic(tmp / "report.json", report)
                names = ["report.json"]
                if viewer:
                    from fieldassembly.app.viz.viewer import build_viewer_data, write_viewer

                    say(f"writing {VIEWER_PAGE}")
                    write_viewer(build_viewer_data(problem, plan, result), tmp / VIEWER_PAGE)
                    names.append(VIEWER_PAGE)
                if figures:
                    from fieldassembly.app.viz.assembly import (
                        animate_assembly,
                        plot_fields,
                        plot_snapshots,
                        plot_trajectory,
                    )

                    say("drawing snapshots.png")
                    plot_snapshots(problem, plan, result, tmp / "snapshots.png")
                    say("drawing fields.png")
                    plot_fields(problem, plan, tmp / "fields.png")
                    say("drawing trajectory.png")
                    plot_trajectory(problem, plan, result, tmp / "trajectory.png")
                    names += ["snapshots.png", "fields.png", "trajectory.png"]
                    if uncertainty is not None:
                        from fieldassembly.app.viz.uncertainty import plot_figure6

                        say("drawing preimage.png")
                        plot_figure6(uncertainty, tmp / "preimage.png", f"{problem.name}: motion uncertainty at the final push")
                        names.append("preimage.png")
                    if gif:
                        say("rendering assembly.gif")
                        animate_assembly(problem, plan, result, tmp / "assembly.gif")
                        names.append("assembly.gif")
            files = [claim.path / n for n in names]
    return RunOutcome(problem, plan, result, report, tuple(files))
