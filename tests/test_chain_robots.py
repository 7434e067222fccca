"""Acceptance on every robot of Gepetto's example-parallel-robots (and pm_pin's own chains).

Per robot: it loads (meshes off: they are not shipped), assembles to |c| < 1e-10,
follows an FK sweep of +-0.2 rad (+-20 mm for a prismatic joint) on each actuator
with |c| < 1e-10 at every sample or stops with an error that names a singularity,
solves an IK of a frame's pose back onto the chain, gets a mobility report whose DOF
match the hand count of docs/robots.md (HAND below), and passes the dynamics check:
the inverse-dynamics efforts fed to pin.constraintDynamics give back the
accelerations (rtol 1e-7 on the actuated ones and in the kinetic-energy norm).
The robots that cannot meet this are refused with a diagnosis (REFUSED).
"""

from __future__ import annotations

from functools import cache
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from pm_pin.chain import ChainDynamics, ChainModel, mobility_report
from pm_pin.errors import ConvergenceError, DescriptionError

DATA = Path(__file__).resolve().parent / "data"
EPR = DATA / "example_parallel_robots"

#: Robot -> (URDF, YAML) relative to tests/data.
FILES = {
    "5bar_linkage": ("example_parallel_robots/5bar_linkage/robot.urdf", None),
    "5bar_linkage_iso3d": ("example_parallel_robots/5bar_linkage_iso3d/robot.urdf", None),
    "5bar_linkage_iso6d": ("example_parallel_robots/5bar_linkage_iso6d/robot.urdf", None),
    "battobot_6d": ("example_parallel_robots/battobot_6d/robot.urdf", None),
    "cassie_like": ("example_parallel_robots/cassie_like/robot.urdf", None),
    "digit_like": ("example_parallel_robots/digit_like/robot.urdf", None),
    "digit_like_2legs": ("example_parallel_robots/digit_like_2legs/robot.urdf", None),
    "digit_like_2legs_6D": ("example_parallel_robots/digit_like_2legs_6D/robot.urdf", None),
    "digit_like_2legs_old": ("example_parallel_robots/digit_like_2legs_old/robot.urdf", None),
    "disney_like": ("example_parallel_robots/disney_like/robot.urdf", None),
    "old/digit_like_2legs": ("example_parallel_robots/old/digit_like_2legs/robot.urdf", None),
    "robot_delta": ("example_parallel_robots/robot_delta/robot.urdf", None),
    "talos_like": ("example_parallel_robots/talos_like/robot.urdf", None),
    "true_talos_2_legs": ("example_parallel_robots/true_talos_2_legs/talos_full_v2.urdf", None),
    "wl16_like": ("example_parallel_robots/wl16_like/robot.urdf", None),
    "own/four_bar": ("own/four_bar/robot.urdf", None),
    "own/agile_eye": ("own/agile_eye/robot.urdf", None),
    "own/stewart": ("own/stewart/robot.urdf", None),
    "own/stewart_sps": ("own/stewart/robot.urdf", "own/stewart/stewart_sps.yaml"),
}

#: The hand count of docs/robots.md: (DOF, actuated, idle, uncontrolled with the actuators
#: locked, redundant closure rows). disney_like: the design has three idle spins, but one
#: ball centre sits 0.30 mm off the revolute it should spin about, so one of them moves
#: joint centres (uncontrolled, and near-singular: see docs/robots.md).
HAND = {
    "5bar_linkage": (3, 2, 1, 0, 3),
    "5bar_linkage_iso3d": (2, 2, 0, 0, 0),
    "5bar_linkage_iso6d": (2, 2, 0, 0, 0),
    "battobot_6d": (12, 12, 0, 0, 0),
    "cassie_like": (7, 5, 2, 0, 0),
    "digit_like": (9, 6, 3, 0, 0),
    "digit_like_2legs": (12, 12, 0, 0, 0),
    "digit_like_2legs_6D": (12, 12, 0, 0, 0),
    "digit_like_2legs_old": (12, 12, 0, 0, 0),
    "disney_like": (9, 6, 2, 1, 0),
    "old/digit_like_2legs": (18, 12, 6, 0, 0),
    "robot_delta": (5, 2, 3, 0, 9),
    "talos_like": (7, 6, 1, 0, 0),
    "true_talos_2_legs": (46, 44, 2, 0, 0),
    "wl16_like": (12, 6, 6, 0, 0),
    "own/four_bar": (1, 1, 0, 0, 3),
    "own/agile_eye": (3, 3, 0, 0, 6),
    "own/stewart": (6, 6, 0, 0, 0),
    "own/stewart_sps": (12, 6, 6, 0, 0),
}
#: Robots whose FK sweep may stop at a singularity (with an error that says so).
NEAR_SINGULAR = {"disney_like"}
ROBOTS = sorted(FILES)


@cache
def load(name: str, backend: str = "auto") -> ChainModel:
    urdf, yml = FILES[name]
    yaml_path = DATA / yml if yml else (DATA / urdf).parent / "robot.yaml"
    return ChainModel.from_files(
        DATA / urdf, yaml_path, meshes=name.startswith("own/"), backend=backend
    )


def _amplitude(cm: ChainModel, k: int) -> float:
    joint = cm.model.joints[cm.model.getJointId(cm.actuated_names[k])]
    return 0.02 if joint.shortname().startswith("JointModelP") else 0.2


@pytest.mark.parametrize("name", ROBOTS)
def test_loads_and_assembles(name: str) -> None:
    cm = load(name)
    assert np.max(np.abs(cm.residual(cm.q_home))) < 1e-10
    assert cm.home_source == "yaml" or cm.home_source.startswith(("assembled", "neutral"))


@pytest.mark.parametrize("name", ROBOTS)
def test_fk_sweep_of_each_actuator(name: str) -> None:
    cm = load(name)
    qa0 = cm.actuated(cm.q_home)
    stopped = []
    for k in range(len(qa0)):
        for sign in (1.0, -1.0):
            path = qa0 + np.outer(
                np.linspace(0.0, sign * _amplitude(cm, k), 6), np.eye(len(qa0))[k]
            )
            try:
                Q = cm.fk_path(path)
            except ConvergenceError as exc:
                assert name in NEAR_SINGULAR, f"{cm.actuated_names[k]} {sign:+}: {exc}"
                assert "near a singularity" in str(exc)
                stopped.append(cm.actuated_names[k])
                continue
            assert np.allclose(np.array([cm.actuated(q) for q in Q]), path, atol=1e-12)
            assert max(float(np.max(np.abs(cm.residual(q)))) for q in Q) < 1e-10
    assert len(stopped) < 2 * len(qa0), "every direction stopped"


def _ik_frame(cm: ChainModel) -> str:
    """The frame of the body of the last joint: a foot, an effector, a platform."""
    if cm.model.existFrame("platform_centre"):
        return "platform_centre"
    j = cm.model.njoints - 1
    return next(f.name for f in cm.model.frames if f.parentJoint == j and f.type == pin.BODY)


@pytest.mark.parametrize("backend", ["auto", "python"])
@pytest.mark.parametrize("name", ROBOTS)
def test_ik_of_a_frame_pose_lands_on_the_chain(name: str, backend: str) -> None:
    cm = load(name, backend)
    frame = _ik_frame(cm)
    qa = cm.actuated(cm.q_home) + (1e-4 if name in NEAR_SINGULAR else 0.02)
    q_target = cm.fk(qa)
    M = pin.updateFramePlacement(cm.model, cm.data, cm.model.getFrameId(frame))
    p, R = np.array(M.translation), np.array(M.rotation)
    q = cm.ik(frame, p, R)
    assert np.max(np.abs(cm.residual(q))) < 1e-10
    M2 = pin.updateFramePlacement(cm.model, cm.data, cm.model.getFrameId(frame))
    assert np.allclose(M2.translation, p, atol=1e-10)
    assert np.allclose(M2.rotation, R, atol=1e-10)
    if cm.nv - len(cm.independent_rows) == 6:  # the pose fixes the chain: the same q
        assert np.allclose(cm.actuated(q), cm.actuated(q_target), atol=1e-9)


@pytest.mark.parametrize("name", ROBOTS)
def test_mobility_matches_the_hand_count(name: str) -> None:
    cm = load(name)
    rep = mobility_report(cm)
    dof, actuated, idle, uncontrolled, redundant = HAND[name]
    assert rep["jacobian_dof"] == dof
    assert rep["actuated"] == actuated
    assert rep["idle_dof"] == idle
    assert rep["uncontrolled_dof"] == uncontrolled
    assert rep["dof_with_actuators_locked"] == idle + uncontrolled
    assert rep["redundant_constraints"] == redundant
    assert rep["gruebler_dof"] + redundant == dof  # Gruebler is blind to the redundancy only


@pytest.mark.parametrize("name", ROBOTS)
def test_dynamics_round_trip(name: str) -> None:
    cm = load(name)
    dyn = ChainDynamics(cm)
    rng = np.random.default_rng(7)
    na = len(cm.idx_actuated)
    qa_dot, qa_ddot = rng.normal(size=na), rng.normal(size=na)
    q = np.array(cm.q_home)
    v, a, _ = dyn.motion(q, qa_dot, qa_ddot)
    tau = dyn.inverse_dynamics(q, qa_dot, qa_ddot)
    a_fd = dyn.forward_dynamics(q, v, tau)
    assert np.allclose(a_fd[cm.idx_actuated], qa_ddot, rtol=1e-7, atol=1e-7 * np.abs(qa_ddot).max())
    M = pin.crba(cm.model, cm.model.createData(), q)
    M = np.triu(M) + np.triu(M, 1).T
    err = a_fd - a
    assert np.sqrt(err @ M @ err) <= 1e-7 * np.sqrt(a @ M @ a)
    drift = cm.constraint_jacobian(q) @ a_fd + cm.constraint_drift(q, v)
    assert np.max(np.abs(drift)) < 1e-11 * (1.0 + np.max(np.abs(a_fd)))


# --------------------------------------------------------------- refusals
def test_kangaroo_like_is_refused_with_the_conflict() -> None:
    d = EPR / "kangaroo_like"
    with pytest.raises(DescriptionError) as info:
        ChainModel.from_files(d / "robot.urdf", d / "robot.yaml", meshes=False)
    what = info.value.what
    assert "as points ('3d') every loop closes" in what
    assert "closedloop7_B-closedloop7_A" in what and "over-constrain" in what


def test_kangaroo_like_2legs_is_refused_even_as_points() -> None:
    d = EPR / "kangaroo_like_2legs"
    with pytest.raises(DescriptionError) as info:
        ChainModel.from_files(d / "robot.urdf", d / "robot.yaml", meshes=False)
    assert "even as points ('3d') the loops do not close" in info.value.what


def test_kangaroo_like_2leg_has_no_yaml() -> None:
    d = EPR / "kangaroo_like_2leg"
    with pytest.raises(DescriptionError, match="cannot read"):
        ChainModel.from_files(d / "robot.urdf", d / "robot.yaml", meshes=False)


def test_disney_robot_names_a_joint_that_does_not_exist() -> None:
    """Its YAML says 'left_spherical_free_foot'; the URDF spells it with a circumflex."""
    d = EPR / "disney_robot"
    with pytest.raises(DescriptionError) as info:
        ChainModel.from_files(d / "robot.urdf", d / "robot.yaml", meshes=False)
    assert "did you mean 'left_s\u0125erical_free_foot'" in info.value.what
    fixed = (
        (d / "robot.yaml")
        .read_text(encoding="utf-8")
        .replace("'left_spherical_free_foot'", "'left_s\u0125erical_free_foot'")
    )
    cm = ChainModel.from_strings(
        (d / "robot.urdf").read_text(encoding="utf-8"), fixed, meshes=False
    )
    rep = mobility_report(cm)
    assert (rep["jacobian_dof"], rep["idle_dof"], rep["uncontrolled_dof"]) == (16, 4, 0)
