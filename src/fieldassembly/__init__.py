"""fieldassembly: plan, simulate and verify two-part assembly with programmable force fields.

Conventions (frames, units, the paper's symbols, argument order, layers): ``docs/conventions.md``.

The package is layered; its folders are the layers, each importing only those below it:
:mod:`fieldassembly.geometry` → :mod:`fieldassembly.physics` → :mod:`fieldassembly.assembly` →
:mod:`fieldassembly.studies` → :mod:`fieldassembly.io` → :mod:`fieldassembly.app`. The names below
are the curated public ones; each is imported from its module on first use, so that
``import fieldassembly`` (and the command line's start) loads nothing heavy.

The modules of the flat layout before the layers (``fieldassembly.fields``, ``fieldassembly.contact``,
``fieldassembly.planning``, ...) stay importable under their old names; each is the same module object
as its new one (:data:`MOVED_MODULES`).
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.util
import sys

from fieldassembly.lazy import lazy_exports
from fieldassembly.version import __version__

_PUBLIC = {
    "fieldassembly.geometry": ("Part", "Pose", "wrap_angle"),
    "fieldassembly.geometry.shapes": ("make_shape",),
    "fieldassembly.physics.dynamics": ("IntegratorSettings", "MultiTrajectory", "OverlapReport", "Trajectory",
                                       "simulate", "simulate_many"),
    "fieldassembly.errors": ("FieldAssemblyError", "InvalidFieldError", "InvalidGeometryError", "MonteCarloError",
                             "OutputError", "PlanningError", "ScenarioError", "SimulationError", "StoreError",
                             "UncertaintyError"),
    "fieldassembly.assembly.problem": ("AssemblyProblem", "AssemblySpec", "Role", "Side", "Tolerance", "Workspace"),
    "fieldassembly.assembly.planning": ("PAPER_STRATEGY", "AssemblyPlan", "FieldKind", "PlannerSettings", "StageKind",
                                        "StagePlanner", "Strategy", "plan_assembly"),
    "fieldassembly.assembly.execution": ("ExecutionResult", "execute"),
    "fieldassembly.assembly.judge": ("AssemblyErrors", "FailureCause", "judge"),
    "fieldassembly.io.scenario": ("Scenario", "load_example", "load_scenario"),
}

MOVED_MODULES = {
    "fieldassembly.polygons": "fieldassembly.geometry.polygons",
    "fieldassembly.shapes": "fieldassembly.geometry.shapes",
    "fieldassembly.fields": "fieldassembly.physics.fields",
    "fieldassembly.closed_form": "fieldassembly.physics.closed_form",
    "fieldassembly.dynamics": "fieldassembly.physics.dynamics",
    "fieldassembly.contact": "fieldassembly.physics.contact",
    "fieldassembly.hybrid": "fieldassembly.physics.hybrid",
    "fieldassembly.actuators": "fieldassembly.physics.actuators",
    "fieldassembly.friction": "fieldassembly.physics.friction",
    "fieldassembly.problem": "fieldassembly.assembly.problem",
    "fieldassembly.planning": "fieldassembly.assembly.planning",
    "fieldassembly.execution": "fieldassembly.assembly.execution",
    "fieldassembly.judge": "fieldassembly.assembly.judge",
    "fieldassembly.uncertainty": "fieldassembly.studies.uncertainty",
    "fieldassembly.montecarlo": "fieldassembly.studies.montecarlo",
    "fieldassembly.statics": "fieldassembly.studies.statics",
    "fieldassembly.orientation": "fieldassembly.studies.orientation",
    "fieldassembly.friction_study": "fieldassembly.studies.friction_study",
    "fieldassembly.loading": "fieldassembly.io.loading",
    "fieldassembly.scenario": "fieldassembly.io.scenario",
    "fieldassembly.outputs": "fieldassembly.io.outputs",
    "fieldassembly.jobs": "fieldassembly.app.jobs",
    "fieldassembly.viz": "fieldassembly.app.viz",
    "fieldassembly.cli": "fieldassembly.app.cli",
}
"""Old module name (the flat layout) -> its module in the layers; submodules follow their package."""


def _moved(name: str) -> str | None:
    for old, new in MOVED_MODULES.items():
        if name == old or name.startswith(old + "."):
            return new + name[len(old):]
    return None


class _MovedLoader(importlib.abc.Loader):
    """Loads an old module name as the very module object of its new name."""

    def __init__(self, target: str):
        self.target = target

    def create_module(self, spec):
        return importlib.import_module(self.target)

    def exec_module(self, module) -> None:
        """Nothing to run: the module was executed under its new name."""

    def get_code(self, fullname):
        # ``python -m fieldassembly.cli`` runs the new module's code
        return importlib.util.find_spec(self.target).loader.get_code(self.target)


class _MovedFinder(importlib.abc.MetaPathFinder):
    def find_spec(self, fullname, path=None, target=None):
        new = _moved(fullname)
        if new is None:
            return None
        spec = importlib.util.find_spec(new)
        if spec is None:
            return None
        return importlib.util.spec_from_loader(fullname, _MovedLoader(new), origin=spec.origin,
                                               is_package=spec.submodule_search_locations is not None)


if not any(isinstance(f, _MovedFinder) for f in sys.meta_path):
    sys.meta_path.append(_MovedFinder())


def _moved_attribute(name: str):
    moved = _moved(f"{__name__}.{name}")
    if moved is None:
        raise AttributeError(f"module 'fieldassembly' has no attribute {name!r}")
    return importlib.import_module(moved)


__getattr__, __dir__, _names = lazy_exports("fieldassembly", _PUBLIC, globals(), _moved_attribute)
__all__ = _names + ["__version__"]
