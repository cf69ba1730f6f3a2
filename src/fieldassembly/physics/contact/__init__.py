"""Contact between parts: pymunk (Chipmunk2D, double precision) solves the contacts, the field physics stays exact.

Conventions: ``docs/conventions.md``. :mod:`~fieldassembly.physics.contact.engine` says how a step is taken
(exact field resultants and damping, pymunk's impulses); :mod:`~fieldassembly.physics.contact.settings`
holds the engine's settings (importing them loads no pymunk), :mod:`~fieldassembly.physics.contact.pieces`
the convex pieces of a part, and :mod:`~fieldassembly.physics.contact.records` what a run reports. Each name
below is imported from its module on first use.
"""

from __future__ import annotations

from fieldassembly.lazy import lazy_exports

_MODULES = {
    "fieldassembly.physics.contact.engine": ("simulate_contact",),
    "fieldassembly.physics.contact.pieces": ("convex_pieces",),
    "fieldassembly.physics.contact.records": ("ContactPoint", "ContactRun", "ContactState", "classify_contact"),
    "fieldassembly.physics.contact.settings": ("ContactSettings",),
}
__getattr__, __dir__, __all__ = lazy_exports("fieldassembly.physics.contact", _MODULES, globals())
