"""What a plan is: its stages, the fields of each half plane, the checks, and the planner settings.

Conventions: ``docs/conventions.md``. Every stage starts at t = 0 of its own clock. Behaviour that
depends on a stage is carried by the stage itself (``crossing_after``: when P1 may cross the
dividing line), never decided by comparing its name.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

from fieldassembly.assembly.problem import Side
from fieldassembly.errors import PlanningError
from fieldassembly.physics.fields.affine import Curl, Push, Radial
from fieldassembly.physics.fields.base import Field, FieldSum
from fieldassembly.physics.fields.profiles import Constant, FadeOut
from fieldassembly.physics.fields.regions import ConvexRegion, HalfPlane
from fieldassembly.validators import in_range, positive

__all__ = [
    "StageKind",
    "FieldKind",
    "PlannerSettings",
    "HalfPlaneField",
    "StagePlan",
    "PlanCheck",
    "AssemblyPlan",
    "dock_field",
]


class StageKind(StrEnum):
    """The kinds of stage the built-in stage planners make (a new planner may bring its own)."""

    CENTERING = "centering"
    ROTATION = "rotation"
    VERTICAL_PUSH = "vertical push"
    HORIZONTAL_PUSH = "horizontal push"


class FieldKind(StrEnum):
    """What one half plane's field is during a stage."""

    RADIAL = "radial"
    RADIAL_HOLD = "radial hold"
    CURL = "curl"
    CURL_HOLD = "curl + radial hold"
    PUSH = "push"
    PUSH_HOLD = "push + radial hold"
    PUSH_DOCK = "push + dock"
    DOCK = "dock"
    NONE = "none"

    @property
    def has_curl(self) -> bool:
        return self in (FieldKind.CURL, FieldKind.CURL_HOLD)

    @property
    def has_radial(self) -> bool:
        return self in (FieldKind.RADIAL, FieldKind.RADIAL_HOLD, FieldKind.CURL_HOLD, FieldKind.PUSH_HOLD)

    @property
    def dynamic(self) -> bool:
        """Whether the field has a FadeOut profile (it switches itself off)."""
        return self in (FieldKind.CURL, FieldKind.PUSH)

    @property
    def has_push(self) -> bool:
        return self in (FieldKind.PUSH, FieldKind.PUSH_HOLD, FieldKind.PUSH_DOCK)

    @property
    def has_dock(self) -> bool:
        """Whether the field includes a seating dock (:mod:`fieldassembly.assembly.planning.seating`)."""
        return self in (FieldKind.PUSH_DOCK, FieldKind.DOCK)


@dataclass(frozen=True)
class PlannerSettings:
    """Free parameters and their starting values.

    Parameters
    ----------
    radial_stiffness : float
        Starting radial stiffness beta_r (the paper uses 1); lowered if the overshoot check fails.
    rotation_tau, push_tau : float
        Time scales of the FadeOut profiles of the curl and push fields (the paper uses 1). The push
        scale is lowered if the active-phase check fails.
    settle_fraction : float
        Each stage runs until its closed-form residual is below this fraction of the tolerance.
    hold_during_rotation : bool
        Keep the radial field on during the curl stage (it exerts no torque, eq. 10, and damps the
        drift a residual centering offset would cause).
    adjust : bool
        When False the planner only reports failed checks and changes nothing (for comparison).
    seating_budget : float
        ``b``, the relative gain error a seating tolerates, in (0, 0.5): where the assembly is a contact
        configuration and the problem has a contact model, the final push is planned for
        ``d / (1 + 2 b)`` and a docking field presses P1 home (:mod:`fieldassembly.assembly.planning.seating`), so
        that push and dock gains anywhere in ``[1 - b, 1 + b]`` seat P1 without an impact. Default 0.1
        (five standard deviations of a 2 % gain error).
    """

    radial_stiffness: float = 1.0
    rotation_tau: float = 1.0
    push_tau: float = 1.0
    settle_fraction: float = 0.1
    hold_during_rotation: bool = True
    adjust: bool = True
    seating_budget: float = 0.1

    def __post_init__(self) -> None:
        for name in ("radial_stiffness", "rotation_tau", "push_tau"):
            object.__setattr__(self, name, positive(getattr(self, name), f"planner.{name}", PlanningError))
        object.__setattr__(self, "settle_fraction", in_range(self.settle_fraction, "planner.settle_fraction", 0.0,
                                                             1.0, PlanningError, low_open=True, high_open=True))
        object.__setattr__(self, "seating_budget", in_range(self.seating_budget, "planner.seating_budget", 0.0,
                                                            0.5, PlanningError, low_open=True, high_open=True))


@dataclass(frozen=True)
class HalfPlaneField:
    """The field a stage applies in one half plane.

    Attributes
    ----------
    kind : FieldKind
    field : Field or None
        The field, already confined to its half plane (None for :attr:`FieldKind.NONE`).
    parameters : dict
        Its magnitudes, for the plan table and the report.
    """

    kind: FieldKind
    field: Field | None
    parameters: dict

    @classmethod
    def build(cls, kind: FieldKind | str, parameters: dict, region: HalfPlane) -> "HalfPlaneField":
        """Build the field of a half plane from its kind and parameters, confined to ``region``.

        Parameters by kind: ``radial`` / ``radial hold``: beta_r, center; ``curl``: beta, tau,
        center; ``curl + radial hold``: the curl's and beta_r; ``push``: gamma, angle, tau;
        ``push + radial hold``: the push's and beta_r, center, hold_start (a radial field switched on at
        ``hold_start``); ``dock``: beta_dock, dock_center, dock_start and corridor (:func:`dock_field`); ``push + dock``:
        the push's and the dock's; ``none``: nothing. The Monte Carlo engine rebuilds perturbed plans
        through this too.
        """
        try:
            kind = FieldKind(kind)
        except ValueError:
            raise PlanningError(f"half-plane field kind: expected one of {', '.join(k.value for k in FieldKind)}, "
                                f"got {kind!r}") from None
        p = parameters
        if kind is FieldKind.NONE:
            return cls(kind, None, {})
        if kind in (FieldKind.RADIAL, FieldKind.RADIAL_HOLD):
            fld = Radial(p["beta_r"], tuple(p["center"]))
        elif kind.has_curl:
            fld = Curl(p["beta"], tuple(p["center"]), profile=FadeOut(tau=p["tau"]))
            if kind is FieldKind.CURL_HOLD:
                fld = fld + Radial(p["beta_r"], tuple(p["center"]))
        elif kind is FieldKind.DOCK:
            fld = dock_field(p["beta_dock"], p["dock_center"], p["dock_start"], p["corridor"])
        else:
            fld = Push(p["gamma"], p["angle"], profile=FadeOut(tau=p["tau"]))
            if kind is FieldKind.PUSH_HOLD:
                fld = fld + Radial(p["beta_r"], tuple(p["center"]), profile=Constant(start=float(p["hold_start"])))
            if kind is FieldKind.PUSH_DOCK:
                fld = fld + dock_field(p["beta_dock"], p["dock_center"], p["dock_start"], p["corridor"])
        return cls(kind, fld.within(region), dict(parameters))

    @property
    def active_until(self) -> float:
        """When this field is off for good, on the stage clock (inf for a static field, 0 for none)."""
        if self.kind is FieldKind.NONE:
            return 0.0
        if self.kind.dynamic:
            return float(self.parameters["tau"]) * math.pi / 2
        return math.inf


def dock_field(beta: float, center, start: float, corridor) -> Field:
    """The seating dock: the radial field ``-beta (p - center)`` (eq. 6) from ``start`` on, inside the corridor.

    ``corridor`` is a list of convex polygons (world frame) with disjoint interiors; on a part wholly
    inside their union the field is an ordinary radial field (:mod:`fieldassembly.assembly.planning.seating`).
    """
    pieces = [Radial(beta, tuple(center), profile=Constant(start=float(start))).within(ConvexRegion(ring))
              for ring in corridor]
    if not pieces:
        raise PlanningError("dock: the corridor has no pieces")
    return pieces[0] if len(pieces) == 1 else FieldSum(tuple(pieces))


@dataclass(frozen=True)
class StagePlan:
    """One stage of the plan.

    Attributes
    ----------
    name : str
        Shown in tables and reports: ``"centering"``, ``"rotation"``, ``"vertical push"``, ...
    kind : str
        A :class:`StageKind` for the built-in stages.
    fields : dict
        ``{Side: HalfPlaneField}`` for both half planes.
    magnitudes : dict
        Of beta_r1, beta_r2, beta_1, beta_2, gamma_y, gamma_x — those this stage uses.
    profile : str
        The time profile, in words.
    duration : float
        Stage length (time units), from the closed-form settle time to the tolerance.
    predicted_end : dict
        ``{Role: Pose}`` at the end of the stage.
    crossing_after : float or None
        Stage time after which P1 may be over the dividing line (it enters P2's half plane
        coasting, once its push is off); None when no part may cross in this stage.
    """

    name: str
    kind: str
    fields: dict
    magnitudes: dict
    profile: str
    duration: float
    predicted_end: dict
    crossing_after: float | None = None

    def world_field(self) -> Field:
        """The fields of both half planes as one world field."""
        parts = [f.field for f in self.fields.values() if f.field is not None]
        if not parts:
            return Push(0.0, 0.0)
        return parts[0] if len(parts) == 1 else FieldSum(tuple(parts))

    def field_of(self, side: Side | str) -> HalfPlaneField:
        return self.fields[Side(side)]


@dataclass(frozen=True)
class PlanCheck:
    """One of the paper's assumptions, checked: its name, whether it holds, and the numbers."""

    name: str
    passed: bool
    detail: str
    adjusted: bool = False


@dataclass(frozen=True)
class AssemblyPlan:
    """A plan: the stages, the checks, what was adjusted, and whether it can succeed.

    Attributes
    ----------
    stages : tuple of StagePlan
    feasible : bool
    reason : str or None
        Why the plan cannot succeed, when it cannot.
    checks : tuple of PlanCheck
    inserting_side : Side
    symmetric : bool
        True when P1's assembly position lies on the x-axis (one push, paper Figure 3a).
    targets : dict
        Assembled poses of both parts, ``{Role: Pose}``.
    damping : float
    settings : PlannerSettings
    strategy : str
        The name of the strategy that composed the stages.
    """

    stages: tuple[StagePlan, ...]
    feasible: bool
    reason: str | None
    checks: tuple[PlanCheck, ...]
    inserting_side: Side
    symmetric: bool
    targets: dict
    damping: float
    settings: PlannerSettings
    strategy: str = "paper"

    @property
    def magnitudes(self) -> dict:
        """All field magnitudes of the plan: beta_r1, beta_r2, beta_1, beta_2, gamma_y, gamma_x."""
        out: dict = {}
        for stage in self.stages:
            out.update(stage.magnitudes)
        return out

    @property
    def pushes(self) -> int:
        return sum(s.kind in (StageKind.VERTICAL_PUSH, StageKind.HORIZONTAL_PUSH) for s in self.stages)

    @property
    def total_duration(self) -> float:
        return float(sum(s.duration for s in self.stages))

    @property
    def adjustments(self) -> tuple[str, ...]:
        return tuple(c.detail for c in self.checks if c.adjusted)

    @property
    def final_push_index(self) -> int:
        """Index of the final push: the last stage in which P1 may cross the dividing line."""
        for i in range(len(self.stages) - 1, -1, -1):
            if self.stages[i].crossing_after is not None:
                return i
        raise PlanningError("plan: no stage pushes the inserting part across the dividing line")

    @property
    def final_push(self) -> StagePlan:
        return self.stages[self.final_push_index]

    def stage(self, kind: str) -> StagePlan:
        """The first stage of a kind (a :class:`StageKind` or its value)."""
        for s in self.stages:
            if s.kind == kind:
                return s
        raise KeyError(f"no stage of kind {kind!r}; stages are {[s.name for s in self.stages]}")

    def start_of(self, index: int) -> dict:
        """Predicted poses ``{Role: Pose}`` at the start of stage ``index``."""
        if index == 0:
            raise PlanningError("plan: the poses before the first stage are the problem's, not the plan's")
        return self.stages[index - 1].predicted_end

    def to_dict(self) -> dict:
        """A JSON-ready description (for report.json and ``--json``)."""
        return {
            "feasible": self.feasible,
            "reason": self.reason,
            "strategy": self.strategy,
            "inserting_side": str(self.inserting_side),
            "symmetric": self.symmetric,
            "pushes": self.pushes,
            "damping": self.damping,
            "total_duration": self.total_duration,
            "magnitudes": self.magnitudes,
            "targets": {str(k): v.as_array().tolist() for k, v in self.targets.items()},
            "checks": [{"name": c.name, "passed": c.passed, "adjusted": c.adjusted, "detail": c.detail}
                       for c in self.checks],
            "stages": [
                {
                    "name": s.name,
                    "kind": str(s.kind),
                    "duration": s.duration,
                    "profile": s.profile,
                    "magnitudes": s.magnitudes,
                    "fields": {str(side): {"kind": str(f.kind), **f.parameters} for side, f in s.fields.items()},
                    "predicted_end": {str(k): v.as_array().tolist() for k, v in s.predicted_end.items()},
                    "crossing_after": s.crossing_after,
                }
                for s in self.stages
            ],
        }

    def table(self) -> str:
        """The plan as a plain-text table in the spirit of the paper's Table 1."""
        header = ["stage", "left half plane", "right half plane", "dynamic", "parameters", "duration"]
        rows = []
        for s in self.stages:
            params = ", ".join(f"{k}={v:.6g}" for k, v in s.magnitudes.items())
            dynamic = "yes" if "FadeOut" in s.profile else "no"
            rows.append([s.name, str(s.fields[Side.LEFT].kind), str(s.fields[Side.RIGHT].kind), dynamic, params,
                         f"{s.duration:.3f}"])
        widths = [max(len(str(r[i])) for r in [header, *rows]) for i in range(len(header))]
        line = "  ".join("-" * w for w in widths)
        out = ["  ".join(h.ljust(w) for h, w in zip(header, widths)), line]
        out += ["  ".join(str(c).ljust(w) for c, w in zip(r, widths)) for r in rows]
        status = "feasible" if self.feasible else f"NOT feasible: {self.reason}"
        out.append(line)
        out.append(f"{'symmetric' if self.symmetric else 'asymmetric'} pair, inserting part in the "
                   f"{self.inserting_side} half plane, {self.pushes} push(es); total {self.total_duration:.3f}; "
                   f"{status}")
        for c in self.checks:
            mark = "ok" if c.passed else "FAILED"
            out.append(f"  check {c.name}: {mark}{' (adjusted)' if c.adjusted else ''} — {c.detail}")
        return "\n".join(out)
