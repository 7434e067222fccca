"""The limits a timing must respect, per slider, as linear rows in (u, x) = (s'', s'^2).

Along a fixed path every slider moves as ``v = d1 s'`` and ``a = d1 u + d2 x``
(d1 = ds_i/ds, d2 = d2s_i/ds2 [m]), and the constrained inverse dynamics give
its force affine in (u, x): ``F = F_u u + F_x x + F_0`` [N] (gravity, and the
inertia of every body; :func:`path_dynamics`). The drive turns that into motor
torque exactly as :func:`pm_pin.drive.sizing.size_profile` does (one model,
the same :class:`~pm_pin.drive.Drive`):

    T = screw(F + rail friction, v) + J (2 pi / l) a,   J = rotor + screw inertia,

with ``screw(F, v) = F k+`` when the motor drives the load (F v >= 0) and ``F k-``
when the load back-drives the screw (F v < 0), k+ = l / (2 pi eta),
k- = l eta' / (2 pi), plus preload and bearing drag against the motion. With the
direction of motion d = sign(d1) known at a grid point, driving torque is
max(k+ F, k- F) + ... for d > 0 (min for d < 0): both pieces become rows, which
is exact. For braking only the back-driving piece is kept, which is inside the
true limit (max >= either piece) and exact whenever the braking force opposes
the motion.

Limits (the ``drive`` set always; ``all`` adds the LinuxCNC joint limits,
:func:`pm_pin.drive.limits.joint_limits`):

- torque: |T| <= T_po(w) / safety factor, with the pull-out curve replaced by
  a parabola under it on the speed band [0, w_t] the grid point is given
  (:mod:`pm_pin.planning.envelope`), and w <= w_t imposed as a speed cap;
- step rate: |v| steps_per_m <= max_step_rate (an x bound);
- step generator acceleration: |a| <= maxaccel, if the generator has one;
- joint speed and acceleration (``all``): |v| <= MAX_VELOCITY, |a| <= MAX_ACCELERATION.

Every limit is lowered by a relative ``guard`` (default 0.2 %), so that the
timing, exact at the grid points, stays inside between them. Viscous rail
friction c |v| = c |d1| sqrt(x) is bounded by its tangent at a chosen x0
(sqrt(x) <= (x + x0) / (2 sqrt(x0))), which is above it everywhere.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Literal

import numpy as np
from numpy.typing import NDArray

from pm_pin import validate
from pm_pin.drive.drive import Drive
from pm_pin.drive.limits import JointLimits, joint_limits
from pm_pin.planning.envelope import TorqueBands, torque_bands
from pm_pin.planning.path import PathSamples

if TYPE_CHECKING:  # pragma: no cover
    from pm_pin.machine.engines import MechanismLike

FloatArray = NDArray[np.float64]

LimitSet = Literal["all", "drive"]
#: The limit sets: every limit, or the motor, screw and step generator only.
LIMIT_SETS: tuple[str, ...] = ("all", "drive")
#: Default relative back-off of every limit [-].
DEFAULT_GUARD = 0.002

#: Constraint names, as they appear in reports.
TORQUE = "torque"
STEP_RATE = "step rate"
STEPGEN_ACCELERATION = "step generator acceleration"
JOINT_SPEED = "joint speed"
JOINT_ACCELERATION = "joint acceleration"


@dataclass(frozen=True)
class PlanLimits:
    """The limits one plan honours.

    Attributes:
        drive: Motor, screw, driver and step generator of every axis.
        joints: The LinuxCNC joint limits, or None for the drive-only set.
        bands: The pull-out torque's band parabolas up to the step generator's top speed.
        guard: Relative back-off of every limit [-].
    """

    drive: Drive
    joints: JointLimits | None
    bands: TorqueBands
    guard: float

    @property
    def name(self) -> str:
        """``"all"`` or ``"drive"``."""
        return "drive" if self.joints is None else "all"

    @property
    def top_motor_speed(self) -> float:
        """Motor speed at the step generator's top step rate [rad/s]."""
        return self.drive.max_motor_speed()

    def to_dict(self) -> dict[str, object]:
        """The numbers, units in the keys."""
        d = self.drive
        out: dict[str, object] = {
            "limits": self.name,
            "motor": d.motor.name,
            "screw": d.screw.name,
            "microsteps": d.microsteps,
            "supply_voltage_V": d.supply_voltage,
            "current_setting": d.current_setting,
            "standstill_torque_Nm": float(self.bands.pullout[0]),
            "safety_factor": d.safety_factor,
            "max_step_rate_per_s": d.stepgen.max_step_rate,
            "steps_per_mm": d.steps_per_mm,
            "step_speed_mm_s": d.stepgen.max_step_rate / d.steps_per_mm,
            "stepgen_max_acceleration_mm_s2": d.stepgen.maxaccel * 1e3,
            "guard": self.guard,
        }
        if self.joints is not None:
            out["joint_max_velocity_mm_s"] = self.joints.max_velocity_mm_s
            out["joint_max_acceleration_mm_s2"] = self.joints.max_acceleration_mm_s2
        return out


def plan_limits(
    drive: Drive | None = None,
    limits: LimitSet = "all",
    joints: JointLimits | None = None,
    guard: float = DEFAULT_GUARD,
) -> PlanLimits:
    """The limit set ``limits`` (``"all"`` or ``"drive"``) of ``drive``.

    Args:
        drive: Default :class:`~pm_pin.drive.Drive`.
        limits: ``"all"``: the drive and the joint limits that
            ``pm-pin export linuxcnc`` writes; ``"drive"``: motor, screw and
            step generator only.
        joints: Joint limits for ``"all"`` (default :func:`~pm_pin.drive.limits.joint_limits`).
        guard: Relative back-off of every limit, in [0, 0.1).
    """
    d = Drive() if drive is None else drive
    validate.choice(limits, "limits", LIMIT_SETS)
    g = validate.number(guard, "guard", lo=0.0, hi=0.1, hi_open=True)
    j = None if limits == "drive" else (joint_limits(d) if joints is None else joints)
    bands = torque_bands(d)
    return PlanLimits(drive=d, joints=j, bands=bands, guard=g)


@dataclass(frozen=True)
class PathDynamics:
    """Slider motion and force along a path, per axis, affine in (u, x).

    Attributes (N samples, 3 axes):
        samples: The path samples.
        travel: Slider travels [m].
        d1, d2: ds_i/ds and d2s_i/ds2 [m].
        force_u, force_x, force_0: F = force_u u + force_x x + force_0 [N]
            (positive towards D_i; no rail friction).
    """

    samples: PathSamples
    travel: FloatArray
    d1: FloatArray
    d2: FloatArray
    force_u: FloatArray
    force_x: FloatArray
    force_0: FloatArray

    def __len__(self) -> int:
        return len(self.travel)

    def velocity(self, x: FloatArray) -> FloatArray:
        """Slider rates [m/s] for s'^2 = x, (N, 3)."""
        return self.d1 * np.sqrt(np.maximum(x, 0.0))[:, None]

    def acceleration(self, u: FloatArray, x: FloatArray) -> FloatArray:
        """Slider accelerations [m/s^2] for s'' = u, s'^2 = x, (N, 3)."""
        return self.d1 * u[:, None] + self.d2 * x[:, None]

    def force(self, u: FloatArray, x: FloatArray) -> FloatArray:
        """Slider forces [N] (no rail friction), (N, 3)."""
        return self.force_u * u[:, None] + self.force_x * x[:, None] + self.force_0


def path_dynamics(mech: MechanismLike, samples: PathSamples) -> PathDynamics:
    """Slider motion and force coefficients of ``mech`` along ``samples``.

    Three passes of the engine's inverse dynamics
    (:func:`~pm_pin.machine.protocol.path_efforts`; the paper's Mechanism: the
    closed form's, :class:`~pm_pin.machine.engines.PaperEngine`): at rest (F_0),
    with omega_dot = w (u = 1, x = 0) and with (omega, omega_dot) = (w, w')
    (u = 0, x = 1); the differences are F_u and F_x. The poses are the samples'
    orientations about the engine's home position.
    """
    from pm_pin.machine.engines import as_engine
    from pm_pin.machine.protocol import path_efforts

    eng = as_engine(mech)
    R, w, ws = samples.R, samples.w, samples.w_s
    P = np.broadcast_to(eng.home_pose()[0], (len(R), 3))
    z = np.zeros((len(R), 3))
    mx, fu, fx, f0 = path_efforts(eng, P, R, z, w, z, ws)
    return PathDynamics(samples, mx.position, mx.rate, mx.acceleration, fu, fx, f0)


@dataclass(frozen=True)
class Rows:
    """Linear rows a u + b x + c <= 0 per grid point, and the x caps.

    Attributes:
        a, b, c: (N, M), each row scaled by its limit (c < 0: feasible at rest).
        active: (N, M) whether the row applies at that grid point.
        kind: (M,) constraint name of each row.
        axis: (M,) slider of each row, 1..3.
        x_cap: (N,) upper bound on s'^2 [1/s^2].
        cap_kind: (N,) the name of the binding cap.
        cap_axis: (N,) its slider.
        band: (N, 3) torque band of each axis.
    """

    a: FloatArray
    b: FloatArray
    c: FloatArray
    active: NDArray[np.bool_]
    kind: tuple[str, ...]
    axis: NDArray[np.intp]
    x_cap: FloatArray
    cap_kind: tuple[str, ...]
    cap_axis: NDArray[np.intp]
    band: NDArray[np.intp]

    def values(self, u: FloatArray, x: FloatArray) -> FloatArray:
        """Row values (N, M) at (u, x) per grid point (<= 0 satisfied)."""
        return self.a * u[:, None] + self.b * x[:, None] + self.c


def _directions(d1: FloatArray, at_rest: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """(N, 3, 3) masks: which directions of motion (+1, -1, 0) apply per grid point and axis.

    The signs of d1 at a point and its neighbours: a slider that stops or turns
    between grid points gets the rows of every direction it may have there.
    Where the path may be at rest (``at_rest``: s' = 0, as at its ends), the
    drive's model takes the driving branch whatever the force: those points get
    the rest rows (and those of both directions) too.
    """
    sg = np.sign(d1)
    near = np.stack([sg, np.roll(sg, 1, axis=0), np.roll(sg, -1, axis=0)])
    near[1, 0] = sg[0]
    near[2, -1] = sg[-1]
    near[1:, at_rest] = 0.0
    pos = np.any(near > 0, axis=0)
    neg = np.any(near < 0, axis=0)
    zero = np.any(near == 0, axis=0) | (pos & neg)
    pos |= zero
    neg |= zero
    return np.stack([pos, neg, zero], axis=-1)


def build_rows(
    pd: PathDynamics,
    lim: PlanLimits,
    speed_hi: FloatArray | None = None,
    x_tangent: FloatArray | None = None,
    outer: bool = False,
    at_rest: NDArray[np.bool_] | None = None,
) -> Rows:
    """The rows and caps of ``lim`` along ``pd`` (see the module docstring).

    Args:
        pd: Slider motion and force coefficients.
        lim: The limits.
        speed_hi: Per grid point and axis, the motor speed [rad/s] whose band
            gives the torque parabola (default: the speed at the speed caps).
        x_tangent: Per grid point, where the viscous friction bound touches
            (default: at the speed caps).
        outer: If true, the holding torque at every speed instead of the band
            parabolas: an outer approximation, for a first guess of the speeds only
            (a timing that meets these rows may exceed the pull-out torque).
        at_rest: Per grid point, whether the timing may stop there (s' = 0), which
            changes the screw's branch (default: the first and last points only;
            rows built so hold for any s' > 0 elsewhere).
    """
    drv = lim.drive
    screw = drv.screw
    n = len(pd)
    keep = 1.0 - lim.guard
    lead = screw.lead
    d1, d2 = pd.d1, pd.d2
    ad1 = np.abs(d1)
    # --- speed caps (x bounds)
    with np.errstate(divide="ignore"):
        step_cap = (drv.stepgen.max_step_rate * keep / (drv.steps_per_m * ad1)) ** 2
        caps = {STEP_RATE: step_cap}
        if lim.joints is not None:
            caps[JOINT_SPEED] = (lim.joints.max_velocity * keep / ad1) ** 2
    # --- torque bands: a parabola per grid point and axis, valid up to the band's top speed
    cw = 2.0 * math.pi * ad1 / lead  # motor speed per sqrt(x) [rad]
    x_vel = np.min(np.stack([c.min(axis=1) for c in caps.values()]), axis=0)
    x_vel = np.minimum(x_vel, 1e12)
    w_cap = cw * np.sqrt(x_vel)[:, None]
    w_hi = w_cap if speed_hi is None else np.minimum(np.asarray(speed_hi, dtype=float), w_cap)
    band = lim.bands.band(w_hi)
    w_band = lim.bands.speed[band]
    if outer:
        band = np.zeros_like(band)
    else:
        with np.errstate(divide="ignore", invalid="ignore"):
            caps[TORQUE] = np.where(cw > 0, (w_band / np.where(cw > 0, cw, 1.0)) ** 2, np.inf)
    names = list(caps)
    stacked = np.stack([caps[k] for k in names])  # (kinds, N, 3)
    flat = stacked.transpose(1, 0, 2).reshape(n, -1)
    which = np.argmin(flat, axis=1)
    x_cap = np.minimum(flat[np.arange(n), which], 1e12)
    cap_kind = tuple(names[k // 3] for k in which)
    cap_axis = (which % 3 + 1).astype(np.intp)

    # --- torque rows
    sf = drv.safety_factor
    G = lim.bands.t0[band] * keep / sf  # (N, 3) [N m]
    K = lim.bands.k[band] * keep / sf
    kp = lead / (2.0 * math.pi * screw.efficiency)
    km = lead * screw.backdrive_efficiency / (2.0 * math.pi)
    inertia = drv.drive_inertia * 2.0 * math.pi / lead  # [N m per m/s^2]
    drag = screw.preload_torque + screw.bearing_torque
    fc, cv = drv.rail_coulomb, drv.rail_viscous
    x0 = x_cap if x_tangent is None else np.maximum(np.asarray(x_tangent, float), 1e-6 * x_cap)
    x0 = np.maximum(x0, 1e-12)
    sq0 = np.sqrt(x0)[:, None]
    if at_rest is None:
        rest = np.zeros(n, dtype=bool)
        rest[[0, -1]] = True
    else:
        rest = np.asarray(at_rest, dtype=bool)
    dirs = _directions(d1, rest)
    a_rows, b_rows, c_rows, act, kinds, axes = [], [], [], [], [], []
    Lu, Lx = inertia * d1, inertia * d2
    wx = K * cw**2  # parabola term per unit x
    for j, d in enumerate((1.0, -1.0, 0.0)):
        F0 = pd.force_0 + fc * d
        if d == 0.0:
            pieces = [(1.0, kp, drag), (-1.0, kp, drag)]
        else:
            pieces = [(d, kp, 0.0), (d, km, 0.0), (-d, km, 0.0)]
        for sigma, k, extra in pieces:
            a = sigma * (k * pd.force_u + Lu)
            b = sigma * (k * pd.force_x + Lx) + wx
            c = sigma * (k * F0 + drag * d) + extra - G
            gamma = sigma * d * k * cv * ad1
            if cv > 0 and d != 0.0:
                up = gamma > 0  # friction pushes this row towards its limit: bound it above
                b = b + np.where(up, gamma / (2.0 * sq0), 0.0)
                c = c + np.where(up, gamma * sq0 / 2.0, 0.0)
            for i in range(3):
                a_rows.append(a[:, i] / G[:, i])
                b_rows.append(b[:, i] / G[:, i])
                c_rows.append(c[:, i] / G[:, i])
                act.append(dirs[:, i, j])
                kinds.append(TORQUE)
                axes.append(i + 1)
    # --- acceleration rows
    acc_limits = []
    if drv.stepgen.maxaccel > 0:
        acc_limits.append((STEPGEN_ACCELERATION, drv.stepgen.maxaccel))
    if lim.joints is not None:
        acc_limits.append((JOINT_ACCELERATION, lim.joints.max_acceleration))
    ones = np.ones(n, dtype=bool)
    for name, amax in acc_limits:
        for sigma in (1.0, -1.0):
            for i in range(3):
                a_rows.append(sigma * d1[:, i] / (amax * keep))
                b_rows.append(sigma * d2[:, i] / (amax * keep))
                c_rows.append(-np.ones(n))
                act.append(ones)
                kinds.append(name)
                axes.append(i + 1)
    return Rows(
        a=np.stack(a_rows, axis=1),
        b=np.stack(b_rows, axis=1),
        c=np.stack(c_rows, axis=1),
        active=np.stack(act, axis=1),
        kind=tuple(kinds),
        axis=np.array(axes, dtype=np.intp),
        x_cap=x_cap,
        cap_kind=cap_kind,
        cap_axis=cap_axis,
        band=band,
    )


def utilisation(
    pd: PathDynamics,
    lim: PlanLimits,
    u: FloatArray,
    x: FloatArray,
    available: FloatArray | None = None,
) -> dict[str, FloatArray]:
    """Demand over limit of every constraint [-], (N, 3) each, with the true models.

    The torque uses the drive's own screw model and the pull-out curve itself
    (not its inner approximation), as :func:`pm_pin.drive.sizing.size_profile`
    does; no guard is applied. Values <= 1 are within the limit. ``available``:
    the pull-out torque at these speeds [N m], (N, 3), if already known.
    """
    drv = lim.drive
    v = pd.velocity(x)
    acc = pd.acceleration(u, x)
    force = pd.force(u, x) + drv.rail_friction_force(v)
    bare = replace(drv, rail_viscous=0.0, rail_coulomb=0.0)
    torque = bare.motor_torque(force, v, acc)
    avail = drv.pullout_torque(drv.motor_speed(v)) if available is None else available
    out = {
        TORQUE: drv.safety_factor * np.abs(torque) / avail,
        STEP_RATE: np.abs(v) * drv.steps_per_m / drv.stepgen.max_step_rate,
    }
    if drv.stepgen.maxaccel > 0:
        out[STEPGEN_ACCELERATION] = np.abs(acc) / drv.stepgen.maxaccel
    if lim.joints is not None:
        out[JOINT_SPEED] = np.abs(v) / lim.joints.max_velocity
        out[JOINT_ACCELERATION] = np.abs(acc) / lim.joints.max_acceleration
    return out
