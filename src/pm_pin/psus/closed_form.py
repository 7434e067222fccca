"""Closed-form kinematics: inverse kinematics (paper eq. 4-6), the actuation
Jacobian, singularities, and forward kinematics with every assembly mode.

Notation (all in the world frame, lengths in [m]):

- r_i = R a_i, the platform anchor relative to O1; A_i = O1 + r_i.
- C_i = B_i + s_i u_i, the slider on rail i.
- l_i = A_i - C_i, the rod vector, |l_i| = L.

**Inverse kinematics.** With c_i = O1 - B_i, the foot E_i of the perpendicular
from A_i on the rail is at t_i = u_i . (r_i + c_i) = |B_iE_i| (eq. 5), the
squared distance from A_i to B_i is q_i = |r_i + c_i|^2, and Pythagoras
(eq. 6) gives

    s_i = t_i + b_i sqrt(L^2 - (q_i - t_i^2)),   b_i = -1 (paper) or +1.

Both t_i and q_i are affine in the nine entries of R, so a batch of poses is
one (N, 9) x (9, 6) matrix product followed by a square root.

**Velocities.** Differentiating |l_i|^2 = L^2 with dA_i/dt = omega x r_i gives

    (l_i . u_i) ds_i/dt = (r_i x l_i) . omega,   i.e.   D ds/dt = K omega,

so J = D^-1 K with D = diag(l_i . u_i) and K the matrix of rows (r_i x l_i)^T.
Type I (serial) singularities are D_ii = 0: rod i perpendicular to its rail,
where the two IK branches meet (the workspace boundary). Type II (parallel)
singularities are det K = 0: the platform can turn about the null vector of K
with the sliders locked. We measure them with dimensionless numbers:
``kappa_I,i = L / |l_i . u_i|`` and ``kappa_II = cond(K / (R L))``.

**Forward kinematics.** See :meth:`ClosedFormKinematics.fk_all` for how every
real assembly mode is found and why none is missed.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from enum import IntEnum
from typing import Literal, NoReturn, overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pm_pin import validate
from pm_pin.errors import (
    AssemblyModeChange,
    ConvergenceError,
    InvalidArgument,
    NotAssemblable,
    SingularConfiguration,
    UnreachablePose,
)
from pm_pin.psus.cbatch import (
    IK_CHECK,
    IK_DONE,
    IK_NOT_FINITE,
    IK_UNREACHABLE,
    BatchIKKernel,
    batch_ik_kernel,
)
from pm_pin.psus.conditioning import cond3, cond_from_gram, sigma_extremes
from pm_pin.psus.geometry import Geometry
from pm_pin.rotations import angle_between

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

#: Default threshold on the type I and type II condition numbers.
DEFAULT_MAX_CONDITION = 1e6
#: Forward kinematics: rod-length residual tolerance [m]. Near-singular poses turn a
#: residual into a larger angle error (1e-13 m left up to 2e-11 rad); 1e-15 m keeps
#: the pose within about 1e-13 rad and costs at most one more Newton step.
FK_TOL = 1e-15
#: Largest kappa_II the forward kinematics accepts by default: nearer a type II
#: singularity the slider travels cannot tell the two nearby modes apart.
DEFAULT_FK_MAX_CONDITION = 100.0


class LegStatus(IntEnum):
    """Why a leg can or cannot reach a pose (codes used in batch status arrays)."""

    OK = 0
    ROD_TOO_SHORT = 1  #: the rod cannot meet its rail: distance from A_i to the rail > L
    BEFORE_RAIL_START = 2  #: the slider would sit below B_i (s_i < 0)
    BEYOND_RAIL_END = 3  #: the slider would sit past D_i (s_i > |B_iD_i|)


_REASON = {
    LegStatus.ROD_TOO_SHORT: "rod_too_short",
    LegStatus.BEFORE_RAIL_START: "before_rail_start",
    LegStatus.BEYOND_RAIL_END: "beyond_rail_end",
}


@dataclass(frozen=True)
class IKResult:
    """Everything the closed-form IK knows about a batch of poses.

    Attributes:
        s: Slider travels [m], ``(..., 3)``; NaN where the rod cannot meet its rail.
        status: :class:`LegStatus` codes per leg, ``(..., 3)``.
        distance: Distance from A_i to rail i [m], ``(..., 3)``.
    """

    s: FloatArray
    status: NDArray[np.int8]
    distance: FloatArray

    @property
    def valid(self) -> BoolArray:
        """True where every leg reaches, ``(...)``."""
        return np.all(self.status == LegStatus.OK, axis=-1)


@dataclass(frozen=True)
class SingularityReport:
    """Conditioning of a batch of poses (see the module docstring).

    Attributes:
        type1_condition: kappa_I per leg, L / |l_i . u_i| (1 at best, inf at a
            type I singularity), ``(..., 3)``.
        type2_condition: kappa_II = cond(K / (R L)) (inf at a type II
            singularity), ``(...)``.
        det_sign: Sign of det K: which side of the type II singularity, ``(...)``.
        branch: Per leg, the IK branch the pose lies on: -1 where l_i . u_i > 0
            (the paper's), +1 otherwise, ``(..., 3)``.
    """

    type1_condition: FloatArray
    type2_condition: FloatArray
    det_sign: NDArray[np.int8]
    branch: NDArray[np.int8]

    def singular(self, max_condition: float = DEFAULT_MAX_CONDITION) -> BoolArray:
        """True where either condition number exceeds ``max_condition``, ``(...)``."""
        return (np.max(self.type1_condition, axis=-1) > max_condition) | (
            self.type2_condition > max_condition
        )


@dataclass(frozen=True)
class AssemblyMode:
    """One real assembly mode of the mechanism for given slider travels.

    Attributes:
        R: Platform orientation, (3, 3).
        jacobian_det_sign: Sign of det K (+1 or -1): the side of the type II
            singularity this mode lies on.
        branch: Per leg, the IK branch (-1 the paper's, +1 the other) that
            gives back these slider travels from ``R``.
        type2_condition: kappa_II at this mode (large near a type II singularity).
        residual_m: Largest rod-length error |A_i C_i| - L of the polished pose [m].
        home_mode: True when this is the mechanism's own assembly mode: the IK
            branches of its working mode and the sign of det K it has at home
            (so a trajectory from home that crosses no singularity stays here).
    """

    R: FloatArray
    jacobian_det_sign: int
    branch: tuple[int, int, int]
    type2_condition: float
    residual_m: float
    home_mode: bool


def _as_rotations(R: ArrayLike, check: bool = True, name: str = "R") -> FloatArray:
    """Rotation matrices (..., 3, 3), checked by :func:`pm_pin.validate.rotations`.

    ``check=False`` (for hot loops whose input is known to be clean) keeps only
    the shape check.
    """
    if check:
        return validate.rotations(R, name)
    return validate.real_array(R, name, (3, 3))


def _as_travels(s: ArrayLike, name: str = "s") -> FloatArray:
    return validate.finite_array(s, name, (3,), "m")


def _max_condition(x: float) -> float:
    return validate.number(x, "max_condition", lo=1.0)


#: Poses per chunk of the numpy batch IK (its temporaries, about 2 MB, then stay near a
#: core; the exact rotation check of a chunk the pre-check cannot vouch for, too).
IK_CHUNK = 1 << 13


def _rows_are_rotations(XT: FloatArray, tol: float) -> bool:
    """True if every column of XT (9, m), a row-major R per pose, is surely a rotation.

    A cheap sufficient test of the criterion of :func:`pm_pin.validate.rotations`
    (max |R^T R - I| <= ``tol``, det R > 0): with columns c_0, c_1, c_2, if
    |c_0|^2 - 1, |c_1|^2 - 1, c_0 . c_1 and every entry of c_2 - c_0 x c_1 are
    within tol / 8, every entry of R^T R - I is within 0.7 tol and det R is near
    +1. A False only means "look closer": the caller then runs the exact check.
    """
    c0, c1, c2 = XT[0::3], XT[1::3], XT[2::3]  # columns of R: (3 components, m) each
    eps = tol / 8.0
    for g, target in (
        (np.einsum("km,km->m", c0, c0), 1.0),
        (np.einsum("km,km->m", c1, c1), 1.0),
        (np.einsum("km,km->m", c0, c1), 0.0),
    ):
        g -= target
        if not np.abs(g, out=g).max() <= eps:  # also False for NaN
            return False
    (a0, a1, a2), (b0, b1, b2) = c0, c1
    for k, x in enumerate((a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0)):
        x -= c2[k]
        if not np.abs(x, out=x).max() <= eps:
            return False
    return True


def _run_kernel(
    kernel: BatchIKKernel,
    X: FloatArray,
    start: int,
    stop: int,
    coef: FloatArray,
    cols: NDArray[np.intc],
    check: bool,
    out: FloatArray,
    ok: BoolArray | None,
) -> tuple[int, int]:
    """:meth:`pm_pin.psus.cbatch.BatchIKKernel.run` on X (n, 9), copied a chunk
    (:data:`IK_CHUNK` poses) at a time if it is a strided view."""
    if X.flags.c_contiguous:
        return kernel.run(X, start, stop, coef, cols, check, out, ok)
    for lo in range(start, stop, IK_CHUNK):
        hi = min(stop, lo + IK_CHUNK)
        part = None if ok is None else ok[lo:hi]
        code, p = kernel.run(
            np.ascontiguousarray(X[lo:hi]), 0, hi - lo, coef, cols, check, out[lo:hi], part
        )
        if code != IK_DONE:
            return code, lo + p
    return IK_DONE, stop


_IDENTITY = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
_NDARRAY, _F64 = np.ndarray, np.dtype(np.float64)  # (a native float64 array's dtype is _F64)
#: A solution's data for the next call's start mode: its travels [m], det K [m^6],
#: |K|_F^2 [m^4] and l_i . u_i per leg [m].
_LastMode = tuple[list[float], float, float, tuple[float, float, float]]
#: The last pose the single-pose FK returned (rows of plain floats), its R a_i
#: (x_1, y_1, z_1, x_2, ...) [m] or None, the turn [rad] that led to it from the pose
#: returned before, when that was its guess, or None, and its :data:`_LastMode`: a servo
#: loop's next guess, whose first Newton evaluation then needs neither the rotation
#: check nor the products R a_i, whose first step is that turn again (a linear
#: prediction along the path; one Newton step then meets the tolerance at 1 kHz), and
#: whose mode needs no K where a bound certifies it.
_LastPose = tuple[
    list[list[float]],
    tuple[float, ...] | None,
    tuple[float, float, float] | None,
    _LastMode | None,
]


def _servo_inputs(
    s: ArrayLike, guess: ArrayLike | None, check: bool, last: _LastPose | None
) -> tuple[list[float], list[list[float]], bool] | None:
    """Travels and guess of one pose as plain floats, the guess checked in floats (the
    servo loop's fast path: a few hundred ns instead of numpy's microseconds), and
    whether the guess is the ``last`` pose returned; or None to take the general path
    (other shapes or types, and a guess that fails, whose error the general path then
    words). Travels are not checked here: NaN or off-rail ones fail the Newton's first
    test, and :meth:`ClosedFormKinematics._explain_failure` words that."""
    if type(s) is not _NDARRAY or s.shape != (3,) or s.dtype is not _F64:
        return None
    if guess is None:
        rows = _IDENTITY
    elif type(guess) is _NDARRAY and guess.shape == (3, 3) and guess.dtype is _F64:
        rows = guess.tolist()
    else:
        return None
    sl = s.tolist()
    if last is not None and rows == last[0]:  # the pose this FK returned last, from a
        # checked guess: a rotation to 1e-14 (see _fk_scalar), no check needed
        return sl, rows, True
    if check and guess is not None and not validate.rows_are_rotation(rows):
        return None
    return sl, rows, False


def _one_travel_set(s: object, smax: list[float]) -> list[float] | None:
    """One set of slider travels ``s`` [m] as plain floats when it is a float64 array (3,)
    whose travels are all inside their rails (``smax`` [m], the rail lengths + 1e-9;
    -1e-9 at the start, as :meth:`ClosedFormKinematics.check_travels`); else None (for
    NaN too), and the general check then words the error."""
    if type(s) is not np.ndarray or s.shape != (3,) or s.dtype != np.float64:
        return None
    sl = s.tolist()
    s0, s1, s2 = sl
    if -1e-9 <= s0 <= smax[0] and -1e-9 <= s1 <= smax[1] and -1e-9 <= s2 <= smax[2]:
        return sl
    return None


#: fk_all's 16 sample angles theta_m = 2 pi m / 16 [rad]: (cos, sin) of each
_FK_ALL_SAMPLES = tuple(
    (math.cos(2.0 * math.pi * m / 16), math.sin(2.0 * math.pi * m / 16)) for m in range(16)
)
#: where P(z) = z^4 g(theta) takes its coefficients c_4 .. c_-4 in the 16-point FFT
_FK_ALL_POWERS = np.array([m % 16 for m in range(4, -5, -1)], dtype=np.intp)


def _plain_settings(tol: float, max_iter: int, max_condition: float | None) -> bool:
    """True for the usual, valid settings (they then need no further checking)."""
    return (
        type(tol) is float
        and 0.0 < tol < math.inf
        and type(max_iter) is int
        and max_iter >= 1
        and (
            max_condition is None
            or (type(max_condition) is float and 1.0 <= max_condition < math.inf)
        )
    )


def _cross_rows(a: FloatArray, b: FloatArray) -> FloatArray:
    """Cross product along axis 0 of component-major arrays, (3, ...) x (3, ...)."""
    return np.stack(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


def _first_index(mask: BoolArray) -> tuple[int, ...]:
    idx = np.argwhere(mask)[0]
    return tuple(int(i) for i in idx)


class _NewtonResult:
    """What the scalar Newton FK found: the pose (None on failure) and the modes.

    A plain class with slots, not a frozen dataclass: the servo loop builds one per
    call, and a frozen dataclass's ``__init__`` costs about 1 us of its ~15.

    Attributes:
        R: The pose (rows of plain floats), or None when Newton failed.
        iterations: Newton steps taken.
        residual: The last iterate's max |f_i| [m].
        start: (det K, l_i . u_i > 0 per leg) at the guess, or None.
        end: The same at the solution, or None.
        K: K at the solution (rows w_i x r_i) [m^2], or None.
        x: R a_i at the solution as the iteration computed them, (x_1, y_1, z_1, x_2,
            ...) [m]; None when R was changed after them (made a rotation again).
        turn: The sum of the steps taken [rad] (about the rotation vector from the
            guess to the solution, in the world frame), or None.
        flat: The pose's 9 entries row after row (numpy makes an array of them faster
            than of ``R``'s rows), or None.
        lu: l_i . u_i per leg at the solution [m] (``end``'s branches are their signs).
        f2: |K|_F^2 at the solution [m^4].
        same: Whether solution and guess share the sign of det K (or det K was 0 at the
            guess) and the IK branch of every leg (True without a solution).
        bounded: Whether |K|_F^3 / |det K| <= the ``limit`` asked for (then kappa_II is
            below it: :meth:`kappa_exceeds` returns None without computing it).
    """

    __slots__ = (
        "K",
        "R",
        "bounded",
        "end",
        "f2",
        "flat",
        "iterations",
        "lu",
        "residual",
        "same",
        "start",
        "turn",
        "x",
    )

    def __init__(
        self,
        R: list[list[float]] | None,
        iterations: int,
        residual: float,
        start: tuple[float, tuple[bool, ...]] | None = None,
        end: tuple[float, tuple[bool, ...]] | None = None,
        K: tuple[tuple[float, float, float], ...] | None = None,
        x: tuple[float, ...] | None = None,
        turn: tuple[float, float, float] | None = None,
        lu: tuple[float, float, float] | None = None,
        f2: float = math.nan,
        same: bool = True,
        bounded: bool = False,
        flat: tuple[float, ...] | None = None,
    ) -> None:
        self.R = R
        self.flat = flat
        self.iterations = iterations
        self.residual = residual
        self.start = start
        self.end = end
        self.K = K
        self.x = x
        self.turn = turn
        self.lu = lu
        self.f2 = f2
        self.same = same
        self.bounded = bounded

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


class _Config:
    """A configuration of the machine (a pose with its own travels) as the continuation
    FK needs it, in plain floats.

    Attributes:
        s: The travels [m].
        R: The pose's rows.
        K: K's rows w_i x R a_i [m^2] (w_i = C_i - O1).
        det: det K [m^6].
        adj: The columns of det K * K^-1 (cross products of K's rows) [m^4].
        lu: l_i . u_i per leg [m] (its sign is the leg's IK branch).
        wn: |w_i| per leg [m].
        sig1: The largest singular value of K [m^2], a hair up.
        sig3: The smallest [m^2], a hair down (0 where det K = 0).
    """

    __slots__ = ("K", "R", "adj", "det", "lu", "s", "sig1", "sig3", "wn")

    def __init__(
        self,
        s: list[float],
        R: list[list[float]],
        K: tuple[tuple[float, float, float], ...],
        det: float,
        adj: tuple[tuple[float, float, float], ...],
        lu: tuple[float, float, float],
        wn: tuple[float, float, float],
    ) -> None:
        self.s, self.R, self.K, self.det, self.adj, self.lu, self.wn = s, R, K, det, adj, lu, wn
        sig1, sig3 = sigma_extremes(K, det)
        self.sig1 = sig1 * (1.0 + 1e-9)
        self.sig3 = sig3 * (1.0 - 1e-9)

    def solve(self, v: tuple[float, float, float]) -> tuple[float, float, float]:
        """K^-1 v."""
        (m0, m1, m2), inv = self.adj, 1.0 / self.det
        return (
            inv * (m0[0] * v[0] + m1[0] * v[1] + m2[0] * v[2]),
            inv * (m0[1] * v[0] + m1[1] * v[1] + m2[1] * v[2]),
            inv * (m0[2] * v[0] + m1[2] * v[1] + m2[2] * v[2]),
        )


def _cross3(a: tuple[float, ...], b: tuple[float, ...]) -> tuple[float, float, float]:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _rotation_angle(A: list[list[float]], B: list[list[float]]) -> float:
    """The angle [rad] of the rotation between rotations A and B, from |A - B|_F =
    2 sqrt(2) sin(angle / 2) (accurate for small angles too, unlike the trace's acos)."""
    d2 = 0.0
    for ra, rb in zip(A, B, strict=True):
        for x, y in zip(ra, rb, strict=True):
            d2 += (x - y) * (x - y)
    return 2.0 * math.asin(min(1.0, math.sqrt(d2) / (2.0 * math.sqrt(2.0))))


def _poly_roots(c: NDArray[np.complex128], negligible: float) -> NDArray[np.complex128]:
    """Roots of sum_k c[k] z^(n-k) (highest power first), leading/trailing |c| <= negligible
    dropped (as :func:`numpy.roots`): the eigenvalues of the companion matrix."""
    big = [k for k, x in enumerate(np.abs(c).tolist()) if x > negligible]
    if not big:
        return np.zeros(0, dtype=complex)
    lead, last = big[0], big[-1]
    p = c[lead : last + 1]
    n = len(p) - 1
    n_zero = len(c) - 1 - last  # trailing zero coefficients: roots z = 0
    if n < 1:
        return np.zeros(n_zero, dtype=complex)
    comp = _companion_template(n).copy()
    comp[0, :] = -p[1:] / p[0]
    roots = np.linalg.eigvals(comp)
    return np.concatenate([roots, np.zeros(n_zero, dtype=complex)]) if n_zero else roots


@functools.cache
def _companion_template(n: int) -> NDArray[np.complex128]:
    """The n x n companion matrix's fixed part: ones below the diagonal (read-only)."""
    comp = np.zeros((n, n), dtype=complex)
    comp[np.arange(1, n), np.arange(n - 1)] = 1.0
    comp.setflags(write=False)
    return comp


class ClosedFormKinematics:
    """Closed-form kinematics of one mechanism geometry.

    Args:
        geometry: The anchor points and rails.
        branch: Default IK branch per leg (-1: paper's eq. 6; +1: the other root).
    """

    def __init__(self, geometry: Geometry, branch: tuple[int, int, int] = (-1, -1, -1)) -> None:
        self.geometry = g = geometry
        self.branch = np.asarray(branch, dtype=float)
        #: Rod length of each leg L_i [m], (3,) (all the design's L unless as built).
        self.L = np.asarray(g.rod_lengths, dtype=float)
        self._L_design = float(g.rod_length)
        c = g.center - g.B  # (3, 3): c_i = O1 - B_i
        self._c = c
        # t_i = vec(R) . kron(u_i, a_i) + u_i . c_i
        # q_i = |a_i|^2 + |c_i|^2 + 2 vec(R) . kron(c_i, a_i)
        # disc_i = t_i^2 - q_i + L^2
        M = np.zeros((9, 6))
        for i in range(3):
            M[:, i] = np.kron(g.rail_unit[i], g.a[i])
            M[:, 3 + i] = -2.0 * np.kron(c[i], g.a[i])
        self._Mt = np.ascontiguousarray(M.T)
        # the entries of R that enter t or disc (with the design's anchors in the platform
        # plane, R[:, 2] does not): adding 0 * x changes no finite sum
        self._cols = [int(k) for k in np.flatnonzero(np.any(self._Mt != 0.0, axis=0))] or [0]
        self._colsc = np.array(self._cols, dtype=np.intc)
        self._t0 = np.einsum("ij,ij->i", g.rail_unit, c)
        self._d0 = self.L**2 - np.einsum("ij,ij->i", g.a, g.a) - np.einsum("ij,ij->i", c, c)
        # the compiled batch IK's coefficients (pm_pin.psus.cbatch); the branch is per call
        self._kc = np.concatenate(
            [
                self._Mt.ravel(),
                self._t0,
                self._d0,
                self.branch,
                g.rail_length + 1e-12,
                [-1e-12, validate.ROTATION_TOL / 8.0],
            ]
        )
        self._platform_radius = float(np.mean(np.linalg.norm(g.a, axis=1)))
        # Frame of anchors 1, 2 for rebuilding R from the images of a_1 and a_2, and
        # anchor 3 in it: a_3 = lambda a_1 + mu a_2 + nu a_1 x a_2 (nu = 0 when the
        # anchors are coplanar with O1, as designed; an as-built anchor need not be).
        n = np.cross(g.a[0], g.a[1])
        A3 = np.stack([g.a[0], g.a[1], n], axis=1)
        self._lam, self._mu, self._nu = (float(x) for x in np.linalg.solve(A3, g.a[2]))
        self._Ainv = np.linalg.inv(A3)
        # Plain-float copies for the scalar servo-loop Newton solver.
        self._Bf = g.B.tolist()
        self._uf = g.rail_unit.tolist()
        self._af = g.a.tolist()
        self._Of = g.center.tolist()
        self._Lf = self.L.tolist()
        self._a2f = [float(v @ v) for v in g.a]
        self._a12f = float(g.a[0] @ g.a[1])
        self._Ainvf = self._Ainv.tolist()
        self._smax = [float(x) + 1e-9 for x in g.rail_length]
        # the scalar Newton's constants, unpacked once per call: B_i, u_i, O1, a_i [m] (flat),
        # and |a_i|^2 [m^2], L_i^2 [m^2], 1 / L_i [1/m] per leg
        self._newton_consts = (
            tuple(x for v in self._Bf for x in v),
            tuple(x for v in self._uf for x in v),
            tuple(self._Of),
            tuple(x for v in self._af for x in v),
            (*self._a2f, *(x * x for x in self._Lf), *(1.0 / x for x in self._Lf)),
        )
        #: True when every anchor lies in the platform plane (a_i,z = 0, the design): the
        #: scalar Newton then skips the terms R[:, 2] a_i,z, each an exact zero (adding it
        #: changes a sum only when that sum is -0.0, and then only to +0.0)
        self._planar = all(v[2] == 0.0 for v in self._af)
        #: The last pose the single-pose FK returned, and its R a_i (see :data:`_LastPose`).
        self._last_pose: _LastPose | None = None
        #: max |a_i|^2 [m^2], a hair up: how far K moves with the travels (servo FK)
        self._a_max2 = max(self._a2f) * (1.0 + 1e-9)
        #: |a_i| [m], a hair up, and c_i = O1 - B_i [m] as plain floats (continuation FK)
        self._a_normf = tuple(math.sqrt(x) * (1.0 + 1e-12) for x in self._a2f)
        self._cf = c.tolist()
        #: sqrt(sum_i |a_i|^2 max|w_i|^2) [m^2] over the rails (|w_i| = |C_i - O1| is
        #: largest at a rail end): how fast K turns with the platform, a hair up
        w_end = np.maximum(
            np.linalg.norm(g.B - g.center, axis=1),
            np.linalg.norm(g.B + g.rail_length[:, None] * g.rail_unit - g.center, axis=1),
        )
        self._e1_rail = float(np.sqrt(np.sum(np.asarray(self._a2f) * w_end**2))) * (1.0 + 1e-9)
        s_home = self._ik_batch(np.eye(3), self.branch, True, True, compiled=False)[0]
        det_home = np.linalg.det(self._legs(np.eye(3), s_home)[1])
        #: Sign of det K at the home pose in the working mode (0 if not assemblable).
        self.home_det_sign = int(np.sign(det_home)) if np.isfinite(det_home) else 0

    # ------------------------------------------------------------------ IK
    def _t_disc_rows(self, XT: FloatArray, finite: bool = False) -> tuple[FloatArray, FloatArray]:
        """t [m] and disc [m^2] as (3, m) rows for XT (9, m), a row-major R per column.

        The expressions of the compiled batch IK, in its order: per row, the products
        of the coefficients and the entries of R summed left to right (an explicit sum,
        not a matrix product, whose order BLAS chooses), then t0; disc = (t t + w) + d0.
        Columns of zeros are left out, which changes no sum of finite numbers; so
        ``finite`` (XT is known to be finite) keeps them out for every input, else
        they are kept where XT has a NaN or infinity (it then propagates, as in the C).
        """
        cols = self._cols
        if not finite and len(cols) < 9 and not np.all(np.isfinite(XT)):
            cols = list(range(9))
        Mt = self._Mt
        Y = np.multiply(Mt[:, cols[0], None], XT[cols[0]])  # (6, m): t - t0 and w
        tmp = np.empty_like(Y)
        for k in cols[1:]:
            Y += np.multiply(Mt[:, k, None], XT[k], out=tmp)
        t = Y[:3]
        t += self._t0[:, None]
        disc = t * t
        disc += Y[3:]
        disc += self._d0[:, None]
        return t, disc

    def _ik_rows(
        self,
        X: FloatArray,
        start: int,
        stop: int,
        b: FloatArray,
        check: bool,
        out: FloatArray,
        ok: BoolArray | None,
    ) -> tuple[int, int]:
        """The numpy batch IK of poses ``start`` to ``stop - 1`` of X (n, 9), a row-major
        R per row, into ``out`` (n, 3) [m] and ``ok`` (n,) (None: stop at an invalid pose).

        The contract of :meth:`pm_pin.psus.cbatch.BatchIKKernel.run`, and its results
        bit for bit, a cache-sized chunk (:data:`IK_CHUNK` poses) at a time: with
        ``check`` the rotation pre-check (:func:`_rows_are_rotations`), then the
        finiteness check, t and disc (:meth:`_t_disc_rows`), the square root, the
        branch sign and the rail range. Returns ``(code, pose)`` where the pass stopped:
        the chunk's first pose for a failed pre-check or a NaN, the pose for an
        invalid pose without ``ok``.
        """
        length = self.geometry.rail_length
        tol = validate.ROTATION_TOL
        bcol = b[:, None]
        for lo in range(start, stop, IK_CHUNK):
            hi = min(stop, lo + IK_CHUNK)
            XT = np.ascontiguousarray(X[lo:hi].T)  # (9, m): row 3 j + k is R[j, k]
            if check and not _rows_are_rotations(XT, tol):
                return IK_CHECK, lo
            if not np.isfinite(XT).all():
                return IK_NOT_FINITE, lo
            t, disc = self._t_disc_rows(XT, finite=True)
            short = None if disc.min() >= 0.0 else ~(disc >= 0.0)  # NaN is short too
            if short is not None:
                np.maximum(disc, 0.0, out=disc)
            s = np.sqrt(disc, out=disc)
            s *= bcol
            s += t
            if short is not None:
                bad = short
            elif not (s.min() >= -1e-12 and np.all(s.max(axis=1) <= length + 1e-12)):
                bad = np.zeros(s.shape, dtype=bool)
            else:
                bad = None
            if bad is not None:  # the invalid poses, one by one
                bad |= ~(s >= -1e-12)
                bad |= ~(s <= (length + 1e-12)[:, None])
                pose_bad = bad.any(axis=0)
                if ok is None and pose_bad.any():
                    return IK_UNREACHABLE, lo + int(np.argmax(pose_bad))
                s[:, pose_bad] = np.nan
            if ok is not None:
                ok[lo:hi] = True if bad is None else ~pose_bad
            out[lo:hi] = s.T
        return IK_DONE, stop

    def _ik_batch(
        self, M: FloatArray, b: FloatArray, check: bool, mask: bool, compiled: bool = True
    ) -> tuple[FloatArray, BoolArray | None]:
        """The batch IK of :meth:`ik`: travels (..., 3) [m] and, with ``mask``, validity (...).

        One pass over the poses by the compiled kernel
        (:func:`pm_pin.psus.cbatch.batch_ik_kernel`) where it can be built and
        ``compiled`` is set, else by :meth:`_ik_rows`; the two agree bit for bit. A pose
        the pass stops at is explained here: a rotation pre-check that fails goes to
        the exact check of :func:`pm_pin.validate.rotations` (the pass then goes on if
        the poses are rotations after all); a NaN, or an invalid pose without ``mask``,
        raises the error :meth:`ik` documents.
        """
        batch = M.shape[:-2]
        X = M.reshape(-1, 9)
        n = X.shape[0]
        out = np.empty((n, 3))
        ok = np.empty(n, dtype=bool) if mask else None
        kernel = batch_ik_kernel() if compiled else None
        coef = self._kc.copy()
        coef[60:63] = b

        def run(start: int, stop: int, chk: bool) -> tuple[int, int]:
            if kernel is None:
                return self._ik_rows(X, start, stop, b, chk, out, ok)
            return _run_kernel(kernel, X, start, stop, coef, self._colsc, chk, out, ok)

        pos = 0
        while pos < n:
            code, p = run(pos, n, check)
            if code == IK_CHECK:  # the exact check, on the chunk, then on all for the index
                hi = min(n, p + IK_CHUNK)
                try:
                    validate.rotations(X[p:hi].reshape(-1, 3, 3), "R")
                except InvalidArgument:
                    validate.rotations(M, "R")
                code, p = run(p, hi, False)
                if code == IK_DONE:
                    pos = hi
                    continue
            if code == IK_DONE:
                break
            self._refuse(M, p, b, check)
        s = out.reshape(*batch, 3)
        return s, None if ok is None else ok.reshape(batch)

    def _refuse(self, M: FloatArray, p: int, b: FloatArray, check: bool) -> None:
        """Raise for the batch M whose IK stopped at (flat) pose ``p``: the error of a bad
        rotation or a NaN anywhere first, as :func:`pm_pin.validate.rotations` words it,
        else :class:`UnreachablePose` for pose ``p``."""
        if check:
            validate.rotations(M, "R")  # raises, naming the pose, if one is not a rotation
        if not np.all(np.isfinite(M)):
            raise InvalidArgument("R", "contains NaN or infinity")
        batch = M.shape[:-2]
        pose = tuple(int(i) for i in np.unravel_index(p, batch)) if batch else ()
        res = self.ik_status(M.reshape(-1, 3, 3)[p], b, check=False)
        if np.all(res.valid):  # travels of inf - inf: entries near the float range's end
            raise InvalidArgument("R", f"gives no finite slider travel (pose {pose})")
        self._raise_unreachable(res, b, pose)

    @property
    def batch_backend(self) -> str:
        """``"c"`` when the batch :meth:`ik` runs the compiled kernel, else ``"numpy"``."""
        return "numpy" if batch_ik_kernel() is None else "c"

    def _t_disc(self, R: FloatArray) -> tuple[FloatArray, FloatArray]:
        """t_i = |B_iE_i| [m] and disc_i = L^2 - |A_iE_i|^2 [m^2], each (..., 3)."""
        t, disc = self._t_disc_rows(np.ascontiguousarray(R.reshape(-1, 9).T))
        shape = (*R.shape[:-2], 3)
        return t.T.reshape(shape), disc.T.reshape(shape)

    def _branch(self, branch: int | ArrayLike | None) -> FloatArray:
        if branch is None:
            return self.branch
        try:
            b = np.broadcast_to(validate.finite_array(branch, "branch"), (3,))
        except ValueError:
            raise InvalidArgument(
                "branch", f"must be -1 or +1, or one of them per leg, got {branch!r}"
            ) from None
        if not np.all(np.isin(b, (-1.0, 1.0))):
            raise InvalidArgument("branch", f"must be -1 or +1 per leg, got {branch!r}")
        return b

    def ik_status(
        self,
        R: ArrayLike,
        branch: int | ArrayLike | None = None,
        tol: float = 1e-12,
        check: bool = True,
    ) -> IKResult:
        """Closed-form IK with a status code per leg; never raises on unreachable poses.

        Args:
            R: Platform orientations, ``(..., 3, 3)``.
            branch: IK branch per leg (default: the mechanism's working mode).
            tol: Slack [m] allowed at the rail ends for rounding.
            check: Check that R are rotations (:mod:`pm_pin.validate`); pass
                False only for input known to be clean.
        """
        M = _as_rotations(R, check)
        b = self._branch(branch)
        t, disc = self._t_disc(M)
        reach = disc >= 0.0
        s = t + b * np.sqrt(np.where(reach, disc, np.nan))
        length = self.geometry.rail_length
        status = np.zeros(s.shape, dtype=np.int8)
        status[s < -tol] = LegStatus.BEFORE_RAIL_START
        status[s > length + tol] = LegStatus.BEYOND_RAIL_END
        status[~reach] = LegStatus.ROD_TOO_SHORT
        distance = np.sqrt(np.maximum(self.L**2 - disc, 0.0))
        return IKResult(s=s, status=status, distance=distance)

    @overload
    def ik(
        self,
        R: ArrayLike,
        branch: int | ArrayLike | None = ...,
        on_unreachable: Literal["raise"] = ...,
        check: bool = ...,
    ) -> FloatArray: ...

    @overload
    def ik(
        self,
        R: ArrayLike,
        branch: int | ArrayLike | None = ...,
        *,
        on_unreachable: Literal["mask"],
        check: bool = ...,
    ) -> tuple[FloatArray, BoolArray]: ...

    def ik(
        self,
        R: ArrayLike,
        branch: int | ArrayLike | None = None,
        on_unreachable: Literal["raise", "mask"] = "raise",
        check: bool = True,
    ) -> FloatArray | tuple[FloatArray, BoolArray]:
        """Slider travels s_i = |B_iC_i| [m] for platform orientations R.

        Args:
            R: Rotation matrices, ``(..., 3, 3)``.
            branch: IK branch per leg, -1 (paper's eq. 6, the intersection
                nearer B_i) or +1; default: the mechanism's working mode.
            on_unreachable: ``"raise"`` raises :class:`UnreachablePose` for the
                first pose a leg cannot reach; ``"mask"`` returns ``(s, valid)``
                with ``valid`` of shape ``(...)`` and NaN in every leg of an
                invalid pose.
            check: Check that R are rotations (real, finite, orthonormal to
                :data:`pm_pin.validate.ROTATION_TOL`, det +1); pass False only
                in a hot loop whose input is known to be clean.

        Returns:
            ``s`` of shape ``(..., 3)`` [m] (and the mask in ``"mask"`` mode).

        One pass over the poses, compiled where a C compiler is found
        (:attr:`batch_backend`), else in numpy chunks; the two give the same
        travels, masks and errors, bit for bit, and need no memory beyond the result
        (numpy: about 2 MB of chunk temporaries).
        """
        validate.choice(on_unreachable, "on_unreachable", ("raise", "mask"))
        M = _as_rotations(R, check=False)
        b = self._branch(branch)
        s, ok = self._ik_batch(M, b, check, on_unreachable == "mask")
        return s if ok is None else (s, ok)

    def _raise_unreachable(
        self, res: IKResult, branch: FloatArray, pose: tuple[int, ...] | None = None
    ) -> None:
        """Raise :class:`UnreachablePose` for the first invalid leg of ``res``, naming
        ``pose`` (default: that leg's index in ``res``)."""
        bad = res.status != LegStatus.OK
        index = _first_index(bad)
        leg = index[-1]
        if pose is None:
            pose = index[:-1]
        code = LegStatus(int(res.status[index]))
        n = leg + 1
        length = float(self.geometry.rail_length[leg])
        if code == LegStatus.ROD_TOO_SHORT:
            dist = float(res.distance[index])
            Lleg = float(self.L[leg])
            excess = dist - Lleg
            msg = (
                f"distance from A_{n} to its rail is {dist * 1e3:.3f} mm > "
                f"L = {Lleg * 1e3:.3f} mm (rod too short by {excess * 1e3:.3f} mm)"
            )
        elif code == LegStatus.BEFORE_RAIL_START:
            s = float(res.s[index])
            excess = -s
            msg = (
                f"slider {n} would sit {excess * 1e3:.3f} mm before B_{n} "
                f"(s = {s * 1e3:.3f} mm < 0)"
            )
        else:
            s = float(res.s[index])
            excess = s - length
            msg = (
                f"slider {n} would sit {excess * 1e3:.3f} mm past D_{n} "
                f"(s = {s * 1e3:.3f} mm > rail length {length * 1e3:.3f} mm)"
            )
            if branch[leg] > 0:  # the branch the user picked is the usual cause: say so
                foot = s - math.sqrt(
                    max(float(self.L[leg]) ** 2 - float(res.distance[index]) ** 2, 0.0)
                )
                msg += f" with IK branch +1, the rod-rail intersection farther from B_{n}"
                if foot >= length:
                    msg += (
                        f": it lies beyond the foot of the perpendicular from A_{n}, "
                        f"{foot * 1e3:.3f} mm from B_{n}, which is already past D_{n}, so no rod "
                        f"length puts it on this rail; use branch -1 (the paper's) or a rail of "
                        f"at least {s * 1e3:.3f} mm"
                    )
                else:
                    dist = float(res.distance[index])
                    l_max = math.hypot(dist, length - foot)
                    msg += (
                        f"; a rod of at most {l_max * 1e3:.3f} mm or a rail of at least "
                        f"{s * 1e3:.3f} mm would allow it"
                    )
        raise UnreachablePose(n, _REASON[code], excess, msg, pose)

    # ------------------------------------------------------------ velocities
    def _poses(self, R: ArrayLike, s: ArrayLike | None) -> tuple[FloatArray, FloatArray]:
        """Checked rotations and travels (default: the IK of R), broadcast to one batch shape.

        Travels given with R must close the legs at R (to 1e-6 m): a Jacobian
        of a pose with travels of another pose would be a confident wrong number.
        """
        M = _as_rotations(R)
        if s is None:
            return M, self.ik(M, check=False)
        sv = _as_travels(s)
        batch = validate.broadcast("R", M[..., 0, 0], "s", sv[..., 0])
        M = np.broadcast_to(M, (*batch, 3, 3))
        sv = np.broadcast_to(sv, (*batch, 3))
        err = self._closure_error(M, sv)
        if err.size and float(np.max(err)) > 1e-6:
            k = _first_index(err > 1e-6)
            raise InvalidArgument(
                "s",
                f"does not close the legs at R (leg {k[-1] + 1} rod length off by "
                f"{float(err[k]) * 1e3:.4g} mm): give the travels of these poses, or none",
            )
        return M, sv

    def _det_sign(self, R: FloatArray, s: FloatArray) -> int:
        """Sign of det K at (R, s), rows r_i x l_i (0 when exactly singular)."""
        return int(np.sign(np.linalg.det(self._legs(R, s)[1])))

    def _closure_error(self, R: FloatArray, s: FloatArray) -> FloatArray:
        """| |A_i - C_i| - L | per leg [m], (..., 3)."""
        A = self.geometry.platform_points(R)
        C = self.geometry.slider_points(s)
        return np.abs(np.linalg.norm(A - C, axis=-1) - self.L)

    def _legs(self, R: FloatArray, s: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        g = self.geometry
        r = np.einsum("...jk,ik->...ij", R, g.a)  # (..., 3 legs, 3)
        l = r + self._c - s[..., :, None] * g.rail_unit
        lu = np.einsum("...ij,ij->...i", l, g.rail_unit)
        K = np.cross(r, l)
        return r, K, lu

    def singularity_report(self, R: ArrayLike, s: ArrayLike | None = None) -> SingularityReport:
        """Type I and type II condition numbers of poses R (with travels s, default IK)."""
        M, sv = self._poses(R, s)
        _, K, lu = self._legs(M, sv)
        kappa1, kappa2 = self._conditioning(K, lu)
        det = np.linalg.det(K)
        return SingularityReport(
            type1_condition=kappa1,
            type2_condition=kappa2,
            det_sign=np.where(det >= 0.0, 1, -1).astype(np.int8),
            branch=np.where(lu > 0.0, -1, 1).astype(np.int8),
        )

    def _conditioning(self, K: FloatArray, lu: FloatArray) -> tuple[FloatArray, FloatArray]:
        """kappa_I per leg, (..., 3), and kappa_II, (...): see the module docstring."""
        kappa1 = self.L / np.maximum(np.abs(lu), 1e-300)
        sig = np.linalg.svd(K / (self._platform_radius * self._L_design), compute_uv=False)
        kappa2 = sig[..., 0] / np.maximum(sig[..., -1], 1e-300)
        return kappa1, kappa2

    def _check_singular(self, K: FloatArray, lu: FloatArray, max_condition: float) -> BoolArray:
        kappa1, kappa2 = self._conditioning(K, lu)
        return (np.max(kappa1, axis=-1) > max_condition) | (kappa2 > max_condition)

    def raise_if_singular(
        self, R: ArrayLike, s: ArrayLike | None = None, max_condition: float = DEFAULT_MAX_CONDITION
    ) -> None:
        """Raise :class:`SingularConfiguration` for the first pose too near a singularity."""
        max_condition = _max_condition(max_condition)
        M, sv = self._poses(R, s)
        rep = self.singularity_report(M, sv)
        k1 = rep.type1_condition
        bad1 = k1 > max_condition
        if np.any(bad1):
            index = _first_index(bad1)
            raise SingularConfiguration(
                "type I", index[-1] + 1, float(k1[index]), max_condition, index=index[:-1]
            )
        bad2 = rep.type2_condition > max_condition
        if np.any(bad2):
            index = _first_index(bad2)
            _, K, _ = self._legs(M[index], sv[index])
            _, _, vt = np.linalg.svd(K)
            axis = vt[-1] / np.linalg.norm(vt[-1])
            leg = int(np.argmin(np.linalg.norm(K, axis=1))) + 1
            raise SingularConfiguration(
                "type II",
                leg,
                float(rep.type2_condition[index]),
                max_condition,
                axis=(float(axis[0]), float(axis[1]), float(axis[2])),
                index=index,
            )

    @overload
    def jacobian(
        self,
        R: ArrayLike,
        s: ArrayLike | None = ...,
        max_condition: float = ...,
        on_singular: Literal["raise"] = ...,
    ) -> FloatArray: ...

    @overload
    def jacobian(
        self,
        R: ArrayLike,
        s: ArrayLike | None = ...,
        max_condition: float = ...,
        *,
        on_singular: Literal["flag"],
    ) -> tuple[FloatArray, BoolArray]: ...

    def jacobian(
        self,
        R: ArrayLike,
        s: ArrayLike | None = None,
        max_condition: float = DEFAULT_MAX_CONDITION,
        on_singular: Literal["raise", "flag"] = "raise",
    ) -> FloatArray | tuple[FloatArray, BoolArray]:
        """Actuation Jacobian J [m/rad], ds/dt = J omega, omega in the world frame.

        J = D^-1 K (module docstring). Args:
            R: Orientations ``(..., 3, 3)``.
            s: Slider travels [m] ``(..., 3)``; default: the IK of R.
            max_condition: Threshold on kappa_I and kappa_II.
            on_singular: ``"raise"`` raises :class:`SingularConfiguration`;
                ``"flag"`` returns ``(J, singular)``, ``singular`` of shape
                ``(...)``, with J set to NaN where singular.
        """
        validate.choice(on_singular, "on_singular", ("raise", "flag"))
        max_condition = _max_condition(max_condition)
        M, sv = self._poses(R, s)
        _, K, lu = self._legs(M, sv)
        singular = self._check_singular(K, lu, max_condition)
        if np.any(singular) and on_singular == "raise":
            self.raise_if_singular(M, sv, max_condition)
        with np.errstate(divide="ignore", invalid="ignore"):
            J = K / lu[..., :, None]
        if on_singular == "flag":
            return np.where(singular[..., None, None], np.nan, J), singular
        return J

    def jacobian_inverse(
        self, R: ArrayLike, s: ArrayLike | None = None, max_condition: float = DEFAULT_MAX_CONDITION
    ) -> FloatArray:
        """Inverse actuation Jacobian [rad/m]: omega = J^-1 ds/dt (= K^-1 D)."""
        max_condition = _max_condition(max_condition)
        M, sv = self._poses(R, s)
        _, K, lu = self._legs(M, sv)
        if np.any(self._check_singular(K, lu, max_condition)):
            self.raise_if_singular(M, sv, max_condition)
        return np.linalg.solve(K, np.eye(3) * lu[..., None, :])

    # --------------------------------------------------------------- FK
    def check_travels(self, s: ArrayLike, tol: float = 1e-9) -> FloatArray:
        """Validate slider travels [m]: finite, shape (..., 3), each inside its rail."""
        v = _as_travels(s)
        length = self.geometry.rail_length
        bad = (v < -tol) | (v > length + tol)
        if np.any(bad):
            index = _first_index(bad)
            i = index[-1]
            raise NotAssemblable(
                i + 1,
                "slider_outside_rail",
                f"slider {i + 1} travel {float(v[index]) * 1e3:.3f} mm is outside its rail "
                f"[0, {float(length[i]) * 1e3:.3f}] mm",
            )
        return v

    def _circles(self, s: FloatArray) -> tuple[FloatArray, FloatArray]:
        """For each leg: w_i = C_i - O1 and k_i with the closure w_i . (R a_i) = k_i."""
        g = self.geometry
        w = g.slider_points(s) - g.center
        ww = np.einsum("...ij,...ij->...i", w, w)
        k = 0.5 * (np.einsum("ij,ij->i", g.a, g.a) + ww - self.L**2)
        return w, k

    def _check_assemblable_legs(self, s: FloatArray) -> None:
        """Each leg alone must be closable: | |a_i| - L | <= |C_i - O1| <= |a_i| + L."""
        g = self.geometry
        w, _ = self._circles(s)
        dist = np.linalg.norm(w, axis=-1)
        ra = np.linalg.norm(g.a, axis=1)
        too_far = dist > ra + self.L + 1e-12
        too_near = dist < np.abs(ra - self.L) - 1e-12
        bad = too_far | too_near
        if np.any(bad):
            index = _first_index(bad)
            i = index[-1]
            what = "farther than" if too_far[index] else "nearer than"
            bound = ra[i] + self.L[i] if too_far[index] else abs(ra[i] - self.L[i])
            raise NotAssemblable(
                i + 1,
                "rod_cannot_reach_platform",
                f"leg {i + 1} cannot close: slider {i + 1} is {float(dist[index]) * 1e3:.3f} mm "
                f"from O1, {what} the {bound * 1e3:.3f} mm a rod of L = {self.L[i] * 1e3:.3f} mm "
                "allows",
            )

    def fk(
        self,
        s: ArrayLike,
        guess: ArrayLike | None = None,
        tol: float = FK_TOL,
        max_iter: int = 30,
        keep_mode: bool = True,
        check: bool = True,
        max_condition: float | None = DEFAULT_FK_MAX_CONDITION,
    ) -> FloatArray:
        """Forward kinematics by Newton's method on SO(3), from ``guess`` (default I).

        Solves f_i(R) = (|A_i - C_i|^2 - L^2) / (2 L) = 0 [m], linearised
        f(exp([d]x) R) ~ f + K d / L, updating R <- exp([d]x) R. For a single
        pose this runs in plain Python floats (no numpy overhead); for a batch
        ``(..., 3)`` it is vectorised.

        **Contract.** With ``keep_mode`` (the default) the pose returned is the one
        reached by continuation from the guess: from the guess with its own travels
        (per leg the IK root on the side of ``s``) along the straight travel path to
        ``s``, det K's sign and every leg's IK branch kept all along (each step
        certified, :meth:`_certified`). Where the path meets kappa_II = cond(K) above
        ``max_condition`` (near a type II singularity two modes are close together
        and a guess a fraction of a degree off can lie on the other one's side), it
        is refused (:class:`AssemblyModeChange`, ``reason="near_type2"``; without a
        limit ``"type2_crossing"``), as are a guess with no travels of its own
        (``"guess_unreachable"``) and a leg meeting a type I singularity on the way
        (``"other_mode"``). Where the bound proves plain Newton from the guess lands
        on the path's end (a servo loop's guess), that one solve is the answer.
        ``keep_mode=False`` returns whatever pose plain Newton reaches (with the
        kappa_II check at it); ``max_condition=None`` turns the check off.

        Args:
            s: Slider travels [m], ``(3,)`` or ``(..., 3)``.
            guess: Starting orientation(s), ``(3, 3)`` or ``(..., 3, 3)``: rotations.
            tol: Convergence threshold on max |f_i| [m] (rod-length error).
            max_iter: Iteration cap.
            keep_mode: Refuse a solution in another assembly mode than the guess's.
            check: Check the guess is a rotation (:mod:`pm_pin.validate`);
                pass False only for a guess known to be clean.
            max_condition: Largest kappa_II accepted at the solution, or None.

        Raises:
            NotAssemblable: a slider outside its rail, a leg that cannot close,
                or travels for which the three legs cannot close together.
            ConvergenceError: Newton did not meet ``tol`` from this guess
                although assembly modes exist (the residual is the last
                iterate's, in mm).
            AssemblyModeChange: with ``keep_mode``, the continuation from the guess
                is refused (see the contract).
        """
        last = self._last_pose
        fast = _servo_inputs(s, guess, check, last)  # plain floats, for one pose
        x: tuple[float, ...] | None = None
        first: tuple[float, float, float] | None = None
        mode: _LastMode | None = None
        if fast is not None and (
            (
                tol is FK_TOL
                and type(max_iter) is int
                and max_iter == 30
                and max_condition is DEFAULT_FK_MAX_CONDITION
            )
            or _plain_settings(tol, max_iter, max_condition)  # (the defaults need no check)
        ):
            sl, Gl, known = fast
            if known:  # a servo loop: start from the guess turned as the last call turned
                assert last is not None
                x, first, mode = last[1], last[2], last[3]
        else:
            known = False
            v = _as_travels(s)
            tol = validate.positive(tol, "tol", "m")
            max_iter = validate.integer(max_iter, "max_iter", lo=1)
            if max_condition is not None:
                max_condition = _max_condition(max_condition)
            if v.shape != (3,) or (guess is not None and np.shape(guess) != (3, 3)):
                return self._fk_batch(v, guess, tol, max_iter, keep_mode, check, max_condition)
            G = np.eye(3) if guess is None else _as_rotations(guess, check, "guess")
            sl, Gl = v.tolist(), G.tolist()
        out = self._fk_scalar(sl, Gl, tol, max_iter, x, first, mode, max_condition)
        R = out.R
        same = R is not None and out.same
        if first is not None and not same:  # the prediction misled: a plain start
            out = self._fk_scalar(sl, Gl, tol, max_iter, x, None, None, max_condition)
            R = out.R
            same = R is not None and out.same
        plain = out
        if keep_mode and not (
            known
            and R is not None
            and mode is not None
            and self._certify_servo(mode, sl, _rotation_angle(Gl, R), max_condition)
        ):
            # the pose continuation reaches from the guess's own configuration (the
            # plain Newton pose where a bound proves it the same); raises where it stops
            out = self._track(sl, self._own_config(sl, Gl), tol, max_iter, max_condition, out)
            R = out.R
        if R is not None and (
            keep_mode
            or max_condition is None
            or out.bounded
            or out.kappa_exceeds(max_condition) is None
        ):
            if known or check or guess is None:  # a pose from a checked guess
                # a path's step only from the last pose, and by plain Newton
                turn = out.turn if known and out is plain else None
                if turn is not None:
                    t0, t1, t2 = turn
                    if t0 * t0 + t1 * t1 + t2 * t2 > 1e-2:
                        turn = None  # more than 0.1 rad: a jump, not a servo period's turn
                end, lu = out.end, out.lu
                mode = (
                    None if out.x is None or end is None or lu is None else (sl, end[0], out.f2, lu)
                )
                self._last_pose = (R, out.x, turn, mode)
            pose = np.array(out.flat)
            pose.shape = (3, 3)
            return pose
        self._refuse_fk(sl, Gl, out, tol, max_iter, keep_mode, max_condition)

    def _refuse_fk(
        self,
        sl: list[float],
        Gl: list[list[float]],
        out: _NewtonResult,
        tol: float,
        max_iter: int,
        keep_mode: bool,
        max_condition: float | None,
    ) -> NoReturn:
        """Raise the error of a single-pose FK whose Newton result ``out`` is refused."""
        if out.R is None:
            self._explain_failure(np.array(sl), out, tol, max_iter)
        if keep_mode and not out.same:
            raise AssemblyModeChange(
                None,
                float(angle_between(np.array(Gl), np.array(out.R))),
                math.nan,
                "other_mode",
                out.mode_change,
            )
        kappa = None if max_condition is None else out.kappa_exceeds(max_condition)
        raise AssemblyModeChange(
            None,
            float(angle_between(np.array(Gl), np.array(out.R))),
            math.nan,
            "near_type2",
            f"kappa_II = {kappa:.3g} > max_condition = {max_condition:g}",
        )

    def _explain_failure(self, v: FloatArray, out: _NewtonResult, tol: float, it: int) -> NoReturn:
        """Raise the error that says why Newton failed: bad travels, no mode, or the guess."""
        self.check_travels(v)
        self._check_assemblable_legs(v)
        if not self.fk_all(v):  # raises NotAssemblable when no mode exists
            raise AssertionError("unreachable")  # pragma: no cover
        raise ConvergenceError(
            "forward kinematics (Newton) from this guess, although assembly modes exist "
            "(|f| in mm; pass a nearer guess or use fk_all)",
            out.iterations,
            out.residual * 1e3,
            tol * 1e3,
        )

    def _residual(self, R: FloatArray, s: FloatArray) -> float:
        return float(np.max(self._closure_error(R, s)))

    # ------------------------------------------------- FK by continuation from the guess
    def _config(self, s: list[float], R: list[list[float]]) -> _Config:
        """The :class:`_Config` of pose ``R`` (rows) with travels ``s`` [m] (closing or not)."""
        xs, ws, K, lu, wn = [], [], [], [], []
        for (ax, ay, az), (ux, uy, uz), (cx, cy, cz), si in zip(
            self._af, self._uf, self._cf, s, strict=True
        ):
            x = tuple(r[0] * ax + r[1] * ay + r[2] * az for r in R)
            w = (si * ux - cx, si * uy - cy, si * uz - cz)  # C_i - O1
            xs.append(x)
            ws.append(w)
            K.append(_cross3(w, x))
            lu.append((x[0] - w[0]) * ux + (x[1] - w[1]) * uy + (x[2] - w[2]) * uz)
            wn.append(math.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]))
        Kt = (K[0], K[1], K[2])
        adj = (_cross3(K[1], K[2]), _cross3(K[2], K[0]), _cross3(K[0], K[1]))
        det = K[0][0] * adj[0][0] + K[0][1] * adj[0][1] + K[0][2] * adj[0][2]
        return _Config(s, R, Kt, det, adj, (lu[0], lu[1], lu[2]), (wn[0], wn[1], wn[2]))

    def _refuse_travels(self, s: list[float]) -> None:
        """Raise :class:`NotAssemblable` if travels ``s`` [m] have no assembly mode: a
        slider off its rail, a leg that cannot close, or no common pose."""
        v = np.array(s)
        self.check_travels(v)
        self._check_assemblable_legs(v)
        self.fk_all(v)

    def _own_config(self, s: list[float], G: list[list[float]]) -> _Config:
        """The guess ``G`` with its own travels: per leg the IK root of G on the side of the
        target travel ``s_i`` [m] (so the IK branch is the one G has with ``s``).

        Raises:
            AssemblyModeChange: ``reason="guess_unreachable"``: a rod cannot meet its rail
                at G, or that root lies off the rail.
        """
        s0 = []
        for i, ((ax, ay, az), (ux, uy, uz), (cx, cy, cz), Li, si) in enumerate(
            zip(self._af, self._uf, self._cf, self._Lf, s, strict=True)
        ):
            p = [r[0] * ax + r[1] * ay + r[2] * az for r in G]
            p = [p[0] + cx, p[1] + cy, p[2] + cz]  # A_i - B_i
            ti = ux * p[0] + uy * p[1] + uz * p[2]
            disc = Li * Li - (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]) + ti * ti
            if not disc >= 0.0:
                self._refuse_travels(s)
                raise AssemblyModeChange(
                    None,
                    math.nan,
                    math.nan,
                    "guess_unreachable",
                    f"rod {i + 1} cannot meet its rail at the guess, short by "
                    f"{(math.sqrt(Li * Li - disc) - Li) * 1e3:.3f} mm",
                )
            root = ti + math.sqrt(disc) if si > ti else ti - math.sqrt(disc)
            if not -1e-9 <= root <= self._smax[i]:
                self._refuse_travels(s)
                raise AssemblyModeChange(
                    None,
                    math.nan,
                    math.nan,
                    "guess_unreachable",
                    f"slider {i + 1} of the guess would sit at {root * 1e3:.3f} mm, off its "
                    f"rail [0, {(self._smax[i] - 1e-9) * 1e3:.3f}] mm",
                )
            s0.append(root)
        return self._config(s0, G)

    def _e1(self, c: _Config) -> float:
        """sqrt(sum_i |a_i|^2 |w_i|^2) at c [m^2], a hair up: how fast K turns with R."""
        a0, a1, a2 = self._a_normf
        w0, w1, w2 = c.wn
        return math.sqrt((a0 * w0) ** 2 + (a1 * w1) ** 2 + (a2 * w2) ** 2) * (1.0 + 1e-9)

    def _config_at(self, s: list[float], out: _NewtonResult) -> _Config:
        """The :class:`_Config` of a Newton solution ``out`` at travels ``s`` [m], from
        the K, det K and l_i . u_i it computed there."""
        if out.K is None or out.end is None or out.lu is None or out.R is None:
            return self._config(s, out.R)  # type: ignore[arg-type]
        K = out.K
        wn = []
        for (ux, uy, uz), (cx, cy, cz), si in zip(self._uf, self._cf, s, strict=True):
            wx, wy, wz = si * ux - cx, si * uy - cy, si * uz - cz
            wn.append(math.sqrt(wx * wx + wy * wy + wz * wz))
        adj = (_cross3(K[1], K[2]), _cross3(K[2], K[0]), _cross3(K[0], K[1]))
        return _Config(s, out.R, K, out.end[0], adj, out.lu, (wn[0], wn[1], wn[2]))

    def _certify(self, c: _Config, s: list[float], theta: float, limit: float | None) -> str | None:
        """Whether the pose ``theta`` [rad] from ``c.R`` that closes the legs at travels
        ``s`` [m] is provably the one continuation reaches from the configuration ``c``
        along the straight travel path, its det K sign and IK branches kept and kappa_II
        <= ``limit`` all along: None if so, else the bound that failed (``"unique"``,
        ``"branch"``, ``"kappa"``). See :meth:`_certified`; here with c's own K^-1."""
        d = (s[0] - c.s[0], s[1] - c.s[1], s[2] - c.s[2])
        if not c.sig3 > 0.0:
            return "unique"
        e1 = self._e1(c)
        l0, l1, l2 = c.lu
        v1 = c.solve((l0 * d[0], l1 * d[1], l2 * d[2]))
        v2 = c.solve((0.5 * d[0] * d[0], 0.5 * d[1] * d[1], 0.5 * d[2] * d[2]))
        eta = math.sqrt(v1[0] ** 2 + v1[1] ** 2 + v1[2] ** 2) + math.sqrt(
            v2[0] ** 2 + v2[1] ** 2 + v2[2] ** 2
        )
        return self._certified(d, c.lu, c.sig1, c.sig3, e1, eta, theta, limit)

    def _certified(
        self,
        d: tuple[float, float, float],
        lu: tuple[float, float, float],
        sig1: float,
        sig3: float,
        e1: float,
        eta: float,
        theta: float,
        limit: float | None,
    ) -> str | None:
        """The continuation certificate: from a configuration (R_0, s_0) whose K has
        singular values <= ``sig1`` and >= ``sig3`` [m^2] and l_i . u_i = ``lu`` [m], to
        travels s_0 + ``d`` [m], for a pose ``theta`` [rad] from R_0 that closes the legs
        there; ``e1`` >= sqrt(sum_i |a_i|^2 |w_i|^2) [m^2] and ``eta`` >= |K^-1 (lu d)| +
        |K^-1 d^2 / 2| [rad]. None when certified, else the bound that failed.

        In the chart R = exp([v]x) R_0, let Phi(lam, v) be the closures g_i = (|l_i|^2 -
        L_i^2) / 2 at travels s_0 + lam d. Its derivative is K(R, s(lam)) J_l(v) (J_l the
        left Jacobian of SO(3), |J_l - I| <= |v| / 2), and K's row i moves by at most
        |a_i| (|d_i| + |w_i| |v|); so on the ball |v| <= rho, |I - K_0^-1 DPhi| <= q =
        (e0 + e1 rho) / sig3 + rho / 2 (e0 = sqrt(sum_i |a_i|^2 d_i^2)), and
        |K_0^-1 Phi(lam, 0)| <= eta (Phi(lam, 0)_i = -lam d_i lu_i + lam^2 d_i^2 / 2). If
        q < 1 and eta <= (1 - q) rho, v -> v - K_0^-1 Phi maps the ball into itself and
        contracts for every lam in [0, 1]: one zero per lam, moving continuously from
        v = 0 (the continuation), DPhi regular on the way (det K keeps its sign), and the
        pose found is it when theta <= rho. The zero stays within r = eta / (1 - q) of
        R_0, so l_i . u_i moves by at most |a_i| r + |d_i| (no branch changes while that
        is below |lu_i|) and kappa_II stays below (sig1 + E) / (sig3 - E), E = e0 + e1 r.
        """
        d0, d1, d2 = d
        a0, a1, a2 = self._a_normf
        e0 = math.sqrt((a0 * d0) ** 2 + (a1 * d1) ** 2 + (a2 * d2) ** 2) * (1.0 + 1e-9)
        if not sig3 > 0.0:
            return "unique"
        q0, q1 = e0 / sig3, e1 / sig3 + 0.5
        if not q0 < 1.0:
            return "unique"
        eta = eta * (1.0 + 1e-9) + 1e-15
        rho = max(theta, (1.0 - q0) / (2.0 * q1))
        room = 1.0 - q0 - q1 * rho
        if not (rho <= 1.0 and eta <= room * rho):
            return "unique"
        r = max(eta / room, theta)
        l0, l1, l2 = lu
        if not (
            a0 * r + abs(d0) < abs(l0) and a1 * r + abs(d1) < abs(l1) and a2 * r + abs(d2) < abs(l2)
        ):
            return "branch"
        if limit is not None:
            e = e0 + e1 * r
            if not (sig3 > e and sig1 + e <= limit * (sig3 - e)):
                return "kappa"
        return None

    def _certify_servo(
        self, record: _LastMode, s: list[float], theta: float, limit: float | None
    ) -> bool:
        """:meth:`_certified` from the last solution's record alone (a servo loop's guess
        is that solution, with its own travels): sigma_3 >= 2 |det K| / |K|_F^2, sigma_1
        <= |K|_F, |w_i| at most its rail end's, eta from sigma_3."""
        (p0, p1, p2), det, f2, lu = record
        d = (s[0] - p0, s[1] - p1, s[2] - p2)
        sig3 = 2.0 * abs(det) / f2 * (1.0 - 1e-9)
        if not sig3 > 0.0:
            return False
        l0, l1, l2 = lu
        eta = (
            math.sqrt((l0 * d[0]) ** 2 + (l1 * d[1]) ** 2 + (l2 * d[2]) ** 2)
            + 0.5 * math.sqrt(d[0] ** 4 + d[1] ** 4 + d[2] ** 4)
        ) / sig3
        sig1 = math.sqrt(f2) * (1.0 + 1e-9)
        return self._certified(d, lu, sig1, sig3, self._e1_rail, eta, theta, limit) is None

    def _track(
        self,
        s: list[float],
        c0: _Config,
        tol: float,
        max_iter: int,
        limit: float | None,
        plain: _NewtonResult | None = None,
    ) -> _NewtonResult:
        """Follow the straight travel path from the configuration ``c0`` to the travels
        ``s`` [m]: predictor-corrector, each step's end certified by :meth:`_certify` (so
        it is the continuation of the step's start, in its mode, kappa_II <= ``limit``),
        the step halved where that fails and doubled after a success. ``plain``: the
        plain Newton result from c0.R at ``s``, tried first as the whole path's end.

        Raises:
            AssemblyModeChange: the path meets kappa_II > ``limit`` (``"near_type2"``), a
                type II singularity (``"type2_crossing"``, without a limit) or a type I
                one, where a leg's IK branch would change (``"other_mode"``).
            ConvergenceError: the corrector fails on steps that the bounds allow.
        """
        if plain is not None and plain.R is not None:
            theta = _rotation_angle(c0.R, plain.R)
            if self._certify(c0, s, theta, limit) is None:
                return plain
        s0 = c0.s
        D = (s[0] - s0[0], s[1] - s0[1], s[2] - s0[2])
        c, lam = c0, 0.0
        h, cause, out = 1.0, "unique", plain
        for _ in range(5000):
            # the longest step (a fraction h of the path) the certificate allows from c
            # for the pose its tangent predicts, with 20 % to spare for the corrector
            left = 1.0 - lam
            v1 = c.solve((c.lu[0] * D[0], c.lu[1] * D[1], c.lu[2] * D[2]))
            v2 = c.solve((0.5 * D[0] * D[0], 0.5 * D[1] * D[1], 0.5 * D[2] * D[2]))
            n1 = math.sqrt(v1[0] ** 2 + v1[1] ** 2 + v1[2] ** 2)
            n2 = math.sqrt(v2[0] ** 2 + v2[1] ** 2 + v2[2] ** 2)
            h, e1 = min(left, 2.0 * h), self._e1(c)
            while True:
                d = (h * D[0], h * D[1], h * D[2])
                eta = 1.2 * h * (n1 + h * n2)
                why = self._certified(d, c.lu, c.sig1, c.sig3, e1, eta, 0.0, limit)
                if why is None or h * (n1 + 1e-3) < 1e-10:
                    break
                h *= 0.7
            if why is not None:  # no step at all: the path's end is in the way
                cause = why
                break
            nxt = 1.0 if h >= left else lam + h
            target = (
                s if nxt == 1.0 else [s0[0] + nxt * D[0], s0[1] + nxt * D[1], s0[2] + nxt * D[2]]
            )
            ds = (target[0] - c.s[0], target[1] - c.s[1], target[2] - c.s[2])
            first = c.solve((c.lu[0] * ds[0], c.lu[1] * ds[1], c.lu[2] * ds[2]))
            out = self._fk_scalar(target, c.R, tol, max_iter + 1, None, first)
            if out.R is None:
                cause = "newton"
            else:
                got = self._certify(c, target, _rotation_angle(c.R, out.R), limit)
                cause = "" if got is None else got
            if not cause:
                if nxt == 1.0:
                    return out
                c, lam = self._config_at(target, out), nxt
                continue
            h *= 0.5
            if h * (n1 + 1e-3) < 1e-10:  # the steps have shrunk to nothing
                break
        self._refuse_track(s, c, lam, cause, out, tol, max_iter, limit)

    def _refuse_track(
        self,
        s: list[float],
        c: _Config,
        lam: float,
        cause: str,
        out: _NewtonResult | None,
        tol: float,
        max_iter: int,
        limit: float | None,
    ) -> NoReturn:
        """Raise the error of a continuation stopped at ``c``, ``lam`` of the way (or
        :class:`NotAssemblable` when the travels ``s`` have no assembly mode at all)."""
        self._refuse_travels(s)
        where = f"{100.0 * lam:.3g} % of the way from the guess's own travels to these"
        kappa = cond3(c.K, c.det) if c.det != 0.0 else math.inf
        if cause == "branch":
            leg = min(range(3), key=lambda i: abs(c.lu[i]) / self._Lf[i]) + 1
            raise AssemblyModeChange(
                None,
                math.nan,
                math.nan,
                "other_mode",
                f"at {where} travels, leg {leg} meets a type I singularity (its rod "
                "perpendicular to its rail): its IK branch would change",
            )
        if cause == "newton" and kappa < 0.5 * (1e3 if limit is None else limit):
            assert out is not None
            self._explain_failure(np.array(s), out, tol, max_iter)
        if limit is None:
            raise AssemblyModeChange(
                None,
                math.nan,
                math.nan,
                "type2_crossing",
                f"det K heads for 0 at {where} travels (kappa_II = {kappa:.3g})",
            )
        raise AssemblyModeChange(
            None,
            math.nan,
            math.nan,
            "near_type2",
            f"kappa_II = {kappa:.3g} at {where} travels, on the way to max_condition = {limit:g}",
        )

    def _fk_scalar(
        self,
        s: list[float],
        R: list[list[float]],
        tol: float,
        max_iter: int,
        x: tuple[float, ...] | None = None,
        first: tuple[float, float, float] | None = None,
        mode: _LastMode | None = None,
        limit: float | None = None,
    ) -> _NewtonResult:
        """Newton FK in plain floats; ``R`` is None when it fails (the caller explains why).

        ``x``: the products R a_i of the guess when known (the result's ``x`` of the
        call that returned it), as the iteration would compute them. ``first``: a first
        step [rad] to take from the guess instead of Newton's (a servo loop's predicted
        turn; the mode at the guess is evaluated all the same, and the solution checked
        on its own residual). ``mode``: with ``first``, the guess's :data:`_LastMode` (the
        guess is the last solution): the mode at the guess is taken from it where a
        bound certifies it, without K there. ``limit``: the kappa_II the result's
        ``bounded`` is about. The three legs are written out (no inner loop): this is
        the servo loop's hot path.
        """
        smax = self._smax
        s0, s1, s2 = s
        if not (-1e-9 <= s0 <= smax[0] and -1e-9 <= s1 <= smax[1] and -1e-9 <= s2 <= smax[2]):
            return _NewtonResult(None, 0, math.inf)  # also for NaN
        (
            (B0x, B0y, B0z, B1x, B1y, B1z, B2x, B2y, B2z),
            (u0x, u0y, u0z, u1x, u1y, u1z, u2x, u2y, u2z),
            (Ox, Oy, Oz),
            (a0x, a0y, a0z, a1x, a1y, a1z, a2x, a2y, a2z),
            (aa0, aa1, aa2, LL0, LL1, LL2, il0, il1, il2),
        ) = self._newton_consts
        planar = self._planar
        # w_i = C_i - O1, the constant part k_i of f_i, and w_i . u_i
        w0x, w0y, w0z = B0x + s0 * u0x - Ox, B0y + s0 * u0y - Oy, B0z + s0 * u0z - Oz
        w1x, w1y, w1z = B1x + s1 * u1x - Ox, B1y + s1 * u1y - Oy, B1z + s1 * u1z - Oz
        w2x, w2y, w2z = B2x + s2 * u2x - Ox, B2y + s2 * u2y - Oy, B2z + s2 * u2z - Oz
        k0 = 0.5 * (aa0 + w0x * w0x + w0y * w0y + w0z * w0z - LL0)
        k1 = 0.5 * (aa1 + w1x * w1x + w1y * w1y + w1z * w1z - LL1)
        k2 = 0.5 * (aa2 + w2x * w2x + w2y * w2y + w2z * w2z - LL2)
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R
        start: tuple[float, tuple[bool, ...]] | None = None
        fmax = math.inf
        it = 0
        stepped = False  # a step was taken: R is the guess's no more
        tx = ty = tz = 0.0  # the sum of the steps [rad]
        known_first = None  # the predicted step, when the guess's mode needs no K
        if first is not None and mode is not None:
            # the guess is the last solution: its mode at these travels from that one's
            # (travels, det K, |K|_F^2, l_i . u_i), certified: K changes by ds_i (u_i x
            # x_i), so |dK|_F <= |ds| max |a_i|, and below half of sigma_min(K) >=
            # 2 |det K| / |K|_F^2 that cannot change the sign of det K; l_i . u_i moves
            # by -ds_i (|u_i| = 1)
            (p0, p1, p2), det_p, f2_p, (l0, l1, l2) = mode
            d0, d1, d2 = s0 - p0, s1 - p1, s2 - p2
            l0, l1, l2 = l0 - d0, l1 - d1, l2 - d2
            if (d0 * d0 + d1 * d1 + d2 * d2) * self._a_max2 * f2_p * f2_p <= det_p * det_p and not (
                -1e-12 <= l0 <= 1e-12 or -1e-12 <= l1 <= 1e-12 or -1e-12 <= l2 <= 1e-12
            ):
                start = (det_p, (l0 > 0.0, l1 > 0.0, l2 > 0.0))
                known_first, first, x = first, None, None
        for it in range(max_iter + 1):
            if known_first is not None:  # the predicted step from a certified start mode
                dx, dy, dz = known_first
                known_first = None
            else:
                # x_i = R a_i; g_i = k_i - w_i . x_i, f_i = g_i / L_i; K row i = w_i x x_i
                if x is not None:  # the guess's, known
                    x0, y0, z0, x1, y1, z1, x2, y2, z2 = x
                    x = None
                elif planar:  # a_i,z = 0: the sums without their +-0.0 (only an exact zero's sign)
                    x0, y0, z0 = r00 * a0x + r01 * a0y, r10 * a0x + r11 * a0y, r20 * a0x + r21 * a0y
                    x1, y1, z1 = r00 * a1x + r01 * a1y, r10 * a1x + r11 * a1y, r20 * a1x + r21 * a1y
                    x2, y2, z2 = r00 * a2x + r01 * a2y, r10 * a2x + r11 * a2y, r20 * a2x + r21 * a2y
                else:
                    x0 = r00 * a0x + r01 * a0y + r02 * a0z
                    y0 = r10 * a0x + r11 * a0y + r12 * a0z
                    z0 = r20 * a0x + r21 * a0y + r22 * a0z
                    x1 = r00 * a1x + r01 * a1y + r02 * a1z
                    y1 = r10 * a1x + r11 * a1y + r12 * a1z
                    z1 = r20 * a1x + r21 * a1y + r22 * a1z
                    x2 = r00 * a2x + r01 * a2y + r02 * a2z
                    y2 = r10 * a2x + r11 * a2y + r12 * a2z
                    z2 = r20 * a2x + r21 * a2y + r22 * a2z
                ka0, ka1, ka2 = w0y * z0 - w0z * y0, w0z * x0 - w0x * z0, w0x * y0 - w0y * x0
                kb0, kb1, kb2 = w1y * z1 - w1z * y1, w1z * x1 - w1x * z1, w1x * y1 - w1y * x1
                kc0, kc1, kc2 = w2y * z2 - w2z * y2, w2z * x2 - w2x * z2, w2x * y2 - w2y * x2
                # adjugate columns: cross products of the rows (the first gives det K; the
                # other two only a step needs)
                m00, m01, m02 = kb1 * kc2 - kb2 * kc1, kb2 * kc0 - kb0 * kc2, kb0 * kc1 - kb1 * kc0
                det = ka0 * m00 + ka1 * m01 + ka2 * m02
                if first is not None:  # a predicted first step: at the guess only its mode
                    start = (
                        det,
                        (
                            (x0 - w0x) * u0x + (y0 - w0y) * u0y + (z0 - w0z) * u0z > 0.0,
                            (x1 - w1x) * u1x + (y1 - w1y) * u1y + (z1 - w1z) * u1z > 0.0,
                            (x2 - w2x) * u2x + (y2 - w2y) * u2y + (z2 - w2z) * u2z > 0.0,
                        ),
                    )
                    if det == 0.0 or not math.isfinite(det):
                        break
                    dx, dy, dz = first
                    first = None
                else:
                    g0 = k0 - (w0x * x0 + w0y * y0 + w0z * z0)
                    g1 = k1 - (w1x * x1 + w1y * y1 + w1z * z1)
                    g2 = k2 - (w2x * x2 + w2y * y2 + w2z * z2)
                    # max(|f_0|, |f_1|, |f_2|) as the builtin takes it (a later one wins only if
                    # greater), without its call
                    fmax, f1, f2 = abs(g0 * il0), abs(g1 * il1), abs(g2 * il2)
                    if f1 > fmax:
                        fmax = f1
                    if f2 > fmax:
                        fmax = f2
                    done = fmax <= tol
                    if it == 0 or done:  # the mode: det K and the IK branch (l_i . u_i > 0) per leg
                        l0 = (x0 - w0x) * u0x + (y0 - w0y) * u0y + (z0 - w0z) * u0z
                        l1 = (x1 - w1x) * u1x + (y1 - w1y) * u1y + (z1 - w1z) * u1z
                        l2 = (x2 - w2x) * u2x + (y2 - w2y) * u2y + (z2 - w2z) * u2z
                        branch = (l0 > 0.0, l1 > 0.0, l2 > 0.0)
                        if it == 0:
                            start = (det, branch)
                        if done:
                            # the guess's mode (sign of det K, branches) kept?
                            same = start is None or (
                                start[1] == branch
                                and (start[0] == 0.0 or (start[0] > 0.0) == (det > 0.0))
                            )
                            # |K|_F^2 in row order, as sum(v * v for row in K for v in row)
                            kf2 = ka0 * ka0 + ka1 * ka1 + ka2 * ka2 + kb0 * kb0 + kb1 * kb1
                            kf2 = kf2 + kb2 * kb2 + kc0 * kc0 + kc1 * kc1 + kc2 * kc2
                            xs: tuple[float, ...] | None = (x0, y0, z0, x1, y1, z1, x2, y2, z2)
                            if stepped:
                                # R a rotation to rounding: the steps' rounding shrinks or skews
                                # its columns by ~1e-17 a call, which a servo loop (each guess the
                                # last pose) would add up to a refused guess within a day; past
                                # 1e-14, one first-order polar step R (3 I - R^T R) / 2 on R[:, :2]
                                e00 = r00 * r00 + r10 * r10 + r20 * r20 - 1.0
                                e11 = r01 * r01 + r11 * r11 + r21 * r21 - 1.0
                                e01 = r00 * r01 + r10 * r11 + r20 * r21
                                if not (
                                    -1e-14 <= e00 <= 1e-14
                                    and -1e-14 <= e11 <= 1e-14
                                    and -1e-14 <= e01 <= 1e-14
                                ):
                                    h0, h1, q = 1.0 - 0.5 * e00, 1.0 - 0.5 * e11, 0.5 * e01
                                    r00, r01 = h0 * r00 - q * r01, h1 * r01 - q * r00
                                    r10, r11 = h0 * r10 - q * r11, h1 * r11 - q * r10
                                    r20, r21 = h0 * r20 - q * r21, h1 * r21 - q * r20
                                    xs = None  # the x above are the uncorrected R's
                                elif not planar:
                                    xs = None  # they used the R[:, 2] replaced below
                                # R[:, 2] = R[:, 0] x R[:, 1] (with planar anchors, not updated)
                                r02, r12, r22 = (
                                    r10 * r21 - r20 * r11,
                                    r20 * r01 - r00 * r21,
                                    r00 * r11 - r10 * r01,
                                )
                            return _NewtonResult(
                                [[r00, r01, r02], [r10, r11, r12], [r20, r21, r22]],
                                it,
                                fmax,
                                start,
                                (det, branch),
                                ((ka0, ka1, ka2), (kb0, kb1, kb2), (kc0, kc1, kc2)),
                                xs,
                                (tx, ty, tz),
                                (l0, l1, l2),
                                kf2,
                                same,
                                limit is not None and kf2 * math.sqrt(kf2) <= limit * abs(det),
                                (r00, r01, r02, r10, r11, r12, r20, r21, r22),
                            )
                    if it == max_iter or det == 0.0 or not math.isfinite(det):
                        break
                    m10, m11, m12 = (
                        kc1 * ka2 - kc2 * ka1,
                        kc2 * ka0 - kc0 * ka2,
                        kc0 * ka1 - kc1 * ka0,
                    )
                    m20, m21, m22 = (
                        ka1 * kb2 - ka2 * kb1,
                        ka2 * kb0 - ka0 * kb2,
                        ka0 * kb1 - ka1 * kb0,
                    )
                    sc = -1.0 / det  # solve K d = -g
                    dx = sc * (m00 * g0 + m10 * g1 + m20 * g2)
                    dy = sc * (m01 * g0 + m11 * g1 + m21 * g2)
                    dz = sc * (m02 * g0 + m12 * g1 + m22 * g2)
            xx, yy, zz = dx * dx, dy * dy, dz * dz
            th2 = xx + yy + zz
            if th2 > 1.0:  # damp steps larger than 1 rad
                scale = 1.0 / math.sqrt(th2)
                dx, dy, dz = dx * scale, dy * scale, dz * scale
                xx, yy, zz = dx * dx, dy * dy, dz * dz
                th2 = 1.0
            tx, ty, tz = tx + dx, ty + dy, tz + dz
            if th2 < 3e-5:  # a servo loop's steps: the series of sin(th) / th and
                # (1 - cos th) / th^2, exact to rounding (their first terms left out,
                # th^6 / 5040 and th^6 / 40320, are below 6e-18 here), without three calls
                sa = 1.0 - th2 * (1.0 / 6.0 - th2 * (1.0 / 120.0))
                sb = 0.5 - th2 * (1.0 / 24.0 - th2 * (1.0 / 720.0))
            else:
                th = math.sqrt(th2)
                sa, sb = math.sin(th) / th, (1.0 - math.cos(th)) / th2
            # E = I + sa [d]x + sb [d]x^2 (each product formed once: -(a b) + c is c - a b)
            e00, e11, e22 = 1.0 - sb * (yy + zz), 1.0 - sb * (xx + zz), 1.0 - sb * (xx + yy)
            sx, sy, sz = sa * dx, sa * dy, sa * dz
            bxy, bxz, byz = sb * dx * dy, sb * dx * dz, sb * dy * dz
            e01, e10 = bxy - sz, sz + bxy
            e02, e20 = sy + bxz, bxz - sy
            e12, e21 = byz - sx, sx + byz
            r00, r10, r20 = (
                e00 * r00 + e01 * r10 + e02 * r20,
                e10 * r00 + e11 * r10 + e12 * r20,
                e20 * r00 + e21 * r10 + e22 * r20,
            )
            r01, r11, r21 = (
                e00 * r01 + e01 * r11 + e02 * r21,
                e10 * r01 + e11 * r11 + e12 * r21,
                e20 * r01 + e21 * r11 + e22 * r21,
            )
            stepped = True
            if not planar:  # (with planar anchors R[:, 2] is not used until the end)
                r02, r12, r22 = (
                    e00 * r02 + e01 * r12 + e02 * r22,
                    e10 * r02 + e11 * r12 + e12 * r22,
                    e20 * r02 + e21 * r12 + e22 * r22,
                )
        return _NewtonResult(None, it, fmax if math.isfinite(fmax) else math.inf)

    def _fk_batch(
        self,
        s: FloatArray,
        guess: ArrayLike | None,
        tol: float,
        max_iter: int,
        keep_mode: bool = True,
        check: bool = True,
        max_condition: float | None = None,
    ) -> FloatArray:
        """Vectorised Newton FK (same iteration as :meth:`_fk_scalar`).

        Works on components laid out as rows of length N (structure of
        arrays), so every step is an elementwise operation on long vectors
        rather than on many small 3x3 matrices.
        """
        v = self.check_travels(s)
        if guess is None:
            batch = v.shape[:-1]
        else:
            G0 = _as_rotations(guess, check, "guess")
            batch = validate.broadcast("s", v[..., 0], "guess", G0[..., 0, 0])
        v = np.broadcast_to(v, (*batch, 3)).reshape(-1, 3)
        G = np.eye(3) if guess is None else _as_rotations(guess, check, "guess")
        n = v.shape[0]
        # R as (3, 3, N): R[j, k] is the row of entry (j, k) over the batch
        R = np.ascontiguousarray(
            np.broadcast_to(G, (*batch, 3, 3)).reshape(n, 3, 3).transpose(1, 2, 0)
        )
        w, k = self._circles(v)  # (N, 3 legs, 3), (N, 3)
        W = np.ascontiguousarray(w.transpose(1, 2, 0))  # (leg, component, N)
        kk = np.ascontiguousarray(k.T)  # (leg, N)
        a = self.geometry.a
        U = self.geometry.rail_unit
        inv_l = (1.0 / self.L)[:, None]
        done = np.zeros(n, dtype=bool)
        mode0: tuple[FloatArray, FloatArray] | None = None
        for _ in range(max_iter + 1):
            # r[i, j] = sum_k R[j, k] a[i, k]
            r = (a @ R.transpose(1, 0, 2).reshape(3, -1)).reshape(3, 3, n)
            gres = kk - np.einsum("ijn,ijn->in", W, r)  # L_i f_i, (leg, N)
            f = gres * inv_l
            # K[i] = w_i x r_i, (leg, component, N)
            K = _cross_rows(W.transpose(1, 0, 2), r.transpose(1, 0, 2)).transpose(1, 0, 2)
            adj0 = _cross_rows(K[1], K[2])
            adj1 = _cross_rows(K[2], K[0])
            adj2 = _cross_rows(K[0], K[1])
            det = np.einsum("jn,jn->n", K[0], adj0)
            branch = np.einsum("ijn,ij->in", r - W, U) > 0.0  # l_i . u_i > 0, (leg, N)
            if mode0 is None:
                mode0 = (det.copy(), branch)
            done = np.max(np.abs(f), axis=0) <= tol
            if np.all(done):
                break
            with np.errstate(divide="ignore", invalid="ignore"):
                d = (-1.0 / det) * (gres[0] * adj0 + gres[1] * adj1 + gres[2] * adj2)
            d[:, done | ~np.isfinite(det)] = 0.0
            th2 = np.einsum("jn,jn->n", d, d)
            big = th2 > 1.0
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
        out = R.transpose(2, 0, 1).reshape(*batch, 3, 3)
        vb = v.reshape(*batch, 3)
        if keep_mode:  # each pose by continuation from its guess, as a single one
            self._continue_batch(
                out.reshape(n, 3, 3),
                done,
                v,
                np.broadcast_to(G, (*batch, 3, 3)).reshape(n, 3, 3),
                batch,
                tol,
                max_iter,
                max_condition,
            )
            return np.ascontiguousarray(out)
        if not np.all(done):
            index = _first_index(~done.reshape(batch))
            try:
                self.fk_all(vb[index])  # raises NotAssemblable when no mode exists
            except NotAssemblable as exc:
                raise NotAssemblable(exc.leg, exc.reason, f"pose {index}: {exc}") from None
            raise ConvergenceError(
                f"forward kinematics (Newton) of pose {index} from its guess, although "
                "assembly modes exist (|f| in mm)",
                max_iter,
                self._residual(out[index], vb[index]) * 1e3,
                tol * 1e3,
            )
        if keep_mode and mode0 is not None:
            d0, b0 = mode0
            other = np.any(b0 != branch, axis=0) | ((d0 != 0.0) & ((d0 > 0.0) != (det > 0.0)))
            if np.any(other):
                index = _first_index(other.reshape(batch))
                G_index = np.broadcast_to(G, (*batch, 3, 3))[index]
                raise AssemblyModeChange(
                    None,
                    float(angle_between(G_index, out[index])),
                    math.nan,
                    "other_mode",
                    f"pose {index}",
                )
        if max_condition is not None:
            g = [[np.einsum("jn,jn->n", K[a], K[b]) for b in range(3)] for a in range(3)]
            kappa = cond_from_gram(
                g[0][0], g[1][1], g[2][2], g[0][1], g[0][2], g[1][2], np.abs(det)
            )
            near = kappa > max_condition
            if np.any(near):
                index = _first_index(near.reshape(batch))
                raise AssemblyModeChange(
                    None,
                    math.nan,
                    math.nan,
                    "near_type2",
                    f"pose {index}: kappa_II = {float(kappa.reshape(batch)[index]):.3g} > "
                    f"max_condition = {max_condition:g}",
                )
        return np.ascontiguousarray(out)

    def _continue_batch(
        self,
        out: FloatArray,
        done: BoolArray,
        v: FloatArray,
        G: FloatArray,
        batch: tuple[int, ...],
        tol: float,
        max_iter: int,
        max_condition: float | None,
    ) -> None:
        """Make each pose of a batch FK (rows of ``out``, (n, 3, 3), Newton's where
        ``done``) the one continuation reaches from its guess ``G`` at travels ``v``
        [m] (as the single-pose FK: the Newton pose where certified); an error names
        the first pose refused."""
        for j in range(len(v)):
            sl, Gl = v[j].tolist(), G[j].tolist()
            index = np.unravel_index(j, batch) if batch else ()
            where = f"pose {tuple(int(i) for i in index)}"
            try:
                c0 = self._own_config(sl, Gl)
                if done[j]:
                    Rj = out[j].tolist()
                    if self._certify(c0, sl, _rotation_angle(Gl, Rj), max_condition) is None:
                        continue
                out[j] = self._track(sl, c0, tol, max_iter, max_condition).R
            except AssemblyModeChange as exc:
                detail = f"{where}: {exc.detail}" if exc.detail else where
                raise AssemblyModeChange(
                    None, exc.jump_rad, exc.max_step_rad, exc.reason, detail
                ) from None
            except NotAssemblable as exc:
                raise NotAssemblable(exc.leg, exc.reason, f"{where}: {exc}") from None
            except ConvergenceError as exc:
                raise ConvergenceError(
                    f"forward kinematics of {where} from its guess",
                    exc.iterations,
                    exc.residual,
                    exc.tolerance,
                ) from None

    def fk_all(self, s: ArrayLike, max_condition: float = 1e10) -> list[AssemblyMode]:
        """Every real assembly mode for slider travels ``s`` [m], shape (3,).

        **Method.** With w_i = C_i - O1 and x_i = R a_i, leg i closes iff
        w_i . x_i = k_i = (|a_i|^2 + |w_i|^2 - L_i^2) / 2: x_i lies on a circle
        (the sphere |x| = |a_i| cut by a plane). Write a_3 = lambda a_1 + mu a_2
        + nu a_1 x a_2 (nu = 0 for the design, whose anchors are coplanar with
        O1); since R (a_1 x a_2) = x_1 x x_2, x_3 = lambda x_1 + mu x_2 +
        nu x_1 x x_2. Put x_1 on circle 1 at angle theta and x_2 on circle 2 at
        (cos phi, sin phi). The two remaining conditions, x_1 . x_2 = a_1 . a_2
        and w_3 . x_3 = k_3, are both linear in (cos phi, sin phi); Cramer's
        rule gives cos phi = N_c / Delta, sin phi = N_s / Delta with Delta,
        N_c and N_s quadratic in (cos theta, sin theta) (Delta affine when
        nu = 0), so

            g(theta) = N_c^2 + N_s^2 - Delta^2 = 0

        is a trigonometric polynomial of degree 4: with z = exp(i theta),
        z^4 g is a polynomial of degree 8 in z. Its coefficients come exactly
        (up to rounding) from an FFT of g at 16 angles; its 8 complex roots
        from the eigenvalues of the companion matrix. The real assembly modes
        are the roots on the unit circle: each gives theta, then phi, then
        ``R = [x_1 x_2 x_1 x x_2] [a_1 a_2 a_1 x a_2]^-1``, which is polished by
        Newton on the full closure equations and kept if it closes every leg
        to 1e-12 m.

        **Why none is missed.** In quaternion coordinates each closure is a
        homogeneous quadric in P^3, so by Bezout there are at most 8 isolated
        rotations; the degree-8 polynomial carries all of them as roots and the
        eigenvalue method returns all 8 roots at once, real or not. Near a
        type II singularity two modes merge into a double root; then the two
        are reported once, with a large ``type2_condition``.

        Args:
            s: Slider travels [m], (3,).
            max_condition: Modes with kappa_II above this are still returned
                (their sign of det K is then unreliable, which ``type2_condition``
                shows); the value only bounds the polishing step.

        Returns:
            The modes, sorted by rotation angle from the home pose (never empty).

        Raises:
            NotAssemblable: a slider outside its rail, a leg that cannot close
                on its own whatever the platform orientation, or travels where
                each leg closes alone but the three cannot close together
                (``reason="no_common_pose"``).
        """
        sl = _one_travel_set(s, self._smax)  # plain floats, checked, or None
        if sl is None:  # other types and bad travels: the general check words the error
            v = self.check_travels(s)
            if v.shape != (3,):
                raise InvalidArgument(
                    "s", f"fk_all takes one set of travels, shape (3,), got {v.shape}"
                )
            sl = v.tolist()
        else:
            v = s
        # Plain floats from here: the roots cost ~30 us, everything else is 3-vectors.
        (B0, B1, B2), (u0, u1, u2) = self._Bf, self._uf
        Ox, Oy, Oz = self._Of
        circles = []
        for i, (B, u) in enumerate(((B0, u0), (B1, u1), (B2, u2))):
            Li = self._Lf[i]
            w = (B[0] + sl[i] * u[0] - Ox, B[1] + sl[i] * u[1] - Oy, B[2] + sl[i] * u[2] - Oz)
            ww = w[0] * w[0] + w[1] * w[1] + w[2] * w[2]
            ki = 0.5 * (self._a2f[i] + ww - Li * Li)
            nw = math.sqrt(ww)
            ra = math.sqrt(self._a2f[i])
            if not abs(ra - Li) - 1e-12 <= nw <= ra + Li + 1e-12:
                self._check_assemblable_legs(v)  # raises, naming the leg
            # e: a unit vector normal to w (w x the axis least aligned with w), f = w/|w| x e
            if abs(w[0]) < 0.9 * nw:
                e = (0.0, w[2], -w[1])
            else:
                e = (-w[2], 0.0, w[0])
            ne = math.sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2])
            e = (e[0] / ne, e[1] / ne, e[2] / ne)
            f = (
                (w[1] * e[2] - w[2] * e[1]) / nw,
                (w[2] * e[0] - w[0] * e[2]) / nw,
                (w[0] * e[1] - w[1] * e[0]) / nw,
            )
            c = ki / ww
            rho = math.sqrt(max(self._a2f[i] - ki * ki / ww, 0.0))
            circles.append((w, ki, (c * w[0], c * w[1], c * w[2]), e, f, rho))
        (_, _, p1, e1, f1, rho1), (_, _, p2, e2, f2, rho2) = circles[0], circles[1]
        w3, k3 = circles[2][0], circles[2][1]
        lam, mu, nu = self._lam, self._mu, self._nu
        g12 = self._a12f

        def dot(x: tuple[float, ...], y: tuple[float, ...]) -> float:
            return x[0] * y[0] + x[1] * y[1] + x[2] * y[2]

        def cross(x: tuple[float, ...], y: tuple[float, ...]) -> tuple[float, float, float]:
            return (
                x[1] * y[2] - x[2] * y[1],
                x[2] * y[0] - x[0] * y[2],
                x[0] * y[1] - x[1] * y[0],
            )

        # x_3 = lam x_1 + mu x_2 + nu x_1 x x_2 (nu = 0 for anchors coplanar with O1), and
        # w_3 . (x_1 x v) = x_1 . (v x w_3): every term of the 2x2 system in (cos phi,
        # sin phi) is affine in x_1(theta) = p1 + rho1 (cos theta e1 + sin theta f1)
        def affine(v: tuple[float, ...]) -> tuple[float, float, float]:
            return dot(p1, v), rho1 * dot(e1, v), rho1 * dot(f1, v)

        pp1, pe1, pf1 = affine(e2)
        qp1, qe1, qf1 = affine(f2)
        rp1, re1, rf1 = affine(p2)
        wp1, we1, wf1 = affine(w3)
        sp1, se1, sf1 = affine(cross(e2, w3))
        tp1, te1, tf1 = affine(cross(f2, w3))
        up1, ue1, uf1 = affine(cross(p2, w3))
        a21_0, a22_0 = mu * rho2 * dot(w3, e2), mu * rho2 * dot(w3, f2)
        b2_0 = k3 - mu * dot(w3, p2)

        def system(ct: float, st: float) -> tuple[float, float, float, float, float, float]:
            a11 = rho2 * (pp1 + pe1 * ct + pf1 * st)
            a12 = rho2 * (qp1 + qe1 * ct + qf1 * st)
            b1 = g12 - (rp1 + re1 * ct + rf1 * st)
            a21 = a21_0 + nu * rho2 * (sp1 + se1 * ct + sf1 * st)
            a22 = a22_0 + nu * rho2 * (tp1 + te1 * ct + tf1 * st)
            b2 = b2_0 - lam * (wp1 + we1 * ct + wf1 * st) - nu * (up1 + ue1 * ct + uf1 * st)
            return a11, a12, b1, a21, a22, b2

        glist = []
        for ct, st in _FK_ALL_SAMPLES:
            a11, a12, b1, a21, a22, b2 = system(ct, st)
            delta = a11 * a22 - a12 * a21
            nc = b1 * a22 - a12 * b2
            ns = a11 * b2 - b1 * a21
            glist.append(nc * nc + ns * ns - delta * delta)
        # g(theta) = sum_m coef[m] exp(i m theta) (the 1/16 is a power of 2: exact)
        coef = np.fft.fft(glist, norm="forward")
        scale = float(np.abs(coef).max())
        # max |g| < 1e-24: the plain-float max first, numpy's (NaN wins) only to confirm
        if scale == 0.0 or (
            max(map(abs, glist)) < 1e-24 and float(np.abs(np.array(glist)).max()) < 1e-24
        ):
            raise SingularConfiguration("type II", 0, math.inf, max_condition)
        # P(z) = z^4 g = sum_{m=-4..4} c_m z^(m+4); highest power first for np.roots
        cm = coef[_FK_ALL_POWERS]
        roots = _poly_roots(cm, 1e-14 * scale)
        (A00, A01, _), (A10, A11, _), (A20, A21, _) = self._Ainvf  # its first two columns
        found: list[tuple[list[list[float]], _NewtonResult]] = []
        for z in roots.tolist():
            if abs(abs(z) - 1.0) >= 1e-4:
                continue
            theta = math.atan2(z.imag, z.real)
            ct, st = math.cos(theta), math.sin(theta)
            x1 = (
                p1[0] + rho1 * (ct * e1[0] + st * f1[0]),
                p1[1] + rho1 * (ct * e1[1] + st * f1[1]),
                p1[2] + rho1 * (ct * e1[2] + st * f1[2]),
            )
            rows = system(ct, st)
            a11, a12, b1, a21, a22, b2 = rows
            delta = a11 * a22 - a12 * a21
            nc = b1 * a22 - a12 * b2
            ns = a11 * b2 - b1 * a21
            for cphi, sphi in self._phi_solutions(delta, nc, ns, rows):
                x2x = p2[0] + rho2 * (cphi * e2[0] + sphi * f2[0])
                x2y = p2[1] + rho2 * (cphi * e2[1] + sphi * f2[1])
                x2z = p2[2] + rho2 * (cphi * e2[2] + sphi * f2[2])
                x1x, x1y, x1z = x1
                x3x, x3y, x3z = x1y * x2z - x1z * x2y, x1z * x2x - x1x * x2z, x1x * x2y - x1y * x2x
                # R0 = [x1 x2 x3] A^-1, made a rotation by Gram-Schmidt on its columns
                # (the Newton polish below removes what is left of the difference); only
                # its first two columns are needed
                c0x = x1x * A00 + x2x * A10 + x3x * A20
                c0y = x1y * A00 + x2y * A10 + x3y * A20
                c0z = x1z * A00 + x2z * A10 + x3z * A20
                c1x = x1x * A01 + x2x * A11 + x3x * A21
                c1y = x1y * A01 + x2y * A11 + x3y * A21
                c1z = x1z * A01 + x2z * A11 + x3z * A21
                n0 = math.sqrt(c0x**2 + c0y**2 + c0z**2)
                c0x, c0y, c0z = c0x / n0, c0y / n0, c0z / n0
                d01 = c0x * c1x + c0y * c1y + c0z * c1z
                c1x, c1y, c1z = c1x - d01 * c0x, c1y - d01 * c0y, c1z - d01 * c0z
                n1 = math.sqrt(c1x**2 + c1y**2 + c1z**2)
                if not (n0 > 0.0 and n1 > 0.0):
                    continue
                c1x, c1y, c1z = c1x / n1, c1y / n1, c1z / n1
                guess = [
                    [c0x, c1x, c0y * c1z - c0z * c1y],
                    [c0y, c1y, c0z * c1x - c0x * c1z],
                    [c0z, c1z, c0x * c1y - c0y * c1x],
                ]
                out = self._fk_scalar(sl, guess, FK_TOL, 20)
                if out.R is None:
                    continue
                Rp = out.R
                # the same mode twice (a double root, or both phi of a degenerate system):
                # |R1 - R2|_F = 2 sqrt(2) sin(angle / 2), so 1.5e-7 is ~1e-7 rad
                if any(
                    sum((Rp[r][c] - q[r][c]) ** 2 for r in range(3) for c in range(3)) < 2.25e-14
                    for q, _ in found
                ):
                    continue
                found.append((Rp, out))
        if not found:
            raise NotAssemblable(
                0,
                "no_common_pose",
                f"slider travels {', '.join(f'{x * 1e3:.3f}' for x in v)} mm: each leg can close "
                "on its own, but no platform orientation closes the three together",
            )
        modes = [self._mode_from_newton(Rp, out, sl) for Rp, out in found]
        # by rotation angle from home: the trace decides (angle = acos((tr R - 1) / 2))
        modes.sort(key=lambda m: -float(m.R[0, 0] + m.R[1, 1] + m.R[2, 2]))
        return modes

    def _mode_from_newton(
        self, R: list[list[float]], out: _NewtonResult, s: list[float]
    ) -> AssemblyMode:
        """The :class:`AssemblyMode` of a pose the scalar Newton found (its det K, branches)."""
        assert out.end is not None and out.K is not None
        det, up = out.end
        branch = (-1 if up[0] else 1, -1 if up[1] else 1, -1 if up[2] else 1)
        det_sign = 1 if det >= 0.0 else -1
        # rod-length error of each leg, exactly: | |A_i - C_i| - L |
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R
        Ox, Oy, Oz = self._Of
        worst = 0.0
        for (Bx, By, Bz), (ux, uy, uz), (ax, ay, az), si, Li in zip(
            self._Bf, self._uf, self._af, s, self._Lf, strict=True
        ):
            dx = r00 * ax + r01 * ay + r02 * az + Ox - Bx - si * ux
            dy = r10 * ax + r11 * ay + r12 * az + Oy - By - si * uy
            dz = r20 * ax + r21 * ay + r22 * az + Oz - Bz - si * uz
            worst = max(worst, abs(math.sqrt(dx**2 + dy**2 + dz**2) - Li))
        return AssemblyMode(
            R=np.array(R),
            jacobian_det_sign=det_sign,
            branch=branch,
            type2_condition=cond3(out.K, det) if det != 0.0 else math.inf,
            residual_m=worst,
            home_mode=bool(
                branch == tuple(int(b) for b in self.branch) and det_sign == self.home_det_sign
            ),
        )

    @staticmethod
    def _phi_solutions(
        delta: float, nc: float, ns: float, rows: tuple[FloatArray, ...]
    ) -> list[tuple[float, float]]:
        scale = max(abs(delta), abs(nc), abs(ns), 1e-300)
        if abs(delta) > 1e-8 * scale:
            c, s = nc / delta, ns / delta
            h = math.hypot(c, s)
            return [(c / h, s / h)]
        # Degenerate 2x2 system: use the better-conditioned equation alone,
        # a c + b s = rhs on the unit circle, and let the polish keep the true one.
        a11, a12, b1, a21, a22, b2 = (float(x) for x in rows)
        first = math.hypot(a11, a12) >= math.hypot(a21, a22)
        a, b, rhs = (a11, a12, b1) if first else (a21, a22, b2)
        nrm = math.hypot(a, b)
        if nrm == 0.0:
            return []
        base = math.atan2(b, a)
        off = math.acos(max(-1.0, min(1.0, rhs / nrm)))
        return [
            (math.cos(base + off), math.sin(base + off)),
            (math.cos(base - off), math.sin(base - off)),
        ]

    def fk_trajectory(
        self,
        s: ArrayLike,
        guess: ArrayLike | None = None,
        max_step_rad: float = 0.2,
        max_condition: float = 100.0,
    ) -> FloatArray:
        """Forward kinematics along a trajectory, staying in one assembly mode.

        Each sample starts Newton from the previous sample's pose; the first
        from ``guess`` (default I). If Newton fails or jumps by more than
        ``max_step_rad``, every assembly mode is computed and the nearest to
        the previous pose is taken; if even that is farther than
        ``max_step_rad`` the trajectory has left the mode (too coarse a
        sampling, or a mode that ends) and :class:`AssemblyModeChange` is
        raised naming the sample (``reason="jump"``). A sign change of det K
        between two samples means the motion passes through a type II
        singularity, where the forward kinematics is not unique: that is
        refused too (``reason="type2_crossing"``), however small the step.

        A motion of the platform *through* a type II singularity usually shows
        no sign change in the forward kinematics: the travels fold back there
        (ds/dt = J omega = 0 along the singular direction) and the solution
        that follows them turns back in the working mode, a confident wrong
        pose. So a sample whose condition number kappa_II exceeds
        ``max_condition`` is refused as well (``reason="near_type2"``). A fold
        between two samples farther apart than the region where kappa_II >
        ``max_condition`` (about +-0.9 deg around the paper's torsion
        singularity at the default 100) cannot be seen: sample finer.

        Args:
            s: Slider travels [m], ``(N, 3)``.
            guess: Orientation near the first sample's mode, (3, 3).
            max_step_rad: Largest rotation [rad] allowed between samples, in (0, pi].
            max_condition: Largest kappa_II = cond(K / (R L)) accepted along the motion.

        Returns:
            Orientations ``(N, 3, 3)``.
        """
        v = self.check_travels(s)
        if v.ndim != 2:
            raise InvalidArgument("s", f"a trajectory of travels has shape (N, 3), got {v.shape}")
        max_step_rad = validate.number(max_step_rad, "max_step_rad", "rad", 0.0, math.pi, True)
        max_condition = _max_condition(max_condition)
        prev = np.eye(3) if guess is None else _as_rotations(guess, name="guess")
        out = np.empty((len(v), 3, 3))
        # the guess's side of the singularity: that of its own configuration, from which
        # the first sample is the continuation (as fk); a guess with no travels of its own
        # is judged with the first sample's travels
        sign_prev = 0 if guess is None or not len(v) else self._det_sign(prev, v[0])
        first: _NewtonResult | None = None
        if len(v):
            sl0, Gl = v[0].tolist(), prev.tolist()
            try:
                c0 = self._own_config(sl0, Gl)
            except AssemblyModeChange:
                c0 = None
            if c0 is not None:
                sign_prev = 1 if c0.det > 0.0 else -1 if c0.det < 0.0 else 0
                try:
                    first = self._track(sl0, c0, FK_TOL, 30, max_condition)
                except AssemblyModeChange as exc:
                    raise AssemblyModeChange(
                        0, math.nan, max_step_rad, exc.reason, exc.detail
                    ) from None
        for n, sn in enumerate(v):
            if n == 0 and first is not None:
                res = first
            else:
                res = self._fk_scalar(sn.tolist(), prev.tolist(), FK_TOL, 30)
            Rn = None if res.R is None else np.array(res.R)
            step = math.inf if Rn is None else float(angle_between(prev, Rn))
            if Rn is not None and step <= max_step_rad and res.end is not None:
                sign = 1 if res.end[0] > 0.0 else -1 if res.end[0] < 0.0 else 0
            else:
                modes = self.fk_all(sn)  # raises NotAssemblable when there is none
                dists = [float(angle_between(prev, m.R)) for m in modes]
                best = int(np.argmin(dists))
                if dists[best] > max_step_rad:
                    raise AssemblyModeChange(n, dists[best], max_step_rad)
                Rn, sign = modes[best].R, modes[best].jacobian_det_sign
            if sign_prev and sign and sign != sign_prev:
                raise AssemblyModeChange(
                    n, float(angle_between(prev, Rn)), max_step_rad, "type2_crossing"
                )
            kappa = float(self.singularity_report(Rn, sn).type2_condition)
            if kappa > max_condition:
                raise AssemblyModeChange(
                    n,
                    float(angle_between(prev, Rn)),
                    max_step_rad,
                    "near_type2",
                    f"kappa_II = {kappa:.3g} > max_condition = {max_condition:g}",
                )
            sign_prev = sign or sign_prev
            prev = Rn
            out[n] = prev
        return out
