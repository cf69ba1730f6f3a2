"""The three-stage assembly planner (paper sections 1.3 and 3).

Conventions: ``docs/conventions.md``. The work surface is ``x in [-W/2, W/2], y in [-H/2, H/2]``,
split by the dividing line ``x = 0`` into a left and a right half plane whose origins are
``(±W/4, 0)``. Every stage starts at t = 0 of its own clock.

Stages
------
1. **Centering.** A radial field per half plane (eq. 6) with stiffness ``beta_r`` moves each part's
   centroid to its half plane's origin (eqs. 8–9, corrected in NOTES.md).
2. **Rotation.** A dynamic curl per half plane (eq. 11) turns each part by the shortest signed turn
   from its *sensed* angle to its assembly angle, ``beta = theta k / G`` (eq. 15). The radial field
   stays on as a hold: it exerts no torque (eq. 10) so it leaves the turn unchanged, and it damps the
   drift a residual centering offset would cause (NOTES.md).
3. **Push.** One horizontal push for a symmetric pair, or a vertical then a horizontal push for an
   asymmetric pair (eqs. 16–17), each ``gamma = d k / G``, active only in the inserting part's half
   plane. The inserted part's half plane holds it with its radial field during the vertical push and
   is switched off during the horizontal push, which the inserting part enters while coasting.

Checks the paper assumes, and what the planner changes when one fails:

* **Centering overshoot** — the worst start allowed in the half plane must not overshoot out of it.
  The radial stiffness is lowered (a higher damping ratio ``k / (2 sqrt(rho beta_r))``).
* **Active push phase** — the inserting part must stay wholly in its own half plane while the push
  is on. NOTES.md: ``d1/d`` depends on ``a = k tau / rho`` and the paper's ``d2/d > 1/2`` fails for
  ``k/rho > 0.613``. The push's time scale ``tau`` is lowered.
* **Approach path** — the swept area of the horizontal push must clear the inserted part until
  the final contact. Nothing can be changed: the plan fails with its reason.
* **Workspace** — the centered, rotating and pushed parts must lie inside the workspace.

A plan that cannot succeed is returned with ``feasible = False`` and its reason.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
import numpy as np
import shapely
from scipy import optimize
from shapely.geometry import Polygon

from fieldassembly import closed_form as cf
from fieldassembly.errors import PlanningError
from fieldassembly.fields import Curl, FadeOut, Field, FieldSum, HalfPlane, Push, Radial
from fieldassembly.geometry import Part, Pose, rotation_matrix

__all__ = [
    "Workspace",
    "Tolerance",
    "AssemblySpec",
    "PlannerSettings",
    "AssemblyProblem",
    "HalfPlaneField",
    "StagePlan",
    "PlanCheck",
    "AssemblyPlan",
    "plan_assembly",
    "wrap_angle",
    "allowed_centroids",
    "worst_offset",
    "settle_first_order",
]

SIDES = ("left", "right")

RATE_RANGE = (1e-100, 1e100)
"""Damping rates k/rho the closed forms can evaluate without overflow (any unit system fits inside)."""

GEOMETRY_RTOL = 1e-9
"""Slack of geometric containment tests, relative to the workspace size (scale-free checks)."""

STAGE_BUDGET = 1e4
"""Largest stage duration, in units of the stage's fastest time scale, that a plan may ask for.

The fastest time scale is the shortest of the damping time rho/k, the radial or curl period
sqrt(rho/beta) and the profile's tau, over both parts. The integrator needs one to three steps per
such unit (the built-in examples' stages last 20 to 70 units), so the budget bounds the simulation
work of every stage to a few tens of thousands of steps (``docs/scenario.md``, Limits).
"""


def stage_time_scales(stage: "StagePlan", problem: "AssemblyProblem") -> dict[str, float]:
    """The rates (1/time) of a stage's dynamics for both parts: damping, stiffness and profile.

    Returns a mapping from a description (``"k/rho (inserting)"``, ``"sqrt(beta_r/rho) (left)"``,
    ``"1/tau (right)"``) to the rate.
    """
    rates = {}
    for role in ("inserting", "inserted"):
        rho = problem.part(role).density
        rates[f"k/rho ({role})"] = problem.damping / rho
        hpf = stage.fields.get(problem.side_of(role))
        if hpf is None:
            continue
        p = hpf.parameters
        for key in ("beta_r", "beta"):
            if key in p:
                rates[f"sqrt({key}/rho) ({role})"] = math.sqrt(abs(float(p[key])) / rho)
        if "tau" in p:
            rates[f"1/tau ({role})"] = 1.0 / float(p["tau"])
    return rates


def check_simulation_budget(stage: "StagePlan", problem: "AssemblyProblem") -> None:
    """Raise PlanningError when a stage lasts more than :data:`STAGE_BUDGET` of its fastest time scale."""
    rates = stage_time_scales(stage, problem)
    name, fastest = max(rates.items(), key=lambda item: item[1])
    units = stage.duration * fastest
    if not (math.isfinite(stage.duration) and math.isfinite(units)) or units > STAGE_BUDGET:
        raise PlanningError(
            f"stage '{stage.name}': it would last {stage.duration:.3g} time units, {units:.3g} times its fastest "
            f"time scale ({name} = {fastest:.3g}); the budget is {STAGE_BUDGET:g}: the damping, densities, "
            "field magnitudes and planner time scales are too far apart to simulate")


def wrap_angle(angle: float) -> float:
    """The equivalent angle in (-pi, pi]: the shortest signed turn."""
    wrapped = math.remainder(angle, 2 * math.pi)
    return math.pi if wrapped == -math.pi else wrapped


@dataclass(frozen=True)
class Workspace:
    """The work surface ``x in [-width/2, width/2], y in [-height/2, height/2]``."""

    width: float
    height: float

    def __post_init__(self) -> None:
        for name in ("width", "height"):
            v = float(getattr(self, name))
            if not math.isfinite(v) or v <= 0:
                raise PlanningError(f"workspace.{name}: expected a finite number > 0, got {getattr(self, name)!r}")
            object.__setattr__(self, name, v)

    def origin(self, side: str) -> np.ndarray:
        """The origin of a half plane: ``(-W/4, 0)`` on the left, ``(W/4, 0)`` on the right."""
        return np.array([-self.width / 4 if side == "left" else self.width / 4, 0.0])

    def region(self, side: str) -> HalfPlane:
        """The half plane as a field region: ``x <= 0`` (left) or ``x >= 0`` (right)."""
        return HalfPlane((1.0, 0.0), 0.0) if side == "left" else HalfPlane((-1.0, 0.0), 0.0)

    def half_bounds(self, side: str) -> tuple[float, float, float, float]:
        """``(xmin, xmax, ymin, ymax)`` of a half plane within the workspace."""
        w, h = self.width / 2, self.height / 2
        return (-w, 0.0, -h, h) if side == "left" else (0.0, w, -h, h)

    def turning_room(self, side: str) -> float:
        """Radius of the largest disk about a half plane's origin that fits in that half plane."""
        xmin, xmax, ymin, ymax = self.half_bounds(side)
        o = self.origin(side)
        return float(min(o[0] - xmin, xmax - o[0], o[1] - ymin, ymax - o[1]))

    def polygon(self) -> Polygon:
        return shapely.box(-self.width / 2, -self.height / 2, self.width / 2, self.height / 2)


def other_side(side: str) -> str:
    return "right" if side == "left" else "left"


@dataclass(frozen=True)
class Tolerance:
    """Success tolerances on the final relative pose: position (length) and orientation (rad)."""

    position: float = 1e-3
    orientation: float = 1e-3
    overlap: float = 1e-6
    """Overlap area, as a fraction of the smaller part's area, that counts as an overlap."""

    def __post_init__(self) -> None:
        for name in ("position", "orientation", "overlap"):
            v = float(getattr(self, name))
            if not math.isfinite(v) or v <= 0:
                raise PlanningError(f"tolerance.{name}: expected a finite number > 0, got {getattr(self, name)!r}")
            object.__setattr__(self, name, v)


@dataclass(frozen=True)
class AssemblySpec:
    """Where the parts go: P2's orientation, and P1's frame in P2's frame when assembled."""

    inserted_theta: float
    relative_pose: Pose

    def __post_init__(self) -> None:
        object.__setattr__(self, "relative_pose", Pose.coerce(self.relative_pose))
        object.__setattr__(self, "inserted_theta", float(self.inserted_theta))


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
        Keep the radial field on during the curl stage (see the module docstring).
    """

    radial_stiffness: float = 1.0
    rotation_tau: float = 1.0
    push_tau: float = 1.0
    settle_fraction: float = 0.1
    hold_during_rotation: bool = True
    adjust: bool = True
    """When False the planner only reports failed checks and changes nothing (for comparison)."""

    def __post_init__(self) -> None:
        for name in ("radial_stiffness", "rotation_tau", "push_tau", "settle_fraction"):
            v = float(getattr(self, name))
            if not math.isfinite(v) or v <= 0:
                raise PlanningError(f"planner.{name}: expected a finite number > 0, got {getattr(self, name)!r}")
            object.__setattr__(self, name, v)
        if self.settle_fraction >= 1:
            raise PlanningError(f"planner.settle_fraction: expected a number in (0, 1), got {self.settle_fraction!r}")


@dataclass(frozen=True, eq=False)
class AssemblyProblem:
    """Everything about one assembly task.

    The planner reads only what the paper's strategy may know: the parts, the damping, the
    workspace, which half plane each part is in, and the *sensed* angles. ``inserting_pose`` and
    ``inserted_pose`` are the true initial poses, used by the execution.
    """

    inserting: Part
    inserted: Part
    damping: float
    workspace: Workspace
    inserting_pose: Pose
    inserted_pose: Pose
    assembly: AssemblySpec
    tolerance: Tolerance = field(default_factory=Tolerance)
    inserting_sensed_theta: float | None = None
    inserted_sensed_theta: float | None = None
    name: str = "assembly"

    def __post_init__(self) -> None:
        k = float(self.damping)
        if not math.isfinite(k) or k <= 0:
            raise PlanningError(f"damping: expected a finite number > 0, got {self.damping!r}")
        object.__setattr__(self, "damping", k)
        for role in ("inserting", "inserted"):
            rate = k / self.part(role).density
            if not RATE_RANGE[0] <= rate <= RATE_RANGE[1]:
                raise PlanningError(
                    f"damping: k/rho = {rate:.3g} for the {role} part (damping {k:.3g}, density "
                    f"{self.part(role).density:.3g}); expected a rate in [{RATE_RANGE[0]:g}, {RATE_RANGE[1]:g}]")
        object.__setattr__(self, "inserting_pose", Pose.coerce(self.inserting_pose))
        object.__setattr__(self, "inserted_pose", Pose.coerce(self.inserted_pose))
        if self.inserting_sensed_theta is None:
            object.__setattr__(self, "inserting_sensed_theta", self.inserting_pose.theta)
        if self.inserted_sensed_theta is None:
            object.__setattr__(self, "inserted_sensed_theta", self.inserted_pose.theta)
        sides = {self.side_of("inserting"), self.side_of("inserted")}
        if len(sides) != 2:
            raise PlanningError(
                f"parts: both parts start in the {sides.pop()} half plane; the strategy needs one part in each "
                "(paper, assumption 1)"
            )

    def part(self, role: str) -> Part:
        return self.inserting if role == "inserting" else self.inserted

    def pose(self, role: str) -> Pose:
        return self.inserting_pose if role == "inserting" else self.inserted_pose

    def sensed_theta(self, role: str) -> float:
        return float(self.inserting_sensed_theta if role == "inserting" else self.inserted_sensed_theta)

    def side_of(self, role: str) -> str:
        """The half plane a part starts in, from the sign of its centroid's x."""
        c = self.part(role).centroid_world(self.pose(role))
        return "left" if c[0] < 0 else "right"

    @property
    def inserting_side(self) -> str:
        return self.side_of("inserting")

    def target_poses(self) -> dict[str, Pose]:
        """Assembled poses: P2 centred in its half plane at ``inserted_theta``, P1 at the relative pose."""
        side2 = self.side_of("inserted")
        p2 = self.inserted.pose_from_centroid(self.workspace.origin(side2), self.assembly.inserted_theta)
        p1 = p2.compose(self.assembly.relative_pose)
        return {"inserting": p1, "inserted": p2}

    def with_changes(self, **changes) -> "AssemblyProblem":
        return replace(self, **changes)


@dataclass(frozen=True)
class HalfPlaneField:
    """The field a stage applies in one half plane.

    Attributes
    ----------
    kind : str
        ``"radial"``, ``"curl + radial hold"``, ``"curl"``, ``"push"``, ``"radial hold"`` or ``"none"``.
    field : Field or None
        The field, already confined to its half plane.
    parameters : dict
        Its magnitudes, for the plan table and the report.
    """

    kind: str
    field: Field | None
    parameters: dict

    @classmethod
    def build(cls, kind: str, parameters: dict, region: HalfPlane) -> "HalfPlaneField":
        """Build the field of a half plane from its kind and parameters, confined to ``region``.

        Parameters by kind: ``radial`` / ``radial hold``: beta_r, center; ``curl``: beta, tau,
        center; ``curl + radial hold``: the curl's and beta_r; ``push``: gamma, angle, tau;
        ``none``: nothing. The Monte Carlo engine rebuilds perturbed plans through this too.
        """
        p = parameters
        if kind in ("radial", "radial hold"):
            fld = Radial(p["beta_r"], tuple(p["center"]))
        elif kind in ("curl", "curl + radial hold"):
            fld = Curl(p["beta"], tuple(p["center"]), profile=FadeOut(tau=p["tau"]))
            if kind == "curl + radial hold":
                fld = fld + Radial(p["beta_r"], tuple(p["center"]))
        elif kind == "push":
            fld = Push(p["gamma"], p["angle"], profile=FadeOut(tau=p["tau"]))
        elif kind == "none":
            return cls("none", None, {})
        else:
            raise PlanningError(f"half-plane field kind: expected radial, radial hold, curl, curl + radial hold, "
                                f"push or none, got {kind!r}")
        return cls(kind, fld.within(region), dict(parameters))


@dataclass(frozen=True)
class StagePlan:
    """One stage of the plan.

    Attributes
    ----------
    name : str
        ``"centering"``, ``"rotation"``, ``"vertical push"`` or ``"horizontal push"``.
    fields : dict
        ``{"left": HalfPlaneField, "right": HalfPlaneField}``.
    magnitudes : dict
        Of beta_r1, beta_r2, beta_1, beta_2, gamma_y, gamma_x — those this stage uses.
    profile : str
        The time profile, in words.
    duration : float
        Stage length (time units), from the closed-form settle time to the tolerance.
    predicted_end : dict
        ``{"inserting": Pose, "inserted": Pose}`` at the end of the stage.
    """

    name: str
    fields: dict
    magnitudes: dict
    profile: str
    duration: float
    predicted_end: dict

    def world_field(self) -> Field:
        """The fields of both half planes as one world field."""
        parts = [f.field for f in self.fields.values() if f.field is not None]
        if not parts:
            return Push(0.0, 0.0)
        return parts[0] if len(parts) == 1 else FieldSum(tuple(parts))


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
    inserting_side : str
    symmetric : bool
        True when P1's assembly position lies on the x-axis (one push, paper Figure 3a).
    targets : dict
        Assembled poses of both parts.
    """

    stages: tuple[StagePlan, ...]
    feasible: bool
    reason: str | None
    checks: tuple[PlanCheck, ...]
    inserting_side: str
    symmetric: bool
    targets: dict
    damping: float
    settings: PlannerSettings

    @property
    def magnitudes(self) -> dict:
        """All field magnitudes of the plan: beta_r1, beta_r2, beta_1, beta_2, gamma_y, gamma_x."""
        out: dict = {}
        for stage in self.stages:
            out.update(stage.magnitudes)
        return out

    @property
    def pushes(self) -> int:
        return sum(stage.name.endswith("push") for stage in self.stages)

    @property
    def total_duration(self) -> float:
        return float(sum(s.duration for s in self.stages))

    @property
    def adjustments(self) -> tuple[str, ...]:
        return tuple(c.detail for c in self.checks if c.adjusted)

    def stage(self, name: str) -> StagePlan:
        for s in self.stages:
            if s.name == name:
                return s
        raise KeyError(f"no stage named {name!r}; stages are {[s.name for s in self.stages]}")

    def to_dict(self) -> dict:
        """A JSON-ready description (for report.json and ``--json``)."""
        return {
            "feasible": self.feasible,
            "reason": self.reason,
            "inserting_side": self.inserting_side,
            "symmetric": self.symmetric,
            "pushes": self.pushes,
            "damping": self.damping,
            "total_duration": self.total_duration,
            "magnitudes": self.magnitudes,
            "targets": {k: v.as_array().tolist() for k, v in self.targets.items()},
            "checks": [{"name": c.name, "passed": c.passed, "adjusted": c.adjusted, "detail": c.detail}
                       for c in self.checks],
            "stages": [
                {
                    "name": s.name,
                    "duration": s.duration,
                    "profile": s.profile,
                    "magnitudes": s.magnitudes,
                    "fields": {side: {"kind": f.kind, **f.parameters} for side, f in s.fields.items()},
                    "predicted_end": {k: v.as_array().tolist() for k, v in s.predicted_end.items()},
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
            rows.append([s.name, s.fields["left"].kind, s.fields["right"].kind, dynamic, params, f"{s.duration:.3f}"])
        widths = [max(len(str(r[i])) for r in [header, *rows]) for i in range(len(header))]
        line = "  ".join("-" * w for w in widths)
        out = ["  ".join(h.ljust(w) for h, w in zip(header, widths)), line]
        out += ["  ".join(str(c).ljust(w) for c, w in zip(r, widths)) for r in rows]
        status = "feasible" if self.feasible else f"NOT feasible: {self.reason}"
        out.append(line)
        out.append(f"{'symmetric' if self.symmetric else 'asymmetric'} pair, inserting part in the "
                   f"{self.inserting_side} half plane, {self.pushes} push(es); total {self.total_duration:.3f}; {status}")
        for c in self.checks:
            mark = "ok" if c.passed else "FAILED"
            out.append(f"  check {c.name}: {mark}{' (adjusted)' if c.adjusted else ''} — {c.detail}")
        return "\n".join(out)


# ----------------------------------------------------------------------------------------------
# geometry helpers
# ----------------------------------------------------------------------------------------------


def extents(part: Part, theta: float) -> tuple[float, float, float, float]:
    """``(dxmin, dxmax, dymin, dymax)`` of the shell about the centroid, for a part turned by theta."""
    rel = (part.vertices_local - part.centroid) @ rotation_matrix(theta).T
    return float(rel[:, 0].min()), float(rel[:, 0].max()), float(rel[:, 1].min()), float(rel[:, 1].max())


def allowed_centroids(part: Part, theta: float, bounds: tuple[float, float, float, float]) -> tuple[float, ...]:
    """The box of centroid positions that keep the part (at angle theta) inside ``bounds``."""
    dxmin, dxmax, dymin, dymax = extents(part, theta)
    xmin, xmax, ymin, ymax = bounds
    return xmin - dxmin, xmax - dxmax, ymin - dymin, ymax - dymax


def swept_translation(polygon: Polygon, delta: np.ndarray) -> Polygon:
    """Area swept by a polygon translated by ``delta``: union over its triangles of hull(t ∪ t + delta)."""
    tris = shapely.constrained_delaunay_triangles(polygon)
    moved = [shapely.convex_hull(shapely.union(t, shapely.affinity.translate(t, delta[0], delta[1])))
             for t in tris.geoms]
    return shapely.union_all(moved)


def settle_first_order(magnitude, density, damping, profile: FadeOut, tol: float):
    """Time for the remaining turn or slide of a FadeOut response to fall below ``tol``.

    After the active phase the rate decays as ``e^{-a t}`` (a = k/rho), so the remaining
    displacement is ``|u'(T_a)| / a`` and the settle time follows in closed form. ``magnitude``
    and ``density`` may be arrays (one per trial).
    """
    end = profile.t0 + profile.duration
    a = damping / np.asarray(density, dtype=float)
    _, rate = cf.fadeout_response(np.asarray(magnitude, dtype=float) / density, a, profile.tau, end, profile.t0)
    remaining = np.abs(rate) / a
    out = np.where(remaining > tol, end + np.log(np.maximum(remaining, tol) / tol) / a, end)
    return out[()] if out.ndim == 0 else out


# ----------------------------------------------------------------------------------------------
# the planner
# ----------------------------------------------------------------------------------------------


def _centering_check(part: Part, theta: float, bounds, origin, density, damping, stiffness):
    """Worst-case overshoot: the reflected start, shrunk by the overshoot ratio, must stay allowed."""
    xmin, xmax, ymin, ymax = allowed_centroids(part, theta, bounds)
    if not (xmin <= origin[0] <= xmax and ymin <= origin[1] <= ymax):
        return False, math.inf, "the part does not fit in its half plane at its sensed angle"
    ratio = cf.centering_overshoot(density, damping, stiffness)
    worst = -math.inf
    for cx in (xmin, xmax):
        for cy in (ymin, ymax):
            p = origin - ratio * (np.array([cx, cy]) - origin)
            worst = max(worst, xmin - p[0], p[0] - xmax, ymin - p[1], p[1] - ymax)
    return worst <= 0.0, worst, f"overshoot ratio {ratio:.4f}"


def worst_offset(part: Part, theta: float, bounds, origin) -> float:
    """Largest distance from ``origin`` of a centroid position allowed by :func:`allowed_centroids`."""
    xmin, xmax, ymin, ymax = allowed_centroids(part, theta, bounds)
    return max(math.hypot(cx - origin[0], cy - origin[1]) for cx in (xmin, xmax) for cy in (ymin, ymax))


def plan_assembly(problem: AssemblyProblem, settings: PlannerSettings | None = None) -> AssemblyPlan:
    """Plan the paper's three stages for both parts.

    Parameters
    ----------
    problem : AssemblyProblem
    settings : PlannerSettings, optional

    Returns
    -------
    AssemblyPlan
        Always returned; ``feasible`` is False (with ``reason``) when a check fails and cannot be
        repaired by a free parameter.

    Raises
    ------
    PlanningError
        When the problem itself is inconsistent (see :class:`AssemblyProblem`).
    """
    settings = settings or PlannerSettings()
    k = problem.damping
    ws = problem.workspace
    tol = problem.tolerance
    checks: list[PlanCheck] = []
    failures: list[str] = []
    roles = ("inserting", "inserted")
    side = {r: problem.side_of(r) for r in roles}
    origin = {r: ws.origin(side[r]) for r in roles}
    rho = {r: problem.part(r).density for r in roles}
    targets = problem.target_poses()
    sensed = {r: problem.sensed_theta(r) for r in roles}
    final_theta = {r: targets[r].theta for r in roles}

    # ---- workspace: rotation disks fit the half planes, targets inside the workspace --------------
    for r in roles:
        part = problem.part(r)
        room = ws.turning_room(side[r])
        ok = part.radius <= room
        checks.append(PlanCheck(f"workspace ({r} part turns in its half plane)", ok,
                                f"part radius {part.radius:.4g} vs room {room:.4g} around the {side[r]} origin"))
        if not ok:
            failures.append(f"the {r} part (radius {part.radius:.4g}) cannot turn inside its half plane "
                            f"(room {room:.4g})")
    ws_poly = ws.polygon()
    p2_target_poly = problem.inserted.polygon_world(targets["inserted"])
    p1_target_poly = problem.inserting.polygon_world(targets["inserting"])
    slack = GEOMETRY_RTOL * max(ws.width, ws.height)
    inside = ws_poly.buffer(slack).contains(p1_target_poly) and ws_poly.buffer(slack).contains(p2_target_poly)
    checks.append(PlanCheck("workspace (targets inside)", inside,
                            "assembled parts lie inside the workspace" if inside else
                            "an assembled part extends outside the workspace"))
    if not inside:
        failures.append("the assembled parts do not lie inside the workspace")

    # ---- stage 1: centering, with the overshoot check ---------------------------------------------
    stiffness = {}
    for r in roles:
        part = problem.part(r)
        bounds = ws.half_bounds(side[r])
        beta_r = settings.radial_stiffness
        ok, worst, detail = _centering_check(part, sensed[r], bounds, origin[r], rho[r], k, beta_r)
        adjusted = False
        if not ok and math.isfinite(worst) and settings.adjust:
            # the overshoot ratio falls monotonically with beta_r and vanishes at critical damping,
            # where the excess is minus the origin's distance to the allowed box: bracket and solve
            def excess(b: float) -> float:
                return _centering_check(part, sensed[r], bounds, origin[r], rho[r], k, b)[1]

            floor = min(k * k / (4 * rho[r]), beta_r)
            if floor > 0 and excess(floor) < 0:
                beta_new = optimize.brentq(excess, floor, beta_r, xtol=1e-14, rtol=1e-12) * (1 - 1e-6)
                detail = (f"radial stiffness lowered {beta_r:.6g} -> {beta_new:.6g} so the worst-case overshoot "
                          f"stays in the {side[r]} half plane "
                          f"({_centering_check(part, sensed[r], bounds, origin[r], rho[r], k, beta_new)[2]})")
                beta_r, ok, adjusted = beta_new, True, True
        if ok and not adjusted:
            detail = f"worst-case overshoot stays in the {side[r]} half plane ({detail}, beta_r {beta_r:.6g})"
        elif not ok:
            detail = f"worst-case overshoot leaves the {side[r]} half plane by {worst:.4g} ({detail})"
            failures.append(f"centering overshoot: the {r} part can overshoot out of its half plane by {worst:.4g}")
        checks.append(PlanCheck(f"centering overshoot ({r})", ok, detail, adjusted))
        stiffness[r] = beta_r

    settle_tol = settings.settle_fraction * tol.position
    center_durations = []
    for r in roles:
        x0 = worst_offset(problem.part(r), sensed[r], ws.half_bounds(side[r]), origin[r])
        center_durations.append(cf.centering_settle_time(x0, settle_tol, rho[r], k, stiffness[r]))
    centered = {r: problem.part(r).pose_from_centroid(origin[r], sensed[r]) for r in roles}
    key = {"inserting": "1", "inserted": "2"}
    stages = [
        StagePlan(
            "centering",
            {side[r]: HalfPlaneField.build("radial", {"beta_r": stiffness[r], "center": origin[r].tolist()},
                                           ws.region(side[r])) for r in roles},
            {f"beta_r{key[r]}": stiffness[r] for r in roles},
            "constant",
            max(center_durations),
            centered,
        )
    ]

    # ---- stage 2: rotation ------------------------------------------------------------------------
    rot_profile = FadeOut(tau=settings.rotation_tau)
    fields2 = {}
    mags2 = {}
    rot_durations = []
    for r in roles:
        turn = wrap_angle(final_theta[r] - sensed[r])
        beta = cf.curl_beta_for_angle(turn, k, rot_profile)  # inverse of eq. (15)
        params = {"beta": beta, "turn": turn, "tau": settings.rotation_tau, "center": origin[r].tolist()}
        if settings.hold_during_rotation:
            fields2[side[r]] = HalfPlaneField.build("curl + radial hold", params | {"beta_r": stiffness[r]},
                                                    ws.region(side[r]))
        else:
            fields2[side[r]] = HalfPlaneField.build("curl", params, ws.region(side[r]))
        mags2[f"beta_{key[r]}"] = beta
        rot_durations.append(settle_first_order(beta, rho[r], k, rot_profile,
                                                 settings.settle_fraction * tol.orientation))
    oriented = {r: problem.part(r).pose_from_centroid(origin[r], final_theta[r]) for r in roles}
    stages.append(StagePlan("rotation", fields2, mags2, f"FadeOut(tau={settings.rotation_tau:g})",
                            max(rot_durations), oriented))

    # ---- stage 3: pushes --------------------------------------------------------------------------
    s1, s2 = side["inserting"], side["inserted"]
    p1 = problem.inserting
    c_start = origin["inserting"]
    c_goal = p1.centroid_world(targets["inserting"])
    dy = float(c_goal[1] - c_start[1])
    dx = float(c_goal[0] - c_start[0])
    symmetric = abs(dy) <= 1e-12 * ws.height
    push_tol = settings.settle_fraction * tol.position
    hold2 = HalfPlaneField.build("radial hold", {"beta_r": stiffness["inserted"],
                                                 "center": origin["inserted"].tolist()}, ws.region(s2))
    current = dict(oriented)
    if not symmetric:
        prof = FadeOut(tau=settings.push_tau)
        gamma_y = cf.push_gamma_for_distance(abs(dy), k, prof)
        angle = math.copysign(math.pi / 2, dy)
        raised = p1.pose_from_centroid(c_start + [0.0, dy], final_theta["inserting"])
        bounds = ws.half_bounds(s1)
        xmin, xmax, ymin, ymax = allowed_centroids(p1, final_theta["inserting"], bounds)
        ok = ymin - 1e-12 * ws.height <= c_start[1] + dy <= ymax + 1e-12 * ws.height
        checks.append(PlanCheck("workspace (vertical push stays in the half plane)", ok,
                                f"raised centroid y {c_start[1] + dy:.6g} within [{ymin:.6g}, {ymax:.6g}]"))
        if not ok:
            failures.append("the vertical push would move the inserting part out of its half plane")
        current = {"inserting": raised, "inserted": oriented["inserted"]}
        stages.append(StagePlan(
            "vertical push",
            {s1: HalfPlaneField.build("push", {"gamma": gamma_y, "angle": angle, "distance": abs(dy),
                                               "tau": settings.push_tau}, ws.region(s1)),
             s2: hold2},
            {"gamma_y": gamma_y},
            f"FadeOut(tau={settings.push_tau:g})",
            settle_first_order(gamma_y, rho["inserting"], k, prof, push_tol),
            dict(current),
        ))

    # active-phase condition: P1 wholly in its half plane while the horizontal push is on
    dxmin, dxmax, _, _ = extents(p1, final_theta["inserting"])
    lead = -(c_start[0] + dxmax) if s1 == "left" else (c_start[0] + dxmin)
    margin = tol.position
    distance = abs(dx)
    toward_line = (dx > 0) == (s1 == "left")
    tau = settings.push_tau

    def active_distance(tau_: float) -> float:
        return cf.active_phase_fraction(k, rho["inserting"], tau_) * distance

    ok = active_distance(tau) <= lead - margin
    adjusted = False
    detail = (f"d1 = {active_distance(tau):.4g} of d = {distance:.4g} (d1/d = "
              f"{cf.active_phase_fraction(k, rho['inserting'], tau):.4f} at k/rho = {k / rho['inserting']:.4g}, "
              f"tau = {tau:.4g}); the leading edge is {lead:.4g} from the dividing line")
    # the smallest time scale tried: a = k tau / rho of 1e-3, where d1/d is about 1e-3 (NOTES.md)
    tau_floor = 1e-3 * rho["inserting"] / k
    room = 0.9 * (lead - margin)
    if not ok and settings.adjust and lead - margin > 0 and tau_floor < tau and active_distance(tau_floor) < room:
        tau_new = optimize.brentq(lambda t_: active_distance(t_) - room, tau_floor, tau, xtol=1e-12 * tau)
        detail = (f"push time scale lowered tau {tau:.4g} -> {tau_new:.4g}: d1 = {active_distance(tau_new):.4g} "
                  f"<= {lead - margin:.4g} (was {active_distance(tau):.4g}; d1/d "
                  f"{cf.active_phase_fraction(k, rho['inserting'], tau):.4f} -> "
                  f"{cf.active_phase_fraction(k, rho['inserting'], tau_new):.4f})")
        tau, ok, adjusted = tau_new, True, True
    if not ok:
        failures.append(f"active push phase: the inserting part would leave its half plane while the push is on "
                        f"(d1 = {active_distance(tau):.4g} > {lead - margin:.4g})")
    checks.append(PlanCheck("active push phase", ok, detail, adjusted))

    # approach path: the swept area must clear P2 until the final contact
    start_poly = p1.polygon_world(current["inserting"])
    swept = swept_translation(start_poly, np.array([dx, 0.0]))
    blocked = swept.intersection(p2_target_poly).area
    threshold = tol.overlap * min(p1.area, problem.inserted.area)
    clear = blocked <= threshold and toward_line
    checks.append(PlanCheck("approach path", clear,
                            f"swept area meets the inserted part in {blocked:.3g} (threshold {threshold:.3g})"
                            + ("" if toward_line else "; the target is not across the dividing line")))
    if not clear:
        failures.append("approach path: the horizontal push's swept area runs into the inserted part"
                        if toward_line else "approach path: the assembly position is not on the far side of the "
                                            "dividing line from the inserting part")
    prof = FadeOut(tau=tau)
    gamma_x = cf.push_gamma_for_distance(distance, k, prof)
    angle = 0.0 if dx >= 0 else math.pi
    stages.append(StagePlan(
        "horizontal push",
        {s1: HalfPlaneField.build("push", {"gamma": gamma_x, "angle": angle, "distance": distance, "tau": tau},
                                  ws.region(s1)),
         s2: HalfPlaneField.build("none", {}, ws.region(s2))},
        {"gamma_x": gamma_x},
        f"FadeOut(tau={tau:.6g})",
        settle_first_order(gamma_x, rho["inserting"], k, prof, push_tol),
        {"inserting": targets["inserting"], "inserted": oriented["inserted"]},
    ))
    for stage in stages:
        for half in SIDES:
            stage.fields.setdefault(half, HalfPlaneField.build("none", {}, ws.region(half)))
    for stage in stages:
        check_simulation_budget(stage, problem)
    return AssemblyPlan(
        stages=tuple(stages),
        feasible=not failures,
        reason="; ".join(failures) if failures else None,
        checks=tuple(checks),
        inserting_side=s1,
        symmetric=symmetric,
        targets=targets,
        damping=k,
        settings=settings,
    )
