"""Size the drive of a mechanism along a trajectory: the dynamics, then each axis.

:func:`size_drive` runs the constrained inverse dynamics along the trajectory
and hands the slider forces to :func:`pm_pin.drive.sizing.size_profile`, which
checks each axis's torque and step rate (see that module for the formulas).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from pm_pin.drive.drive import Drive
from pm_pin.drive.sizing import AxisSizing, SizingReport, plot_sizing, size_profile

if TYPE_CHECKING:  # pragma: no cover
    from pm_pin.psus.mechanism import Mechanism
    from pm_pin.trajectory import OrientationTrajectory

__all__ = ["AxisSizing", "SizingReport", "plot_sizing", "size_drive"]


def size_drive(
    mech: Mechanism,
    traj: OrientationTrajectory,
    drive: Drive | None = None,
) -> SizingReport:
    """Size the three axes of ``mech`` for trajectory ``traj`` with ``drive``.

    Rail friction comes from ``drive.rail_viscous`` and ``drive.rail_coulomb``;
    the inertia ratio uses each slider's effective mass at home (the diagonal
    of V^T M V on the constraint manifold).
    """
    from pm_pin.chain.dynamics import ForceProfile
    from pm_pin.machine.engines import PaperEngine
    from pm_pin.machine.protocol import PoseMotion

    eng = PaperEngine(mech)  # the shared path: the same motion and efforts as any machine's
    z = np.zeros(np.shape(traj.omega))
    mo = eng.motion(PoseMotion(z, traj.R, z, traj.omega, z, traj.omega_dot))
    prof = ForceProfile(traj.t, mo.effort, mo.position, mo.rate, mo.acceleration, traj.name)
    return size_profile(prof, drive, eng.effective_inertia(), eng.payload_kg)
