"""Lead screws: trapezoidal (sliding nut) and ball screws.

Power screw torque and efficiency (Shigley's *Mechanical Engineering Design*,
ch. 8; vendor application notes such as Thomson's and NSK's screw catalogues):
raising a load, T = F d2/2 tan(lambda + rho'); lowering it,
T = F d2/2 tan(rho' - lambda); with F d2/2 tan(lambda) = F l / (2 pi),
T = F l / (2 pi eta) with eta = tan(lambda) / tan(lambda + rho'),
lambda = atan(l / (pi d2)), rho' = atan(mu / cos(alpha_n)), alpha_n = 15 deg for
a metric trapezoidal thread. Self-locking when lambda <= rho'. Reflected
inertia of a mass m on a screw of lead l: m (l / 2 pi)^2; a solid steel screw
of diameter D and length Ls: (pi / 32) rho Ls D^4.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pm_pin.drive._presets import Presets

FloatArray = NDArray[np.float64]

STEEL_DENSITY = 7850.0  # [kg/m^3]


@dataclass(frozen=True)
class LeadScrew:
    """A lead screw (trapezoidal, sliding nut) or ball screw.

    Attributes:
        name: Label.
        lead: Travel per revolution [m/rev] (pitch x number of starts).
        diameter: Nominal (outer) diameter [m].
        kind: ``"trapezoidal"`` or ``"ball"``.
        friction: Thread friction coefficient mu (trapezoidal; bronze or
            brass nut on greased steel about 0.1-0.15, POM about 0.1).
        thread_angle: Flank half-angle alpha_n [rad] (metric trapezoidal: 15 deg).
        ball_efficiency: Forward efficiency of a ball screw (about 0.9).
        ball_backdrive_efficiency: Reverse efficiency of a ball screw (about 0.8).
        preload_torque: Nut preload drag torque [N m].
        bearing_torque: Support-bearing drag torque [N m].
        length: Screw length for its inertia [m].
        density: Screw material density [kg/m^3].
        pitch: Thread pitch [m] of a trapezoidal screw (DIN 103: 2 mm for Tr8, 3 mm for
            Tr10 and Tr12); default: the lead, up to 2 mm (see :attr:`pitch_diameter`).
    """

    name: str
    lead: float
    diameter: float
    kind: Literal["trapezoidal", "ball"] = "trapezoidal"
    friction: float = 0.15
    thread_angle: float = math.radians(15.0)
    ball_efficiency: float = 0.9
    ball_backdrive_efficiency: float = 0.8
    preload_torque: float = 0.0
    bearing_torque: float = 0.005
    length: float = 0.25
    density: float = STEEL_DENSITY
    pitch: float | None = None

    def __post_init__(self) -> None:
        for name in ("lead", "diameter", "length", "density"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"screw {self.name!r}: {name} must be > 0, got {value!r}")
        if self.pitch is not None and not (
            math.isfinite(self.pitch) and 0 < self.pitch <= self.lead
        ):
            raise ValueError(
                f"screw {self.name!r}: pitch must be > 0 and at most the lead, got {self.pitch!r}"
            )
        if self.kind not in ("trapezoidal", "ball"):
            raise ValueError(f"screw kind must be 'trapezoidal' or 'ball', got {self.kind!r}")

    @property
    def pitch_diameter(self) -> float:
        """Mean thread diameter d2 [m]; d - P/2 for a trapezoidal thread of pitch P.

        P is :attr:`pitch` when given. Otherwise, as a multi-start thread's pitch is
        not known from the lead alone, P = min(lead, 2 mm), the pitch of Tr8 screws.
        """
        if self.kind == "ball":
            return self.diameter
        pitch = min(self.lead, 0.002) if self.pitch is None else self.pitch
        return self.diameter - pitch / 2.0

    @property
    def lead_angle(self) -> float:
        """lambda = atan(l / (pi d2)) [rad]."""
        return math.atan(self.lead / (math.pi * self.pitch_diameter))

    @property
    def friction_angle(self) -> float:
        """rho' = atan(mu / cos(alpha_n)) [rad] (0 for a ball screw)."""
        if self.kind == "ball":
            return 0.0
        return math.atan(self.friction / math.cos(self.thread_angle))

    @property
    def efficiency(self) -> float:
        """Forward efficiency (torque to force): tan(lambda) / tan(lambda + rho')."""
        if self.kind == "ball":
            return self.ball_efficiency
        lam, rho = self.lead_angle, self.friction_angle
        return math.tan(lam) / math.tan(lam + rho)

    @property
    def backdrive_efficiency(self) -> float:
        """Reverse efficiency (force to torque): tan(lambda - rho') / tan(lambda).

        Zero or negative means self-locking: the load cannot turn the screw.
        """
        if self.kind == "ball":
            return self.ball_backdrive_efficiency
        lam, rho = self.lead_angle, self.friction_angle
        return math.tan(lam - rho) / math.tan(lam)

    @property
    def self_locking(self) -> bool:
        """True when lambda <= rho': the load cannot back-drive the screw."""
        return self.kind == "trapezoidal" and self.lead_angle <= self.friction_angle

    @property
    def inertia(self) -> float:
        """Rotational inertia of the solid screw (pi / 32) rho Ls D^4 [kg m^2]."""
        return math.pi / 32.0 * self.density * self.length * self.diameter**4

    def reflected_inertia(self, mass: float) -> float:
        """Inertia [kg m^2] seen at the screw of a mass [kg] it drives: m (l / 2 pi)^2."""
        return mass * (self.lead / (2.0 * math.pi)) ** 2

    def motor_angle(self, travel: ArrayLike) -> FloatArray:
        """Screw angle [rad] for a nut travel [m]: 2 pi s / l."""
        return 2.0 * math.pi * np.asarray(travel, dtype=float) / self.lead

    def travel(self, angle: ArrayLike) -> FloatArray:
        """Nut travel [m] for a screw angle [rad]."""
        return np.asarray(angle, dtype=float) * self.lead / (2.0 * math.pi)

    def torque(self, force: ArrayLike, velocity: ArrayLike | float = 0.0) -> FloatArray:
        """Screw torque [N m] to push the nut with ``force`` [N] at ``velocity`` [m/s].

        Positive torque turns the screw so the nut moves in +s. Where the motor
        does work on the load (F v >= 0, or at rest: starting against the load)
        T = F l / (2 pi eta); where the load does work on the motor (F v < 0)
        T = F l eta' / (2 pi), which for a self-locking screw (eta' < 0) means
        the motor must still drive forwards. Preload and bearing drag oppose
        the motion (at rest they are added against the load).
        """
        F = np.asarray(force, dtype=float)
        v = np.broadcast_to(np.asarray(velocity, dtype=float), F.shape)
        ideal = F * self.lead / (2.0 * math.pi)
        driving = (F * v >= 0.0) | (v == 0.0)
        load = np.where(driving, ideal / self.efficiency, ideal * self.backdrive_efficiency)
        drag = self.preload_torque + self.bearing_torque
        direction = np.where(v != 0.0, np.sign(v), np.sign(F))
        return load + drag * direction


#: Screw presets: common 8 mm and 12 mm trapezoidal screws and 12/16 mm ball screws.
SCREWS: Presets[LeadScrew] = Presets(
    "lead screw",
    {
        "tr8x2": LeadScrew("tr8x2", lead=0.002, diameter=0.008, friction=0.15, length=0.25),
        "tr8x8": LeadScrew("tr8x8", lead=0.008, diameter=0.008, friction=0.15, length=0.25),
        "tr12x3": LeadScrew(
            "tr12x3", lead=0.003, diameter=0.012, friction=0.15, length=0.25, pitch=0.003
        ),
        "sfu1204": LeadScrew(
            "sfu1204", lead=0.004, diameter=0.012, kind="ball", length=0.25, preload_torque=0.01
        ),
        "sfu1605": LeadScrew(
            "sfu1605", lead=0.005, diameter=0.016, kind="ball", length=0.25, preload_torque=0.02
        ),
    },
)
