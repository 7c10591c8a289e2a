"""Arrays of co-located units on one rigid bracket.

A bracket places unit ``i`` at ``lever_arm`` (m, body frame: x forward, y right,
z down) with a nominal ``mounting`` (sensor → body quaternion). The YEI 3-Space
data-logging case is 35 × 60 × 15 mm, so the slots are 40 mm (across) by 65 mm
(along) apart. Nominal mountings alternate 0° and 180° about the body z axis
(units mounted head-to-tail, as cables dictate on a shoe) and may be given
explicitly. Each unit's *true* mounting differs from the nominal one by a small
random rotation (``mounting_error_deg`` 1-σ per axis): the bracket is never
machined perfectly, which is what :mod:`footnav.arrays.calibration` recovers.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from footnav.errors import ConfigError
from footnav.rotations import IDENTITY, euler_to_quat, quat_from_rotvec, quat_multiply
from footnav.sensors import DEG

_SLOTS = {
    "1x1": [(0.0, 0.0)],
    "2x1": [(0.0, -0.02), (0.0, 0.02)],
    "2x2": [(0.0325, -0.02), (0.0325, 0.02), (-0.0325, -0.02), (-0.0325, 0.02)],
}


@dataclass(frozen=True)
class Bracket:
    """Slot layout name (``1x1``, ``2x1``, ``2x2``), nominal yaw of each slot (deg)
    and the 1-σ mounting error (deg)."""

    layout: str = "2x2"
    slot_yaw_deg: tuple = (0.0, 180.0, 0.0, 180.0)
    mounting_error_deg: float = 1.0
    height_m: float = -0.03

    def __post_init__(self) -> None:
        if self.layout not in _SLOTS:
            raise ConfigError(f"unknown bracket {self.layout!r}; choose from {', '.join(_SLOTS)}")

    @property
    def capacity(self) -> int:
        return len(_SLOTS[self.layout])

    def units(self, n: int, rng: np.random.Generator) -> list[dict]:
        """Nominal and true geometry of the first ``n`` slots."""
        if n < 1 or n > self.capacity:
            raise ConfigError(f"bracket {self.layout} holds 1..{self.capacity} units, asked for {n}")
        out = []
        for i, (x, y) in enumerate(_SLOTS[self.layout][:n]):
            yaw = self.slot_yaw_deg[i % len(self.slot_yaw_deg)] * DEG
            nominal = euler_to_quat(0.0, 0.0, yaw) if yaw else IDENTITY.copy()
            err = quat_from_rotvec(rng.normal(0.0, self.mounting_error_deg * DEG, 3))
            true = quat_multiply(nominal, err)
            out.append({"lever_arm": np.array([x, y, self.height_m]), "mounting": nominal, "mounting_true": true})
        return out


def default_bracket(n_imus: int, layout: str | None = None) -> Bracket:
    """The smallest layout holding ``n_imus`` units unless ``layout`` is given."""
    if layout is None:
        layout = "1x1" if n_imus == 1 else "2x1" if n_imus == 2 else "2x2"
    return Bracket(layout=layout)
