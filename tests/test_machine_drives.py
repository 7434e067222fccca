"""Belts, gearboxes and the machine file's numbers, against hand calculations.

The transmissions: a timing belt moves l = teeth x pitch (or pi x pitch diameter)
per motor revolution, needs T = F l / (2 pi eta) when the motor drives and
F l eta / (2 pi) when the load drives it back; a gearbox of ratio N needs
T = tau / (N eta) driving and tau eta / N back-driven. The machine file: every
number is read in the unit its key names (mm, deg, mH, g cm^2) and stored in SI;
the checks refuse what the docstring says, at the exact boundary.
"""

from __future__ import annotations

import math
import shutil
import tomllib
from pathlib import Path

import numpy as np
import pytest

from pm_pin.drive.motor import MOTORS
from pm_pin.drive.transmission import AxisDrive, Belt, Gearbox
from pm_pin.errors import DescriptionError
from pm_pin.machine.file import load_machine_spec

ROOT = Path(__file__).resolve().parents[1]
MOTOR = MOTORS["nema17-17hs19-2004s1"]


# ---------------------------------------------------------------- transmissions
def test_belt_lead_from_teeth_and_from_pitch_diameter() -> None:
    assert Belt.from_teeth("gt2", 0.002, 20).lead == pytest.approx(0.040, rel=1e-15)
    assert Belt.from_teeth("gt2", 0.002, 1).lead == pytest.approx(0.002, rel=1e-15)
    # a 20-tooth GT2 pulley has a pitch diameter of 40 / pi mm: the same 40 mm/rev
    assert Belt.from_pitch_diameter("gt2", 0.040 / math.pi).lead == pytest.approx(0.040)


def test_one_lead_of_travel_is_one_motor_revolution() -> None:
    belt = Belt("b", 0.040)
    assert float(belt.motor_angle(0.040)) == pytest.approx(2.0 * math.pi)
    assert float(belt.motor_angle(-0.010)) == pytest.approx(-0.5 * math.pi)
    gear = Gearbox("g", 5.0)
    assert float(gear.motor_angle(1.0)) == pytest.approx(5.0)
    assert gear.lead == pytest.approx(2.0 * math.pi / 5.0)  # joint rad per motor revolution


def test_belt_torque_driving_and_back_driven() -> None:
    belt = Belt("b", 0.040, efficiency=0.9)
    ideal = 100.0 * 0.040 / (2.0 * math.pi)  # 0.6366 N m for 100 N
    # motor drives: force and velocity the same way, or at rest
    assert float(belt.torque(100.0, 0.5)) == pytest.approx(ideal / 0.9)
    assert float(belt.torque(-100.0, -0.5)) == pytest.approx(-ideal / 0.9)
    assert float(belt.torque(100.0, 0.0)) == pytest.approx(ideal / 0.9)
    # the load drives the motor back: the belt's losses help
    assert float(belt.torque(100.0, -0.5)) == pytest.approx(ideal * 0.9)


def test_gearbox_torque_driving_and_back_driven() -> None:
    gear = Gearbox("g", 5.0, efficiency=0.8)
    assert float(gear.torque(10.0, 1.0)) == pytest.approx(10.0 / 5.0 / 0.8)  # 2.5 N m
    assert float(gear.torque(10.0, -1.0)) == pytest.approx(10.0 / 5.0 * 0.8)  # 1.6 N m
    assert float(gear.torque(-10.0, -1.0)) == pytest.approx(-2.5)


def test_motor_torque_adds_rotor_and_pulley_inertia() -> None:
    belt = Belt("b", 0.040, efficiency=1.0, pulley_inertia=5e-7)
    drive = AxisDrive(MOTOR, belt, microsteps=16)
    # no load, 2 m/s^2 of carriage: the motor turns at 2 pi 2 / 0.04 = 314.16 rad/s^2
    alpha = 2.0 * math.pi * 2.0 / 0.040
    expected = (MOTOR.rotor_inertia + 5e-7) * alpha
    assert float(drive.motor_torque(0.0, 0.0, 2.0)) == pytest.approx(expected, rel=1e-12)


def test_pullout_effort_takes_the_efficiency() -> None:
    belt = Belt("b", 0.040, efficiency=0.9)
    drive = AxisDrive(MOTOR, belt, microsteps=16, supply_voltage=24.0)
    omega = 2.0 * math.pi * 0.1 / 0.040  # 0.1 m/s
    T = float(MOTOR.pullout_torque(omega, 24.0))
    assert float(drive.pullout_effort(0.1)) == pytest.approx(T * 2.0 * math.pi * 0.9 / 0.040)


def test_a_driver_set_to_the_rated_current_as_rms_gives_the_holding_torque() -> None:
    """Hand calculation, 17HS19-2004S1 (T_H 0.59 N m at I 2 A, R 1.4 ohm, L 3 mH), 24 V.

    k_1 = T_H / (sqrt 2 I) = 0.2086 N m/A is the motor's. Set as RMS the driver's peak
    is sqrt 2 x 2 A: at rest the voltage bound is 24 / 1.4 = 17 A, so T = k_1 sqrt 2 I
    = T_H (set as peak: T_H / sqrt 2). At 300 rad/s the voltage bound alone binds
    (E = k_1 w = 62.6 V, Z = |1.4 + j 50 w L| = 45.0 ohm; the voltage disk's best
    current x = -E R / Z^2 + V / Z = 0.49 A, with y = E X / Z^2 = 1.39 A inside
    both current circles), so the setting changes nothing there."""
    belt = Belt("b", 0.040, efficiency=1.0)
    rms = AxisDrive(MOTOR, belt, peak_current=math.sqrt(2.0) * 2.0)
    peak = AxisDrive(MOTOR, belt)
    assert peak.phase_current_peak == 2.0 and rms.phase_current_peak == math.sqrt(2.0) * 2.0
    assert float(rms.pullout_torque(0.0)) == pytest.approx(0.59, rel=1e-12)
    assert float(peak.pullout_torque(0.0)) == pytest.approx(0.59 / math.sqrt(2.0), rel=1e-12)
    k1, w, R, L = 0.59 / (math.sqrt(2.0) * 2.0), 300.0, 1.4, 0.0030
    E, X = k1 * w, 50 * w * L
    Z2 = R**2 + X**2
    x = -E * R / Z2 + 24.0 / math.sqrt(Z2)
    assert (x**2 + (E * X / Z2) ** 2) < 4.0  # inside the 2 A circle: voltage-bound
    for d in (rms, peak):
        assert float(d.pullout_torque(w)) == pytest.approx(k1 * x, rel=1e-12)
    # the effort and the stepper law take the same current
    assert float(rms.pullout_effort(0.0)) == pytest.approx(0.59 * 2.0 * math.pi / 0.040)
    q_cmd = np.array([0.040 / 200.0])  # one full step ahead: pi/2 electrical
    f, lost = rms.commanded_effort(q_cmd, np.zeros(1), np.zeros(1))
    assert float(f[0]) == pytest.approx(0.59 * 2.0 * math.pi / 0.040) and not lost[0]


@pytest.mark.parametrize("bad", [0.0, -1.0, math.inf, math.nan])
def test_axis_drive_refuses_a_peak_current_that_is_not_positive(bad: float) -> None:
    with pytest.raises(ValueError, match="peak current"):
        AxisDrive(MOTOR, Belt("b", 0.040), peak_current=bad)


@pytest.mark.parametrize(
    ("make", "words"),
    [
        (lambda: Belt("b", 0.0), "lead"),
        (lambda: Belt("b", 0.04, efficiency=1.0 + 1e-9), "efficiency"),
        (lambda: Belt("b", 0.04, efficiency=0.0), "efficiency"),
        (lambda: Gearbox("g", 0.0), "ratio"),
        (lambda: Gearbox("g", 5.0, efficiency=1.5), "efficiency"),
        (lambda: Belt.from_pitch_diameter("b", 0.0), "pitch diameter"),
    ],
)
def test_transmissions_refuse_zero_and_efficiency_above_one(make, words: str) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(ValueError, match=words):
        make()


def test_efficiency_one_is_accepted() -> None:
    assert Belt("b", 0.04, efficiency=1.0).efficiency == 1.0
    assert Gearbox("g", 1.0, efficiency=1.0).efficiency == 1.0


# ---------------------------------------------------------------- the machine file
def _copy(tmp_path: Path, name: str) -> Path:
    for f in (ROOT / "machines" / name).iterdir():
        shutil.copy(f, tmp_path / f.name)
    return tmp_path / f"{name}.toml"


def _edit(path: Path, old: str, new: str) -> Path:
    text = path.read_text(encoding="utf-8")
    assert old in text, old
    path.write_text(text.replace(old, new, 1), encoding="utf-8")
    return path


@pytest.mark.parametrize("name", ["kossel_delta", "five_bar", "hexapod"])
def test_file_numbers_are_read_in_their_units(name: str) -> None:
    path = ROOT / "machines" / name / f"{name}.toml"
    raw = tomllib.loads(path.read_text(encoding="utf-8"))
    spec = load_machine_spec(path)
    for letter, value in zip(spec.task, spec.home_task, strict=True):
        unit = "deg" if letter in "ABC" else "mm"
        si = math.radians(1.0) if unit == "deg" else 1e-3
        assert value == pytest.approx(raw["home"][f"{letter}_{unit}"] * si, abs=1e-15)
    for a, t in zip(spec.actuators, raw["actuator"], strict=True):
        u = "mm" if a.kind == "prismatic" else "deg"
        si = 1e-3 if u == "mm" else math.pi / 180.0
        assert a.offset == pytest.approx(t.get(f"offset_{u}", 0.0) * si, rel=1e-15, abs=0)
        assert a.home == pytest.approx(t[f"home_{u}"] * si, rel=1e-15)
        assert a.lower == pytest.approx(t[f"min_{u}"] * si, rel=1e-15)
        assert a.upper == pytest.approx(t[f"max_{u}"] * si, rel=1e-15)
        assert a.max_velocity == pytest.approx(t[f"max_velocity_{u}_s"] * si, rel=1e-15)
        assert a.max_acceleration == pytest.approx(t[f"max_acceleration_{u}_s2"] * si, rel=1e-15)


def test_five_bar_offsets_are_degrees() -> None:
    spec = load_machine_spec(ROOT / "machines" / "five_bar" / "five_bar.toml")
    # 134.459... deg of the file is 2.3467 rad, not 0.134 m
    assert spec.actuators[0].offset == pytest.approx(math.radians(134.4594307073458))


def test_inline_motor_screw_and_defaults(tmp_path: Path) -> None:
    path = _copy(tmp_path, "kossel_delta")
    _edit(
        path,
        'motor = "nema17-17hs19-2004s1"\nmicrosteps = 16\nbelt = { pitch_mm = 2.0, teeth = 20 }',
        "motor = { holding_torque_N_m = 0.5, rated_current_A = 1.5, resistance_ohm = 2.0, "
        "inductance_mH = 4.0, rotor_inertia_g_cm2 = 60.0 }\n"
        'screw = { lead_mm = 8.0, diameter_mm = 8.0, kind = "trapezoidal" }',
    )
    spec = load_machine_spec(path)
    d = spec.actuators[0].drive
    assert d.motor.inductance == pytest.approx(4.0e-3)  # H
    assert d.motor.rotor_inertia == pytest.approx(60.0e-7)  # 1 g cm^2 = 1e-7 kg m^2
    assert d.motor.full_steps == 200
    assert d.transmission.lead == pytest.approx(8.0e-3)
    assert d.transmission.diameter == pytest.approx(8.0e-3)
    assert d.microsteps == 8  # the default
    # the other actuators keep their belts, with the default belt efficiency
    assert spec.actuators[1].drive.transmission.efficiency == 0.95
    assert spec.actuators[1].drive.microsteps == 16


def test_belt_pitch_in_mm_and_efficiency(tmp_path: Path) -> None:
    path = _copy(tmp_path, "kossel_delta")
    _edit(
        path,
        "belt = { pitch_mm = 2.0, teeth = 20 }",
        "belt = { pitch_mm = 3.0, teeth = 15, efficiency = 0.9 }",
    )
    belt = load_machine_spec(path).actuators[0].drive.transmission
    assert belt.lead == pytest.approx(0.045) and belt.efficiency == 0.9


def test_gear_efficiency_default_and_given(tmp_path: Path) -> None:
    spec = load_machine_spec(ROOT / "machines" / "five_bar" / "five_bar.toml")
    assert spec.actuators[0].drive.transmission.efficiency == 0.9
    path = _copy(tmp_path, "five_bar")
    _edit(path, "gear_ratio = 5.0", "gear_ratio = 4.0\ngear_efficiency = 0.7")
    gear = load_machine_spec(path).actuators[0].drive.transmission
    assert gear.ratio == 4.0 and gear.efficiency == 0.7


BAD = [
    # (machine, old, new, key in the message, words in the message)
    ("kossel_delta", "payload_kg = 0.05", "payload_kg = 0.05\nmass_kg = 1", "machine.mass_kg", "1"),
    (
        "kossel_delta",
        "max_velocity_mm_s = 300",
        "max_velocity_mm_s = 0.0",
        "actuator 1.max_velocity_mm_s",
        "> 0",
    ),
    ("kossel_delta", "payload_kg = 0.05", "payload_kg = 0.0", None, None),  # >= 0: accepted
    ("kossel_delta", "Y_mm = 0", "Y_mm = 0\nA_deg = 0", "home.A_deg", "not a task coordinate"),
    (
        "kossel_delta",
        "max_mm = 369.3171219946131",
        "max_mm = 69.3171219946131",
        "actuator 1.max_mm",
        "above min_mm (69.3171)",
    ),
    (
        "kossel_delta",
        "home_mm = 219.3171219946131",
        "home_mm = 369.3171219946132",
        "actuator 1.home_mm",
        "outside",
    ),
    (
        "kossel_delta",
        "home_mm = 219.3171219946131",
        "home_mm = 69.3171219946130",
        "actuator 1.home_mm",
        "outside",
    ),
    (
        "kossel_delta",
        "belt = { pitch_mm = 2.0, teeth = 20 }",
        "belt = { pitch_mm = 2.0, teeth = 20, pitch_diameter_mm = 12.7 }",
        "actuator 1.drive.belt",
        "not both",
    ),
    (
        "kossel_delta",
        "belt = { pitch_mm = 2.0, teeth = 20 }",
        "belt = { teeth = 20, pitch_diameter_mm = 12.7 }",
        "actuator 1.drive.belt",
        "not both",
    ),
    ("five_bar", 'task = ["X", "Y"]', 'task = ["X", "Y", "A", "B"]', "machine.task", "together"),
    ("five_bar", 'joint = "motor2"', 'joint = "motor1"', "actuator 2.joint", "twice"),
]


@pytest.mark.parametrize(("name", "old", "new", "key", "words"), BAD)
def test_machine_file_boundaries(
    tmp_path: Path, name: str, old: str, new: str, key: str | None, words: str | None
) -> None:
    path = _edit(_copy(tmp_path, name), old, new)
    if key is None:
        assert load_machine_spec(path).payload == 0.0
        return
    with pytest.raises(DescriptionError) as info:
        load_machine_spec(path)
    msg = str(info.value)
    assert f"{path}: {key}" in msg and words in msg, msg


def test_home_on_the_limits_is_accepted(tmp_path: Path) -> None:
    path = _edit(
        _copy(tmp_path, "kossel_delta"),
        "home_mm = 219.3171219946131",
        "home_mm = 369.3171219946131",
    )
    assert load_machine_spec(path).actuators[0].home == pytest.approx(0.3693171219946131)


def test_axis_scale_is_steps_per_joint_unit() -> None:
    drive = AxisDrive(MOTOR, Gearbox("g", 5.0), microsteps=16)
    # 200 x 16 x 5 steps per joint turn
    assert drive.scale * 2.0 * math.pi == pytest.approx(16000.0)
    assert np.isclose(float(drive.motor_speed(1.0)), 5.0)


# ---------------------------------------------------------------- the machine on its chain
def test_payload_sits_at_the_tool_frame_origin() -> None:
    import pinocchio as pin

    from pm_pin.chain import ChainModel
    from pm_pin.machine.model import Machine

    m = Machine.load(ROOT / "machines" / "hexapod" / "hexapod.toml")
    bare = ChainModel.from_files(m.spec.urdf, m.spec.closures, meshes=False)
    q = m.cm.q_home
    M0 = pin.computeTotalMass(bare.model)
    c0 = pin.centerOfMass(bare.model, bare.data, q)
    c1 = pin.centerOfMass(m.cm.model, m.cm.data, q)
    p_tool, _ = m.frame_pose(q)
    # moments about the world origin: (M0 + m) c1 = M0 c0 + m p_tool
    expected = (M0 * c0 + m.spec.payload * p_tool) / (M0 + m.spec.payload)
    assert np.allclose(c1, expected, rtol=0, atol=1e-12)
    assert (
        np.linalg.norm(p_tool - m.cm.data.oMi[m.cm.model.frames[m._fid].parentJoint].translation)
        > 1e-3
    )


def test_a_drive_of_the_wrong_kind_is_refused() -> None:
    from dataclasses import replace

    from pm_pin.chain import ChainModel
    from pm_pin.machine.model import Machine

    path = ROOT / "machines" / "kossel_delta" / "kossel_delta.toml"
    spec = load_machine_spec(path)
    cm = ChainModel.from_files(spec.urdf, spec.closures, meshes=False)
    geared = AxisDrive(MOTOR, Gearbox("g", 5.0))
    acts = (replace(spec.actuators[0], drive=geared), *spec.actuators[1:])
    with pytest.raises(DescriptionError, match="a revolute drive on the prismatic joint"):
        Machine(replace(spec, actuators=acts), cm)
    # a prismatic joint whose keys claim degrees
    acts = (replace(spec.actuators[0], kind="revolute", drive=geared), *spec.actuators[1:])
    with pytest.raises(
        DescriptionError, match="is a prismatic joint in the URDF: write its keys in _mm"
    ):
        Machine(replace(spec, actuators=acts), cm)


@pytest.mark.parametrize("side", ["lower", "upper"])
def test_limits_are_checked_on_both_sides_at_the_exact_value(side: str) -> None:
    from pm_pin.errors import JointLimitViolation
    from pm_pin.machine.model import Machine

    m = Machine.load(ROOT / "machines" / "five_bar" / "five_bar.toml")
    x = m.home_actuated.copy()
    edge = float(getattr(m.limits, side)[1])
    step = -1e-9 if side == "lower" else 1e-9  # 1e-9 rad beyond: well past the 1e-12 tolerance
    x[1] = edge
    m.check_limits(x)  # on the limit: inside
    x[1] = edge + step
    with pytest.raises(JointLimitViolation) as info:
        m.check_limits(x)
    assert info.value.joint == "motor2" and info.value.value == edge + step


# ---------------------------------------------------------------- verify
def test_verify_sees_a_home_a_hundred_nanometres_off(tmp_path: Path) -> None:
    from pm_pin.machine.model import Machine

    path = _edit(_copy(tmp_path, "kossel_delta"), "Z_mm = 0", "Z_mm = 1e-7")
    rep = Machine.load(path).verify()
    assert rep["home_fk_error_mm"] == pytest.approx(1e-7, rel=1e-3)
    assert not rep["verified"] and any("home task" in p for p in rep["problems"])


def test_verify_reads_angle_errors_in_degrees(tmp_path: Path) -> None:
    from pm_pin.machine.model import Machine

    path = _copy(tmp_path, "hexapod")
    raw = tomllib.loads(path.read_text(encoding="utf-8"))
    a = raw["home"]["A_deg"]
    _edit(path, f"A_deg = {a}", f"A_deg = {a + 1e-8!r}")
    rep = Machine.load(path).verify()
    # 1e-8 deg (1.7e-10 rad): above the 1e-9 deg tolerance
    assert rep["home_fk_error_deg"] == pytest.approx(1e-8, rel=1e-3)
    assert not rep["verified"]


def test_verify_refuses_a_position_it_does_not_command_that_moves(tmp_path: Path) -> None:
    from pm_pin.machine.model import Machine

    # a delta told it has only X and Y: its Z moves when the carriages do
    path = _edit(_copy(tmp_path, "kossel_delta"), 'task = ["X", "Y", "Z"]', 'task = ["X", "Y"]')
    _edit(path, "Z_mm = 0\n", "")
    m = Machine.load(path)
    rep = m.verify()
    # each carriage moves 1 % of its 300 mm range: the effector's Z follows by millimetres
    assert rep["uncommanded_motion_mm"] > 0.5
    assert not rep["verified"]
    assert any("outside the task ['X', 'Y'] moves" in p for p in rep["problems"])


def test_verify_counts_dof_against_actuators(tmp_path: Path) -> None:
    from pm_pin.machine.model import Machine

    # the five-bar with an elbow actuated too: 2 DOF for 3 actuators
    path = _copy(tmp_path, "five_bar")
    yaml = tmp_path / "five_bar.yaml"
    text = yaml.read_text(encoding="utf-8")
    assert "name_mot: ['motor1', 'motor2']" in text
    yaml.write_text(
        text.replace("name_mot: ['motor1', 'motor2']", "name_mot: ['motor1', 'elbow1', 'motor2']"),
        encoding="utf-8",
    )
    elbow = (
        '[[actuator]]\njoint = "elbow1"\nhome_deg = 0\nmin_deg = -170\nmax_deg = 170\n'
        "max_velocity_deg_s = 180\nmax_acceleration_deg_s2 = 1800\n[actuator.drive]\n"
        'motor = "nema17-17hs19-2004s1"\ndirect = true\n\n[[actuator]]\njoint = "motor2"'
    )
    _edit(path, '[[actuator]]\njoint = "motor2"', elbow)
    rep = Machine.load(path).verify()
    assert rep["dof"] == 2
    assert not rep["verified"]
    assert any(p.endswith("for 3 actuators") for p in rep["problems"]), rep["problems"]


def test_verify_sees_a_home_below_its_lower_limit() -> None:
    from dataclasses import replace

    from pm_pin.chain import ChainModel
    from pm_pin.machine.model import Machine

    spec = load_machine_spec(ROOT / "machines" / "five_bar" / "five_bar.toml")
    cm = ChainModel.from_files(spec.urdf, spec.closures, meshes=False)
    a = spec.actuators[0]
    low = replace(a, lower=a.home + 1e-6)  # the file would refuse it; a built spec may not
    rep = Machine(replace(spec, actuators=(low, *spec.actuators[1:])), cm).verify()
    assert rep["home_within_limits"] is False
    assert "the home actuated values are outside the limits" in rep["problems"]
