"""The generic closure equations and solvers: Jacobians and drift against finite
differences, redundant rows by rank, working modes, input checks, the velocity map."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from pm_pin.chain import ChainModel
from pm_pin.chain.model import independent_rows
from pm_pin.errors import ConvergenceError, InvalidArgument, SingularConfiguration

OWN = Path(__file__).resolve().parent / "data" / "own"
EPR = Path(__file__).resolve().parent / "data" / "example_parallel_robots"
_spec = importlib.util.spec_from_file_location("own_generate", OWN / "generate.py")
assert _spec is not None and _spec.loader is not None
GEN = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(GEN)

CHAINS = {
    "four_bar (6d, planar)": (OWN / "four_bar/robot.urdf", OWN / "four_bar/robot.yaml"),
    "agile_eye (6d, spherical)": (OWN / "agile_eye/robot.urdf", OWN / "agile_eye/robot.yaml"),
    "stewart (3d, balls)": (OWN / "stewart/robot.urdf", OWN / "stewart/robot.yaml"),
    "5bar_iso6d (6d, a ball)": (
        EPR / "5bar_linkage_iso6d/robot.urdf",
        EPR / "5bar_linkage_iso6d/robot.yaml",
    ),
}
_CACHE: dict[tuple[str, str], ChainModel] = {}


def _chain(name: str, backend: str = "auto") -> ChainModel:
    if (name, backend) not in _CACHE:
        u, y = CHAINS[name]
        _CACHE[name, backend] = ChainModel.from_files(u, y, meshes=False, backend=backend)
    return _CACHE[name, backend]


def _fd_jacobian(cm: ChainModel, q: np.ndarray, h: float = 1e-7) -> np.ndarray:
    cols = []
    for k in range(cm.nv):
        e = np.zeros(cm.nv)
        e[k] = h
        cp = cm.residual(pin.integrate(cm.model, q, e))
        cm_ = cm.residual(pin.integrate(cm.model, q, -e))
        cols.append((cp - cm_) / (2 * h))
    return np.array(cols).T


@pytest.mark.parametrize("name", sorted(CHAINS))
def test_closure_jacobian_matches_finite_differences_off_the_manifold(name: str, rng) -> None:
    cm = _chain(name)
    for _ in range(3):
        q = pin.integrate(cm.model, cm.q_home, rng.uniform(-0.2, 0.2, cm.nv))
        assert np.linalg.norm(cm.residual(q)) > 1e-3  # really off the manifold
        G = cm.constraint_jacobian(q)
        assert np.allclose(G, _fd_jacobian(cm, q), atol=1e-7)


@pytest.mark.parametrize("name", sorted(CHAINS))
def test_closure_drift_is_the_second_derivative_along_a_consistent_motion(name: str, rng) -> None:
    """gamma = d2c/dt2 along q(t) = integrate(q, t v), zero joint acceleration, G v = 0."""
    cm = _chain(name)
    qa = cm.actuated(cm.q_home) + rng.uniform(-0.01, 0.01, len(cm.idx_actuated))
    q = cm.fk(qa)
    v = cm.velocity_map(q) @ rng.normal(size=len(cm.idx_actuated))
    assert np.max(np.abs(cm.constraint_jacobian(q) @ v)) < 1e-10
    gamma = cm.constraint_drift(q, v)
    h = 1e-4
    c = [cm.residual(pin.integrate(cm.model, q, t * v)) for t in (-h, 0.0, h)]
    d2c = (c[0] - 2 * c[1] + c[2]) / (h * h)
    assert np.allclose(gamma, d2c, atol=1e-5 * (1 + np.max(np.abs(gamma))))
    assert np.max(np.abs(gamma)) > 1e-5  # not trivially zero


def test_frame_closure_is_log6_of_the_relative_placement() -> None:
    cm = _chain("agile_eye (6d, spherical)")
    q = pin.integrate(cm.model, cm.q_home, np.full(cm.nv, 0.1))
    c = cm.residual(q)
    m, d = cm.model, cm.data
    for k, closure in enumerate(cm.closures):
        oMa = pin.updateFramePlacement(m, d, closure.fa)
        oMb = pin.updateFramePlacement(m, d, closure.fb)
        assert np.allclose(c[6 * k : 6 * k + 6], pin.log6(oMa.inverse() * oMb).vector, atol=1e-15)


@pytest.mark.parametrize("name", ["four_bar (6d, planar)", "agile_eye (6d, spherical)"])
def test_independent_rows_have_the_rank_of_g_on_the_manifold(name: str, rng) -> None:
    cm = _chain(name)
    for _ in range(5):
        qa = cm.actuated(cm.q_home) + rng.uniform(-0.3, 0.3, len(cm.idx_actuated))
        q = cm.fk(qa)
        G = cm.constraint_jacobian(q)
        sv = np.linalg.svd(G, compute_uv=False)
        rank = int(np.sum(sv > 1e-9 * sv[0]))
        assert len(cm.independent_rows) == rank == cm.n_constraints - cm.redundant_rows
        assert np.linalg.matrix_rank(G[cm.independent_rows]) == rank


def test_greedy_rows_pick_the_first_independent_ones() -> None:
    G = np.array([[1.0, 0.0], [2.0, 0.0], [0.0, 0.0], [1.0, 1.0], [3.0, 1.0]])
    assert independent_rows(G).tolist() == [0, 3]
    assert independent_rows(np.zeros((2, 3))).tolist() == []


def test_projection_with_redundant_rows_lands_on_the_manifold(rng) -> None:
    cm = _chain("agile_eye (6d, spherical)")
    for _ in range(5):
        q = pin.integrate(cm.model, cm.q_home, rng.uniform(-0.3, 0.3, cm.nv))
        p = cm.project(q)
        assert np.linalg.norm(cm.residual(p)) < 1e-12


# ------------------------------------------------------------- working modes
def _crossed_guess(cm: ChainModel, theta: float) -> np.ndarray:
    """A configuration near the crossed four-bar (the other root of the loop equation)."""
    a, b, c, d = (GEN.FOUR_BAR[k] for k in "abcd")
    A = np.array([a * math.cos(theta), a * math.sin(theta)])
    D = np.array([d, 0.0])
    u = (D - A) / np.linalg.norm(D - A)
    L = float(np.linalg.norm(D - A))
    x = (b * b - c * c + L * L) / (2 * L)
    B = A + x * u - math.sqrt(b * b - x * x) * np.array([-u[1], u[0]])  # below A -> D
    phi = math.atan2(B[1] - A[1], B[0] - A[0])
    psi = math.atan2(B[1], B[0] - d)
    q = np.array([theta, phi - theta, psi, phi - psi])
    return q + 0.01


def test_fk_keeps_the_assembly_mode_of_the_guess() -> None:
    cm = _chain("four_bar (6d, planar)")
    theta = 1.2
    open_q = cm.fk([theta])
    crossed_q = cm.fk([theta], _crossed_guess(cm, theta))
    assert cm.assembly_sign(open_q) == -cm.assembly_sign(crossed_q) != 0
    assert abs(open_q[2] - crossed_q[2]) > 0.5  # the rocker sits elsewhere
    path = cm.fk_path(np.linspace(theta, theta + 2 * math.pi, 40)[:, None], crossed_q)
    assert {cm.assembly_sign(q) for q in path} == {cm.assembly_sign(crossed_q)}


def test_fk_refuses_to_jump_to_another_mode() -> None:
    cm = _chain("four_bar (6d, planar)")
    q = cm.fk([1.2])
    # the guess's mode is refused if the solve lands in the other one: keep_mode off finds it
    far = _crossed_guess(cm, 1.2)
    assert cm.assembly_sign(cm.fk([1.2], far, keep_mode=False)) != cm.assembly_sign(q)


# --------------------------------------------------------------- input checks
@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda cm: cm.fk([math.nan]), "actuated values contains NaN"),
        (lambda cm: cm.fk([0.1, 0.2]), r"must have shape \(\.\.\., 1\)"),
        (lambda cm: cm.fk([0.1], guess=np.zeros(3)), r"guess must have shape \(4,\)"),
        (lambda cm: cm.fk([0.1], guess=[0, 0, 0, math.inf]), "guess contains NaN"),
        (lambda cm: cm.ik("coupler_tipp", position=[0, 0, 0]), "did you mean 'coupler_tip'"),
        (lambda cm: cm.ik("coupler_tip"), "give a target position, rotation or both"),
        (lambda cm: cm.ik("coupler_tip", rotation=2 * np.eye(3)), "not a rotation"),
        (lambda cm: cm.ik("coupler_tip", rotation=np.diag([1, 1, -1])), "reflection"),
        (lambda cm: cm.ik("coupler_tip", position=[0, math.nan, 0]), "position contains NaN"),
        (lambda cm: cm.residual(np.ones(4) * 1j), "complex"),
    ],
)
def test_bad_inputs_are_refused(call, match: str) -> None:
    with pytest.raises(InvalidArgument, match=match):
        call(_chain("four_bar (6d, planar)"))


def test_ik_out_of_reach_says_so() -> None:
    cm = _chain("four_bar (6d, planar)")
    with pytest.raises(ConvergenceError, match="closed-loop IK of frame 'coupler_tip'"):
        cm.ik("coupler_tip", position=[5.0, 0.0, 0.01])


def test_fk_out_of_reach_says_so() -> None:
    stewart = _chain("stewart (3d, balls)")
    s = np.array([0.5, -0.2, 0.0, 0.0, 0.0, 0.0])  # |L1 - L2| > |B1B2| + |P1P2|
    with pytest.raises(ConvergenceError, match="well conditioned"):
        stewart.fk(s)


# ---------------------------------------------------------------- velocities
def test_velocity_map_is_tangent_and_identity_on_the_actuators(rng) -> None:
    cm = _chain("stewart (3d, balls)")
    q = cm.fk(rng.uniform(-0.01, 0.01, 6))
    V = cm.velocity_map(q)
    assert np.allclose(cm.constraint_jacobian(q) @ V, 0.0, atol=1e-12)
    assert np.allclose(V[cm.idx_actuated], np.eye(6))


def test_actuation_jacobian_inverts_the_output_rate_and_refuses_a_toggle() -> None:
    cm = _chain("four_bar (6d, planar)")
    rocker = cm.model.joints[cm.model.getJointId("rocker")].idx_v
    q = cm.q_home
    J = cm.actuation_jacobian(q, "rocker_link", rows=[5])  # crank rate per rocker rate
    assert J.shape == (1, 1)
    assert J[0, 0] == pytest.approx(1.0 / cm.velocity_map(q)[rocker, 0], rel=1e-12)
    # crank and coupler in line: the rocker stops while the crank turns (a toggle)
    a, b, c, d = (GEN.FOUR_BAR[k] for k in "abcd")
    toggle = math.acos(((a + b) ** 2 + d * d - c * c) / (2 * (a + b) * d))
    theta0 = float(cm.actuated(q)[0])
    q_t = cm.fk_path(np.linspace(theta0, toggle, 20)[:, None])[-1]
    assert abs(cm.velocity_map(q_t)[rocker, 0]) < 1e-9
    with pytest.raises(SingularConfiguration):
        cm.actuation_jacobian(q_t, "rocker_link", rows=[5])


def test_a_warm_started_fk_path_reuses_its_step_operator() -> None:
    """Along a smooth path each FK needs the mode check's Jacobian and few others (the
    Python engine's warm start: the core keeps none, its warm start is the guess)."""
    cm = ChainModel.from_files(*CHAINS["stewart (3d, balls)"], meshes=False, backend="python")
    path = np.linspace(0.0, 0.02, 50)[:, None] * np.array([1.0, -1.0, 0.5, 0.2, -0.3, 0.8])
    servo = cm.servo()
    q = servo.fk(path[0])
    calls = {"jac": 0}
    jac = cm._jac

    def counting():
        calls["jac"] += 1
        return jac()

    cm._jac = counting
    try:
        for qa in path[1:]:
            q = servo.fk(qa)
    finally:
        del cm._jac
    assert calls["jac"] <= 1.3 * (len(path) - 1)
    calls["jac"] = 0
    cm._jac = counting
    try:
        cm.fk(path[-1] * 0.9, q)
    finally:
        del cm._jac
    assert calls["jac"] >= 2  # cold: a Jacobian to step with, one for the mode check


def test_fk_path_mode_is_det_gp_with_few_determinants(monkeypatch) -> None:
    """Along a path the mode after each FK is sign det G_p, though it is mostly certified
    from the last operator (|I - G_p X| <= 1/2) instead of computed; a far guess in the
    other mode is still caught by its own determinant."""
    from pm_pin.chain import solve

    cm = _chain("stewart (3d, balls)", backend="python")  # the Python engine's certificate
    path = np.linspace(0.0, 0.02, 50)[:, None] * np.array([1.0, -1.0, 0.5, 0.2, -0.3, 0.8])
    servo = cm.servo()
    q = servo.fk(path[0])
    dets = {"n": 0}
    det = solve._det

    def counting(M: np.ndarray) -> float:
        dets["n"] += 1
        return det(M)

    monkeypatch.setattr(solve, "_det", counting)
    signs = []
    for qa in path[1:]:
        q = servo.fk(qa)
        signs.append(cm.assembly_sign(q, servo.warm))  # the sign the FK left for its solution
        Gp = cm.constraint_jacobian(q)[:, cm.idx_passive]
        assert signs[-1] == int(np.sign(np.linalg.det(Gp))) != 0
    assert dets["n"] <= 2  # certified, not computed

    # a 5-bar (square G_p, every row independent): after a certified path in one mode, a
    # guess in the other keeps its own, its determinant computed
    five = ChainModel.from_files(
        EPR / "5bar_linkage_iso3d/robot.urdf",
        EPR / "5bar_linkage_iso3d/robot.yaml",
        meshes=False,
        backend="python",
    )
    home = np.array(five.q_home)
    path = five.actuated(home) + np.linspace(0.0, 0.05, 30)[:, None]
    servo = five.servo(home)
    for qa in path:
        q = servo.fk(qa)
    other = home.copy()
    other[five.idx_passive] = np.random.default_rng(2).uniform(-3.0, 3.0, len(five.idx_passive))
    crossed = five.fk(path[-1], other, keep_mode=False)
    assert five.assembly_sign(crossed) == -five.assembly_sign(q) != 0
    q_other = five.fk(path[-1] + 0.01, crossed)
    Gp = five.constraint_jacobian(q_other)[:, five.idx_passive]
    assert five.assembly_sign(q_other) == five.assembly_sign(crossed)
    assert five.assembly_sign(q_other) == int(np.sign(np.linalg.det(Gp)))
    # the certificate itself: the operator of one mode does not certify the other's G_p
    for qa in path[::-1]:
        q = servo.fk(qa)
    Gp = five.constraint_jacobian(crossed)[:, five.idx_passive]  # leaves its kinematics in data
    sign = five._sign_after_solve(crossed, servo.warm)  # as right after a solve
    assert sign == int(np.sign(np.linalg.det(Gp))) == -five.assembly_sign(q)


def test_ik_of_a_position_only_and_of_an_orientation_only() -> None:
    five = ChainModel.from_files(
        EPR / "5bar_linkage/robot.urdf", EPR / "5bar_linkage/robot.yaml", meshes=False
    )
    fid = five.model.getFrameId("effector")
    q_ref = five.fk(five.actuated(five.q_home) + np.array([0.1, -0.05]))
    p = np.array(pin.updateFramePlacement(five.model, five.data, fid).translation)
    q = five.ik("effector", position=p)  # 3 rows on a planar 2-DOF chain: one is redundant
    assert np.linalg.norm(five.residual(q)) < 1e-12
    assert np.allclose(pin.updateFramePlacement(five.model, five.data, fid).translation, p)
    assert np.allclose(five.actuated(q), five.actuated(q_ref), atol=1e-9)
    eye = _chain("agile_eye (6d, spherical)")
    R = pin.exp3(np.array([0.2, -0.1, 0.3]))
    q = eye.ik("platform_centre", rotation=R, check=False)
    M = pin.updateFramePlacement(eye.model, eye.data, eye.model.getFrameId("platform_centre"))
    assert np.allclose(M.rotation, R, atol=1e-12)


@pytest.mark.parametrize("name", ["5bar_linkage_iso3d", "5bar_linkage_iso6d"])
def test_simulation_drift_is_the_largest_closure_error_of_each_sample(name: str) -> None:
    """The drift a simulation records per step (from the constraint data for point
    closures, from the residual otherwise) is the largest norm of one closure's residual
    at that sample's configuration, recomputed here from scratch."""
    from pm_pin.chain import ChainDynamics

    epr = Path(__file__).resolve().parent / "data" / "example_parallel_robots" / name
    cm = ChainModel.from_files(epr / "robot.urdf", epr / "robot.yaml", meshes=False)
    dyn = ChainDynamics(cm)
    rng = np.random.default_rng(1)
    push = rng.normal(size=len(cm.idx_actuated))
    res = dyn.simulate(cm.q_home, 0.05, lambda t, q, v: push, dt=1e-3)
    assert res.max_drift > 1e-9  # the integration drifts a little: something to measure
    for k in (0, 10, 25, len(res.t) - 1):
        c = cm.residual(res.q[k])
        rows = [closure.rows for closure in cm.closures]
        blocks = np.split(c, np.cumsum(rows)[:-1])
        assert res.closure_drift[k] == pytest.approx(
            max(np.linalg.norm(b) for b in blocks), rel=1e-9, abs=1e-15
        )


def test_simulation_drift_without_live_views_of_the_constraint_data() -> None:
    """The drift of point closures is read through live views of the constraint data
    where Pinocchio's bindings give them; with bindings that hand out copies it is read
    from the data each step: the same drift."""
    from pm_pin.chain import ChainDynamics

    epr = Path(__file__).resolve().parent / "data" / "example_parallel_robots"
    cm = ChainModel.from_files(
        epr / "5bar_linkage_iso3d" / "robot.urdf",
        epr / "5bar_linkage_iso3d" / "robot.yaml",
        meshes=False,
    )
    push = np.random.default_rng(2).normal(size=len(cm.idx_actuated))
    live = ChainDynamics(cm)
    res = live.simulate(cm.q_home, 0.05, lambda t, q, v: push, dt=1e-3)
    assert live._drift_views is not None  # this Pinocchio gives them
    copies = ChainDynamics(cm)
    copies._live_translations = lambda: None  # type: ignore[method-assign]
    res_copies = copies.simulate(cm.q_home, 0.05, lambda t, q, v: push, dt=1e-3)
    assert copies._drift_views is None
    assert res.max_drift > 1e-9
    assert res_copies.closure_drift == pytest.approx(res.closure_drift, rel=1e-9, abs=1e-15)


#: Chains closed by points only: their c and G come from the point kernel.
POINT_CHAINS = {
    "stewart": (OWN / "stewart/robot.urdf", OWN / "stewart/robot.yaml"),
    "5bar_iso3d": (EPR / "5bar_linkage_iso3d/robot.urdf", EPR / "5bar_linkage_iso3d/robot.yaml"),
    "true_talos_2_legs": (
        EPR / "true_talos_2_legs/talos_full_v2.urdf",
        EPR / "true_talos_2_legs/robot.yaml",
    ),
}


def _point_chain(name: str) -> ChainModel:
    if name == "mechanism":
        from pm_pin import Mechanism

        return Mechanism().pinocchio()
    u, y = POINT_CHAINS[name]
    return ChainModel.from_files(u, y, meshes=False)


def _closure_wise(cm: ChainModel, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """c and G from each closure's own frames: the plain path the kernel replaces."""
    m, d = cm.model, cm.data
    pin.forwardKinematics(m, d, q)
    c = np.concatenate([cl.residual(m, d) for cl in cm.closures])
    pin.computeJointJacobians(m, d)
    return c, np.concatenate([cl.jacobian(m, d) for cl in cm.closures])


@pytest.mark.parametrize("name", [*sorted(POINT_CHAINS), "mechanism"])
def test_the_point_kernel_agrees_with_each_closures_frames(name: str, rng) -> None:
    """The one-view residual and the stacked contact Jacobian against the frames' own,
    off the manifold (where a wrong index, weight or sign shows) and on it."""
    cm = _point_chain(name)
    assert cm._points is not None and cm._points.index is None  # the hot loops' kernel
    qs = [cm.q_home] + [
        pin.integrate(cm.model, cm.q_home, rng.uniform(-0.5, 0.5, cm.nv)) for _ in range(5)
    ]
    for q in qs:
        c, G = cm.residual_and_jacobian(q)
        c0, G0 = _closure_wise(cm, q)
        assert np.max(np.abs(c - c0)) <= 1e-15 * (1.0 + np.max(np.abs(c0)))
        assert np.max(np.abs(G - G0)) <= 1e-15 * (1.0 + np.max(np.abs(G0)))


def test_the_point_kernel_of_a_larger_chain_takes_its_numbers_first(rng, monkeypatch) -> None:
    """Past the size where one product over every placement number pays, the kernel
    takes the 24 numbers of each closure first: the same c."""
    from pm_pin.chain import points

    monkeypatch.setattr(points, "_FULL_WEIGHTS", 0)
    cm = _point_chain("stewart")
    assert cm._points is not None and cm._points.index is not None
    for _ in range(3):
        q = pin.integrate(cm.model, cm.q_home, rng.uniform(-0.5, 0.5, cm.nv))
        c0 = _closure_wise(cm, q)[0]
        assert np.max(np.abs(cm.residual(q) - c0)) <= 1e-15 * (1.0 + np.max(np.abs(c0)))


def test_the_point_kernel_is_left_when_the_data_is_replaced(rng) -> None:
    """The kernel reads the memory of the data it was made for: another data object
    (a caller's) takes the frames' path, and gives that data's values."""
    cm = _point_chain("stewart")
    q = pin.integrate(cm.model, cm.q_home, rng.uniform(-0.3, 0.3, cm.nv))
    c_kernel, G_kernel = cm.residual_and_jacobian(q)
    cm.data = cm.model.createData()
    c, G = cm.residual_and_jacobian(q)
    c0, G0 = _closure_wise(cm, q)
    assert np.array_equal(c, c0) and np.array_equal(G, G0)
    assert np.allclose(c, c_kernel, rtol=0, atol=1e-15) and np.allclose(G, G_kernel, atol=1e-15)


def test_the_point_kernel_is_refused_where_its_view_would_not_read_the_placements() -> None:
    """A layout other than one block of column-major SE3s gives no kernel (frames' path)."""
    from pm_pin.chain import points

    cm = _point_chain("stewart")

    class Shifted:  # a data whose placements sit elsewhere than the view would read
        def __init__(self, data: pin.Data) -> None:
            self.oMi = list(data.oMi)[::-1]

    assert points._placements_view(cm.model, Shifted(cm.data)) is None
    assert points._placements_view(cm.model, cm.data) is not None


@pytest.mark.parametrize("name", ["stewart (3d, balls)", "5bar_linkage_iso3d"])
def test_simulation_fast_loop_is_the_general_loop_bit_for_bit(name: str) -> None:
    """Point closures whose errors lie at one stride in memory take the branch-free step
    loop (one copy of every error a step); it must give exactly what the general loop
    gives, which reads each error through its own view."""
    from pm_pin.chain import ChainDynamics

    if name in CHAINS:
        cm = _chain(name)
    else:
        cm = ChainModel.from_files(
            EPR / name / "robot.urdf", EPR / name / "robot.yaml", meshes=False
        )
    push = np.random.default_rng(3).normal(size=len(cm.idx_actuated))
    fast = ChainDynamics(cm)
    res = fast.simulate(cm.q_home, 0.05, lambda t, q, v: push + t, dt=1e-3)
    assert fast._error_block is not None  # this Pinocchio lays them out evenly
    # the block reads the live data: every row is its closure's translation error
    for row, cd in zip(fast._error_block, fast._cdata_list, strict=True):
        assert np.array_equal(row, cd.c1Mc2.translation)
    general = ChainDynamics(cm)
    general._strided_errors = lambda views: None  # type: ignore[method-assign]
    ref = general.simulate(cm.q_home, 0.05, lambda t, q, v: push + t, dt=1e-3)
    assert general._error_block is None and general._drift_views is not None
    assert res.max_drift > 1e-12
    for got, want in zip(
        (res.t, res.q, res.v, res.effort, res.closure_drift),
        (ref.t, ref.q, ref.v, ref.effort, ref.closure_drift),
        strict=True,
    ):
        assert np.array_equal(got, want)


def test_strided_errors_refuse_uneven_or_overlapping_views() -> None:
    from pm_pin.chain import ChainDynamics

    buf = np.arange(30.0)
    even = [buf[0:3], buf[10:13], buf[20:23]]
    block = ChainDynamics._strided_errors(even)
    assert block is not None and np.array_equal(block, np.array(even))
    assert ChainDynamics._strided_errors([buf[0:3], buf[10:13], buf[21:24]]) is None
    assert ChainDynamics._strided_errors([buf[0:3], buf[2:5]]) is None  # rows overlap
    assert ChainDynamics._strided_errors([buf[0:6:2], buf[10:16:2]]) is None  # not contiguous
    assert ChainDynamics._strided_errors(None) is None
    assert ChainDynamics._strided_errors([]) is None
