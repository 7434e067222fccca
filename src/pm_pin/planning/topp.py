"""Time-optimal timing of an orientation path under the drive's limits (TOPP-RA).

:func:`time_optimal` grids the path, checks that every pose can be run at all
(:mod:`pm_pin.planning.feasibility`), builds the limits as rows linear in
(u, x) = (s'', s'^2) per grid point (:mod:`pm_pin.planning.constraints`),
and hands them to the reachability-analysis solver of the ``toppra`` package
(Pham and Pham, "A new approach to time-optimal path parameterization based
on reachability analysis", IEEE T-RO 2018), with its seidel LP solver,
through the adapter every planner shares (:mod:`pm_pin.planning.toppra_adapter`).

Discretisation: each grid segment has a constant s''; the rows of both its end
points are imposed on it (x_k+1 = x_k + 2 ds u_k; toppra calls this the
interpolation scheme), so the timing meets every limit at every grid point
from either side. Between grid points the limits' own back-off (``guard``)
covers the variation of the coefficients.

The torque parabola of each grid point and axis is that of the speed band
just above its speed. A first, optimistic solve (the holding torque at every
speed, not kept) guesses the speeds; the first pass takes the bands up to
them; each later pass re-picks the bands above the previous solution's speeds
(by 10 %, then 3 and 1 %, each repeated while it helps), which tightens the
parabola where the plan runs, as long as the gaps between the parabolas and
the curve where torque binds could still be worth 0.01 % of the time. A pass
is kept only if it is faster; every pass meets the limits on its own.

The result gives, per grid point, which limit binds and on which slider: the
one whose demand is nearest its limit (computed with the drive's own models,
the pull-out curve itself and no back-off).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from pm_pin import validate
from pm_pin.drive.drive import Drive
from pm_pin.drive.limits import JointLimits
from pm_pin.errors import InfeasiblePath
from pm_pin.planning.constraints import (
    DEFAULT_GUARD,
    TORQUE,
    LimitSet,
    PathDynamics,
    PlanLimits,
    Rows,
    build_rows,
    path_dynamics,
    plan_limits,
    utilisation,
)
from pm_pin.planning.feasibility import (
    DEFAULT_MAX_CONDITION,
    _xyz_deg,
    check_poses,
    check_static,
)
from pm_pin.planning.path import OrientationPath, PathSamples
from pm_pin.planning.timing import TimedPath, from_grid
from pm_pin.planning.toppra_adapter import solve_grid
from pm_pin.trajectory import OrientationTrajectory

if TYPE_CHECKING:  # pragma: no cover
    from pm_pin.machine.engines import MechanismLike

FloatArray = NDArray[np.float64]

#: Margins above the previous pass's speeds at which later passes pick their bands: a pass
#: that is faster is repeated with the same margin, one that is not moves to the next.
PASS_MARGINS = (0.1, 0.03, 0.01)
#: Most solver passes per plan.
MAX_PASSES = 10


@dataclass(frozen=True)
class Plan:
    """A time-optimal timing of a path and what limits it.

    Attributes:
        timing: The timing (jerk-limited if asked; see ``optimal``).
        optimal: The time-optimal timing on the grid (piecewise constant s'').
        limits: The limits it honours.
        dynamics: Slider motion and force coefficients on the grid.
        x: s'^2 of the optimum at the grid points [1/s^2], (N,).
        u: s'' of the optimum on each segment [1/s^2], (N - 1,).
        utilisation: Per constraint name, demand / limit per grid point and
            slider (the larger of the two segments meeting there), (N, 3), with
            the drive's models and no back-off (the pull-out curve from its
            sampled table).
        binding: Per grid point, the constraint nearest its limit.
        binding_axis: Per grid point, its slider (1..3).
        controllable: Per grid point, the largest s' [1/s] from which the rest
            of the path can still be run within the limits (toppra's
            controllable sets), (N,).
        speed_caps: Per speed limit name, the largest s' [1/s] it allows per grid point.
        passes: Solver passes used.
    """

    timing: TimedPath
    optimal: TimedPath
    limits: PlanLimits
    dynamics: PathDynamics
    x: FloatArray
    u: FloatArray
    utilisation: dict[str, FloatArray]
    binding: tuple[str, ...]
    binding_axis: NDArray[np.intp]
    controllable: FloatArray
    speed_caps: dict[str, FloatArray]
    passes: int

    # ------------------------------------------------------------ the timing
    @property
    def path(self) -> OrientationPath:
        """The orientation path."""
        return self.timing.path

    @property
    def duration(self) -> float:
        """Duration of the timing [s]."""
        return self.timing.duration

    @property
    def t(self) -> FloatArray:
        """Times of the timing's knots [s] (the grid points unless jerk-limited)."""
        return self.timing.t

    @property
    def s(self) -> FloatArray:
        """Path parameter at the knots [-]."""
        return self.timing.s

    @property
    def s_dot(self) -> FloatArray:
        """s' at the knots [1/s]."""
        return self.timing.s_dot

    @property
    def s_ddot(self) -> FloatArray:
        """s'' just after each knot [1/s^2]."""
        return self.timing.s_ddot

    def _knot_motion(self) -> tuple[Any, FloatArray, FloatArray]:
        ps = self.path.evaluate(self.s)
        return ps, self.s_dot, self.s_ddot

    @property
    def R(self) -> FloatArray:
        """Orientations at the knots, (K, 3, 3)."""
        return self._knot_motion()[0].R

    @property
    def omega(self) -> FloatArray:
        """Angular velocity at the knots, world frame [rad/s], (K, 3)."""
        ps, sd, _ = self._knot_motion()
        return ps.omega(sd)

    @property
    def omega_dot(self) -> FloatArray:
        """Angular acceleration just after each knot, world frame [rad/s^2], (K, 3)."""
        ps, sd, sdd = self._knot_motion()
        return ps.omega_dot(sd, sdd)

    def trajectory(self, samples: int = 401) -> OrientationTrajectory:
        """The timed motion at ``samples`` evenly spaced times (for sizing, simulation)."""
        return self.timing.trajectory(samples)

    # ------------------------------------------------------------ the grid
    @property
    def grid(self) -> FloatArray:
        """Path parameter of the grid points [-], (N,)."""
        return self.dynamics.samples.s

    @property
    def grid_t(self) -> FloatArray:
        """Times of the grid points in the time-optimal timing [s], (N,)."""
        return self.optimal.t

    @property
    def travel(self) -> FloatArray:
        """Slider travels at the grid points [m], (N, 3)."""
        return self.dynamics.travel

    @property
    def travel_rate(self) -> FloatArray:
        """Slider rates at the grid points in the time-optimal timing [m/s], (N, 3)."""
        return self.dynamics.velocity(self.x)

    def binding_counts(self) -> dict[str, int]:
        """How many grid points each (constraint, slider) binds, e.g. ``{"step rate 3": 180}``."""
        out: dict[str, int] = {}
        for name, axis in zip(self.binding, self.binding_axis, strict=True):
            key = f"{name} {axis}"
            out[key] = out.get(key, 0) + 1
        return dict(sorted(out.items(), key=lambda kv: -kv[1]))

    def summary(self) -> dict[str, Any]:
        """The plan's numbers, units in the keys (for ``pm-pin plan --json``)."""
        peak = {k: float(np.max(v)) for k, v in self.utilisation.items()}
        return {
            "path": self.path.name,
            "duration_s": self.duration,
            "time_optimal_duration_s": self.optimal.duration,
            "grid_points": len(self.grid),
            "solver_passes": self.passes,
            "limits": self.limits.to_dict(),
            "peak_utilisation": peak,
            "binding_grid_points": self.binding_counts(),
            "peak_slider_speed_mm_s": (np.max(np.abs(self.travel_rate), axis=0) * 1e3).tolist(),
            "slider_travel_mm": ((self.travel[-1] - self.travel[0]) * 1e3).tolist(),
        }


def _solve_rows(
    pd: PathDynamics, lim: PlanLimits, s: FloatArray, **kw: Any
) -> tuple[FloatArray | None, FloatArray, Rows]:
    """Build the rows and solve; if the timing stops inside the path, rebuild with rest rows there.

    The rows assume s' > 0 at every grid point but the two ends (where the
    screw model's branch differs at rest); a solution that stops at an inner
    point is solved again with that point's rest rows, until none is new.
    """
    rest = np.zeros(len(s), dtype=bool)
    rest[[0, -1]] = True
    while True:
        rows = _ensure_rest_feasible(pd, lim, build_rows(pd, lim, at_rest=rest, **kw), rest)
        x, upper = solve_grid(rows, s)
        if x is None:
            return None, upper, rows
        stops = (x <= 1e-12 * max(float(np.max(x)), 1e-300)) & ~rest
        if not np.any(stops):
            return x, upper, rows
        rest |= stops


def _duration(s: FloatArray, x: FloatArray) -> float:
    sd = np.sqrt(x)
    speed = sd[:-1] + sd[1:]
    if np.any(speed <= 0.0):
        return math.inf
    return float(np.sum(2.0 * np.diff(s) / speed))


def _no_speed(pd: PathDynamics, rows: Rows, upper: FloatArray) -> InfeasiblePath:
    bad = ~np.isfinite(upper)
    n = int(np.flatnonzero(bad).max()) if np.any(bad) else 0
    vals = np.where(rows.active[n], rows.c[n], -np.inf)
    m = int(np.argmax(vals))
    return InfeasiblePath(
        float(pd.samples.s[n]),
        _xyz_deg(pd.samples.R[n]),
        "no_feasible_speed",
        int(rows.axis[m]),
        f"the limits leave no speed from which the rest of the path can be run (tightest at "
        f"rest: {rows.kind[m]} of slider {rows.axis[m]}, at {vals[m] + 1:.0%} of its limit)",
    )


def _ensure_rest_feasible(
    pd: PathDynamics, lim: PlanLimits, rows: Rows, at_rest: NDArray[np.bool_] | None = None
) -> Rows:
    """Lower the torque bands where their parabola would forbid even rest (cannot loop forever)."""
    speed = lim.bands.speed[rows.band]
    for _ in range(60):
        bad = np.any(rows.active & (rows.c > 0.0), axis=1)
        if not np.any(bad):
            return rows
        speed = np.where(bad[:, None], speed * 0.5, speed)
        speed = np.where(speed < lim.bands.speed[1], 0.0, speed)
        rows = build_rows(pd, lim, speed_hi=speed, at_rest=at_rest)
    return rows  # pragma: no cover - band 0 is the holding torque, which check_static passed


def _checked_poses(
    mech: MechanismLike, path: OrientationPath, lim: PlanLimits, grid: int, max_condition: float
) -> tuple[FloatArray, PathSamples]:
    """The grid s [-] of ``grid`` points on ``path`` and its poses, checked
    (:func:`~pm_pin.planning.feasibility.check_poses`, condition numbers up to
    ``max_condition``): the arguments' checks of :func:`time_optimal` and
    :func:`~pm_pin.planning.paper_plan.plan_paper`."""
    from pm_pin.machine.engines import as_paper_engine

    as_paper_engine(mech, "the paper's planner")  # before any work: a chain cannot run it
    n = validate.integer(grid, "grid", lo=10, hi=100_000)
    kappa = validate.positive(max_condition, "max_condition")
    if not isinstance(path, OrientationPath):
        raise TypeError(f"path must be an OrientationPath, got {type(path).__name__}")
    s = np.linspace(0.0, 1.0, n)
    samples = path.evaluate(s)
    check_poses(mech, samples, lim, kappa)
    return s, samples


def time_optimal(
    mech: MechanismLike,
    path: OrientationPath,
    drive: Drive | None = None,
    *,
    limits: LimitSet = "all",
    grid: int = 400,
    joints: JointLimits | None = None,
    guard: float = DEFAULT_GUARD,
    max_condition: float = DEFAULT_MAX_CONDITION,
    max_jerk: float | None = None,
) -> Plan:
    """The fastest timing of ``path`` from rest to rest within the limits of ``drive``.

    Args:
        mech: The paper's Mechanism or an engine (:func:`~pm_pin.machine.engines.as_engine`).
        path: The orientation path (:mod:`pm_pin.planning.path`).
        drive: Motor, screw, driver and step generator of every axis (default
            :class:`~pm_pin.drive.Drive`), the same object ``size`` uses.
        limits: ``"all"`` (default: the drive and the joint speed and
            acceleration limits that ``pm-pin export linuxcnc`` writes, so the
            plan runs on the exported machine) or ``"drive"`` (motor, screw
            and step generator only).
        grid: Grid points along the path (>= 10).
        joints: Joint limits for ``"all"`` (default
            :func:`pm_pin.drive.limits.joint_limits` of ``drive``).
        guard: Relative back-off of every limit [-] (0.2 %).
        max_condition: Largest type I / type II condition number allowed on the path.
        max_jerk: If given, a slider jerk limit [m/s^3]: the time-optimal
            timing is then smoothed (:func:`pm_pin.planning.jerk.limit_jerk`).

    Returns:
        The :class:`Plan`.

    Raises:
        InfeasiblePath: A pose no timing can run (outside the workspace, off the
            joint limits, singular) or a force a motor cannot give even at rest,
            with where on the path and why.
    """
    lim = plan_limits(drive, limits, joints, guard)
    s, samples = _checked_poses(mech, path, lim, grid, max_condition)
    n = len(s)
    pd = path_dynamics(mech, samples)
    everywhere = np.ones(n, dtype=bool)  # at rest, every direction's rows apply
    check_static(pd, lim, build_rows(pd, lim, speed_hi=np.zeros((n, 3)), at_rest=everywhere))

    # first guess of the speeds: the holding torque at every speed (too optimistic, not kept)
    cw = 2.0 * math.pi * np.abs(pd.d1) / lim.drive.screw.lead
    guess, _ = solve_grid(build_rows(pd, lim, outer=True), s)
    speed0 = None if guess is None else cw * np.sqrt(guess)[:, None]
    x, upper, rows = _solve_rows(pd, lim, s, speed_hi=speed0)
    if x is None and speed0 is not None:
        x, upper, rows = _solve_rows(pd, lim, s)
    if x is None:
        raise _no_speed(pd, rows, upper)
    best = (_duration(s, x), x, upper, rows)
    passes = 1
    margins = list(PASS_MARGINS)
    while margins and passes < MAX_PASSES and _may_gain(pd, lim, best[3], s, best[1]):
        speed = cw * np.sqrt(best[1])[:, None] * (1.0 + margins[0])
        xk, upk, rows_k = _solve_rows(pd, lim, s, speed_hi=speed, x_tangent=best[1])
        passes += 1
        dk = math.inf if xk is None else _duration(s, xk)
        if dk < best[0] * (1.0 - 1e-5):
            best = (dk, xk, upk, rows_k)  # faster: the same margin again
        else:
            margins.pop(0)  # no better: a tighter margin
    _, x, upper, rows = best
    return _plan_on_grid(mech, path, pd, lim, s, x, upper, passes, max_jerk)


def _plan_on_grid(
    mech: MechanismLike,
    path: OrientationPath,
    pd: PathDynamics,
    lim: PlanLimits,
    s: FloatArray,
    x: FloatArray,
    upper: FloatArray,
    passes: int,
    max_jerk: float | None,
) -> Plan:
    """The :class:`Plan` of the timing ``x`` = s'^2 [1/s^2] on the grid ``s`` [-] of
    ``path``: its timed path, utilisation and binding limit per grid point, speed caps,
    the controllable bound from ``upper`` (its x's upper end) and, with ``max_jerk``
    [m/s^3], the jerk-limited timing. Shared by :func:`time_optimal` and the machine
    path's adapter (:mod:`pm_pin.planning.paper_plan`)."""
    optimal = from_grid(path, s, x)
    u = optimal.s_ddot[:-1]
    util = _grid_utilisation(pd, lim, u, x)
    stacked = np.stack(list(util.values()))  # (kinds, N, 3)
    flat = stacked.transpose(1, 0, 2).reshape(len(s), -1)
    which = np.argmax(flat, axis=1)
    names = list(util)
    binding = tuple(names[k // 3] for k in which)
    axis = (which % 3 + 1).astype(np.intp)
    caps = _speed_caps(pd, lim)
    timing = optimal
    if max_jerk is not None:
        from pm_pin.planning.jerk import limit_jerk

        timing = limit_jerk(mech, optimal, lim, max_jerk)
    return Plan(
        timing=timing,
        optimal=optimal,
        limits=lim,
        dynamics=pd,
        x=x,
        u=u,
        utilisation=util,
        binding=binding,
        binding_axis=axis,
        controllable=np.sqrt(np.maximum(np.nan_to_num(upper, nan=0.0), 0.0)),
        speed_caps=caps,
        passes=passes,
    )


def _may_gain(
    pd: PathDynamics,
    lim: PlanLimits,
    rows: Rows,
    s: FloatArray,
    x: FloatArray,
    within: float = 0.02,
    worth: float = 1e-4,
) -> bool:
    """Whether re-picking the torque bands could shorten the plan by ``worth`` of it or more.

    Only where a torque row binds (within ``within`` of its limit) does its parabola
    limit the plan, and by at most its gap to the pull-out curve at that speed; the
    time spent there, times half that gap (a ramp's time goes as 1 / sqrt(acceleration)),
    bounds the gain.
    """
    u = np.diff(x) / (2.0 * np.diff(s))
    torque = np.array([k == TORQUE for k in rows.kind])
    hit = np.zeros(rows.a.shape, dtype=bool)
    for uu in (np.concatenate([u, u[-1:]]), np.concatenate([u[:1], u])):
        hit |= (rows.values(uu, x) > -within) & rows.active & torque[None, :]
    if not np.any(hit):
        return False  # the parabolas do not limit this plan: re-picking them cannot help
    speed = 2.0 * np.pi * np.abs(pd.d1) / lim.drive.screw.lead * np.sqrt(x)[:, None]
    curve = np.interp(speed, lim.bands.speed, lim.bands.pullout)
    line = lim.bands.t0[rows.band] - lim.bands.k[rows.band] * speed**2
    gap = np.clip((curve - line) / np.maximum(curve, 1e-300), 0.0, 1.0)  # (N, 3)
    axis_hit = np.zeros((len(s), 3), dtype=bool)
    for i in range(3):
        axis_hit[:, i] = np.any(hit[:, rows.axis == i + 1], axis=1)
    sd = np.sqrt(x)
    with np.errstate(divide="ignore"):
        dt = np.where(sd[:-1] + sd[1:] > 0, 2.0 * np.diff(s) / (sd[:-1] + sd[1:]), 0.0)
    near = np.concatenate([dt[:1], (dt[1:] + dt[:-1]) / 2, dt[-1:]])  # time around each point
    gain = 0.5 * float(np.sum(near * np.max(np.where(axis_hit, gap, 0.0), axis=1)))
    return gain >= worth * float(np.sum(dt))


def _grid_utilisation(
    pd: PathDynamics, lim: PlanLimits, u: FloatArray, x: FloatArray
) -> dict[str, FloatArray]:
    # the pull-out curve from its band table (sampled at 801 speeds, interpolated: within a
    # sample's drop of the curve), which is far cheaper than evaluating it afresh
    speed = np.abs(lim.drive.motor_speed(pd.velocity(x)))
    avail = np.interp(speed, lim.bands.speed, lim.bands.pullout)
    before = utilisation(pd, lim, np.concatenate([u[:1], u]), x, avail)
    after = utilisation(pd, lim, np.concatenate([u, u[-1:]]), x, avail)
    return {k: np.maximum(before[k], after[k]) for k in before}


def _speed_caps(pd: PathDynamics, lim: PlanLimits) -> dict[str, FloatArray]:
    from pm_pin.planning.constraints import JOINT_SPEED, STEP_RATE

    ad1 = np.max(np.abs(pd.d1), axis=1)
    drv = lim.drive
    with np.errstate(divide="ignore"):
        caps = {STEP_RATE: drv.stepgen.max_step_rate / drv.steps_per_m / ad1}
        if lim.joints is not None:
            caps[JOINT_SPEED] = lim.joints.max_velocity / ad1
    return caps
