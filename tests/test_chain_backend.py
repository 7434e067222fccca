"""The two backends of pm_pin.chain agree: the compiled core and the Python engine.

Every robot under tests/data and the paper's description is loaded twice, with
``backend="core"`` and ``backend="python"``. The same FK and IK calls (targets near home,
guesses home and another solution, keep_mode off, pose and position-only IK, far targets
that are refused) must be answered alike: both solve, or both refuse with the same error
type and message (up to its numbers: iterations, residuals); every solution closes the
loops and meets its target to 1e-12, evaluated by Pinocchio on the Python model. Where
the answer is unique (FK of a chain with an assembly sign; IK whose system is square) the
two q agree to 1e-12 when solved to 1e-14. Where it is not (idle DOF: a least-norm
solution on a manifold of them) the idle coordinates follow the iterates: FK along a
tracked path agrees to 1e-10 near home, IK and far targets only in their equations.
"""

from __future__ import annotations

import re
from functools import cache
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from pm_pin.chain import ChainModel
from pm_pin.chain.tree import frame_id
from pm_pin.core import available
from pm_pin.errors import InvalidArgument, PmPinError

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data"
EPR = "example_parallel_robots/"
ROBOTS = {
    **{n: (f"{EPR}{n}/robot.urdf", None) for n in (
        "5bar_linkage", "5bar_linkage_iso3d", "5bar_linkage_iso6d", "battobot_6d",
        "cassie_like", "digit_like", "digit_like_2legs", "digit_like_2legs_6D",
        "digit_like_2legs_old", "disney_like", "old/digit_like_2legs", "robot_delta",
        "talos_like", "wl16_like")},
    "true_talos_2_legs": (f"{EPR}true_talos_2_legs/talos_full_v2.urdf", None),
    "own/four_bar": ("own/four_bar/robot.urdf", None),
    "own/four_bar_shared": ("own/four_bar_shared/robot.urdf", None),
    "own/agile_eye": ("own/agile_eye/robot.urdf", None),
    "own/stewart": ("own/stewart/robot.urdf", None),
    "own/stewart_sps": ("own/stewart/robot.urdf", "own/stewart/stewart_sps.yaml"),
    "paper/description": ("../../description/pm_pin.urdf", "../../description/pm_pin.yaml"),
}  # fmt: skip
TIGHT = 1e-12
NUMBER = re.compile(r"-?\d+(\.\d+)?(e[-+]?\d+)?")

pytestmark = pytest.mark.skipif(not available(), reason="the compiled core is not built")


@cache
def load(name: str, backend: str) -> ChainModel:
    urdf, yml = ROBOTS[name]
    yaml_path = DATA / yml if yml else (DATA / urdf).parent / "robot.yaml"
    return ChainModel.from_files(DATA / urdf, yaml_path, meshes=False, backend=backend)


def _frame(cm: ChainModel) -> str:
    if cm.model.existFrame("platform_centre"):
        return "platform_centre"
    j = cm.model.njoints - 1
    return next(f.name for f in cm.model.frames if f.parentJoint == j and f.type == pin.BODY)


def _step(cm: ChainModel) -> np.ndarray:
    short = [cm.model.joints[cm.model.getJointId(n)].shortname() for n in cm.actuated_names]
    return np.array([0.005 if s.startswith("JointModelP") else 0.05 for s in short])


def _answer(cm: ChainModel, call) -> tuple[str, object]:
    try:
        return "q", np.array(call(cm))
    except PmPinError as exc:
        return "refused", (type(exc).__name__, NUMBER.sub("#", str(exc)))


def _pose(cm: ChainModel, q: np.ndarray, frame: str) -> pin.SE3:
    d = cm.model.createData()
    pin.forwardKinematics(cm.model, d, q)
    return pin.updateFramePlacement(cm.model, d, frame_id(cm.model, frame)).copy()


def test_every_chain_runs_on_the_core_and_says_so() -> None:
    for name in ROBOTS:
        assert load(name, "core").backend == "core"
        py = load(name, "python")
        assert py.backend == "python" and "python" in py.backend_reason


def test_a_bad_backend_is_refused_naming_the_choices() -> None:
    urdf, _ = ROBOTS["own/four_bar"]
    with pytest.raises(InvalidArgument, match=r"backend.*'auto', 'core', 'python'"):
        ChainModel.from_files(DATA / urdf, (DATA / urdf).parent / "robot.yaml", meshes=False,
                              backend="fortran")  # fmt: skip


@pytest.mark.parametrize("name", list(ROBOTS))
def test_fk_and_ik_agree_between_the_backends(name: str) -> None:
    core, py = load(name, "core"), load(name, "python")
    rng = np.random.default_rng(len(name) * 104729)
    home, step = np.array(py.q_home), _step(py)
    qa0 = py.actuated(home)
    targets = [qa0 + f * step * rng.uniform(-1.0, 1.0, len(step)) for f in (1.0, 1.0, 0.1, 0.1)]
    targets.append(qa0 + 40.0 * step * rng.uniform(-1.0, 1.0, len(step)))  # far: refusals
    guesses = [home]
    try:
        guesses.append(py.fk(qa0 + 0.5 * step))
    except PmPinError:
        pass
    frame = _frame(py)
    solved = 0
    # FK's answer is unique where the chain has an assembly sign (G_p square); with idle
    # DOF (tracked) the idle coordinates follow the iterates: near targets, 1e-10
    n_rows = len(py.independent_rows)
    tracked = n_rows != len(py.idx_passive) or py.assembly_sign(home) == 0
    agree = 1e-10 if tracked else TIGHT
    for qa in targets:
        for g in guesses:
            for keep in (True, False):
                a = _answer(core, lambda m, qa=qa, g=g, keep=keep: m.fk(qa, g, keep_mode=keep))
                b = _answer(py, lambda m, qa=qa, g=g, keep=keep: m.fk(qa, g, keep_mode=keep))
                assert a[0] == b[0], f"{name}: FK at {qa} from a guess: {a} vs {b}"
                if a[0] == "refused":
                    assert a[1] == b[1]
                    continue
                solved += 1
                q = a[1]
                assert np.linalg.norm(py.residual(q)) <= TIGHT
                np.testing.assert_allclose(py.actuated(q), qa, rtol=0, atol=TIGHT)
                if keep and qa is not targets[-1]:  # the same solution, solved to 1e-14
                    tight_a = core.fk(qa, g, tol=1e-14)
                    tight_b = py.fk(qa, g, tol=1e-14)
                    np.testing.assert_allclose(tight_a, tight_b, rtol=0, atol=agree)
        try:
            q_t = py.fk(qa)
        except PmPinError:
            continue
        M = _pose(py, q_t, frame)
        square = len(py.independent_rows) + 6 == py.nv
        for g in guesses:
            for pos, rot in ((M.translation, M.rotation), (M.translation, None)):
                a = _answer(core, lambda m, p=pos, r=rot, g=g: m.ik(frame, p, r, g))
                b = _answer(py, lambda m, p=pos, r=rot, g=g: m.ik(frame, p, r, g))
                assert a[0] == b[0], f"{name}: IK from a guess: {a} vs {b}"
                if a[0] == "refused":
                    assert a[1] == b[1]
                    continue
                solved += 1
                q = a[1]
                assert np.linalg.norm(py.residual(q)) <= TIGHT
                got = _pose(py, q, frame)
                assert np.linalg.norm(got.translation - M.translation) <= TIGHT
                if rot is not None:
                    assert np.linalg.norm(pin.log3(M.rotation.T @ got.rotation)) <= TIGHT
                    if square:
                        tight_a = core.ik(frame, pos, rot, g, tol=1e-14)
                        tight_b = py.ik(frame, pos, rot, g, tol=1e-14)
                        np.testing.assert_allclose(tight_a, tight_b, rtol=0, atol=TIGHT)
    assert solved >= 4, f"{name}: too few solutions to compare"


@pytest.mark.parametrize("name", ["own/four_bar", "own/stewart"])
def test_bad_inputs_are_refused_alike(name: str) -> None:
    core, py = load(name, "core"), load(name, "python")
    qa = py.actuated(py.q_home)
    frame = _frame(py)
    bad_q = np.array(py.q_home)
    bad_q[0] = np.nan
    R_bad = np.diag([1.0, 1.0, 1.001])
    calls = [
        lambda m: m.fk(np.full_like(qa, np.nan)),
        lambda m: m.fk(np.append(qa, 0.0)),
        lambda m: m.fk(qa, bad_q),
        lambda m: m.fk([*qa[:-1], 1j]),
        lambda m: m.ik(frame, [0.0, np.inf, 0.0]),
        lambda m: m.ik(frame, None, R_bad),
        lambda m: m.ik(frame, None, -np.eye(3)),
        lambda m: m.ik("no_such_frame", [0.0, 0.0, 0.0]),
        lambda m: m.ik(frame),
    ]
    for k, call in enumerate(calls):
        a, b = _answer(core, call), _answer(py, call)
        assert a[0] == b[0] == "refused", f"call {k}: {a} vs {b}"
        assert a[1] == b[1], f"call {k}"


def test_the_servo_on_the_core_is_the_model_from_the_last_solution() -> None:
    """The core keeps nothing and its warm start is the guess: a servo's answers are the
    model's from the servo's last q, bit for bit."""
    cm = load("own/stewart", "core")
    path = cm.actuated(cm.q_home) + np.linspace(0.0, 0.02, 20)[:, None] * np.array(
        [1.0, -1.0, 0.5, 0.2, -0.3, 0.8]
    )
    servo = cm.servo()
    for qa in path:
        before = np.array(servo.q)
        assert servo.fk(qa).tobytes() == cm.fk(qa, before).tobytes()
    np.testing.assert_array_equal(cm.fk_path(path), np.array([cm.fk(qa) for qa in path[:1]] + [
        cm.fk(path[k], cm.fk_path(path[:k])[-1]) for k in range(1, len(path))
    ]))  # fmt: skip


@pytest.mark.parametrize("name", ["robot_delta", "own/stewart"])
def test_data_holds_the_last_solution_when_read_as_on_the_python_engine(name: str) -> None:
    """After a compiled FK / IK, ``cm.data`` (read after the solve: the update is lazy)
    has the placements of the solution, bit for bit as forwardKinematics gives them, like
    the Python engine's; a change to the returned q does not reach it, and what a later
    Python call writes into data is not undone by a pending compiled solution."""
    core, py = load(name, "core"), load(name, "python")
    qa = core.actuated(core.q_home) + _step(core)

    def placements(cm: ChainModel) -> bytes:
        return b"".join(np.asarray(M.homogeneous).tobytes() for M in cm.data.oMi)

    def expected(q: np.ndarray) -> bytes:
        d = core.model.createData()
        pin.forwardKinematics(core.model, d, q)
        return b"".join(np.asarray(M.homogeneous).tobytes() for M in d.oMi)

    q = core.fk(qa, core.q_home)
    py.fk(qa, core.q_home)
    kept = q.copy()
    q[:] = 0.0  # the caller's array is the caller's
    assert placements(core) == expected(kept)
    assert np.allclose(
        [M.translation for M in core.data.oMi], [M.translation for M in py.data.oMi], atol=1e-9
    )
    frame = _frame(core)
    target = _pose(core, kept, frame)
    q2 = core.ik(frame, target.translation, target.rotation, core.q_home)
    assert placements(core) == expected(q2)
    core.fk(qa, core.q_home)
    core.residual(q2)  # reads data (the fk's placements), then writes those of q2
    assert placements(core) == expected(q2)  # not the earlier solution's, brought back
