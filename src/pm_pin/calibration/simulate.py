"""Simulated machines and measurements, by a path independent of the fit's model.

A test of a calibration is only as good as the independence of its data: if the
simulated measurements came from the very closed form the fit uses, a wrong
formula in both would go unnoticed. Here the **true machine** is the Pinocchio
closed-chain model loaded from the URDF + closure YAML generated for the
as-built parameters (:class:`~pm_pin.psus.model.PsusModel`): its orientation for
given travels is found by Newton on the loop-closure equations in Pinocchio's
kinematics, sharing no code with :mod:`pm_pin.psus.closed_form` beyond the
description generator.

The story of one simulated measurement:

1. the controller, which knows only the design, commands joints
   q = IK_design(R_target) - z_design for a target orientation;
2. the sliders reach q plus a random error of ``sigma_joint`` per joint (lead
   error, backlash, a lost microstep: what the step count does not see), at the
   travels s = q + error + z_true of the true machine;
3. the platform settles where the true machine's closures put it, R_true;
4. the instrument reports R_true times a random rotation with
   ``sigma_angle`` per axis (or the two tilts of R_true plus ``sigma_angle``
   each), and the joint readings q (the step counts).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pm_pin.calibration.measurements import Measurements, tilts
from pm_pin.calibration.model import ErrorModel, Tolerances
from pm_pin.errors import InvalidArgument
from pm_pin.psus.mechanism import Mechanism
from pm_pin.psus.params import MechanismParams
from pm_pin.rotations import exp_so3

FloatArray = NDArray[np.float64]


def random_machine(
    rng: np.random.Generator,
    nominal: MechanismParams | None = None,
    tolerances: Tolerances | None = None,
) -> MechanismParams:
    """A machine as built: every parameter of the error model uniform within +-tolerance."""
    model = ErrorModel(nominal, tolerances)
    x = rng.uniform(-1.0, 1.0, len(model)) * model.scale
    return model.params(x)


class SimulatedMachine:
    """A true machine to measure (module docstring).

    Args:
        true_params: The machine as built.
        design: What the controller believes (default: ``true_params.nominal()``).
    """

    def __init__(self, true_params: MechanismParams, design: MechanismParams | None = None):
        self.true_params = true_params
        self.design = true_params.nominal() if design is None else design
        self._design = Mechanism(self.design)
        self._true = Mechanism(true_params)
        self.cm = self._true.pinocchio()  # the independent model: Pinocchio on the URDF

    def commanded_joints(self, R_target: ArrayLike) -> FloatArray:
        """Joints [m] the design controller commands for target orientations, (N, 3)."""
        s = self._design.ik(np.asarray(R_target, dtype=float).reshape(-1, 3, 3))
        return s - np.asarray(self.design.slider_zero_offset)

    def true_orientation(self, joints: ArrayLike, R_hint: ArrayLike | None = None) -> FloatArray:
        """Where the true machine's platform sits for joint positions q [m] (N, 3): (N, 3, 3).

        Solved on the Pinocchio model (closed-loop FK from a configuration near
        ``R_hint``, the target, default home).
        """
        q = np.asarray(joints, dtype=float).reshape(-1, 3)
        s = q + np.asarray(self.true_params.slider_zero_offset)
        hints = (
            np.broadcast_to(np.eye(3), (len(q), 3, 3))
            if R_hint is None
            else np.asarray(R_hint, dtype=float).reshape(-1, 3, 3)
        )
        out = np.empty((len(q), 3, 3))
        cm = self.cm
        for k in range(len(q)):
            guess = cm.ik(hints[k], check_limits=False)
            qk = cm.fk_travels(s[k], guess=guess)
            out[k] = cm.platform_rotation(qk)
        return out

    def measure(
        self,
        R_target: ArrayLike,
        rng: np.random.Generator,
        sigma_joint: float = 0.05e-3,
        sigma_angle: float = np.radians(0.01),
        kind: str = "rotation",
        holdout: ArrayLike | bool = False,
        outliers: dict[int, float] | None = None,
    ) -> Measurements:
        """Measure the poses the controller is sent to (module docstring).

        Args:
            R_target: Target orientations, (N, 3, 3).
            rng: Random generator (seeded for a reproducible run).
            sigma_joint: Joint error [m] (0.05 mm).
            sigma_angle: Instrument error per axis [rad] (0.01 deg).
            kind: ``"rotation"`` (laser tracker) or ``"tilt"`` (inclinometers).
            holdout: Poses to mark hold-out.
            outliers: Pose index -> extra error [rad] added to that pose's
                measurement (a bumped target, a misread), to test robustness.
        """
        if kind not in ("rotation", "tilt"):
            raise InvalidArgument("kind", f"must be 'rotation' or 'tilt', got {kind!r}")
        Rt = np.asarray(R_target, dtype=float).reshape(-1, 3, 3)
        q_cmd = self.commanded_joints(Rt)
        n = len(q_cmd)
        q_real = q_cmd + rng.normal(0.0, sigma_joint, (n, 3))
        R_true = self.true_orientation(q_real, Rt)
        noise = rng.normal(0.0, sigma_angle, (n, 3))
        for k, extra in (outliers or {}).items():
            d = rng.normal(size=3)
            noise[k] += extra * d / np.linalg.norm(d)
        if kind == "rotation":
            R_meas = exp_so3(noise) @ R_true
            return Measurements.from_rotations(q_cmd, R_meas, sigma_joint, sigma_angle, holdout)
        t = tilts(R_true) + noise[:, :2]
        return Measurements.from_tilts(q_cmd, t, sigma_joint, sigma_angle, holdout)
