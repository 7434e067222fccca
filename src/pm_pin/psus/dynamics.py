"""Dynamics of the 3-PSU/S in closed form, on the generic constrained dynamics.

The generic engine (:mod:`pm_pin.chain.dynamics`) gives the actuator forces as
f = V^T rnea(q, v, a) for any q, v, a on the constraint manifold. For this
mechanism we compute q, v, a and V in closed form, batched over samples, from
the platform motion (R, omega, omega_dot): slider travels and rates from the
closed-form kinematics, the platform angles (the paper's X-Y-Z angles) and
their rates from omega = E(angles) d(angles)/dt, and the U-joint angles from
the rod direction in the platform frame, d = R^T (C_i - A_i) / L =
Q_i Rx(u1) Ry(u2) e_z (Q_i: the U-joint frame at home, read from the
Pinocchio model). Only the recursive Newton-Euler pass is done per sample, by
Pinocchio. The forces are slider forces [N], positive towards D_i; the tests
check them against the potential gradient, the power balance and Pinocchio's
own constrained forward dynamics.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from pm_pin import validate
from pm_pin.chain.dynamics import ChainDynamics, ForceProfile, SimulationResult
from pm_pin.errors import InvalidArgument
from pm_pin.psus.conditioning import cond3, cond_from_gram
from pm_pin.rotations import rotation_xyz

if TYPE_CHECKING:  # pragma: no cover
    from pm_pin.core.psus import MotionKernel
    from pm_pin.psus.closed_form import ClosedFormKinematics
    from pm_pin.psus.model import PsusModel
    from pm_pin.trajectory import OrientationTrajectory

FloatArray = NDArray[np.float64]
# the motion kernel's columns W_k = J^-1 e_k, and per leg the U-joint rows of V in
# factored form (n of u1, n of u2, g = r + ell): see Dynamics._ujoint_rows
_Cols = tuple[tuple[Any, Any, Any], ...]
_UFactors = list[tuple[Any, Any, Any, Any, Any, Any, Any, Any, Any]]
# E^-1 (omega to the angles' rates), its entries 00, 01, 02, 11, 12, 21, 22 (10, 20 are 0)
_EulerInv = tuple[Any, Any, Any, Any, Any, Any, Any]


@dataclass(frozen=True)
class RailFriction:
    """Friction of the slider on its rail, opposing the slider's motion.

    Attributes:
        viscous: Viscous coefficient [N s/m].
        coulomb: Coulomb (dry) friction force [N].
    """

    viscous: float = 0.0
    coulomb: float = 0.0

    def __post_init__(self) -> None:
        validate.number(self.viscous, "viscous", "N s/m", lo=0.0)
        validate.number(self.coulomb, "coulomb", "N", lo=0.0)

    def force(self, sdot: ArrayLike) -> FloatArray:
        """Extra actuator force [N] to overcome friction at slider rates ``sdot`` [m/s]."""
        v = np.asarray(sdot, dtype=float)
        return self.viscous * v + self.coulomb * np.sign(v)

    def force_one(self, sdot: float) -> float:
        """The same for one slider rate ``sdot`` [m/s], in plain floats [N]."""
        return self.viscous * sdot + self.coulomb * (
            1.0 if sdot > 0 else (-1.0 if sdot < 0 else 0.0)
        )


class _FloatMath:
    """The functions the motion kernel needs, on plain floats."""

    sqrt = staticmethod(math.sqrt)
    asin = staticmethod(math.asin)
    atan2 = staticmethod(math.atan2)
    cos = staticmethod(math.cos)
    sin = staticmethod(math.sin)

    @staticmethod
    def relu(x: float) -> float:
        return x if x > 0.0 else 0.0

    @staticmethod
    def clip1(x: float) -> float:
        return -1.0 if x < -1.0 else (1.0 if x > 1.0 else x)


_F64 = np.dtype(np.float64)


_ZERO3 = np.zeros(3)


def _c_rates(x: object) -> FloatArray | None:
    """omega or omega_dot of one motion for the compiled kernel (which checks that they
    are finite): a float (3,) array as it is, the scalar 0 as zeros; else None."""
    if type(x) is np.ndarray and x.shape == (3,) and x.dtype is _F64:
        return x
    if isinstance(x, int | float) and not isinstance(x, bool) and x == 0:
        return _ZERO3
    return None


def _plain3(x: object) -> list[float] | None:
    """omega or omega_dot of one motion as three finite floats, or None for the batch
    path (which checks and words the refusal): a float (3,) array or the scalar 0."""
    if type(x) is np.ndarray and x.shape == (3,) and x.dtype is _F64:
        vals: list[float] = x.tolist()
        # NaN or inf in an entry makes the sum NaN or inf (a finite sum that overflows
        # only sends the motion to the batch path)
        return vals if math.isfinite(vals[0] + vals[1] + vals[2]) else None
    if isinstance(x, int | float) and not isinstance(x, bool) and x == 0:
        return [0.0, 0.0, 0.0]
    return None


class _ArrayMath:
    """The same on (n,) arrays."""

    sqrt = staticmethod(np.sqrt)
    asin = staticmethod(np.arcsin)
    atan2 = staticmethod(np.arctan2)
    cos = staticmethod(np.cos)
    sin = staticmethod(np.sin)

    @staticmethod
    def relu(x: FloatArray) -> FloatArray:
        return np.maximum(x, 0.0)

    @staticmethod
    def clip1(x: FloatArray) -> FloatArray:
        return np.clip(x, -1.0, 1.0)


_FLOATS, _ARRAYS = _FloatMath(), _ArrayMath()


@dataclass(frozen=True)
class MotionState:
    """Joint-space state of the closed chain for a batch of platform motions.

    Attributes (N samples, nv = 12, coordinates in the Pinocchio model's order):
        q, v, a: Configuration, velocity, acceleration, (N, nv).
        V: Velocity map dq/dt = V ds/dt, (N, nv, 3).
        s, sdot, sddot: Slider travel [m], rate [m/s], acceleration [m/s^2], (N, 3).
    """

    q: FloatArray
    v: FloatArray
    a: FloatArray
    V: FloatArray
    s: FloatArray
    sdot: FloatArray
    sddot: FloatArray


def _bcast3(x: ArrayLike | float, shape: tuple[int, ...], what: str) -> FloatArray:
    """omega or omega_dot broadcast to the batch of R; the scalar 0 means rest."""
    arr = validate.finite_array(x, what, unit="rad/s" if what == "omega" else "rad/s^2")
    if arr.ndim == 0:
        if float(arr) != 0.0:
            raise InvalidArgument(
                what, f"must be a vector (..., 3) or the scalar 0, got {float(arr)}"
            )
        arr = np.zeros(3)
    if arr.shape[-1:] != (3,):
        raise InvalidArgument(what, f"must have shape (..., 3), got {arr.shape}")
    try:
        return np.broadcast_to(arr, (*shape, 3))
    except ValueError:
        raise InvalidArgument(
            what,
            f"has batch shape {arr.shape[:-1]}, which does not broadcast to the orientations' "
            f"{shape}",
        ) from None


class Dynamics:
    """Inverse and forward dynamics of one mechanism, in the paper's terms.

    It holds the generic constrained dynamics of its chain as :attr:`chain`
    (a :class:`~pm_pin.chain.dynamics.ChainDynamics`: efforts, motion, forward
    dynamics and simulation in joint terms q, v, a) rather than inheriting from
    it: its own :meth:`inverse_dynamics` takes the platform's motion (R, omega,
    omega_dot) and :meth:`simulate` the duration first and a start orientation,
    where the chain's take q and actuated rates (``dyn.chain.inverse_dynamics(q,
    qa_dot, qa_ddot)``, ``dyn.chain.simulate(q0, ...)``).

    Args:
        cm: Its Pinocchio model.
        kinematics: Its closed-form kinematics (same parameters).
    """

    def __init__(self, cm: PsusModel, kinematics: ClosedFormKinematics) -> None:
        #: The chain's generic dynamics (shares its pin.Data with this object).
        self.chain = ChainDynamics(cm)
        self.cm = cm
        self.model: pin.Model = self.chain.model
        self.data: pin.Data = self.chain.data
        self.nv: int = self.chain.nv
        self.idx_actuated = self.chain.idx_actuated
        self.kinematics = kinematics
        model = self.model
        self.idx_s = np.asarray(cm.idx_actuated)
        self.travel_offset = np.asarray(cm.travel_offset, dtype=float)
        self.idx_p = np.asarray(cm.idx_platform)
        self.idx_u = np.asarray(cm.idx_ujoint).reshape(3, 2)
        # U-joint frames at home in the platform frame, from the model itself
        Q = []
        for i in range(3):
            jid = self._joint_of_index(int(self.idx_u[i, 0]))
            Q.append(np.array(model.jointPlacements[jid].rotation))
        self._Q = np.array(Q)  # (3, 3, 3)
        g = kinematics.geometry
        self._B, self._u, self._a, self._O = g.B, g.rail_unit, g.a, g.center
        self._L = g.rod_length
        self._Ls = g.rod_lengths.tolist()  # each rod's length (as built; all L by design)
        # the compiled one-motion kernel (pm_pin.core.psus) on the "c" backend, made on
        # first use
        self._cmotion: MotionKernel | None = None
        self._cmotion_tried = False

    # ------------------------------------------- the chain's dynamics, in joint terms
    def efforts(self, q: FloatArray, v: FloatArray, a: FloatArray, V: FloatArray) -> FloatArray:
        """Slider forces [N] tau = V^T rnea(q, v, a) per sample (N, 3): the chain's
        :meth:`~pm_pin.chain.dynamics.ChainDynamics.efforts`."""
        return self.chain.efforts(q, v, a, V)

    def motion(
        self, q: ArrayLike, qa_dot: ArrayLike, qa_ddot: ArrayLike
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """v, a and V at q for slider-joint rates [m/s] and accelerations [m/s^2]: the
        chain's :meth:`~pm_pin.chain.dynamics.ChainDynamics.motion`."""
        return self.chain.motion(q, qa_dot, qa_ddot)

    def effective_inertia(self, q: ArrayLike) -> FloatArray:
        """Per slider, the load mass it feels at q [kg]: diag(V^T M V), the chain's
        :meth:`~pm_pin.chain.dynamics.ChainDynamics.effective_inertia`."""
        return self.chain.effective_inertia(q)

    def forward_dynamics(
        self, q: ArrayLike, v: ArrayLike, effort: ArrayLike, kp: float = 0.0, kd: float = 0.0
    ) -> FloatArray:
        """Joint accelerations (nv,) under slider forces ``effort`` [N] (3,): the chain's
        :meth:`~pm_pin.chain.dynamics.ChainDynamics.forward_dynamics` (Baumgarte gains
        ``kp`` [1/s^2], ``kd`` [1/s])."""
        return self.chain.forward_dynamics(q, v, effort, kp, kd)

    def _prepare_scalar(self) -> None:
        """Plain-float copies of the geometry for the motion kernel (built on first use)."""
        from pm_pin.psus.closed_form import DEFAULT_MAX_CONDITION

        g = self.kinematics.geometry
        self._sf_B = g.B.tolist()
        self._sf_u = g.rail_unit.tolist()
        self._sf_a = g.a.tolist()
        self._sf_O = g.center.tolist()
        # the rod direction's map's rows, Q_i[:, c] / L_i per leg i and column c
        self._sf_QL = [
            [tuple(Q[r][c] / L for r in range(3)) for c in range(3)]
            for Q, L in zip(self._Q.tolist(), self._Ls, strict=True)
        ]
        self._sf_rail = g.rail_length.tolist()
        self._sf_branch = [float(b) for b in self.kinematics.branch]
        self._sf_offset = self.travel_offset.tolist()
        self._sf_kmax = DEFAULT_MAX_CONDITION
        # q, v, a of one motion for rnea: one buffer, filled by one assignment
        self._sf_qva = np.zeros(3 * self.nv)
        self._sf_qva_rows = tuple(self._sf_qva.reshape(3, self.nv))
        self._sf_idx = (
            self.idx_s.tolist(),
            self.idx_p.tolist(),
            self.idx_u[:, 0].tolist(),
            self.idx_u[:, 1].tolist(),
        )
        i_s, _, i_u1, i_u2 = self._sf_idx
        # per leg: rod length, a_i, B_i, rail unit and branch (the legs stage)
        self._sf_legs0 = list(
            zip(self._Ls, self._sf_a, self._sf_B, self._sf_u, self._sf_branch, strict=True)
        )
        # per leg: rail unit and U-joint coordinates (the projection f = V^T tau)
        self._sf_proj = [(*u, j1, j2) for u, j1, j2 in zip(self._sf_u, i_u1, i_u2, strict=True)]
        # per leg: rail unit, Q_i / L, travel offset, slider and U-joint coordinates
        self._sf_legs = list(
            zip(self._sf_u, self._sf_QL, self._sf_offset, i_s, i_u1, i_u2, strict=True)
        )

    def _ensure_scalar(self) -> None:
        """Build the plain-float constants of the motion kernel if not yet built."""
        if not hasattr(self, "_sf_legs"):  # the last one _prepare_scalar sets
            self._prepare_scalar()

    def _motion_kernel(self) -> MotionKernel | None:
        """The compiled one-motion kernel (made on the first call) on the kinematics'
        ``"c"`` backend, else None (then the Python kernel runs)."""
        if not self._cmotion_tried:
            self._cmotion_tried = True
            if self.kinematics.backend == "c":
                from pm_pin.core.psus import MotionKernel, PsusDynStruct

                self._ensure_scalar()
                dyn = PsusDynStruct()
                kern = self.kinematics._kernel
                assert kern is not None
                dyn.g = kern.struct
                dyn.QL[:] = [x for QL in self._sf_QL for col in QL for x in col]
                dyn.offset[:] = self._sf_offset
                dyn.kmax = float(self._sf_kmax)
                dyn.nv = int(self.nv)
                dyn.js[:], dyn.jp[:], dyn.ju1[:], dyn.ju2[:] = self._sf_idx
                self._cmotion = MotionKernel(dyn, self._sf_qva)
        return self._cmotion

    @property
    def backend(self) -> str:
        """``"c"`` when the inverse dynamics of one motion runs the compiled kernel
        (:mod:`pm_pin.core.psus`, the kinematics' backend), else ``"python"``."""
        return "python" if self._motion_kernel() is None else "c"

    # The motion kernel: one set of formulas, run on plain floats (one motion, with
    # ``math``) or on (n,) arrays (a batch, with numpy; component-major: no (n, 3)
    # temporaries, no einsum or cross). Stage 1 gives the legs (travels, rod
    # vectors, K), which the callers check; stage 2 the rest.
    def _legs_stage(self, xp: Any, R9: tuple[Any, ...]) -> list[tuple[Any, ...]]:
        """Per leg: r = R a_i, ell = C_i - A_i, l.u, K row r x ell, s_i and disc_i."""
        if not hasattr(self, "_sf_legs"):  # the last one _prepare_scalar sets
            self._prepare_scalar()
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = R9
        Ox, Oy, Oz = self._sf_O
        sqrt, relu = xp.sqrt, xp.relu  # looked up once, not per leg
        legs = []
        for L, (ax, ay, az), (Bx, By, Bz), (ux, uy, uz), branch in self._sf_legs0:
            rx = r00 * ax + r01 * ay + r02 * az
            ry = r10 * ax + r11 * ay + r12 * az
            rz = r20 * ax + r21 * ay + r22 * az
            px, py, pz = Ox + rx - Bx, Oy + ry - By, Oz + rz - Bz  # A_i - B_i
            t = px * ux + py * uy + pz * uz
            disc = t * t - (px * px + py * py + pz * pz) + L * L
            s = t + branch * sqrt(relu(disc))
            ex, ey, ez = s * ux - px, s * uy - py, s * uz - pz
            lu = ex * ux + ey * uy + ez * uz
            kx, ky, kz = ry * ez - rz * ey, rz * ex - rx * ez, rx * ey - ry * ex
            legs.append((rx, ry, rz, ex, ey, ez, lu, kx, ky, kz, s, disc))
        return legs

    def _motion_stage(
        self,
        xp: Any,
        R9: tuple[Any, ...],
        w: Sequence[Any],
        wd: Sequence[Any],
        legs: list[tuple[Any, ...]],
    ) -> tuple[
        list[Any],
        list[Any],
        list[Any],
        _EulerInv,
        list[Any],
        list[Any],
        _Cols,
        _UFactors,
    ]:
        """q, v, a (nv entries), E^-1, sdot and sddot (3 entries).

        V, the velocity map (nv rows of 3 entries), comes in factored form: its
        platform rows are E^-1 W_k (see :meth:`_full_map`), with E^-1 [1] the map from
        omega to the angles' rates (its entries 00, 01, 02, 11, 12, 21, 22; the others
        are 0) and W_k = J^-1 e_k [rad/m] the platform's turn per rate of slider k; its
        slider rows are the identity and its U-joint rows are given by factors (see
        :meth:`_ujoint_rows`).
        """
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = R9
        w0, w1, w2 = w
        wd0, wd1, wd2 = wd
        # looked up once, not per use
        asin, atan2, cos, sin, clip1 = xp.asin, xp.atan2, xp.cos, xp.sin, xp.clip1
        (k00, k01, k02), (k10, k11, k12), (k20, k21, k22) = (
            legs[0][7:10],
            legs[1][7:10],
            legs[2][7:10],
        )
        # J = rows k_i / lu_i; J^-1 = K^-1 diag(lu), K^-1 = adj(K) / det K
        c00, c01, c02 = k11 * k22 - k12 * k21, k12 * k20 - k10 * k22, k10 * k21 - k11 * k20
        c10, c11, c12 = k21 * k02 - k22 * k01, k22 * k00 - k20 * k02, k20 * k01 - k21 * k00
        c20, c21, c22 = k01 * k12 - k02 * k11, k02 * k10 - k00 * k12, k00 * k11 - k01 * k10
        inv_det = 1.0 / (k00 * c00 + k01 * c01 + k02 * c02)
        lu0, lu1, lu2 = legs[0][6], legs[1][6], legs[2][6]
        # the columns W_k = J^-1 e_k (the platform's turn for a unit rate of slider k)
        Jcols = (
            (c00 * inv_det * lu0, c01 * inv_det * lu0, c02 * inv_det * lu0),
            (c10 * inv_det * lu1, c11 * inv_det * lu1, c12 * inv_det * lu1),
            (c20 * inv_det * lu2, c21 * inv_det * lu2, c22 * inv_det * lu2),
        )
        # platform angles (R = Rx Ry Rz) and omega = E th', E = [e_x, Rx e_y, Rx Ry e_z]
        al = atan2(-r12, r22)
        be = asin(clip1(r02))
        ga = atan2(-r01, r00)
        ca, sa, cb, sb = cos(al), sin(al), cos(be), sin(be)
        e3x, e3y, e3z = sb, -sa * cb, ca * cb
        # E^-1 rows: (e2 x e3, e3 x e1, e1 x e2) / det E with e1 = x, e2 = (0, ca, sa);
        # det E = cos(beta)
        icb = 1.0 / cb
        i00, i01, i02 = (ca * e3z - sa * e3y) * icb, sa * e3x * icb, -ca * e3x * icb
        i11, i12 = e3z * icb, -e3y * icb
        i21, i22 = -sa * icb, ca * icb

        thd0 = i00 * w0 + i01 * w1 + i02 * w2
        thd1 = i11 * w1 + i12 * w2
        thd2 = i21 * w1 + i22 * w2
        # E' th' = th1' (w_x x e2) + th2' (w_xy x e3), w_x = th0' e_x, w_xy = w_x + th1' e2
        c1y, c1z = -thd0 * sa, thd0 * ca
        wxy0, wxy1, wxy2 = thd0, thd1 * ca, thd1 * sa
        c2x = wxy1 * e3z - wxy2 * e3y
        c2y = wxy2 * e3x - wxy0 * e3z
        c2z = wxy0 * e3y - wxy1 * e3x
        bx = wd0 - thd2 * c2x
        by = wd1 - thd1 * c1y - thd2 * c2y
        bz = wd2 - thd1 * c1z - thd2 * c2z
        thdd0 = i00 * bx + i01 * by + i02 * bz
        thdd1 = i11 * by + i12 * bz
        thdd2 = i21 * by + i22 * bz

        nv = self.nv
        q: list[Any] = [0.0] * nv
        v: list[Any] = [0.0] * nv
        a: list[Any] = [0.0] * nv
        p0, p1, p2 = self._sf_idx[1]
        q[p0], q[p1], q[p2] = al, be, ga
        v[p0], v[p1], v[p2] = thd0, thd1, thd2
        a[p0], a[p1], a[p2] = thdd0, thdd1, thdd2
        sdot: list[Any] = [0.0, 0.0, 0.0]
        sddot: list[Any] = [0.0, 0.0, 0.0]
        ufac: _UFactors = []
        for i, (rx, ry, rz, ex, ey, ez, lu, kx, ky, kz, s, _) in enumerate(legs):
            (ux, uy, uz), QL, offset, js, ju1, ju2 = self._sf_legs[i]
            sd = (kx * w0 + ky * w1 + kz * w2) / lu
            # w x r, ell' = sd u - w x r, acc_r = wd x r + w x (w x r)
            wrx, wry, wrz = w1 * rz - w2 * ry, w2 * rx - w0 * rz, w0 * ry - w1 * rx
            edx, edy, edz = sd * ux - wrx, sd * uy - wry, sd * uz - wrz
            arx = wd1 * rz - wd2 * ry + w1 * wrz - w2 * wry
            ary = wd2 * rx - wd0 * rz + w2 * wrx - w0 * wrz
            arz = wd0 * ry - wd1 * rx + w0 * wry - w1 * wrx
            # sddot from d2/dt2 |ell|^2 = 0: ell . (s'' u - acc_r) + |ell'|^2 = 0
            sdd = ((ex * arx + ey * ary + ez * arz) - (edx * edx + edy * edy + edz * edz)) / lu
            eddx, eddy, eddz = sdd * ux - arx, sdd * uy - ary, sdd * uz - arz
            sdot[i], sddot[i] = sd, sdd
            q[js], v[js], a[js] = s - offset, sd, sdd
            # w x ell, w x ell', wd x ell, w x (w x ell)
            wex, wey, wez = w1 * ez - w2 * ey, w2 * ex - w0 * ez, w0 * ey - w1 * ex
            wedx, wedy, wedz = w1 * edz - w2 * edy, w2 * edx - w0 * edz, w0 * edy - w1 * edx
            dex, dey, dez = wd1 * ez - wd2 * ey, wd2 * ex - wd0 * ez, wd0 * ey - wd1 * ex
            wwex, wwey, wwez = w1 * wez - w2 * wey, w2 * wex - w0 * wez, w0 * wey - w1 * wex
            # the rod direction d in the U frame at home, M = Q_i^T R^T / L:
            # d = Q_i^T R^T ell / L = Rx(u1) Ry(u2) e_z, and its first two derivatives
            (a0, a1, a2), (b0, b1, b2), (c0, c1, c2) = QL  # Q_i columns / L
            m00 = a0 * r00 + a1 * r01 + a2 * r02
            m01 = a0 * r10 + a1 * r11 + a2 * r12
            m02 = a0 * r20 + a1 * r21 + a2 * r22
            m10 = b0 * r00 + b1 * r01 + b2 * r02
            m11 = b0 * r10 + b1 * r11 + b2 * r12
            m12 = b0 * r20 + b1 * r21 + b2 * r22
            m20 = c0 * r00 + c1 * r01 + c2 * r02
            m21 = c0 * r10 + c1 * r11 + c2 * r12
            m22 = c0 * r20 + c1 * r21 + c2 * r22
            d0 = m00 * ex + m01 * ey + m02 * ez
            y = m10 * ex + m11 * ey + m12 * ez
            z = m20 * ex + m21 * ey + m22 * ez
            xx, xy, xz = edx - wex, edy - wey, edz - wez
            dd0 = m00 * xx + m01 * xy + m02 * xz
            yd = m10 * xx + m11 * xy + m12 * xz
            zd = m20 * xx + m21 * xy + m22 * xz
            xx = eddx - dex - 2.0 * wedx + wwex
            xy = eddy - dey - 2.0 * wedy + wwey
            xz = eddz - dez - 2.0 * wedz + wwez
            ddd0 = m00 * xx + m01 * xy + m02 * xz
            ddd1 = m10 * xx + m11 * xy + m12 * xz
            ddd2 = m20 * xx + m21 * xy + m22 * xz
            u2 = asin(clip1(d0))
            cu2 = cos(u2)
            icu2 = 1.0 / cu2
            u2d = dd0 * icu2
            u2dd = (ddd0 + sin(u2) * u2d * u2d) * icu2
            rho2 = y * y + z * z
            irho2 = 1.0 / rho2
            num = z * yd - y * zd
            u1 = atan2(-y, z)
            u1d = -num * irho2
            u1dd = (y * ddd2 - z * ddd1) * irho2 + num * 2.0 * (y * yd + z * zd) * irho2 * irho2
            q[ju1], v[ju1], a[ju1] = u1, u1d, u1dd
            q[ju2], v[ju2], a[ju2] = u2, u2d, u2dd
            # U-joint rows of V: for a unit rate of slider k the platform turns at
            # W_k = J^-1 e_k and the rod end moves at e_k[i] u - W_k x r; the rod vector's
            # rate in the platform, less W_k x ell, is l_k = e_k[i] u - W_k x g with
            # g = r + ell. The rows' entries are n . l_k, with n = M_0 / cos(u2) for u2
            # (from d0' = cos(u2) u2') and n = (y M_2 - z M_1) / rho^2 for u1 (from
            # u1 = atan2(-y, z)); n . (g x W_k) = W_k . (n x g): entry k of a row is
            # (n x g) . W_k (+ n . u where k == i). Kept as (n of u1, n of u2, g).
            n1x = (y * m20 - z * m10) * irho2
            n1y = (y * m21 - z * m11) * irho2
            n1z = (y * m22 - z * m12) * irho2
            ufac.append(
                (n1x, n1y, n1z, m00 * icu2, m01 * icu2, m02 * icu2, rx + ex, ry + ey, rz + ez)
            )
        Einv = (i00, i01, i02, i11, i12, i21, i22)
        return q, v, a, Einv, sdot, sddot, Jcols, ufac

    def _full_map(self, Einv: _EulerInv, Jcols: _Cols, ufac: _UFactors) -> list[list[Any]]:
        """The velocity map V (nv rows of 3 entries) from the kernel's parts."""
        V: list[list[Any]] = [[0.0, 0.0, 0.0] for _ in range(self.nv)]
        for i, j in enumerate(self._sf_idx[0]):
            V[j][i] = 1.0
        i00, i01, i02, i11, i12, i21, i22 = Einv
        p0, p1, p2 = self._sf_idx[1]
        for k, (Wx, Wy, Wz) in enumerate(Jcols):  # the platform rows of V: E^-1 J^-1 e_k
            V[p0][k] = i00 * Wx + i01 * Wy + i02 * Wz
            V[p1][k] = i11 * Wy + i12 * Wz
            V[p2][k] = i21 * Wy + i22 * Wz
        self._ujoint_rows(V, Jcols, ufac)
        return V

    def _ujoint_rows(self, V: list[list[Any]], Jcols: _Cols, ufac: _UFactors) -> None:
        """Fill the U-joint rows of V from the kernel's factors: entry k of the row of n is
        (n x g) . W_k, plus n . u on the leg's own slider (k == i)."""
        for i, (n1x, n1y, n1z, n2x, n2y, n2z, gx, gy, gz) in enumerate(ufac):
            (ux, uy, uz), _, _, _, ju1, ju2 = self._sf_legs[i]
            for j, nx, ny, nz in ((ju1, n1x, n1y, n1z), (ju2, n2x, n2y, n2z)):
                hx, hy, hz = ny * gz - nz * gy, nz * gx - nx * gz, nx * gy - ny * gx
                row = V[j]
                for k, (Wx, Wy, Wz) in enumerate(Jcols):
                    row[k] = hx * Wx + hy * Wy + hz * Wz
                row[i] = row[i] + (nx * ux + ny * uy + nz * uz)

    def _state_one(
        self, R: list[list[float]], w: list[float], wd: list[float]
    ) -> (
        tuple[
            list[float],
            list[float],
            list[float],
            _EulerInv,
            list[float],
            _Cols,
            _UFactors,
        ]
        | None
    ):
        """q, v, a (nv,), E^-1, sdot, W_k and the U-joint factors of ONE motion (V in
        factored form: see :meth:`_motion_stage`), in plain floats.

        The motion kernel on floats (the "python" backend's one-motion path; the batch
        kernel on (1, 3) arrays would pay numpy's per-call cost many times over:
        benchmarks/dynamics.py times both). Returns None where the batch code must decide instead
        (it raises with the full message): a pose off a rail or unreachable, near
        a singularity (kappa above the kinematics' default threshold, as
        :meth:`ClosedFormKinematics.jacobian` checks) or at the angles' gimbal lock.
        """
        R9 = (*R[0], *R[1], *R[2])
        legs = self._legs_stage(_FLOATS, R9)
        kmax = self._sf_kmax
        for leg, L, rail in zip(legs, self._Ls, self._sf_rail, strict=True):
            lu, s, disc = leg[6], leg[10], leg[11]
            if not (disc >= 0.0 and 0.0 <= s <= rail and abs(lu) * kmax >= L):
                return None  # unreachable, off the rail, or kappa_I = L / |l.u| too large
        K = (legs[0][7:10], legs[1][7:10], legs[2][7:10])
        (k00, k01, k02), (k10, k11, k12), (k20, k21, k22) = K
        det = k00 * (k11 * k22 - k12 * k21) + k01 * (k12 * k20 - k10 * k22)
        det += k02 * (k10 * k21 - k11 * k20)
        if det == 0.0 or not math.isfinite(det):
            return None
        fro2 = k00 * k00 + k01 * k01 + k02 * k02 + k10 * k10 + k11 * k11 + k12 * k12
        fro2 += k20 * k20 + k21 * k21 + k22 * k22
        # kappa_II = cond(K) <= |K|_F^3 / |det K|: the bound decides most poses
        if fro2 * math.sqrt(fro2) > kmax * abs(det) and cond3(K, det) > kmax:
            return None
        if math.hypot(R9[0], R9[1]) < 1e-9:
            return None  # gimbal lock of the X-Y-Z angles
        q, v, a, Einv, sdot, _, Jcols, ufac = self._motion_stage(_FLOATS, R9, w, wd, legs)
        return q, v, a, Einv, sdot, Jcols, ufac

    def _rest_configuration(self, R: ArrayLike) -> FloatArray:
        """q (nq,) of the mechanism at orientation R: by the scalar kernel where it
        answers, else by :meth:`motion_state` (which refuses with the full message)."""
        if type(R) is np.ndarray and R.shape == (3, 3) and R.dtype is _F64:
            Rl = R.tolist()
            if validate.rows_are_rotation(Rl):
                st = self._state_one(Rl, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
                if st is not None:
                    return np.array(st[0])
        return self.motion_state(R).q[0]

    def _joint_of_index(self, idx_v: int) -> int:
        for j in range(1, self.model.njoints):
            if self.model.joints[j].idx_v == idx_v:
                return j
        raise KeyError(idx_v)  # pragma: no cover

    # ------------------------------------------------------------- kinematics
    def motion_state(
        self,
        R: ArrayLike,
        omega: ArrayLike | float = 0.0,
        omega_dot: ArrayLike | float = 0.0,
    ) -> MotionState:
        """q, v, a and the velocity map for platform motions (R, omega, omega_dot).

        Args:
            R: Orientations, (..., 3, 3) (flattened to N samples in the result).
            omega: Angular velocity, world frame [rad/s], (..., 3) or scalar 0.
            omega_dot: Angular acceleration, world frame [rad/s^2].
        """
        Rm = validate.rotations(R, "R")
        batch = Rm.shape[:-2]
        Rn = Rm.reshape(-1, 3, 3)
        n = Rn.shape[0]
        w = np.ascontiguousarray(_bcast3(omega, batch, "omega")).reshape(n, 3)
        wd = np.ascontiguousarray(_bcast3(omega_dot, batch, "omega_dot")).reshape(n, 3)
        R9 = tuple(np.ascontiguousarray(Rn.reshape(n, 9).T))
        with np.errstate(all="ignore"):
            legs = self._legs_stage(_ARRAYS, R9)
        # the checks of the kinematics, which word the refusal where one fails:
        # reach and rails (IK), conditioning (jacobian), gimbal lock of the angles
        kmax = self._sf_kmax
        bad = np.zeros(n, dtype=bool)
        for i, leg in enumerate(legs):
            lu, s, disc = leg[6], leg[10], leg[11]
            bad |= ~((disc >= 0.0) & (s >= 0.0) & (s <= self._sf_rail[i]))
            bad |= ~(np.abs(lu) * kmax >= self._Ls[i])
        (k00, k01, k02), (k10, k11, k12), (k20, k21, k22) = (leg[7:10] for leg in legs)
        det = k00 * (k11 * k22 - k12 * k21) + k01 * (k12 * k20 - k10 * k22)
        det += k02 * (k10 * k21 - k11 * k20)
        g00 = k00 * k00 + k01 * k01 + k02 * k02
        g11 = k10 * k10 + k11 * k11 + k12 * k12
        g22 = k20 * k20 + k21 * k21 + k22 * k22
        fro2 = g00 + g11 + g22
        # kappa_II = cond(K) <= |K|_F^3 / |det K|: only where the bound fails, the exact one
        with np.errstate(all="ignore"):
            maybe = ~(fro2 * np.sqrt(fro2) <= kmax * np.abs(det))
        if maybe.any():
            g01 = k00 * k10 + k01 * k11 + k02 * k12
            g02 = k00 * k20 + k01 * k21 + k02 * k22
            g12 = k10 * k20 + k11 * k21 + k12 * k22
            sel = np.flatnonzero(maybe)
            kappa = cond_from_gram(
                g00[sel], g11[sel], g22[sel], g01[sel], g02[sel], g12[sel], np.abs(det[sel])
            )
            bad[sel] |= ~(kappa <= kmax)
        if bad.any():
            kin = self.kinematics
            kin.ik(Rn, check=False)
            kin.jacobian(Rn)
        if np.any(np.hypot(R9[0], R9[1]) < 1e-9):
            k = int(np.flatnonzero(np.hypot(R9[0], R9[1]) < 1e-9)[0])
            raise InvalidArgument(
                "R",
                f"pose {k}: beta = +-90 deg, the gimbal lock of the X-Y-Z angles the model "
                "uses (far outside this mechanism's reach)",
            )
        with np.errstate(all="ignore"):
            qe, ve, ae, Einv, sd_e, sdd_e, Jcols, ufac = self._motion_stage(
                _ARRAYS, R9, (w[:, 0], w[:, 1], w[:, 2]), (wd[:, 0], wd[:, 1], wd[:, 2]), legs
            )
            Ve = self._full_map(Einv, Jcols, ufac)
        q = np.stack(qe, axis=1)
        v = np.stack(ve, axis=1)
        a = np.stack(ae, axis=1)
        V = np.empty((n, self.nv, 3))
        for j, row in enumerate(Ve):
            for k, x in enumerate(row):
                V[:, j, k] = x
        s_out = np.stack([leg[10] for leg in legs], axis=1)
        return MotionState(q, v, a, V, s_out, np.stack(sd_e, axis=1), np.stack(sdd_e, axis=1))

    # ---------------------------------------------------------- inverse dynamics
    def inverse_dynamics(
        self,
        R: ArrayLike,
        omega: ArrayLike | float = 0.0,
        omega_dot: ArrayLike | float = 0.0,
        friction: RailFriction | None = None,
    ) -> FloatArray:
        """Slider forces f [N] (positive towards D_i) for platform motions; (..., 3).

        Gravity, the inertia of every body (platform with payload, rods,
        sliders) and, if given, rail friction. ``omega = omega_dot = 0`` gives
        the static forces holding the pose.

        One motion (R (3, 3)) takes a fast path: the motion kernel of the compiled core
        (:mod:`pm_pin.core.psus`, on the ``"c"`` backend) and one ``pin.rnea``; on the
        ``"python"`` backend the same kernel in plain Python floats
        (``benchmarks/dynamics.py`` times both). Both give the same forces (to 1e-12 of
        the largest) and the same refusals.
        """
        one = self._inverse_dynamics_one(R, omega, omega_dot, friction)
        if one is not None:
            return one
        Rm = validate.rotations(R, "R")
        st = self.motion_state(Rm, omega, omega_dot)
        f = self._forces(st)
        if friction is not None:
            f = f + friction.force(st.sdot)
        return f.reshape(*Rm.shape[:-2], 3)

    def _inverse_dynamics_one(
        self,
        R: ArrayLike,
        omega: ArrayLike | float,
        omega_dot: ArrayLike | float,
        friction: RailFriction | None,
    ) -> FloatArray | None:
        """The forces (3,) of one motion by the scalar path (the compiled kernel, else
        the Python one), or None for the batch path (more than one sample, anything to be
        checked or explained at length)."""
        if not (type(R) is np.ndarray and R.shape == (3, 3) and R.dtype is _F64):
            return None
        ck = self._cmotion if self._cmotion_tried else self._motion_kernel()
        w3, wd3 = _c_rates(omega), _c_rates(omega_dot)
        if ck is not None and w3 is not None and wd3 is not None and ck.motion(R, w3, wd3) == 0:
            # the C wrote q, v, a into the rnea buffer; any other code: the Python
            # kernel below decides (and refuses, or raises, in its own words)
            qb, vb, ab = self._sf_qva_rows
            fc = ck.project(pin.rnea(self.model, self.data, qb, vb, ab))
            if friction is not None:
                for k, sd in enumerate(ck.sdot()):
                    fc[k] += friction.force_one(sd)
            return fc
        w, wd = _plain3(omega), _plain3(omega_dot)
        if w is None or wd is None:
            return None
        Rl = R.tolist()
        if not validate.rows_are_rotation(Rl):
            return None  # not a rotation, or NaN in it: the batch path words the refusal
        st = self._state_one(Rl, w, wd)
        if st is None:
            return None
        q, v, a, Einv, sdot, Jcols, ufac = st
        self._sf_qva[:] = q + v + a  # the model's inputs, in place
        qb, vb, ab = self._sf_qva_rows
        tau = pin.rnea(self.model, self.data, qb, vb, ab).tolist()
        # f = V^T tau. The slider rows are e_k. The platform rows E^-1 W_k add
        # (E^-1 W_k) . tau_p = W_k . (E^-T tau_p) to f_k. The U-joint rows of leg i (see
        # _ujoint_rows) add, with N = t1 n1 + t2 n2 (t: their forces), (N x g) . W_k to
        # every f_k and N . u to f_i. So f_k = tau_k + W_k . (E^-T tau_p + P) + N_k . u_k
        # with P = sum_i N_i x g_i (and V's platform rows are never formed).
        (s0, s1, s2), (p0, p1, p2), _, _ = self._sf_idx
        i00, i01, i02, i11, i12, i21, i22 = Einv
        tp0, tp1, tp2 = tau[p0], tau[p1], tau[p2]
        Px, Py, Pz = i00 * tp0, i01 * tp0 + i11 * tp1 + i21 * tp2, i02 * tp0 + i12 * tp1 + i22 * tp2
        cu = []
        for (n1x, n1y, n1z, n2x, n2y, n2z, gx, gy, gz), (ux, uy, uz, j1, j2) in zip(
            ufac, self._sf_proj, strict=True
        ):
            t1, t2 = tau[j1], tau[j2]
            Nx, Ny, Nz = t1 * n1x + t2 * n2x, t1 * n1y + t2 * n2y, t1 * n1z + t2 * n2z
            Px += Ny * gz - Nz * gy
            Py += Nz * gx - Nx * gz
            Pz += Nx * gy - Ny * gx
            cu.append(Nx * ux + Ny * uy + Nz * uz)
        (W0x, W0y, W0z), (W1x, W1y, W1z), (W2x, W2y, W2z) = Jcols
        f = [
            tau[s0] + (W0x * Px + W0y * Py + W0z * Pz) + cu[0],
            tau[s1] + (W1x * Px + W1y * Py + W1z * Pz) + cu[1],
            tau[s2] + (W2x * Px + W2y * Py + W2z * Pz) + cu[2],
        ]
        if friction is not None:
            for k in range(3):
                f[k] += friction.force_one(sdot[k])
        return np.array(f)

    def _forces(self, st: MotionState) -> FloatArray:
        return self.efforts(st.q, st.v, st.a, st.V)

    def trajectory_forces(
        self, traj: OrientationTrajectory, friction: RailFriction | None = None
    ) -> ForceProfile:
        """Actuator forces along an orientation trajectory (with omega and omega_dot)."""
        st = self.motion_state(traj.R, traj.omega, traj.omega_dot)
        f = self._forces(st)
        if friction is not None:
            f = f + friction.force(st.sdot)
        return ForceProfile(traj.t, f, st.s, st.sdot, st.sddot, traj.name)

    # ---------------------------------------------------------- forward dynamics
    def simulate(
        self,
        duration: float,
        slider_force: Callable[[float, FloatArray, FloatArray], ArrayLike],
        dt: float = 5e-4,
        R0: ArrayLike | None = None,
        armature: ArrayLike | None = None,
        kp: float | None = None,
        kd: float | None = None,
    ) -> MechanismSimulation:
        """Integrate the mechanism for ``duration`` [s] from rest at orientation R0
        (default: home) under ``slider_force(t, q, v) -> (3,)`` [N].

        See :meth:`pm_pin.chain.dynamics.ChainDynamics.simulate` for the
        integrator, the Baumgarte defaults and ``armature``.
        """
        q0 = self._rest_configuration(np.eye(3) if R0 is None else R0)
        res = self.chain.simulate(q0, duration, slider_force, dt, armature=armature, kp=kp, kd=kd)
        return MechanismSimulation(
            res.t,
            res.q,
            res.v,
            res.effort,
            res.closure_drift,
            self.idx_p,
            self.idx_s,
            travel_offset=self.travel_offset,
        )


@dataclass(frozen=True)
class MechanismSimulation(SimulationResult):
    """A forward simulation of the mechanism (see :class:`~pm_pin.chain.dynamics.SimulationResult`).

    Attributes (besides the generic ones):
        idx_platform, idx_sliders: Coordinates of the platform angles and sliders.
        travel_offset: Slider travels [m] at the slider joints' zero (see
            :class:`~pm_pin.psus.model.PsusModel`): s = q[:, idx_sliders] + travel_offset.
        lost_steps: Per axis, for a run under stepper motors, whether the rotor
            lagged its command by more than one full step (90 electrical
            degrees) at some time: a real stepper would have lost steps there.
    """

    idx_platform: NDArray[np.intp] = field(default_factory=lambda: np.zeros(0, dtype=np.intp))
    idx_sliders: NDArray[np.intp] = field(default_factory=lambda: np.zeros(0, dtype=np.intp))
    lost_steps: tuple[bool, ...] = ()
    travel_offset: FloatArray = field(default_factory=lambda: np.zeros(3))

    @property
    def force(self) -> FloatArray:
        """Slider forces applied [N], (N, 3)."""
        return self.effort

    def rotations(self) -> FloatArray:
        """Platform orientations of the samples, (N, 3, 3)."""
        th = self.q[:, self.idx_platform]
        return rotation_xyz(th[:, 0], th[:, 1], th[:, 2])

    def travels(self) -> FloatArray:
        """Slider travels [m], (N, 3)."""
        return self.q[:, self.idx_sliders] + self.travel_offset
