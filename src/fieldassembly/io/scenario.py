"""Scenario files: YAML (or TOML), validated with pydantic, then checked physically.

Every key is documented in ``docs/scenario.md``; conventions in ``docs/conventions.md``. Every
error is a :class:`~fieldassembly.errors.ScenarioError` whose message starts with the key path,
for example ``parts.inserting.density: expected a number > 0, got -1``.

Files are read within the budgets of :mod:`fieldassembly.io.loading` (size, aliases, nesting; YAML
1.2 scalars: ``1e3`` is a float, ``017`` is 17, ``yes`` is a string) and duplicate keys are
rejected. A part may have at most :data:`MAX_VERTICES` vertices, holes included.
"""

from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import (
    AfterValidator,
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    create_model,
    field_validator,
    model_validator,
)

from fieldassembly.assembly.planning import PlannerSettings
from fieldassembly.assembly.planning.plan import SCALE_RANGE
from fieldassembly.assembly.planning.policy import FeedbackSettings, SensingModel
from fieldassembly.assembly.problem import ANGLE_LIMIT, RESOLUTION, AssemblyProblem, AssemblySpec, Tolerance, Workspace
from fieldassembly.errors import FieldAssemblyError, ScenarioError
from fieldassembly.geometry.part import Part
from fieldassembly.geometry.pose import Pose
from fieldassembly.geometry.shapes import make_shape
from fieldassembly.io.catalog import DEFAULT_EXAMPLE, example_text, list_examples
from fieldassembly.io.loading import parse_text, parse_yaml, read_text_file
from fieldassembly.physics.contact.settings import ContactSettings
from fieldassembly.physics.dynamics import IntegratorSettings
from fieldassembly.validators import Bound, describe

__all__ = [
    "MAX_VERTICES",
    "MAX_HOLES",
    "MAX_ANGLE",
    "Scenario",
    "load_scenario",
    "parse_scenario",
    "list_examples",
    "load_example",
    "example_text",
    "DEFAULT_EXAMPLE",
]


MAX_VERTICES = 2_000
"""Most vertices of one part, shell and holes together (``docs/scenario.md``, Limits): a part at the limit
with every other vertex reflex plans, runs and gets its uncertainty analysis in about 25 s of CPU time."""
MAX_HOLES = 100
"""Most holes of one part (``docs/scenario.md``, Limits)."""
MAX_TRIALS = 10_000_000
"""Most Monte Carlo trials of one run or one sweep point."""

MAX_ANGLE = ANGLE_LIMIT
"""Largest magnitude of an angle in a scenario, in radians (angles repeat every 2 pi; beyond this the
sum of a large angle and a small turn loses digits that the orientation tolerance needs)."""

Finite = Annotated[float, Field(allow_inf_nan=False, strict=True)]
Positive = Annotated[float, Field(gt=0, allow_inf_nan=False, strict=True)]
Point = Annotated[list[Finite], Field(min_length=2, max_length=2)]
NonNegativeFinite = Annotated[float, Field(ge=0, allow_inf_nan=False, strict=True)]




def _pose_angle(pose: list[float]) -> list[float]:
    if abs(pose[2]) > MAX_ANGLE:
        raise ValueError(f"the angle (the third value) must lie within ±{MAX_ANGLE:g} rad, got {pose[2]:.6g}")
    return pose


PoseList = Annotated[list[Finite], Field(min_length=3, max_length=3), AfterValidator(_pose_angle)]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, frozen=True)


def spec_type(bound: Bound) -> Any:
    """The pydantic type of a setting of range ``bound`` (:class:`~fieldassembly.validators.Bound`)."""
    if bound.kind is bool:
        kind: Any = bool
    elif bound.kind is str:
        kind = Literal[bound.choices]
    else:
        extra = {"allow_inf_nan": False} if bound.kind is float else {}
        kind = Annotated[bound.kind, Field(strict=True, **extra), AfterValidator(_bound_check(bound))]
    return kind | None if bound.optional else kind


def _bound_check(bound: Bound):
    """The range check of ``bound`` as a pydantic validator, with the settings' own message (ends in %g)."""
    def check(value):
        try:
            return bound.check(value, "value", ValueError)
        except ValueError as exc:
            raise ValueError(str(exc).removeprefix("value: ")) from None
    return check


Angle = Annotated[float, Field(allow_inf_nan=False, strict=True),
                  AfterValidator(_bound_check(Bound(float, -MAX_ANGLE, MAX_ANGLE)))]


def spec_key(settings: type, name: str) -> Any:
    """The annotated pydantic type of one key, with the default of the settings dataclass's field ``name``."""
    default = next(f.default for f in dataclasses.fields(settings) if f.name == name)
    return Annotated[spec_type(settings.BOUNDS[name]), Field(default=default)]


def settings_spec(name: str, settings: type, keys: tuple[str, ...] | None = None,
                  base: type[BaseModel] | None = None) -> type[BaseModel]:
    """A scenario section whose keys, types, ranges and defaults are those of a settings dataclass.

    ``keys`` (default: all in its ``BOUNDS``) are the fields the scenario exposes, ``base`` a model with keys of the
    section's own (default: none). The dataclass is the one source of truth; the section only reads it.
    """
    keys = tuple(settings.BOUNDS) if keys is None else keys
    return create_model(name, __base__=base or _Strict, **{key: spec_key(settings, key) for key in keys})


class WorkspaceSpec(_Strict):
    width: Positive
    height: Positive


class ShapeSpec(BaseModel):
    """A library shape: ``library`` names it; every other key is one of its parameters."""

    model_config = ConfigDict(extra="allow", strict=True, frozen=True)
    library: str

    @model_validator(mode="after")
    def _numbers(self):
        for key, value in (self.model_extra or {}).items():
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(f"shape parameter '{key}' must be a finite number, got {value!r}")
        return self

    def params(self) -> dict:
        return {k: float(v) for k, v in (self.model_extra or {}).items()}


class PartSpec(_Strict):
    @model_validator(mode="before")
    @classmethod
    def _bounded(cls, data):
        if isinstance(data, dict):
            holes = data.get("holes")
            if isinstance(holes, list) and len(holes) > MAX_HOLES:
                raise ValueError(f"the part has {len(holes)} holes; at most {MAX_HOLES} holes are allowed "
                                 "(docs/scenario.md, Limits)")
            count = 0
            for key in ("vertices", "holes"):
                value = data.get(key)
                if isinstance(value, list):
                    count += len(value) if key == "vertices" else sum(len(h) for h in value if isinstance(h, list))
            if count > MAX_VERTICES:
                raise ValueError(f"the part has {count} vertices (holes included); at most {MAX_VERTICES} are "
                                 "allowed (docs/scenario.md, Limits)")
        return data

    vertices: list[Point] | None = None
    holes: list[list[Point]] = []
    shape: ShapeSpec | None = None
    density: Positive = 1.0
    pose: PoseList
    sensed_theta: Angle | None = None
    name: str | None = None

    @model_validator(mode="after")
    def _one_geometry(self):
        if (self.vertices is None) == (self.shape is None):
            raise ValueError("give exactly one of 'vertices' or 'shape'")
        if self.shape is not None and self.holes:
            raise ValueError("'holes' go with 'vertices', not with a library 'shape'")
        return self


class PartsSpec(_Strict):
    inserting: PartSpec
    inserted: PartSpec


class AssemblySpecModel(_Strict):
    inserted_theta: Angle = 0.0
    relative_pose: PoseList


ToleranceSpec = settings_spec("ToleranceSpec", Tolerance)


class _ContactSwitch(_Strict):
    enabled: bool = True


ContactSpec = settings_spec("ContactSpec", ContactSettings, ("restitution", "friction"), base=_ContactSwitch)


PlannerSpec = settings_spec("PlannerSpec", PlannerSettings,
                            tuple(key for key in PlannerSettings.BOUNDS if key != "max_force"))


class ActuatorsSpec(_Strict):
    """The actuator array's limits: ``max_force``, the largest force per unit area any stage may ask for."""

    max_force: Any = None

    @field_validator("max_force", mode="before")
    @classmethod
    def _force(cls, v: Any) -> Any:
        if v is None:
            return v
        ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and 0 < v <= SCALE_RANGE[1]
        if not ok:
            raise ValueError(f"expected a positive finite number, got {describe(v)}")
        return float(v)


IntegratorSpec = settings_spec("IntegratorSpec", IntegratorSettings, ("rtol", "atol"))


Distribution = Literal["gaussian", "bounded"]
NonNegative = Annotated[float, Field(ge=0, allow_inf_nan=False, strict=True)]


RelativeError = Annotated[float, Field(ge=0, le=0.5, allow_inf_nan=False, strict=True)]


class ErrorSpec(_Strict):
    distribution: Distribution = "gaussian"
    scale: NonNegative = 0.0


class RelativeErrorSpec(_Strict):
    distribution: Distribution = "gaussian"
    scale: RelativeError = 0.0


class AngleErrorSpec(_Strict):
    distribution: Distribution = "gaussian"
    scale: Annotated[float, Field(ge=0, le=math.pi, allow_inf_nan=False, strict=True)] = 0.0


class FieldErrorSpec(_Strict):
    distribution: Distribution = "gaussian"
    radial: RelativeError = 0.0
    curl: RelativeError = 0.0
    push: RelativeError = 0.0


class MonteCarloSection(_Strict):
    trials: Annotated[int, Field(ge=1, le=MAX_TRIALS, strict=True)] = 1000
    seed: Annotated[int, Field(ge=0, lt=2**63, strict=True)] = 0
    chunk_size: Annotated[int, Field(ge=1, le=1_000_000, strict=True)] = 500
    initial_positions: Literal["uniform", "nominal", "anywhere"] = "uniform"
    initial_orientations: Literal["fixed", "uniform"] = "fixed"
    sensing_error: AngleErrorSpec = AngleErrorSpec()
    field_error: FieldErrorSpec = FieldErrorSpec()
    damping_error: RelativeErrorSpec = RelativeErrorSpec()
    timing_jitter: ErrorSpec = ErrorSpec()
    actuator_pitch: Positive | None = None
    push_direction_error: AngleErrorSpec = AngleErrorSpec()


SensingErrorSpec = settings_spec("SensingErrorSpec", SensingModel)


class FeedbackSpec(_Strict):
    sense_after: Annotated[list[Literal["centering", "rotation", "push"]], Field(max_length=3)] = [
        "centering", "rotation", "push"]
    sensing_error: SensingErrorSpec = SensingErrorSpec()
    max_corrections: spec_key(FeedbackSettings, "max_corrections")
    seed: spec_key(FeedbackSettings, "seed")
    max_frames: spec_key(FeedbackSettings, "max_frames")

    @field_validator("sense_after")
    @classmethod
    def _once(cls, v: list) -> list:
        if len(set(v)) != len(v):
            raise ValueError(f"expected each of centering, rotation, push at most once, got {v}")
        return v


class UncertaintySourcesSpec(_Strict):
    sensing_error: NonNegative = 0.0
    beta_relative_error: NonNegative = 0.0
    gamma_relative_error: NonNegative = 0.0
    damping_relative_error: NonNegative = 0.0
    push_direction_error: NonNegative = 0.0


class UncertaintySection(_Strict):
    position_uncertainty: NonNegative | None = None
    orientation_uncertainty: Annotated[float, Field(ge=0, le=math.pi, allow_inf_nan=False, strict=True)] | None = None
    velocity_uncertainty: Annotated[float, Field(ge=0, lt=math.pi / 2, allow_inf_nan=False, strict=True)] | None = None
    friction: NonNegative = 0.0
    goal_tolerance: Positive | None = None
    precision_threshold: Annotated[float, Field(gt=0, lt=1, strict=True)] = 0.2
    sources: UncertaintySourcesSpec | None = None


class Scenario(_Strict):
    """A whole scenario file. See ``docs/scenario.md`` for every key."""

    name: str = "scenario"
    description: str = ""
    damping: Positive
    workspace: WorkspaceSpec
    parts: PartsSpec
    assembly: AssemblySpecModel
    tolerance: ToleranceSpec = ToleranceSpec()
    planner: PlannerSpec = PlannerSpec()
    actuators: ActuatorsSpec = ActuatorsSpec()
    contact: ContactSpec = ContactSpec()
    integrator: IntegratorSpec = IntegratorSpec()
    monte_carlo: MonteCarloSection = MonteCarloSection()
    uncertainty: UncertaintySection | None = None
    feedback: FeedbackSpec | None = None

    @field_validator("name")
    @classmethod
    def _name(cls, v: str) -> str:
        if not re.fullmatch(r"[A-Za-z0-9_.-]+", v):
            raise ValueError(f"expected letters, digits, '_', '-' or '.', got {v!r}")
        return v

    def build_part(self, role: str) -> Part:
        spec: PartSpec = getattr(self.parts, role)
        key = f"parts.{role}"
        name = spec.name or role
        try:
            if spec.shape is not None:
                return make_shape(spec.shape.library, density=spec.density, name=name, **spec.shape.params())
            return Part(np.asarray(spec.vertices, dtype=float), density=spec.density,
                        holes=[np.asarray(h, dtype=float) for h in spec.holes], name=name)
        except FieldAssemblyError as exc:
            where = "shape" if spec.shape is not None else "vertices"
            raise ScenarioError(f"{key}.{where}: {exc}") from None

    def to_problem(self) -> AssemblyProblem:
        """Build the assembly problem and check it physically (raises ScenarioError)."""
        inserting, inserted = self.build_part("inserting"), self.build_part("inserted")
        ws = Workspace(self.workspace.width, self.workspace.height)
        poses = {"inserting": Pose(*self.parts.inserting.pose), "inserted": Pose(*self.parts.inserted.pose)}
        parts = {"inserting": inserting, "inserted": inserted}
        region = ws.polygon()
        size = max(self.workspace.width, self.workspace.height)
        slack = RESOLUTION * size
        if self.tolerance.position < RESOLUTION * size:
            raise ScenarioError(
                f"tolerance.position: expected at least {RESOLUTION:g} of the workspace size "
                f"({RESOLUTION * size:.3g}), got {self.tolerance.position!r}; double precision cannot resolve less")
        for role, part in parts.items():
            poly = part.polygon_world(poses[role])
            if not region.buffer(slack).contains(poly):
                b = poly.bounds
                raise ScenarioError(
                    f"parts.{role}.pose: the part extends outside the workspace "
                    f"(x [{b[0]:.4g}, {b[2]:.4g}], y [{b[1]:.4g}, {b[3]:.4g}] vs "
                    f"{self.workspace.width:g} x {self.workspace.height:g})"
                )
            side = "left" if part.centroid_world(poses[role])[0] < 0 else "right"
            room = ws.turning_room(side)
            if part.radius > room:
                raise ScenarioError(
                    f"workspace: too small for the parts: the {role} part (radius {part.radius:.4g} about its "
                    f"centroid) cannot turn inside a half plane of {self.workspace.width / 2:g} x "
                    f"{self.workspace.height:g} (room {room:.4g} around its origin)"
                )
        overlap = parts["inserting"].polygon_world(poses["inserting"]).intersection(
            parts["inserted"].polygon_world(poses["inserted"])).area
        if overlap > 0:
            raise ScenarioError(
                f"parts.inserted.pose: expected the inserted part clear of the inserting part at the start, got an "
                f"overlap of area {overlap:.4g} with the inserting part at {list(self.parts.inserting.pose)}")
        problem = AssemblyProblem(
            inserting, inserted, self.damping, ws, poses["inserting"], poses["inserted"],
            AssemblySpec(self.assembly.inserted_theta, Pose(*self.assembly.relative_pose)),
            Tolerance(**self.tolerance.model_dump()),
            self.parts.inserting.sensed_theta, self.parts.inserted.sensed_theta, self.name,
            self.contact_settings(),
        )
        targets = problem.target_poses()
        for role in ("inserting", "inserted"):
            poly = parts[role].polygon_world(targets[role])
            if not region.buffer(slack).contains(poly):
                b = poly.bounds
                raise ScenarioError(
                    f"assembly.relative_pose: the assembled {role} part lies outside the workspace "
                    f"(x [{b[0]:.4g}, {b[2]:.4g}], y [{b[1]:.4g}, {b[3]:.4g}] vs "
                    f"{self.workspace.width:g} x {self.workspace.height:g})")
        assembled = inserting.polygon_world(targets["inserting"]).intersection(
            inserted.polygon_world(targets["inserted"])).area
        if assembled > self.tolerance.overlap * min(inserting.area, inserted.area):
            raise ScenarioError(
                f"assembly.relative_pose: the parts overlap when assembled (area {assembled:.4g}); "
                "the relative pose must put the inserting part beside or inside a cavity of the inserted part"
            )
        return problem

    def contact_settings(self) -> ContactSettings | None:
        """The ``contact`` section as the contact engine's settings (None when disabled)."""
        if not self.contact.enabled:
            return None
        return ContactSettings(restitution=self.contact.restitution, friction=self.contact.friction)

    def planner_settings(self) -> PlannerSettings:
        """The ``planner`` section with the ``actuators`` force bound, as the planner's settings."""
        return PlannerSettings(**self.planner.model_dump(), max_force=self.actuators.max_force)

    def feedback_settings(self) -> FeedbackSettings | None:
        """The ``feedback`` section as the closed loop's settings (None: the plan runs open loop)."""
        if self.feedback is None:
            return None
        f = self.feedback
        sensing = SensingModel(**f.sensing_error.model_dump())
        return FeedbackSettings(tuple(f.sense_after), sensing, f.max_corrections, f.seed, f.max_frames)

    def echo(self) -> dict:
        """The scenario as plain data, for report.json."""
        return self.model_dump(mode="json", exclude_none=True)


def _format_error(err: dict) -> str:
    loc = ".".join(str(p) for p in err["loc"] if not (isinstance(p, str) and p.startswith("function-")))
    kind = err["type"]
    if kind == "extra_forbidden":
        return f"{loc}: unknown key"
    if kind == "missing":
        return f"{loc}: missing required key"
    msg = err["msg"].removeprefix("Value error, ")
    got = err.get("input")
    if kind in ("value_error", "assertion_error"):
        return f"{loc or 'scenario'}: {msg}"
    return f"{loc or 'scenario'}: {msg[0].lower() + msg[1:]}, got {describe(got)}"


def parse_scenario(data: Any, source: str = "scenario") -> Scenario:
    """Validate already-parsed data (a dict) as a scenario."""
    if not isinstance(data, dict):
        raise ScenarioError(f"{source}: expected a mapping of keys at the top level, got {type(data).__name__}")
    try:
        return Scenario.model_validate(data)
    except ValidationError as exc:
        errors = exc.errors()
        more = f" (and {len(errors) - 1} more problem{'s' if len(errors) > 2 else ''})" if len(errors) > 1 else ""
        raise ScenarioError(_format_error(errors[0]) + more) from None


def load_scenario(path: str | Path) -> Scenario:
    """Read, parse and validate a scenario file (``.yaml``, ``.yml`` or ``.toml``).

    Raises
    ------
    ScenarioError
        Unreadable or malformed file, unknown keys, wrong types, non-finite numbers.
    """
    path = Path(path)
    text = read_text_file(path)
    return parse_scenario(parse_text(text, path.suffix.lower(), str(path)), str(path))


def load_example(name: str = DEFAULT_EXAMPLE) -> Scenario:
    """Parse a built-in example."""
    return parse_scenario(parse_yaml(example_text(name), f"example {name}"), f"example {name}")
