"""The planner's fields and limits, each against a number worked out here another way.

The slider motion comes from finite differences of the closed-form IK along the path
(not from the dynamics' motion state the planner uses), speed limits from the default
drive's datasheet numbers (100 mm/s at the step generator's top rate, 80 % of it for the
joints, 800 mm/s^2), and which constraint binds from the physics of the move.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from pm_pin import Mechanism, MechanismParams
from pm_pin.drive import Drive, StepGenerator, StepperMotor
from pm_pin.errors import InfeasiblePath, InvalidArgument
from pm_pin.planning import paper_path, time_optimal, waypoint_path
from pm_pin.planning.constraints import (
    JOINT_ACCELERATION,
    JOINT_SPEED,
    STEP_RATE,
    TORQUE,
    _directions,
    build_rows,
    path_dynamics,
    plan_limits,
    utilisation,
)
from pm_pin.planning.envelope import torque_bands
from pm_pin.rotations import rotation_xyz

V_STEP = 0.1  # [m/s]: 1e9 / (2 * 25000) steps/s over 200 * 8 / 8 steps/mm
V_JOINT = 0.8 * V_STEP  # [m/s]: what pm-pin export linuxcnc writes
A_JOINT = V_JOINT / 0.1  # [m/s^2]


def _ik_derivatives(mech: Mechanism, path: object, s: np.ndarray, h: float = 1e-4):  # type: ignore[no-untyped-def]
    """ds_i/ds and d2s_i/ds2 [m] by central differences of the IK (one-sided at the ends)."""
    lo, hi = np.clip(s - h, 0.0, 1.0), np.clip(s + h, 0.0, 1.0)
    mid = (lo + hi) / 2
    rot = path.rotations  # type: ignore[attr-defined]
    t_lo, t_mid, t_hi = mech.ik(rot(lo)), mech.ik(rot(mid)), mech.ik(rot(hi))
    w = (hi - lo)[:, None]
    return (t_hi - t_lo) / w, 4.0 * (t_hi - 2.0 * t_mid + t_lo) / w**2


@pytest.fixture(scope="module")
def plan_all(mech: Mechanism):  # type: ignore[no-untyped-def]
    return time_optimal(mech, paper_path("xyz"), limits="all", grid=200)


def test_slider_acceleration_is_d1_u_plus_d2_x(mech: Mechanism) -> None:
    path = paper_path("xyz")
    s = np.linspace(0.05, 0.95, 7)
    pd = path_dynamics(mech, path.evaluate(s))
    d1, d2 = _ik_derivatives(mech, path, s)
    assert np.allclose(pd.d1, d1, atol=1e-9)
    assert np.allclose(pd.d2, d2, atol=1e-5)
    u, x = np.linspace(-3.0, 4.0, 7), np.linspace(0.5, 9.0, 7)
    assert np.allclose(pd.acceleration(u, x), d1 * u[:, None] + d2 * x[:, None], atol=1e-4)


def test_the_joint_acceleration_use_takes_both_segments_at_a_grid_point(
    mech: Mechanism, plan_all: object
) -> None:
    p = plan_all
    s = p.grid  # type: ignore[attr-defined]
    d1, d2 = _ik_derivatives(mech, p.path, s, 1e-5)  # type: ignore[attr-defined]
    u, x = p.u, p.x  # type: ignore[attr-defined]
    before = np.concatenate([u[:1], u])
    after = np.concatenate([u, u[-1:]])
    acc = [np.abs(d1 * uu[:, None] + d2 * x[:, None]) for uu in (before, after)]
    hand = np.maximum(acc[0], acc[1]) / A_JOINT
    got = p.utilisation[JOINT_ACCELERATION]  # type: ignore[attr-defined]
    assert np.abs(got - hand).max() <= 1e-3
    # where the acceleration phase ends, only the segment before is at its limit
    assert np.any((np.abs(acc[0] - acc[1]).max(axis=1) / A_JOINT) > 0.5)


def test_the_step_rate_speed_cap_is_100_mm_s_over_the_fastest_slider(
    mech: Mechanism, plan_all: object
) -> None:
    p = plan_all
    d1, _ = _ik_derivatives(mech, p.path, p.grid)  # type: ignore[attr-defined]
    fastest = np.abs(d1).max(axis=1)
    assert np.allclose(p.speed_caps[STEP_RATE] * fastest, V_STEP, rtol=1e-3)  # type: ignore[attr-defined]
    assert np.allclose(p.speed_caps[JOINT_SPEED] * fastest, V_JOINT, rtol=1e-3)  # type: ignore[attr-defined]


def test_the_cruise_binds_slider_3_on_joint_speed(mech: Mechanism, plan_all: object) -> None:
    """The xyz motion's long travel is slider 3's (37.3 mm): at the middle of the path the
    plan cruises at slider 3's joint speed, and the report says so with sliders 1..3."""
    p = plan_all
    n = len(p.grid)  # type: ignore[attr-defined]
    mid = slice(n // 3, 2 * n // 3)
    assert set(p.binding[mid]) == {JOINT_SPEED}  # type: ignore[attr-defined]
    assert set(p.binding_axis[mid].tolist()) == {3}  # type: ignore[attr-defined]
    rate = p.travel_rate[n // 2]  # type: ignore[attr-defined]
    assert abs(rate[2]) == pytest.approx(V_JOINT, rel=0.01)
    assert set(p.binding_axis.tolist()) <= {1, 2, 3}  # type: ignore[attr-defined]
    assert p.binding_counts()[f"{JOINT_SPEED} 3"] >= n // 3  # type: ignore[attr-defined]


def test_the_speed_cap_names_its_slider_1_to_3(mech: Mechanism) -> None:
    path = paper_path("xyz")
    s = np.linspace(0.0, 1.0, 41)
    pd = path_dynamics(mech, path.evaluate(s))
    lim = plan_limits(limits="all")
    rows = build_rows(pd, lim)
    assert set(rows.cap_axis.tolist()) <= {1, 2, 3}
    keep = 1.0 - lim.guard
    for n in range(len(s)):
        i = int(rows.cap_axis[n]) - 1
        if rows.cap_kind[n] == JOINT_SPEED:
            hand = (V_JOINT * keep / abs(pd.d1[n, i])) ** 2
            assert rows.x_cap[n] == pytest.approx(hand, rel=1e-9)
            # and it is the tightest of the three sliders
            assert abs(pd.d1[n, i]) == pytest.approx(np.abs(pd.d1[n]).max(), rel=1e-12)


def test_the_torque_use_scales_with_the_safety_factor(mech: Mechanism) -> None:
    path = paper_path("xyz")
    pd = path_dynamics(mech, path.evaluate(np.linspace(0.0, 1.0, 21)))
    u, x = np.full(21, 5.0), np.full(21, 2.0)
    one = utilisation(pd, plan_limits(Drive(safety_factor=1.0), "drive"), u, x)[TORQUE]
    two = utilisation(pd, plan_limits(Drive(safety_factor=2.0), "drive"), u, x)[TORQUE]
    assert np.allclose(two, 2.0 * one, rtol=1e-12)
    assert np.all(one > 0)


def test_a_slider_that_turns_between_grid_points_gets_both_directions() -> None:
    # slider 1 moves +, +, -, -: points 1 and 2 border the turn
    d1 = np.array([[1.0, 0.5, -0.5], [1.0, 0.5, -0.5], [-1.0, 0.5, -0.5], [-1.0, 0.5, -0.5]])
    rest = np.array([True, False, False, True])
    dirs = _directions(d1, rest)  # (N, 3, [+, -, 0])
    assert dirs[1, 0].tolist() == [True, True, True]
    assert dirs[2, 0].tolist() == [True, True, True]
    # slider 2 never turns: away from the rest points it only drives forwards
    assert dirs[1, 1].tolist() == [True, False, False]
    assert dirs[2, 2].tolist() == [False, True, False]
    # at a rest point every direction applies
    assert dirs[0, 1].tolist() == [True, True, True]


def test_the_guard_is_refused_from_10_percent() -> None:
    assert plan_limits(guard=0.0999).guard == 0.0999
    with pytest.raises(InvalidArgument, match="guard"):
        plan_limits(guard=0.1)


class _RisingMotor(StepperMotor):
    """A motor model whose torque rises with speed (no stepper does): a user's own curve."""

    def pullout_torque(self, speed, supply_voltage, peak_current):  # type: ignore[no-untyped-def,override]
        w = np.asarray(speed, dtype=float)
        return super().pullout_torque(w, supply_voltage, peak_current) * (1.0 + 1e-3 * w)


def test_a_pullout_curve_that_rises_is_refused() -> None:
    base = Drive()
    rising = replace(
        base,
        motor=_RisingMotor(**{f: getattr(base.motor, f) for f in base.motor.__dataclass_fields__}),
    )
    with pytest.raises(ValueError, match="rises with speed"):
        torque_bands(rising)


def test_a_type_ii_singularity_is_named_as_such_on_a_fine_grid(mech: Mechanism) -> None:
    # torsion to -20 deg at zero tilt passes the type II singularity near -13.8 deg
    with pytest.raises(InfeasiblePath) as info:
        time_optimal(mech, paper_path("z", -20.0), grid=400)
    e = info.value
    assert (e.reason, e.axis) == ("singular", 0)
    assert "type II singularity" in str(e)
    assert -13.8 < e.xyz_deg[2] < -12.0  # refused before the crossing, where kappa_II > 100


def test_a_crossing_between_grid_points_is_refused_as_a_mode_change(mech: Mechanism) -> None:
    # on 10 points no sample comes near the singularity; det K still changes sign
    with pytest.raises(InfeasiblePath) as info:
        time_optimal(mech, paper_path("z", -20.0), grid=10, max_condition=1e12)
    e = info.value
    assert (e.reason, e.axis) == ("mode_change", 0)
    s = np.linspace(0.0, 1.0, 10)
    R = paper_path("z", -20.0).rotations(s)
    sign = mech.singularity_report(R, mech.ik(R)).det_sign
    first = int(np.argmax(sign != sign[0]))
    assert e.s == pytest.approx(s[first])


def test_a_type_i_singularity_names_its_leg_1_to_3(mech: Mechanism) -> None:
    # at A, B, C = (-16, -24, 30) deg rod 2 is the most nearly perpendicular to its rail,
    # and its type I condition (2.18) is above the type II one (1.68)
    start = rotation_xyz(*np.radians([-16.0, -24.0, 30.0]))
    rep = mech.singularity_report(start[None], mech.ik(start)[None])
    k1, k2 = rep.type1_condition[0], float(rep.type2_condition[0])
    leg = int(np.argmax(k1)) + 1
    limit = (k1.max() + k2) / 2  # between the two: only the type I check trips
    assert k1.max() > limit > k2 and leg == 2
    path = waypoint_path(xyz_deg=[[-16.0, -24.0, 30.0], [-14.0, -22.0, 28.0]])
    with pytest.raises(InfeasiblePath) as info:
        time_optimal(mech, path, grid=20, max_condition=limit)
    e = info.value
    assert (e.reason, e.axis, e.s) == ("singular", leg, 0.0)
    assert f"rod {leg} nearly perpendicular" in str(e)


def test_the_jerk_of_a_smoothed_timing_is_its_slider_jerk(mech: Mechanism) -> None:
    """slow_down_factor's slider jerk d1 s''' + 3 d2 s' s'' + d3 s'^3 against third
    differences of the IK along the timing; with a tiny jerk limit the factor is
    (max |jerk| / limit)^(1/3)."""
    from pm_pin.planning.jerk import _at, _dense_dynamics, slow_down_factor

    plan = time_optimal(mech, paper_path("xyz"), limits="drive", grid=200, max_jerk=6000.0)
    tm = plan.timing
    t = np.linspace(0.0, tm.duration, 20001)[1:-1]
    s, sd, sdd = tm.state(t)
    k = np.clip(np.searchsorted(tm.t, t, side="right") - 1, 0, len(tm.t) - 2)
    pdd, d3 = _at(_dense_dynamics(mech, tm, 1001), s)
    tiny = 1e-6
    lam = slow_down_factor(pdd, d3, plan.limits, sd, sdd, tm.s_dddot[k], tiny)
    T = np.linspace(0.0, tm.duration, 8001)
    travel = mech.ik(tm.samples(T)[0].R)
    by_differences = np.abs(np.diff(travel, 3, axis=0)).max() / (T[1] - T[0]) ** 3
    assert lam**3 * tiny == pytest.approx(by_differences, rel=5e-4)


def test_the_slow_down_factor_undoes_a_speed_up_of_the_optimum(mech: Mechanism) -> None:
    """The optimum meets its torque rows with no room; run 10 % faster, every moving term
    of a row grows by 1.1^2, so the factor that brings it back inside is about 1.1."""
    from pm_pin.planning.jerk import _at, _dense_dynamics, slow_down_factor

    heavy = Mechanism(MechanismParams(payload_mass=2.0))  # a weak motor: torque binds
    drive = Drive(
        motor=StepperMotor("weak", 0.12, 1.0, 1.0, 1e-3, 300e-7),
        supply_voltage=48.0,
        stepgen=StepGenerator(base_period_ns=5000),  # a fast step generator: no step-rate cap
    )
    plan = time_optimal(heavy, paper_path("xyz"), drive, limits="drive", grid=200)
    assert set(plan.binding) == {TORQUE}
    fast = plan.optimal.scaled(1 / 1.1)
    t = np.linspace(0.0, fast.duration, 4001)[1:-1]
    s, sd, sdd = fast.state(t)
    pdd, d3 = _at(_dense_dynamics(heavy, fast, 1001), s)
    lam = slow_down_factor(pdd, d3, plan.limits, sd, sdd, np.zeros_like(t), 1e12)
    assert 1.08 <= lam <= 1.13


def test_a_jog_retargeted_while_moving_starts_at_the_current_rate() -> None:
    from pm_pin.planning.jog import JogLimits, ruckig_slider_move

    lim = JogLimits(max_velocity=0.05, max_acceleration=0.5, max_jerk=20.0)
    start, goal = np.array([0.10, 0.08, 0.14]), np.array([0.11, 0.08, 0.13])
    rate, acc = np.array([0.02, -0.01, 0.0]), np.array([0.1, 0.0, -0.2])
    traj = ruckig_slider_move(start, goal, lim, start_rate=rate, start_acceleration=acc)
    p0, v0, a0 = (np.asarray(v) for v in traj.at_time(0.0))
    assert np.allclose(p0, start) and np.allclose(v0, rate) and np.allclose(a0, acc)
    p1, v1, a1 = (np.asarray(v) for v in traj.at_time(float(traj.duration)))
    assert np.allclose(p1, goal) and np.allclose(v1, 0.0) and np.allclose(a1, 0.0)
