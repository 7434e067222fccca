"""The compiled servo-loop kinematics (the LinuxCNC component's C, via ctypes) against
the Python closed form: the same poses to 1e-12 rad, the same refusals, and a clean
fallback where no C compiler is found.

Both stop at a 1e-15 m rod-length residual (the compiled one at 1e-12 mm)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import pm_pin
from pm_pin.psus.cbatch import batch_ik_kernel
from pm_pin.psus.compiled import compiled_kinematics
from pm_pin.rotations import angle_between, exp_so3
from pm_pin.trajectory import paper_motion


@pytest.fixture(scope="module")
def compiled(tmp_path_factory: pytest.TempPathFactory):  # type: ignore[no-untyped-def]
    import os

    os.environ["PM_PIN_CACHE_DIR"] = str(tmp_path_factory.mktemp("cache"))
    ck = compiled_kinematics()
    if ck is None:
        pytest.skip("no C compiler")
    return ck


def test_compiled_fk_agrees_with_python_along_the_paper_motion(compiled) -> None:  # type: ignore[no-untyped-def]
    mech = pm_pin.Mechanism()
    traj = paper_motion("xyz", samples=401)
    s = mech.ik(traj.R)
    prev_c = prev_p = traj.R[0]
    worst = 0.0
    for k in range(len(s)):
        prev_c = compiled.fk(s[k], prev_c)
        prev_p = mech.fk(s[k], prev_p)
        worst = max(worst, float(angle_between(prev_c, prev_p)))
        assert float(angle_between(prev_c, traj.R[k])) < 1e-12
    assert worst < 1e-12
    assert 1 <= compiled.iterations <= 5


def test_compiled_fk_agrees_on_random_warm_starts(compiled) -> None:  # type: ignore[no-untyped-def]
    mech = pm_pin.Mechanism()
    rng = np.random.default_rng(3)
    n = 0
    for _ in range(400):
        R = exp_so3(rng.normal(size=3) * 0.15)
        s, ok = mech.ik(R, on_unreachable="mask")
        rep = mech.singularity_report(R)
        home = mech.kinematics.home_det_sign
        if not ok or rep.type2_condition > 50 or int(rep.det_sign) != home:
            continue  # the C keeps the working mode (the home side of det K) only
        guess = exp_so3(rng.normal(size=3) * math.radians(0.5)) @ R
        assert float(angle_between(compiled.fk(s, guess), mech.fk(s, guess))) < 1e-12
        n += 1
    assert n > 200


def test_compiled_ik_and_refusals(compiled) -> None:  # type: ignore[no-untyped-def]
    mech = pm_pin.Mechanism()
    R = pm_pin.rotation_xyz(0.1, -0.05, 0.08)
    np.testing.assert_allclose(compiled.ik(R), mech.ik(R), atol=1e-15, rtol=0)
    with pytest.raises(pm_pin.NotAssemblable, match="off its rail"):
        compiled.fk([0.3, 0.1, 0.1], np.eye(3))
    with pytest.raises(ValueError, match="leg 3 cannot reach"):  # as the closed form says
        compiled.ik(pm_pin.rotation_xyz(1.2, 0.0, 0.0))


def test_servo_fk_uses_the_c_and_falls_back_without_a_compiler(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    mech = pm_pin.Mechanism()
    R = pm_pin.rotation_xyz(0.05, 0.02, -0.03)
    s = mech.ik(R)
    if mech.servo_backend == "c":
        assert float(angle_between(mech.servo_fk(s, np.eye(3)), R)) < 1e-12
    # no compiler: the library cannot be built, and servo_fk runs the Python FK
    assert compiled_kinematics(pm_pin.MechanismParams.from_mm(L=281.0), "/nonexistent/cc") is None
    fallback = pm_pin.Mechanism(pm_pin.MechanismParams.from_mm(L=281.0))
    monkeypatch.setenv("CC", "/nonexistent/cc")
    monkeypatch.setenv("PATH", "/nonexistent")
    assert fallback.servo_backend == "python"
    s2 = fallback.ik(R)
    assert float(angle_between(fallback.servo_fk(s2, np.eye(3)), R)) < 1e-12


def test_batch_ik_kernel_falls_back_without_a_compiler() -> None:
    assert batch_ik_kernel("/nonexistent/cc") is None  # the numpy batch IK then runs
    assert pm_pin.Mechanism().kinematics.batch_backend in {"c", "numpy"}


@pytest.mark.parametrize("path", ["python", "compiled"])
def test_a_servo_loop_keeps_its_poses_rotations_and_exact(
    path: str, request: pytest.FixtureRequest
) -> None:
    """50,000 chained single-pose FK calls (each pose the next guess) along the paper's
    motion, forth and back, by the Python FK and the compiled one: every pose is a
    rotation to 1e-13 and the IK's input to 1e-12 rad. Without the re-orthonormalisation
    the Newton steps' rounding shrank the columns by ~2e-17 a call (~1e-12 here, 3e-12
    after 2e5 calls: a guess refused as no rotation after about a day at 1 kHz)."""
    mech = pm_pin.Mechanism()
    fk = mech.fk if path == "python" else request.getfixturevalue("compiled").fk
    R = paper_motion("xyz", samples=1001).R
    s = mech.ik(R)
    order = np.concatenate([np.arange(len(s)), np.arange(len(s))[::-1]])
    prev = R[0]
    worst_rot = worst_pose = 0.0
    for _ in range(25):
        for k in order:
            prev = fk(s[k], prev)
            worst_pose = max(worst_pose, float(angle_between(prev, R[k])))
        worst_rot = max(worst_rot, float(np.abs(prev.T @ prev - np.eye(3)).max()))
    assert worst_rot < 1e-13
    assert worst_pose < 1e-12
