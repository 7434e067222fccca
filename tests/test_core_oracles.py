"""The compiled chain core's kernels against references that share no code with it.

tests/test_core.py compares the core with Pinocchio and with the Python chain engine on
the robots under tests/data. Here every kernel meets an oracle written in this file or
taken from another library:

- tree FK: the product of homogeneous transforms, each joint's motion built by hand
  (Rodrigues via scipy, quaternions via scipy), on a tree with every joint kind;
- joint and frame Jacobians (world, local, local-world-aligned): central finite
  differences of the core's own FK along Pinocchio's ``integrate``;
- closure residuals: a planar four-bar's geometry by hand ('3d': the two tips; '6d':
  the planar SE(2) logarithm), and their Jacobians by finite differences;
- integrate / difference: scipy's rotation vectors and Pinocchio's exp6 / log6, near
  zero and near pi;
- the Newton FK / IK: the four-bar's circle-intersection closed form in both assembly
  modes, a 3R arm's closed-form elbow IK, a linear chain whose Newton step is exact (the
  tolerance boundary, the iteration count, the step cap);
- LU and pivoted Cholesky (called in the library by ctypes): numpy.linalg on random
  well- and ill-conditioned matrices, a pivot that must be taken, the relative pivot
  threshold at its boundary, singular matrices refused, numerical rank;
- the tracked FK's refusal: where the rocker's reach ends (law of cosines), and the
  loader's ABI check on a shared library built in the test that reports another ABI.

Units: SI (m, rad).
"""

from __future__ import annotations

import ctypes
import math
import re
import shutil
import subprocess

import numpy as np
import pinocchio as pin
import pytest
from scipy.spatial.transform import Rotation

from pm_pin.core import CoreArrays, available
from pm_pin.core._lib import library
from pm_pin.errors import ConvergenceError, InvalidArgument

pytestmark = pytest.mark.skipif(not available(), reason="the compiled core is not built")

H = 1e-6  # finite-difference step [rad] / [m]
FD_TOL = 1e-7


def _core(arrays: CoreArrays, frames: dict | None = None, q_home=None):
    from pm_pin.core import CoreChain

    return CoreChain(arrays, frames, q_home)


def _se3(R: np.ndarray | None = None, p=(0.0, 0.0, 0.0)) -> pin.SE3:
    return pin.SE3(np.eye(3) if R is None else np.asarray(R, float), np.asarray(p, float))


def _row(R: np.ndarray, p) -> np.ndarray:
    return np.concatenate([np.asarray(R, float).ravel(), np.asarray(p, float)])


def _T(R: np.ndarray, p) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, p
    return T


def _rot(axis, angle: float) -> np.ndarray:
    a = np.asarray(axis, float)
    return Rotation.from_rotvec(a / np.linalg.norm(a) * angle).as_matrix()


def _unit(v) -> np.ndarray:
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


# ------------------------------------------------------------- a tree of every kind
#: (name, parent index, Pinocchio joint, hand motion q -> 4x4) of the synthetic tree
A_UNAL = _unit([0.3, -0.5, 0.8])
P_UNAL = _unit([-0.2, 0.9, 0.4])
U1, U2 = _unit([1.0, 0.2, 0.0]), _unit([0.0, 0.3, 1.0])


def _every_kind():
    """A pin.Model with each joint kind the core implements, random placements, and the
    motion of each joint written by hand (q slice -> 4x4)."""
    rng = np.random.default_rng(7)
    X, Y, Z, O = [1, 0, 0], [0, 1, 0], [0, 0, 1], np.zeros(3)
    spec = [
        ("rx", 0, pin.JointModelRX(), lambda q: _T(_rot(X, q[0]), O)),
        ("rub", 1, pin.JointModelRUBY(), lambda q: _T(_rot(Y, math.atan2(q[1], q[0])), O)),
        ("pz", 2, pin.JointModelPZ(), lambda q: _T(np.eye(3), [0, 0, q[0]])),
        ("ra", 3, pin.JointModelRevoluteUnaligned(A_UNAL), lambda q: _T(_rot(A_UNAL, q[0]), O)),
        ("pa", 1, pin.JointModelPrismaticUnaligned(P_UNAL), lambda q: _T(np.eye(3), P_UNAL * q[0])),
        ("sph", 5, pin.JointModelSpherical(), lambda q: _T(Rotation.from_quat(q).as_matrix(), O)),
        ("zyx", 6, pin.JointModelSphericalZYX(),
         lambda q: _T(_rot(Z, q[0]) @ _rot(Y, q[1]) @ _rot(X, q[2]), O)),
        ("uni", 7, pin.JointModelUniversal(U1, U2),
         lambda q: _T(_rot(U1, q[0]) @ _rot(U2, q[1]), O)),
        ("tr", 4, pin.JointModelTranslation(), lambda q: _T(np.eye(3), q[:3])),
        ("ff", 9, pin.JointModelFreeFlyer(),
         lambda q: _T(Rotation.from_quat(q[3:]).as_matrix(), q[:3])),
    ]  # fmt: skip
    model = pin.Model()
    motions, placements = [None], [np.eye(4)]
    for name, parent, jm, motion in spec:
        R = Rotation.from_rotvec(rng.normal(0, 0.7, 3)).as_matrix()
        p = rng.normal(0, 0.3, 3)
        model.addJoint(parent, jm, _se3(R, p), name)
        motions.append(motion)
        placements.append(_T(R, p))
    return model, motions, placements


TREE, MOTIONS, PLACEMENTS = _every_kind()


def _tree_core():
    return _core(CoreArrays.from_model(TREE))


def _hand_fk(q: np.ndarray) -> list[np.ndarray]:
    """oMi by the product oMi[parent] @ placement @ M_i(q), joint by joint."""
    out = [np.eye(4)]
    for j in range(1, TREE.njoints):
        jm = TREE.joints[j]
        qi = q[jm.idx_q : jm.idx_q + jm.nq]
        out.append(out[TREE.parents[j]] @ PLACEMENTS[j] @ MOTIONS[j](qi))
    return out


def _random_tree_q(rng: np.random.Generator) -> np.ndarray:
    return np.asarray(pin.integrate(TREE, pin.neutral(TREE), rng.normal(0, 0.8, TREE.nv)))


def test_tree_fk_is_the_product_of_the_hand_built_transforms(rng: np.random.Generator) -> None:
    cc = _tree_core()
    for _ in range(5):
        q = _random_tree_q(rng)
        M = cc.placements(q)
        for j, T in enumerate(_hand_fk(q)):
            np.testing.assert_allclose(M[j], T, rtol=0, atol=1e-12, err_msg=TREE.names[j])
        # a frame on the last joint: oMi @ placement
        R, p = _rot([1, 2, 3], 0.4), np.array([0.1, -0.2, 0.3])
        np.testing.assert_allclose(
            cc.frame_placement(q, (TREE.njoints - 1, _row(R, p))),
            _hand_fk(q)[-1] @ _T(R, p),
            rtol=0,
            atol=1e-12,
        )


def _twist_fd(cc, q: np.ndarray, k: int, place) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(pdot, omega, oMf) of a placement function place(q) -> 4x4 along velocity e_k, by
    central differences on Pinocchio's integrate."""
    e = np.zeros(TREE.nv if cc.nv == TREE.nv else cc.nv)
    e[k] = H
    model = cc._fd_model
    Mp, Mm = place(pin.integrate(model, q, e)), place(pin.integrate(model, q, -e))
    pdot = (Mp[:3, 3] - Mm[:3, 3]) / (2 * H)
    omega = Rotation.from_matrix(Mp[:3, :3] @ Mm[:3, :3].T).as_rotvec() / (2 * H)
    return pdot, omega, place(q)


def test_joint_and_frame_jacobians_are_finite_differences_of_the_fk(
    rng: np.random.Generator,
) -> None:
    cc = _tree_core()
    cc._fd_model = TREE
    frame = (TREE.njoints - 2, _row(_rot([0.2, 1, -0.4], 0.9), [0.05, 0.2, -0.1]))
    for _ in range(2):
        q = _random_tree_q(rng)
        Jw = cc.joint_jacobians(q)
        J = {r: cc.frame_jacobian(q, frame, r) for r in ("world", "local", "local_world_aligned")}
        for k in range(TREE.nv):
            # the world column of velocity k: the twist of its own joint at the world origin
            j = next(
                i
                for i in range(1, TREE.njoints)
                if TREE.joints[i].idx_v <= k < TREE.joints[i].idx_v + TREE.joints[i].nv
            )
            pdot, w, M = _twist_fd(cc, q, k, lambda x, j=j: cc.placements(x)[j])
            np.testing.assert_allclose(Jw[3:, k], w, atol=FD_TOL, err_msg=f"column {k}")
            np.testing.assert_allclose(Jw[:3, k], pdot + np.cross(M[:3, 3], w), atol=FD_TOL)
            pdot, w, F = _twist_fd(cc, q, k, lambda x: cc.frame_placement(x, frame))
            R, p = F[:3, :3], F[:3, 3]
            np.testing.assert_allclose(J["local_world_aligned"][:, k], [*pdot, *w], atol=FD_TOL)
            np.testing.assert_allclose(J["local"][:, k], [*(R.T @ pdot), *(R.T @ w)], atol=FD_TOL)
            np.testing.assert_allclose(
                J["world"][:, k], [*(pdot + np.cross(p, w)), *w], atol=FD_TOL
            )


# --------------------------------------------------------- integrate and difference
def test_integrate_and_difference_against_scipy_and_pinocchio_exp6_log6(
    rng: np.random.Generator,
) -> None:
    cc = _tree_core()
    sph, ff, rub = (TREE.joints[TREE.getJointId(n)] for n in ("sph", "ff", "rub"))
    q0 = _random_tree_q(rng)
    for angle in (0.0, 1e-5, 3e-3, 0.05, 0.8, 2.0, math.pi - 1e-3, math.pi - 1e-7):
        for axis in ([1, 0, 0], [0, 1, 0], [0, 0, 1], [0.3, -0.8, 0.5]):
            w = _unit(axis) * angle
            v = np.zeros(TREE.nv)
            v[sph.idx_v : sph.idx_v + 3] = w
            v[ff.idx_v : ff.idx_v + 6] = [0.3, -0.1, 0.2, *w[::-1]]
            v[rub.idx_v] = angle
            q1 = cc.integrate(q0, v)
            # spherical: R1 = R0 exp(w); free flyer: M1 = M0 exp6(v); RUB: the angle adds
            R0 = Rotation.from_quat(q0[sph.idx_q : sph.idx_q + 4]).as_matrix()
            R1 = Rotation.from_quat(q1[sph.idx_q : sph.idx_q + 4]).as_matrix()
            np.testing.assert_allclose(
                R1, R0 @ _rot([1, 0, 0], 0) @ Rotation.from_rotvec(w).as_matrix(), atol=1e-12
            )
            M0 = pin.XYZQUATToSE3(q0[ff.idx_q : ff.idx_q + 7])
            M1 = pin.XYZQUATToSE3(q1[ff.idx_q : ff.idx_q + 7])
            want = M0 * pin.exp6(pin.Motion(np.array(v[ff.idx_v : ff.idx_v + 6])))
            np.testing.assert_allclose(M1.homogeneous, want.homogeneous, atol=1e-12)
            a0 = math.atan2(q0[rub.idx_q + 1], q0[rub.idx_q])
            a1 = math.atan2(q1[rub.idx_q + 1], q1[rub.idx_q])
            assert math.remainder(a1 - a0 - angle, 2 * math.pi) == pytest.approx(0.0, abs=1e-12)
            # and back: difference(q0, q1) is v (log3 / log6 of the relative motion)
            d = cc.difference(q0, q1)
            rv = Rotation.from_matrix(R0.T @ R1).as_rotvec()
            np.testing.assert_allclose(d[sph.idx_v : sph.idx_v + 3], rv, atol=1e-9)
            np.testing.assert_allclose(
                d[ff.idx_v : ff.idx_v + 6], pin.log6(M0.inverse() * M1).vector, atol=1e-9
            )
            assert d[rub.idx_v] == pytest.approx(math.remainder(a1 - a0, 2 * math.pi), abs=1e-12)
            np.testing.assert_allclose(d, pin.difference(TREE, q0, q1), atol=1e-9)


# ---------------------------------------------------------------- the four-bar
G_, A_, B_, C_ = 1.0, 0.35, 0.9, 0.7  # ground, crank, coupler, rocker [m] (crank-rocker)


def _four_bar(rows: int = 3, actuated: str = "crank"):
    """A planar four-bar: crank (continuous joint about z at the origin), coupler on its
    tip, rocker about z at (G_, 0, 0); the closure joins the coupler's far end and the
    rocker's tip ('3d', or '6d' with both frames' axes those of their links)."""
    model = pin.Model()
    j1 = model.addJoint(0, pin.JointModelRUBZ(), _se3(), "crank")
    j2 = model.addJoint(j1, pin.JointModelRZ(), _se3(p=(A_, 0, 0)), "coupler")
    j3 = model.addJoint(0, pin.JointModelRZ(), _se3(p=(G_, 0, 0)), "rocker")
    closure = (rows, j2, _se3(p=(B_, 0, 0)), j3, _se3(p=(C_, 0, 0)))
    solver = [0, 1] if rows == 3 else [0, 1, 5]
    act = {"crank": j1, "rocker": j3}[actuated]
    arrays = CoreArrays.from_model(model, [closure], solver, [act])
    return model, arrays


def _fb_q(phi: float, th2: float, th3: float) -> np.ndarray:
    return np.array([math.cos(phi), math.sin(phi), th2, th3])


def _fb_closed_form(phi: float, mode: float) -> np.ndarray:
    """The four-bar's q at crank angle phi: the coupler's far end X on both circles
    |X - P| = B_, |X - O| = C_; mode: sign of cross(X - P, X - O)."""
    P, O = A_ * np.array([math.cos(phi), math.sin(phi)]), np.array([G_, 0.0])
    d = np.linalg.norm(O - P)
    a = (B_**2 - C_**2 + d**2) / (2 * d)
    h = math.sqrt(B_**2 - a**2)
    u = (O - P) / d
    for s in (1.0, -1.0):
        X = P + a * u + s * h * np.array([-u[1], u[0]])
        e1, e2 = X - P, X - O
        if np.sign(e1[0] * e2[1] - e1[1] * e2[0]) == mode:
            th2 = math.atan2(e1[1], e1[0]) - phi
            return _fb_q(phi, math.remainder(th2, 2 * math.pi), math.atan2(e2[1], e2[0]))
    raise AssertionError("no such mode")


def _fb_close(q: np.ndarray, want: np.ndarray, atol: float = 1e-10) -> None:
    """q equals want, the two angles (q[2], q[3]) modulo 2 pi."""
    d = np.asarray(q, float) - want
    d[2:] = [math.remainder(x, 2 * math.pi) for x in d[2:]]
    np.testing.assert_allclose(d, 0.0, rtol=0, atol=atol, err_msg=f"{q} != {want}")


def _fb_tips(q: np.ndarray) -> tuple[np.ndarray, float, np.ndarray, float]:
    """By hand: the coupler's end and its angle, the rocker's tip and its angle."""
    phi = math.atan2(q[1], q[0])
    t2, t3 = phi + q[2], q[3]
    Xa = np.array(
        [A_ * math.cos(phi) + B_ * math.cos(t2), A_ * math.sin(phi) + B_ * math.sin(t2), 0]
    )
    Xb = np.array([G_ + C_ * math.cos(t3), C_ * math.sin(t3), 0])
    return Xa, t2, Xb, t3


def _fb_random_q(rng: np.random.Generator) -> np.ndarray:
    return _fb_q(*rng.uniform(-math.pi, math.pi, 3))


def test_four_bar_residuals_are_its_hand_geometry(rng: np.random.Generator) -> None:
    _, arr3 = _four_bar(3)
    _, arr6 = _four_bar(6)
    c3, c6 = _core(arr3), _core(arr6)
    for _ in range(8):
        q = _fb_random_q(rng)
        Xa, ta, Xb, tb = _fb_tips(q)
        np.testing.assert_allclose(c3.residual(q), Xa - Xb, rtol=0, atol=1e-14)
        # log6(oMa^-1 oMb) of a planar motion: angle th, linear V(th)^-1 Ra^T (Xb - Xa)
        th = math.remainder(tb - ta, 2 * math.pi)
        d = _rot([0, 0, 1], -ta) @ (Xb - Xa)
        s, c = math.sin(th), math.cos(th)
        V = np.array([[s / th, -(1 - c) / th], [(1 - c) / th, s / th]])
        want = [*np.linalg.solve(V, d[:2]), 0.0, 0.0, 0.0, th]
        np.testing.assert_allclose(c6.residual(q), want, rtol=0, atol=1e-12)


@pytest.mark.parametrize("rows", [3, 6])
def test_closure_jacobians_are_finite_differences_of_the_residual(
    rows: int, rng: np.random.Generator
) -> None:
    model, arrays = _four_bar(rows)
    cc = _core(arrays)
    for _ in range(4):
        q = _fb_random_q(rng)
        c, G = cc.residual_and_jacobian(q)
        np.testing.assert_allclose(c, cc.residual(q), rtol=0, atol=0)
        for k in range(cc.nv):
            e = np.zeros(cc.nv)
            e[k] = H
            fd = cc.residual(pin.integrate(model, q, e)) - cc.residual(pin.integrate(model, q, -e))
            np.testing.assert_allclose(G[:, k], fd / (2 * H), atol=FD_TOL, err_msg=f"column {k}")


@pytest.mark.parametrize("mode", [1.0, -1.0])
def test_four_bar_fk_is_the_circle_intersection_in_the_guess_mode(mode: float) -> None:
    _, arrays = _four_bar(3)
    cc = _core(arrays)
    phi0 = 0.3
    guess = _fb_closed_form(phi0, mode)
    for phi in (0.3, 0.31, 0.8, -0.6, 1.9, 2.8, -2.9):
        q = cc.fk(np.array([phi]), guess)
        _fb_close(q, _fb_closed_form(phi, mode))
        assert cc.actuated(q)[0] == pytest.approx(phi, abs=1e-15)
        assert np.linalg.norm(cc.residual(q)) <= 1e-12
    # a batch, half of the samples guessed in the other mode: each keeps its own
    phis = np.array([[0.2], [1.0], [-1.2], [2.2]])
    guesses = np.array([_fb_closed_form(phi0, m) for m in (mode, -mode, mode, -mode)])
    res = cc.fk_batch(phis, guesses)
    assert res.ok.all()
    for k, m in enumerate((mode, -mode, mode, -mode)):
        _fb_close(res.q[k], _fb_closed_form(phis[k, 0], m))
    # along a path, each sample starts from the last solution: the single solve from it
    path = np.linspace(0.3, 1.3, 11)[:, None]
    res = cc.fk_batch(path, guess, path=True)
    prev = guess
    for k in range(len(path)):
        st = cc.solve_fk(path[k], prev)
        assert st == 0
        np.testing.assert_array_equal(res.q[k], cc.q_out)
        assert res.iterations[k] == cc.report.iterations
        prev = cc.q_out
    with pytest.raises(InvalidArgument):
        cc.fk_batch(np.zeros((3, 2)), guess)


def test_four_bar_reports_the_mode_only_where_it_is_kept() -> None:
    _, arrays = _four_bar(3)
    cc = _core(arrays)
    for mode in (1.0, -1.0):
        guess = _fb_closed_form(0.3, mode)
        assert cc.solve_fk(np.array([0.5]), guess, keep_mode=True) == 0
        # the mode is the sign of det of the passive block, -cross(X - P, X - O)
        assert cc.report.mode_guess == -mode and cc.report.mode == -mode
        assert cc.solve_fk(np.array([0.5]), guess, keep_mode=False) == 0
        assert cc.report.mode_guess == 0 and cc.report.mode == 0


def test_a_newton_step_is_at_most_0_3_long() -> None:
    model, arrays = _four_bar(3)
    cc = _core(arrays)
    guess = _fb_closed_form(0.3, 1.0) + np.array([0, 0, -0.8, 1.0])
    st = cc.solve_fk(np.array([0.3]), guess, max_iter=1, keep_mode=False)
    assert st == 1  # one step does not close it
    v = pin.difference(model, guess, cc.q_out)
    assert 0.29 < np.linalg.norm(v[1:]) <= 0.3 + 1e-12


def test_the_crank_rotation_ik_is_the_closed_form_on_a_tall_system() -> None:
    _, arrays = _four_bar(3)
    cc = _core(arrays)
    guess = _fb_closed_form(0.3, 1.0)
    for phi in (0.5, -0.4, 1.6):
        q = cc.ik((1, _row(np.eye(3), [0, 0, 0])), rotation=_rot([0, 0, 1], phi), guess=guess)
        _fb_close(q, _fb_closed_form(phi, 1.0))
    phis = np.array([0.4, 1.1, -0.9])
    res = cc.ik_batch(
        (1, _row(np.eye(3), [0, 0, 0])), rotations=[_rot([0, 0, 1], p) for p in phis], guess=guess
    )
    assert res.ok.all()
    for k, phi in enumerate(phis):
        _fb_close(res.q[k], _fb_closed_form(phi, 1.0))


# -------------------------------------------------------------------- the 3R arm
D0, L1, L2 = 0.4, 0.5, 0.35  # base height, upper arm, forearm [m]
TOOL = _row(np.eye(3), [0.0, 0.0, L2])


def _arm():
    model = pin.Model()
    j1 = model.addJoint(0, pin.JointModelRZ(), _se3(), "yaw")
    j2 = model.addJoint(j1, pin.JointModelRY(), _se3(p=(0, 0, D0)), "shoulder")
    j3 = model.addJoint(j2, pin.JointModelRY(), _se3(p=(0, 0, L1)), "elbow")
    return model, _core(CoreArrays.from_model(model), {"tool": (j3, TOOL)})


def _arm_tool(q: np.ndarray) -> np.ndarray:
    r = L1 * math.sin(q[1]) + L2 * math.sin(q[1] + q[2])
    z = D0 + L1 * math.cos(q[1]) + L2 * math.cos(q[1] + q[2])
    return np.array([r * math.cos(q[0]), r * math.sin(q[0]), z])


def _arm_ik(p: np.ndarray, elbow: float) -> np.ndarray:
    """Closed-form IK (r > 0 branch), elbow: the sign of q3."""
    r, zz = math.hypot(p[0], p[1]), p[2] - D0
    c3 = (r * r + zz * zz - L1 * L1 - L2 * L2) / (2 * L1 * L2)
    q3 = elbow * math.acos(c3)
    q2 = math.atan2(r, zz) - math.atan2(L2 * math.sin(q3), L1 + L2 * math.cos(q3))
    return np.array([math.atan2(p[1], p[0]), q2, q3])


@pytest.mark.parametrize("elbow", [1.0, -1.0])
def test_arm_ik_is_the_closed_form_elbow_solution(elbow: float) -> None:
    _, cc = _arm()
    guess = _arm_ik(_arm_tool(np.array([0.1, 0.5 if elbow > 0 else 1.1, 0.9 * elbow])), elbow)
    np.testing.assert_allclose(
        cc.frame_placement(guess, "tool")[:3, 3], _arm_tool(guess), atol=1e-14
    )
    for target in ([0.5, 0.1, 0.6], [0.2, -0.4, 0.9], [-0.5, 0.3, 0.3], [-0.3, -0.45, 0.5]):
        p = np.array(target)
        q = cc.ik("tool", position=p, guess=guess)
        np.testing.assert_allclose(_arm_tool(q), p, atol=1e-12)
        np.testing.assert_allclose(q, _arm_ik(p, elbow), atol=1e-9)
    # the same frame, now a rotation task (the kind is not the one cached): Rz(q1) Ry(q2 + q3)
    R = _rot([0, 0, 1], 0.7) @ _rot([0, 1, 0], 1.2)
    assert cc.solve_ik("tool", None, R, guess) == 0  # rank 2: the least-norm steps reach it
    np.testing.assert_allclose(cc.frame_placement(cc.q_out, "tool")[:3, :3], R, atol=1e-10)
    assert cc.q_out[0] == pytest.approx(0.7, abs=1e-10)
    assert cc.q_out[1] + cc.q_out[2] == pytest.approx(1.2, abs=1e-10)
    assert cc.solve_ik("tool", np.array([0.5, 0.1, 0.6]), None, guess) == 0
    np.testing.assert_allclose(_arm_tool(cc.q_out), [0.5, 0.1, 0.6], atol=1e-12)


def test_ik_refuses_bad_targets_and_joints_and_checks_rotations_only_when_asked() -> None:
    _, cc = _arm()
    guess = np.array([0.1, 0.5, 0.9])
    with pytest.raises(InvalidArgument):  # a joint past the last
        cc.ik((cc.njoints, TOOL), position=np.array([0.5, 0.1, 0.6]), guess=guess)
    with pytest.raises(InvalidArgument):  # a reflection is not a rotation
        cc.ik("tool", rotation=np.diag([1.0, 1.0, -1.0]), guess=guess)
    off = _rot([0, 1, 0], 1.0) @ (np.eye(3) + 1e-7 * np.array([[0, 1, 0], [1, 0, 0], [0, 0, 0]]))
    with pytest.raises(InvalidArgument):  # R^T R - I of 2e-7, above 1e-9
        cc.ik("tool", rotation=off, guess=guess)
    # not checked: it is solved as the nearest reachable orientation's problem (no refusal)
    assert cc.solve_ik("tool", None, off, guess, check_rotation=False) != 3
    assert cc.solve_ik("tool", None, off, guess, check_rotation=True) == 3


# ------------------------------------------------- a chain whose Newton step is exact
def _slides():
    """Two prisms along x from the world; the closure makes their origins coincide:
    c = (q1 - q2, 0, 0) [m]. The second is actuated, the first passive (velocity 0)."""
    model = pin.Model()
    j1 = model.addJoint(0, pin.JointModelPX(), _se3(), "passive")
    j2 = model.addJoint(0, pin.JointModelPX(), _se3(), "actuated")
    arrays = CoreArrays.from_model(model, [(3, j1, _se3(), j2, _se3())], [0], [j2])
    assert list(arrays.passive_v) == [0]
    return _core(arrays)


@pytest.mark.parametrize("keep_mode", [True, False])
def test_a_linear_closure_is_solved_in_one_exact_step(keep_mode: bool) -> None:
    cc = _slides()
    qa = np.array([1.0])
    assert cc.solve_fk(qa, np.array([0.75, 1.0]), max_iter=1, keep_mode=keep_mode) == 0
    np.testing.assert_array_equal(cc.q_out, [1.0, 1.0])
    assert cc.report.iterations == 1 and cc.report.residual == 0.0
    # max_iter = 0 accepted: no step; the guess is not a solution
    assert cc.solve_fk(qa, np.array([0.75, 1.0]), max_iter=0, keep_mode=keep_mode) == 1
    with pytest.raises(Exception, match="FK"):
        cc.fk(qa, np.array([0.75, 1.0]), max_iter=0, keep_mode=keep_mode)
    # a residual of 1e-10 m is above the default 1e-12: a step is taken
    q = cc.fk(qa, np.array([1.0 - 1e-10, 1.0]), keep_mode=keep_mode)
    np.testing.assert_array_equal(q, [1.0, 1.0])
    assert cc.report.iterations == 1


@pytest.mark.parametrize("keep_mode", [True, False])
def test_convergence_is_a_residual_at_most_the_tolerance(keep_mode: bool) -> None:
    cc = _slides()
    qa, guess = np.array([1.0]), np.array([0.5, 1.0])  # |c| = 0.5 exactly
    assert cc.solve_fk(qa, guess, tol=0.5, max_iter=0, keep_mode=keep_mode) == 0
    assert cc.report.iterations == 0 and cc.report.residual == 0.5
    np.testing.assert_array_equal(cc.q_out, guess)
    below = math.nextafter(0.5, 0.0)
    assert cc.solve_fk(qa, guess, tol=below, max_iter=0, keep_mode=keep_mode) == 1
    for tol in (0.0, -1.0, math.inf, math.nan):
        with pytest.raises(InvalidArgument):
            cc.fk(qa, guess, tol=tol)
    assert cc.solve_fk(qa, np.array([math.nan, 1.0])) == 3  # a guess not finite


# ----------------------------------------------------- LU and the pivoted Cholesky
def _linalg():
    lib = library()
    dp, ip = ctypes.POINTER(ctypes.c_double), ctypes.POINTER(ctypes.c_int)
    lib.pmc_lu_factor.argtypes = [ctypes.c_int, dp, ip, ip, ctypes.c_double, ip, ctypes.c_int]
    lib.pmc_lu_factor.restype = ctypes.c_int
    lib.pmc_lu_solve.argtypes = [ctypes.c_int, dp, ip, dp]
    lib.pmc_lu_solve.restype = None
    lib.pmc_pchol_factor.argtypes = [ctypes.c_int, dp, ip, ctypes.c_double, dp]
    lib.pmc_pchol_factor.restype = ctypes.c_int
    lib.pmc_pchol_solve.argtypes = [ctypes.c_int, ctypes.c_int, dp, ip, dp, dp]
    lib.pmc_pchol_solve.restype = None
    return lib


def _d(a: np.ndarray):
    return a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))


def _i(a: np.ndarray):
    return a.ctypes.data_as(ctypes.POINTER(ctypes.c_int))


def lu(A: np.ndarray, rtol: float = 1e-13, stop: int = 0):
    """(singular flag, det sign, factors, pivots) of pmc_lu_factor."""
    n = len(A)
    F = np.ascontiguousarray(A, dtype=np.float64).copy()
    piv, cols, sign = np.zeros(n, np.int32), np.zeros(n, np.int32), np.zeros(1, np.int32)
    flag = _linalg().pmc_lu_factor(n, _d(F), _i(piv), _i(sign), rtol, _i(cols), stop)
    return flag, int(sign[0]), F, piv


def lu_solve(F: np.ndarray, piv: np.ndarray, b: np.ndarray) -> np.ndarray:
    x = np.ascontiguousarray(b, dtype=np.float64).copy()
    _linalg().pmc_lu_solve(len(F), _d(F), _i(piv), _d(x))
    return x


def pchol(S: np.ndarray, rtol: float):
    n = len(S)
    L = np.ascontiguousarray(S, dtype=np.float64).copy()
    perm, col = np.zeros(n, np.int32), np.zeros(n)
    rank = _linalg().pmc_pchol_factor(n, _d(L), _i(perm), rtol, _d(col))
    return rank, L, perm


def pchol_solve(L: np.ndarray, rank: int, perm: np.ndarray, b: np.ndarray) -> np.ndarray:
    x, tmp = np.ascontiguousarray(b, dtype=np.float64).copy(), np.zeros(len(L))
    _linalg().pmc_pchol_solve(len(L), rank, _d(L), _i(perm), _d(x), _d(tmp))
    return x


def test_lu_solves_and_signs_as_numpy(rng: np.random.Generator) -> None:
    for n in range(1, 8):
        for _ in range(6):
            A = rng.normal(size=(n, n))
            A[rng.random((n, n)) < 0.3] = 0.0  # sparse rows: the elimination skips zeros
            A += np.diag(rng.choice([-1.0, 1.0], n) * 0.5)
            if abs(np.linalg.det(A)) < 1e-3:
                continue
            b = rng.normal(size=n)
            flag, sign, F, piv = lu(A)
            assert flag == 0
            assert sign == np.sign(np.linalg.det(A))
            np.testing.assert_allclose(
                lu_solve(F, piv, b), np.linalg.solve(A, b), rtol=1e-10, atol=1e-12
            )
    # ill-conditioned (Hilbert, cond ~ 1e7): as accurate as numpy's LAPACK
    n = 6
    Hb = 1.0 / (np.arange(n)[:, None] + np.arange(n)[None, :] + 1.0)
    x = rng.normal(size=n)
    flag, sign, F, piv = lu(Hb)
    assert flag == 0 and sign == 1
    np.testing.assert_allclose(lu_solve(F, piv, Hb @ x), x, rtol=1e-7)


def test_lu_takes_the_pivot_it_must() -> None:
    A = np.array([[1e-10, 1.0], [1.0, 1.0]])
    b = np.array([1.0, 2.0])
    flag, sign, F, piv = lu(A)
    assert flag == 0 and list(piv) == [1, 1]  # the row of the largest |entry| first
    assert sign == -1  # det = 1e-10 - 1
    np.testing.assert_allclose(lu_solve(F, piv, b), np.linalg.solve(A, b), rtol=1e-15)
    # a swap on a later column, a negative pivot
    A = np.array([[2.0, 1.0, 1.0], [1.0, 0.5, 3.0], [4.0, -1.0, 0.0]])
    flag, sign, F, piv = lu(A)
    assert flag == 0 and sign == np.sign(np.linalg.det(A))
    np.testing.assert_allclose(
        lu_solve(F, piv, [1.0, 2.0, 3.0]), np.linalg.solve(A, [1.0, 2.0, 3.0])
    )


def test_lu_refuses_singular_matrices_at_its_relative_threshold() -> None:
    assert lu(np.array([[1.0, 2.0], [2.0, 4.0]]))[0] == 1
    flag, sign, _, _ = lu(np.zeros((2, 2)))
    assert flag == 1 and sign == 0
    flag, sign, _, _ = lu(np.array([[1.0, 2.0], [2.0, 4.0]]), stop=1)
    assert flag == 1 and sign == 0
    # a pivot not above rtol * max|A| is singular; just above it is not
    D = np.diag([1.0, 2.0**-10])
    assert lu(D, rtol=2.0**-10)[0] == 1
    assert lu(D, rtol=2.0**-11)[0] == 0
    assert lu(np.diag([1.0, 1e-10]), rtol=1e-12)[0] == 0
    assert lu(np.array([[1.0, 0.0], [0.0, math.nan]]))[0] == 1


def test_pivoted_cholesky_ranks_and_solves_as_numpy(rng: np.random.Generator) -> None:
    for n in range(1, 7):
        for rank in range(1, n + 1):
            A = rng.normal(size=(n + 2, rank)) @ rng.normal(size=(rank, n))
            A *= rng.uniform(0.1, 10.0, n)  # columns of different sizes: pivots to take
            S = A.T @ A
            r, L, perm = pchol(S, 1e-10)
            assert r == rank == np.linalg.matrix_rank(S)
            assert perm[0] == np.argmax(np.diag(S))  # the largest diagonal first
            assert sorted(perm) == list(range(n))
            b = S @ rng.normal(size=n)  # in the range of S
            x = pchol_solve(L, r, perm, b)
            np.testing.assert_allclose(S @ x, b, rtol=0, atol=1e-8 * np.abs(b).max())
            assert np.all(x[perm[r:]] == 0.0)  # the dropped unknowns are 0
            if r == n:
                np.testing.assert_allclose(x, np.linalg.solve(S, b), rtol=1e-8)
    # a pivot of about 1e-12 of the largest is kept at rtol 1e-14, dropped at 1e-11
    Q = _rot([1, 2, 3], 0.7)
    S = Q @ np.diag([1.0, 1e-12, 0.3]) @ Q.T
    assert pchol(S, 1e-14)[0] == 3
    assert pchol(S, 1e-11)[0] == 2


def test_the_model_check_refuses_a_joint_its_own_parent_and_a_repeated_row() -> None:
    arrays = CoreArrays.from_model(TREE)
    arrays.parent[3] = 3  # pmc.h: parent[i] < i
    with pytest.raises(InvalidArgument, match="parent index not below"):
        _core(arrays)
    _, arrays = _four_bar(3)
    arrays.solver_rows = np.array([0, 0], dtype=np.int32)  # rows strictly increasing
    with pytest.raises(InvalidArgument, match="solver rows"):
        _core(arrays)
    arrays.solver_rows = np.array([0, 1], dtype=np.int32)
    assert _core(arrays).n_constraints == 3
    # without solver rows, every closure row is one (3 of a '3d', 6 of a '6d')
    model, _ = _four_bar(3)
    for rows in (3, 6):
        closure = (rows, 2, _se3(p=(B_, 0, 0)), 3, _se3(p=(C_, 0, 0)))
        arr = CoreArrays.from_model(model, [closure, closure], actuated_joints=[1])
        assert list(arr.solver_rows) == list(range(2 * rows)) and arr.nrows == 2 * rows


def test_a_wrist_reaches_every_orientation_in_its_guess_mode() -> None:
    """A ZYX spherical joint: rotation IK, square; far targets take the continuation
    along the geodesic from the guess's orientation (a Newton from the guess may turn
    into the other mode, cos q1 < 0). Whatever path it takes, the answer reaches R."""
    model = pin.Model()
    j = model.addJoint(0, pin.JointModelSphericalZYX(), _se3(), "wrist")
    cc = _core(CoreArrays.from_model(model), {"hand": (j, _row(np.eye(3), [0, 0, 0]))})
    guess = np.array([0.1, 0.2, 0.3])
    for k in range(40):
        R = Rotation.random(random_state=k).as_matrix()
        assert cc.solve_ik("hand", None, R, guess) == 0, k
        q = cc.q_out
        np.testing.assert_allclose(
            _rot([0, 0, 1], q[0]) @ _rot([0, 1, 0], q[1]) @ _rot([1, 0, 0], q[2]), R, atol=1e-10
        )
        assert math.cos(q[1]) > 0.0  # the guess's mode (det of the rotation rows, cos q1)


def test_the_tracked_fk_refuses_the_rocker_past_its_reach_and_says_where() -> None:
    """The four-bar driven by its rocker, solved on all three rows of its '3d' closure
    (the z row is zero: a tall passive block, no assembly sign, so FK tracks the path).
    The rocker's reach ends where crank and coupler stretch into one line: the rocker's
    tip at A_ + B_ from the crank's pivot, cos t3 = ((A_ + B_)^2 - G_^2 - C_^2) / (2 G_ C_)
    (law of cosines). From t3 = 2 to a target below that limit the refusal names the
    fraction of the path where the limit lies and why (no solution beyond: the steps
    shrink), and the last point tracked is there, crank and coupler in line."""
    model = pin.Model()
    j1 = model.addJoint(0, pin.JointModelRUBZ(), _se3(), "crank")
    j2 = model.addJoint(j1, pin.JointModelRZ(), _se3(p=(A_, 0, 0)), "coupler")
    j3 = model.addJoint(0, pin.JointModelRZ(), _se3(p=(G_, 0, 0)), "rocker")
    closure = (3, j2, _se3(p=(B_, 0, 0)), j3, _se3(p=(C_, 0, 0)))
    cc = _core(CoreArrays.from_model(model, [closure], None, [j3]))
    # the guess at t3 = 2, by hand: the crank tip on the circle |X - P| = B_ about the
    # rocker's tip X, the elbow up (crank angle = direction of X + the triangle's angle)
    t3 = 2.0
    X = np.array([G_ + C_ * math.cos(t3), C_ * math.sin(t3)])
    r = float(np.linalg.norm(X))
    phi = math.atan2(X[1], X[0]) + math.acos((A_**2 + r**2 - B_**2) / (2 * A_ * r))
    P = A_ * np.array([math.cos(phi), math.sin(phi)])
    guess = np.array([math.cos(phi), math.sin(phi), math.atan2(*(X - P)[::-1]) - phi, t3])
    assert np.linalg.norm(cc.residual(guess)) < 1e-14
    limit = math.acos(((A_ + B_) ** 2 - G_**2 - C_**2) / (2 * G_ * C_))
    for target in (1.3, 1.0):
        t_star = (t3 - limit) / (t3 - target)  # fraction of the path at the limit
        with pytest.raises(ConvergenceError) as info:
            cc.fk(np.array([target]), guess)
        found = re.search(r"singularity at (\S+) of the way \(([^)]*)\)", str(info.value))
        assert found, str(info.value)
        assert float(found.group(1)) == pytest.approx(t_star, abs=1e-3), str(info.value)
        assert found.group(2) == "the steps shrink to nothing"
        assert t_star - 1e-4 < cc.report.track_t <= t_star
        q = cc.q_out  # the last point tracked: at the limit, the coupler in the crank's line
        assert cc.actuated(q)[0] == pytest.approx(t3 + (target - t3) * cc.report.track_t)
        assert abs(math.remainder(q[2], 2 * math.pi)) < 0.01
        assert np.linalg.norm(cc.residual(q)) < 1e-8
    # above the limit the same path is tracked to its end
    q = cc.fk(np.array([1.6]), guess)
    assert cc.actuated(q)[0] == 1.6 and np.linalg.norm(cc.residual(q)) <= 1e-12


def test_a_library_of_another_abi_is_refused_naming_both_versions(tmp_path) -> None:
    """A shared library built here whose pmc_abi_version() says 7 is refused by the
    loader, the message naming the version found (7) and the one the bindings need (the
    built core's own, which they load); one without the symbol cannot be loaded."""
    from pm_pin.core import _lib

    cc_bin = shutil.which("cc") or shutil.which("gcc")
    if cc_bin is None:
        pytest.skip("no C compiler")
    need = library().pmc_abi_version()  # the loaded core's: the ABI the bindings accepted
    for name, body in (
        ("other", "int pmc_abi_version(void) { return 7; }"),
        ("none", "int something_else(void) { return 2; }"),
    ):
        src, so = tmp_path / f"{name}.c", tmp_path / f"{name}.so"
        src.write_text(body + "\n")
        subprocess.run([cc_bin, "-shared", "-fPIC", "-o", str(so), str(src)], check=True)
        lib, why = _lib._open(str(so))
        assert lib is None
        if name == "other":
            assert why == f"{so} has ABI 7, these bindings need {need}"
        else:
            assert why.startswith(f"{so} cannot be loaded (")
    lib, why = _lib._open(library()._name)
    assert lib is not None and why == ""


def test_a_known_guess_mode_gives_the_same_solutions_bit_for_bit() -> None:
    """pmc_options.guess_mode (the mode the caller knows its guess to have, as the
    LinuxCNC component passes its last solution's) changes no answer: along a moving
    hexapod pose, from each last solution, q and the report equal those of the solve
    that computes the mode at the guess, bit for bit, at the same pose (the guess solves
    the task: no Newton step) and after a step. A false claim is refused, not taken."""
    from pathlib import Path

    from pm_pin.core import CoreChain
    from pm_pin.core.chain import BAD_INPUT, OK, _Options
    from pm_pin.machine.model import Machine

    root = Path(__file__).resolve().parents[1]
    m = Machine.load(root / "machines/hexapod/hexapod.toml")
    cc = CoreChain.from_chain(m.cm)
    M = cc.frame_placement(m.cm.q_home, m.tool_frame)
    fields = ("status", "iterations", "residual", "mode", "mode_guess")

    def known(p, R, guess, mode):
        opt = _Options(1e-10, 50, 1, 1e-9, mode)
        cc._set_task(m.tool_frame, p, R)
        out = np.empty(cc.nq)
        status = cc._cik(cc._ctx, p, R, guess, out, ctypes.addressof(opt))
        return status, out, tuple(getattr(cc.report, f) for f in fields)

    assert _Options(1e-10, 50, 1, 1e-9).guess_mode == 0  # the Python default: computed
    guess, mode, steps = m.cm.q_home.copy(), 0, 0
    offsets = [0.0, 0.0, 1e-5, 1e-5, 2e-5, 5e-3, 5e-3, -4e-3]  # [m]; repeats: no step
    for k, d in enumerate(offsets):
        p = M[:3, 3] + np.array([d, -0.5 * d, 0.3 * d])
        R = M[:3, :3] @ _rot([1.0, 2.0, 0.5], 20.0 * d)
        assert cc.solve_ik(m.tool_frame, p, R, guess, tol=1e-10, check_rotation=True) == OK
        q_ref = cc.q_out.copy()
        rep_ref = tuple(getattr(cc.report, f) for f in fields)
        if k:  # from the last solution with its reported mode
            status, q, rep = known(p, R, guess, mode)
            assert status == OK
            assert q.tobytes() == q_ref.tobytes()
            assert rep == rep_ref
            steps += rep[1] > 0
        guess, mode = q_ref, rep_ref[3]
    assert mode in (-1, 1) and 0 < steps < len(offsets) - 1  # both cases were met
    p = M[:3, 3] + np.array([3e-3, 0.0, 0.0])
    status, q, rep = known(p, M[:3, :3], guess, -mode)  # the other mode, falsely claimed
    assert status != OK
    status, q, _ = known(p, M[:3, :3], guess, 2)
    assert status == BAD_INPUT and q.tobytes() == guess.tobytes()
