"""Transmissions between a stepper and the joint it drives, and one axis's drive.

:class:`~pm_pin.drive.screw.LeadScrew` turns motor turns into travel; this
module adds the other two ways a machine moves a joint:

- :class:`Belt`: a timing belt on a pulley, for a prismatic joint. Travel per
  motor revolution l = teeth x belt pitch (GT2 20 teeth: 40 mm/rev), or
  pi x pitch diameter; torque T = F l / (2 pi eta) when the motor drives,
  F l eta / (2 pi) when the load drives it back (belts are not self-locking).
- :class:`Gearbox`: a gear ratio N (motor turns per joint turn) for a revolute
  joint; N = 1 is a motor directly on the joint (:meth:`Gearbox.direct`).
  Joint torque tau needs T = tau / (N eta) at the motor when driving.

:class:`AxisDrive` is the drive of one joint of a machine: a stepper, a
transmission (lead screw, belt or gearbox) and the driver's microstepping and
supply. Its ``scale`` is the step count per joint unit (steps/m or steps/rad),
LinuxCNC's ``SCALE`` once converted to mm or deg.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pm_pin.drive.motor import StepperMotor
from pm_pin.drive.screw import LeadScrew

FloatArray = NDArray[np.float64]


def _positive(owner: str, name: str, value: float, unit: str) -> None:
    if isinstance(value, bool) or not (
        isinstance(value, int | float) and math.isfinite(value) and value > 0
    ):
        raise ValueError(f"{owner}: {name} must be a finite number > 0 {unit}, got {value!r}")


def _efficiency(owner: str, value: float) -> None:
    if isinstance(value, bool) or not (
        isinstance(value, int | float) and math.isfinite(value) and 0 < value <= 1
    ):
        raise ValueError(f"{owner}: efficiency must be in (0, 1], got {value!r}")


@dataclass(frozen=True)
class Belt:
    """A timing belt and its drive pulley, for a prismatic joint.

    Attributes:
        name: Label.
        lead: Belt travel per motor revolution [m/rev].
        efficiency: Torque-to-force efficiency, both ways (about 0.95 for a timing belt).
        pulley_inertia: Inertia of the pulley on the motor shaft [kg m^2].
    """

    name: str
    lead: float
    efficiency: float = 0.95
    pulley_inertia: float = 0.0

    def __post_init__(self) -> None:
        _positive(f"belt {self.name!r}", "lead", self.lead, "m/rev")
        _efficiency(f"belt {self.name!r}", self.efficiency)
        if not (math.isfinite(self.pulley_inertia) and self.pulley_inertia >= 0):
            raise ValueError(
                f"belt {self.name!r}: pulley_inertia must be >= 0 kg m^2, "
                f"got {self.pulley_inertia!r}"
            )

    @classmethod
    def from_teeth(cls, name: str, pitch: float, teeth: int, **kwargs: float) -> Belt:
        """A belt of ``pitch`` [m] on a pulley of ``teeth`` teeth: lead = teeth x pitch."""
        _positive(f"belt {name!r}", "pitch", pitch, "m")
        if isinstance(teeth, bool) or not isinstance(teeth, int) or teeth < 1:
            raise ValueError(f"belt {name!r}: teeth must be a whole number >= 1, got {teeth!r}")
        return cls(name, pitch * teeth, **kwargs)

    @classmethod
    def from_pitch_diameter(cls, name: str, diameter: float, **kwargs: float) -> Belt:
        """A belt on a pulley of pitch diameter ``diameter`` [m]: lead = pi x diameter."""
        _positive(f"belt {name!r}", "pitch diameter", diameter, "m")
        return cls(name, math.pi * diameter, **kwargs)

    @property
    def inertia(self) -> float:
        """Inertia on the motor shaft [kg m^2] (the pulley's)."""
        return self.pulley_inertia

    def motor_angle(self, travel: ArrayLike) -> FloatArray:
        """Motor angle [rad] for a belt travel [m]: 2 pi s / l."""
        return 2.0 * math.pi * np.asarray(travel, dtype=float) / self.lead

    def torque(self, force: ArrayLike, velocity: ArrayLike | float = 0.0) -> FloatArray:
        """Motor torque [N m] to push with ``force`` [N] at ``velocity`` [m/s]."""
        F = np.asarray(force, dtype=float)
        v = np.broadcast_to(np.asarray(velocity, dtype=float), F.shape)
        ideal = F * self.lead / (2.0 * math.pi)
        driving = (F * v >= 0.0) | (v == 0.0)
        return np.where(driving, ideal / self.efficiency, ideal * self.efficiency)


@dataclass(frozen=True)
class Gearbox:
    """A gear reduction between a motor and a revolute joint.

    Attributes:
        name: Label.
        ratio: Motor turns per joint turn [-] (1: the motor is on the joint).
        efficiency: Torque efficiency, both ways (1 for a direct drive).
        inertia: Gear inertia on the motor shaft [kg m^2].
    """

    name: str
    ratio: float
    efficiency: float = 0.9
    inertia: float = 0.0

    def __post_init__(self) -> None:
        _positive(f"gearbox {self.name!r}", "ratio", self.ratio, "")
        _efficiency(f"gearbox {self.name!r}", self.efficiency)
        if not (math.isfinite(self.inertia) and self.inertia >= 0):
            raise ValueError(
                f"gearbox {self.name!r}: inertia must be >= 0 kg m^2, got {self.inertia!r}"
            )

    @classmethod
    def direct(cls) -> Gearbox:
        """The motor directly on the joint: ratio 1, efficiency 1."""
        return cls("direct", 1.0, 1.0)

    @property
    def lead(self) -> float:
        """Joint angle per motor revolution [rad/rev]: 2 pi / ratio."""
        return 2.0 * math.pi / self.ratio

    def motor_angle(self, joint_angle: ArrayLike) -> FloatArray:
        """Motor angle [rad] for a joint angle [rad]: ratio x angle."""
        return self.ratio * np.asarray(joint_angle, dtype=float)

    def torque(self, joint_torque: ArrayLike, velocity: ArrayLike | float = 0.0) -> FloatArray:
        """Motor torque [N m] for a joint torque [N m] at joint rate ``velocity`` [rad/s]."""
        T = np.asarray(joint_torque, dtype=float)
        v = np.broadcast_to(np.asarray(velocity, dtype=float), T.shape)
        ideal = T / self.ratio
        driving = (T * v >= 0.0) | (v == 0.0)
        return np.where(driving, ideal / self.efficiency, ideal * self.efficiency)


Transmission = LeadScrew | Belt | Gearbox


@dataclass(frozen=True)
class AxisDrive:
    """The drive of one machine joint: stepper, transmission, driver settings.

    A prismatic joint takes a :class:`~pm_pin.drive.screw.LeadScrew` or a
    :class:`Belt`; a revolute joint a :class:`Gearbox`.

    Attributes:
        motor: The stepper motor.
        transmission: Lead screw, belt or gearbox.
        microsteps: Driver microstepping (1 = full steps).
        supply_voltage: Driver supply voltage [V].
        peak_current: The driver's peak phase current I_max [A] (default ``None``: the
            motor's rated current, a driver set to it as peak). The motor's torque
            constant stays the datasheet's whatever the setting: a driver set to the
            rated current as RMS gives ``sqrt(2) * rated_current`` here
            (:attr:`pm_pin.drive.Drive.phase_current_peak`), not a motor of another
            rated current.
    """

    motor: StepperMotor
    transmission: Transmission
    microsteps: int = 8
    supply_voltage: float = 24.0
    peak_current: float | None = None

    def __post_init__(self) -> None:
        if isinstance(self.microsteps, bool) or not isinstance(self.microsteps, int):
            raise ValueError(f"microsteps must be a whole number, got {self.microsteps!r}")
        if self.microsteps < 1:
            raise ValueError(f"microsteps must be >= 1, got {self.microsteps}")
        _positive("drive", "supply voltage", self.supply_voltage, "V")
        if self.peak_current is not None:
            _positive("drive", "peak current", self.peak_current, "A")

    @property
    def phase_current_peak(self) -> float:
        """The driver's peak phase current [A]: :attr:`peak_current`, or the motor's rated
        current when that is ``None``."""
        return self.motor.rated_current if self.peak_current is None else self.peak_current

    def pullout_torque(self, motor_speed: ArrayLike) -> FloatArray:
        """Pull-out torque [N m] at motor speed [rad/s] with this supply and peak current."""
        return self.motor.pullout_torque(motor_speed, self.supply_voltage, self.phase_current_peak)

    @property
    def joint_kind(self) -> str:
        """``"prismatic"`` (screw or belt) or ``"revolute"`` (gearbox)."""
        return "revolute" if isinstance(self.transmission, Gearbox) else "prismatic"

    @property
    def scale(self) -> float:
        """Steps per joint unit [steps/m] or [steps/rad]: full steps x microsteps / lead."""
        return self.motor.full_steps * self.microsteps / self.transmission.lead

    def motor_speed(self, joint_rate: ArrayLike) -> FloatArray:
        """Motor speed [rad/s] for a joint rate [m/s] or [rad/s]."""
        return self.transmission.motor_angle(joint_rate)

    @property
    def drive_inertia(self) -> float:
        """Rotor plus transmission inertia at the motor shaft [kg m^2]."""
        return self.motor.rotor_inertia + self.transmission.inertia

    def motor_torque(
        self, effort: ArrayLike, joint_rate: ArrayLike, joint_acceleration: ArrayLike
    ) -> FloatArray:
        """Motor torque [N m] for a joint effort [N] or [N m], rate and acceleration.

        The transmission's torque for the effort plus the rotor's and the
        transmission's own inertia times the motor's angular acceleration.
        """
        load = self.transmission.torque(effort, joint_rate)
        return load + self.drive_inertia * self.transmission.motor_angle(joint_acceleration)

    def reflected_armature(self) -> float:
        """Rotor plus transmission inertia seen at the joint [kg] or [kg m^2]:
        J (2 pi / lead)^2."""
        return self.drive_inertia * (2.0 * math.pi / self.transmission.lead) ** 2

    def commanded_effort(
        self, q_cmd: ArrayLike, q: ArrayLike, q_dot: ArrayLike
    ) -> tuple[FloatArray, NDArray[np.bool_]]:
        """Joint effort [N] or [N m] of a stepper whose rotor lags its command, and lost-step
        flags: the law of :meth:`pm_pin.drive.Drive.commanded_force` for any transmission.

        T = T_max(omega) sin(N_r (theta_cmd - theta)), the electrical lag capped at
        pi/2 (past it the motor would lose steps: the flag), T_max the pull-out
        torque at the rotor's speed omega; effort = 2 pi eta T / lead (the forward
        efficiency both ways). No rail friction (an axis drive has none).

        Args:
            q_cmd: Commanded joint value [m] or [rad].
            q: Actual joint value [m] or [rad].
            q_dot: Actual joint rate [m/s] or [rad/s].
        """
        q_cmd, q, qd = (np.asarray(x, dtype=float) for x in (q_cmd, q, q_dot))
        tr, motor = self.transmission, self.motor
        elec = motor.rotor_teeth * tr.motor_angle(q_cmd - q)  # electrical lag [rad]
        lost = np.abs(elec) > math.pi / 2
        elec = np.clip(elec, -math.pi / 2, math.pi / 2)
        t_max = self.pullout_torque(tr.motor_angle(qd))
        return 2.0 * math.pi * t_max * np.sin(elec) * tr.efficiency / tr.lead, lost

    def pullout_effort(self, joint_rate: ArrayLike) -> FloatArray:
        """Largest joint effort [N] or [N m] the motor gives at a constant joint rate
        [m/s] or [rad/s]: pull-out torque (at :attr:`phase_current_peak`) x 2 pi eta / lead."""
        T = self.pullout_torque(self.motor_speed(joint_rate))
        tr = self.transmission
        return np.asarray(2.0 * math.pi * tr.efficiency * T / tr.lead)
