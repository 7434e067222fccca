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

Both t_i and q_i are affine in the nine entries of R, so a batch of poses is a
few sums of products followed by a square root.

**Velocities.** Differentiating |l_i|^2 = L^2 with dA_i/dt = omega x r_i gives

    (l_i . u_i) ds_i/dt = (r_i x l_i) . omega,   i.e.   D ds/dt = K omega,

so J = D^-1 K with D = diag(l_i . u_i) and K the matrix of rows (r_i x l_i)^T.
Type I (serial) singularities are D_ii = 0: rod i perpendicular to its rail,
where the two IK branches meet (the workspace boundary). Type II (parallel)
singularities are det K = 0: the platform can turn about the null vector of K
with the sliders locked. We measure them with dimensionless numbers:
``kappa_I,i = L / |l_i . u_i|`` and ``kappa_II = cond(K / (R L))``.

**Forward kinematics.** See :meth:`ClosedFormKinematics.fk_all` for how every
real assembly mode is found and why none is missed, and
:meth:`ClosedFormKinematics.fk` for the continuation from a guess.

The code lives in :mod:`pm_pin.psus.kinematics` by concept (``ik``, ``singularity``,
``newton``, ``continuation``, ``fk``, ``fk_all``, ``results``); the kernels run in the
compiled core (``pm_pin/core/pmc_psus.c``) or in numpy, as ``backend`` says
(:mod:`pm_pin.psus.kinematics.backend`). This module puts them together and keeps the
import path of every public name.
"""

from __future__ import annotations

import math

import numpy as np

from pm_pin.psus.geometry import Geometry
from pm_pin.psus.kinematics.backend import Backend, kernel_for, resolve_backend
from pm_pin.psus.kinematics.continuation import ContinuationMixin
from pm_pin.psus.kinematics.fk import FKMixin
from pm_pin.psus.kinematics.fk_all import FKAllMixin
from pm_pin.psus.kinematics.ik import IK_CHUNK, IKMixin, home_det_sign
from pm_pin.psus.kinematics.newton import NewtonMixin
from pm_pin.psus.kinematics.results import (
    DEFAULT_FK_MAX_CONDITION,
    DEFAULT_MAX_CONDITION,
    FK_TOL,
    AssemblyMode,
    BoolArray,
    FloatArray,
    IKResult,
    LegStatus,
    SingularityReport,
)
from pm_pin.psus.kinematics.singularity import SingularityMixin

__all__ = [
    "DEFAULT_FK_MAX_CONDITION",
    "DEFAULT_MAX_CONDITION",
    "FK_TOL",
    "IK_CHUNK",
    "AssemblyMode",
    "BoolArray",
    "ClosedFormKinematics",
    "FloatArray",
    "IKResult",
    "LegStatus",
    "SingularityReport",
]


class ClosedFormKinematics(
    IKMixin, SingularityMixin, NewtonMixin, ContinuationMixin, FKMixin, FKAllMixin
):
    """Closed-form kinematics of one mechanism geometry.

    Args:
        geometry: The anchor points and rails.
        branch: Default IK branch per leg (-1: paper's eq. 6; +1: the other root).
        backend: ``"auto"`` (the compiled kernel where it is built), ``"c"`` (it, or
            :class:`~pm_pin.errors.InvalidArgument` where it is not) or ``"python"``
            (numpy); :attr:`backend` says which runs.
    """

    def __init__(
        self,
        geometry: Geometry,
        branch: tuple[int, int, int] = (-1, -1, -1),
        backend: Backend = "auto",
    ) -> None:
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
        self._t0 = np.einsum("ij,ij->i", g.rail_unit, c)
        self._d0 = self.L**2 - np.einsum("ij,ij->i", g.a, g.a) - np.einsum("ij,ij->i", c, c)
        self._platform_radius = float(np.mean(np.linalg.norm(g.a, axis=1)))
        # Frame of anchors 1, 2 for rebuilding R from the images of a_1 and a_2, and
        # anchor 3 in it: a_3 = lambda a_1 + mu a_2 + nu a_1 x a_2 (nu = 0 when the
        # anchors are coplanar with O1, as designed; an as-built anchor need not be).
        n = np.cross(g.a[0], g.a[1])
        A3 = np.stack([g.a[0], g.a[1], n], axis=1)
        self._lam, self._mu, self._nu = (float(x) for x in np.linalg.solve(A3, g.a[2]))
        self._Ainv = np.linalg.inv(A3)
        # Plain-float copies for the continuation and fk_all (3-vectors: no numpy).
        self._Bf = g.B.tolist()
        self._uf = g.rail_unit.tolist()
        self._af = g.a.tolist()
        self._Of = g.center.tolist()
        self._Lf = self.L.tolist()
        self._a2f = [float(v @ v) for v in g.a]
        self._a12f = float(g.a[0] @ g.a[1])
        self._Ainvf = self._Ainv.tolist()
        self._smax = [float(x) + 1e-9 for x in g.rail_length]
        #: |a_i| [m], a hair up, and c_i = O1 - B_i [m] as plain floats (continuation FK)
        self._a_normf = tuple(math.sqrt(x) * (1.0 + 1e-12) for x in self._a2f)
        self._cf = c.tolist()
        #: Sign of det K at the home pose in the working mode (0 if not assemblable).
        self.home_det_sign = home_det_sign(g, self.branch)
        #: ``"c"`` (the compiled kernel) or ``"python"`` (numpy): see :attr:`backend`.
        self._backend = resolve_backend(backend)
        self._kernel = kernel_for(g, branch, self.home_det_sign) if self._backend == "c" else None

    @property
    def backend(self) -> str:
        """Which code runs the kinematics: ``"c"`` (the compiled core's 3-PSU/S kernel:
        batch IK, single-pose and batch FK, ``fk_all``'s polish) or ``"python"`` (numpy,
        the reference; the two agree to 1e-12)."""
        return self._backend
