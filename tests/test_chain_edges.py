"""The generic closed-chain engine at its edges: exact boundaries, defaults, error names.

Most checks run on a planar parallelogram written here (:func:`parallelogram`): two
cranks of length L on the ground, 2 D apart, joined by a coupler of length 2 D and
closed by a point ('3d') closure at the second crank's tip. Its closed form is plain:
with the driven crank at theta the other crank is at theta and the coupler's joint at
-theta (the coupler stays parallel to the ground), and at the neutral configuration
both tips are at (2 D, L, 0) in exactly the same floating-point numbers, so the closure
holds there to the last bit. Variants of the same text give the layouts the loader
accepts but the committed descriptions never use (a continuous actuated joint, no
``pm_pin.home``, inertias on a boundary, limits with lower == upper).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
import pytest

from pm_pin.chain import ChainModel
from pm_pin.core import available as core_available
from pm_pin.errors import ConvergenceError, DescriptionError, InvalidArgument

L = 0.1  # crank length [m]
D = 0.15  # half the ground (and coupler) length [m]
DATA = Path(__file__).resolve().parent / "data"

#: Every test runs on each backend the chain engine has here: the compiled core and the
#: Python engine (the reference and the fallback) must both meet each edge.
BACKENDS = ["core", "python"] if core_available() else ["python"]
_BACKEND = {"name": "python"}


@pytest.fixture(scope="module", params=BACKENDS, autouse=True)
def backend(request: pytest.FixtureRequest) -> str:
    """The backend of every chain this module loads (``ChainModel(backend=...)``)."""
    _BACKEND["name"] = request.param
    return str(request.param)


def _from_files(*args: Any, **kw: Any) -> ChainModel:
    return ChainModel.from_files(*args, backend=_BACKEND["name"], **kw)


def _from_strings(*args: Any, **kw: Any) -> ChainModel:
    return ChainModel.from_strings(*args, backend=_BACKEND["name"], **kw)


def _inertial(mass: float, inertia: tuple[float, float, float] = (1e-4, 1e-4, 1e-4)) -> str:
    ixx, iyy, izz = inertia
    return (
        f'<inertial><mass value="{mass!r}"/><inertia ixx="{ixx!r}" ixy="0" ixz="0" '
        f'iyy="{iyy!r}" iyz="0" izz="{izz!r}"/></inertial>'
    )


def parallelogram(
    crank: str = "revolute",
    coupler_inertial: str | None = None,
    limit: str = '<limit lower="-4" upper="4" effort="10" velocity="10"/>',
    extra_links: str = "",
) -> str:
    """URDF text of the parallelogram (module docstring); ``crank``: the driven joint's type."""
    crank_limit = limit if crank != "continuous" else ""
    coupler = coupler_inertial if coupler_inertial is not None else _inertial(0.2)
    return f"""<?xml version="1.0"?>
<robot name="parallelogram">
  <link name="ground">{_inertial(1.0)}</link>
  <link name="crank_a_link">{_inertial(0.1)}</link>
  <link name="coupler">{coupler}</link>
  <link name="coupler_tip"/>
  <link name="crank_b_link">{_inertial(0.1)}</link>
  <link name="crank_b_tip"/>{extra_links}
  <joint name="crank_a" type="{crank}">
    <parent link="ground"/><child link="crank_a_link"/>
    <origin xyz="0 0 0"/><axis xyz="0 0 1"/>{crank_limit}
  </joint>
  <joint name="coupler_joint" type="revolute">
    <parent link="crank_a_link"/><child link="coupler"/>
    <origin xyz="0 {L!r} 0"/><axis xyz="0 0 1"/>{limit}
  </joint>
  <joint name="coupler_tip_joint" type="fixed">
    <parent link="coupler"/><child link="coupler_tip"/><origin xyz="{2 * D!r} 0 0"/>
  </joint>
  <joint name="crank_b" type="revolute">
    <parent link="ground"/><child link="crank_b_link"/>
    <origin xyz="{2 * D!r} 0 0"/><axis xyz="0 0 1"/>{limit}
  </joint>
  <joint name="crank_b_tip_joint" type="fixed">
    <parent link="crank_b_link"/><child link="crank_b_tip"/><origin xyz="0 {L!r} 0"/>
  </joint>
</robot>
"""


YAML = """closed_loop: [['coupler_tip', 'crank_b_tip']]
type: ['3d']
name_mot: ['crank_a']
"""


def load(urdf: str | None = None, yml: str = YAML, **kw) -> ChainModel:
    return _from_strings(parallelogram() if urdf is None else urdf, yml, "pgram", **kw)


@pytest.fixture(scope="module")
def pg(backend: str) -> ChainModel:
    return load()


def closed_form(cm: ChainModel, theta: float) -> np.ndarray:
    """The parallelogram's q at crank angle theta [rad] (module docstring)."""
    q = np.zeros(cm.nq)
    for name, value in (("crank_a", theta), ("crank_b", theta), ("coupler_joint", -theta)):
        q[cm.model.joints[cm.model.getJointId(name)].idx_q] = value
    return q


# ------------------------------------------------------------------ the solvers
def test_the_neutral_parallelogram_closes_exactly_and_is_its_own_projection_at_tol_zero(
    pg: ChainModel,
) -> None:
    """|c| <= tol at the boundary: |c| = 0 meets tol = 0 with no step taken."""
    assert pg.home_source == "neutral (it closes every loop)"
    assert not np.any(pg.residual(pg.q_home))  # the same floats on both sides
    q = pg.project(pg.q_home, tol=0.0)
    assert q.tobytes() == pg.q_home.tobytes()


def test_the_iteration_cap_allows_exactly_max_iter_steps(pg: ChainModel) -> None:
    q0 = pg.with_actuated(pg.q_home, [0.3])
    q, n = pg.solve(q0, pg.idx_passive, 1e-12, 50)
    assert n >= 2
    assert np.allclose(q, closed_form(pg, 0.3), atol=1e-11)
    exact = pg.project(q0, free=pg.idx_passive, tol=1e-12, max_iter=n)
    assert np.array_equal(exact, q)
    with pytest.raises(ConvergenceError) as info:
        pg.project(q0, free=pg.idx_passive, tol=1e-12, max_iter=n - 1)
    assert info.value.iterations == n - 1


def test_fk_meets_the_default_tolerance_and_the_closed_form(pg: ChainModel) -> None:
    for theta in (-0.9, 0.4, 1.2):
        q = pg.fk([theta])
        assert np.max(np.abs(pg.residual(q))) <= 1e-12  # DEFAULT_TOL
        assert np.allclose(q, closed_form(pg, theta), atol=1e-11)


def test_fk_names_the_guess_and_refuses_a_batch_of_targets(pg: ChainModel) -> None:
    bad = np.array(pg.q_home)
    bad[0] = math.nan
    with pytest.raises(InvalidArgument) as info:
        pg.fk([0.1], guess=bad)
    assert info.value.argument == "guess"
    with pytest.raises(InvalidArgument) as info:
        pg.ik("coupler_tip", [2 * D, L, 0.0], guess=bad)
    assert info.value.argument == "guess"
    with pytest.raises(InvalidArgument) as info:
        pg.fk(np.array([[0.1]]))  # one target, in a batch of one: not what fk takes
    assert info.value.argument == "actuated values"
    with pytest.raises(InvalidArgument) as info:
        pg.residual(pg.q_home[None])
    assert info.value.argument == "q"
    with pytest.raises(InvalidArgument) as info:
        pg.ik("coupler_tip")  # neither a position nor a rotation
    assert info.value.argument == "position, rotation"


def test_the_assembly_sign_is_the_sign_of_det_gp(pg: ChainModel) -> None:
    """Against numpy's determinant of the passive block on the independent rows."""
    for theta in (-1.0, -0.2, 0.5, 1.3):
        q = closed_form(pg, theta)
        G = pg.constraint_jacobian(q)[pg.independent_rows]
        det = np.linalg.det(G[:, pg.idx_passive])
        assert pg.assembly_sign(q) == (1 if det > 0 else -1)


def test_a_servo_keeps_the_mode_of_its_own_last_solution(pg: ChainModel) -> None:
    """The crossed (antiparallelogram) mode: a servo started there stays there, as the
    model's fk and ik from the same guess do; from home they would be parallel again."""
    crossed = pg.fk([0.3], guess=closed_form(pg, 0.3) + np.array([0.0, 1.5, -1.5]))
    jb = pg.model.joints[pg.model.getJointId("crank_b")].idx_q
    assert abs(crossed[jb] - 0.3) > 0.1  # not the parallelogram's crank_b = theta
    servo = pg.servo(crossed)
    q = servo.fk([0.35])
    assert np.allclose(q, pg.fk([0.35], guess=crossed), atol=1e-10)
    assert abs(q[jb] - 0.35) > 0.1
    servo = pg.servo(q)
    phi = q[jb] + 0.02  # the tips are on the circle of radius L about crank_b's axis
    target = np.array([2 * D - L * math.sin(phi), L * math.cos(phi), 0.0])
    q_ik = servo.ik("coupler_tip", target)
    assert np.allclose(q_ik, pg.ik("coupler_tip", target, guess=q), atol=1e-9)
    assert abs(pg.actuated(q_ik)[0] - q_ik[jb]) > 0.1  # still crossed


# ------------------------------------------------------------------ the model
def test_check_limits_accepts_a_joint_exactly_at_its_limit_and_names_the_first_off(
    pg: ChainModel,
) -> None:
    from pm_pin.errors import JointLimitViolation

    q = np.zeros(pg.nq)
    q[[0, 2]] = -4.0, 4.0  # crank_a at its lower limit, crank_b at its upper one
    pg.check_limits(q)
    q[1], q[2] = -4.0 - 1e-9, 4.0 + 1e-9  # coupler_joint (q index 1) first, then crank_b
    with pytest.raises(JointLimitViolation) as info:
        pg.check_limits(q)
    assert (info.value.joint, info.value.lower, info.value.upper) == ("coupler_joint", -4.0, 4.0)


def test_the_frame_jacobian_in_local_axes_is_the_world_one_turned(pg: ChainModel) -> None:
    """LOCAL rows = R^T (LOCAL_WORLD_ALIGNED rows), R the frame's rotation; the world rows
    are the derivative of the frame origin along the closed form (finite differences)."""
    theta, h = 0.4, 1e-6
    q = closed_form(pg, theta)
    fid = pg.model.getFrameId("crank_b_tip")
    J = pg.frame_jacobian(q, "crank_b_tip")
    R = pin.updateFramePlacement(pg.model, pg.data, fid).rotation
    J_local = pg.frame_jacobian(q, "crank_b_tip", pin.ReferenceFrame.LOCAL)
    assert np.allclose(J_local[:3], R.T @ J[:3], atol=1e-12)
    assert np.allclose(J_local[3:], R.T @ J[3:], atol=1e-12)

    def origin(t: float) -> np.ndarray:
        pg.residual(closed_form(pg, t))
        return np.array(pin.updateFramePlacement(pg.model, pg.data, fid).translation)

    fd = (origin(theta + h) - origin(theta - h)) / (2 * h)
    assert np.allclose(J[:3, 0], fd, atol=1e-9)


def test_a_singular_output_row_is_named(pg: ChainModel) -> None:
    """The tip moves in its plane: no actuator moves it along z (row 2)."""
    from pm_pin.chain import ChainSingularity

    with pytest.raises(ChainSingularity) as info:
        pg.actuation_jacobian(closed_form(pg, 0.4), "crank_b_tip", rows=[2])
    assert info.value.rows == [2]
    assert math.isclose(info.value.threshold, 1e9)  # 1 / RANK_RTOL
    J = pg.actuation_jacobian(closed_form(pg, 0.4), "crank_b_tip", rows=[0])
    assert np.isclose(J[0, 0], 1.0 / (-L * math.cos(0.4)))  # x = 2 D - L sin(theta)


def test_a_continuous_actuated_joint_reads_and_sets_its_angle() -> None:
    """A continuous joint (cos, sin in q): its angle back from atan2, and a YAML home on it."""
    theta = 0.7
    home = f"{{crank_a: {theta!r}, crank_b: {theta!r}, coupler_joint: {-theta!r}}}"
    yml = YAML + f"pm_pin:\n  home: {home}\n"
    cm = load(parallelogram(crank="continuous"), yml)
    assert cm.home_source == "yaml"
    i = cm.model.joints[cm.model.getJointId("crank_a")].idx_q
    assert np.allclose(cm.q_home[i : i + 2], [math.cos(theta), math.sin(theta)], atol=1e-15)
    assert math.isclose(cm.actuated(cm.q_home)[0], theta, abs_tol=1e-15)
    q = cm.with_actuated(cm.q_home, [-2.0])
    assert np.allclose(q[i : i + 2], [math.cos(-2.0), math.sin(-2.0)], atol=1e-15)
    assert math.isclose(cm.actuated(q)[0], -2.0, abs_tol=1e-15)
    q = cm.fk([1.1])
    jb = cm.model.joints[cm.model.getJointId("crank_b")].idx_q
    assert math.isclose(q[jb], 1.1, abs_tol=1e-10)


def test_the_closures_are_named_frame_a_then_frame_b(pg: ChainModel) -> None:
    assert [c.name for c in pg.constraint_models] == ["coupler_tip-crank_b_tip"]


def test_the_legacy_jacobian_is_the_closure_jacobian_in_frame_a() -> None:
    """Block = R_a^T G for a '3d' closure (legacy contacts in LOCAL); frame a turns."""
    cm = load(yml=YAML.replace("['coupler_tip', 'crank_b_tip']", "['crank_b_tip', 'coupler_tip']"))
    q = closed_form(cm, 0.6)
    G = cm.constraint_jacobian(q)
    R_a = pin.updateFramePlacement(cm.model, cm.data, cm.model.getFrameId("crank_b_tip")).rotation
    assert not np.allclose(R_a, np.eye(3))
    assert np.allclose(cm.legacy_constraint_jacobian(q), R_a.T @ G, atol=1e-12)


# ------------------------------------------------------------------ the loader
def _refused(urdf: str | None = None, yml: str = YAML) -> DescriptionError:
    with pytest.raises(DescriptionError) as info:
        load(urdf, yml, meshes=False)
    return info.value


def test_an_inertia_on_the_triangle_boundary_is_a_body_and_a_slightly_negative_one_is_not() -> None:
    """A thin square plate (side a, mass m): I_xx = I_yy = m a^2 / 12, I_zz = m a^2 / 6,
    so I_xx + I_yy = I_zz exactly; a principal moment of -1e-7 of the largest is no body's
    (the check's relative tolerance is 1e-9)."""
    m, a = 1.2, 0.5
    plate = _inertial(m, (m * a * a / 12, m * a * a / 12, m * a * a / 6))
    assert m * a * a / 12 + m * a * a / 12 == m * a * a / 6
    load(parallelogram(coupler_inertial=plate), meshes=False)
    err = _refused(parallelogram(coupler_inertial=_inertial(0.2, (1e-4, 1e-4, -1e-11))))
    assert err.where == "pgram (URDF): link 'coupler' <inertia>"


def test_limits_with_lower_equal_to_upper_are_accepted_and_a_swap_names_the_unit() -> None:
    from pm_pin.chain import check_urdf_tree

    locked = '<limit lower="0.5" upper="0.5" effort="1" velocity="1"/>'
    check_urdf_tree(parallelogram(limit=locked))
    slide = """
  <link name="slide"/>
  <joint name="slider" type="prismatic">
    <parent link="coupler"/><child link="slide"/><axis xyz="1 0 0"/>
    <limit lower="0.2" upper="0.1" effort="1" velocity="1"/>
  </joint>"""
    with pytest.raises(DescriptionError) as info:
        check_urdf_tree(parallelogram(extra_links=slide), "u")
    assert info.value.where == "u: joint 'slider' <limit>"
    assert "lower 0.2 m > upper 0.1 m" in info.value.what
    swapped = '<limit lower="1" upper="-1" effort="1" velocity="1"/>'
    with pytest.raises(DescriptionError) as info:
        check_urdf_tree(parallelogram(limit=swapped), "u")
    assert "lower 1 rad > upper -1 rad" in info.value.what


def test_a_mimic_without_multiplier_is_one_to_one_and_a_passive_mimic_is_refused() -> None:
    """The URDF default: multiplier 1, offset 0."""
    from pm_pin.chain import check_urdf_tree

    mimic = parallelogram().replace(
        '<origin xyz="0.3 0 0"/><axis xyz="0 0 1"/>',
        '<origin xyz="0.3 0 0"/><axis xyz="0 0 1"/><mimic joint="crank_a"/>',
    )
    assert mimic != parallelogram()
    assert check_urdf_tree(mimic).mimic == {"crank_b": ("crank_a", 1.0, 0.0)}
    err = _refused(mimic)
    assert err.where == "pgram (URDF): joint 'crank_b' <mimic>"


def test_joints_out_of_depth_first_order_are_refused() -> None:
    """A model built by hand, joint 3 on joint 1 after joint 2 on the root."""
    from pm_pin.chain import check_depth_first

    model = pin.Model()
    j1 = model.addJoint(0, pin.JointModelRZ(), pin.SE3.Identity(), "one")
    model.addJoint(0, pin.JointModelRZ(), pin.SE3.Identity(), "two")
    model.addJoint(j1, pin.JointModelRZ(), pin.SE3.Identity(), "three")
    with pytest.raises(DescriptionError) as info:
        check_depth_first(model, "hand")
    assert info.value.where == "hand: joint 'three'"


@pytest.mark.parametrize(
    ("yml", "where", "what"),
    [
        (
            YAML.replace("['3d']", "['3d', '7d']").replace("]]", "], ['coupler', 'crank_b_link']]"),
            "pgram (closure YAML): type[1]",
            "'7d' not supported",
        ),
        (
            YAML.replace("['crank_a']", "['crank_a', 'crank_a']"),
            "pgram (closure YAML): name_mot",
            "named twice",
        ),
        (
            YAML.replace("'crank_b_tip'", "'coupler_tip'"),
            "pgram (closure YAML): closed_loop[0]",
            "on itself",
        ),
        (
            YAML.replace("'crank_b_tip'", "'crank_b_tipp'"),
            "pgram (closure YAML): closed_loop frame 'crank_b_tipp'",
            "did you mean 'crank_b_tip'",
        ),
        (
            YAML.replace("'crank_b_tip'", "'coupler'"),
            "pgram (closure YAML): closed_loop ['coupler_tip', 'coupler']",
            "same joint",
        ),
        (
            YAML + "pm_pin:\n  home: {crank_a: true}\n",
            "pgram (closure YAML): pm_pin.home.crank_a",
            "must be a number",
        ),
        (
            YAML + "joint_name: ['crank_a']\njoint_type: ['SPHERICAL']\n",
            "pgram (closure YAML): name_mot 'crank_a'",
            "with 3 DOF",
        ),
    ],
)
def test_the_closure_yaml_errors_name_the_entry(yml: str, where: str, what: str) -> None:
    err = _refused(yml=yml)
    assert (err.where, what in err.what) == (where, True), err


def test_a_list_of_names_of_the_wrong_length_is_refused() -> None:
    from pm_pin.chain import parse_closure_yaml

    spec = parse_closure_yaml(YAML + "pm_pin:\n  legs: ['a']\n  gains: [1, 2]\n", "y")
    assert spec.extra_names("legs", [], count=1) == ("a",)
    for count in (0, 2):
        with pytest.raises(DescriptionError) as info:
            spec.extra_names("legs", [], count=count)
        assert info.value.where == "y: pm_pin.legs"
    with pytest.raises(DescriptionError) as info:
        spec.extra_numbers("gains", [], 3, "N")
    assert info.value.where == "y: pm_pin.gains"


def test_a_home_that_misses_by_a_few_nanometres_is_refused() -> None:
    """At crank_a = 1e-8 rad (the rest 0) the tips are 1e-8 |(2 D, L)| ~ 3.2e-9 m apart,
    above HOME_TOL = 1e-9."""
    err = _refused(yml=YAML + "pm_pin:\n  home: {crank_a: 1.0e-8}\n")
    gap = 1e-8 * math.hypot(2 * D, L)
    assert err.where == "pgram (closure YAML): closed_loop ['coupler_tip', 'crank_b_tip']"
    assert f"{gap:.3g} m apart (tolerance 1e-09)" in err.what
    load(yml=YAML + "pm_pin:\n  home: {crank_a: 1.0e-10}\n", meshes=False)  # 3.2e-11 m


def test_the_home_error_names_the_closure_most_open() -> None:
    two = YAML.replace("['3d']", "['3d', '3d']").replace("]]", "], ['coupler', 'crank_b_link']]")
    err = _refused(yml=two + "pm_pin:\n  home: {crank_a: 0.01}\n")
    assert err.where == "pgram (closure YAML): closed_loop ['coupler', 'crank_b_link']"
    # the coupler's joint at L (-sin 0.01, cos 0.01), crank_b's at (2 D, 0)
    gap = math.hypot(2 * D + L * math.sin(0.01), L * math.cos(0.01))
    assert f"{gap:.3g} m apart" in err.what


def test_a_weld_open_by_a_turn_reports_it_in_degrees() -> None:
    """The own four-bar ('6d') with the pin's joint 2 degrees off its home value: the
    frames' relative rotation is 2 degrees about z."""
    import yaml

    folder = DATA / "own" / "four_bar"
    spec = yaml.safe_load((folder / "robot.yaml").read_text(encoding="utf-8"))
    spec["pm_pin"]["home"]["rocker_pin"] += math.radians(2.0)
    with pytest.raises(DescriptionError) as info:
        _from_strings(
            (folder / "robot.urdf").read_text(encoding="utf-8"), yaml.safe_dump(spec), "fb"
        )
    assert " m and 2 deg apart" in info.value.what


def test_independent_rows_are_relative_to_the_largest_row() -> None:
    G = np.array([[1.0, 0.0, 0.0], [2.0, 0.0, 0.0], [0.0, 0.0, 3.0]])
    from pm_pin.chain import independent_rows

    for scale in (1.0, 1e-8, 1e8):
        assert independent_rows(scale * G).tolist() == [0, 2]


# ------------------------------------------------------------------ joint replacements
def _flap() -> str:
    """The parallelogram with a flap hinged on the coupler (D along it), and a box on it."""
    return parallelogram(
        extra_links=f"""
  <link name="flap">{_inertial(0.05)}
    <visual><origin xyz="0.01 0.02 0"/><geometry><box size="0.01 0.02 0.03"/></geometry></visual>
  </link>
  <link name="flap_tip"/>
  <joint name="flap_hinge" type="revolute">
    <parent link="coupler"/><child link="flap"/><origin xyz="{D!r} 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-1.5" upper="1.5" effort="1" velocity="1"/>
  </joint>
  <joint name="flap_tip_joint" type="fixed">
    <parent link="flap"/><child link="flap_tip"/><origin xyz="0 0.03 0"/>
  </joint>"""
    )


def _frames_at_neutral(model: pin.Model) -> dict[str, np.ndarray]:
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    return {f.name: data.oMf[k].homogeneous for k, f in enumerate(model.frames)}


def test_two_locked_joints_in_a_row_keep_every_frame_and_geometry_where_they_were() -> None:
    """FIXED on the coupler's joint and on the flap's hinge below it (both at 0): every frame
    and the flap's box stay where the URDF put them at neutral."""
    from pm_pin.chain import replace_joints

    urdf = _flap()
    model = pin.buildModelFromXML(urdf)
    visual = pin.buildGeomFromUrdfString(model, urdf, pin.GeometryType.VISUAL)
    new, (new_visual,), rep = replace_joints(
        model, ["flap_hinge", "coupler_joint"], ["FIXED", "FIXED"], [visual]
    )
    assert rep.fixed == ("flap_hinge", "coupler_joint") and new.nv == model.nv - 2
    before, after = _frames_at_neutral(model), _frames_at_neutral(new)
    for name in ("coupler", "coupler_tip", "flap", "flap_tip", "crank_b_tip"):
        assert np.allclose(after[name], before[name], atol=1e-15), name
    assert np.allclose(after["flap_tip"][:3, 3], [D, L + 0.03, 0.0], atol=1e-15)
    old_d, new_d = model.createData(), new.createData()
    old_g, new_g = visual.createData(), new_visual.createData()
    pin.updateGeometryPlacements(model, old_d, visual, old_g, pin.neutral(model))
    pin.updateGeometryPlacements(new, new_d, new_visual, new_g, pin.neutral(new))
    assert np.allclose(new_g.oMg[0].homogeneous, old_g.oMg[0].homogeneous, atol=1e-15)
    assert np.allclose(new_g.oMg[0].translation, [D + 0.01, L + 0.02, 0.0], atol=1e-15)


def test_a_replacement_keeps_the_other_joints_limits_and_armature() -> None:
    from pm_pin.chain import replace_joints

    model = pin.buildModelFromXML(_flap())
    model.armature = np.array([0.01, 0.02, 0.03, 0.04])
    new, _, rep = replace_joints(model, ["flap_hinge"], ["UJOINT_XZ"])
    assert rep.universal == (("flap_hinge", "flap_hinge_X", "flap_hinge_Z"),)
    for name in ("crank_a", "coupler_joint", "crank_b"):
        jo, jn = model.joints[model.getJointId(name)], new.joints[new.getJointId(name)]
        assert new.lowerPositionLimit[jn.idx_q] == model.lowerPositionLimit[jo.idx_q] == -4.0
        assert new.upperPositionLimit[jn.idx_q] == model.upperPositionLimit[jo.idx_q] == 4.0
        assert new.armature[jn.idx_v] == model.armature[jo.idx_v]
    first, second = new.getJointId("flap_hinge_X"), new.getJointId("flap_hinge_Z")
    assert new.joints[first].shortname() == "JointModelRX"
    assert new.joints[second].shortname() == "JointModelRZ"
    assert new.parents[second] == first
    assert new.lowerPositionLimit[new.joints[first].idx_q] == -1.5


# ------------------------------------------------------------------ dynamics
def _euler(dyn, q0: np.ndarray, f: np.ndarray, dt: float, steps: int, kp: float, kd: float):
    """Semi-implicit Euler written here on the model's own forward dynamics."""
    q, v = q0.copy(), np.zeros(dyn.nv)
    for _ in range(steps):
        a = dyn.forward_dynamics(q, v, f, kp, kd)
        v = v + dt * a
        q = q + dt * v
    return q, v


def test_the_default_baumgarte_gains_are_critical_at_a_twentieth_of_the_step_rate() -> None:
    """kp = omega^2, kd = 2 omega with omega = 2 pi / (20 dt): the same run as those gains
    given, and as Euler written here on forward_dynamics; on the own four-bar (its
    manifold is curved: Euler drifts off it) they give 1/6 of the drift of no gains."""
    from pm_pin.chain import ChainDynamics

    folder = DATA / "own" / "four_bar"
    cm = _from_files(folder / "robot.urdf", folder / "robot.yaml", meshes=False)
    dyn = ChainDynamics(cm)
    q0, f, dt, steps = cm.q_home, np.array([0.05]), 2.0**-10, 100
    omega = 2 * math.pi / (20 * dt)
    run = dyn.simulate(q0, steps * dt, lambda t, q, v: f, dt=dt)
    given = dyn.simulate(q0, steps * dt, lambda t, q, v: f, dt=dt, kp=omega**2, kd=2 * omega)
    assert np.array_equal(run.q, given.q)
    q, v = _euler(dyn, q0, f, dt, steps, omega**2, 2 * omega)
    assert np.allclose(run.q[-1], q, atol=1e-12) and np.allclose(run.v[-1], v, atol=1e-9)
    free = dyn.simulate(q0, steps * dt, lambda t, q, v: f, dt=dt, kp=0.0, kd=0.0)
    q, v = _euler(dyn, q0, f, dt, steps, 0.0, 0.0)
    assert np.allclose(free.q[-1], q, atol=1e-12) and np.allclose(free.v[-1], v, atol=1e-9)
    assert 1e-6 < free.max_drift < 1e-5 and run.max_drift < free.max_drift / 5


def test_the_armature_adds_to_the_inertia_the_crank_feels_and_is_taken_off_again(
    pg: ChainModel,
) -> None:
    """From rest under a torque tau (gravity does no work in the plane): the crank's first
    acceleration is tau / (I_eff + armature), I_eff from the kinetic energy 2 T / w^2."""
    from pm_pin.chain import ChainDynamics

    dyn = ChainDynamics(pg)
    q0, tau, dt = closed_form(pg, 0.3), 0.02, 2.0**-12
    V = pg.velocity_map(q0)
    T = pin.computeKineticEnergy(pg.model, pg.model.createData(), q0, V[:, 0])
    I_eff = 2 * T
    assert math.isclose(dyn.effective_inertia(q0)[0], I_eff, rel_tol=1e-12)
    before = np.array(pg.model.armature)
    for arm in (0.0, 0.003):
        res = dyn.simulate(q0, dt, lambda t, q, v: np.array([tau]), dt=dt, armature=[arm])
        assert math.isclose(res.v[1, 0] / dt, tau / (I_eff + arm), rel_tol=1e-9)
        assert np.array_equal(pg.model.armature, before)


def test_a_simulation_covers_its_duration_in_whole_steps_and_refuses_none(pg: ChainModel) -> None:
    from pm_pin.chain import ChainDynamics

    dyn, dt, rest = ChainDynamics(pg), 2.0**-10, (lambda t, q, v: np.zeros(1))
    assert len(dyn.simulate(pg.q_home, 10 * dt, rest, dt=dt).t) == 11
    res = dyn.simulate(pg.q_home, 10.5 * dt, rest, dt=dt)
    assert len(res.t) == 12 and res.t[-1] == 11 * dt
    with pytest.raises(ValueError, match="duration"):
        dyn.simulate(pg.q_home, 0.0, rest, dt=dt)


# ------------------------------------------------------------------ the meshcat scene
def test_a_frame_exactly_at_the_tolerance_is_accepted_and_a_bad_one_named(pg: ChainModel) -> None:
    from pm_pin.chain.scene import ChainScene

    scene = ChainScene(pg)
    assert scene.check_frames([pg.q_home], tol=0.0) == 0.0  # |c| = 0 <= 0
    q = closed_form(pg, 0.3)
    r = float(np.max(np.abs(pg.residual(q))))
    assert scene.check_frames([q], tol=r) == r
    off = np.array(q)
    off[0] += 1e-3
    with pytest.raises(InvalidArgument, match="row 2 does not close"):
        scene.check_frames([q, q, off])
    with pytest.raises(InvalidArgument) as info:
        scene.animate([q, q], [0.0, 1.0, 2.0])
    assert info.value.argument == "times"


def test_an_animation_starts_at_zero_and_a_once_clip_plays_once(pg: ChainModel) -> None:
    from pm_pin.chain.scene import AnimationCommand, ChainScene

    scene = ChainScene(pg)
    Q = [closed_form(pg, t) for t in (0.0, 0.2, 0.4)]
    anim, _ = scene.animate(Q, [5.0, 5.5, 6.5])
    assert anim.clips  # a clip per moving geometry object, each keyed at t - t[0]
    for clip in anim.clips.values():
        assert clip.tracks["position"].frames == [0.0, 0.5, 1.5]
    once = AnimationCommand(anim, True, "once").lower()["options"]
    loop = AnimationCommand(anim, True, "pingpong").lower()["options"]
    assert (once["repetitions"], loop["repetitions"]) == (1, math.inf)


def test_the_camera_offset_is_given_to_meshcat_in_its_y_up_frame(pg: ChainModel) -> None:
    """meshcat (three.js) is y-up: a world offset (x, y, z) is (x, z, -y) there."""
    import umsgpack
    from meshcat.servers.tree import find_node

    from pm_pin.chain.scene import ChainScene

    scene = ChainScene(pg, camera=((0.0, 0.0, 0.0), (1.0, 2.0, 3.0)))
    node = find_node(scene.viewer.window.tree, ["Cameras", "default", "rotated", "<object>"])
    props = [umsgpack.unpackb(p) for p in node.properties]
    assert [p["value"] for p in props if p["property"] == "position"][-1] == [1.0, 3.0, -2.0]


def test_the_skeleton_balls_are_two_percent_of_the_chains_size(pg: ChainModel) -> None:
    """Size: the diagonal of the box around the frame origins at home, here (2 D, L, 0)."""
    from pm_pin.chain.scene import skeleton_geometry

    geom = skeleton_geometry(pg)
    ball = geom.geometryObjects[geom.getGeometryId("joint_crank_a")].geometry
    assert math.isclose(ball.radius, 0.02 * math.hypot(2 * D, L), rel_tol=1e-12)


def test_materials_are_red_green_blue_and_opaque_at_alpha_one() -> None:
    from pm_pin.chain.scene import material

    assert material((1.0, 0.0, 0.0, 1.0)).color == 0xFF0000
    assert material((0.0, 0.0, 1.0, 1.0)).color == 0x0000FF
    assert not material((0.2, 0.4, 0.6, 1.0)).transparent
    half = material((0.2, 0.4, 0.6, 0.5))
    assert half.transparent and half.opacity == 0.5


def test_the_sweep_turns_a_revolute_actuator_by_its_angle(pg: ChainModel) -> None:
    from pm_pin.chain.scene import actuator_sweep

    t, Q = actuator_sweep(pg, amplitude_rad=0.3, amplitude_m=0.01, samples=9, duration_s=2.0)
    assert np.allclose(t, np.linspace(0.0, 2.0, 9))
    swing = np.array([pg.actuated(q)[0] for q in Q])
    assert np.allclose(swing, 0.3 * np.sin(np.linspace(0.0, 2 * math.pi, 9)), atol=1e-12)


# ------------------------------------------------------------------ FK without an assembly sign
def _five_bar() -> ChainModel:
    folder = DATA / "example_parallel_robots" / "5bar_linkage"
    return _from_files(folder / "robot.urdf", folder / "robot.yaml", meshes=False)


def _distal_point(cm: ChainModel, q: np.ndarray) -> np.ndarray:
    cm.residual(q)
    fid = cm.model.getFrameId("closedloop1_A")
    return np.array(pin.updateFramePlacement(cm.model, cm.data, fid).translation)


def test_tracked_fk_ends_on_the_branch_a_fine_path_follows() -> None:
    """The five-bar (idle DOF: tracked) driven by (-1.10, 0.07) rad: the answer is the
    end of the same straight path in 60 samples, each from the last (no elbow flip)."""
    cm = _five_bar()
    qa0 = cm.actuated(cm.q_home)
    target = qa0 + np.array([-1.1049771, 0.06861423])
    q = cm.fk(target)
    fine = cm.fk_path(np.linspace(qa0, target, 60))[-1]
    free = [cm.model.joints[cm.model.getJointId(n)].idx_q for n in ("free1", "free2")]
    assert np.allclose(q[free], fine[free], atol=1e-8)
    assert np.allclose(_distal_point(cm, q), _distal_point(cm, fine), atol=1e-10)


def test_a_tracked_path_refused_says_where_on_the_straight_line_and_which_sample() -> None:
    import re

    cm = _five_bar()
    qa0 = cm.actuated(cm.q_home)
    far = qa0 + np.array([1.5, -1.5])
    with pytest.raises(ConvergenceError) as info:
        cm.fk(far)
    msg = str(info.value)
    found = re.search(r"at ([0-9.e-]+) of the way \(actuated \[([^\]]*)\]\)", msg)
    assert found is not None, msg
    t = float(found.group(1))
    at = np.array([float(x) for x in found.group(2).split(",")])
    assert 0.0 < t < 1.0 and abs(t - 0.5) > 0.01  # (1 - t) would be another point
    assert np.allclose(at, qa0 + t * (far - qa0), atol=1e-3)  # t has 3 digits
    with pytest.raises(ConvergenceError, match=r"FK path, sample 2 of 3 \(actuated"):
        cm.fk_path([qa0, qa0 + 0.01, far])


def test_fk_from_a_guess_exactly_at_a_singularity_is_tracked() -> None:
    """The parallelogram built with both cranks along x: at neutral every link lies on the
    x axis and det G_p = 0 exactly (no assembly sign); FK from there follows a branch."""
    flat = (
        parallelogram()
        .replace('<origin xyz="0 0.1 0"/><axis', '<origin xyz="0.1 0 0"/><axis')
        .replace('<origin xyz="0 0.1 0"/>\n', '<origin xyz="0.1 0 0"/>\n')
    )
    cm = load(flat, meshes=False)
    assert not np.any(cm.residual(cm.q_home)) and cm.assembly_sign(cm.q_home) == 0
    for theta in (0.2, -0.2):
        q = cm.fk([theta])
        assert cm.actuated(q)[0] == theta
        assert np.max(np.abs(cm.residual(q))) <= 1e-12


# ------------------------------------------------------------------ mobility
CENTRE = (0.3, 0.2, 0.0)  # where the axes of :func:`_two_axes` meet [m]


def _two_axes(
    m1: float, fixed_kg: float | None = None, third: bool = False, coaxial: bool = False
) -> ChainModel:
    """Two revolutes about z then x (``coaxial``: z) through CENTRE, joined by a link of
    mass m1 [kg] (and
    with ``third`` a third about y through it, after another link of m1); optionally a
    part of ``fixed_kg`` bolted to the last link. No closures."""
    bolted = (
        ""
        if fixed_kg is None
        else f"""
  <link name="bolted">{_inertial(fixed_kg, (0.0, 0.0, 0.0))}</link>
  <joint name="bolt" type="fixed"><parent link="outer"/><child link="bolted"/>
    <origin xyz="0 0 0.1"/></joint>"""
    )
    x_child, y_axis = "outer", ""
    if third:
        x_child = "middle"
        y_axis = f"""
  <link name="middle">{_inertial(m1, (0.0, 0.0, 0.0))}</link>
  <joint name="y_axis" type="revolute"><parent link="middle"/><child link="outer"/>
    <axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>"""
    urdf = f"""<?xml version="1.0"?>
<robot name="two_axes">
  <link name="base">{_inertial(1.0)}</link>
  <link name="inner">{_inertial(m1, (0.0, 0.0, 0.0))}</link>
  <link name="outer">{_inertial(1.0)}</link>{bolted}
  <joint name="z_axis" type="revolute"><parent link="base"/><child link="inner"/>
    <origin xyz="{CENTRE[0]!r} {CENTRE[1]!r} 0"/>
    <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <joint name="x_axis" type="revolute"><parent link="inner"/><child link="{x_child}"/>
    <axis xyz="{"0 0 1" if coaxial else "1 0 0"}"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>{y_axis}
</robot>
"""
    yml = "closed_loop: []\ntype: []\nname_mot: ['z_axis', 'x_axis']\n"
    return _from_strings(urdf, yml, "two_axes", meshes=False)


def test_a_link_of_exactly_the_massless_limit_is_a_part() -> None:
    """MASSLESS_KG = 1e-6: lighter links join the two axes into a universal joint."""
    from pm_pin.chain import count_joints

    light, limit = count_joints(_two_axes(5e-7)), count_joints(_two_axes(1e-6))
    assert (light["parts"], light["joints"]["universal"], light["joints"]["revolute"]) == (1, 1, 0)
    assert (limit["parts"], limit["joints"]["universal"], limit["joints"]["revolute"]) == (2, 0, 2)
    assert (
        6 * light["parts"] - light["constraints"] == 2 == 6 * limit["parts"] - limit["constraints"]
    )


def test_a_bolted_part_of_exactly_the_massless_limit_counts() -> None:
    from pm_pin.chain import count_joints

    light, limit = count_joints(_two_axes(1.0, 5e-7)), count_joints(_two_axes(1.0, 1e-6))
    assert (light["parts"], light["joints"]["fixed"]) == (2, 0)
    assert (limit["parts"], limit["joints"]["fixed"]) == (3, 1)


def test_the_drift_of_each_sample_is_its_most_open_closure() -> None:
    """The own Stewart platform (a '3d' closure per leg but the one that closes the tree)
    falling for 20 ms: each sample's drift is the largest of its closures' point
    distances at that sample, the last one included."""
    from pm_pin.chain import ChainDynamics

    folder = DATA / "own" / "stewart"
    cm = _from_files(folder / "robot.urdf", folder / "robot.yaml", meshes=False)
    res = ChainDynamics(cm).simulate(
        cm.q_home, 0.02, lambda t, q, v: np.zeros(6), dt=1e-3, kp=0.0, kd=0.0
    )
    assert len(cm.closures) > 1
    for q, drift in zip(res.q, res.closure_drift, strict=True):
        gaps = np.linalg.norm(cm.residual(q).reshape(-1, 3), axis=1)  # one row per closure
        assert math.isclose(drift, float(np.max(gaps)), rel_tol=1e-9, abs_tol=1e-15)
    assert res.max_drift > 1e-9  # it does drift: the check above sees something


def test_revolutes_through_one_point_are_one_joint_centred_there() -> None:
    """Two axes through CENTRE by a massless link: a universal joint, three a spherical
    one, each with CENTRE as its centre (the point their axes share)."""
    from pm_pin.chain import count_joints

    for third, kind in ((False, "universal"), (True, "spherical")):
        counted = count_joints(_two_axes(0.0, third=third))
        assert counted["joints"][kind] == 1 and counted["parts"] == 1, counted
        ((_, centre),) = counted["centres"]
        assert np.allclose(centre, CENTRE, atol=1e-12)
    # two revolutes about one line are no universal joint (their axes do not cross)
    coaxial = count_joints(_two_axes(0.0, coaxial=True))
    assert (coaxial["joints"]["universal"], coaxial["joints"]["revolute"]) == (0, 2)


def test_the_mobility_of_the_parallelogram_by_hand(pg: ChainModel) -> None:
    """Three moving parts, three revolutes and a ball at the cut: 6 * 3 - (3 * 5 + 3) = 0
    by Gruebler, one DOF in truth (the plane makes three constraints redundant; the
    rank of G is 2); the margin is the smallest relative singular value of [G; S_a]."""
    from pm_pin.chain import mobility_report

    q = closed_form(pg, 0.3)
    rep = mobility_report(pg, q)
    assert (rep["parts"], rep["gruebler_dof"], rep["constraint_rank"]) == (3, 0, 2)
    assert (rep["jacobian_dof"], rep["dof_with_actuators_locked"]) == (1, 0)
    locked = np.vstack([pg.constraint_jacobian(q), [[1.0, 0.0, 0.0]]])  # crank_a is v[0]
    sv = np.linalg.svd(locked, compute_uv=False)
    assert math.isclose(rep["singularity_margin"], sv[2] / sv[0], rel_tol=1e-9)
    assert not rep["near_singular"]


def test_a_weld_counts_six_constraints() -> None:
    """The own four-bar: four moving parts, four revolutes, a '6d' weld at the cut:
    6 * 4 - (4 * 5 + 6) = -2 (a planar loop: 3 redundant, 1 DOF)."""
    from pm_pin.chain import mobility_report

    folder = DATA / "own" / "four_bar"
    rep = mobility_report(_from_files(folder / "robot.urdf", folder / "robot.yaml"))
    assert (rep["parts"], rep["gruebler_dof"], rep["jacobian_dof"]) == (4, -2, 1)


# ------------------------------------------------------------------ IK
def test_ik_without_the_mode_check_reaches_the_orientation_from_a_turned_guess() -> None:
    """keep_mode=False goes straight to the continuation (along the geodesic from the
    guess's orientation R0 to the target): from a guess where R0 is not the identity the
    answer still has the target orientation (the agile eye's platform)."""
    from pm_pin.rotations import exp_so3

    folder = DATA / "own" / "agile_eye"
    cm = _from_files(folder / "robot.urdf", folder / "robot.yaml", meshes=False)
    fid = cm.model.getFrameId("platform_centre")
    guess = cm.ik("platform_centre", rotation=exp_so3(np.array([0.3, -0.2, 0.1])))
    for w in ([-0.2, 0.35, 0.0], [0.1, 0.1, -0.4]):
        target = exp_so3(np.array(w))
        q = cm.ik("platform_centre", rotation=target, guess=guess, keep_mode=False)
        assert np.max(np.abs(cm.residual(q))) <= 1e-12
        R = pin.updateFramePlacement(cm.model, cm.data, fid).rotation
        assert np.allclose(R, target, atol=1e-10)


def _arm() -> ChainModel:
    """A 3R arm without closures: yaw (z), shoulder (y), elbow (y) 0.3 m up, tip 0.2 m on."""
    inertial = _inertial(1.0, (1e-3, 1e-3, 1e-3))
    lim = '<limit lower="-4" upper="4" effort="1" velocity="1"/>'
    urdf = f"""<?xml version="1.0"?>
<robot name="arm">
  <link name="base">{inertial}</link><link name="l0">{inertial}</link>
  <link name="l1">{inertial}</link><link name="l2">{inertial}</link><link name="tip"/>
  <joint name="yaw" type="revolute"><parent link="base"/><child link="l0"/>
    <axis xyz="0 0 1"/>{lim}</joint>
  <joint name="shoulder" type="revolute"><parent link="l0"/><child link="l1"/>
    <axis xyz="0 1 0"/>{lim}</joint>
  <joint name="elbow" type="revolute"><parent link="l1"/><child link="l2"/>
    <origin xyz="0 0 0.3"/><axis xyz="0 1 0"/>{lim}</joint>
  <joint name="tip_joint" type="fixed"><parent link="l2"/><child link="tip"/>
    <origin xyz="0 0 0.2"/></joint>
</robot>"""
    yml = "closed_loop: []\ntype: []\nname_mot: ['yaw', 'shoulder', 'elbow']\n"
    return _from_strings(urdf, yml, "arm", meshes=False)


def test_ik_keeps_the_working_mode_of_its_guess() -> None:
    """The arm's working mode is the sign of det J (the tip's position Jacobian, square).
    From the guess (0, 0.3, 0.8) plain Newton reaches a target behind the arm by bending
    the shoulder over the top, which flips the sign; the IK turns the yaw instead."""
    cm = _arm()
    fid = cm.model.getFrameId("tip")

    def tip_and_sign(q: np.ndarray) -> tuple[np.ndarray, float]:
        cm.residual(q)
        pin.computeJointJacobians(cm.model, cm.data, q)
        J = pin.getFrameJacobian(cm.model, cm.data, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        return np.array(cm.data.oMf[fid].translation), float(np.sign(np.linalg.det(J[:3])))

    guess = np.array([0.0, 0.3, 0.8])
    target, flipped = tip_and_sign(np.array([0.08, -1.62, 1.84]))
    assert flipped != tip_and_sign(guess)[1]
    plain = cm.solve(guess, None, 1e-12, 50, "plain Newton", cm.pose_task("tip", target))[0]
    assert tip_and_sign(plain)[1] == flipped  # what keep_mode must not return
    q = cm.ik("tip", target, guess=guess)
    p, sign = tip_and_sign(q)
    assert np.allclose(p, target, atol=1e-12) and sign == tip_and_sign(guess)[1]


def test_a_solver_step_is_at_most_max_step_long(pg: ChainModel) -> None:
    """MAX_STEP = 0.3 (rad here): from crank_a turned by 0.8 rad the Newton step of the
    passive joints, -G_p^-1 c on the independent rows, is longer; the first step taken
    is that step shortened to 0.3 (one iteration allowed: the iterate is kept)."""
    q0 = pg.with_actuated(pg.q_home, [0.8])
    c, G = pg.residual_and_jacobian(q0)
    rows, idx = pg.independent_rows, pg.idx_passive
    newton = -np.linalg.solve(G[np.ix_(rows, idx)], c[rows])
    assert np.linalg.norm(newton) > 0.3
    with pytest.raises(ConvergenceError):
        pg.project(q0, free=idx, max_iter=1)
    step = pg.last_iterate - q0
    assert np.allclose(step[idx], 0.3 * newton / np.linalg.norm(newton), atol=1e-12)
    assert math.isclose(float(np.linalg.norm(step)), 0.3, rel_tol=1e-12)


def test_the_origin_index_reads_each_joints_position_from_the_placement_view() -> None:
    """x, y, z of each joint in turn, against Pinocchio's oMi (the own Stewart platform)."""
    from pm_pin.chain.points import origin_index

    folder = DATA / "own" / "stewart"
    cm = _from_files(folder / "robot.urdf", folder / "robot.yaml", meshes=False)
    assert cm._points is not None
    q = cm.fk(np.array([0.01, -0.02, 0.015, 0.0, 0.005, -0.01]))
    cm.residual(q)  # the placements of q in data
    joints = [3, 1, cm.model.njoints - 1]
    want = np.concatenate([cm.data.oMi[j].translation for j in joints])
    assert np.array_equal(cm._points.placements[origin_index(joints)], want)
