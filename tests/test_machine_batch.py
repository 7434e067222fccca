"""The chain engine's batch paths (issue 24's speed) against the per-sample paths they replace.

- the poses' IK in one ``CoreChain.ik_batch`` call against ``ChainModel.ik`` pose by pose
  (each from the last solution, the first from home);
- the stacked solves of :meth:`ChainEngine.joint_states` against the sample-by-sample
  loop, and the actuation Jacobian against central differences of the IK;
- the conditioning against condition numbers computed here from [G; J] one by one;
- the workspace's compiled grid walk (``CoreChain.ik_grid``: C Newton) against the Python
  walk of :func:`pm_pin.machine.workspace.map_slice` (Python Newton), and the grid's
  solutions against independent IK solves.
"""

from __future__ import annotations

from functools import cache
from pathlib import Path

import numpy as np
import pytest

from pm_pin.machine import workspace as ws
from pm_pin.machine.engines import ChainEngine
from pm_pin.machine.model import Machine
from pm_pin.machine.moves import path_from_word

ROOT = Path(__file__).resolve().parents[1]
MACHINES = ("hexapod", "kossel_delta", "five_bar")


@cache
def machine(name: str) -> Machine:
    return Machine.load(ROOT / "machines" / name / f"{name}.toml")


def _traj(name: str, n: int = 7):  # type: ignore[no-untyped-def]
    m = machine(name)
    p0, R0 = m.task_to_pose(m.home_task)
    return path_from_word("line", m.task, p0, R0).timed(0.5, n)


@pytest.mark.parametrize("name", MACHINES)
def test_batch_ik_equals_pose_by_pose(name: str) -> None:
    m = machine(name)
    eng = ChainEngine(m)
    poses = _traj(name).poses
    qa, ok = eng.ik_poses(poses.position, poses.R)
    assert ok.all()
    guess = np.array(m.cm.q_home)
    for k in range(len(poses)):
        p = m._rest_position.copy()
        p[eng._pos_rows] = poses.position[k, eng._pos_rows]
        q = m.cm.ik(
            m.tool_frame,
            p if eng._pos_rows else None,
            poses.R[k] if eng._rotation else None,
            guess=guess,
            tol=1e-12,
            check=False,
        )
        guess = q
        want = q[m.cm._idx_actuated_q] + m._offset
        np.testing.assert_allclose(qa[k], want, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("name", MACHINES)
def test_stacked_joint_states_equal_the_loop(name: str) -> None:
    eng = ChainEngine(machine(name))
    poses = _traj(name).poses
    Q, v, a, V = eng.joint_states(poses)
    assert np.any(v != 0.0)
    xd, xdd = poses.twist_rows(eng._pos_rows, eng._rotation)
    _, v2, a2, V2 = eng._joint_states_each(Q, xd, xdd)
    for x, y in ((v, v2), (a, a2), (V, V2)):
        np.testing.assert_allclose(x, y, rtol=1e-9, atol=1e-12 * max(1.0, np.abs(y).max()))
    # the closures hold at velocity level: G v = 0 on every sample
    for k in range(len(Q)):
        G = eng.cm.constraint_jacobian(Q[k])
        assert np.abs(G @ v[k]).max() < 1e-9


@pytest.mark.parametrize("name", MACHINES)
def test_actuation_jacobian_against_differences(name: str) -> None:
    eng = ChainEngine(machine(name))
    poses = _traj(name, 3).poses
    J = eng.actuation_jacobian(poses.position, poses.R)
    col = eng._pos_rows  # the position rows, (X Y Z order), then A B C
    h = 1e-6
    for r, i in enumerate(col):
        dp = np.zeros(3)
        dp[i] = h
        e1 = ChainEngine(machine(name))
        qp, okp = e1.ik_poses(poses.position + dp, poses.R)
        e2 = ChainEngine(machine(name))
        qm, okm = e2.ik_poses(poses.position - dp, poses.R)
        assert okp.all() and okm.all()
        fd = (qp - qm) / (2 * h)
        np.testing.assert_allclose(J[:, :, r], fd, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("name", MACHINES)
def test_conditioning_against_one_by_one(name: str) -> None:
    eng = ChainEngine(machine(name))
    poses = _traj(name, 5).poses
    c = eng.conditioning(poses.position, poses.R)
    Q, _ = eng._solve_q(poses.position, poses.R)
    for k in range(len(Q)):
        A, G = eng._system(Q[k])
        sv = np.linalg.svd(A, compute_uv=False)
        assert c.type1[k] == pytest.approx(sv[0] / sv[-1], rel=1e-9)
        Gp = G[eng._rows][:, eng.cm.idx_passive]
        sp = np.linalg.svd(Gp, compute_uv=False)
        assert c.type2[k] == pytest.approx(sp[0] / sp[-1], rel=1e-9)
        assert c.det_sign[k] == np.sign(np.linalg.det(Gp))


def _python_walk(eng: ChainEngine, sl: ws.Slice) -> ws.SliceMap:
    eng.solve_grid = lambda P, R, max_iter=20: None  # type: ignore[method-assign]
    try:
        return ws.map_slice(eng, sl)
    finally:
        del eng.solve_grid


@pytest.mark.parametrize("name, span", [("hexapod", 0.3), ("kossel_delta", 0.3), ("five_bar", 0.2)])
def test_compiled_grid_walk_equals_the_python_walk(name: str, span: float) -> None:
    eng = ChainEngine(machine(name))
    # wide enough that part of it is out of reach (the walk's restarts are exercised)
    sl = ws.default_slices(eng, span=span, step=span / 10, levels=(0.0,))[0]
    fast = ws.map_slice(eng, sl)
    slow = _python_walk(eng, sl)
    assert np.array_equal(fast.cause, slow.cause)
    assert np.any(fast.cause == ws.Cause.OK)
    assert np.any(fast.cause != ws.Cause.OK)
    for x, y in ((fast.type1, slow.type1), (fast.type2, slow.type2)):
        assert np.array_equal(np.isfinite(x), np.isfinite(y))
        f = np.isfinite(x)
        np.testing.assert_allclose(x[f], y[f], rtol=1e-9)
    np.testing.assert_allclose(fast.dexterity, slow.dexterity, rtol=1e-9, equal_nan=True)
    np.testing.assert_allclose(fast.actuated, slow.actuated, rtol=1e-9, atol=1e-12, equal_nan=True)


def test_grid_solutions_are_ik_solutions_and_bad_targets_are_refused() -> None:
    m = machine("kossel_delta")
    eng = ChainEngine(m)
    core = m.cm._core
    p0, _ = m.task_to_pose(m.home_task)
    xs = p0[0] + np.array([-0.02, 0.0, 0.02, 0.5])  # the last out of reach
    P = np.stack([np.stack([[x, p0[1] + y, p0[2]] for x in xs]) for y in (0.0, 0.01)])
    P[1, 1] = np.nan
    res = core.ik_grid(m.tool_frame, P, None)
    st = res.status.reshape(2, 4)
    assert st[0, 3] == 1 and st[1, 3] == 1  # out of reach
    assert st[1, 1] == 3  # not finite
    fid = m.cm.model.getFrameId(m.tool_frame)
    for i, j in np.argwhere(st == 0):
        q = res.q[i * 4 + j]
        assert np.abs(m.cm.residual(q)).max() < 1e-10
        import pinocchio as pin

        pin.framesForwardKinematics(m.cm.model, m.cm.data, q)
        np.testing.assert_allclose(m.cm.data.oMf[fid].translation, P[i, j], atol=1e-10)
    assert eng.solve_grid(P, np.broadcast_to(np.eye(3), (2, 4, 3, 3))) is not None


def test_condition_numbers_up_to_1e14_are_finite_beyond_singular() -> None:
    """cond of diagonal matrices is the ratio of their largest and smallest |entries|
    (hand value); at or below 1e-14 of the largest the matrix counts as singular (inf)."""
    from pm_pin.machine.engines import _cond_stack

    M = np.zeros((4, 3, 3))
    for k, small in enumerate((0.25, 1e-12, 2e-14, 5e-15)):
        M[k] = np.diag([1.0, -0.5, small])
    c = _cond_stack(M)
    np.testing.assert_allclose(c[:3], [4.0, 1e12, 5e13], rtol=1e-9)
    assert c[3] == np.inf
    assert _cond_stack(np.zeros((2, 2, 2)))[0] == np.inf


def test_an_unreachable_pose_in_a_compiled_batch_is_masked_and_nan() -> None:
    """The delta's poses in one CoreChain.ik_batch call, the third 0.5 m off to the side
    (beyond its 250 mm rods): masked, NaN; the others match their own IK solves."""
    m = machine("kossel_delta")
    eng = ChainEngine(m)
    assert m.cm._core is not None and m.tool_frame in m.cm._core.frames
    p0, R0 = m.task_to_pose(m.home_task)
    P = p0 + np.array([[0.0, 0.0, 0.0], [0.01, 0.0, 0.0], [0.5, 0.0, 0.0], [0.0, 0.01, 0.0]])
    R = np.broadcast_to(R0, (4, 3, 3)).copy()
    qa, ok = eng.ik_poses(P, R)
    assert ok.tolist() == [True, True, False, True]
    assert np.all(np.isnan(qa[2]))
    for k in (0, 1, 3):
        q = m.cm.ik(m.tool_frame, P[k], None, guess=np.array(m.cm.q_home), tol=1e-12, check=False)
        np.testing.assert_allclose(qa[k], q[m.cm._idx_actuated_q] + m._offset, atol=1e-9)


def _pinocchio_systems(eng: ChainEngine, Q: np.ndarray) -> np.ndarray:
    return np.stack([eng._system(q)[0] for q in Q])  # Pinocchio, one by one


def test_systems_are_nan_where_not_asked_even_at_finite_q() -> None:
    """[G; J] of the compiled batch only at the rows asked for (NaN elsewhere, as the
    per-sample loop), those equal to Pinocchio's at each q."""
    m = machine("five_bar")
    eng = ChainEngine(m)
    p0, R0 = m.task_to_pose(m.home_task)
    P = p0 + np.array([[0.0, 0.0, 0.0], [0.02, 0.0, 0.0], [0.0, -0.02, 0.0]])
    Q, ok = eng._solve_q(P, np.broadcast_to(R0, (3, 3, 3)).copy())
    assert ok.all() and np.all(np.isfinite(Q))
    A, G = eng._systems(Q, np.array([True, False, True]))
    assert np.all(np.isnan(A[1])) and np.all(np.isnan(G[1]))
    want = _pinocchio_systems(eng, Q[[0, 2]])
    np.testing.assert_allclose(A[[0, 2]], want, atol=1e-12)


def test_kinematics_are_kept_only_for_the_same_poses() -> None:
    """Two different q arrays in turn: each call's [G; J] is that array's (Pinocchio's),
    the second never the first's kept one."""
    m = machine("five_bar")
    eng = ChainEngine(m)
    p0, R0 = m.task_to_pose(m.home_task)
    ok = np.ones(2, dtype=bool)
    R = np.broadcast_to(R0, (2, 3, 3)).copy()
    Q1, _ = eng._solve_q(p0 + np.array([[0.0, 0.0, 0.0], [0.02, 0.0, 0.0]]), R)
    Q2 = ChainEngine(m)._solve_q(p0 + np.array([[0.0, -0.03, 0.0], [-0.02, 0.01, 0.0]]), R)[0]
    first = eng._kinematics(Q1, ok)
    assert eng._kinematics(Q1, ok) is first  # the same poses: kept
    np.testing.assert_allclose(eng._kinematics(Q2, ok).A, _pinocchio_systems(eng, Q2), atol=1e-12)


def test_range_check_tolerates_rounding_only_and_reports_degrees() -> None:
    """The five-bar's motors (deg in its file): a value 1e-4 rad inside its limit passes,
    one 1e-9 rad past it is refused at its sample, in degrees (x 180 / pi by hand)."""
    import math
    import re

    from pm_pin.machine.protocol import ActuatorMotion, InfeasibleMotion
    from pm_pin.machine.size import check_range

    m = machine("five_bar")
    assert m.units() == ["deg", "deg"]
    lo, hi = m.limits.lower, m.limits.upper
    mid = 0.5 * (lo + hi)
    z = np.zeros((3, 2))

    def run(x: np.ndarray) -> None:
        check_range(m, ActuatorMotion(x, z, z, z))

    run(np.array([mid, [hi[0] - 1e-4, mid[1]], [mid[0], lo[1] + 1e-4]]))
    run(np.array([mid, [hi[0], mid[1]], [mid[0], lo[1]]]))  # the limits themselves
    x = np.array([mid, mid, [mid[0], hi[1] + 1e-9]])
    with pytest.raises(InfeasibleMotion) as exc:
        run(x)
    assert exc.value.sample == 2 and exc.value.reason == "joint_limit"
    text = str(exc.value)
    assert f"actuator {m.actuators[1].joint} at" in text and text.endswith(" deg")
    got = [float(v) for v in re.findall(r"(-?\d+\.\d{4})", text)]
    want = [math.degrees(hi[1] + 1e-9), math.degrees(lo[1]), math.degrees(hi[1])]
    np.testing.assert_allclose(got, want, atol=6e-5)
