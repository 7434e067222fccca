"""The any-machine code against oracles of its own (issue 27).

Each check has an independent reference: a hand calculation in the test (a line's
and a circle's points, a circle's curvature, a helix's length, the linear delta's
closed-form carriage heights and their time derivatives, the bang-bang timing of a
straight line, the holding torque of the motor, the step rate of a belt axis),
finite differences (Jacobians, rates, accelerations, the potential energy's
gradient for the static efforts, the kinetic energy for the effective inertia),
or another implementation (the paper's closed form against the chain of its
machine file).

Linear delta (machines/kossel_delta): towers at 90, 210, 330 deg, delta radius
R = 120 mm, arm length L = 250 mm; the carriage of tower i sits at

    h_i = z + S_i,   S_i = sqrt(L^2 - |p_xy - T_i|^2),
    dh_i/dt = z' - rho . rho' / S_i,
    d2h_i/dt2 = z'' - (rho' . rho' + rho . rho'') / S_i - (rho . rho')^2 / S_i^3,

with rho = p_xy - T_i (the effector's arm joints are at its origin).
"""

from __future__ import annotations

import math
from functools import cache
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from pm_pin.errors import InvalidArgument
from pm_pin.machine.engines import ChainEngine, PaperEngine
from pm_pin.machine.model import Machine
from pm_pin.machine.moves import (
    circle,
    helix,
    line,
    load_task_csv,
    paper_rotation,
    path_from_word,
)
from pm_pin.machine.protocol import InfeasibleMotion, PoseMotion, path_efforts
from pm_pin.planning.constraints import Rows
from pm_pin.planning.limits import (
    Acceleration,
    AxisPath,
    JointSpeed,
    LimitContext,
    Relinearisation,
    StepRate,
    Torque,
)
from pm_pin.planning.limits.torque import coefficients, top_motor_speed
from pm_pin.planning.machine_topp import build
from pm_pin.planning.toppra_adapter import solve_grid

ROOT = Path(__file__).resolve().parents[1]
R_DELTA, L_ARM = 0.120, 0.250
TOWERS = np.radians([90.0, 210.0, 330.0])
T_XY = np.column_stack([R_DELTA * np.cos(TOWERS), R_DELTA * np.sin(TOWERS)])


@cache
def machine(name: str) -> Machine:
    return Machine.load(ROOT / "machines" / name / f"{name}.toml")


@cache
def kossel() -> ChainEngine:
    return ChainEngine(machine("kossel_delta"))


def rot(axis: int, angle: float) -> np.ndarray:
    """Rotation about x, y or z by ``angle`` [rad], written out."""
    c, s = math.cos(angle), math.sin(angle)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    R = np.eye(3)
    R[i, i] = R[j, j] = c
    R[i, j], R[j, i] = -s, s
    return R


def vee_log(R: np.ndarray) -> np.ndarray:
    """The rotation vector of R (angle < pi)."""
    return np.asarray(pin.log3(R))


def delta_heights(p: np.ndarray) -> np.ndarray:
    """Carriage heights (N, 3) [m] of effector positions (N, 3), by hand."""
    rho = p[:, None, :2] - T_XY[None]
    return p[:, 2:3] + np.sqrt(L_ARM**2 - (rho**2).sum(-1))


def delta_rates(p: np.ndarray, v: np.ndarray, a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """dh/dt and d2h/dt2 (N, 3) by differentiation by hand (module docstring)."""
    rho = p[:, None, :2] - T_XY[None]
    rd = np.broadcast_to(v[:, None, :2], rho.shape)
    rdd = np.broadcast_to(a[:, None, :2], rho.shape)
    S = np.sqrt(L_ARM**2 - (rho**2).sum(-1))
    rrd = (rho * rd).sum(-1)
    hd = v[:, 2:3] - rrd / S
    hdd = a[:, 2:3] - ((rd * rd).sum(-1) + (rho * rdd).sum(-1)) / S - rrd**2 / S**3
    return hd, hdd


# ===================================================================== moves: geometry
START = np.array([0.01, -0.02, 0.03])
R_TILT = rot(2, 0.5) @ rot(0, 0.2)


def test_a_line_is_its_start_plus_s_times_its_displacement() -> None:
    d = np.array([0.03, -0.01, 0.02])
    pp = line(START, R_TILT, d).evaluate([0.0, 0.25, 1.0])
    np.testing.assert_allclose(pp.position[0], START, atol=1e-15)
    np.testing.assert_allclose(
        pp.position[1], START + np.array([0.0075, -0.0025, 0.005]), atol=1e-15
    )
    np.testing.assert_allclose(pp.position[2], [0.04, -0.03, 0.05], atol=1e-15)
    np.testing.assert_allclose(pp.dp, np.tile(d, (3, 1)), atol=1e-15)
    assert not pp.dp_s.any() and not pp.w.any() and not pp.w_s.any()
    np.testing.assert_array_equal(pp.R, np.broadcast_to(R_TILT, (3, 3, 3)))


def test_a_circle_goes_through_its_start_round_a_centre_one_radius_behind_in_x() -> None:
    r = 0.02
    pp = circle(START, np.eye(3), r).evaluate([0.0, 0.25, 0.5, 0.75, 1.0])
    hand = START + np.array([[0, 0, 0], [-r, r, 0], [-2 * r, 0, 0], [-r, -r, 0], [0, 0, 0]])
    np.testing.assert_allclose(pp.position, hand, atol=1e-15)
    # speed per unit s: one turn of circumference 2 pi r, counter-clockwise seen from +Z
    np.testing.assert_allclose(pp.dp[0], [0.0, 2 * math.pi * r, 0.0], atol=1e-15)
    np.testing.assert_allclose(pp.dp[1], [-2 * math.pi * r, 0.0, 0.0], atol=1e-15)
    # the second derivative points at the centre with magnitude (2 pi)^2 r: curvature 1 / r
    centre = START - [r, 0.0, 0.0]
    np.testing.assert_allclose(pp.dp_s, (2 * math.pi) ** 2 * (centre - pp.position), atol=1e-14)
    kappa = np.linalg.norm(np.cross(pp.dp, pp.dp_s), axis=1) / np.linalg.norm(pp.dp, axis=1) ** 3
    np.testing.assert_allclose(kappa, 1.0 / r, rtol=1e-12)


def test_a_helix_rises_by_its_pitch_in_one_turn_and_has_the_hand_length() -> None:
    r, h = 0.02, 0.01
    path = helix(START, np.eye(3), r, h)
    pp = path.evaluate(np.linspace(0.0, 1.0, 2001))
    np.testing.assert_allclose(
        pp.position[[0, 1000, -1], 2], START[2] + [0.0, h / 2, h], atol=1e-15
    )
    np.testing.assert_allclose(pp.dp[:, 2], h, atol=1e-15)
    assert not pp.dp_s[:, 2].any()
    length = np.trapezoid(np.linalg.norm(pp.dp, axis=1), pp.s)
    assert length == pytest.approx(math.hypot(2 * math.pi * r, h), rel=1e-12)
    # the derivatives are those of the positions (central differences)
    k = slice(1, -1)
    ds = pp.s[1] - pp.s[0]
    fd = (pp.position[2:] - pp.position[:-2]) / (2 * ds)
    np.testing.assert_allclose(fd, pp.dp[k], atol=1e-6)


def test_a_timed_circle_has_the_centripetal_acceleration_v2_over_r() -> None:
    r = 0.02
    pp = circle(START, np.eye(3), r).evaluate([0.1, 0.6])
    sd = np.array([0.5, 2.0])
    mo = pp.motion(sd, np.zeros(2))
    v = 2 * math.pi * r * sd
    np.testing.assert_allclose(np.linalg.norm(mo.velocity, axis=1), v, rtol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(mo.acceleration, axis=1), v**2 / r, rtol=1e-12)
    # with s'' the tangential part adds dp s''
    mo2 = pp.motion(sd, [3.0, -1.0])
    np.testing.assert_allclose(mo2.acceleration - mo.acceleration, pp.dp * [[3.0], [-1.0]])


def test_a_paper_rotation_turns_about_the_moving_x_axis_by_its_amplitude() -> None:
    path = paper_rotation(START, R_TILT, "x", 10.0)
    pp = path.evaluate([0.0, 0.5, 1.0])
    np.testing.assert_allclose(pp.R[2], R_TILT @ rot(0, math.radians(10.0)), atol=1e-14)
    np.testing.assert_allclose(pp.R[1], R_TILT @ rot(0, math.radians(5.0)), atol=1e-14)
    np.testing.assert_allclose(pp.position, np.tile(START, (3, 1)))
    # world angular rate per unit s: the moving x axis, R0 e_x, times 10 deg
    np.testing.assert_allclose(pp.w, np.tile(R_TILT[:, 0] * math.radians(10.0), (3, 1)), atol=1e-14)
    assert np.abs(pp.w_s).max() < 1e-14  # one axis: no change of direction
    # the xyz motion: w from finite differences of R (world frame: log(R(s+h) R(s)^T) / h)
    pz = paper_rotation(START, R_TILT, "xyz", 10.0)
    hstep = 1e-6
    a, b = pz.evaluate([0.4 - hstep, 0.4 + hstep]).R
    w_fd = vee_log(b @ a.T) / (2 * hstep)
    np.testing.assert_allclose(pz.evaluate([0.4]).w[0], w_fd, atol=1e-8)
    w1, w2 = pz.evaluate([0.4 - hstep, 0.4 + hstep]).w
    w_s_fd = (w2 - w1) / (2 * hstep)
    np.testing.assert_allclose(pz.evaluate([0.4]).w_s[0], w_s_fd, atol=1e-7)
    # at a steady s' = 3 / s: omega = w s', omega_dot = (dw/ds) s'^2 (differentiated by hand)
    mo = pz.evaluate([0.4]).motion([3.0], [0.0])
    np.testing.assert_allclose(mo.omega[0], 3.0 * w_fd, atol=1e-7)
    np.testing.assert_allclose(mo.omega_dot[0], 9.0 * w_s_fd, atol=1e-6)


def test_s_must_lie_in_the_unit_interval_to_1e_12() -> None:
    path = line(START, np.eye(3), [0.01, 0.0, 0.0])
    path.evaluate([1.0 + 1e-13, -1e-13])
    for bad in (1.0 + 1e-10, -1e-10):
        with pytest.raises(InvalidArgument, match="must lie in"):
            path.evaluate([bad])


def test_a_timed_path_has_its_samples_and_runs_rest_to_rest_in_its_duration() -> None:
    tr = line(START, np.eye(3), [0.02, 0.0, 0.0]).timed(2.0, 11)
    assert len(tr.t) == 11 and len(tr.poses) == 11
    np.testing.assert_allclose(tr.t, np.linspace(0.0, 2.0, 11))
    np.testing.assert_allclose(
        tr.poses.position[-1], START + np.array([0.02, 0.0, 0.0]), atol=1e-15
    )
    assert not tr.poses.velocity[[0, -1]].any()
    # the smooth (quintic) profile: peak speed 15/8 of the mean
    assert tr.poses.velocity[5, 0] == pytest.approx(15 / 8 * 0.02 / 2.0, rel=1e-12)


def test_the_move_words_take_their_defaults_and_refuse_what_the_task_lacks() -> None:
    ln = path_from_word("line", ("X", "Y", "Z"), START, np.eye(3))
    np.testing.assert_allclose(ln.evaluate([1.0]).position[0], START + np.array([0.02, 0.0, 0.0]))
    ln2 = path_from_word("line", ("Y", "Z"), START, np.eye(3))
    np.testing.assert_allclose(ln2.evaluate([1.0]).position[0], START + np.array([0.0, 0.02, 0.0]))
    with pytest.raises(InvalidArgument, match="moves Z, which is not in the task"):
        path_from_word("line", ("X", "Y"), START, np.eye(3), delta=[0.0, 0.01, 0.01])
    with pytest.raises(InvalidArgument, match="helix rises along Z"):
        path_from_word("helix", ("X", "Y"), START, np.eye(3))
    hx = path_from_word("helix", ("X", "Y", "Z"), START, np.eye(3), radius=0.01, pitch=0.004)
    assert hx.evaluate([1.0]).position[0, 2] == pytest.approx(START[2] + 0.004, abs=1e-15)


def _write_csv(path: Path, cols: dict[str, np.ndarray]) -> None:
    keys = list(cols)
    lines = [",".join(keys)]
    for row in zip(*(cols[k] for k in keys), strict=True):
        lines.append(",".join(repr(float(x)) for x in row))
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


def test_a_task_csv_in_mm_and_deg_gives_si_poses_and_their_rates(tmp_path: Path) -> None:
    """Cubic coordinates (the not-a-knot spline is exact on them): rates by hand; the angular
    velocity and acceleration from finite differences of R = Rz(C) Ry(B) Rx(A)."""
    t = np.linspace(0.0, 1.0, 9)

    def coords(tt: np.ndarray) -> dict[str, np.ndarray]:
        return {
            "X_mm": 10 + 2 * tt + 3 * tt**2 + tt**3,
            "Y_mm": -5 + tt**3,
            "Z_mm": 4 - 2 * tt**2,
            "A_deg": 5 + 20 * tt - 6 * tt**3,
            "B_deg": -3 + 10 * tt**2,
            "C_deg": 30 * tt - 12 * tt**2,
        }

    f = tmp_path / "move.csv"
    _write_csv(f, {"t_s": t, **coords(t)})
    task = ("X", "Y", "Z", "A", "B", "C")
    tr = load_task_csv(f, task, np.zeros(3), np.eye(3))
    k = 4
    tk = t[k]
    np.testing.assert_allclose(
        tr.poses.position[k],
        1e-3 * np.array([10 + 2 * tk + 3 * tk**2 + tk**3, -5 + tk**3, 4 - 2 * tk**2]),
    )
    np.testing.assert_allclose(
        tr.poses.velocity[k], 1e-3 * np.array([2 + 6 * tk + 3 * tk**2, 3 * tk**2, -4 * tk])
    )
    np.testing.assert_allclose(
        tr.poses.acceleration[k], 1e-3 * np.array([6 + 6 * tk, 6 * tk, -4.0]), atol=1e-12
    )

    def R_of(tt: float) -> np.ndarray:
        c = coords(np.array([tt]))
        a, b, cc = (math.radians(float(c[key][0])) for key in ("A_deg", "B_deg", "C_deg"))
        return rot(2, cc) @ rot(1, b) @ rot(0, a)

    np.testing.assert_allclose(tr.poses.R[k], R_of(tk), atol=1e-14)
    h = 1e-5

    def omega(tt: float) -> np.ndarray:
        return vee_log(R_of(tt + h) @ R_of(tt - h).T) / (2 * h)

    np.testing.assert_allclose(tr.poses.omega[k], omega(tk), atol=1e-8)
    w_dot = (omega(tk + 1e-3) - omega(tk - 1e-3)) / 2e-3
    np.testing.assert_allclose(tr.poses.omega_dot[k], w_dot, atol=1e-5)


def test_a_task_csv_with_a_repeated_time_is_refused(tmp_path: Path) -> None:
    f = tmp_path / "same.csv"
    _write_csv(f, {"t_s": np.array([0.0, 0.1, 0.1, 0.2]), "X_mm": np.zeros(4)})
    with pytest.raises(InvalidArgument, match="strictly increasing"):
        load_task_csv(f, ("X",), np.zeros(3), np.eye(3))


# ================================================================= the protocol itself
def test_a_pose_motion_at_rest_and_its_twist_rows() -> None:
    n = 4
    rng = np.random.default_rng(3)
    P = rng.normal(size=(n, 3))
    rest = PoseMotion.at_rest(P, np.broadcast_to(np.eye(3), (n, 3, 3)))
    assert len(rest) == n
    for arr in (rest.velocity, rest.omega, rest.acceleration, rest.omega_dot):
        assert arr.shape == (n, 3) and not arr.any()
    v, w, a, wd = (rng.normal(size=(n, 3)) for _ in range(4))
    pm = PoseMotion(P, rest.R, v, w, a, wd)
    xd, xdd = pm.twist_rows([0, 2], rotation=False)  # task X Z
    np.testing.assert_array_equal(xd, v[:, [0, 2]])
    np.testing.assert_array_equal(xdd, a[:, [0, 2]])
    xd, xdd = pm.twist_rows([1], rotation=True)  # task Y A B C
    np.testing.assert_array_equal(xd, np.column_stack([v[:, 1], w]))
    np.testing.assert_array_equal(xdd, np.column_stack([a[:, 1], wd]))


def test_an_infeasible_motion_names_its_sample_and_reason() -> None:
    e = InfeasibleMotion(4, "singular", "type I singularity")
    assert (e.sample, e.reason) == (4, "singular")
    assert str(e) == "sample 4: type I singularity"
    eng = kossel()
    P = np.array([[0.0, 0.0, 0.0], [0.01, 0.0, 0.0], [0.5, 0.0, 0.0]])
    with pytest.raises(InfeasibleMotion) as info:
        eng.motion(PoseMotion.at_rest(P, np.broadcast_to(np.eye(3), (3, 3, 3))))
    assert (info.value.sample, info.value.reason) == (2, "unreachable")


def test_path_efforts_are_affine_in_u_and_x_and_their_rates_are_the_ik_derivatives() -> None:
    """Along a circle of the delta: d1, d2 against central differences of the closed-form
    heights in s; F_u u + F_x x + F_0 against a full motion at (u, x); F_0 against the
    gradient of the potential energy (a different Pinocchio algorithm)."""
    eng = kossel()
    p0, R0 = eng.home_pose()
    path = circle(p0 + np.array([0.02, 0.01, -0.01]), R0, 0.03)
    s = np.array([0.1, 0.35, 0.8])
    pp = path.evaluate(s)
    mo, Fu, Fx, F0 = path_efforts(eng, pp.position, pp.R, pp.dp, pp.w, pp.dp_s, pp.w_s)
    h = 1e-4
    H = [delta_heights(path.evaluate(s + k * h).position) for k in (-1, 0, 1)]
    np.testing.assert_allclose(mo.position, H[1], atol=1e-12)
    np.testing.assert_allclose(mo.rate, (H[2] - H[0]) / (2 * h), atol=1e-8)
    np.testing.assert_allclose(mo.acceleration, (H[2] - 2 * H[1] + H[0]) / h**2, atol=1e-5)
    for u, x in ((0.7, 0.0), (0.0, 2.5), (-1.3, 0.4)):
        full = eng.motion(pp.motion(np.full(3, math.sqrt(x)), np.full(3, u)))
        np.testing.assert_allclose(Fu * u + Fx * x + F0, full.effort, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(F0, _static_efforts(eng, pp.position), rtol=1e-5, atol=1e-6)


def _static_efforts(eng: ChainEngine, P: np.ndarray) -> np.ndarray:
    """dU/dq_a at poses P (N, 3) by central differences of the potential energy in the
    tool position, mapped through the actuators' Jacobian: J^T F = grad_p U."""
    m = eng.machine
    cm = m.cm
    md = cm.model
    dd = md.createData()

    def U(p: np.ndarray) -> float:
        q = cm.ik(m.tool_frame, p, None, guess=np.array(cm.q_home), tol=1e-13, check=False)
        return float(pin.computePotentialEnergy(md, dd, q))  # the payload is in the model

    out = []
    h = 1e-6
    for p in P:
        g = np.array([(U(p + h * e) - U(p - h * e)) / (2 * h) for e in np.eye(3)])
        J = eng.actuation_jacobian(p[None], np.eye(3)[None])[0]
        out.append(np.linalg.solve(J.T, g))
    return np.array(out)


# ====================================================== the chain engine (linear delta)
P_DELTA = np.array([[0.0, 0.0, 0.0], [0.03, -0.02, 0.01], [-0.05, 0.04, -0.02]])
R_DELTA3 = np.broadcast_to(np.eye(3), (3, 3, 3)).copy()


def test_the_delta_ik_is_the_closed_form_and_fk_inverts_it() -> None:
    eng = kossel()
    p0, _ = eng.home_pose()
    np.testing.assert_allclose(p0, 0.0, atol=1e-15)  # [home] X Y Z = 0
    assert eng.units() == ["mm", "mm", "mm"]
    q, ok = eng.ik_poses(P_DELTA, R_DELTA3)
    assert ok.all()
    np.testing.assert_allclose(q, delta_heights(P_DELTA), atol=1e-12)
    assert q[0, 0] == pytest.approx(math.sqrt(0.25**2 - 0.12**2), abs=1e-12)
    P, _ = eng.fk_path(q)
    np.testing.assert_allclose(P, P_DELTA, atol=1e-10)
    far, ok = eng.ik_poses(np.array([[0.0, 0.0, 0.0], [0.4, 0.0, 0.0]]), R_DELTA3[:2])
    assert ok.tolist() == [True, False] and np.isnan(far[1]).all()


def test_the_delta_motion_rates_are_the_hand_derivatives() -> None:
    eng = kossel()
    rng = np.random.default_rng(7)
    v, a = rng.normal(scale=0.2, size=(3, 3)), rng.normal(scale=2.0, size=(3, 3))
    mo = eng.motion(PoseMotion(P_DELTA, R_DELTA3, v, np.zeros((3, 3)), a, np.zeros((3, 3))))
    hd, hdd = delta_rates(P_DELTA, v, a)
    np.testing.assert_allclose(mo.position, delta_heights(P_DELTA), atol=1e-12)
    np.testing.assert_allclose(mo.rate, hd, atol=1e-10)
    np.testing.assert_allclose(mo.acceleration, hdd, atol=1e-8)
    J = eng.actuation_jacobian(P_DELTA, R_DELTA3)
    np.testing.assert_allclose(np.einsum("nij,nj->ni", J, v), hd, atol=1e-10)
    h = 1e-6
    for j in range(3):
        e = np.zeros(3)
        e[j] = h
        fd = (delta_heights(P_DELTA + e) - delta_heights(P_DELTA - e)) / (2 * h)
        np.testing.assert_allclose(J[:, :, j], fd, atol=1e-8)


def test_the_delta_conditioning_is_numpys_cond_of_the_systems_it_names() -> None:
    eng = kossel()
    m, cm = eng.machine, eng.machine.cm
    c = eng.conditioning(P_DELTA, R_DELTA3)
    for k, p in enumerate(P_DELTA):
        q = cm.ik(m.tool_frame, p, None, guess=np.array(cm.q_home), tol=1e-13, check=False)
        G = cm.constraint_jacobian(q)[cm.independent_rows]
        J = pin.getFrameJacobian(
            cm.model, cm.data, cm.model.getFrameId(m.tool_frame), pin.LOCAL_WORLD_ALIGNED
        )[:3]
        A = np.vstack([G, J])
        assert c.type1[k] == pytest.approx(np.linalg.cond(A), rel=1e-8)
        Gp = G[:, cm.idx_passive]
        assert c.type2[k] == pytest.approx(np.linalg.cond(Gp), rel=1e-8)
        assert c.det_sign[k] == np.sign(np.linalg.det(Gp)) != 0
    out = eng.conditioning(np.array([[0.4, 0.0, 0.0]]), R_DELTA3[:1])
    assert math.isinf(out.type1[0]) and math.isinf(out.type2[0]) and out.det_sign[0] == 0


def test_the_delta_effective_inertia_is_twice_the_kinetic_energy_of_one_carriage_moving() -> None:
    eng = kossel()
    cm = eng.machine.cm
    md = cm.model
    dd = md.createData()
    q0 = np.array(cm.q_home)
    qa0 = eng.ik_poses(np.zeros((1, 3)), R_DELTA3[:1])[0][0] - eng.machine._offset
    h = 1e-6
    m_eff = eng.effective_inertia()
    for i in range(3):
        e = np.zeros(3)
        e[i] = h
        Qp, Qm = cm.fk_path(np.array([qa0 + e]), q0)[0], cm.fk_path(np.array([qa0 - e]), q0)[0]
        v = pin.difference(md, Qm, Qp) / (2 * h)
        ke = pin.computeKineticEnergy(md, dd, q0, v)
        assert m_eff[i] == pytest.approx(2.0 * ke, rel=1e-6)


# ========================================================= the paper engine (closed form)
def _rotations() -> np.ndarray:
    return np.stack([np.eye(3), rot(0, 0.1) @ rot(1, -0.05), rot(2, 0.2) @ rot(0, -0.08)])


@cache
def paper_pair() -> tuple[PaperEngine, ChainEngine]:
    from pm_pin.psus.mechanism import Mechanism

    return PaperEngine(Mechanism()), ChainEngine(machine("psus_paper"))


def test_the_paper_engine_ik_and_fk_are_the_chains_of_its_machine_file() -> None:
    pe, ce = paper_pair()
    R = _rotations()
    P = np.broadcast_to(pe.home_pose()[0], (3, 3)).copy()
    np.testing.assert_allclose(pe.home_pose()[0], ce.home_pose()[0], atol=1e-12)
    s_cf, ok_cf = pe.ik_poses(P, R)
    s_ch, ok_ch = ce.ik_poses(P, R)
    assert ok_cf.all() and ok_ch.all()
    np.testing.assert_allclose(s_cf, s_ch, atol=1e-9)
    # FK along a path from home to the last rotation (its assembly mode kept)
    steps = np.linspace(0.0, 1.0, 9)
    Rs = np.stack([pin.exp3(t * vee_log(R[2])) for t in steps])
    sp = pe.ik_poses(np.broadcast_to(P[0], (9, 3)), Rs)[0]
    _, Rb = pe.fk_path(sp)
    np.testing.assert_allclose(Rb, Rs, atol=1e-9)
    _, Rc = ce.fk_path(sp)
    np.testing.assert_allclose(Rc, Rs, atol=1e-9)
    assert pe.units() == ce.units() == ["mm"] * 3


def test_the_paper_engine_rates_jacobian_and_efforts_against_fd_and_the_chain() -> None:
    pe, ce = paper_pair()
    R = _rotations()
    P = np.broadcast_to(pe.home_pose()[0], (3, 3)).copy()
    w = np.array([[0.3, -0.2, 0.1], [0.0, 0.5, -0.4], [-0.2, 0.1, 0.6]])
    wd = np.array([[1.0, 0.5, -2.0], [0.3, -1.0, 0.2], [0.0, 0.0, 1.5]])
    z = np.zeros((3, 3))
    mo = pe.motion(PoseMotion(P, R, z, w, z, wd))
    J = pe.actuation_jacobian(P, R)
    np.testing.assert_allclose(np.einsum("nij,nj->ni", J, w), mo.rate, atol=1e-12)
    h = 1e-6
    for k in range(3):
        # world angular velocity w: R(t) = exp(t [w]) R
        Rp = pin.exp3(h * w[k]) @ R[k]
        Rm = pin.exp3(-h * w[k]) @ R[k]
        sp, sm = pe.ik_poses(P[:2], np.stack([Rp, Rm]))[0]
        np.testing.assert_allclose(mo.rate[k], (sp - sm) / (2 * h), atol=1e-8)
    mc = ce.motion(PoseMotion(P, R, z, w, z, wd))
    np.testing.assert_allclose(mo.rate, mc.rate, atol=1e-9)
    np.testing.assert_allclose(mo.acceleration, mc.acceleration, atol=1e-8)
    np.testing.assert_allclose(mo.effort, mc.effort, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(pe.effective_inertia(), ce.effective_inertia(), rtol=1e-6)


def test_the_paper_engine_conditioning_is_finite_in_one_mode_and_worst_leg_type_one() -> None:
    pe, _ = paper_pair()
    R = _rotations()
    P = np.broadcast_to(pe.home_pose()[0], (3, 3)).copy()
    c = pe.conditioning(P, R)
    rep = pe.mech.singularity_report(R)
    np.testing.assert_allclose(c.type1, np.max(rep.type1_condition, axis=-1))
    assert np.isfinite(c.type2).all() and (c.type2 >= 1.0).all()
    assert len(set(c.det_sign.tolist())) == 1 and c.det_sign[0] != 0
    # the actuation Jacobian's own conditioning: numpy's cond, finite here
    assert np.isfinite(np.linalg.cond(pe.actuation_jacobian(P, R))).all()


# ==================================== the engines beyond the protocol (the paper's planner)
def test_both_engines_answer_the_papers_planner_alike_on_its_machine() -> None:
    from pm_pin.errors import UnreachablePose
    from pm_pin.machine.engines import EngineUnsupported

    pe, ce = paper_pair()
    R = _rotations()
    P = np.broadcast_to(pe.home_pose()[0], (3, 3)).copy()
    # IK that raises: the closed form against the machine file's chain, batch and one pose
    np.testing.assert_allclose(pe.ik_checked(P, R), ce.ik_checked(P, R), atol=1e-9)
    one = pe.ik_checked(P[1], R[1])
    assert one.shape == (3,)
    np.testing.assert_allclose(one, ce.ik_checked(P[1], R[1]), atol=1e-9)
    assert pe.why_unreachable(P[2], R[2]) is None and ce.why_unreachable(P[2], R[2]) is None
    # 69 deg about X: slider 3 past its rail's end, which the chain's IK does not know
    # (the rails are its actuators' limits, lower .. upper); at 92 deg neither reaches
    past, far = rot(0, 1.2), rot(0, 1.6)
    assert ce.why_unreachable(P[0], past) is None and ce.ik_checked(P[0], past)[2] > pe.upper[2]
    for R_out in (past, far):
        leg, why = pe.why_unreachable(P[0], R_out)
        assert leg == 3 and why.startswith("leg 3 cannot reach") and "past D_3" in why
    axis, text = ce.why_unreachable(P[0], far)
    assert axis == 0 and "out of reach" in text
    with pytest.raises(UnreachablePose):
        pe.ik_checked(P[:2], np.stack([R[0], far]))
    with pytest.raises(InfeasibleMotion, match="sample 1"):
        ce.ik_checked(P[:2], np.stack([R[0], far]))
    # per-leg type I, at the travels given (the closed form checks they close the legs)
    travel = pe.ik_checked(P, R)
    lc = pe.leg_conditioning(P, R, travel)
    assert lc.type1.shape == (3, 3) and (lc.type1 >= 1.0).all()
    np.testing.assert_allclose(np.max(lc.type1, axis=1), pe.conditioning(P, R).type1)
    with pytest.raises(InvalidArgument, match="does not close the legs"):
        pe.leg_conditioning(P, R, travel + 0.01)
    with pytest.raises(EngineUnsupported, match=r"ChainEngine\.leg_conditioning"):
        ce.leg_conditioning(P, R)


def test_both_engines_simulate_the_paper_machine_alike_and_build_it_alike() -> None:
    pe, ce = paper_pair()
    R0 = rot(0, 0.1) @ rot(1, -0.05)
    start = (pe.home_pose()[0], R0)
    runs = []
    for eng in (pe, ce):
        idx, offset, _ = eng.actuated_coordinates()

        def effort(t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
            return -0.5 * np.ones(3)  # the same constant slider forces [N] on both

        res = eng.simulate(0.02, effort, 5e-4, start)
        runs.append(res.q[:, idx] + offset)
        np.testing.assert_allclose(runs[-1][0], pe.ik_checked(start[0], R0), atol=1e-9)
    assert np.ptp(runs[0][:, 0]) > 1e-6  # it moves
    np.testing.assert_allclose(runs[0], runs[1], atol=1e-7)
    # the paper's machine built from the closed form against the machine file
    axis = ce.machine.actuators[0].drive
    built = pe.as_machine(axis, 0.1, 2.0)
    same = ce.as_machine(axis, 0.1, 2.0)
    for a, b, f in zip(
        built.spec.actuators, same.spec.actuators, ce.machine.spec.actuators, strict=True
    ):
        assert a.joint == b.joint == f.joint and a.drive is axis and b.drive is axis
        assert (a.max_velocity, a.max_acceleration) == (b.max_velocity, b.max_acceleration)
        assert a.max_velocity == 0.1 and a.max_acceleration == 2.0
        for key in ("offset", "home", "lower", "upper"):
            assert getattr(a, key) == pytest.approx(getattr(f, key), abs=1e-9), key
            assert getattr(b, key) == getattr(f, key), key


def test_as_engine_wraps_a_mechanism_once_and_passes_engines_through() -> None:
    from pm_pin.machine.engines import as_engine
    from pm_pin.psus.mechanism import Mechanism

    pe, ce = paper_pair()
    assert as_engine(ce) is ce and as_engine(pe) is pe
    mech = Mechanism()
    eng = as_engine(mech)
    assert isinstance(eng, PaperEngine) and eng.mech is mech and as_engine(mech) is eng
    other = Mechanism()
    assert as_engine(other) is not eng and as_engine(other).mech is other


# ============================================================== limits: rows by hand
def _axis_path(
    d1: list[list[float]], d2: list[list[float]] | None = None, drives: tuple = ()
) -> AxisPath:
    d1a = np.asarray(d1, dtype=float)
    n, na = d1a.shape
    d2a = np.zeros((n, na)) if d2 is None else np.asarray(d2, dtype=float)
    z = np.zeros((n, na))
    return AxisPath(np.linspace(0.0, 1.0, n), z, d1a, d2a, z, z, z, drives)


def test_the_axis_path_gives_rates_accelerations_and_efforts_by_hand() -> None:
    d1, d2 = np.array([[2.0, -1.0]]), np.array([[0.5, 3.0]])
    ap = AxisPath(
        np.zeros(1), np.zeros((1, 2)), d1, d2, d1 * 10, d2 * 10, np.array([[1.0, -2.0]]), ()
    )
    u, x = np.array([0.4]), np.array([9.0])
    np.testing.assert_allclose(ap.velocity(x), [[6.0, -3.0]])
    np.testing.assert_allclose(ap.acceleration(u, x), [[0.8 + 4.5, -0.4 + 27.0]])
    np.testing.assert_allclose(ap.effort(u, x), [[8.0 + 45.0 + 1.0, -4.0 + 270.0 - 2.0]])
    assert ap.n_axes == 2 and len(ap) == 1
    assert Relinearisation().rest(5).tolist() == [True, False, False, False, True]
    assert LimitContext(ap, 0.002, np.ones((1, 2))).keep == pytest.approx(0.998, abs=1e-15)


def test_the_joint_speed_cap_is_each_joints_own_limit() -> None:
    ap = _axis_path([[0.5, -2.0, 4.0], [1.0, 1.0, 0.0]])
    cap = JointSpeed([0.1, 0.2, 0.3]).speed_cap(ap, 0.01)
    hand = np.array(
        [[(0.099 / 0.5) ** 2, (0.198 / 2.0) ** 2, (0.297 / 4.0) ** 2], [0.099**2, 0.198**2, np.inf]]
    )
    np.testing.assert_allclose(cap, hand, rtol=1e-14)


def test_the_step_rate_cap_of_a_belt_axis_is_steps_per_metre_by_hand() -> None:
    """20 teeth of 2 mm: 40 mm per turn; 200 full steps x 16 microsteps: 80 steps/mm."""
    from pm_pin.drive.stepgen import StepGenerator

    drives = tuple(a.drive for a in machine("kossel_delta").actuators)
    assert drives[0].motor.full_steps == 200  # a 1.8 deg motor
    gen = StepGenerator()
    ap = _axis_path([[0.2, -0.4, 1.0]], drives=drives)
    cap = StepRate(gen).speed_cap(ap, 0.002)
    steps_per_m = 200 * 16 / 0.040
    hand = (gen.max_step_rate * 0.998 / (steps_per_m * np.array([0.2, 0.4, 1.0]))) ** 2
    np.testing.assert_allclose(cap[0], hand, rtol=1e-12)


def test_acceleration_rows_bind_at_the_limit_both_ways_on_each_axis() -> None:
    ap = _axis_path([[2.0, -1.0]], [[0.5, 3.0]])
    lim = Acceleration([4.0, 6.0])
    rows, cap = lim.rows(LimitContext(ap, 0.01, np.ones((1, 2))))
    assert cap is None and len(rows) == 4
    assert [r.axis for r in rows] == [1, 2, 1, 2] and {r.kind for r in rows} == {
        "joint acceleration"
    }
    u, x = 0.3, 0.7
    acc = np.array([2.0 * u + 0.5 * x, -1.0 * u + 3.0 * x])  # a = d1 s'' + d2 s'^2
    amax = np.array([4.0, 6.0]) * 0.99
    for r in rows[:2]:
        assert r.a[0] * u + r.b[0] * x + r.c[0] == pytest.approx(
            acc[r.axis - 1] / amax[r.axis - 1] - 1
        )
    for r in rows[2:]:
        assert r.a[0] * u + r.b[0] * x + r.c[0] == pytest.approx(
            -acc[r.axis - 1] / amax[r.axis - 1] - 1
        )


def _torque_case(name: str) -> tuple[Torque, AxisPath, float]:
    from pm_pin.drive.stepgen import StepGenerator

    drives = tuple(a.drive for a in machine(name).actuators)[:1]
    gen = StepGenerator()
    n = 3
    d1 = np.full((n, 1), 0.8)
    d2 = np.full((n, 1), 0.3)
    ap = AxisPath(
        np.linspace(0, 1, n),
        np.zeros((n, 1)),
        d1,
        d2,
        np.full((n, 1), 5.0),
        np.full((n, 1), 2.0),
        np.full((n, 1), 40.0),
        drives,
    )
    return Torque(drives, 2.0, gen.max_step_rate), ap, gen.max_step_rate


@pytest.mark.parametrize("name", ["kossel_delta", "psus_paper"])
@pytest.mark.parametrize("force_sign", [1.0, -1.0])
def test_torque_rows_at_holding_torque_are_the_hand_motor_torque(
    name: str, force_sign: float
) -> None:
    """With the holding torque (outer pass): T = k F + J (2 pi / lead) a + drag, k = lead /
    (2 pi eta) driving and lead eta' / (2 pi) back-driven; the tightest row is |T| / T_max - 1,
    T_max = k_t min(I, V / R) (1 - guard) / safety factor."""
    lim, ap, _ = _torque_case(name)
    ap = AxisPath(
        ap.s,
        ap.position,
        ap.d1,
        ap.d2,
        force_sign * ap.force_u,
        force_sign * ap.force_x,
        force_sign * ap.force_0,
        ap.drives,
    )
    d = ap.drives[0]
    tr, mot = d.transmission, d.motor
    guard = 0.002
    st = Relinearisation(outer=True, at_rest=np.zeros(3, dtype=bool))
    rows, _ = lim.rows(LimitContext(ap, guard, np.full((3, 1), 1e6), st))
    u, x = 0.2, 0.5
    F = float(ap.force_u[1, 0] * u + ap.force_x[1, 0] * x + ap.force_0[1, 0])
    a = 0.8 * u + 0.3 * x  # moving forwards (d1 > 0)
    eta = tr.efficiency
    back = getattr(tr, "backdrive_efficiency", eta)
    drag = getattr(tr, "preload_torque", 0.0) + getattr(tr, "bearing_torque", 0.0)
    k = tr.lead / (2 * math.pi * eta) if F > 0 else tr.lead * back / (2 * math.pi)
    T = k * F + (mot.rotor_inertia + tr.inertia) * 2 * math.pi / tr.lead * a + drag
    T_max = mot.torque_constant * min(mot.rated_current, d.supply_voltage / mot.resistance)
    T_max *= (1 - guard) / 2.0
    worst = max(r.a[1] * u + r.b[1] * x + r.c[1] for r in rows if r.active[1])
    assert worst == pytest.approx(abs(T) / T_max - 1.0, rel=1e-9)


@pytest.mark.parametrize("name", ["kossel_delta", "five_bar", "psus_paper"])
def test_torque_cap_is_the_band_top_and_the_row_there_is_the_pull_out_torque(name: str) -> None:
    lim, ap, rate = _torque_case(name)
    z = np.zeros_like(ap.d1)
    ap = AxisPath(ap.s, ap.position, ap.d1, z, z, z, z, ap.drives)  # no load: torque = speed term
    d = ap.drives[0]
    lead = d.transmission.lead
    cw = 2 * math.pi * 0.8 / lead  # motor speed per s' [rad]
    top = 2 * math.pi * rate / (d.motor.full_steps * d.microsteps)
    assert top_motor_speed(d, rate) == pytest.approx(top, rel=1e-14)
    w_want = 0.93 * top  # on the falling part of the curve of a screw axis
    x_speed = np.full((3, 1), (w_want / cw) ** 2)
    guard, sf = 0.002, 2.0
    rows, cap = lim.rows(LimitContext(ap, guard, x_speed, Relinearisation()))
    assert cap is not None
    w_t = math.sqrt(cap[1, 0]) * cw
    assert w_want * (1 - 1e-12) <= w_t <= w_want + top / 800 * (1 + 1e-9)
    # at the cap, the rows at u = 0 allow exactly the band's parabola at w_t: the pull-out torque
    # there (less the band's rounding allowance, well under 1 %)
    x = cap[1, 0]
    vals = [r.b[1] * x + r.c[1] for r in rows if r.active[1]]
    # each row is (K cw^2 x + drag - G) / G at u = 0 (a belt's and a gear's pull-out curve is
    # flat to this speed, a screw axis's falls): the torque left at w_t is drag - value G
    T0 = lim.bands[0].t0[lim.bands[0].band(w_t)] * (1 - guard) / sf
    left = -max(vals) * T0 + coefficients(d)[2]  # the screw's drag is a torque of its own
    po = float(d.motor.pullout_torque(w_t, d.supply_voltage)) * (1 - guard) / sf
    assert left == pytest.approx(po, rel=1e-2) and left <= po * (1 + 1e-12)


def test_the_coefficients_of_a_belt_and_a_screw_by_hand() -> None:
    for name in ("kossel_delta", "psus_paper"):
        d = machine(name).actuators[0].drive
        tr = d.transmission
        kp, km, drag, inertia = coefficients(d)
        assert kp == pytest.approx(tr.lead / (2 * math.pi * tr.efficiency), rel=1e-14)
        back = getattr(tr, "backdrive_efficiency", tr.efficiency)
        assert km == pytest.approx(tr.lead * back / (2 * math.pi), rel=1e-14)
        assert inertia == pytest.approx(
            (d.motor.rotor_inertia + tr.inertia) * 2 * math.pi / tr.lead
        )
        assert drag == pytest.approx(
            getattr(tr, "preload_torque", 0.0) + getattr(tr, "bearing_torque", 0.0)
        )


# ================================================ toppra: the bang-bang straight line
def _grid_duration(s: np.ndarray, x: np.ndarray) -> float:
    sd = np.sqrt(x)
    return float(np.sum(2 * np.diff(s) / (sd[1:] + sd[:-1])))


def test_a_straight_line_under_one_speed_and_one_acceleration_is_bang_bang() -> None:
    """An axis moving D = 1 m with s (d1 = 1), v = 0.5 m/s, a = 1 m/s^2: accelerate over
    v^2 / 2a = 0.125 m, cruise, brake: t = v / a + D / v = 2.5 s; x(s) = min(2 a s, v^2,
    2 a (1 - s)) exactly at the grid points (the switch points on the grid). A second axis
    at rest gives flat rows."""
    n = 201
    s = np.linspace(0.0, 1.0, n)
    d1 = np.column_stack([np.ones(n), np.zeros(n)])
    z = np.zeros((n, 2))
    ap = AxisPath(s, z, d1, z, z, z, z, ())
    rows = build(ap, [JointSpeed([0.5, 0.5]), Acceleration([1.0, 1.0])], 0.0, Relinearisation())
    x, upper = solve_grid(rows, s)
    assert x is not None
    hand = np.minimum(np.minimum(2 * s, 0.25), 2 * (1 - s))
    np.testing.assert_allclose(x, hand, rtol=1e-5, atol=1e-8)  # the LP solver's tolerance
    assert _grid_duration(s, x) == pytest.approx(0.5 / 1.0 + 1.0 / 0.5, rel=1e-6)
    # the controllable set's top: the most s'^2 from which the line can still stop at its end
    np.testing.assert_allclose(upper, np.minimum(0.25, 2 * (1 - s)), rtol=1e-5, atol=1e-8)


def _hand_rows(
    a: np.ndarray, b: np.ndarray, c: np.ndarray, active: np.ndarray, kinds: tuple[str, ...]
) -> Rows:
    """Rows a u + b x + c <= 0 written by hand (n grid points, one row per column), with
    every row on axis 1 and nothing else binding (no pull-out, no static check)."""
    n, m = a.shape
    return Rows(
        a,
        b,
        c,
        active,
        kinds,
        np.ones(m, dtype=np.intp),
        np.full(n, 1e12),
        ("none",) * n,
        np.ones(n, dtype=np.intp),
        np.zeros((n, 1), dtype=np.intp),
    )


def test_rows_active_on_part_of_the_grid_bind_only_there() -> None:
    """x <= 1 everywhere, x <= 0.04 only on s < 0.5 (inactive after), |u| <= 1: x(s) by hand."""
    n = 101
    s = np.linspace(0.0, 1.0, n)
    ones, zeros = np.ones(n), np.zeros(n)
    a = np.column_stack([zeros, zeros, ones, -ones])
    b = np.column_stack([ones, ones / 0.04, zeros, zeros])
    c = -np.ones((n, 4))
    active = np.ones((n, 4), dtype=bool)
    active[s >= 0.5, 1] = False
    rows = _hand_rows(a, b, c, active, ("v", "slow", "acc", "acc"))
    x, _ = solve_grid(rows, s)
    assert x is not None
    # u = s'' <= 1: x = 2 s rising, 0.04 held up to s = 0.49 (the last point of the slow rows),
    # then x rises again by 2 u ds from there, braking to 0 at s = 1
    s_hold = s[s < 0.5][-1]
    hand = np.minimum.reduce(
        [2 * s, np.where(s < 0.5, 0.04, 0.04 + 2 * (s - s_hold)), 2 * (1 - s), np.ones(n)]
    )
    np.testing.assert_allclose(x, hand, rtol=1e-5, atol=1e-8)


def test_the_acceleration_limit_holds_at_each_grid_point_from_both_sides() -> None:
    """q(s) = s + s^2 (d1 = 1 + 2 s, d2 = 2): a = d1 u + d2 x with u = (x_k+1 - x_k) / (2 ds)
    of the segment before and of the segment after every grid point, each within a_max."""
    n = 81
    s = np.linspace(0.0, 1.0, n)
    d1 = (1.0 + 2.0 * s)[:, None]
    d2 = np.full((n, 1), 2.0)
    z = np.zeros((n, 1))
    ap = AxisPath(s, z, d1, d2, z, z, z, ())
    rows = build(ap, [JointSpeed([0.5]), Acceleration([1.0])], 0.0, Relinearisation())
    x, _ = solve_grid(rows, s)
    assert x is not None
    u = np.diff(x) / (2 * np.diff(s))
    before = d1[1:, 0] * u + d2[1:, 0] * x[1:]
    after = d1[:-1, 0] * u + d2[:-1, 0] * x[:-1]
    assert np.abs(before).max() <= 1.0 + 1e-6 and np.abs(after).max() <= 1.0 + 1e-6
    assert max(np.abs(before).max(), np.abs(after).max()) >= 1.0 - 1e-6  # and it binds


@pytest.mark.parametrize("k", [1e-6, 1e-12])
def test_rows_multiplied_by_a_small_positive_factor_give_the_same_plan(k: float) -> None:
    """x <= 0.25 and |u| <= 1 with every row times k > 0 (the same inequalities, as the tiny
    rows of an axis that hardly moves): still x(s) = min(2 s, 0.25, 2 (1 - s)) by hand. The
    braking row (-k u - k <= 0) has no positive coefficient at all."""
    n = 101
    s = np.linspace(0.0, 1.0, n)
    ones, zeros = np.ones(n), np.zeros(n)
    rows = _hand_rows(
        k * np.column_stack([zeros, ones, -ones]),
        k * np.column_stack([ones / 0.25, zeros, zeros]),
        -k * np.ones((n, 3)),
        np.ones((n, 3), dtype=bool),
        ("v", "acc", "acc"),
    )
    x, _ = solve_grid(rows, s)
    assert x is not None
    hand = np.minimum.reduce([2 * s, np.full(n, 0.25), 2 * (1 - s)])
    np.testing.assert_allclose(x, hand, rtol=1e-5, atol=1e-6)
