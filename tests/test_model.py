"""The Pinocchio closed-chain model: loader checks, solvers, and agreement with the closed form.

The Pinocchio solvers never see the closed form: they start from home or from
a neighbouring sample's Pinocchio solution, so each comparison is between two
independent computations.
"""

from __future__ import annotations

import io
import re
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yaml
import yourdfpy
from hypothesis import assume, given
from hypothesis import strategies as st

from pm_pin import (
    ConvergenceError,
    DescriptionError,
    MechanismParams,
    NotAssemblable,
    UnreachablePose,
    rotation_xyz,
    tilt_torsion,
)
from pm_pin.chain.tree import check_depth_first, check_urdf_tree
from pm_pin.psus.description import closure_yaml, urdf_string
from pm_pin.psus.model import PsusModel
from pm_pin.rotations import angle_between, exp_so3

COMMITTED = Path(__file__).resolve().parents[1] / "description"
PARAMS = MechanismParams()
URDF = urdf_string(PARAMS)
YAML = closure_yaml(PARAMS)

#: Keep samples away from singularities (closed-form condition numbers).
MAX_KAPPA_II = 30.0
MAX_KAPPA_I = 5.0


@pytest.fixture(scope="module")
def cm(mech) -> PsusModel:
    return mech.pinocchio()


def _well_conditioned(mech, R: np.ndarray) -> np.ndarray:
    """Mask of poses (..., 3, 3) that are reachable and away from singularities."""
    status = mech.ik_status(R)
    ok = status.valid
    if not np.any(ok):
        return ok
    rep = mech.singularity_report(R[ok], status.s[ok])
    good = (rep.type2_condition < MAX_KAPPA_II) & (
        np.max(rep.type1_condition, axis=-1) < MAX_KAPPA_I
    )
    out = np.zeros(ok.shape, dtype=bool)
    out[ok] = good
    return out


def _grid(mech) -> np.ndarray:
    """A tilt-and-torsion grid of the reachable, well-conditioned workspace, (N, 3, 3)."""
    phi = np.radians(np.arange(0.0, 360.0, 30.0))
    theta = np.radians(np.arange(4.0, 41.0, 6.0))
    sigma = np.radians(np.arange(-30.0, 31.0, 10.0))
    P, T, S = np.meshgrid(phi, theta, sigma, indexing="ij")
    R = tilt_torsion(P, T, S).reshape(-1, 3, 3)
    return R[_well_conditioned(mech, R)]


# ------------------------------------------------------------------ loading
def test_model_structure(cm: PsusModel) -> None:
    assert (cm.nq, cm.nv, cm.n_constraints) == (12, 12, 9)
    names = cm.joint_names()
    assert [names[k] for k in cm.idx_actuated] == [f"slider{i}_joint" for i in (1, 2, 3)]
    assert [names[k] for k in cm.idx_platform] == ["platform_rx", "platform_ry", "platform_rz"]
    assert [names[k] for k in cm.idx_ujoint] == [f"u{i}_{j}" for i in (1, 2, 3) for j in (1, 2)]
    assert cm.visual_model.ngeoms == cm.collision_model.ngeoms == 26
    assert len(cm.constraint_models) == 3
    assert all(c.type == pin.ContactType.CONTACT_3D for c in cm.constraint_models)
    # joint zero at the home travel; in travels the rails run 0 .. |B_iD_i|
    assert np.allclose(cm.q_home, 0.0)
    assert np.allclose(cm.lower[cm.idx_actuated], -cm.travel_offset)
    lo, hi = cm.rail_limits()
    assert np.allclose(lo, 0.0) and np.allclose(hi, PARAMS.geometry.rail_length)


def test_home_closes_and_is_identity(cm: PsusModel) -> None:
    assert np.linalg.norm(cm.residual(cm.q_home)) < 1e-12
    R, s = cm.pose(cm.q_home)
    assert np.allclose(R, np.eye(3), atol=1e-15)
    assert np.allclose(s, 0.1064625, atol=1e-7)


def test_from_files_equals_from_params(cm: PsusModel) -> None:
    other = PsusModel.from_files(COMMITTED / "pm_pin.urdf", COMMITTED / "pm_pin.yaml")
    assert np.array_equal(other.q_home, cm.q_home)
    assert other.joint_names() == cm.joint_names()
    q = cm.q_home + 0.01
    assert np.array_equal(other.residual(q), cm.residual(q))


def test_mechanism_pinocchio_is_cached(mech) -> None:
    assert mech.pinocchio() is mech.pinocchio()
    assert isinstance(mech.pinocchio(), PsusModel)


def test_missing_file_raises(tmp_path: Path) -> None:
    with pytest.raises(DescriptionError, match="cannot read"):
        PsusModel.from_files(tmp_path / "nope.urdf", COMMITTED / "pm_pin.yaml")


# ------------------------------------------------------- bad descriptions
def _two_parents() -> str:
    extra = (
        '  <joint name="loop_back" type="fixed">\n'
        '    <parent link="rod1_ball"/>\n    <child link="slider1_socket"/>\n'
        "  </joint>\n</robot>"
    )
    return URDF.replace("</robot>", extra)


def test_link_with_two_parents_is_refused() -> None:
    with pytest.raises(DescriptionError, match=r"slider1_socket.*two parents") as info:
        PsusModel.from_strings(_two_parents(), YAML)
    assert "loop_back" in info.value.what


@pytest.mark.parametrize(
    ("urdf", "match"),
    [
        (URDF.replace('<child link="rod1"/>', '<child link="rod9"/>'), "child link 'rod9' does"),
        (URDF.replace('<parent link="rail2"/>', '<parent link="rail7"/>'), "parent link 'rail7'"),
        (URDF.replace('type="prismatic"', 'type="spherical"', 1), "'spherical' not supported"),
        (URDF.replace("</robot>", '<link name="stray"/></robot>'), "expected one root link"),
        (URDF.replace("</robot>", "</robo>"), "not well-formed"),
        (URDF.replace('<link name="rod2">', '<link name="rod1">'), "link name used twice"),
    ],
)
def test_malformed_urdf_is_refused(urdf: str, match: str) -> None:
    with pytest.raises(DescriptionError, match=match):
        PsusModel.from_strings(urdf, YAML)


def test_tree_check_accepts_the_generated_urdf() -> None:
    tree = check_urdf_tree(URDF)
    assert tree.root == "base_link"
    assert len(tree.links) == 24 and len(tree.joints) == 23


def test_missing_closure_frame_is_refused() -> None:
    bad = YAML.replace("['rod2_ball', 'slider2_socket']", "['rod2_ball', 'slider2_nut']")
    with pytest.raises(DescriptionError, match="slider2_nut") as info:
        PsusModel.from_strings(URDF, bad)
    assert "no such frame" in info.value.what


def test_home_that_does_not_close_is_refused() -> None:
    s = yaml.safe_load(YAML)["pm_pin"]["home"]["slider3_joint"]
    bad = re.sub(r"(?m)^    slider3_joint: .*$", f"    slider3_joint: {s + 0.001:.12f}", YAML)
    assert yaml.safe_load(bad)["pm_pin"]["home"]["slider3_joint"] == pytest.approx(s + 0.001)
    with pytest.raises(DescriptionError, match=r"rod3_ball.*not satisfied at the home") as info:
        PsusModel.from_strings(URDF, bad)
    assert "m apart" in info.value.what


def test_home_a_micron_off_is_refused_too() -> None:
    # the closures must hold at home to 1e-9 m: a micron off is as wrong as a millimetre
    s = yaml.safe_load(YAML)["pm_pin"]["home"]["slider3_joint"]
    bad = re.sub(r"(?m)^    slider3_joint: .*$", f"    slider3_joint: {s + 1e-6:.12f}", YAML)
    home = yaml.safe_load(bad)["pm_pin"]["home"]
    assert home["slider3_joint"] == pytest.approx(s + 1e-6, abs=1e-12)
    with pytest.raises(DescriptionError, match=r"rod3_ball.*not satisfied at the home"):
        PsusModel.from_strings(URDF, bad)


def test_moved_joint_origin_is_refused() -> None:
    """A rail moved by 1 mm in the URDF no longer closes at the YAML's home."""
    root_line = '<joint name="rail1_fixed" type="fixed">'
    head, tail = URDF.split(root_line)
    origin_start = tail.index('<origin xyz="') + len('<origin xyz="')
    x_end = tail.index(" ", origin_start)
    x = float(tail[origin_start:x_end])
    bad = head + root_line + tail[:origin_start] + f"{x + 0.001:.12f}" + tail[x_end:]
    with pytest.raises(DescriptionError, match="rod1_ball"):
        PsusModel.from_strings(bad, YAML)


@pytest.mark.parametrize(
    ("yaml_text", "match"),
    [
        (YAML.replace("name_mot: ['slider1_joint',", "name_mot: ['slider9',"), "slider9"),
        (YAML.replace("name_mot: ['slider1_joint',", "name_mot: ['u1_1',"), "expected JointModelP"),
        (YAML.replace("travel_at_zero: [", "travel_at_zero: [.nan, "), "travel_at_zero"),
        (YAML.replace("travel_at_zero: [", "travel_at_zero: [0.1, "), r"must list 3 numbers \[m\]"),
        (YAML.replace("type: ['3d', '3d', '3d']", "type: ['3d', '6d', '3d']"), "'6d' not supp"),
        (YAML.replace("type: ['3d', '3d', '3d']", "type: ['3d', '3d']"), "2 types for 3"),
        ("\n".join(ln for ln in YAML.splitlines() if not ln.startswith("name_mot")), "name_mot"),
        (
            YAML.replace("platform_joints: ['platform_rx'", "platform_joints: ['platform_ry'"),
            "JointModelRY, expected JointModelRX",
        ),
        ("closed_loop: [oops", "not valid YAML"),
        (
            YAML.replace(", ['rod3_ball', 'slider3_socket']]", "]").replace(
                "'3d', '3d', '3d'", "'3d', '3d'"
            ),
            "2 closures for 3 actuated",
        ),
    ],
)
def test_bad_closure_yaml_is_refused(yaml_text: str, match: str) -> None:
    with pytest.raises(DescriptionError, match=match):
        PsusModel.from_strings(URDF, yaml_text)


def _manual_model(parents: list[int]) -> pin.Model:
    model = pin.Model()
    for k, p in enumerate(parents):
        jid = model.addJoint(p, pin.JointModelRZ(), pin.SE3.Identity(), f"j{k + 1}")
        model.appendBodyToJoint(jid, pin.Inertia.FromSphere(1.0, 0.1), pin.SE3.Identity())
    return model


def test_depth_first_order_is_checked() -> None:
    check_depth_first(_manual_model([0, 1, 0, 3]))  # two branches, each contiguous: fine
    check_depth_first(pin.buildModelFromXML(URDF))
    interleaved = _manual_model([0, 0, 1, 2])  # j3 hangs on j1 after j2 started a new branch
    with pytest.raises(DescriptionError, match=r"'j3'.*not depth-first"):
        check_depth_first(interleaved)


# ------------------------------------------------------------- closures
def test_jacobian_matches_finite_differences(cm: PsusModel, rng) -> None:
    q = cm.q_home + rng.normal(scale=0.05, size=cm.nq)
    _, G = cm.residual_and_jacobian(q)
    h = 1e-6
    G_fd = np.empty_like(G)
    for k in range(cm.nv):
        dq = np.zeros(cm.nv)
        dq[k] = h
        G_fd[:, k] = (cm.residual(q + dq) - cm.residual(q - dq)) / (2 * h)
    assert np.allclose(G, G_fd, atol=1e-9)


def test_legacy_constraint_jacobian_is_local_frame_version(cm: PsusModel, rng) -> None:
    """Legacy RigidConstraintModel rows = R_ball^T G (the 4.x models take the other sign)."""
    q = cm.ik(rotation_xyz(0.1, -0.05, 0.2))
    G = cm.constraint_jacobian(q)
    G_legacy = cm.legacy_constraint_jacobian(q)
    pin.framesForwardKinematics(cm.model, cm.data, q)
    for k, (fa, _) in enumerate(cm.closure_frames):
        Ra = cm.data.oMf[fa].rotation
        assert np.allclose(G_legacy[3 * k : 3 * k + 3], Ra.T @ G[3 * k : 3 * k + 3], atol=1e-12)


def test_projection_lands_on_the_manifold(cm: PsusModel, rng) -> None:
    q0 = cm.ik(rotation_xyz(0.05, 0.1, -0.1))
    q = q0 + rng.normal(scale=0.01, size=cm.nq)
    p = cm.project(q)
    assert np.linalg.norm(cm.residual(p)) <= 1e-12
    assert np.linalg.norm(p - q) < 0.05
    only_u = cm.project(
        q0 + np.where(np.isin(np.arange(12), cm.idx_ujoint), 0.01, 0.0), free=cm.idx_ujoint
    )
    assert np.allclose(only_u, q0, atol=1e-9)


def test_solver_failure_reports_the_residual(cm: PsusModel) -> None:
    """Sliders at the rail starts: no rod reaches its platform anchor."""
    with pytest.raises(ConvergenceError) as info:
        cm.fk_travels(np.zeros(3))
    assert info.value.residual > 0.01
    assert "closed-loop FK" in str(info.value)


# -------------------------------------------------- closed form vs Pinocchio
def test_ik_matches_closed_form_on_a_grid(mech, cm: PsusModel) -> None:
    R = _grid(mech)
    assert len(R) > 200
    s_cf = mech.ik(R)
    q = cm.q_home
    worst = 0.0
    for Rn, sn in zip(R, s_cf, strict=True):
        q = cm.ik(Rn, q)  # warm start from the neighbouring grid sample
        worst = max(worst, float(np.max(np.abs(cm.travels(q) - sn))))
        assert angle_between(cm.platform_rotation(q), Rn) < 1e-12
    assert worst < 1e-9


def test_ik_from_home_matches_closed_form_on_a_grid(mech, cm: PsusModel) -> None:
    R = _grid(mech)[::7]
    for Rn, sn in zip(R, mech.ik(R), strict=True):
        q = cm.ik(Rn)
        assert np.max(np.abs(cm.travels(q) - sn)) < 1e-9
        assert np.linalg.norm(cm.residual(q)) < 1e-12


@given(
    phi=st.floats(0.0, 2 * np.pi),
    theta=st.floats(0.0, np.radians(45.0)),
    sigma=st.floats(np.radians(-40.0), np.radians(40.0)),
)
def test_ik_matches_closed_form_property(mech, cm, phi: float, theta: float, sigma: float) -> None:
    R = tilt_torsion(phi, theta, sigma)
    assume(_well_conditioned(mech, R[None])[0])
    q = cm.ik(R)
    assert np.max(np.abs(cm.travels(q) - mech.ik(R))) < 1e-9


def test_fk_matches_closed_form(mech, cm: PsusModel, rng) -> None:
    """FK from a neighbouring pose: Pinocchio, closed-form Newton and the true pose agree."""
    R = _grid(mech)[::3]
    worst = 0.0
    for Rn in R:
        s = mech.ik(Rn)
        R_near = exp_so3(rng.normal(size=3) * np.radians(1.0)) @ Rn
        if not _well_conditioned(mech, R_near[None])[0]:
            continue
        guess = cm.ik(R_near)  # Pinocchio's own solution at the neighbouring pose
        q = cm.fk_travels(s, guess)
        R_pin = cm.platform_rotation(q)
        R_cf = mech.fk(s, guess=R_near)
        worst = max(worst, float(angle_between(R_pin, R_cf)))
        assert angle_between(R_pin, Rn) < 1e-9
        assert np.array_equal(cm.travels(q), s)
    assert worst < 1e-9


def test_fk_is_one_of_the_closed_form_assembly_modes(mech, cm: PsusModel) -> None:
    R = _grid(mech)[::25]
    for Rn in R:
        s = mech.ik(Rn)
        q = cm.fk_travels(s, cm.ik(Rn))
        R_pin = cm.platform_rotation(q)
        gaps = [float(angle_between(R_pin, m.R)) for m in mech.fk_all(s)]
        assert min(gaps) < 1e-9


def test_fk_along_a_trajectory(mech, cm: PsusModel) -> None:
    t = np.linspace(0.0, 1.0, 200)
    amp = np.radians(10.0)
    R = rotation_xyz(amp * np.sin(2 * np.pi * t), amp * np.sin(4 * np.pi * t), amp * t)
    Q = cm.fk_trajectory(mech.ik(R))
    for Rn, qn in zip(R, Q, strict=True):
        assert angle_between(cm.platform_rotation(qn), Rn) < 1e-9


def test_actuation_jacobian_matches_closed_form(mech, cm: PsusModel) -> None:
    R = _grid(mech)[::4]
    q = cm.q_home
    for Rn in R:
        q = cm.ik(Rn, q)
        J_pin = cm.actuation_jacobian(q)
        J_cf = mech.jacobian(Rn)
        assert np.allclose(J_pin, J_cf, rtol=0, atol=1e-9 * np.max(np.abs(J_cf)))


def test_velocity_map_matches_finite_differences_and_jacobian(mech, cm) -> None:
    R = rotation_xyz(0.1, 0.15, -0.2)
    q = cm.ik(R)
    s = cm.travels(q)
    V = cm.velocity_map(q)
    h = 1e-6
    for k in range(3):
        ds = np.zeros(3)
        ds[k] = h
        dq = (cm.fk_travels(s + ds, q) - cm.fk_travels(s - ds, q)) / (2 * h)
        assert np.allclose(V[:, k], dq, atol=1e-6)
    omega_per_ds = cm.platform_angular_jacobian(q) @ V[cm.idx_platform]
    assert np.allclose(omega_per_ds @ mech.jacobian(R), np.eye(3), atol=1e-9)


def test_leg_branch_labels(cm: PsusModel) -> None:
    assert cm.leg_branches(cm.q_home) == (-1, -1, -1)  # the paper's eq. (6) on every leg
    # a short rod with both IK roots on the rail: leg 1 works on the far root
    p = MechanismParams.from_mm(d=250, r=180, L=122, h1=250, h2=21, R=145, ik_branch=(1, -1, -1))
    other = PsusModel.from_params(p)
    assert other.leg_branches(other.q_home) == (1, -1, -1)


@pytest.mark.parametrize("path", ["kernel view", "frames"])
@pytest.mark.parametrize("geometry", ["paper", "both_roots"])
def test_leg_branch_labels_follow_the_sign_of_l_dot_u(geometry: str, path: str) -> None:
    # leg_branches(q) = -1 where l_i . u_i > 0, l_i = A_i - C_i (eq. 6), for any q: here
    # from the closed form's geometry, A_i = O1 + R a_i and C_i = B_i + s_i u_i, at random
    # platform angles and slider travels that need not close the loops; A_i read through
    # the chain kernel's view of the placements, or (another data) from the frames
    if geometry == "paper":
        p = PARAMS
    else:  # a short rod with both IK roots on the rails
        p = MechanismParams.from_mm(
            d=250, r=180, L=122, h1=250, h2=21, R=145, ik_branch=(1, -1, -1)
        )
    model, g = PsusModel.from_params(p), p.geometry
    assert model._points is not None
    if path == "frames":
        model.data = model.model.createData()
    rng = np.random.default_rng(7)
    seen = set()
    for _ in range(200):
        angles = rng.uniform(-0.5, 0.5, 3)
        s = rng.uniform(0.0, 1.0, 3) * g.rail_length
        q = model.q_home.copy()
        q[model.idx_platform] = angles
        q[model.idx_actuated] = s - model.travel_offset
        R = rotation_xyz(*angles)
        lu = np.einsum(
            "ij,ij->i", g.center + g.a @ R.T - g.B - s[:, None] * g.rail_unit, g.rail_unit
        )
        truth = tuple(-1 if x > 0.0 else 1 for x in lu)
        assert model.leg_branches(q) == truth
        seen.update(truth)
    assert seen == ({-1} if geometry == "paper" else {-1, 1})  # the paper's: always eq. (6)


def test_fk_refuses_travels_past_the_rail_end(cm: PsusModel) -> None:
    s = cm.travels(cm.q_home)
    s[1] = float(PARAMS.geometry.rail_length[1]) + 1e-6
    with pytest.raises(NotAssemblable) as info:
        cm.fk_travels(s)
    assert (info.value.leg, info.value.reason) == (2, "slider_outside_rail")


def test_ik_outside_the_rails_raises(mech, cm: PsusModel) -> None:
    """A pose whose rods reach their rails but a slider would leave its rail."""
    phi = np.radians(np.arange(0.0, 360.0, 15.0))
    R = tilt_torsion(phi, np.radians(55.0), 0.0)
    status = mech.ik_status(R)
    off_rail = np.all(status.status != 1, axis=-1) & ~status.valid
    assert np.any(off_rail)
    k = int(np.flatnonzero(off_rail)[0])
    leg = int(np.flatnonzero(status.status[k])[0]) + 1
    with pytest.raises(UnreachablePose) as info:
        cm.ik(R[k])
    assert info.value.leg == leg
    q = cm.ik(R[k], check_limits=False)
    assert np.max(np.abs(cm.travels(q) - status.s[k])) < 1e-9


def test_configuration_round_trip(cm: PsusModel) -> None:
    q = cm.ik(rotation_xyz(-0.12, 0.08, 0.3))
    R, s = cm.pose(q)
    assert np.allclose(cm.configuration(R, s), q, atol=1e-9)
    assert np.allclose(R, rotation_xyz(*q[cm.idx_platform]), atol=1e-15)
    with pytest.raises(ConvergenceError):
        cm.configuration(R, s + 0.01)


def test_yourdfpy_agrees_with_pinocchio_off_home(cm: PsusModel) -> None:
    """The Pinocchio IK solution also closes the loops in yourdfpy's independent tree FK."""
    q = cm.ik(rotation_xyz(0.2, -0.1, 0.25))
    robot = yourdfpy.URDF.load(io.StringIO(URDF), load_meshes=False)
    names = cm.joint_names()
    robot.update_cfg(np.array([q[names.index(n)] for n in robot.actuated_joint_names]))
    for a, b in cm.spec.pairs:
        gap = robot.get_transform(a)[:3, 3] - robot.get_transform(b)[:3, 3]
        assert np.linalg.norm(gap) < 1e-9
    assert np.allclose(robot.get_transform("platform")[:3, :3], cm.platform_rotation(q), atol=1e-12)


def test_4x_anchor_constraints_match_the_closures() -> None:
    import pm_pin
    from pm_pin.rotations import rotation_xyz

    cm = pm_pin.Mechanism().pinocchio()
    assert len(cm.anchor_constraint_models) == 3
    q = cm.ik(rotation_xyz(0.1, 0.05, -0.08))
    _, G = cm.residual_and_jacobian(q)
    J4 = cm.anchor_constraint_jacobian(q)
    assert J4.shape == (9, cm.nv)
    m, d = cm.model, cm.data
    pin.forwardKinematics(m, d, q)
    for i, (fa, _) in enumerate(cm.closure_frames):
        R_ball = pin.updateFramePlacement(m, d, fa).rotation
        assert np.allclose(J4[3 * i : 3 * i + 3], -R_ball.T @ G[3 * i : 3 * i + 3], atol=1e-12)


def test_fk_keeps_the_chains_meaning_joint_values(mech, cm: PsusModel) -> None:
    """cm.fk takes the slider joint values (as every ChainModel's), fk_travels the travels
    |B_i C_i|: the joint value is the travel less the 106.46 mm of travel_offset."""
    R = rotation_xyz(0.05, -0.03, 0.02)
    s = mech.ik(R)
    assert np.allclose(cm.travel_offset, 0.1064625160842377, atol=1e-12)
    by_travel = cm.fk_travels(s, cm.q_home)
    by_joint = cm.fk(s - cm.travel_offset, cm.q_home)
    assert np.allclose(by_joint, by_travel, atol=1e-12)
    assert float(angle_between(cm.platform_rotation(by_joint), R)) < 1e-9
    # the trajectory form takes travels too, and refuses one off its rail
    assert np.allclose(cm.fk_trajectory(s[None])[0], by_travel, atol=1e-9)
    bad = s.copy()
    bad[2] = float(PARAMS.geometry.rail_length[2]) + 1e-6
    with pytest.raises(NotAssemblable):
        cm.fk_trajectory(np.stack([s, bad]))
