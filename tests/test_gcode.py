"""The timed path as G-code: its text, the machine limits it meets, and a run on real LinuxCNC."""

from __future__ import annotations

import re
from typing import Any

import numpy as np
import pytest
from linuxcnc_harness import rows, run_linuxcnc

from pm_pin import Mechanism
from pm_pin.drive import Drive
from pm_pin.export.gcode import gcode_program, limits_for_plan, machine_check
from pm_pin.export.linuxcnc import machine_limits
from pm_pin.planning import paper_path, time_optimal
from pm_pin.rotations import euler_xyz

SEGMENT_S = 0.01
#: [s] where in the plan's time a row's joint command may lie: the cubic interpolator's
#: two-cycle delay and the planner's rounding of segment ends to whole cycles.
WINDOW_S = 0.005


@pytest.fixture(scope="module")
def plan(mech: Mechanism) -> Any:
    return time_optimal(mech, paper_path("xyz"), limits="all", grid=400)


def _moves(text: str) -> tuple[np.ndarray, np.ndarray]:
    """A, B, C [deg] and F of every G1 line."""
    abc, feed = [], []
    for line in text.splitlines():
        if line.startswith("G1 "):
            w = dict(re.findall(r"([ABCF])(-?[\d.]+)", line))
            abc.append([float(w[k]) for k in "ABC"])
            feed.append(float(w["F"]))
    return np.array(abc), np.array(feed)


def test_the_program_takes_the_planned_time(mech: Mechanism, plan: Any) -> None:
    text = gcode_program(plan.timing, mech, SEGMENT_S)
    lines = text.splitlines()
    assert "G93" in lines and lines.index("G93") < next(
        i for i, s in enumerate(lines) if s.startswith("G1 ")
    )
    assert lines[-2:] == ["G94", "M2"] or lines[-3:-1] == ["G94", "M2"]
    abc, feed = _moves(text)
    # inverse time: F = 1 / minutes, so the segments add up to the plan's duration
    assert np.sum(60.0 / feed) == pytest.approx(plan.duration, rel=1e-6)
    assert len(feed) == int(np.ceil(plan.duration / SEGMENT_S - 1e-9))
    # the segment ends are the plan's poses at those times, to the 1e-6 deg written
    t = np.concatenate([[0.0], np.cumsum(60.0 / feed)])
    expect = np.degrees(euler_xyz(plan.timing.trajectory_at(t).R))
    start = re.search(r"G0 A(-?[\d.]+) B(-?[\d.]+) C(-?[\d.]+)", text)
    assert start is not None and np.allclose(
        [float(v) for v in start.groups()], expect[0], atol=1e-6
    )
    assert np.abs(abc - expect[1:]).max() <= 1e-6
    assert np.allclose(abc[-1], [10.0, 10.0, 10.0], atol=1e-6)


def test_the_exported_machine_would_clip_it_and_says_where(mech: Mechanism, plan: Any) -> None:
    base = machine_limits()
    clips = machine_check(plan.timing, mech, base, SEGMENT_S)
    settings = {c.setting for c in clips}
    assert "[AXIS_A] MAX_VELOCITY" in settings and "[TRAJ] MAX_LINEAR_VELOCITY" in settings
    assert all(c.needed > c.limit for c in clips)
    assert not any(s.startswith("[JOINT") for s in settings), "the plan honours the joint limits"
    assert "slows the program down" in str(clips[0]) and "deg/s" in str(clips[0])
    raised = limits_for_plan(plan.timing, mech, base, segment_s=SEGMENT_S)
    assert machine_check(plan.timing, mech, raised, SEGMENT_S) == []
    assert raised.joint_max_velocity == base.joint_max_velocity
    # a drive-only plan is faster than the joints the export writes
    fast = time_optimal(mech, paper_path("xyz"), limits="drive", grid=100)
    joint = {c.setting for c in machine_check(fast.timing, mech, raised, SEGMENT_S)}
    assert "[JOINT_2] MAX_VELOCITY" in joint and "[JOINT_2] STEPGEN_MAXVEL" in joint


@pytest.mark.integration
def test_linuxcnc_runs_the_plan_on_time(
    tmp_path_factory: pytest.TempPathFactory, mech: Mechanism, plan: Any
) -> None:
    folder = tmp_path_factory.mktemp("lcnc_plan")
    program = folder / "plan.ngc"
    program.write_text(gcode_program(plan.timing, mech, SEGMENT_S))
    limits = limits_for_plan(plan.timing, mech, machine_limits(), segment_s=SEGMENT_S)
    # following-error limits for a busy host without a realtime kernel: the harness's
    result = run_linuxcnc(folder, [{"program": str(program), "every": 1}], [], limits=limits)
    assert result["ok"], result.get("fatal", "") + result["log"][-2000:]
    step = result["steps"][0]
    assert step["errors"] == []
    r = rows(step)
    # LinuxCNC's clock is its servo cycle (the planner advances one period a cycle, late
    # or not): time from the cycle numbers of the rows, every one of them present
    assert np.all(np.diff(r["cycle"]) == 1) and result["sampler"]["gaps"] == 0
    t = (r["cycle"] - r["cycle"][0]) * limits.servo_period_ns * 1e-9
    joints = r["joint_cmd_mm"]
    start = mech.ik(plan.path.rotations([0.0]))[0] * 1e3
    goal = mech.ik(plan.path.rotations([1.0]))[0] * 1e3
    moving = np.flatnonzero(np.abs(joints - start).max(axis=1) > 1e-6)
    there = np.flatnonzero(np.abs(joints - goal).max(axis=1) < 1e-6)
    assert len(moving) and len(there)
    t0, t1 = t[moving[0]], t[there[0]]
    elapsed = t1 - t0
    # The joint commands lie on the plan's joint path, each within a few cycles of where
    # the plan has it at that row's time (host delays do not enter: time is cycles).
    tau = np.linspace(0.0, plan.duration, 20_001)
    planned = mech.ik(plan.timing.trajectory_at(tau).R) * 1e3
    worst = 0.0
    for i in range(moving[0], there[0] + 1):
        near = np.abs(tau - (t[i] - t0)) <= WINDOW_S
        worst = max(worst, float(np.min(np.abs(planned[near] - joints[i]).max(axis=1))))
    print(
        f"\nLinuxCNC: {elapsed:.4f} s against the plan's {plan.duration:.4f} s; joint commands "
        f"within {worst * 1e3:.1f} um of the plan's joint path"
    )
    assert elapsed == pytest.approx(plan.duration, rel=0.0, abs=WINDOW_S)
    assert worst <= 1.0 / Drive().steps_per_mm  # one step, 5 um
    fb = np.array(step["joint_fb_mm"])
    assert np.abs(fb - goal).max() <= 1.0 / Drive().steps_per_mm
