"""A timing s(t) of an orientation path: piecewise cubic in time, exact between its knots.

On each interval [t_k, t_k+1) the path parameter has a constant third
derivative j_k (zero for a time-optimal plan, whose s'' is constant per grid
segment), so::

    s(t)   = s_k + s'_k tau + s''_k tau^2 / 2 + j_k tau^3 / 6,   tau = t - t_k
    s'(t)  = s'_k + s''_k tau + j_k tau^2 / 2
    s''(t) = s''_k + j_k tau

and the platform motion follows from the path (:class:`~pm_pin.planning.path.PathSamples`).
Before t = 0 the platform rests at the start, after the end at the goal.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pm_pin import validate
from pm_pin.planning.path import OrientationPath, PathSamples
from pm_pin.trajectory import OrientationTrajectory

if TYPE_CHECKING:  # pragma: no cover
    from pm_pin.machine.engines import MechanismLike

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class TimedPath:
    """A path with a timing.

    Attributes:
        path: The orientation path.
        t: Knot times [s], (K,), from 0, increasing.
        s: Path parameter at the knots [-], (K,).
        s_dot: s' at the knots [1/s], (K,).
        s_ddot: s'' just after each knot [1/s^2], (K,) (the last: just before the end).
        s_dddot: s''' on each interval [1/s^3], (K - 1,).
    """

    path: OrientationPath
    t: FloatArray
    s: FloatArray
    s_dot: FloatArray
    s_ddot: FloatArray
    s_dddot: FloatArray

    @property
    def duration(self) -> float:
        """Time from start to goal [s]."""
        return float(self.t[-1])

    def state(self, t: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """s [-], s' [1/s] and s'' [1/s^2] at times ``t`` [s] (any shape, flattened)."""
        tt = validate.finite_array(t, "t", unit="s").reshape(-1)
        k = np.clip(np.searchsorted(self.t, tt, side="right") - 1, 0, len(self.t) - 2)
        tau = np.clip(tt, 0.0, self.duration) - self.t[k]
        j = self.s_dddot[k]
        sdd = self.s_ddot[k] + j * tau
        sd = self.s_dot[k] + self.s_ddot[k] * tau + j * tau**2 / 2
        s = self.s[k] + self.s_dot[k] * tau + self.s_ddot[k] * tau**2 / 2 + j * tau**3 / 6
        outside = (tt < 0.0) | (tt > self.duration)
        s = np.clip(np.where(tt > self.duration, 1.0, np.where(tt < 0.0, 0.0, s)), 0.0, 1.0)
        return s, np.where(outside, 0.0, sd), np.where(outside, 0.0, sdd)

    def samples(self, t: ArrayLike) -> tuple[PathSamples, FloatArray, FloatArray]:
        """The path samples at times ``t`` with their s' and s''."""
        s, sd, sdd = self.state(t)
        return self.path.evaluate(s), sd, sdd

    def trajectory(self, samples: int = 401, name: str | None = None) -> OrientationTrajectory:
        """The timed motion at ``samples`` evenly spaced times from 0 to the end."""
        n = validate.integer(samples, "samples", lo=3)
        return self.trajectory_at(np.linspace(0.0, self.duration, n), name)

    def trajectory_at(self, t: ArrayLike, name: str | None = None) -> OrientationTrajectory:
        """The timed motion at times ``t`` [s]: R, omega [rad/s], omega_dot [rad/s^2]."""
        tt = validate.finite_array(t, "t", unit="s").reshape(-1)
        ps, sd, sdd = self.samples(tt)
        label = self.path.name if name is None else name
        return OrientationTrajectory(tt, ps.R, ps.omega(sd), ps.omega_dot(sd, sdd), label)

    def scaled(self, factor: float) -> TimedPath:
        """The same path, every time multiplied by ``factor`` (> 1: slower, uniformly)."""
        k = validate.positive(factor, "factor")
        return TimedPath(
            self.path,
            self.t * k,
            self.s,
            self.s_dot / k,
            self.s_ddot / k**2,
            self.s_dddot / k**3,
        )

    def command(self, mech: MechanismLike, dt: float = 1e-4) -> Callable[[float], FloatArray]:
        """Slider travels [m] against time, ``command(t) -> (3,)``, for a stepper simulation.

        The travels are computed on a grid of step ``dt`` [s] and interpolated
        linearly (the error is of order (v dt)^2 / lead, far below a microstep).
        ``mech``: the paper's Mechanism or an engine (the actuated values of the
        orientations about its home position, one per actuator).
        """
        from pm_pin.machine.engines import as_engine

        eng = as_engine(mech)
        step = validate.positive(dt, "dt", "s")
        n = max(int(np.ceil(self.duration / step)) + 1, 2)
        tt = np.linspace(0.0, self.duration, n)
        R = self.samples(tt)[0].R
        travel = eng.ik_checked(np.broadcast_to(eng.home_pose()[0], (n, 3)), R)
        axes = range(travel.shape[1])

        def command(t: float) -> FloatArray:
            return np.array([np.interp(t, tt, travel[:, i]) for i in axes])

        return command


def from_grid(
    path: OrientationPath, s: ArrayLike, x: ArrayLike, u: ArrayLike | None = None
) -> TimedPath:
    """The timing of a grid solution: s'^2 = x at grid points s, s'' constant on each segment.

    s'' on segment k is (x_k+1 - x_k) / (2 (s_k+1 - s_k)) unless ``u`` gives it;
    the time of a segment is 2 (s_k+1 - s_k) / (s'_k + s'_k+1).
    """
    ss = np.asarray(s, dtype=float)
    xx = np.maximum(np.asarray(x, dtype=float), 0.0)
    ds = np.diff(ss)
    uu = np.diff(xx) / (2.0 * ds) if u is None else np.asarray(u, dtype=float)[: len(ds)]
    sd = np.sqrt(xx)
    speed = sd[:-1] + sd[1:]
    if np.any(speed <= 0.0):
        k = int(np.argmax(speed <= 0.0))
        raise ValueError(f"the path stops on segment {k} (s' = 0 at both ends): no finite timing")
    dt = 2.0 * ds / speed
    t = np.concatenate([[0.0], np.cumsum(dt)])
    sdd = np.concatenate([uu, uu[-1:]])
    return TimedPath(path, t, ss, sd, sdd, np.zeros(len(ds)))
