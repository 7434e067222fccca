"""The reachable task space of any machine, slice by slice, with the cause at every boundary.

A :class:`Slice` is a plane of two task coordinates (``("X", "Y")``, ``("A", "B")``)
with the others held (the home values unless given); :func:`default_slices`
picks those that describe a machine by its task letters:

- X Y Z (a delta): X-Y slices at several heights (``levels``, about home Z), so
  the volume is their areas integrated over Z (trapezoidal rule);
- X Y (a planar machine): the X-Y plane;
- A B C (the paper's 3-PSU/S): the A-B slice at C of home;
- X Y Z A B C (a hexapod): X-Y at home Z and orientation, and A-B at the home
  position (C of home).

Every grid point is a tool-frame pose (R = Rz(C) Ry(B) Rx(A), as in the machine
file); :func:`map_slice` classifies it by the first limit it meets, in this order
(:class:`Cause`): no assembly (no closed-loop solution in the working mode), an
actuator outside its range, a passive joint outside its URDF limits (the paper's
U and S joint cones, and its rod clearances as ``interference``), a type I or a
type II singularity (condition number above ``max_condition``, or the sign of the
determinant that defines the working or assembly mode other than at home: the
point lies beyond such a singularity). Reachable points carry their dexterity,
1 / cond of the actuation Jacobian restricted to the slice's two task rows
(dimensionless: both rows share a unit). A boundary point is a reachable point
with an unreachable 4-neighbour; its cause is that neighbour's.

**Engines.** On a :class:`~pm_pin.machine.engines.ChainEngine` each point is one
Newton solve of the closed-loop IK from a solved neighbour one grid step away
(the grid is walked row by row, boustrophedon; a row starts from the point
below it), then [G; J] at the solution gives the conditioning. Where the compiled
core runs the chain the whole walk is one call (``CoreChain.ik_grid``, the same walk
and guesses) and the measures are stacked over the solved points. On a
:class:`~pm_pin.machine.engines.PaperEngine` the closed form classifies whole
batches (:class:`pm_pin.psus.workspace.LimitEvaluator`: rod reach, rails, U/S
joint cones and clearances, kappa_I and kappa_II); the paper's tilt-and-torsion
map (``pm-pin workspace``) uses the same evaluator.

**Budget.** :func:`estimate` times a few points of the machine and multiplies;
:func:`map_workspace` refuses, with the estimate and the flag to raise, a map
that would take longer than ``max_time_s`` or hold more than ``max_bytes``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from enum import IntEnum
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pm_pin import validate
from pm_pin.errors import InvalidArgument
from pm_pin.machine.engines import ChainEngine, PaperEngine
from pm_pin.machine.model import rpy_matrix
from pm_pin.machine.protocol import FloatArray

IntArray = NDArray[np.int8]

#: Default condition-number threshold of both singularity types ([G; J] mixes m and rad).
DEFAULT_MAX_CONDITION = 1e4
#: Bytes kept per grid point: cause (1), type I, type II, dexterity (8 each), and per actuator 8.
BYTES_PER_POINT = 25


class Cause(IntEnum):
    """Why a task point is not in the workspace; lower value = checked first."""

    OK = 0
    NO_ASSEMBLY = 1  #: no closed-loop solution (in the working mode) at this pose
    ACTUATOR_RANGE = 2  #: an actuator outside its min .. max
    JOINT_LIMIT = 3  #: a passive joint outside its limits (the paper: U or S joint cone)
    INTERFERENCE = 4  #: two bodies too close (the paper: rod-rod or rod-strut clearance)
    TYPE1_SINGULARITY = 5  #: cond [G; J] above the threshold, or another working mode
    TYPE2_SINGULARITY = 6  #: cond G_p above the threshold, or another assembly mode

    @property
    def label(self) -> str:
        """The JSON name, e.g. ``"actuator_range"``."""
        return self.name.lower()


#: Plot colour per cause (reachable points light, each limit its own hue).
CAUSE_COLORS = {
    Cause.OK: "#d9f0d3",
    Cause.NO_ASSEMBLY: "#bdbdbd",
    Cause.ACTUATOR_RANGE: "#2b83ba",
    Cause.JOINT_LIMIT: "#fdae61",
    Cause.INTERFERENCE: "#8c510a",
    Cause.TYPE1_SINGULARITY: "#d7191c",
    Cause.TYPE2_SINGULARITY: "#7b3294",
}

#: The paper's workspace reasons (pm_pin.psus.workspace.Reason) as causes.
_PAPER_CAUSE = np.array([0, 1, 2, 2, 3, 3, 4, 4, 5, 6], dtype=np.int8)


@dataclass(frozen=True)
class Slice:
    """A plane of two task coordinates, the others held.

    Attributes:
        name: A label, e.g. ``"XY at Z = 50 mm"``.
        axes: The two task letters varied (first along the plot's x axis).
        u, v: Their grid values (SI: m or rad), (nu,) and (nv,).
        base: The full task vector [SI] the others are taken from, (n_task,).
    """

    name: str
    axes: tuple[str, str]
    u: FloatArray
    v: FloatArray
    base: FloatArray

    @property
    def n_points(self) -> int:
        """Grid points."""
        return len(self.u) * len(self.v)

    @property
    def rotational(self) -> bool:
        """Whether the axes are angles (A B C), else lengths."""
        return self.axes[0] in "ABC"


@dataclass
class SliceMap:
    """A classified slice (:func:`map_slice`), arrays (nv, nu).

    Attributes:
        slice: The slice.
        cause: :class:`Cause` per point, int8.
        type1, type2: Condition numbers (inf where not solved).
        dexterity: 1 / cond of the actuation Jacobian on the slice's rows (NaN where
            not reachable).
        actuated: Machine values [m or rad], (nv, nu, na) (NaN where not solved).
        elapsed: Wall time [s].
    """

    slice: Slice
    cause: IntArray
    type1: FloatArray
    type2: FloatArray
    dexterity: FloatArray
    actuated: FloatArray
    elapsed: float = 0.0
    boundary: NDArray[np.bool_] = field(init=False)
    boundary_cause: IntArray = field(init=False)

    def __post_init__(self) -> None:
        ok = self.cause == Cause.OK
        bcause = np.zeros_like(self.cause)
        pad = np.pad(self.cause, 1, constant_values=-1)
        # each reachable point takes the first-checked cause among its unreachable neighbours
        for dv, du in ((-1, 0), (1, 0), (0, -1), (0, 1)):
            nb = pad[1 + dv : pad.shape[0] - 1 + dv, 1 + du : pad.shape[1] - 1 + du]
            hit = ok & (nb > 0) & ((bcause == 0) | (nb < bcause))
            bcause = np.where(hit, nb, bcause)
        self.boundary = ok & (bcause > 0)
        self.boundary_cause = bcause

    @property
    def cell(self) -> float:
        """Area of one grid cell [m^2, rad^2 or m rad]."""
        return float(_step(self.slice.u) * _step(self.slice.v))

    @property
    def area(self) -> float:
        """Reachable area: reachable points times the cell [m^2 or rad^2]."""
        return float(np.count_nonzero(self.cause == Cause.OK)) * self.cell


def _step(x: FloatArray) -> float:
    return float(x[1] - x[0]) if len(x) > 1 else 1.0


def _grid(center: float, half: float, step: float) -> FloatArray:
    n = math.floor(half / step + 1e-9)
    return center + step * np.arange(-n, n + 1)


def default_slices(
    engine: ChainEngine | PaperEngine,
    span: float = 0.15,
    step: float = 0.005,
    span_angle: float = math.radians(40.0),
    step_angle: float = math.radians(1.0),
    levels: tuple[float, ...] = (-0.1, -0.05, 0.0, 0.05, 0.1),
) -> list[Slice]:
    """The slices that describe ``engine``'s machine (module docstring).

    Args:
        engine: The machine's engine.
        span, step: Half-width and step of the position grids [m] (about home).
        span_angle, step_angle: Half-width and step of the orientation grids [rad].
        levels: Heights of the X-Y slices of an X Y Z machine, about home Z [m].
    """
    sp = validate.positive(span, "span", "m")
    st = validate.positive(step, "step", "m")
    sa = validate.positive(span_angle, "span_angle", "rad")
    ta = validate.positive(step_angle, "step_angle", "rad")
    task = "".join(engine.task)
    home = _home_task(engine)
    col = {k: i for i, k in enumerate(engine.task)}
    out: list[Slice] = []
    if "X" in col and "Y" in col:
        xs, ys = _grid(home[col["X"]], sp, st), _grid(home[col["Y"]], sp, st)
        if task == "XYZ":
            for dz in validate.finite_array(levels, "levels", unit="m").reshape(-1):
                base = home.copy()
                base[col["Z"]] += dz
                z_mm = base[col["Z"]] * 1e3
                out.append(Slice(f"XY at Z = {z_mm:g} mm", ("X", "Y"), xs, ys, base))
        else:
            out.append(Slice("XY at home", ("X", "Y"), xs, ys, home.copy()))
    if "A" in col:
        As, Bs = _grid(home[col["A"]], sa, ta), _grid(home[col["B"]], sa, ta)
        where = "at home position" if "X" in col else "at home C"
        out.append(Slice(f"AB {where}", ("A", "B"), As, Bs, home.copy()))
    if not out:
        raise InvalidArgument("engine", f"task {task!r} has no X-Y or A-B plane to map")
    return out


def _home_task(engine: ChainEngine | PaperEngine) -> FloatArray:
    if isinstance(engine, ChainEngine):
        return np.asarray(engine.machine.home_task, dtype=float).copy()
    return np.zeros(len(engine.task))


def task_poses(
    engine: ChainEngine | PaperEngine, task: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Tool-frame positions (N, 3) [m] and rotations (N, 3, 3) of task vectors (N, n_task) [SI]."""
    t = np.asarray(task, dtype=float).reshape(-1, len(engine.task))
    p0, R0 = engine.home_pose()
    P = np.tile(np.asarray(p0, float), (len(t), 1))
    col = {k: i for i, k in enumerate(engine.task)}
    for i, k in enumerate("XYZ"):
        if k in col:
            P[:, i] = t[:, col[k]]
    if "A" in col:
        R = np.stack([rpy_matrix(*row) for row in t[:, [col["A"], col["B"], col["C"]]]])
    else:
        R = np.broadcast_to(np.asarray(R0, float), (len(t), 3, 3)).copy()
    return P, R


def _slice_task(engine: ChainEngine | PaperEngine, sl: Slice) -> FloatArray:
    col = {k: i for i, k in enumerate(engine.task)}
    for k in sl.axes:
        if k not in col:
            raise InvalidArgument("slice", f"{sl.name}: {k} is not a task letter of {engine.name}")
    V, U = np.meshgrid(sl.v, sl.u, indexing="ij")
    T = np.broadcast_to(sl.base, (*U.shape, len(engine.task))).copy()
    T[..., col[sl.axes[0]]] = U
    T[..., col[sl.axes[1]]] = V
    return T


def map_slice(
    engine: ChainEngine | PaperEngine,
    sl: Slice,
    max_condition: float = DEFAULT_MAX_CONDITION,
    paper_limits: Any = None,
) -> SliceMap:
    """Classify every point of ``sl`` (module docstring).

    Args:
        engine: The machine's engine.
        sl: The slice.
        max_condition: Threshold of both singularity types (>= 1).
        paper_limits: For a :class:`PaperEngine`, the
            :class:`~pm_pin.psus.workspace.WorkspaceLimits` (default: those of
            ``pm-pin workspace``, its condition thresholds set to ``max_condition``).
    """
    kmax = validate.number(max_condition, "max_condition", lo=1.0)
    t0 = time.perf_counter()
    T = _slice_task(engine, sl)
    if isinstance(engine, PaperEngine):
        out = _map_paper(engine, sl, T, kmax, paper_limits)
    elif isinstance(engine, ChainEngine):
        out = _map_chain(engine, sl, T, kmax)
    else:
        raise TypeError(f"engine must be a ChainEngine or a PaperEngine, got {type(engine)}")
    out.elapsed = time.perf_counter() - t0
    return out


def _map_paper(engine: PaperEngine, sl: Slice, T: FloatArray, kmax: float, limits: Any) -> SliceMap:
    shape = T.shape[:2]
    _, R = task_poses(engine, T.reshape(-1, T.shape[-1]))
    reason, kappa1, kappa2, travel = engine.classify_orientations(R, limits, kmax)
    cause = _PAPER_CAUSE[reason].reshape(shape)
    ok = cause == Cause.OK
    J = np.full((len(R), 3, 3), np.nan)
    if np.any(ok.ravel()):
        J[ok.ravel()] = engine.actuation_jacobian(np.zeros((0, 3)), R[ok.ravel()])
    col = {k: i for i, k in enumerate(engine.task)}
    cols = [col[k] for k in sl.axes]
    dex = np.full(len(R), np.nan)
    if np.any(ok):
        sv = np.linalg.svd(J[ok.ravel()][:, :, cols], compute_uv=False)
        dex[ok.ravel()] = sv[:, -1] / sv[:, 0]
    s = np.where(np.isfinite(travel), travel, np.nan).reshape(*shape, 3)
    return SliceMap(
        sl,
        cause.astype(np.int8),
        kappa1.reshape(shape),
        kappa2.reshape(shape),
        dex.reshape(shape),
        s,
    )


def _map_chain(engine: ChainEngine, sl: Slice, T: FloatArray, kmax: float) -> SliceMap:
    nv, nu = T.shape[:2]
    na = engine.n_actuated
    col = {k: i for i, k in enumerate(engine.task)}
    # the slice's rows in the twist order of [G; J] (X Y Z rows, then A B C)
    rows = engine._twist_rows
    cols = [rows.index("XYZABC".index(k)) for k in sl.axes]
    P, R = task_poses(engine, T.reshape(-1, len(col)))
    P, R = P.reshape(nv, nu, 3), R.reshape(nv, nu, 3, 3)
    cause = np.zeros((nv, nu), dtype=np.int8)
    k1 = np.full((nv, nu), np.inf)
    k2 = np.full((nv, nu), np.inf)
    dex = np.full((nv, nu), np.nan)
    act = np.full((nv, nu, na), np.nan)
    q_home = np.asarray(engine.cm.q_home)
    _, _, _, home2, home1, _ = engine.pose_measures(q_home, cols)
    pidx, plo, phi = engine.passive_limits()
    lo, hi = engine.lower, engine.upper
    solved = engine.solve_grid(P, R)
    if solved is not None:  # the compiled walk, then every measure stacked
        Qs = engine.grid_q[solved]
        c, qa, c1, c2, inv = classify_solved(engine, Qs, cols, kmax, (home1, home2))
        cause[~solved] = Cause.NO_ASSEMBLY
        cause[solved] = c
        act[solved], k1[solved], k2[solved] = qa, c1, c2
        dex[solved] = np.where(c == Cause.OK, inv, np.nan)
        return SliceMap(sl, cause, k1, k2, dex, act)
    Q: list[list[FloatArray | None]] = [[None] * nu for _ in range(nv)]
    for i in range(nv):
        order = range(nu) if i % 2 == 0 else range(nu - 1, -1, -1)
        prev: FloatArray | None = None
        for j in order:
            guess = prev if prev is not None else Q[i - 1][j] if i > 0 else None
            if guess is None:
                guess = _nearest_solved(Q, i, j)
            q = engine.solve_pose(P[i, j], R[i, j], q_home if guess is None else guess)
            if q is None:
                cause[i, j] = Cause.NO_ASSEMBLY
                prev = None
                continue
            Q[i][j] = prev = q
            qa, c1, c2, s2, s1, inv = engine.pose_measures(q, cols)
            act[i, j], k1[i, j], k2[i, j] = qa, c1, c2
            if np.any(qa < lo - 1e-12) or np.any(qa > hi + 1e-12):
                cause[i, j] = Cause.ACTUATOR_RANGE
            elif np.any(q[pidx] < plo - 1e-9) or np.any(q[pidx] > phi + 1e-9):
                cause[i, j] = Cause.JOINT_LIMIT
            elif not c1 <= kmax or (home1 != 0 and s1 != home1):
                cause[i, j] = Cause.TYPE1_SINGULARITY
            elif not c2 <= kmax or (home2 != 0 and s2 != home2):
                cause[i, j] = Cause.TYPE2_SINGULARITY
            else:
                dex[i, j] = inv
    return SliceMap(sl, cause, k1, k2, dex, act)


def classify_solved(
    engine: ChainEngine, Q: FloatArray, cols: list[int], kmax: float, home_signs: tuple[int, int]
) -> tuple[IntArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """The :class:`Cause` of N solved q (N, nq), all measures stacked.

    Args:
        engine: The machine's engine.
        Q: Solved joint vectors (N, nq).
        cols: The task rows (in [G; J]'s twist order) of the dexterity.
        kmax: Threshold of both singularity types.
        home_signs: sign det [G; J] and sign det G_p at home (0: undefined, not checked).

    Returns:
        cause (N,) int8, machine values (N, na), type I and type II condition numbers,
        and the dexterity 1 / cond of the actuation Jacobian on ``cols`` (N,).
    """
    home1, home2 = home_signs
    pidx, plo, phi = engine.passive_limits()
    lo, hi = engine.lower, engine.upper
    qa, c1, c2, s2, s1, inv = engine.pose_measures_batch(Q, cols)
    c = np.zeros(len(Q), dtype=np.int8)
    t1 = ~(c1 <= kmax) | ((home1 != 0) & (s1 != home1))
    t2 = ~(c2 <= kmax) | ((home2 != 0) & (s2 != home2))
    c[t2] = Cause.TYPE2_SINGULARITY
    c[t1] = Cause.TYPE1_SINGULARITY
    qp = Q[:, pidx]
    c[np.any(qp < plo - 1e-9, axis=1) | np.any(qp > phi + 1e-9, axis=1)] = Cause.JOINT_LIMIT
    c[np.any(qa < lo - 1e-12, axis=1) | np.any(qa > hi + 1e-12, axis=1)] = Cause.ACTUATOR_RANGE
    return c, qa, c1, c2, inv


def _nearest_solved(Q: list[list[FloatArray | None]], i: int, j: int) -> FloatArray | None:
    """The solved q nearest (i, j) on the grid so far (rows up to i), or None."""
    best, dist = None, math.inf
    for ii in range(max(0, i - 3), i + 1):
        for jj, q in enumerate(Q[ii]):
            if q is not None and (d := (ii - i) ** 2 + (jj - j) ** 2) < dist:
                best, dist = q, d
    return best


@dataclass(frozen=True)
class Estimate:
    """Time and memory of a map before it runs.

    Attributes:
        n_points: Grid points; seconds: estimated wall time [s]; bytes: memory kept.
        per_point_s: Measured time per point [s] (the sample's).
    """

    n_points: int
    seconds: float
    bytes: int
    per_point_s: float

    def text(self) -> str:
        """One line: points, seconds, MiB."""
        return (
            f"{self.n_points} task points, about {self.seconds:.1f} s "
            f"({self.per_point_s * 1e6:.0f} us each, measured) and "
            f"{self.bytes / 2**20:.1f} MiB"
        )


def estimate(engine: ChainEngine | PaperEngine, slices: list[Slice]) -> Estimate:
    """Time a sample of the first slice (a 5 x 5 patch about its centre) and scale to all."""
    n = sum(s.n_points for s in slices)
    sl = slices[0]
    iu, iv = len(sl.u) // 2, len(sl.v) // 2
    patch = Slice(
        sl.name, sl.axes, sl.u[max(0, iu - 2) : iu + 3], sl.v[max(0, iv - 2) : iv + 3], sl.base
    )
    t0 = time.perf_counter()
    map_slice(engine, patch)
    per = (time.perf_counter() - t0) / patch.n_points
    if isinstance(engine, PaperEngine):  # batches: a patch's overhead is not per point
        per = min(per, 2e-5)
    return Estimate(n, per * n, n * (BYTES_PER_POINT + 8 * engine.n_actuated), per)


def map_workspace(
    engine: ChainEngine | PaperEngine,
    slices: list[Slice],
    max_condition: float = DEFAULT_MAX_CONDITION,
    max_time_s: float = 600.0,
    max_bytes: int = 2 * 2**30,
) -> list[SliceMap]:
    """Every slice mapped, after the estimate is checked against the budget.

    Raises:
        InvalidArgument: the estimate exceeds ``max_time_s`` [s] or ``max_bytes``
            (the message gives the estimate).
    """
    tmax = validate.positive(max_time_s, "max_time_s", "s")
    est = estimate(engine, slices)
    if est.bytes > max_bytes:
        raise InvalidArgument("max_bytes", f"the map needs more: {est.text()}")
    if est.seconds > tmax:
        raise InvalidArgument("max_time_s", f"the map would take longer: {est.text()}")
    return [map_slice(engine, s, max_condition) for s in slices]


def _unit(sl: Slice) -> tuple[str, float]:
    return ("deg", 180.0 / math.pi) if sl.rotational else ("mm", 1e3)


def summary(engine: ChainEngine | PaperEngine, maps: list[SliceMap]) -> dict[str, Any]:
    """The maps' numbers, units in the keys (areas in mm^2 or deg^2; volume in mm^3)."""
    out: dict[str, Any] = {"machine": engine.name, "task": list(engine.task), "slices": []}
    for m in maps:
        unit, f = _unit(m.slice)
        ok = m.cause == Cause.OK
        n = m.cause.size
        causes = {
            c.label: round(float(np.count_nonzero(m.cause == c)) / n, 6)
            for c in Cause
            if c != Cause.OK and np.any(m.cause == c)
        }
        nb = int(np.count_nonzero(m.boundary))
        bc = {
            c.label: round(float(np.count_nonzero(m.boundary_cause[m.boundary] == c)) / nb, 6)
            for c in Cause
            if c != Cause.OK and nb and np.any(m.boundary_cause[m.boundary] == c)
        }
        row: dict[str, Any] = {
            "name": m.slice.name,
            "axes": list(m.slice.axes),
            f"{m.slice.axes[0]}_range_{unit}": [m.slice.u[0] * f, m.slice.u[-1] * f],
            f"{m.slice.axes[1]}_range_{unit}": [m.slice.v[0] * f, m.slice.v[-1] * f],
            f"step_{unit}": _step(m.slice.u) * f,
            "points": n,
            "reachable_fraction": round(float(np.count_nonzero(ok)) / n, 6),
            f"reachable_area_{unit}2": m.area * f * f,
            "unreachable_causes": causes,
            "boundary_points": nb,
            "boundary_causes": bc,
            "dexterity_mean": float(np.nanmean(m.dexterity)) if np.any(ok) else None,
            "type1_condition_max": float(np.max(m.type1[ok])) if np.any(ok) else None,
            "type2_condition_max": float(np.max(m.type2[ok])) if np.any(ok) else None,
            "elapsed_s": round(m.elapsed, 3),
        }
        out["slices"].append(row)
    xy = [m for m in maps if m.slice.axes == ("X", "Y")]
    if "".join(engine.task) == "XYZ" and len(xy) >= 2:
        z = np.array([m.slice.base[2] for m in xy])
        a = np.array([m.area for m in xy])
        order = np.argsort(z)
        out["volume_mm3"] = float(np.trapezoid(a[order], z[order])) * 1e9
        out["volume_z_range_mm"] = [float(z.min() * 1e3), float(z.max() * 1e3)]
    return out


def plot(maps: list[SliceMap], path: str, title: str = "") -> None:
    """One panel per slice: points coloured by cause (legend), boundary points outlined."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    n = len(maps)
    cols = min(n, 3)
    rows = math.ceil(n / cols)
    fig, axs = plt.subplots(rows, cols, figsize=(4.6 * cols, 4.4 * rows + 0.6), squeeze=False)
    cmap = ListedColormap([CAUSE_COLORS[c] for c in Cause])
    seen: set[int] = set()
    for ax, m in zip(axs.ravel(), maps, strict=False):
        unit, f = _unit(m.slice)
        u, v = m.slice.u * f, m.slice.v * f
        du, dv = _step(u) / 2, _step(v) / 2
        ax.imshow(
            m.cause,
            origin="lower",
            cmap=cmap,
            vmin=-0.5,
            vmax=len(Cause) - 0.5,
            extent=(u[0] - du, u[-1] + du, v[0] - dv, v[-1] + dv),
            interpolation="nearest",
            aspect="equal",
        )
        bi, bj = np.nonzero(m.boundary)
        for c in np.unique(m.boundary_cause[m.boundary]):
            k = m.boundary_cause[bi, bj] == c
            ax.plot(u[bj[k]], v[bi[k]], ".", ms=2.5, color=CAUSE_COLORS[Cause(int(c))])
        seen |= set(int(c) for c in np.unique(m.cause))
        a = m.area * f * f
        ax.set_title(f"{m.slice.name}\nreachable {a:.4g} {unit}$^2$", fontsize=9)
        ax.set_xlabel(f"{m.slice.axes[0]} [{unit}]")
        ax.set_ylabel(f"{m.slice.axes[1]} [{unit}]")
    for ax in axs.ravel()[n:]:
        ax.axis("off")
    handles = [
        Patch(color=CAUSE_COLORS[c], label="reachable" if c == Cause.OK else c.label)
        for c in Cause
        if int(c) in seen
    ]
    fig.legend(handles=handles, loc="lower center", ncol=min(len(handles), 4), fontsize=8)
    fig.suptitle(title or "workspace", fontsize=10)
    fig.tight_layout(rect=(0, 0.07, 1, 0.97))
    fig.savefig(path, dpi=110)
    plt.close(fig)
