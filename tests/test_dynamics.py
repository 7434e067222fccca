"""Constrained dynamics: three independent physics checks and the forward simulation.

(a) static forces = gradient of the potential energy with respect to the
slider travels, from the closed-form FK by finite differences (virtual work);
(b) sum f_i ds_i/dt = d(T + V)/dt along a trajectory (power balance, with
Pinocchio's energy functions); (c) the forces fed to pin.constraintDynamics
give back the trajectory's accelerations.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import pm_pin
from pm_pin.psus.dynamics import RailFriction
from pm_pin.rotations import rotation_xyz, tilt_torsion
from pm_pin.trajectory import paper_motion

G = 9.81


def _potential(mech: pm_pin.Mechanism, s: np.ndarray, guess: np.ndarray) -> float:
    """Potential energy [J] from the closed-form FK and the body masses of the params."""
    p = mech.params
    g = mech.geometry
    R = mech.fk(s, guess=guess)
    m_plat = p.platform_mass + p.payload_mass
    com = p.payload_mass * np.asarray(p.payload_com) / m_plat  # platform disc centred on O1
    z_plat = (g.center + R @ com)[2]
    A = g.platform_points(R)
    C = g.slider_points(s)
    z_rods = 0.5 * (A[:, 2] + C[:, 2])
    return G * (m_plat * z_plat + p.rod_mass * z_rods.sum() + p.slider_mass * C[:, 2].sum())


@pytest.mark.parametrize("angles_deg", [(0, 0, 0), (10, 10, 10), (-8, 5, 20), (12, -6, -4)])
def test_static_forces_are_the_potential_gradient(angles_deg) -> None:
    mech = pm_pin.Mechanism(pm_pin.MechanismParams(payload_com=(0.02, -0.01, 0.06)))
    R0 = rotation_xyz(*np.radians(angles_deg))
    s0 = mech.ik(R0)
    f = mech.inverse_dynamics(R0)
    h = 1e-6
    grad = []
    for k in range(3):
        e = np.zeros(3)
        e[k] = h
        grad.append((_potential(mech, s0 + e, R0) - _potential(mech, s0 - e, R0)) / (2 * h))
    assert np.allclose(f, grad, rtol=1e-6, atol=1e-6)


def _payload_forces(mech: pm_pin.Mechanism, mass: float, R, omega, omega_dot) -> np.ndarray:
    """Slider forces [N] that carry the payload cube alone, by Newton-Euler about O1.

    A uniform cube of side a = 50 mm and mass m centred at c (platform frame) has, about
    O1, the inertia m a^2 / 6 I + m (|c|^2 I - c c^T); the torque about O1 that moves it
    is tau = I_O omega' + omega x I_O omega + m g (R c) x e_z; by virtual power
    f . ds/dt = tau . omega with ds/dt = J omega, so f = J^-T tau.
    """
    c = np.asarray(mech.params.payload_com, dtype=float)
    a = 0.05
    I_body = mass * a**2 / 6 * np.eye(3) + mass * (c @ c * np.eye(3) - np.outer(c, c))
    out = []
    for Rk, w, wd in zip(R, omega, omega_dot, strict=True):
        I_O = Rk @ I_body @ Rk.T
        tau = I_O @ wd + np.cross(w, I_O @ w) + mass * G * np.cross(Rk @ c, [0.0, 0.0, 1.0])
        out.append(np.linalg.solve(mech.jacobian(Rk).T, tau))
    return np.array(out)


def test_payload_changes_the_static_forces() -> None:
    R = tilt_torsion(0.3, 0.2, 0.1)
    light = pm_pin.Mechanism(pm_pin.MechanismParams(payload_mass=0.0)).inverse_dynamics(R)
    heavy_mech = pm_pin.Mechanism(pm_pin.MechanismParams(payload_mass=5.0))
    heavy = heavy_mech.inverse_dynamics(R)
    assert np.max(np.abs(heavy - light)) > 1.0
    zero = np.zeros((1, 3))
    want = _payload_forces(heavy_mech, 5.0, R[None], zero, zero)[0]
    np.testing.assert_allclose(heavy - light, want, rtol=1e-9, atol=1e-12)


def test_payload_forces_along_a_motion_by_newton_euler() -> None:
    traj = paper_motion("xyz", amplitude_deg=12, duration_s=0.4, samples=41, profile="smooth")
    light = pm_pin.Mechanism(pm_pin.MechanismParams(payload_mass=0.0))
    heavy = pm_pin.Mechanism(pm_pin.MechanismParams(payload_mass=5.0))
    f_light = light.dynamics().trajectory_forces(traj).force
    f_heavy = heavy.dynamics().trajectory_forces(traj).force
    want = _payload_forces(heavy, 5.0, traj.R, traj.omega, traj.omega_dot)
    static = _payload_forces(heavy, 5.0, traj.R, 0 * traj.omega, 0 * traj.omega_dot)
    assert np.max(np.abs(want - static)) > 0.1  # the payload's inertia matters here
    np.testing.assert_allclose(f_heavy - f_light, want, rtol=1e-9, atol=1e-9)


@pytest.fixture(scope="module")
def smooth_run():
    mech = pm_pin.Mechanism()
    traj = paper_motion("xyz", amplitude_deg=15, duration_s=0.5, samples=2001, profile="smooth")
    prof = mech.dynamics().trajectory_forces(traj)
    return mech, traj, prof


def test_power_balance(smooth_run) -> None:
    mech, traj, prof = smooth_run
    dyn = mech.dynamics()
    st = dyn.motion_state(traj.R, traj.omega, traj.omega_dot)
    model, data = dyn.model, dyn.model.createData()
    energy = np.array(
        [
            pin.computeKineticEnergy(model, data, q, v) + pin.computePotentialEnergy(model, data, q)
            for q, v in zip(st.q, st.v, strict=True)
        ]
    )
    dE = np.gradient(energy, traj.t)
    power = np.sum(prof.force * prof.sdot, axis=1)
    inner = slice(5, -5)
    assert np.max(np.abs(power)) > 0.05  # a motion that does real work
    assert np.allclose(power[inner], dE[inner], atol=1e-4 * np.max(np.abs(power)))


def test_forces_reproduce_the_accelerations(smooth_run) -> None:
    mech, traj, prof = smooth_run
    dyn = mech.dynamics()
    st = dyn.motion_state(traj.R, traj.omega, traj.omega_dot)
    for k in (100, 700, 1000, 1500):
        a = dyn.forward_dynamics(st.q[k], st.v[k], prof.force[k])
        assert np.allclose(a, st.a[k], rtol=1e-7, atol=1e-7 * np.max(np.abs(st.a[k])) + 1e-9)


def test_inertia_matters_at_speed(smooth_run) -> None:
    mech, traj, prof = smooth_run
    static = mech.inverse_dynamics(traj.R)
    assert np.max(np.abs(prof.force - static)) > 0.1


def test_friction_adds_to_the_force() -> None:
    mech = pm_pin.Mechanism()
    traj = paper_motion("x", samples=51, profile="smooth")
    dyn = mech.dynamics()
    base = dyn.trajectory_forces(traj)
    fr = RailFriction(viscous=20.0, coulomb=1.5)
    with_fr = dyn.trajectory_forces(traj, fr)
    expected = 20.0 * base.sdot + 1.5 * np.sign(base.sdot)
    assert np.allclose(with_fr.force - base.force, expected)


def test_inverse_dynamics_adds_rail_friction_at_the_slider_rates() -> None:
    mech = pm_pin.Mechanism()
    R = rotation_xyz(np.radians([3.0, -8.0]), 0.1, 0.05)
    omega = np.array([[0.2, -0.1, 0.3], [-0.3, 0.05, -0.2]])
    fr = RailFriction(viscous=25.0, coulomb=1.5)
    sdot = np.einsum("nij,nj->ni", mech.jacobian(R), omega)  # ds/dt = J omega
    assert np.all(sdot != 0.0) and np.any(sdot < 0.0) and np.any(sdot > 0.0)
    bare = mech.inverse_dynamics(R, omega, 0.0 * omega)
    got = mech.inverse_dynamics(R, omega, 0.0 * omega, friction=fr) - bare
    np.testing.assert_allclose(got, 25.0 * sdot + 1.5 * np.sign(sdot), rtol=1e-12, atol=1e-12)


def test_batches_and_single_poses_agree() -> None:
    mech = pm_pin.Mechanism()
    R = rotation_xyz(np.radians(np.linspace(-5, 5, 6)).reshape(2, 3), 0.1, 0.0)
    f = mech.inverse_dynamics(R, omega=[0.1, 0.0, 0.2])
    assert f.shape == (2, 3, 3)
    assert np.allclose(f[1, 2], mech.inverse_dynamics(R[1, 2], omega=[0.1, 0.0, 0.2]))


def test_simulation_holds_a_pose_under_its_static_forces() -> None:
    mech = pm_pin.Mechanism()
    R0 = rotation_xyz(0.1, -0.05, 0.08)
    f0 = mech.inverse_dynamics(R0)
    res = mech.dynamics().simulate(0.2, dt=1e-3, slider_force=lambda t, q, v: f0, R0=R0)
    Rs = res.rotations()
    assert pm_pin.rotations.angle_between(Rs[-1], R0) < 1e-6
    assert res.max_drift < 1e-9


def test_simulation_under_steppers_tracks_the_command() -> None:
    from pm_pin.drive import Drive
    from pm_pin.machine import simulate_drive

    mech = pm_pin.Mechanism()
    traj = paper_motion("xyz", amplitude_deg=5, duration_s=0.5, samples=501, profile="smooth")
    s_ref = mech.ik(traj.R)

    def command(t: float) -> np.ndarray:
        return np.array([np.interp(t, traj.t, s_ref[:, i]) for i in range(3)])

    res = simulate_drive(mech, command, 0.6, Drive(), dt=5e-4)
    # the rotors lag by a fraction of a step; the platform ends at the commanded pose
    assert np.max(np.abs(res.travels()[-1] - s_ref[-1])) < 2e-5
    assert not any(res.lost_steps)
    assert res.max_drift < 1e-6


def test_scalar_omega_must_be_zero() -> None:
    mech = pm_pin.Mechanism()
    with pytest.raises(ValueError, match="scalar 0"):
        mech.inverse_dynamics(np.eye(3), omega=0.5)
    with pytest.raises(ValueError, match=r"\(\.\.\., 3\)"):
        mech.inverse_dynamics(np.eye(3), omega=[0.1, 0.2])


def test_single_motions_take_the_scalar_path_and_agree_with_the_batch() -> None:
    """One (R, omega, omega_dot) goes through plain-float code; it must give the batch's
    forces (the batch path is the one the independent checks above test)."""
    mech = pm_pin.Mechanism()
    dyn = mech.dynamics()
    rng = np.random.default_rng(7)
    fr = RailFriction(viscous=3.0, coulomb=1.5)
    n = 0
    for _ in range(200):
        R = tilt_torsion(rng.uniform(0, 2 * np.pi), rng.uniform(0, 0.5), rng.uniform(-0.4, 0.4))
        w, wd = rng.normal(size=3), 5.0 * rng.normal(size=3)
        try:
            batch = dyn.inverse_dynamics(R[None], w[None], wd[None], fr)[0]
        except pm_pin.errors.PmPinError:
            continue
        assert dyn._inverse_dynamics_one(R, w, wd, fr) is not None  # the scalar path ran
        single = dyn.inverse_dynamics(R, w, wd, fr)
        assert np.allclose(single, batch, rtol=1e-9, atol=1e-9)
        # the same sums in another order: to rounding of the largest force
        assert np.max(np.abs(single - batch)) <= 1e-12 * np.max(np.abs(batch))
        n += 1
    assert n > 150


def test_single_motion_at_a_type2_singularity_is_refused_as_in_a_batch() -> None:
    """A torsion about z crosses a type II singularity near -13.78 deg (det K changes
    sign): there, and a hair from it, the scalar path must refuse as the batch does."""
    mech = pm_pin.Mechanism()
    dyn = mech.dynamics()
    kin = mech.kinematics

    def pose(torsion: float) -> np.ndarray:
        return tilt_torsion(0.0, 0.0, torsion)

    def sign(torsion: float) -> int:
        return int(kin.singularity_report(pose(torsion)).det_sign)

    lo, hi = 0.0, -0.5
    assert sign(lo) != sign(hi)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if sign(mid) == sign(0.0) else (lo, mid)
    assert np.degrees(lo) == pytest.approx(-13.78, abs=0.01)
    for torsion in (lo, hi):
        with pytest.raises(pm_pin.errors.SingularConfiguration, match="type II"):
            dyn.inverse_dynamics(pose(torsion))
        with pytest.raises(pm_pin.errors.SingularConfiguration, match="type II"):
            dyn.inverse_dynamics(pose(torsion)[None])
    # a degree away both answer, and agree
    R = pose(lo + np.radians(1.0))
    assert np.allclose(dyn.inverse_dynamics(R), dyn.inverse_dynamics(R[None])[0], rtol=1e-9)


def test_simulation_start_by_the_scalar_kernel_is_the_batch_configuration() -> None:
    """The simulation starts from the scalar kernel's q at R0 (the batch path's
    motion_state where that refuses): the same configuration, and the same refusals."""
    mech = pm_pin.Mechanism()
    dyn = mech.dynamics()
    rng = np.random.default_rng(11)
    n = 0
    for _ in range(60):
        R = tilt_torsion(rng.uniform(0, 2 * np.pi), rng.uniform(0, 0.5), rng.uniform(-0.4, 0.4))
        try:
            want = dyn.motion_state(R).q[0]
        except pm_pin.errors.PmPinError:
            with pytest.raises(pm_pin.errors.PmPinError):
                dyn._rest_configuration(R)
            continue
        Rl = R.tolist()
        assert dyn._state_one(Rl, [0.0] * 3, [0.0] * 3) is not None  # the scalar path ran
        np.testing.assert_allclose(dyn._rest_configuration(R), want, rtol=0, atol=1e-12)
        n += 1
    assert n > 40
    # not a rotation, or a batch: refused by the batch path's words
    with pytest.raises(ValueError, match="rotation"):
        dyn._rest_configuration(2.0 * np.eye(3))
    # R0 reaches the start: a tilted start holds its own pose, not home's
    R0 = rotation_xyz(0.05, 0.0, 0.1)
    res = dyn.simulate(1e-3, dt=5e-4, slider_force=lambda t, q, v: np.zeros(3), R0=R0)
    np.testing.assert_allclose(res.q[0], dyn.motion_state(R0).q[0], rtol=0, atol=1e-12)
