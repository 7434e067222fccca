"""The machine file's joint speed limits: |v| <= max_velocity, per axis (an x cap)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from pm_pin.planning.limits.base import AxisPath, FloatArray, Limit


class JointSpeed(Limit):
    """|d1| sqrt(x) <= max_velocity x (1 - guard).

    Args:
        max_velocity: Per axis [m/s] or [rad/s].
    """

    name = "joint speed"

    def __init__(self, max_velocity: ArrayLike) -> None:
        self.max_velocity = np.asarray(max_velocity, dtype=float)

    def speed_cap(self, path: AxisPath, guard: float) -> FloatArray:
        with np.errstate(divide="ignore"):
            return (self.max_velocity * (1 - guard) / np.abs(path.d1)) ** 2
