"""How fast can it move: the planner against bounds derived by hand, sizing and simulation.

Bounds are derived here, independently of pm_pin.planning: slider travels come
from the closed-form IK, limits from the drive's datasheet numbers, and
integrals are simple sums. The verification runs the existing tools on the
planned motion: ``size_drive`` (inverse dynamics, screw and motor models) and
``simulate_drive`` (constrained forward dynamics under the stepper's
torque-angle law).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from pm_pin import Mechanism, MechanismParams
from pm_pin.drive import Drive, StepperMotor
from pm_pin.drive.limits import JointLimits
from pm_pin.errors import InfeasiblePath, InvalidArgument
from pm_pin.machine import simulate_drive, size_drive
from pm_pin.planning import jog, jog_limits, paper_path, time_optimal, waypoint_path
from pm_pin.planning.jog import JogLimits
from pm_pin.rotations import rotation_xyz
from pm_pin.trajectory import paper_motion

# the default drive, by hand: a 25 us base period gives one step per 2 periods
STEP_RATE = 1e9 / (2 * 25_000)  # [steps/s]
STEPS_PER_MM = 200 * 8 / 8.0  # full steps/rev x microsteps / lead [steps/mm]
V_STEP = STEP_RATE / STEPS_PER_MM  # 100 mm/s
V_JOINT = 0.8 * V_STEP  # pm-pin export linuxcnc: 80 % of the step speed
A_JOINT = V_JOINT / 0.1  # full joint speed in 0.1 s: 800 mm/s^2
MAX_JERK = 6000.0  # [m/s^3] for the drive-only plan (see test_bang_bang_loses_steps)
ONE_STEP_M = 0.008 / 200  # one full step of the tr8x8 screw: 40 um


def _travel_mm(mech: Mechanism, path: object, n: int = 20_001) -> tuple[np.ndarray, np.ndarray]:
    s = np.linspace(0.0, 1.0, n)
    return s, mech.ik(path.rotations(s)) * 1e3  # type: ignore[attr-defined]


@pytest.fixture(scope="module")
def path() -> object:
    return paper_path("xyz")


@pytest.fixture(scope="module")
def plan_all(mech: Mechanism, path: object) -> object:
    return time_optimal(mech, path, limits="all", grid=400)


@pytest.fixture(scope="module")
def plan_drive(mech: Mechanism, path: object) -> object:
    return time_optimal(mech, path, limits="drive", grid=400, max_jerk=MAX_JERK)


# ------------------------------------------------------------------ bounds
def test_slider_3_travels_37_32_mm(mech: Mechanism, path: object) -> None:
    _, s = _travel_mm(mech, path, 3)
    assert s[-1, 2] - s[0, 2] == pytest.approx(37.32, abs=0.005)
    assert mech.ik(rotation_xyz(*np.radians([10.0, 10.0, 10.0])))[2] * 1e3 - s[0, 2] == (
        pytest.approx(37.316, abs=1e-3)
    )


def test_all_limits_plan_is_within_3_percent_of_its_bound(
    mech: Mechanism, path: object, plan_all: object
) -> None:
    _, s = _travel_mm(mech, path, 3)
    L = abs(s[-1, 2] - s[0, 2])
    # |v| <= v_max, |a| <= a_max from rest to rest: no timing beats L / v + v / a
    bound = L / V_JOINT + V_JOINT / A_JOINT
    assert bound == pytest.approx(0.5665, abs=5e-4)
    T = plan_all.duration  # type: ignore[attr-defined]
    print(f"\nall limits: bound {bound:.4f} s, plan {T:.4f} s ({T / bound - 1:+.2%})")
    assert bound <= T <= 1.03 * bound


def test_drive_plan_is_within_3_percent_of_its_bound(
    mech: Mechanism, path: object, plan_drive: object
) -> None:
    _, travel = _travel_mm(mech, path)
    # with unlimited acceleration each slider still needs |ds_i| / v_step: the slowest binds
    rate = np.abs(np.diff(travel, axis=0)).max(axis=1)  # [mm] per step of s, the binding slider
    bound = float(rate.sum()) / V_STEP
    assert bound == pytest.approx(0.374, abs=5e-4)
    T_opt = plan_drive.optimal.duration  # type: ignore[attr-defined]
    T = plan_drive.duration  # type: ignore[attr-defined]
    print(f"\ndrive only: bound {bound:.4f} s, optimum {T_opt:.4f} s, jerk-limited {T:.4f} s")
    assert bound <= T_opt <= T <= 1.03 * bound


def test_single_axis_torsion_matches_a_hand_bang_bang(mech: Mechanism) -> None:
    """Pure torsion: the sliders move alike; light bodies, so only rotor inertia and drag load."""
    light = Mechanism(
        MechanismParams(platform_mass=1e-4, rod_mass=1e-4, slider_mass=1e-4, payload_mass=0.0)
    )
    motor = StepperMotor("test", 0.25, 1.0, 1.0, 1e-3, 500e-7)  # flat to 48 V at 12.5 rev/s
    drive = Drive(motor=motor, supply_voltage=48.0)  # rated current as the sine's peak
    path = paper_path("z", 10.0)
    plan = time_optimal(light, path, drive, limits="drive", grid=1000)
    _, s = _travel_mm(light, path, 3)
    assert np.ptp(s[-1] - s[0]) <= 1e-9, "pure torsion moves the three sliders alike"
    # the motor shaft: a double integrator with |w| <= w_max and torque-limited accelerations
    theta = 2 * math.pi * abs(s[-1, 0] - s[0, 0]) * 1e-3 / 0.008  # [rad]
    w_max = 2 * math.pi * STEP_RATE / (200 * 8)  # [rad/s]
    T0 = 0.25 / math.sqrt(2)  # both phases at I / sqrt(2) when the peak is the rated current
    assert float(drive.pullout_torque(w_max)) == pytest.approx(T0, rel=1e-12)  # flat: T0 throughout
    J = drive.motor.rotor_inertia + drive.screw.inertia
    t_lim = T0 / 1.5  # standstill torque / safety factor
    drag = drive.screw.bearing_torque  # opposes the motion: less to speed up, more to brake
    a_up, a_down = (t_lim - drag) / J, (t_lim + drag) / J
    t_up, t_down = w_max / a_up, w_max / a_down
    cruise = (theta - w_max * t_up / 2 - w_max * t_down / 2) / w_max
    assert cruise > 0.2 * (t_up + t_down), "the profile must have all three phases"
    T_hand = t_up + cruise + t_down
    print(f"\ntorsion: hand {T_hand:.5f} s, plan {plan.duration:.5f} s")
    assert plan.duration == pytest.approx(T_hand, rel=0.01)
    assert plan.duration >= T_hand * (1 - 1e-9)
    # the speed profile too, within 1 % of the top speed
    t = np.linspace(0.0, plan.duration, 3001)
    w_plan = (
        np.abs(np.gradient(light.ik(plan.timing.samples(t)[0].R)[:, 0], t)) * 2 * math.pi / 0.008
    )
    w_hand = np.minimum.reduce([a_up * t, np.full_like(t, w_max), a_down * (T_hand - t)])
    assert np.abs(w_plan - np.maximum(w_hand, 0)).max() <= 0.01 * w_max
    assert set(plan.binding) == {"torque", "step rate"}


# -------------------------------------------------------- verification (a)
def _size_margin(report: object) -> float:
    return min(min(a.torque_margin, 1.0 / a.step_utilisation) for a in report.axes)  # type: ignore[attr-defined]


def test_size_passes_on_the_drive_plan_and_it_is_tight(mech: Mechanism, plan_drive: object) -> None:
    for timing in (plan_drive.optimal, plan_drive.timing):  # type: ignore[attr-defined]
        report = size_drive(mech, timing.trajectory(2001), Drive())
        margin = _size_margin(report)
        print(f"\nsize on the drive plan ({timing.duration:.4f} s): smallest margin {margin:.4f}")
        assert report.passed
        assert 1.0 <= margin <= 1.03


def test_size_passes_on_the_tight_torque_plan() -> None:
    light = Mechanism(MechanismParams(payload_mass=2.0))
    drive = Drive(motor=StepperMotor("weak", 0.12, 1.0, 1.0, 1e-3, 300e-7), supply_voltage=48.0)
    plan = time_optimal(light, paper_path("xyz"), drive, limits="drive", grid=400)
    report = size_drive(light, plan.trajectory(2001), drive)
    worst = min(a.torque_margin for a in report.axes)
    print(
        f"\ntorque-bound plan: smallest torque margin {worst:.4f}, bindings {plan.binding_counts()}"
    )
    assert report.passed and 1.0 <= worst <= 1.03


def test_the_all_limits_plan_meets_the_joint_limits_tightly(
    mech: Mechanism, plan_all: object
) -> None:
    t = np.linspace(0.0, plan_all.duration, 4001)  # type: ignore[attr-defined]
    s = mech.ik(plan_all.timing.samples(t)[0].R) * 1e3  # type: ignore[attr-defined]
    v = np.gradient(s, t, axis=0)
    a = np.gradient(v, t, axis=0)
    print(f"\nall limits: peak {np.abs(v).max():.2f} mm/s, {np.abs(a).max():.1f} mm/s^2")
    assert np.abs(v).max() <= V_JOINT * (1 + 1e-3)
    assert np.abs(v).max() >= 0.99 * V_JOINT
    assert np.abs(a).max() <= A_JOINT * 1.01  # finite differences across the s'' steps
    assert np.abs(a).max() >= 0.97 * A_JOINT
    assert size_drive(mech, plan_all.trajectory(2001), Drive()).passed  # type: ignore[attr-defined]


# -------------------------------------------------------- verification (b)
def _simulate(mech: Mechanism, timing: object, drive: Drive) -> tuple[object, np.ndarray]:
    command = timing.command(mech)  # type: ignore[attr-defined]
    sim = simulate_drive(mech, command, timing.duration + 0.05, drive, dt=2e-4)  # type: ignore[attr-defined]
    err = np.array([sim.travels()[k] - command(t) for k, t in enumerate(sim.t)])
    return sim, np.abs(err).max(axis=0)


@pytest.mark.parametrize("which", ["all", "drive"])
def test_the_steppers_follow_the_plan(
    mech: Mechanism, plan_all: object, plan_drive: object, which: str
) -> None:
    plan = plan_all if which == "all" else plan_drive
    sim, err = _simulate(mech, plan.timing, Drive())  # type: ignore[attr-defined]
    print(f"\n{which}: lost steps {sim.lost_steps}, tracking error {np.round(err * 1e6, 1)} um")
    assert not any(sim.lost_steps)  # type: ignore[attr-defined]
    assert np.all(err < ONE_STEP_M)


def test_bang_bang_loses_steps_which_the_jerk_limit_prevents(
    mech: Mechanism, plan_drive: object
) -> None:
    """The optimum's s'' jumps are torque steps: the undamped rotor spring overshoots.

    Documented behaviour of the model, and why the drive-only acceptance uses a jerk limit.
    """
    sim, _ = _simulate(mech, plan_drive.optimal, Drive())  # type: ignore[attr-defined]
    assert any(sim.lost_steps)  # type: ignore[attr-defined]


def test_the_jerk_limit_holds(mech: Mechanism, plan_drive: object) -> None:
    t = np.linspace(0.0, plan_drive.duration, 8001)  # type: ignore[attr-defined]
    s = mech.ik(plan_drive.timing.samples(t)[0].R)  # type: ignore[attr-defined]
    dt = t[1] - t[0]
    jerk = np.diff(s, 3, axis=0) / dt**3
    assert np.abs(jerk).max() <= MAX_JERK * 1.02
    assert np.abs(jerk).max() >= 0.5 * MAX_JERK


# -------------------------------------------------------- verification (c)
def test_uniform_retimings(mech: Mechanism, plan_drive: object, path: object) -> None:
    drive = Drive()
    opt = plan_drive.optimal  # type: ignore[attr-defined]
    faster = size_drive(mech, opt.scaled(1 / 1.1).trajectory(2001), drive)
    assert not faster.passed, "10 % faster than the optimum must fail size"
    for k in (1.01, 1.2, 2.0):
        slower = size_drive(mech, opt.scaled(k).trajectory(2001), drive)
        assert slower.passed

    def fastest_passing(profile: str) -> float:
        lo, hi = 0.05, 2.0
        for _ in range(22):
            mid = (lo + hi) / 2
            traj = paper_motion("xyz", duration_s=mid, samples=801, profile=profile)  # type: ignore[arg-type]
            lo, hi = (lo, mid) if size_drive(mech, traj, drive).passed else (mid, hi)
        return hi

    for profile in ("smooth", "linear"):
        T = fastest_passing(profile)
        print(f"\nfastest {profile} retiming passing size: {T:.4f} s, optimum {opt.duration:.4f} s")
        assert T >= opt.duration


# ------------------------------------------------------------ infeasible
def test_a_pose_outside_the_workspace_is_named(mech: Mechanism) -> None:
    with pytest.raises(InfeasiblePath) as info:
        time_optimal(mech, waypoint_path(xyz_deg=[[0, 0, 0], [60, 0, 0]]), grid=50)
    e = info.value
    assert e.reason == "unreachable" and 0 < e.s < 1 and e.axis in (1, 2, 3)
    assert "s = " in str(e) and "leg" in str(e) and "workspace" in str(e)


def test_a_singularity_on_the_path_is_named(mech: Mechanism) -> None:
    # torsion to -20 deg crosses the type II singularity near -13.5 deg
    with pytest.raises(InfeasiblePath) as info:
        time_optimal(mech, paper_path("z", -20.0), grid=100)
    assert info.value.reason in ("singular", "mode_change")
    assert "type II" in str(info.value)
    assert info.value.xyz_deg[2] == pytest.approx(-13.5, abs=1.5)


def test_a_force_the_motor_cannot_give_at_rest_is_named(mech: Mechanism) -> None:
    # the strut carries the payload; the sliders hold about 3.3 N at home: 0.0064 N m through
    # the screw plus 0.005 N m bearing drag, more than 0.015 N m / sqrt(2) / 1.5
    weak = Drive(motor=StepperMotor("tiny", 0.015, 1.0, 1.0, 1e-3, 10e-7))
    with pytest.raises(InfeasiblePath) as info:
        time_optimal(mech, paper_path("xyz"), weak, grid=50)
    e = info.value
    assert e.reason == "static_torque" and e.axis in (1, 2, 3) and e.s == 0.0
    assert "standstill torque 0.0106 N m" in str(e) and "N m at the motor" in str(e)


def test_the_joint_limits_are_enforced(mech: Mechanism) -> None:
    wide = JointLimits(100.0, 80.0, 800.0, 88.0, 880.0, rail_margin_mm=110.0)
    with pytest.raises(InfeasiblePath) as info:
        time_optimal(mech, paper_path("xyz"), joints=wide, grid=50)
    assert info.value.reason == "rail_limit" and "--limits drive" in str(info.value)
    time_optimal(mech, paper_path("xyz"), limits="drive", joints=wide, grid=50)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"grid": 5}, "grid"),
        ({"limits": "some"}, "limits"),
        ({"guard": -0.1}, "guard"),
        ({"max_condition": float("nan")}, "max_condition"),
        ({"max_jerk": 0.0}, "max_jerk"),
    ],
)
def test_bad_arguments(mech: Mechanism, kwargs: dict[str, object], match: str) -> None:
    with pytest.raises(InvalidArgument, match=match):
        time_optimal(mech, paper_path("x"), **kwargs)  # type: ignore[arg-type]


# ------------------------------------------------------------ jogs
def test_a_jog_meets_its_limits_and_the_hand_formula(mech: Mechanism) -> None:
    lim = JogLimits(max_velocity=0.05, max_acceleration=0.5, max_jerk=20.0)
    R1 = rotation_xyz(0.0, 0.0, np.radians(20.0))  # pure torsion: the sliders move alike
    j = jog(mech, np.eye(3), R1, lim)
    L = abs(mech.ik(R1)[0] - mech.ik(np.eye(3))[0])
    v, a, jj = lim.max_velocity, lim.max_acceleration, lim.max_jerk
    assert L > v**2 / a + v * a / jj, "long enough to reach both limits"
    # trapezoid with jerk-limited corners: L / v + v / a + a / j
    assert j.duration == pytest.approx(L / v + v / a + a / jj, rel=1e-9)
    assert np.abs(j.rate).max() <= v * (1 + 1e-9) and np.abs(j.acceleration).max() <= a * (1 + 1e-9)
    assert np.abs(j.travel[-1] - mech.ik(R1)).max() <= 1e-12
    assert np.abs(j.R[-1] - R1).max() <= 1e-9
    # ruckig plans in about 15 us; a median of a few plans keeps a scheduling hiccup on a
    # shared machine from failing the test
    times = [jog(mech, np.eye(3), R1, lim).plan_time_s for _ in range(5)]
    assert float(np.median([j.plan_time_s, *times])) < 0.01


def test_a_jog_does_not_follow_the_geodesic(mech: Mechanism) -> None:
    R1 = rotation_xyz(*np.radians([10.0, -8.0, 15.0]))
    j = jog(mech, np.eye(3), R1, jog_limits())
    geodesic = waypoint_path(np.stack([np.eye(3), R1]))
    # the jog's pose halfway in time against the nearest pose of the geodesic
    mid = j.R[len(j.R) // 2]
    s = np.linspace(0, 1, 2001)
    from pm_pin.rotations import angle_between

    gap = np.degrees(angle_between(geodesic.rotations(s), mid).min())
    assert gap > 0.05, "slider-space interpolation leaves the geodesic"


def test_the_papers_y_motion_plans_though_slider_3_stands_still(mech: Mechanism) -> None:
    # Pure rotation about y leaves anchor 3 (on the y axis) where it is: slider 3's rate
    # per unit path is round-off (~1e-18 m), which once put it in torque band 0 (speeds
    # [0, 0]) and capped s'^2 at 0 everywhere, so the plan never started. By hand: slider
    # 3 does not move, and the joint speed limit bounds the time from below.
    path = paper_path("y")
    _, s = _travel_mm(mech, path, 20_001)
    assert np.ptp(s[:, 2]) < 1e-9 and np.ptp(s[:, 0]) > 20.0
    plan = time_optimal(mech, path, limits="all", grid=200)
    shortest = max(float(np.sum(np.abs(np.diff(s[:, i])))) for i in range(3)) / V_JOINT
    assert shortest < plan.duration < 2.0 * shortest  # type: ignore[attr-defined]
    t = np.linspace(0.0, plan.duration, 2001)  # type: ignore[attr-defined]
    v = np.gradient(mech.ik(plan.timing.samples(t)[0].R) * 1e3, t, axis=0)  # type: ignore[attr-defined]
    assert np.abs(v[:, :2]).max() <= V_JOINT * (1 + 1e-3)
    assert np.abs(v[:, 2]).max() < 1e-6
    assert size_drive(mech, plan.trajectory(1001), Drive()).passed  # type: ignore[attr-defined]
