"""The compiled core's 3-PSU/S kernel (pm_pin/core/pmc_psus.c) against independent
oracles and against the numpy reference: the FK against the IK round trip, the two
backends to 1e-12 rad, the public backend switch, and a build that matches its sources."""

from __future__ import annotations

import math

import numpy as np
import pytest

import pm_pin
from pm_pin.core import psus as cpsus
from pm_pin.rotations import angle_between, exp_so3
from pm_pin.trajectory import paper_motion

BACKENDS = ["c", "python"]


def _mech(backend: str) -> pm_pin.Mechanism:
    if backend == "c" and not cpsus.available():
        pytest.skip(f"no compiled core: {cpsus.reason()}")
    return pm_pin.Mechanism(backend=backend)


@pytest.mark.parametrize("backend", BACKENDS)
def test_servo_fk_along_the_paper_motion_is_the_ik_round_trip(backend: str) -> None:
    """The oracle is the closed-form IK: each travel set is the IK of a known pose, and
    the servo FK from the previous pose must give that pose back."""
    mech = _mech(backend)
    traj = paper_motion("xyz", samples=401)
    s = mech.ik(traj.R)
    prev = traj.R[0]
    for k in range(len(s)):
        prev = mech.servo_fk(s[k], prev)
        assert float(angle_between(prev, traj.R[k])) < 1e-12
    assert mech.backend == backend


def test_the_backends_agree_on_random_warm_starts() -> None:
    c, py = _mech("c"), _mech("python")
    rng = np.random.default_rng(3)
    n = 0
    for _ in range(300):
        R = exp_so3(rng.normal(size=3) * 0.15)
        s, ok = c.ik(R, on_unreachable="mask")
        if not ok:
            continue
        guess = exp_so3(rng.normal(size=3) * math.radians(2.0)) @ R
        try:
            Rc = c.fk(s, guess)
        except pm_pin.AssemblyModeChange as exc:
            with pytest.raises(pm_pin.AssemblyModeChange) as info:
                py.fk(s, guess)
            assert info.value.reason == exc.reason
            continue
        assert float(angle_between(Rc, py.fk(s, guess))) < 1e-12
        # the pose closes the legs at s (the IK on its own branches gives s back)
        branch = c.singularity_report(Rc, s).branch
        np.testing.assert_allclose(c.ik(Rc, branch), s, atol=1e-12, rtol=0)
        n += 1
    assert n > 200
    # the batch: one call of the kernel for all, the numpy Newton for the reference
    Rs = exp_so3(rng.normal(size=(500, 3)) * 0.15)
    s, ok = c.ik(Rs, on_unreachable="mask")
    ok[ok] = c.singularity_report(Rs[ok]).type2_condition < 50.0  # clear of type II
    G = exp_so3(rng.normal(size=(int(ok.sum()), 3)) * 0.005) @ Rs[ok]
    np.testing.assert_allclose(c.fk(s[ok], G), py.fk(s[ok], G), atol=1e-12, rtol=0)
    assert float(np.max(angle_between(c.fk(s[ok], G), Rs[ok]))) < 1e-12


@pytest.mark.parametrize("backend", BACKENDS)
def test_fk_all_finds_the_pose_its_travels_came_from(backend: str) -> None:
    mech = _mech(backend)
    rng = np.random.default_rng(5)
    for _ in range(40):
        R = exp_so3(rng.normal(size=3) * 0.2)
        s, ok = mech.ik(R, on_unreachable="mask")
        if not ok:
            continue
        modes = mech.fk_all(s)
        assert min(float(angle_between(m.R, R)) for m in modes) < 1e-12
        assert all(m.residual_m < 1e-12 for m in modes)


def test_the_backend_switch_is_public_and_refuses_c_without_the_core(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    assert pm_pin.Mechanism(backend="python").backend == "python"
    assert pm_pin.Mechanism().backend == ("c" if cpsus.available() else "python")
    with pytest.raises(pm_pin.InvalidArgument, match="backend"):
        pm_pin.Mechanism(backend="fortran")  # type: ignore[arg-type]
    monkeypatch.setattr(cpsus, "available", lambda: False)
    monkeypatch.setattr(cpsus, "reason", lambda: "not built (test)")
    with pytest.raises(pm_pin.InvalidArgument, match="not built"):
        pm_pin.Mechanism(backend="c")
    fallback = pm_pin.Mechanism()  # auto: numpy, with the same answers
    assert fallback.backend == "python" and fallback.dynamics().backend == "python"
    R = pm_pin.rotation_xyz(0.05, 0.02, -0.03)
    assert float(angle_between(fallback.servo_fk(fallback.ik(R), np.eye(3)), R)) < 1e-12


def test_the_build_is_of_the_sources_beside_it() -> None:
    """The extension carries the hash of pmc_psus.c/.h it was built from; where the
    sources beside the bindings differ the kernel is rebuilt from them (so an edited or
    mutated source takes effect), else the build is used as it is."""
    if not cpsus.available():
        pytest.skip(f"no compiled core: {cpsus.reason()}")
    import ctypes

    from pm_pin.core import _lib

    lib = _lib.library()
    assert lib is not None
    fn = lib.pmc_psus_source_hash
    fn.restype = ctypes.c_char_p
    built = fn().decode()
    assert len(built) == 64
    if built == cpsus.source_hash():
        assert cpsus.library() is lib
    else:  # an edited tree: the kernel in use is a fresh build of the sources
        assert cpsus.library() is not lib


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_servo_loop_keeps_its_poses_rotations_and_exact(backend: str) -> None:
    """Chained single-pose FK calls (each pose the next guess) along the paper's motion,
    forth and back: every pose is a rotation to 1e-13 and the IK's input to 1e-12 rad.
    Without the re-orthonormalisation the Newton steps' rounding shrank the columns by
    ~2e-17 a call (~1e-12 after 50,000 calls, 3e-12 after 2e5: a guess refused as no
    rotation after about a day at 1 kHz)."""
    mech = _mech(backend)
    R = paper_motion("xyz", samples=1001).R
    s = mech.ik(R)
    order = np.concatenate([np.arange(len(s)), np.arange(len(s))[::-1]])
    prev = R[0]
    worst_rot = worst_pose = 0.0
    for _ in range(25 if backend == "c" else 2):
        for k in order:
            prev = mech.servo_fk(s[k], prev)
            worst_pose = max(worst_pose, float(angle_between(prev, R[k])))
        worst_rot = max(worst_rot, float(np.abs(prev.T @ prev - np.eye(3)).max()))
    assert worst_rot < 1e-13
    assert worst_pose < 1e-12
