"""The two implementations of :class:`~pm_pin.machine.protocol.MechanismModel`.

:class:`ChainEngine` runs any machine file (:class:`~pm_pin.machine.model.Machine`)
through the chain's solvers and Pinocchio. At each pose q comes from the
chain's closed-loop IK of the tool frame (each sample from the last); then,
with G the independent rows of the closure Jacobian and J the commanded rows
of the tool frame's Jacobian (world-aligned: linear rows of X Y Z, angular rows
for A B C), the square system

    A = [G; J],   A v = [0; x_dot],   A a = [-gamma(q, v); x_ddot - Jdot v]

gives the joint velocity v and an acceleration a that closes every loop and
moves the tool frame as asked (gamma: the closures' drift,
:meth:`~pm_pin.chain.model.ChainModel.constraint_drift`; Jdot v: the frame's
classical acceleration at a = 0). The efforts are V^T rnea(q, v, a)
(:meth:`~pm_pin.chain.dynamics.ChainDynamics.efforts`). A singular A is a
type I singularity (the tool frame locked, the actuators can still move, or
the reverse), a singular passive block G_p a type II one.

:class:`PaperEngine` is the 3-PSU/S closed form (:class:`pm_pin.psus.Mechanism`):
its batched IK, singularity report, Jacobian and closed-form motion state,
the same numbers ``pm-pin size`` and ``pm-pin plan`` have always used.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Protocol, Union, runtime_checkable

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from pm_pin.chain.dynamics import ChainDynamics, SimulationResult
from pm_pin.core.chain import BAD_INPUT, singular_values, square_measures
from pm_pin.errors import ConvergenceError, InvalidArgument, PmPinError, UnreachablePose
from pm_pin.machine.protocol import (
    ActuatorMotion,
    BoolArray,
    Conditioning,
    FloatArray,
    InfeasibleMotion,
    MechanismModel,
    PoseMotion,
)

if TYPE_CHECKING:  # pragma: no cover
    from pm_pin.drive.transmission import AxisDrive
    from pm_pin.machine.model import Machine
    from pm_pin.psus.dynamics import MechanismSimulation as PaperSimulation
    from pm_pin.psus.mechanism import Mechanism
    from pm_pin.psus.workspace.limits import LimitEvaluator, WorkspaceLimits

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def _cond(M: FloatArray) -> float:
    sv = np.linalg.svd(M, compute_uv=False)
    if not sv.size or sv[-1] <= 1e-14 * max(sv[0], 1e-300):
        return math.inf
    return float(sv[0] / sv[-1])


def _cond_stack(M: FloatArray) -> FloatArray:
    """:func:`_cond` of each of N matrices (N, r, c), their SVDs stacked in one call."""
    if M.shape[1] == 0 or M.shape[2] == 0:
        return np.full(len(M), math.inf)
    sv = np.linalg.svd(M, compute_uv=False)
    big, small = sv[:, 0], sv[:, -1]
    with np.errstate(divide="ignore", invalid="ignore"):
        out = big / small
    return np.where(small <= 1e-14 * np.maximum(big, 1e-300), math.inf, out)


def _det_sign(M: FloatArray) -> NDArray[np.int8]:
    """sign det of each of N square matrices (N, n, n)."""
    return np.sign(np.linalg.det(M)).astype(np.int8)


@dataclass(frozen=True)
class _Kinematics:
    """Per sample of one batch of solved poses: [G_indep; J_task] (N, n_rows, nv), the full
    closure Jacobian G (N, n_constraints, nv), NaN where unsolved, and V (N, nv, na) or
    None (see :meth:`ChainEngine._velocity_maps`). ``Q`` is the array they belong to."""

    Q: FloatArray
    A: FloatArray
    G: FloatArray
    V: FloatArray | None


class ChainEngine:
    """A machine file's chain as a :class:`~pm_pin.machine.protocol.MechanismModel`.

    Args:
        machine: The loaded machine.
    """

    def __init__(self, machine: Machine) -> None:
        self.machine = machine
        self.cm = machine.cm
        self.name = machine.name
        self.task = machine.task
        self.n_actuated = machine.n_actuated
        self.lower = machine.limits.lower
        self.upper = machine.limits.upper
        self.payload_kg = float(machine.spec.payload)
        self.dynamics = ChainDynamics(self.cm)
        self._fid = int(self.cm.model.getFrameId(machine.tool_frame))
        self._pos_rows = [i for i, k in enumerate("XYZ") if k in self.task]
        self._rotation = "A" in self.task
        self._twist_rows = self._pos_rows + ([3, 4, 5] if self._rotation else [])
        self._rows = self.cm.independent_rows
        self._cache: tuple[bytes, FloatArray, BoolArray] | None = None
        self._kin: _Kinematics | None = None  # [G; J], G, V of the cached poses
        self.grid_q: FloatArray = np.zeros((0, 0, self.cm.nq))  # the last solve_grid's q

    def units(self) -> list[str]:
        """Display unit per actuator."""
        return self.machine.units()

    def home_pose(self) -> tuple[FloatArray, FloatArray]:
        """Tool frame position [m] and rotation at home."""
        return self.machine.task_to_pose(self.machine.home_task)

    # ------------------------------------------------------------ kinematics
    def _solve_q(self, position: FloatArray, R: FloatArray) -> tuple[FloatArray, BoolArray]:
        """Full q (N, nq) of N poses, each IK from the last solution; NaN rows unsolved."""
        key = position.tobytes() + R.tobytes()
        if self._cache is not None and self._cache[0] == key:
            return self._cache[1], self._cache[2]
        batch = self._solve_q_batch(position, R)
        if batch is not None:
            self._cache, self._kin = (key, *batch), None
            return batch
        m = self.machine
        rest = m._rest_position
        Q = np.full((len(position), self.cm.nq), np.nan)
        ok = np.zeros(len(position), dtype=bool)
        guess = np.array(self.cm.q_home)
        for n in range(len(position)):
            p = rest.copy()
            p[self._pos_rows] = position[n, self._pos_rows]
            try:
                q = self.cm.ik(
                    m.tool_frame,
                    p if self._pos_rows else None,
                    R[n] if self._rotation else None,
                    guess=guess,
                    tol=1e-12,
                    check=False,
                )
            except ConvergenceError:
                continue
            Q[n], ok[n], guess = q, True, q
        self._cache, self._kin = (key, Q, ok), None
        return Q, ok

    def _solve_q_batch(
        self, position: FloatArray, R: FloatArray
    ) -> tuple[FloatArray, BoolArray] | None:
        """:meth:`_solve_q` in one call of the compiled core (``CoreChain.ik_batch``, each
        sample from the last solution, the first from home: the same solves as the loop's
        ``ChainModel.ik``), or None where the loop must answer (no core, a tool frame it
        does not name, or a target it refuses as not finite)."""
        core, m, n = self.cm._core, self.machine, len(position)
        if core is None or n == 0 or m.tool_frame not in core.frames:
            return None
        P = None
        if self._pos_rows:
            P = np.tile(m._rest_position, (n, 1))
            P[:, self._pos_rows] = position[:, self._pos_rows]
        res = core.ik_batch(
            m.tool_frame,
            P,
            R if self._rotation else None,
            guess=np.asarray(self.cm.q_home, dtype=float),
            path=True,
            tol=1e-12,
            check_rotation=False,
        )
        if np.any(res.status == BAD_INPUT):
            return None
        ok = res.ok
        return np.where(ok[:, None], res.q, np.nan), ok

    def ik_poses(self, position: FloatArray, R: FloatArray) -> tuple[FloatArray, BoolArray]:
        """Machine values (N, na) of N poses (NaN where unsolved) and the mask."""
        Q, ok = self._solve_q(np.asarray(position, float), np.asarray(R, float))
        out = np.full((len(Q), self.n_actuated), np.nan)
        idx = self.cm._idx_actuated_q
        out[ok] = Q[ok][:, idx] + self.machine._offset
        return out, ok

    def fk_path(
        self, actuated: FloatArray, guess: tuple[FloatArray, FloatArray] | None = None
    ) -> tuple[FloatArray, FloatArray]:
        """Poses along machine values (N, na), from home or the IK of ``guess``."""
        q0 = None
        if guess is not None:
            Q, ok = self._solve_q(
                np.asarray(guess[0], float)[None], np.asarray(guess[1], float)[None]
            )
            q0 = Q[0] if ok[0] else None
        QQ = self.cm.fk_path(np.asarray(actuated, float) - self.machine._offset, q0)
        P = np.empty((len(QQ), 3))
        RR = np.empty((len(QQ), 3, 3))
        for n, q in enumerate(QQ):
            P[n], RR[n] = self.machine.frame_pose(q)
        return P, RR

    def _system(self, q: FloatArray) -> tuple[FloatArray, FloatArray]:
        """A = [G_indep; J_task] at q (n_rows, nv), and the full G."""
        cm = self.cm
        G = cm.constraint_jacobian(q)  # leaves the kinematics of q in data
        J = pin.getFrameJacobian(cm.model, cm.data, self._fid, _LWA)[self._twist_rows]
        return np.concatenate([G[self._rows], J]), G

    def _systems(
        self, Q: FloatArray, ok: BoolArray | None = None, with_G: bool = True
    ) -> tuple[FloatArray, FloatArray]:
        """:meth:`_system` at every row of Q (N, nq) where ``ok`` (default all): A (N,
        n_rows, nv) and G (N, n_constraints, nv), NaN elsewhere. One call of the compiled
        core (``CoreChain.system_batch``: the same G and J as Pinocchio's to rounding)
        where it has the tool frame; else sample by sample."""
        cm, n = self.cm, len(Q)
        sel = np.ones(n, dtype=bool) if ok is None else np.asarray(ok, dtype=bool)
        core = cm._core
        if core is not None and core.has_system_batch and self.machine.tool_frame in core.frames:
            Qn = np.where(sel[:, None], Q, np.nan)
            A, G = core.system_batch(
                Qn, self.machine.tool_frame, self._rows, self._twist_rows, with_G
            )
            return A, np.zeros((n, 0, cm.nv)) if G is None else G
        A = np.full((n, len(self._rows) + len(self._twist_rows), cm.nv), np.nan)
        G = np.full((n, cm.n_constraints, cm.nv), np.nan)
        for k in np.flatnonzero(sel):
            A[k], G[k] = self._system(Q[k])
        return A, G

    def _first_bad(self, ok: BoolArray) -> InfeasibleMotion:
        n = int(np.argmin(ok))
        return InfeasibleMotion(
            n, "unreachable", "the tool frame pose is out of reach (no closed-loop IK solution)"
        )

    def _kinematics(self, Q: FloatArray, ok: BoolArray) -> _Kinematics:
        """[G; J], G and V at the solved rows of Q (kept for the same poses: a path's
        three passes of :func:`~pm_pin.machine.protocol.path_efforts` and its checks
        share them). V is None where a passive block cannot be solved in one batch."""
        kin = self._kin
        if kin is not None and kin.Q is Q:
            return kin
        A, G = self._systems(Q, ok)
        self._kin = _Kinematics(Q, A, G, self._velocity_maps(G[ok]) if np.all(ok) else None)
        return self._kin

    def _velocity_maps(self, G: FloatArray) -> FloatArray | None:
        """V (N, nv, na) of N closure Jacobians (``ChainModel._velocity_map`` of each, its
        square solves stacked in one), or None where a passive block is not square or is
        singular (then the per-sample path answers, with its own error)."""
        cm, na = self.cm, self.n_actuated
        V = np.zeros((len(G), cm.nv, na))
        V[:, cm.idx_actuated, np.arange(na)] = 1.0
        if not cm.closures:
            return V
        Gi = G[:, cm.independent_rows] if cm.redundant_rows else G
        Gp, Ga = Gi[:, :, cm.idx_passive], Gi[:, :, cm.idx_actuated]
        if Gp.shape[1] != Gp.shape[2] or Gp.shape[1] == 0:
            return None
        try:
            V[:, cm.idx_passive] = -np.linalg.solve(Gp, Ga)
        except np.linalg.LinAlgError:
            return None
        return V

    def joint_states(
        self, poses: PoseMotion
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """q (N, nq), v and a (N, nv) closing every loop, and V (N, nv, na) (module docstring).

        The N square systems are solved stacked; the drift terms are evaluated only at
        samples that move (at v = 0 both are zero).

        Raises:
            InfeasibleMotion: a pose out of reach, or [G; J] singular.
        """
        Q, ok = self._solve_q(np.asarray(poses.position, float), np.asarray(poses.R, float))
        if not np.all(ok):
            raise self._first_bad(ok)
        xd, xdd = poses.twist_rows(self._pos_rows, self._rotation)
        kin = self._kinematics(Q, ok)
        A, V = kin.A, kin.V
        if V is None or len(Q) == 0 or A.shape[1] != A.shape[2]:
            return self._joint_states_each(Q, xd, xdd)
        cm, nc = self.cm, len(self._rows)
        rhs = np.concatenate([np.zeros((len(Q), nc)), xd], axis=1)
        try:
            v = np.linalg.solve(A, rhs[..., None])[..., 0]
        except np.linalg.LinAlgError:
            return self._joint_states_each(Q, xd, xdd)
        rhs_a = np.concatenate([np.zeros((len(Q), nc)), xdd], axis=1)
        for k in np.flatnonzero(np.any(v != 0.0, axis=1)):
            gamma = cm.constraint_drift(Q[k], v[k])  # forward kinematics of (q, v, 0) in data
            acc = pin.getFrameClassicalAcceleration(cm.model, cm.data, self._fid, _LWA)
            drift = np.concatenate([acc.linear, acc.angular])[self._twist_rows]
            rhs_a[k, :nc] = -gamma[self._rows]
            rhs_a[k, nc:] -= drift
        a = np.linalg.solve(A, rhs_a[..., None])[..., 0]
        return Q, v, a, V

    def _joint_states_each(
        self, Q: FloatArray, xd: FloatArray, xdd: FloatArray
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """:meth:`joint_states` sample by sample (non-square systems, or a singular one:
        the first sample that fails raises)."""
        cm, n, na = self.cm, len(Q), self.n_actuated
        nv, nc = cm.nv, len(self._rows)
        v_all = np.empty((n, nv))
        a_all = np.empty((n, nv))
        V_all = np.empty((n, nv, na))
        for k in range(n):
            q = Q[k]
            A, G = self._system(q)
            V_all[k] = cm._velocity_map(G)
            rhs = np.concatenate([np.zeros(nc), xd[k]])
            square = A.shape[0] == A.shape[1]
            try:
                v = np.linalg.solve(A, rhs) if square else np.linalg.lstsq(A, rhs, rcond=None)[0]
            except np.linalg.LinAlgError:
                raise InfeasibleMotion(
                    k, "singular", "type I singularity: [G; J] is singular"
                ) from None
            gamma = cm.constraint_drift(q, v)  # forward kinematics of (q, v, 0) in data
            acc = pin.getFrameClassicalAcceleration(cm.model, cm.data, self._fid, _LWA)
            drift = np.concatenate([acc.linear, acc.angular])[self._twist_rows]
            rhs_a = np.concatenate([-gamma[self._rows], xdd[k] - drift])
            a = np.linalg.solve(A, rhs_a) if square else np.linalg.lstsq(A, rhs_a, rcond=None)[0]
            v_all[k], a_all[k] = v, a
        return Q, v_all, a_all, V_all

    def motion(self, poses: PoseMotion) -> ActuatorMotion:
        """Actuated motion and efforts V^T rnea(q, v, a) (module docstring)."""
        Q, v, a, V = self.joint_states(poses)
        effort = self.dynamics.efforts(Q, v, a, V)
        ia = self.cm.idx_actuated
        pos = Q[:, self.cm._idx_actuated_q] + self.machine._offset
        return ActuatorMotion(pos, v[:, ia], a[:, ia], effort)

    def conditioning(self, position: FloatArray, R: FloatArray) -> Conditioning:
        """cond [G; J] (type I), cond G_p (type II) and sign det G_p per pose."""
        Q, ok = self._solve_q(np.asarray(position, float), np.asarray(R, float))
        n = len(Q)
        k1 = np.full(n, math.inf)
        k2 = np.full(n, math.inf)
        sign = np.zeros(n, dtype=np.int8)
        if not np.any(ok):
            return Conditioning(k1, k2, sign)
        kin = self._kinematics(Q, ok)
        Gp = kin.G[ok][:, self._rows][:, :, self.cm.idx_passive]
        k1[ok] = _cond_stack(kin.A[ok])
        k2[ok] = _cond_stack(Gp)
        if Gp.shape[1] == Gp.shape[2]:
            sign[ok] = _det_sign(Gp)
        return Conditioning(k1, k2, sign)

    def actuation_jacobian(self, position: FloatArray, R: FloatArray) -> FloatArray:
        """dq_a/dt per task row, (N, na, n_task), from [G; J] dq = [0; x_dot]."""
        Q, ok = self._solve_q(np.asarray(position, float), np.asarray(R, float))
        if not np.all(ok):
            raise self._first_bad(ok)
        nc, nt = len(self._rows), len(self._twist_rows)
        out = np.empty((len(Q), self.n_actuated, nt))
        rhs = np.concatenate([np.zeros((nc, nt)), np.eye(nt)])
        A = self._kinematics(Q, ok).A
        if len(Q) and A.shape[1] == A.shape[2]:
            try:
                return np.linalg.solve(A, np.broadcast_to(rhs, (len(Q), *rhs.shape)))[
                    :, self.cm.idx_actuated
                ]
            except np.linalg.LinAlgError:
                pass  # a singular sample: each on its own (np.linalg.solve raises there)
        for k in range(len(Q)):
            Ak = A[k]
            X = np.linalg.solve(Ak, rhs) if Ak.shape[0] == Ak.shape[1] else np.linalg.pinv(Ak) @ rhs
            out[k] = X[self.cm.idx_actuated]
        return out

    def effective_inertia(self) -> FloatArray:
        """diag(V^T M V) at home [kg] or [kg m^2] (payload included)."""
        return self.dynamics.effective_inertia(self.cm.q_home)

    # ------------------------------------------------------------ one pose (the workspace)
    def solve_pose(
        self, position: FloatArray, R: FloatArray, guess: FloatArray, max_iter: int = 20
    ) -> FloatArray | None:
        """Full q (nq,) of one pose by Newton from ``guess`` (a neighbour's q), or None.

        No continuation and no working-mode check (the workspace maps a grid, each
        point from a solved neighbour one step away, and classifies the mode itself
        from :meth:`pose_measures`); ``max_iter`` Newton steps at most.
        """
        cm, m = self.cm, self.machine
        p = m._rest_position.copy()
        p[self._pos_rows] = np.asarray(position, float)[self._pos_rows]
        goal = cm.pose_task(
            m.tool_frame,
            p if self._pos_rows else None,
            np.asarray(R, float) if self._rotation else None,
            check=False,
        )
        try:
            return cm.solve(np.array(guess), None, 1e-12, max_iter, "workspace IK", goal)[0]
        except ConvergenceError:
            return None

    def pose_measures(
        self, q: FloatArray, columns: list[int]
    ) -> tuple[FloatArray, float, float, int, int, float]:
        """At a solved q: machine values (na,) [m or rad], cond [G; J] (type I), cond G_p
        (type II), sign det G_p, sign det [G; J] (the working mode), and 1 / cond of the
        actuation Jacobian's task ``columns`` (0 where singular; dimensionless when the
        columns share a unit)."""
        A, G = self._system(q)
        Gp = G[self._rows][:, self.cm.idx_passive]
        k1, k2 = _cond(A), _cond(Gp)
        square = A.shape[0] == A.shape[1]
        s2 = int(np.sign(np.linalg.det(Gp))) if Gp.shape[0] == Gp.shape[1] else 0
        s1 = int(np.sign(np.linalg.det(A))) if square else 0
        inv = 0.0
        if math.isfinite(k1):
            nc = len(self._rows)
            rhs = np.zeros((A.shape[0], len(columns)))
            rhs[nc + np.asarray(columns), np.arange(len(columns))] = 1.0
            X = np.linalg.solve(A, rhs) if square else np.linalg.lstsq(A, rhs, rcond=None)[0]
            sv = np.linalg.svd(X[self.cm.idx_actuated], compute_uv=False)
            inv = float(sv[-1] / sv[0]) if sv[0] > 0 else 0.0
        qa = q[self.cm._idx_actuated_q] + self.machine._offset
        return qa, k1, k2, s2, s1, inv

    def solve_grid(self, P: FloatArray, R: FloatArray, max_iter: int = 20) -> BoolArray | None:
        """:meth:`solve_pose` over a grid of poses (P (nv, nu, 3), R (nv, nu, 3, 3)) walked
        as :mod:`pm_pin.machine.workspace` walks it, in one call of the compiled core
        (``CoreChain.ik_grid``); None where the core cannot (then the caller walks it).

        Returns:
            The mask (nv, nu) of solved points; their q are in :attr:`grid_q` (nv, nu, nq).
        """
        core, m = self.cm._core, self.machine
        if core is None or not core.has_grid or m.tool_frame not in core.frames:
            return None
        nv, nu = P.shape[:2]
        pos = None
        if self._pos_rows:
            pos = np.broadcast_to(m._rest_position, (nv, nu, 3)).copy()
            pos[..., self._pos_rows] = P[..., self._pos_rows]
        res = core.ik_grid(
            m.tool_frame,
            pos,
            R if self._rotation else None,
            np.asarray(self.cm.q_home, dtype=float),
            1e-12,
            max_iter,
        )
        self.grid_q = res.q.reshape(nv, nu, self.cm.nq)
        return res.ok.reshape(nv, nu)

    def pose_measures_batch(
        self, Q: FloatArray, columns: list[int]
    ) -> tuple[FloatArray, FloatArray, FloatArray, NDArray[np.int8], NDArray[np.int8], FloatArray]:
        """:meth:`pose_measures` of N solved q (N, nq), the solves and SVDs stacked:
        machine values (N, na), type I and type II condition numbers, sign det G_p, sign
        det [G; J] and the dexterity, each (N,)."""
        n, cm = len(Q), self.cm
        nr = len(self._rows) + len(self._twist_rows)
        nc = len(self._rows)
        square = cm._core is not None and cm._core.has_system_batch and nc == len(cm.idx_passive)
        A, G = self._systems(Q, with_G=not square)
        if n == 0 or nr != cm.nv:  # not square: each on its own
            out = [self.pose_measures(q, columns) for q in Q]
            qa = np.array([o[0] for o in out]).reshape(n, self.n_actuated)
            cols = [np.array([o[i] for o in out]) for i in range(1, 6)]
            return (
                qa,
                cols[0].astype(float),
                cols[1].astype(float),
                cols[2].astype(np.int8),
                cols[3].astype(np.int8),
                cols[4].astype(float),
            )
        inv = np.zeros(n)
        if square:
            # the signs, G_p and the solves in one compiled call (LU, as numpy's)
            s1, Gp, s2, X = square_measures(
                A, np.arange(nc), cm.idx_passive, cm.idx_actuated, nc + np.asarray(columns)
            )
            k1, k2 = _cond_stack(A), _cond_stack(Gp)
            fin = np.isfinite(k1)
            Xf = X if np.all(fin) else X[fin]
        else:
            Gp = G[:, self._rows][:, :, cm.idx_passive]
            k1, k2 = _cond_stack(A), _cond_stack(Gp)
            s2 = _det_sign(Gp) if Gp.shape[1] == Gp.shape[2] else np.zeros(n, np.int8)
            s1 = _det_sign(A)
            fin = np.isfinite(k1)
            Xf = np.zeros((0, len(cm.idx_actuated), len(columns)))
            if np.any(fin):
                rhs = np.zeros((nr, len(columns)))
                rhs[nc + np.asarray(columns), np.arange(len(columns))] = 1.0
                X = np.linalg.solve(A[fin], np.broadcast_to(rhs, (int(fin.sum()), *rhs.shape)))
                Xf = X[:, cm.idx_actuated]
        if len(Xf):
            # the small (na x len(columns)) SVDs by the core's one-sided Jacobi: 2.5-4x
            # less CPU than numpy's stacked SVD at these sizes (the condition numbers'
            # 12-15 wide systems stay with numpy, faster there)
            sv = singular_values(Xf) if square else np.linalg.svd(Xf, compute_uv=False)
            with np.errstate(divide="ignore", invalid="ignore"):
                inv[fin] = np.where(sv[:, 0] > 0, sv[:, -1] / sv[:, 0], 0.0)
        qa = Q[:, cm._idx_actuated_q] + self.machine._offset
        return qa, k1, k2, s2, s1, inv

    def passive_limits(self) -> tuple[NDArray[np.intp], FloatArray, FloatArray]:
        """q indices of the passive 1-coordinate joints with finite URDF limits, and the limits."""
        md = self.cm.model
        act = set(int(i) for i in self.cm._idx_actuated_q)
        idx = []
        for j in range(1, md.njoints):
            jm = md.joints[j]
            if jm.nq == 1 and jm.idx_q not in act:
                lo, hi = md.lowerPositionLimit[jm.idx_q], md.upperPositionLimit[jm.idx_q]
                if np.isfinite(lo) and np.isfinite(hi) and hi > lo:
                    idx.append(jm.idx_q)
        ii = np.asarray(idx, dtype=np.intp)
        return ii, md.lowerPositionLimit[ii].copy(), md.upperPositionLimit[ii].copy()

    # ------------------------------------------------------------ beyond the protocol
    # The calls of the paper's planner, jog and stepper simulation that the protocol does
    # not make (issue 24), answered for a chain where they mean something; PaperEngine has
    # the same block. Kept apart from the protocol's methods above.
    def _one_or_many(
        self, position: FloatArray, R: FloatArray
    ) -> tuple[FloatArray, FloatArray, bool]:
        """N poses as they are, or one pose ((3,), (3, 3)) as a batch of one; and which."""
        P, RR = np.asarray(position, float), np.asarray(R, float)
        one = RR.ndim == 2
        return (P.reshape(1, 3), RR.reshape(1, 3, 3), True) if one else (P, RR, False)

    def why_unreachable(self, position: FloatArray, R: FloatArray) -> tuple[int, str] | None:
        """For one pose (position (3,) [m], R (3, 3)): 0 (no one actuator is to blame)
        and why the chain's IK does not reach it, or None where it does."""
        P, RR, _ = self._one_or_many(position, R)
        if self.ik_poses(P, RR)[1][0]:
            return None
        return 0, str(self._first_bad(np.zeros(1, dtype=bool))).split(": ", 1)[1]

    def ik_checked(self, position: FloatArray, R: FloatArray) -> FloatArray:
        """Machine values of N poses (N, na), or of one pose ((3,), (3, 3)) as (na,).

        Raises:
            InfeasibleMotion: the first pose out of reach.
        """
        P, RR, one = self._one_or_many(position, R)
        out, ok = self.ik_poses(P, RR)
        if not np.all(ok):
            raise self._first_bad(ok)
        return out[0] if one else out

    def leg_conditioning(
        self, position: FloatArray, R: FloatArray, actuated: FloatArray | None = None
    ) -> ActuatorConditioning:
        """Not defined for a chain: its type I condition number is that of [G; J] as a
        whole (:meth:`conditioning`), not one per actuator.

        Raises:
            EngineUnsupported: always.
        """
        raise EngineUnsupported(
            type(self).__name__,
            "leg_conditioning",
            "a chain's type I condition number is cond [G; J] as a whole, not one per "
            "actuator; use conditioning()",
        )

    def actuated_coordinates(self) -> tuple[NDArray[np.intp], FloatArray, NDArray[np.intp]]:
        """The actuated joints' indices in q, their offsets (machine value minus joint
        value [m] or [rad], (na,)) and their indices in v."""
        cm = self.cm
        return (
            np.asarray(cm._idx_actuated_q, dtype=np.intp),
            np.asarray(self.machine._offset, dtype=float),
            np.asarray(cm.idx_actuated, dtype=np.intp),
        )

    def simulate(
        self,
        duration: float,
        effort: Callable[[float, FloatArray, FloatArray], ArrayLike],
        dt: float = 5e-4,
        start: tuple[FloatArray, FloatArray] | None = None,
        armature: ArrayLike | None = None,
        kp: float | None = None,
        kd: float | None = None,
    ) -> SimulationResult:
        """Forward dynamics for ``duration`` [s] from rest at the pose ``start`` (position
        [m], R; default home) under ``effort(t, q, v) -> (na,)``
        (:meth:`pm_pin.chain.dynamics.ChainDynamics.simulate`: ``dt`` [s], ``armature``,
        the Baumgarte gains).

        Raises:
            InfeasibleMotion: ``start`` out of reach.
        """
        q0 = np.asarray(self.cm.q_home, dtype=float)
        if start is not None:
            Q, ok = self._solve_q(
                np.asarray(start[0], float).reshape(1, 3),
                np.asarray(start[1], float).reshape(1, 3, 3),
            )
            if not ok[0]:
                raise self._first_bad(ok)
            q0 = Q[0]
        return self.dynamics.simulate(q0, duration, effort, dt, armature=armature, kp=kp, kd=kd)

    def as_machine(self, axis: AxisDrive, max_velocity: float, max_acceleration: float) -> Machine:
        """This machine with every actuator on ``axis`` and the joint limits ``max_velocity``
        [m/s or rad/s] and ``max_acceleration`` [m/s^2 or rad/s^2] (inf: unbounded)."""
        from pm_pin.machine.model import Machine

        spec = self.machine.spec
        acts = tuple(
            replace(
                a,
                drive=axis,
                max_velocity=float(max_velocity),
                max_acceleration=float(max_acceleration),
            )
            for a in spec.actuators
        )
        return Machine(replace(spec, actuators=acts), self.cm)


class PaperEngine:
    """The 3-PSU/S closed form as a :class:`~pm_pin.machine.protocol.MechanismModel`.

    Task A B C (its orientation); actuated values the slider travels |B_iC_i|
    [m], 0 .. rail length. Unreachable or singular poses raise the closed
    form's own errors (:class:`~pm_pin.errors.UnreachablePose`,
    :class:`~pm_pin.errors.SingularConfiguration`) from :meth:`motion`.

    Args:
        mech: The mechanism.
    """

    task = ("A", "B", "C")
    n_actuated = 3

    def __init__(self, mech: Mechanism) -> None:
        self.mech = mech
        self.name = "psus"
        self.lower = np.zeros(3)
        self.upper = np.asarray(mech.geometry.rail_length, dtype=float)
        self.payload_kg = float(mech.params.payload_mass)

    def units(self) -> list[str]:
        """Slider travels: mm."""
        return ["mm"] * 3

    def home_pose(self) -> tuple[FloatArray, FloatArray]:
        """The platform centre [m] and I."""
        return np.asarray(self.mech.geometry.center, float), np.eye(3)

    def ik_poses(self, position: FloatArray, R: FloatArray) -> tuple[FloatArray, BoolArray]:
        """Closed-form IK with a mask (``position`` is ignored: the centre is fixed)."""
        s, ok = self.mech.ik(R, on_unreachable="mask")
        return np.where(ok[..., None], s, np.nan), ok

    def fk_path(
        self, actuated: FloatArray, guess: tuple[FloatArray, FloatArray] | None = None
    ) -> tuple[FloatArray, FloatArray]:
        """FK along travels, in the assembly mode of ``guess`` (default home)."""
        R = self.mech.fk_trajectory(actuated, None if guess is None else guess[1])
        P = np.broadcast_to(self.mech.geometry.center, (len(R), 3)).copy()
        return P, R

    def motion(self, poses: PoseMotion) -> ActuatorMotion:
        """The closed form's motion state (``Dynamics.motion_state``) and V^T rnea."""
        dyn = self.mech.dynamics()
        st = dyn.motion_state(poses.R, poses.omega, poses.omega_dot)
        return ActuatorMotion(st.s, st.sdot, st.sddot, dyn.efforts(st.q, st.v, st.a, st.V))

    def conditioning(self, position: FloatArray, R: FloatArray) -> Conditioning:
        """The closed form's singularity report: worst leg's kappa_I, kappa_II, sign det K."""
        rep = self.mech.singularity_report(R)
        return Conditioning(np.max(rep.type1_condition, axis=-1), rep.type2_condition, rep.det_sign)

    def actuation_jacobian(self, position: FloatArray, R: FloatArray) -> FloatArray:
        """ds/dt = J omega [m/rad], (N, 3, 3)."""
        return np.asarray(self.mech.jacobian(R)).reshape(-1, 3, 3)

    def effective_inertia(self) -> FloatArray:
        """diag(V^T M V) at home [kg]."""
        return self.mech.dynamics().effective_inertia(self.mech.pinocchio().q_home)

    # ------------------------------------------------------------ beyond the protocol
    # What the paper's planner, jog and stepper simulation ask of the closed form besides
    # the protocol (issue 24): the modules above read the closed form only through these
    # and the protocol's methods. ChainEngine has the same block. The position arguments
    # are ignored (the centre is fixed).
    def why_unreachable(self, position: FloatArray, R: FloatArray) -> tuple[int, str] | None:
        """For one pose (R (3, 3)): the leg (1..3) that cannot reach it and the closed
        form's message (:class:`~pm_pin.errors.UnreachablePose`), or None where every leg
        reaches it."""
        try:
            self.mech.ik(R)
        except UnreachablePose as exc:
            return exc.leg, str(exc)
        return None

    def ik_checked(self, position: FloatArray, R: FloatArray) -> FloatArray:
        """Slider travels [m] of N poses (N, 3), or of one pose (R (3, 3)) as (3,).

        Raises:
            UnreachablePose: the first pose a leg cannot reach (the closed form's IK).
        """
        return self.mech.ik(R)

    def leg_conditioning(
        self, position: FloatArray, R: FloatArray, actuated: FloatArray | None = None
    ) -> ActuatorConditioning:
        """The closed form's singularity report at N poses (with their travels
        ``actuated`` [m], (N, 3), default their IK): kappa_I per leg, kappa_II, sign det K."""
        rep = self.mech.singularity_report(R, actuated)
        return ActuatorConditioning(rep.type1_condition, rep.type2_condition, rep.det_sign)

    def actuated_coordinates(self) -> tuple[NDArray[np.intp], FloatArray, NDArray[np.intp]]:
        """The sliders' indices in q, their travels at the joints' zero [m] (3,), and their
        indices in v (the same as in q)."""
        dyn = self.mech.dynamics()
        return dyn.idx_s, dyn.travel_offset, dyn.idx_s

    def simulate(
        self,
        duration: float,
        effort: Callable[[float, FloatArray, FloatArray], ArrayLike],
        dt: float = 5e-4,
        start: tuple[FloatArray, FloatArray] | None = None,
        armature: ArrayLike | None = None,
        kp: float | None = None,
        kd: float | None = None,
    ) -> PaperSimulation:
        """The closed chain's forward dynamics (:meth:`pm_pin.psus.dynamics.Dynamics.simulate`)
        for ``duration`` [s] from rest at the orientation of ``start`` (default home)
        under slider forces ``effort(t, q, v) -> (3,)`` [N]."""
        R0 = None if start is None else start[1]
        return self.mech.dynamics().simulate(
            duration, effort, dt, R0=R0, armature=armature, kp=kp, kd=kd
        )

    def as_machine(self, axis: AxisDrive, max_velocity: float, max_acceleration: float) -> Machine:
        """The paper's machine: the mechanism's own chain, three slider actuators (travel
        0 .. rail length [m], offsets as ``machines/psus_paper``), each on ``axis``, with
        the joint limits ``max_velocity`` [m/s] and ``max_acceleration`` [m/s^2] (inf:
        unbounded)."""
        from pm_pin.machine.file import ActuatorSpec, MachineSpec
        from pm_pin.machine.model import Machine
        from pm_pin.psus import description

        mech = self.mech
        rails = np.asarray(mech.geometry.rail_length, dtype=float)
        acts = tuple(
            ActuatorSpec(
                description.slider_joint(i),
                "prismatic",
                float(s0),
                float(s0),
                0.0,
                float(rails[i]),
                float(max_velocity),
                float(max_acceleration),
                axis,
            )
            for i, s0 in enumerate(description.travel_at_zero(mech.params))
        )
        spec = MachineSpec(
            path=Path("psus_paper"),
            name="psus_paper",
            description="the paper's 3-PSU/S (pm-pin plan)",
            urdf=Path(description.URDF_NAME),
            closures=Path(description.YAML_NAME),
            tool_frame="platform",
            task=("A", "B", "C"),
            home_task=(0.0, 0.0, 0.0),
            payload=0.0,
            actuators=acts,
        )
        return Machine(spec, mech.pinocchio())

    # ------------------------------------------------ orientation workspace (issue 24)
    def orientation_evaluator(self, limits: WorkspaceLimits | None = None) -> LimitEvaluator:
        """The paper's classifier of orientations with ``limits`` (default
        :class:`~pm_pin.psus.workspace.WorkspaceLimits`): the
        :class:`~pm_pin.orientation_workspace.protocol.OrientationEvaluator` of this
        engine, so the machine path's orientation searches give the paper's numbers."""
        return self.mech.orientation_evaluator(limits)

    def classify_orientations(
        self,
        R: FloatArray,
        limits: WorkspaceLimits | None = None,
        max_condition: float | None = None,
    ) -> tuple[NDArray[np.int8], FloatArray, FloatArray, FloatArray]:
        """The paper's classification of orientations ``R`` (N, 3, 3), for the machine
        workspace's slices: each pose's :class:`~pm_pin.psus.workspace.Reason` code, the
        worst leg's kappa_I, kappa_II and the slider travels [m] (N, 3) (inf where not
        reached). ``limits``: a :class:`~pm_pin.psus.workspace.WorkspaceLimits` (default:
        ``pm-pin workspace``'s), both condition thresholds set to ``max_condition`` where
        given."""
        from pm_pin.psus.workspace import WorkspaceLimits

        lim = WorkspaceLimits() if limits is None else limits
        if max_condition is not None:
            lim = replace(lim, max_type1_condition=max_condition, max_type2_condition=max_condition)
        pl = self.orientation_evaluator(lim).evaluate(R)
        return pl.reason, np.max(pl.type1_condition, axis=-1), pl.type2_condition, pl.s


def engine_of(obj: Machine | Mechanism) -> ChainEngine | PaperEngine:
    """The engine of a machine (chain) or of the paper's mechanism (closed form)."""
    from pm_pin.machine.model import Machine

    if isinstance(obj, Machine):
        return ChainEngine(obj)
    return PaperEngine(obj)


# ====================================================================== beyond the protocol
# Issue 24: the modules above ``chain`` (planning/, machine/, drive/) reach the paper's
# closed form only through an engine. Their entry points still take the paper's
# Mechanism and wrap it with as_engine; what they ask besides MechanismModel is
# EngineModel below, which both engines implement (ChainEngine where it means
# something for a chain, else EngineUnsupported).


class EngineUnsupported(PmPinError, NotImplementedError):
    """A call an engine does not answer (it has no meaning for that engine).

    Attributes:
        engine: The engine's class name.
        method: The call.
    """

    def __init__(self, engine: str, method: str, why: str) -> None:
        self.engine, self.method = engine, method
        super().__init__(f"{engine}.{method} is not available: {why}")


@dataclass(frozen=True)
class ActuatorConditioning:
    """Singularity measures of N poses, the type I one per actuator.

    Attributes:
        type1: Type I condition number of each actuator's leg, (N, na) (the paper's
            kappa_I = L / |l_i . u_i|: a rod perpendicular to its rail is inf).
        type2: Type II condition number, (N,).
        det_sign: Sign of the assembly determinant, (N,).
    """

    type1: FloatArray
    type2: FloatArray
    det_sign: NDArray[np.int8]


@runtime_checkable
class EngineModel(MechanismModel, Protocol):
    """:class:`~pm_pin.machine.protocol.MechanismModel` and what the paper's planner
    (:mod:`pm_pin.planning.topp` and its checks, jog, timing), its stepper simulation
    and ``pm-pin plan``'s machine ask besides (see :class:`PaperEngine`'s methods)."""

    def why_unreachable(self, position: FloatArray, R: FloatArray) -> tuple[int, str] | None:
        """One pose: the actuator to blame (1-based, 0: none) and why it is out of reach."""
        ...

    def ik_checked(self, position: FloatArray, R: FloatArray) -> FloatArray:
        """Actuated values of N poses (or one), raising the engine's error out of reach."""
        ...

    def leg_conditioning(
        self, position: FloatArray, R: FloatArray, actuated: FloatArray | None = None
    ) -> ActuatorConditioning:
        """Type I per actuator, type II and the assembly sign at N poses."""
        ...

    def actuated_coordinates(self) -> tuple[NDArray[np.intp], FloatArray, NDArray[np.intp]]:
        """Actuated indices in q, offsets [m or rad], indices in v."""
        ...

    def simulate(
        self,
        duration: float,
        effort: Callable[[float, FloatArray, FloatArray], ArrayLike],
        dt: float = 5e-4,
        start: tuple[FloatArray, FloatArray] | None = None,
        armature: ArrayLike | None = None,
        kp: float | None = None,
        kd: float | None = None,
    ) -> SimulationResult:
        """Forward dynamics from rest at ``start`` under actuator efforts."""
        ...

    def as_machine(self, axis: AxisDrive, max_velocity: float, max_acceleration: float) -> Machine:
        """The mechanism as a machine, every actuator on ``axis``."""
        ...


#: What the entry points of planning, sizing and simulation accept: an engine, or the
#: paper's Mechanism (wrapped by :func:`as_engine`).
MechanismLike = Union[MechanismModel, "Mechanism"]

#: The last few paper engines made by as_engine, by the mechanism's id (the engine holds
#: its mechanism, so an id is not reused while its entry lives).
_PAPER_ENGINES: OrderedDict[int, PaperEngine] = OrderedDict()
_PAPER_ENGINES_KEPT = 8


def as_engine(obj: MechanismLike) -> EngineModel:
    """The engine of ``obj``: the paper's Mechanism wrapped in a :class:`PaperEngine`
    (the same one for the same mechanism, among the last eight); any
    :class:`~pm_pin.machine.protocol.MechanismModel` as it is (the paper's planner then
    calls :class:`EngineModel`'s methods of it, which both engines have).

    Raises:
        InvalidArgument: ``obj`` is neither.
    """
    from pm_pin.psus.mechanism import Mechanism

    if isinstance(obj, Mechanism):
        eng = _PAPER_ENGINES.get(id(obj))
        if eng is None or eng.mech is not obj:
            eng = PaperEngine(obj)
            _PAPER_ENGINES[id(obj)] = eng
            while len(_PAPER_ENGINES) > _PAPER_ENGINES_KEPT:
                _PAPER_ENGINES.popitem(last=False)
        else:
            _PAPER_ENGINES.move_to_end(id(obj))
        return eng
    if isinstance(obj, EngineModel):
        return obj
    if isinstance(obj, MechanismModel):
        missing = [k for k in _ENGINE_EXTRA if not callable(getattr(obj, k, None))]
        raise InvalidArgument(
            "mechanism",
            f"{type(obj).__name__} has the protocol but not {', '.join(missing)} "
            "(EngineModel), which planning, jog and the stepper simulation call",
        )
    raise InvalidArgument(
        "mechanism",
        "must be the paper's Mechanism or an engine (ChainEngine, PaperEngine), "
        f"got {type(obj).__name__}",
    )


#: What EngineModel adds to MechanismModel (named in as_engine's refusal).
_ENGINE_EXTRA = (
    "why_unreachable",
    "ik_checked",
    "leg_conditioning",
    "actuated_coordinates",
    "simulate",
    "as_machine",
)


def as_paper_engine(obj: MechanismLike, what: str) -> PaperEngine:
    """:func:`as_engine` for the paper's own analyses (``what``, e.g. its planner): the
    paper's Mechanism or its :class:`PaperEngine`.

    Raises:
        InvalidArgument: anything else, a machine file's engine included (its plans come
            from :func:`pm_pin.planning.machine_topp.plan_machine`).
    """
    eng = as_engine(obj)
    if not isinstance(eng, PaperEngine):
        raise InvalidArgument(
            "mechanism",
            f"{what} runs the paper's mechanism, got {type(eng).__name__} (a machine file "
            "plans with pm_pin.planning.machine_topp.plan_machine)",
        )
    return eng
