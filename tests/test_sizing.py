"""Sizing reports: pass/fail with the binding limit, and the pm-pin size command."""

from __future__ import annotations

import json
import math
import warnings

import numpy as np
import pytest

import pm_pin
from pm_pin.cli import main
from pm_pin.drive import MOTORS, SCREWS, Drive, StepGenerator, size_profile
from pm_pin.machine.sizing import plot_sizing, size_drive
from pm_pin.trajectory import paper_motion

# The default drive from its datasheets: Tr8x8 screw (lead 8 mm, d = 8 mm, pitch 2 mm,
# mu = 0.15 on a 15 deg flank, 250 mm of solid steel, 5 mN m bearings), 17HS19-2004S1 motor
# (rotor 82 g cm^2).
LEAD, D, PITCH, MU, FLANK = 0.008, 0.008, 0.002, 0.15, math.radians(15.0)
J_ROTOR = 82e-7
J_DRIVE = J_ROTOR + math.pi / 32 * 7850 * 0.25 * D**4  # [kg m^2]
BEARING = 0.005  # [N m]


def _torque_by_hand(F: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Motor torque [N m] for slider force F [N] (friction in it), velocity v, acceleration a."""
    lam = math.atan(LEAD / (math.pi * (D - PITCH / 2)))
    rho = math.atan(MU / math.cos(FLANK))
    eta, eta_back = math.tan(lam) / math.tan(lam + rho), math.tan(lam - rho) / math.tan(lam)
    ideal = F * LEAD / (2 * math.pi)
    load = np.where((F * v >= 0) | (v == 0), ideal / eta, ideal * eta_back)
    drag = BEARING * np.where(v != 0, np.sign(v), np.sign(F))
    return load + drag + J_DRIVE * 2 * math.pi / LEAD * a


@pytest.fixture(scope="module")
def mech() -> pm_pin.Mechanism:
    return pm_pin.Mechanism()


@pytest.fixture(scope="module")
def traj():
    return paper_motion("xyz", samples=201, profile="smooth")


def test_default_drive_passes_with_numbers_that_add_up(mech, traj) -> None:
    import math

    drive = Drive(screw=SCREWS["tr8x8"])
    rep = size_drive(mech, traj, drive)
    assert rep.passed
    prof = rep.profile
    sc, motor = drive.screw, drive.motor
    # the screw by hand: lead angle, friction angle, efficiencies (Shigley)
    lam = math.atan(sc.lead / (math.pi * (sc.diameter - 0.002 / 2)))
    rho = math.atan(sc.friction / math.cos(math.radians(15)))
    eta, eta_back = math.tan(lam) / math.tan(lam + rho), math.tan(lam - rho) / math.tan(lam)
    J = motor.rotor_inertia + math.pi / 32 * 7850 * sc.length * sc.diameter**4
    for i, a in enumerate(rep.axes):
        v = np.max(np.abs(prof.sdot[:, i]))
        assert a.peak_speed_rpm == pytest.approx(v / 0.008 * 60, rel=1e-9)
        assert a.peak_step_rate_per_s == pytest.approx(v * drive.steps_per_m, rel=1e-9)
        k = int(np.argmin(np.abs(traj.t - a.worst_time_s)))
        F, sd, sdd = prof.force[k, i], prof.sdot[k, i], prof.sddot[k, i]
        ideal = F * sc.lead / (2 * math.pi)
        load = ideal / eta if F * sd >= 0 or sd == 0 else ideal * eta_back
        drag = sc.bearing_torque * (np.sign(sd) if sd != 0 else np.sign(F))
        T = load + drag + J * 2 * math.pi * sdd / sc.lead
        assert a.worst_torque_Nm == pytest.approx(T, rel=1e-9)
        w = 2 * math.pi * abs(sd) / sc.lead
        assert a.available_torque_Nm == pytest.approx(float(motor.pullout_torque(w, 24.0)))
        assert a.torque_margin == pytest.approx(a.available_torque_Nm / (1.5 * abs(T)), rel=1e-9)


def test_every_field_of_a_sizing_with_friction_by_hand(mech) -> None:
    traj = paper_motion("xyz", amplitude_deg=-10, duration_s=0.5, samples=201, profile="smooth")
    drive = Drive(rail_viscous=40.0, rail_coulomb=3.0, supply_voltage=12.0)
    rep = size_drive(mech, traj, drive)
    prof = mech.dynamics().trajectory_forces(traj)
    F = prof.force + 40.0 * prof.sdot + 3.0 * np.sign(prof.sdot)  # rail friction, once
    T = _torque_by_hand(F, prof.sdot, prof.sddot)
    avail = MOTORS["nema17-17hs19-2004s1"].pullout_torque(2 * math.pi * prof.sdot / LEAD, 12.0)
    margin = avail / (1.5 * np.abs(T))
    # the effective slider mass at home: the force for a unit slider acceleration from rest
    R0 = np.eye(3)
    jinv = mech.jacobian_inverse(R0)
    f0 = mech.inverse_dynamics(R0)
    m_eff = [
        float((mech.inverse_dynamics(R0, 0.0 * jinv[:, k], jinv[:, k]) - f0)[k]) for k in range(3)
    ]
    assert all(0.5 < m < 5.0 for m in m_eff)
    for i, ax in enumerate(rep.axes):
        k = int(np.argmin(margin[:, i]))  # the worst sample
        assert ax.worst_time_s == traj.t[k]
        assert ax.worst_torque_Nm == pytest.approx(T[k, i], rel=1e-9)
        assert ax.available_torque_Nm == pytest.approx(avail[k, i], rel=1e-12)
        assert ax.torque_margin == pytest.approx(margin[k, i], rel=1e-9)
        assert ax.peak_force_N == pytest.approx(np.max(np.abs(F[:, i])), rel=1e-12)
        assert ax.rms_force_N == pytest.approx(np.sqrt(np.mean(F[:, i] ** 2)), rel=1e-12)
        assert ax.peak_torque_Nm == pytest.approx(np.max(np.abs(T[:, i])), rel=1e-9)
        ratio = m_eff[i] * (LEAD / (2 * math.pi)) ** 2 / J_ROTOR
        assert ax.inertia_ratio == pytest.approx(ratio, rel=1e-6)
    # the largest torque demand of an axis can be a braking one
    assert any(-np.min(T[:, i]) > np.max(T[:, i]) for i in range(3))
    d = rep.to_dict()
    assert d["steps_per_mm"] == 200 * 8 / 8.0 and d["supply_voltage_V"] == 12.0
    assert rep.payload_kg == 0.5 and d["payload_kg"] == 0.5


def test_step_generator_alone_fails_a_motion(mech) -> None:
    # 64 microsteps on an 8 mm lead: 1600 steps/mm. The paper's motion in 1 s needs more
    # steps per second than a 25 us base thread gives (20 000), with torque to spare.
    traj = paper_motion("xyz", samples=201, profile="smooth")
    rep = size_drive(mech, traj, Drive(microsteps=64))
    prof = mech.dynamics().trajectory_forces(traj)
    rate = np.max(np.abs(prof.sdot), axis=0) * 200 * 64 / LEAD
    assert np.max(rate) > 20_000
    assert not rep.passed
    for i, ax in enumerate(rep.axes):
        assert ax.torque_margin > 2.0
        assert ax.max_step_rate_per_s == 20_000.0
        assert ax.step_utilisation == pytest.approx(rate[i] / 20_000, rel=1e-9)
        assert ax.passed == (rate[i] <= 20_000)
    failed = [ax for ax in rep.axes if not ax.passed]
    assert failed and all(ax.binding.startswith("step generator step rate") for ax in failed)


def test_inertia_ratio_per_axis(mech) -> None:
    prof = mech.dynamics().trajectory_forces(paper_motion("x", samples=51, profile="smooth"))
    rep = size_profile(prof, Drive(), effective_mass=[1.0, 2.0, 4.0])
    want = [m * (LEAD / (2 * math.pi)) ** 2 / J_ROTOR for m in (1.0, 2.0, 4.0)]
    assert [a.inertia_ratio for a in rep.axes] == pytest.approx(want, rel=1e-12)


def test_fast_motion_fails_on_the_step_generator(mech) -> None:
    fast = paper_motion("xyz", duration_s=0.2, samples=201, profile="smooth")
    rep = size_drive(mech, fast, Drive(screw=SCREWS["tr8x2"], microsteps=16))
    assert not rep.passed
    worst = max(rep.axes, key=lambda a: a.step_utilisation)
    assert "step generator step rate" in worst.binding and worst.step_utilisation > 1


def test_weak_motor_fails_on_torque(mech, traj) -> None:
    weak = pm_pin.drive.StepperMotor("tiny", 0.004, 0.3, 20.0, 0.02, 1e-7, source="test")
    heavy = pm_pin.Mechanism(mech.params.replace(payload_mass=15.0))
    rep = size_drive(
        heavy,
        traj,
        Drive(motor=weak, screw=SCREWS["tr8x8"], stepgen=StepGenerator(base_period_ns=5000)),
    )
    assert not rep.passed
    failed = [a for a in rep.axes if not a.passed]
    assert failed and all(a.torque_margin < 1 and a.binding.startswith("torque") for a in failed)


def test_payload_raises_the_forces(mech, traj) -> None:
    light = size_drive(mech, traj)
    heavy_mech = pm_pin.Mechanism(mech.params.replace(payload_mass=10.0))
    heavy = size_drive(heavy_mech, traj)
    assert max(a.peak_force_N for a in heavy.axes) > 2 * max(a.peak_force_N for a in light.axes)
    # the peaks are those of the dynamics' forces (no rail friction here); the payload's
    # share of them is checked by Newton-Euler in test_dynamics.py
    for m, rep in ((mech, light), (heavy_mech, heavy)):
        f = m.dynamics().trajectory_forces(traj).force
        assert [a.peak_force_N for a in rep.axes] == pytest.approx(np.max(np.abs(f), axis=0))


def test_plot_is_a_png(mech, traj, tmp_path) -> None:
    rep = size_drive(mech, traj)
    path = tmp_path / "size.png"
    plot_sizing(rep, path)
    assert path.read_bytes()[:4] == b"\x89PNG"


def test_cli_size_json_and_exit_codes(capsys) -> None:
    code = main(["size", "--json", "--samples", "101"])
    out = capsys.readouterr().out
    d = json.loads(out)
    assert code == 0 and d["passed"] is True and len(d["axes"]) == 3
    assert d["axes"][0]["peak_force_N"] > 0 and d["axes"][0]["peak_step_rate_per_s"] > 0
    code = main(["size", "--duration-s", "0.2", "--screw", "tr8x2", "--microsteps", "16"])
    out = capsys.readouterr().out
    assert code == 1 and "FAIL" in out and "axis" in out
    code = main(["size", "--motor", "nope"])
    err = capsys.readouterr().err
    assert code == 2 and "unknown motor" in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize(
    ("flag", "value", "needle"),
    [
        ("--rail-coulomb", "nan", "argument --rail-coulomb: must be finite"),
        ("--rail-coulomb-n", "-1", "argument --rail-coulomb-n: must be >= 0"),
        ("--base-period-ns", "0", "argument --base-period-ns: must be >= 1"),
        ("--supply-voltage", "-24", "argument --supply-voltage: must be > 0"),
        ("--supply-voltage-v", "inf", "argument --supply-voltage-v: must be finite"),
        ("--safety-factor", "0.5", "argument --safety-factor: must be >= 1"),
    ],
)
def test_cli_size_rejects_bad_drive_values(capsys, flag: str, value: str, needle: str) -> None:
    code = main(["size", flag, value])
    err = capsys.readouterr().err
    assert code == 2 and needle in err and len(err.strip().splitlines()) == 1


def test_one_axis_record_for_both_sizings_with_the_json_keys_users_see(mech, traj) -> None:
    """`pm-pin size --json` keeps its slider keys; `machine size` its effort keys with units."""
    from pm_pin.drive.axis_sizing import AxisSizing, size_axes
    from pm_pin.drive.transmission import AxisDrive, Gearbox

    rep = size_drive(mech, traj)
    row = rep.to_dict()["axes"][1]
    a = rep.axes[1]
    assert type(a) is AxisSizing
    assert list(row)[:3] == ["axis", "peak_force_N", "rms_force_N"]
    assert not {"joint", "kind", "effort_unit", "peak_effort", "rms_effort"} & set(row)
    f = rep.profile.force[:, 1]  # the record's effort is the profile's force, by hand
    assert row["peak_force_N"] == pytest.approx(np.max(np.abs(f)), rel=1e-12)
    assert row["rms_force_N"] == pytest.approx(math.sqrt(np.mean(f**2)), rel=1e-12)
    assert row["axis"] == 2 and row["binding"] == a.binding
    d = Drive()
    gear = AxisDrive(d.motor, Gearbox("g", 5.0), d.microsteps, d.supply_voltage)
    prof = rep.profile
    other = size_axes(prof.t, prof.s, prof.sdot, prof.sddot, prof.force, [gear] * 3)
    assert type(other.axes[0]) is AxisSizing
    grow = other.to_dict()["axes"][0]
    assert grow["kind"] == "revolute" and grow["joint"] == "axis1"
    assert grow["peak_effort_N_m"] == pytest.approx(np.max(np.abs(prof.force[:, 0])), rel=1e-12)
    assert "peak_effort" not in grow and "effort_unit" not in grow


def test_axis_record_edges_by_hand(mech, traj) -> None:
    """Utilisation is the larger of 1 / margin and step use; a still axis has an infinite
    margin; the peak effort is of |f|; a NaN effort is refused."""
    import dataclasses

    from pm_pin.drive.axis_sizing import size_axes
    from pm_pin.drive.transmission import AxisDrive

    a = size_drive(mech, traj).axes[0]
    assert dataclasses.replace(a, torque_margin=2.0, step_utilisation=0.9).utilisation == 0.9
    assert dataclasses.replace(a, torque_margin=0.5, step_utilisation=0.1).utilisation == 2.0
    d = Drive()
    ax = AxisDrive(d.motor, d.screw, d.microsteps, d.supply_voltage)
    t = np.linspace(0.0, 1.0, 11)
    z = np.zeros((11, 1))
    f = -np.linspace(1.0, 3.0, 11)[:, None]  # pushing back: every force negative
    rep = size_axes(t, z, z, z, f, [ax])
    assert rep.axes[0].peak_effort == 3.0  # |f| peak by hand
    still = size_axes(t, z, z, z, z, [ax])  # no load, no motion: no torque at all
    assert still.axes[0].torque_margin == math.inf and still.axes[0].passed
    with pytest.raises(ValueError, match="not finite along the motion"):
        size_axes(t, z, z, z, np.where(t[:, None] > 0.5, np.nan, f), [ax])


# ---------------------------------------------------------------- rates estimated from samples


def _write_angles(path, t: np.ndarray, alpha_rad: np.ndarray) -> None:
    """An angles-only trajectory file (no rate columns): a rotation about the X axis."""
    rows = ["t_s,alpha_deg,beta_deg,gamma_deg"]
    for tk, ak in zip(t.tolist(), alpha_rad.tolist(), strict=True):
        rows.append(f"{tk!r},{math.degrees(ak)!r},0.0,0.0")
    path.write_text("\n".join(rows) + "\n")


def test_size_drive_refuses_rates_estimated_25_percent_off(mech, tmp_path) -> None:
    """A constant angular acceleration a about X, angles only: the estimate is 25 % off.

    By hand, on a uniform grid t_k = k h: alpha = a t^2 / 2 gives exact central
    differences inside, so omega_dot = a away from the ends; at the second sample
    np.gradient meets the one-sided end value of omega (a h / 2 instead of 0)
    and gives 3 a / 4. Every other sample is a grid of step 2 h, on which that
    3 a / 4 sits where the full grid has a: the change is a / 4, relative to the
    largest omega_dot a, 25 %.
    """
    from pm_pin.errors import RateEstimateWarning
    from pm_pin.trajectory import load_csv

    t = np.linspace(0.0, 0.4, 21)
    path = tmp_path / "accelerating.csv"
    _write_angles(path, t, 2.0 * t**2 / 2)
    traj = load_csv(path)
    assert traj.rate_error == pytest.approx(0.25, rel=1e-9)
    with pytest.raises(ValueError, match=r"~25\.0%, over the 10\.0% allowed") as exc:
        size_drive(mech, traj)
    assert "omega_dot_x_rad_s2" in str(exc.value)  # says how to fix it
    with pytest.raises(ValueError, match=r"over the 20\.0% allowed"):
        size_drive(mech, traj, max_rate_error=0.20)
    with pytest.warns(RateEstimateWarning, match="accelerating"):
        warned = size_drive(mech, traj, max_rate_error=0.30)
    assert len(warned.axes) == 3
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        unchecked = size_drive(mech, traj, max_rate_error=None)  # the caller checked
    assert [a.torque_margin for a in unchecked.axes] == [a.torque_margin for a in warned.axes]


@pytest.mark.parametrize(
    ("error", "outcome"),
    [
        (0.01, "silent"),
        (float(np.nextafter(0.01, 1.0)), "warns"),
        (0.10, "warns"),
        (float(np.nextafter(0.10, 1.0)), "refuses"),
    ],
)
def test_size_drive_rate_error_boundaries(mech, error: float, outcome: str) -> None:
    """Silent up to 1 % exactly, warns above it up to 10 % exactly, refuses above."""
    from dataclasses import replace

    from pm_pin.errors import RateEstimateWarning

    traj = replace(paper_motion("xyz", samples=11, profile="smooth"), rate_error=error)
    if outcome == "refuses":
        with pytest.raises(ValueError, match=r"over the 10\.0% allowed"):
            size_drive(mech, traj)
        return
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        rep = size_drive(mech, traj)
    kinds = [w.category for w in seen if issubclass(w.category, RateEstimateWarning)]
    assert kinds == ([] if outcome == "silent" else [RateEstimateWarning])
    assert len(rep.axes) == 3


# ------------------------------------------------- accelerations that jump at the samples


def test_a_jump_in_the_acceleration_is_sized_on_its_worse_side_per_axis(mech, tmp_path) -> None:
    """At rest at home, holding (omega_dot 0 just after each sample), with an
    acceleration (-5, -30, 0) rad/s^2 just before each: as ``pm-pin plan --out``
    writes a jump. At zero speed the motor's available torque is the same on both
    sides, so per axis the worse side is the one with the larger |torque|: the
    holding torque alone, or holding plus inertia. That acceleration adds to leg 2's
    holding torque, reverses leg 1's past it (a larger, negative torque) and takes
    some of leg 3's away, so legs 1 and 2 are sized on the side before and leg 3 on
    the side after.
    """
    from pm_pin.trajectory import BEFORE_COLUMNS, RATE_COLUMNS, OrientationTrajectory, load_csv

    n = 5
    t = np.linspace(0.0, 0.04, n)
    jump = np.array([-5.0, -30.0, 0.0])
    head = ["t_s", "alpha_deg", "beta_deg", "gamma_deg", *RATE_COLUMNS, *BEFORE_COLUMNS]
    rows = [",".join(head)] + [
        ",".join(map(repr, [float(tk), 0.0, 0.0, 0.0, *[0.0] * 6, *jump.tolist()])) for tk in t
    ]
    path = tmp_path / "held.csv"
    path.write_text("\n".join(rows) + "\n")
    traj = load_csv(path)
    rep = size_drive(mech, traj)

    R, zero = traj.R, np.zeros((n, 3))
    after = size_drive(mech, OrientationTrajectory(t, R, zero, zero, "after"))
    before = size_drive(mech, OrientationTrajectory(t, R, zero, np.tile(jump, (n, 1)), "before"))
    Ta, Tb = after.motor_torque, before.motor_torque
    # the premise, by the torques: legs 1 and 2 worse before (leg 1 negative), leg 3 after
    hold = Ta[0]
    np.testing.assert_allclose(hold, hold[0], rtol=1e-9)  # the three legs alike at home
    assert Tb[0, 0] < -1.5 * hold[0] and Tb[0, 1] > 1.5 * hold[1]
    assert 0 < Tb[0, 2] < 0.9 * hold[2]
    for i, side in enumerate((before, before, after)):
        other = after if side is before else before
        assert rep.axes[i] == side.axes[i]
        assert rep.axes[i].torque_margin < 0.9 * other.axes[i].torque_margin
    # the plotted torque: per sample and leg, the one of larger magnitude, sign kept
    np.testing.assert_array_equal(np.abs(rep.motor_torque), np.maximum(np.abs(Ta), np.abs(Tb)))
    assert np.all((rep.motor_torque == Ta) | (rep.motor_torque == Tb))
    assert rep.motor_torque[0, 0] < 0
