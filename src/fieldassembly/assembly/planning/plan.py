"""What a plan is: its stages, the field kind of each half plane, where each part is, the checks.

Conventions: ``docs/conventions.md``. Every stage starts at t = 0 of its own clock. A stage owns its
geometry: its dividing line, the field kind of each half plane (:mod:`~fieldassembly.assembly.planning.kinds`),
and for each part (:class:`PartMotion`) the half plane whose field acts on it, the kind that moves it there
in closed form, and when it may cross the dividing line. Execution, the batch engine and the judge read
them from the stage, never from where a part started.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from enum import StrEnum
from typing import ClassVar

import numpy as np

from fieldassembly.assembly.planning.bounds import LowerBound
from fieldassembly.assembly.planning.kinds import FieldKind, NoField
from fieldassembly.assembly.problem import PAPER_LINE, ROLES, SIDES, DividingLine, Role, Side
from fieldassembly.errors import PlanningError
from fieldassembly.physics.fields.affine import Push
from fieldassembly.physics.fields.base import Field, FieldSum
from fieldassembly.validators import Bound, check_bounds

__all__ = [
    "StageKind",
    "PlannerSettings",
    "PartMotion",
    "StagePlan",
    "PlanCheck",
    "AssemblyPlan",
]


class StageKind(StrEnum):
    """The kinds of stage the built-in stage planners make (a new planner may bring its own)."""

    SEPARATION = "separation"
    CENTERING = "centering"
    ROTATION = "rotation"
    VERTICAL_PUSH = "vertical push"
    HORIZONTAL_PUSH = "horizontal push"
    CORRECTION = "correction"


SCALE_RANGE = (1e-100, 1e100)
"""Range of the planner's stiffness and time scales, like the damping rate's (``docs/scenario.md``)."""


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
    strategy : {"paper", "fast"}
        The strategy :func:`~fieldassembly.assembly.planning.strategy.plan_assembly` runs when it is given none:
        the paper's three stages, or the fast one (``docs/strategies.md``, "The fast strategy").
    max_force : float or None
        The actuator force bound ``F`` (force per unit area, the scenario's ``actuators.max_force``): no stage may
        ask for ``|f| > F`` anywhere on a part. None (the default): no bound, the paper's magnitudes as they are.
    """

    radial_stiffness: float = 1.0
    rotation_tau: float = 1.0
    push_tau: float = 1.0
    settle_fraction: float = 0.1
    hold_during_rotation: bool = True
    adjust: bool = True
    seating_budget: float = 0.1
    strategy: str = "paper"
    max_force: float | None = None

    BOUNDS: ClassVar[dict[str, Bound]] = {
        "radial_stiffness": Bound(float, *SCALE_RANGE),
        "rotation_tau": Bound(float, *SCALE_RANGE),
        "push_tau": Bound(float, *SCALE_RANGE),
        "settle_fraction": Bound(float, 0.0, 1.0, low_open=True, high_open=True),
        "hold_during_rotation": Bound(bool),
        "adjust": Bound(bool),
        "seating_budget": Bound(float, 0.0, 0.5, low_open=True, high_open=True),
        "strategy": Bound(str, choices=("paper", "fast")),
        "max_force": Bound(float, 0.0, SCALE_RANGE[1], low_open=True, optional=True),
    }
    """The range of each setting (the scenario's ``planner`` section is built from it)."""

    def __post_init__(self) -> None:
        check_bounds(self, "planner", PlanningError)


@dataclass(frozen=True)
class PartMotion:
    """Where a part is in a stage: the half plane whose field acts on it, and when it may cross the line.

    Attributes
    ----------
    side : Side
        The half plane the part is in while the stage's fields act (its field is the one that moves it).
    crossing_after : float or None
        Stage time after which the part may be over the dividing line (P1 enters P2's half plane coasting
        once its push is off); None when it must stay in its half plane for the whole stage.
    model : FieldKind or None
        The kind that moves the part in closed form, when it is not its half plane's kind: P2 lies outside
        the seating dock's corridor, so in the final push it moves freely (:class:`NoField`).
    """

    side: Side
    crossing_after: float | None = None
    model: FieldKind | None = None

    def __post_init__(self) -> None:
        try:
            object.__setattr__(self, "side", Side(self.side))
        except ValueError:
            raise PlanningError(f"part motion: expected a side 'left' or 'right', got {self.side!r}") from None
        if self.model is not None and not isinstance(self.model, FieldKind):
            raise PlanningError(f"part motion: expected a FieldKind as the model, got {type(self.model).__name__}")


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
        ``{Side: FieldKind}`` for both half planes (a missing one is :class:`NoField`).
    magnitudes : dict
        Of beta_r1, beta_r2, beta_1, beta_2, gamma_y, gamma_x — those this stage uses.
    profile : str
        The time profile, in words.
    duration : float
        Stage length (time units), from the closed-form settle time to the tolerance.
    predicted_end : dict
        ``{Role: Pose}`` at the end of the stage.
    parts : dict
        ``{Role: PartMotion}``: where each part is in this stage.
    line : DividingLine
        The stage's dividing line (default: the paper's ``x = 0``).
    planner : StagePlanner or None
        The stage planner that made the stage; a Monte Carlo trial asks it to re-plan the stage from the
        trial's own sensed state (``StagePlanner.replan``), and a closed-loop policy to correct it.
    checkpoint : float or None
        A time within the stage at which a closed-loop policy senses and may cut the stage short for a
        correction (the end of a final push's active phase: it can still brake an overshoot); None: none.

    Raises
    ------
    PlanningError
        For a field that is not a :class:`~fieldassembly.assembly.planning.kinds.FieldKind` (an unknown kind is
        never a no-op), or a part without a half plane.
    """

    name: str
    kind: str
    fields: dict
    magnitudes: dict
    profile: str
    duration: float
    predicted_end: dict
    parts: dict = field(default_factory=dict)
    line: DividingLine = PAPER_LINE
    planner: object = field(default=None, compare=False, repr=False)
    checkpoint: float | None = None

    def __post_init__(self) -> None:
        fields = {}
        for side, kind in dict(self.fields).items():
            try:
                side = Side(side)
            except ValueError:
                raise PlanningError(f"stage '{self.name}': expected the half planes 'left' and 'right', got "
                                    f"{side!r}") from None
            if not isinstance(kind, FieldKind):
                raise PlanningError(f"stage '{self.name}', {side} half plane: expected a FieldKind, got "
                                    f"{kind!r} ({type(kind).__name__})")
            fields[side] = kind
        for side in SIDES:
            fields.setdefault(side, NoField())
        object.__setattr__(self, "fields", fields)
        parts = {Role(r): m for r, m in dict(self.parts).items()}
        for r, m in parts.items():
            if not isinstance(m, PartMotion):
                raise PlanningError(f"stage '{self.name}', {r} part: expected a PartMotion, got {type(m).__name__}")
        missing = [str(r) for r in ROLES if r not in parts]
        if missing:
            raise PlanningError(f"stage '{self.name}': no half plane given for the {', '.join(missing)} part(s)")
        object.__setattr__(self, "parts", parts)
        if not isinstance(self.line, DividingLine):
            raise PlanningError(f"stage '{self.name}': expected a DividingLine, got {type(self.line).__name__}")

    @property
    def crossing_after(self) -> float | None:
        """When P1 may be over the dividing line in this stage (None: never)."""
        return self.parts[Role.INSERTING].crossing_after

    def side_of(self, role: Role | str) -> Side:
        """The half plane whose field acts on a part in this stage."""
        return self.parts[Role(role)].side

    def acting(self, role: Role | str) -> FieldKind:
        """The kind that moves a part in closed form: its model, or its half plane's kind."""
        motion = self.parts[Role(role)]
        return motion.model if motion.model is not None else self.fields[motion.side]

    def world_field(self) -> Field:
        """The fields of both half planes, each confined to its half plane of the stage's line, as one field."""
        built = [f for f in (kind.build(self.line.region(side)) for side, kind in self.fields.items())
                 if f is not None]
        if not built:
            return Push(0.0, 0.0)
        return built[0] if len(built) == 1 else FieldSum(tuple(built))

    def with_fields(self, fields: dict, **changes) -> "StagePlan":
        """A copy with other field kinds (and any other attribute changed)."""
        return replace(self, fields={**self.fields, **fields}, **changes)

    def take(self, rows) -> "StagePlan":
        """The stage of some trials of a batch: every per-trial value indexed (see ``FieldKind.take``)."""
        duration = self.duration
        if isinstance(duration, np.ndarray) and duration.ndim == 1:
            duration = duration[rows]
            duration = float(duration) if np.ndim(duration) == 0 else duration
        parts = {r: m if m.model is None else replace(m, model=m.model.take(rows)) for r, m in self.parts.items()}
        return replace(self, fields={s: k.take(rows) for s, k in self.fields.items()}, duration=duration,
                       parts=parts)

    def blend(self, other: "StagePlan", mask) -> "StagePlan":
        """``other``'s per-trial values (field kinds, duration) where ``mask`` holds, this stage's elsewhere."""
        mask = np.asarray(mask, dtype=bool)
        fields = {side: kind.blend(other.fields[side], mask) for side, kind in self.fields.items()}
        duration = np.where(mask, np.asarray(other.duration, dtype=float), np.asarray(self.duration, dtype=float))
        return replace(self, fields=fields, duration=duration)

    def to_dict(self) -> dict:
        """A JSON-ready description (report.json's ``plan.stages``)."""
        return {
            "name": self.name,
            "kind": str(self.kind),
            "duration": self.duration,
            "profile": self.profile,
            "magnitudes": self.magnitudes,
            "fields": {str(side): {"kind": f.name, **f.parameters} for side, f in self.fields.items()},
            "parts": {str(r): {"side": str(m.side), "crossing_after": m.crossing_after,
                               "model": None if m.model is None else m.model.name} for r, m in self.parts.items()},
            "line": {"angle": self.line.angle, "offset": self.line.offset},
            "checkpoint": self.checkpoint,
            "predicted_end": {str(k): v.as_array().tolist() for k, v in self.predicted_end.items()},
            "crossing_after": self.crossing_after,
        }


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
    bound : LowerBound or None
        The least total time the actuator force bound allows
        (:func:`~fieldassembly.assembly.planning.bounds.total_time_lower_bound`); None without a bound.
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
    bound: LowerBound | None = None

    @property
    def lower_bound(self) -> float | None:
        """The least total time the force bound allows (report.json's ``plan.lower_bound``), or None."""
        return None if self.bound is None else self.bound.time

    @property
    def line(self) -> DividingLine:
        """The dividing line of the plan's first stage (the line the parts start on either side of)."""
        return self.stages[0].line if self.stages else PAPER_LINE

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
        raise PlanningError(f"no stage of kind {kind!r}; stages are {[s.name for s in self.stages]}")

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
            "lower_bound": self.lower_bound,
            "lower_bound_parts": None if self.bound is None else self.bound.to_dict()["parts"],
            "max_force": self.settings.max_force,
            "magnitudes": self.magnitudes,
            "targets": {str(k): v.as_array().tolist() for k, v in self.targets.items()},
            "checks": [{"name": c.name, "passed": c.passed, "adjusted": c.adjusted, "detail": c.detail}
                       for c in self.checks],
            "stages": [s.to_dict() for s in self.stages],
        }

    def table(self) -> str:
        """The plan as a plain-text table in the spirit of the paper's Table 1."""
        header = ["stage", "left half plane", "right half plane", "dynamic", "parameters", "duration"]
        rows = []
        for s in self.stages:
            params = ", ".join(f"{k}={v:.6g}" for k, v in s.magnitudes.items())
            dynamic = "yes" if "FadeOut" in s.profile else "no"
            rows.append([s.name, s.fields[Side.LEFT].name, s.fields[Side.RIGHT].name, dynamic, params,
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
        if self.bound is not None:
            out.append(f"lower bound on the total time at max_force {self.bound.max_force:.6g}: "
                       f"{self.bound.time:.3f} (bang-bang, docs/strategies.md)")
        for s in self.stages:
            if s.line != PAPER_LINE:
                out.append(f"  stage {s.name}: dividing line n · p = {s.line.offset:.6g}, n at angle {s.line.angle:.6g} "
                           f"rad; the {Role.INSERTING} part in its {s.side_of(Role.INSERTING)} half plane")
        for c in self.checks:
            mark = "ok" if c.passed else "FAILED"
            out.append(f"  check {c.name}: {mark}{' (adjusted)' if c.adjusted else ''} — {c.detail}")
        return "\n".join(out)
