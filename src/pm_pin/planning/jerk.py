"""A jerk limit by post-smoothing: a moving average of the time-optimal timing, then a slow-down.

The time-optimal timing has a constant s'' on each grid segment, so its
jerk is unbounded where s'' jumps (at the start and end of every ramp). A
stepper feels such a jump as a torque step, and its rotor, a lightly damped
spring at the motor's natural frequency, overshoots. Smoothing (a finite
impulse response filter, as in Biagiotti and Melchiorri's *Trajectory Planning
for Automatic Machines and Robots*, ch. 4):

    s_f(t) = (1 / tau) integral from t - tau to t of s(t') dt'

(s = 0 before the start, 1 after the end) gives s_f''' = (s''(t) - s''(t - tau)) / tau,
bounded, and takes tau longer. It is exact here: s_f is piecewise cubic with
knots at the original knots and at the knots + tau.

The average can break a limit the optimum met (a speed reached a little
later on the path), so the smoothed timing is checked against the same rows
as the optimum (:func:`pm_pin.planning.constraints.build_rows`) at dense
samples, and slowed down uniformly by the least factor lambda that meets
them and the jerk limit (under t -> lambda t, s'' and s'^2 scale by
1 / lambda^2, jerk by 1 / lambda^3; each row a u + b x + c <= 0 with c < 0 then
holds for lambda^2 >= (a u + b x) / (-c)). The window tau is chosen to make
lambda (T + tau) shortest: the best of a geometric set, refined by a golden
section search between its neighbours.

Slider jerk: d3s/dt3 = d1 s''' + 3 d2 s' s'' + d3 s'^3 (d_k = d^k s_i / ds^k).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pm_pin import validate
from pm_pin.planning.constraints import (
    PathDynamics,
    PlanLimits,
    Rows,
    build_rows,
    path_dynamics,
)
from pm_pin.planning.path import PathSamples
from pm_pin.planning.timing import TimedPath

if TYPE_CHECKING:  # pragma: no cover
    from pm_pin.machine.engines import MechanismLike

FloatArray = NDArray[np.float64]

#: Samples per candidate timing where the limits and the jerk are checked.
CHECK_SAMPLES = 2000
#: Golden-section steps refining the window around the best of the geometric set.
REFINE_STEPS = 8


def moving_average(timing: TimedPath, tau: float) -> TimedPath:
    """The timing averaged over a window of ``tau`` [s] (see the module docstring)."""
    w = validate.positive(tau, "tau", "s")
    t, T = timing.t, timing.duration
    # integral of s over each segment (s'' constant, no jerk on a grid timing)
    dt = np.diff(t)
    seg = (
        timing.s[:-1] * dt
        + timing.s_dot[:-1] * dt**2 / 2
        + timing.s_ddot[:-1] * dt**3 / 6
        + timing.s_dddot * dt**4 / 24
    )
    P_knots = np.concatenate([[0.0], np.cumsum(seg)])

    def integral(tt: FloatArray) -> FloatArray:
        """P(t) = integral from 0 to t of s (0 before the start; s = 1 after the end)."""
        inside = np.clip(tt, 0.0, T)
        k = np.clip(np.searchsorted(t, inside, side="right") - 1, 0, len(t) - 2)
        h = inside - t[k]
        part = (
            timing.s[k] * h
            + timing.s_dot[k] * h**2 / 2
            + timing.s_ddot[k] * h**3 / 6
            + timing.s_dddot[k] * h**4 / 24
        )
        return P_knots[k] + part + np.maximum(tt - T, 0.0)

    knots = np.unique(np.concatenate([t, t + w]))
    knots = knots[knots <= T + w]
    s0, sd0, _ = timing.state(knots)
    s1, sd1, _ = timing.state(knots - w)
    sf = (integral(knots) - integral(knots - w)) / w
    sdf = (s0 - s1) / w
    mid = (knots[:-1] + knots[1:]) / 2
    _, _, a_now = timing.state(mid)
    _, _, a_then = timing.state(mid - w)
    jf = (a_now - a_then) / w
    # s'' at a knot from the right: the value at the knot plus nothing (s_f'' is continuous)
    sddf = (sd0 - sd1) / w
    sf[-1], sdf[-1] = 1.0, 0.0
    return TimedPath(timing.path, knots, np.clip(sf, 0.0, 1.0), sdf, sddf, jf)


def _dense_dynamics(mech: MechanismLike, timing: TimedPath, n: int) -> PathDynamics:
    s = np.linspace(0.0, 1.0, n)
    return path_dynamics(mech, timing.path.evaluate(s))


def _at(pd: PathDynamics, s: FloatArray) -> tuple[PathDynamics, FloatArray]:
    """The coefficients interpolated at ``s`` (linear in s), and d3 = d(d2)/ds."""
    grid = pd.samples.s

    def lerp(arr: FloatArray) -> FloatArray:
        return np.stack([np.interp(s, grid, arr[:, i]) for i in range(arr.shape[1])], axis=1)

    d3 = np.gradient(pd.d2, grid, axis=0)
    nan_R = np.full((len(s), 3, 3), np.nan)  # orientations are not needed by the rows
    samples = PathSamples(s, nan_R, lerp(pd.samples.w), lerp(pd.samples.w_s))
    out = PathDynamics(
        samples,
        lerp(pd.travel),
        lerp(pd.d1),
        lerp(pd.d2),
        lerp(pd.force_u),
        lerp(pd.force_x),
        lerp(pd.force_0),
    )
    return out, lerp(d3)


def axis_jerk(
    d1: FloatArray,
    d2: FloatArray,
    d3: FloatArray,
    s_dot: FloatArray,
    s_ddot: FloatArray,
    s_dddot: FloatArray,
) -> FloatArray:
    """Jerk of each axis q_i(s(t)) [m/s^3 or rad/s^3], (N, na): d1 s''' + 3 d2 s' s'' + d3 s'^3.

    ``d1, d2, d3`` are d^k q_i / ds^k at the samples, (N, na); ``s_dot`` [1/s],
    ``s_ddot`` [1/s^2], ``s_dddot`` [1/s^3] the timing there, (N,).
    """
    return d1 * s_dddot[:, None] + 3 * d2 * (s_dot * s_ddot)[:, None] + d3 * (s_dot**3)[:, None]


def rows_factor(rows: Rows, s_dot: FloatArray, s_ddot: FloatArray) -> float:
    """The least uniform slow-down lambda >= 1 [-] after which every row and cap holds.

    Rows a u + b x + c <= 0 (c < 0) hold for lambda^2 >= (a u + b x) / (-c), the x
    caps for lambda^2 >= x / x_cap; inf if a row fails at rest (c >= 0).
    """
    x = s_dot**2
    u = s_ddot
    if np.any(rows.active & (rows.c >= 0.0)):
        return math.inf
    lam2 = 1.0
    moving = rows.a * u[:, None] + rows.b * x[:, None]
    need = np.where(rows.active, moving / -rows.c, 0.0)
    lam2 = max(lam2, float(np.max(need)))
    with np.errstate(divide="ignore", invalid="ignore"):
        lam2 = max(lam2, float(np.nanmax(np.where(rows.x_cap > 0, x / rows.x_cap, 0.0))))
    return math.sqrt(lam2)


def jerk_factor(jerk: FloatArray, max_jerk: ArrayLike) -> float:
    """The slow-down lambda [-] that brings every axis's |jerk| (N, na) to its limit:
    jerk scales by 1 / lambda^3, so lambda = max_i (max |jerk_i| / max_jerk_i)^(1/3).

    ``max_jerk``: one limit for every axis or one per axis, in the jerk's units.
    """
    peak = np.max(np.abs(jerk), axis=0) / np.asarray(max_jerk, dtype=float)
    return float(np.max(peak)) ** (1.0 / 3.0)


def slow_down_factor(
    pd: PathDynamics,
    d3: FloatArray,
    lim: PlanLimits,
    s_dot: FloatArray,
    s_ddot: FloatArray,
    s_dddot: FloatArray,
    max_jerk: float,
) -> float:
    """The least uniform slow-down lambda >= 1 that meets every limit and the jerk limit."""
    x = s_dot**2
    speed = 2.0 * math.pi * np.abs(pd.d1) / lim.drive.screw.lead * s_dot[:, None]
    rows = build_rows(pd, lim, speed_hi=speed * 1.01 + 1e-9, x_tangent=np.maximum(x, 1e-12))
    lam = rows_factor(rows, s_dot, s_ddot)
    if not math.isfinite(lam):
        return math.inf
    lam_j = jerk_factor(axis_jerk(pd.d1, pd.d2, d3, s_dot, s_ddot, s_dddot), max_jerk)
    return max(lam, lam_j, 1.0)


#: What a jerk-limited search asks of a candidate: the slow-down lambda [-] it needs, from
#: s [-], s' [1/s], s'' [1/s^2] and s''' [1/s^3] at CHECK_SAMPLES interior times.
Factor = Callable[[FloatArray, FloatArray, FloatArray, FloatArray], float]


def smooth_and_slow(timing: TimedPath, factor: Factor, windows: int = 16) -> TimedPath:
    """The shortest :func:`moving_average` of ``timing``, slowed down by ``factor``'s lambda.

    The window search of the module docstring, for any mechanism: ``factor``
    holds its limits (rows, caps and jerk, e.g. :func:`slow_down_factor`).

    Args:
        timing: A grid timing (constant s'' per segment), e.g. a plan's optimum.
        factor: The slow-down a smoothed candidate needs (see :data:`Factor`).
        windows: Window lengths tried first, from T / 1000 to T / 2 (geometric).

    Raises:
        ValueError: no window gives a finite slow-down.
    """
    T = timing.duration

    def candidate(tau: float) -> tuple[float, TimedPath]:
        sm = moving_average(timing, tau)
        tt = np.linspace(0.0, sm.duration, CHECK_SAMPLES)[1:-1]
        s, sd, sdd = sm.state(tt)
        k = np.clip(np.searchsorted(sm.t, tt, side="right") - 1, 0, len(sm.t) - 2)
        lam = factor(s, sd, sdd, sm.s_dddot[k])
        return lam * sm.duration, sm.scaled(lam) if math.isfinite(lam) else sm

    taus = np.geomspace(T / 1000.0, T / 2.0, validate.integer(windows, "windows", lo=2))
    results = [candidate(float(tau)) for tau in taus]
    k = int(np.argmin([r[0] for r in results]))
    best = results[k]
    # refine between the neighbouring windows (golden section on the total time)
    lo, hi = float(taus[max(k - 1, 0)]), float(taus[min(k + 1, len(taus) - 1)])
    g = (math.sqrt(5.0) - 1.0) / 2.0
    a, b = hi - g * (hi - lo), lo + g * (hi - lo)
    fa, fb = candidate(a), candidate(b)
    for _ in range(REFINE_STEPS):
        if fa[0] < fb[0]:
            hi, b, fb = b, a, fa
            a = hi - g * (hi - lo)
            fa = candidate(a)
        else:
            lo, a, fa = a, b, fb
            b = lo + g * (hi - lo)
            fb = candidate(b)
    for r in (fa, fb):
        if r[0] < best[0]:
            best = r
    if not math.isfinite(best[0]):
        raise ValueError("no smoothed timing meets the limits")
    return best[1]


def limit_jerk(
    mech: MechanismLike,
    timing: TimedPath,
    lim: PlanLimits,
    max_jerk: float,
    windows: int = 16,
) -> TimedPath:
    """The shortest smoothed and slowed-down ``timing`` with every slider's |jerk| <= ``max_jerk``.

    Args:
        mech: The paper's Mechanism or an engine (:func:`~pm_pin.machine.engines.as_engine`).
        timing: A grid timing (constant s'' per segment), e.g. a plan's optimum.
        lim: The limits it met.
        max_jerk: Slider jerk limit [m/s^3].
        windows: Window lengths tried first, from T / 1000 to T / 2 (geometric).
    """
    j = validate.positive(max_jerk, "max_jerk", "m/s^3")
    pd = _dense_dynamics(mech, timing, 1001)

    def factor(s: FloatArray, sd: FloatArray, sdd: FloatArray, sddd: FloatArray) -> float:
        pdd, d3 = _at(pd, s)
        return slow_down_factor(pdd, d3, lim, sd, sdd, sddd, j)

    return smooth_and_slow(timing, factor, windows)
