"""Point-to-point jogs between two orientations with ruckig: fast, jerk-limited, and no path.

For re-targeting on line (a new goal while moving, a jog from the pendant),
time-optimal path parameterisation is the wrong tool: it needs a path and
takes milliseconds. The ``ruckig`` package (Berscheid and Kroeger, "Jerk-limited
real-time trajectory generation with arbitrary target states", RSS 2021)
computes the time-optimal jerk-limited motion of each slider from its current
state (travel, rate, acceleration) to a target state in microseconds, under
constant limits per slider, with all sliders arriving together.

The honest caveat: a jog moves the sliders, not the platform along a path.
Between the two poses the platform goes wherever the blended slider travels
take it (found here by forward kinematics in the start's assembly mode): not
the geodesic, not any path you planned. And the limits are constant per
slider: speed, acceleration and jerk, not the motor's torque at the pose.
Check a jog with :func:`pm_pin.machine.size_drive` on :meth:`Jog.trajectory`
if it matters (the defaults come from the joint limits, far below the torque
limit of the default drive), and use :func:`pm_pin.planning.time_optimal` when
the path matters.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pm_pin import validate
from pm_pin.drive.drive import Drive
from pm_pin.drive.limits import joint_limits
from pm_pin.trajectory import OrientationTrajectory, from_rotations

if TYPE_CHECKING:  # pragma: no cover
    from pm_pin.machine.engines import MechanismLike

FloatArray = NDArray[np.float64]

#: Default slider jerk limit for jogs [m/s^3].
DEFAULT_JOG_JERK = 40.0


@dataclass(frozen=True)
class JogLimits:
    """Constant per-slider limits of a jog.

    Attributes:
        max_velocity: [m/s].
        max_acceleration: [m/s^2].
        max_jerk: [m/s^3].
    """

    max_velocity: float
    max_acceleration: float
    max_jerk: float

    def __post_init__(self) -> None:
        validate.positive(self.max_velocity, "max_velocity", "m/s")
        validate.positive(self.max_acceleration, "max_acceleration", "m/s^2")
        validate.positive(self.max_jerk, "max_jerk", "m/s^3")


def jog_limits(drive: Drive | None = None, max_jerk: float = DEFAULT_JOG_JERK) -> JogLimits:
    """The LinuxCNC joint speed and acceleration of ``drive`` with a jerk limit [m/s^3]."""
    j = joint_limits(drive)
    return JogLimits(j.max_velocity, j.max_acceleration, max_jerk)


@dataclass(frozen=True)
class Jog:
    """A jerk-limited slider move between two poses.

    Attributes:
        duration: [s].
        t: Sample times [s], (N,).
        travel, rate, acceleration: Slider travels [m], rates [m/s] and
            accelerations [m/s^2] at the samples, (N, 3).
        R: Platform orientations the travels give (forward kinematics), (N, 3, 3).
        limits: The limits it honours.
        plan_time_s: Time ruckig took to compute it [s].
    """

    duration: float
    t: FloatArray
    travel: FloatArray
    rate: FloatArray
    acceleration: FloatArray
    R: FloatArray
    limits: JogLimits
    plan_time_s: float

    def trajectory(self, name: str = "jog") -> OrientationTrajectory:
        """The platform motion (omega by finite differences of R): input for sizing."""
        return from_rotations(self.t, self.R, name)


def ruckig_slider_move(
    start: ArrayLike,
    goal: ArrayLike,
    limits: JogLimits,
    start_rate: ArrayLike | None = None,
    start_acceleration: ArrayLike | None = None,
) -> Any:
    """The ruckig trajectory of the three sliders from ``start`` to ``goal`` [m], at rest there.

    ``start_rate`` [m/s] and ``start_acceleration`` [m/s^2]: the current state
    when re-targeting a moving machine (default rest). Returns ruckig's
    ``Trajectory`` (``duration``, ``at_time(t)``).
    """
    from ruckig import InputParameter, Result, Ruckig, Trajectory

    p0 = validate.finite_array(start, "start", (3,), "m").reshape(3)
    p1 = validate.finite_array(goal, "goal", (3,), "m").reshape(3)
    v0 = (
        np.zeros(3) if start_rate is None else validate.finite_array(start_rate, "start_rate", (3,))
    )
    a0 = (
        np.zeros(3)
        if start_acceleration is None
        else validate.finite_array(start_acceleration, "start_acceleration", (3,))
    )
    inp = InputParameter(3)
    inp.current_position = p0.tolist()
    inp.current_velocity = np.reshape(v0, 3).tolist()
    inp.current_acceleration = np.reshape(a0, 3).tolist()
    inp.target_position = p1.tolist()
    inp.target_velocity = [0.0, 0.0, 0.0]
    inp.target_acceleration = [0.0, 0.0, 0.0]
    inp.max_velocity = [limits.max_velocity] * 3
    inp.max_acceleration = [limits.max_acceleration] * 3
    inp.max_jerk = [limits.max_jerk] * 3
    traj = Trajectory(3)
    result = Ruckig(3).calculate(inp, traj)
    if result not in (Result.Working, Result.Finished):
        raise ValueError(f"ruckig could not plan the jog: {result}")
    return traj


def jog(
    mech: MechanismLike,
    R_start: ArrayLike,
    R_goal: ArrayLike,
    limits: JogLimits | None = None,
    samples: int = 2001,
) -> Jog:
    """A jerk-limited slider move from pose ``R_start`` to ``R_goal``, at rest at both.

    See the module docstring for what a jog does and does not guarantee.

    Args:
        mech: The paper's Mechanism or an engine with three actuators (the poses are
            orientations about its home position).
        R_start, R_goal: The two orientations, (3, 3) each.
        limits: Per-slider limits (default :func:`jog_limits` of the default drive).
        samples: Samples of the result, evenly spaced in time (2001: dense enough that the
            platform rates estimated from them for sizing are within 0.1 %).
    """
    import time

    from pm_pin.machine.engines import as_engine

    eng = as_engine(mech)
    lim = jog_limits() if limits is None else limits
    R0 = validate.rotations(R_start, "R_start")
    R1 = validate.rotations(R_goal, "R_goal")
    n = validate.integer(samples, "samples", lo=3)
    home = eng.home_pose()[0]
    s0, s1 = eng.ik_checked(home, R0), eng.ik_checked(home, R1)
    t0 = time.perf_counter()
    traj = ruckig_slider_move(s0, s1, lim)
    elapsed = time.perf_counter() - t0
    T = float(traj.duration)
    t = np.linspace(0.0, T, n)
    state = np.array([traj.at_time(float(ti)) for ti in t])
    travel, rate, acc = state[:, 0], state[:, 1], state[:, 2]
    R = eng.fk_path(travel, guess=(home, R0))[1]
    return Jog(T, t, travel, rate, acc, R, lim, elapsed)
