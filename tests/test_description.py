"""The generated description: committed files, determinism, and what other tools see."""

from __future__ import annotations

import io
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yaml
import yourdfpy

from pm_pin import MechanismParams, rotation_xyz
from pm_pin.psus.description import (
    MASSLESS_KG,
    URDF_NAME,
    YAML_NAME,
    closure_frames,
    closure_yaml,
    home_configuration,
    platform_inertia,
    rpy_from_matrix,
    travel_at_zero,
    urdf_string,
    write_description,
)

COMMITTED = Path(__file__).resolve().parents[1] / "description"
PARAMS = MechanismParams()


@pytest.fixture(scope="module")
def urdf() -> str:
    return urdf_string(PARAMS)


@pytest.fixture(scope="module")
def closure() -> dict:
    return yaml.safe_load(closure_yaml(PARAMS))


def test_committed_files_are_up_to_date() -> None:
    """Regenerating the paper's description changes nothing (run write_description if it does)."""
    assert (COMMITTED / URDF_NAME).read_text(encoding="utf-8") == urdf_string(PARAMS)
    assert (COMMITTED / YAML_NAME).read_text(encoding="utf-8") == closure_yaml(PARAMS)


def test_write_description_is_deterministic(tmp_path: Path) -> None:
    a = write_description(PARAMS, tmp_path / "a")
    b = write_description(PARAMS, tmp_path / "b")
    assert [p.name for p in a] == [URDF_NAME, YAML_NAME]
    for pa, pb in zip(a, b, strict=True):
        assert pa.read_bytes() == pb.read_bytes()
    assert a[0].read_text(encoding="utf-8") == urdf_string(PARAMS)
    assert not list((tmp_path / "a").glob(".*tmp")), "temporary files left behind"


def test_numbers_are_fixed_point(urdf: str) -> None:
    numbers = re.findall(r'"(-?[0-9.eE+-]+(?: -?[0-9.eE+-]+)*)"', urdf)
    assert numbers
    for group in numbers:
        for x in group.split():
            assert "e" not in x.lower() and x != "-0", x


def test_home_is_all_zero_and_the_slider_zero_is_the_home_travel(closure: dict) -> None:
    home = home_configuration(PARAMS)
    assert set(home.values()) == {0.0} and len(home) == 12
    assert closure["pm_pin"]["home"] == home
    assert travel_at_zero(PARAMS) == pytest.approx((0.1064625,) * 3, abs=1e-7)
    assert closure["pm_pin"]["travel_at_zero"] == pytest.approx(travel_at_zero(PARAMS), abs=1e-12)


def test_home_travel_matches_closed_form(mech) -> None:
    s = mech.ik(np.eye(3))
    assert np.allclose(travel_at_zero(PARAMS), s, atol=1e-12, rtol=0)


def test_names_are_unique_across_links_joints_and_frames(urdf: str) -> None:
    """Gepetto's loader looks frames up by name: no link may share a joint's name."""
    root = ET.fromstring(urdf)
    names = [e.get("name") for e in root.findall("link")] + [
        e.get("name") for e in root.findall("joint")
    ]
    assert len(names) == len(set(names))
    model = pin.buildModelFromXML(urdf)
    frames = [f.name for f in model.frames]
    assert len(frames) == len(set(frames))


def test_root_link_is_massless(urdf: str) -> None:
    """KDL and robot_state_publisher warn on a root with inertia: ours is base_link, empty."""
    root = ET.fromstring(urdf)
    children = {j.find("child").get("link") for j in root.findall("joint")}
    roots = [e for e in root.findall("link") if e.get("name") not in children]
    assert [e.get("name") for e in roots] == ["base_link"]
    assert roots[0].find("inertial") is None


def test_every_link_has_inertia_visual_and_collision(urdf: str) -> None:
    root = ET.fromstring(urdf)
    links = [e for e in root.findall("link") if e.get("name") != "base_link"]
    assert len(links) == 23
    for link in links:
        name = link.get("name")
        assert link.find("inertial") is not None, name
        assert link.findall("visual"), name
        assert link.findall("collision"), name
        for geom in link.iter("geometry"):
            assert {child.tag for child in geom} <= {"box", "cylinder", "sphere"}, name


def test_joint_types_and_slider_limits(urdf: str) -> None:
    root = ET.fromstring(urdf)
    kinds = [j.get("type") for j in root.findall("joint")]
    assert kinds.count("prismatic") == 3
    assert kinds.count("revolute") == 9
    assert kinds.count("fixed") == 11  # base_link, strut, 3 rails, 6 closure frames
    lengths = PARAMS.geometry.rail_length
    s0 = travel_at_zero(PARAMS)
    for i in range(3):
        j = root.find(f"joint[@name='slider{i + 1}_joint']")
        limit = j.find("limit")
        # the limits are the rail's two ends, counted from the home travel
        assert float(limit.get("lower")) == pytest.approx(-s0[i], abs=1e-12)
        assert float(limit.get("upper")) == pytest.approx(lengths[i] - s0[i], abs=1e-12)


def test_yaml_follows_example_parallel_robots(closure: dict) -> None:
    assert closure["closed_loop"] == [list(closure_frames(i)) for i in range(3)]
    assert closure["type"] == ["3d"] * 3
    assert closure["name_mot"] == ["slider1_joint", "slider2_joint", "slider3_joint"]
    assert closure["joint_name"] == ["platform_rx", "platform_ry", "platform_rz"]
    assert closure["joint_type"] == ["FIXED", "FIXED", "SPHERICAL"]
    assert closure["pm_pin"]["units"]["length"] == "m"


def _yourdfpy_home(urdf: str, closure: dict) -> yourdfpy.URDF:
    """yourdfpy as a ROS user opens the URDF: at its all-zero default configuration."""
    robot = yourdfpy.URDF.load(io.StringIO(urdf), load_meshes=False)
    assert np.allclose(robot.cfg, 0.0)
    return robot


def test_yourdfpy_shows_the_assembled_mechanism_at_home(urdf: str, closure: dict) -> None:
    """A plain URDF tool (yourdfpy's own tree FK) sees closed loops at its zero configuration."""
    robot = _yourdfpy_home(urdf, closure)
    assert robot.validate()
    assert len(robot.actuated_joint_names) == 12
    g = PARAMS.geometry
    T = robot.get_transform("platform")
    assert np.allclose(T[:3, :3], np.eye(3), atol=1e-12)
    assert np.allclose(T[:3, 3], g.center, atol=1e-12)
    C = g.slider_points(np.array(closure["pm_pin"]["travel_at_zero"]))
    for i, (a, b) in enumerate(closure["closed_loop"]):
        pa = robot.get_transform(a)[:3, 3]
        pb = robot.get_transform(b)[:3, 3]
        assert np.linalg.norm(pa - pb) < 1e-9
        assert np.allclose(pb, C[i], atol=1e-9)
        A = robot.get_transform(f"ujoint{i + 1}_cross")[:3, 3]
        assert np.allclose(A, g.a[i] + g.center, atol=1e-12)
        assert np.linalg.norm(pa - A) == pytest.approx(PARAMS.L, abs=1e-12)


def test_pinocchio_loads_string_and_geometry(urdf: str) -> None:
    model = pin.buildModelFromXML(urdf)
    assert (model.nq, model.nv, model.njoints) == (12, 12, 13)
    for kind in (pin.GeometryType.VISUAL, pin.GeometryType.COLLISION):
        gm = pin.buildGeomFromUrdfString(model, urdf, kind)
        assert gm.ngeoms == 26


def test_universal_joints_are_far_from_singular_at_home(urdf: str, closure: dict) -> None:
    """First U axis (fixed in the platform) in the platform plane and perpendicular to the rod."""
    robot = _yourdfpy_home(urdf, closure)
    for i in range(3):
        T = robot.get_transform(f"ujoint{i + 1}_cross")
        axis1 = T[:3, 0]  # the joint axis is x in the joint frame
        rod = robot.get_transform(f"rod{i + 1}_ball")[:3, 3] - T[:3, 3]
        assert abs(axis1[2]) < 1e-12
        assert abs(axis1 @ rod) < 1e-12
        axis2 = robot.get_transform(f"rod{i + 1}")[:3, 1]
        assert abs(axis2 @ axis1) < 1e-12
        assert abs(axis2 @ rod) < 1e-12


def test_platform_inertia_is_the_composite_of_disc_and_payload() -> None:
    """Our combined inertial equals Pinocchio's own sum of the two bodies."""
    p = PARAMS.replace(payload_com=(0.01, -0.02, 0.05))
    m, c, inertia = platform_inertia(p)
    rp, t = p.R + 0.015, p.platform_thickness
    disc = pin.Inertia.FromCylinder(p.platform_mass, rp, t)
    cube = pin.Inertia.FromBox(p.payload_mass, 0.05, 0.05, 0.05)
    cube = pin.SE3(np.eye(3), np.array(p.payload_com)).act(cube)
    total = disc + cube
    assert m == pytest.approx(total.mass)
    assert np.allclose(c, total.lever, atol=1e-15)
    assert np.allclose(inertia, total.inertia, atol=1e-15)
    model = pin.buildModelFromXML(urdf_string(p))
    body = model.inertias[model.getJointId("platform_rz")]
    assert body.mass == pytest.approx(m, abs=1e-11)
    assert np.allclose(body.lever, c, atol=1e-11)


def test_massless_links_are_light(urdf: str) -> None:
    model = pin.buildModelFromXML(urdf)
    for name in ("platform_rx", "platform_ry", "u1_1", "u2_1", "u3_1"):
        assert model.inertias[model.getJointId(name)].mass == pytest.approx(MASSLESS_KG)
    assert model.inertias[model.getJointId("u1_2")].mass == pytest.approx(
        PARAMS.rod_mass + MASSLESS_KG
    )


@pytest.mark.parametrize(
    "R",
    [
        np.eye(3),
        rotation_xyz(0.3, -0.2, 1.0),
        rotation_xyz(np.pi / 2, np.pi / 2, 0.0),  # pitch at +90 deg: gimbal lock
        rotation_xyz(0.0, -np.pi / 2, 0.4),
    ],
)
def test_rpy_round_trip(R: np.ndarray) -> None:
    r, p, y = rpy_from_matrix(R)
    back = pin.rpy.rpyToMatrix(r, p, y)
    assert np.allclose(back, R, atol=1e-14)


def test_other_parameters_give_an_assembled_description() -> None:
    p = MechanismParams.from_mm(d=400, r=120, L=300, h1=160, h2=210, R=100)
    robot = yourdfpy.URDF.load(io.StringIO(urdf_string(p)), load_meshes=False)
    closure = yaml.safe_load(closure_yaml(p))
    assert np.allclose(robot.cfg, 0.0)
    for a, b in closure["closed_loop"]:
        gap = robot.get_transform(a)[:3, 3] - robot.get_transform(b)[:3, 3]
        assert np.linalg.norm(gap) < 1e-9
    assert travel_at_zero(p)[0] != pytest.approx(0.1064625, abs=1e-4)


def test_platform_joints_can_be_merged_into_one_spherical(urdf: str, closure: dict) -> None:
    """What the YAML's FIXED, FIXED, SPHERICAL replacement relies on: concurrent joints at O1."""
    model = pin.buildModelFromXML(urdf)
    rx, ry, rz = (model.getJointId(n) for n in closure["joint_name"])
    assert list(model.parents[ry : rz + 1]) == [rx, ry]
    for j in (ry, rz):
        assert model.jointPlacements[j].isIdentity()
    data = model.createData()
    pin.forwardKinematics(model, data, pin.neutral(model))
    assert np.allclose(data.oMi[rx].translation, PARAMS.geometry.center, atol=1e-15)
    assert all(closure["pm_pin"]["home"][n] == 0.0 for n in closure["joint_name"])


def test_gepetto_like_loader_opens_the_committed_description() -> None:
    """What example-parallel-robots' loader does with our files: every frame found by
    its name alone (round one's ``slider1`` link and joint made Pinocchio refuse), the
    closures closed at Pinocchio's neutral configuration."""
    from gepetto_like import closure_residual, load_like_gepetto

    model, constraints, actuated = load_like_gepetto(
        COMMITTED / URDF_NAME, COMMITTED / "pm_pin.yaml"
    )
    for f in model.frames:
        assert model.frames[model.getFrameId(f.name)].name == f.name
    assert actuated == [f"slider{i}_joint" for i in (1, 2, 3)]
    assert len(constraints) == 3
    # the platform's three hinges became one spherical joint: nq 13 (a quaternion), nv 12
    assert (model.nq, model.nv) == (13, 12)
    assert np.abs(closure_residual(model, constraints, pin.neutral(model))).max() < 1e-9


def test_slider_limits_are_the_drives(urdf: str) -> None:
    """The URDF's slider velocity and effort are what the drive model gives the LinuxCNC
    export (joint speed) and what the motor holds at standstill (effort)."""
    from pm_pin.drive import Drive, joint_limits, standstill_force

    root = ET.fromstring(urdf)
    drive = Drive()
    for i in range(3):
        limit = root.find(f"joint[@name='slider{i + 1}_joint']").find("limit")
        assert float(limit.get("velocity")) == pytest.approx(
            joint_limits(drive).max_velocity, rel=1e-12
        )
        assert float(limit.get("effort")) == pytest.approx(standstill_force(drive), rel=1e-12)
    # the default drive needs 71 mm/s on slider 3 for the paper's motion: the limit allows it
    assert joint_limits(drive).max_velocity > 0.071
    # the torque through an ideal screw bounds the effort from above
    ideal = float(drive.pullout_torque(0.0)) * 2 * np.pi / drive.screw.lead
    assert 0.0 < standstill_force(drive) < ideal


@pytest.mark.integration
def test_export_urdf_writes_the_chosen_drives_limits(tmp_path: Path) -> None:
    import subprocess
    import sys

    from pm_pin.drive import SCREWS, Drive, joint_limits, standstill_force

    out = tmp_path / "desc"
    run = subprocess.run(
        [sys.executable, "-m", "pm_pin", "export", "urdf", str(out), "--screw", "tr8x2"],
        capture_output=True,
        text=True,
        check=True,
    )
    assert "slider limits" in run.stderr  # a status line
    limit = ET.parse(out / URDF_NAME).getroot().find("joint[@name='slider1_joint']/limit")
    drive = Drive(screw=SCREWS["tr8x2"])
    assert float(limit.get("velocity")) == pytest.approx(joint_limits(drive).max_velocity)
    assert float(limit.get("effort")) == pytest.approx(standstill_force(drive))
    assert float(limit.get("velocity")) < 0.08  # a finer screw: slower, stronger
    assert float(limit.get("effort")) > standstill_force(Drive())


@pytest.mark.integration
def test_the_chain_engine_opens_the_committed_description() -> None:
    """The shipped files as any other robot: ``ChainModel.from_files`` applies the YAML's
    joint replacements (the platform's three hinges -> one ball) and takes ``pm_pin.home``
    (zeros on the replaced hinges carry over); the chain then has 3 DOF and its FK puts
    the platform where the closed form does, and ``pm-pin chain verify`` says so."""
    import subprocess
    import sys

    import pm_pin
    from pm_pin.chain import ChainModel
    from pm_pin.chain.mobility import mobility_report
    from pm_pin.rotations import angle_between

    cm = ChainModel.from_files(COMMITTED / URDF_NAME, COMMITTED / YAML_NAME, meshes=False)
    assert cm.replacement.spherical == ("platform_rz",)
    assert set(cm.replacement.fixed) == {"platform_rx", "platform_ry"}
    assert np.abs(cm.residual(cm.q_home)).max() < 1e-10
    assert mobility_report(cm)["jacobian_dof"] == 3
    mech = pm_pin.Mechanism()
    fid = cm.model.getFrameId("platform")
    travel_at_zero = yaml.safe_load((COMMITTED / YAML_NAME).read_text())["pm_pin"]["travel_at_zero"]
    q = cm.q_home
    for R in rotation_xyz(np.radians([0.0, 4.0, 8.0]), np.radians([0.0, -3.0, 5.0]), 0.1):
        s = mech.ik(R)
        q = cm.fk(s - np.asarray(travel_at_zero), q)
        cm.residual(q)
        got = np.array(pin.updateFramePlacement(cm.model, cm.data, fid).rotation)
        assert float(angle_between(got, R)) < 1e-9
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "pm_pin",
            "chain",
            "verify",
            str(COMMITTED / URDF_NAME),
            str(COMMITTED / YAML_NAME),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    assert "DOF by Jacobian rank        3" in done.stdout


def test_a_home_value_on_a_replaced_joint_must_be_zero(tmp_path: Path) -> None:
    """A home of 0.2 rad on a hinge the YAML makes a ball has no one meaning there: the
    loader says so, naming the joint, instead of opening another home."""
    from pm_pin.chain import ChainModel
    from pm_pin.errors import DescriptionError

    text = (
        (COMMITTED / YAML_NAME)
        .read_text()
        .replace("    platform_rz: 0\n", "    platform_rz: 0.2\n")
    )
    assert "platform_rz: 0.2" in text
    (tmp_path / YAML_NAME).write_text(text)
    with pytest.raises(DescriptionError, match=r"platform_rz.*SPHERICAL.*home of 0"):
        ChainModel.from_files(COMMITTED / URDF_NAME, tmp_path / YAML_NAME, meshes=False)
