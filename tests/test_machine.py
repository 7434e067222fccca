"""The machine file, the Machine class and the four shipped machines.

Every machine verifies (DOF by rank = actuators, home consistent); IK -> FK round
trips at random task points; each machine's IK is checked against a closed form
written here from its generation parameters (the paper's closed-form Mechanism,
the delta's and the hexapod's strut formulas as lineardeltakins and genhexkins
compute them, the five-bar's circle intersection); the generated files are up to
date; bad machine files are refused naming the file, the key and the value.
"""

from __future__ import annotations

import importlib.util
import json
import math
import shutil
import subprocess
import sys
from functools import cache
from pathlib import Path

import numpy as np
import pytest

import pm_pin
from pm_pin.drive.transmission import AxisDrive, Belt, Gearbox
from pm_pin.errors import DescriptionError
from pm_pin.machine.model import Machine, matrix_rpy, rpy_matrix
from pm_pin.rotations import rotation_xyz

ROOT = Path(__file__).resolve().parents[1]
MACHINES = ("psus_paper", "kossel_delta", "hexapod", "five_bar")
#: Half-widths of the random task boxes about home: mm for X Y Z, deg for A B C.
BOX = {
    "psus_paper": (10.0, 10.0, 10.0),
    "kossel_delta": (60.0, 60.0, 60.0),
    "hexapod": (30.0, 30.0, 30.0, 8.0, 8.0, 8.0),
    "five_bar": (60.0, 60.0),
}


def _generator():  # type: ignore[no-untyped-def]
    spec = importlib.util.spec_from_file_location(
        "machines_generate", ROOT / "machines" / "generate.py"
    )
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


GEN = _generator()


@cache
def machine(name: str) -> Machine:
    return Machine.load(ROOT / "machines" / name / f"{name}.toml")


def _si(m: Machine) -> np.ndarray:
    return np.array([1e-3 if u == "mm" else math.pi / 180 for u in m.task_units()])


def _random_tasks(name: str, n: int, seed: int = 5) -> np.ndarray:
    m = machine(name)
    rng = np.random.default_rng(seed)
    return m.home_task + rng.uniform(-1.0, 1.0, (n, len(m.task))) * np.array(BOX[name]) * _si(m)


# ---------------------------------------------------------------- every machine
@pytest.mark.parametrize("name", MACHINES)
def test_verify_passes(name: str) -> None:
    m = machine(name)
    rep = m.verify()
    assert rep["verified"], rep["problems"]
    assert rep["dof"] == m.n_actuated == rep["actuated"]
    assert rep["uncontrolled_dof"] == 0
    assert rep["home_fk_error_mm"] <= 1e-9 and rep["home_fk_error_deg"] <= 1e-9
    assert rep["home_ik_error"] <= 1e-9


@pytest.mark.parametrize("name", MACHINES)
def test_ik_fk_round_trip(name: str) -> None:
    m = machine(name)
    for task in _random_tasks(name, 12):
        qa = m.ik(task)
        m.check_limits(qa)
        back = m.fk(qa)
        assert np.max(np.abs((back - task) / _si(m))) < 1e-9  # mm or deg
        q = m.fk_q(qa)
        assert np.max(np.abs(m.cm.residual(q))) < 1e-12


@pytest.mark.parametrize("name", MACHINES)
def test_generated_files_are_up_to_date(name: str, tmp_path: Path) -> None:
    folder = ROOT / "machines" / name
    if name == "psus_paper":
        files = GEN.psus_paper(tmp_path)
        for fname in ("pm_pin.urdf", "pm_pin.yaml"):
            files[fname] = (tmp_path / fname).read_text(encoding="utf-8")
    else:
        files = {"kossel_delta": GEN.kossel, "hexapod": GEN.hexapod, "five_bar": GEN.five_bar}[
            name
        ]()
    for fname, text in files.items():
        assert (folder / fname).read_text(encoding="utf-8") == text, (
            f"{fname}: run machines/generate.py"
        )
    assert (ROOT / "docs" / "img" / "machines" / f"{name}.png").is_file()


# ---------------------------------------------------------------- the paper's 3-PSU/S
def test_psus_machine_equals_the_closed_form() -> None:
    """Machine IK of A B C (R = Rz(C) Ry(B) Rx(A)) equals Mechanism.ik of that R; FK likewise."""
    m = machine("psus_paper")
    mech = pm_pin.Mechanism()
    rng = np.random.default_rng(11)
    for abc in np.radians(rng.uniform(-10.0, 10.0, (15, 3))):
        R = rpy_matrix(*abc)
        s = mech.ik(R)
        assert np.max(np.abs(m.ik(abc) - s)) * 1e3 < 1e-9  # mm
        R_fk = mech.fk(s, guess=R)
        assert math.degrees(np.max(np.abs(m.fk(s) - matrix_rpy(R_fk)))) < 1e-9


def test_psus_task_angles_map_to_the_papers_euler_angles() -> None:
    """The paper's angles (alpha, beta, gamma): A B C = rpy of Rx(alpha) Ry(beta) Rz(gamma)."""
    m = machine("psus_paper")
    mech = pm_pin.Mechanism()
    xyz = np.radians([10.0, 10.0, 10.0])
    R = rotation_xyz(*xyz)
    abc = matrix_rpy(R)
    assert np.max(np.abs(m.ik(abc) - mech.ik(R))) * 1e3 < 1e-9
    assert not np.allclose(abc, xyz, atol=1e-3)  # the conventions differ beyond small angles
    single = np.radians([0.0, 7.0, 0.0])  # one axis at a time they coincide
    assert np.allclose(matrix_rpy(rotation_xyz(*single)), single, atol=1e-15)


# ---------------------------------------------------------------- the delta
def _delta_closed_form(p_mm: np.ndarray) -> np.ndarray:
    """lineardeltakins' inverse: carriage i at Z + sqrt(L^2 - |R e_i - (X, Y)|^2) [mm]."""
    k = GEN.KOSSEL
    R, L = k["R_mm"], k["L_mm"]
    out = []
    for th in k["tower_deg"]:
        e = np.array([math.cos(math.radians(th)), math.sin(math.radians(th))])
        dxy = R * e - p_mm[:2]
        out.append(p_mm[2] + math.sqrt(L * L - dxy @ dxy))
    return np.array(out)


def test_delta_matches_the_lineardeltakins_formula_and_keeps_its_orientation() -> None:
    m = machine("kossel_delta")
    rep = m.verify()
    assert rep["jacobian_dof"] == 3 and rep["idle_dof"] == 0
    assert rep["orientation_change_deg"] < 1e-9
    _, R_home = m.frame_pose(m.fk_q(m.home_actuated))
    for task in _random_tasks("kossel_delta", 10):
        qa = m.ik(task)
        assert np.max(np.abs(qa * 1e3 - _delta_closed_form(task * 1e3))) < 1e-9
        _, R = m.frame_pose(m.fk_q(qa))
        assert np.max(np.abs(R - R_home)) < 1e-12  # the effector does not rotate


LINUXCNC_PYTHON = Path("/usr/bin/python3")


def _has_lineardeltakins() -> bool:
    if not LINUXCNC_PYTHON.exists():
        return False
    run = subprocess.run(
        [str(LINUXCNC_PYTHON), "-c", "import lineardeltakins"], capture_output=True, check=False
    )
    return run.returncode == 0


@pytest.mark.skipif(not _has_lineardeltakins(), reason="LinuxCNC's lineardeltakins Python module")
def test_delta_matches_linuxcnc_lineardeltakins() -> None:
    m = machine("kossel_delta")
    k = GEN.KOSSEL
    tasks = _random_tasks("kossel_delta", 6, seed=9) * 1e3
    code = (
        "import json, sys, lineardeltakins as l\n"
        f"l.set_geometry({k['R_mm']!r}, {k['L_mm']!r})\n"
        "print(json.dumps([l.inverse(*p) for p in json.loads(sys.argv[1])]))\n"
    )
    run = subprocess.run(
        [str(LINUXCNC_PYTHON), "-c", code, json.dumps(tasks.tolist())],
        capture_output=True,
        text=True,
        check=True,
    )
    theirs = np.array(json.loads(run.stdout))
    ours = np.array([m.ik(t * 1e-3) * 1e3 for t in tasks])
    assert np.max(np.abs(ours - theirs)) < 1e-9  # mm


# ---------------------------------------------------------------- the hexapod
def test_hexapod_legs_are_genhexkins_strut_lengths() -> None:
    """genhexkins: strut N = |X + R platform_N - base_N|, R = Rz(C) Ry(B) Rx(A)."""
    m = machine("hexapod")
    B, P, _ = GEN.hexapod_points()
    for task in _random_tasks("hexapod", 10):
        R = rpy_matrix(*task[3:])
        struts = np.linalg.norm(task[:3] + P @ R.T - B, axis=1)
        assert np.max(np.abs(m.ik(task) - struts)) * 1e3 < 1e-9


# ---------------------------------------------------------------- the five-bar
def test_five_bar_matches_the_circle_intersection() -> None:
    k = GEN.FIVE_BAR
    s, a, b = k["motor_spacing_mm"], k["proximal_mm"], k["distal_mm"]
    m = machine("five_bar")
    for task in _random_tasks("five_bar", 10):
        P = task * 1e3
        angles = []
        for Mx, side in ((-s / 2, 1.0), (s / 2, -1.0)):
            d = P - np.array([Mx, 0.0])
            dist = float(np.linalg.norm(d))
            x = (a * a - b * b + dist * dist) / (2 * dist)
            h = math.sqrt(a * a - x * x)
            u = d / dist
            E = np.array([Mx, 0.0]) + x * u + side * h * np.array([-u[1], u[0]])
            angles.append(math.degrees(math.atan2(E[1], E[0] - Mx)))
        assert np.max(np.abs(np.degrees(m.ik(task)) - angles)) < 1e-9


# ---------------------------------------------------------------- drives and payload
def test_belt_and_gear_drives() -> None:
    m = machine("kossel_delta")
    drive = m.actuators[0].drive
    assert isinstance(drive.transmission, Belt)
    assert drive.transmission.lead == pytest.approx(0.040)  # GT2, 20 teeth: 40 mm/rev
    assert drive.scale * 1e-3 == pytest.approx(80.0)  # the usual 80 steps/mm at 1/16
    fb = machine("five_bar").actuators[0].drive
    assert isinstance(fb.transmission, Gearbox) and fb.transmission.ratio == 5.0
    assert fb.scale * math.pi / 180 == pytest.approx(200 * 16 * 5 / 360)  # steps/deg
    direct = AxisDrive(fb.motor, Gearbox.direct(), microsteps=1)
    assert direct.scale == pytest.approx(200 / (2 * math.pi))
    assert float(direct.motor_torque(0.3, 1.0, 0.0)) == pytest.approx(0.3)
    with pytest.raises(ValueError, match="teeth"):
        Belt.from_teeth("b", 0.002, 0)


def test_payload_is_added_at_the_tool_frame() -> None:
    import pinocchio as pin

    from pm_pin.chain import ChainModel

    m = machine("hexapod")
    bare = ChainModel.from_files(m.spec.urdf, m.spec.closures, meshes=False)
    extra = pin.computeTotalMass(m.cm.model) - pin.computeTotalMass(bare.model)
    assert extra == pytest.approx(m.spec.payload) and m.spec.payload > 0


# ---------------------------------------------------------------- bad machine files
def _copy(tmp_path: Path, name: str = "kossel_delta") -> Path:
    for f in (ROOT / "machines" / name).iterdir():
        shutil.copy(f, tmp_path / f.name)
    return tmp_path / f"{name}.toml"


BAD = [
    ('task = ["X", "Y", "Z"]', 'task = ["X", "Q", "Z"]', "machine.task", "'Q'"),
    (
        'task = ["X", "Y", "Z"]',
        'task = ["X", "Y", "Z", "A"]',
        "machine.task",
        "A, B and C together",
    ),
    ('task = ["X", "Y", "Z"]', 'task = ["Z", "Y", "X"]', "machine.task", "order"),
    ('tool_frame = "effector"', 'tool_frame = "efector"', "machine.tool_frame", "'efector'"),
    ('urdf = "kossel_delta.urdf"', 'urdf = "missing.urdf"', "machine.urdf", "'missing.urdf'"),
    ("payload_kg = 0.05", "payload_kg = -1.0", "machine.payload_kg", "-1.0"),
    ("payload_kg = 0.05", 'payload_kg = "heavy"', "machine.payload_kg", "'heavy'"),
    ("Z_mm = 0", "Z_m = 0", "home.Z_m", "Z_mm"),
    ("min_mm = 69.3171219946131", "min_deg = 69.3171219946131", "actuator 1 (carriage1)", "_mm"),
    ("max_velocity_mm_s = 300", "max_velocity_mm_s = 0", "actuator 1.max_velocity_mm_s", "0"),
    ("home_mm = 219.3171219946131", "home_mm = 500.0", "actuator 1.home_mm", "500"),
    ('motor = "nema17-17hs19-2004s1"', 'motor = "nema99"', "actuator 1.drive.motor", "'nema99'"),
    ("microsteps = 16", "microsteps = 0", "actuator 1.drive.microsteps", "0"),
    (
        "belt = { pitch_mm = 2.0, teeth = 20 }",
        'screw = "tr8x8"\nbelt = { pitch_mm = 2.0, teeth = 20 }',
        "actuator 1.drive",
        "one of screw or belt",
    ),
    (
        "belt = { pitch_mm = 2.0, teeth = 20 }",
        "belt = { pitch_mm = 2.0 }",
        "actuator 1.drive.belt.teeth",
        "missing",
    ),
    ("belt = { pitch_mm = 2.0, teeth = 20 }", "gear_ratio = 5.0", "actuator 1.drive", "gear_ratio"),
    ('joint = "carriage1"', 'joint = "carriage2"', "actuator 2.joint", "twice"),
    ("[home]", "[homes]", "homes", "unknown key"),
]


@pytest.mark.parametrize(
    ("old", "new", "key", "value"), BAD, ids=[b[2] + ":" + b[1][:20] for b in BAD]
)
def test_bad_machine_files_name_file_key_and_value(
    tmp_path: Path, old: str, new: str, key: str, value: str
) -> None:
    path = _copy(tmp_path)
    text = path.read_text(encoding="utf-8")
    assert old in text
    path.write_text(text.replace(old, new, 1), encoding="utf-8")
    with pytest.raises(DescriptionError) as info:
        Machine.load(path)
    msg = str(info.value)
    assert str(path) in msg and key in msg and value in msg, msg


def test_actuators_must_follow_name_mot(tmp_path: Path) -> None:
    path = _copy(tmp_path)
    text = path.read_text(encoding="utf-8")
    text = text.replace('joint = "carriage1"', 'joint = "tmp"').replace(
        'joint = "carriage2"', 'joint = "carriage1"'
    )
    path.write_text(text.replace('joint = "tmp"', 'joint = "carriage2"'), encoding="utf-8")
    with pytest.raises(DescriptionError, match="name_mot in its order"):
        Machine.load(path)


def test_an_inconsistent_home_fails_verify(tmp_path: Path) -> None:
    path = _copy(tmp_path)
    text = path.read_text(encoding="utf-8").replace("Z_mm = 0", "Z_mm = 0.001")
    path.write_text(text, encoding="utf-8")
    rep = Machine.load(path).verify()
    assert not rep["verified"]
    assert rep["home_fk_error_mm"] == pytest.approx(0.001, rel=1e-6)


# ---------------------------------------------------------------- the command line
def _cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "pm_pin", *args], capture_output=True, text=True, check=False
    )


def test_cli_verify_ik_fk() -> None:
    toml = str(ROOT / "machines" / "hexapod" / "hexapod.toml")
    run = _cli("machine", "verify", toml, "--json")
    assert run.returncode == 0, run.stderr
    assert json.loads(run.stdout)["verified"] is True
    run = _cli("machine", "ik", toml, "--task", "5", "-3", "260", "2", "-1", "4", "--json")
    assert run.returncode == 0, run.stderr
    legs = json.loads(run.stdout)["actuated"]
    run = _cli("machine", "fk", toml, "--values", *(repr(v) for v in legs.values()), "--json")
    assert run.returncode == 0, run.stderr
    task = json.loads(run.stdout)["task"]
    assert np.allclose(list(task.values()), [5, -3, 260, 2, -1, 4], atol=1e-9)
    assert list(task) == ["X_mm", "Y_mm", "Z_mm", "A_deg", "B_deg", "C_deg"]


@pytest.mark.parametrize(
    ("args", "status"),
    [
        (("machine", "ik", "machines/five_bar/five_bar.toml", "--task", "1"), 2),
        (("machine", "ik", "machines/five_bar/five_bar.toml", "--task", "nan", "200"), 2),
        (("machine", "verify", "machines/nope.toml"), 2),
        (("machine", "ik", "machines/five_bar/five_bar.toml", "--task", "0", "900"), 1),
        (
            (
                "machine",
                "fk",
                "machines/kossel_delta/kossel_delta.toml",
                "--values",
                "400",
                "219",
                "219",
            ),
            1,
        ),
    ],
)
def test_cli_refusals(args: tuple[str, ...], status: int) -> None:
    run = subprocess.run(
        [sys.executable, "-m", "pm_pin", *args],
        capture_output=True,
        text=True,
        check=False,
        cwd=ROOT,
    )
    assert run.returncode == status, run.stderr
    assert len(run.stderr.strip().splitlines()) == 1
    assert "Traceback" not in run.stderr


def test_cli_view_writes_html(tmp_path: Path) -> None:
    out = tmp_path / "delta.html"
    run = _cli(
        "machine",
        "view",
        str(ROOT / "machines" / "kossel_delta" / "kossel_delta.toml"),
        "--html",
        str(out),
    )
    assert run.returncode == 0, run.stderr
    text = out.read_text(encoding="utf-8").lower()
    assert "<html" in text and "kossel_delta" in text
