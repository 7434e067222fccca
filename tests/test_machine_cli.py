"""``pm-pin machine`` and ``pm-pin chain export mjcf`` in this process: counts, statuses, units.

Each command is run through :func:`pm_pin.cli.main` and checked against what
the library says for the same numbers (the Machine's own limits, the chain
loaded with or without the YAML's joint replacements), with the units of the
command line (mm, deg) converted by hand.
"""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from pm_pin.cli import main
from pm_pin.machine.model import Machine

ROOT = Path(__file__).resolve().parents[1]
FIVE_BAR = str(ROOT / "machines" / "five_bar" / "five_bar.toml")
KOSSEL = str(ROOT / "machines" / "kossel_delta" / "kossel_delta.toml")


def _run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    status = main(list(argv))
    out = capsys.readouterr()
    return status, out.out, out.err


@pytest.mark.parametrize("values", [["0"], ["0", "220", "5"]])
def test_ik_takes_exactly_one_number_per_task_letter(
    capsys: pytest.CaptureFixture[str], values: list[str]
) -> None:
    status, _, err = _run(capsys, "machine", "ik", FIVE_BAR, "--task", *values)
    assert status == 2
    assert f"--task takes 2 numbers (X [mm], Y [mm]), got {len(values)}" in err


def test_fk_inside_and_outside_the_limits(capsys: pytest.CaptureFixture[str]) -> None:
    m = Machine.load(KOSSEL)
    home_mm = [repr(float(v) * 1e3) for v in m.home_actuated]
    status, out, _ = _run(capsys, "machine", "fk", KOSSEL, "--values", *home_mm, "--json")
    assert status == 0 and json.loads(out)["within_limits"] is True
    above = repr(float(m.limits.upper[0]) * 1e3 + 0.5)  # carriage 1 half a millimetre too high
    status, out, err = _run(
        capsys, "machine", "fk", KOSSEL, "--values", above, *home_mm[1:], "--json"
    )
    assert status == 1 and json.loads(out)["within_limits"] is False
    assert "outside the limits" in err and "carriage1" in err


def test_verify_exits_1_when_the_machine_does_not_verify(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    for f in (ROOT / "machines" / "kossel_delta").iterdir():
        shutil.copy(f, tmp_path / f.name)
    path = tmp_path / "kossel_delta.toml"
    path.write_text(path.read_text().replace("Z_mm = 0", "Z_mm = 0.01", 1), encoding="utf-8")
    status, out, _ = _run(capsys, "machine", "verify", str(path), "--json")
    assert status == 1
    report = json.loads(out)
    assert report["verified"] is False
    assert report["home_fk_error_mm"] == pytest.approx(0.01, rel=1e-6)
    status, out, _ = _run(capsys, "machine", "verify", str(path))
    assert status == 1 and "NOT verified" in out


def test_view_sweeps_by_the_amplitude_in_mm(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "delta.html"
    # 20 mm of each carriage is well inside the delta's workspace (20 m would not be)
    status, _, err = _run(capsys, "machine", "view", KOSSEL, "--html", str(out), "--sweep")
    assert status == 0, err
    assert out.stat().st_size > 0
    status, _, err = _run(
        capsys, "machine", "view", KOSSEL, "--html", str(out), "--amplitude-mm", "-1"
    )
    assert status == 2 and "--amplitude-mm must be a finite number >= 0, got -1.0" in err


def test_chain_export_replaces_the_yaml_joints_unless_told_not_to(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    mujoco = pytest.importorskip("mujoco")
    robot = ROOT / "tests" / "data" / "own" / "stewart"
    urdf, yaml = str(robot / "robot.urdf"), str(robot / "robot.yaml")
    counts = {}
    for flags in ((), ("--no-replace",)):
        out = tmp_path / f"stewart{len(flags)}.xml"
        status, _, err = _run(capsys, "chain", "export", "mjcf", urdf, yaml, str(out), *flags)
        assert status == 0, err
        m = mujoco.MjModel.from_xml_path(str(out))
        counts[flags] = int(sum(t == mujoco.mjtJoint.mjJNT_BALL for t in m.jnt_type))
    # the YAML makes leg 1's ball (three revolutes in the URDF) a spherical joint
    assert counts[()] == 1 and counts[("--no-replace",)] == 0


def test_ik_reads_degrees_for_a_b_c(capsys: pytest.CaptureFixture[str]) -> None:
    toml = str(ROOT / "machines" / "hexapod" / "hexapod.toml")
    m = Machine.load(toml)
    task = [5.0, -3.0, 260.0, 2.0, -1.0, 4.0]
    status, out, err = _run(capsys, "machine", "ik", toml, "--task", *map(str, task), "--json")
    assert status == 0, err
    si = [t * (1e-3 if i < 3 else math.pi / 180.0) for i, t in enumerate(task)]
    legs_mm = [v * 1e3 for v in m.ik(si)]
    assert list(json.loads(out)["actuated"].values()) == pytest.approx(legs_mm, abs=1e-9)


def _full_step(m: Machine) -> np.ndarray:
    """One full step of each actuator's travel [m] or [rad]: lead / full steps per turn."""
    return np.array([a.drive.transmission.lead / a.drive.motor.full_steps for a in m.actuators])


@pytest.mark.parametrize(
    ("name", "move"),
    [
        ("five_bar", "line"),
        ("kossel_delta", "line"),
        ("hexapod", "line"),
        ("psus_paper", "paper-xyz"),
    ],
)
def test_plan_simulate_follows_a_resized_plan_to_the_machines_own_ik(
    capsys: pytest.CaptureFixture[str], name: str, move: str
) -> None:
    from pm_pin.machine.moves import path_from_word

    toml = str(ROOT / "machines" / name / f"{name}.toml")
    argv = ["machine", "plan", toml, "--trajectory", move, "--grid", "40", "--simulate"]
    status, out, err = _run(capsys, *argv, "--json")
    assert status == 0, err
    report = json.loads(out)
    assert report["size_passed"] is True and report["size_margin"] >= 1.0
    sim = report["simulation"]
    m = Machine.load(toml)
    assert sim["lost_steps"] == [False] * m.n_actuated
    assert all(0.0 < v < 0.5 for v in sim["max_tracking_error_full_steps"])
    assert sim["max_closure_drift_m_or_rad"] < 1e-6
    # the oracle: the machine's own IK of the path's end pose (the move asked for, built
    # here again), against the actuator values the simulation reached after settling
    path = path_from_word(move, m.task, *m.task_to_pose(m.home_task))
    end = path.evaluate(np.array([1.0]))
    ik_end = m.ik(m.pose_to_task(end.position[0], end.R[0]))
    per_unit = np.array([1e-3 if u == "mm" else math.pi / 180.0 for u in m.units()])
    reached = np.array(list(sim["final_actuated"].values())) * per_unit
    keys = [f"{a.joint}_{u}" for a, u in zip(m.actuators, m.units(), strict=True)]
    assert list(sim["final_actuated"]) == keys
    off = (reached - ik_end) / _full_step(m)
    assert np.all(np.abs(off) < 0.5), off


def test_plan_simulate_exits_1_when_the_bang_bang_optimum_loses_steps(
    capsys: pytest.CaptureFixture[str],
) -> None:
    """The delta's drive-only helix (test_machine_simulation's case): sized again it passes,
    but the optimum's torque steps throw a rotor more than a full step behind."""
    argv = ["machine", "plan", KOSSEL, "--trajectory", "helix", "--limits", "drive"]
    argv += ["--grid", "120", "--simulate"]
    status, out, err = _run(capsys, *argv, "--json")
    assert status == 1
    report = json.loads(out)
    assert report["size_passed"] is True  # the sizing alone would not have caught it
    sim = report["simulation"]
    behind = sim["max_tracking_error_full_steps"]
    assert any(sim["lost_steps"]) and sim["lost_steps"] == [b > 1.0 for b in behind]
    m = Machine.load(KOSSEL)
    lost = ", ".join(a.joint for a, x in zip(m.actuators, sim["lost_steps"], strict=True) if x)
    hint = "try --max-jerk-mm-s3"
    assert err == f"pm-pin machine plan: the stepper simulation loses steps on {lost}: {hint}\n"
    # the same lags in mm: one full step of the delta's carriages is lead / full steps
    lag_mm = np.array(list(sim["max_tracking_error"].values()))
    np.testing.assert_allclose(lag_mm * 1e-3 / _full_step(m), behind, rtol=1e-12)
    status, out, err = _run(capsys, *argv)
    assert status == 1 and f"lost steps {lost};" in out and "loses steps" in err
