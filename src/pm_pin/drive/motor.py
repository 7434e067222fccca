"""Hybrid stepper motors: torque constant, pull-out torque against speed, presets.

Two phases, 50 rotor teeth, 200 full steps per revolution; see
:class:`StepperMotor` for the model and its documented limits.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pm_pin.drive._presets import Presets

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class StepperMotor:
    """A two-phase hybrid stepper motor, from its datasheet values.

    The model (per phase, sinusoidal commutation by a current-chopping drive):

    - the datasheet's holding torque T_H is with both phases at the rated
      current I_rated (full-step position); with sine microstepping the
      torque vector has the amplitude of one phase's peak current, so the
      torque per ampere of peak phase current is
      k_1 = T_H / (sqrt(2) I_rated) [N m/A], and the back-EMF amplitude per
      phase is k_1 omega [V] (the same constant in SI units);
    - at shaft speed omega the electrical frequency is omega_e = N_r omega,
      N_r = full_steps / 4 rotor teeth (50 for 200 steps/rev);
    - the drive puts at most the supply voltage V across a phase,
      |E + (R + j omega_e L) I| <= V, and at most its peak current setting
      I_max through it (:attr:`pm_pin.drive.Drive.current_setting`: a driver
      set to the rated current as its *peak* gives I_max = I_rated and T_H /
      sqrt(2) at standstill; set to it as *RMS*, I_max = sqrt(2) I_rated and
      T_H);
    - the torque available is the largest k_1 Re(I) that both bounds allow
      (the pull-out torque), found in closed form: each bound is a disk in
      the plane of the current phasor, the largest Re over their
      intersection lies at one disk's own maximum or at a crossing point of
      the two circles.

    So the torque is flat up to a corner speed of order V / (2 L I) full steps
    per second and then falls roughly as 1 / omega.

    Limits of the model: no mid-band resonance or instability (real motors
    lose torque or stall in resonance bands, which depend on the load and the
    drive's damping: avoid them by testing), no detent torque, no iron or
    eddy losses, no thermal derating, and an ideal chopper (no dead time).
    Microstepping does not raise torque; the torque of one microstep is only
    T_H sin(90 deg / microsteps) (:meth:`microstep_torque`).

    Attributes:
        name: Label.
        holding_torque: T_H, both phases at the rated current [N m].
        rated_current: Per phase [A], the datasheet's: the DC current of the
            holding-torque test (both phases on), which is also its RMS value.
        resistance: Per phase [ohm].
        inductance: Per phase [H].
        rotor_inertia: [kg m^2].
        full_steps: Full steps per revolution (200 for 1.8 deg motors).
        source: Where the numbers come from.
    """

    name: str
    holding_torque: float
    rated_current: float
    resistance: float
    inductance: float
    rotor_inertia: float
    full_steps: int = 200
    source: str = ""

    def __post_init__(self) -> None:
        for name in (
            "holding_torque",
            "rated_current",
            "resistance",
            "inductance",
            "rotor_inertia",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"motor {self.name!r}: {name} must be > 0, got {value!r}")

    @property
    def torque_constant(self) -> float:
        """k_1 = T_H / (sqrt(2) I_rated) [N m/A] per ampere of peak phase current.

        Also the back-EMF constant per phase [V s/rad].
        """
        return self.holding_torque / (math.sqrt(2.0) * self.rated_current)

    @property
    def rotor_teeth(self) -> int:
        """N_r = full_steps / 4 (50 for a 200-step motor)."""
        return self.full_steps // 4

    def corner_speed(self, supply_voltage: float) -> float:
        """Order-of-magnitude corner speed V / (2 L I) [full steps/s] (documentation aid)."""
        return supply_voltage / (2.0 * self.inductance * self.rated_current)

    def pullout_torque(
        self, speed: ArrayLike, supply_voltage: float, peak_current: float | None = None
    ) -> FloatArray:
        """Torque available [N m] at shaft speed ``speed`` [rad/s] (sign ignored).

        Args:
            speed: Shaft speed [rad/s], any shape.
            supply_voltage: Drive supply voltage V [V].
            peak_current: The drive's peak phase current I_max [A] (default the
                rated current: a driver set to it as peak;
                :meth:`pm_pin.drive.Drive.pullout_torque` passes its setting).
        """
        if not (math.isfinite(supply_voltage) and supply_voltage > 0):
            raise ValueError(f"supply voltage must be > 0 V, got {supply_voltage!r}")
        i_max = self.rated_current if peak_current is None else float(peak_current)
        if not (math.isfinite(i_max) and i_max > 0):
            raise ValueError(f"peak current must be > 0 A, got {peak_current!r}")
        w = np.abs(np.asarray(speed, dtype=float))
        k = self.torque_constant
        E = k * w  # back-EMF amplitude [V]
        X = self.rotor_teeth * w * self.inductance
        Z = np.hypot(self.resistance, X)
        # current phasor I = x + j y (x makes torque); |E + Z I| <= V is the disk of
        # centre c = -E / Z and radius rho = V / |Z|; |I| <= i_max the disk at 0.
        cx = -E * self.resistance / Z**2
        cy = E * X / Z**2
        rho = supply_voltage / Z
        best_v = cx + rho  # the voltage disk's own largest x, at (cx + rho, cy)
        ok_v = best_v**2 + cy**2 <= i_max**2 * (1.0 + 1e-12)
        ok_i = (i_max - cx) ** 2 + cy**2 <= rho**2 * (1.0 + 1e-12)  # (i_max, 0) in the disk
        d = np.hypot(cx, cy)
        with np.errstate(divide="ignore", invalid="ignore"):
            x0 = (d**2 + i_max**2 - rho**2) / (2.0 * d)  # along 0 -> c
            h = np.sqrt(np.maximum(i_max**2 - x0**2, 0.0))
            ux, uy = cx / d, cy / d
            cross = x0 * ux + h * np.abs(uy)  # the crossing point with the larger x
        x = np.where(ok_i, i_max, np.where(ok_v, best_v, cross))
        feasible = d <= rho + i_max  # the disks meet: some current is possible
        T = np.where(feasible, k * np.maximum(x, 0.0), 0.0)
        return T.reshape(w.shape)

    def microstep_torque(self, microsteps: int) -> float:
        """Incremental torque [N m] of a single microstep: T_H sin(90 deg / microsteps)."""
        return self.holding_torque * math.sin(math.pi / 2.0 / microsteps)


#: Motor presets, each with its source. Values per phase.
MOTORS: Presets[StepperMotor] = Presets(
    "motor",
    {
        "nema17-42byg228": StepperMotor(
            "nema17-42byg228",
            holding_torque=0.196,
            rated_current=0.4,
            resistance=30.0,
            inductance=0.023,
            rotor_inertia=22e-7,
            source="Mosaic Industries STEPMOT-1 (42BYG228) specification page: 2000 g cm, "
            "12 V 400 mA, 30 ohm, 23 mH, 22 g cm^2 (a unipolar 6-wire motor, one half-winding)",
        ),
        "nema17-17hs19-2004s1": StepperMotor(
            "nema17-17hs19-2004s1",
            holding_torque=0.59,
            rated_current=2.0,
            resistance=1.4,
            inductance=0.0030,
            rotor_inertia=82e-7,
            source="STEPPERONLINE 17HS19-2004S1 listing: 59 N cm, 2.0 A, 1.4 ohm; 3.0 mH and "
            "82 g cm^2 as printed on the vendor's datasheet (check your unit's sheet)",
        ),
        "nema23-23cs22c-400z": StepperMotor(
            "nema23-23cs22c-400z",
            holding_torque=2.2,
            rated_current=4.0,
            resistance=0.41,
            inductance=0.0020,
            rotor_inertia=480e-7,
            source="Cloudray 23CS22C-400Z manual: 2.2 N m, 4.0 A, 0.41 ohm, 2.0 mH; rotor "
            "inertia not given there, 480 g cm^2 assumed (typical of 76 mm NEMA 23 motors)",
        ),
    },
)
