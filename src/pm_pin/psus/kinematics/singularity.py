"""Velocities and singularities: the actuation Jacobian, type I and type II conditioning.

Differentiating |l_i|^2 = L^2 with dA_i/dt = omega x r_i gives

    (l_i . u_i) ds_i/dt = (r_i x l_i) . omega,   i.e.   D ds/dt = K omega,

so J = D^-1 K with D = diag(l_i . u_i) and K the matrix of rows (r_i x l_i)^T.
Type I (serial) singularities are D_ii = 0: rod i perpendicular to its rail, where
the two IK branches meet (the workspace boundary). Type II (parallel) singularities
are det K = 0: the platform can turn about the null vector of K with the sliders
locked. Measured by ``kappa_I,i = L / |l_i . u_i|`` and ``kappa_II = cond(K / (R L))``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Literal, overload

import numpy as np
from numpy.typing import ArrayLike

from pm_pin import validate
from pm_pin.errors import InvalidArgument, SingularConfiguration
from pm_pin.psus.kinematics.results import (
    DEFAULT_MAX_CONDITION,
    BoolArray,
    FloatArray,
    SingularityReport,
    _as_rotations,
    _as_travels,
    _first_index,
    _max_condition,
)

if TYPE_CHECKING:  # pragma: no cover
    from pm_pin.psus.geometry import Geometry


class SingularityMixin:
    """Jacobians and singularities of :class:`~pm_pin.psus.closed_form.ClosedFormKinematics`."""

    geometry: Geometry
    L: FloatArray
    _c: FloatArray
    _platform_radius: float
    _L_design: float

    if TYPE_CHECKING:  # pragma: no cover

        def ik(self, R: ArrayLike, *args: object, **kwargs: object) -> FloatArray: ...  # IKMixin's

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
