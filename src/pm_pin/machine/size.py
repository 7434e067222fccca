"""Size every drive of any machine along a motion: IK, constrained inverse dynamics, each axis.

:func:`size_machine` runs the machine's engine (:mod:`pm_pin.machine.engines`)
along a timed tool-frame motion (:mod:`pm_pin.machine.moves`) to the actuator
positions, rates, accelerations and efforts, checks that the actuators stay
within their limits, and hands each axis to its own drive
(:func:`pm_pin.drive.axis_sizing.size_axes`: screw, belt or gear, pull-out
curve, step rate, inertia ratio).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from pm_pin.drive.axis_sizing import DEFAULT_SAFETY_FACTOR, AxesReport, size_axes
from pm_pin.drive.stepgen import StepGenerator
from pm_pin.machine.engines import ChainEngine
from pm_pin.machine.protocol import ActuatorMotion, InfeasibleMotion

if TYPE_CHECKING:  # pragma: no cover
    from pm_pin.machine.model import Machine
    from pm_pin.machine.moves import TaskTrajectory

__all__ = ["check_range", "size_machine"]


def check_range(machine: Machine, motion: ActuatorMotion, tol: float = 1e-12) -> None:
    """Raise :class:`~pm_pin.machine.protocol.InfeasibleMotion` at the first sample whose
    actuated value leaves its actuator's min..max."""
    x, lo, hi = motion.position, machine.limits.lower, machine.limits.upper
    bad = (x < lo - tol) | (x > hi + tol)
    if np.any(bad):
        n, i = (int(v) for v in np.argwhere(bad)[0])
        u = machine.units()[i]
        f = 1e3 if u == "mm" else 180.0 / np.pi
        raise InfeasibleMotion(
            n,
            "joint_limit",
            f"actuator {machine.actuators[i].joint} at {x[n, i] * f:.4f} {u}, outside its limits "
            f"{lo[i] * f:.4f} .. {hi[i] * f:.4f} {u}",
        )


def size_machine(
    machine: Machine,
    traj: TaskTrajectory,
    *,
    stepgen: StepGenerator | None = None,
    safety_factor: float = DEFAULT_SAFETY_FACTOR,
    engine: ChainEngine | None = None,
) -> AxesReport:
    """Size each actuator of ``machine`` along ``traj`` with its file's drive.

    Raises:
        InfeasibleMotion: a pose out of reach, singular, or off an actuator's limits.
    """
    eng = ChainEngine(machine) if engine is None else engine
    mo = eng.motion(traj.poses)
    check_range(machine, mo)
    return size_axes(
        traj.t,
        mo.position,
        mo.rate,
        mo.acceleration,
        mo.effort,
        [a.drive for a in machine.actuators],
        effective_inertia=eng.effective_inertia(),
        joints=[a.joint for a in machine.actuators],
        stepgen=stepgen,
        safety_factor=safety_factor,
        trajectory=traj.name,
        payload_kg=eng.payload_kg,
    )
