"""``pm-pin plan``: outputs with units, files that load back, exit 0/1/2, one-line errors."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from pm_pin.cli import main


def run(capsys, *argv: str) -> tuple[int, str, str]:  # type: ignore[no-untyped-def]
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_plan_json_has_units_in_every_key(capsys) -> None:  # type: ignore[no-untyped-def]
    code, out, _ = run(capsys, "plan", "--json", "--grid", "120")
    assert code == 0
    data = json.loads(out)
    assert 0.5665 <= data["duration_s"] <= 1.03 * 0.5665
    assert data["limits"]["joint_max_velocity_mm_s"] == pytest.approx(80.0)
    assert data["slider_travel_mm"][2] == pytest.approx(37.32, abs=0.01)
    grid = data["grid"]
    assert len(grid["s"]) == len(grid["t_s"]) == len(grid["binding"]) == 120
    assert set(grid["binding"]) <= {"torque", "step rate", "joint speed", "joint acceleration"}

    # every number's key ends in its unit; dimensionless ones are listed
    dimensionless = {"microsteps", "safety_factor", "guard", "grid_points", "solver_passes", "s"}
    names = {"path", "limits", "motor", "screw", "binding", "binding_slider", "gcode_clips"}
    names |= {"current_setting"}
    units = ("_s", "_mm", "_V", "_Nm", "_per_s", "_mm_s", "_mm_s2")
    by_name = {"peak_utilisation", "binding_grid_points"}  # keyed by constraint name

    def check(d: dict[str, object]) -> None:
        for k, v in d.items():
            if isinstance(v, dict):
                if k not in by_name:
                    check(v)  # type: ignore[arg-type]
                continue
            assert k in dimensionless | names or k.endswith(units), k

    check(data)


def test_plan_writes_csv_plot_and_text(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    out, png = tmp_path / "plan.csv", tmp_path / "plan.png"
    code, text, _ = run(
        capsys, "plan", "--limits", "drive", "--grid", "100", "--out", str(out), "--plot", str(png)
    )
    assert code == 0, text
    assert "under the drive limits" in text and "binding" in text
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    rows = list(csv.DictReader(out.open()))
    assert len(rows) == 100
    t = np.array([float(r["t_s"]) for r in rows])
    assert np.all(np.diff(t) > 0)
    assert float(rows[-1]["s3_mm"]) - float(rows[0]["s3_mm"]) == pytest.approx(37.32, abs=0.01)
    # the CSV is a trajectory file size and plan read back
    code, text, _ = run(capsys, "size", "--trajectory", str(out))
    assert code == 0, text
    code, text, _ = run(
        capsys, "plan", "--trajectory", str(out), "--limits", "drive", "--grid", "60"
    )
    assert code == 0, text


@pytest.mark.parametrize("grid", ["400", "50"])
def test_sizing_a_plans_csv_gives_the_plans_margin(grid: str, tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    """plan -> CSV -> size: the torque margin is 1 / the plan's torque utilisation (1 %)."""
    out = tmp_path / "plan.csv"
    code, text, _ = run(
        capsys, "plan", "--limits", "drive", "--grid", grid, "--out", str(out), "--json"
    )
    assert code == 0, text
    plan = json.loads(text)
    util = plan["peak_utilisation"]["torque"]
    assert util <= 1.0 and (grid != "400" or util > 0.99)  # at 400 points torque binds
    rows = list(csv.DictReader(out.open()))
    # the CSV holds the plan's own grid: its times, exactly
    assert [float(r["t_s"]) for r in rows] == plan["grid"]["t_s"]
    code, text, err = run(capsys, "size", "--trajectory", str(out), "--json")
    assert code == 0, text + err
    assert "warning" not in err  # exact rates from the file: nothing estimated
    margin = min(a["torque_margin"] for a in json.loads(text)["axes"])
    assert margin == pytest.approx(1.0 / util, rel=0.01)


def test_paper_y_plans_with_a_still_slider(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    """paper-y leaves slider 3 still (its d1 is round-off, 1e-18): the plan is made, and
    its CSV sizes to the plan's own torque margin."""
    out = tmp_path / "y.csv"
    code, text, err = run(
        capsys,
        "plan",
        "--trajectory",
        "paper-y",
        "--limits",
        "drive",
        "--grid",
        "100",
        "--out",
        str(out),
        "--json",
    )
    assert code == 0, err
    plan = json.loads(text)
    rows = list(csv.DictReader(out.open()))
    s3 = [float(r["s3_mm"]) for r in rows]
    assert max(s3) - min(s3) < 1e-9 and max(abs(float(r["v3_mm_s"])) for r in rows) < 1e-9
    code, text, err = run(capsys, "size", "--trajectory", str(out), "--json")
    assert code == 0, text + err
    margin = min(a["torque_margin"] for a in json.loads(text)["axes"])
    assert margin == pytest.approx(1.0 / plan["peak_utilisation"]["torque"], rel=0.01)


def test_s_ddot_is_the_segments_own(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    """Each row's s'' is that of the segment starting there: s'(k+1)^2 - s'(k)^2 = 2 s'' ds."""
    out = tmp_path / "plan.csv"
    code, text, _ = run(capsys, "plan", "--limits", "drive", "--grid", "400", "--out", str(out))
    assert code == 0, text
    rows = list(csv.DictReader(out.open()))
    s = np.array([float(r["s"]) for r in rows])
    sd = np.array([float(r["s_dot_per_s"]) for r in rows])
    sdd = np.array([float(r["s_ddot_per_s2"]) for r in rows])
    u = np.diff(sd**2) / (2 * np.diff(s))
    np.testing.assert_allclose(sdd[:-1], u, rtol=1e-6, atol=1e-6 * np.max(np.abs(u)))


def test_plan_from_waypoints(capsys) -> None:  # type: ignore[no-untyped-def]
    code, out, _ = run(
        capsys, "plan", "--waypoints-deg", "0,0,0", "5,-3,2", "8,6,10", "--grid", "80", "--json"
    )
    assert code == 0
    assert json.loads(out)["path"] == "waypoints"


def test_gcode_and_a_config_that_runs_it(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    ngc = tmp_path / "plan.ngc"
    code, _, err = run(capsys, "plan", "--grid", "80", "--gcode", str(ngc))
    # the exported machine's A/B/C limits are for any move in its box: too slow for this plan
    assert code == 1 and "[AXIS_A] MAX_VELOCITY" in err and "slows the program down" in err
    assert ngc.exists() and "G93" in ngc.read_text()
    cfg = tmp_path / "cfg"
    code, _out, err = run(
        capsys, "plan", "--grid", "80", "--gcode", str(ngc), "--linuxcnc", str(cfg)
    )
    assert code == 0, err
    assert (cfg / "pm_pin.ini").exists() and "LinuxCNC configuration" in err  # a status line
    # the drive-only plan is faster than the exported joints allow
    code, _, err = run(
        capsys,
        "plan",
        "--limits",
        "drive",
        "--grid",
        "80",
        "--gcode",
        str(ngc),
        "--linuxcnc",
        str(cfg),
    )
    assert code == 1 and "[JOINT_2] MAX_VELOCITY = 80 mm/s" in err


def test_simulate_reports_lost_steps(capsys) -> None:  # type: ignore[no-untyped-def]
    code, out, err = run(capsys, "plan", "--limits", "drive", "--grid", "400", "--simulate")
    assert code == 1 and "loses steps" in err and "--max-jerk-mm-s3" in err
    code, out, err = run(
        capsys,
        "plan",
        "--limits",
        "drive",
        "--grid",
        "400",
        "--simulate",
        "--max-jerk-mm-s3",
        "6e6",
    )
    assert code == 0, err
    assert "lost steps none" in out


def test_an_infeasible_path_exits_1_and_writes_nothing(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "x.csv"
    code, _, err = run(capsys, "plan", "--waypoints-deg", "0,0,0", "60,0,0", "--out", str(out))
    assert code == 1
    assert err.count("\n") == 1 and "infeasible path at s = " in err and "leg 3" in err
    assert not out.exists()


@pytest.mark.parametrize(
    ("argv", "flag"),
    [
        (["--grid", "5"], "--grid"),
        (["--max-jerk-mm-s3", "-1"], "--max-jerk-mm-s3"),
        (["--segment-ms", "0"], "--segment-ms"),
        (["--safety-factor", "0.5"], "--safety-factor"),
        (["--amplitude-deg", "nan"], "--amplitude-deg"),
        (["--payload-kg", "-2"], "--payload-kg"),
        (["--waypoints-deg", "1,2"], "--waypoints-deg"),
        (["--waypoints-deg", "a,b,c", "1,2,3"], "--waypoints-deg"),
        (["--waypoints-deg", "1,2,3"], "--waypoints-deg"),
        (["--waypoints-deg", "0,0,0", "1,2,3", "--trajectory", "paper-x"], "--waypoints-deg"),
        (["--trajectory", "missing.csv"], "--trajectory"),
        (["--motor", "nema99"], "motor"),
        (["--linuxcnc", "somewhere"], "--gcode"),
    ],
)
def test_bad_input_exits_2_naming_the_flag(
    tmp_path: Path, capsys, argv: list[str], flag: str
) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "out.csv"
    code, _, err = run(capsys, "plan", "--grid", "50", "--out", str(out), *argv)
    assert code == 2
    assert err.count("\n") == 1 and flag in err and "Traceback" not in err
    assert not out.exists()


def test_an_unknown_limit_set_is_an_argparse_error(capsys) -> None:  # type: ignore[no-untyped-def]
    code, _, err = run(capsys, "plan", "--limits", "fast")
    assert code == 2 and "--limits" in err and err.count("\n") == 1
