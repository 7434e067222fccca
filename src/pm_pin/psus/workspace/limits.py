"""Orientation workspace, singularities and dexterity of the 3-PSU/S mechanism.

**Limits per pose, per leg.** :func:`evaluate_limits` checks, for every pose of a
batch of rotation matrices and every leg i, in this order of precedence (the
first that fails is the leg's :class:`Reason`; a pose reports the highest
precedence over its legs):

1. ``rod_reach``: the rod can meet its rail, disc_i = L^2 - dist(A_i, rail_i)^2 >= 0.
2. ``rail_start`` / 3. ``rail_end``: the slider stays on its rail with an end
   margin m [m]: m <= s_i <= |B_iD_i| - m.
4. ``u_joint_limit``: deflection of the universal joint at A_i <= its cone
   half-angle. The deflection is the angle between the rod direction now and at
   home, both in the **platform frame** (the body the U joint is attached to):
   cos delta_U,i = (R^T l_i) . l_i^0 / L^2, with l_i = A_i - C_i, l_i^0 its home value.
5. ``s_joint_limit``: deflection of the spherical joint at C_i <= its cone
   half-angle, measured in the frame of the slider, which only translates, so in
   the **world (rail) frame**: cos delta_S,i = l_i . l_i^0 / L^2.
6. ``rod_rod_clearance``: the minimum distance between rod segments C_iA_i and
   C_jA_j is at least the rod diameter (both legs of the pair are flagged).
7. ``rod_strut_clearance``: the minimum distance between rod C_iA_i and the strut
   segment from (0, 0, h1) to O1 is at least (rod + strut diameter) / 2.
8. ``type1_singularity``: kappa_I,i = L / |l_i . u_i| > threshold (the rod is
   nearly perpendicular to its rail; here |l_i . u_i| = sqrt(disc_i)).
9. ``type2_singularity``: kappa_II = cond_2(K) > threshold (K of rows r_i x l_i,
   see :mod:`pm_pin.psus.closed_form`), or det K of the other sign than at home:
   the pose lies beyond a type II singularity, in another assembly mode than the
   working one, whatever the threshold (a large ``max_type2_condition`` cannot make
   the workspace run through the singularity); a property of the whole pose, so
   every leg is flagged and the pose's leg is reported as 0.

The order puts what cannot be assembled first (reach, rails), then physical
interference that hardware choices can move (joint ranges, clearances), then
conditioning (the pose exists but is badly conditioned).

**Speed.** Every quantity that the checks need (t_i, the reach discriminant, r_i =
R a_i, R l_i^0) is affine in the nine entries of R, so a chunk of poses is one
(24, 9) x (9, n) product, then elementwise numpy on contiguous rows. The 2-norm
condition numbers of K and J come from the eigenvalues of the 3x3 Gram matrix G
= K K^T by the trigonometric solution of its characteristic cubic, with the
smallest singular value taken from det K (accurate near singularities):
cond = sigma_1^2 sigma_2 / |det K|. J = D^-1 K shares G up to a diagonal scaling.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pm_pin import validate
from pm_pin.orientation_workspace.protocol import BOX_EDGE, CHUNK
from pm_pin.psus.conditioning import cond_from_gram as _cond_from_gram
from pm_pin.psus.description import STRUT_RADIUS

if TYPE_CHECKING:  # pragma: no cover
    from pm_pin.psus.geometry import Geometry
    from pm_pin.psus.params import MechanismParams

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int8]


__all__ = [
    "BOX_EDGE",
    "CAUSE_COLORS",
    "CHUNK",
    "LimitEvaluator",
    "PoseLimits",
    "Reason",
    "WorkspaceLimits",
    "evaluate_limits",
]


class MechanismLike(Protocol):
    """What the checks read of a mechanism: a :class:`pm_pin.psus.mechanism.Mechanism`
    (named structurally so that the mechanism can build its evaluator,
    :meth:`~pm_pin.psus.mechanism.Mechanism.orientation_evaluator`, without an import
    cycle)."""

    @property
    def geometry(self) -> Geometry:
        """The built geometry."""
        ...

    @property
    def params(self) -> MechanismParams:
        """The design parameters."""
        ...


class Reason(IntEnum):
    """Why a leg (or a pose) cannot take an orientation; lower value = higher precedence.

    The JSON name of a code is :attr:`label` (``Reason.ROD_REACH.label ==
    "rod_reach"``); :meth:`from_label` reads it back.
    """

    OK = 0
    ROD_REACH = 1  #: the rod cannot meet its rail (distance from A_i to the rail > L)
    RAIL_START = 2  #: the slider would sit before B_i + margin
    RAIL_END = 3  #: the slider would sit past D_i - margin
    U_JOINT_LIMIT = 4  #: universal joint at A_i deflected beyond its cone half-angle
    S_JOINT_LIMIT = 5  #: spherical joint at C_i deflected beyond its cone half-angle
    ROD_ROD_CLEARANCE = 6  #: two rods closer than one rod diameter
    ROD_STRUT_CLEARANCE = 7  #: a rod closer to the strut than the sum of the radii
    TYPE1_SINGULARITY = 8  #: kappa_I = L / |l_i . u_i| above the threshold
    TYPE2_SINGULARITY = 9  #: kappa_II = cond(K) above the threshold

    @property
    def label(self) -> str:
        """The name used in JSON and reports, e.g. ``"rail_end"``."""
        return self.name.lower()

    @classmethod
    def from_label(cls, label: str) -> Reason:
        """Inverse of :attr:`label`."""
        try:
            return cls[label.upper()]
        except KeyError:
            known = ", ".join(r.label for r in cls)
            raise ValueError(f"unknown reason {label!r}; known: {known}") from None


#: Colour of each limiting cause in the plots.
CAUSE_COLORS = {
    Reason.ROD_REACH: "tab:red",
    Reason.RAIL_START: "tab:orange",
    Reason.RAIL_END: "tab:brown",
    Reason.U_JOINT_LIMIT: "tab:purple",
    Reason.S_JOINT_LIMIT: "tab:pink",
    Reason.ROD_ROD_CLEARANCE: "tab:olive",
    Reason.ROD_STRUT_CLEARANCE: "tab:cyan",
    Reason.TYPE1_SINGULARITY: "tab:blue",
    Reason.TYPE2_SINGULARITY: "black",
}


@dataclass(frozen=True)
class WorkspaceLimits:
    """The configurable limits of :func:`evaluate_limits` (SI units).

    Attributes:
        rail_margin: Travel kept free at each rail end [m] (0).
        u_joint_max: Cone half-angle of the universal joints at A_i [rad] (45 deg);
            ``math.inf`` disables the check.
        s_joint_max: Cone half-angle of the spherical joints at C_i [rad] (30 deg,
            a common rod-end value); ``math.inf`` disables the check.
        rod_diameter: Rod diameter [m]; ``None``: the mechanism's
            ``params.rod_diameter``; 0 disables both clearance checks for rods.
        strut_diameter: Diameter of the central strut [m] (0.030, the strut of
            the description, :data:`pm_pin.psus.description.STRUT_RADIUS`); 0 with a rod
            diameter of 0 disables the rod-strut check.
        max_type1_condition: Threshold on kappa_I = L / |l_i . u_i| (100).
        max_type2_condition: Threshold on kappa_II = cond(K) (100).
    """

    rail_margin: float = 0.0
    u_joint_max: float = math.radians(45.0)
    s_joint_max: float = math.radians(30.0)
    rod_diameter: float | None = None
    strut_diameter: float = 2.0 * STRUT_RADIUS
    max_type1_condition: float = 100.0
    max_type2_condition: float = 100.0

    def __post_init__(self) -> None:
        for name in ("rail_margin", "strut_diameter"):
            v = float(getattr(self, name))
            if not (v >= 0.0 and math.isfinite(v)):
                raise ValueError(f"WorkspaceLimits.{name} must be finite and >= 0, got {v!r}")
        for name in ("u_joint_max", "s_joint_max"):  # a cone half-angle, or inf: no limit
            v = float(getattr(self, name))
            if not (0.0 <= v <= math.pi or v == math.inf):
                raise ValueError(
                    f"WorkspaceLimits.{name} must be a cone half-angle in [0, pi] rad (or inf "
                    f"for none), got {v!r}"
                )
        if self.rod_diameter is not None and not float(self.rod_diameter) >= 0.0:
            raise ValueError(f"WorkspaceLimits.rod_diameter must be >= 0, got {self.rod_diameter}")
        for name in ("max_type1_condition", "max_type2_condition"):
            v = float(getattr(self, name))
            if not v >= 1.0:
                raise ValueError(f"WorkspaceLimits.{name} must be >= 1, got {v!r}")

    @classmethod
    def unlimited(cls) -> WorkspaceLimits:
        """Only reach and rails (no end margin): joints, clearances and singularities off."""
        return cls(
            u_joint_max=math.inf,
            s_joint_max=math.inf,
            rod_diameter=0.0,
            strut_diameter=0.0,
            max_type1_condition=math.inf,
            max_type2_condition=math.inf,
        )

    def to_report(self, rod_diameter: float) -> dict[str, float | None]:
        """The limits in report units (mm, deg), keys carrying the unit; inf as ``None``."""

        def fin(v: float) -> float | None:
            return None if math.isinf(v) else round(v, 9)

        return {
            "rail_margin_mm": round(self.rail_margin * 1e3, 9),
            "u_joint_max_deg": fin(math.degrees(self.u_joint_max)),
            "s_joint_max_deg": fin(math.degrees(self.s_joint_max)),
            "rod_diameter_mm": round(rod_diameter * 1e3, 9),
            "strut_diameter_mm": round(self.strut_diameter * 1e3, 9),
            "max_type1_condition": fin(self.max_type1_condition),
            "max_type2_condition": fin(self.max_type2_condition),
        }


@dataclass(frozen=True)
class PoseLimits:
    """Everything :func:`evaluate_limits` finds for a batch of poses ``(...)``.

    Attributes:
        leg_reason: :class:`Reason` per leg, ``(..., 3)`` int8.
        reason: The pose's reason (highest precedence over its legs), ``(...)`` int8.
        leg: Leg 1..3 of ``reason``; 0 when the pose is reachable or type II singular.
        s: Slider travels [m] ``(..., 3)`` (NaN where the rod cannot reach).
        u_joint_angle: Deflection of the U joints [rad], ``(..., 3)``.
        s_joint_angle: Deflection of the S joints [rad], ``(..., 3)``.
        rod_rod_distance: Minimum distance [m] between rods (1,2), (2,3), (3,1), ``(..., 3)``.
        rod_strut_distance: Minimum distance [m] between rod i and the strut, ``(..., 3)``.
        type1_condition: kappa_I per leg, ``(..., 3)``.
        type2_condition: kappa_II = cond(K), ``(...)``.
        jacobian_condition: cond_2(J), ``(...)``.
    """

    leg_reason: IntArray
    reason: IntArray
    leg: IntArray
    s: FloatArray
    u_joint_angle: FloatArray
    s_joint_angle: FloatArray
    rod_rod_distance: FloatArray
    rod_strut_distance: FloatArray
    type1_condition: FloatArray
    type2_condition: FloatArray
    jacobian_condition: FloatArray

    @property
    def reachable(self) -> NDArray[np.bool_]:
        """True where no limit is violated, ``(...)``."""
        return self.reason == Reason.OK


@dataclass(frozen=True)
class _Chunk:
    leg_reason: IntArray  # (3, n)
    s: FloatArray  # (3, n)
    cos_u: FloatArray
    cos_s: FloatArray
    rod_rod: FloatArray  # (3, n)
    rod_strut: FloatArray  # (3, n)
    kappa1: FloatArray  # (3, n)
    kappa2: FloatArray  # (n,)
    kappa_j: FloatArray  # (n,)


class LimitEvaluator:
    """Vectorised limit checks of one mechanism with one set of :class:`WorkspaceLimits`.

    Build it once, call :meth:`evaluate` (rotation matrices) or :meth:`codes`
    (a lean pose-level answer) many times. All lengths in [m], angles in [rad].

    It is the paper's
    :class:`~pm_pin.orientation_workspace.protocol.OrientationEvaluator` (causes
    :class:`Reason`, the leg 1..3 that limits, kappa = cond(J)), so the searches of
    :mod:`pm_pin.orientation_workspace` run on it.
    """

    #: The cause codes of :meth:`codes` (the protocol's ``reasons``).
    reasons = Reason
    #: Plot colour per cause (the protocol's ``cause_colors``).
    cause_colors = CAUSE_COLORS

    def __init__(self, mech: MechanismLike, limits: WorkspaceLimits | None = None) -> None:
        self.limits = lim = WorkspaceLimits() if limits is None else limits
        g = mech.geometry
        L = np.asarray(g.rod_lengths, dtype=float)  # per leg (as built; the design's L)
        self.L = L[:, None]  # (3 legs, 1)
        self.branch = np.asarray(mech.params.ik_branch, dtype=float)[:, None]  # (3, 1)
        self.rail_length = np.asarray(g.rail_length, dtype=float)[:, None]
        self.rod_diameter = float(
            mech.params.rod_diameter if lim.rod_diameter is None else lim.rod_diameter
        )
        self.h1 = float(mech.params.h1)
        self.h2 = float(g.center[2] - self.h1)
        u = np.asarray(g.rail_unit, dtype=float)
        a = np.asarray(g.a, dtype=float)
        B = np.asarray(g.B, dtype=float)
        c = np.asarray(g.center, dtype=float) - B  # c_i = O1 - B_i
        # Home rod directions l_i^0 = a_i + c_i - s_i^0 u_i.
        t0 = np.einsum("ij,ij->i", u, a + c)
        disc0 = t0**2 - np.einsum("ij,ij->i", a + c, a + c) + L**2
        s0 = t0 + self.branch[:, 0] * np.sqrt(disc0)
        l0 = a + c - s0[:, None] * u
        # Rows of W: t_i (3), q-part of disc_i (3), r_i (3 x 3), R l0_i (3 x 3), over vec(R).
        W = np.zeros((24, 9))
        for i in range(3):
            W[i] = np.kron(u[i], a[i])
            W[3 + i] = -2.0 * np.kron(c[i], a[i])
            for k in range(3):
                W[6 + 3 * i + k, 3 * k : 3 * k + 3] = a[i]
                W[15 + 3 * i + k, 3 * k : 3 * k + 3] = l0[i]
        self._W = W
        self._t0 = np.einsum("ij,ij->i", u, c)[:, None]
        self._d0 = (L**2 - np.einsum("ij,ij->i", a, a) - np.einsum("ij,ij->i", c, c))[:, None]
        self._u = u[:, :, None]  # (3 legs, 3 comps, 1)
        self._c = c[:, :, None]
        self._B = B[:, :, None]
        self._l0 = l0[:, :, None]
        self._cos_u_min = math.cos(lim.u_joint_max) if lim.u_joint_max < math.pi else -2.0
        self._cos_s_min = math.cos(lim.s_joint_max) if lim.s_joint_max < math.pi else -2.0
        # disc_i < (L / kappa_max)^2 <=> kappa_I > kappa_max
        self._disc_min = ((L / lim.max_type1_condition) ** 2)[:, None]
        self.home_s = s0
        #: Sign of det K at home: the working mode ends where it changes (a type II
        #: singularity), whatever the condition-number threshold.
        self.home_det_sign = float(np.sign(np.linalg.det(np.cross(a, l0))))

    # ------------------------------------------------------------------ core
    def _chunk(self, X: FloatArray, lean: bool = False) -> _Chunk:
        """All checks for the poses whose vec(R) are the columns of ``X`` (9, n).

        With ``lean``, the clearance and conditioning checks (codes 6-9) run only
        on the poses that passed codes 1-5 in every leg: elsewhere they cannot
        change the pose's reason. Their diagnostics are then NaN there.
        """
        lim = self.limits
        L = self.L
        n = X.shape[1]
        Y = self._W @ X  # (24, n)
        t = Y[0:3] + self._t0
        disc = t * t + Y[3:6] + self._d0
        reach_fail = disc < 0.0
        np.maximum(disc, 0.0, out=disc)
        root = np.sqrt(disc)  # = |l_i . u_i|
        s = t + self.branch * root
        r = Y[6:15].reshape(3, 3, -1)  # (leg, comp, n)
        Rl0 = Y[15:24].reshape(3, 3, -1)
        l = r + self._c - s[:, None, :] * self._u  # rod vectors A_i - C_i
        inv_L2 = 1.0 / (L * L)
        cos_u = _dot3(l, Rl0) * inv_L2
        cos_s = _dot3(l, self._l0) * inv_L2

        code = np.zeros(s.shape, dtype=np.int8)
        np.copyto(code, Reason.S_JOINT_LIMIT, where=cos_s < self._cos_s_min)
        np.copyto(code, Reason.U_JOINT_LIMIT, where=cos_u < self._cos_u_min)
        np.copyto(code, Reason.RAIL_END, where=s > self.rail_length - lim.rail_margin)
        np.copyto(code, Reason.RAIL_START, where=s < lim.rail_margin)
        np.copyto(code, Reason.ROD_REACH, where=reach_fail)

        if lean:
            idx = np.flatnonzero(~np.any(code, axis=0))
            if idx.size == n:
                idx = None  # type: ignore[assignment]
        else:
            idx = None  # type: ignore[assignment]
        if idx is None:
            rs, ls, ss, roots, discs = r, l, s, root, disc
        else:
            rs, ls = r[:, :, idx], l[:, :, idx]
            ss, roots, discs = s[:, idx], root[:, idx], disc[:, idx]
        C = self._B + ss[:, None, :] * self._u  # slider points (leg, comp, m)
        # rod-rod: pairs (0, 1), (1, 2), (2, 0) (rods of as-built lengths differ by
        # tenths of a mm: the pair's first length stands for both, a negligible error)
        nxt = [1, 2, 0]
        rod_rod = _segment_distance_equal(C, ls, C[nxt], ls[nxt], L * L)
        # rod-strut: strut from P0 = (0, 0, h1) along d2 = (0, 0, h2)
        rod_strut = _segment_to_z_segment(C, ls, self.h1, self.h2, L * L)
        kappa1, kappa2, kappa_j, det = self._conditions(rs, ls, roots)

        code2 = np.zeros(ss.shape, dtype=np.int8)
        type2 = (kappa2 > lim.max_type2_condition) | (det * self.home_det_sign <= 0.0)
        np.copyto(code2, Reason.TYPE2_SINGULARITY, where=type2[None])
        np.copyto(code2, Reason.TYPE1_SINGULARITY, where=discs < self._disc_min)
        strut_gap = 0.5 * (self.rod_diameter + lim.strut_diameter)
        if strut_gap > 0.0:
            np.copyto(code2, Reason.ROD_STRUT_CLEARANCE, where=rod_strut < strut_gap)
        if self.rod_diameter > 0.0:
            pf = rod_rod < self.rod_diameter
            np.copyto(code2, Reason.ROD_ROD_CLEARANCE, where=pf | pf[[2, 0, 1]])
        if idx is None:
            np.copyto(code, code2, where=code == 0)
        else:
            code[:, idx] = code2
            rod_rod, rod_strut, kappa1 = (
                _scatter(v, idx, (3, n)) for v in (rod_rod, rod_strut, kappa1)
            )
            kappa2, kappa_j = (_scatter(v, idx, (n,)) for v in (kappa2, kappa_j))
        s[reach_fail] = np.nan
        return _Chunk(code, s, cos_u, cos_s, rod_rod, rod_strut, kappa1, kappa2, kappa_j)

    def _conditions(
        self, r: FloatArray, l: FloatArray, root: FloatArray
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """kappa_I (3, m), kappa_II = cond(K) (m,), cond(J) (m,) and det K (m,) from r_i,
        l_i, |l_i . u_i|."""
        # K = r x l and its Gram matrix; J = D^-1 K with D = diag(l . u), |l . u| = root
        K0 = r[:, 1] * l[:, 2] - r[:, 2] * l[:, 1]
        K1 = r[:, 2] * l[:, 0] - r[:, 0] * l[:, 2]
        K2 = r[:, 0] * l[:, 1] - r[:, 1] * l[:, 0]
        g_d = K0 * K0 + K1 * K1 + K2 * K2  # (3, m): G_ii
        g01 = K0[0] * K0[1] + K1[0] * K1[1] + K2[0] * K2[1]
        g02 = K0[0] * K0[2] + K1[0] * K1[2] + K2[0] * K2[2]
        g12 = K0[1] * K0[2] + K1[1] * K1[2] + K2[1] * K2[2]
        det = (
            K0[0] * (K1[1] * K2[2] - K2[1] * K1[2])
            - K1[0] * (K0[1] * K2[2] - K2[1] * K0[2])
            + K2[0] * (K0[1] * K1[2] - K1[1] * K0[2])
        )
        absdet = np.abs(det)
        kappa2 = _cond_from_gram(g_d[0], g_d[1], g_d[2], g01, g02, g12, absdet)
        with np.errstate(divide="ignore", invalid="ignore"):
            w = 1.0 / root  # |D^-1| (the signs of D do not change singular values)
            kappa1 = self.L * w
            w01 = w[0] * w[1]
            wd = g_d * (w * w)
            kappa_j = _cond_from_gram(
                wd[0],
                wd[1],
                wd[2],
                g01 * w01,
                g02 * (w[0] * w[2]),
                g12 * (w[1] * w[2]),
                absdet * (w01 * w[2]),
            )
        kappa_j[~np.isfinite(kappa_j)] = np.inf
        return kappa1, kappa2, kappa_j, det

    @staticmethod
    def _pose_code(leg_reason: IntArray) -> tuple[IntArray, IntArray]:
        """Pose-level reason (highest precedence over legs) and its leg 1..3 (0: none/all)."""
        key = np.where(leg_reason == 0, np.int8(127), leg_reason)
        idx = np.argmin(key, axis=0)
        code = np.take_along_axis(key, idx[None, :], axis=0)[0]
        leg = (idx + 1).astype(np.int8)
        code[code == 127] = 0
        leg[(code == 0) | (code == Reason.TYPE2_SINGULARITY)] = 0
        return code.astype(np.int8), leg

    def _columns(self, R: ArrayLike) -> tuple[FloatArray, tuple[int, ...]]:
        M = validate.rotations(R, "R")
        shape = M.shape[:-2]
        return np.ascontiguousarray(M.reshape(-1, 9).T), shape

    def codes(self, R: ArrayLike) -> tuple[IntArray, IntArray, FloatArray]:
        """Lean pose-level answer: ``(reason, leg, jacobian_condition)``, each ``(...)``.

        ``jacobian_condition`` is NaN where the pose is not reachable.
        """
        X, shape = self._columns(R)
        n = X.shape[1]
        reason = np.empty(n, dtype=np.int8)
        leg = np.empty(n, dtype=np.int8)
        kj = np.empty(n)
        for lo in range(0, n, CHUNK):
            hi = min(n, lo + CHUNK)
            ch = self._chunk(X[:, lo:hi], lean=True)
            reason[lo:hi], leg[lo:hi] = self._pose_code(ch.leg_reason)
            kj[lo:hi] = np.where(reason[lo:hi] == 0, ch.kappa_j, np.nan)
        return reason.reshape(shape), leg.reshape(shape), kj.reshape(shape)

    def codes_columns(
        self, X: FloatArray, lean: bool = True
    ) -> tuple[IntArray, IntArray, FloatArray]:
        """:meth:`codes` of the poses whose row-major vec(R) are the columns of ``X`` (9, n),
        in one chunk and unchecked (the grid scan builds them exactly); ``lean`` as
        :meth:`_chunk`'s (False: every check on every pose, the same codes)."""
        ch = self._chunk(X, lean=lean)
        code, leg = self._pose_code(ch.leg_reason)
        return code, leg, np.where(code == 0, ch.kappa_j, np.nan)

    def limits_report(self) -> dict[str, float | None]:
        """The limits checked, in report units (:meth:`WorkspaceLimits.to_report`)."""
        return self.limits.to_report(self.rod_diameter)

    def evaluate(self, R: ArrayLike) -> PoseLimits:
        """All checks and diagnostics for orientations ``(..., 3, 3)`` (see the module doc)."""
        X, shape = self._columns(R)
        n = X.shape[1]
        parts = [self._chunk(X[:, lo : lo + CHUNK]) for lo in range(0, max(n, 1), CHUNK)]

        def cat(name: str) -> Any:
            return np.concatenate([getattr(p, name) for p in parts], axis=-1)

        leg_reason = cat("leg_reason")
        reason, leg = self._pose_code(leg_reason)

        def legs(v: Any) -> Any:
            return np.moveaxis(v, 0, -1).reshape(*shape, 3)

        return PoseLimits(
            leg_reason=legs(leg_reason),
            reason=reason.reshape(shape),
            leg=leg.reshape(shape),
            s=legs(cat("s")),
            u_joint_angle=legs(np.arccos(np.clip(cat("cos_u"), -1.0, 1.0))),
            s_joint_angle=legs(np.arccos(np.clip(cat("cos_s"), -1.0, 1.0))),
            rod_rod_distance=legs(cat("rod_rod")),
            rod_strut_distance=legs(cat("rod_strut")),
            type1_condition=legs(cat("kappa1")),
            type2_condition=cat("kappa2").reshape(shape),
            jacobian_condition=cat("kappa_j").reshape(shape),
        )


def _dot3(a: FloatArray, b: FloatArray) -> FloatArray:
    """Dot product over the component axis of (leg, comp, n) arrays: (leg, n)."""
    return a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1] + a[:, 2] * b[:, 2]


def _scatter(v: FloatArray, idx: NDArray[np.intp], shape: tuple[int, ...]) -> FloatArray:
    out = np.full(shape, np.nan)
    out[..., idx] = v
    return out


def _segment_distance_equal(
    P: FloatArray, d1: FloatArray, Q: FloatArray, d2: FloatArray, L2: float
) -> FloatArray:
    """Minimum distance [m] between segments P + s d1 and Q + t d2, s, t in [0, 1].

    Both segments have squared length ``L2``; arrays are (batch, 3 comps, n). The
    clamped closest-point solution of Ericson (Real-Time Collision Detection, 5.1.9).
    """
    rr = P - Q
    b = _dot3(d1, d2)
    c = _dot3(d1, rr)
    f = _dot3(d2, rr)
    inv = 1.0 / L2
    denom = L2 * L2 - b * b
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(denom > 1e-12 * L2 * L2, (b * f - c * L2) / denom, 0.0)
    np.clip(s, 0.0, 1.0, out=s)
    t = (b * s + f) * inv
    s = np.where(t < 0.0, -c * inv, np.where(t > 1.0, (b - c) * inv, s))
    np.clip(s, 0.0, 1.0, out=s)
    np.clip(t, 0.0, 1.0, out=t)
    dv = rr + s[:, None, :] * d1 - t[:, None, :] * d2
    return np.sqrt(_dot3(dv, dv))


def _segment_to_z_segment(
    P: FloatArray, d1: FloatArray, z0: float, h: float, L2: float
) -> FloatArray:
    """Minimum distance [m] between segments P + s d1 (|d1|^2 = L2) and (0, 0, z0 + t h)."""
    rx, ry = P[:, 0], P[:, 1]
    rz = P[:, 2] - z0
    e = h * h
    b = h * d1[:, 2]
    c = d1[:, 0] * rx + d1[:, 1] * ry + d1[:, 2] * rz
    f = h * rz
    denom = L2 * e - b * b
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(denom > 1e-12 * L2 * e, (b * f - c * e) / denom, 0.0)
    np.clip(s, 0.0, 1.0, out=s)
    t = (b * s + f) / e
    inv = 1.0 / L2
    s = np.where(t < 0.0, -c * inv, np.where(t > 1.0, (b - c) * inv, s))
    np.clip(s, 0.0, 1.0, out=s)
    np.clip(t, 0.0, 1.0, out=t)
    dx = rx + s * d1[:, 0]
    dy = ry + s * d1[:, 1]
    dz = rz + s * d1[:, 2] - t * h
    return np.sqrt(dx * dx + dy * dy + dz * dz)


def evaluate_limits(
    mech: MechanismLike, R: ArrayLike, limits: WorkspaceLimits | None = None
) -> PoseLimits:
    """Check every limit of the module docstring for orientations ``R`` ``(..., 3, 3)``.

    Example::

        res = evaluate_limits(Mechanism(), tilt_torsion(0.0, np.radians(30), 0.0))
        Reason(int(res.reason)).label      # "ok", or the limiting cause
    """
    return LimitEvaluator(mech, limits).evaluate(R)
