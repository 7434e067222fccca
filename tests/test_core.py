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
from pm_pin.errors import ConvergenceError, InvalidArgument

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
    """The chain on the Python engine: the reference the core is compared with."""
    urdf, yml = ROBOTS[name]
    return ChainModel.from_files(ROOT / urdf, ROOT / yml, meshes=False, backend="python")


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
        # seeded (pin.randomConfiguration draws from Pinocchio's own, unseeded, generator)
        q = pin.normalize(m, rng.uniform(-1.0, 1.0, m.nq))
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
        # 1e-12 of the largest entry: a closure row of this 13-joint chain sums many products
        np.testing.assert_allclose(G2, G, rtol=0, atol=TIGHT * max(1.0, np.abs(G).max()))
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
    assert "\n" not in message and "chain FK/IK run in Python, about 10x slower" in message


# ------------------------------------------------------------------------ solvers
def _step(cm: ChainModel) -> np.ndarray:
    """+0.05 rad per revolute actuator, +5 mm per prismatic one."""
    short = [cm.model.joints[cm.model.getJointId(n)].shortname() for n in cm.actuated_names]
    return np.array([0.005 if s.startswith("JointModelP") else 0.05 for s in short])


def _ik_frame(cm: ChainModel) -> str:
    if cm.model.existFrame("platform_centre"):
        return "platform_centre"
    j = cm.model.njoints - 1
    return next(f.name for f in cm.model.frames if f.parentJoint == j and f.type == pin.BODY)


def _python_fk(cm: ChainModel, qa: np.ndarray, guess: np.ndarray) -> np.ndarray | None:
    try:
        return cm.fk(qa, guess)
    except ConvergenceError:
        return None


@pytest.mark.parametrize("name", NAMES)
def test_fk_closes_the_loops_and_equals_the_python_engine(name: str) -> None:
    cm, cc = chain(name), core(name)
    for sign in (1.0, -1.0):
        qa = cm.actuated(cm.q_home) + sign * _step(cm)
        ref = _python_fk(cm, qa, cm.q_home)
        try:
            q = cc.fk(qa, cm.q_home)
        except ConvergenceError:
            assert ref is None, "the Python engine converged where the core did not"
            continue
        assert np.linalg.norm(cm.residual(q)) <= TIGHT  # evaluated by Pinocchio
        np.testing.assert_allclose(cm.actuated(q), qa, rtol=0, atol=1e-15)
        assert cm.assembly_sign(q) == cm.assembly_sign(cm.q_home)
        if ref is not None:
            np.testing.assert_allclose(q, ref, rtol=0, atol=1e-9)


@pytest.mark.parametrize("name", NAMES)
def test_ik_reaches_the_pose_closes_the_loops_and_equals_the_python_engine(name: str) -> None:
    cm, cc = chain(name), core(name)
    qa = cm.actuated(cm.q_home) + _step(cm)
    try:
        q_fk = cm.fk(qa, cm.q_home)
    except ConvergenceError:
        pytest.skip(f"{name}: the FK of the target does not converge (near a singularity)")
    frame = _ik_frame(cm)
    fid = cm.model.getFrameId(frame)
    cm.residual(q_fk)
    M = pin.updateFramePlacement(cm.model, cm.data, fid).copy()
    q = cc.ik(frame, M.translation, M.rotation, cm.q_home)
    assert np.linalg.norm(cm.residual(q)) <= TIGHT
    got = pin.updateFramePlacement(cm.model, cm.data, fid)
    assert np.linalg.norm(pin.log6(M.actInv(got)).vector) <= TIGHT
    square = len(cm.independent_rows) + 6 == cm.nv  # one solution near the guess
    if square:
        np.testing.assert_allclose(q, cm.ik(frame, M.translation, M.rotation, cm.q_home), atol=1e-9)
    # position only: refused (another working mode, or none at the guess) where the
    # Python engine refuses it, else the same solution where it is unique
    try:
        ref = cm.ik(frame, position=M.translation, guess=cm.q_home)
    except ConvergenceError:
        with pytest.raises(ConvergenceError):
            cc.ik(frame, position=M.translation, guess=cm.q_home)
        return
    q_p = cc.ik(frame, position=M.translation, guess=cm.q_home)
    cm.residual(q_p)
    got = pin.updateFramePlacement(cm.model, cm.data, fid)
    assert np.linalg.norm(got.translation - M.translation) <= TIGHT
    if len(cm.independent_rows) + 3 == cm.nv:
        np.testing.assert_allclose(q_p, ref, rtol=0, atol=1e-9)


@pytest.mark.parametrize("name", ["own/four_bar", "5bar_linkage_iso3d", "paper/description"])
def test_far_targets_succeed_and_fail_where_the_python_engine_does(
    name: str, rng: np.random.Generator
) -> None:
    """Far actuator moves (up to 1 rad / 0.1 m): the core converges in the guess's
    assembly mode exactly where the Python engine does, to the same q."""
    cm, cc = chain(name), core(name)
    both, agree = 0, 0
    for _ in range(12):
        qa = cm.actuated(cm.q_home) + rng.uniform(-1.0, 1.0, len(cm.idx_actuated)) * 20 * _step(cm)
        ref = _python_fk(cm, qa, cm.q_home)
        try:
            q = cc.fk(qa, cm.q_home)
        except ConvergenceError:
            q = None
        agree += (q is None) == (ref is None)
        if q is not None and ref is not None:
            both += 1
            np.testing.assert_allclose(q, ref, rtol=0, atol=1e-9)
            assert np.linalg.norm(cm.residual(q)) <= TIGHT
    assert agree == 12 and both >= 3


def test_solves_are_functions_of_their_arguments() -> None:
    """No state between calls: a solve gives the same bits whatever was solved before."""
    cm, cc = chain("own/stewart"), core("own/stewart")
    qa0 = cm.actuated(cm.q_home)
    first = cc.fk(qa0 + _step(cm), cm.q_home)
    cc.fk(qa0 - 3 * _step(cm), cm.q_home)  # another solve in between
    cc.ik("platform_centre" if cm.model.existFrame("platform_centre") else _ik_frame(cm),
          position=cc.frame_placement(first, _ik_frame(cm))[:3, 3], guess=cm.q_home)  # fmt: skip
    assert cc.fk(qa0 + _step(cm), cm.q_home).tobytes() == first.tobytes()
    assert cc.copy().fk(qa0 + _step(cm), cm.q_home).tobytes() == first.tobytes()


@pytest.mark.parametrize("name", ["robot_delta", "own/stewart", "paper/description"])
def test_batches_equal_the_single_solves(name: str) -> None:
    cm, cc = chain(name), core(name)
    qa0, step = cm.actuated(cm.q_home), _step(cm)
    t = np.linspace(0.0, 2 * np.pi, 9)[:, None]
    QA = qa0 + step * np.sin(t + np.arange(len(qa0)))
    res = cc.fk_batch(QA)  # each from home
    assert res.ok.sum() >= 6
    for k, qa in enumerate(QA):
        if res.ok[k]:
            assert res.q[k].tobytes() == cc.fk(qa, cm.q_home).tobytes()
        else:
            with pytest.raises(ConvergenceError):
                cc.fk(qa, cm.q_home)
    path = cc.fk_batch(QA, path=True)  # each from the previous solution
    q = cm.q_home
    for k, qa in enumerate(QA):
        if path.ok[k]:
            q = cc.fk(qa, q)
            assert path.q[k].tobytes() == q.tobytes()
        else:
            with pytest.raises(ConvergenceError):
                cc.fk(qa, q)
    frame = _ik_frame(cm)
    Q = path.q[path.ok]
    M = np.array([cc.frame_placement(qk, frame) for qk in Q])
    guesses = Q[::-1].copy()  # each from another sample's solution
    ik = cc.ik_batch(frame, M[:, :3, 3], M[:, :3, :3], guess=guesses)
    assert ik.ok.sum() >= len(Q) // 2 and (ik.residual[ik.ok] <= TIGHT).all()
    for k in range(len(Q)):
        if ik.ok[k]:
            q = cc.ik(frame, M[k, :3, 3], M[k, :3, :3], guesses[k])
            assert ik.q[k].tobytes() == q.tobytes()
        else:
            with pytest.raises(ConvergenceError):
                cc.ik(frame, M[k, :3, 3], M[k, :3, :3], guesses[k])


def test_status_codes_become_the_engine_errors() -> None:
    cm, cc = chain("own/four_bar"), core("own/four_bar")
    with pytest.raises(InvalidArgument, match="finite"):
        cc.fk([np.nan], cm.q_home)
    with pytest.raises(InvalidArgument, match="shape"):
        cc.fk([0.1, 0.2], cm.q_home)
    with pytest.raises(ConvergenceError, match="compiled closed-loop FK") as exc:
        cc.fk(cm.actuated(cm.q_home) + 100.0, cm.q_home, max_iter=2)
    assert exc.value.residual > exc.value.tolerance
    res = cc.fk_batch(np.array([[np.inf], cm.actuated(cm.q_home)]))
    assert res.status.tolist() == [3, 0]


def test_the_fast_entry_points_check_their_buffers_and_return_new_arrays() -> None:
    """_kinematics.fk / ik (METH_FASTCALL) take float64 buffers of the model's sizes and
    refuse others; CoreChain copies what they refuse (a strided view, a list) and gives
    the same bits; each solve's q is a new array that later solves leave alone."""
    from pm_pin.core._lib import module

    cm, cc = chain("own/stewart"), core("own/stewart")
    ext, qa = module(), cm.actuated(cm.q_home) + _step(cm)
    assert cc.solve_fk(qa, cm.q_home) == 0
    first = cc.q_out
    assert cc.solve_fk(qa - _step(cm), cm.q_home) == 0 and cc.q_out is not first
    assert first.tobytes() == cc.fk(qa, cm.q_home).tobytes()
    strided = np.repeat(cm.q_home, 2)[::2]
    assert not strided.flags.c_contiguous
    assert cc.solve_fk(qa, strided) == 0 and cc.q_out.tobytes() == first.tobytes()
    assert cc.fk(list(qa), list(cm.q_home)).tobytes() == first.tobytes()
    out = np.empty(cm.nq)
    assert ext.fk(cc._ctx, qa, cm.q_home, out) == 0 and out.tobytes() == first.tobytes()
    for args in (
        (qa[:-1], cm.q_home, out),  # too few actuated values
        (qa, cm.q_home[:-1], out),  # a short guess
        (qa, cm.q_home.astype(np.float32), out),  # not float64
        (qa, out, out),  # out is the guess
    ):
        with pytest.raises(ValueError):
            ext.fk(cc._ctx, *args)
    readonly = np.empty(cm.nq)
    readonly.flags.writeable = False
    with pytest.raises((BufferError, ValueError)):
        ext.fk(cc._ctx, qa, cm.q_home, readonly)
    with pytest.raises(TypeError):
        ext.ik(cc._ctx, None, None, cm.q_home)
    frame = _ik_frame(cm)
    M = cc.frame_placement(first, frame)
    q = cc.ik(frame, M[:3, 3], M[:3, :3], cm.q_home)
    assert cc.ik(frame, list(M[:3, 3]), M[:3, :3].tolist(), cm.q_home).tobytes() == q.tobytes()
    assert cc.solve_ik(frame, M[:3, 3], np.asfortranarray(M[:3, :3]), cm.q_home) == 0
    assert cc.q_out.tobytes() == q.tobytes()
    assert ext.ik(cc._ctx, M[:3, 3], M[:3, :3], cm.q_home, out) == 0  # strided views
    assert out.tobytes() == q.tobytes()
    exact = np.round(M[:3, 3] * 1e3).astype(int)  # integers: copied to float64
    assert cc.solve_ik(frame, exact / 1.0, M[:3, :3], cm.q_home) == cc.solve_ik(
        frame, exact, M[:3, :3], cm.q_home
    )
    for position, rotation in ((M[:2, 3], None), (None, M[:2, :3])):
        with pytest.raises(InvalidArgument):
            cc.solve_ik(frame, position, rotation, cm.q_home)
        with pytest.raises(ValueError):
            ext.ik(cc._ctx, position, rotation, cm.q_home, out)
    with pytest.raises(ValueError):
        ext.fk(object(), qa, cm.q_home, out)  # not a context


def test_a_guess_that_solves_is_returned_in_its_own_working_mode() -> None:
    """A solve from a solution takes no step: q is the guess, bit for bit, and its mode
    (certified: the system is the guess's) is reported as the guess's, for FK and IK
    (the Stewart platform: both systems square, both with a sign)."""
    cm, cc = chain("own/stewart"), core("own/stewart")
    qa = cm.actuated(cm.q_home) + _step(cm)
    q1 = cc.fk(qa, cm.q_home)
    assert cc.solve_fk(cm.actuated(q1), q1) == 0 and cc.report.iterations == 0
    assert cc.q_out.tobytes() == q1.tobytes()
    assert cc.report.mode == cc.report.mode_guess != 0
    frame = _ik_frame(cm)
    M = cc.frame_placement(q1, frame)
    q2 = cc.ik(frame, M[:3, 3], M[:3, :3], cm.q_home)
    assert cc.solve_ik(frame, M[:3, 3], M[:3, :3], q2) == 0 and cc.report.iterations == 0
    assert cc.q_out.tobytes() == q2.tobytes()
    assert cc.report.mode == cc.report.mode_guess != 0


# ------------------------------------------------------------- plain C, no Python
PLAIN_C_MAIN = r"""
#include <stdio.h>
#include <stdlib.h>
#include "pmc.h"
/* a two-link arm about Z, then a prismatic joint along X: no Python anywhere */
int main(int argc, char **argv)
{
    (void)argc;
    int parent[4] = {-1, 0, 1, 2}, kind[4] = {0, PMC_JOINT_REVOLUTE, PMC_JOINT_REVOLUTE,
                                             PMC_JOINT_PRISMATIC};
    int idx_q[4] = {0, 0, 1, 2}, idx_v[4] = {0, 0, 1, 2}, act[1] = {1}, passive[2] = {0, 2};
    double placement[48] = {0}, axis[24] = {0};
    for (int j = 0; j < 4; ++j) {
        placement[12 * j] = placement[12 * j + 4] = placement[12 * j + 8] = 1.0;
        placement[12 * j + 9] = j > 1 ? 0.3 : 0.0; /* 0.3 m along x from the parent */
    }
    axis[6 * 1 + 2] = axis[6 * 2 + 2] = axis[6 * 3] = 1.0;
    pmc_model m = {4, 3, 3, parent, kind, idx_q, idx_v, placement, axis,
                   0, NULL, NULL, NULL, 0, 0, NULL, 1, act, 2, passive, NULL, NULL};
    if (pmc_check(&m) != PMC_MODEL_OK)
        return 2;
    double q[3] = {atof(argv[1]), atof(argv[2]), atof(argv[3])}, oMi[48];
    pmc_forward(&m, q, oMi);
    printf("%.17g %.17g %.17g\n", oMi[45], oMi[46], oMi[47]);
    return 0;
}
"""


def test_the_kernels_build_and_run_as_plain_c(tmp_path: Path) -> None:
    """C99 with -Wall -Wextra -Werror -pedantic, without Python: what a LinuxCNC component
    links; the placement it prints is Pinocchio's for the same arm."""
    import shutil

    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no C compiler")
    src = ROOT / "src" / "pm_pin" / "core"
    kernels = sorted(src.glob("pmc_*.c"))
    assert not any("Python.h" in p.read_text() for p in [*kernels, *src.glob("pmc*.h")])
    (tmp_path / "main.c").write_text(PLAIN_C_MAIN)
    exe = tmp_path / "arm"
    subprocess.run(
        [cc, "-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror", "-O2", f"-I{src}",
         str(tmp_path / "main.c"), *map(str, kernels), "-lm", "-o", str(exe)],
        check=True, capture_output=True, text=True,
    )  # fmt: skip
    m = pin.Model()
    j1 = m.addJoint(0, pin.JointModelRZ(), pin.SE3.Identity(), "a")
    j2 = m.addJoint(j1, pin.JointModelRZ(), pin.SE3(np.eye(3), np.array([0.3, 0, 0])), "b")
    m.addJoint(j2, pin.JointModelPX(), pin.SE3(np.eye(3), np.array([0.3, 0, 0])), "c")
    d = m.createData()
    for q in ([0.3, -1.1, 0.05], [2.0, 0.7, -0.2]):
        out = subprocess.run(
            [str(exe), *map(repr, q)], check=True, capture_output=True, text=True
        ).stdout
        pin.forwardKinematics(m, d, np.array(q))
        np.testing.assert_allclose(
            np.array(out.split(), dtype=float), d.oMi[3].translation, rtol=0, atol=TIGHT
        )
