"""Field kinds: what one half plane's field is during a stage, as objects.

Conventions: ``docs/conventions.md`` (its table lists every kind). A field kind owns

* its **typed parameters**, validated once at construction (floats, or ``(N,)`` arrays of per-trial
  values in a Monte Carlo batch);
* its **exact field** (:meth:`FieldKind.field`), which the exact and contact engines integrate;
* its **closed-form response** for a part wholly inside the region where it acts
  (:meth:`FieldKind.translation`, :meth:`FieldKind.angle_response`, :meth:`FieldKind.samples`), which
  the batch engine evaluates for many trials at once; a kind without one returns None and its trials
  run on the exact engine;
* its **active window** (:meth:`FieldKind.side_dependent`, :meth:`FieldKind.end`): when a part over the
  dividing line would feel a partial, half-plane-dependent resultant;
* its **Monte Carlo perturbation** (:meth:`FieldKind.perturbed`): the gains of the trial's array;
* its **viewer overlay** (:meth:`FieldKind.overlay`): the field the page draws;
* its **time scales** (:meth:`FieldKind.rates`), for the planner's simulation budget;
* its **report** (:attr:`FieldKind.name`, :attr:`FieldKind.parameters`).

The planner, the execution, the batch engine, the sampling of Monte Carlo trials and the viewer call
these methods and never dispatch on a name. Adding a kind is one subclass (it registers its label) and
its test. :meth:`FieldKind.from_parameters` rebuilds a kind from its label and report parameters; an
unknown label is a :class:`~fieldassembly.errors.PlanningError`.

The closed forms are those of the paper: the radial field's damped oscillator (eq. 8, corrected in
docs/notes.md), the fade-out push (eqs. 16–17) and curl (eqs. 11–15) responses, and free decay. A radial field
or a push exerts no torque on a part wholly inside it (eq. 10), so only the curl turns a part; a curl
about an off-centre part adds a translation drift ``F = beta S g(t) rot90(c - o)`` (docs/notes.md), integrated
during its short active phase.
"""

from __future__ import annotations

from fieldassembly.assembly.planning.kinds.base import RK_STEPS, FieldGains, FieldKind, Motion, NoField
from fieldassembly.assembly.planning.kinds.centering import CurlKind, RadialHold, RadialKind
from fieldassembly.assembly.planning.kinds.composite import ActuatedKind, Corridor, CorridorKind, HeldKind
from fieldassembly.assembly.planning.kinds.pushing import Dock, DockKind, PushKind, dock_field

__all__ = [
    "FieldKind",
    "NoField",
    "RadialKind",
    "CurlKind",
    "PushKind",
    "DockKind",
    "Dock",
    "RadialHold",
    "FieldGains",
    "Motion",
    "dock_field",
    "RK_STEPS",
    "ActuatedKind",
    "Corridor",
    "CorridorKind",
    "HeldKind",
]
