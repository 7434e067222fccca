"""A machine plan run under its steppers (simulate_machine_drive), checked by the lag law.

The kossel delta's drive-only helix: the time-optimal (bang-bang) timing's s'' jumps are
torque steps and a rotor falls more than a full step behind; the jerk-limited plan is
followed within a fraction of a step. The oracle is the stepper's own law written out
here: a rotor loses steps when it lags its command by more than a quarter of an
electrical period, i.e. one full step of travel = lead / full steps.
"""

from __future__ import annotations

from functools import cache
from pathlib import Path

import numpy as np
import pytest

import pm_pin
from pm_pin.drive import Drive
from pm_pin.machine.model import Machine
from pm_pin.machine.moves import path_from_word
from pm_pin.machine.simulation import MachineDriveRun, simulate_drive, simulate_machine_drive
from pm_pin.planning.machine_topp import plan_machine

ROOT = Path(__file__).resolve().parents[1]
DT = 2e-4


@cache
def delta() -> Machine:
    return Machine.load(ROOT / "machines" / "kossel_delta" / "kossel_delta.toml")


@cache
def run(max_jerk: float | None) -> MachineDriveRun:
    m = delta()
    p0, R0 = m.task_to_pose(m.home_task)
    path = path_from_word("helix", m.task, p0, R0)
    pl = plan_machine(m, path, grid=120, limits="drive", max_jerk=max_jerk)
    if max_jerk is None:
        assert "torque" in pl.binding  # a torque-bound optimum
    return simulate_machine_drive(m, pl, dt=DT, settle=0.05)


def _full_steps_behind(r: MachineDriveRun) -> np.ndarray:
    """Peak |lag| per actuator in full steps of travel (lead / full steps)."""
    step = np.array(
        [a.drive.transmission.lead / a.drive.motor.full_steps for a in delta().actuators]
    )
    return np.max(np.abs(r.lag), axis=0) / step


def test_the_jerk_limited_plan_is_followed_without_lost_steps() -> None:
    r = run(50.0)
    behind = _full_steps_behind(r)
    assert np.all(behind < 0.5), behind
    assert r.lost_steps == (False, False, False)
    assert r.result.max_drift < 1e-6  # the closures held [m]


def test_the_bang_bang_optimum_loses_steps_where_the_lag_law_says() -> None:
    r = run(None)
    behind = _full_steps_behind(r)
    assert np.max(behind) > 1.0, behind
    assert r.lost_steps == tuple(bool(b > 1.0) for b in behind)


def test_simulate_drive_is_the_generic_stepper_effort_bit_for_bit() -> None:
    """The paper's simulate_drive through stepper_effort against the closure it had
    (the motor law applied to the sliders by hand), on test_stepper_simulation's hold."""
    mech = pm_pin.Mechanism()
    drv = Drive(rail_viscous=30.0, rail_coulomb=4.0)
    s_home = mech.ik(np.eye(3))

    def hold(t: float) -> np.ndarray:
        return s_home + 2e-4 * np.sin(40.0 * t + np.arange(3))

    dyn = mech.dynamics()
    idx, offset = dyn.idx_s, dyn.travel_offset

    def effort(t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        return drv.commanded_force(hold(t), q[idx] + offset, v[idx])[0]

    ref = dyn.simulate(0.05, effort, 5e-4, armature=np.full(3, drv.reflected_armature()))
    lib = simulate_drive(mech, hold, 0.05, drv, dt=5e-4)
    np.testing.assert_allclose(lib.q, ref.q, rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(lib.effort, ref.effort, rtol=0.0, atol=1e-12)


@pytest.mark.parametrize("lag", [1e-5, -3e-5])
def test_an_axis_drive_law_matches_the_paper_drive_without_rail_friction(lag: float) -> None:
    """AxisDrive.commanded_effort on a lead screw = Drive.commanded_force with no rail friction."""
    from pm_pin.drive.transmission import AxisDrive

    d = Drive()
    ax = AxisDrive(d.motor, d.screw, d.microsteps, d.supply_voltage)
    f_ax, lost_ax = ax.commanded_effort(0.1 + lag, 0.1, 0.05)
    f_d, lost_d = d.commanded_force(0.1 + lag, 0.1, 0.05)
    assert float(f_ax) == pytest.approx(float(f_d), rel=1e-12)
    assert bool(lost_ax) == bool(lost_d)
    assert ax.reflected_armature() == pytest.approx(d.reflected_armature(), rel=1e-12)


def test_a_chain_with_ball_joints_runs_its_plan_under_the_steppers() -> None:
    """The hexapod: its ball joint has 4 q but 3 v coordinates, so every leg past it sits at
    a different index in q than in v. The legs reached track the machine's own IK of the
    plan's end pose (an oracle outside the simulation) within a fraction of a full step."""
    m = Machine.load(ROOT / "machines" / "hexapod" / "hexapod.toml")
    cm = m.cm
    assert not np.array_equal(cm._idx_actuated_q, cm.idx_actuated)  # the case under test
    path = path_from_word("line", m.task, *m.task_to_pose(m.home_task))
    pl = plan_machine(m, path, grid=40)
    r = simulate_machine_drive(m, pl, dt=5e-4, settle=0.05)
    step = np.array([a.drive.transmission.lead / a.drive.motor.full_steps for a in m.actuators])
    end = path.evaluate(np.array([1.0]))
    legs_end = m.ik(m.pose_to_task(end.position[0], end.R[0]))
    assert np.all(np.abs(r.actual[-1] - legs_end) < 0.5 * step), (r.actual[-1] - legs_end) / step
    assert np.all(np.abs(r.lag).max(axis=0) < 0.5 * step)
    assert r.lost_steps == (False,) * 6
    assert r.result.max_drift < 1e-6  # the closures held [m]
