"""The orientation workspace of any machine whose task has A B C, at its home position.

The searches of :mod:`pm_pin.orientation_workspace` (tilt cone from bisected rays in
azimuth, torsion range at zero tilt, the SO(3)-weighted reachable fraction, GCI and
condition numbers of a grid in azimuth, tilt and torsion, the causes, the polar plot)
run on an :class:`~pm_pin.orientation_workspace.protocol.OrientationEvaluator`;
:func:`orientation_evaluator` gives the machine path's:

- a :class:`~pm_pin.machine.engines.ChainEngine` (any machine file):
  :class:`ChainOrientationEvaluator`. The position is held at home (X Y Z of the home
  task, where the task has them); each orientation is one closed-loop IK of the tool
  frame from home in the compiled core (``CoreChain.ik_batch``, batches of
  :data:`~pm_pin.orientation_workspace.protocol.CHUNK`), then the causes of the
  machine workspace (:class:`~pm_pin.machine.workspace.Cause`: no assembly, an
  actuator outside its range, a passive joint outside its URDF limits, a type I or
  type II singularity, by condition number above ``max_condition`` or by the sign of
  the determinant other than at home) and kappa = 1 / dexterity, the condition number
  of the actuation Jacobian on the A B C rows (dimensionless), as
  :func:`~pm_pin.machine.workspace.map_slice` computes them;
- a :class:`~pm_pin.machine.engines.PaperEngine`: the paper's own
  :class:`~pm_pin.psus.workspace.LimitEvaluator` (closed form), so that
  ``pm-pin workspace`` is this path with the paper's numbers.

Each IK starts from home (the grid's and the rays' poses come in any order). Newton
from home can fail to converge, or land in another working or assembly mode (read as a
singularity by the sign check): a pose classified no assembly or singular is solved
again by continuation along its geodesic from home, in steps of at most
:data:`RETRY_STEP`, each from the last in its working mode, and takes that solution's
class where every step converged.
"""

from __future__ import annotations

import math
import time
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pm_pin import validate
from pm_pin.core.chain import BAD_INPUT
from pm_pin.errors import InvalidArgument
from pm_pin.machine.engines import ChainEngine, PaperEngine
from pm_pin.machine.protocol import FloatArray
from pm_pin.machine.workspace import (
    CAUSE_COLORS,
    DEFAULT_MAX_CONDITION,
    Cause,
    classify_solved,
)
from pm_pin.orientation_workspace import (
    CHUNK,
    OrientationEvaluator,
    WorkspaceSummary,
    estimate_scan,
    workspace_summary,
)
from pm_pin.rotations import exp_so3, log_so3, tilt_torsion

IntArray = NDArray[np.int8]

#: Grid step of a machine's orientation map [deg] unless told (chain IK: about 50 us a
#: pose on the hexapod, so 5 deg, 50 616 poses, takes seconds).
DEFAULT_RESOLUTION_DEG = 5.0
#: Scan step of its rays before bisection [deg] unless told.
DEFAULT_RAY_STEP_DEG = 1.0
#: Largest rotation of one continuation step when a pose is solved again [rad] (10 deg).
RETRY_STEP = math.radians(10.0)
#: The causes after which a pose is solved again by continuation from home.
_RETRIED = (Cause.NO_ASSEMBLY, Cause.TYPE1_SINGULARITY, Cause.TYPE2_SINGULARITY)


class ChainOrientationEvaluator:
    """Orientations of a machine file's tool frame at its home position, classified.

    An :class:`~pm_pin.orientation_workspace.protocol.OrientationEvaluator` (module
    docstring): causes :class:`~pm_pin.machine.workspace.Cause`, the actuator 1..n out of
    range (0 for the other causes), kappa = cond of the actuation Jacobian on A B C.

    Args:
        engine: The machine's engine; its task must have A B C.
        max_condition: Threshold of both singularity types (>= 1).
    """

    reasons = Cause
    cause_colors: ClassVar[dict[int, str]] = {c: CAUSE_COLORS[c] for c in Cause if c != Cause.OK}

    def __init__(self, engine: ChainEngine, max_condition: float = DEFAULT_MAX_CONDITION) -> None:
        _need_orientation(engine)
        self.engine = engine
        self.max_condition = validate.number(max_condition, "max_condition", lo=1.0)
        rows = engine._twist_rows
        self._cols = [rows.index(3 + i) for i in range(3)]
        q_home = np.asarray(engine.cm.q_home, dtype=float)
        self._q_home = q_home
        _, _, _, home2, home1, _ = engine.pose_measures(q_home, self._cols)
        self._home_signs = (home1, home2)
        #: The position held [m] (home), (3,).
        self.position = np.asarray(engine.home_pose()[0], dtype=float)

    def codes(self, R: ArrayLike) -> tuple[IntArray, IntArray, FloatArray]:
        """Cause, actuator 1..n out of range (0 otherwise) and kappa of orientations
        ``(..., 3, 3)``, each ``(...)`` (kappa NaN where not reachable)."""
        M = validate.rotations(R, "R")
        shape = M.shape[:-2]
        flat = M.reshape(-1, 3, 3)
        n = len(flat)
        code = np.zeros(n, dtype=np.int8)
        index = np.zeros(n, dtype=np.int8)
        kappa = np.full(n, np.nan)
        for lo in range(0, n, CHUNK):
            sl = slice(lo, min(n, lo + CHUNK))
            code[sl], index[sl], kappa[sl] = self._block(flat[sl])
        return code.reshape(shape), index.reshape(shape), kappa.reshape(shape)

    def _targets(self, n: int) -> FloatArray | None:
        """Tool-frame positions of n targets: the held one on the task's X Y Z rows."""
        eng = self.engine
        if not eng._pos_rows:
            return None
        P = np.tile(eng.machine._rest_position, (n, 1))
        P[:, eng._pos_rows] = self.position[eng._pos_rows]
        return P

    def _solve(self, R: FloatArray) -> tuple[FloatArray, NDArray[np.bool_]]:
        """Full q (N, nq) of N orientations at the held position, each from home."""
        eng, m = self.engine, self.engine.machine
        core, n = eng.cm._core, len(R)
        if core is not None and m.tool_frame in core.frames:
            res = core.ik_batch(
                m.tool_frame,
                self._targets(n),
                R,
                guess=self._q_home,
                path=False,
                tol=1e-12,
                keep_mode=False,
                check_rotation=False,
            )
            if not np.any(res.status == BAD_INPUT):
                return res.q, res.ok
        Q = np.full((n, eng.cm.nq), np.nan)
        ok = np.zeros(n, dtype=bool)
        for k in range(n):  # no compiled core: one Newton solve each
            q = eng.solve_pose(self.position, R[k], self._q_home, max_iter=50)
            if q is not None:
                Q[k], ok[k] = q, True
        return Q, ok

    def _continue(self, R: FloatArray) -> tuple[FloatArray, NDArray[np.bool_]] | None:
        """Full q (N, nq) of N orientations reached from home along each one's geodesic,
        in steps of at most :data:`RETRY_STEP` [rad], each solve from the last in its
        working mode; a pose is solved where every step converged. None without the
        compiled core."""
        eng, m = self.engine, self.engine.machine
        core, n = eng.cm._core, len(R)
        if core is None or m.tool_frame not in core.frames or n == 0:
            return None
        R0 = np.asarray(eng.home_pose()[1], dtype=float)
        rotvec = log_so3(R @ R0.T)
        steps = max(1, math.ceil(float(np.max(np.linalg.norm(rotvec, axis=1))) / RETRY_STEP))
        P = self._targets(n)
        Q = np.tile(self._q_home, (n, 1))
        ok = np.ones(n, dtype=bool)
        for j in range(1, steps + 1):
            Rj = exp_so3(rotvec * (j / steps)) @ R0
            res = core.ik_batch(
                m.tool_frame, P, Rj, guess=Q, path=False, tol=1e-12, check_rotation=False
            )
            ok &= res.ok
            Q = np.where(ok[:, None], res.q, Q)
        return Q, ok

    def _classify(
        self, Q: FloatArray, ok: NDArray[np.bool_]
    ) -> tuple[IntArray, IntArray, FloatArray]:
        """Cause, actuator 1..n out of range and kappa of N solves (unsolved: no assembly)."""
        n = len(Q)
        code = np.full(n, Cause.NO_ASSEMBLY, dtype=np.int8)
        index = np.zeros(n, dtype=np.int8)
        kappa = np.full(n, np.nan)
        if np.any(ok):
            c, qa, _, _, inv = classify_solved(
                self.engine, Q[ok], self._cols, self.max_condition, self._home_signs
            )
            code[ok] = c
            eng = self.engine
            out = (qa < eng.lower - 1e-12) | (qa > eng.upper + 1e-12)
            first = np.where(np.any(out, axis=1), np.argmax(out, axis=1) + 1, 0)
            index[ok] = np.where(c == Cause.ACTUATOR_RANGE, first, 0)
            with np.errstate(divide="ignore"):
                kappa[ok] = np.where(c == Cause.OK, 1.0 / inv, np.nan)
        return code, index, kappa

    def _block(self, R: FloatArray) -> tuple[IntArray, IntArray, FloatArray]:
        code, index, kappa = self._classify(*self._solve(R))
        # Newton from home may not converge, or land in another working or assembly mode
        # (then read as a singularity): those poses are solved again by continuation
        retry = np.flatnonzero(np.isin(code, _RETRIED))
        cont = self._continue(R[retry]) if retry.size else None
        if cont is not None:
            c2, i2, k2 = self._classify(*cont)
            take = retry[cont[1]]
            code[take], index[take], kappa[take] = c2[cont[1]], i2[cont[1]], k2[cont[1]]
        return code, index, kappa

    def limits_report(self) -> dict[str, Any]:
        """The threshold, the position held [mm] and each actuator's range (its unit)."""
        units = self.engine.units()
        scale = [1e3 if u == "mm" else 180.0 / math.pi for u in units]
        return {
            "max_condition": self.max_condition,
            "position_mm": [round(float(v) * 1e3, 9) for v in self.position],
            "actuator_range": [
                {"unit": u, "min": round(float(lo) * f, 9), "max": round(float(hi) * f, 9)}
                for u, f, lo, hi in zip(
                    units, scale, self.engine.lower, self.engine.upper, strict=True
                )
            ],
        }


def _need_orientation(engine: ChainEngine | PaperEngine) -> None:
    if not {"A", "B", "C"} <= set(engine.task):
        raise InvalidArgument(
            "machine",
            f"{engine.name}'s task {' '.join(engine.task)} has no A B C: its orientation "
            "workspace is not defined (map its task-grid slices instead)",
        )


def orientation_evaluator(
    engine: ChainEngine | PaperEngine,
    max_condition: float = DEFAULT_MAX_CONDITION,
    limits: Any = None,
) -> OrientationEvaluator:
    """The machine path's classifier of orientations (module docstring).

    Args:
        engine: The machine's engine (task with A B C).
        max_condition: A :class:`ChainEngine`'s singularity threshold (>= 1).
        limits: A :class:`PaperEngine`'s :class:`~pm_pin.psus.workspace.WorkspaceLimits`
            (default those of ``pm-pin workspace``).

    Raises:
        InvalidArgument: the task has no A B C.
    """
    if isinstance(engine, PaperEngine):
        return engine.orientation_evaluator(limits)
    if isinstance(engine, ChainEngine):
        return ChainOrientationEvaluator(engine, max_condition)
    raise TypeError(f"engine must be a ChainEngine or a PaperEngine, got {type(engine)}")


def estimate_seconds(
    ev: OrientationEvaluator,
    resolution_deg: float,
    ray_step_deg: float,
    tilt_max_deg: float = 90.0,
    torsion_box_deg: tuple[float, float] = (-90.0, 90.0),
) -> tuple[int, float]:
    """Poses a :func:`orientation_summary` evaluates (grid and rays, about) and its time
    [s], from 256 timed orientations of the box."""
    res = math.radians(validate.positive(resolution_deg, "resolution_deg", "deg"))
    step = math.radians(validate.positive(ray_step_deg, "ray_step_deg", "deg"))
    tor = (math.radians(torsion_box_deg[0]), math.radians(torsion_box_deg[1]))
    est = estimate_scan(res, tilt_range=(0.0, math.radians(tilt_max_deg)), torsion_range=tor)
    n_az = est.shape[0]
    n_steps = math.ceil(math.radians(tilt_max_deg) / step) + 1
    # boundary and cone scans, the cone's refinement (6 minima, 5 rounds of 21 rays),
    # about 20 bisection steps of each, and the two torsion rays
    rays = 2 * n_az + 6 * 5 * 21
    n = est.n_poses + rays * (n_steps + 20) + 2 * (math.ceil(math.pi / step) + 21)
    rng = np.random.default_rng(0)
    k = 256
    R = tilt_torsion(
        rng.uniform(0.0, 2.0 * math.pi, k),
        rng.uniform(0.0, math.radians(tilt_max_deg), k),
        rng.uniform(tor[0], tor[1], k),
    )
    t0 = time.perf_counter()
    ev.codes(R)
    return n, n * (time.perf_counter() - t0) / k


def orientation_summary(
    engine: ChainEngine | PaperEngine,
    resolution_deg: float = DEFAULT_RESOLUTION_DEG,
    ray_step_deg: float = DEFAULT_RAY_STEP_DEG,
    max_condition: float = DEFAULT_MAX_CONDITION,
    limits: Any = None,
    tilt_box_deg: tuple[float, float] = (0.0, 90.0),
    torsion_box_deg: tuple[float, float] = (-90.0, 90.0),
    progress: bool = False,
    max_bytes: int | None = None,
    evaluator: OrientationEvaluator | None = None,
) -> WorkspaceSummary:
    """The orientation workspace of ``engine``'s machine at its home position
    (:func:`~pm_pin.orientation_workspace.workspace_summary` on
    :func:`orientation_evaluator`; the same keys, ``legs`` there are actuators 1..n).

    Args:
        engine: The machine's engine (task with A B C).
        resolution_deg: Grid step of the map [deg].
        ray_step_deg: Scan step of the rays before bisection [deg].
        max_condition: A :class:`ChainEngine`'s singularity threshold (>= 1).
        limits: A :class:`PaperEngine`'s limits (:func:`orientation_evaluator`).
        tilt_box_deg: The map's tilt range [deg].
        torsion_box_deg: The map's torsion range [deg].
        progress: Progress on stderr.
        max_bytes: Memory budget of the map [bytes].
        evaluator: A prebuilt evaluator of ``engine`` (then ``max_condition`` and
            ``limits`` are ignored).
    """
    ev = orientation_evaluator(engine, max_condition, limits) if evaluator is None else evaluator
    out = workspace_summary(
        ev,
        resolution_deg=resolution_deg,
        tilt_box_deg=tilt_box_deg,
        torsion_box_deg=torsion_box_deg,
        progress=progress,
        max_bytes=max_bytes,
        ray_step_deg=ray_step_deg,
    )
    return out
