"""Every error this package raises, in one tree.

::

    FieldAssemblyError                 base of every error raised here
    ├── InvalidGeometryError (ValueError)   a polygon, hole, density or pose that is not usable
    ├── InvalidFieldError (ValueError)      a field, profile or region with bad parameters
    ├── SimulationError (RuntimeError)      the integrator could not reach the requested time
    ├── ScenarioError (ValueError)          a scenario file that is malformed or inconsistent;
    │                                       the message starts with the key path
    ├── PlanningError (ValueError)          inputs the planner cannot even start from
    ├── UncertaintyError (ValueError)       bad uncertainty bounds, goals or starts
    ├── OutputError (ValueError)            an output path that is refused (it holds a user's files,
    │                                       it is a file, a link, '.', '..', home or root) or that
    │                                       cannot be written
    └── StoreError (ValueError)             a Monte Carlo store that does not belong to the run being
                                            resumed (other scenario, settings, chunking or seed)

A plan that cannot succeed is *not* an error: :func:`fieldassembly.plan_assembly` returns it as a
normal result with its reason. Errors are for input that is wrong.

Every message says what was expected, what came, and where (a vertex index, a key path).
"""

from __future__ import annotations

__all__ = [
    "FieldAssemblyError",
    "InvalidGeometryError",
    "InvalidFieldError",
    "SimulationError",
    "ScenarioError",
    "PlanningError",
    "UncertaintyError",
    "OutputError",
    "StoreError",
]


class FieldAssemblyError(Exception):
    """Base of every error this package raises."""


class InvalidGeometryError(FieldAssemblyError, ValueError):
    """A polygon, hole, density or pose that cannot describe a part."""


class InvalidFieldError(FieldAssemblyError, ValueError):
    """A field, time profile or region with parameters outside their range."""


class SimulationError(FieldAssemblyError, RuntimeError):
    """The integrator failed to reach the requested time."""


class ScenarioError(FieldAssemblyError, ValueError):
    """A scenario file that is malformed, has unknown keys, or is physically inconsistent.

    The message starts with the key path, for example ``parts.inserting.density``.
    """


class PlanningError(FieldAssemblyError, ValueError):
    """Inputs the planner cannot start from (for example both parts in one half plane)."""


class UncertaintyError(FieldAssemblyError, ValueError):
    """Uncertainty bounds, goals or starts that make the backprojection meaningless."""


class OutputError(FieldAssemblyError, ValueError):
    """An output path that is refused because writing there could destroy a user's data, or that
    cannot be written (permissions, a missing device)."""


class StoreError(FieldAssemblyError, ValueError):
    """A Monte Carlo result store that cannot be resumed by this run: the message names the setting
    that differs."""
