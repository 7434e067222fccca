"""Time-optimal plans of any machine, checked by sizing them again (another code path).

The plan meets its binding drive limit as tightly as its guard allows, so sizing
the planned motion gives a margin of 1 / (1 - guard) = 1.002 (to 1 %), and the
same motion 10 % faster fails.
"""

from __future__ import annotations

from functools import cache
from pathlib import Path

import numpy as np
import pytest

from pm_pin.machine.model import Machine
from pm_pin.machine.moves import TaskTrajectory, path_from_word
from pm_pin.machine.size import size_machine
from pm_pin.planning.limits import JointSpeed
from pm_pin.planning.machine_topp import MachinePlan, plan_machine

ROOT = Path(__file__).resolve().parents[1]
CASES = [("kossel_delta", "helix"), ("five_bar", "circle"), ("hexapod", "line")]


@cache
def machine(name: str) -> Machine:
    return Machine.load(ROOT / "machines" / name / f"{name}.toml")


@cache
def plan(name: str, word: str, limits: str) -> MachinePlan:
    m = machine(name)
    p0, R0 = m.task_to_pose(m.home_task)
    return plan_machine(m, path_from_word(word, m.task, p0, R0), grid=120, limits=limits)  # type: ignore[arg-type]


def _faster(traj: TaskTrajectory, k: float) -> TaskTrajectory:
    P = traj.poses
    from pm_pin.machine.protocol import PoseMotion

    poses = PoseMotion(
        P.position, P.R, P.velocity * k, P.omega * k, P.acceleration * k**2, P.omega_dot * k**2
    )
    return TaskTrajectory(traj.t / k, poses, traj.name)


@pytest.mark.parametrize(("name", "word"), CASES)
def test_a_drive_only_plan_sizes_at_its_guard_and_fails_faster(name: str, word: str) -> None:
    pl = plan(name, word, "drive")
    traj = pl.trajectory(1501)
    rep = size_machine(machine(name), traj)
    assert rep.passed
    assert 1.0 <= rep.margin <= 1.01, rep.margin
    assert not size_machine(machine(name), _faster(traj, 1.1)).passed


@pytest.mark.parametrize(("name", "word"), CASES)
def test_the_joint_limits_hold_and_slow_the_plan(name: str, word: str) -> None:
    m = machine(name)
    fast, slow = plan(name, word, "drive"), plan(name, word, "all")
    assert slow.duration >= fast.duration
    traj = slow.trajectory(1501)
    from pm_pin.machine.engines import ChainEngine

    mo = ChainEngine(m).motion(traj.poses)
    assert np.max(np.abs(mo.rate) / m.limits.max_velocity) <= 1.0 + 1e-3
    assert np.max(np.abs(mo.acceleration) / m.limits.max_acceleration) <= 1.0 + 2e-2
    assert size_machine(m, traj).passed


def test_adding_a_limit_is_adding_one_object() -> None:
    """A tighter joint speed on every axis: the plan runs at it (its peak rate is the cap)."""
    m = machine("kossel_delta")
    p0, R0 = m.task_to_pose(m.home_task)
    path = path_from_word("line", m.task, p0, R0, delta=[0.0, 0.0, 0.05])
    free = plan_machine(m, path, grid=80, limits="drive")
    pl = plan_machine(
        m, path, grid=80, limits="drive", extra_limits=(JointSpeed(np.full(3, 0.02)),)
    )
    assert np.max(np.abs(free.axes.velocity(free.x))) > 0.05  # the drive alone runs faster
    rate = np.abs(pl.axes.velocity(pl.x))
    assert np.max(rate) == pytest.approx(0.02 * (1 - 0.002), rel=1e-6)
    # a pure Z line moves every carriage alike by the line's length: 50 mm at <= 20 mm/s
    assert pl.duration > 0.05 / 0.02


@pytest.mark.parametrize("limits", ["drive", "all"])
def test_the_paper_plan_through_the_machine_planner_is_todays_plan(limits: str) -> None:
    """plan_machine on the paper's machine (closed form and chain engine) against time_optimal.

    time_optimal builds its rows in planning/constraints.py from the paper's drive;
    plan_machine builds them from the machine file's drives, one Limit class each.
    On the same grid the timings agree (a 0.2 % gap seen earlier was a 200-point
    grid against pm-pin plan's 400: the discretisation, not the limits).
    """
    from pm_pin.machine.engines import PaperEngine
    from pm_pin.planning.path import path_from_spec
    from pm_pin.planning.topp import time_optimal
    from pm_pin.psus.mechanism import Mechanism

    mech = Mechanism()
    today = time_optimal(mech, path_from_spec("paper-xyz", 10.0, "so3"), limits=limits, grid=200)
    m = machine("psus_paper")
    p0, R0 = m.task_to_pose(m.home_task)
    path = path_from_word("paper-xyz", m.task, p0, R0)
    for eng in (PaperEngine(mech), None):
        pl = plan_machine(m, path, grid=200, limits=limits, engine=eng)  # type: ignore[arg-type]
        assert pl.duration == pytest.approx(today.optimal.duration, rel=1e-9)
        np.testing.assert_allclose(pl.x, today.x, rtol=1e-9, atol=1e-9 * today.x.max())
    # the grid matters at this level: with the drive alone 400 points are 0.17 % faster
    finer = time_optimal(mech, path_from_spec("paper-xyz", 10.0, "so3"), limits=limits, grid=400)
    gain = 1.0 - finer.optimal.duration / today.optimal.duration
    assert (gain > 1e-3) if limits == "drive" else (0.0 < gain < 1e-3)


def test_a_machine_plan_as_gcode_runs_the_path_in_the_plans_time(tmp_path: Path) -> None:
    """The program read back: it starts at home, ends at home + the line, in the task letters,
    and its inverse-time feeds add up to the plan's duration."""
    import math
    import re

    from pm_pin.cli import main
    from pm_pin.export.gcode import machine_gcode_program

    m = machine("kossel_delta")
    p0, R0 = m.task_to_pose(m.home_task)
    path = path_from_word("line", m.task, p0, R0, delta=[0.01, -0.02, 0.03])
    line = plan_machine(m, path, grid=60, limits="drive")
    text = machine_gcode_program(line, m, 0.01)
    moves = [ln for ln in text.splitlines() if ln.startswith(("G0 ", "G1 "))]
    xyz = np.array([[float(v) for v in re.findall(r"[XYZ](-?[\d.]+)", ln)] for ln in moves])
    feeds = np.array([float(re.search(r"F([\d.]+)", ln).group(1)) for ln in moves[1:]])  # type: ignore[union-attr]
    home_mm = np.asarray(m.home_task) * 1e3
    np.testing.assert_allclose(xyz[0], home_mm, atol=1e-6)
    np.testing.assert_allclose(xyz[-1], home_mm + np.array([10.0, -20.0, 30.0]), atol=1e-6)
    assert len(feeds) == math.ceil(line.duration / 0.01 - 1e-9)
    assert np.sum(60.0 / feeds) == pytest.approx(line.duration, rel=1e-6)
    # along a line every point is start + k (end - start), k rising from 0 to 1
    k = (xyz - home_mm) @ np.array([10.0, -20.0, 30.0]) / 1400.0
    np.testing.assert_allclose(xyz - home_mm, np.outer(k, [10.0, -20.0, 30.0]), atol=1e-5)
    assert np.all(np.diff(k) >= -1e-9)
    # the command line writes the same program
    out = tmp_path / "line.ngc"
    argv = [
        "machine",
        "plan",
        str(ROOT / "machines/kossel_delta/kossel_delta.toml"),
        "--limits",
        "drive",
        "--grid",
        "60",
        "--delta-mm",
        "10",
        "-20",
        "30",
        "--gcode",
        str(out),
        "--json",
    ]
    assert main(argv) == 0
    assert out.read_text().splitlines()[1:] == text.splitlines()[1:]


def test_the_torque_utilisation_at_rest_is_over_the_drivers_peak_current_torque() -> None:
    """The paper's machine with its driver set to the rated 2 A as RMS (peak 2 sqrt 2 A).
    At the path's start (x = 0) the motors stand still; the 17HS19-2004S1's pull-out
    torque there is its holding torque T_H = 0.59 N m (24 V / 1.4 ohm = 17 A leaves the
    current bound: k_1 sqrt 2 I with k_1 = T_H / (sqrt 2 I)), not T_H / sqrt 2 as at the
    rated current as peak. Utilisation = safety factor x |T| / T_H, T the demanded
    torque there (the drive's torque for the planned effort and acceleration)."""
    from pm_pin.drive import Drive
    from pm_pin.machine.engines import PaperEngine
    from pm_pin.machine.moves import paper_rotation
    from pm_pin.planning.paper_plan import paper_machine
    from pm_pin.psus.mechanism import Mechanism

    mech = Mechanism()
    drive = Drive(current_setting="rms")
    m = paper_machine(mech, drive)
    for a in m.actuators:  # the hand calculation's motor and driver
        mo = a.drive.motor
        assert (mo.holding_torque, mo.rated_current, mo.resistance) == (0.59, 2.0, 1.4)
        assert a.drive.supply_voltage == 24.0
    eng = PaperEngine(mech)
    P, R = eng.home_pose()
    mp = plan_machine(m, paper_rotation(P, R, "xyz", 10.0), limits="drive", grid=60, engine=eng)  # type: ignore[arg-type]
    ap = mp.axes
    assert mp.x[0] == 0.0
    u0 = (mp.x[1] - mp.x[0]) / (2.0 * (mp.s[1] - mp.s[0]))
    effort = ap.force_u[0] * u0 + ap.force_0[0]
    for i, a in enumerate(m.actuators):
        T = float(a.drive.motor_torque(effort[i], 0.0, ap.d1[0, i] * u0))
        assert abs(T) > 1e-3  # a load to hold: the ratio below means something
        want = drive.safety_factor * abs(T) / 0.59
        assert mp.utilisation["torque"][0, i] == pytest.approx(want, rel=1e-9)
