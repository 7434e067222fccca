"""Loading any closed chain: URDF value checks, closure YAML checks, joint replacements, homes.

The bad descriptions are a table (easy to extend): each is the own four-bar
(tests/data/own/four_bar) with one thing broken, and must be refused with a
DescriptionError that says where and what. The joint replacements are checked
against the numbers Gepetto's own loader gave on pin 3.3.1 (recorded in
TOOLBOX_FACTS, from /tmp/robots_research/their_loader33.json of the research
notes), independently of pm_pin's code.
"""

from __future__ import annotations

import math
import re
from collections import Counter
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from gepetto_like import closure_residual, load_like_gepetto

from pm_pin.chain import ChainModel, parse_closure_yaml
from pm_pin.chain.replace import replace_joints
from pm_pin.errors import DescriptionError

DATA = Path(__file__).resolve().parent / "data"
EPR = DATA / "example_parallel_robots"
OWN = DATA / "own"
FB_URDF = (OWN / "four_bar" / "robot.urdf").read_text(encoding="utf-8")
FB_YAML = (OWN / "four_bar" / "robot.yaml").read_text(encoding="utf-8")


def _load(urdf: str = FB_URDF, yml: str = FB_YAML, **kw) -> ChainModel:
    return ChainModel.from_strings(urdf, yml, "four_bar", **kw)


def test_the_own_four_bar_loads() -> None:
    cm = _load()
    assert cm.home_source == "yaml"
    assert np.max(np.abs(cm.residual(cm.q_home))) < 1e-9


# ----------------------------------------------------- the bad-input table
_MASS = '<mass value="0.5"/>'  # the coupler's
_INERTIA_COUPLER = re.search(r"<inertia [^>]*/>", FB_URDF.split('name="coupler"')[1]).group(0)

BAD_URDF = [
    ("nan mass", FB_URDF.replace(_MASS, '<mass value="nan"/>'), "<mass>", "finite"),
    ("negative mass", FB_URDF.replace(_MASS, '<mass value="-0.5"/>'), "<mass>", "must be > 0"),
    ("zero mass, inertia", FB_URDF.replace(_MASS, '<mass value="0"/>'), "<mass>", "must be > 0"),
    ("text mass", FB_URDF.replace(_MASS, '<mass value="heavy"/>'), "<mass>", "not 1 number"),
    ("no mass value", FB_URDF.replace(_MASS, "<mass/>"), "<mass>", "no 'value'"),
    (
        "negative inertia",
        FB_URDF.replace(
            _INERTIA_COUPLER, '<inertia ixx="-1e-3" ixy="0" ixz="0" iyy="1e-3" iyz="0" izz="1e-3"/>'
        ),
        "<inertia>",
        "not positive semi-definite",
    ),
    (
        "triangle inequality",
        FB_URDF.replace(
            _INERTIA_COUPLER, '<inertia ixx="1e-3" ixy="0" ixz="0" iyy="1e-3" iyz="0" izz="5e-3"/>'
        ),
        "<inertia>",
        "triangle inequality",
    ),
    (
        "nan inertia",
        FB_URDF.replace(
            _INERTIA_COUPLER, '<inertia ixx="nan" ixy="0" ixz="0" iyy="1e-3" iyz="0" izz="1e-3"/>'
        ),
        "<inertia>",
        "finite",
    ),
    (
        "limits swapped",
        FB_URDF.replace('lower="-10" upper="10"', 'lower="10" upper="-10"'),
        "joint 'crank' <limit>",
        "lower 10 rad > upper -10 rad",
    ),
    (
        "nan origin",
        FB_URDF.replace('<origin xyz="0.1 0 0.01"', '<origin xyz="nan 0 0.01"'),
        "joint 'coupler_joint' <origin>",
        "finite",
    ),
    (
        "short origin",
        FB_URDF.replace('<origin xyz="0.1 0 0.01"', '<origin xyz="0.1 0"'),
        "joint 'coupler_joint' <origin>",
        "must hold 3",
    ),
    (
        "zero axis",
        FB_URDF.replace('<axis xyz="0 0 1"/>', '<axis xyz="0 0 0"/>', 1),
        "joint 'crank' <axis>",
        "zero vector",
    ),
    (
        "passive mimic",
        FB_URDF.replace(
            '<child link="pin"/>', '<child link="pin"/>\n    <mimic joint="crank" multiplier="2"/>'
        ),
        "joint 'rocker_pin' <mimic>",
        "does not model mimic couplings",
    ),
    (
        "mimic of nothing",
        FB_URDF.replace('<child link="pin"/>', '<child link="pin"/>\n    <mimic joint="ghost"/>'),
        "<mimic>",
        "'ghost', which does not exist",
    ),
]


@pytest.mark.parametrize(("label", "urdf", "where", "what"), BAD_URDF, ids=[b[0] for b in BAD_URDF])
def test_bad_urdf_values_are_refused(label: str, urdf: str, where: str, what: str) -> None:
    assert urdf != FB_URDF, f"{label}: the replacement did not apply"
    with pytest.raises(DescriptionError) as info:
        _load(urdf)
    assert where in info.value.where, info.value
    assert what in info.value.what, info.value
    assert "four_bar" in info.value.where


BAD_YAML = [
    (
        "name_mot a string",
        FB_YAML.replace("name_mot: ['crank']", "name_mot: crank"),
        "name_mot",
        "list of names",
    ),
    (
        "name_mot a number",
        FB_YAML.replace("name_mot: ['crank']", "name_mot: [3]"),
        "name_mot",
        "list of names",
    ),
    ("type a number", FB_YAML.replace("type: ['6d']", "type: [6]"), "type", "'3d'/'6d'"),
    ("type unknown", FB_YAML.replace("type: ['6d']", "type: ['2d']"), "type[0]", "not supported"),
    ("type count", FB_YAML.replace("type: ['6d']", "type: ['6d', '3d']"), "type", "2 types for 1"),
    (
        "pair of numbers",
        FB_YAML.replace("[['coupler_tip', 'pin']]", "[[1, 2]]"),
        "closed_loop",
        "pairs",
    ),
    (
        "frame on itself",
        FB_YAML.replace("'coupler_tip', 'pin'", "'pin', 'pin'"),
        "closed_loop[0]",
        "on itself",
    ),
    (
        "home a string",
        FB_YAML.replace("crank: 1.047197551197", "crank: '1.05'"),
        "pm_pin.home.crank",
        "must be a number",
    ),
    (
        "home a boolean",
        FB_YAML.replace("crank: 1.047197551197", "crank: true"),
        "pm_pin.home.crank",
        "must be a number",
    ),
    (
        "home nan",
        FB_YAML.replace("crank: 1.047197551197", "crank: .nan"),
        "pm_pin.home.crank",
        "finite",
    ),
    (
        "home a list",
        FB_YAML.replace("  home:\n", "  home: [1]\n  ignored:\n"),
        "pm_pin.home",
        "must map",
    ),
    ("pm_pin a list", FB_YAML.split("pm_pin:")[0] + "pm_pin: [1]\n", "pm_pin", "mapping"),
    ("unknown key", FB_YAML + "freeflyer: true\n", "closure YAML", "unknown key(s) ['freeflyer']"),
    (
        "joint_type unknown",
        FB_YAML + "joint_name: ['coupler_joint']\njoint_type: ['BALL']\n",
        "joint_type[0]",
        "not known",
    ),
    (
        "joint_type count",
        FB_YAML + "joint_name: ['coupler_joint']\njoint_type: []\n",
        "joint_type",
        "0 types for 1",
    ),
    (
        "joint twice",
        FB_YAML.replace("name_mot: ['crank']", "name_mot: ['crank', 'crank']"),
        "name_mot",
        "named twice",
    ),
    (
        "no such actuator",
        FB_YAML.replace("name_mot: ['crank']", "name_mot: ['cranck']"),
        "name_mot 'cranck'",
        "did you mean 'crank'",
    ),
    (
        "no such frame",
        FB_YAML.replace("'coupler_tip', 'pin'", "'coupler_tipp', 'pin'"),
        "closed_loop frame 'coupler_tipp'",
        "did you mean 'coupler_tip'",
    ),
    (
        "no such replaced joint",
        FB_YAML + "joint_name: ['rocker_pinn']\njoint_type: ['FIXED']\n",
        "joint_name 'rocker_pinn'",
        "did you mean 'rocker_pin'",
    ),
    (
        "home that does not close",
        FB_YAML.replace("crank: 1.047197551197", "crank: 1.05"),
        "closed_loop ['coupler_tip', 'pin']",
        "not satisfied at the home",
    ),
    ("not YAML", "closed_loop: [oops", "closure YAML", "not valid YAML"),
    ("a list", "- 1\n- 2\n", "closure YAML", "mapping at the top level"),
]


@pytest.mark.parametrize(("label", "yml", "where", "what"), BAD_YAML, ids=[b[0] for b in BAD_YAML])
def test_bad_closure_yaml_is_refused(label: str, yml: str, where: str, what: str) -> None:
    assert yml != FB_YAML, f"{label}: the replacement did not apply"
    with pytest.raises(DescriptionError) as info:
        _load(FB_URDF, yml)
    assert where in info.value.where, info.value
    assert what in info.value.what, info.value


@pytest.mark.parametrize("which", ["urdf", "yaml"])
def test_a_file_that_is_not_utf8_is_refused(tmp_path: Path, which: str) -> None:
    urdf, yml = tmp_path / "r.urdf", tmp_path / "r.yaml"
    urdf.write_text(FB_URDF, encoding="utf-8")
    yml.write_text(FB_YAML, encoding="utf-8")
    bad = urdf if which == "urdf" else yml
    bad.write_bytes(
        bad.read_bytes().replace(b"four-bar", "f\u00f6ur-bar".encode("latin-1"), 1)
        if which == "urdf"
        else b"# caf\xe9\n" + bad.read_bytes()
    )
    with pytest.raises(DescriptionError) as info:
        ChainModel.from_files(urdf, yml)
    assert info.value.where == str(bad)
    assert "not UTF-8" in info.value.what


def test_a_massless_link_and_a_point_mass_are_accepted() -> None:
    """Exporters write massless links as mass 0 with a zero tensor, and point masses."""
    urdf = FB_URDF.replace(_MASS, '<mass value="0"/>').replace(
        _INERTIA_COUPLER, '<inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>'
    )
    massless = _load(urdf)
    assert massless.model.inertias[massless.model.getJointId("coupler_joint")].mass == 0.0
    point = _load(
        FB_URDF.replace(
            _INERTIA_COUPLER, '<inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>'
        )
    )
    assert point.model.inertias[point.model.getJointId("coupler_joint")].mass == 0.5


def test_upper_case_closure_types_are_lower_cased() -> None:
    spec = parse_closure_yaml(FB_YAML.replace("'6d'", "'6D'"))
    assert spec.types == ("6d",)


def test_actuated_mimic_joints_are_driven_on_their_own() -> None:
    d = EPR / "true_talos_2_legs"
    cm = ChainModel.from_files(d / "talos_full_v2.urdf", d / "robot.yaml", meshes=False)
    assert len(cm.mimic) == 12
    primary, mult, offset = cm.mimic["gripper_left_fingertip_2_joint"]
    assert (primary, mult, offset) == ("gripper_left_joint", -1.0, 0.0)
    assert all(name in cm.actuated_names for name in cm.mimic)


# ------------------------------------------------------------- geometry
def test_meshes_not_found_say_how_to_load_without_them() -> None:
    d = EPR / "5bar_linkage"
    with pytest.raises(DescriptionError) as info:
        ChainModel.from_files(d / "robot.urdf", d / "robot.yaml", meshes=True)
    assert "--no-meshes" in info.value.what and "package_dirs" in info.value.what


def test_package_meshes_are_found_in_package_dirs(tmp_path: Path) -> None:
    mesh_dir = tmp_path / "share" / "my_pkg" / "meshes"
    mesh_dir.mkdir(parents=True)
    (mesh_dir / "bar.stl").write_text(
        "solid bar\n facet normal 0 0 1\n  outer loop\n   vertex 0 0 0\n   vertex 0.1 0 0\n"
        "   vertex 0 0.1 0\n  endloop\n endfacet\nendsolid bar\n",
        encoding="ascii",
    )
    urdf = FB_URDF.replace(
        '<cylinder radius="0.008" length="0.35"/>',
        '<mesh filename="package://my_pkg/meshes/bar.stl"/>',
    )
    assert urdf != FB_URDF
    cm = _load(urdf, package_dirs=[tmp_path / "share"])
    assert cm.visual_model.ngeoms == _load().visual_model.ngeoms
    assert any(g.meshPath.endswith("bar.stl") for g in cm.visual_model.geometryObjects)
    assert _load(urdf, meshes=False).visual_model.ngeoms == 0


# --------------------------------------------------------- replacements
def _serial(kinds: list[str]) -> tuple[str, str]:
    """A tiny serial URDF (four revolutes about x, massless links but the last) and YAML."""
    parts = ['<?xml version="1.0"?>', '<robot name="serial">', '<link name="l0"/>']
    for k in range(1, 5):
        mass = 1.0 if k == 4 else 0.0
        inertial = (
            f'<inertial><mass value="{mass}"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" '
            'iyz="0" izz="0.01"/></inertial>'
            if mass
            else ""
        )
        parts += [
            f'<joint name="j{k}" type="revolute"><parent link="l{k - 1}"/><child link="l{k}"/>'
            f'<origin xyz="0 0 0.1" rpy="0.1 0.2 0.3"/><axis xyz="1 0 0"/>'
            f'<limit lower="-1" upper="1" effort="5" velocity="2"/></joint>',
            f'<link name="l{k}">{inertial}</link>',
        ]
    parts.append("</robot>")
    names = ", ".join(f"'j{k + 1}'" for k in range(len(kinds)))
    yml = (
        "closed_loop: []\ntype: []\nname_mot: []\n"
        f"joint_name: [{names}]\njoint_type: [{', '.join(repr(k) for k in kinds)}]\n"
    )
    return "\n".join(parts), yml


def test_replacements_keep_frames_and_inertia() -> None:
    urdf, _ = _serial([])
    raw = pin.buildModelFromXML(urdf)
    new, _, rep = replace_joints(raw, ["j1", "j2", "j3"], ["SPHERICAL", "UJOINT_ZY", "FIXED"])
    shorts = [new.joints[j].shortname() for j in range(1, new.njoints)]
    assert shorts == ["JointModelSpherical", "JointModelRZ", "JointModelRY", "JointModelRX"]
    assert list(new.names)[1:] == ["j1", "j2_Z", "j2_Y", "j4"]
    assert (new.nq, new.nv) == (4 + 2 + 1, 3 + 2 + 1)
    assert rep.spherical == ("j1",) and rep.universal == (("j2", "j2_Z", "j2_Y"),)
    assert rep.fixed == ("j3",)
    # at the neutral configuration every link frame sits where it sat before
    d_raw, d_new = raw.createData(), new.createData()
    pin.framesForwardKinematics(raw, d_raw, pin.neutral(raw))
    pin.framesForwardKinematics(new, d_new, pin.neutral(new))
    for k in range(5):
        name = f"l{k}"
        a = d_raw.oMf[raw.getFrameId(name)]
        b = d_new.oMf[new.getFrameId(name)]
        assert np.allclose(a.homogeneous, b.homogeneous, atol=1e-15), name
    assert math.isclose(sum(i.mass for i in new.inertias), sum(i.mass for i in raw.inertias))
    # the limits follow the joint; the U joint's revolutes inherit them
    for name in ("j2_Z", "j2_Y", "j4"):
        jm = new.joints[new.getJointId(name)]
        assert new.lowerPositionLimit[jm.idx_q] == -1.0
        assert new.upperVelocityLimit[jm.idx_v] == 2.0
    # the U joint's axes are the local Z, then the moved Y, at the joint's origin
    q = pin.neutral(new)
    jz, jy = new.joints[new.getJointId("j2_Z")], new.joints[new.getJointId("j2_Y")]
    q[jz.idx_q], q[jy.idx_q] = 0.4, -0.3
    pin.framesForwardKinematics(new, d_new, q)
    M_parent = d_new.oMi[new.getJointId("j1")] * new.jointPlacements[new.getJointId("j2_Z")]
    expected = M_parent * pin.SE3(
        pin.exp3(np.array([0, 0, 0.4])) @ pin.exp3(np.array([0, -0.3, 0])), np.zeros(3)
    )
    assert np.allclose(d_new.oMi[new.getJointId("j2_Y")].homogeneous, expected.homogeneous)


def test_fixed_works_where_joints_and_links_share_names() -> None:
    """URDF allows a joint and a link one name; locking a joint (FIXED) must not care.

    The own four-bar with every joint named as its child link and a tool on a revolute
    the YAML locks, against Pinocchio's own buildReducedModel of the same URDF with the
    joints renamed apart (its name lookups need distinct names).
    """
    d = OWN / "four_bar_shared"
    cm = ChainModel.from_files(d / "robot.urdf", d / "robot.yaml", meshes=True)
    assert cm.replacement.fixed == ("tool",) and (cm.nq, cm.nv) == (4, 4)
    urdf = (d / "robot.urdf").read_text(encoding="utf-8")
    apart = re.sub(r'<joint name="([^"]+)"', r'<joint name="\1_j"', urdf)
    raw = pin.buildModelFromXML(apart)
    visual = pin.buildGeomFromUrdfString(raw, apart, pin.GeometryType.VISUAL)
    ref, (ref_visual,) = pin.buildReducedModel(
        raw, [visual], [raw.getJointId("tool_j")], pin.neutral(raw)
    )
    assert ref.nq == cm.nq
    for a, b in zip(ref.inertias, cm.model.inertias, strict=True):  # the tool's 0.3 kg moved
        assert np.allclose(a.toDynamicParameters(), b.toDynamicParameters(), atol=1e-15)
    q = cm.q_home
    m_ref = pin.crba(ref, ref.createData(), q)
    assert np.allclose(pin.crba(cm.model, cm.model.createData(), q), m_ref, atol=1e-15)
    d_ref, d_cm = ref.createData(), cm.model.createData()
    pin.framesForwardKinematics(ref, d_ref, q)
    pin.framesForwardKinematics(cm.model, d_cm, q)
    assert ref.nframes == cm.model.nframes
    for k in range(ref.nframes):  # same frames, same kinds, same places
        assert ref.frames[k].type == cm.model.frames[k].type, cm.model.frames[k].name
        assert np.allclose(d_ref.oMf[k].homogeneous, d_cm.oMf[k].homogeneous, atol=1e-14)
    objs = list(cm.visual_model.geometryObjects)
    assert len(objs) == len(ref_visual.geometryObjects) == 5
    for a, b in zip(ref_visual.geometryObjects, objs, strict=True):
        assert a.parentJoint == b.parentJoint
        assert np.allclose(a.placement.homogeneous, b.placement.homogeneous, atol=1e-15)
    # the same four-bar as the own one: the crank moves the rocker alike
    plain = ChainModel.from_files(OWN / "four_bar" / "robot.urdf", OWN / "four_bar" / "robot.yaml")
    for crank in (0.7, 1.3):
        a, b = cm.fk([crank]), plain.fk([crank])
        assert np.allclose(a, b, atol=1e-12)
    # a frame named by a joint and a link is the link's (they coincide)
    assert cm.model.frames[cm._frame_id("pin")].type == pin.FrameType.BODY


def test_yaml_errors_name_the_yaml_file(tmp_path: Path) -> None:
    """A content error of the closure YAML names the YAML's path, not the URDF's."""
    urdf, yml = tmp_path / "fb.urdf", tmp_path / "closures.yaml"
    urdf.write_text(FB_URDF, encoding="utf-8")
    for bad, key in (
        (FB_YAML.replace("name_mot: ['crank']", "name_mot: ['cranck']"), "name_mot 'cranck'"),
        (FB_YAML.replace("'coupler_tip', 'pin'", "'coupler_tipp', 'pin'"), "closed_loop frame"),
        (FB_YAML.replace("crank: 1.047197551197", "crank: 1.05"), "closed_loop ['coupler_tip'"),
        (FB_YAML.replace("crank: 1.047197551197", "crank: nope"), "pm_pin.home.crank"),
    ):
        assert bad != FB_YAML
        yml.write_text(bad, encoding="utf-8")
        with pytest.raises(DescriptionError) as info:
            ChainModel.from_files(urdf, yml, meshes=False)
        assert info.value.where.startswith(f"{yml}: "), info.value
        assert key in info.value.where and str(urdf) not in str(info.value), info.value


def test_a_two_dof_joint_cannot_be_replaced() -> None:
    urdf, _ = _serial([])
    raw, _, _ = replace_joints(pin.buildModelFromXML(urdf), ["j1"], ["SPHERICAL"])
    with pytest.raises(DescriptionError, match="only one-DOF joints"):
        replace_joints(raw, ["j1"], ["FIXED"])


def test_replacements_can_be_turned_off() -> None:
    d = EPR / "battobot_6d"
    on = ChainModel.from_files(d / "robot.urdf", d / "robot.yaml", meshes=False)
    off = pin.buildModelFromXML((d / "robot.urdf").read_text(encoding="utf-8"))
    assert (on.nq, on.nv) == (54, 48)
    assert (off.nq, off.nv) == (30, 30)
    assert on.replacement.summary() == "6 -> spherical, 6 -> universal"
    with pytest.raises(DescriptionError, match="do not close"):  # raw revolutes cannot assemble
        ChainModel.from_files(
            d / "robot.urdf", d / "robot.yaml", meshes=False, replace_joints=False
        )


#: What Gepetto's loader gave on pin 3.3.1 (free flyer removed): folder -> (nq, nv,
#: joint kinds, |c| at neutral). From the research notes' their_loader33.json.
TOOLBOX_FACTS = {
    "5bar_linkage": (6, 6, {"JointModelRZ": 6}, 1.6057503385597016),
    "5bar_linkage_iso3d": (5, 5, {"JointModelRZ": 5}, 0.004295138122329964),
    "5bar_linkage_iso6d": (9, 8, {"JointModelRZ": 5, "JointModelSpherical": 1}, 1.7577782228016625),
    "cassie_like": (23, 19, {"JointModelRZ": 7, "JointModelSpherical": 4}, 3.982806213455776),
    "digit_like": (33, 27, {"JointModelRZ": 9, "JointModelSpherical": 6}, 4.185228498812654),
    "digit_like_2legs": (
        54,
        48,
        {"JointModelRZ": 18, "JointModelRX": 6, "JointModelRY": 6, "JointModelSpherical": 6},
        4.139500506104048,
    ),
    "digit_like_2legs_6D": (
        54,
        48,
        {"JointModelRZ": 18, "JointModelSpherical": 6, "JointModelRX": 6, "JointModelRY": 6},
        5.821004029980472,
    ),
    "disney_like": (32, 27, {"JointModelRZ": 12, "JointModelSpherical": 5}, 2.509825473688156),
    "disney_robot": (59, 50, {"JointModelRZ": 23, "JointModelSpherical": 9}, 3.1415926535899286),
    "kangaroo_like": (
        75,
        63,
        {"JointModelRZ": 21, "JointModelSpherical": 12, "JointModelPZ": 6},
        8.394550806914875,
    ),
    "kangaroo_like_2legs": (78, 78, {"JointModelRZ": 66, "JointModelPZ": 12}, 0.3453215477067404),
    "robot_delta": (14, 14, {"JointModelRZ": 14}, 4.023509501874706),
    "talos_like": (15, 13, {"JointModelRZ": 7, "JointModelSpherical": 2}, 3.0870948492597856),
    "wl16_like": (54, 42, {"JointModelSpherical": 12, "JointModelPZ": 6}, 7.086498069518669),
    "battobot_6d": (
        54,
        48,
        {"JointModelRZ": 24, "JointModelSpherical": 6, "JointModelRY": 6},
        1.4777739790647337,
    ),
}


@pytest.mark.parametrize("folder", sorted(TOOLBOX_FACTS))
def test_the_gepetto_like_loader_matches_gepetto(folder: str) -> None:
    nq, nv, kinds, res = TOOLBOX_FACTS[folder]
    model, constraints, _ = load_like_gepetto(
        EPR / folder / "robot.urdf", EPR / folder / "robot.yaml"
    )
    assert (model.nq, model.nv) == (nq, nv)
    assert dict(Counter(model.joints[j].shortname() for j in range(1, model.njoints))) == kinds
    r = float(np.linalg.norm(closure_residual(model, constraints, pin.neutral(model))))
    assert r == pytest.approx(res, rel=1e-12)


@pytest.mark.parametrize(
    "folder", sorted(set(TOOLBOX_FACTS) - {"disney_robot", "kangaroo_like", "kangaroo_like_2legs"})
)
def test_pm_pin_loads_what_gepetto_loads(folder: str) -> None:
    """Same velocity space and the same closure gap at neutral as upstream's loader."""
    nq, nv, _, res = TOOLBOX_FACTS[folder]
    cm = ChainModel.from_files(
        EPR / folder / "robot.urdf", EPR / folder / "robot.yaml", meshes=False
    )
    model, _, actuated = load_like_gepetto(EPR / folder / "robot.urdf", EPR / folder / "robot.yaml")
    assert cm.nv == nv
    n_simplified = sum(
        model.joints[j].shortname() == "JointModelSpherical" for j in range(1, model.njoints)
    ) - len(cm.replacement.spherical)
    assert cm.nq == nq - n_simplified  # their simplify turns 3 revolutes (nq 3) into a ball (nq 4)
    assert float(np.linalg.norm(cm.residual(pin.neutral(cm.model)))) == pytest.approx(res, 1e-12)
    assert sorted(cm.actuated_names) == sorted(actuated)


# ----------------------------------------------------------------- homes
def test_a_missing_home_is_assembled_from_neutral_and_reported() -> None:
    d = EPR / "cassie_like"
    cm = ChainModel.from_files(d / "robot.urdf", d / "robot.yaml", meshes=False)
    assert re.fullmatch(
        r"assembled from neutral in \d+ iterations \(closure gap at neutral 3.98\)", cm.home_source
    )
    assert np.linalg.norm(cm.residual(cm.q_home)) < 1e-12


def test_a_stalled_assembly_restarts_near_neutral() -> None:
    """At all-zero angles the four-bar is stretched flat: a critical point of |c|."""
    cm = _load(FB_URDF, FB_YAML.split("pm_pin:")[0])
    assert cm.home_source.startswith("assembled from a perturbed neutral (try 1)")
    assert "closure gap at neutral 0.25" in cm.home_source  # a + b = 0.45 m vs d + c = 0.7 m
    assert np.linalg.norm(cm.residual(cm.q_home)) < 1e-12
