"""Settings of the contact engine (no pymunk here: the problem and the planner read them).

Conventions: ``docs/conventions.md``."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from fieldassembly.errors import InvalidFieldError
from fieldassembly.validators import Bound, check_bounds

__all__ = ["ContactSettings"]


# ----------------------------------------------------------------------------------------------
# Settings
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ContactSettings:
    """Settings of the contact engine, validated at construction.

    Parameters
    ----------
    restitution : float
        Coefficient of restitution e of the contact between the parts (and with obstacles), in [0, 1].
        0 (default) is a plastic impact.
    friction : float
        Coulomb friction coefficient mu between the parts (and with obstacles), >= 0; default 0.2.
    slop_fraction : float
        ``collision_slop = slop_fraction × L``, with L the radius (largest centroid-to-vertex distance)
        of the smallest dynamic part. In (0, 0.01]; default 1e-4 (docs/contact.md: pymunk's default slop of
        0.1 exceeds most clearances). A resting contact overlaps by about the slop.
    step : float or None
        Fixed step in time units, > 0; ``None`` (default) chooses it automatically
        (:func:`simulate_contact`).
    step_scale : float
        Multiplies the automatic step, in (0, 1]; halve it to check convergence. Default 1.
    max_steps : int
        Hard budget of engine steps, >= 1; reaching it before the run ends raises
        :class:`~fieldassembly.errors.SimulationError`. Default 1 000 000.
    iterations : int
        Iterations of pymunk's sequential-impulse solver per step, 1 to 1000. Default 100 (pymunk's own is 10,
        under which a jam the quasi-static analysis holds creeps and lets go: docs/contact.md).

    Raises
    ------
    InvalidFieldError
        For a value outside its range, naming the field.

    Examples
    --------
    >>> ContactSettings(friction=0.5).restitution
    0.0
    """

    restitution: float = 0.0
    friction: float = 0.2
    slop_fraction: float = 1e-4
    step: float | None = None
    step_scale: float = 1.0
    max_steps: int = 1_000_000
    iterations: int = 100

    BOUNDS: ClassVar[dict[str, Bound]] = {
        "restitution": Bound(float, 0.0, 1.0),
        "friction": Bound(float, 0.0),
        "slop_fraction": Bound(float, 0.0, 0.01, low_open=True),
        "step": Bound(float, 0.0, low_open=True, optional=True),
        "step_scale": Bound(float, 0.0, 1.0, low_open=True),
        "max_steps": Bound(int, 1),
        "iterations": Bound(int, 1, 1000),
    }
    """The range of each setting (the scenario's ``contact`` section is built from it)."""

    def __post_init__(self) -> None:
        check_bounds(self, "ContactSettings", InvalidFieldError)
