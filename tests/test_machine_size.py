"""Sizing any machine: the engines' motion and efforts against independent oracles.

- the delta's carriage positions, rates and accelerations against lineardeltakins'
  closed form z_i = z + sqrt(L^2 - (x - x_i)^2 - (y - y_i)^2) (rates from its
  derivative, accelerations by central differences of it in time);
- the hexapod's leg forces from a payload's weight against closed-form statics,
  the wrench through J^-T with J from the strut unit vectors;
- the five-bar's motor torques from a payload's inertia against virtual work,
  tau = J^T F with J from finite differences of the FK;
- the paper's machine file through the chain engine against the closed form;
- the per-axis sizing with the paper's drive as an AxisDrive against ``size_profile``;
- MuJoCo's inverse dynamics of the engine's joint states on one machine.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import math
from functools import cache
from pathlib import Path

import numpy as np
import pytest

from pm_pin.chain.model import ChainModel
from pm_pin.drive.axis_sizing import size_axes
from pm_pin.drive.drive import Drive
from pm_pin.drive.sizing import size_profile
from pm_pin.drive.transmission import AxisDrive
from pm_pin.machine.engines import ChainEngine, PaperEngine
from pm_pin.machine.model import Machine, rpy_matrix
from pm_pin.machine.moves import PoseMotion, path_from_word
from pm_pin.machine.protocol import MechanismModel, path_efforts
from pm_pin.machine.size import size_machine
from pm_pin.psus.mechanism import Mechanism
from pm_pin.trajectory import paper_motion

ROOT = Path(__file__).resolve().parents[1]


def _generator():  # type: ignore[no-untyped-def]
    spec = importlib.util.spec_from_file_location("gen", ROOT / "machines" / "generate.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


GEN = _generator()


@cache
def machine(name: str) -> Machine:
    return Machine.load(ROOT / "machines" / name / f"{name}.toml")


def _with_payload(name: str, kg: float) -> Machine:
    m = machine(name)
    spec = dataclasses.replace(m.spec, payload=kg)
    return Machine(spec, ChainModel.from_files(spec.urdf, spec.closures, meshes=False))


def test_both_engines_are_mechanism_models() -> None:
    assert isinstance(ChainEngine(machine("five_bar")), MechanismModel)
    assert isinstance(PaperEngine(Mechanism()), MechanismModel)


def test_delta_carriages_follow_the_lineardeltakins_closed_form() -> None:
    m = machine("kossel_delta")
    k = GEN.KOSSEL
    L, Rd = k["L_mm"] * 1e-3, k["R_mm"] * 1e-3
    ang = np.radians(k["tower_deg"])
    towers = Rd * np.stack([np.cos(ang), np.sin(ang)], axis=1)

    def carriages(p: np.ndarray) -> np.ndarray:
        d = p[..., None, :2] - towers
        return p[..., 2:3] + np.sqrt(L**2 - np.sum(d**2, axis=-1))

    p0, R0 = m.task_to_pose(m.home_task)
    traj = path_from_word("helix", m.task, p0, R0, radius=0.03, pitch=0.02).timed(0.8, 41)
    mo = ChainEngine(m).motion(traj.poses)
    P, V = traj.poses.position, traj.poses.velocity
    d = P[:, None, :2] - towers
    root = np.sqrt(L**2 - np.sum(d**2, axis=-1))
    rate = V[:, 2:3] - np.einsum("nik,nk->ni", d, V[:, :2]) / root
    assert np.max(np.abs(mo.position - carriages(P))) < 1e-12
    assert np.max(np.abs(mo.rate - rate)) < 1e-10
    # accelerations: central differences in time of the closed form along the timed path
    path = path_from_word("helix", m.task, p0, R0, radius=0.03, pitch=0.02)
    from pm_pin.trajectory import ramp

    h = 1e-4
    acc = []
    for tk in traj.t:
        vals = [
            carriages(path.evaluate(ramp(np.array([t]), 1.0, 0.8, "smooth")[0]).position)[0]
            for t in (tk - h, tk, tk + h)
        ]
        acc.append((vals[0] - 2 * vals[1] + vals[2]) / h**2)
    inner = slice(1, -1)  # the ramp is held outside [0, T]: the end differences are one-sided
    assert np.max(np.abs(mo.acceleration[inner] - np.array(acc)[inner])) < 1e-5
    assert np.max(np.abs(mo.acceleration)) > 0.5  # a real acceleration was compared


def test_hexapod_leg_forces_hold_a_payload_as_closed_form_statics() -> None:
    """Extra leg forces for 2 kg more payload = J^-T (its weight), J from strut unit vectors."""
    base, plat, _ = GEN.hexapod_points()
    light, heavy = _with_payload("hexapod", 0.0), _with_payload("hexapod", 2.0)
    g = float(-light.cm.model.gravity.linear[2])
    rng = np.random.default_rng(3)
    tasks = light.home_task + rng.uniform(-1, 1, (6, 6)) * np.array([0.02] * 3 + [0.1] * 3)
    P = tasks[:, :3]
    R = np.stack([rpy_matrix(*t[3:]) for t in tasks])
    rest = PoseMotion.at_rest(P, R)
    df = ChainEngine(heavy).motion(rest).effort - ChainEngine(light).motion(rest).effort
    for n in range(len(tasks)):
        r = plat @ R[n].T  # platform joints from the origin, world frame
        u = P[n] + r - base
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        Jt = np.vstack([u.T, np.cross(r, u).T])  # wrench per unit leg force (6, 6)
        wrench = np.array([0.0, 0.0, -2.0 * g, 0.0, 0.0, 0.0])  # the payload's weight at the origin
        f = np.linalg.solve(Jt, -wrench)
        assert np.max(np.abs(df[n] - f)) < 1e-9 * np.max(np.abs(f))


def test_five_bar_torques_are_virtual_work_of_the_payload_inertia() -> None:
    """tau_heavy - tau_light = J^T m (a - g), J = dx/dq_a by central differences of the FK."""
    light, heavy = _with_payload("five_bar", 0.0), _with_payload("five_bar", 0.5)
    gvec = light.cm.model.gravity.linear
    p0, R0 = light.task_to_pose(light.home_task)
    traj = path_from_word("circle", light.task, p0, R0, radius=0.02).timed(0.5, 9)
    mo_l = ChainEngine(light).motion(traj.poses)
    df = ChainEngine(heavy).motion(traj.poses).effort - mo_l.effort
    h = 1e-6
    for n in range(len(traj.t)):
        qa = mo_l.position[n]
        J = np.empty((3, 2))
        for j in range(2):
            e = np.zeros(2)
            e[j] = h
            plus = light.frame_pose(light.fk_q(qa + e))[0]
            minus = light.frame_pose(light.fk_q(qa - e))[0]
            J[:, j] = (plus - minus) / (2 * h)
        F = 0.5 * (traj.poses.acceleration[n] - gvec)
        tau = J.T @ F
        assert np.max(np.abs(df[n] - tau)) < 1e-6 * max(np.max(np.abs(tau)), 1e-3)
    assert np.max(np.abs(df)) > 1e-3


def test_the_papers_machine_file_through_the_chain_equals_the_closed_form() -> None:
    traj = paper_motion("xyz", duration_s=0.5, samples=21, profile="smooth")
    m = machine("psus_paper")
    p0, _ = m.task_to_pose(m.home_task)
    z = np.zeros((len(traj.t), 3))
    poses = PoseMotion(np.tile(p0, (len(traj.t), 1)), traj.R, z, traj.omega, z, traj.omega_dot)
    chain = ChainEngine(m).motion(poses)
    closed = PaperEngine(Mechanism()).motion(poses)
    for name in ("position", "rate", "acceleration"):
        assert np.max(np.abs(getattr(chain, name) - getattr(closed, name))) < 1e-9
    rel = np.max(np.abs(chain.effort - closed.effort)) / np.max(np.abs(closed.effort))
    assert rel < 1e-8


def test_path_efforts_are_affine_in_u_and_x() -> None:
    m = machine("kossel_delta")
    eng = ChainEngine(m)
    p0, R0 = m.task_to_pose(m.home_task)
    pp = path_from_word("helix", m.task, p0, R0).evaluate(np.linspace(0, 1, 7))
    d, fu, fx, f0 = path_efforts(eng, pp.position, pp.R, pp.dp, pp.w, pp.dp_s, pp.w_s)
    u, sd = 0.7, 1.9
    direct = eng.motion(pp.motion(np.full(7, sd), np.full(7, u)))
    assert np.max(np.abs(direct.effort - (fu * u + fx * sd**2 + f0))) < 1e-9
    assert np.max(np.abs(direct.rate - d.rate * sd)) < 1e-12


def test_axis_sizing_with_the_papers_drive_equals_size_profile() -> None:
    mech = Mechanism()
    drive = Drive()
    traj = paper_motion("xyz", duration_s=0.4, samples=81, profile="smooth")
    eng = PaperEngine(mech)
    z = np.zeros((len(traj.t), 3))
    mo = eng.motion(PoseMotion(z, traj.R, z, traj.omega, z, traj.omega_dot))
    prof = mech.dynamics().trajectory_forces(traj)
    old = size_profile(prof, drive, eng.effective_inertia(), eng.payload_kg)
    axis = AxisDrive(drive.motor, drive.screw, drive.microsteps, drive.supply_voltage)
    new = size_axes(
        traj.t,
        mo.position,
        mo.rate,
        mo.acceleration,
        mo.effort,
        [axis] * 3,
        effective_inertia=eng.effective_inertia(),
        stepgen=drive.stepgen,
        safety_factor=drive.safety_factor,
    )
    for a, b in zip(old.axes, new.axes, strict=True):
        for key in (
            "peak_torque_Nm",
            "torque_margin",
            "peak_step_rate_per_s",
            "inertia_ratio",
            "step_utilisation",
            "worst_time_s",
        ):
            assert getattr(b, key) == pytest.approx(getattr(a, key), rel=1e-12), key
        assert a.peak_force_N == pytest.approx(b.peak_effort, rel=1e-12)
        assert a.passed == b.passed
    assert np.array_equal(old.motor_torque, new.motor_torque)


@pytest.mark.parametrize(
    ("name", "word"),
    [
        ("kossel_delta", "helix"),
        ("five_bar", "circle"),
        ("hexapod", "line"),
        ("psus_paper", "paper-xyz"),
    ],
)
def test_every_machine_sizes_and_a_faster_move_uses_more(name: str, word: str) -> None:
    m = machine(name)
    p0, R0 = m.task_to_pose(m.home_task)
    path = path_from_word(word, m.task, p0, R0)
    slow = size_machine(m, path.timed(2.0, 41))
    fast = size_machine(m, path.timed(0.5, 41))
    assert len(slow.axes) == m.n_actuated
    assert slow.passed
    assert max(a.step_utilisation for a in fast.axes) == pytest.approx(
        4 * max(a.step_utilisation for a in slow.axes), rel=1e-6
    )  # step rates scale with 1 / duration
    json.dumps(slow.to_dict())


@pytest.mark.integration
def test_mujoco_agrees_on_the_hexapods_smooth_move() -> None:
    pytest.importorskip("mujoco")
    from pm_pin.export.mjcf_chain import chain_mjcf, mujoco_efforts, mujoco_model

    m = machine("hexapod")
    eng = ChainEngine(m)
    p0, R0 = m.task_to_pose(m.home_task)
    traj = path_from_word("helix", m.task, p0, R0, radius=0.01, pitch=0.01).timed(0.5, 7)
    Q, V, A, _ = eng.joint_states(traj.poses)
    f_pin = eng.motion(traj.poses).effort
    export = chain_mjcf(m.cm, extra_sites=(m.tool_frame,))
    mm, dd = mujoco_model(export)
    worst = 0.0
    for k in range(len(Q)):
        f_mj, _, _ = mujoco_efforts(export, mm, dd, m.cm, Q[k], V[k], A[k])
        worst = max(worst, float(np.max(np.abs(f_mj - f_pin[k]))))
    assert worst / float(np.max(np.abs(f_pin))) < 1e-6
    assert math.isfinite(worst)


@pytest.mark.parametrize("motion", ["x", "xyz"])
def test_pm_pin_size_through_the_shared_path_equals_todays_formula(motion: str) -> None:
    """size_drive (now through PaperEngine) against trajectory_forces + size_profile."""
    from pm_pin.machine.sizing import size_drive

    mech = Mechanism()
    traj = paper_motion(motion, duration_s=0.3, samples=61, profile="smooth")
    dyn = mech.dynamics()
    today = size_profile(
        dyn.trajectory_forces(traj),
        Drive(),
        dyn.effective_inertia(mech.pinocchio().q_home),
        mech.params.payload_mass,
    )
    shared = size_drive(mech, traj, Drive())
    assert shared.to_dict() == today.to_dict()
    assert np.array_equal(shared.motor_torque, today.motor_torque)
