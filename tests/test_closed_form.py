"""Closed-form kinematics: IK, Jacobian, singularities, FK and every assembly mode.

Each result is checked against something computed another way: the IK
against a bracketed root search on |A_i - C_i| = L, the Jacobian against
finite differences, fk_all against a multi-start least-squares search.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st
from scipy.linalg import expm
from scipy.optimize import brentq, least_squares

import pm_pin
from pm_pin import (
    ConvergenceError,
    InvalidArgument,
    LegStatus,
    NotAssemblable,
    SingularConfiguration,
    UnreachablePose,
)
from pm_pin.rotations import (
    angle_between,
    exp_so3,
    rotation_x,
    rotation_xyz,
    rotation_z,
    tilt_torsion,
)

# Poses in the reachable workspace of the paper's geometry, away from the
# type II singularity (which crosses the workspace).
pose = st.tuples(
    st.floats(0.0, 2 * math.pi), st.floats(0.0, math.radians(35)), st.floats(-0.6, 0.6)
)


def _reachable(mech: pm_pin.Mechanism, angles: tuple[float, float, float]) -> np.ndarray:
    R = tilt_torsion(*angles)
    _s, ok = mech.ik(R, on_unreachable="mask")
    assume(bool(ok))
    assume(float(mech.singularity_report(R).type2_condition) < 200.0)
    return R


def test_home_value_from_design_notes(mech: pm_pin.Mechanism) -> None:
    s = mech.ik(np.eye(3))
    assert s.shape == (3,)
    assert np.allclose(s * 1e3, 106.4625, atol=5e-5)
    assert np.allclose(mech.geometry.rail_length * 1e3, 212.408, atol=5e-4)


@given(pose)
def test_ik_solves_the_rod_equation(mech: pm_pin.Mechanism, angles) -> None:
    R = _reachable(mech, angles)
    s = mech.ik(R)
    g = mech.geometry
    A = g.platform_points(R)
    for i in range(3):

        def gap(x: float, i: int = i) -> float:
            return float(np.linalg.norm(A[i] - g.B[i] - x * g.rail_unit[i]) - g.rod_length)

        # the paper's root is the one nearer B_i: bracket it below the foot E_i
        t = float(g.rail_unit[i] @ (A[i] - g.B[i]))
        root = brentq(gap, t - 2 * g.rod_length, t, xtol=1e-15)
        assert s[i] == pytest.approx(root, abs=1e-12)
        assert 0.0 <= s[i] <= g.rail_length[i]


def test_pure_torsion_moves_sliders_equally(mech: pm_pin.Mechanism) -> None:
    for gamma in np.radians([-30, -10, 5, 20]):
        s = mech.ik(rotation_z(gamma))
        assert np.ptp(s) < 1e-13
    # the rails are skewed by -42 deg, so the mechanism is chiral: opposite
    # torsions move the sliders by different amounts, both away from home
    home = mech.ik(np.eye(3))[0]
    up, down = mech.ik(rotation_z(0.3))[0], mech.ik(rotation_z(-0.3))[0]
    assert up > home > down and abs((up - home) - (home - down)) > 1e-3


def test_batches_broadcast_and_match_single_calls(mech: pm_pin.Mechanism) -> None:
    a = np.radians(np.linspace(-8, 8, 4))
    R = rotation_xyz(a[:, None], a[None, :], 0.05)
    s = mech.ik(R)
    assert s.shape == (4, 4, 3)
    for i in range(4):
        for j in range(4):
            assert np.allclose(s[i, j], mech.ik(R[i, j]), rtol=0, atol=1e-15)


def test_other_branch_is_the_far_root(mech: pm_pin.Mechanism) -> None:
    R = rotation_xyz(0.1, -0.05, 0.2)
    near = mech.ik_status(R, branch=-1)
    far = mech.ik_status(R, branch=+1)
    g = mech.geometry
    t = np.einsum("ij,ij->i", g.rail_unit, g.platform_points(R) - g.B)
    assert np.allclose(near.s + far.s, 2 * t)
    assert np.all(far.s > near.s)
    assert np.all(far.status == LegStatus.BEYOND_RAIL_END)  # off the rail for this geometry


def test_slider_past_rail_end_raises_with_leg_and_amount(mech: pm_pin.Mechanism) -> None:
    R = rotation_x(math.radians(40))
    with pytest.raises(UnreachablePose) as info:
        mech.ik(R)
    err = info.value
    assert (err.leg, err.reason) == (3, "beyond_rail_end")
    s3 = mech.ik_status(R).s[2]
    assert err.excess_m == pytest.approx(s3 - mech.geometry.rail_length[2])
    assert "leg 3 cannot reach" in str(err) and "past D_3" in str(err)


def test_slider_before_rail_start(rng: np.random.Generator) -> None:
    # the paper's sliders never run off the bottom of their rails; a longer rod does
    mech = pm_pin.Mechanism(pm_pin.MechanismParams(L=0.26, h2=0.15))
    Rs = exp_so3(rng.uniform(-0.8, 0.8, size=(4000, 3)))
    status = mech.ik_status(Rs).status
    only = np.flatnonzero(
        (status == LegStatus.BEFORE_RAIL_START).any(-1)
        & np.isin(status, (LegStatus.OK, LegStatus.BEFORE_RAIL_START)).all(-1)
    )
    R = Rs[only[0]]
    st_ = mech.ik_status(R)
    leg = int(np.flatnonzero(st_.status == LegStatus.BEFORE_RAIL_START)[0])
    with pytest.raises(UnreachablePose) as info:
        mech.ik(R)
    assert info.value.reason == "before_rail_start"
    assert info.value.leg == leg + 1
    assert info.value.excess_m == pytest.approx(-st_.s[leg])


def test_rod_too_short_is_reported(rng: np.random.Generator) -> None:
    mech = pm_pin.Mechanism(pm_pin.MechanismParams(L=0.22, h2=0.2))
    R = exp_so3(rng.normal(size=(4000, 3)))
    res = mech.ik_status(R)
    hits = np.argwhere(res.status == LegStatus.ROD_TOO_SHORT)
    assert len(hits) > 0
    n, leg = hits[0]
    assert np.isnan(res.s[n, leg]) and res.distance[n, leg] > mech.params.L
    with pytest.raises(UnreachablePose) as info:
        mech.ik(R[n])
    assert info.value.reason in {"rod_too_short", "before_rail_start", "beyond_rail_end"}
    only_reach = np.argwhere(
        (res.status == LegStatus.ROD_TOO_SHORT).any(-1)
        & ((res.status == LegStatus.OK) | (res.status == LegStatus.ROD_TOO_SHORT)).all(-1)
    )
    k = int(only_reach[0][0])
    with pytest.raises(UnreachablePose, match="rod too short by") as info:
        mech.ik(R[k])
    assert info.value.reason == "rod_too_short" and info.value.excess_m > 0


def test_batch_error_names_the_pose(mech: pm_pin.Mechanism) -> None:
    R = rotation_x(np.radians([0, 5, 40, 3]))
    with pytest.raises(UnreachablePose) as info:
        mech.ik(R)
    assert info.value.index == (2,)


def test_mask_mode_marks_invalid_poses_only(mech: pm_pin.Mechanism) -> None:
    R = rotation_x(np.radians([0, 5, 40, 3]))
    s, ok = mech.ik(R, on_unreachable="mask")
    assert ok.tolist() == [True, True, False, True]
    assert np.all(np.isnan(s[2])) and np.all(np.isfinite(s[[0, 1, 3]]))
    assert np.array_equal(s[[0, 1, 3]], mech.ik(R[[0, 1, 3]]))


def test_bad_input_shapes(mech: pm_pin.Mechanism) -> None:
    with pytest.raises(ValueError, match=r"\(\.\.\., 3, 3\)"):
        mech.ik(np.eye(2))
    with pytest.raises(ValueError, match="NaN"):
        mech.ik(np.full((3, 3), np.nan))
    with pytest.raises(ValueError, match="branch"):
        mech.ik(np.eye(3), branch=0)


# ----------------------------------------------------------------- Jacobian
@given(pose)
def test_jacobian_matches_finite_differences(mech: pm_pin.Mechanism, angles) -> None:
    R = _reachable(mech, angles)
    J = mech.jacobian(R)
    h = 1e-6
    cols = [
        (mech.ik(exp_so3(h * e) @ R) - mech.ik(exp_so3(-h * e) @ R)) / (2 * h) for e in np.eye(3)
    ]
    assert np.allclose(J, np.stack(cols, axis=1), atol=1e-8)
    Jinv = mech.jacobian_inverse(R)
    assert np.allclose(Jinv @ J, np.eye(3), atol=1e-9)


def test_jacobian_batch(mech: pm_pin.Mechanism) -> None:
    R = rotation_xyz(np.linspace(-0.1, 0.1, 5), 0.05, 0.02)
    J = mech.jacobian(R)
    assert J.shape == (5, 3, 3)
    assert np.allclose(J[3], mech.jacobian(R[3]))


def _type1_pose(mech: pm_pin.Mechanism) -> tuple[np.ndarray, np.ndarray, int]:
    """A pose where a rod is perpendicular to its rail (the two IK roots meet).

    Found on the geodesic from home to a pose where the rod cannot reach,
    where the discriminant L^2 - dist(A_i, rail)^2 of eq. (6) vanishes. (The
    paper's rods always reach their rails: use a shorter rod.)
    """
    k = mech.kinematics
    rng = np.random.default_rng(11)
    v = rng.normal(size=(2000, 3))
    v *= 3.0 / np.linalg.norm(v, axis=1, keepdims=True)
    status = mech.ik_status(exp_so3(v)).status
    n = int(np.argwhere(status == LegStatus.ROD_TOO_SHORT)[0][0])

    def disc(t: float) -> float:  # the first leg to lose its rail along the path
        return float(np.min(k._t_disc(exp_so3(t * v[n]))[1]))

    grid = np.linspace(0.0, 1.0, 101)
    j = int(np.flatnonzero([disc(t) < 0 for t in grid])[0])
    t = brentq(disc, grid[j - 1], grid[j], xtol=1e-15)
    R = exp_so3(t * v[n])
    tt, d = k._t_disc(R)
    leg = int(np.argmin(d))
    s = tt - np.sqrt(np.maximum(d, 0.0))
    return R, s, leg


def test_type1_singularity_detected() -> None:
    mech = pm_pin.Mechanism(pm_pin.MechanismParams(L=0.22, h2=0.2))
    R, s, leg = _type1_pose(mech)
    rep = mech.singularity_report(R, s)
    assert rep.type1_condition[leg] > 1e6
    with pytest.raises(SingularConfiguration) as info:
        mech.jacobian(R, s)
    assert info.value.kind == "type I" and info.value.leg == leg + 1
    assert f"rod {leg + 1} is nearly perpendicular" in str(info.value)
    J, flag = mech.jacobian(R, s, on_singular="flag")
    assert bool(flag) and np.all(np.isnan(J))


def _type2_pose(mech: pm_pin.Mechanism) -> np.ndarray:
    """Bisect det K along the torsion axis (zero tilt) where its sign changes.

    For the paper's geometry the type II surface crosses the reachable
    workspace: det K changes sign at a torsion of about -13 deg.
    """
    sigmas = np.radians(np.arange(0, -60, -1.0))
    R = rotation_z(sigmas)
    s, ok = mech.ik(R, on_unreachable="mask")
    sign = mech.singularity_report(R[ok], s[ok]).det_sign
    j = int(np.flatnonzero(np.diff(sign) != 0)[0])
    lo, hi = sigmas[ok][j], sigmas[ok][j + 1]
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if mech.singularity_report(rotation_z(mid)).det_sign == sign[j]:
            lo = mid
        else:
            hi = mid
    return rotation_z(0.5 * (lo + hi))


def test_type2_singularity_detected_with_its_axis(mech: pm_pin.Mechanism) -> None:
    R = _type2_pose(mech)
    assert mech.singularity_report(R).type2_condition > 1e6
    with pytest.raises(SingularConfiguration) as info:
        mech.jacobian(R)
    err = info.value
    assert err.kind == "type II" and err.axis is not None
    # with the sliders locked the platform can turn about the axis: to first
    # order the travels do not change
    h = 1e-5
    ds = mech.ik(exp_so3(h * np.array(err.axis)) @ R) - mech.ik(R)
    other = np.cross(err.axis, [1.0, 0.0, 0.0])
    other /= np.linalg.norm(other)
    generic = mech.ik(exp_so3(h * other) @ R) - mech.ik(R)
    assert np.max(np.abs(ds)) < 1e-3 * np.max(np.abs(generic))
    with pytest.raises(SingularConfiguration):
        mech.jacobian_inverse(R)


# ----------------------------------------------------------------------- FK
@given(pose, st.lists(st.floats(-0.03, 0.03), min_size=3, max_size=3))
def test_fk_newton_round_trip(mech: pm_pin.Mechanism, angles, nudge) -> None:
    R = _reachable(mech, angles)
    s = mech.ik(R)
    if mech.singularity_report(R).type2_condition > 100.0:  # the FK's default threshold
        with pytest.raises(pm_pin.AssemblyModeChange, match="near a type II"):
            mech.fk(s, guess=exp_so3(nudge) @ R)
        return
    R1 = mech.fk(s, guess=exp_so3(nudge) @ R)
    assert float(angle_between(R1, R)) < 1e-9


def test_batch_fk_refuses_a_pose_near_type2_and_names_it(mech: pm_pin.Mechanism) -> None:
    # At zero tilt kappa_II rises towards the type II surface at about -13.06 deg of
    # torsion: about 41 at -12 deg, 190 at -13.4 deg; the FK's default threshold is 100.
    R = rotation_z(np.radians([-5.0, -10.0, -13.4]))
    s = mech.ik(R)
    kappa = mech.singularity_report(R).type2_condition
    assert kappa[1] < 100.0 < kappa[2] < 300.0
    with pytest.raises(pm_pin.AssemblyModeChange) as info:
        mech.fk(s, guess=R)
    assert info.value.reason == "near_type2"
    assert "pose (2,)" in str(info.value) and "max_condition = 100" in str(info.value)
    # the refusal is the threshold's, not a failure to converge: the first two alone
    # pass, and a higher threshold or none returns all three poses
    assert np.max(angle_between(mech.fk(s[:2], guess=R[:2]), R[:2])) < 1e-9
    for limit in (300.0, None):
        assert np.max(angle_between(mech.fk(s, guess=R, max_condition=limit), R)) < 1e-9


def test_fk_batch_matches_single(mech: pm_pin.Mechanism) -> None:
    R = rotation_xyz(np.radians(np.linspace(-10, 10, 7)), 0.1, -0.05)
    s = mech.ik(R)
    Rb = mech.fk(s, guess=np.eye(3))
    assert Rb.shape == (7, 3, 3)
    assert np.max(angle_between(Rb, R)) < 1e-9


def _multistart_modes(mech: pm_pin.Mechanism, s: np.ndarray, starts: int = 300) -> list:
    """All assembly modes by least squares from random rotation vectors (scipy)."""
    g = mech.geometry
    C = g.slider_points(s)

    def res(v: np.ndarray) -> np.ndarray:
        A = g.platform_points(exp_so3(v))
        return np.linalg.norm(A - C, axis=1) - g.rod_length

    rng = np.random.default_rng(7)
    found: list[np.ndarray] = []
    for v0 in rng.uniform(-math.pi, math.pi, size=(starts, 3)):
        sol = least_squares(res, v0, xtol=1e-15, ftol=1e-15, gtol=1e-15)
        if np.max(np.abs(sol.fun)) < 1e-10:
            R = exp_so3(sol.x)
            if all(angle_between(R, F) > 1e-6 for F in found):
                found.append(R)
    return found


@pytest.mark.parametrize(
    "params",
    [
        pm_pin.MechanismParams(),
        pm_pin.MechanismParams(L=0.26, h2=0.2, r=0.1),
        pm_pin.MechanismParams(d_angles=tuple(np.radians([200.0, 320.0, 80.0]))),
        pm_pin.MechanismParams(a_angles=tuple(np.radians([200.0, 340.0, 95.0]))),
    ],
)
def test_fk_all_finds_every_mode(params: pm_pin.MechanismParams) -> None:
    mech = pm_pin.Mechanism(params)
    rng = np.random.default_rng(3)
    checked = 0
    for _ in range(40):
        R = exp_so3(rng.uniform(-0.4, 0.4, 3))
        s, ok = mech.ik(R, on_unreachable="mask")
        if not ok:
            continue
        modes = mech.fk_all(s)
        assert 1 <= len(modes) <= 8
        assert any(angle_between(m.R, R) < 1e-9 for m in modes)
        ref = _multistart_modes(mech, s, starts=120)
        assert len(ref) == len(modes)
        for F in ref:
            assert min(float(angle_between(F, m.R)) for m in modes) < 1e-8
        for m in modes:
            assert m.residual_m < 1e-12
            r = m.R @ mech.geometry.a.T  # columns r_i
            rods = mech.geometry.platform_points(m.R) - mech.geometry.slider_points(s)
            det = np.linalg.det(np.cross(r.T, rods))
            assert m.jacobian_det_sign == (1 if det > 0 else -1)
        checked += 1
        if checked == 2:
            break
    assert checked == 2


def test_fk_all_marks_the_home_mode(mech: pm_pin.Mechanism) -> None:
    R = rotation_xyz(*np.radians([10, 10, 10]))
    modes = mech.fk_all(mech.ik(R))
    home = [m for m in modes if m.home_mode]
    assert len(home) == 1 and angle_between(home[0].R, R) < 1e-12
    assert {m.jacobian_det_sign for m in modes} == {-1, 1}


def test_fk_trajectory_stays_in_mode(mech: pm_pin.Mechanism) -> None:
    from pm_pin.trajectory import paper_motion

    traj = paper_motion("xyz", samples=41)
    s = mech.ik(traj.R)
    R = mech.fk_trajectory(s)
    assert np.max(angle_between(R, traj.R)) < 1e-9
    # start in the other mode: it must be followed, not swapped for the home one
    other = next(m for m in mech.fk_all(s[0]) if not m.home_mode)
    R2 = mech.fk_trajectory(s, guess=other.R)
    assert np.all(angle_between(R2, traj.R) > 0.1)
    assert np.max(np.abs(mech.ik_status(R2).s - s)) < 1e-9


def test_fk_errors(mech: pm_pin.Mechanism) -> None:
    with pytest.raises(NotAssemblable) as info:
        mech.fk([0.3, 0.1, 0.1])
    assert info.value.leg == 1 and info.value.reason == "slider_outside_rail"
    with pytest.raises(NotAssemblable) as info:
        mech.fk_all([0.0, 0.0, 0.0])
    assert info.value.reason == "rod_cannot_reach_platform"
    assert "farther than" in str(info.value)
    # every leg closes on its own, but not all three together
    s = np.array([0.04499614, 0.02777226, 0.05866767])
    for call in (mech.fk_all, mech.fk):
        with pytest.raises(NotAssemblable) as info:
            call(s)
        assert info.value.leg == 0 and info.value.reason == "no_common_pose"
    with pytest.raises(ValueError, match="shape"):
        mech.fk([0.1, 0.1])
    # in a batch, the failing pose is named
    batch = np.stack([mech.ik(np.eye(3)), s, mech.ik(np.eye(3))])
    with pytest.raises(NotAssemblable, match=r"pose \(1,\)"):
        mech.fk(batch)
    # travels that assemble, a guess in no mode's basin: plain Newton (keep_mode=False)
    # says ConvergenceError, with the last iterate in mm; the guess, upside down, has no
    # travels of its own, so it names no mode to keep (keep_mode=True refuses it)
    s_ok = mech.ik(rotation_xyz(0.1, 0.05, 0.0))
    upside_down = rotation_xyz(np.pi, 0.0, 0.0)
    with pytest.raises(ConvergenceError) as cinfo:
        mech.fk(s_ok, guess=upside_down, max_iter=1, keep_mode=False)
    assert "mm" in str(cinfo.value) and cinfo.value.iterations == 1
    with pytest.raises(pm_pin.AssemblyModeChange, match="no slider travels of its own") as minfo:
        mech.fk(s_ok, guess=upside_down)
    assert minfo.value.reason == "guess_unreachable" and "of the guess" in str(minfo.value)
    with pytest.raises(ValueError, match="NaN"):
        mech.fk([math.nan, 0.1, 0.1])


def test_fk_trajectory_names_a_mode_change(mech: pm_pin.Mechanism) -> None:
    from pm_pin import AssemblyModeChange

    far = mech.ik(rotation_xyz(*np.radians([10, 10, 10])))
    s = np.stack([mech.ik(np.eye(3)), far])
    with pytest.raises(AssemblyModeChange) as info:
        mech.fk_trajectory(s, max_step_rad=0.05)
    assert info.value.sample == 1 and info.value.jump_rad > 0.05


def test_bad_mode_strings_are_refused(mech: pm_pin.Mechanism) -> None:
    with pytest.raises(ValueError, match="on_unreachable"):
        mech.ik(np.eye(3), on_unreachable="ignore")  # type: ignore[call-overload]
    with pytest.raises(ValueError, match="on_singular"):
        mech.jacobian(np.eye(3), on_singular="warn")  # type: ignore[call-overload]


def _both_roots() -> pm_pin.MechanismParams:
    """A short-rod geometry in which both IK roots of every leg lie on the rail at home;
    leg 1 works on the far root (+1), legs 2 and 3 on the paper's near root (-1)."""
    return pm_pin.MechanismParams.from_mm(
        d=250, r=180, L=122, h1=250, h2=21, R=145, ik_branch=(1, -1, -1)
    )


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def test_both_roots_on_the_rail_each_leg_takes_its_branch() -> None:
    mech = pm_pin.Mechanism(_both_roots())
    g = mech.geometry
    R = rotation_xyz(0.01, -0.005, 0.008)  # its workspace is small: a few degrees
    A = g.platform_points(R)
    roots = []
    for i in range(3):
        t = float(g.rail_unit[i] @ (A[i] - g.B[i]))  # foot of the perpendicular from A_i

        def gap(x: float, i: int = i) -> float:
            return float(np.linalg.norm(A[i] - g.B[i] - x * g.rail_unit[i]) - g.rod_length)

        near = brentq(gap, t - g.rod_length, t, xtol=1e-15)
        far = brentq(gap, t, t + g.rod_length, xtol=1e-15)
        assert 0.0 < near < far < g.rail_length[i]  # both on the rail
        roots.append((near, far))
    s = mech.ik(R)
    assert s[0] == pytest.approx(roots[0][1], abs=1e-12)  # leg 1: the far root
    assert s[1] == pytest.approx(roots[1][0], abs=1e-12)
    assert s[2] == pytest.approx(roots[2][0], abs=1e-12)
    s_near = mech.ik(R, branch=-1)
    assert np.allclose(s_near, [r[0] for r in roots], rtol=0, atol=1e-12)
    # the report names each leg's branch and measures kappa_I = L / |l_i . u_i|
    rep = mech.singularity_report(R)
    assert rep.branch.tolist() == [1, -1, -1]
    l = A - g.slider_points(s)
    lu = np.einsum("ij,ij->i", l, g.rail_unit)
    assert lu[0] < 0 < lu[1]
    np.testing.assert_allclose(rep.type1_condition, g.rod_length / np.abs(lu), rtol=1e-12)


def test_travels_of_another_pose_are_refused() -> None:
    mech = pm_pin.Mechanism()
    R = rotation_xyz(0.1, 0.0, 0.05)
    s = mech.ik(R)
    mech.jacobian(R, s + 1e-7)  # rounding-level disagreement is fine
    for off in (1e-5, 1e-3):
        with pytest.raises(InvalidArgument, match="does not close the legs"):
            mech.jacobian(R, s + np.array([0.0, off, 0.0]))


def _bisect(f: Callable[[float], int], lo: float, hi: float) -> float:
    """Where the integer-valued f changes between lo and hi, to rounding."""
    f_lo = f(lo)
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if f(mid) == f_lo:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def test_type2_report_names_the_leg_with_the_smallest_moment_arm() -> None:
    # Tilted 8 deg towards azimuth 90 deg, the torsion singularity moves to about -13.78 deg
    # and the three legs' rows r_i x l_i of K differ: leg 3's is the shortest.
    mech = pm_pin.Mechanism()
    g = mech.geometry
    az, tilt = math.radians(90.0), math.radians(8.0)
    sigma = _bisect(
        lambda x: int(mech.singularity_report(tilt_torsion(az, tilt, x)).det_sign),
        math.radians(-20.0),
        math.radians(-10.0),
    )
    R = tilt_torsion(az, tilt, sigma)
    s = mech.ik(R)
    A = g.platform_points(R)
    rows = np.cross(A - g.center, A - g.slider_points(s))  # r_i x l_i, by hand
    norms = np.linalg.norm(rows, axis=1)
    assert int(np.argmin(norms)) == 2 and norms[2] < 0.97 * min(norms[0], norms[1])
    with pytest.raises(SingularConfiguration) as info:
        mech.jacobian(R)
    assert info.value.kind == "type II" and info.value.leg == 3
    assert "leg 3 contributes least" in str(info.value)


def test_a_slider_too_near_the_platform_centre_cannot_close() -> None:
    # L = 350 mm: a rod end can come no nearer O1 than L - R = 240 mm, but the rail top
    # D_i is only sqrt(r^2 + h2^2) = 229.2 mm from O1.
    p = pm_pin.MechanismParams(L=0.35)
    mech = pm_pin.Mechanism(p)
    top = float(mech.geometry.rail_length[2])
    s = np.array([*mech.ik(np.eye(3))[:2], top])
    with pytest.raises(NotAssemblable) as info:
        mech.fk_all(s)
    err = info.value
    assert (err.leg, err.reason) == (3, "rod_cannot_reach_platform")
    dist_mm = math.hypot(p.r, p.h2) * 1e3
    assert f"{dist_mm:.3f} mm from O1, nearer than the {(p.L - p.R) * 1e3:.3f} mm" in str(err)
    with pytest.raises(NotAssemblable, match="nearer than"):
        mech.fk(s)


def test_fk_all_reports_merged_modes_once() -> None:
    # At the torsion singularity (det K = 0, zero tilt) the two modes of the paper's
    # travels merge into a double root: one pose, reported once.
    mech = pm_pin.Mechanism()
    sigma = _bisect(
        lambda x: int(mech.singularity_report(rotation_z(x)).det_sign),
        math.radians(-20.0),
        math.radians(-10.0),
    )
    s = mech.ik(rotation_z(sigma))
    modes = mech.fk_all(s)
    assert len(modes) == 1
    assert angle_between(modes[0].R, rotation_z(sigma)) < 1e-6
    # a little away from it both modes are there, and they are distinct
    apart = mech.fk_all(mech.ik(rotation_z(sigma + 1e-3)))
    assert len(apart) == 2 and angle_between(apart[0].R, apart[1].R) > 1e-4


def test_fk_all_sorts_modes_by_angle_from_home() -> None:
    mech = pm_pin.Mechanism()
    rng = np.random.default_rng(4)
    seen_two = 0
    for v in rng.uniform(-0.4, 0.4, size=(12, 3)):
        s, ok = mech.ik(exp_so3(v), on_unreachable="mask")
        if not ok:
            continue
        angles = [float(angle_between(np.eye(3), m.R)) for m in mech.fk_all(s)]
        assert angles == sorted(angles)
        seen_two += len(angles) > 1
    assert seen_two >= 3


@pytest.mark.parametrize("backend", ["auto", "python"])
def test_newton_steps_longer_than_a_radian_are_cut_to_one(backend: str) -> None:
    # One Newton step by hand (scipy's matrix exponential) from a guess where the full
    # step would turn the platform by more than 1 rad: the solver takes 1 rad along it.
    mech = pm_pin.Mechanism(backend=backend)
    g = mech.geometry
    L = g.rod_length
    s = mech.ik(rotation_xyz(0.1, -0.05, 0.08))
    G = exp_so3([0.0, 0.0, 1.3]) @ rotation_xyz(0.1, -0.05, 0.08)
    C = g.slider_points(s)

    def f_and_K(R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        A = g.platform_points(R)
        f = (np.sum((A - C) ** 2, axis=1) - L**2) / (2 * L)
        K = np.cross(C - g.center, A - g.center)  # d f_i / d(rotation) = (w_i x r_i) / L
        return f, K / L

    f0, K0 = f_and_K(G)
    d = np.linalg.solve(K0, -f0)
    assert np.linalg.norm(d) > 1.0
    R1 = expm(_skew(d / np.linalg.norm(d))) @ G
    f1, _ = f_and_K(R1)
    with pytest.raises(ConvergenceError) as info:  # plain Newton (this guess is off a rail)
        mech.fk(s, guess=G, max_iter=1, keep_mode=False)
    assert info.value.residual == pytest.approx(np.max(np.abs(f1)) * 1e3, rel=1e-9)


def test_fk_trajectory_falls_back_to_the_mode_nearest_the_guess() -> None:
    # From this guess (2.08 rad from the pose, 1.94 rad from the other mode, on its side of
    # det K) Newton does not converge; every mode is computed and the nearest is taken.
    mech = pm_pin.Mechanism()
    R = rotation_xyz(0.1, -0.05, 0.08)
    s = mech.ik(R)
    G = exp_so3([-1.796664, -0.820357, -0.661975]) @ R
    with pytest.raises(ConvergenceError):
        mech.fk(s, guess=G, keep_mode=False, max_condition=None)
    modes = mech.fk_all(s)
    dists = [float(angle_between(G, m.R)) for m in modes]
    assert len(modes) == 2 and dists[1] < dists[0] < 3.0
    out = mech.fk_trajectory(s[None], guess=G, max_step_rad=3.0)
    assert angle_between(out[0], modes[1].R) < 1e-12
    assert np.allclose(mech.ik(out[0], branch=list(modes[1].branch)), s, atol=1e-12)


# ------------------------------------------------------- batch IK: compiled and numpy
def _batch_ik_cases(rng: np.random.Generator) -> list[tuple[pm_pin.Mechanism, np.ndarray]]:
    """Geometries (the paper's, ones with rods too short or sliders before their rail,
    one with anchors off the platform plane) and random poses over and past the
    workspace, a few at the exact rotation tolerance."""
    offset = np.array([[0.002, -0.001, 0.003], [-0.002, 0.001, -0.002], [0.001, 0.002, 0.004]])
    geometries = [
        pm_pin.MechanismParams(),
        pm_pin.MechanismParams(L=0.26, h2=0.15),
        pm_pin.MechanismParams(L=0.22, h2=0.2),
        pm_pin.MechanismParams(a_offset=offset, rod_length_offset=(1e-3, -1e-3, 5e-4)),
    ]
    cases = []
    for p in geometries:
        R = exp_so3(rng.normal(size=(20_011, 3)) * rng.choice([0.1, 0.4, 1.0], size=(20_011, 1)))
        R[::97] *= 1.0 + 4e-10  # rotations to ROTATION_TOL that the pre-check cannot vouch for
        cases.append((pm_pin.Mechanism(p), R))
    return cases


def _backends() -> list[str]:
    from pm_pin.core import psus as cpsus

    return ["c", "python"] if cpsus.available() else ["python"]


def test_compiled_and_numpy_batch_ik_agree(rng: np.random.Generator) -> None:
    if "c" not in _backends():
        pytest.skip("no compiled core: only the numpy batch IK runs")
    for mech, R in _batch_ik_cases(rng):
        kc = pm_pin.Mechanism(mech.params, backend="c").kinematics
        kn = pm_pin.Mechanism(mech.params, backend="python").kinematics
        assert (kc.backend, kn.backend) == ("c", "python")
        for branch in (None, 1, [1, -1, -1]):
            s_c, ok_c = kc.ik(R, branch, on_unreachable="mask")
            s_n, ok_n = kn.ik(R, branch, on_unreachable="mask")
            if branch is None:
                assert 0 < ok_c.sum() < len(R)  # both valid and invalid poses
            assert np.array_equal(ok_c, ok_n)
            assert np.all(np.isnan(s_c[~ok_c])) and np.all(np.isnan(s_n[~ok_n]))
            np.testing.assert_allclose(s_c[ok_c], s_n[ok_c], atol=1e-12, rtol=0)
            # ik_status (and so the errors) classify as both do
            res = kc.ik_status(R, branch)
            assert np.array_equal(res.valid, ok_c)
            # without the check, from a strided view, and the valid poses alone
            s_v, ok_v = kc.ik(R[::3], branch, on_unreachable="mask", check=False)
            assert np.array_equal(ok_v, ok_c[::3])
            assert np.array_equal(s_v, s_c[::3], equal_nan=True)
            good = R[ok_c]
            assert np.array_equal(kc.ik(good, branch), s_c[ok_c])


@pytest.mark.parametrize("backend", ["c", "python"])
def test_batch_ik_meets_the_rods_definition_solved_by_bisection(
    backend: str, rng: np.random.Generator
) -> None:
    """An oracle that shares nothing with eq. 6: per leg, bisection on the rail for the
    travel where |C_i(s) - A_i| = L_i (f(s) = |B_i + s u_i - A_i| - L_i changes sign
    between the foot of the perpendicular and each rail end); the batch IK's travel is
    that root on its branch's side, to 1e-12 m."""
    if backend not in _backends():
        pytest.skip("no compiled core")
    mech = pm_pin.Mechanism(backend=backend)
    g = mech.geometry
    R = exp_so3(rng.normal(size=(400, 3)) * 0.25)
    s, ok = mech.ik(R, on_unreachable="mask")
    assert ok.sum() > 300
    A = g.platform_points(R[ok])  # (n, 3 legs, 3)
    for i in range(3):

        def f(x: np.ndarray, i: int = i) -> np.ndarray:
            C = g.B[i] + x[:, None] * g.rail_unit[i]
            return np.linalg.norm(C - A[:, i], axis=1) - g.rod_lengths[i]

        foot = np.einsum("nj,j->n", A[:, i] - g.B[i], g.rail_unit[i])  # f is least here
        lo, hi = np.full(len(foot), -1.0), foot.copy()  # the branch -1 root: below the foot
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            below = f(mid) > 0.0
            lo, hi = np.where(below, mid, lo), np.where(below, hi, mid)
        np.testing.assert_allclose(s[ok][:, i], 0.5 * (lo + hi), atol=1e-12, rtol=0)


def _outcome(
    k: pm_pin.psus.closed_form.ClosedFormKinematics, X: np.ndarray, check: bool, mask: bool
) -> object:
    """The batch IK's result, or the type, message and pose of its error."""
    try:
        out = k.ik(X, on_unreachable="mask" if mask else "raise", check=check)
        return out if mask else (out, None)
    except (InvalidArgument, UnreachablePose) as exc:
        return type(exc), str(exc), getattr(exc, "index", None)


@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")  # the "huge" batch
def test_compiled_and_numpy_batch_ik_refuse_alike(rng: np.random.Generator) -> None:
    if "c" not in _backends():
        pytest.skip("no compiled core: only the numpy batch IK runs")
    kc = pm_pin.Mechanism(backend="c").kinematics
    kn = pm_pin.Mechanism(backend="python").kinematics
    R = exp_so3(rng.normal(size=(50_000, 3)) * 0.05)
    far = rotation_x(0.8)  # leg 3 cannot reach
    batches = {}
    for name, pose, where in [
        ("unreachable", far, 33_333),
        ("not a rotation", 2.0 * np.eye(3), 40_000),
        ("reflection", np.diag([1.0, 1.0, -1.0]), 17),
        ("nan", np.full((3, 3), np.nan), 49_999),
        ("inf", np.diag([1.0, np.inf, 1.0]), 5),
        ("huge", np.diag([1e300, -1e300, 1e300]), 20_000),  # finite, but t t overflows
    ]:
        X = R.copy()
        X[where] = pose
        batches[name] = X
    X = R.copy()
    X[100], X[30_000] = far, np.eye(3) * (1 + 1e-6)  # a bad rotation after an unreachable pose
    batches["unreachable then not a rotation"] = X
    for name, X in batches.items():
        for check in (True, False):
            for mask in (True, False):
                c = _outcome(kc, X, check, mask)
                n = _outcome(kn, X, check, mask)
                if isinstance(c, tuple) and isinstance(c[0], type):
                    assert c == n, (name, check, mask)
                else:
                    (s_c, ok_c), (s_n, ok_n) = c, n  # type: ignore[misc]
                    assert np.array_equal(np.isnan(s_c), np.isnan(s_n)), (name, check, mask)
                    np.testing.assert_allclose(s_c, s_n, atol=1e-12, rtol=0)
                    assert ok_c is None or np.array_equal(ok_c, ok_n), (name, check, mask)
    for k in (kc, kn):
        with pytest.raises(UnreachablePose) as info:
            k.ik(batches["unreachable"].reshape(500, 100, 3, 3))
        assert info.value.index == (333, 33) and info.value.leg == 3
        with pytest.raises(InvalidArgument, match=r"not a rotation matrix \(pose \(40000,\)\)"):
            k.ik(batches["not a rotation"], on_unreachable="mask")
        with pytest.raises(InvalidArgument, match="NaN"):
            k.ik(batches["nan"], check=False, on_unreachable="mask")


@pytest.mark.parametrize("backend", ["c", "python"])
def test_a_servo_loop_is_stopped_where_kappa_ii_passes_max_condition(backend: str) -> None:
    """Chained single-pose calls towards the type II surface (torsion at zero tilt): each
    pose is returned while kappa_II <= 100, the first past it is refused as near_type2."""
    if backend not in _backends():
        pytest.skip("no compiled core")
    mech = pm_pin.Mechanism(backend=backend)
    ang = np.radians(np.linspace(-5.0, -13.4, 400))
    R = rotation_z(ang)
    s = mech.ik(R)
    kappa = mech.singularity_report(R).type2_condition
    first_over = int(np.argmax(kappa > 100.0))
    assert 0 < first_over < len(ang) - 1
    prev = R[0]
    for k in range(1, first_over):
        prev = mech.fk(s[k], prev)
        assert float(angle_between(prev, R[k])) < 1e-10
    with pytest.raises(pm_pin.AssemblyModeChange) as info:
        mech.fk(s[first_over], prev)
    assert info.value.reason == "near_type2"


# ------------------------------------------- FK from a guess: continuation, checked
def _continuation_cases(n: int, seed: int, backend: str = "auto"):  # type: ignore[no-untyped-def]
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import continuation_reference as ref

    if backend not in (*_backends(), "auto"):
        pytest.skip("no compiled core")
    mech = pm_pin.Mechanism(backend=backend)
    R, s, G = ref.random_cases(mech, n, seed)
    return mech, ref, R, s, G


@pytest.mark.parametrize("backend", ["c", "python"])
def test_fk_from_a_guess_is_the_continuation_from_its_own_travels(backend: str) -> None:
    """2000 guesses 0.1..20 deg off random reachable poses: every pose fk returns is the
    end of the independent reference track (a dense fixed-step homotopy, Newton on the
    travels) from the guess's own travels, and only where that track is clear (the guess
    reachable, kappa_II <= 100, det K's sign and the branches kept all along); at most
    2 % of the clear tracks refused. benchmarks/fk_continuation.py runs 10^5."""
    mech, ref, _R, s, G = _continuation_cases(2000 if backend == "c" else 400, 7, backend)
    tr = ref.track(mech, G, s, steps=160)
    wrong = unclear_returned = refused_clear = 0
    for k in range(len(s)):
        try:
            Rk = mech.fk(s[k], G[k])
        except (pm_pin.AssemblyModeChange, ConvergenceError, NotAssemblable):
            refused_clear += bool(tr.clear[k])
            continue
        if not tr.clear[k]:
            unclear_returned += 1
        elif float(angle_between(Rk, tr.R[k])) > 1e-8:
            wrong += 1
    assert (wrong, unclear_returned) == (0, 0)
    assert refused_clear <= 0.02 * int(tr.clear.sum())
    assert int(tr.clear.sum()) > 0.75 * len(s)  # the test is about clear tracks mostly


#: (seed, index) of random_cases(mech, 500, seed) where plain Newton from the guess
#: (the FK before continuation) returned a pose whose det K has the other sign than the
#: guess's own configuration: found by a seeded search over seeds 0..5
_FLIPPED_BY_PLAIN_NEWTON = [(0, 287), (1, 402), (2, 14), (5, 233)]


@pytest.mark.parametrize(("seed", "k"), _FLIPPED_BY_PLAIN_NEWTON)
def test_fk_never_returns_the_other_side_of_det_k_from_the_guess(seed: int, k: int) -> None:
    mech, ref, _R, s, G = _continuation_cases(500, seed)
    s0, _b, reachable = ref.guess_travels(mech, G[k : k + 1], s[k : k + 1])
    assert reachable[0]
    own = int(mech.singularity_report(G[k], s0[0]).det_sign)
    # plain Newton (no mode kept) does land on the other side from this guess
    other = mech.fk(s[k], G[k], keep_mode=False, max_condition=None)
    assert int(mech.singularity_report(other, s[k]).det_sign) == -own
    tr = ref.track(mech, G[k : k + 1], s[k : k + 1])
    try:
        Rk = mech.fk(s[k], G[k])
    except pm_pin.AssemblyModeChange:
        assert not tr.clear[0]  # refused: the track meets the singularity
        return
    assert int(mech.singularity_report(Rk, s[k]).det_sign) == own
    assert tr.clear[0] and float(angle_between(Rk, tr.R[0])) < 1e-8


# ---------------------------------------------------------------- the numpy reference, by hand
# Mechanism(backend="auto") runs the compiled core; these hold the numpy reference
# kinematics (the no-compiler path) to hand geometry too, each on both backends.
BACKENDS = ["auto", "python"]


def _travels_by_hand(mech: pm_pin.Mechanism, R: np.ndarray) -> np.ndarray:
    """Slider travels [m] that close the rods at pose R: on each rail line C = B + s u
    (u = (D - B) / |D - B|), the point at rod length L from A = O1 + R a, i.e. the root
    of s^2 + 2 s u.(B - A) + |B - A|^2 - L^2 = 0 that lies on the rail."""
    g = mech.geometry
    s = np.empty(3)
    for i in range(3):
        u = (g.D[i] - g.B[i]) / np.linalg.norm(g.D[i] - g.B[i])
        e = g.B[i] - (g.center + R @ g.a[i])
        b = float(u @ e)
        root = math.sqrt(b * b - float(e @ e) + float(g.rod_lengths[i]) ** 2)
        on_rail = [x for x in (-b - root, -b + root) if 0.0 <= x <= np.linalg.norm(g.D[i] - g.B[i])]
        assert len(on_rail) == 1  # the paper's geometry: the other root is past the rail end
        s[i] = on_rail[0]
    return s


def _kappa_by_finite_differences(mech: pm_pin.Mechanism, R: np.ndarray, s: np.ndarray) -> float:
    """cond_2 of d(rod-length residual)/d(rotation vector) at pose R, travels s, by
    central differences of (|A_i - C_i|^2 - L_i^2) / (2 L_i) under R <- exp([d]x) R."""
    g = mech.geometry
    C = g.B + s[:, None] * (g.D - g.B) / np.linalg.norm(g.D - g.B, axis=1)[:, None]

    def f(d: np.ndarray) -> np.ndarray:
        A = g.center + (expm(_hat(d)) @ R @ g.a.T).T
        return (np.sum((A - C) ** 2, axis=1) - g.rod_lengths**2) / (2.0 * g.rod_lengths)

    h = 1e-6
    J = np.column_stack([(f(h * e) - f(-h * e)) / (2.0 * h) for e in np.eye(3)])
    return float(np.linalg.cond(J))


def _hat(d: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -d[2], d[1]], [d[2], 0.0, -d[0]], [-d[1], d[0], 0.0]])


@pytest.mark.parametrize("backend", BACKENDS)
def test_fk_finds_the_pose_whose_travels_were_closed_by_hand(backend: str) -> None:
    # The FK's circles (slider sphere of radius L around each rail point meeting the
    # anchor's circle) against the rail-line / rod-sphere intersection computed here.
    mech = pm_pin.Mechanism(backend=backend)
    R = rotation_xyz(0.1, -0.05, 0.08)
    s = _travels_by_hand(mech, R)
    modes = mech.fk_all(s)
    assert min(float(angle_between(m.R, R)) for m in modes) < 1e-9
    assert float(angle_between(mech.fk(s, rotation_xyz(0.12, -0.03, 0.05)), R)) < 1e-9
    assert float(angle_between(mech.fk(s, keep_mode=False), R)) < 1e-9


def _near_type2(mech: pm_pin.Mechanism) -> tuple[np.ndarray, np.ndarray, float]:
    # A torsion of -13.4 deg, 0.4 deg from the paper's type II torsion: kappa_II ~ 190
    R = rotation_z(math.radians(-13.4))
    s = _travels_by_hand(mech, R)
    return R, s, _kappa_by_finite_differences(mech, R, s)


@pytest.mark.parametrize("backend", BACKENDS)
def test_plain_newton_refuses_a_pose_near_type2_with_its_kappa(backend: str) -> None:
    # keep_mode=False: Newton from a guess at the pose itself converges at once; the pose's
    # kappa_II (finite differences here) is over the default limit of 100, so it is refused,
    # and the refusal names that kappa. Just above its kappa the same call returns the pose.
    mech = pm_pin.Mechanism(backend=backend)
    R, s, kappa = _near_type2(mech)
    assert 150.0 < kappa < 250.0
    with pytest.raises(pm_pin.AssemblyModeChange) as info:
        mech.fk(s, R, keep_mode=False)
    assert info.value.reason == "near_type2"
    assert f"kappa_II = {kappa:.3g} > max_condition = 100" in str(info.value)
    assert float(angle_between(mech.fk(s, R, keep_mode=False, max_condition=None), R)) < 1e-9


@pytest.mark.parametrize("backend", BACKENDS)
def test_plain_newton_kappa_limit_is_exact_at_the_boundary(backend: str) -> None:
    # kappa_II a part in 1e7 over max_condition: refused; a part in 1e7 under: accepted
    # (the Frobenius pre-test |K|_F^3 / |det K| >= kappa must not let the first through).
    mech = pm_pin.Mechanism(backend=backend)
    R, s, kappa = _near_type2(mech)
    with pytest.raises(pm_pin.AssemblyModeChange, match="kappa_II = "):
        mech.fk(s, R, keep_mode=False, max_condition=kappa * (1.0 - 1e-7))
    got = mech.fk(s, R, keep_mode=False, max_condition=kappa * (1.0 + 1e-7))
    assert float(angle_between(got, R)) < 1e-9


@pytest.mark.parametrize("backend", BACKENDS)
def test_plain_newton_batch_refuses_the_pose_near_type2_by_index(backend: str) -> None:
    # The batch FK without continuation: pose 1 of three is near type II; the refusal names
    # it and its kappa; a limit just above that kappa lets all three through.
    mech = pm_pin.Mechanism(backend=backend)
    R1, _s1, kappa = _near_type2(mech)
    R0, R2 = rotation_xyz(0.1, -0.05, 0.08), np.eye(3)
    R = np.stack([R0, R1, R2])
    s = np.stack([_travels_by_hand(mech, Ri) for Ri in R])
    with pytest.raises(pm_pin.AssemblyModeChange) as info:
        mech.fk(s, R, keep_mode=False, max_condition=kappa * (1.0 - 1e-7))
    assert info.value.reason == "near_type2"
    assert "pose (1,)" in str(info.value) and f"kappa_II = {kappa:.3g}" in str(info.value)
    got = mech.fk(s, R, keep_mode=False, max_condition=kappa * (1.0 + 1e-7))
    assert max(float(angle_between(got[i], R[i])) for i in range(3)) < 1e-9
