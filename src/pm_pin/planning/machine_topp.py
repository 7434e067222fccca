"""Time-optimal timing of a tool-frame path of any machine under every actuator's limits.

:func:`plan_machine` grids the path (:class:`~pm_pin.machine.moves.TaskPath`),
checks each pose (reached, within the actuator limits, away from type I and
type II singularities, no sign change of det G_p), takes the actuators' motion
and effort coefficients from the engine (:func:`pm_pin.machine.protocol.path_efforts`),
asks each limit (:mod:`pm_pin.planning.limits`) for its rows and caps, and
solves with TOPP-RA (:mod:`pm_pin.planning.toppra_adapter`). The passes are
those of :func:`pm_pin.planning.topp.time_optimal`: an outer solve (holding
torque at every speed) guesses the speeds, then each pass picks every torque
parabola just above the previous solution's speeds (+10, 3, 1 %, a pass kept
only if faster), rebuilding with rest rows where a solution stops inside.

With ``max_jerk`` the optimum is then smoothed and slowed down as the paper's
plans are (:func:`pm_pin.planning.jerk.smooth_and_slow`: the same moving
average, window search and jerk formula): each candidate timing is checked
against the same limits' rows at dense samples, with each actuator's jerk
d1 s''' + 3 d2 s' s'' + d3 s'^3 (:func:`pm_pin.planning.jerk.axis_jerk`) within
its limit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from numpy.typing import ArrayLike

from pm_pin import validate
from pm_pin.drive.axis_sizing import DEFAULT_SAFETY_FACTOR
from pm_pin.drive.stepgen import StepGenerator
from pm_pin.machine.engines import ChainEngine
from pm_pin.machine.protocol import InfeasibleMotion, path_efforts
from pm_pin.planning.constraints import DEFAULT_GUARD, Rows
from pm_pin.planning.jerk import axis_jerk, jerk_factor, rows_factor, smooth_and_slow
from pm_pin.planning.limits import (
    Acceleration,
    AxisPath,
    JointSpeed,
    Limit,
    LimitContext,
    RailFrictionTorque,
    Relinearisation,
    StepRate,
    Torque,
)
from pm_pin.planning.limits.base import FloatArray
from pm_pin.planning.timing import TimedPath, from_grid
from pm_pin.planning.topp import PASS_MARGINS
from pm_pin.planning.toppra_adapter import solve_grid

if TYPE_CHECKING:  # pragma: no cover
    from pm_pin.machine.model import Machine
    from pm_pin.machine.moves import TaskPath, TaskTrajectory

#: Largest type I / type II condition number a planned pose may reach ([G; J] mixes m and rad).
DEFAULT_MACHINE_MAX_CONDITION = 1e4
#: Path samples of the actuator coefficients a jerk-limited timing is checked on.
JERK_DENSE_SAMPLES = 1001


def machine_limits(
    machine: Machine,
    limits: Literal["all", "drive"] = "all",
    stepgen: StepGenerator | None = None,
    safety_factor: float = DEFAULT_SAFETY_FACTOR,
    rail_viscous: float = 0.0,
    rail_coulomb: float = 0.0,
) -> list[Limit]:
    """The limits of ``machine``: torque, step rate (and step generator acceleration),
    and with ``"all"`` the machine file's joint speed and acceleration. With rail
    friction (``rail_viscous`` [N s/m], ``rail_coulomb`` [N], the paper's sliders) the
    torque limit is :class:`~pm_pin.planning.limits.RailFrictionTorque`."""
    validate.choice(limits, "limits", ("all", "drive"))
    gen = StepGenerator() if stepgen is None else stepgen
    drives = tuple(a.drive for a in machine.actuators)
    torque: Torque = (
        RailFrictionTorque(drives, safety_factor, gen.max_step_rate, rail_viscous, rail_coulomb)
        if rail_viscous or rail_coulomb
        else Torque(drives, safety_factor, gen.max_step_rate)
    )
    out: list[Limit] = [torque, StepRate(gen)]
    if gen.maxaccel > 0:
        out.append(Acceleration(gen.maxaccel, "step generator acceleration"))
    if limits == "all":
        out += [
            JointSpeed(machine.limits.max_velocity),
            Acceleration(machine.limits.max_acceleration, "joint acceleration"),
        ]
    return out


def build(path: AxisPath, limits: list[Limit], guard: float, state: Relinearisation) -> Rows:
    """Every limit's rows and the tightest x cap per grid point, as :class:`Rows`."""
    n, na = path.d1.shape
    caps: dict[str, FloatArray] = {}
    for lim in limits:
        cap = lim.speed_cap(path, guard)
        if cap is not None:
            caps[lim.name] = cap
    x_speed = np.min(np.stack(list(caps.values())), axis=0) if caps else np.full((n, na), 1e12)
    ctx = LimitContext(path, guard, x_speed, state)
    blocks = []
    for lim in limits:
        rows, cap = lim.rows(ctx)
        blocks += rows
        if cap is not None:
            caps[lim.name] = cap
    names = list(caps)
    flat = np.stack([caps[k] for k in names]).transpose(1, 0, 2).reshape(n, -1)
    which = np.argmin(flat, axis=1)
    torque = next((lim for lim in limits if isinstance(lim, Torque)), None)
    band = np.zeros((n, na), dtype=np.intp) if torque is None else torque.band_index(ctx)
    return Rows(
        a=np.stack([b.a for b in blocks], axis=1),
        b=np.stack([b.b for b in blocks], axis=1),
        c=np.stack([b.c for b in blocks], axis=1),
        active=np.stack([b.active for b in blocks], axis=1),
        kind=tuple(b.kind for b in blocks),
        axis=np.array([b.axis for b in blocks], dtype=np.intp),
        x_cap=np.minimum(flat[np.arange(n), which], 1e12),
        cap_kind=tuple(names[k // na] for k in which),
        cap_axis=(which % na + 1).astype(np.intp),
        band=band,
    )


@dataclass(frozen=True)
class MachinePlan:
    """A time-optimal timing of a machine path, jerk-limited if asked.

    Attributes:
        machine: Its name; path: the path; axes: the actuators along it.
        s, x: Grid [-] and s'^2 there [1/s^2]; t: grid times [s] (of the optimum).
        binding, binding_axis: Per grid point, the limit nearest its bound and its
            axis (of the optimum).
        utilisation: Per limit, demand / limit per grid point and axis (true
            models, of the optimum).
        passes: Solver passes.
        timing: The jerk-limited timing (the optimum smoothed) when planned with
            a jerk limit, else None; :meth:`state` and :attr:`duration` are then its.
        max_jerk: That limit per actuator [m/s^3] or [rad/s^3], else None.
    """

    machine: str
    path: TaskPath
    axes: AxisPath
    s: FloatArray
    x: FloatArray
    t: FloatArray
    binding: tuple[str, ...]
    binding_axis: FloatArray
    utilisation: dict[str, FloatArray]
    passes: int
    timing: TimedPath | None = None
    max_jerk: FloatArray | None = None

    @property
    def duration(self) -> float:
        """Planned time [s]."""
        return self.timing.duration if self.timing is not None else float(self.t[-1])

    @property
    def optimal_duration(self) -> float:
        """Time of the time-optimal timing [s] (before any jerk limit)."""
        return float(self.t[-1])

    def state(self, t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """s [-], s' [1/s], s'' [1/s^2] at times ``t`` [s] (s'' constant on each grid
        segment of the optimum, piecewise linear in time on a jerk-limited timing)."""
        tt = np.clip(np.asarray(t, dtype=float), 0.0, self.duration)
        if self.timing is not None:
            return self.timing.state(tt)
        k = np.clip(np.searchsorted(self.t, tt, side="right") - 1, 0, len(self.t) - 2)
        u = np.diff(self.x) / (2.0 * np.diff(self.s))
        h = tt - self.t[k]
        sd0 = np.sqrt(self.x[k])
        return self.s[k] + sd0 * h + u[k] * h**2 / 2, sd0 + u[k] * h, u[k]

    def trajectory(self, samples: int = 2001) -> TaskTrajectory:
        """The timed motion at evenly spaced times (for sizing it again)."""
        from pm_pin.machine.moves import TaskTrajectory

        t = np.linspace(0.0, self.duration, validate.integer(samples, "samples", lo=3))
        s, sd, sdd = self.state(t)
        poses = self.path.evaluate(np.clip(s, 0.0, 1.0)).motion(sd, sdd)
        return TaskTrajectory(t, poses, f"{self.path.name} (planned)")

    def summary(self) -> dict[str, Any]:
        """The plan's numbers, units in the keys."""
        counts: dict[str, int] = {}
        for k, a in zip(self.binding, self.binding_axis, strict=True):
            counts[f"{k} {int(a)}"] = counts.get(f"{k} {int(a)}", 0) + 1
        out: dict[str, Any] = {
            "machine": self.machine,
            "path": self.path.name,
            "duration_s": self.duration,
            "grid_points": len(self.s),
            "solver_passes": self.passes,
            "peak_utilisation": {k: float(np.max(v)) for k, v in self.utilisation.items()},
            "binding_grid_points": dict(sorted(counts.items(), key=lambda kv: -kv[1])),
        }
        if self.max_jerk is not None:
            out["optimal_duration_s"] = self.optimal_duration
            out["max_jerk_si"] = [float(j) for j in self.max_jerk]
        return out


def _check_poses(eng: ChainEngine, path: TaskPath, s: FloatArray, max_condition: float) -> Any:
    pp = path.evaluate(s)
    qa, ok = eng.ik_poses(pp.position, pp.R)
    if not np.all(ok):
        n = int(np.argmin(ok))
        raise InfeasibleMotion(n, "unreachable", f"s = {s[n]:.4f}: the pose is out of reach")
    lo, hi = eng.lower, eng.upper
    bad = (qa < lo - 1e-12) | (qa > hi + 1e-12)
    if np.any(bad):
        n, i = (int(v) for v in np.argwhere(bad)[0])
        raise InfeasibleMotion(
            n, "joint_limit", f"s = {s[n]:.4f}: actuator {i + 1} outside its limits"
        )
    cond = eng.conditioning(pp.position, pp.R)
    worse = np.maximum(cond.type1, cond.type2)
    if np.any(~(worse <= max_condition)):
        n = int(np.argmax(~(worse <= max_condition)))
        kind = "I" if not cond.type1[n] <= max_condition else "II"
        raise InfeasibleMotion(
            n,
            "singular",
            f"s = {s[n]:.4f}: type {kind} condition number {worse[n]:.4g} > {max_condition:g}",
        )
    if np.any(cond.det_sign != cond.det_sign[0]):
        n = int(np.argmax(cond.det_sign != cond.det_sign[0]))
        raise InfeasibleMotion(n, "mode_change", f"s = {s[n]:.4f}: det G_p changes sign")
    return pp


def _duration(s: FloatArray, x: FloatArray) -> float:
    sd = np.sqrt(x)
    speed = sd[:-1] + sd[1:]
    return math.inf if np.any(speed <= 0) else float(np.sum(2.0 * np.diff(s) / speed))


def _solve(
    ap: AxisPath,
    lims: list[Limit],
    guard: float,
    speed: FloatArray | None,
    x_tangent: FloatArray | None = None,
) -> Any:
    """Solve, lowering bands that forbid rest and adding rest rows where the timing stops
    (``x_tangent``: :attr:`Relinearisation.x_tangent` of the first build)."""
    n = len(ap)
    rest = np.zeros(n, dtype=bool)
    rest[[0, -1]] = True
    torque = next(lim for lim in lims if isinstance(lim, Torque))
    cw = torque.motor_speed_per_rate(ap.d1)
    while True:
        sp = speed
        rows = build(ap, lims, guard, Relinearisation(sp, rest, x_tangent=x_tangent))
        for _ in range(60):
            bad = np.any(rows.active & (rows.c > 0.0), axis=1)
            if not np.any(bad):
                break
            base = cw * np.sqrt(np.minimum(rows.x_cap, 1e12))[:, None] if sp is None else sp
            sp = np.where(bad[:, None], base * 0.5, base)
            rows = build(ap, lims, guard, Relinearisation(sp, rest))
        x, _ = solve_grid(rows, ap.s)
        if x is None:
            return None, rows
        stops = (x <= 1e-12 * max(float(np.max(x)), 1e-300)) & ~rest
        if not np.any(stops):
            return x, rows
        rest |= stops


def may_gain(
    ap: AxisPath,
    torque: Torque,
    rows: Rows,
    x: FloatArray,
    worth: float,
    within: float = 0.02,
) -> bool:
    """Whether re-picking the torque bands could shorten the timing ``x`` (of ``rows``)
    by ``worth`` of its duration or more: the paper planner's stopping rule
    (:func:`pm_pin.planning.topp.time_optimal`). Only where a torque row binds (within
    ``within`` of its limit, on either side of a grid point) can its parabola limit
    the plan, and by at most its gap to the pull-out curve at that speed; half that
    relative gap times the time spent around the point bounds the gain there (a
    ramp's time goes as 1 / sqrt(acceleration))."""
    s = ap.s
    u = np.diff(x) / (2.0 * np.diff(s))
    is_torque = np.array([k == torque.name for k in rows.kind])
    hit = np.zeros(rows.a.shape, dtype=bool)
    for uu in (np.concatenate([u, u[-1:]]), np.concatenate([u[:1], u])):
        hit |= (rows.values(uu, x) > -within) & rows.active & is_torque[None, :]
    if not np.any(hit):
        return False
    speed = torque.motor_speed_per_rate(ap.d1) * np.sqrt(x)[:, None]
    gap = np.zeros_like(speed)
    for i, bands in enumerate(torque.bands):
        curve = np.interp(speed[:, i], bands.speed, bands.pullout)
        line = bands.torque(rows.band[:, i], speed[:, i])
        gap[:, i] = np.clip((curve - line) / np.maximum(curve, 1e-300), 0.0, 1.0)
        gap[:, i] = np.where(np.any(hit[:, rows.axis == i + 1], axis=1), gap[:, i], 0.0)
    sd = np.sqrt(x)
    with np.errstate(divide="ignore"):
        dt = np.where(sd[:-1] + sd[1:] > 0, 2.0 * np.diff(s) / (sd[:-1] + sd[1:]), 0.0)
    near = np.concatenate([dt[:1], (dt[1:] + dt[:-1]) / 2, dt[-1:]])
    return 0.5 * float(np.sum(near * np.max(gap, axis=1))) >= worth * float(np.sum(dt))


def utilisation(
    ap: AxisPath, lims: list[Limit], u: FloatArray, x: FloatArray, safety: float, gen: StepGenerator
) -> dict[str, FloatArray]:
    """Demand / limit per limit (N, na), with the drives' own models and no guard."""
    v, acc, f = ap.velocity(x), ap.acceleration(u, x), ap.effort(u, x)
    out: dict[str, FloatArray] = {}
    T = np.empty_like(f)
    avail = np.empty_like(f)
    for lim in lims:
        if isinstance(lim, RailFrictionTorque):
            f = lim.load_force(f, v)
    for i, d in enumerate(ap.drives):
        T[:, i] = d.motor_torque(f[:, i], v[:, i], acc[:, i])
        avail[:, i] = d.pullout_torque(d.motor_speed(v[:, i]))
    out["torque"] = safety * np.abs(T) / avail
    scale = np.array([d.scale for d in ap.drives])
    out["step rate"] = np.abs(v) * scale / gen.max_step_rate
    for lim in lims:
        if isinstance(lim, JointSpeed):
            out[lim.name] = np.abs(v) / lim.max_velocity
        elif isinstance(lim, Acceleration):
            out[lim.name] = np.abs(acc) / lim.max_acceleration
    return out


def _at(ap: AxisPath, s: FloatArray) -> tuple[AxisPath, FloatArray]:
    """``ap`` interpolated at ``s`` (linear in s), and d3 = d(d2)/ds there."""
    grid = ap.s

    def lerp(arr: FloatArray) -> FloatArray:
        return np.stack([np.interp(s, grid, arr[:, i]) for i in range(arr.shape[1])], axis=1)

    d3 = np.gradient(ap.d2, grid, axis=0)
    out = AxisPath(
        s,
        lerp(ap.position),
        lerp(ap.d1),
        lerp(ap.d2),
        lerp(ap.force_u),
        lerp(ap.force_x),
        lerp(ap.force_0),
        ap.drives,
    )
    return out, lerp(d3)


def limit_machine_jerk(
    eng: ChainEngine,
    path: TaskPath,
    optimal: TimedPath,
    lims: list[Limit],
    guard: float,
    max_jerk: FloatArray,
    windows: int = 16,
) -> TimedPath:
    """The shortest smoothed, slowed-down ``optimal`` with every actuator's |jerk| within
    ``max_jerk`` [m/s^3 or rad/s^3, per axis] and every row of ``lims`` met.

    The actuators' coefficients come from the engine on JERK_DENSE_SAMPLES points of
    the path, interpolated at each candidate's samples (as the paper's
    :func:`pm_pin.planning.jerk.limit_jerk` does); the search is
    :func:`pm_pin.planning.jerk.smooth_and_slow`.
    """
    s = np.linspace(0.0, 1.0, JERK_DENSE_SAMPLES)
    pp = path.evaluate(s)
    d, fu, fx, f0 = path_efforts(eng, pp.position, pp.R, pp.dp, pp.w, pp.dp_s, pp.w_s)
    drives = tuple(a.drive for a in eng.machine.actuators)
    dense = AxisPath(s, d.position, d.rate, d.acceleration, fu, fx, f0, drives)
    torque = next(lim for lim in lims if isinstance(lim, Torque))

    def factor(s: FloatArray, sd: FloatArray, sdd: FloatArray, sddd: FloatArray) -> float:
        ap, d3 = _at(dense, s)
        # torque parabolas that hold just above the candidate's motor speeds
        speed = torque.motor_speed_per_rate(ap.d1) * sd[:, None]
        state = Relinearisation(speed * 1.01 + 1e-9, np.zeros(len(s), dtype=bool))
        lam = rows_factor(build(ap, lims, guard, state), sd, sdd)
        if not math.isfinite(lam):
            return math.inf
        return max(lam, jerk_factor(axis_jerk(ap.d1, ap.d2, d3, sd, sdd, sddd), max_jerk), 1.0)

    return smooth_and_slow(optimal, factor, windows)


def _jerk_limits(max_jerk: ArrayLike, n_axes: int) -> FloatArray:
    """``max_jerk`` as one finite positive limit per axis, (n_axes,)."""
    j = np.asarray(max_jerk, dtype=float)
    if j.ndim > 1 or (j.ndim == 1 and len(j) != n_axes):
        raise ValueError(f"max_jerk: one value or one per actuator ({n_axes}), got {j.shape}")
    out = np.broadcast_to(j, (n_axes,)).copy()
    if not np.all(np.isfinite(out) & (out > 0.0)):
        raise ValueError(f"max_jerk must be finite and > 0 (m/s^3 or rad/s^3), got {out}")
    return out


def plan_machine(
    machine: Machine,
    path: TaskPath,
    *,
    limits: Literal["all", "drive"] = "all",
    grid: int = 200,
    stepgen: StepGenerator | None = None,
    safety_factor: float = DEFAULT_SAFETY_FACTOR,
    guard: float = DEFAULT_GUARD,
    max_condition: float = DEFAULT_MACHINE_MAX_CONDITION,
    engine: ChainEngine | None = None,
    extra_limits: tuple[Limit, ...] = (),
    max_jerk: ArrayLike | None = None,
    rail_viscous: float = 0.0,
    rail_coulomb: float = 0.0,
    min_gain: float | None = None,
) -> MachinePlan:
    """The fastest rest-to-rest timing of ``path`` on ``machine`` (module docstring).

    ``extra_limits``: further :class:`~pm_pin.planning.limits.Limit` objects to honour.
    ``max_jerk``: an actuator jerk limit, one for all or one per actuator, [m/s^3] for
    a prismatic and [rad/s^3] for a revolute one: the optimum is then smoothed
    (module docstring). ``rail_viscous`` [N s/m], ``rail_coulomb`` [N]: friction of
    rails along the actuated joints, added to their load
    (:class:`~pm_pin.planning.limits.RailFrictionTorque`; the paper's ``--rail-*`` flags).
    ``min_gain``: if given, a later pass is made only while :func:`may_gain` bounds its
    gain at that fraction of the duration or more (the paper's planner: 1e-4); default
    every pass, up to 10.

    Raises:
        InfeasibleMotion: a pose no timing can run (where on the path and why), a
            force a motor cannot hold at rest, or limits that leave no speed.
    """
    n = validate.integer(grid, "grid", lo=10, hi=100_000)
    jmax = None if max_jerk is None else _jerk_limits(max_jerk, machine.n_actuated)
    g = validate.number(guard, "guard", lo=0.0, hi=0.1, hi_open=True)
    gen = StepGenerator() if stepgen is None else stepgen
    if min_gain is not None:
        min_gain = validate.number(min_gain, "min_gain", lo=0.0)
    eng = ChainEngine(machine) if engine is None else engine
    s = np.linspace(0.0, 1.0, n)
    pp = _check_poses(eng, path, s, max_condition)
    d, fu, fx, f0 = path_efforts(eng, pp.position, pp.R, pp.dp, pp.w, pp.dp_s, pp.w_s)
    drives = tuple(a.drive for a in machine.actuators)
    ap = AxisPath(s, d.position, d.rate, d.acceleration, fu, fx, f0, drives)
    lims = [
        *machine_limits(machine, limits, gen, safety_factor, rail_viscous, rail_coulomb),
        *extra_limits,
    ]
    static = build(ap, lims, g, Relinearisation(np.zeros_like(ap.d1), np.ones(n, dtype=bool)))
    bad = static.active & (static.c > 0.0)
    if np.any(bad):
        k, m = (int(v) for v in np.argwhere(bad)[0])
        raise InfeasibleMotion(
            k,
            "static_torque",
            f"s = {s[k]:.4f}: motor {static.axis[m]} cannot hold the pose at rest",
        )
    torque = next(lim for lim in lims if isinstance(lim, Torque))
    cw = torque.motor_speed_per_rate(ap.d1)
    guess, _ = solve_grid(build(ap, lims, g, Relinearisation(outer=True)), s)
    speed0 = None if guess is None else cw * np.sqrt(guess)[:, None]
    x, rows = _solve(ap, lims, g, speed0)
    if x is None and speed0 is not None:
        x, rows = _solve(ap, lims, g, None)
    if x is None:
        raise InfeasibleMotion(0, "no_feasible_speed", "the limits leave no speed along the path")
    best, passes = (_duration(s, x), x, rows), 1
    for margin in PASS_MARGINS:
        while passes < 10:
            if min_gain is not None and not may_gain(ap, torque, best[2], best[1], min_gain):
                break
            xk, rows = _solve(ap, lims, g, cw * np.sqrt(best[1])[:, None] * (1.0 + margin), best[1])
            passes += 1
            dk = math.inf if xk is None else _duration(s, xk)
            if xk is None or dk >= best[0] * (1.0 - 1e-5):
                break
            best = (dk, xk, rows)
    x = best[1]
    u = np.diff(x) / (2.0 * np.diff(s))
    util_b = utilisation(ap, lims, np.concatenate([u[:1], u]), x, safety_factor, gen)
    util_a = utilisation(ap, lims, np.concatenate([u, u[-1:]]), x, safety_factor, gen)
    util = {k: np.maximum(util_b[k], util_a[k]) for k in util_b}
    names = list(util)
    na = ap.n_axes
    flat = np.stack([util[k] for k in names]).transpose(1, 0, 2).reshape(n, -1)
    which = np.argmax(flat, axis=1)
    sd = np.sqrt(x)
    t = np.concatenate([[0.0], np.cumsum(2.0 * np.diff(s) / (sd[:-1] + sd[1:]))])
    timing = None
    if jmax is not None:
        # a TimedPath only carries its path along: the search uses the timing alone
        optimal = from_grid(path, s, x)  # type: ignore[arg-type]
        timing = limit_machine_jerk(eng, path, optimal, lims, g, jmax)
    return MachinePlan(
        machine=machine.name,
        path=path,
        axes=ap,
        s=s,
        x=x,
        t=t,
        binding=tuple(names[k // na] for k in which),
        binding_axis=(which % na + 1).astype(float),
        utilisation=util,
        passes=passes,
        timing=timing,
        max_jerk=jmax,
    )
