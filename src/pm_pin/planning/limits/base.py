"""The limit protocol of the planner for any machine: one object per limit, its rows on the grid.

Along a fixed path each actuator moves as ``v = d1 s'`` and ``a = d1 u + d2 x``
with (u, x) = (s'', s'^2) and exerts ``F = F_u u + F_x x + F_0``
(:class:`AxisPath`). A :class:`Limit` turns that into what TOPP-RA takes:

- :meth:`Limit.speed_cap`: an upper bound on x per grid point and axis (a speed limit),
- :meth:`Limit.rows`: rows a u + b x + c <= 0 per grid point, each scaled by its
  limit (c < 0: feasible at rest), with where they apply,

given the re-linearisation state of the pass (:class:`Relinearisation`: the
speed each grid point's torque parabola must hold, where the timing may rest).
Adding a limit is adding one class.
"""

from __future__ import annotations

from abc import ABC
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from pm_pin.drive.transmission import AxisDrive

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


@dataclass(frozen=True)
class AxisPath:
    """Actuator motion and effort coefficients along a path, N grid points, na axes.

    Attributes:
        s: Grid [-], (N,).
        position: Machine values [m or rad], (N, na).
        d1, d2: dq/ds and d2q/ds2, (N, na).
        force_u, force_x, force_0: Effort = force_u u + force_x x + force_0 [N or N m].
        drives: Per axis.
    """

    s: FloatArray
    position: FloatArray
    d1: FloatArray
    d2: FloatArray
    force_u: FloatArray
    force_x: FloatArray
    force_0: FloatArray
    drives: tuple[AxisDrive, ...]

    def __len__(self) -> int:
        return len(self.s)

    @property
    def n_axes(self) -> int:
        """Number of actuated axes."""
        return self.d1.shape[1]

    def velocity(self, x: FloatArray) -> FloatArray:
        """Axis rates (N, na) for s'^2 = x."""
        return self.d1 * np.sqrt(np.maximum(x, 0.0))[:, None]

    def acceleration(self, u: FloatArray, x: FloatArray) -> FloatArray:
        """Axis accelerations (N, na)."""
        return self.d1 * u[:, None] + self.d2 * x[:, None]

    def effort(self, u: FloatArray, x: FloatArray) -> FloatArray:
        """Axis efforts (N, na)."""
        return self.force_u * u[:, None] + self.force_x * x[:, None] + self.force_0


@dataclass(frozen=True)
class Relinearisation:
    """What one solver pass linearises about.

    Attributes:
        speed_hi: Per grid point and axis, the motor speed [rad/s] the torque
            parabola must hold (None: the speed caps).
        at_rest: Per grid point, whether the timing may stop there (default the ends).
        outer: The holding torque at every speed (a first guess of the speeds only).
        x_tangent: Per grid point, the s'^2 [1/s^2] where a bound of a term in
            sqrt(x) touches it (the previous pass's solution; None: the speed caps).
    """

    speed_hi: FloatArray | None = None
    at_rest: BoolArray | None = None
    outer: bool = False
    x_tangent: FloatArray | None = None

    def rest(self, n: int) -> BoolArray:
        """The rest mask for n grid points."""
        if self.at_rest is not None:
            return np.asarray(self.at_rest, dtype=bool)
        out = np.zeros(n, dtype=bool)
        out[[0, -1]] = True
        return out


@dataclass
class RowBlock:
    """Rows a u + b x + c <= 0 of one limit on one axis (each (N,)), with their mask."""

    a: FloatArray
    b: FloatArray
    c: FloatArray
    active: BoolArray
    kind: str
    axis: int


@dataclass
class LimitContext:
    """What a limit sees: the path, the guard, the speed caps so far (N, na) and the state."""

    path: AxisPath
    guard: float
    x_speed: FloatArray
    state: Relinearisation = field(default_factory=Relinearisation)

    @property
    def keep(self) -> float:
        """1 - guard."""
        return 1.0 - self.guard


class Limit(ABC):  # noqa: B024 - both methods have a default: a limit gives caps, rows or both
    """One limit of a plan (module docstring)."""

    #: The limit's name in reports.
    name: str = "limit"
    #: Whether its cap is a speed limit that the torque parabolas must reach (not itself torque).
    speed_limit: bool = True

    def speed_cap(self, path: AxisPath, guard: float) -> FloatArray | None:
        """Upper bound on s'^2 per grid point and axis, (N, na), or None."""
        return None

    def rows(self, ctx: LimitContext) -> tuple[list[RowBlock], FloatArray | None]:
        """Rows, and a further x cap (N, na) that the rows need (or None)."""
        return [], None
