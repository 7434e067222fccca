"""The same call with the same arguments gives the same answer, whatever ran before.

On every robot under tests/data (example-parallel-robots and pm_pin's own chains) a set
of FK and IK calls, with various targets and guesses, is answered once each by a model
freshly loaded for that call alone; then the same calls are replayed on one model in
shuffled orders, and every answer must equal the fresh one bit for bit (a refusal too:
the same error, the same message). A warm start across calls is a servo's, which the
caller owns (ChainModel.servo); the model keeps none. On both backends: the compiled core
and the Python engine (``backend=``), each against itself.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
import pytest
from test_chain_robots import FILES

from pm_pin.chain import ChainModel
from pm_pin.core import available
from pm_pin.errors import PmPinError

DATA = Path(__file__).resolve().parent / "data"
#: Robot -> (URDF, YAML) under tests/data (YAML None: robot.yaml beside the URDF): every
#: robot of the robots' tests, and the four-bar whose joints and links share names.
ROBOTS = {**FILES, "own/four_bar_shared": ("own/four_bar_shared/robot.urdf", None)}
#: robot_delta: from home, FK at QA6 landed in another assembly mode (1.76 mm away at the
#: effector) once FK at QA0 and QA5 had run before it (issue 22).
QA0 = np.array([-0.0549982, 0.1697506])
QA5 = np.array([-0.0415951, 0.2136880])
QA6 = np.array([-0.0727619, 0.1806504])

Call = Callable[[ChainModel], Any]


#: The backends under test (the core where it is built).
BACKENDS = [
    "python",
    pytest.param(
        "core", marks=pytest.mark.skipif(not available(), reason="the compiled core is not built")
    ),
]


def fresh(name: str, backend: str = "auto") -> ChainModel:
    """A model loaded now, on which nothing has run."""
    urdf, yml = ROBOTS[name]
    yaml_path = DATA / yml if yml else (DATA / urdf).parent / "robot.yaml"
    return ChainModel.from_files(DATA / urdf, yaml_path, meshes=False, backend=backend)


def answer(cm: ChainModel, call: Call) -> tuple[str, Any]:
    """("q", q) or ("refused", error type and message)."""
    try:
        return "q", np.array(call(cm))
    except (PmPinError, np.linalg.LinAlgError) as exc:
        return "refused", (type(exc).__name__, str(exc))


def same(a: tuple[str, Any], b: tuple[str, Any]) -> bool:
    if a[0] != b[0]:
        return False
    if a[0] == "q":
        return a[1].shape == b[1].shape and a[1].tobytes() == b[1].tobytes()  # bit for bit
    return bool(a[1] == b[1])


def _frame(cm: ChainModel) -> str:
    """The body frame of the last joint (a leg's end, a platform): the IK's output."""
    j = cm.model.njoints - 1
    return next(f.name for f in cm.model.frames if f.parentJoint == j and f.type == pin.BODY)


def calls(name: str) -> list[Call]:
    """FK and IK calls of ``name``: targets near home, guesses home and another solution.

    The arguments are data made once on a fresh model (targets, a second guess, poses).
    """
    cm = fresh(name)
    rng = np.random.default_rng(len(name) * 7919)  # hash() of a str is salted per run
    home = np.array(cm.q_home)
    qa_home = cm.actuated(home)
    step = np.array(
        [
            0.005
            if cm.model.joints[cm.model.getJointId(n)].shortname().startswith("JointModelP")
            else 0.05
            for n in cm.actuated_names
        ]
    )
    targets = [qa_home + step * rng.uniform(-1.0, 1.0, len(step)) for _ in range(4)]
    guesses = [home]
    try:
        guesses.append(fresh(name).fk(qa_home + 0.5 * step))
    except PmPinError:
        pass
    out: list[Call] = []
    for qa in targets:
        for g in guesses:
            out.append(lambda m, qa=qa, g=g: m.fk(qa, g))
    out.append(lambda m, qa=targets[0]: m.fk(qa, keep_mode=False))
    frame = _frame(cm)
    fid = cm._frame_id(frame)
    for qa in targets[:2]:
        try:
            q = fresh(name).fk(qa)
        except PmPinError:
            continue
        one = fresh(name)
        one.residual(q)
        M = pin.updateFramePlacement(one.model, one.data, fid)
        p, R = np.array(M.translation), np.array(M.rotation)
        for g in guesses:
            out.append(lambda m, p=p, R=R, g=g: m.ik(frame, p, R, g))
        out.append(lambda m, p=p: m.ik(frame, p))
    if name == "robot_delta":
        out += [lambda m, qa=qa: m.fk(qa, m.q_home) for qa in (QA0, QA5, QA6)]
    return out


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("name", list(ROBOTS))
def test_answers_do_not_depend_on_what_ran_before(name: str, backend: str) -> None:
    todo = calls(name)
    expected = [answer(fresh(name, backend), call) for call in todo]
    assert any(kind == "q" for kind, _ in expected), f"{name}: every call was refused"
    cm = fresh(name, backend)
    assert cm.backend == backend
    rng = np.random.default_rng(7)
    for order in (range(len(todo)), rng.permutation(len(todo)), rng.permutation(len(todo))):
        for k in order:
            got = answer(cm, todo[k])
            assert same(got, expected[k]), f"{name}: call {k} after others: {got} != {expected[k]}"


@pytest.mark.parametrize("backend", BACKENDS)
def test_robot_delta_keeps_the_mode_of_its_guess_whatever_ran_before(backend: str) -> None:
    """The sequence of issue 22: FK at QA0 and QA5 first, then FK at QA6, all from home."""
    alone = fresh("robot_delta", backend).fk(QA6)
    cm = fresh("robot_delta", backend)
    cm.fk(QA0, cm.q_home)
    cm.fk(QA5, cm.q_home)
    after = cm.fk(QA6, cm.q_home)
    assert after.tobytes() == alone.tobytes()
    # and that answer is the home branch continued: the tracked path from home, in fine
    # steps each from the last, ends there
    path = cm.actuated(cm.q_home) + np.linspace(0.0, 1.0, 41)[:, None] * (
        QA6 - cm.actuated(cm.q_home)
    )
    q = np.array(cm.q_home)
    for qa in path[1:]:
        q = cm.fk(qa, q)
    assert np.max(np.abs(q - alone)) < 1e-9


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_servo_owns_its_warm_start_and_agrees_with_the_model(backend: str) -> None:
    """A servo's answers follow the model's (each from the last solution) to the solver
    tolerance; the model's own answers are unchanged by the servo's calls."""
    cm = fresh("own/stewart", backend)
    path = cm.actuated(cm.q_home) + np.linspace(0.0, 0.02, 30)[:, None] * np.array(
        [1.0, -1.0, 0.5, 0.2, -0.3, 0.8]
    )
    reference = fresh("own/stewart", backend).fk(path[-1])
    servo = cm.servo()
    q_model = np.array(cm.q_home)
    for qa in path:
        q = servo.fk(qa)
        q_model = cm.fk(qa, q_model)
        assert np.max(np.abs(q - q_model)) < 1e-10
        assert servo.q.tobytes() == q.tobytes() and not servo.q.flags.writeable
    assert cm.fk(path[-1]).tobytes() == reference.tobytes()
    servo.reset()
    assert servo.q.tobytes() == cm.q_home.tobytes() and servo.warm.operator is None


@pytest.mark.parametrize("backend", BACKENDS)
def test_the_tracked_fk_refuses_a_path_through_a_singularity(backend: str) -> None:
    """The five-bar (idle DOF: no assembly sign) driven far past its reach from home: the
    straight actuated path meets a singularity, and FK says so instead of jumping."""
    cm = fresh("5bar_linkage", backend)
    assert cm.assembly_sign(cm.q_home) == 0
    far = cm.actuated(cm.q_home) + np.array([1.5, -1.5])
    with pytest.raises(PmPinError) as info:
        cm.fk(far)
    assert "meets a singularity" in str(info.value)
