"""Every real assembly mode for given slider travels (``fk_all``), none missed.

Leg i closes when x_i = R a_i lies on a circle (the sphere |x| = |a_i| cut by the
plane w_i . x = k_i); eliminating the second circle's angle leaves a trigonometric
polynomial of degree 4 in the first's, a degree-8 polynomial whose roots (the
eigenvalues of its companion matrix) carry, by Bezout, every isolated mode. Each root
on the unit circle is polished by the backend's Newton (:meth:`NewtonMixin._newton`).
See :meth:`FKAllMixin.fk_all`.
"""

from __future__ import annotations

import functools
import math
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pm_pin.errors import InvalidArgument, NotAssemblable, SingularConfiguration
from pm_pin.psus.conditioning import cond3
from pm_pin.psus.kinematics.newton import NewtonResult, Rows, Vec3
from pm_pin.psus.kinematics.results import FK_TOL, AssemblyMode, FloatArray

if TYPE_CHECKING:  # pragma: no cover
    from pm_pin.psus.geometry import Geometry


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


class FKAllMixin:
    """``fk_all`` of :class:`~pm_pin.psus.closed_form.ClosedFormKinematics`."""

    geometry: Geometry
    branch: FloatArray
    home_det_sign: int
    _smax: list[float]
    _Bf: list[list[float]]
    _uf: list[list[float]]
    _af: list[list[float]]
    _Of: list[float]
    _Lf: list[float]
    _a2f: list[float]
    _a12f: float
    _Ainvf: list[list[float]]
    _lam: float
    _mu: float
    _nu: float

    if TYPE_CHECKING:  # pragma: no cover

        def _newton(
            self, s: list[float], R: Rows, tol: float, max_iter: int, first: Vec3 | None = None
        ) -> NewtonResult: ...

        def check_travels(self, s: ArrayLike, tol: float = 1e-9) -> FloatArray: ...

        def _check_assemblable_legs(self, s: FloatArray) -> None: ...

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
        # Plain floats from here: everything but the roots is 3-vectors.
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
        found: list[tuple[list[list[float]], NewtonResult]] = []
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
                out = self._newton(sl, guess, FK_TOL, 20)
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
        self, R: list[list[float]], out: NewtonResult, s: list[float]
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
