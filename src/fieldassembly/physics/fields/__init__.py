"""Programmable force fields: spatial laws, time profiles, regions, and exact resultants.

Frames, units and symbols are in ``docs/conventions.md``. A field is a force per unit area
``f(p, t) = g(t) · s(p)`` on the points ``p`` of a region; it acts on a part through its
*resultant*: the force ``F = ∫ f`` over the part (world frame) and the torque ``T = ∫ (p - c) × f``
about the part's centroid ``c``.

Every spatial law here except :class:`FunctionField` is affine, ``s(p) = A p + b``. On a region of
area ``S_R``, centroid ``c_R`` and second moments ``J_R`` about ``c_R`` its resultant is exact
(docs/notes.md, "Resultants of affine fields")::

    F = S_R (A c_R + b)
    T = (c_R - c) × F + A_yx J_Rxx - A_xy J_Ryy + (A_yy - A_xx) J_Rxy

A field confined to a convex region acts on the clipped piece of the part, so a part straddling
the region's boundary gets the exact partial force and torque.
"""

from fieldassembly.physics.fields.affine import (
    Affine,
    AffineField,
    Curl,
    Elliptic,
    Push,
    Radial,
    RadialGravity,
)
from fieldassembly.physics.fields.base import (
    Field,
    FieldSum,
    Wrench,
    affine_wrench,
)
from fieldassembly.physics.fields.nonaffine import (
    FunctionField,
    UnitRadial,
    squeeze,
)
from fieldassembly.physics.fields.profiles import (
    Constant,
    FadeOut,
    Profile,
    UserProfile,
)
from fieldassembly.physics.fields.regions import (
    Box,
    ConvexRegion,
    HalfPlane,
    Intersection,
    Region,
)

__all__ = [
    "Profile",
    "Constant",
    "FadeOut",
    "UserProfile",
    "Region",
    "HalfPlane",
    "Box",
    "ConvexRegion",
    "Intersection",
    "Wrench",
    "Field",
    "FieldSum",
    "affine_wrench",
    "AffineField",
    "Radial",
    "Curl",
    "Push",
    "Elliptic",
    "RadialGravity",
    "Affine",
    "FunctionField",
    "squeeze",
    "UnitRadial",
]
