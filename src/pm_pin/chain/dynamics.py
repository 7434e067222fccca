"""Constrained inverse and forward dynamics of any closed chain.

**Inverse dynamics.** The tree's equations of motion are
M a + h = S^T tau + G^T lambda, with tau the actuator efforts and lambda the
closure forces. On the constraint manifold every joint velocity is a linear
function of the actuated rates, v = V dq_a/dt (V from
:meth:`~pm_pin.chain.model.ChainModel.velocity_map`, its actuated rows the
identity), and G V = 0; the principle of virtual power then gives

    tau = V^T (M a + h) = V^T rnea(q, v, a)        [N] or [N m] per actuated joint,

for any joint acceleration a consistent with the closures:
G a + gamma(q, v) = 0, i.e. a = V d2q_a/dt2 + a_0 with G_p a_0,p = -gamma
(:meth:`~pm_pin.chain.model.ChainModel.constraint_drift`). Passive joints are
unactuated. A client that knows q, v, a and V in closed form (the 3-PSU/S
does) calls :meth:`ChainDynamics.efforts` directly.

**Forward dynamics** is ``pin.constraintDynamics`` with the legacy
``RigidConstraintModel`` closures ('3d' and '6d'), Baumgarte-stabilised;
:meth:`ChainDynamics.simulate` integrates it (semi-implicit Euler) under
efforts given as a function of time and state, and reports the closure drift.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.lib.stride_tricks import as_strided
from numpy.typing import ArrayLike

from pm_pin.chain.model import RANK_RTOL, ChainModel, FloatArray
from pm_pin.validate import finite_array


@dataclass(frozen=True)
class ForceProfile:
    """Actuator efforts along a trajectory (for the 3-PSU/S: slider forces).

    Attributes:
        t: Times [s], (N,).
        force: Efforts [N] (prismatic) or [N m] (revolute), positive along the
            joint's axis, (N, n_actuated).
        s, sdot, sddot: Actuated positions [m] or [rad], rates, accelerations,
            (N, n_actuated).
        name: The trajectory's name.
    """

    t: FloatArray
    force: FloatArray
    s: FloatArray
    sdot: FloatArray
    sddot: FloatArray
    name: str = "trajectory"


@dataclass(frozen=True)
class SimulationResult:
    """A forward simulation of a closed chain.

    Attributes:
        t: Times [s], (N,).
        q: Configurations, (N, nq).
        v: Velocities, (N, nv).
        effort: Actuator efforts applied [N] or [N m], (N, n_actuated).
        closure_drift: Per sample, the largest closure error (N,): the norm of one
            closure's residual, for a '3d' closure the distance between the two
            points it joins [m] (a '6d' one mixes [m] and [rad]).
    """

    t: FloatArray
    q: FloatArray
    v: FloatArray
    effort: FloatArray
    closure_drift: FloatArray

    @property
    def max_drift(self) -> float:
        """Largest closure residual over the run [m] or [rad]."""
        return float(np.max(self.closure_drift))


#: Proximal settings of ``pin.constraintDynamics``: accuracy, mu, max iterations.
PROXIMAL = (1e-14, 1e-12, 10)


def _largest_square(vectors: list[FloatArray]) -> float:
    """max |x|^2 over 3-vectors [m^2] (0.0 for none), in plain floats (the hot loop's)."""
    best = 0.0
    for vec in vectors:
        x, y, z = vec.tolist()
        d2 = x * x + y * y + z * z
        if d2 > best:
            best = d2
    return best


class ChainDynamics:
    """Inverse and forward dynamics of one :class:`~pm_pin.chain.model.ChainModel`.

    Holds its own ``pin.Data`` (the model's is left to the kinematics).
    """

    def __init__(self, cm: ChainModel) -> None:
        self.cm = cm
        self.model: pin.Model = cm.model
        self.data: pin.Data = cm.model.createData()
        self.nv = cm.nv
        self.idx_actuated = cm.idx_actuated
        self._cdatas: pin.StdVec_RigidConstraintData | None = None
        self._gains: tuple[float, float] | None = None
        self._drift_views: list[FloatArray] | None = None
        self._error_block: FloatArray | None = None

    # ---------------------------------------------------------- inverse dynamics
    def efforts(self, q: FloatArray, v: FloatArray, a: FloatArray, V: FloatArray) -> FloatArray:
        """tau = V^T rnea(q, v, a) per sample: q (N, nq), v and a (N, nv), V (N, nv, na).

        q, v, a must satisfy the closures at position, velocity and
        acceleration level; returns (N, na).
        """
        model, data, rnea = self.model, self.data, pin.rnea
        tau = np.empty((len(q), self.nv))
        for k in range(len(q)):
            tau[k] = rnea(model, data, q[k], v[k], a[k])
        return np.einsum("nvk,nv->nk", V, tau)

    def motion(
        self, q: ArrayLike, qa_dot: ArrayLike, qa_ddot: ArrayLike
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(v, a, V) at an assembled q for actuated rates and accelerations.

        v = V dq_a/dt (the least-norm velocity: no motion that the actuators
        leave free, e.g. an idle rod spin, is moving). a = V d2q_a/dt2 + a_0 +
        N z: a_0 cancels the closures' drift (least squares on the
        independent rows), N spans the motions left free with the actuators
        locked (null space of G_p) and z makes them obey their own dynamics,
        N^T (M a + h) = 0, since no actuator drives them (least squares when
        they carry no inertia).
        """
        cm = self.cm
        qv = cm.check_configuration(q)
        qd = finite_array(qa_dot, "qa_dot", (len(self.idx_actuated),))
        qdd = finite_array(qa_ddot, "qa_ddot", (len(self.idx_actuated),))
        V = cm.velocity_map(qv)
        v = V @ qd
        a = V @ qdd
        if not cm.closures:
            return v, a, V
        gamma = cm.constraint_drift(qv, v)
        G = cm.constraint_jacobian(qv)
        rows = cm.independent_rows
        Gp = G[np.ix_(rows, cm.idx_passive)]
        a[cm.idx_passive] += np.linalg.lstsq(Gp, -gamma[rows], rcond=None)[0]
        _, sv, vt = np.linalg.svd(Gp)
        rank = int(np.sum(sv > RANK_RTOL * sv[0])) if sv.size and sv[0] > 0 else 0
        if rank < len(cm.idx_passive):
            N = np.zeros((self.nv, len(cm.idx_passive) - rank))
            N[cm.idx_passive] = vt[rank:].T
            M = pin.crba(self.model, self.data, qv)
            M = np.triu(M) + np.triu(M, 1).T
            h = pin.nonLinearEffects(self.model, self.data, qv, v)
            A = N.T @ M @ N
            b = -(N.T @ (M @ a + h))
            a += N @ np.linalg.lstsq(A, b, rcond=RANK_RTOL)[0]
        return v, a, V

    def inverse_dynamics(self, q: ArrayLike, qa_dot: ArrayLike, qa_ddot: ArrayLike) -> FloatArray:
        """Actuator efforts [N] or [N m] (n_actuated,) for a motion of the actuated joints.

        Args:
            q: An assembled configuration, (nq,).
            qa_dot: Actuated rates [m/s] or [rad/s], (n_actuated,).
            qa_ddot: Actuated accelerations [m/s^2] or [rad/s^2], (n_actuated,).
        """
        qv = self.cm.check_configuration(q)
        v, a, V = self.motion(qv, qa_dot, qa_ddot)
        return self.efforts(qv[None], v[None], a[None], V[None])[0]

    def effective_inertia(self, q: ArrayLike) -> FloatArray:
        """diag(V^T M V) at q: the inertia each actuated joint feels [kg] or [kg m^2]."""
        qv = self.cm.check_configuration(q)
        V = self.cm.velocity_map(qv)
        M = pin.crba(self.model, self.data, qv)
        M = np.triu(M) + np.triu(M, 1).T
        return np.diag(V.T @ M @ V).copy()

    # ---------------------------------------------------------- forward dynamics
    def _init_constraints(self, kp: float, kd: float) -> None:
        if self._gains == (kp, kd) and self._cdatas is not None:
            return
        cms = self.cm.constraint_models
        for cmod in cms:
            bp = cmod.m_baumgarte_parameters
            bp.Kp = kp
            bp.Kd = kd
            cmod.setBaumgarteCorrectorParameters(bp)
        self._cdatas = pin.StdVec_RigidConstraintData([c.createData() for c in cms])
        # Python handles on the vector's elements, made once: iterating the StdVec
        # wraps every element anew, every step
        self._cdata_list = list(self._cdatas)
        pin.initConstraintDynamics(self.model, self.data, cms, self._cdatas)
        self._drift_views = self._live_translations()
        self._error_block = self._strided_errors(self._drift_views)
        self._gains = (kp, kd)
        self._prox = pin.ProximalSettings(*PROXIMAL)

    def forward_dynamics(
        self,
        q: ArrayLike,
        v: ArrayLike,
        effort: ArrayLike,
        kp: float = 0.0,
        kd: float = 0.0,
    ) -> FloatArray:
        """Joint accelerations (nv,) of the closed chain under actuator efforts.

        ``pin.constraintDynamics`` with every closure (Baumgarte gains ``kp``
        [1/s^2], ``kd`` [1/s] on the closure error).
        """
        self._init_constraints(kp, kd)
        return self._fd(
            self.cm.check_configuration(q), np.asarray(v, float), np.asarray(effort, float)
        )

    def _fd(self, q: FloatArray, v: FloatArray, f: FloatArray) -> FloatArray:
        tau = np.zeros(self.nv)
        tau[self.idx_actuated] = f
        return np.array(
            pin.constraintDynamics(
                self.model,
                self.data,
                q,
                v,
                tau,
                self.cm.constraint_models,
                self._cdatas,
                self._prox,
            )
        )

    def _drift_of(self, c: FloatArray) -> float:
        """Largest norm of one closure's block of the residual c [m] or [rad]."""
        best, start = 0.0, 0
        for closure in self.cm.closures:
            block = c[start : start + closure.rows]
            best = max(best, math.sqrt(float(block @ block)))
            start += closure.rows
        return best

    def _live_translations(self) -> list[FloatArray] | None:
        """For point closures, numpy views [m] of each closure's c1Mc2 translation in
        the constraint data, which every ``constraintDynamics`` call overwrites in place
        (read without a Python wrapper a step); None otherwise, or where the bindings
        hand out copies: checked by writing through each view and reading the data back."""
        if self.cm._point_frames is None:
            return None
        views = []
        for cd in self._cdata_list:
            view = cd.c1Mc2.translation
            if not (isinstance(view, np.ndarray) and view.shape == (3,) and view.flags.writeable):
                return None
            saved = float(view[0])
            view[0] = saved + 1.0
            live = float(cd.c1Mc2.translation[0]) == saved + 1.0
            view[0] = saved
            if not live:
                return None
            views.append(view)
        return views

    @staticmethod
    def _strided_errors(views: list[FloatArray] | None) -> FloatArray | None:
        """The live translations of :meth:`_live_translations` as ONE read-only (n, 3)
        view [m], where they lie at one stride in memory (the constraint data are the
        elements of one std::vector): the step loop copies all of them with one
        assignment instead of reading them as floats (benchmarks/dynamics.py). None
        otherwise: no views, or addresses not evenly spaced."""
        if not views:
            return None
        addr = [int(v.__array_interface__["data"][0]) for v in views]
        if any(v.strides != (8,) or v.dtype != np.float64 for v in views):
            return None
        stride = addr[1] - addr[0] if len(addr) > 1 else 24
        # rows must not overlap, and every view must be where the stride puts it
        if abs(stride) < 24 or any(b - a != stride for a, b in itertools.pairwise(addr)):
            return None
        block: FloatArray = as_strided(
            views[0], shape=(len(views), 3), strides=(stride, 8), writeable=False
        )
        return block

    def _drift_in_data(self, q: FloatArray) -> float:
        """:meth:`_drift_of` at q, the configuration of the last ``constraintDynamics`` call.

        For point ('3d') closures its constraint data hold the error: the vector
        between the two points, in the first contact frame, so its norm is the
        distance, without evaluating the residual;
        otherwise the residual of q (``constraintDynamics`` does not leave the
        joint placements in ``data``). The vector is read as the translation of
        c1Mc2, of which Pinocchio's ``contact_placement_error`` is the negative
        (the same squares), through the views of :meth:`_live_translations` where
        the bindings give them.
        """
        views = self._drift_views
        if views is None:
            if self.cm._point_frames is None:
                return self._drift_of(self.cm._res(q))
            views = [cd.c1Mc2.translation for cd in self._cdata_list]
        return math.sqrt(_largest_square(views))

    def _steps_general(
        self,
        steps: int,
        effort: Callable[[float, FloatArray, FloatArray], ArrayLike],
        q: FloatArray,
        v: FloatArray,
        ts: FloatArray,
        T: FloatArray,
        Q: FloatArray,
        Vs: FloatArray,
        drift: FloatArray,
        idx_a: Any,
        dts: FloatArray,
    ) -> None:
        """The step loop of :meth:`simulate` for any chain: fills rows 1.. of Q and Vs
        [rad or m, per s], the efforts in rows 0..steps-1 of T, ``drift[:steps]`` [m]."""
        cm, model, data = self.cm, self.model, self.data
        integrate, cdyn = pin.integrate, pin.constraintDynamics
        cmodels, cdatas, prox = cm.constraint_models, self._cdatas, self._prox
        euclidean, dt = cm.euclidean, float(dts[0])
        drift_in_data, views = self._drift_in_data, self._drift_views
        ts_list = ts.tolist()
        # the rows as views made once (indexing an array makes a view each time)
        T_rows, Q_rows, V_rows = list(T), list(Q), list(Vs)
        mul, add = np.multiply, np.add
        for k in range(steps):
            f = effort(ts_list[k], q, v)
            tau = T_rows[k]
            tau[idx_a] = f  # also checks its shape
            a = cdyn(model, data, q, v, tau, cmodels, cdatas, prox)
            # constraintDynamics left the kinematics of q in data: its closure error
            if views is None:
                drift[k] = drift_in_data(q)
            else:  # as _drift_in_data, squared (the roots taken after the run)
                drift[k] = _largest_square(views)
            # in place in the result rows: no temporaries
            vn, qn = V_rows[k + 1], Q_rows[k + 1]
            add(mul(a, dts, vn), v, vn)
            if euclidean:
                add(mul(vn, dts, qn), q, qn)
            else:
                qn[:] = integrate(model, q, dt * vn)
            q, v = qn, vn
        if views is not None:
            np.sqrt(drift[:steps], out=drift[:steps])

    def simulate(
        self,
        q0: ArrayLike,
        duration: float,
        effort: Callable[[float, FloatArray, FloatArray], ArrayLike],
        dt: float = 5e-4,
        v0: ArrayLike | None = None,
        armature: ArrayLike | None = None,
        kp: float | None = None,
        kd: float | None = None,
    ) -> SimulationResult:
        """Integrate the closed chain for ``duration`` [s] with step ``dt`` [s].

        Args:
            q0: Start configuration (assembled), (nq,).
            effort: ``effort(t, q, v) -> (n_actuated,)`` actuator efforts.
            v0: Start velocity (default rest), (nv,).
            armature: Extra inertia added to each actuated coordinate for the
                run [kg] or [kg m^2] (a motor's reflected inertia), (n_actuated,).
            kp: Baumgarte position gain [1/s^2]; by default omega_b^2, critically
                damped at omega_b = 2 pi / (20 dt).
            kd: Baumgarte velocity gain [1/s]; by default 2 omega_b.

        Semi-implicit Euler: v += dt a, then q = integrate(q, dt v).
        """
        if not (duration > 0 and dt > 0 and math.isfinite(duration) and math.isfinite(dt)):
            raise ValueError(
                f"duration and dt must be finite and > 0 s, got duration={duration}, dt={dt}"
            )
        omega_b = 2.0 * math.pi / (20.0 * dt)
        kp = omega_b**2 if kp is None else kp
        kd = 2.0 * omega_b if kd is None else kd
        self._init_constraints(kp, kd)
        cm, model = self.cm, self.model
        q = np.array(cm.check_configuration(q0, "q0"))
        v = np.zeros(self.nv) if v0 is None else np.array(v0, dtype=float)
        saved = np.array(model.armature)
        if armature is not None:
            arm = saved.copy()
            arm[self.idx_actuated] += np.asarray(armature, dtype=float)
            model.armature = arm
        steps = math.ceil(duration / dt)
        ts = np.arange(steps + 1) * dt
        Q = np.empty((steps + 1, cm.nq))
        Vs = np.empty((steps + 1, self.nv))
        F = np.zeros((steps + 1, len(self.idx_actuated)))
        drift = np.zeros(steps + 1)
        Q[0], Vs[0] = q, v
        cdyn, data = pin.constraintDynamics, self.data
        cmodels, cdatas, prox = cm.constraint_models, self._cdatas, self._prox
        idx_a: Any = self.idx_actuated
        if len(idx_a) and np.array_equal(idx_a, np.arange(idx_a[0], idx_a[0] + len(idx_a))):
            idx_a = slice(int(idx_a[0]), int(idx_a[0]) + len(idx_a))  # a slice: cheaper
        # the efforts of step k in row k of T (its actuated columns are F): one
        # assignment a step, and the row is the model's tau
        T = np.zeros((steps + 1, self.nv))
        # dt as an array: numpy multiplies by an array faster than by a Python float
        # (same products); ufuncs with a positional out
        dts, mul, add = np.full(self.nv, dt), np.multiply, np.add
        block = self._error_block
        try:
            if block is not None and cm.euclidean:
                # the common case in one loop without branches: the closure errors
                # copied a step (their norms taken after the run), the rows of the
                # results walked by zip (no index, no list of row views built first)
                E = np.empty((steps, *block.shape))
                rows = zip(ts[:steps].tolist(), T[:steps], E, Q[1:], Vs[1:], strict=True)
                for t, tau, err, qn, vn in rows:
                    tau[idx_a] = effort(t, q, v)  # also checks its shape
                    a = cdyn(model, data, q, v, tau, cmodels, cdatas, prox)
                    # constraintDynamics left the closure errors at q in its data
                    err[...] = block
                    # in place in the result rows: no temporaries
                    add(mul(a, dts, vn), v, vn)
                    add(mul(vn, dts, qn), q, qn)
                    q, v = qn, vn
                # as _drift_in_data: the largest |error|^2 over the closures, then the root
                ex, ey, ez = E[:, :, 0], E[:, :, 1], E[:, :, 2]
                np.sqrt(np.max(ex * ex + ey * ey + ez * ez, axis=1), out=drift[:steps])
            else:
                self._steps_general(steps, effort, q, v, ts, T, Q, Vs, drift, idx_a, dts)
                q = Q[steps]
            drift[steps] = self._drift_of(cm.residual(q))
        finally:
            model.armature = saved
        F[:] = T[:, idx_a]
        if steps:
            F[-1] = F[-2]
        return SimulationResult(ts, Q, Vs, F, drift)
