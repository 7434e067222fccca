"""The limits of a plan for any machine, one class each (:mod:`pm_pin.planning.limits.base`).

- :class:`~pm_pin.planning.limits.torque.Torque`: motor torque under the pull-out curve;
- :class:`~pm_pin.planning.limits.step_rate.StepRate`: the step generator's rate;
- :class:`~pm_pin.planning.limits.joint_speed.JointSpeed`: the machine file's joint speed;
- :class:`~pm_pin.planning.limits.acceleration.Acceleration`: joint or step generator
  acceleration;
- :class:`~pm_pin.planning.limits.rail_friction.RailFrictionTorque`: the torque limit with the
  rails' viscous and Coulomb friction in the load (the paper's sliders).
"""

from pm_pin.planning.limits.acceleration import Acceleration
from pm_pin.planning.limits.base import AxisPath, Limit, LimitContext, Relinearisation, RowBlock
from pm_pin.planning.limits.joint_speed import JointSpeed
from pm_pin.planning.limits.rail_friction import RailFrictionTorque
from pm_pin.planning.limits.step_rate import StepRate
from pm_pin.planning.limits.torque import Torque

__all__ = [
    "Acceleration",
    "AxisPath",
    "JointSpeed",
    "Limit",
    "LimitContext",
    "RailFrictionTorque",
    "Relinearisation",
    "RowBlock",
    "StepRate",
    "Torque",
]
