"""The drive train of one axis: motor, screw, driver settings and step generator.

Everything in :mod:`pm_pin.drive` is per axis and independent of the
mechanism: the dynamics give a slider force f(t) [N] and travel s(t) [m]; the
drive turns them into motor torque and speed, step pulses, and the limits they
meet.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pm_pin.drive.motor import MOTORS, StepperMotor
from pm_pin.drive.screw import SCREWS, LeadScrew
from pm_pin.drive.stepgen import StepGenerator

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Drive:
    """Motor, screw and driver settings of one axis (the three axes share one).

    Attributes:
        motor: The stepper motor.
        screw: The lead screw (directly coupled to the motor).
        microsteps: Driver microstepping (1 = full steps).
        supply_voltage: Driver supply voltage [V].
        stepgen: Step generator timing.
        safety_factor: Required ratio of available to demanded torque.
        rail_viscous: Rail viscous friction [N s/m] (0: off).
        rail_coulomb: Rail Coulomb friction [N] (0: off).
        current_setting: How the driver's current is set to the motor's rated
            current: ``"peak"`` (the peak of the sine phase current is I_rated:
            T_H / sqrt(2) at standstill; the default, the conservative reading,
            and the usual meaning of a chopper's reference voltage) or ``"rms"``
            (I_rated is the RMS value, peak sqrt(2) I_rated: T_H at standstill).
    """

    motor: StepperMotor = field(default_factory=lambda: MOTORS["nema17-17hs19-2004s1"])
    screw: LeadScrew = field(default_factory=lambda: SCREWS["tr8x8"])
    microsteps: int = 8
    supply_voltage: float = 24.0
    stepgen: StepGenerator = field(default_factory=StepGenerator)
    safety_factor: float = 1.5
    rail_viscous: float = 0.0
    rail_coulomb: float = 0.0
    current_setting: Literal["peak", "rms"] = "peak"

    def __post_init__(self) -> None:
        if isinstance(self.microsteps, bool) or not isinstance(self.microsteps, int | np.integer):
            raise ValueError(f"microsteps must be a whole number, got {self.microsteps!r}")
        if self.microsteps < 1:
            raise ValueError(f"microsteps must be >= 1, got {self.microsteps}")
        if not (math.isfinite(self.safety_factor) and self.safety_factor >= 1.0):
            raise ValueError(f"safety factor must be >= 1, got {self.safety_factor}")
        if not (math.isfinite(self.supply_voltage) and self.supply_voltage > 0):
            raise ValueError(f"supply voltage must be > 0 V, got {self.supply_voltage}")
        if self.current_setting not in ("peak", "rms"):
            raise ValueError(
                f"current_setting must be 'peak' or 'rms', got {self.current_setting!r}"
            )
        for name, unit in (("rail_viscous", "N s/m"), ("rail_coulomb", "N")):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a finite value >= 0 {unit}, got {value}")

    @property
    def phase_current_peak(self) -> float:
        """Peak phase current the driver gives [A]: I_rated, or sqrt(2) I_rated for ``"rms"``."""
        factor = math.sqrt(2.0) if self.current_setting == "rms" else 1.0
        return factor * self.motor.rated_current

    def pullout_torque(self, motor_speed: ArrayLike) -> FloatArray:
        """Pull-out torque [N m] at motor speed [rad/s] with this supply and current setting."""
        return self.motor.pullout_torque(motor_speed, self.supply_voltage, self.phase_current_peak)

    def max_motor_speed(self) -> float:
        """Fastest motor speed the step generator allows [rad/s]."""
        steps_per_rev = self.motor.full_steps * self.microsteps
        return 2.0 * math.pi * self.stepgen.max_step_rate / steps_per_rev

    @property
    def steps_per_m(self) -> float:
        """Scale [steps/m] = full steps/rev x microsteps / lead."""
        return self.motor.full_steps * self.microsteps / self.screw.lead

    @property
    def steps_per_mm(self) -> float:
        """Scale [steps/mm] as LinuxCNC's ``SCALE``."""
        return self.steps_per_m * 1e-3

    @property
    def drive_inertia(self) -> float:
        """Rotor plus screw inertia [kg m^2]."""
        return self.motor.rotor_inertia + self.screw.inertia

    def motor_speed(self, slider_velocity: ArrayLike) -> FloatArray:
        """Motor speed [rad/s] for a slider velocity [m/s]: 2 pi v / l."""
        return self.screw.motor_angle(slider_velocity)

    def rail_friction_force(self, velocity: ArrayLike) -> FloatArray:
        """Rail friction [N] the actuator overcomes at slider velocity [m/s]: c v + F_c sign(v)."""
        v = np.asarray(velocity, dtype=float)
        return self.rail_viscous * v + self.rail_coulomb * np.sign(v)

    def motor_torque(
        self, force: ArrayLike, velocity: ArrayLike, acceleration: ArrayLike
    ) -> FloatArray:
        """Motor torque [N m] for a slider force [N], velocity [m/s] and acceleration [m/s^2].

        torque = screw torque (load, thread friction, preload, bearings) for
        the force plus rail friction, + (J_rotor + J_screw) * angular
        acceleration. The slider's own inertia is part of ``force`` when the
        force comes from the mechanism's dynamics.
        """
        v = np.asarray(velocity, dtype=float)
        F = np.asarray(force, dtype=float) + self.rail_friction_force(v)
        alpha = self.screw.motor_angle(acceleration)
        return self.screw.torque(F, v) + self.drive_inertia * alpha

    def reflected_armature(self) -> float:
        """Rotor plus screw inertia seen at the slider [kg]: J (2 pi / l)^2."""
        return self.drive_inertia * (2.0 * math.pi / self.screw.lead) ** 2

    def commanded_force(
        self, s_cmd: ArrayLike, s: ArrayLike, sdot: ArrayLike
    ) -> tuple[FloatArray, NDArray[np.bool_]]:
        """Slider force [N] of a stepper whose rotor lags the command, and lost-step flags.

        The motor pulls its rotor towards the commanded angle with the
        torque-angle law T = T_max(omega) sin(N_r (theta_cmd - theta)),
        T_max the pull-out torque at the rotor's speed, capped at pi/2
        electrical (past that it would lose steps: the flag); the screw turns
        motor torque into slider force, F = 2 pi eta T / l, with the forward
        efficiency both ways (thread friction always lowers the force the nut
        passes on: a simple, conservative reading); rail friction opposes the
        motion.

        Args:
            s_cmd: Commanded travel [m] per axis.
            s: Actual travel [m] per axis.
            sdot: Actual travel rate [m/s] per axis.
        """
        s_cmd, s, sd = (np.asarray(x, dtype=float) for x in (s_cmd, s, sdot))
        screw, motor = self.screw, self.motor
        elec = motor.rotor_teeth * screw.motor_angle(s_cmd - s)  # electrical lag [rad]
        lost = np.abs(elec) > math.pi / 2
        elec = np.clip(elec, -math.pi / 2, math.pi / 2)
        t_max = self.pullout_torque(screw.motor_angle(sd))
        force = 2.0 * math.pi * t_max * np.sin(elec) * screw.efficiency / screw.lead
        return force - self.rail_friction_force(sd), lost
