"""The physics layer: field kinds and their exact resultants, the paper's closed forms, the exact engine,
the contact engine, the hybrid of the two, actuator arrays and surface friction.

Conventions: ``docs/conventions.md``. Nothing here knows about plans or assembly tasks.
"""
