"""Closed-loop inverse kinematics of a frame's pose, on any chain.

The closures c(q) = 0 and the task e(q) = 0 (:class:`PoseTask`: a frame at a
target position and/or orientation) are solved together for every
coordinate, with the solver of :mod:`pm_pin.chain.solve` (warm-started across
calls only through a :class:`~pm_pin.chain.solve.WarmStart` the caller
passes, like FK). The working mode is the sign of det [G; J_task] where
that system is square; a solution in another mode than the guess's is
refused. If Newton from the guess fails or changes mode, the target is
approached in 2, 4, ... 16 steps (the position along the line, the
orientation along the geodesic).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from pm_pin.chain.solve import DEFAULT_TOL, ChainSolvers, WarmStart, _operator
from pm_pin.core.chain import BAD_INPUT, MODE_CHANGE, OK
from pm_pin.errors import ConvergenceError, InvalidArgument
from pm_pin.validate import finite_array, rotations

FloatArray = NDArray[np.float64]

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_LOCAL = pin.ReferenceFrame.LOCAL


class PoseTask:
    """The task equations "frame f at this position and/or orientation", e(q) = 0.

    Rows: position p_f(q) - p* [m] (world frame), then orientation
    log3(R*^T R_f(q)) [rad] (frame axes). :meth:`residual` reads the
    kinematics the closures left in ``data``; :meth:`jacobian` the joint
    Jacobians (after ``computeJointJacobians``): the frame's
    ``LOCAL_WORLD_ALIGNED`` and ``LOCAL`` Jacobians. ``key`` identifies the
    kind of task (frame and rows), for the solver's warm start.
    """

    def __init__(
        self,
        model: pin.Model,
        data: pin.Data,
        frame_id: int,
        position: FloatArray | None,
        rotation: FloatArray | None,
    ) -> None:
        self.model, self.data, self.fid = model, data, frame_id
        self.position, self.rotation = position, rotation
        self.key = (frame_id, position is not None, rotation is not None)
        self.rows = 3 * ((position is not None) + (rotation is not None))

    def residual(self) -> FloatArray:
        oMf = pin.updateFramePlacement(self.model, self.data, self.fid)
        if self.rotation is None:
            return np.asarray(oMf.translation - self.position)
        self._R_err = self.rotation.T @ oMf.rotation
        w = pin.log3(self._R_err)
        if self.position is None:
            return np.asarray(w)
        return np.concatenate([oMf.translation - self.position, w])

    def jacobian(self) -> FloatArray:
        m, d, fid = self.model, self.data, self.fid
        parts = []
        if self.position is not None:
            parts.append(pin.getFrameJacobian(m, d, fid, _LWA)[:3])
        if self.rotation is not None:
            parts.append(pin.Jlog3(self._R_err) @ pin.getFrameJacobian(m, d, fid, _LOCAL)[3:])
        return parts[0] if len(parts) == 1 else np.concatenate(parts)


class ChainIK(ChainSolvers):
    """The IK of :class:`~pm_pin.chain.model.ChainModel` (a mixin; module docstring)."""

    def pose_task(
        self,
        frame: str,
        position: ArrayLike | None = None,
        rotation: ArrayLike | None = None,
        check: bool = True,
    ) -> PoseTask:
        """The task equations "frame at this position [m] and/or orientation" (:class:`PoseTask`).

        ``check=False`` skips the checks of the position (finite, (3,)) and the
        rotation (orthonormal, det +1): for hot loops that already know them clean.

        Raises:
            InvalidArgument: a bad frame name, position or rotation, or neither target.
        """
        fid = self._frame_id(frame)
        if check:
            p_t = None if position is None else finite_array(position, "position", (3,))
            R_t = None if rotation is None else rotations(rotation, "rotation")
        else:
            p_t = None if position is None else np.asarray(position, dtype=float)
            R_t = None if rotation is None else np.asarray(rotation, dtype=float)
        if p_t is None and R_t is None:
            raise InvalidArgument("position, rotation", "give a target position, rotation or both")
        return PoseTask(self.model, self.data, fid, p_t, R_t)

    def _ik_core(
        self,
        frame: str,
        position: ArrayLike | None,
        rotation: ArrayLike | None,
        guess: ArrayLike | None,
        tol: float,
        max_iter: int,
        keep_mode: bool,
        check: bool,
    ) -> FloatArray | None:
        """:meth:`ik` on the compiled core: q, a refusal worded as the Python engine's, or
        None where the Python engine must answer (an input the core's checks refuse: the
        engine's checks word the error, or solve it)."""
        core = self._core
        if type(frame) is not str or frame not in core.frames:
            self._frame_id(frame)  # refused here (every frame name is in core.frames)
        p = position
        if p is not None and not (
            type(p) is np.ndarray and p.dtype == np.float64 and p.shape == (3,)
        ):
            p = finite_array(p, "position", (3,)) if check else np.asarray(p, dtype=float)
            if p.shape != (3,):
                return None
        R = rotation
        if R is not None and not (
            type(R) is np.ndarray and R.dtype == np.float64 and R.shape == (3, 3)
        ):
            R = rotations(R, "rotation") if check else np.asarray(R, dtype=float)
            if R.shape != (3, 3):
                return None
        if p is None and R is None:
            raise InvalidArgument("position, rotation", "give a target position, rotation or both")
        if guess is None:
            q0 = self.q_home
        elif type(guess) is np.ndarray and guess.dtype == np.float64 and guess.shape == (self.nq,):
            q0 = guess
        else:
            q0 = self.check_configuration(guess, "guess")
        try:
            status = core.solve_ik(frame, p, R, q0, tol, max_iter, keep_mode, check, self._data_q)
        except InvalidArgument:  # settings the core refuses (tol <= 0): Python's answer
            return None
        if status == OK:  # the solution is in _data_q too: data follows when read
            self._data_stale = True
            return core.q_out  # a new array per solve
        if status == BAD_INPUT:
            return None
        rep = core.report
        what = f"closed-loop IK of frame {frame!r}"
        if status == MODE_CHANGE:
            raise ConvergenceError(
                f"{what}: Newton from the guess changed the working mode "
                f"{rep.mode_guess} -> {rep.mode} (|c| in m or rad)",
                0,
                rep.residual,
                tol,
            )
        raise ConvergenceError(f"{what} (|c| in m or rad)", rep.iterations, rep.residual, tol)

    def ik(
        self,
        frame: str,
        position: ArrayLike | None = None,
        rotation: ArrayLike | None = None,
        guess: ArrayLike | None = None,
        tol: float = DEFAULT_TOL,
        max_iter: int = 50,
        keep_mode: bool = True,
        check: bool = True,
        warm: WarmStart | None = None,
    ) -> FloatArray:
        """Closed-loop inverse kinematics: a frame's target pose -> full q.

        Solves the closures and the task (:class:`PoseTask`: ``position`` [m]
        in the world frame, ``rotation`` (3, 3), or both) for every
        coordinate, from ``guess`` (default: home). With ``keep_mode`` the
        sign of det [G; J_task] (the working mode, when the system is square)
        must stay that of the guess. If Newton fails from the guess, the
        target is approached in 2, 4, ... steps (position along the line,
        orientation along the geodesic). ``check=False`` skips the checks of
        the targets (see :meth:`pose_task`), not of the frame or the guess.
        ``warm``: a warm start the caller owns (:class:`~pm_pin.chain.solve.WarmStart`,
        as a servo passes it); without it the answer depends on the arguments only.

        Returns:
            q, (nq,); ``actuated(q)`` gives the actuated joint values.

        Raises:
            InvalidArgument: a bad frame name, position or rotation.
            ConvergenceError: the target is out of reach, at a singularity,
                or only reachable in another working mode.
        """
        if self._core is not None:
            q = self._ik_core(frame, position, rotation, guess, tol, max_iter, keep_mode, check)
            if q is not None:
                return q
        goal = self.pose_task(frame, position, rotation, check)
        q0 = self.q_home if guess is None else self.check_configuration(guess, "guess")
        what = f"closed-loop IK of frame {frame!r}"
        if warm is None:
            warm = WarmStart()
        state = warm

        def mode_solved(q: FloatArray) -> int:
            """Working mode at q, its kinematics in data; seeds the next solve's operator."""
            goal.residual()  # the orientation error the task Jacobian needs
            G = np.concatenate([self._jac(), goal.jacobian()])
            sign = self._mode_sign(G, None)
            rows = self._solver_rows
            if rows is None or len(rows):
                sel = (
                    G
                    if rows is None
                    else G[np.concatenate([rows, self.n_constraints + np.arange(goal.rows)])]
                )
                P = _operator(sel, self.nv, False)
                state.operator = (None, (False, goal.key), P, sel, None)
            # the sign does not depend on the target: the rotation rows are Jlog3(R_err) J,
            # and det Jlog3 > 0 at every rotation angle below 2 pi; so (q, key) decide it
            state.ik_mode = (q.tobytes(), goal.key, sign)
            return sign

        def mode(q: FloatArray) -> int:
            cached = state.ik_mode
            if cached is not None and cached[0] == q.tobytes() and cached[1] == goal.key:
                return cached[2]
            self._res(q)
            return mode_solved(q)

        if keep_mode:  # the usual case first, without the continuation's machinery
            ref = mode(q0)
            try:
                q = self.solve(q0, None, tol, max_iter, what, goal, warm=state)[0]
                if mode_solved(q) == ref:
                    return q
            except ConvergenceError:
                pass
        self._res(q0)
        oMf0 = pin.updateFramePlacement(self.model, self.data, goal.fid)
        p0, R0 = np.array(oMf0.translation), np.array(oMf0.rotation)
        # the fixed quantity is s in [0, 1] along the path from the guess's pose to the target
        w = None if goal.rotation is None else pin.log3(R0.T @ goal.rotation)

        def task_at(s: FloatArray) -> PoseTask:
            k = float(s[0])
            pos = None if goal.position is None else p0 + k * (goal.position - p0)
            rot = None if goal.rotation is None else R0 @ pin.exp3(k * w)
            return PoseTask(self.model, self.data, goal.fid, pos, rot)

        return self._continuation(
            np.array(q0),
            np.ones(1),
            lambda q, s: q,
            lambda q: np.zeros(1),
            None,
            tol,
            max_iter,
            what,
            state,
            keep=mode if keep_mode else None,
            keep_solved=mode_solved if keep_mode else None,
            task=task_at,
        )
