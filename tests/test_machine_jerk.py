"""Jerk-limited machine plans, checked by third differences of the IK along the timing.

plan_machine(max_jerk=...) smooths the optimum with the paper's moving average and
slow-down (pm_pin.planning.jerk); its jerk formula d1 s''' + 3 d2 s' s'' + d3 s'^3 is
not used here: the actuators' values come from the chain's IK at evenly spaced times
and their jerk from third differences. The limit holds (to 2 %) and binds (>= 50 %),
and the smoothed plan still sizes within every drive limit.
"""

from __future__ import annotations

from functools import cache
from pathlib import Path

import numpy as np
import pytest

from pm_pin.machine.engines import ChainEngine
from pm_pin.machine.model import Machine
from pm_pin.machine.moves import path_from_word
from pm_pin.machine.size import size_machine
from pm_pin.planning.machine_topp import MachinePlan, plan_machine

ROOT = Path(__file__).resolve().parents[1]
#: machine, path, jerk limit [m/s^3] (delta carriages) or [rad/s^3] (five-bar cranks)
CASES = [("kossel_delta", "helix", 50.0), ("five_bar", "circle", 500.0)]


@cache
def machine(name: str) -> Machine:
    return Machine.load(ROOT / "machines" / name / f"{name}.toml")


@cache
def plans(name: str, word: str, jerk: float) -> tuple[MachinePlan, MachinePlan]:
    m = machine(name)
    p0, R0 = m.task_to_pose(m.home_task)
    path = path_from_word(word, m.task, p0, R0)
    return plan_machine(m, path, grid=120), plan_machine(m, path, grid=120, max_jerk=jerk)


def _jerk_by_differences(m: Machine, pl: MachinePlan, n: int = 4001) -> np.ndarray:
    """Peak |third difference| / dt^3 of the IK's actuator values along the timing, (na,)."""
    t = np.linspace(0.0, pl.duration, n)
    pp = pl.path.evaluate(np.clip(pl.state(t)[0], 0.0, 1.0))
    q, ok = ChainEngine(m).ik_poses(pp.position, pp.R)
    assert np.all(ok)
    return np.max(np.abs(np.diff(q, 3, axis=0)), axis=0) / (t[1] - t[0]) ** 3


@pytest.mark.parametrize(("name", "word", "jerk"), CASES)
def test_the_actuators_jerk_stays_within_the_limit_and_reaches_it(
    name: str, word: str, jerk: float
) -> None:
    m = machine(name)
    optimal, limited = plans(name, word, jerk)
    ratio = _jerk_by_differences(m, limited) / jerk
    assert np.max(ratio) <= 1.02, ratio
    assert np.max(ratio) >= 0.5, ratio
    # the optimum's s'' jumps: its jerk by differences is far above the limit
    assert np.max(_jerk_by_differences(m, optimal)) > 5.0 * jerk
    assert limited.duration > optimal.duration == limited.optimal_duration
    assert limited.summary()["max_jerk_si"] == [jerk] * m.n_actuated


@pytest.mark.parametrize(("name", "word", "jerk"), CASES)
def test_the_smoothed_plan_still_sizes_within_every_drive_limit(
    name: str, word: str, jerk: float
) -> None:
    _, limited = plans(name, word, jerk)
    assert size_machine(machine(name), limited.trajectory(1501)).passed


def test_a_jerk_limit_per_actuator_is_checked() -> None:
    m = machine("five_bar")
    p0, R0 = m.task_to_pose(m.home_task)
    path = path_from_word("circle", m.task, p0, R0)
    with pytest.raises(ValueError, match="one per actuator"):
        plan_machine(m, path, grid=40, max_jerk=[1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="> 0"):
        plan_machine(m, path, grid=40, max_jerk=[1.0, -2.0])


def test_the_cli_takes_the_jerk_in_the_machine_files_units(
    capsys: pytest.CaptureFixture[str],
) -> None:
    """--max-jerk-deg-s3 on the five-bar: 500 rad/s^3 written as deg/s^3 gives the library's
    plan; mm/s^3 on a machine without prismatic actuators is refused (exit 2)."""
    import json
    import math

    from pm_pin.cli import main

    toml = str(ROOT / "machines" / "five_bar" / "five_bar.toml")
    argv = ["machine", "plan", toml, "--trajectory", "circle", "--grid", "120", "--json"]
    assert main([*argv, "--max-jerk-deg-s3", str(math.degrees(500.0))]) == 0
    out = json.loads(capsys.readouterr().out)
    _, limited = plans("five_bar", "circle", 500.0)
    assert out["duration_s"] == pytest.approx(limited.duration, rel=1e-9)
    assert out["max_jerk_si"] == pytest.approx([500.0, 500.0], rel=1e-12)
    assert main([*argv, "--max-jerk-mm-s3", "5000"]) == 2
