"""The closed-chain solvers: projection, assembly and closed-loop FK (IK: :mod:`pm_pin.chain.ik`).

All of them are one Gauss-Newton iteration with Levenberg-Marquardt damping
(:meth:`ChainSolvers.solve`) on the closure equations c(q) = 0, optionally
stacked with task equations e(q) = 0 (a frame's target position and/or
orientation, for the IK), over a chosen set of free coordinates:

- the step solves [G; J_e]_f dq_f = -[c; e]: exactly when square (the usual
  case: as many independent equations as free coordinates), least-norm when
  wide (free motions the equations do not fix stay put), least squares when
  tall;
- when the closures have redundant rows (a planar loop closed as '6d'), the
  step uses the model's ``independent_rows``; where those are singular (or
  before they are known, while assembling) a rank-revealing least-squares
  step (SVD, relative threshold :data:`RANK_RTOL`) is taken instead, so
  redundancy is handled by rank;
- a step that does not reduce |[c; e]| is retried with damping lambda
  (x10 per failure, /10 per success); a step longer than :data:`MAX_STEP` is
  shortened; convergence is checked on every row (|[c; e]| <= tol).

:meth:`ChainSolvers.fk` fixes the actuated coordinates and solves the
closures for the passive ones; :meth:`pm_pin.chain.ik.ChainIK.ik` fixes a
frame's pose (or position, or orientation) and solves for every coordinate.
Both keep the working mode of the guess (the sign of the determinant of the square system,
which changes only through a singularity) and approach the target in 2, 4,
... 16 equal steps if Newton from the guess fails or changes mode.

**Warm starts** (a path, each sample from the last solution) live in a
:class:`WarmStart` that the caller owns and passes (``warm=``; a servo,
:class:`~pm_pin.chain.servo.ChainServo`, holds one with its last q), or that
one call makes for itself: the model keeps nothing from call to call, so
the same call with the same arguments gives the same answer bit for bit,
whatever ran before. With one, the step operator of the last solve is reused
(chord steps); the first step of the next sample is taken from a predicted
residual instead of an evaluated one (the linear model at the last solution,
plus the second-order term it missed at the sample before when the Jacobian
there is known); after an FK solve the mode's determinant is certified from
the last operator when |I - G_p X| <= 1/2 rather than recomputed
(:meth:`ChainSolvers._sign_after_solve`). They change the time a solve takes
and the last bits of its answer (within the tolerance), not what it accepts:
every solution is checked on its evaluated residual, and its mode on its own
Jacobian.

**Chains without an assembly sign** (idle DOF: G_p is wide, so det G_p says
nothing): FK follows the straight path in actuated space from the guess's own
actuated values to the target (:meth:`ChainSolvers._track`), so the mode is
the guess's branch continued, and a path that meets a singularity is refused.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from pm_pin.core.chain import BAD_INPUT, OK, TRACK_SINGULAR, TRACK_WHY
from pm_pin.errors import ConvergenceError, InvalidArgument
from pm_pin.validate import finite_array

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]
#: The solvers' warm start: (free set, (rank_only, task key), step operator P, the
#: Jacobian P was made from (on the rows it used, every column; None if not kept), the
#: velocity coordinates of P's rows (None: one row per coordinate, zero where not free)).
OperatorCache = tuple[Any, tuple[bool, Any], FloatArray, FloatArray | None, IntArray | None]
#: The last solution q of the closures alone: (q.tobytes(), c(q), G(q) if it was computed
#: there, else None, (q_prev.tobytes(), c(q_prev)) when q was solved from the solution
#: q_prev before it, else None). Bytes, not arrays: what the caller does with the arrays
#: it was given cannot change them.
LastSolution = tuple[bytes, FloatArray, FloatArray | None, tuple[bytes, FloatArray] | None]


#: Default tolerance of the closure solvers on |c| ([m], with [rad] for '6d' rows).
DEFAULT_TOL = 1e-12
#: Largest change of the free coordinates in one solver step ([m] or [rad], Euclidean norm).
MAX_STEP = 0.3
#: Relative singular-value threshold for the rank of the closure Jacobian.
RANK_RTOL = 1e-9
#: A chord step (old Jacobian) must shrink |c| by this factor, else the Jacobian is renewed.
CHORD_CONTRACTION = 1e-2
#: Relative singular value of G_p below which FK errors say "near a singularity" [-].
NEAR_SINGULAR = 1e-2
#: Step counts tried by the continuation when Newton from the guess fails.
CONTINUATION_STEPS = (2, 4, 8, 16)
#: Path tracking of FK without an assembly sign (:meth:`ChainSolvers._track`): corrector
#: iteration cap, largest correction relative to the predicted move [-], smallest step
#: (fraction of the path) before the path is refused as meeting a singularity.
TRACK_ITER = 12
#: Tolerance on |c| of the tracked path's intermediate points [m or rad].
TRACK_TOL = 1e-9
TRACK_CORRECTION = 0.5
TRACK_MIN_STEP = 1e-6


class TrackingError(ConvergenceError):
    """The tracked FK path meets a singularity (:meth:`ChainSolvers._track`)."""


class WarmStart:
    """What a solve hands on to the next one: it speeds the next up, nothing else.

    A model keeps none of this: each call of :meth:`ChainSolvers.fk`,
    :meth:`~pm_pin.chain.ik.ChainIK.ik` or :meth:`ChainSolvers.solve` makes its own
    unless given one, so the same call returns the same answer whatever ran
    before; a caller that wants a warm start across calls owns one
    (:class:`~pm_pin.chain.servo.ChainServo`). Its answers then depend on its
    history within the solver tolerance (and keep the assembly mode), no more.

    Attributes:
        operator: The last step operator (:data:`OperatorCache`), or None.
        last: The last solution of the closures alone (:data:`LastSolution`), or None.
        signed: The operator ~ G_p^-1 made after an FK solve, the sign of its
            determinant and I, or None.
        sign: (q bytes, assembly sign) at the last solution, or None.
        ik_mode: (q bytes, task key, working-mode sign) at the last IK solution.
    """

    __slots__ = ("ik_mode", "last", "operator", "sign", "signed")

    def __init__(self) -> None:
        self.operator: OperatorCache | None = None
        self.last: LastSolution | None = None
        self.signed: tuple[FloatArray, int, FloatArray] | None = None
        self.sign: tuple[bytes, int] | None = None
        self.ik_mode: tuple[bytes, Any, int] | None = None


try:  # numpy's gufuncs behind linalg.solve/inv, without their per-call wrapper (2-3x faster)
    from numpy.linalg import _umath_linalg

    _solve_square: Callable[[FloatArray, FloatArray], FloatArray] = _umath_linalg.solve1
    _inv: Callable[[FloatArray], FloatArray] = _umath_linalg.inv
    _det: Callable[[FloatArray], float] = _umath_linalg.det
except (ImportError, AttributeError):  # pragma: no cover - another numpy layout
    _solve_square = np.linalg.solve
    _inv = np.linalg.inv
    _det = np.linalg.det


def _operator(A: FloatArray, n: int, rank_only: bool) -> FloatArray:
    """P with dq = -P c the Gauss-Newton step of A dq = -c (A: rows x n).

    Square: A^-1; tall: (A^T A)^-1 A^T; wide: A^T (A A^T)^-1 (least norm);
    singular, or ``rank_only``: the pseudo-inverse with singular values below
    RANK_RTOL dropped (a rank-revealing step).
    """
    if not rank_only:
        with np.errstate(all="ignore"):
            m = A.shape[0]
            if m == n:
                P = _inv(A)
            elif m > n:
                P = _inv(A.T @ A) @ A.T
            else:
                P = A.T @ _inv(A @ A.T)
        if np.isfinite(P).all():
            return np.asarray(P)
    return np.linalg.pinv(A, rcond=RANK_RTOL)


def _on_all_rows(P: FloatArray, idx: IntArray | None, nv: int) -> FloatArray:
    """The operator P of the ``idx`` coordinates with a (zero) row for each of the others.

    Its step dq = -P c has every velocity coordinate: q + dq needs no indexing, and
    leaves the others exactly as they were (x + 0.0 == x).
    """
    if idx is None:
        return P
    out = np.zeros((nv, P.shape[1]))
    out[idx] = P
    return out


class ChainSolvers:
    """The solvers of :class:`~pm_pin.chain.model.ChainModel` (a mixin; module docstring).

    The model provides the attributes below and ``_res`` (closure residual,
    leaving the kinematics in ``data``), ``_jac`` (its Jacobian there),
    ``check_configuration``, ``actuated``, ``_with_actuated_fast`` and
    ``_frame_id``.
    """

    model: pin.Model
    nq: int
    nv: int
    n_constraints: int
    euclidean: bool
    idx_actuated: IntArray
    idx_passive: IntArray
    q_home: FloatArray
    _solver_rows: IntArray | None
    last_iterate: FloatArray
    #: The compiled core that runs FK and IK (a :class:`~pm_pin.core.chain.CoreChain`),
    #: or None: the Python engine here runs them (the model's ``backend``).
    _core: Any = None
    #: ``data`` is brought to the last compiled solution when it is next read: that q
    #: (written by the core where a solve converges) and whether data lags behind it.
    _data_q: FloatArray | None = None
    _data_stale: bool = False

    @property
    def data(self) -> pin.Data:
        """The chain's ``pin.Data``. After a solve the joint placements in it (``oMi``,
        Pinocchio's ``forwardKinematics``) are those of the solution, as the Python
        engine leaves them. After a solve on the compiled core that update is lazy: it is
        made when ``data`` is next read (so a solve nobody reads the data of does not pay
        for it). Hence read ``cm.data`` after the solve: a reference to the same object
        taken before a compiled solve still shows the kinematics from before it."""
        if self._data_stale:
            self._data_stale = False
            pin.forwardKinematics(self.model, self._data, self._data_q)
        return self._data

    @data.setter
    def data(self, value: pin.Data) -> None:
        self._data = value
        self._data_stale = False

    def _res(self, q: FloatArray) -> FloatArray:  # pragma: no cover - the model's
        raise NotImplementedError

    def _jac(self) -> FloatArray:  # pragma: no cover - the model's
        raise NotImplementedError

    def check_configuration(self, q: ArrayLike, name: str = "q") -> FloatArray:  # pragma: no cover
        raise NotImplementedError

    def actuated(self, q: ArrayLike) -> FloatArray:  # pragma: no cover - the model's
        raise NotImplementedError

    def _with_actuated_fast(self, q: FloatArray, v: FloatArray) -> FloatArray:  # pragma: no cover
        raise NotImplementedError

    def _frame_id(self, frame: str) -> int:  # pragma: no cover - the model's
        raise NotImplementedError

    # ------------------------------------------------------------------ core
    def solve(
        self,
        q0: ArrayLike,
        free: ArrayLike | None = None,
        tol: float = DEFAULT_TOL,
        max_iter: int = 50,
        what: str = "closure projection",
        task: Any = None,
        anchor: FloatArray | None = None,
        warm: WarmStart | None = None,
    ) -> tuple[FloatArray, int]:
        """Move the ``free`` coordinates of ``q0`` until the closures (and ``task``) hold.

        Newton steps dq_f = -P [c; e] with the step operator P of the
        Jacobian (its inverse when square, else the least-squares /
        least-norm inverse on the independent rows, else a rank-revealing
        pseudo-inverse). P is kept while each step shrinks |[c; e]| by
        :data:`CHORD_CONTRACTION` or more (a chord step: no new Jacobian),
        recomputed at the current point otherwise; a step that fails with a
        fresh P is damped (Levenberg-Marquardt). The last P of the same
        ``free`` set and kind of task warm-starts the next call (a
        trajectory's next sample needs no Jacobian for its first step).

        With an ``anchor`` (the last solution a solve of this model found, of
        which ``q0`` changes only coordinates that are not free: the previous
        sample of a path), the first step is taken from a predicted residual
        instead of an evaluation of c(q0) (:meth:`_predicted_residual`); the
        step is kept only if the |c| evaluated after it is below
        sqrt(:data:`CHORD_CONTRACTION`) times the predicted |c(q0)|, else the
        solve starts from ``q0`` as without the anchor. Only the speed depends
        on it: convergence is checked on evaluated residuals either way.

        Args:
            q0: Starting configuration, (nq,) (not checked: callers do).
            free: Velocity indices of the coordinates that may move (default: all).
            tol: Tolerance on |[c; e]| (Euclidean norm of every row).
            max_iter: Iteration cap (steps).
            what: Name of the solve, for the error message.
            task: Extra equations e(q) = 0 (a :class:`~pm_pin.chain.ik.PoseTask`: its
                ``residual()``, ``jacobian()``, ``rows`` and ``key``).
            anchor: The configuration ``q0`` was made from, (nq,) (see above;
                ignored unless it is the last solution, with no task).
            warm: What earlier solves handed on (:class:`WarmStart`), updated here;
                default: none (a fresh one, dropped on return).

        Returns:
            (q, iterations); the kinematics of q are left in ``data``.

        Raises:
            ConvergenceError: with the last iterate's |[c; e]| (the iterate
                itself is left in ``last_iterate``, its kinematics in ``data``).
        """
        q = q0.copy() if type(q0) is np.ndarray and q0.dtype == np.float64 else np.array(q0, float)
        if warm is None:
            warm = WarmStart()
        if free is None or (type(free) is np.ndarray and free.dtype == np.intp):
            idx = free  # None, or the solvers' own index arrays: as np.asarray would give
        else:
            idx = np.asarray(free, dtype=np.intp)
        rows = self._solver_rows
        rank_only = rows is not None and len(rows) == 0  # rows unknown yet: rank steps
        if rank_only:
            rows = None
        n = self.nv if idx is None else len(idx)
        key = None if task is None else task.key
        tol2 = tol * tol
        euclidean = self.euclidean
        P: FloatArray | None = None  # step operator
        G_old: FloatArray | None = None  # the Jacobian P was made from (all columns)
        P_idx: IntArray | None = None  # the coordinates of P's rows (None: all, in order)
        fresh = False  # P was made at the current q
        G: FloatArray | None = None  # Jacobian at the current q (None: not computed)
        cache = warm.operator
        if cache is not None and cache[0] is free and cache[1] == (rank_only, key):
            P, G_old, P_idx = cache[2], cache[3], cache[4]
        limit = CHORD_CONTRACTION**2
        res = self._res
        it = 0
        c: FloatArray | None = None
        last = warm.last
        # the anchor is the last solution: q0 is a path's next sample
        chained = (
            anchor is not None and task is None and last is not None and last[0] == anchor.tobytes()
        )
        if chained and P is not None and rows is None and euclidean and G_old is not None:
            assert anchor is not None and last is not None
            # the first step from the predicted residual, no c(q0)
            c_pred = self._predicted_residual(q, anchor, last, G_old, idx)
            n2_pred = float(c_pred.dot(c_pred))
            dq = P.dot(c_pred)
            if n2_pred > tol2 and dq.dot(dq) <= MAX_STEP * MAX_STEP:
                if P_idx is None:
                    q_try = q - dq
                else:
                    q_try = q.copy()
                    q_try[P_idx] -= dq
                c_try = res(q_try)
                n2_try = float(c_try.dot(c_try))
                if n2_try < CHORD_CONTRACTION * n2_pred:
                    q, c, n2, it = q_try, c_try, n2_try, 1
        if c is None:
            c = res(q)
            if task is not None:
                c = np.concatenate([c, task.residual()])
            n2 = float(c.dot(c))
        if task is not None and rows is not None:  # the task rows are all kept
            n_c = self.n_constraints
            rows = np.concatenate([rows, np.arange(n_c, n_c + task.rows)])
        if P is not None and rows is None:
            # fast path (a warm start): chord steps with the cached operator while they contract
            while it < max_iter and n2 > tol2:
                dq = P.dot(c)
                if dq.dot(dq) > MAX_STEP * MAX_STEP:
                    break
                if not euclidean:
                    q_try = self._step(q, P_idx, -dq)
                elif P_idx is None:  # an operator with a row per coordinate: no indexing
                    q_try = q - dq
                else:
                    q_try = q.copy()
                    q_try[P_idx] -= dq
                c_try = res(q_try)
                if task is not None:
                    c_try = np.concatenate([c_try, task.residual()])
                n2_try = float(c_try.dot(c_try))
                if not n2_try < limit * n2:
                    if n2_try < n2:  # progress, but slow: keep it, renew the Jacobian
                        q, c, n2, it = q_try, c_try, n2_try, it + 1
                    else:  # the Jacobian below is taken at the current iterate
                        res(q)
                        if task is not None:
                            task.residual()
                    P = G_old = None
                    break
                q, c, n2, it = q_try, c_try, n2_try, it + 1
            if n2 <= tol2:
                if P is not None:
                    warm.operator = (free, (rank_only, key), P, G_old, P_idx)
                warm.last = self._solution_record(q, c, task, last, chained)
                return q, it
        lam = 0.0
        start = it
        for it in range(start, max_iter + 1):
            if n2 <= tol2:
                if P is not None:
                    warm.operator = (free, (rank_only, key), P, G_old, P_idx)
                warm.last = self._solution_record(q, c, task, last, chained)
                return q, it
            if it == max_iter:
                break
            if G is None and (P is None or lam > 0.0 or rank_only):
                G = self._jac()
                if task is not None:
                    G = np.concatenate([G, task.jacobian()])
            step_idx = idx  # the coordinates dq moves (None: every one)
            if lam == 0.0 and rank_only:  # rows unknown (assembling): a rank-revealing step
                assert G is not None
                Gf = G if idx is None else G[:, idx]
                dq = np.linalg.lstsq(Gf, -c, rcond=RANK_RTOL)[0]
                fresh = True
            elif lam == 0.0:
                if P is None:
                    assert G is not None
                    Gf = G if idx is None else G[:, idx]
                    P = _on_all_rows(
                        _operator(Gf if rows is None else Gf[rows], n, False), idx, self.nv
                    )
                    G_old, P_idx = (G if rows is None else G[rows]), None
                    fresh = True
                dq = P.dot(c if rows is None else c[rows])
                np.negative(dq, out=dq)
                step_idx = P_idx
            else:
                assert G is not None
                Gf = G if idx is None else G[:, idx]
                if rows is not None:
                    Gf, cf = Gf[rows], c[rows]
                else:
                    cf = c
                with np.errstate(all="ignore"):
                    if n <= len(cf):
                        dq = _solve_square(Gf.T @ Gf + lam * np.eye(n), -(Gf.T @ cf))
                    else:
                        dq = -Gf.T @ _solve_square(Gf @ Gf.T + lam * np.eye(len(cf)), cf)
            step2 = float(dq.dot(dq))
            if not math.isfinite(step2):
                lam = 1e-6 if lam == 0.0 else 10.0 * lam
                if lam > 1e6:
                    break
                continue
            if step2 > MAX_STEP * MAX_STEP:
                dq *= MAX_STEP / math.sqrt(step2)
            if euclidean and step_idx is None:  # the common case: q and v share their indices
                q_try = q + dq
            else:
                q_try = self._step(q, step_idx, dq)
            c_try = self._res(q_try)
            if task is not None:
                c_try = np.concatenate([c_try, task.residual()])
            n2_try = float(c_try.dot(c_try))
            if n2_try < n2:
                ratio = n2_try / n2
                q, c, n2, G = q_try, c_try, n2_try, None
                if lam > 0.0 or ratio > CHORD_CONTRACTION**2:
                    P = G_old = None  # slow progress (or a damped step): a new Jacobian next
                fresh = False
                lam = 0.0 if lam < 1e-9 else 0.1 * lam
            elif P is not None and not fresh:
                P = G_old = None  # an old operator failed: retry with the Jacobian here
                if G is None:  # made at q, not at the step just refused
                    self._res(q)
                    if task is not None:
                        task.residual()
            else:
                lam = 1e-6 if lam == 0.0 else 10.0 * lam
                if lam > 1e6:
                    break
        warm.operator = None
        self._res(q)  # leave the kinematics of the last iterate in data
        self.last_iterate = q
        raise ConvergenceError(f"{what} (|c| in m or rad)", it, math.sqrt(n2), tol)

    @staticmethod
    def _solution_record(
        q: FloatArray, c: FloatArray, task: Any, last: LastSolution | None, chained: bool
    ) -> LastSolution | None:
        """What :meth:`solve` keeps of a solution q, c(q) for the next (see LastSolution)."""
        if task is not None:
            return None
        prev = (last[0], last[1]) if chained and last is not None else None
        return (q.tobytes(), c, None, prev)

    @staticmethod
    def _predicted_residual(
        q0: FloatArray,
        anchor: FloatArray,
        last: LastSolution,
        G_old: FloatArray,
        idx: IntArray | None,
    ) -> FloatArray:
        """c(q0) predicted from the last solution ``anchor`` (``last``) that q0 was made from.

        With the Jacobian G at the anchor (kept there after an FK solve) and the
        solution before it, q_prev: c(anchor) + G dq + s^2 r, dq = q0 - anchor,
        where r = c(q_prev) - c(anchor) - G (q_prev - anchor) is what the
        linear model missed at q_prev (its second-order term) and s =
        -dq . d / d . d the step along the path relative to the last one
        (d = q_prev - anchor on the coordinates that are not free). Without G
        there: c(anchor) + G_old dq, G_old the Jacobian the cached operator was
        made from (elsewhere, a first-order prediction).
        """
        dq = q0 - anchor
        c_anchor, G, prev = last[1], last[2], last[3]
        if G is None:
            return c_anchor + G_old.dot(dq)
        c_pred = c_anchor + G.dot(dq)
        if prev is not None:
            c_prev = prev[1]
            d_prev = np.frombuffer(prev[0]) - anchor
            d_fixed = d_prev.copy()
            if idx is not None:
                d_fixed[idx] = 0.0
            den = float(d_fixed.dot(d_fixed))
            if den > 0.0:
                s = -float(dq.dot(d_fixed)) / den
                c_pred += (s * s) * (c_prev - c_anchor - G.dot(d_prev))
        return c_pred

    def _step(self, q: FloatArray, idx: IntArray | None, dq: FloatArray) -> FloatArray:
        if self.euclidean:
            out = q.copy()
            if idx is None:
                out += dq
            else:
                out[idx] += dq
            return out
        full = np.zeros(self.nv)
        if idx is None:
            full[:] = dq
        else:
            full[idx] = dq
        return np.asarray(pin.integrate(self.model, q, full))

    # ------------------------------------------------------------ projection
    def project(
        self,
        q: ArrayLike,
        free: ArrayLike | None = None,
        tol: float = DEFAULT_TOL,
        max_iter: int = 50,
    ) -> FloatArray:
        """Project ``q`` onto the constraint manifold c(q) = 0 (least-norm moves).

        Args:
            q: Any configuration, (nq,).
            free: Velocity indices of the coordinates allowed to move (default: all).
        """
        return self.solve(self.check_configuration(q), free, tol, max_iter, "projection")[0]

    def assemble(
        self, q: ArrayLike | None = None, tol: float = DEFAULT_TOL, max_iter: int = 300
    ) -> FloatArray:
        """A configuration that closes every loop, found from ``q`` (default: neutral)."""
        q0 = pin.neutral(self.model) if q is None else self.check_configuration(q)
        return self.solve(q0, None, tol, max_iter, "assembly")[0]

    # ---------------------------------------------------------- working mode
    def _mode_sign(self, G: FloatArray, cols: IntArray | None) -> int:
        """Sign of det of the square system [G; J_e] on ``cols`` (0 when not square, or NaN)."""
        M = G if cols is None else G.take(cols, axis=1)
        if self._solver_rows is not None and len(self._solver_rows):
            n_c = self.n_constraints
            keep = np.concatenate([self._solver_rows, np.arange(n_c, M.shape[0])])
            M = M[keep]
        if M.shape[0] != M.shape[1]:
            return 0
        det = float(_det(M))
        return 1 if det > 0.0 else -1 if det < 0.0 else 0

    def assembly_sign(self, q: ArrayLike, warm: WarmStart | None = None) -> int:
        """Sign of det G_p at q (0 where G_p is not square): the assembly mode indicator.

        It changes only through a singularity of the passive block (the chain
        can move with the actuators locked), so a continuation that keeps it
        stays in one assembly mode. ``warm``: a warm start that may know it
        (the sign at its last solution).
        """
        qv = np.asarray(q, dtype=float)
        cached = None if warm is None else warm.sign
        if cached is not None and cached[0] == qv.tobytes():  # the last solution: known
            return cached[1]
        self._res(qv)
        if warm is not None:  # the Jacobian made here also gives the next solve its operator
            return self._sign_after_solve(qv, warm)
        return self._mode_sign(self._jac(), self.idx_passive)

    def _sign_after_solve(self, q: FloatArray, warm: WarmStart) -> int:
        """assembly_sign(q) right after a solve of the passive coordinates left q in ``data``.

        The Jacobian made for the sign also gives the next solve of the same
        set its first step operator P ~ G_p^-1 (kept with the sign of its
        determinant, in ``warm``). When the operator X the solve used is such
        a one, of sign sigma, and E = I - G_p X has |E|_F <= 1/2, no
        determinant or inverse is computed: I - t E is invertible for every t
        in [0, 1] (|E|_2 <= |E|_F < 1), so det(G_p X) = det(I - E) > 0 and
        det G_p has the sign sigma; P = X (I + E) (I + E^2) (two Newton-Schulz
        steps, G_p P = I - E^4) keeps it, det(I + E) det(I + E^2) > 0.
        Otherwise det G_p and P = G_p^-1 are computed.
        """
        G = self._jac()
        idx = self.idx_passive
        Gp = G.take(idx, axis=1)
        qb = q.tobytes()
        last = warm.last
        if last is not None and last[0] == qb:  # the next path sample's prediction needs G here
            warm.last = (qb, last[1], G, last[3])
        rows = self._solver_rows
        if rows is None:
            # made anew after every FK solve: rows on idx, not worth spreading to every one
            n = len(idx)
            cache, known = warm.operator, warm.signed
            if known is not None and cache is not None and cache[2] is known[0] and n == len(Gp):
                X, sign, eye = known
                E = eye - Gp.dot(X)
                e = E.ravel()
                if e.dot(e) <= 0.25:
                    P = X + X.dot(E)
                    P += P.dot(E.dot(E))  # a second step: G_p P = I - E^4
                    warm.operator = (idx, (False, None), P, G, idx)
                    warm.signed = (P, sign, eye)
                    warm.sign = (qb, sign)
                    return sign
            sign = self._mode_sign(Gp, None)
            P = _operator(Gp, n, False)
            warm.operator = (idx, (False, None), P, G, idx)
            warm.signed = (P, sign, np.eye(n)) if sign else None
        else:
            sign = self._mode_sign(Gp, None)
            if len(rows):
                P = _operator(Gp[rows], len(idx), False)
                warm.operator = (idx, (False, None), P, G[rows], idx)
        warm.sign = (qb, sign)
        return sign

    # ---------------------------------------------------------- continuation
    def _continuation(
        self,
        q0: FloatArray,
        target: FloatArray,
        set_fixed: Callable[[FloatArray, FloatArray], FloatArray],
        get_fixed: Callable[[FloatArray], FloatArray],
        free: IntArray | None,
        tol: float,
        max_iter: int,
        what: str,
        warm: WarmStart,
        keep: Callable[[FloatArray], Any] | None = None,
        keep_solved: Callable[[FloatArray], Any] | None = None,
        task: Callable[[FloatArray], Any] | None = None,
    ) -> FloatArray:
        """Solve with the fixed quantities at ``target``: directly, else in 2..16 steps.

        ``keep`` is an invariant of the solution (e.g. the assembly mode) that
        must match its value at ``q0``; a solve that changes it is rejected.
        ``keep_solved`` computes it right after a solve (reusing the
        kinematics in ``data``; default ``keep``). ``task(value)`` gives the
        task equations for a value of the fixed quantities (IK), when they
        are not coordinates set by ``set_fixed``. ``warm``: the warm start
        the solves share (the caller's, or one made for this call).
        """
        after = keep if keep_solved is None else keep_solved
        ref = None if keep is None else keep(q0)
        first: ConvergenceError | None = None
        try:  # direct Newton from the guess: the usual, warm-started case
            t = None if task is None else task(target)
            q = self.solve(set_fixed(q0, target), free, tol, max_iter, what, t, q0, warm)[0]
            if after is None:
                return q
            got = after(q)
            if got == ref:
                return q
            first = ConvergenceError(
                f"{what}: Newton from the guess changed the working mode {ref} -> {got}"
                " (|c| in m or rad)",
                0,
                float(np.linalg.norm(self._res(q))),
                tol,
            )
        except ConvergenceError as exc:
            first = exc
        start = get_fixed(q0)
        for n_steps in CONTINUATION_STEPS:
            q = q0.copy()
            try:
                for k in range(1, n_steps + 1):
                    value = start + (target - start) * (k / n_steps)
                    q_prev, q = q, set_fixed(q, value)
                    t = None if task is None else task(value)
                    step_tol = tol if k == n_steps else 1e-6
                    q, _ = self.solve(q, free, step_tol, max_iter, what, t, q_prev, warm)
                    if after is not None and after(q) != ref:
                        break
                else:
                    return q
            except ConvergenceError:
                pass
        raise first

    def _track(
        self, q0: FloatArray, target: FloatArray, tol: float, max_iter: int, warm: WarmStart
    ) -> FloatArray:
        """FK along the straight actuated path from ``actuated(q0)`` to ``target``, tracked.

        For a chain without an assembly sign at ``q0`` (idle DOF: G_p is wide,
        or det G_p = 0), this is what says which solution is the guess's mode:
        the one reached by following the solution branch through q0 as the
        actuated values move on the segment. Each step predicts with the
        velocity map (q + V dq_a, V from G at the last point) and corrects with
        Newton on the passive coordinates (to :data:`TRACK_TOL` on the way, ``tol``
        at the end); it is accepted only if the corrector converges in
        :data:`TRACK_ITER` steps (``max_iter`` at the end) and moves q by at most
        :data:`TRACK_CORRECTION` times the predicted move (no jump to another
        branch), else the step is halved (doubled after a success). A step
        below :data:`TRACK_MIN_STEP` of the segment, or a velocity map that
        cannot be solved, means the path meets a singularity: refused.

        Raises:
            ConvergenceError: the path meets a singularity (where, and how near).
        """
        start = self.actuated(q0)
        delta = target - start
        idx = self.idx_passive
        rows = self._solver_rows
        q, t, h = q0, 0.0, 1.0
        while True:
            h = min(h, 1.0 - t)
            t_new = 1.0 if t + h >= 1.0 else t + h
            value = target if t_new == 1.0 else start + delta * t_new
            self._res(q)
            G = self._jac()
            Gr = G if rows is None else G[rows]
            P = _operator(Gr.take(idx, axis=1), len(idx), False)  # least-norm G_p^+ at q
            if not np.isfinite(P).all():
                self._refuse_track(q, t, start, target, "the passive block loses rank", tol)
            # predictor: the velocity map's move, v_p = -G_p^+ G_a dq_a (module docstring)
            dqa = value - self.actuated(q)
            v = np.zeros(self.nv)
            v[self.idx_actuated] = dqa
            v[idx] = -P.dot(Gr.take(self.idx_actuated, axis=1).dot(dqa))
            q_pred = self._with_actuated_fast(self._step(q, None, v), value)
            warm.operator = (idx, (False, None), P, Gr, idx)  # the corrector's chord steps
            warm.last = None
            moved = float(np.linalg.norm(v))
            last = t_new == 1.0  # the end at the caller's tolerance and cap; steps on the way
            step_tol, cap = (tol, max(max_iter, TRACK_ITER)) if last else (TRACK_TOL, TRACK_ITER)
            try:
                q_new, _ = self.solve(q_pred, idx, step_tol, cap, "FK path tracking", warm=warm)
                d = q_new - q_pred if self.euclidean else pin.difference(self.model, q_pred, q_new)
                ok = float(np.linalg.norm(d)) <= TRACK_CORRECTION * moved + 10.0 * tol
            except ConvergenceError:
                ok = False
            if ok:
                q, t = q_new, t_new
                if t == 1.0:
                    return q
                h *= 2.0
                continue
            h *= 0.5
            if h < TRACK_MIN_STEP:
                self._refuse_track(q, t, start, target, "the steps shrink to nothing", tol)

    def _refuse_track(
        self,
        q: FloatArray,
        t: float,
        start: FloatArray,
        target: FloatArray,
        why: str,
        tol: float,
    ) -> None:
        """Raise the ConvergenceError of :meth:`_track` at q, fraction t of the path."""
        raise self._track_error(q, t, start, target, why, tol)

    def _track_error(
        self,
        q: FloatArray,
        t: float,
        start: FloatArray,
        target: FloatArray,
        why: str,
        tol: float,
    ) -> TrackingError:
        """The refusal of a tracked FK path at q, fraction t of it (either backend's)."""
        at = start + (target - start) * t
        return TrackingError(
            f"closed-loop FK: the straight actuated path from the guess's values "
            f"{np.round(start, 9).tolist()} to the target {np.round(target, 9).tolist()} meets "
            f"a singularity at {t:.3g} of the way (actuated {np.round(at, 9).tolist()}): "
            f"{why} (at the last point tracked {self._passive_conditioning(q)}), so the "
            "guess's assembly mode cannot be followed to the target (this chain has no "
            "assembly sign: idle DOF); give a guess nearer the target, or keep_mode=False "
            "(|c| in m or rad)",
            0,
            float(np.linalg.norm(self._res(q))),
            tol,
        )

    # --------------------------------------------------------------------- FK
    def fk(
        self,
        qa: ArrayLike,
        guess: ArrayLike | None = None,
        tol: float = DEFAULT_TOL,
        max_iter: int = 50,
        keep_mode: bool = True,
        warm: WarmStart | None = None,
    ) -> FloatArray:
        """Closed-loop forward kinematics: actuated values [m] or [rad] -> full q.

        The actuated joints are set; the closures are solved for the passive
        coordinates from ``guess`` (default: home), which picks the assembly
        mode; with ``keep_mode`` a solution in another mode (another sign of
        det G_p) is refused. If Newton fails from the guess, the actuated
        values are approached in 2, 4, ... steps. Where the chain has no
        assembly sign at the guess (idle DOF: G_p is not square), the mode is
        the one reached by tracking the straight actuated path from the
        guess's own values to ``qa`` (:meth:`_track`).

        The answer depends on the arguments only: a warm start is the
        ``warm`` argument (a :class:`WarmStart` the caller owns, as
        :class:`~pm_pin.chain.servo.ChainServo` does), never state kept in
        the model.

        Raises:
            InvalidArgument: ``qa`` of the wrong shape or not finite.
            ConvergenceError: no solution in the guess's assembly mode was found
                (near a singularity, or beyond the reach of the chain), or the
                tracked path meets a singularity.
        """
        if self._core is not None:  # the compiled core checks finiteness (BAD_INPUT)
            na = len(self.idx_actuated)
            ok_qa = type(qa) is np.ndarray and qa.dtype == np.float64 and qa.shape == (na,)
            target = qa if ok_qa else self._fk_target(qa)
            if guess is None:
                q0 = self.q_home
            elif (
                type(guess) is np.ndarray
                and guess.dtype == np.float64
                and guess.shape == (self.nq,)
            ):
                q0 = guess
            else:
                q0 = self.check_configuration(guess, "guess")
            return self._fk_checked(target, q0, tol, max_iter, keep_mode, warm)
        target = self._fk_target(qa)
        q0 = self.q_home if guess is None else self.check_configuration(guess, "guess")
        return self._fk_checked(target, q0, tol, max_iter, keep_mode, warm)

    def _fk_target(self, qa: ArrayLike) -> FloatArray:
        """The actuated values of :meth:`fk`, checked (InvalidArgument)."""
        target = finite_array(qa, "actuated values", (len(self.idx_actuated),))
        if target.ndim != 1:
            raise InvalidArgument("actuated values", f"must have one dimension, got {target.shape}")
        return target

    def _fk_checked(
        self,
        target: FloatArray,
        q0: FloatArray,
        tol: float,
        max_iter: int,
        keep_mode: bool,
        warm: WarmStart | None = None,
    ) -> FloatArray:
        """:meth:`fk` of inputs already checked: ``target`` (n_actuated,) finite, ``q0`` (nq,)
        finite (neither is written to). On the compiled core (``warm`` unused: its warm
        start is the guess), else in Python (:meth:`_fk_python`)."""
        core = self._core
        if core is not None:
            try:
                status = core.solve_fk(target, q0, tol, max_iter, keep_mode, self._data_q)
            except InvalidArgument:  # settings the core refuses (tol <= 0): Python's answer
                status = BAD_INPUT
            if status == OK:  # the solution is in _data_q too: data follows when read
                self._data_stale = True
                return core.q_out  # a new array per solve
            if status != BAD_INPUT:
                raise self._core_fk_error(status, target, q0, tol)
            finite_array(target, "actuated values")  # what was not finite: refused here
            self.check_configuration(q0, "guess")
        return self._fk_python(target, q0, tol, max_iter, keep_mode, warm)

    def _core_fk_error(
        self, status: int, target: FloatArray, q0: FloatArray, tol: float
    ) -> ConvergenceError:
        """The refusal of a failed compiled FK, worded as :meth:`_fk_python` words it."""
        rep = self._core.report
        if status == TRACK_SINGULAR:
            q = self._core.q_out.copy()
            why = TRACK_WHY.get(rep.track_why, "?")
            return self._track_error(q, rep.track_t, self.actuated(q0), target, why, tol)
        return ConvergenceError(
            f"closed-loop FK (|c| in m or rad; at the guess {self._passive_conditioning(q0)})",
            rep.iterations,
            rep.residual,
            tol,
        )

    def _fk_python(
        self,
        target: FloatArray,
        q0: FloatArray,
        tol: float,
        max_iter: int,
        keep_mode: bool,
        warm: WarmStart | None = None,
    ) -> FloatArray:
        """:meth:`_fk_checked` in Python: the reference engine, and the fallback."""
        if warm is None:
            warm = WarmStart()
        rows = self._solver_rows
        n_rows = len(rows) if rows is not None and len(rows) else self.n_constraints
        try:  # G_p not square (idle DOF) has no sign anywhere; det G_p = 0 here has none here
            if keep_mode and (n_rows != len(self.idx_passive) or self.assembly_sign(q0, warm) == 0):
                return self._track(q0, target, tol, max_iter, warm)
            return self._continuation(
                q0,
                target,
                self._with_actuated_fast,
                self.actuated,
                self.idx_passive,
                tol,
                max_iter,
                "closed-loop FK",
                warm,
                keep=(lambda q: self.assembly_sign(q, warm)) if keep_mode else None,
                keep_solved=(lambda q: self._sign_after_solve(q, warm)) if keep_mode else None,
            )
        except TrackingError:
            raise
        except ConvergenceError as exc:
            raise ConvergenceError(
                f"closed-loop FK (|c| in m or rad; at the guess {self._passive_conditioning(q0)})",
                exc.iterations,
                exc.residual,
                exc.tolerance,
            ) from None

    def _passive_conditioning(self, q: FloatArray) -> str:
        """In words: how near q is to a singularity of the passive block G_p."""
        self._res(q)
        G = self._jac()
        if self._solver_rows is not None and len(self._solver_rows):
            G = G[self._solver_rows]
        sv = np.linalg.svd(G[:, self.idx_passive], compute_uv=False)
        rel = float(sv[-1] / sv[0]) if sv.size and sv[0] > 0 else 0.0
        if rel < NEAR_SINGULAR:
            return (
                f"the chain is near a singularity: the passive block G_p has a smallest "
                f"relative singular value of {rel:.2g} < {NEAR_SINGULAR:g}, the passive joints "
                "move a lot, or freely, for a small actuator move"
            )
        return (
            f"the passive block G_p is well conditioned, smallest relative singular value "
            f"{rel:.2g}: the target may be out of reach, or across a singularity"
        )

    def fk_path(
        self, qa: ArrayLike, guess: ArrayLike | None = None, keep_mode: bool = True
    ) -> FloatArray:
        """Closed-loop FK along actuated values (N, n_actuated), each from the last q; (N, nq).

        Raises:
            ConvergenceError: at the first sample that cannot be solved in the
                assembly mode of the previous one (the message names it).
        """
        QA = finite_array(qa, "actuated values", (len(self.idx_actuated),))
        out = np.empty((len(QA), self.nq))
        q = np.array(self.q_home if guess is None else self.check_configuration(guess, "guess"))
        warm = WarmStart()  # this path's own: the answer depends on the arguments only
        for n, qa_n in enumerate(QA):
            try:
                q = self.fk(qa_n, q, keep_mode=keep_mode, warm=warm)
            except ConvergenceError as exc:
                raise ConvergenceError(
                    f"closed-loop FK path, sample {n} of {len(QA)} (actuated "
                    f"{np.round(qa_n, 9).tolist()}): {exc}; a singularity or the edge of the "
                    "workspace lies between it and the previous sample (|c| in m or rad)",
                    exc.iterations,
                    exc.residual,
                    exc.tolerance,
                ) from None
            out[n] = q
        return out
