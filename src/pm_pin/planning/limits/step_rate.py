"""The step generator's step rate: |v| x scale <= max_step_rate, per axis (an x cap)."""

from __future__ import annotations

import numpy as np

from pm_pin.drive.stepgen import StepGenerator
from pm_pin.planning.limits.base import AxisPath, FloatArray, Limit


class StepRate(Limit):
    """|d1| sqrt(x) scale <= max_step_rate x (1 - guard).

    Args:
        stepgen: The step generator of every axis.
    """

    name = "step rate"

    def __init__(self, stepgen: StepGenerator) -> None:
        self.stepgen = stepgen

    def speed_cap(self, path: AxisPath, guard: float) -> FloatArray:
        scale = np.array([d.scale for d in path.drives])
        with np.errstate(divide="ignore"):
            return (self.stepgen.max_step_rate * (1 - guard) / (scale * np.abs(path.d1))) ** 2
