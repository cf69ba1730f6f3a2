"""Contact between parts: pymunk (Chipmunk2D, double precision) solves the contacts, the field physics stays exact.

Frames, units, the state layout and the paper's symbols are in ``docs/conventions.md``. The engine sits
beside the exact integrator of :mod:`fieldassembly.physics.dynamics` and reports the same state layout: per part
``(x, y, theta, vx, vy, omega)`` of the **centroid**, stacked.

How a step of length ``h`` is taken
-----------------------------------
1. **Field resultant.** Before the step, the exact resultant ``field.wrench(part, pose, t)`` of
   :mod:`fieldassembly.physics.fields` (straddling parts included) is evaluated for every dynamic part at the
   step's midpoint, ``t + h/2``, and at the pose extrapolated there with the current velocity. It is held
   over the step. Sampling at the midpoint rather than at the start makes the impulse of a time-varying
   profile second-order accurate: held at the start, a FadeOut push would deliver ``h/2 · gamma S`` too
   much impulse, a relative error of about ``h`` in the push distance of eq. (17).
2. **Exact per-area damping** (NOTES.md, "Model": ``F_d = -k S v``, ``T_d = -k omega I_z / rho``). Both
   rates decay as ``exp(-a t)`` with ``a = k / rho``, the part's own rate. A force ``F`` held over the step
   gives the exact velocity ``v' = v e^{-a h} + (F/M) h (1 - e^{-a h})/(a h)`` (CONTACT.md, "Exact damping
   inside a step"), and likewise ``omega'`` with ``T / I_z``. The engine computes ``v'`` itself and hands
   pymunk the force ``M (v' - v) / h`` with ``space.damping = 1``: pymunk's built-in velocity update
   ``v + (f / M) h`` then lands exactly on ``v'`` and zeroes ``body.force`` and ``body.torque`` after the
   step, so nothing accumulates (CONTACT.md, "pymunk pitfalls"). This is the per-body damping of a
   Python ``velocity_func`` without a Python call inside ``Space.step``.
3. **Positions.** ``Space.step`` moves the positions first, with the velocity from the end of the
   previous step (CONTACT.md): ``x + h v``, a first-order rule whose error CONTACT.md measured at 5.4e-3
   after 5 time units. After the step the engine moves each body on to the exact free-flight position
   ``x + h (v phi1 + A h phi2)`` (``A`` the held acceleration, ``phi1 = (1 - e^{-ah})/(ah)``,
   ``phi2 = (ah - 1 + e^{-ah})/(ah)²``), plus ``h (phi2/phi1) du`` for the velocity change ``du`` the
   contact impulses made, i.e. the contact impulse spread over the step like a held force (about
   ``h du / 2``, the trapezoidal rule). Free flight is then exact, a resting contact does not drift (the
   contact cancels the push's displacement exactly), and an impact takes back about half a step of
   travel (it happened inside the step). The impulses, friction and restitution are pymunk's, with its
   default solver and iterations.
4. **Passive contacts.** A step's contact velocity change is scaled down, if ever, so that it adds no
   kinetic energy: pymunk's solver with friction can return a face impact at e = 1 about 4e-4 faster
   than it came in (:func:`_keep_contacts_passive`).
5. **Contacts** are read in a ``post_solve`` callback: for each contact point its world position, normal,
   accumulated normal impulse and penetration depth. pymunk 7 exposes only an arbiter's total impulse;
   the per-point values are read from its contact records (``arbiter._arbiter.contacts[k].jnAcc``, the
   fields pymunk's own pickling reads), which is why the dependency is pinned below pymunk 8.

Bodies
------
Each part becomes one dynamic pymunk ``Body`` with ``mass = part.mass`` and ``moment = part.inertia`` set
explicitly (the shapes carry no mass), ``body.position`` = the centroid, ``body.angle`` = theta, and one
convex ``Poly`` per piece of :func:`convex_pieces`, placed relative to the centroid. pymunk's ``Poly``
silently takes the convex hull and its ``autogeometry`` drops holes (NOTES.md, CONTACT.md), hence the
decomposition, which never splits a boundary edge: a seam on a sliding face makes parts catch.
Static obstacles are static bodies built the same way.

The pair's friction ``mu`` and restitution ``e`` sit on the shapes of the first dynamic part and ``1`` on
every other shape, because pymunk multiplies the two shapes' values. Contacts that do not involve the
first part get ``mu`` and ``e`` through a ``pre_solve`` callback.

Step choice
-----------
See :func:`simulate_contact`. The rule keeps the largest vertex displacement of a step below a small
fraction of the slop near contact and of the clearance while apart, and lands exactly on every profile
breakpoint. pymunk warm-starts each contact with its last impulse times ``h / h_prev``, so the step only
changes gradually while contacts carry impulse.
"""

from fieldassembly.physics.contact.engine import (
    simulate_contact,
)
from fieldassembly.physics.contact.pieces import (
    convex_pieces,
)
from fieldassembly.physics.contact.records import (
    ContactPoint,
    ContactRun,
    ContactState,
    classify_contact,
)
from fieldassembly.physics.contact.settings import (
    ContactSettings,
)

__all__ = [
    "ContactSettings",
    "convex_pieces",
    "ContactPoint",
    "ContactRun",
    "ContactState",
    "classify_contact",
    "simulate_contact",
]
