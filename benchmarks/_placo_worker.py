"""The placo side of benchmarks/core.py, run by the benchmark-only venv's Python.

Reads one JSON job per line on stdin, answers one JSON line on stdout:

- ``{"cmd": "setup", ...}``: load a robot (URDF text already stripped of meshes and
  with the closure YAML's joint replacements written as revolute chains), build two
  KinematicsSolvers on it (FK: closures hard, actuated joints masked; IK: closures
  hard and the frame task), floating base masked, limits off;
- ``{"cmd": "round", "robot": name}``: time warm FK and IK along the path and cold FK
  and IK from home. placo's ``solve`` is one QP step; for each target the number K of
  steps that brings |c| (and the pose error, for IK) to <= tol is found first in an
  untimed pass, then the timed call is exactly K x (update_kinematics + solve) from the
  same state, and its final residual is checked again (placo reports the error before
  its last step, so the residual is evaluated here, with pin.log6 for '6d' closures).
"""

from __future__ import annotations

import json
import sys
import tempfile
import time

import numpy as np
import pinocchio as pin
import placo

TOL = 1e-12
MAX_STEPS = 60


class Robot:
    def __init__(self, job: dict) -> None:
        with tempfile.NamedTemporaryFile("w", suffix=".urdf", delete=False) as fh:
            fh.write(job["urdf"])
        self.robot = robot = placo.RobotWrapper(fh.name, placo.Flags.ignore_collisions)
        robot.set_T_world_fbase(np.eye(4))
        self.closures = job["closures"]
        self.actuated = job["actuated"]
        for name, value in job["home"].items():
            robot.set_joint(name, value)
        robot.update_kinematics()
        self.q_home = np.array(robot.state.q)
        self.fk_solver = self._solver()
        for name in self.actuated:
            self.fk_solver.mask_dof(name)
        self.ik_solver = self._solver()
        self.frame = job["frame"]
        self.frame_task = self.ik_solver.add_frame_task(self.frame, np.eye(4))
        weight = 1.0
        self.frame_task.configure("target", "hard" if job["ik_hard"] else "soft", weight, weight)
        self.fk_path = np.array(job["fk_path"])
        self.fk_cold = np.array(job["fk_cold"])
        self.ik_path = [np.array(T) for T in job["ik_path"]]
        self.ik_cold = np.array(job["ik_cold"])

    def _solver(self) -> placo.KinematicsSolver:
        s = placo.KinematicsSolver(self.robot)
        s.mask_fbase(True)
        s.enable_joint_limits(False)
        s.enable_velocity_limits(False)
        for k, (kind, a, b, pos_axes, ori_axes) in enumerate(self.closures):
            if pos_axes:
                t = s.add_relative_position_task(a, b, np.zeros(3))
                t.configure(f"closure{k}", "hard", 1.0)
                t.mask.set_axises(pos_axes)
            if kind == "6d" and ori_axes:
                t = s.add_relative_orientation_task(a, b, np.eye(3))
                t.configure(f"closure{k}_rot", "hard", 1.0)
                t.mask.set_axises(ori_axes)
        return s

    def residual(self, pose: np.ndarray | None) -> float:
        r = self.robot
        r.update_kinematics()
        parts = []
        for kind, a, b, _, _ in self.closures:
            Ta, Tb = r.get_T_world_frame(a), r.get_T_world_frame(b)
            if kind == "3d":
                parts.append(Ta[:3, 3] - Tb[:3, 3])
            else:
                parts.append(pin.log6(pin.SE3(np.linalg.solve(Ta, Tb))).vector)
        if pose is not None:
            T = r.get_T_world_frame(self.frame)
            parts.append(pin.log6(pin.SE3(np.linalg.solve(pose, T))).vector)
        return float(np.linalg.norm(np.concatenate(parts)))

    def _steps(self, solver: placo.KinematicsSolver, pose: np.ndarray | None) -> int:
        """Untimed: the steps from the current state to |c| <= TOL (-1: not reached)."""
        for k in range(MAX_STEPS + 1):
            if self.residual(pose) <= TOL:
                return k
            if k == MAX_STEPS:
                break
            solver.solve(True)
        return -1

    def _timed(self, solver, pose, set_target) -> tuple[float, float, int]:
        robot = self.robot
        q0 = np.array(robot.state.q)
        set_target()
        K = self._steps(solver, pose)
        robot.state.q = q0.copy()
        set_target()
        steps = max(K, 1)
        t0 = time.perf_counter()
        for _ in range(steps):
            robot.update_kinematics()
            solver.solve(True)
        dt = time.perf_counter() - t0
        return dt, self.residual(pose), K

    def _fk_target(self, qa: np.ndarray):
        def apply() -> None:
            for name, v in zip(self.actuated, qa, strict=True):
                self.robot.set_joint(name, float(v))

        return apply

    def _ik_target(self, T: np.ndarray):
        def apply() -> None:
            self.frame_task.T_world_frame = T

        return apply

    def round(self, repeats: int) -> dict:
        out: dict[str, list] = {k: [] for k in ("fk_warm", "ik_warm", "fk_cold", "ik_cold")}
        res: dict[str, float] = {k: 0.0 for k in out}
        fails: dict[str, int] = {k: 0 for k in out}
        steps: dict[str, list] = {k: [] for k in out}

        def record(key, dt, r, K) -> None:
            out[key].append(dt)
            res[key] = max(res[key], r)
            steps[key].append(K)
            fails[key] += int(K < 0 or not r <= TOL)

        robot = self.robot
        # warm FK along the path, from the first sample's solution
        robot.state.q = self.q_home.copy()
        self._fk_target(self.fk_path[0])()
        self._steps(self.fk_solver, None)
        for qa in self.fk_path:
            record("fk_warm", *self._timed(self.fk_solver, None, self._fk_target(qa)))
        # warm IK along the path of poses (from the first pose's solution)
        robot.state.q = self.q_home.copy()
        self._ik_target(self.ik_path[0])()
        self._steps(self.ik_solver, self.ik_path[0])
        for T in self.ik_path:
            record("ik_warm", *self._timed(self.ik_solver, T, self._ik_target(T)))
        for _ in range(repeats):  # cold: from home each time
            robot.state.q = self.q_home.copy()
            record("fk_cold", *self._timed(self.fk_solver, None, self._fk_target(self.fk_cold)))
            robot.state.q = self.q_home.copy()
            T = self.ik_cold
            record("ik_cold", *self._timed(self.ik_solver, T, self._ik_target(T)))
        return {"times": out, "residual": res, "failures": fails, "steps": steps}


def main() -> None:
    robots: dict[str, Robot] = {}
    for line in sys.stdin:
        job = json.loads(line)
        try:
            if job["cmd"] == "setup":
                robots[job["robot"]] = Robot(job)
                answer: dict = {"ok": True, "pin": pin.__version__}
            elif job["cmd"] == "round":
                answer = robots[job["robot"]].round(job["repeats"])
            else:
                break
        except Exception as exc:  # report, keep serving
            answer = {"error": repr(exc)[:300]}
        print(json.dumps(answer), flush=True)


if __name__ == "__main__":
    main()
