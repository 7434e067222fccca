"""Inner approximations of a stepper's pull-out torque that are linear in s'^2.

The torque a stepper can give falls with speed
(:meth:`pm_pin.drive.Drive.pullout_torque`, T_po). Along a path the
motor speed is w = c sqrt(x), x = s'^2, so the limit T <= T_po(w) is not linear
in x; a parabola T0 - k w^2 = T0 - k c^2 x is. The curve is concave in w^2 at
the knee but convex in its 1/w tail, so no single concave function hugs it
everywhere: instead each speed band [0, w_t] gets its own parabola, under the
curve on the whole band and equal to it (less a rounding allowance) at w_t.
The planner gives every grid point and axis the band that just holds its
speed (:mod:`pm_pin.planning.constraints`) and caps the speed there at w_t,
so only that parabola is needed.

The parabola of band t (samples w_0 = 0 < w_1 < ... < w_t of the curve,
f_k = T_po(w_k), x_k = w_k^2): anchored at (x_t, f_t) with the steepest slope
that keeps it under every sample, m_t = min_k<t (f_k - f_t) / (x_t - x_k),
then lowered by ``drop_t = max_k<t line(x_k) - f_k+1``. Why that is under the
continuous curve, not only the samples: T_po does not rise with speed
(checked on the samples), so between x_k and x_k+1 the curve is at least
f_k+1 and the falling line at most line(x_k). Bands end on the sample grid;
a band is picked by rounding the wanted speed up, so it always covers it.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pm_pin import validate
from pm_pin.drive.drive import Drive
from pm_pin.drive.motor import StepperMotor

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class TorqueBands:
    """Parabolas T0_t - k_t w^2 under the pull-out torque on bands [0, w_t].

    Attributes:
        speed: Band tops w_t [rad/s], (n,), evenly spaced from 0 to ``speed_max``.
        t0: Parabola values at rest [N m], (n,).
        k: Parabola curvatures [N m s^2/rad^2], (n,), >= 0.
        pullout: The sampled curve T_po(w_t) [N m], (n,).
        speed_max: Top of the last band [rad/s].
    """

    speed: FloatArray
    t0: FloatArray
    k: FloatArray
    pullout: FloatArray
    speed_max: float

    def __len__(self) -> int:
        return len(self.speed)

    def band(self, speed: ArrayLike) -> NDArray[np.intp]:
        """Index of the smallest band holding each speed [rad/s] (clipped to the last)."""
        w = np.abs(np.asarray(speed, dtype=float))
        step = self.speed_max / (len(self.speed) - 1)
        idx = np.ceil(w / step - 1e-9).astype(np.intp)
        # band 0 is [0, 0]: a speed within the rounding allowance of 0 but above it (a
        # slider that stands still but for round-off, as slider 3 in the paper's y motion)
        # is in band 1, else its torque cap would be x <= 0 and the plan would never start
        idx = np.where(w > 0.0, np.maximum(idx, 1), idx)
        return np.clip(idx, 0, len(self.speed) - 1)

    def torque(self, band: ArrayLike, speed: ArrayLike) -> FloatArray:
        """The parabola of ``band`` at ``speed`` [rad/s]: T0 - k w^2 [N m]."""
        b = np.asarray(band, dtype=np.intp)
        return self.t0[b] - self.k[b] * np.asarray(speed, dtype=float) ** 2

    def inner(self, speed: ArrayLike) -> FloatArray:
        """The tightest of the parabolas at each speed: that of its own band [N m]."""
        w = np.asarray(speed, dtype=float)
        return self.torque(self.band(w), w)


def _bands(
    motor: StepperMotor, supply_voltage: float, peak_current: float, speed_max: float, n: int
) -> TorqueBands:
    w = np.linspace(0.0, speed_max, n)
    f = motor.pullout_torque(w, supply_voltage, peak_current)
    rise = np.diff(f) > 1e-12 * f[0]
    if np.any(rise):
        k = int(np.argmax(rise))
        raise ValueError(
            f"motor {motor.name!r}: pull-out torque rises with speed near {w[k]:.4g} rad/s; the "
            "inner approximation needs a curve that does not rise"
        )
    x = w * w
    # secant slopes (f_k - f_t) / (x_t - x_k) for k < t; the steepest allowed slope is their min
    dx = x[None, :] - x[:, None]  # [k, t] = x_t - x_k
    df = f[:, None] - f[None, :]  # [k, t] = f_k - f_t
    lower = np.tril(np.ones((n, n), dtype=bool), -1).T  # k < t
    with np.errstate(divide="ignore", invalid="ignore"):
        sec = np.where(lower, df / np.where(lower, dx, 1.0), np.inf)
    m = np.maximum(np.min(sec, axis=0), 0.0)
    m[0] = 0.0
    # lowering so the line stays under the continuous curve between samples
    line_k = f[None, :] + m[None, :] * dx  # [k, t]: line_t at x_k
    f_next = np.concatenate([f[1:], f[-1:]])[:, None]  # f_k+1
    excess = np.where(lower, line_k - f_next, -np.inf)
    drop = np.maximum(np.max(excess, axis=0), 0.0)
    drop[0] = 0.0
    t0 = f + m * x - drop
    return TorqueBands(speed=w, t0=t0, k=m, pullout=f, speed_max=float(speed_max))


_cached_bands = lru_cache(maxsize=32)(_bands)


def torque_bands(drive: Drive, speed_max: float | None = None, samples: int = 801) -> TorqueBands:
    """The band parabolas of ``drive``'s pull-out torque from 0 to ``speed_max`` [rad/s].

    Args:
        drive: Motor, supply voltage and current setting
            (:meth:`pm_pin.drive.Drive.pullout_torque`).
        speed_max: Top motor speed to cover [rad/s] (default: the step generator's,
            :meth:`pm_pin.drive.Drive.max_motor_speed`).
        samples: Bands (and curve samples), evenly spaced in speed.
    """
    top = drive.max_motor_speed() if speed_max is None else speed_max
    w_top = validate.positive(top, "speed_max", "rad/s")
    n = validate.integer(samples, "samples", lo=16, hi=4001)
    v = drive.supply_voltage
    bands = _cached_bands(drive.motor, v, drive.phase_current_peak, w_top, n)
    if bands.pullout[-1] <= 0.0:
        raise ValueError(
            f"motor {drive.motor.name!r} gives no torque at {w_top:.4g} rad/s at {v:g} V: lower "
            "the step rate or raise the supply voltage"
        )
    return bands
