"""The 3-PSU/S mechanism on the generic closed-chain engine.

:class:`PsusModel` is a :class:`~pm_pin.chain.model.ChainModel` loaded from
the description that :mod:`pm_pin.psus.description` writes, with the
mechanism's conveniences on top: the platform orientation R in and out, slider
travels s [m], the IK working mode of each leg and the rails' limits.

**Coordinates.** Every joint of the tree has one coordinate, nq = nv = 12:
the three platform angles (alpha, beta, gamma) [rad] with
R = Rx(alpha) Ry(beta) Rz(gamma), the three slider joints [m] and the two
angles [rad] of each universal joint. A slider joint's value is its travel
from the joint's zero: s_i = q + ``travel_offset[i]`` (the generated
description puts the zero at home, so all-zero q is the assembled home pose;
:meth:`PsusModel.travels` and :meth:`PsusModel.configuration` convert).
The platform keeps its three revolute joints (the YAML's
``FIXED, FIXED, SPHERICAL`` replacement is left to other loaders): q then
holds the paper's own angles, and the gimbal lock at beta = +-90 deg lies far
outside the reachable workspace.

**Closures.** Leg i is cut at its slider's spherical joint C_i: the rod-end
frame ``rod{i}_ball`` and the slider frame ``slider{i}_socket`` must coincide
(a '3d' closure), nine equations in twelve unknowns. With the sliders as
outputs (columns: sliders and U joints, G_s; platform columns G_r;
omega = E dq_r/dt, E from the platform frame Jacobian)

    ds/dt = -[G_s^-1 G_r]_s E^-1 omega = J omega   (actuation Jacobian).

**Solvers.** Closed-loop IK fixes the platform angles (from R) and solves the
closures for the sliders and U joints, keeping each leg's working mode;
closed-loop FK is the generic one (sliders fixed, the rest solved). Each
call depends on its arguments only; a servo loop warm-starts through
:meth:`~pm_pin.chain.model.ChainModel.servo` (``servo.ik(R)``,
``servo.fk(s - cm.travel_offset)``: the chain's methods take joint values), which owns
the warm start and its last q. :meth:`PsusModel.fk_travels` is FK from slider travels.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from pm_pin import validate
from pm_pin.chain.model import DEFAULT_TOL, ChainModel, FloatArray, IntArray
from pm_pin.chain.points import origin_index
from pm_pin.chain.solve import WarmStart
from pm_pin.chain.spec import ClosureSpec
from pm_pin.chain.tree import frame_id
from pm_pin.errors import (
    ConvergenceError,
    DescriptionError,
    InvalidArgument,
    NotAssemblable,
    UnreachablePose,
)
from pm_pin.psus.params import MechanismParams
from pm_pin.rotations import euler_xyz, rotation_xyz


def _angles_xyz(R: ArrayLike) -> FloatArray:
    """The paper's angles (alpha, beta, gamma) [rad] of one rotation (fast scalar path)."""
    M = np.asarray(R, dtype=float)
    if M.shape != (3, 3):
        raise ValueError(f"a platform orientation has shape (3, 3), got {M.shape}")
    return _angles_of_rows(M.tolist(), M)


def _angles_of_rows(rows: list[list[float]], M: FloatArray) -> FloatArray:
    """:func:`_angles_xyz` of the rotation M (3, 3) [-] given also as plain-float ``rows``."""
    (r00, r01, r02), (_, _, r12), (_, _, r22) = rows
    if math.hypot(r00, r01) < 1e-12:  # gimbal lock: let the general helper decide
        return euler_xyz(M)
    return np.array(
        [math.atan2(-r12, r22), math.asin(max(-1.0, min(1.0, r02))), math.atan2(-r01, r00)]
    )


def _joint_origin_frame(model: pin.Model, joint: int) -> int:
    """Id of a frame of ``joint`` at its origin (identity placement), -1 if there is none."""
    for k, frame in enumerate(model.frames):
        if frame.parentJoint == joint and frame.placement.isIdentity(0.0):
            return k
    return -1


def _prismatic_axis(joint: Any) -> FloatArray:
    """Unit axis of a prismatic joint in its own frame."""
    short = joint.shortname()
    if short in ("JointModelPX", "JointModelPY", "JointModelPZ"):
        return np.eye(3)["XYZ".index(short[-1])]
    return np.asarray(joint.extract().axis, dtype=float)


class PsusModel(ChainModel):
    """The 3-PSU/S mechanism as a closed chain: tree + three '3d' closures.

    Build it with :meth:`from_params` (generates the description) or
    :meth:`from_files`. On top of :class:`~pm_pin.chain.model.ChainModel`:

    - ``idx_platform``: coordinates of the platform angles (X, Y, Z);
    - ``idx_ujoint``: coordinates of the U joints, leg order;
    - ``idx_sliders_and_ujoints``: the outputs of the closed-loop IK;
    - ``platform_frame``: frame id of the platform.
    """

    def __init__(self, urdf: str, spec: ClosureSpec, where: str = "description", **kwargs: Any):
        w_yaml = spec.source if spec.source is not None else f"{where} (closure YAML)"
        if len(spec.pairs) != len(spec.actuated):
            raise DescriptionError(
                f"{w_yaml}: closed_loop",
                f"{len(spec.pairs)} closures for {len(spec.actuated)} actuated joints; "
                "a 3-PSU/S has one closure per leg, in leg order",
            )
        for k, kind in enumerate(spec.types):
            if kind != "3d":
                raise DescriptionError(
                    f"{w_yaml}: type[{k}]",
                    f"closure type {kind!r} not supported by the 3-PSU/S model (its legs close "
                    "at ball joints: '3d'); load it as a generic pm_pin.chain.ChainModel",
                )
        # the platform keeps its three revolute joints: q holds the paper's angles
        kwargs["replace_joints"] = False
        super().__init__(urdf, spec, where, **kwargs)
        model = self.model
        if not self.euclidean:
            raise DescriptionError(w_yaml, "a 3-PSU/S description has one-DOF joints only")
        # the extras through the chain's checks of the YAML (one strict loader)
        platform_joints = spec.extra_names("platform_joints", spec.replace_names, 3, w_yaml)
        platform_frame = spec.extra_name("platform_frame", "platform", w_yaml)

        def joint_index(name: str, role: str, kinds: tuple[str, ...]) -> int:
            if not model.existJointName(name):
                raise DescriptionError(f"{w_yaml}: {role} {name!r}", "no such moving joint")
            short = model.joints[model.getJointId(name)].shortname()
            if not any(short.startswith(k) for k in kinds):
                raise DescriptionError(
                    f"{w_yaml}: {role} {name!r}", f"is a {short}, expected {' or '.join(kinds)}"
                )
            return int(model.joints[model.getJointId(name)].idx_q)

        for n in spec.actuated:
            joint_index(n, "name_mot", ("JointModelP",))
        kinds = (("JointModelRX",), ("JointModelRY",), ("JointModelRZ",))
        self.idx_platform: IntArray = np.array(
            [
                joint_index(n, "platform joint", k)
                for n, k in zip(platform_joints, kinds, strict=True)
            ]
        )
        self.platform_frame = frame_id(model, platform_frame)
        if self.platform_frame < 0:
            raise DescriptionError(f"{w_yaml}: platform_frame {platform_frame!r}", "no such frame")
        if model.frames[self.platform_frame].parentJoint != model.getJointId(platform_joints[2]):
            raise DescriptionError(
                f"{w_yaml}: platform_frame {platform_frame!r}",
                f"is not carried by the last platform joint {platform_joints[2]!r}",
            )
        # rails: slider joints hung on the ground, C_i = B_i + s_i u_i
        sliders = [model.getJointId(n) for n in spec.actuated]
        for n, j in zip(spec.actuated, sliders, strict=True):
            if model.parents[j] != 0:
                raise DescriptionError(
                    f"{w_yaml}: name_mot {n!r}", "the actuated slider must move on a fixed rail"
                )
        # the slider joints' zero need not be the rail start: travel = value + offset
        offset = np.array(
            spec.extra_numbers("travel_at_zero", [0.0] * len(sliders), len(sliders), "m", w_yaml)
        )
        #: Slider travels s_i [m] at the slider joints' zero: s = q[idx_actuated] + travel_offset.
        self.travel_offset: FloatArray = offset
        self._rail_B = np.array([model.jointPlacements[j].translation for j in sliders])
        self._rail_u = np.array(
            [model.jointPlacements[j].rotation @ _prismatic_axis(model.joints[j]) for j in sliders]
        )
        passive = self.idx_passive.tolist()
        platform = set(self.idx_platform.tolist())
        self.idx_ujoint: IntArray = np.array([k for k in passive if k not in platform])
        self.idx_sliders_and_ujoints: IntArray = np.sort(
            np.concatenate([self.idx_actuated, self.idx_ujoint])
        )
        self._rod_joints = [c.joint_a for c in self.closures]
        # per leg: rod joint, a frame at its origin (-1: none), rail axis u_i and B_i . u_i,
        # for the working-mode test (a frame's placement is cheaper to read than oMi's)
        self._rails = [
            (j, _joint_origin_frame(model, j), u.tolist(), float(B @ u))
            for j, B, u in zip(self._rod_joints, self._rail_B, self._rail_u, strict=True)
        ]
        # A_i = the rod joints' origins: where they sit in the chain kernel's view of oMi
        self._rail_origins = origin_index(self._rod_joints)
        self._branch_cache: tuple[bytes, tuple[int, ...]] | None = None
        self._rail_lo = self.lower[self.idx_actuated] + offset - 1e-12
        self._rail_hi = self.upper[self.idx_actuated] + offset + 1e-12
        self._rail_window = (self._rail_lo.tolist(), self._rail_hi.tolist())
        # the travels FK accepts, as plain floats (its hot path checks them so)
        self._fk_window = (
            (self._rail_lo + 1e-12 - 1e-9).tolist(),
            (self._rail_hi - 1e-12 + 1e-9).tolist(),
        )

    def rail_limits(self) -> tuple[FloatArray, FloatArray]:
        """Lowest and highest slider travels s_i [m] of the rails, each (3,), leg order."""
        idx = self.idx_actuated
        return self.lower[idx] + self.travel_offset, self.upper[idx] + self.travel_offset

    # ------------------------------------------------------------ constructors
    @classmethod
    def from_params(cls, params: MechanismParams) -> PsusModel:
        """Generate the description of ``params`` and load it."""
        from pm_pin.psus.description import closure_yaml, urdf_string

        model = cls.from_strings(urdf_string(params), closure_yaml(params), "generated description")
        assert isinstance(model, PsusModel)
        return model

    # --------------------------------------------------------------- solvers
    def ik(
        self,
        R: ArrayLike,
        guess: ArrayLike | None = None,
        tol: float = DEFAULT_TOL,
        max_iter: int = 50,
        check_limits: bool = True,
        warm: WarmStart | None = None,
    ) -> FloatArray:
        """Closed-loop inverse kinematics: platform orientation R -> full q.

        The platform angles are set from R (the paper's X-Y-Z angles); the
        closures are solved in Pinocchio for the sliders and U joints, starting
        from ``guess`` (default: home). If Newton fails from the guess, the
        rotation is approached in 2, 4, ... steps. The solution keeps the
        working mode (:meth:`leg_branches`) of the guess.

        Args:
            R: Platform orientation, (3, 3).
            guess: Starting configuration (its platform angles are ignored).
            check_limits: Raise :class:`UnreachablePose` if a slider ends
                outside its rail.
            warm: A warm start the caller owns (a servo's, :meth:`servo`); without
                it the answer depends on the arguments only.

        Returns:
            q, (nq,).
        """
        if type(R) is np.ndarray and R.shape == (3, 3) and R.dtype == np.float64:
            rows = R.tolist()  # the usual case, in plain floats: checked, then its angles
            if validate.rows_are_rotation(rows):
                target = _angles_of_rows(rows, R)
            else:  # the general check words the refusal
                target = _angles_xyz(validate.rotation(R, "R"))
        else:
            target = _angles_xyz(validate.rotation(R, "R"))
        q0 = self.q_home if guess is None else self.check_configuration(guess, "guess")
        if warm is None:
            warm = WarmStart()
        idx = self.idx_platform
        # the usual case first, without the continuation's machinery: Newton from the guess
        ref = self.leg_branches(q0)
        q = q0.copy()
        q[idx] = target
        try:
            free = self.idx_sliders_and_ujoints
            q = self.solve(q, free, tol, max_iter, "closed-loop IK", anchor=q0, warm=warm)[0]
            if self._branches_in_data(q) == ref:
                if check_limits:
                    self._check_rails(q)
                return q
        except ConvergenceError:
            pass

        def set_angles(q: FloatArray, angles: FloatArray) -> FloatArray:
            out = q.copy()
            out[idx] = angles
            return out

        q = self._continuation(
            q0,
            target,
            set_angles,
            lambda q: q[idx].copy(),
            self.idx_sliders_and_ujoints,
            tol,
            max_iter,
            "closed-loop IK",
            warm,
            keep=self.leg_branches,
            keep_solved=self._branches_in_data,
        )
        if check_limits:
            self._check_rails(q)
        return q

    def fk_travels(
        self,
        s: ArrayLike,
        guess: ArrayLike | None = None,
        tol: float = DEFAULT_TOL,
        max_iter: int = 50,
        keep_mode: bool = True,
        warm: WarmStart | None = None,
    ) -> FloatArray:
        """Closed-loop forward kinematics: slider travels s [m] (3,) -> full q.

        The travels are measured from each rail's start (|B_i C_i|): the chain's own
        :meth:`~pm_pin.chain.model.ChainModel.fk` (inherited, unchanged) takes the
        slider joint values, ``s - travel_offset``; this one also refuses a travel
        off its rail (``warm`` and the rest as the chain's).
        """
        if not (type(s) is np.ndarray and s.shape == (3,) and s.dtype == np.float64):
            s = validate.finite_array(s, "s", (3,), "m")
            if s.shape != (3,):
                raise InvalidArgument("s", f"must have shape (3,), got {s.shape}")
        x0, x1, x2 = s.tolist()
        (l0, l1, l2), (h0, h1, h2) = self._fk_window
        if l0 <= x0 <= h0 and l1 <= x1 <= h1 and l2 <= x2 <= h2:  # the usual case, in floats
            # (travels within the rails are finite)
            q0 = self.q_home if guess is None else self.check_configuration(guess, "guess")
            return self._fk_checked(s - self.travel_offset, q0, tol, max_iter, keep_mode, warm)
        target = validate.finite_array(s, "s", (3,), "m")  # a NaN or an infinity: refused here
        self._check_on_rails(target)
        return super().fk(target - self.travel_offset, guess, tol, max_iter, keep_mode, warm)

    def _check_on_rails(self, target: FloatArray) -> None:
        """Refuse travels (3,) [m] off their rails (NotAssemblable, naming the slider)."""
        los, his = self.rail_limits()
        for leg in range(3):
            lo, hi = float(los[leg]), float(his[leg])
            if not lo - 1e-9 <= target[leg] <= hi + 1e-9:
                raise NotAssemblable(
                    leg + 1,
                    "slider_outside_rail",
                    f"slider {leg + 1} travel {target[leg] * 1e3:.3f} mm is outside its rail "
                    f"[{lo * 1e3:.3f}, {hi * 1e3:.3f}] mm",
                )

    def leg_branches(self, q: ArrayLike) -> tuple[int, ...]:
        """Working mode of each leg at q: -1 where l_i . u_i > 0 (paper's eq. 6), else +1.

        l_i = A_i - C_i runs from the slider's ball centre C_i to the U-joint
        centre A_i (the origin of the joint carrying the rod-end frame) and u_i
        is the slider axis; with C_i = B_i + s_i u_i on a fixed rail,
        l_i . u_i = (A_i - B_i) . u_i - s_i. A_i from Pinocchio's kinematics.
        """
        qv = np.asarray(q, dtype=float)
        # a memo of a function of q alone (the same formula on the same kinematics of q,
        # whichever call computed it): it saves time, it cannot change an answer
        cached = self._branch_cache
        if cached is not None and cached[0] == qv.tobytes():  # the last solution: known
            return cached[1]
        pin.forwardKinematics(self.model, self.data, qv)
        return self._branches_in_data(qv)

    def _branches_in_data(self, q: FloatArray) -> tuple[int, ...]:
        """leg_branches(q) from the kinematics of q already in ``data`` (after a solve)."""
        m, d, ufp = self.model, self.data, pin.updateFramePlacement
        s = q.take(self.idx_actuated).tolist()
        points = self._points
        if points is not None and points.data is d:  # every A_i in one read of the view
            A = points.placements.take(self._rail_origins).tolist()
        else:
            A = [
                a
                for j, f, _, _ in self._rails
                for a in (d.oMi[j] if f < 0 else ufp(m, d, f)).translation.tolist()
            ]
        out = []
        for k, (_, _, u, Bu) in enumerate(self._rails):
            x, y, z = A[3 * k : 3 * k + 3]
            out.append(-1 if x * u[0] + y * u[1] + z * u[2] - Bu - s[k] > 0.0 else 1)
        branches = tuple(out)
        self._branch_cache = (q.tobytes(), branches)
        return branches

    def _check_rails(self, q: FloatArray) -> None:
        travel = q.take(self.idx_actuated) + self.travel_offset
        s0, s1, s2 = travel.tolist()
        (l0, l1, l2), (h0, h1, h2) = self._rail_window
        if not (s0 < l0 or s1 < l1 or s2 < l2 or s0 > h0 or s1 > h1 or s2 > h2):
            return  # the usual case, in floats
        los, his = self.rail_limits()
        for leg in range(3):
            s, lo, hi = float(travel[leg]), float(los[leg]), float(his[leg])
            if s < lo - 1e-12:
                raise UnreachablePose(
                    leg + 1,
                    "before_rail_start",
                    lo - s,
                    f"slider {leg + 1} would sit {(lo - s) * 1e3:.3f} mm before B_{leg + 1} "
                    f"(s = {s * 1e3:.3f} mm)",
                )
            if s > hi + 1e-12:
                raise UnreachablePose(
                    leg + 1,
                    "beyond_rail_end",
                    s - hi,
                    f"slider {leg + 1} would sit {(s - hi) * 1e3:.3f} mm past D_{leg + 1} "
                    f"(s = {s * 1e3:.3f} mm > rail length {hi * 1e3:.3f} mm)",
                )

    def ik_trajectory(self, R: ArrayLike, guess: ArrayLike | None = None) -> FloatArray:
        """Closed-loop IK along orientations (N, 3, 3), each from the previous q; (N, nq)."""
        Rs = np.asarray(R, dtype=float)
        out = np.empty((len(Rs), self.nq))
        q = np.array(self.q_home if guess is None else guess, dtype=float)
        warm = WarmStart()  # this trajectory's own: the answer depends on the arguments only
        for n, Rn in enumerate(Rs):
            q = self.ik(Rn, q, warm=warm)
            out[n] = q
        return out

    def fk_trajectory(self, s: ArrayLike, guess: ArrayLike | None = None) -> FloatArray:
        """Closed-loop FK along travels (N, 3) [m], each from the previous q; (N, nq)
        (the chain's :meth:`~pm_pin.chain.model.ChainModel.fk_path` of the joint values)."""
        S = validate.finite_array(s, "s", (3,), "m").reshape(-1, 3)
        for row in S:
            self._check_on_rails(row)
        return self.fk_path(S - self.travel_offset, guess)

    # ----------------------------------------------------------- conversions
    def platform_rotation(self, q: ArrayLike) -> FloatArray:
        """Platform orientation R (3, 3): the platform frame's, from Pinocchio's kinematics."""
        m, d = self.model, self.data
        pin.forwardKinematics(m, d, np.asarray(q, dtype=float))
        return np.array(pin.updateFramePlacement(m, d, self.platform_frame).rotation)

    def travels(self, q: ArrayLike) -> FloatArray:
        """Slider travels s [m] of configurations q (..., nq): (..., 3), leg order."""
        return np.asarray(q, dtype=float)[..., self.idx_actuated] + self.travel_offset

    def pose(self, q: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """(R, s): platform orientation (3, 3) and slider travels [m] (3,) of q."""
        return self.platform_rotation(q), self.travels(q)

    def configuration(
        self,
        R: ArrayLike,
        s: ArrayLike,
        guess: ArrayLike | None = None,
        tol: float = 1e-10,
    ) -> FloatArray:
        """Full q from a consistent (R, s): the U-joint angles are solved from the closures.

        Raises:
            ConvergenceError: if (R, s) do not close the loops (to ``tol`` [m]).
        """
        q = np.array(
            self.q_home if guess is None else self.check_configuration(guess, "guess"), dtype=float
        )
        q[self.idx_platform] = _angles_xyz(validate.rotations(R, "R"))
        q[self.idx_actuated] = validate.finite_array(s, "s", (3,), "m") - self.travel_offset
        return self.solve(q, self.idx_ujoint, tol, 50, "U-joint angles from (R, s)")[0]

    def q_from_angles(self, alpha: float, beta: float, gamma: float) -> FloatArray:
        """Closed-loop IK from the paper's X-Y-Z angles [rad] (see :meth:`ik`)."""
        return self.ik(rotation_xyz(alpha, beta, gamma))

    # ------------------------------------------------------------ velocities
    def platform_angular_jacobian(self, q: ArrayLike) -> FloatArray:
        """E (3, 3): omega = E d(alpha, beta, gamma)/dt, omega in the world frame."""
        m, d = self.model, self.data
        pin.computeJointJacobians(m, d, np.asarray(q, dtype=float))
        pin.updateFramePlacement(m, d, self.platform_frame)
        Jf = pin.getFrameJacobian(m, d, self.platform_frame, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        return np.array(Jf[3:, self.idx_platform])

    def actuation_jacobian(self, q: ArrayLike) -> FloatArray:
        """J (3, 3) [m/rad]: ds/dt = J omega, omega in the world frame.

        From the closure Jacobian with the platform angles as inputs:
        G_s d(s, u)/dt = -G_r dq_r/dt, and omega = E dq_r/dt.
        """
        q = np.asarray(q, dtype=float)
        G = self.constraint_jacobian(q)
        out_idx = self.idx_sliders_and_ujoints
        H = -np.linalg.solve(G[:, out_idx], G[:, self.idx_platform])
        rows = [int(np.flatnonzero(out_idx == k)[0]) for k in self.idx_actuated]
        E = self.platform_angular_jacobian(q)
        return np.asarray(np.linalg.solve(E.T, H[rows].T).T)


#: The name round one gave the mechanism's Pinocchio model.
ClosedChainModel = PsusModel
