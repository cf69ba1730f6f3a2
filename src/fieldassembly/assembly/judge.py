"""One meaning of success: the errors of an assembled pair and the verdict on them.

Conventions: ``docs/conventions.md``. The execution of a plan, the section-4 guarantee check and
every Monte Carlo trial judge their outcome here, with the same rule: an assembly succeeds when,
once the motion has settled,

* the final pose of P1 relative to P2 is within the tolerance (position and orientation),
* with contact between the parts, no contact ever penetrated deeper than the contact slop (with the
  tenth more that the solver's position correction lets a pressed contact sink,
  :data:`PENETRATION_ALLOWANCE`), and
* without contact (the paper's model), the parts never overlapped beyond the overlap tolerance, and
* the assembled pair is where it should be: P2 within ``tolerance.placement`` of its target (default ten
  position tolerances).

The cause of a failure is the first of :class:`FailureCause` that holds: a part over the dividing
line when the plan did not allow it is named first (on its own, in an assembly that still ends
within the tolerance, it is a warning, not a failure); then penetration, overlap; then, for a pair
that ends in contact short of the goal, wedged (stuck at two points on opposing faces, as a tilted
peg in a hole) or jammed (stuck in any other contact); then the position and orientation errors; last
the placement of the pair. Before all of them comes a cause the verdict does not test: a Monte Carlo trial that
starts anywhere and whose part separation the planner refuses never runs the paper's stages and fails with
``separation refused`` (:mod:`fieldassembly.studies.montecarlo.anywhere`).

The final state of the pair (:class:`PairState`) is reported with the verdict: free (no contact at
the end), seated (in contact and within the tolerance), wedged or jammed.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from fieldassembly.assembly.problem import AssemblyProblem, Role
from fieldassembly.geometry.pose import Pose, wrap_angles

__all__ = [
    "FailureCause",
    "FAILURE_CAUSES",
    "PairState",
    "PAIR_STATES",
    "NO_CONTACT",
    "CONTACT",
    "OPPOSING_CONTACT",
    "PENETRATION_ALLOWANCE",
    "contact_slop",
    "SLOP_TOLERANCE_FRACTION",
    "AssemblyErrors",
    "AssemblyErrorsBatch",
    "Verdict",
    "assembly_errors",
    "assembly_errors_batch",
    "judge",
]


class FailureCause(StrEnum):
    """Why an assembly failed, in the order the verdict tests them."""

    SEPARATION = "separation refused"
    HALF_PLANE_VIOLATION = "half-plane violation"
    PENETRATION = "penetration"
    OVERLAP = "overlap"
    WEDGED = "wedged"
    JAMMED = "jammed"
    POSITION = "position error"
    ORIENTATION = "orientation error"
    PLACEMENT = "placement"


FAILURE_CAUSES = tuple(c.value for c in FailureCause)
"""The causes' words, indexed as :attr:`Verdict.cause` indexes them."""


class PairState(StrEnum):
    """How the pair stands at the end."""

    FREE = "free"
    SEATED = "seated"
    WEDGED = "wedged"
    JAMMED = "jammed"


PAIR_STATES = tuple(p.value for p in PairState)
"""The pair states' words, indexed as :attr:`Verdict.pair` indexes them."""

NO_CONTACT, CONTACT, OPPOSING_CONTACT = 0, 1, 2
"""Codes of the contact at the end: none, in contact, in contact at two points on opposing faces."""

PENETRATION_ALLOWANCE = 1.1
"""Deepest contact allowed, in slops: the slop itself plus the tenth a pressed contact sinks beyond it."""


SLOP_TOLERANCE_FRACTION = 0.1
"""The collision slop is at most this fraction of the position tolerance (a resting contact sinks by it)."""


def contact_slop(problem: AssemblyProblem) -> float:
    """The contact engine's collision slop for this problem (length; 0 without a contact model).

    The contact model's ``slop_fraction`` of the smaller part's radius, but no more than
    :data:`SLOP_TOLERANCE_FRACTION` of the position tolerance.
    """
    if problem.contact is None:
        return 0.0
    size = min(problem.inserting.radius, problem.inserted.radius)
    return min(problem.contact.slop_fraction * size, SLOP_TOLERANCE_FRACTION * problem.tolerance.position)


@dataclass(frozen=True)
class AssemblyErrors:
    """Final errors of the assembled pair against the assembly pose.

    ``position`` and ``orientation`` are those of P1's frame relative to P2's frame (what the
    assembly is about); ``inserted_position`` / ``inserted_orientation`` those of P2 against its
    target pose in the world.
    """

    position: float
    orientation: float
    inserted_position: float
    inserted_orientation: float

    def to_dict(self) -> dict:
        return {"position": self.position, "orientation": self.orientation,
                "inserted_position": self.inserted_position, "inserted_orientation": self.inserted_orientation}


@dataclass(frozen=True, eq=False)
class AssemblyErrorsBatch:
    """:class:`AssemblyErrors` of many trials, one (N,) array per error."""

    position: np.ndarray
    orientation: np.ndarray
    inserted_position: np.ndarray
    inserted_orientation: np.ndarray

    def __len__(self) -> int:
        return len(self.position)

    def row(self, i: int) -> AssemblyErrors:
        return AssemblyErrors(float(self.position[i]), float(self.orientation[i]), float(self.inserted_position[i]),
                              float(self.inserted_orientation[i]))


def assembly_errors_batch(problem: AssemblyProblem, inserting_poses: np.ndarray,
                          inserted_poses: np.ndarray) -> AssemblyErrorsBatch:
    """Final errors for many trials at once: poses are (N, 3) arrays of frame poses.

    ``position`` is the distance between P1's centroid, expressed in P2's frame, and where the
    assembly puts it; ``orientation`` the wrapped relative-angle error; ``inserted_*`` P2's errors
    against its target pose in the world.
    """
    targets = problem.target_poses()
    p1 = np.atleast_2d(np.asarray(inserting_poses, dtype=float))
    p2 = np.atleast_2d(np.asarray(inserted_poses, dtype=float))
    c1 = problem.inserting.centroid
    cos1, sin1 = np.cos(p1[:, 2]), np.sin(p1[:, 2])
    c1_world = p1[:, :2] + np.stack([cos1 * c1[0] - sin1 * c1[1], sin1 * c1[0] + cos1 * c1[1]], axis=-1)
    d = c1_world - p2[:, :2]
    cos2, sin2 = np.cos(p2[:, 2]), np.sin(p2[:, 2])
    actual = np.stack([cos2 * d[:, 0] + sin2 * d[:, 1], -sin2 * d[:, 0] + cos2 * d[:, 1]], axis=-1)
    wanted = problem.assembly.relative_pose.to_world(c1[None])[0]
    rel_theta = p1[:, 2] - p2[:, 2] - problem.assembly.relative_pose.theta
    c2 = problem.inserted.centroid
    c2_world = p2[:, :2] + np.stack([cos2 * c2[0] - sin2 * c2[1], sin2 * c2[0] + cos2 * c2[1]], axis=-1)
    c2_target = problem.inserted.centroid_world(targets[Role.INSERTED])
    return AssemblyErrorsBatch(
        position=np.hypot(*(actual - wanted).T),
        orientation=np.abs(np.atleast_1d(wrap_angles(rel_theta))),
        inserted_position=np.hypot(*(c2_world - c2_target).T),
        inserted_orientation=np.abs(np.atleast_1d(wrap_angles(p2[:, 2] - targets[Role.INSERTED].theta))),
    )


def assembly_errors(problem: AssemblyProblem, poses: dict) -> AssemblyErrors:
    """Errors of P1's pose relative to P2 and of P2's pose against the assembly targets."""
    errs = assembly_errors_batch(problem, Pose.coerce(poses[Role.INSERTING]).as_array()[None],
                                 Pose.coerce(poses[Role.INSERTED]).as_array()[None])
    return errs.row(0)


@dataclass(frozen=True, eq=False)
class Verdict:
    """The judgement of one or many assemblies.

    Attributes
    ----------
    success : bool or (N,) bool array
    cause : int or (N,) int array
        Index into :data:`FAILURE_CAUSES`, -1 for a success.
    pair : int or (N,) int array
        Index into :data:`PAIR_STATES`.
    """

    success: np.ndarray
    cause: np.ndarray
    pair: np.ndarray

    @property
    def failure(self) -> str | None:
        """The cause's words for a single assembly (None when it succeeded)."""
        c = int(np.asarray(self.cause).reshape(-1)[0])
        return None if c < 0 else FAILURE_CAUSES[c]

    @property
    def pair_state(self) -> str:
        """The pair's final state for a single assembly."""
        return PAIR_STATES[int(np.asarray(self.pair).reshape(-1)[0])]

    def failures(self) -> list[str | None]:
        """The cause's words of every assembly of a batch."""
        return [None if c < 0 else FAILURE_CAUSES[c] for c in np.atleast_1d(self.cause)]

    def pair_states(self) -> list[str]:
        """The pair's final state of every assembly of a batch."""
        return [PAIR_STATES[int(c)] for c in np.atleast_1d(self.pair)]


def judge(problem: AssemblyProblem, violated, overlapped, position_error, orientation_error, penetration=0.0,
          contact=NO_CONTACT, placement_error=0.0) -> Verdict:
    """Success, failure cause and final pair state of one or many assemblies (arrays broadcast).

    Parameters
    ----------
    problem : AssemblyProblem
        Its tolerance, and its contact model for the slop.
    violated, overlapped : bool or arrays
        A forbidden half-plane crossing; an overlap of the parts (without a contact model).
    position_error, orientation_error : float or arrays
        The final relative errors (:func:`assembly_errors`), once the motion has settled.
    penetration : float or array
        The deepest contact of the run (length; 0 without contact).
    contact : int or array
        The contact at the end: :data:`NO_CONTACT`, :data:`CONTACT` or :data:`OPPOSING_CONTACT`.
    placement_error : float or array
        How far P2's centroid ends from its target (length; ``AssemblyErrors.inserted_position``): beyond
        ``tolerance.placement`` an assembled pair is in the wrong place, and fails with cause ``placement``.
    """
    tolerance = problem.tolerance
    violated, overlapped = np.asarray(violated, bool), np.asarray(overlapped, bool)
    contact = np.asarray(contact, dtype=int)
    pos_ok = np.asarray(position_error) <= tolerance.position
    ori_ok = np.asarray(orientation_error) <= tolerance.orientation
    within = pos_ok & ori_ok
    allowed = PENETRATION_ALLOWANCE * contact_slop(problem)
    deep = (np.asarray(penetration, dtype=float) > allowed) & (problem.contact is not None)
    placed = np.asarray(placement_error, dtype=float) <= tolerance.placement
    success = ~overlapped & ~deep & within & placed
    stuck = (contact != NO_CONTACT) & ~within
    tested = (FailureCause.HALF_PLANE_VIOLATION, FailureCause.PENETRATION, FailureCause.OVERLAP, FailureCause.WEDGED,
              FailureCause.JAMMED, FailureCause.POSITION, FailureCause.ORIENTATION, FailureCause.PLACEMENT)
    cause = np.select([violated, deep, overlapped, stuck & (contact == OPPOSING_CONTACT), stuck, ~pos_ok, ~ori_ok,
                       ~placed], [FAILURE_CAUSES.index(c.value) for c in tested], default=-1)
    pair = np.where(contact == NO_CONTACT, 0, np.where(within, 1, np.where(contact == OPPOSING_CONTACT, 2, 3)))
    return Verdict(success[()], np.where(success, -1, cause)[()], pair[()])
