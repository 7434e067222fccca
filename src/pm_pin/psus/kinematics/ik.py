"""Inverse kinematics in closed form (paper eq. 4-6), batched.

With c_i = O1 - B_i, the foot E_i of the perpendicular from A_i on rail i is at
t_i = u_i . (r_i + c_i) = |B_iE_i| (eq. 5), the squared distance from A_i to B_i is
q_i = |r_i + c_i|^2, and Pythagoras (eq. 6) gives

    s_i = t_i + b_i sqrt(L^2 - (q_i - t_i^2)),   b_i = -1 (paper) or +1.

Both t_i and q_i are affine in the nine entries of R, so a batch of poses is a few sums
of products followed by a square root: one pass of the compiled kernel
(``pmc_psus_ik_batch``), or numpy a cache-sized chunk at a time (the reference, and the
fallback without the compiled core; the two agree to 1e-12 m).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Literal, overload

import numpy as np
from numpy.typing import ArrayLike

from pm_pin import validate
from pm_pin.core.psus import BATCH_CHECK, BATCH_DONE, BATCH_NOT_FINITE, BATCH_UNREACHABLE
from pm_pin.errors import InvalidArgument, UnreachablePose
from pm_pin.psus.kinematics.results import (
    _REASON,
    BoolArray,
    FloatArray,
    IKResult,
    LegStatus,
    _as_rotations,
    _first_index,
)

if TYPE_CHECKING:  # pragma: no cover
    from pm_pin.core.psus import PsusKernel
    from pm_pin.psus.geometry import Geometry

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


def home_det_sign(geometry: Geometry, branch: tuple[int, int, int] | FloatArray) -> int:
    """Sign of det K at the home pose (R = I) with the IK ``branch`` (the working mode),
    0 where that pose does not assemble (a rod short of its rail, a slider off it)."""
    g = geometry
    c = g.center - g.B
    p = g.a + c  # A_i - B_i at R = I
    t = np.einsum("ij,ij->i", g.rail_unit, p)
    disc = g.rod_lengths**2 - np.einsum("ij,ij->i", p, p) + t * t
    if not np.all(disc >= 0.0):
        return 0
    s = t + np.asarray(branch, dtype=float) * np.sqrt(disc)
    if not (np.all(s >= -1e-12) and np.all(s <= g.rail_length + 1e-12)):
        return 0
    w = s[:, None] * g.rail_unit - c  # C_i - O1
    det = float(np.linalg.det(np.cross(w, g.a)))  # rows w_i x r_i
    return int(np.sign(det)) if math.isfinite(det) else 0


class IKMixin:
    """The inverse kinematics of :class:`~pm_pin.psus.closed_form.ClosedFormKinematics`."""

    geometry: Geometry
    branch: FloatArray
    L: FloatArray
    _Mt: FloatArray
    _cols: list[int]
    _t0: FloatArray
    _d0: FloatArray
    _kernel: PsusKernel | None

    def _t_disc_rows(self, XT: FloatArray, finite: bool = False) -> tuple[FloatArray, FloatArray]:
        """t [m] and disc [m^2] as (3, m) rows for XT (9, m), a row-major R per column.

        The expressions of the compiled batch IK: per row, the products of the
        coefficients and the entries of R summed left to right, then t0; disc =
        (t t + w) + d0. Columns of zeros are left out, which changes no sum of finite
        numbers; so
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

        The contract of the compiled ``pmc_psus_ik_batch``
        (:meth:`pm_pin.core.psus.PsusKernel.ik_batch`), its results to 1e-12 m, a
        cache-sized chunk (:data:`IK_CHUNK` poses) at a time: with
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
                return BATCH_CHECK, lo
            if not np.isfinite(XT).all():
                return BATCH_NOT_FINITE, lo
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
                    return BATCH_UNREACHABLE, lo + int(np.argmax(pose_bad))
                s[:, pose_bad] = np.nan
            if ok is not None:
                ok[lo:hi] = True if bad is None else ~pose_bad
            out[lo:hi] = s.T
        return BATCH_DONE, stop

    def _ik_batch(
        self, M: FloatArray, b: FloatArray, check: bool, mask: bool, compiled: bool = True
    ) -> tuple[FloatArray, BoolArray | None]:
        """The batch IK of :meth:`ik`: travels (..., 3) [m] and, with ``mask``, validity (...).

        One pass over the poses by the compiled kernel where the backend is ``"c"`` and
        ``compiled`` is set, else by :meth:`_ik_rows`; the two agree to 1e-12 m. A pose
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
        kernel = self._kernel if compiled else None

        def run(start: int, stop: int, chk: bool) -> tuple[int, int]:
            if kernel is None:
                return self._ik_rows(X, start, stop, b, chk, out, ok)
            if X.flags.c_contiguous:
                return kernel.ik_batch(X, b, start, stop, chk, out, ok)
            for lo in range(start, stop, IK_CHUNK):  # a strided view: a chunk at a time
                hi = min(stop, lo + IK_CHUNK)
                part = None if ok is None else ok[lo:hi]
                Xc = np.ascontiguousarray(X[lo:hi])
                code, p = kernel.ik_batch(Xc, b, 0, hi - lo, chk, out[lo:hi], part)
                if code != BATCH_DONE:
                    return code, lo + p
            return BATCH_DONE, stop

        pos = 0
        while pos < n:
            code, p = run(pos, n, check)
            if code == BATCH_CHECK:  # the exact check, on the chunk, then on all for the index
                hi = min(n, p + IK_CHUNK)
                try:
                    validate.rotations(X[p:hi].reshape(-1, 3, 3), "R")
                except InvalidArgument:
                    validate.rotations(M, "R")
                code, p = run(p, hi, False)
                if code == BATCH_DONE:
                    pos = hi
                    continue
            if code == BATCH_DONE:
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

        One pass over the poses, compiled on the ``"c"`` backend (:attr:`backend`),
        else in numpy chunks; the two give the same masks and errors and travels to
        1e-12 m, and need no memory beyond the result (numpy: about 2 MB of chunk
        temporaries).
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
