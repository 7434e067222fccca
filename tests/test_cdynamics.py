"""The compiled one-motion kernel of the inverse dynamics (pm_pin.psus.cdynamics) against
the Python kernel it replaces: the same q, v, a, E^-1, sdot, W_k and U-joint factors to
1e-12, the same forces, the same refusals (where the C hands the motion back), and a
clean fallback where no C compiler is found."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest

import pm_pin
from pm_pin.psus import cdynamics
from pm_pin.psus.cdynamics import MOTION_CODES, compiled_motion
from pm_pin.psus.dynamics import _FLOATS, Dynamics, RailFriction
from pm_pin.rotations import tilt_torsion


@pytest.fixture(scope="module")
def dyn(tmp_path_factory: pytest.TempPathFactory) -> Dynamics:
    os.environ["PM_PIN_CACHE_DIR"] = str(tmp_path_factory.mktemp("cache"))
    d = pm_pin.Mechanism().dynamics()
    if d.motion_backend != "c":
        pytest.skip("no C compiler")
    return d


def _python_forces(d: Dynamics, R, w, wd, fr=None):  # type: ignore[no-untyped-def]
    """The one-motion forces by the Python kernel (the compiled one set aside)."""
    ck = d._cmotion
    d._cmotion = None
    try:
        return d._inverse_dynamics_one(R, w, wd, fr)
    finally:
        d._cmotion = ck


def _motions(n: int, seed: int):  # type: ignore[no-untyped-def]
    rng = np.random.default_rng(seed)
    for _ in range(n):
        R = tilt_torsion(rng.uniform(0, 2 * np.pi), rng.uniform(0, 0.5), rng.uniform(-0.4, 0.4))
        yield R, rng.normal(size=3), 5.0 * rng.normal(size=3)


def test_the_c_kernel_gives_the_python_kernels_state(dyn: Dynamics) -> None:
    """q, v, a (all nv coordinates), E^-1, sdot, W_k and the U-joint factors of 300 random
    motions: each group to 1e-12 of its largest entry (the C is the Python's expressions
    in the same order, so in practice to the bit), and the C hands back exactly the
    motions the Python kernel refuses."""
    ck = dyn._cmotion
    assert ck is not None
    n = 0
    for R, w, wd in _motions(300, 5):
        want = dyn._state_one(R.tolist(), w.tolist(), wd.tolist())
        code = ck.motion(R, w, wd)
        if want is None:
            assert code != 0
            continue
        assert code == 0
        got = ck.state()
        names = ("q", "v", "a", "Einv", "sdot", "W", "ufac")
        for name, g, p in zip(names, got, want, strict=True):
            g, p = np.asarray(g, dtype=float), np.asarray(p, dtype=float)
            assert g.shape == p.shape, name
            scale = np.max(np.abs(p))
            assert scale > 0.0, name
            assert np.max(np.abs(g - p)) <= 1e-12 * scale, name
        n += 1
    assert n >= 200


def test_the_c_kernels_forces_are_the_pythons(dyn: Dynamics) -> None:
    """Forces of 300 random motions with and without rail friction, by the C kernel and
    by the Python one: to 1e-12 of the largest force."""
    fr = RailFriction(viscous=3.0, coulomb=1.5)
    n = 0
    for R, w, wd in _motions(300, 9):
        for friction in (None, fr):
            want = _python_forces(dyn, R, w, wd, friction)
            if want is None:
                continue
            assert dyn._cmotion is not None and dyn._cmotion.motion(R, w, wd) == 0
            got = dyn.inverse_dynamics(R, w, wd, friction)
            assert np.max(np.abs(got - want)) <= 1e-12 * np.max(np.abs(want))
            n += 1
    assert n >= 400
    # at rest: the static forces, omega and omega_dot given as the scalar 0
    R = tilt_torsion(0.3, 0.2, 0.1)
    want = _python_forces(dyn, R, 0, 0.0)
    got = dyn.inverse_dynamics(R)
    assert np.max(np.abs(got - want)) <= 1e-12 * np.max(np.abs(want))


def _refusal(d: Dynamics, R, w, wd) -> tuple[type, str]:  # type: ignore[no-untyped-def]
    with pytest.raises(Exception) as info:  # any error: type and words compared below
        d.inverse_dynamics(R, w, wd)
    return type(info.value), str(info.value)


def _type2_singularity(dyn: Dynamics) -> float:
    """The torsion [rad] of the type II singularity near -13.78 deg (det K changes sign)."""
    kin = dyn.kinematics

    def sign(torsion: float) -> int:
        return int(kin.singularity_report(tilt_torsion(0.0, 0.0, torsion)).det_sign)

    lo, hi = 0.0, -0.5
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if sign(mid) == sign(0.0) else (lo, mid)
    return lo


def test_refused_motions_go_back_to_python_and_raise_its_errors(dyn: Dynamics) -> None:
    """Off a rail, at and near the type II singularity, not a rotation, a NaN rate, a
    list for omega: the C returns its code and the error is the Python path's, word for
    word. Near the singularity the exact cond(K) decides where the cheap bound cannot,
    both ways."""
    ck = dyn._cmotion
    assert ck is not None
    w, wd = np.array([0.3, -0.2, 0.5]), np.array([1.0, 2.0, -1.0])
    lo = _type2_singularity(dyn)
    cases = [
        (tilt_torsion(0.0, 1.2, 0.0), w, wd, "LEG"),  # far outside the reach
        (tilt_torsion(0.0, 0.0, lo), w, wd, "KAPPA"),
        (2.0 * np.eye(3), w, wd, "NOT_ROTATION"),
        (np.eye(3), np.array([np.nan, 0.0, 0.0]), wd, "NOT_FINITE"),
        (np.eye(3), w, np.array([0.0, np.inf, 0.0]), "NOT_FINITE"),
        (np.eye(3), [0.1, 0.2], wd, "INPUT_TYPE"),
        (np.eye(3), 0.5, wd, "INPUT_TYPE"),
    ]
    for R, wi, wdi, name in cases:
        assert ck.motion(R, wi, wdi) == MOTION_CODES[name], name
        got = _refusal(dyn, R, wi, wdi)
        dyn._cmotion = None
        try:
            assert _refusal(dyn, R, wi, wdi) == got, name
        finally:
            dyn._cmotion = ck
    # a hair from the singularity: the bound |K|_F^3 / |det K| fails, cond(K) decides
    kmax = dyn._sf_kmax
    accepted = refused = 0
    for off in np.geomspace(1e-9, 1e-3, 60):
        R = tilt_torsion(0.0, 0.0, lo + off)
        legs = dyn._legs_stage(_FLOATS, tuple(R.ravel().tolist()))
        K = np.array([leg[7:10] for leg in legs])
        fro2 = float(np.sum(K * K))
        if not fro2 * math.sqrt(fro2) > kmax * abs(float(np.linalg.det(K))):
            continue
        ok = dyn._state_one(R.tolist(), w.tolist(), wd.tolist()) is not None
        assert (ck.motion(R, w, wd) == 0) == ok
        accepted += ok
        refused += not ok
    assert accepted > 0 and refused > 0


def test_without_a_compiler_the_python_kernel_gives_the_same_forces(
    dyn: Dynamics, monkeypatch: pytest.MonkeyPatch
) -> None:
    # the build fails: None
    assert compiled_motion(dyn._motion_constants(), dyn._sf_qva, "/nonexistent/cc") is None
    monkeypatch.setattr(cdynamics, "find_compiler", lambda compiler=None: None)
    plain = pm_pin.Mechanism().dynamics()
    assert plain.motion_backend == "python"
    fr = RailFriction(viscous=3.0, coulomb=1.5)
    n = 0
    for R, w, wd in _motions(40, 13):
        try:
            want = dyn.inverse_dynamics(R, w, wd, fr)
        except pm_pin.errors.PmPinError:
            continue
        assert plain._inverse_dynamics_one(R, w, wd, fr) is not None  # the scalar path ran
        got = plain.inverse_dynamics(R, w, wd, fr)
        assert np.max(np.abs(got - want)) <= 1e-12 * np.max(np.abs(want))
        n += 1
    assert n > 30
