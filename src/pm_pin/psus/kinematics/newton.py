"""Newton's method on SO(3) for the forward kinematics: the numpy reference, batched.

Solves f_i(R) = (|A_i - C_i|^2 - L_i^2) / (2 L_i) = 0 [m]. With w_i = C_i - O1 and
x_i = R a_i, L_i f_i = k_i - w_i . x_i, k_i = (|a_i|^2 + |w_i|^2 - L_i^2) / 2, whose
derivative along R <- exp([d]x) R is -K d with K's rows w_i x x_i: each step solves
K d = L f (by the adjugate), damps steps over 1 rad and updates R <- exp([d]x) R;
converged when max |f_i| <= tol. A pose that moved is made a rotation again (to
1e-14) before it is returned: the steps' rounding shrinks R's columns by ~1e-17 a
call, which a servo loop feeding poses back would add up.

The compiled kernel's ``pmc_psus_newton`` runs the same iteration on one pose; the
tests hold the two to 1e-12. :meth:`NewtonMixin._newton` runs whichever the backend
says, and gives its result as a :class:`NewtonResult`.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from pm_pin.core.psus import _DET, _DET0, _F2, _K, _LU, _LU0, _RES
from pm_pin.psus.conditioning import cond3
from pm_pin.psus.kinematics.results import BoolArray, FloatArray, _cross_rows

if TYPE_CHECKING:  # pragma: no cover
    from pm_pin.core.psus import PsusKernel
    from pm_pin.psus.geometry import Geometry

Rows = list[list[float]]
Vec3 = tuple[float, float, float]


class NewtonResult:
    """What one Newton solve found: the pose (None on failure) and the modes.

    Attributes:
        R: The pose (rows of plain floats), or None when Newton failed.
        iterations: Newton steps taken.
        residual: The last iterate's max |f_i| [m].
        start: (det K, l_i . u_i > 0 per leg) at the guess, or None.
        end: The same at the solution, or None.
        K: K at the solution (rows w_i x r_i) [m^2], or None.
        lu: l_i . u_i per leg at the solution [m] (``end``'s branches are their signs).
        f2: |K|_F^2 at the solution [m^4].
        same: Whether solution and guess share the sign of det K (or det K was 0 at the
            guess) and the IK branch of every leg (True without a solution).
    """

    __slots__ = ("K", "R", "end", "f2", "iterations", "lu", "residual", "same", "start")

    def __init__(
        self,
        R: Rows | None,
        iterations: int,
        residual: float,
        start: tuple[float, tuple[bool, ...]] | None = None,
        end: tuple[float, tuple[bool, ...]] | None = None,
        K: tuple[Vec3, ...] | None = None,
        lu: Vec3 | None = None,
        f2: float = math.nan,
        same: bool = True,
    ) -> None:
        self.R, self.iterations, self.residual = R, iterations, residual
        self.start, self.end, self.K, self.lu, self.f2, self.same = start, end, K, lu, f2, same

    def kappa_exceeds(self, limit: float) -> float | None:
        """cond(K) at the solution if it exceeds ``limit``, else None.

        A Frobenius bound decides most poses without the eigenvalues:
        cond = sigma_1^2 sigma_2 / |det K| <= |K|_F^3 / |det K|.
        """
        if self.K is None or self.end is None:
            return None
        det, f2 = self.end[0], self.f2
        if f2 * math.sqrt(f2) <= limit * abs(det):
            return None
        kappa = cond3(self.K, det)
        return kappa if kappa > limit else None

    @property
    def mode_change(self) -> str:
        """The difference in words."""
        if self.start is None or self.end is None:
            return ""
        (d0, b0), (d1, b1) = self.start, self.end
        parts = []
        if d0 != 0.0 and (d0 > 0.0) != (d1 > 0.0):
            parts.append(
                f"det K {'+' if d0 > 0 else '-'} at the guess, {'+' if d1 > 0 else '-'} at the "
                "pose found"
            )
        legs = [str(i + 1) for i in range(3) if b0[i] != b1[i]]
        if legs:
            parts.append(f"IK branch of leg {', '.join(legs)} changed")
        return "; ".join(parts)


def rotation_angle(A: Rows, B: Rows) -> float:
    """The angle [rad] of the rotation between rotations A and B, from |A - B|_F =
    2 sqrt(2) sin(angle / 2) (accurate for small angles too, unlike the trace's acos)."""
    d2 = 0.0
    for ra, rb in zip(A, B, strict=True):
        for x, y in zip(ra, rb, strict=True):
            d2 += (x - y) * (x - y)
    return 2.0 * math.asin(min(1.0, math.sqrt(d2) / (2.0 * math.sqrt(2.0))))


class NewtonArrays(NamedTuple):
    """The numpy Newton's results for n poses (component-major: the batch last).

    Attributes:
        R: Poses (3, 3, n) (the last iterate where not ``done``).
        done: Converged, (n,).
        iterations: Steps taken to converge (n,) (max_iter + 1 where not).
        det0, branch0: det K (n,) and l_i . u_i > 0 (3, n) at the guesses.
        det, branch, K, lu: The same (K (3 legs, 3, n), lu (3, n)) at the last iterate.
        residual: max |f_i| at the last iterate [m] (n,).
    """

    R: FloatArray
    done: BoolArray
    iterations: np.ndarray
    det0: FloatArray
    branch0: BoolArray
    det: FloatArray
    branch: BoolArray
    K: FloatArray
    lu: FloatArray
    residual: FloatArray


def newton_arrays(
    geometry: Geometry,
    v: FloatArray,
    G: FloatArray,
    tol: float,
    max_iter: int,
    first: FloatArray | None = None,
) -> NewtonArrays:
    """Newton FK of travels ``v`` (n, 3) [m] from guesses ``G`` (n, 3, 3), vectorised.

    Works on components laid out as rows of length n (structure of arrays), so every
    step is an elementwise operation on long vectors rather than on many small 3x3
    matrices. ``first`` (n, 3) [rad]: a first step to take instead of Newton's (the
    mode at the guess is evaluated all the same, the residual there is not).
    """
    g = geometry
    n = v.shape[0]
    # R as (3, 3, N): R[j, k] is the row of entry (j, k) over the batch
    R = np.ascontiguousarray(G.reshape(n, 3, 3).transpose(1, 2, 0))
    w = v[:, :, None] * g.rail_unit - (g.center - g.B)  # w_i = C_i - O1, (N, 3 legs, 3)
    k = 0.5 * (np.einsum("ij,ij->i", g.a, g.a) + np.einsum("nij,nij->ni", w, w) - g.rod_lengths**2)
    W = np.ascontiguousarray(w.transpose(1, 2, 0))  # (leg, component, N)
    kk = np.ascontiguousarray(k.T)  # (leg, N)
    a, U = g.a, g.rail_unit
    inv_l = (1.0 / g.rod_lengths)[:, None]
    done = np.zeros(n, dtype=bool)
    iterations = np.full(n, max_iter + 1)
    stepped = np.zeros(n, dtype=bool)
    det0 = branch0 = None
    fmax = np.full(n, np.inf)
    for it in range(max_iter + 1):
        # r[i, j] = sum_k R[j, k] a[i, k]
        r = (a @ R.transpose(1, 0, 2).reshape(3, -1)).reshape(3, 3, n)
        gres = kk - np.einsum("ijn,ijn->in", W, r)  # L_i f_i, (leg, N)
        # K[i] = w_i x r_i, (leg, component, N)
        K = _cross_rows(W.transpose(1, 0, 2), r.transpose(1, 0, 2)).transpose(1, 0, 2)
        adj0 = _cross_rows(K[1], K[2])
        adj1 = _cross_rows(K[2], K[0])
        adj2 = _cross_rows(K[0], K[1])
        det = np.einsum("jn,jn->n", K[0], adj0)
        lu = np.einsum("ijn,ij->in", r - W, U)  # l_i . u_i, (leg, N)
        branch = lu > 0.0
        if det0 is None:
            det0, branch0 = det.copy(), branch
        predicted = it == 0 and first is not None
        if not predicted:
            fmax = np.max(np.abs(gres * inv_l), axis=0)
            now = ~done & (fmax <= tol)
            iterations[now] = it
            done |= now
            if np.all(done) or it == max_iter:
                break
        if predicted:
            assert first is not None
            d = np.ascontiguousarray(first.T, dtype=float).copy()
            d[:, ~np.isfinite(det) | (det == 0.0)] = 0.0
        else:
            with np.errstate(divide="ignore", invalid="ignore"):
                d = (-1.0 / det) * (gres[0] * adj0 + gres[1] * adj1 + gres[2] * adj2)
            d[:, done | ~np.isfinite(det)] = 0.0
        th2 = np.einsum("jn,jn->n", d, d)
        big = th2 > 1.0  # damp steps larger than 1 rad
        if np.any(big):
            d[:, big] /= np.sqrt(th2[big])
            th2[big] = 1.0
        th = np.sqrt(th2)
        small = th2 < 1e-16
        safe = np.where(small, 1.0, th)
        sa = np.where(small, 1.0 - th2 / 6.0, np.sin(safe) / safe)
        sb = np.where(small, 0.5 - th2 / 24.0, (1.0 - np.cos(safe)) / (safe * safe))
        dx, dy, dz = d
        E = np.empty((3, 3, n))
        E[0, 0] = 1.0 - sb * (dy * dy + dz * dz)
        E[1, 1] = 1.0 - sb * (dx * dx + dz * dz)
        E[2, 2] = 1.0 - sb * (dx * dx + dy * dy)
        E[0, 1] = sb * dx * dy - sa * dz
        E[1, 0] = sb * dx * dy + sa * dz
        E[0, 2] = sb * dx * dz + sa * dy
        E[2, 0] = sb * dx * dz - sa * dy
        E[1, 2] = sb * dy * dz - sa * dx
        E[2, 1] = sb * dy * dz + sa * dx
        R = np.einsum("jmn,mkn->jkn", E, R)
        stepped |= th2 > 0.0
    assert det0 is not None and branch0 is not None
    _reorthonormalise(R, stepped & done)
    return NewtonArrays(R, done, iterations, det0, branch0, det, branch, K, lu, fmax)


def _reorthonormalise(R: FloatArray, sel: BoolArray) -> None:
    """Make the poses ``sel`` of R (3, 3, n) rotations again, in place: past 1e-14 one
    first-order polar step R (3 I - R^T R) / 2 on the first two columns, then the third
    their cross product."""
    if not sel.any():
        return
    c0, c1 = R[:, 0, sel], R[:, 1, sel]
    e00 = np.einsum("jn,jn->n", c0, c0) - 1.0
    e11 = np.einsum("jn,jn->n", c1, c1) - 1.0
    e01 = np.einsum("jn,jn->n", c0, c1)
    off = (np.abs(e00) > 1e-14) | (np.abs(e11) > 1e-14) | (np.abs(e01) > 1e-14)
    h0, h1, q = np.where(off, 1.0 - 0.5 * e00, 1.0), np.where(off, 1.0 - 0.5 * e11, 1.0), 0.5 * e01
    q = np.where(off, q, 0.0)
    n0, n1 = h0 * c0 - q * c1, h1 * c1 - q * c0
    R[:, 0, sel], R[:, 1, sel] = n0, n1
    R[:, 2, sel] = _cross_rows(n0, n1)


class NewtonMixin:
    """One Newton solve by the backend's code, as a :class:`NewtonResult`."""

    geometry: Geometry
    _kernel: PsusKernel | None
    _smax: list[float]

    def _newton(
        self,
        s: list[float],
        R: Rows,
        tol: float,
        max_iter: int,
        first: Vec3 | None = None,
    ) -> NewtonResult:
        """Newton FK of travels ``s`` [m] from the pose ``R`` (rows); ``R`` of the result
        is None when it fails (the caller explains why). ``first``: a first step [rad]
        to take from the guess instead of Newton's (a continuation's prediction)."""
        kernel = self._kernel
        if kernel is not None:
            code, o = kernel.newton(s, R, first, tol, max_iter)
            ints = o[28:].view(np.int32).tolist()
            if code != 0:
                return NewtonResult(None, ints[0], float(o[_RES]))
            lu0 = o[_LU0 : _LU0 + 3].tolist()
            lu = o[_LU : _LU + 3].tolist()
            Kl = o[_K : _K + 9].tolist()
            return NewtonResult(
                o[:9].reshape(3, 3).tolist(),
                ints[0],
                float(o[_RES]),
                (float(o[_DET0]), (lu0[0] > 0.0, lu0[1] > 0.0, lu0[2] > 0.0)),
                (float(o[_DET]), (lu[0] > 0.0, lu[1] > 0.0, lu[2] > 0.0)),
                (tuple(Kl[0:3]), tuple(Kl[3:6]), tuple(Kl[6:9])),  # type: ignore[arg-type]
                (lu[0], lu[1], lu[2]),
                float(o[_F2]),
                bool(ints[1]),
            )
        smax = self._smax
        if not all(-1e-9 <= x <= m for x, m in zip(s, smax, strict=True)):
            return NewtonResult(None, 0, math.inf)  # also for NaN
        res = newton_arrays(
            self.geometry,
            np.array([s], dtype=float),
            np.array([R], dtype=float),
            tol,
            max_iter,
            None if first is None else np.array([first], dtype=float),
        )
        if not res.done[0]:
            r = float(res.residual[0])
            return NewtonResult(None, max_iter, r if math.isfinite(r) else math.inf)
        det0, det = float(res.det0[0]), float(res.det[0])
        b0 = tuple(bool(x) for x in res.branch0[:, 0])
        b1 = tuple(bool(x) for x in res.branch[:, 0])
        Kr = res.K[:, :, 0].tolist()
        same = b0 == b1 and (det0 == 0.0 or (det0 > 0.0) == (det > 0.0))
        lu = res.lu[:, 0].tolist()
        return NewtonResult(
            res.R[:, :, 0].tolist(),
            int(res.iterations[0]),
            float(res.residual[0]),
            (det0, b0),
            (det, b1),
            (tuple(Kr[0]), tuple(Kr[1]), tuple(Kr[2])),
            (lu[0], lu[1], lu[2]),
            float(np.sum(res.K[:, :, 0] ** 2)),
            same,
        )
