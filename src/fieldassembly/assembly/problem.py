"""One assembly task: the two parts, the work surface, the damping, the assembly pose, the tolerance.

Conventions: ``docs/conventions.md``. The work surface is ``x in [-W/2, W/2], y in [-H/2, H/2]``,
split by the dividing line ``x = 0`` into a left and a right half plane whose origins are
``(±W/4, 0)``. The planner, the execution, the studies and the file format all share these types;
none of them lives in the planner.

Roles and sides are enums (:class:`Role`, :class:`Side`) whose values are the words used in
reports and scenario files (``"inserting"``, ``"left"``), so they serialize as those words.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from enum import StrEnum
from typing import ClassVar

import numpy as np
import shapely
from shapely.geometry import Polygon

from fieldassembly.errors import PlanningError
from fieldassembly.geometry.part import Part
from fieldassembly.geometry.polygons import extents
from fieldassembly.geometry.pose import Pose
from fieldassembly.physics.contact.settings import ContactSettings
from fieldassembly.physics.fields.regions import HalfPlane
from fieldassembly.validators import Bound, check_bounds, number, positive

__all__ = [
    "Role",
    "Side",
    "ROLES",
    "SIDES",
    "DividingLine",
    "PAPER_LINE",
    "Workspace",
    "Tolerance",
    "AssemblySpec",
    "AssemblyProblem",
    "allowed_centroids",
    "worst_offset",
    "RATE_RANGE",
    "ANGLE_LIMIT",
]


class Role(StrEnum):
    """The two parts: the inserting part P1 and the inserted part P2."""

    INSERTING = "inserting"
    INSERTED = "inserted"

    @property
    def index(self) -> int:
        """0 for P1, 1 for P2 (the order of parts in trajectories and state vectors)."""
        return 0 if self is Role.INSERTING else 1

    @property
    def key(self) -> str:
        """``"1"`` or ``"2"``: the suffix of the paper's magnitudes (beta_1, beta_r2, ...)."""
        return "1" if self is Role.INSERTING else "2"


class Side(StrEnum):
    """The two half planes, on either side of the dividing line x = 0."""

    LEFT = "left"
    RIGHT = "right"

    @property
    def other(self) -> "Side":
        return Side.RIGHT if self is Side.LEFT else Side.LEFT

    @property
    def sign(self) -> float:
        """+1 on the left, -1 on the right: ``sign * x > 0`` means over the dividing line."""
        return 1.0 if self is Side.LEFT else -1.0


ROLES = (Role.INSERTING, Role.INSERTED)
SIDES = (Side.LEFT, Side.RIGHT)

RATE_RANGE = (1e-100, 1e100)
"""Damping rates k/rho the closed forms can evaluate without overflow (any unit system fits inside)."""
ANGLE_LIMIT = 1000.0
"""Largest magnitude of an angle of a problem (radians): beyond it, adding a turn of a few radians to
an angle loses digits that the orientation tolerance (at least 1e-9) needs."""


@dataclass(frozen=True)
class DividingLine:
    """The line that splits the work surface into two half planes: ``n · p = offset``, ``n = (cos angle, sin angle)``.

    The left half plane is ``n · p <= offset``, the right one ``n · p >= offset``; the default is the
    paper's ``x = 0``. A line belongs to a plan's stage (:class:`~fieldassembly.assembly.planning.StagePlan`),
    which says which half plane's field acts on which part.

    Examples
    --------
    >>> line = DividingLine()
    >>> float(line.depth(np.array([[0.5, 2.0], [-1.0, 0.0]]), Side.LEFT))   # how far a left part is over it
    0.5
    """

    angle: float = 0.0
    offset: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "angle", number(self.angle, "dividing_line.angle", PlanningError))
        object.__setattr__(self, "offset", number(self.offset, "dividing_line.offset", PlanningError))

    @property
    def normal(self) -> np.ndarray:
        """The unit normal ``n``, pointing from the left half plane into the right one."""
        return np.array([math.cos(self.angle), math.sin(self.angle)])

    def region(self, side: Side | str) -> HalfPlane:
        """A half plane as a field region: ``n · p <= offset`` (left) or ``n · p >= offset`` (right)."""
        n = self.normal
        # 0.0 - x: the right half plane of x = 0 is (-1, 0), 0 exactly, not a negative zero
        return HalfPlane(n, self.offset) if Side(side) is Side.LEFT else HalfPlane(0.0 - n, 0.0 - self.offset)

    def signed_distance(self, points_world) -> np.ndarray:
        """``n · p - offset`` of each point (``(..., 2)`` arrays): negative on the left, positive on the right."""
        p = np.asarray(points_world, dtype=float)
        n = self.normal
        return p[..., 0] * n[0] + p[..., 1] * n[1] - self.offset

    def depth(self, points_world, side: Side | str) -> np.ndarray:
        """How far the points reach over the line from ``side`` (their largest ``sign · distance``; > 0: over)."""
        return np.max(Side(side).sign * self.signed_distance(points_world), axis=-1)

    def side_of(self, point_world) -> Side:
        """The half plane a point lies in (on the line: the right one)."""
        return Side.LEFT if float(self.signed_distance(point_world)) < 0 else Side.RIGHT


PAPER_LINE = DividingLine()
"""The paper's dividing line, ``x = 0``."""


@dataclass(frozen=True)
class Workspace:
    """The work surface ``x in [-width/2, width/2], y in [-height/2, height/2]``."""

    width: float
    height: float

    def __post_init__(self) -> None:
        for name in ("width", "height"):
            object.__setattr__(self, name, positive(getattr(self, name), f"workspace.{name}", PlanningError))

    @property
    def size(self) -> float:
        """The larger side: the length scale of scale-free geometric tolerances."""
        return max(self.width, self.height)

    def origin(self, side: Side | str) -> np.ndarray:
        """The origin of a half plane: ``(-W/4, 0)`` on the left, ``(W/4, 0)`` on the right."""
        return np.array([-self.width / 4 if Side(side) is Side.LEFT else self.width / 4, 0.0])

    def region(self, side: Side | str) -> HalfPlane:
        """The half plane as a field region: ``x <= 0`` (left) or ``x >= 0`` (right) (:data:`PAPER_LINE`)."""
        return PAPER_LINE.region(side)

    def half_bounds(self, side: Side | str) -> tuple[float, float, float, float]:
        """``(xmin, xmax, ymin, ymax)`` of a half plane within the workspace."""
        w, h = self.width / 2, self.height / 2
        return (-w, 0.0, -h, h) if Side(side) is Side.LEFT else (0.0, w, -h, h)

    def turning_room(self, side: Side | str) -> float:
        """Radius of the largest disk about a half plane's origin that fits in that half plane."""
        xmin, xmax, ymin, ymax = self.half_bounds(side)
        o = self.origin(side)
        return float(min(o[0] - xmin, xmax - o[0], o[1] - ymin, ymax - o[1]))

    def polygon(self) -> Polygon:
        return shapely.box(-self.width / 2, -self.height / 2, self.width / 2, self.height / 2)


RESOLUTION = 1e-9
"""The finest relative resolution double precision affords a position or angle: a position tolerance must be at
least this fraction of the workspace's size, an orientation tolerance at least this many radians."""


@dataclass(frozen=True)
class Tolerance:
    """Success tolerances on the final relative pose.

    Attributes
    ----------
    position : float
        Allowed final error of P1's centroid relative to P2 (length).
    orientation : float
        Allowed final relative angle error (radians).
    overlap : float
        Overlap area, as a fraction of the smaller part's area, that counts as an overlap.
    placement : float or None
        Allowed distance of P2's centroid from its target (length): an assembled pair in the wrong place fails.
        None (default): :data:`PLACEMENT_FACTOR` times ``position``.
    """

    position: float = 1e-3
    orientation: float = 1e-3
    overlap: float = 1e-6
    placement: float | None = None

    BOUNDS: ClassVar[dict[str, Bound]] = {
        "position": Bound(float, 0.0, low_open=True),
        "orientation": Bound(float, RESOLUTION, math.pi),
        "overlap": Bound(float, 0.0, 1.0, low_open=True, high_open=True),
        "placement": Bound(float, 0.0, low_open=True, optional=True),
    }
    """The range of each tolerance (the scenario's ``tolerance`` section is built from it)."""

    def __post_init__(self) -> None:
        check_bounds(self, "tolerance", PlanningError)
        if self.placement is None:
            object.__setattr__(self, "placement", PLACEMENT_FACTOR * self.position)


PLACEMENT_FACTOR = 10.0
"""The default placement tolerance, in position tolerances."""


def _check_angle(theta: float, where: str) -> None:
    if not abs(theta) <= ANGLE_LIMIT:
        raise PlanningError(f"{where}: expected an angle within ±{ANGLE_LIMIT:g} rad (angles repeat every 2 pi), "
                            f"got {theta:.6g}")


@dataclass(frozen=True)
class AssemblySpec:
    """Where the parts go: P2's orientation, and P1's frame in P2's frame when assembled."""

    inserted_theta: float
    relative_pose: Pose

    def __post_init__(self) -> None:
        object.__setattr__(self, "relative_pose", Pose.coerce(self.relative_pose))
        object.__setattr__(self, "inserted_theta", number(self.inserted_theta, "assembly.inserted_theta",
                                                          PlanningError))
        _check_angle(self.inserted_theta, "assembly.inserted_theta")
        _check_angle(self.relative_pose.theta, "assembly.relative_pose")

    def inserting_target(self, inserted_pose: Pose) -> Pose:
        """P1's assembled frame pose when P2's frame is at ``inserted_pose``."""
        return Pose.coerce(inserted_pose).compose(self.relative_pose)


@dataclass(frozen=True, eq=False)
class AssemblyProblem:
    """Everything about one assembly task.

    The planner reads only what the paper's strategy may know: the parts, the damping, the
    workspace, which half plane each part is in, and the *sensed* angles. ``inserting_pose`` and
    ``inserted_pose`` are the true initial poses, used by the execution. ``contact`` is the contact
    model between the parts (restitution, friction; :class:`~fieldassembly.physics.contact.ContactSettings`):
    with it the execution simulates contact (:mod:`fieldassembly.physics.hybrid`) and the planner seats P1
    against P2 where the assembly is a contact configuration; None leaves the parts passing through
    each other, as in the paper's model.

    The parts may start anywhere (both in one half plane, over the dividing line): each part is assigned a
    half plane (:meth:`side_of`), and a start that does not have each part wholly in its own is planned with
    a separation stage first (:mod:`fieldassembly.assembly.planning.separation`).

    Raises
    ------
    PlanningError
        For a damping rate k/rho outside :data:`RATE_RANGE`.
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
    contact: ContactSettings | None = None
    inserting_half: Side | None = None

    def __post_init__(self) -> None:
        if self.contact is not None and not isinstance(self.contact, ContactSettings):
            raise PlanningError(f"contact: expected ContactSettings or None, got {type(self.contact).__name__}")
        if self.inserting_half is not None:
            try:
                object.__setattr__(self, "inserting_half", Side(self.inserting_half))
            except ValueError:
                raise PlanningError(f"inserting_half: expected 'left', 'right' or None, got {self.inserting_half!r}") \
                    from None
        k = positive(self.damping, "damping", PlanningError)
        object.__setattr__(self, "damping", k)
        for role in ROLES:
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
        for role in ROLES:
            _check_angle(self.pose(role).theta, f"parts.{role}.pose")
            _check_angle(self.sensed_theta(role), f"parts.{role}.sensed_theta")

    def part(self, role: Role | str) -> Part:
        return self.inserting if Role(role) is Role.INSERTING else self.inserted

    def pose(self, role: Role | str) -> Pose:
        return self.inserting_pose if Role(role) is Role.INSERTING else self.inserted_pose

    def sensed_theta(self, role: Role | str) -> float:
        return float(self.inserting_sensed_theta if Role(role) is Role.INSERTING else self.inserted_sensed_theta)

    def side_of(self, role: Role | str) -> Side:
        """The half plane a part is assigned: P1's is ``inserting_half`` when given; otherwise the one each
        centroid starts in when the centroids start on either side of ``x = 0`` (the paper's assumption 1),
        and else the left one for P1 (the paper's Figure 1). P2 is assigned the other. A separation stage
        moves parts that do not start wholly in their own half plane there first."""
        c = {r: self.part(r).centroid_world(self.pose(r))[0] for r in ROLES}
        if self.inserting_half is not None:
            inserting = self.inserting_half
        elif (c[Role.INSERTING] < 0) != (c[Role.INSERTED] < 0):
            inserting = Side.LEFT if c[Role.INSERTING] < 0 else Side.RIGHT
        else:
            inserting = Side.LEFT
        return inserting if Role(role) is Role.INSERTING else inserting.other

    @property
    def inserting_side(self) -> Side:
        return self.side_of(Role.INSERTING)

    @property
    def length_scale(self) -> float:
        """The larger part radius: the length scale of the parts' own tolerances."""
        return max(self.inserting.radius, self.inserted.radius)

    def target_poses(self) -> dict[Role, Pose]:
        """Assembled poses: P2 centred in its half plane at ``inserted_theta``, P1 at the relative pose."""
        side2 = self.side_of(Role.INSERTED)
        p2 = self.inserted.pose_from_centroid(self.workspace.origin(side2), self.assembly.inserted_theta)
        return {Role.INSERTING: self.assembly.inserting_target(p2), Role.INSERTED: p2}

    def with_changes(self, **changes) -> "AssemblyProblem":
        return replace(self, **changes)


def allowed_centroids(part: Part, theta: float, bounds: tuple[float, float, float, float]) -> tuple[float, ...]:
    """The box of centroid positions that keep the part (at angle theta) inside ``bounds``."""
    dxmin, dxmax, dymin, dymax = extents(part, theta)
    xmin, xmax, ymin, ymax = bounds
    return xmin - dxmin, xmax - dxmax, ymin - dymin, ymax - dymax


def worst_offset(part: Part, theta: float, bounds, origin) -> float:
    """Largest distance from ``origin`` of a centroid position allowed by :func:`allowed_centroids`."""
    xmin, xmax, ymin, ymax = allowed_centroids(part, theta, bounds)
    return max(math.hypot(cx - origin[0], cy - origin[1]) for cx in (xmin, xmax) for cy in (ymin, ymax))
