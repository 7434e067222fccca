"""The drive train of each axis: lead screw, stepper motor, step generator, sizing.

Everything here is per axis and knows nothing of the mechanism: it takes
slider forces and motions (a :class:`~pm_pin.chain.dynamics.ForceProfile`) and
turns them into motor torque, speed and step pulses, and checks them against
the motor's pull-out curve and the step generator's limits.
"""

from pm_pin.drive.axis_sizing import AxisSizing
from pm_pin.drive.drive import Drive
from pm_pin.drive.limits import JointLimits, joint_limits, standstill_force
from pm_pin.drive.motor import MOTORS, StepperMotor
from pm_pin.drive.screw import SCREWS, STEEL_DENSITY, LeadScrew
from pm_pin.drive.sizing import SizingReport, plot_sizing, size_profile
from pm_pin.drive.stepgen import (
    StepGenerator,
    StepSchedule,
    StepTimingReport,
    step_schedule,
    step_timing,
)

__all__ = [
    "MOTORS",
    "SCREWS",
    "STEEL_DENSITY",
    "AxisSizing",
    "Drive",
    "JointLimits",
    "LeadScrew",
    "SizingReport",
    "StepGenerator",
    "StepSchedule",
    "StepTimingReport",
    "StepperMotor",
    "joint_limits",
    "plot_sizing",
    "size_profile",
    "standstill_force",
    "step_schedule",
    "step_timing",
]
