"""Size the drive of a mechanism along a trajectory: the dynamics, then each axis.

:func:`size_drive` runs the constrained inverse dynamics along the trajectory
and hands the slider forces to :func:`pm_pin.drive.sizing.size_profile`, which
checks each axis's torque and step rate (see that module for the formulas).
"""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np

from pm_pin.drive.drive import Drive
from pm_pin.drive.sizing import AxisSizing, SizingReport, plot_sizing, size_profile
from pm_pin.trajectory import RATE_ERROR_MAX, check_rates

if TYPE_CHECKING:  # pragma: no cover
    from pm_pin.machine.engines import MechanismLike
    from pm_pin.trajectory import OrientationTrajectory

__all__ = ["AxisSizing", "SizingReport", "plot_sizing", "size_drive"]


def size_drive(
    mech: MechanismLike,
    traj: OrientationTrajectory,
    drive: Drive | None = None,
    max_rate_error: float | None = RATE_ERROR_MAX,
) -> SizingReport:
    """Size the three axes of ``mech`` for trajectory ``traj`` with ``drive``.

    Rail friction comes from ``drive.rail_viscous`` and ``drive.rail_coulomb``;
    the inertia ratio uses each slider's effective mass at home (the diagonal
    of V^T M V on the constraint manifold).

    Where the trajectory's rates were estimated from its samples (a CSV file
    with angles only), their estimated error
    (:attr:`~pm_pin.trajectory.OrientationTrajectory.rate_error`) must be at
    most ``max_rate_error`` [-] (10 %), or this raises ``ValueError``; above
    1 % it warns (:func:`pm_pin.trajectory.check_rates`); ``None`` skips the
    check (for a caller that made it).
    """
    from pm_pin.chain.dynamics import ForceProfile
    from pm_pin.machine.engines import as_engine
    from pm_pin.machine.protocol import PoseMotion

    if max_rate_error is not None:
        check_rates(traj, max_rate_error)
    eng = as_engine(mech)  # the shared path: the same motion and efforts as any machine's
    m_eff, payload = eng.effective_inertia(), eng.payload_kg

    def sized(motion: OrientationTrajectory) -> SizingReport:
        z = np.zeros(np.shape(motion.omega))
        mo = eng.motion(PoseMotion(z, motion.R, z, motion.omega, z, motion.omega_dot))
        prof = ForceProfile(motion.t, mo.effort, mo.position, mo.rate, mo.acceleration, motion.name)
        return size_profile(prof, drive, m_eff, payload)

    after = sized(traj)
    if traj.omega_dot_before is None:
        return after
    # the acceleration jumps at the samples: the demand just before each one counts too
    before = sized(replace(traj, omega_dot=traj.omega_dot_before, omega_dot_before=None))
    return _worse_side(after, before)


def _worse_side(after: SizingReport, before: SizingReport) -> SizingReport:
    """Per axis, the sizing of the side (just after or just before the samples) nearer failing."""
    axes, timings = [], []
    for i, (a, b) in enumerate(zip(after.axes, before.axes, strict=True)):
        worse = (
            b
            if (b.torque_margin, -b.step_utilisation) < (a.torque_margin, -a.step_utilisation)
            else a
        )
        axes.append(worse)
        rep = before if worse is b else after
        if rep.step_timing:
            timings.append(rep.step_timing[i])
    larger = np.abs(before.motor_torque) > np.abs(after.motor_torque)
    return SizingReport(
        axes,
        after.drive,
        after.trajectory,
        after.payload_kg,
        after.profile,
        after.motor_speed,
        np.where(larger, before.motor_torque, after.motor_torque),
        timings,
    )
