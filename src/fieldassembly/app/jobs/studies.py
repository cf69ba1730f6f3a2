"""The preimage and orient jobs: section 4 on a scenario, and the orientation strategies compared.

Conventions: ``docs/conventions.md``."""

from __future__ import annotations

import contextlib
from dataclasses import dataclass
from pathlib import Path

from fieldassembly.app.jobs.common import scenario_uncertainty
from fieldassembly.assembly.planning import AssemblyPlan, plan_assembly
from fieldassembly.interrupts import signals_held
from fieldassembly.io.outputs import (
    OutputClaim,
    as_claim,
    output_directory,
    write_json_atomic,
    write_text_atomic,
)
from fieldassembly.io.scenario import (
    Scenario,
)
from fieldassembly.studies.orientation import OrientationComparison, orientation_strategies, strategies_markdown
from fieldassembly.studies.uncertainty.assembly import UncertaintyReport

__all__ = ["PreimageOutcome", "run_preimage", "OrientOutcome", "run_orient"]


@dataclass(frozen=True, eq=False)
class PreimageOutcome:
    """What ``fieldassembly preimage`` produced: the plan, section 4's report, and the files."""

    plan: AssemblyPlan
    report: UncertaintyReport
    files: tuple[Path, ...]


def run_preimage(scenario: Scenario, out: OutputClaim | str | Path | None, figure: bool = True,
                 **overrides) -> PreimageOutcome:
    """Plan the scenario and run section 4 on its final push; write ``report.json`` and ``preimage.png``.

    ``out`` is an output folder (claimed for ``preimage``) or None. ``overrides`` are
    ``position_uncertainty``, ``orientation_uncertainty``, ``velocity_uncertainty`` and ``friction``
    (None: take the scenario's).
    """
    claim = None if out is None else as_claim(out, "preimage")
    with claim or contextlib.nullcontext():
        problem = scenario.to_problem()
        plan = plan_assembly(problem, scenario.planner_settings())
        report = scenario_uncertainty(scenario, problem, plan, **overrides)
        files: list[Path] = []
        if claim is not None:
            with output_directory(claim) as tmp:
                write_json_atomic(tmp / "report.json", {"scenario": scenario.echo(), "plan": plan.to_dict(),
                                                        "uncertainty": report.to_dict()})
                names = ["report.json"]
                if figure:
                    from fieldassembly.app.viz.uncertainty import plot_figure6

                    plot_figure6(report, tmp / "preimage.png", f"{problem.name}: motion uncertainty at the final push")
                    names.append("preimage.png")
            files = [claim.path / n for n in names]
    return PreimageOutcome(plan, report, tuple(files))


# ----------------------------------------------------------------------------------------------
# orient
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class OrientOutcome:
    """The comparison of orientation strategies for one part, its rows, and the files written."""

    comparison: OrientationComparison
    rows: list
    files: tuple[Path, ...]

    def to_dict(self) -> dict:
        return {"part": self.comparison.part.name, "target": self.comparison.target_theta, "strategies": self.rows}


def run_orient(part, target: float, damping: float, out: OutputClaim | str | Path | None) -> OrientOutcome:
    """Compare curl, squeeze, elliptic and radial plus gravity at orienting ``part``; write the table and figure."""
    claim = None if out is None else as_claim(out, "orient")
    with claim or contextlib.nullcontext():
        comparison = orientation_strategies(part, target, damping=damping)
        rows = [{"strategy": s.strategy, "reaches_target": s.reaches_target, "coverage": s.coverage,
                 "outcomes": s.outcomes, "steps": s.steps, "duration": s.duration, "needs_sensing": s.needs_sensing,
                 "from_orientations": [list(iv) for iv in s.from_orientations], "note": s.note}
                for s in comparison.strategies]
        outcome = OrientOutcome(comparison, rows, ())
        if claim is None:
            return outcome
        from fieldassembly.app.viz.orientation import plot_orientation_landscapes

        with output_directory(claim) as tmp:
            write_text_atomic(tmp / "strategies.md", strategies_markdown({part.name: comparison}))
            write_json_atomic(tmp / "strategies.json", outcome.to_dict())
            signals_held(lambda: plot_orientation_landscapes(part).savefig(tmp / "orientation.png"))()
    files = tuple(claim.path / n for n in ("strategies.md", "strategies.json", "orientation.png"))
    return OrientOutcome(comparison, rows, files)
