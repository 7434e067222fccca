"""What sizing, planning and the workspace ask of a mechanism: one protocol, two engines.

:class:`MechanismModel` is the interface; a motion reaches it as tool-frame
poses with their twists (:class:`PoseMotion`), so a timed trajectory and a
path's derivatives (s' = 1, s'' = 0) go through the same call:

- the task rows: the commanded part of the tool frame's twist, in task order
  (X Y Z: the origin's linear velocity in the world [m/s]; A B C: the
  angular velocity in the world [rad/s]);
- :meth:`MechanismModel.ik_poses`: actuated values of a batch of poses with
  a validity mask (nothing raised for a pose out of reach);
- :meth:`MechanismModel.fk_path`: poses along actuated values from a guess
  (the assembly mode of the guess, kept along the path);
- :meth:`MechanismModel.motion`: actuated positions, rates, accelerations and
  efforts (constrained inverse dynamics, gravity and every body's inertia)
  of a pose motion; the efforts are affine in (s'', s'^2) along a path, which
  is what time-optimal planning needs (:func:`path_efforts`);
- :meth:`MechanismModel.conditioning`: type I and type II condition numbers
  from the constraint Jacobians, and the sign of the assembly determinant;
- :meth:`MechanismModel.actuation_jacobian`: actuated rates per task row;
- :meth:`MechanismModel.effective_inertia`, ``payload_kg``, the ranges.

Implementations: :class:`pm_pin.machine.engines.ChainEngine` (any machine
file, through the chain's solvers and Pinocchio) and
:class:`pm_pin.machine.engines.PaperEngine` (the 3-PSU/S closed form).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


@dataclass(frozen=True)
class PoseMotion:
    """Tool-frame poses with their twists and twist rates, N samples (SI, world frame).

    Attributes:
        position: Origin [m], (N, 3).
        R: Orientation, (N, 3, 3).
        velocity, omega: Linear [m/s] and angular [rad/s] velocity, (N, 3).
        acceleration, omega_dot: Linear (classical) [m/s^2] and angular
            [rad/s^2] acceleration, (N, 3).
    """

    position: FloatArray
    R: FloatArray
    velocity: FloatArray
    omega: FloatArray
    acceleration: FloatArray
    omega_dot: FloatArray

    def __len__(self) -> int:
        return len(self.position)

    @classmethod
    def at_rest(cls, position: FloatArray, R: FloatArray) -> PoseMotion:
        """Poses held still (velocities and accelerations zero)."""
        z = np.zeros_like(np.asarray(position, dtype=float))
        return cls(np.asarray(position, float), np.asarray(R, float), z, z, z, z)

    def twist_rows(self, pos_rows: list[int], rotation: bool) -> tuple[FloatArray, FloatArray]:
        """The commanded rows of the twist and its rate: (N, n_rows) each."""
        v = [self.velocity[:, pos_rows]]
        a = [self.acceleration[:, pos_rows]]
        if rotation:
            v.append(self.omega)
            a.append(self.omega_dot)
        return np.concatenate(v, axis=1), np.concatenate(a, axis=1)


@dataclass(frozen=True)
class ActuatorMotion:
    """Actuated joints along a motion, N samples, n_actuated axes.

    Attributes:
        position: Machine values [m] or [rad], (N, na).
        rate: [m/s] or [rad/s]; acceleration: [m/s^2] or [rad/s^2], (N, na).
        effort: Actuator force [N] or torque [N m] along the joint axis, (N, na).
    """

    position: FloatArray
    rate: FloatArray
    acceleration: FloatArray
    effort: FloatArray


@dataclass(frozen=True)
class Conditioning:
    """Singularity measures of N poses.

    Attributes:
        type1: Type I (actuation) condition number: cond of [G; J_task], the
            closures and the task rows over every joint rate (inf: the
            actuators can move with the tool frame locked, or cannot move it), (N,).
        type2: Type II (constraint) condition number: cond of the passive block
            G_p of the closure Jacobian (inf: the tool frame can move with the
            actuators locked), (N,).
        det_sign: Sign of det G_p (the assembly mode; 0 where undefined), (N,).
    """

    type1: FloatArray
    type2: FloatArray
    det_sign: NDArray[np.int8]


@runtime_checkable
class MechanismModel(Protocol):
    """The mechanism as sizing, planning and the workspace see it (module docstring).

    Attributes:
        name: A label.
        task: Task letters (LinuxCNC order), e.g. ``("X", "Y", "Z")``.
        n_actuated: Number of actuated joints.
        lower, upper: Actuator position limits (machine values) [m] or [rad], (na,).
        payload_kg: The payload [kg].
    """

    name: str
    task: tuple[str, ...]
    n_actuated: int
    lower: FloatArray
    upper: FloatArray
    payload_kg: float

    def units(self) -> list[str]:
        """Display unit per actuator, ``"mm"`` or ``"deg"``."""
        ...

    def home_pose(self) -> tuple[FloatArray, FloatArray]:
        """Tool frame position [m] and rotation at home."""
        ...

    def ik_poses(self, position: FloatArray, R: FloatArray) -> tuple[FloatArray, BoolArray]:
        """Actuated values (N, na) of N poses and whether each was solved (N,).

        Unsolved rows are NaN. Samples are solved in order, each from the last
        solution (a path's continuation), the first from home.
        """
        ...

    def fk_path(
        self, actuated: FloatArray, guess: tuple[FloatArray, FloatArray] | None = None
    ) -> tuple[FloatArray, FloatArray]:
        """Poses (position (N, 3) [m], R (N, 3, 3)) along actuated values (N, na).

        Raises:
            ConvergenceError: a sample not solved in the guess's assembly mode.
        """
        ...

    def motion(self, poses: PoseMotion) -> ActuatorMotion:
        """Actuated motion and efforts (constrained inverse dynamics) of a pose motion.

        Raises:
            InfeasibleMotion: a pose out of reach or singular (the sample and why).
        """
        ...

    def conditioning(self, position: FloatArray, R: FloatArray) -> Conditioning:
        """Type I / type II condition numbers at N poses (inf where not solved)."""
        ...

    def actuation_jacobian(self, position: FloatArray, R: FloatArray) -> FloatArray:
        """Actuated rates per task row, (N, na, n_task): dq_a/dt = J x_dot."""
        ...

    def effective_inertia(self) -> FloatArray:
        """Per actuator, the load inertia it feels at home [kg] or [kg m^2], (na,)."""
        ...


class InfeasibleMotion(ValueError):
    """A motion the mechanism cannot follow: out of reach or singular at a sample.

    Attributes:
        sample: The first sample that fails (0-based).
        reason: ``"unreachable"`` or ``"singular"``.
    """

    def __init__(self, sample: int, reason: str, detail: str) -> None:
        self.sample, self.reason = sample, reason
        super().__init__(f"sample {sample}: {detail}")


def path_efforts(
    model: MechanismModel,
    position: FloatArray,
    R: FloatArray,
    dp: FloatArray,
    w: FloatArray,
    dp_s: FloatArray,
    w_s: FloatArray,
) -> tuple[ActuatorMotion, FloatArray, FloatArray, FloatArray]:
    """Along a path: the actuated motion at s' = 1, s'' = 0, and the effort's coefficients.

    Along a fixed path with tool-frame derivatives per unit path parameter
    (dp, w: linear and angular; dp_s, w_s: their derivatives), the twist is
    (dp, w) s' and its rate (dp, w) s'' + (dp_s, w_s) s'^2, so each effort is
    F = F_u s'' + F_x s'^2 + F_0: three passes of :meth:`MechanismModel.motion`
    (at rest, u = 1, x = 1) give them exactly.

    Returns:
        (motion at x = 1, u = 0: position, d1 = dq_a/ds as ``rate``, d2 =
        d2q_a/ds2 as ``acceleration``), F_u, F_x, F_0, each (N, na).
    """
    z = np.zeros_like(dp)
    rest = model.motion(PoseMotion(position, R, z, z, z, z))
    du = model.motion(PoseMotion(position, R, z, z, dp, w))
    dx = model.motion(PoseMotion(position, R, dp, w, dp_s, w_s))
    return dx, du.effort - rest.effort, dx.effort - rest.effort, rest.effort
