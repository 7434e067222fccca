"""Workspace limits along rays: tilt at a fixed azimuth and torsion, torsion at zero tilt.

A limit along a ray is bracketed by a scan and refined by bisection to ``tol``
[rad] (default 1e-7 rad, 6e-6 deg); its cause is the code (of the evaluator's ``reasons``, see
:mod:`~pm_pin.orientation_workspace.protocol`) of the first unreachable pose.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from enum import IntEnum
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pm_pin.orientation_workspace.protocol import OrientationEvaluator, as_evaluator, cause_label

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int8]


@dataclass(frozen=True)
class RayLimits:
    """Where a family of one-parameter rays first leaves the workspace.

    Ray k is the pose ``pose(k, v)`` for v from ``start`` towards ``stop``; the
    limit is the last reachable value before the first failure, found by a scan
    and refined by bisection.

    Attributes:
        limit: The limit of each ray [rad], ``(n,)``; ``start`` where the start
            pose itself fails, ``stop`` where the whole ray is reachable.
        reason: Cause code just beyond the limit (0 when the ray reaches ``stop``),
            ``(n,)`` int8.
        leg: Leg (or actuator) 1..n of that cause (0: none, e.g. a type II
            singularity), ``(n,)`` int8.
        bracket: Width [rad] of the final bisection bracket, ``(n,)``.
        reasons: The evaluator's cause enum (the paper's
            :class:`~pm_pin.psus.workspace.Reason`, a machine's
            :class:`~pm_pin.machine.workspace.Cause`).
    """

    limit: FloatArray
    reason: IntArray
    leg: IntArray
    bracket: FloatArray
    reasons: type[IntEnum]

    def cause(self, k: int) -> str:
        """The label of ray k's limiting cause; :data:`BOX_EDGE` if it reached ``stop``."""
        return cause_label(self.reasons, int(self.reason[k]))


PoseFn = Callable[[NDArray[np.intp], FloatArray], FloatArray]


def ray_limits(
    evaluator: OrientationEvaluator,
    pose: PoseFn,
    n_rays: int,
    start: float,
    stop: float,
    step: float = math.radians(0.25),
    tol: float = 1e-7,
) -> RayLimits:
    """First failure along ``n_rays`` rays, scanned every ``step`` [rad], bisected to ``tol``.

    Args:
        evaluator: The classifier of orientations.
        pose: ``pose(k, v)`` gives the rotations ``(m, 3, 3)`` of rays ``k`` ``(m,)``
            at parameters ``v`` ``(m,)`` [rad].
        n_rays: Number of rays.
        start, stop: Parameter range [rad]; ``stop < start`` scans downwards.
        step: Scan step [rad] (a failing sliver thinner than this can be missed).
        tol: Bisection tolerance [rad].
    """
    span = stop - start
    n_steps = max(1, math.ceil(abs(span) / step))
    values = start + span * np.linspace(0.0, 1.0, n_steps + 1)
    k = np.repeat(np.arange(n_rays), n_steps + 1)
    v = np.tile(values, n_rays)
    reason, leg, _ = evaluator.codes(pose(k, v))
    reason = reason.reshape(n_rays, n_steps + 1)
    leg = leg.reshape(n_rays, n_steps + 1)
    bad = reason != 0
    any_bad = bad.any(axis=1)
    first = np.where(any_bad, np.argmax(bad, axis=1), n_steps + 1)
    out_limit = np.full(n_rays, float(stop))
    out_reason = np.zeros(n_rays, dtype=np.int8)
    out_leg = np.zeros(n_rays, dtype=np.int8)
    out_bracket = np.zeros(n_rays)
    at_start = first == 0
    out_limit[at_start] = start
    out_reason[at_start] = reason[at_start, 0]
    out_leg[at_start] = leg[at_start, 0]
    todo = np.flatnonzero(any_bad & ~at_start)
    if todo.size:
        lo = values[first[todo] - 1]
        hi = values[first[todo]]
        code_hi = reason[todo, first[todo]]
        leg_hi = leg[todo, first[todo]]
        n_iter = max(0, math.ceil(math.log2(abs(span) / n_steps / tol)))
        for _ in range(n_iter):
            mid = 0.5 * (lo + hi)
            c, lg, _ = evaluator.codes(pose(todo, mid))
            ok = c == 0
            lo = np.where(ok, mid, lo)
            hi = np.where(ok, hi, mid)
            code_hi = np.where(ok, code_hi, c)
            leg_hi = np.where(ok, leg_hi, lg)
        out_limit[todo] = lo
        out_reason[todo] = code_hi
        out_leg[todo] = leg_hi
        out_bracket[todo] = np.abs(hi - lo)
    return RayLimits(out_limit, out_reason, out_leg, out_bracket, evaluator.reasons)


def tilt_limits(
    mech: Any,
    azimuth: ArrayLike,
    torsion: float = 0.0,
    limits: Any = None,
    max_tilt: float = math.pi / 2,
    step: float = math.radians(0.25),
    tol: float = 1e-7,
) -> RayLimits:
    """Largest tilt [rad] reachable from tilt 0 at each azimuth [rad], at a fixed torsion [rad].

    ``mech`` is an :class:`~pm_pin.orientation_workspace.protocol.OrientationEvaluator`
    (then ``limits`` is ignored), or what builds one with ``limits``
    (:func:`~pm_pin.orientation_workspace.protocol.as_evaluator`: the paper's
    :class:`~pm_pin.psus.mechanism.Mechanism`, an engine).
    """
    ev = as_evaluator(mech, limits)
    az = np.atleast_1d(np.asarray(azimuth, dtype=float))

    def pose(k: NDArray[np.intp], v: FloatArray) -> FloatArray:
        return _tilt_torsion_fast(az[k], v, np.full(v.shape, torsion))

    return ray_limits(ev, pose, az.size, 0.0, max_tilt, step, tol)


def torsion_limits(
    mech: Any,
    tilt: float = 0.0,
    azimuth: float = 0.0,
    limits: Any = None,
    max_torsion: float = math.pi,
    step: float = math.radians(0.25),
    tol: float = 1e-7,
) -> tuple[RayLimits, RayLimits]:
    """Torsion range [rad] from torsion 0 at a fixed tilt and azimuth [rad]: (lower, upper) rays.

    At zero tilt the azimuth does not matter (R = Rz(torsion)).
    """
    ev = as_evaluator(mech, limits)

    def pose(k: NDArray[np.intp], v: FloatArray) -> FloatArray:
        return _tilt_torsion_fast(np.full(v.shape, azimuth), np.full(v.shape, tilt), v)

    lower = ray_limits(ev, pose, 1, 0.0, -max_torsion, step, tol)
    upper = ray_limits(ev, pose, 1, 0.0, max_torsion, step, tol)
    return lower, upper


def tilt_cone(
    mech: Any,
    torsion: float = 0.0,
    limits: Any = None,
    n_azimuth: int = 360,
    max_tilt: float = math.pi / 2,
    step: float = math.radians(0.25),
    tol: float = 1e-7,
    azimuth_tol: float = math.radians(1e-4),
) -> tuple[float, float, RayLimits]:
    """The largest tilt reachable in every azimuth at a fixed torsion [rad].

    Scans ``n_azimuth`` azimuths, then refines around each of the smallest local
    minima by repeated sampling (21 azimuths per round) until the azimuth
    bracket is below ``azimuth_tol`` [rad].

    Returns:
        ``(cone, azimuth_of_minimum, limits_there)``: the cone [rad], the azimuth
        [rad] where it is attained, and the :class:`RayLimits` of that one ray.
    """
    ev = as_evaluator(mech, limits)
    az = np.linspace(0.0, 2.0 * math.pi, n_azimuth, endpoint=False)
    lim = tilt_limits(ev, az, torsion, max_tilt=max_tilt, step=step, tol=tol)
    t = lim.limit
    # local minima on the periodic grid, smallest first (ties kept: symmetric minima)
    is_min = (t <= np.roll(t, 1)) & (t <= np.roll(t, -1))
    cand = np.flatnonzero(is_min)
    cand = cand[np.argsort(t[cand], kind="stable")][:6]
    h = 2.0 * math.pi / n_azimuth
    best_t, best_az = math.inf, 0.0
    for j in cand:
        centre, half = float(az[j]), h
        while True:
            samples = centre + np.linspace(-half, half, 21)
            r = tilt_limits(ev, samples, torsion, max_tilt=max_tilt, step=step, tol=tol)
            m = int(np.argmin(r.limit))
            centre = float(samples[m])
            if r.limit[m] < best_t:
                best_t, best_az = float(r.limit[m]), centre
            half = 2.0 * half / 20.0
            if half < azimuth_tol:
                break
    best_az = best_az % (2.0 * math.pi)
    at = tilt_limits(ev, [best_az], torsion, max_tilt=max_tilt, step=step, tol=tol)
    return float(at.limit[0]), best_az, at


def _tilt_torsion_fast(phi: FloatArray, theta: FloatArray, sigma: FloatArray) -> FloatArray:
    """R = Rz(phi) Ry(theta) Rz(sigma - phi), written out, for 1-D arrays; ``(n, 3, 3)``."""
    cf, sf = np.cos(phi), np.sin(phi)
    ct, st = np.cos(theta), np.sin(theta)
    psi = sigma - phi
    cp, sp = np.cos(psi), np.sin(psi)
    out = np.empty((*phi.shape, 9))
    for e, val in enumerate(_tt_entries(cf, sf, ct, st, cp, sp)):
        out[..., e] = val
    return out.reshape(*phi.shape, 3, 3)


def _tt_entries(cf: Any, sf: Any, ct: Any, st: Any, cp: Any, sp: Any) -> list[Any]:
    """The nine entries of Rz(phi) Ry(theta) Rz(psi), row-major (they broadcast)."""
    cfct = cf * ct
    sfct = sf * ct
    return [
        cfct * cp - sf * sp,
        -cfct * sp - sf * cp,
        cf * st,
        sfct * cp + cf * sp,
        -sfct * sp + cf * cp,
        sf * st,
        -st * cp,
        st * sp,
        ct,
    ]
