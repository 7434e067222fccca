"""An acceleration limit per axis: |d1 u + d2 x| <= a_max (two rows per axis).

Two instances: the machine file's joint acceleration and the step generator's
``maxaccel`` (when it has one).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from pm_pin.planning.limits.base import FloatArray, Limit, LimitContext, RowBlock


class Acceleration(Limit):
    """+-(d1 u + d2 x) / (a_max (1 - guard)) - 1 <= 0.

    Args:
        max_acceleration: Per axis [m/s^2] or [rad/s^2] (scalar: every axis).
        name: ``"joint acceleration"`` or ``"step generator acceleration"``.
    """

    speed_limit = False

    def __init__(self, max_acceleration: ArrayLike, name: str = "joint acceleration") -> None:
        self.max_acceleration = np.asarray(max_acceleration, dtype=float)
        self.name = name

    def rows(self, ctx: LimitContext) -> tuple[list[RowBlock], FloatArray | None]:
        p = ctx.path
        n, na = p.d1.shape
        amax = np.broadcast_to(self.max_acceleration, (na,)) * ctx.keep
        ones = np.ones(n, dtype=bool)
        out = []
        for sigma in (1.0, -1.0):
            for i in range(na):
                out.append(
                    RowBlock(
                        sigma * p.d1[:, i] / amax[i],
                        sigma * p.d2[:, i] / amax[i],
                        -np.ones(n),
                        ones,
                        self.name,
                        i + 1,
                    )
                )
        return out, None
