"""A calibrated machine under real LinuxCNC: the exported C kinematics commands the
as-built joints, and a planned calibration program runs on it.

A simulated machine (measured through Pinocchio) is calibrated; its LinuxCNC
configuration is exported and run headless by :mod:`linuxcnc_harness` (root, the
RTAPI user, the locks, the driver script). LinuxCNC's commanded joints at every
MDI pose must equal the calibrated closed form's travels less the slider zero
offsets to 1e-6 mm, homing must put the joints at the as-built home, and the
G-code of a calibration plan (``pm-pin calibrate plan``) must run through.

Set ``PM_PIN_REQUIRE_LINUXCNC=1`` to turn the skips into failures.
"""

from __future__ import annotations

import re
from typing import Any

import numpy as np
import pytest
from linuxcnc_harness import COMP, rows, run_linuxcnc

import pm_pin
from pm_pin.calibration import SimulatedMachine, calibrate, random_machine
from pm_pin.calibration.planning import plan_gcode, plan_poses
from pm_pin.drive import Drive
from pm_pin.export import linuxcnc as lcnc
from pm_pin.rotations import rotation_xyz

# real LinuxCNC runs the calibrated machine
pytestmark = pytest.mark.integration

MDI_MOVES = ["G0 A5 B-3 C4", "G1 A-4 B6 C-2 F600", "G0 A8 B2 C12", "G0 A-6 B-5 C20", "G0 A0 B0 C0"]
TOL_MM = 1e-6


def _target(command: str) -> np.ndarray:
    words = dict(re.findall(r"([ABC])(-?[\d.]+)", command))
    return np.array([float(words.get(k, 0.0)) for k in "ABC"])


@pytest.fixture(scope="module")
def calibrated() -> pm_pin.MechanismParams:
    rng = np.random.default_rng(4242)
    sim = SimulatedMachine(random_machine(rng))
    plan = plan_poses(30, candidates=600, random_trials=5)
    res = calibrate(sim.measure(rotation_xyz(*plan.angles.T), rng))
    assert res.params.as_built and np.abs(res.params.slider_zero_offset).max() > 1e-5
    return res.params


@pytest.fixture(scope="module")
def cal_run(
    tmp_path_factory: pytest.TempPathFactory, calibrated: pm_pin.MechanismParams
) -> dict[str, Any]:
    folder = tmp_path_factory.mktemp("lcnc_cal")
    lim = lcnc.machine_limits(calibrated, Drive())
    small = plan_poses(
        6,
        pm_pin.Mechanism(calibrated),
        box_deg=(lim.axis_min_deg, lim.axis_max_deg),
        candidates=300,
        random_trials=2,
    )
    (folder / "plan.ngc").write_text(plan_gcode(small, 480.0, dwell_s=0.2))
    steps: list[dict[str, Any]] = [{"mdi": m} for m in MDI_MOVES]
    steps.append({"program": str(folder / "plan.ngc"), "every": 20})  # a row every 20 ms
    # following-error limits for a busy host: the harness's (see test_linuxcnc)
    result = run_linuxcnc(
        folder, steps, [f"{COMP}.fk-fail-count-homed"], timeout_s=30.0, params=calibrated
    )
    result["small_plan"] = small.angles_deg.tolist()
    return result


def _joints_mm(params: pm_pin.MechanismParams, angles_deg: np.ndarray) -> np.ndarray:
    """The calibrated closed form: travels less the slider zero offsets [mm]."""
    R = rotation_xyz(*np.radians(angles_deg))
    s = pm_pin.Mechanism(params).ik(R)
    return (s - np.array(params.slider_zero_offset)) * 1e3


def test_calibrated_linuxcnc_commands_the_as_built_joints(
    cal_run: dict[str, Any], calibrated: pm_pin.MechanismParams
) -> None:
    assert cal_run["ok"], cal_run.get("fatal", "") + cal_run["log"][-2000:]
    assert cal_run["rc"] == 0
    home = cal_run["home"]
    assert home["homed"] == [1, 1, 1]
    step_mm = 1.0 / Drive().steps_per_mm
    assert np.abs(np.array(home["joint_fb_mm"]) - _joints_mm(calibrated, np.zeros(3))).max() <= (
        step_mm
    )
    worst = 0.0
    design = _joints_mm(calibrated.nominal(), np.zeros(3))
    for command in MDI_MOVES:
        step = next(s for s in cal_run["steps"] if s.get("mdi") == command)
        assert step["errors"] == [], (command, step["errors"])
        expect = _joints_mm(calibrated, _target(command))
        err = np.abs(np.array(step["joint_cmd_mm"]) - expect).max()
        worst = max(worst, float(err))
        assert err <= TOL_MM, f"{command}: LinuxCNC joints off the calibrated model by {err:.3g} mm"
        assert np.abs(np.array(step["joint_fb_mm"]) - expect).max() <= step_mm
        assert step["fk_joint_mm"] == step["joint_fb_mm"]  # feedback of one servo cycle
    # and they are not the design's joints: the calibration changed what is commanded
    assert np.abs(_joints_mm(calibrated, np.zeros(3)) - design).max() > 10 * TOL_MM
    print(f"largest LinuxCNC joint error against the calibrated closed form: {worst:.2e} mm")


def test_calibration_plan_program_runs_on_the_calibrated_machine(
    cal_run: dict[str, Any],
) -> None:
    step = next(s for s in cal_run["steps"] if "program" in s)
    assert step["errors"] == []
    r = rows(step)
    cmd = r["axis_cmd_deg"]
    assert np.all(np.diff(r["cycle"]) == 20)  # none lost
    visited = np.array(cal_run["small_plan"])
    # the program passed near every planned pose (a row every 20 ms while it dwelt there)
    for a in visited:
        assert np.min(np.abs(cmd - a).max(axis=1)) < 0.05, a
    assert np.abs(np.array(step["axis_fb_deg"])).max() < 1e-3  # back home
    assert step["pins"][f"{COMP}.fk-fail-count-homed"] == 0
