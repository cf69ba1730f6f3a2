"""Every error this package raises, in one tree: one error type per layer.

::

    FieldAssemblyError                 base of every error raised here
    ├── InvalidGeometryError (ValueError)   base layer: a polygon, hole, pose or shape that is not usable
    ├── InvalidFieldError (ValueError)      physics layer: a field, profile, region, or a physical
    │                                       parameter (damping, density, stiffness, duration, tolerance)
    │                                       of the closed forms and the engines, outside its range
    ├── SimulationError (RuntimeError)      physics layer: an engine could not reach the requested
    │                                       time (its step budget ran out, the state overflowed)
    ├── PlanningError (ValueError)          assembly layer: a problem, settings or budget the planner
    │                                       cannot start from (a plan that cannot succeed is no error)
    ├── UncertaintyError (ValueError)       studies: bad uncertainty bounds, goals or starts
    ├── MonteCarloError (ValueError)        studies: a bad Monte Carlo model, grid or backend
    │   └── StoreError                      a result store that does not belong to the run being
    │                                       resumed (the message names the settings that differ), was
    │                                       edited (a chunk's checksum), is a link, or cannot be written
    ├── ScenarioError (ValueError)          file format: a scenario file that is unreadable, malformed
    │                                       or inconsistent; the message starts with the key path
    └── OutputError (ValueError)            jobs: an output path that is refused (it holds a user's
        │                                   files, is a file, a link, '.', '..', home or root, another
        │                                   command is writing there) or that cannot be written
        └── ViewerDataError                 an interactive viewer page that cannot be built: a field
                                            it cannot draw exactly, a malformed event, or a run report
                                            that is unreadable or disagrees with its re-execution

A plan that cannot succeed is *not* an error: :func:`fieldassembly.plan_assembly` returns it as a
normal result with its reason. Errors are for input that is wrong, or beyond a documented budget.

Every message says what was expected, what came, and where (a vertex index, a key path). The
checks themselves are written once, in :mod:`fieldassembly.validators`.
"""

from __future__ import annotations

__all__ = [
    "FieldAssemblyError",
    "InvalidGeometryError",
    "InvalidFieldError",
    "SimulationError",
    "PlanningError",
    "UncertaintyError",
    "MonteCarloError",
    "StoreError",
    "ScenarioError",
    "OutputError",
    "ViewerDataError",
]


class FieldAssemblyError(Exception):
    """Base of every error this package raises."""


class InvalidGeometryError(FieldAssemblyError, ValueError):
    """A polygon, hole, density or pose that cannot describe a part."""


class InvalidFieldError(FieldAssemblyError, ValueError):
    """A field, time profile, region or physical parameter outside its range."""


class SimulationError(FieldAssemblyError, RuntimeError):
    """An engine failed to reach the requested time."""


class PlanningError(FieldAssemblyError, ValueError):
    """Inputs the planner cannot start from (for example both parts in one half plane)."""


class UncertaintyError(FieldAssemblyError, ValueError):
    """Uncertainty bounds, goals or starts that make the backprojection meaningless."""


class MonteCarloError(FieldAssemblyError, ValueError):
    """A Monte Carlo error model, grid, backend or run setting outside its range."""


class StoreError(MonteCarloError):
    """A Monte Carlo result store that cannot be resumed or written by this run: the message names the
    setting that differs, the chunk that was edited, the link, or the write that failed."""


class ScenarioError(FieldAssemblyError, ValueError):
    """A scenario file that is malformed, has unknown keys, or is physically inconsistent.

    The message starts with the key path, for example ``parts.inserting.density``.
    """


class OutputError(FieldAssemblyError, ValueError):
    """An output path that is refused because writing there could destroy a user's data, or that
    cannot be written (permissions, a missing device)."""


class ViewerDataError(OutputError):
    """A viewer page (:mod:`fieldassembly.app.viz.viewer`) that cannot be built: a field that is not affine,
    a malformed event, or a run report that is unreadable or does not match its re-execution."""
