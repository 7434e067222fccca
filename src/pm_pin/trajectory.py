"""Orientation trajectories: R(t) with its angular velocity and acceleration.

The paper's motions (Fig. 5, and the ADAMS drives ``MOTION1: X = 10d * time``
etc.) rotate the platform by 10 deg about the X, Y and Z axes of the moving
frame, each alone or all three together as eq. (1), R = Rx(alpha) Ry(beta)
Rz(gamma). The paper ramps at 10 deg/s, so the default run is t in [0, 1] s.

Angular velocity and acceleration are in the world frame [rad/s], [rad/s^2].
For XYZ moving-axes angles (alpha, beta, gamma)::

    omega = alpha' e_x + beta' Rx e_y + gamma' Rx Ry e_z
    omega' = alpha'' e_x + beta'' Rx e_y + gamma'' Rx Ry e_z
             + beta' (alpha' e_x) x (Rx e_y) + gamma' (omega_xy x (Rx Ry e_z)),

with omega_xy = alpha' e_x + beta' Rx e_y (the rate of the frame Rx Ry).
"""

from __future__ import annotations

import csv
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pm_pin import validate
from pm_pin.errors import InvalidArgument
from pm_pin.rotations import euler_xyz, log_so3, rotation_x, rotation_xyz, rotation_y

FloatArray = NDArray[np.float64]

#: Names of the paper's motions: about X, about Y, about Z, and all three (eq. 1).
PAPER_MOTIONS = ("x", "y", "z", "xyz")

Profile = Literal["linear", "smooth"]


@dataclass(frozen=True)
class OrientationTrajectory:
    """A sampled platform orientation trajectory.

    Attributes:
        t: Sample times [s], ``(N,)``, increasing.
        R: Orientations, ``(N, 3, 3)``.
        omega: Angular velocity in the world frame [rad/s], ``(N, 3)``.
        omega_dot: Angular acceleration in the world frame [rad/s^2], ``(N, 3)``.
        name: A label for reports and file names.
        rate_error: Estimated error of ``omega`` and ``omega_dot`` where they were
            estimated from the orientations by finite differences: the largest
            change when every other sample is dropped, relative to the largest
            value (of omega or omega_dot, whichever is worse) [-]; 0 where the
            rates are exact (formulas, or a file's own columns), ``inf`` where
            too few samples leave no estimate.
        omega_dot_before: Where the acceleration jumps at the samples (a timing
            whose s'' is constant between them, as a time-optimal plan's), its
            value just before each sample [rad/s^2], ``(N, 3)``; ``omega_dot`` is
            then the value just after. ``None``: continuous, ``omega_dot`` is both.
    """

    t: FloatArray
    R: FloatArray
    omega: FloatArray
    omega_dot: FloatArray
    name: str = "trajectory"
    rate_error: float = 0.0
    omega_dot_before: FloatArray | None = None

    def __len__(self) -> int:
        return len(self.t)

    @property
    def euler_xyz(self) -> FloatArray:
        """The paper's angles (alpha, beta, gamma) [rad] of every sample, ``(N, 3)``."""
        return euler_xyz(self.R)


def ramp(
    t: ArrayLike, amplitude: float, duration: float, profile: Profile = "linear"
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """A ramp from 0 to ``amplitude`` over [0, ``duration``], held outside it.

    Args:
        t: Times [s].
        amplitude: Final value (e.g. an angle [rad]).
        duration: Ramp time [s], > 0.
        profile: ``"linear"`` (constant rate, as the paper's ADAMS drives; the
            acceleration is an impulse at both ends, reported as 0) or
            ``"smooth"`` (quintic 10 u^3 - 15 u^4 + 6 u^5: zero rate and
            acceleration at both ends).

    Returns:
        value, rate [1/s], and second derivative [1/s^2], each like ``t``.
    """
    duration = validate.positive(duration, "duration", "s")
    amplitude = validate.number(amplitude, "amplitude")
    validate.choice(profile, "profile", ("linear", "smooth"))
    tt = validate.finite_array(t, "t", unit="s")
    u = np.clip(tt / duration, 0.0, 1.0)
    inside = (tt >= 0.0) & (tt <= duration)
    if profile == "linear":
        value = amplitude * u
        rate = np.where(inside, amplitude / duration, 0.0)
        acc = np.zeros_like(u)
    elif profile == "smooth":
        value = amplitude * (10 * u**3 - 15 * u**4 + 6 * u**5)
        rate = np.where(inside, amplitude / duration * (30 * u**2 - 60 * u**3 + 30 * u**4), 0.0)
        acc = np.where(inside, amplitude / duration**2 * (60 * u - 180 * u**2 + 120 * u**3), 0.0)
    return value, rate, acc


def from_euler_xyz(
    t: ArrayLike,
    angles: ArrayLike,
    rates: ArrayLike,
    accelerations: ArrayLike,
    name: str = "trajectory",
) -> OrientationTrajectory:
    """Trajectory from the paper's XYZ moving-axes angles and their derivatives.

    Args:
        t: Times [s], ``(N,)``.
        angles: (alpha, beta, gamma) [rad], ``(N, 3)``.
        rates: Their rates [rad/s], ``(N, 3)``.
        accelerations: Their accelerations [rad/s^2], ``(N, 3)``.
    """
    tt = _times(t)
    q = validate.finite_array(angles, "angles", (3,), "rad")
    qd = validate.finite_array(rates, "rates", (3,), "rad/s")
    qdd = validate.finite_array(accelerations, "accelerations", (3,), "rad/s^2")
    for name_, arr in (("angles", q), ("rates", qd), ("accelerations", qdd)):
        if arr.shape != (len(tt), 3):
            raise InvalidArgument(name_, f"must have shape ({len(tt)}, 3) like t, got {arr.shape}")
    Rx = rotation_x(q[:, 0])
    Rxy = Rx @ rotation_y(q[:, 1])
    ex = np.array([1.0, 0.0, 0.0])
    ey_w = Rx[:, :, 1]
    ez_w = Rxy[:, :, 2]
    w_x = qd[:, :1] * ex
    w_xy = w_x + qd[:, 1:2] * ey_w
    omega = w_xy + qd[:, 2:3] * ez_w
    omega_dot = (
        qdd[:, :1] * ex
        + qdd[:, 1:2] * ey_w
        + qdd[:, 2:3] * ez_w
        + qd[:, 1:2] * np.cross(w_x, ey_w)
        + qd[:, 2:3] * np.cross(w_xy, ez_w)
    )
    R = rotation_xyz(q[:, 0], q[:, 1], q[:, 2])
    return OrientationTrajectory(tt, R, omega, omega_dot, name)


def paper_motion(
    name: str,
    amplitude_deg: float = 10.0,
    duration_s: float = 1.0,
    samples: int = 101,
    profile: Profile = "linear",
) -> OrientationTrajectory:
    """One of the paper's motions: ``"x"``, ``"y"``, ``"z"`` or ``"xyz"`` (eq. 1).

    The named angles ramp from 0 to ``amplitude_deg`` [deg] over
    ``duration_s`` [s] (the paper: 10 deg at 10 deg/s), sampled at ``samples``
    evenly spaced times including both ends.
    """
    if name not in PAPER_MOTIONS:
        raise InvalidArgument(
            "name", f"is an unknown motion {name!r}; choose one of {', '.join(PAPER_MOTIONS)}"
        )
    amplitude_deg = validate.number(amplitude_deg, "amplitude_deg", "deg", -180.0, 180.0)
    duration_s = validate.positive(duration_s, "duration_s", "s")
    samples = validate.integer(samples, "samples", lo=2, hi=10_000_000)
    t = np.linspace(0.0, duration_s, samples)
    v, vd, vdd = ramp(t, np.radians(amplitude_deg), duration_s, profile)
    mask = np.array([axis in name for axis in "xyz"], dtype=float)
    return from_euler_xyz(
        t, v[:, None] * mask, vd[:, None] * mask, vdd[:, None] * mask, f"paper-{name}"
    )


def _times(t: ArrayLike) -> FloatArray:
    """Sample times [s]: finite, one-dimensional, strictly increasing."""
    tt = validate.finite_array(t, "t", unit="s")
    if tt.ndim != 1:
        raise InvalidArgument("t", f"must be one-dimensional, got shape {tt.shape}")
    if np.any(np.diff(tt) <= 0):
        k = int(np.argmax(np.diff(tt) <= 0))
        raise InvalidArgument(
            "t", f"must increase strictly (sample {k + 1}: {tt[k + 1]!r} s after {tt[k]!r} s)"
        )
    return tt


def _finite_difference_rates(tt: FloatArray, Rs: FloatArray) -> tuple[FloatArray, FloatArray]:
    """omega [rad/s] and omega_dot [rad/s^2] of sampled orientations by finite differences."""
    step = log_so3(Rs[1:] @ np.swapaxes(Rs[:-1], -1, -2)) / np.diff(tt)[:, None]
    omega = np.empty((len(tt), 3))
    omega[0], omega[-1] = step[0], step[-1]
    h0, h1 = np.diff(tt)[:-1, None], np.diff(tt)[1:, None]
    omega[1:-1] = (h1 * step[:-1] + h0 * step[1:]) / (h0 + h1)
    return omega, np.gradient(omega, tt, axis=0)


#: Rounding floor of finite-difference rates, in units of eps / dt (omega) and eps / dt^2
#: (omega_dot): rotation entries are O(1), so log(R_{k+1} R_k^T) / dt carries an error of a
#: few eps / dt and its gradient a few eps / dt^2; a scale below this many of them is noise.
RATE_NOISE_FLOOR = 1e4


def _relative_change(full: FloatArray, half: FloatArray, floor: float = 0.0) -> float:
    """max |full - half| / max(max |full|, floor) over the samples both have (0 / 0 counts
    as 0). ``floor`` is the rounding noise of the rates compared (their unit): a rate that
    is zero but for round-off (a constant angular velocity's acceleration) does not make
    its own noise the scale."""
    scale = max(float(np.max(np.abs(full))), floor)
    diff = float(np.max(np.abs(full - half)))
    if scale == 0.0:
        return 0.0 if diff == 0.0 else math.inf
    return diff / scale


def from_rotations(t: ArrayLike, R: ArrayLike, name: str = "sampled") -> OrientationTrajectory:
    """Trajectory from sampled orientations only; omega and omega_dot by finite differences.

    omega is taken from log(R_{k+1} R_k^T) / dt (second-order central
    differences inside, one-sided at the ends); omega_dot from
    ``np.gradient`` of omega. Their error is estimated by doing the same on
    every other sample and comparing at the samples kept
    (:attr:`OrientationTrajectory.rate_error`; ``inf`` below 5 samples; a rate
    within :data:`RATE_NOISE_FLOOR` eps / dt (eps / dt^2 for omega_dot) of zero counts
    as zero, its round-off not as an error): a step in the acceleration (a
    bang-bang timing, the paper's linear ramps) is smeared over the samples and
    shows up there. Use dense samples, or give
    the rates (:func:`load_csv` reads them from a file's own columns).
    """
    tt = _times(t)
    Rs = validate.rotations(R, "R")
    if len(tt) < 3 or Rs.shape != (len(tt), 3, 3):
        raise InvalidArgument(
            "t, R", f"need at least 3 samples: t (N,) and R (N, 3, 3), got {tt.shape}, {Rs.shape}"
        )
    omega, omega_dot = _finite_difference_rates(tt, Rs)
    error = math.inf
    if len(tt) >= 5:
        w2, wd2 = _finite_difference_rates(tt[::2], Rs[::2])
        eps_dt = RATE_NOISE_FLOOR * np.finfo(float).eps / float(np.min(np.diff(tt)))
        error = max(
            _relative_change(omega[::2], w2, eps_dt),
            _relative_change(omega_dot[::2], wd2, eps_dt / float(np.min(np.diff(tt)))),
        )
    return OrientationTrajectory(tt, Rs, omega, omega_dot, name, error)


#: Optional columns of a trajectory file: its exact angular velocity and acceleration.
RATE_COLUMNS = (
    "omega_x_rad_s",
    "omega_y_rad_s",
    "omega_z_rad_s",
    "omega_dot_x_rad_s2",
    "omega_dot_y_rad_s2",
    "omega_dot_z_rad_s2",
)
#: Optional columns of a trajectory file with :data:`RATE_COLUMNS`: the angular
#: acceleration just before each row, where it jumps there
#: (:attr:`OrientationTrajectory.omega_dot_before`).
BEFORE_COLUMNS = (
    "omega_dot_before_x_rad_s2",
    "omega_dot_before_y_rad_s2",
    "omega_dot_before_z_rad_s2",
)


def load_csv(path: str | os.PathLike[str]) -> OrientationTrajectory:
    """Read a trajectory file: columns ``t_s, alpha_deg, beta_deg, gamma_deg``.

    The angles are the paper's XYZ moving-axes angles. If the file also has
    the columns of :data:`RATE_COLUMNS` (``omega_x_rad_s`` ... in the world
    frame [rad/s], ``omega_dot_x_rad_s2`` ... [rad/s^2], as ``pm-pin plan
    --out`` writes them), those are the rates, exactly; otherwise they come
    from finite differences (:func:`from_rotations`), with their estimated
    error in :attr:`OrientationTrajectory.rate_error`. A file with some of the
    rate columns but not all is refused. With the rates, the columns of
    :data:`BEFORE_COLUMNS` (the acceleration just before each row, where it
    jumps there) are read too.
    """
    p = Path(path)
    try:
        with p.open(newline="", encoding="utf-8") as fh:
            rows = list(csv.DictReader(fh))
    except FileNotFoundError:
        raise ValueError(f"{path}: trajectory file not found") from None
    except UnicodeDecodeError as exc:
        raise ValueError(f"{path}: not UTF-8 text (byte {exc.start}: {exc.reason})") from None
    except OSError as exc:
        raise ValueError(f"{path}: cannot read ({exc.strerror})") from None
    need = ("t_s", "alpha_deg", "beta_deg", "gamma_deg")
    if not rows or any(k not in rows[0] for k in need):
        raise ValueError(f"{p}: need a CSV header with columns {', '.join(need)}")
    have = [k for k in RATE_COLUMNS if k in rows[0]]
    if have and len(have) < len(RATE_COLUMNS):
        missing = ", ".join(k for k in RATE_COLUMNS if k not in have)
        raise ValueError(
            f"{p}: has rate columns {', '.join(have)} but not {missing}: give all six "
            "(exact rates) or none (rates by finite differences)"
        )
    before = [k for k in BEFORE_COLUMNS if k in rows[0]]
    if before and (len(before) < len(BEFORE_COLUMNS) or not have):
        raise ValueError(
            f"{p}: columns {', '.join(before)} need all of {', '.join(BEFORE_COLUMNS)} "
            f"and the rate columns {', '.join(RATE_COLUMNS)}"
        )
    columns = need + tuple(have) + tuple(before)
    try:
        data = np.array([[float(r[k]) for k in columns] for r in rows])
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{p}: not a number in the trajectory ({exc})") from None
    if not np.all(np.isfinite(data)):
        k = int(np.argwhere(~np.isfinite(data))[0][0])
        raise ValueError(f"{path}: NaN or infinity in the trajectory (data row {k + 1})")
    if len(data) < 3 or np.any(np.diff(data[:, 0]) <= 0):
        raise ValueError(f"{path}: need at least 3 rows with t_s increasing strictly")
    R = rotation_xyz(*np.radians(data[:, 1:4]).T)
    if have:
        jump = data[:, 10:13] if before else None
        return OrientationTrajectory(data[:, 0], R, data[:, 4:7], data[:, 7:10], p.stem, 0.0, jump)
    return from_rotations(data[:, 0], R, p.stem)


#: Estimated rate error above which sizing warns [-].
RATE_ERROR_WARN = 0.01
#: Estimated rate error above which sizing refuses, by default [-].
RATE_ERROR_MAX = 0.10


def check_rates(
    traj: OrientationTrajectory, max_error: float = RATE_ERROR_MAX, warn: float = RATE_ERROR_WARN
) -> None:
    """Refuse, or warn about, a trajectory whose rates are estimated with a notable error.

    Sizing and planning read the angular velocity and acceleration; where those
    were estimated from the samples (:attr:`OrientationTrajectory.rate_error`)
    the result depends on the sampling. Past ``max_error`` [-] this raises a
    ``ValueError`` saying how to fix it; past ``warn`` [-] it warns with a
    :class:`~pm_pin.errors.RateEstimateWarning`.
    """
    import warnings

    from pm_pin.errors import RateEstimateWarning

    limit = validate.number(max_error, "max_error", lo=0.0)
    err = traj.rate_error
    if err <= min(warn, limit):
        return
    how = (
        f"give the rates as columns {', '.join(RATE_COLUMNS)} (pm-pin plan --out writes them) "
        "or sample the motion more densely"
    )
    est = "cannot be estimated (fewer than 5 samples)" if math.isinf(err) else f"is ~{err:.1%}"
    what = (
        f"trajectory {traj.name!r}: the error of its angular velocity and acceleration, "
        f"estimated from {len(traj)} samples by finite differences (against every other "
        f"sample), {est}"
    )
    if err > limit:
        raise ValueError(f"{what}, over the {limit:.1%} allowed: {how}")
    warnings.warn(RateEstimateWarning(traj.name, err, f"{what}: {how}"), stacklevel=2)


def from_spec(
    spec: str,
    amplitude_deg: float = 10.0,
    duration_s: float = 1.0,
    samples: int = 101,
    profile: Profile = "linear",
) -> OrientationTrajectory:
    """A trajectory from a command-line word: ``paper-x``, ``paper-y``, ``paper-z``,
    ``paper-xyz`` (the paper's motions, see :func:`paper_motion`), or the path
    of a CSV file (see :func:`load_csv`; the other arguments are then unused).
    """
    if spec.startswith("paper-") and spec[len("paper-") :] in PAPER_MOTIONS:
        return paper_motion(spec[len("paper-") :], amplitude_deg, duration_s, samples, profile)
    names = ", ".join(f"paper-{m}" for m in PAPER_MOTIONS)
    if os.path.isfile(spec):
        return load_csv(spec)
    if os.path.exists(spec):
        raise ValueError(f"trajectory {spec!r} is a folder, not a CSV file")
    if spec.lower().endswith(".csv") or os.sep in spec or "/" in spec:
        raise ValueError(
            f"trajectory file {spec!r} not found; give an existing CSV file (columns t_s, "
            f"alpha_deg, beta_deg, gamma_deg) or one of {names}"
        )
    raise ValueError(
        f"unknown trajectory {spec!r}: use one of {names} or the path of a CSV file with "
        "columns t_s, alpha_deg, beta_deg, gamma_deg"
    )
