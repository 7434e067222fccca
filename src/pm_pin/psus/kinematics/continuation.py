"""Forward kinematics by continuation from the guess, each step certified.

``fk(s, guess)`` returns the pose reached by continuation from the guess's own
configuration (per leg the IK root of the guess on the side of s_i) along the straight
travel path to s: a predictor-corrector whose every step is proved, by a contraction
bound (:meth:`ContinuationMixin._certified`), to stay on the path's one continuous
branch with det K's sign, the IK branches and kappa_II <= the limit kept. The compiled
kernel runs the certificate of the whole path from the guess (``pmc_psus_fk``, the
servo loop's one call); this module is its reference and runs the path where that
fails, with the backend's Newton for the corrector (:meth:`NewtonMixin._newton`).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, NoReturn

import numpy as np

from pm_pin.errors import AssemblyModeChange
from pm_pin.psus.conditioning import cond3, sigma_extremes
from pm_pin.psus.kinematics.newton import NewtonResult, Rows, Vec3, rotation_angle
from pm_pin.psus.kinematics.results import FloatArray

if TYPE_CHECKING:  # pragma: no cover
    from pm_pin.psus.geometry import Geometry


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


class ContinuationMixin:
    """The continuation FK of :class:`~pm_pin.psus.closed_form.ClosedFormKinematics`."""

    geometry: Geometry
    _af: list[list[float]]
    _uf: list[list[float]]
    _cf: list[list[float]]
    _Lf: list[float]
    _smax: list[float]
    _a_normf: tuple[float, ...]

    if TYPE_CHECKING:  # pragma: no cover

        def _newton(
            self, s: list[float], R: Rows, tol: float, max_iter: int, first: Vec3 | None = None
        ) -> NewtonResult: ...

        def check_travels(self, s: object, tol: float = 1e-9) -> FloatArray: ...

        def _check_assemblable_legs(self, s: FloatArray) -> None: ...

        def fk_all(self, s: object, max_condition: float = 1e10) -> list[object]: ...

        def _explain_failure(
            self, v: FloatArray, out: NewtonResult, tol: float, it: int
        ) -> NoReturn: ...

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

    def _config_at(self, s: list[float], out: NewtonResult) -> _Config:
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

    def _track(
        self,
        s: list[float],
        c0: _Config,
        tol: float,
        max_iter: int,
        limit: float | None,
        plain: NewtonResult | None = None,
    ) -> NewtonResult:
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
            theta = rotation_angle(c0.R, plain.R)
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
            out = self._newton(target, c.R, tol, max_iter + 1, first)
            if out.R is None:
                cause = "newton"
            else:
                got = self._certify(c, target, rotation_angle(c.R, out.R), limit)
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
        out: NewtonResult | None,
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
