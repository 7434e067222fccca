"""Workspace maps on a regular tilt-and-torsion grid, and their SO(3)-weighted statistics.

**Workspace maps** use Bonev's tilt-and-torsion angles, R = Rz(phi) Ry(theta)
Rz(sigma - phi) (:func:`pm_pin.rotations.tilt_torsion`): azimuth phi, tilt theta,
torsion sigma. In these coordinates the volume element of SO(3) (Haar measure)
is sin(theta) dphi dtheta dsigma; the reachable fraction and the global
conditioning index (Gosselin and Angeles 1991),

    GCI = int_W (1 / kappa(J)) sin(theta) dV / int_W sin(theta) dV,

are weighted by it (trapezoidal rule on the grid), with kappa(J) the 2-norm
condition number of the actuation Jacobian J [m/rad] (homogeneous: all three
DOF are rotations, so no characteristic length is needed). Limits along a ray
(tilt at a fixed azimuth and torsion, torsion at zero tilt) are bracketed by a
scan and refined by bisection to ``tol`` [rad] (default 1e-7 rad, 6e-6 deg).

**Memory.** The grid is scanned a block of azimuths at a time. A full
:class:`WorkspaceMap` keeps 6 bytes per pose (reason, leg, cond(J) as float32);
:func:`map_digest` keeps only the statistics, the zero-torsion slice and the
torsion run per (azimuth, tilt), so its memory grows with the square of the
resolution, not the cube. Both estimate their memory before allocating and
refuse, with the estimate, past ``max_bytes``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import IntEnum
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pm_pin import validate
from pm_pin.errors import InvalidArgument
from pm_pin.orientation_workspace.protocol import CHUNK, OrientationEvaluator, as_evaluator
from pm_pin.orientation_workspace.rays import _tt_entries

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int8]


@dataclass
class MapStats:
    """Haar-weighted statistics of a workspace grid, accumulated block by block.

    Attributes:
        reasons: The evaluator's cause enum (``cause_volume`` has one entry per member).
        volume: SO(3) volume of the box (quadrature weights summed) [rad^3].
        reachable_volume: Volume of its reachable poses [rad^3].
        inv_kappa_volume: Integral of 1 / cond(J) over the reachable poses [rad^3].
        n_poses, n_reachable: Grid counts.
        cause_volume: Volume per cause code, (len(reasons),).
        kappa_min, kappa_max: Extremes of cond(J) over the reachable poses.
    """

    reasons: type[IntEnum]
    volume: float = 0.0
    reachable_volume: float = 0.0
    inv_kappa_volume: float = 0.0
    n_poses: int = 0
    n_reachable: int = 0
    cause_volume: FloatArray = field(init=False)
    kappa_min: float = math.inf
    kappa_max: float = -math.inf

    def __post_init__(self) -> None:
        self.cause_volume = np.zeros(len(self.reasons))

    def add(self, reason: IntArray, kappa: NDArray[np.floating], w: FloatArray) -> None:
        """Fold one block in: reason codes and cond(J), and weights broadcastable to them."""
        wb = np.broadcast_to(w, reason.shape)
        ok = reason == 0
        self.volume += float(wb.sum())
        self.cause_volume += np.bincount(
            reason.ravel(), weights=wb.ravel(), minlength=len(self.reasons)
        )
        self.n_poses += int(reason.size)
        n_ok = int(np.count_nonzero(ok))
        self.n_reachable += n_ok
        if n_ok:
            k = kappa[ok].astype(float)
            wk = wb[ok]
            self.reachable_volume += float(wk.sum())
            self.inv_kappa_volume += float((wk / k).sum())
            self.kappa_min = min(self.kappa_min, float(k.min()))
            self.kappa_max = max(self.kappa_max, float(k.max()))

    def reachable_fraction(self, weighted: bool = True) -> float:
        """Reachable share of the box, by SO(3) volume (``weighted``) or by grid count."""
        if not weighted or self.volume <= 0.0:
            return self.n_reachable / self.n_poses if self.n_poses else 0.0
        return self.reachable_volume / self.volume

    def gci(self) -> float:
        """Global conditioning index: Haar-weighted mean of 1 / cond(J) over the reachable poses."""
        if self.reachable_volume > 0.0:
            return self.inv_kappa_volume / self.reachable_volume
        return float("nan")

    def cause_fractions(self) -> dict[str, float]:
        """Share of the box (SO(3) volume) limited by each reason, by label."""
        total = self.volume
        return {
            r.label: float(self.cause_volume[r] / total) if total > 0 else 0.0  # type: ignore[attr-defined]
            for r in self.reasons
        }


def _torsion_runs(reason: IntArray, torsion: FloatArray, j0: int) -> tuple[FloatArray, FloatArray]:
    """Per (azimuth, tilt), the reachable torsion run around sigma[j0] on the grid [rad].

    ``reason`` is (..., n_torsion); NaN where the pose at ``j0`` is itself unreachable.
    """
    bad = reason != 0
    up = bad[..., j0:]
    f_up = np.where(up.any(axis=-1), np.argmax(up, axis=-1), up.shape[-1])
    dn = bad[..., : j0 + 1][..., ::-1]
    f_dn = np.where(dn.any(axis=-1), np.argmax(dn, axis=-1), dn.shape[-1])
    hi = torsion[np.clip(j0 + f_up - 1, 0, torsion.size - 1)]
    lo = torsion[np.clip(j0 - f_dn + 1, 0, torsion.size - 1)]
    dead = bad[..., j0]
    return np.where(dead, np.nan, lo), np.where(dead, np.nan, hi)


@dataclass
class MapDigest:
    """What the summary and the plot need of a workspace grid, without the grid itself.

    Attributes:
        azimuth, tilt, torsion: The grids [rad].
        stats: The :class:`MapStats` of the whole grid.
        reason0: Cause code per (azimuth, tilt) at the torsion nearest 0, int8.
        kappa0: cond(J) there (NaN where unreachable), float32.
        torsion_lo, torsion_hi: Per (azimuth, tilt), the reachable torsion run
            around 0 on the grid [rad] (NaN where the zero-torsion pose is unreachable).
        limits, rod_diameter: What was checked (the evaluator's ``limits`` and
            ``rod_diameter`` where it has them, else None).
        elapsed: Wall time of the scan [s].
        reasons: The evaluator's cause enum; colors: its plot colour per code.
    """

    azimuth: FloatArray
    tilt: FloatArray
    torsion: FloatArray
    stats: MapStats
    reason0: IntArray
    kappa0: NDArray[np.float32]
    torsion_lo: FloatArray
    torsion_hi: FloatArray
    limits: Any
    rod_diameter: float | None
    elapsed: float = 0.0
    reasons: type[IntEnum] | None = None
    colors: dict[int, str] = field(default_factory=dict)

    @property
    def n_poses(self) -> int:
        """Number of grid poses."""
        return self.stats.n_poses


@dataclass
class WorkspaceMap:
    """Cause code and cond(J) on a regular (azimuth, tilt, torsion) grid.

    Attributes:
        azimuth: Grid of phi [rad], ``(n_az,)`` (periodic: 2 pi excluded).
        tilt: Grid of theta [rad], ``(n_tilt,)``.
        torsion: Grid of sigma [rad], ``(n_tor,)``.
        reason: Cause code per pose, ``(n_az, n_tilt, n_tor)`` int8.
        leg: Leg or actuator 1..n of the cause (0: reachable, or none such as type
            II), same shape, int8.
        jacobian_condition: cond_2(J) where reachable, NaN elsewhere, float32.
        limits: The limits used (the evaluator's, None if it has none).
        rod_diameter: The rod diameter used [m] (the paper's; None for others).
        elapsed: Wall time of the evaluation [s].
        reasons: The evaluator's cause enum; colors: its plot colour per code.
    """

    azimuth: FloatArray
    tilt: FloatArray
    torsion: FloatArray
    reason: IntArray
    leg: IntArray
    jacobian_condition: NDArray[np.float32]
    limits: Any
    rod_diameter: float | None
    elapsed: float = 0.0
    reasons: type[IntEnum] | None = None
    colors: dict[int, str] = field(default_factory=dict)

    @property
    def n_poses(self) -> int:
        """Number of grid poses."""
        return int(self.reason.size)

    def weights(self) -> FloatArray:
        """Haar-measure quadrature weights sin(theta) dphi dtheta dsigma, (1, n_tilt, n_tor),
        broadcastable to the map (every azimuth weighs the same)."""
        return _weights(self.azimuth, self.tilt, self.torsion)[None]

    def stats(self) -> MapStats:
        """The :class:`MapStats` of the whole map (folded in blocks: no map-sized temporary)."""
        st = MapStats(_reasons(self.reasons))
        w = self.weights()
        step = max(1, CHUNK // max(1, self.reason[0].size))
        for a0 in range(0, self.azimuth.size, step):
            sl = slice(a0, a0 + step)
            st.add(self.reason[sl], self.jacobian_condition[sl], w)
        return st

    def reachable_fraction(self, weighted: bool = True) -> float:
        """Reachable share of the box, by SO(3) volume (``weighted``) or by grid count."""
        return self.stats().reachable_fraction(weighted)

    def gci(self) -> float:
        """Global conditioning index: Haar-weighted mean of 1 / cond(J) over the reachable poses."""
        return self.stats().gci()

    def cause_fractions(self) -> dict[str, float]:
        """Share of the box (SO(3) volume) limited by each reason, by label."""
        return self.stats().cause_fractions()

    def torsion_index(self, torsion: float = 0.0) -> int:
        """Index of the grid torsion nearest ``torsion`` [rad]."""
        return int(np.argmin(np.abs(self.torsion - torsion)))

    def digest(self) -> MapDigest:
        """The :class:`MapDigest` of this map (what the summary and the plot use)."""
        j0 = self.torsion_index(0.0)
        lo, hi = _torsion_runs(self.reason, self.torsion, j0)
        return MapDigest(
            self.azimuth,
            self.tilt,
            self.torsion,
            self.stats(),
            self.reason[:, :, j0].copy(),
            self.jacobian_condition[:, :, j0].copy(),
            lo,
            hi,
            self.limits,
            self.rod_diameter,
            self.elapsed,
            self.reasons,
            self.colors,
        )


def _weights(az: FloatArray, th: FloatArray, sg: FloatArray) -> FloatArray:
    """Haar quadrature weights of one azimuth, (n_tilt, n_tor): trapezoidal in tilt and
    torsion; the periodic azimuth is uniform, 2 pi / n_az per sample."""
    wt = _trapezoid_weights(th) * np.sin(th)
    ws = _trapezoid_weights(sg)
    return (2.0 * math.pi / max(az.size, 1)) * wt[:, None] * ws[None, :]


def _trapezoid_weights(x: FloatArray) -> FloatArray:
    if x.size < 2:
        return np.ones(x.size)
    dx = np.diff(x)
    w = np.zeros(x.size)
    w[:-1] += 0.5 * dx
    w[1:] += 0.5 * dx
    return w


def _grid(lo: float, hi: float, step: float, periodic: bool = False) -> FloatArray:
    n = max(1, round((hi - lo) / step))
    return np.linspace(lo, hi, n, endpoint=False) if periodic else np.linspace(lo, hi, n + 1)


def _progress(total: int, enabled: bool, desc: str) -> Any:
    from pm_pin._progress import progress

    # a bar on a terminal, a heartbeat line every few seconds in a log
    return progress(total, desc, "poses", enabled=enabled)


#: Coarsest grid step accepted [deg]: a coarser grid misses whole regions (at 90 deg
#: the tilt axis has two samples and every fraction is 0 or 1).
MAX_RESOLUTION_DEG = 10.0
#: Memory budget of a scan [bytes] unless told otherwise.
DEFAULT_MAX_BYTES = 2 << 30
#: Poses per second assumed for the time estimate (this machine does about 4 M/s).
ESTIMATED_POSES_PER_S = 3.0e6


@dataclass(frozen=True)
class ScanEstimate:
    """What a scan of a grid will cost, before it runs.

    Attributes:
        shape: Grid shape (n_azimuth, n_tilt, n_torsion).
        n_poses: Poses on the grid.
        map_bytes: Memory of a full :class:`WorkspaceMap` [bytes].
        digest_bytes: Memory of a :class:`MapDigest` [bytes].
        block_bytes: Working memory of one block [bytes].
        seconds: Estimated run time [s] (at :data:`ESTIMATED_POSES_PER_S`).
    """

    shape: tuple[int, int, int]
    n_poses: int
    map_bytes: int
    digest_bytes: int
    block_bytes: int
    seconds: float

    def text(self) -> str:
        """One line: poses, memory of the map and of the digest, time."""
        return (
            f"{self.n_poses:,} poses ({self.shape[0]} x {self.shape[1]} x {self.shape[2]}): "
            f"map {self.map_bytes / 2**20:,.0f} MiB, digest {self.digest_bytes / 2**20:,.1f} MiB, "
            f"about {self.seconds:,.0f} s"
        )


def _grids(
    resolution: float,
    azimuth_range: tuple[float, float],
    tilt_range: tuple[float, float],
    torsion_range: tuple[float, float],
) -> tuple[FloatArray, FloatArray, FloatArray]:
    res = validate.number(resolution, "resolution", "rad", 0.0, lo_open=True)
    if res > math.radians(MAX_RESOLUTION_DEG) + 1e-12:
        raise InvalidArgument(
            "resolution",
            f"is {math.degrees(res):g} deg: a grid coarser than {MAX_RESOLUTION_DEG:g} deg "
            "misses whole regions of the workspace (its fractions mean nothing)",
        )
    for name, rng in (
        ("azimuth_range", azimuth_range),
        ("tilt_range", tilt_range),
        ("torsion_range", torsion_range),
    ):
        lo = validate.number(rng[0], f"{name}[0]", "rad")
        hi = validate.number(rng[1], f"{name}[1]", "rad")
        if not hi > lo:
            raise InvalidArgument(name, f"must run from low to high, got ({lo}, {hi}) rad")
    full_turn = abs(azimuth_range[1] - azimuth_range[0] - 2.0 * math.pi) < 1e-12
    return (
        _grid(*azimuth_range, res, periodic=full_turn),
        _grid(*tilt_range, res),
        _grid(*torsion_range, res),
    )


def estimate_scan(
    resolution: float = math.radians(1.0),
    azimuth_range: tuple[float, float] = (0.0, 2.0 * math.pi),
    tilt_range: tuple[float, float] = (0.0, math.pi / 2),
    torsion_range: tuple[float, float] = (-math.pi / 2, math.pi / 2),
) -> ScanEstimate:
    """Poses, memory and time of a workspace scan at ``resolution`` [rad], before running it."""
    az, th, sg = _grids(resolution, azimuth_range, tilt_range, torsion_range)
    n = az.size * th.size * sg.size
    per_az = th.size * sg.size
    block = max(1, CHUNK // per_az) * per_az
    return ScanEstimate(
        (az.size, th.size, sg.size),
        n,
        6 * n,
        az.size * th.size * (1 + 4 + 8 + 8),
        block * 9 * 8 + CHUNK * 8 * 60,  # vec(R) of the block and the checks' rows
        n / ESTIMATED_POSES_PER_S,
    )


def _scan(
    ev: OrientationEvaluator,
    az: FloatArray,
    th: FloatArray,
    sg: FloatArray,
    lean: bool,
    progress: bool,
    on_block: Callable[[int, int, IntArray, IntArray, FloatArray], None],
) -> float:
    """Evaluate the grid a block of azimuths at a time; ``on_block(a0, a1, reason, leg,
    kappa)`` gets each block as (k, n_tilt, n_tor) arrays. Returns the wall time [s].

    The block's vec(R) go to the evaluator's ``codes_columns`` where it has one (no
    rotation check: they are built exactly), else to its ``codes``."""
    n_az, n_th, n_sg = az.size, th.size, sg.size
    per_az = n_th * n_sg
    block = max(1, CHUNK // per_az)
    ct, st = np.cos(th)[:, None], np.sin(th)[:, None]
    X = np.empty((9, block, n_th, n_sg))
    columns = getattr(ev, "codes_columns", None)
    t_start = time.perf_counter()
    with _progress(n_az * per_az, progress, "workspace") as bar:
        for a0 in range(0, n_az, block):
            a1 = min(n_az, a0 + block)
            k = a1 - a0
            phi = az[a0:a1]
            cf, sf = np.cos(phi)[:, None, None], np.sin(phi)[:, None, None]
            psi = sg[None, :] - phi[:, None]
            cp, sp = np.cos(psi)[:, None, :], np.sin(psi)[:, None, :]
            Xk = X[:, :k]
            for e, val in enumerate(_tt_entries(cf, sf, ct, st, cp, sp)):
                Xk[e] = val
            if columns is not None:
                code, lg, kappa = columns(Xk.reshape(9, -1), lean)
            else:
                code, lg, kappa = ev.codes(Xk.reshape(9, -1).T.reshape(-1, 3, 3))
            on_block(
                a0,
                a1,
                code.reshape(k, n_th, n_sg),
                lg.reshape(k, n_th, n_sg),
                kappa.reshape(k, n_th, n_sg),
            )
            bar.update(k * per_az)
    return time.perf_counter() - t_start


def _check_budget(needed: int, max_bytes: int | None, what: str, est: ScanEstimate) -> None:
    budget = DEFAULT_MAX_BYTES if max_bytes is None else max_bytes
    if needed > budget:
        raise InvalidArgument(
            "resolution",
            f"too fine for a {what} within {budget / 2**20:,.0f} MiB: {est.text()}; use a "
            "coarser resolution"
            + (", or workspace_summary, which keeps only a digest" if what == "full map" else "")
            + " (or raise max_bytes)",
        )


def workspace_map(
    mech: Any,
    limits: Any = None,
    resolution: float = math.radians(1.0),
    azimuth_range: tuple[float, float] = (0.0, 2.0 * math.pi),
    tilt_range: tuple[float, float] = (0.0, math.pi / 2),
    torsion_range: tuple[float, float] = (-math.pi / 2, math.pi / 2),
    progress: bool = False,
    all_checks: bool = False,
    max_bytes: int | None = None,
) -> WorkspaceMap:
    """Evaluate every limit on a regular grid of tilt-and-torsion angles.

    Args:
        mech: An :class:`~pm_pin.orientation_workspace.protocol.OrientationEvaluator`
            (``limits`` then ignored), or what builds one with ``limits``
            (:func:`~pm_pin.orientation_workspace.protocol.as_evaluator`: the paper's
            mechanism, whose limits default to
            :class:`~pm_pin.psus.workspace.WorkspaceLimits`).
        limits: The limits to check.
        resolution: Grid step [rad] in all three angles (1 deg: 360 x 91 x 181 poses),
            at most :data:`MAX_RESOLUTION_DEG`.
        azimuth_range: phi range [rad]; a full turn is sampled without repeating 2 pi.
        tilt_range: theta range [rad], ends included.
        torsion_range: sigma range [rad], ends included.
        progress: Report progress on stderr: a tqdm bar on a terminal, else a heartbeat
            line every 10 s (:func:`pm_pin._progress.progress`).
        all_checks: The paper's evaluator: run the clearance and conditioning checks on
            every pose; by default they run only where reach, rails and joints pass,
            which gives the same map faster (other evaluators ignore it).
        max_bytes: Memory budget [bytes] (default :data:`DEFAULT_MAX_BYTES`); a grid
            whose map would not fit is refused with the estimate.
    """
    ev = as_evaluator(mech, limits)
    az, th, sg = _grids(resolution, azimuth_range, tilt_range, torsion_range)
    est = estimate_scan(resolution, azimuth_range, tilt_range, torsion_range)
    _check_budget(est.map_bytes + est.block_bytes, max_bytes, "full map", est)
    shape = (az.size, th.size, sg.size)
    reason = np.empty(shape, dtype=np.int8)
    leg = np.empty(shape, dtype=np.int8)
    kappa = np.empty(shape, dtype=np.float32)

    def store(a0: int, a1: int, code: IntArray, lg: IntArray, kj: FloatArray) -> None:
        reason[a0:a1], leg[a0:a1], kappa[a0:a1] = code, lg, kj

    elapsed = _scan(ev, az, th, sg, not all_checks, progress, store)
    return WorkspaceMap(az, th, sg, reason, leg, kappa, *_checked(ev), elapsed, *_colours(ev))


def map_digest(
    mech: Any,
    limits: Any = None,
    resolution: float = math.radians(1.0),
    azimuth_range: tuple[float, float] = (0.0, 2.0 * math.pi),
    tilt_range: tuple[float, float] = (0.0, math.pi / 2),
    torsion_range: tuple[float, float] = (-math.pi / 2, math.pi / 2),
    progress: bool = False,
    max_bytes: int | None = None,
) -> MapDigest:
    """The :class:`MapDigest` of the grid :func:`workspace_map` would compute, in bounded memory.

    Same arguments as :func:`workspace_map`; the statistics are the same to rounding.
    """
    ev = as_evaluator(mech, limits)
    az, th, sg = _grids(resolution, azimuth_range, tilt_range, torsion_range)
    est = estimate_scan(resolution, azimuth_range, tilt_range, torsion_range)
    _check_budget(est.digest_bytes + est.block_bytes, max_bytes, "digest", est)
    j0 = int(np.argmin(np.abs(sg)))
    w_ts = _weights(az, th, sg)
    stats = MapStats(ev.reasons)
    reason0 = np.empty((az.size, th.size), dtype=np.int8)
    kappa0 = np.empty((az.size, th.size), dtype=np.float32)
    lo = np.empty((az.size, th.size))
    hi = np.empty((az.size, th.size))

    def reduce(a0: int, a1: int, code: IntArray, lg: IntArray, kj: FloatArray) -> None:
        stats.add(code, kj.astype(np.float32), w_ts[None])
        reason0[a0:a1] = code[:, :, j0]
        kappa0[a0:a1] = kj[:, :, j0]
        lo[a0:a1], hi[a0:a1] = _torsion_runs(code, sg, j0)

    elapsed = _scan(ev, az, th, sg, True, progress, reduce)
    return MapDigest(
        az, th, sg, stats, reason0, kappa0, lo, hi, *_checked(ev), elapsed, *_colours(ev)
    )


def _checked(ev: OrientationEvaluator) -> tuple[Any, float | None]:
    """What a map records it checked: the evaluator's limits and rod diameter, if any."""
    return getattr(ev, "limits", None), getattr(ev, "rod_diameter", None)


def _colours(ev: OrientationEvaluator) -> tuple[type[IntEnum], dict[int, str]]:
    return ev.reasons, {int(k): v for k, v in ev.cause_colors.items()}


def _reasons(reasons: type[IntEnum] | None) -> type[IntEnum]:
    if reasons is None:
        raise ValueError("this map has no cause enum (reasons): build it with workspace_map")
    return reasons
