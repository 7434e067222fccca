"""The pm-pin command line: outputs, files, and one-line errors."""

from __future__ import annotations

import csv
import json
import math
import subprocess
import sys

import numpy as np
import pytest

import pm_pin
from pm_pin.cli import main
from pm_pin.drive import Drive, StepGenerator
from pm_pin.machine.sizing import size_drive
from pm_pin.psus.workspace import WorkspaceLimits, workspace_summary
from pm_pin.rotations import euler_xyz, rotation_xyz, rotation_z
from pm_pin.trajectory import paper_motion


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_ik_json(capsys) -> None:
    code, out, _ = run(capsys, "ik", "--xyz", "10", "-5", "3", "--json")
    assert code == 0
    s = json.loads(out)["slider_travel_mm"]
    expect = pm_pin.Mechanism().ik(rotation_xyz(*np.radians([10, -5, 3]))) * 1e3
    assert np.allclose(s, expect, atol=1e-9)


def test_ik_text_home(capsys) -> None:
    code, out, _ = run(capsys, "ik", "--xyz", "0", "0", "0")
    assert code == 0 and out.count("106.4625 mm") == 3


def test_fk_json_lists_modes_that_close(capsys) -> None:
    mech = pm_pin.Mechanism()
    s = mech.ik(rotation_xyz(*np.radians([10, 10, 10]))) * 1e3
    code, out, _ = run(capsys, "fk", *(f"{v:.12f}" for v in s), "--json")
    assert code == 0
    modes = json.loads(out)["modes"]
    assert len(modes) == 2
    assert sorted(m["jacobian_det_sign"] for m in modes) == [-1, 1]
    assert any(np.allclose(m["xyz_deg"], [10, 10, 10], atol=1e-8) for m in modes)
    for m in modes:
        R = rotation_xyz(*np.radians(m["xyz_deg"]))
        assert np.allclose(mech.ik(R) * 1e3, s, atol=1e-8)


def test_fk_text(capsys) -> None:
    code, out, _ = run(capsys, "fk", "106.4625", "106.4625", "106.4625")
    assert code == 0 and "real assembly modes" in out and "<- home mode" in out


def test_params_file(tmp_path, capsys) -> None:
    path = tmp_path / "p.toml"
    pm_pin.MechanismParams(L=0.27).save(path)
    code, out, _ = run(capsys, "ik", "--xyz", "0", "0", "0", "--json", "--params", str(path))
    expect = pm_pin.Mechanism(pm_pin.MechanismParams(L=0.27)).ik(np.eye(3)) * 1e3
    assert code == 0 and np.allclose(json.loads(out)["slider_travel_mm"], expect)


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["ik", "--xyz", "1", "2"], "expected 3 arguments"),
        (["ik", "--xyz", "a", "0", "0"], "argument --xyz: must be a number, got 'a'"),
        (["ik", "--xyz", "40", "0", "0"], "leg 3 cannot reach"),
        (["ik", "--xyz", "nan", "0", "0"], "finite"),
        (["fk", "1", "2"], "required"),
        (["fk", "300", "100", "100"], "outside its rail"),
        (["fk", "0", "0", "0"], "cannot close"),
        (["ik", "--xyz", "0", "0", "0", "--params", "/nonexistent.toml"], "not found"),
        (["reproduce", "--samples", "1"], "samples"),
        (["frobnicate"], "invalid choice"),
    ],
)
def test_bad_input_is_one_line_exit_2(capsys, argv: list[str], needle: str) -> None:
    try:
        code = main(argv)
    except SystemExit as exc:
        code = exc.code
    out, err = capsys.readouterr()
    assert code == 2
    assert out == ""
    assert needle in err
    assert len(err.strip().splitlines()) == 1
    assert "Traceback" not in err


@pytest.mark.integration
def test_reproduce_writes_csv_and_png(tmp_path) -> None:
    out = tmp_path / "rep"
    proc = subprocess.run(
        [sys.executable, "-m", "pm_pin.cli", "reproduce", "--out", str(out)],
        capture_output=True,
        text=True,
        check=True,
        timeout=120,
    )
    assert "B3C3" in proc.stdout and "B3C3" not in proc.stderr  # the table is the result
    assert "pm-pin reproduce: wrote " in proc.stderr and "wrote" not in proc.stdout  # status
    mech = pm_pin.Mechanism()
    for name in ("x", "y", "z", "xyz"):
        rows = list(csv.DictReader((out / f"paper_{name}.csv").open()))
        assert list(rows[0]) == ["t_s", "B1C1_mm", "B2C2_mm", "B3C3_mm"]
        assert len(rows) == 401  # the shared default of --samples
        last = rows[-1]
        angles = [10.0 if axis in name else 0.0 for axis in "xyz"]
        expect = mech.ik(rotation_xyz(*np.radians(angles))) * 1e3
        got = [float(last[f"B{i}C{i}_mm"]) for i in (1, 2, 3)]
        assert np.allclose(got, expect, atol=1e-8)
        png = (out / f"paper_{name}.png").read_bytes()
        assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
    assert (out / "paper_fig5.png").exists()
    try:
        import mujoco  # noqa: F401
    except ImportError:
        assert "MuJoCo comparison skipped" in proc.stdout
    else:
        assert (out / "paper_engines.png").read_bytes()[:4] == b"\x89PNG"
        diff = float(proc.stdout.split("largest slider travel difference ")[1].split()[0])
        assert diff < 1e-3  # mm
    html = (out / "paper_xyz.html").read_text()
    assert "<html" in html[:1000].lower() and len(html) > 100_000
    assert not list(out.glob(".*.tmp"))


@pytest.mark.integration
def test_console_script_installed() -> None:
    from pathlib import Path

    script = Path(sys.executable).parent / "pm-pin"  # next to the interpreter, venv or not
    proc = subprocess.run([str(script), "--help"], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and "reproduce" in proc.stdout


def test_euler_of_json_modes_round_trip(capsys) -> None:
    code, out, _ = run(capsys, "fk", "110", "100", "120", "--json")
    assert code == 0
    for m in json.loads(out)["modes"]:
        R = rotation_xyz(*np.radians(m["xyz_deg"]))
        assert np.allclose(np.degrees(euler_xyz(R)), m["xyz_deg"])


def test_workspace_json_and_plot(tmp_path, capsys) -> None:
    plot = tmp_path / "ws.png"
    code, out, _ = run(
        capsys, "workspace", "--resolution-deg", "6", "--json", "--no-progress", "--plot", str(plot)
    )
    assert code == 0
    summary = json.loads(out)
    for key in (
        "tilt_cone_deg",
        "tilt_cone_cause",
        "torsion_range_deg",
        "torsion_limit_causes",
        "gci",
        "reachable_fraction",
    ):
        assert key in summary
    lo, hi = summary["torsion_range_deg"]
    assert lo < 0 < hi and 0 < summary["tilt_cone_deg"] < 90
    assert 0 < summary["gci"] < 1 and 0 < summary["reachable_fraction"] < 1
    assert plot.read_bytes()[:4] == b"\x89PNG"


def test_workspace_rejects_bad_resolution(capsys) -> None:
    code, _, err = run(capsys, "workspace", "--resolution-deg", "0")
    assert code == 2 and "--resolution-deg" in err


def test_verify_json_reports_the_papers_counts(capsys) -> None:
    code, out, _ = run(capsys, "verify", "--json")
    d = json.loads(out)
    assert code == 0
    assert d["parts"] == 11
    assert d["joints"]["spherical"] == 4 and d["joints"]["universal"] == 3
    assert d["joints"]["prismatic"] == 3 and d["joints"]["fixed"] == 4
    assert (d["gruebler_dof"], d["jacobian_dof"], d["dof_with_motions"]) == (3, 3, 0)
    assert d["redundant_constraints"] == 0


def test_verify_text_and_pose(capsys) -> None:
    code, out, _ = run(capsys, "verify", "--xyz", "5", "-3", "2")
    assert code == 0 and "Gruebler" in out and "0 Degrees of Freedom with the slider" in out


def test_export_urdf_matches_committed_description(tmp_path, capsys) -> None:
    from pathlib import Path

    code, out, err = run(capsys, "export", "urdf", str(tmp_path / "d"))
    assert code == 0 and "pm_pin.urdf" in err and out == ""  # a status line, on stderr
    committed = Path(__file__).resolve().parents[1] / "description"
    for name in ("pm_pin.urdf", "pm_pin.yaml"):
        assert (tmp_path / "d" / name).read_text() == (committed / name).read_text()


def test_view_html(tmp_path, capsys) -> None:
    path = tmp_path / "anim.html"
    code, out, err = run(capsys, "view", "--html", str(path), "--trajectory", "paper-y")
    assert code == 0 and "pm-pin view: wrote" in err and "wrote" not in out
    text = path.read_text()
    assert text.lstrip().lower().startswith("<!doctype html") or "<html" in text[:500].lower()
    assert len(text) > 100_000  # the viewer is inline: no network needed


def _children(pid: int) -> list[int]:
    """Process ids whose parent is ``pid`` (from /proc)."""
    from pathlib import Path

    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


@pytest.mark.integration
def test_view_live_serves_and_cleans_up() -> None:
    import os
    import signal
    import urllib.request

    proc = subprocess.Popen(
        [sys.executable, "-m", "pm_pin.cli", "view"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        line = proc.stdout.readline()
        assert "meshcat viewer at http://" in line, line + proc.stderr.read()
        url = line.split(" at ", 1)[1].split()[0]
        with urllib.request.urlopen(url, timeout=10) as resp:
            assert resp.status == 200
        servers = _children(proc.pid)
        assert servers, "the viewer should run meshcat's server as a subprocess"
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=20) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
    for pid in servers:  # the server subprocess is gone with the viewer
        assert not os.path.exists(f"/proc/{pid}") or "zombie" in open(f"/proc/{pid}/status").read()


def test_export_mjcf_loads_in_pinocchio(tmp_path, capsys) -> None:
    import pinocchio as pin

    path = tmp_path / "pm.xml"
    code, out, err = run(capsys, "export", "mjcf", str(path))
    assert code == 0 and "pm-pin export mjcf: wrote" in err and out == ""
    model = pin.buildModelFromMJCF(str(path))
    mech = pm_pin.Mechanism()
    p = mech.params
    moving = p.platform_mass + p.payload_mass + 3 * (p.rod_mass + p.slider_mass)
    total = sum(model.inertias[j].mass for j in range(1, model.njoints))
    assert total == pytest.approx(moving, rel=1e-6)


def test_export_linuxcnc_writes_a_configuration(tmp_path, capsys) -> None:
    code, out, _ = run(capsys, "export", "linuxcnc", str(tmp_path / "cnc"), "--screw", "tr8x2")
    assert code == 0 and "halcompile --install" in out
    ini = (tmp_path / "cnc" / "pm_pin.ini").read_text()
    assert "KINEMATICS" in ini and "pmpinkins" in ini
    # the step scale comes from the drive: 200 full steps x 8 microsteps / 2 mm lead
    assert "SCALE = 800" in ini.replace("800.0", "800")
    comp = (tmp_path / "cnc" / "pmpinkins.comp").read_text()
    assert "kinematicsInverse" in comp and "kinematicsForward" in comp


@pytest.mark.integration
def test_version_and_python_m(capsys) -> None:
    import pm_pin

    code, out, _ = run(capsys, "--version")
    assert code == 0 and out.strip() == f"pm-pin {pm_pin.__version__}"
    proc = subprocess.run(
        [sys.executable, "-m", "pm_pin", "ik", "--xyz", "0", "0", "0", "--json"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 0
    assert json.loads(proc.stdout)["slider_travel_mm"] == pytest.approx([106.4625] * 3, abs=1e-4)


def test_branch_plus_one_says_what_would_allow_it(capsys) -> None:
    code, _, err = run(capsys, "ik", "--xyz", "0", "0", "0", "--branch", "1")
    assert code == 2
    assert "IK branch +1" in err and "no rod length" in err and "branch -1" in err


def test_workspace_flags_reach_the_limits(capsys) -> None:
    code, out, _ = run(
        capsys,
        "workspace",
        "--resolution-deg",
        "10",
        "--json",
        "--no-progress",
        "--rail-margin-mm",
        "20",
        "--max-condition",
        "30",
    )
    assert code == 0
    got = json.loads(out)
    lim = WorkspaceLimits(rail_margin=0.020, max_type1_condition=30.0, max_type2_condition=30.0)
    want = workspace_summary(pm_pin.Mechanism(), resolution_deg=10.0, limits=lim)
    assert got["limits"]["rail_margin_mm"] == 20.0
    assert got["limits"]["max_type2_condition"] == 30.0
    for key in ("tilt_cone_deg", "torsion_range_deg", "reachable_fraction", "gci"):
        assert got[key] == want[key], key


def test_size_flags_reach_the_drive(capsys) -> None:
    code, out, _ = run(
        capsys,
        "size",
        "--json",
        "--samples",
        "101",
        "--supply-voltage-v",
        "12",
        "--base-period-ns",
        "50000",
    )
    d = json.loads(out)
    assert code == (0 if d["passed"] else 1)
    assert d["supply_voltage_V"] == 12.0
    for ax in d["axes"]:
        assert ax["max_step_rate_per_s"] == 1e9 / (2 * 50_000)  # steplen + stepspace
    rep = size_drive(
        pm_pin.Mechanism(),
        paper_motion("xyz", samples=101, profile="smooth"),
        Drive(supply_voltage=12.0, stepgen=StepGenerator(base_period_ns=50_000)),
    )
    assert [a["available_torque_Nm"] for a in d["axes"]] == [
        a.available_torque_Nm for a in rep.axes
    ]


def test_verify_exits_1_at_a_parallel_singularity(capsys) -> None:
    mech = pm_pin.Mechanism()
    lo, hi = math.radians(-20.0), math.radians(-10.0)
    sign_hi = mech.singularity_report(rotation_z(hi)).det_sign
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if mech.singularity_report(rotation_z(mid)).det_sign == sign_hi:
            hi = mid
        else:
            lo = mid
    code, out, _ = run(capsys, "verify", "--xyz", "0", "0", repr(math.degrees(0.5 * (lo + hi))))
    assert code == 1 and "Model verification FAILED" in out


@pytest.mark.parametrize("flag", ["--duration-s", "--supply-voltage-v"])
def test_open_bounds_refuse_the_bound(capsys, flag: str) -> None:
    code, _, err = run(capsys, "size", flag, "0")
    assert code == 2 and f"argument {flag}: must be > 0" in err
