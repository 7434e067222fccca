"""A machine: a closed chain with task coordinates, actuator limits and drives.

:class:`Machine` loads a machine file (:mod:`pm_pin.machine.file`), the
chain it names (:class:`~pm_pin.chain.ChainModel`, without meshes), and
converts between task coordinates and actuated values through the chain's
own solvers:

- **task -> pose**: X Y Z [m] are the tool frame's origin, A B C [rad] its
  orientation R = Rz(C) Ry(B) Rx(A); coordinates not in the task keep their
  home value (the tool frame's pose at home).
- **IK** (:meth:`Machine.ik`): closed-loop IK of the tool frame
  (:meth:`pm_pin.chain.ChainModel.ik`) on the commanded part of the pose:
  position only for a machine without A B C, orientation only for one
  without X Y Z, both for X Y Z A B C. A planar subset (X Y) commands the
  position with Z at its home value (the plane's normal row is then
  redundant, and the chain's solver steps on the independent rows).
- **FK** (:meth:`Machine.fk`): closed-loop FK of the actuated values from a
  guess (the assembly mode), then the tool frame's pose in task coordinates.
- **Machine values**: an actuated value is the URDF joint value plus the
  actuator's ``offset`` (e.g. a slider's travel from its rail start where the
  URDF counts from home), in m or rad.

:meth:`Machine.verify` is the acceptance check: the mobility report at home
(DOF by the closure Jacobian's rank, idle motions apart, equal to the number
of actuators; nothing uncontrolled), the home in task coordinates and the
home actuated values consistent (FK of one gives the other and IK of the other
gives the one, to :data:`HOME_TOL_MM` mm and :data:`HOME_TOL_DEG` deg), the home
within the limits, and the position coordinates outside the task fixed (the
orientation of a machine without A B C is reported: a delta keeps it).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from pm_pin.chain.mobility import mobility_report
from pm_pin.chain.model import ChainModel
from pm_pin.errors import DescriptionError, JointLimitViolation
from pm_pin.machine.file import LETTER_UNIT, ActuatorSpec, MachineSpec, load_machine_spec
from pm_pin.validate import finite_array

FloatArray = NDArray[np.float64]

#: Home consistency tolerances: task and actuated values, position [mm] and angle [deg].
HOME_TOL_MM = 1e-9
HOME_TOL_DEG = 1e-9
#: Closure and task residual the machine's IK and FK solve to [m or rad]: below the chain's
#: default (1e-12), so that a round trip ik -> fk agrees to far better than 1e-9 mm.
SOLVE_TOL = 1e-14
#: How far [mm] a position coordinate outside the task may move in the verify sweep.
FIXED_TOL = 1e-9


def rpy_matrix(a: float, b: float, c: float) -> FloatArray:
    """R = Rz(c) Ry(b) Rx(a) for angles [rad] about the world's X, Y, Z."""
    return np.asarray(pin.rpy.rpyToMatrix(float(a), float(b), float(c)))


def matrix_rpy(R: ArrayLike) -> FloatArray:
    """(a, b, c) [rad] with R = Rz(c) Ry(b) Rx(a); b in [-pi/2, pi/2]."""
    return np.asarray(pin.rpy.matrixToRpy(np.asarray(R, dtype=float)))


@dataclass(frozen=True)
class Limits:
    """Per actuator, machine values (SI): position, velocity and acceleration limits."""

    lower: FloatArray
    upper: FloatArray
    max_velocity: FloatArray
    max_acceleration: FloatArray


class Machine:
    """A machine file loaded with its chain (module docstring).

    Attributes:
        spec: The parsed machine file (:class:`~pm_pin.machine.file.MachineSpec`).
        cm: The chain (payload added to the tool frame's body).
        name, task, tool_frame: From the file.
        actuators: Per actuated joint (``name_mot`` order).
        limits: :class:`Limits` of the machine values.
        home_task: Home in task coordinates, SI (m, rad), (n_task,).
        home_actuated: Home machine values (m or rad), (n_actuated,).
    """

    def __init__(self, spec: MachineSpec, cm: ChainModel) -> None:
        self.spec, self.cm = spec, cm
        self.name, self.task, self.tool_frame = spec.name, spec.task, spec.tool_frame
        where = str(spec.path)
        names = [a.joint for a in spec.actuators]
        if tuple(names) != tuple(cm.actuated_names):
            raise DescriptionError(
                f"{where}: [[actuator]] joints",
                f"must be the closure YAML's name_mot in its order, {list(cm.actuated_names)}; "
                f"got {names}",
            )
        for n, a in enumerate(spec.actuators, 1):
            short = cm.model.joints[cm.model.getJointId(a.joint)].shortname()
            kind = "prismatic" if short.startswith("JointModelP") else "revolute"
            if kind != a.kind:
                unit = "mm" if kind == "prismatic" else "deg"
                raise DescriptionError(
                    f"{where}: actuator {n}.joint",
                    f"{a.joint!r} is a {kind} joint in the URDF: write its keys in _{unit}",
                )
            if a.drive.joint_kind != kind:
                raise DescriptionError(
                    f"{where}: actuator {n}.drive",
                    f"a {a.drive.joint_kind} drive on the {kind} joint {a.joint!r}",
                )
        if not cm.model.existFrame(spec.tool_frame):
            raise DescriptionError(
                f"{where}: machine.tool_frame",
                f"{spec.tool_frame!r} is not a frame of {spec.urdf.name}",
            )
        self._fid = int(cm.model.getFrameId(spec.tool_frame))
        self.actuators: tuple[ActuatorSpec, ...] = spec.actuators
        self._offset = np.array([a.offset for a in spec.actuators])
        self.limits = Limits(
            np.array([a.lower for a in spec.actuators]),
            np.array([a.upper for a in spec.actuators]),
            np.array([a.max_velocity for a in spec.actuators]),
            np.array([a.max_acceleration for a in spec.actuators]),
        )
        self.home_task = np.array(spec.home_task)
        self.home_actuated = np.array([a.home for a in spec.actuators])
        if spec.payload > 0:
            frame = cm.model.frames[self._fid]
            point = pin.Inertia(spec.payload, frame.placement.translation, np.zeros((3, 3)))
            cm.model.inertias[frame.parentJoint] = cm.model.inertias[frame.parentJoint] + point
        self._pos_rows = [i for i, k in enumerate("XYZ") if k in self.task]
        self._has_rotation = "A" in self.task
        p0, R0 = self.frame_pose(cm.q_home)
        self._rest_position, self._rest_rotation = p0, R0  # uncommanded coordinates

    # ------------------------------------------------------------------ loading
    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Machine:
        """Load a machine file and its chain.

        Raises:
            DescriptionError: the file, or the chain it names, is refused
                (the message names the file and the key or element).
        """
        spec = load_machine_spec(path)
        cm = ChainModel.from_files(spec.urdf, spec.closures, meshes=False)
        return cls(spec, cm)

    @property
    def n_actuated(self) -> int:
        """Number of actuated joints."""
        return len(self.actuators)

    def units(self) -> list[str]:
        """Display unit per actuator: ``"mm"`` or ``"deg"``."""
        return ["mm" if a.kind == "prismatic" else "deg" for a in self.actuators]

    def task_units(self) -> list[str]:
        """Display unit per task letter."""
        return [LETTER_UNIT[k] for k in self.task]

    # ------------------------------------------------------------- conversions
    def to_joint(self, actuated: ArrayLike) -> FloatArray:
        """URDF joint values [m] or [rad] of machine values: value - offset."""
        return finite_array(actuated, "actuated values", (self.n_actuated,)) - self._offset

    def from_joint(self, joint_values: ArrayLike) -> FloatArray:
        """Machine values of URDF joint values: value + offset."""
        return np.asarray(joint_values, dtype=float) + self._offset

    def frame_pose(self, q: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Tool frame position [m] and rotation (3, 3) at configuration q."""
        qv = self.cm.check_configuration(q)
        pin.forwardKinematics(self.cm.model, self.cm.data, qv)
        M = pin.updateFramePlacement(self.cm.model, self.cm.data, self._fid)
        return np.array(M.translation), np.array(M.rotation)

    def pose_to_task(self, position: ArrayLike, rotation: ArrayLike) -> FloatArray:
        """Task coordinates (SI) of a tool frame pose."""
        p = np.asarray(position, dtype=float)
        out = [float(p[i]) for i in self._pos_rows]
        if self._has_rotation:
            out += [float(x) for x in matrix_rpy(rotation)]
        return np.array(out)

    def task_to_pose(self, task: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Tool frame pose (position [m], rotation) of task coordinates (SI); the
        coordinates outside the task at their home value."""
        t = self.check_task(task)
        p = self._rest_position.copy()
        for k, i in enumerate(self._pos_rows):
            p[i] = t[k]
        R = self._rest_rotation
        if self._has_rotation:
            R = rpy_matrix(*t[len(self._pos_rows) :])
        return p, R

    def check_task(self, task: ArrayLike, name: str = "task") -> FloatArray:
        """Task coordinates as a finite (n_task,) array, else InvalidArgument."""
        return finite_array(task, name, (len(self.task),))

    # ------------------------------------------------------------------ IK / FK
    def ik_q(
        self, task: ArrayLike, guess: ArrayLike | None = None, tol: float = SOLVE_TOL
    ) -> FloatArray:
        """Full configuration q for task coordinates (SI), from ``guess`` (default: home)."""
        p, R = self.task_to_pose(task)
        position = p if self._pos_rows else None
        rotation = R if self._has_rotation else None
        return self.cm.ik(self.tool_frame, position, rotation, guess=guess, tol=tol)

    def ik(
        self, task: ArrayLike, guess: ArrayLike | None = None, tol: float = SOLVE_TOL
    ) -> FloatArray:
        """Machine values [m] or [rad] for task coordinates (SI: m, rad).

        Raises:
            ConvergenceError: no solution from the guess in its working mode
                (out of reach, or at a singularity).
        """
        return self.from_joint(self.cm.actuated(self.ik_q(task, guess, tol)))

    def fk_q(
        self, actuated: ArrayLike, guess: ArrayLike | None = None, tol: float = SOLVE_TOL
    ) -> FloatArray:
        """Full configuration q for machine values, in the assembly mode of ``guess``."""
        return self.cm.fk(self.to_joint(actuated), guess, tol=tol)

    def fk(
        self, actuated: ArrayLike, guess: ArrayLike | None = None, tol: float = SOLVE_TOL
    ) -> FloatArray:
        """Task coordinates (SI) for machine values [m] or [rad].

        Raises:
            ConvergenceError: no assembly in the guess's mode.
        """
        return self.pose_to_task(*self.frame_pose(self.fk_q(actuated, guess, tol)))

    def check_limits(self, actuated: ArrayLike, tol: float = 1e-12) -> None:
        """Raise :class:`~pm_pin.errors.JointLimitViolation` for the first machine value
        outside its actuator's min..max."""
        x = finite_array(actuated, "actuated values", (self.n_actuated,))
        bad = np.flatnonzero((x < self.limits.lower - tol) | (x > self.limits.upper + tol))
        if bad.size:
            k = int(bad[0])
            raise JointLimitViolation(
                self.actuators[k].joint,
                float(x[k]),
                float(self.limits.lower[k]),
                float(self.limits.upper[k]),
            )

    # ------------------------------------------------------------------ verify
    def verify(self) -> dict[str, Any]:
        """The mobility report at home and the home checks; ``report["verified"]``.

        Keys beyond :func:`~pm_pin.chain.mobility_report`'s: ``dof`` (rank DOF
        less idle motions), ``home_fk_error_mm`` / ``home_fk_error_deg`` (FK of
        the home actuated values against the home task), ``home_ik_error``
        (IK of the home task against the home actuated values, mm or deg),
        ``home_within_limits``, ``uncommanded_motion_mm`` (largest move of a
        position coordinate outside the task over small actuator moves: must be
        0), ``orientation_change_deg`` (the same for the orientation of a
        machine without A B C: reported, not required: a five-bar's pin turns,
        a delta's effector does not), ``problems`` (what failed, in words).
        """
        from pm_pin.errors import ConvergenceError

        cm = self.cm
        problems: list[str] = []
        try:
            q_home = self.fk_q(self.home_actuated)
        except ConvergenceError as exc:
            q_home = np.array(cm.q_home)
            problems.append(f"the home actuated values do not assemble: {exc}")
        report = mobility_report(cm, q_home)
        dof = int(report["jacobian_dof"] - report["idle_dof"])
        report["dof"] = dof
        if dof != self.n_actuated or report["uncontrolled_dof"]:
            problems.append(
                f"{dof} DOF (rank of the closure Jacobian, idle motions apart) and "
                f"{report['uncontrolled_dof']} uncontrolled, for {self.n_actuated} actuators"
            )
        scale = np.array([1e3 if u == "mm" else 180.0 / math.pi for u in self.task_units()])
        task_home = self.pose_to_task(*self.frame_pose(q_home))
        err = np.abs(task_home - self.home_task) * scale
        pos = np.array([u == "mm" for u in self.task_units()])
        report["home_fk_error_mm"] = float(np.max(err[pos], initial=0.0))
        report["home_fk_error_deg"] = float(np.max(err[~pos], initial=0.0))
        if report["home_fk_error_mm"] > HOME_TOL_MM or report["home_fk_error_deg"] > HOME_TOL_DEG:
            problems.append(
                "FK of the home actuated values is not the home task: "
                + ", ".join(
                    f"{k} {t * s:.9g} {u} (file {h * s:.9g})"
                    for k, t, h, s, u in zip(
                        self.task, task_home, self.home_task, scale, self.task_units(), strict=True
                    )
                )
            )
        ascale = np.array([1e3 if u == "mm" else 180.0 / math.pi for u in self.units()])
        try:
            qa = self.ik(self.home_task, q_home)
            report["home_ik_error"] = float(np.max(np.abs(qa - self.home_actuated) * ascale))
        except ConvergenceError as exc:
            report["home_ik_error"] = math.inf
            problems.append(f"IK of the home task does not converge: {exc}")
        if report["home_ik_error"] > max(HOME_TOL_MM, HOME_TOL_DEG):
            problems.append(
                f"IK of the home task is {report['home_ik_error']:.3g} (mm or deg) from the "
                "home actuated values"
            )
        inside = bool(
            np.all(self.home_actuated >= self.limits.lower)
            and np.all(self.home_actuated <= self.limits.upper)
        )
        report["home_within_limits"] = inside
        if not inside:
            problems.append("the home actuated values are outside the limits")
        moved_mm, turned_deg = self._uncommanded_motion(q_home)
        report["uncommanded_motion_mm"] = moved_mm
        report["orientation_change_deg"] = turned_deg
        if moved_mm > FIXED_TOL:
            problems.append(
                f"a position coordinate outside the task {list(self.task)} moves by "
                f"{moved_mm:.3g} mm when the actuators move: it cannot be held at its home value"
            )
        if report["closure_residual"] > 1e-9:
            problems.append(f"the chain does not close at home ({report['closure_residual']:.3g})")
        report["problems"] = problems
        report["verified"] = not problems
        return report

    def _uncommanded_motion(self, q_home: FloatArray) -> tuple[float, float]:
        """Largest move of the position coordinates outside the task [mm], and of the
        orientation when A B C are not in the task [deg], when each actuator moves by
        1 % of its range about home either way (closed-loop FK)."""
        from pm_pin.errors import ConvergenceError

        p0, R0 = self.frame_pose(q_home)
        moved = turned = 0.0
        span = self.limits.upper - self.limits.lower
        free = [i for i in range(3) if i not in self._pos_rows]
        for k in range(self.n_actuated):
            for sign in (1.0, -1.0):
                qa = self.home_actuated.copy()
                qa[k] += sign * 0.01 * span[k]
                try:
                    p, R = self.frame_pose(self.fk_q(qa, q_home))
                except ConvergenceError:
                    continue
                if free:
                    moved = max(moved, float(np.max(np.abs(p[free] - p0[free]))) * 1e3)
                if not self._has_rotation:
                    turned = max(turned, math.degrees(float(np.linalg.norm(pin.log3(R0.T @ R)))))
        return moved, turned

    def __repr__(self) -> str:
        return (
            f"Machine({self.name!r}, task={''.join(self.task)}, "
            f"actuated={[a.joint for a in self.actuators]})"
        )


def load_machine(path: str | os.PathLike[str]) -> Machine:
    """:meth:`Machine.load` (a function for ``map`` and friends)."""
    return Machine.load(Path(path))
