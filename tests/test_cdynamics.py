"""The compiled one-motion kernel of the inverse dynamics (pm_pin.core.psus, C in
pm_pin/core/pmc_psus.c) against finite differences of its own q (the rates) and against
the numpy batch kernel: the same q, v, a to 1e-12, the same forces, the same refusals
(where the C hands the motion back), and the "python" backend giving the same."""

from __future__ import annotations

import math

import numpy as np
import pytest

import pm_pin
from pm_pin.core import psus as cpsus
from pm_pin.psus.dynamics import _FLOATS, Dynamics, RailFriction
from pm_pin.rotations import tilt_torsion
from pm_pin.trajectory import paper_motion

#: pmc_psus.h's PMC_PSUS_MOTION_* codes
MOTION_CODES = {"LEG": 3, "KAPPA": 5, "NOT_ROTATION": 1, "NOT_FINITE": 2}


@pytest.fixture(scope="module")
def dyn() -> Dynamics:
    if not cpsus.available():
        pytest.skip(f"no compiled core: {cpsus.reason()}")
    d = pm_pin.Mechanism(backend="c").dynamics()
    assert d.backend == "c"
    return d


@pytest.fixture(scope="module")
def ref() -> Dynamics:
    d = pm_pin.Mechanism(backend="python").dynamics()
    assert d.backend == "python"
    return d


def _python_forces(d: Dynamics, R, w, wd, fr=None):  # type: ignore[no-untyped-def]
    """The one-motion forces by the "python" backend (None where it would refuse)."""
    try:
        return d.inverse_dynamics(R, w, wd, fr)
    except pm_pin.errors.PmPinError:
        return None


def _motions(n: int, seed: int):  # type: ignore[no-untyped-def]
    rng = np.random.default_rng(seed)
    for _ in range(n):
        R = tilt_torsion(rng.uniform(0, 2 * np.pi), rng.uniform(0, 0.5), rng.uniform(-0.4, 0.4))
        yield R, rng.normal(size=3), 5.0 * rng.normal(size=3)


def test_the_c_kernels_state_is_the_batch_kernels(dyn: Dynamics, ref: Dynamics) -> None:
    """q, v, a (all nv coordinates) and sdot of 300 random motions, by the C kernel and by
    the numpy batch kernel (motion_state, the reference): to 1e-12 of each group's
    largest entry; the C hands back exactly the motions the batch refuses."""
    ck = dyn._motion_kernel()
    assert ck is not None
    nv = dyn.nv
    n = 0
    for R, w, wd in _motions(300, 5):
        code = ck.motion(R, w, wd)
        try:
            st = ref.motion_state(R, w, wd)
        except pm_pin.errors.PmPinError:
            assert code != 0
            continue
        assert code == 0
        qva, out = ck.state()
        for name, got, want in (
            ("q", qva[:nv], st.q[0]),
            ("v", qva[nv : 2 * nv], st.v[0]),
            ("a", qva[2 * nv :], st.a[0]),
            ("sdot", out[7:10], st.sdot[0]),
        ):
            assert np.max(np.abs(got - want)) <= 1e-12 * np.max(np.abs(want)), name
        n += 1
    assert n >= 200


def test_the_c_kernels_rates_are_its_coordinates_derivatives(dyn: Dynamics) -> None:
    """An oracle independent of the kernel's formulas: along a smooth motion, v is the
    central difference of q and a that of v (to the differences' own error)."""
    ck = dyn._motion_kernel()
    assert ck is not None
    traj = paper_motion("xyz", samples=4001, profile="smooth")
    dt = float(traj.t[1] - traj.t[0])
    nv = dyn.nv
    q, v, a = [], [], []
    for k in range(1800, 1803):
        assert ck.motion(traj.R[k], traj.omega[k], traj.omega_dot[k]) == 0
        qva = ck.state()[0]
        q.append(qva[:nv])
        v.append(qva[nv : 2 * nv])
        a.append(qva[2 * nv :])
    dq = (q[2] - q[0]) / (2 * dt)
    dv = (v[2] - v[0]) / (2 * dt)
    assert np.max(np.abs(dq - v[1])) <= 1e-5 * np.max(np.abs(v[1]))
    assert np.max(np.abs(dv - a[1])) <= 1e-4 * np.max(np.abs(a[1]))


def test_the_c_kernels_forces_are_the_pythons(dyn: Dynamics, ref: Dynamics) -> None:
    """Forces of 300 random motions with and without rail friction, by the C kernel and
    by the Python one: to 1e-12 of the largest force."""
    fr = RailFriction(viscous=3.0, coulomb=1.5)
    n = 0
    for R, w, wd in _motions(300, 9):
        for friction in (None, fr):
            want = _python_forces(ref, R, w, wd, friction)
            if want is None:
                continue
            got = dyn.inverse_dynamics(R, w, wd, friction)
            assert np.max(np.abs(got - want)) <= 1e-12 * np.max(np.abs(want))
            n += 1
    assert n >= 400
    # at rest: the static forces, omega and omega_dot given as the scalar 0
    R = tilt_torsion(0.3, 0.2, 0.1)
    want = _python_forces(ref, R, 0, 0.0)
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


def test_refused_motions_go_back_to_python_and_raise_its_errors(
    dyn: Dynamics, ref: Dynamics
) -> None:
    """Off a rail, at and near the type II singularity, not a rotation, a NaN rate, a
    list for omega: the C returns its code and the error is the Python path's, word for
    word. Near the singularity the exact cond(K) decides where the cheap bound cannot,
    both ways."""
    ck = dyn._motion_kernel()
    assert ck is not None
    w, wd = np.array([0.3, -0.2, 0.5]), np.array([1.0, 2.0, -1.0])
    lo = _type2_singularity(dyn)
    cases = [
        (tilt_torsion(0.0, 1.2, 0.0), w, wd, "LEG"),  # far outside the reach
        (tilt_torsion(0.0, 0.0, lo), w, wd, "KAPPA"),
        (2.0 * np.eye(3), w, wd, "NOT_ROTATION"),
        (np.eye(3), np.array([np.nan, 0.0, 0.0]), wd, "NOT_FINITE"),
        (np.eye(3), w, np.array([0.0, np.inf, 0.0]), "NOT_FINITE"),
        (np.eye(3), [0.1, 0.2], wd, ""),  # not a float (3,) array: the batch path
        (np.eye(3), 0.5, wd, ""),
    ]
    for R, wi, wdi, name in cases:
        if name:
            assert ck.motion(R, wi, wdi) == MOTION_CODES[name], name
        assert _refusal(dyn, R, wi, wdi) == _refusal(ref, R, wi, wdi), name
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


def test_the_python_backend_runs_the_scalar_kernel_with_the_same_forces(
    dyn: Dynamics, ref: Dynamics
) -> None:
    fr = RailFriction(viscous=3.0, coulomb=1.5)
    n = 0
    for R, w, wd in _motions(40, 13):
        try:
            want = dyn.inverse_dynamics(R, w, wd, fr)
        except pm_pin.errors.PmPinError:
            continue
        assert ref._inverse_dynamics_one(R, w, wd, fr) is not None  # the scalar path ran
        got = ref.inverse_dynamics(R, w, wd, fr)
        assert np.max(np.abs(got - want)) <= 1e-12 * np.max(np.abs(want))
        n += 1
    assert n > 30
