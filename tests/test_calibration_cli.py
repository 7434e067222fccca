"""``pm-pin calibrate``: plan, fit, regenerate; files written together; one-line errors."""

from __future__ import annotations

import csv
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

import pm_pin
from pm_pin.calibration import (
    Measurements,
    SimulatedMachine,
    random_machine,
    read_measurements,
    write_measurements,
)
from pm_pin.cli import main
from pm_pin.rotations import rotation_xyz


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def planned(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("plan")
    code = main(
        [
            "calibrate",
            "plan",
            "30",
            "--csv",
            str(folder / "plan.csv"),
            "--ngc",
            str(folder / "plan.ngc"),
            "--candidates",
            "800",
            "--quiet",
        ]
    )
    assert code == 0
    return folder


def _plan_angles(folder: Path) -> np.ndarray:
    rows = list(csv.DictReader((folder / "plan.csv").open()))
    return np.radians([[float(r[f"target_{c}_deg"]) for c in "abc"] for r in rows])


@pytest.fixture(scope="module")
def measured(planned: Path) -> tuple[Path, pm_pin.MechanismParams]:
    """The planned poses measured on a simulated machine, plus hold-out poses."""
    rng = np.random.default_rng(808)
    sim = SimulatedMachine(random_machine(rng))
    ang = _plan_angles(planned)
    fit = sim.measure(rotation_xyz(*ang.T), rng)
    more = np.radians(rng.uniform([-8, -7, -5], [8, 8, 20], size=(30, 3)))
    hold = sim.measure(rotation_xyz(*more.T), rng, holdout=True)
    path = planned / "measurements.csv"
    write_measurements(path, fit.concat(hold))
    return path, sim.true_params


def test_plan_writes_csv_and_gcode_that_agree(planned: Path, capsys) -> None:
    text = (planned / "plan.csv").read_text()
    assert text.splitlines()[0] == (
        "pose,target_a_deg,target_b_deg,target_c_deg,joint1_mm,joint2_mm,joint3_mm"
    )
    rows = list(csv.DictReader(text.splitlines()))
    assert len(rows) == 30
    ngc = (planned / "plan.ngc").read_text()
    moves = re.findall(r"^G1 A(-?[\d.]+) B(-?[\d.]+) C(-?[\d.]+) F(\d+)$", ngc, re.M)
    assert len(moves) == 31  # the 30 poses and back home
    assert ngc.count("G4 P2") == 30 and ngc.rstrip().endswith("M2")
    mech = pm_pin.Mechanism()
    for row, move in zip(rows, moves, strict=False):
        a = [float(row[f"target_{c}_deg"]) for c in "abc"]
        assert [float(v) for v in move[:3]] == a  # the program goes where the CSV says
        q = mech.ik(rotation_xyz(*np.radians(a))) * 1e3
        assert np.allclose(q, [float(row[f"joint{i}_mm"]) for i in (1, 2, 3)], atol=1e-9)
    # within the exported machine's axis box and its speed
    from pm_pin.export.linuxcnc import machine_limits

    lim = machine_limits()
    ang = np.array([[float(v) for v in m[:3]] for m in moves])
    assert np.all(ang >= np.array(lim.axis_min_deg)) and np.all(ang <= np.array(lim.axis_max_deg))
    assert all(int(m[3]) <= 60 * lim.axis_max_velocity for m in moves)


def test_plan_json(capsys) -> None:
    code, out, err = run(capsys, "calibrate", "plan", "12", "--json", "--candidates", "300")
    assert code == 0 and "planning" in err  # progress on stderr, JSON alone on stdout
    d = json.loads(out)
    assert len(d["poses"]) == 12 and d["factor_vs_random"] > 1.0
    assert d["written"] == []


def test_fit_writes_params_and_everything_regenerated(
    measured: tuple[Path, pm_pin.MechanismParams], tmp_path: Path, capsys
) -> None:
    path, _ = measured
    out = tmp_path / "cal.toml"
    export = tmp_path / "regen"
    code, text, err = run(
        capsys, "calibrate", str(path), "--out", str(out), "--export", str(export)
    )
    assert code == 0, text + err
    assert "the model explains the data" in text
    assert "not seen" in text and "merged into" in text
    assert re.search(r"orientation error RMS [\d.]+ -> [\d.]+ deg", text)
    params = pm_pin.MechanismParams.load(out)
    assert params.as_built
    for name in (
        "pm_pin.toml",
        "description/pm_pin.urdf",
        "description/pm_pin.yaml",
        "pm_pin.xml",
        "linuxcnc/pm_pin.ini",
        "linuxcnc/pmpinkins.comp",
        "sizing.txt",
    ):
        assert (export / name).is_file(), name
    assert pm_pin.MechanismParams.load(export / "pm_pin.toml") == params
    assert not list(tmp_path.rglob(".*.tmp"))
    # the C kinematics carries the zero offsets, the sizing compares the two machines
    comp = (export / "linuxcnc/pmpinkins.comp").read_text()
    zero = re.search(r"\.zero = \{([^}]+)\}", comp).group(1)  # type: ignore[union-attr]
    assert [float(v) for v in zero.split(",")] == pytest.approx(
        [v * 1e3 for v in params.slider_zero_offset], abs=1e-12
    )
    assert "design -> as built" in (export / "sizing.txt").read_text()
    # the other commands take the calibrated file: ik gives travels and the joints
    code, text, _ = run(capsys, "ik", "--xyz", "5", "-3", "4", "--json", "--params", str(out))
    d = json.loads(text)
    R = rotation_xyz(*np.radians([5, -3, 4]))
    s = pm_pin.Mechanism(params).ik(R) * 1e3
    assert np.allclose(d["slider_travel_mm"], s, atol=1e-9)
    assert np.allclose(d["joint_mm"], s - np.array(params.slider_zero_offset) * 1e3, atol=1e-9)
    code, _, _ = run(capsys, "export", "urdf", str(tmp_path / "u"), "--params", str(out))
    assert code == 0


def test_fit_json_and_poses_plan(measured: tuple[Path, pm_pin.MechanismParams], capsys) -> None:
    path, _ = measured
    code, out, _ = run(capsys, "calibrate", str(path), "--json", "--poses-plan", "25", "--quiet")
    assert code == 0
    d = json.loads(out)
    assert d["fit_poses"] == 25 and d["holdout_poses"] == 60 - 25
    v = d["validation"]
    assert v["explained"] and v["after"]["rms_deg"] < v["before"]["rms_deg"] / 4
    names = [p["name"] for p in d["parameters"]]
    assert len(names) == 33 and all((p["std"] is None) != p["fitted"] for p in d["parameters"])
    assert {f["name"] for f in d["identifiability"]["fixed"]} >= {"o1_x", "b1_along"}


def test_unmodelled_error_exits_1(tmp_path: Path, capsys, planned: Path) -> None:
    rng = np.random.default_rng(5)
    sim = SimulatedMachine(random_machine(rng))
    m = sim.measure(rotation_xyz(*_plan_angles(planned).T), rng)
    # tell the fit the noise is 5 times smaller than it is: the residuals cannot be explained
    small = Measurements(
        m.joints, m.kind, m.R, m.tilt, m.sigma_joint / 5, m.sigma_angle / 5, m.holdout, m.labels
    )
    path = write_measurements(tmp_path / "m.csv", small)
    code, out, _ = run(capsys, "calibrate", str(path), "--out", str(tmp_path / "c.toml"), "--quiet")
    assert code == 1
    assert "it does not: unmodelled error" in out
    assert (tmp_path / "c.toml").exists()  # the calibrated machine is written all the same


def test_keep_weak_fits_converge_and_name_what_they_cannot_fit(
    tmp_path: Path, capsys, planned: Path
) -> None:
    R = rotation_xyz(*_plan_angles(planned).T)
    for seed in range(4):
        rng = np.random.default_rng(300 + seed)
        meas = SimulatedMachine(random_machine(rng)).measure(R, rng)
        path = write_measurements(tmp_path / f"m{seed}.csv", meas)
        code, out, err = run(capsys, "calibrate", str(path), "--keep-weak", "--quiet")
        assert code in (0, 1), err  # 2 would be a fit that did not converge
        assert "did not converge" not in err
        for leg in (1, 2, 3):
            assert f"rod{leg} (rod {leg} length): known only to +-" in out, out
            assert f"taken up by zero{leg}" in out
            zero = next(line for line in out.splitlines() if line.startswith(f"zero{leg} "))
            assert "effective (with rod" in zero, zero  # a value, not the part measured alone
        code, out, _ = run(capsys, "calibrate", str(path), "--keep-weak", "--quiet", "--json")
        d = json.loads(out)
        reasons = {f["name"]: f for f in d["identifiability"]["fixed"]}
        assert all(reasons[f"rod{i}"]["reason"] == "beyond the bound" for i in (1, 2, 3))
        assert reasons["rod1"]["taken_up_by"] == ["zero1"]
        zero1 = next(p for p in d["parameters"] if p["name"] == "zero1")
        assert zero1["effective"] and zero1["fitted"] and not zero1["at_bound"]
        assert d["at_bound"] == []


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["calibrate", "plan"], "plan needs the number of poses"),
        (["calibrate", "plan", "x"], "whole number"),
        (["calibrate", "plan", "5", "--out", "p.toml"], "--out is for a fit"),
        (["calibrate", "missing.csv"], "missing.csv: file not found"),
        (["calibrate", "plan", "100000", "--candidates", "50"], "within [1, 10000]"),
        (["calibrate", "plan", "40", "--candidates", "30"], "safe"),
    ],
)
def test_bad_input_is_one_line_and_status_2(
    argv: list[str], message: str, capsys, tmp_path: Path, monkeypatch
) -> None:
    monkeypatch.chdir(tmp_path)
    code, out, err = run(capsys, *argv, "--quiet")
    assert code == 2, out + err
    line = err.strip().splitlines()
    assert len(line) == 1 and message in line[0], err


def test_bad_measurement_file_names_line_and_column(tmp_path: Path, capsys) -> None:
    path = tmp_path / "m.csv"
    path.write_text(
        "pose,joint1_mm,joint2_mm,joint3_mm,a_deg,b_deg,c_deg,sigma_joint_mm,sigma_angle_deg\n"
        "p1,100,110,105,1,2,3,0.05,0.01\n"
        "p2,100,abc,105,1,2,3,0.05,0.01\n"
    )
    code, _, err = run(capsys, "calibrate", str(path), "--quiet")
    assert code == 2
    assert f"{path}, line 3, column joint2_mm: not a number: 'abc'" in err
    # and a pose out of the fit's reach: fewer residuals than parameters
    path.write_text(
        "pose,joint1_mm,joint2_mm,joint3_mm,a_deg,b_deg,c_deg,sigma_joint_mm,sigma_angle_deg\n"
        "p1,106.4625,106.4625,106.4625,0,0,0,0.05,0.01\n"
    )
    code, _, err = run(capsys, "calibrate", str(path), "--quiet")
    assert code == 2 and "no degree of freedom" in err


def test_measurement_file_from_a_plan_reads(planned: Path, tmp_path: Path) -> None:
    # the plan's CSV plus the measured columns is a measurement file
    lines = (planned / "plan.csv").read_text().splitlines()
    out = [lines[0] + ",a_deg,b_deg,c_deg,sigma_joint_mm,sigma_angle_deg"]
    for line in lines[1:]:
        cells = line.split(",")
        out.append(line + f",{cells[1]},{cells[2]},{cells[3]},0.05,0.01")
    path = tmp_path / "m.csv"
    path.write_text("\n".join(out) + "\n")
    m = read_measurements(path)
    assert len(m) == 30 and m.labels[0] == "p1"
    assert m.sigma_angle[0] == pytest.approx(math.radians(0.01))
