"""The compiled core (pm_pin.core) against Pinocchio and the chain engine.

Independent references: Pinocchio's own kinematics (pin.forwardKinematics,
computeJointJacobians, updateFramePlacement, getFrameJacobian, integrate) and the
chain's residual and Jacobian (ChainModel.residual_and_jacobian, built on Pinocchio's
frame placements, log6 and Jlog6), at random configurations of every robot under
tests/data and of the paper's description (description/pm_pin.urdf + .yaml); and a
synthetic tree with every joint kind the core implements.
"""

from __future__ import annotations

import subprocess
import sys
from functools import cache
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from pm_pin.chain import ChainModel
from pm_pin.chain.closures import FrameClosure, PointClosure
from pm_pin.core import CoreArrays, UnsupportedModel, available

pytestmark = pytest.mark.skipif(not available(), reason="the compiled core is not built")

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data"
EPR = "example_parallel_robots/"
#: name -> (URDF, closure YAML), relative to the repository: every chain that loads
ROBOTS = {
    **{
        n: (f"tests/data/{EPR}{n}/robot.urdf", f"tests/data/{EPR}{n}/robot.yaml")
        for n in (
            "5bar_linkage", "5bar_linkage_iso3d", "5bar_linkage_iso6d", "battobot_6d",
            "cassie_like", "digit_like", "digit_like_2legs", "digit_like_2legs_6D",
            "digit_like_2legs_old", "disney_like", "old/digit_like_2legs", "robot_delta",
            "talos_like", "wl16_like",
        )
    },
    "true_talos_2_legs": (
        f"tests/data/{EPR}true_talos_2_legs/talos_full_v2.urdf",
        f"tests/data/{EPR}true_talos_2_legs/robot.yaml",
    ),
    "own/four_bar": ("tests/data/own/four_bar/robot.urdf", "tests/data/own/four_bar/robot.yaml"),
    "own/agile_eye": ("tests/data/own/agile_eye/robot.urdf", "tests/data/own/agile_eye/robot.yaml"),
    "own/stewart": ("tests/data/own/stewart/robot.urdf", "tests/data/own/stewart/robot.yaml"),
    "own/stewart_sps": (
        "tests/data/own/stewart/robot.urdf",
        "tests/data/own/stewart/stewart_sps.yaml",
    ),
    "paper/description": ("description/pm_pin.urdf", "description/pm_pin.yaml"),
}  # fmt: skip
NAMES = sorted(ROBOTS)
TIGHT = 1e-12
LWA, LOCAL, WORLD = (
    pin.ReferenceFrame.LOCAL_WORLD_ALIGNED,
    pin.ReferenceFrame.LOCAL,
    pin.ReferenceFrame.WORLD,
)


@cache
def chain(name: str) -> ChainModel:
    urdf, yml = ROBOTS[name]
    return ChainModel.from_files(ROOT / urdf, ROOT / yml, meshes=False)


@cache
def core(name: str):
    from pm_pin.core import CoreChain

    return CoreChain.from_chain(chain(name))


def random_q(cm: ChainModel, rng: np.random.Generator, scale: float = 0.5) -> np.ndarray:
    """A configuration off the manifold: home moved by a random velocity (scale [rad] / [m])."""
    return np.asarray(pin.integrate(cm.model, cm.q_home, rng.normal(0.0, scale, cm.nv)))


# ------------------------------------------------------------------ tree kinematics
@pytest.mark.parametrize("name", NAMES)
def test_tree_kinematics_match_pinocchio(name: str, rng: np.random.Generator) -> None:
    cm, cc = chain(name), core(name)
    m, d = cm.model, cm.model.createData()
    frames = [f for f in range(m.nframes) if m.frames[f].parentJoint > 0][::7]
    for _ in range(3):
        q = random_q(cm, rng)
        pin.forwardKinematics(m, d, q)
        pin.computeJointJacobians(m, d, q)
        M = cc.placements(q)
        for i in range(m.njoints):
            np.testing.assert_allclose(M[i], d.oMi[i].homogeneous, rtol=0, atol=TIGHT)
        np.testing.assert_allclose(cc.joint_jacobians(q), d.J, rtol=0, atol=TIGHT)
        for f in frames:
            name_f = m.frames[f].name
            oMf = pin.updateFramePlacement(m, d, f)
            np.testing.assert_allclose(
                cc.frame_placement(q, name_f), oMf.homogeneous, rtol=0, atol=TIGHT
            )
            for ref, key in ((LWA, "local_world_aligned"), (LOCAL, "local"), (WORLD, "world")):
                np.testing.assert_allclose(
                    cc.frame_jacobian(q, name_f, key),
                    pin.getFrameJacobian(m, d, f, ref),
                    rtol=0,
                    atol=TIGHT,
                )


@pytest.mark.parametrize("name", NAMES)
def test_closure_residual_and_jacobian_match_the_chain(name: str, rng: np.random.Generator) -> None:
    cm, cc = chain(name), core(name)
    for scale in (0.0, 0.05, 0.5):  # home (closed), near it, far off the manifold
        q = random_q(cm, rng, scale)
        c, G = cm.residual_and_jacobian(q)
        c2, G2 = cc.residual_and_jacobian(q)
        np.testing.assert_allclose(c2, c, rtol=0, atol=TIGHT)
        np.testing.assert_allclose(G2, G, rtol=0, atol=TIGHT)
        np.testing.assert_allclose(cc.residual(q), c, rtol=0, atol=TIGHT)


def test_the_chains_cover_every_closure_kind_and_the_joint_kinds_in_use() -> None:
    models = [chain(n).model for n in NAMES]
    kinds = {m.joints[j].shortname() for m in models for j in range(1, m.njoints)}
    closures = {t for n in NAMES for t in chain(n).spec.types}
    assert closures == {"3d", "6d"}
    assert {"JointModelRX", "JointModelRY", "JointModelRZ", "JointModelPZ",
            "JointModelSpherical"} <= kinds  # fmt: skip


# ------------------------------------------------- every joint kind, on a synthetic tree
def _every_kind_model() -> tuple[pin.Model, list]:
    """A tree with two branches holding every joint kind the core implements, closed by a
    '3d' and a '6d' closure between the branches' tips."""
    m = pin.Model()
    rng = np.random.default_rng(7)

    def place() -> pin.SE3:
        return pin.SE3(pin.exp3(rng.normal(0, 0.7, 3)), rng.normal(0, 0.2, 3))

    def unit() -> np.ndarray:
        a = rng.normal(size=3)
        return a / np.linalg.norm(a)

    # a continuous joint about an unaligned axis: only the URDF parser makes one
    a = unit()
    urdf = (
        '<robot name="r"><link name="a"/><link name="b"/><joint name="j" type="continuous">'
        f'<parent link="a"/><child link="b"/><axis xyz="{a[0]} {a[1]} {a[2]}"/></joint></robot>'
    )
    unbounded_unaligned = pin.buildModelFromXML(urdf).joints[1]

    branch_a = [
        pin.JointModelFreeFlyer(), pin.JointModelRX(), pin.JointModelRevoluteUnaligned(unit()),
        pin.JointModelPY(), pin.JointModelPrismaticUnaligned(unit()),
        pin.JointModelSpherical(), pin.JointModelRUBZ(),
    ]  # fmt: skip
    branch_b = [
        pin.JointModelSphericalZYX(), pin.JointModelTranslation(),
        pin.JointModelUniversal(unit(), unit()), unbounded_unaligned,
        pin.JointModelPX(), pin.JointModelRZ(),
    ]  # fmt: skip
    tips = []
    for b, joints in enumerate((branch_a, branch_b)):
        parent = 0
        for k, jm in enumerate(joints):
            parent = m.addJoint(parent, jm, place(), f"j{b}{k}")
            m.appendBodyToJoint(parent, pin.Inertia.Random(), pin.SE3.Identity())
        tips.append(parent)
    for b, j in enumerate(tips):
        for s in ("p", "f"):
            m.addFrame(pin.Frame(f"tip{b}{s}", j, place(), pin.FrameType.OP_FRAME))
    closures = [PointClosure(m, "tip0p", "tip1p"), FrameClosure(m, "tip0f", "tip1f")]
    return m, closures


def _every_kind_core(m: pin.Model, closures: list):
    from pm_pin.core import CoreChain

    arrays = CoreArrays.from_model(
        m,
        [(c.rows, c.joint_a, c.placement_a, c.joint_b, c.placement_b) for c in closures],
        actuated_joints=[2, 4],
    )
    return CoreChain.from_arrays(arrays, m)


def test_every_joint_kind_matches_pinocchio(rng: np.random.Generator) -> None:
    m, closures = _every_kind_model()
    cc = _every_kind_core(m, closures)
    d = m.createData()
    assert len({m.joints[j].shortname() for j in range(1, m.njoints)}) == 13
    for _ in range(5):
        q = pin.randomConfiguration(m, -np.ones(m.nq), np.ones(m.nq))
        q = pin.normalize(m, q)
        pin.forwardKinematics(m, d, q)
        pin.computeJointJacobians(m, d, q)
        M = cc.placements(q)
        for i in range(m.njoints):
            np.testing.assert_allclose(M[i], d.oMi[i].homogeneous, rtol=0, atol=TIGHT)
        np.testing.assert_allclose(cc.joint_jacobians(q), d.J, rtol=0, atol=TIGHT)
        c = np.concatenate([cl.residual(m, d) for cl in closures])
        G = np.concatenate([cl.jacobian(m, d) for cl in closures])
        c2, G2 = cc.residual_and_jacobian(q)
        np.testing.assert_allclose(c2, c, rtol=0, atol=TIGHT)
        np.testing.assert_allclose(G2, G, rtol=0, atol=TIGHT)
        v = rng.normal(0.0, 0.8, m.nv)
        np.testing.assert_allclose(cc.integrate(q, v), pin.integrate(m, q, v), rtol=0, atol=TIGHT)
        for f in ("tip0p", "tip1f"):
            fid = m.getFrameId(f)
            pin.updateFramePlacement(m, d, fid)
            np.testing.assert_allclose(
                cc.frame_jacobian(q, f, "local"), pin.getFrameJacobian(m, d, fid, LOCAL),
                rtol=0, atol=TIGHT,
            )  # fmt: skip


def test_a_joint_kind_the_core_lacks_is_refused_naming_the_python_path() -> None:
    m = pin.Model()
    m.addJoint(0, pin.JointModelPlanar(), pin.SE3.Identity(), "slide")
    with pytest.raises(UnsupportedModel, match=r"'slide' is a JointModelPlanar.*Python path"):
        CoreArrays.from_model(m)


def test_a_missing_build_warns_once_in_one_line() -> None:
    code = (
        "import sys, warnings\n"
        "sys.modules['pm_pin.core._kinematics'] = None\n"  # what a failed build leaves
        "warnings.simplefilter('always')\n"
        "with warnings.catch_warnings(record=True) as w:\n"
        "    import pm_pin.core as core\n"
        "    import pm_pin.core._lib as lib\n"
        "    lib.warn_unavailable(); lib.warn_unavailable()\n"
        "print(core.available(), len(w), '|'.join(str(x.message) for x in w))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout.strip()
    ok, count, message = out.split(" ", 2)
    assert ok == "False" and count == "1", out
    assert "\n" not in message and "numpy/Pinocchio path" in message
