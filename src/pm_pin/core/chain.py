"""CoreChain: the compiled core's kinematics and solvers for one chain, from Python.

Every method is a function of its arguments: the guess of a solve is an argument, and
nothing of one call is kept for the next (the object holds the model's arrays and a
scratch workspace only). Not thread-safe: use one CoreChain per thread (they are cheap:
:meth:`CoreChain.copy`).

Units: SI (m, rad). Placements are returned as (4, 4) homogeneous matrices; Jacobians
are (rows, nv), linear rows [m/s] then angular rows [rad/s] per unit velocity.
"""

from __future__ import annotations

import ctypes
import math
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pm_pin.core._lib import library, module, reason
from pm_pin.core.blocks import TASK_ROWS, BlockPlan, block_plan
from pm_pin.core.export import CoreArrays
from pm_pin.errors import ConvergenceError, InvalidArgument
from pm_pin.validate import ROTATION_TOL

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int32]

#: Default tolerance on |[c; e]| ([m], with [rad] for orientation rows), as chain/solve.py.
DEFAULT_TOL = 1e-12
#: Status codes of the C solvers (enum pmc_status).
OK, NO_CONVERGENCE, MODE_CHANGE, BAD_INPUT, BAD_MODEL, TRACK_SINGULAR = 0, 1, 2, 3, 4, 5
STATUS_NAMES = {
    OK: "ok",
    NO_CONVERGENCE: "no convergence",
    MODE_CHANGE: "working mode change",
    BAD_INPUT: "input not finite, or a target rotation that is not one",
    BAD_MODEL: "model refused",
    TRACK_SINGULAR: "the tracked actuated path meets a singularity",
}
#: Why a tracked path was refused (enum pmc_track_why), as chain/solve.py words it.
TRACK_WHY = {1: "the passive block loses rank", 2: "the steps shrink to nothing"}
_REFERENCES = {"world": 0, "local": 1, "local_world_aligned": 2}
_TASKS = {(True, False): 1, (False, True): 2, (True, True): 3}
_MODEL_ERRORS = {
    1: "a size out of range",
    2: "a parent index not below its joint's",
    3: "an unknown joint kind",
    4: "q/v indices not contiguous",
    5: "a closure kind or joint out of range",
    6: "solver rows out of range",
    7: "an actuated joint without exactly one DOF",
    8: "a block plan that does not fit the system",
}

_vp, _int, _dbl = ctypes.c_void_p, ctypes.c_int, ctypes.c_double


class _Model(ctypes.Structure):
    _fields_ = [
        ("njoints", _int), ("nq", _int), ("nv", _int),
        ("parent", _vp), ("kind", _vp), ("idx_q", _vp), ("idx_v", _vp),
        ("placement", _vp), ("axis", _vp),
        ("nclosures", _int), ("closure_kind", _vp), ("closure_joint", _vp),
        ("closure_frame", _vp),
        ("nrows", _int), ("nsolver_rows", _int), ("solver_rows", _vp),
        ("nactuated", _int), ("actuated_joint", _vp),
        ("npassive", _int), ("passive_v", _vp),
        ("ik_blocks", _vp), ("fk_blocks", _vp),
    ]  # fmt: skip


class _Blocks(ctypes.Structure):
    _fields_ = [
        ("task_joint", _int), ("task_kind", _int), ("n", _int), ("nblocks", _int),
        ("sign", _int), ("row", _vp), ("col", _vp), ("start", _vp),
    ]  # fmt: skip


def _c_blocks(plan: BlockPlan) -> tuple[_Blocks, tuple[np.ndarray, ...]]:
    """The pmc_blocks of a plan, and the arrays it points into (keep them alive)."""
    arrays = tuple(np.ascontiguousarray(x, np.int32) for x in (plan.row, plan.col, plan.start))
    b = _Blocks(
        plan.task_joint, plan.task_kind, len(plan.row), len(plan.start) - 1, plan.sign,
        *(_ptr(x) for x in arrays),
    )  # fmt: skip
    return b, arrays


class _Task(ctypes.Structure):
    _fields_ = [
        ("kind", _int), ("joint", _int), ("frame", _dbl * 12),
        ("position", _dbl * 3), ("rotation", _dbl * 9),
    ]  # fmt: skip


class _Options(ctypes.Structure):
    _fields_ = [
        ("tol", _dbl), ("max_iter", _int), ("keep_mode", _int), ("rotation_tol", _dbl),
        ("guess_mode", _int),
    ]  # fmt: skip


class _Report(ctypes.Structure):
    _fields_ = [
        ("status", _int), ("iterations", _int), ("residual", _dbl), ("mode", _int),
        ("mode_guess", _int), ("track_why", _int), ("track_t", _dbl),
    ]  # fmt: skip


#: The same structs as numpy records, for batches (one array per call, no ctypes types made).
_TASK_DTYPE = np.dtype(
    [("kind", np.int32), ("joint", np.int32), ("frame", np.float64, 12),
     ("position", np.float64, 3), ("rotation", np.float64, 9)],
    align=True,
)  # fmt: skip
_REPORT_DTYPE = np.dtype(
    [("status", np.int32), ("iterations", np.int32), ("residual", np.float64),
     ("mode", np.int32), ("mode_guess", np.int32), ("track_why", np.int32),
     ("track_t", np.float64)],
    align=True,
)  # fmt: skip

_SIGNATURES: dict[str, tuple[Any, list[Any]]] = {
    "pmc_sizeof_model": (ctypes.c_size_t, []),
    "pmc_check": (_int, [_vp]),
    "pmc_work_doubles": (ctypes.c_size_t, [_vp]),
    "pmc_work_ints": (ctypes.c_size_t, [_vp]),
    "pmc_forward": (None, [_vp, _vp, _vp]),
    "pmc_joint_jacobians": (None, [_vp, _vp, _vp, _vp]),
    "pmc_frame_jacobian": (None, [_vp, _vp, _vp, _int, _vp, _int, _vp]),
    "pmc_residual": (None, [_vp, _vp, _vp, _vp, _vp]),
    "pmc_integrate": (None, [_vp, _vp, _vp, _vp]),
    "pmc_difference": (None, [_vp, _vp, _vp, _vp]),
    "pmc_fk": (_int, [_vp, _vp, _vp, _vp, _vp, _vp, _vp, _vp]),
    "pmc_ik": (_int, [_vp, _vp, _vp, _vp, _vp, _vp, _vp, _vp]),
    "pmc_fk_batch": (_int, [_vp, _int, _vp, _vp, _int, _int, _vp, _vp, _vp, _vp, _vp]),
    "pmc_ik_batch": (_int, [_vp, _int, _vp, _vp, _int, _int, _vp, _vp, _vp, _vp, _vp]),
    "pmc_ik_grid": (_int, [_vp, _int, _int, _vp, _vp, _vp, _vp, _vp, _vp, _vp]),
    "pmc_square_measures": (
        _int,
        [_int, _int, _vp, _int, _vp, _vp, _int, _vp, _int, _vp, _vp, _vp, _vp, _vp, _vp, _vp],
    ),
    "pmc_system_batch": (_int, [_vp, _int, _vp, _int, _vp, _int, _vp, _int, _vp, _vp, _vp, _vp]),
    "pmc_singular_values": (_int, [_int, _int, _int, _vp, _vp, _vp]),
}


def _bind(lib: ctypes.CDLL) -> dict[str, Any]:
    out = {}
    for name, (res, args) in _SIGNATURES.items():
        fn = getattr(lib, name, None)
        if fn is None:
            continue
        fn.restype, fn.argtypes = res, args
        out[name] = fn
    return out


def _ptr(a: np.ndarray) -> int:
    return int(a.ctypes.data)


def _homogeneous(row: FloatArray) -> FloatArray:
    M = np.eye(4)
    M[:3, :3] = row[:9].reshape(3, 3)
    M[:3, 3] = row[9:]
    return M


class BatchResult(NamedTuple):
    """What a batch solve returns: per sample, the solution and how it went.

    Attributes:
        q: (N, nq) solutions (where ``status`` is not 0: the last iterate).
        status: (N,) 0 converged, 1 no convergence, 2 only in another working mode,
            3 input not finite (or a target rotation that is not one), 5 (FK of a chain
            without an assembly sign) the tracked actuated path meets a singularity.
        iterations: (N,) Newton steps of the last solve of each sample.
        residual: (N,) |[c; e]| at ``q`` [m] / [rad].
    """

    q: FloatArray
    status: IntArray
    iterations: IntArray
    residual: FloatArray

    @property
    def ok(self) -> NDArray[np.bool_]:
        """(N,) True where the sample converged in the guess's working mode."""
        return np.asarray(self.status == OK)


class CoreChain:
    """The compiled kinematics of one chain (module docstring).

    Build it with :meth:`from_chain` (a :class:`~pm_pin.chain.model.ChainModel`) or
    :meth:`from_arrays`. Frames are named as in the Pinocchio model (``frame_names``).

    ``blocks`` (default True): the solvers factor their square systems block by block
    where the chain's structure splits them (:mod:`pm_pin.core.blocks`; the FK plan is
    found here, an IK plan per task frame and kind at its first solve); False: the dense
    LU throughout (the same solutions to rounding, the same working modes).

    Raises:
        RuntimeError: the compiled core is not built (``pm_pin.core.reason()`` says why).
        UnsupportedModel: a joint kind the core does not implement.
    """

    def __init__(
        self,
        arrays: CoreArrays,
        frames: dict[str, tuple[int, FloatArray]] | None = None,
        q_home: ArrayLike | None = None,
        blocks: bool = True,
    ) -> None:
        lib = library()
        if lib is None:
            raise RuntimeError(f"the compiled core is unavailable: {reason()}")
        self._fn = _bind(lib)
        self.arrays = arrays
        a = arrays
        for field in ("parent", "kind", "idx_q", "idx_v", "closure_kind", "closure_joint",
                      "solver_rows", "actuated_joint", "passive_v"):  # fmt: skip
            setattr(a, field, np.ascontiguousarray(getattr(a, field), dtype=np.int32))
        for field in ("placement", "axis", "closure_frame"):
            setattr(a, field, np.ascontiguousarray(getattr(a, field), dtype=np.float64))
        self.njoints, self.nq, self.nv = len(a.parent), a.nq, a.nv
        self.n_constraints = a.nrows
        self.n_actuated = len(a.actuated_joint)
        self._m = _Model(
            self.njoints, a.nq, a.nv,
            _ptr(a.parent), _ptr(a.kind), _ptr(a.idx_q), _ptr(a.idx_v),
            _ptr(a.placement), _ptr(a.axis),
            len(a.closure_kind), _ptr(a.closure_kind), _ptr(a.closure_joint),
            _ptr(a.closure_frame),
            a.nrows, len(a.solver_rows), _ptr(a.solver_rows),
            self.n_actuated, _ptr(a.actuated_joint),
            len(a.passive_v), _ptr(a.passive_v), None, None,
        )  # fmt: skip
        self.blocks = bool(blocks)
        # block plans (pmc_blocks) and the arrays they point into, kept alive here
        self._plans: dict[tuple[int, int] | None, tuple[_Blocks, tuple[np.ndarray, ...]] | None]
        self._plans = {}
        if _TASK_DTYPE.itemsize != ctypes.sizeof(_Task) or _REPORT_DTYPE.itemsize != ctypes.sizeof(
            _Report
        ):
            raise RuntimeError("the batch record layouts differ from the C structs'")
        if self._fn["pmc_sizeof_model"]() != ctypes.sizeof(_Model):
            raise RuntimeError("the compiled core's pmc_model layout differs from the bindings'")
        self._mp = ctypes.addressof(self._m)
        err = self._fn["pmc_check"](self._mp)
        if err:
            raise InvalidArgument("model", f"the compiled core refused it: {_MODEL_ERRORS[err]}")
        if self.blocks:  # the FK plan of a model the core has checked (then checked with it)
            self._m.fk_blocks = self._plan_address(None)
            err = self._fn["pmc_check"](self._mp)
            if err:
                raise InvalidArgument("model", f"its FK block plan: {_MODEL_ERRORS[err]}")
        self._work = np.zeros(int(self._fn["pmc_work_doubles"](self._mp)))
        self._iwork = np.zeros(int(self._fn["pmc_work_ints"](self._mp)), dtype=np.int32)
        self._wp, self._iwp = _ptr(self._work), _ptr(self._iwork)
        self.frames = dict(frames or {})
        self.q_home = None if q_home is None else np.array(q_home, dtype=float)
        # the actuated joints' q indices, and which take (cos, sin)
        self._act_q = a.idx_q[a.actuated_joint].astype(np.intp)
        self._act_unb = a.kind[a.actuated_joint] == 2
        self._qa_shape = (self.n_actuated,)
        self._opt = _Options(DEFAULT_TOL, 50, 1, ROTATION_TOL)
        self._opt_other = _Options(DEFAULT_TOL, 50, 1, ROTATION_TOL)  # other settings, per call
        self._rep = _Report()
        self._task = _Task()
        # The solvers' fast entry points (_kinematics.fk / ik, METH_FASTCALL): a context of
        # the addresses above (this object keeps them alive), the call's arrays as buffers.
        ds = ctypes.sizeof(_dbl)
        task_doubles = np.frombuffer(self._task, dtype=np.float64, count=ctypes.sizeof(_Task) // ds)
        self._task_frame = task_doubles[_Task.frame.offset // ds :][:12]
        ext = module()
        self._ctx = ext.context(
            self._mp, ctypes.addressof(self._opt), self._wp, self._iwp,
            ctypes.addressof(self._rep), ctypes.addressof(self._task),
        )  # fmt: skip
        self._cfk, self._cik = ext.fk, ext.ik
        self._opt_other_addr = ctypes.addressof(self._opt_other)
        self._q_out = np.zeros(self.nq)
        self._task_key: tuple[str, int] | None = None  # the frame and kind the task holds

    def _plan_address(self, task: tuple[int, int] | None) -> int | None:
        """The address of the pmc_blocks of the IK system of ``task`` (joint, kind), or of
        the FK system (None); None where the system does not split or plans are off."""
        if not self.blocks:
            return None
        if task is not None and not (
            0 <= task[0] < len(self.arrays.parent) and task[1] in TASK_ROWS
        ):
            return None  # no plan: the core refuses the task itself, naming what is wrong
        if task not in self._plans:
            plan = block_plan(self.arrays, task)
            self._plans[task] = None if plan is None else _c_blocks(plan)
        entry = self._plans[task]
        return None if entry is None else ctypes.addressof(entry[0])

    def plan(self, joint: int, kind: int) -> BlockPlan | None:
        """The block plan of the IK system of a task on ``joint`` of ``kind`` (1 position,
        2 rotation, 3 pose), as the solvers use it (None: dense)."""
        return block_plan(self.arrays, (joint, kind)) if self.blocks else None

    # ----------------------------------------------------------- constructors
    @classmethod
    def from_chain(cls, cm: Any, blocks: bool = True) -> CoreChain:
        """The core of a :class:`~pm_pin.chain.model.ChainModel` (its tree, closures,
        independent rows, actuated joints, frames and home); ``blocks`` as the class says."""
        model = cm.model
        frames = {f.name: (int(f.parentJoint), _se3_row(f.placement)) for f in model.frames}
        return cls(CoreArrays.from_chain(cm), frames, cm.q_home, blocks)

    @classmethod
    def from_arrays(cls, arrays: CoreArrays, model: Any = None) -> CoreChain:
        """From exported arrays; ``model`` (a ``pin.Model``, optional) names the frames."""
        frames = None
        if model is not None:
            frames = {f.name: (int(f.parentJoint), _se3_row(f.placement)) for f in model.frames}
        return cls(arrays, frames)

    def copy(self) -> CoreChain:
        """Another CoreChain of the same chain, with its own workspace (for another thread)."""
        return CoreChain(self.arrays, self.frames, self.q_home, self.blocks)

    # ------------------------------------------------------------- checks
    def _q(self, q: ArrayLike, name: str = "q") -> FloatArray:
        arr = np.ascontiguousarray(q, dtype=np.float64)
        if arr.shape != (self.nq,):
            raise InvalidArgument(name, f"must have shape ({self.nq},), got {arr.shape}")
        return arr

    def _frame(self, frame: str | tuple[int, ArrayLike]) -> tuple[int, FloatArray]:
        if type(frame) is str:
            found = self.frames.get(frame)
            if found is None:
                raise InvalidArgument("frame", f"{frame!r} is not a frame of the model")
            return found
        joint, placement = frame
        return int(joint), np.ascontiguousarray(placement, dtype=np.float64).reshape(12)

    # ------------------------------------------------------------ kinematics
    def placements(self, q: ArrayLike) -> FloatArray:
        """Every joint's placement oMi in the world, (njoints, 4, 4) [m]."""
        qv = self._q(q)
        out = np.empty((self.njoints, 12))
        self._fn["pmc_forward"](self._mp, _ptr(qv), _ptr(out))
        M = np.zeros((self.njoints, 4, 4))
        M[:, :3, :3] = out[:, :9].reshape(-1, 3, 3)
        M[:, :3, 3] = out[:, 9:]
        M[:, 3, 3] = 1.0
        return M

    def joint_jacobians(self, q: ArrayLike) -> FloatArray:
        """The world-frame joint Jacobian, (6, nv): column k the twist at the world origin
        of a unit velocity k (Pinocchio's ``computeJointJacobians`` columns)."""
        qv = self._q(q)
        oMi = np.empty((self.njoints, 12))
        J = np.zeros((6, self.nv))
        self._fn["pmc_forward"](self._mp, _ptr(qv), _ptr(oMi))
        self._fn["pmc_joint_jacobians"](self._mp, _ptr(qv), _ptr(oMi), _ptr(J))
        return J

    def frame_placement(self, q: ArrayLike, frame: str | tuple[int, ArrayLike]) -> FloatArray:
        """oMf of a frame (a name, or (joint, 12-double placement)), (4, 4) [m]."""
        joint, placement = self._frame(frame)
        qv = self._q(q)
        oMi = np.empty((self.njoints, 12))
        self._fn["pmc_forward"](self._mp, _ptr(qv), _ptr(oMi))
        R, p = oMi[joint, :9].reshape(3, 3), oMi[joint, 9:]
        out = np.eye(4)
        out[:3, :3] = R @ placement[:9].reshape(3, 3)
        out[:3, 3] = p + R @ placement[9:]
        return out

    def frame_jacobian(
        self,
        q: ArrayLike,
        frame: str | tuple[int, ArrayLike],
        reference: str = "local_world_aligned",
    ) -> FloatArray:
        """The frame's Jacobian, (6, nv), in ``reference``: "world", "local" or
        "local_world_aligned" (Pinocchio's ``getFrameJacobian`` conventions)."""
        if reference not in _REFERENCES:
            raise InvalidArgument("reference", f"must be one of {sorted(_REFERENCES)}")
        joint, placement = self._frame(frame)
        qv = self._q(q)
        oMi = np.empty((self.njoints, 12))
        Jw = np.zeros((6, self.nv))
        J = np.zeros((6, self.nv))
        self._fn["pmc_forward"](self._mp, _ptr(qv), _ptr(oMi))
        self._fn["pmc_joint_jacobians"](self._mp, _ptr(qv), _ptr(oMi), _ptr(Jw))
        self._fn["pmc_frame_jacobian"](
            self._mp, _ptr(oMi), _ptr(Jw), joint, _ptr(placement), _REFERENCES[reference],
            _ptr(J),
        )  # fmt: skip
        return J

    def residual(self, q: ArrayLike) -> FloatArray:
        """Closure residual c(q), (n_constraints,): [m] for positions, [rad] for
        orientations (as ChainModel.residual)."""
        qv = self._q(q)
        c = np.empty(self.n_constraints)
        self._fn["pmc_residual"](self._mp, _ptr(qv), self._wp, _ptr(c), None)
        return c

    def residual_and_jacobian(self, q: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """c(q) and G = dc/dq, (n_constraints, nv) (as ChainModel.residual_and_jacobian)."""
        qv = self._q(q)
        c = np.empty(self.n_constraints)
        G = np.empty((self.n_constraints, self.nv))
        self._fn["pmc_residual"](self._mp, _ptr(qv), self._wp, _ptr(c), _ptr(G))
        return c, G

    def jacobian(self, q: ArrayLike) -> FloatArray:
        """G = dc/dq, (n_constraints, nv)."""
        return self.residual_and_jacobian(q)[1]

    def integrate(self, q: ArrayLike, v: ArrayLike) -> FloatArray:
        """q (+) v, (nq,): Pinocchio's ``integrate`` (v [m] / [rad] in the joints' frames)."""
        qv = self._q(q)
        vv = np.ascontiguousarray(v, dtype=np.float64)
        if vv.shape != (self.nv,):
            raise InvalidArgument("v", f"must have shape ({self.nv},), got {vv.shape}")
        out = np.empty(self.nq)
        self._fn["pmc_integrate"](self._mp, _ptr(qv), _ptr(vv), _ptr(out))
        return out

    def difference(self, q0: ArrayLike, q1: ArrayLike) -> FloatArray:
        """q1 (-) q0, (nv,): Pinocchio's ``difference`` (the v with q0 (+) v = q1)."""
        a, b = self._q(q0, "q0"), self._q(q1, "q1")
        out = np.empty(self.nv)
        self._fn["pmc_difference"](self._mp, _ptr(a), _ptr(b), _ptr(out))
        return out

    def actuated(self, q: ArrayLike) -> FloatArray:
        """Actuated joint values [m] or [rad] (``name_mot`` order)."""
        qv = np.asarray(q, dtype=float)
        out = qv[self._act_q].copy()
        for k in np.flatnonzero(self._act_unb):
            i = self._act_q[k]
            out[k] = math.atan2(qv[i + 1], qv[i])
        return out

    # ------------------------------------------------------------------ solvers
    def _options(
        self, tol: float, max_iter: int, keep_mode: bool, check_rotation: bool = True
    ) -> _Options:
        if tol == DEFAULT_TOL and max_iter == 50 and keep_mode is True and check_rotation:
            return self._opt
        if not (tol > 0.0 and math.isfinite(tol)):
            raise InvalidArgument("tol", f"must be a positive finite number, got {tol!r}")
        if type(max_iter) is not int or max_iter < 0:
            raise InvalidArgument("max_iter", f"must be an int >= 0, got {max_iter!r}")
        opt = self._opt_other
        opt.tol, opt.max_iter, opt.keep_mode = float(tol), max_iter, int(bool(keep_mode))
        opt.rotation_tol = ROTATION_TOL if check_rotation else 0.0
        return opt

    def _options_addr(
        self, tol: float, max_iter: int, keep_mode: bool, check_rotation: bool = True
    ) -> int:
        opt = self._options(tol, max_iter, keep_mode, check_rotation)
        return ctypes.addressof(opt)

    def _checked(self, value: ArrayLike, shape: tuple[int, ...], name: str) -> FloatArray:
        """``value`` as a C-contiguous float64 array of ``shape``, else InvalidArgument."""
        arr = np.ascontiguousarray(value, dtype=np.float64)
        if arr.shape != shape:
            raise InvalidArgument(name, f"must have shape {shape}, got {arr.shape}")
        return arr

    def _checked_guess(self, guess: ArrayLike | None) -> FloatArray:
        """The guess (default: home) as the solvers take it."""
        if type(guess) is np.ndarray and guess.dtype == np.float64 and guess.shape == (self.nq,):
            return guess
        return self._checked(self._guess(guess), (self.nq,), "guess")

    def _guess(self, guess: ArrayLike | None) -> FloatArray:
        if guess is None:
            if self.q_home is None:
                raise InvalidArgument("guess", "this core has no home configuration: give one")
            return self.q_home
        return self._q(guess, "guess")

    def _raise(self, what: str, rep: _Report, tol: float) -> None:
        if rep.status == BAD_INPUT:
            raise InvalidArgument(
                what, "the targets and the guess must be finite, a target rotation a rotation"
            )
        if rep.status == TRACK_SINGULAR:
            what = (
                f"{what}: the tracked actuated path meets a singularity at {rep.track_t:.3g} of "
                f"the way ({TRACK_WHY.get(rep.track_why, '?')})"
            )
        if rep.status == MODE_CHANGE:
            what = f"{what}: Newton from the guess changed the working mode"
        raise ConvergenceError(f"{what} (|c| in m or rad)", rep.iterations, rep.residual, tol)

    def fk(
        self,
        qa: ArrayLike,
        guess: ArrayLike | None = None,
        tol: float = DEFAULT_TOL,
        max_iter: int = 50,
        keep_mode: bool = True,
    ) -> FloatArray:
        """Closed-loop FK: actuated values [m] or [rad] -> full q (nq,), from ``guess``.

        As :meth:`pm_pin.chain.model.ChainModel.fk`: the closures are solved for the
        passive coordinates to |c| <= ``tol`` in the assembly mode of the guess (with
        ``keep_mode``), approaching the target in 2..16 steps if Newton fails from the guess.

        Raises:
            InvalidArgument: ``qa`` or the guess of the wrong shape or not finite.
            ConvergenceError: no solution in the guess's assembly mode was found.
        """
        if not (type(qa) is np.ndarray and qa.dtype == np.float64 and qa.shape == self._qa_shape):
            qa = self._checked(qa, self._qa_shape, "actuated values")
        status = self._run(self._cfk, (qa,), self._checked_guess(guess), tol, max_iter, keep_mode)
        if status:
            self._raise("compiled closed-loop FK", self._rep, tol)
        return self._q_out

    # ------------------------------------------------- raw solves (no raising)
    def solve_fk(
        self,
        qa: FloatArray,
        guess: FloatArray,
        tol: float = DEFAULT_TOL,
        max_iter: int = 50,
        keep_mode: bool = True,
        keep: FloatArray | None = None,
    ) -> int:
        """:meth:`fk` without the checks and without raising: the status (module constants
        OK .. TRACK_SINGULAR) is returned, the solution or last iterate is in
        :attr:`q_out`, the solve's report in :attr:`report`. ``qa`` (n_actuated,) and
        ``guess`` (nq,) must be float64 arrays of those shapes (finiteness is checked in
        C: BAD_INPUT); ``tol`` > 0 finite and ``max_iter`` >= 0 an int (else ValueError).
        The chain engine's fast path (:meth:`pm_pin.chain.model.ChainModel.fk`). ``keep``:
        a C-contiguous float64 (nq,) array the solution is copied into as well where the
        solve converges (untouched otherwise)."""
        return self._run(self._cfk, (qa,), guess, tol, max_iter, keep_mode, True, keep)

    def solve_ik(
        self,
        frame: str | tuple[int, ArrayLike],
        position: FloatArray | None,
        rotation: FloatArray | None,
        guess: FloatArray,
        tol: float = DEFAULT_TOL,
        max_iter: int = 50,
        keep_mode: bool = True,
        check_rotation: bool = True,
        keep: FloatArray | None = None,
    ) -> int:
        """:meth:`ik` without raising on a failed solve (as :meth:`solve_fk`): the status is
        returned, q in :attr:`q_out`. ``position`` (3,) / ``rotation`` (3, 3) float arrays
        (or None), ``guess`` (nq,); a bad shape or frame raises InvalidArgument; a target
        that is not finite, or (``check_rotation``) a rotation that fails
        pm_pin.validate's rotation check, is BAD_INPUT; ``keep`` as :meth:`solve_fk`'s."""
        self._set_task(frame, position, rotation)
        return self._run(
            self._cik, (position, rotation), guess, tol, max_iter, keep_mode, check_rotation, keep
        )

    def _run(
        self,
        fn: Any,
        inputs: tuple[Any, ...],
        guess: FloatArray,
        tol: float,
        max_iter: int,
        keep_mode: bool,
        check_rotation: bool = True,
        keep: FloatArray | None = None,
    ) -> int:
        """One solve through the fast entry point ``fn`` (inputs: (qa,) for FK, (position,
        rotation) for IK) into a new :attr:`q_out` (and ``keep``, where it converges)."""
        out = np.empty(self.nq)
        self._q_out = out
        default = tol == DEFAULT_TOL and max_iter == 50 and keep_mode is True and check_rotation
        opt = 0 if default else self._options_addr(tol, max_iter, keep_mode, check_rotation)
        try:
            if keep is not None:
                return int(fn(self._ctx, *inputs, guess, out, opt, keep))
            if default:
                return int(fn(self._ctx, *inputs, guess, out))
            return int(fn(self._ctx, *inputs, guess, out, opt))
        except (BufferError, ValueError, TypeError):  # not C-contiguous float64: copies
            if len(inputs) == 2:
                inputs = self._targets(*inputs, copy=True)
            else:
                inputs = (np.ascontiguousarray(inputs[0], dtype=np.float64),)
            guess = np.ascontiguousarray(guess, dtype=np.float64)
            return int(fn(self._ctx, *inputs, guess, out, opt, keep))

    @property
    def q_out(self) -> FloatArray:
        """The last raw solve's q (nq,): the solution, or the last iterate or point tracked
        (a new array per solve: the next solve does not write to it)."""
        return self._q_out

    @property
    def report(self) -> _Report:
        """The last solve's report: status, iterations, residual, mode, mode_guess,
        track_why, track_t (pmc.h's pmc_report)."""
        return self._rep

    def _set_task(
        self,
        frame: str | tuple[int, ArrayLike],
        position: ArrayLike | None,
        rotation: ArrayLike | None,
    ) -> None:
        """The task's kind, joint and frame (its targets go to the fast entry point)."""
        if position is None and rotation is None:
            raise InvalidArgument("position, rotation", "give a target position, rotation or both")
        kind = _TASKS[(position is not None, rotation is not None)]
        key = (frame, kind) if type(frame) is str else None
        if key is None or key != self._task_key:  # else the struct holds them already
            joint, placement = self._frame(frame)
            task = self._task
            task.kind, task.joint = kind, joint
            np.copyto(self._task_frame, placement)
            self._task_key = key
            self._m.ik_blocks = self._plan_address((joint, kind))

    def _targets(
        self, position: ArrayLike | None, rotation: ArrayLike | None, copy: bool = False
    ) -> tuple[Any, Any]:
        """The IK targets as the fast entry point takes them (any float64 array of the
        shape; ``copy``: C-contiguous float64 copies), else InvalidArgument."""
        p, R = position, rotation
        if p is not None and (copy or not (type(p) is np.ndarray and p.shape == (3,))):
            p = self._checked(p, (3,), "position")
        if R is not None and (copy or not (type(R) is np.ndarray and R.shape == (3, 3))):
            R = self._checked(R, (3, 3), "rotation")
        return p, R

    def ik(
        self,
        frame: str | tuple[int, ArrayLike],
        position: ArrayLike | None = None,
        rotation: ArrayLike | None = None,
        guess: ArrayLike | None = None,
        tol: float = DEFAULT_TOL,
        max_iter: int = 50,
        keep_mode: bool = True,
    ) -> FloatArray:
        """Closed-loop IK: a frame at ``position`` [m] (world) and/or ``rotation`` (3, 3)
        -> full q (nq,), from ``guess``.

        As :meth:`pm_pin.chain.ik.ChainIK.ik`: closures and task solved together for
        every coordinate to |[c; e]| <= ``tol``, in the working mode of the guess (the sign
        of det [G; J_task] where square), with the 2..16-step continuation (position along
        the line, orientation along the geodesic). The rotation is not checked here:
        pass a rotation matrix.

        Raises:
            InvalidArgument: a bad frame, target shape, or a target or guess not finite.
            ConvergenceError: out of reach, at a singularity, or only in another mode.
        """
        self._set_task(frame, position, rotation)
        targets = self._targets(position, rotation)
        status = self._run(self._cik, targets, self._checked_guess(guess), tol, max_iter, keep_mode)
        if status:
            name = frame if isinstance(frame, str) else f"on joint {frame[0]}"
            self._raise(f"compiled closed-loop IK of frame {name!r}", self._rep, tol)
        return self._q_out

    def _batch_guesses(self, guess: ArrayLike | None, n: int) -> tuple[FloatArray, int]:
        if guess is None:
            return self._guess(None), 0
        g = np.ascontiguousarray(guess, dtype=np.float64)
        if g.shape == (self.nq,):
            return g, 0
        if g.shape != (n, self.nq):
            raise InvalidArgument("guess", f"must have shape ({self.nq},) or ({n}, {self.nq})")
        return g, self.nq

    @staticmethod
    def _batch_result(q: FloatArray, reps: NDArray[Any]) -> BatchResult:
        return BatchResult(
            q, reps["status"].copy(), reps["iterations"].copy(), reps["residual"].copy()
        )

    def fk_batch(
        self,
        qa: ArrayLike,
        guess: ArrayLike | None = None,
        path: bool = False,
        tol: float = DEFAULT_TOL,
        max_iter: int = 50,
        keep_mode: bool = True,
    ) -> BatchResult:
        """FK of N actuated targets (N, n_actuated) in one compiled call.

        Each sample starts from its own guess (``guess`` (N, nq)), from one guess for all
        ((nq,), default home), or with ``path`` from the last solution found (the first
        sample, and those before any converged, from ``guess``). Failures do not raise:
        see :class:`BatchResult`.
        """
        QA = np.ascontiguousarray(qa, dtype=np.float64)
        if QA.ndim != 2 or QA.shape[1] != self.n_actuated:
            raise InvalidArgument(
                "actuated values", f"must have shape (N, {self.n_actuated}), got {QA.shape}"
            )
        n = len(QA)
        g, stride = self._batch_guesses(guess, n)
        q = np.empty((max(n, 1), self.nq))
        reps = np.zeros(max(n, 1), _REPORT_DTYPE)
        opt = self._options(tol, max_iter, keep_mode)
        self._fn["pmc_fk_batch"](
            self._mp, n, _ptr(QA), _ptr(g), stride, int(path), ctypes.addressof(opt),
            self._wp, self._iwp, _ptr(q), _ptr(reps),
        )  # fmt: skip
        return self._batch_result(q[:n], reps[:n])

    def _ik_tasks(
        self,
        frame: str | tuple[int, ArrayLike],
        P: FloatArray | None,
        R: FloatArray | None,
        n: int,
    ) -> tuple[np.ndarray, int]:
        """The compiled core's task records of ``n`` IK targets of ``frame`` (max(n, 1) of
        them): positions ``P`` (n, 3) [m] and/or rotations ``R`` (n, 3, 3), and the
        frame's joint index."""
        joint, placement = self._frame(frame)
        tasks = np.zeros(max(n, 1), _TASK_DTYPE)
        tasks["kind"] = _TASKS[(P is not None, R is not None)]
        tasks["joint"] = joint
        tasks["frame"] = placement
        if P is not None:
            tasks["position"][:n] = P
        if R is not None:
            tasks["rotation"][:n] = R.reshape(-1, 9)
        return tasks, joint

    def ik_batch(
        self,
        frame: str | tuple[int, ArrayLike],
        positions: ArrayLike | None = None,
        rotations: ArrayLike | None = None,
        guess: ArrayLike | None = None,
        path: bool = False,
        tol: float = DEFAULT_TOL,
        max_iter: int = 50,
        keep_mode: bool = True,
        check_rotation: bool = True,
    ) -> BatchResult:
        """IK of one frame at N targets: ``positions`` (N, 3) [m] and/or ``rotations``
        (N, 3, 3), in one compiled call (guesses as :meth:`fk_batch`). ``check_rotation``
        False: a target rotation is not checked (as :meth:`solve_ik`'s)."""
        P = None if positions is None else np.asarray(positions, dtype=float).reshape(-1, 3)
        R = None if rotations is None else np.asarray(rotations, dtype=float).reshape(-1, 3, 3)
        sizes = {len(a) for a in (P, R) if a is not None}
        if len(sizes) != 1:
            raise InvalidArgument("positions, rotations", "give N positions and/or N rotations")
        n = sizes.pop()
        tasks, joint = self._ik_tasks(frame, P, R, n)
        g, stride = self._batch_guesses(guess, n)
        q = np.empty((max(n, 1), self.nq))
        reps = np.zeros(max(n, 1), _REPORT_DTYPE)
        opt = self._options(tol, max_iter, keep_mode, check_rotation)
        self._m.ik_blocks = self._plan_address((joint, int(tasks["kind"][0])))
        self._task_key = None  # the single-solve task is set anew (and its plan with it)
        self._fn["pmc_ik_batch"](
            self._mp, n, _ptr(tasks), _ptr(g), stride, int(path), ctypes.addressof(opt),
            self._wp, self._iwp, _ptr(q), _ptr(reps),
        )  # fmt: skip
        return self._batch_result(q[:n], reps[:n])

    @property
    def has_grid(self) -> bool:
        """Whether the loaded library has :meth:`ik_grid` (a build older than it has not)."""
        return "pmc_ik_grid" in self._fn

    def ik_grid(
        self,
        frame: str | tuple[int, ArrayLike],
        positions: ArrayLike | None,
        rotations: ArrayLike | None,
        guess: ArrayLike | None = None,
        tol: float = DEFAULT_TOL,
        max_iter: int = 20,
    ) -> BatchResult:
        """IK of one frame over a grid of (nrow, ncol) targets, in one compiled call:
        ``positions`` (nrow, ncol, 3) [m] and/or ``rotations`` (nrow, ncol, 3, 3).

        Newton alone from a neighbour's solution (no continuation, no working-mode
        check), the grid walked row by row, boustrophedon (even rows by increasing
        column): each point from the previous point of its row where that converged,
        else from the point of the row before, else from the nearest converged point of
        the three rows before and its own (squared grid distance, first found), else
        from ``guess`` (default home). The result is a function of the arguments (the
        walk is fixed). Rotations are not checked. ``q`` etc. are (nrow * ncol, ...),
        row-major; status 0 converged, 1 not, 3 a target not finite.

        Raises:
            RuntimeError: the loaded library predates this call (rebuild pm_pin).
        """
        fn = self._fn.get("pmc_ik_grid")
        if fn is None:
            raise RuntimeError("the compiled core has no pmc_ik_grid: rebuild pm_pin")
        P = None if positions is None else np.asarray(positions, dtype=float)
        R = None if rotations is None else np.asarray(rotations, dtype=float)
        ref = P if P is not None else R
        if ref is None or ref.ndim < 3:
            raise InvalidArgument("positions, rotations", "give a grid of positions or rotations")
        nrow, ncol = ref.shape[:2]
        if (P is not None and P.shape != (nrow, ncol, 3)) or (
            R is not None and R.shape != (nrow, ncol, 3, 3)
        ):
            raise InvalidArgument("positions, rotations", "must share one (nrow, ncol) grid")
        n = nrow * ncol
        tasks, joint = self._ik_tasks(
            frame,
            None if P is None else P.reshape(-1, 3),
            None if R is None else R.reshape(-1, 3, 3),
            n,
        )
        g = self._checked(self._guess(guess), (self.nq,), "guess")
        q = np.empty((max(n, 1), self.nq))
        reps = np.zeros(max(n, 1), _REPORT_DTYPE)
        opt = self._options(tol, max_iter, False, False)
        # the plan of this task, not the one a call before left (the result is the arguments')
        self._m.ik_blocks = self._plan_address((joint, int(tasks["kind"][0])))
        self._task_key = None
        fn(
            self._mp, nrow, ncol, _ptr(tasks), _ptr(g), ctypes.addressof(opt),
            self._wp, self._iwp, _ptr(q), _ptr(reps),
        )  # fmt: skip
        return self._batch_result(q[:n], reps[:n])

    @property
    def has_system_batch(self) -> bool:
        """Whether the loaded library has :meth:`system_batch` (older builds have not)."""
        return "pmc_system_batch" in self._fn

    def system_batch(
        self,
        q: ArrayLike,
        frame: str | tuple[int, ArrayLike],
        rows: ArrayLike,
        twist: ArrayLike,
        with_G: bool = True,
    ) -> tuple[FloatArray, FloatArray | None]:
        """The linear systems of N configurations ``q`` (N, nq) in one compiled call:
        A = [G[rows]; J[twist]] (N, len(rows) + len(twist), nv), with G = dc/dq the
        closure Jacobian (as :meth:`jacobian`) and J the frame's Jacobian in
        ``local_world_aligned`` (as :meth:`frame_jacobian`; ``twist`` picks its rows,
        0..2 linear [m/m or m/rad], 3..5 angular); and G itself (N, n_constraints, nv)
        unless ``with_G`` is False (then None). Rows of a q not finite are NaN.

        Raises:
            InvalidArgument: q not (N, nq), a row not below n_constraints, a twist row
                not in 0..5, a frame not of the model.
            RuntimeError: the loaded library predates this call (rebuild pm_pin).
        """
        fn = self._fn.get("pmc_system_batch")
        if fn is None:
            raise RuntimeError("the compiled core has no pmc_system_batch: rebuild pm_pin")
        Q = np.ascontiguousarray(q, dtype=float)
        if Q.ndim != 2 or Q.shape[1] != self.nq:
            raise InvalidArgument("q", f"must be (N, {self.nq}), got shape {Q.shape}")
        r = np.ascontiguousarray(rows, dtype=np.int32).ravel()
        t = np.ascontiguousarray(twist, dtype=np.int32).ravel()
        if np.any((r < 0) | (r >= self.n_constraints)):
            raise InvalidArgument("rows", f"must be closure rows 0..{self.n_constraints - 1}")
        if np.any((t < 0) | (t > 5)):
            raise InvalidArgument("twist", "must be twist rows 0..5")
        joint, placement = self._frame(frame)
        if not 0 <= joint < self.njoints:
            raise InvalidArgument("frame", f"its joint must be 0..{self.njoints - 1}, got {joint}")
        n = len(Q)
        A = np.empty((n, len(r) + len(t), self.nv))
        G = np.empty((n, self.n_constraints, self.nv)) if with_G else None
        err = fn(
            self._mp, n, _ptr(Q), joint, _ptr(placement), len(r), _ptr(r), len(t), _ptr(t),
            self._wp, _ptr(A), None if G is None else _ptr(G),
        )  # fmt: skip
        if err < 0:  # the checks above make this a bug
            raise RuntimeError("pmc_system_batch refused its arguments")
        return A, G


def square_measures(
    A: ArrayLike, block: ArrayLike, cols: ArrayLike, xrows: ArrayLike, ecols: ArrayLike
) -> tuple[NDArray[np.int8], FloatArray, NDArray[np.int8], FloatArray]:
    """Measures of N square systems A (N, k, k) besides their condition numbers, in one
    compiled call (LU with partial pivoting, the core's): sign det A (N,), the block
    P = A[block][:, cols] (N, p, p), sign det P (N,), and X = (A^-1 E)[xrows] (N, len(xrows),
    len(ecols)) with E the identity's columns ``ecols``. A sign is 0 where a pivot is
    exactly zero (X is NaN there).

    Raises:
        InvalidArgument: A not (N, k, k), block and cols of different lengths, an index
            outside 0..k-1.
        RuntimeError: the compiled core is unavailable or predates this call.
    """
    lib = library()
    fn = None if lib is None else _bind(lib).get("pmc_square_measures")
    if fn is None:
        raise RuntimeError("the compiled core has no pmc_square_measures: rebuild pm_pin")
    M = np.ascontiguousarray(A, dtype=float)
    if M.ndim != 3 or M.shape[1] != M.shape[2]:
        raise InvalidArgument("A", f"must be (N, k, k), got shape {M.shape}")
    n, k = M.shape[:2]
    idx = [np.ascontiguousarray(a, dtype=np.int32).ravel() for a in (block, cols, xrows, ecols)]
    if len(idx[0]) != len(idx[1]):
        raise InvalidArgument("block, cols", "must have the same length (a square block)")
    for name, a in zip(("block", "cols", "xrows", "ecols"), idx, strict=True):
        if np.any((a < 0) | (a >= k)):
            raise InvalidArgument(name, f"indices must be in 0..{k - 1}")
    p, nx, ne = len(idx[0]), len(idx[2]), len(idx[3])
    s1 = np.zeros(n, np.int32)
    s2 = np.zeros(n, np.int32)
    P = np.empty((n, p, p))
    X = np.empty((n, nx, ne))
    work = np.empty(k * k + k)
    iwork = np.empty(2 * k, np.int32)
    fn(
        n, k, _ptr(M), p, _ptr(idx[0]), _ptr(idx[1]), nx, _ptr(idx[2]), ne, _ptr(idx[3]),
        _ptr(work), _ptr(iwork), _ptr(s1), _ptr(P), _ptr(s2), _ptr(X),
    )  # fmt: skip
    return s1.astype(np.int8), P, s2.astype(np.int8), X


def singular_values(A: ArrayLike) -> FloatArray:
    """The singular values of N matrices A (N, r, c), each's min(r, c) in descending
    order (N, min(r, c)), in one compiled call: one-sided Jacobi (Hestenes), which keeps
    each value's error a few eps relative to that value wherever the matrix's
    ill-conditioning comes from the scaling of its columns, where numpy's SVD
    (bidiagonalisation) errs by ~eps times the largest value on every value. NaN for a
    matrix with a non-finite entry. Each matrix is scaled by the power of two of its
    largest entry first (exact), so any finite entries are taken; the sweeps work on
    squared norms, so a value below ~1e-150 of the largest comes out 0 (its matrix's
    condition number inf), as numpy's does below ~1e-16 of it.

    Raises:
        InvalidArgument: A not (N, r, c).
        RuntimeError: the compiled core is unavailable or predates this call, or a
            matrix's Jacobi sweeps did not converge (a bug).
    """
    lib = library()
    fn = None if lib is None else _bind(lib).get("pmc_singular_values")
    if fn is None:
        raise RuntimeError("the compiled core has no pmc_singular_values: rebuild pm_pin")
    M = np.ascontiguousarray(A, dtype=float)
    if M.ndim != 3:
        raise InvalidArgument("A", f"must be (N, r, c), got shape {M.shape}")
    n, r, c = M.shape
    sv = np.empty((n, min(r, c)))
    work = np.empty(max(r * c + min(r, c) ** 2, 1))
    bad = fn(n, r, c, _ptr(M), _ptr(work), _ptr(sv))
    if bad:
        raise RuntimeError(f"the Jacobi sweeps of {bad} matrices did not converge")
    return sv


def _se3_row(M: Any) -> FloatArray:
    return np.concatenate([np.asarray(M.rotation).ravel(), np.asarray(M.translation)])


__all__ = ["DEFAULT_TOL", "BatchResult", "CoreChain"]
