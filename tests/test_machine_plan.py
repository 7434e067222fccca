"""Time-optimal plans of any machine, checked by sizing them again (another code path).

The plan meets its binding drive limit as tightly as its guard allows, so sizing
the planned motion gives a margin of 1 / (1 - guard) = 1.002 (to 1 %), and the
same motion 10 % faster fails.
"""

from __future__ import annotations

from functools import cache
from pathlib import Path

import numpy as np
import pytest

from pm_pin.machine.model import Machine
from pm_pin.machine.moves import TaskTrajectory, path_from_word
from pm_pin.machine.size import size_machine
from pm_pin.planning.limits import JointSpeed
from pm_pin.planning.machine_topp import MachinePlan, plan_machine

ROOT = Path(__file__).resolve().parents[1]
CASES = [("kossel_delta", "helix"), ("five_bar", "circle"), ("hexapod", "line")]


@cache
def machine(name: str) -> Machine:
    return Machine.load(ROOT / "machines" / name / f"{name}.toml")


@cache
def plan(name: str, word: str, limits: str) -> MachinePlan:
    m = machine(name)
    p0, R0 = m.task_to_pose(m.home_task)
    return plan_machine(m, path_from_word(word, m.task, p0, R0), grid=120, limits=limits)  # type: ignore[arg-type]


def _faster(traj: TaskTrajectory, k: float) -> TaskTrajectory:
    P = traj.poses
    from pm_pin.machine.protocol import PoseMotion

    poses = PoseMotion(
        P.position, P.R, P.velocity * k, P.omega * k, P.acceleration * k**2, P.omega_dot * k**2
    )
    return TaskTrajectory(traj.t / k, poses, traj.name)


@pytest.mark.parametrize(("name", "word"), CASES)
def test_a_drive_only_plan_sizes_at_its_guard_and_fails_faster(name: str, word: str) -> None:
    pl = plan(name, word, "drive")
    traj = pl.trajectory(1501)
    rep = size_machine(machine(name), traj)
    assert rep.passed
    assert 1.0 <= rep.margin <= 1.01, rep.margin
    assert not size_machine(machine(name), _faster(traj, 1.1)).passed


@pytest.mark.parametrize(("name", "word"), CASES)
def test_the_joint_limits_hold_and_slow_the_plan(name: str, word: str) -> None:
    m = machine(name)
    fast, slow = plan(name, word, "drive"), plan(name, word, "all")
    assert slow.duration >= fast.duration
    traj = slow.trajectory(1501)
    from pm_pin.machine.engines import ChainEngine

    mo = ChainEngine(m).motion(traj.poses)
    assert np.max(np.abs(mo.rate) / m.limits.max_velocity) <= 1.0 + 1e-3
    assert np.max(np.abs(mo.acceleration) / m.limits.max_acceleration) <= 1.0 + 2e-2
    assert size_machine(m, traj).passed


def test_adding_a_limit_is_adding_one_object() -> None:
    """A tighter joint speed on every axis: the plan runs at it (its peak rate is the cap)."""
    m = machine("kossel_delta")
    p0, R0 = m.task_to_pose(m.home_task)
    path = path_from_word("line", m.task, p0, R0, delta=[0.0, 0.0, 0.05])
    free = plan_machine(m, path, grid=80, limits="drive")
    pl = plan_machine(
        m, path, grid=80, limits="drive", extra_limits=(JointSpeed(np.full(3, 0.02)),)
    )
    assert np.max(np.abs(free.axes.velocity(free.x))) > 0.05  # the drive alone runs faster
    rate = np.abs(pl.axes.velocity(pl.x))
    assert np.max(rate) == pytest.approx(0.02 * (1 - 0.002), rel=1e-6)
    # a pure Z line moves every carriage alike by the line's length: 50 mm at <= 20 mm/s
    assert pl.duration > 0.05 / 0.02


@pytest.mark.parametrize("limits", ["drive", "all"])
def test_the_paper_plan_through_the_machine_planner_is_todays_plan(limits: str) -> None:
    """plan_machine on the paper's machine (closed form and chain engine) against time_optimal.

    time_optimal builds its rows in planning/constraints.py from the paper's drive;
    plan_machine builds them from the machine file's drives, one Limit class each.
    On the same grid the timings agree (a 0.2 % gap seen earlier was a 200-point
    grid against pm-pin plan's 400: the discretisation, not the limits).
    """
    from pm_pin.machine.engines import PaperEngine
    from pm_pin.planning.path import path_from_spec
    from pm_pin.planning.topp import time_optimal
    from pm_pin.psus.mechanism import Mechanism

    mech = Mechanism()
    today = time_optimal(mech, path_from_spec("paper-xyz", 10.0, "so3"), limits=limits, grid=200)
    m = machine("psus_paper")
    p0, R0 = m.task_to_pose(m.home_task)
    path = path_from_word("paper-xyz", m.task, p0, R0)
    for eng in (PaperEngine(mech), None):
        pl = plan_machine(m, path, grid=200, limits=limits, engine=eng)  # type: ignore[arg-type]
        assert pl.duration == pytest.approx(today.optimal.duration, rel=1e-9)
        np.testing.assert_allclose(pl.x, today.x, rtol=1e-9, atol=1e-9 * today.x.max())
    # the grid matters at this level: with the drive alone 400 points are 0.17 % faster
    finer = time_optimal(mech, path_from_spec("paper-xyz", 10.0, "so3"), limits=limits, grid=400)
    gain = 1.0 - finer.optimal.duration / today.optimal.duration
    assert (gain > 1e-3) if limits == "drive" else (0.0 < gain < 1e-3)


def test_a_machine_plan_as_gcode_runs_the_path_in_the_plans_time(tmp_path: Path) -> None:
    """The program read back: it starts at home, ends at home + the line, in the task letters,
    and its inverse-time feeds add up to the plan's duration."""
    import math
    import re

    from pm_pin.cli import main
    from pm_pin.export.gcode import machine_gcode_program

    m = machine("kossel_delta")
    p0, R0 = m.task_to_pose(m.home_task)
    path = path_from_word("line", m.task, p0, R0, delta=[0.01, -0.02, 0.03])
    line = plan_machine(m, path, grid=60, limits="drive")
    text = machine_gcode_program(line, m, 0.01)
    moves = [ln for ln in text.splitlines() if ln.startswith(("G0 ", "G1 "))]
    xyz = np.array([[float(v) for v in re.findall(r"[XYZ](-?[\d.]+)", ln)] for ln in moves])
    feeds = np.array([float(re.search(r"F([\d.]+)", ln).group(1)) for ln in moves[1:]])  # type: ignore[union-attr]
    home_mm = np.asarray(m.home_task) * 1e3
    np.testing.assert_allclose(xyz[0], home_mm, atol=1e-6)
    np.testing.assert_allclose(xyz[-1], home_mm + np.array([10.0, -20.0, 30.0]), atol=1e-6)
    assert len(feeds) == math.ceil(line.duration / 0.01 - 1e-9)
    assert np.sum(60.0 / feeds) == pytest.approx(line.duration, rel=1e-6)
    # along a line every point is start + k (end - start), k rising from 0 to 1
    k = (xyz - home_mm) @ np.array([10.0, -20.0, 30.0]) / 1400.0
    np.testing.assert_allclose(xyz - home_mm, np.outer(k, [10.0, -20.0, 30.0]), atol=1e-5)
    assert np.all(np.diff(k) >= -1e-9)
    # the command line writes the same program
    out = tmp_path / "line.ngc"
    argv = [
        "machine",
        "plan",
        str(ROOT / "machines/kossel_delta/kossel_delta.toml"),
        "--limits",
        "drive",
        "--grid",
        "60",
        "--delta-mm",
        "10",
        "-20",
        "30",
        "--gcode",
        str(out),
        "--json",
    ]
    assert main(argv) == 0
    assert out.read_text().splitlines()[1:] == text.splitlines()[1:]


# ------------------------------------------------------------------ the poses' checks
# The five-bar in closed form (machines/generate.py FIVE_BAR: motors at (-/+ s/2, 0),
# proximal a, distal b, elbows outwards): motor angles from +X and the cross product
# (P - E1) x (P - E2) of its distal links, zero where they are collinear (type II).
_S, _A, _B = 0.120, 0.150, 0.200


def _five_bar_closed_form(P: np.ndarray, mid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Motor angles (N, 2) [rad] (each within pi of ``mid``) and the distal cross (N,)."""
    th, E = [], []
    for i, (mx, side) in enumerate(((-_S / 2, 1.0), (_S / 2, -1.0))):
        dv = P[:, :2] - np.array([mx, 0.0])
        d = np.hypot(dv[:, 0], dv[:, 1])
        x = (_A * _A - _B * _B + d * d) / (2 * d)
        h = np.sqrt(_A * _A - x * x)
        u = dv / d[:, None]
        e = (
            np.array([mx, 0.0])
            + x[:, None] * u
            + side * h[:, None] * np.stack([-u[:, 1], u[:, 0]], 1)
        )
        t = np.arctan2(e[:, 1], e[:, 0] - mx)
        th.append(mid[i] + np.mod(t - mid[i] + np.pi, 2 * np.pi) - np.pi)
        E.append(e)
    r1, r2 = P[:, :2] - E[0], P[:, :2] - E[1]
    return np.stack(th, 1), r1[:, 0] * r2[:, 1] - r1[:, 1] * r2[:, 0]


def _down_line():  # type: ignore[no-untyped-def]
    """Home (0, 220 mm) straight down by 200 mm: it crosses the distal links' alignment."""
    from pm_pin.machine.moves import line

    m = machine("five_bar")
    p0, R0 = m.task_to_pose(m.home_task)
    return m, line(p0, R0, [0.0, -0.2, 0.0]), np.linspace(0.0, 1.0, 201)


def test_a_path_through_a_type_2_singularity_is_refused_where_det_gp_changes_sign() -> None:
    """Below the threshold of its condition numbers the line's refusal is the mode change,
    at the first sample where the closed form's distal links have crossed."""
    from pm_pin.machine.engines import ChainEngine
    from pm_pin.machine.protocol import InfeasibleMotion
    from pm_pin.planning.machine_topp import _check_poses

    m, path, s = _down_line()
    _, cross = _five_bar_closed_form(
        path.evaluate(s).position, 0.5 * (m.limits.lower + m.limits.upper)
    )
    flip = np.flatnonzero(np.sign(cross) != np.sign(cross[0]))
    assert len(flip) and 0 < flip[0] < len(s) - 1  # the line crosses once
    assert np.all(np.sign(cross[flip[0] :]) == np.sign(cross[flip[0]]))
    with pytest.raises(InfeasibleMotion, match="det G_p changes sign") as exc:
        _check_poses(ChainEngine(m), path, s, 1e6)
    assert exc.value.reason == "mode_change" and exc.value.sample == flip[0]
    # the line's part above the alignment passes every check
    short = np.linspace(0.0, 0.98 * s[flip[0] - 1], 50)
    _check_poses(ChainEngine(m), path, short, 1e6)


def test_a_type_2_condition_over_the_threshold_is_refused_as_type_2() -> None:
    """max_condition between the line's worst type I and worst type II condition numbers
    (numpy's SVD of Pinocchio's [G; J] and G_p at each pose): refused as type II at the
    first sample whose cond G_p exceeds it."""
    from pm_pin.machine.engines import ChainEngine
    from pm_pin.machine.protocol import InfeasibleMotion
    from pm_pin.planning.machine_topp import _check_poses

    m, path, s = _down_line()
    eng = ChainEngine(m)
    pp = path.evaluate(s)
    Q, ok = eng._solve_q(pp.position, pp.R)
    assert ok.all()
    k1, k2 = np.empty(len(s)), np.empty(len(s))
    cm = m.cm
    for n, q in enumerate(Q):
        G = cm.constraint_jacobian(q)
        J = pin_frame_jacobian(cm, m.tool_frame, q)[:2]
        Gi = G[cm.independent_rows]
        k1[n] = np.linalg.cond(np.vstack([Gi, J]))
        k2[n] = np.linalg.cond(Gi[:, cm.idx_passive])
    assert k1.max() < 30.0 < 300.0 < k2.max()
    with pytest.raises(InfeasibleMotion, match="type II condition number") as exc:
        _check_poses(eng, path, s, 100.0)
    assert exc.value.reason == "singular"
    assert exc.value.sample == int(np.argmax(k2 > 100.0))


def pin_frame_jacobian(cm, frame: str, q: np.ndarray) -> np.ndarray:  # type: ignore[no-untyped-def]
    """The frame's world-aligned Jacobian (6, nv) from Pinocchio at q."""
    import pinocchio as pin

    fid = cm.model.getFrameId(frame)
    pin.computeJointJacobians(cm.model, cm.data, q)
    pin.updateFramePlacements(cm.model, cm.data)
    return pin.getFrameJacobian(cm.model, cm.data, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)


@pytest.mark.parametrize("beyond", [2e-5, -2e-5])
def test_an_actuator_a_hair_past_its_range_is_refused_and_one_inside_passes(
    beyond: float,
) -> None:
    """A +X line from home ending where the closed form puts a motor 2e-5 rad past its
    limit (bisection on the closed form's angles): refused at the last sample, naming
    that motor; 2e-5 rad inside: accepted."""
    from pm_pin.machine.engines import ChainEngine
    from pm_pin.machine.moves import line
    from pm_pin.machine.protocol import InfeasibleMotion
    from pm_pin.planning.machine_topp import _check_poses

    m = machine("five_bar")
    lo, hi = m.limits.lower, m.limits.upper
    p0, R0 = m.task_to_pose(m.home_task)

    def excess(r: float) -> np.ndarray:
        th, _ = _five_bar_closed_form((p0 + np.array([r, 0.0, 0.0]))[None], 0.5 * (lo + hi))
        return np.maximum(th[0] - hi, lo - th[0])

    a, b = 0.0, 0.2
    assert excess(a).max() < 0 < excess(b).max()
    for _ in range(80):
        c = 0.5 * (a + b)
        a, b = (c, b) if excess(c).max() < beyond else (a, c)
    axis = int(np.argmax(excess(b)))
    path = line(p0, R0, [b, 0.0, 0.0])
    s = np.linspace(0.0, 1.0, 40)
    if beyond < 0:
        _check_poses(ChainEngine(m), path, s, 1e6)
        return
    with pytest.raises(InfeasibleMotion, match=f"actuator {axis + 1} outside") as exc:
        _check_poses(ChainEngine(m), path, s, 1e6)
    assert exc.value.reason == "joint_limit" and exc.value.sample == len(s) - 1


def test_the_binding_limit_and_axis_are_the_largest_utilisation_axes_counted_from_1() -> None:
    """At every grid point the named binding limit, on its axis (1 .. n_axes), holds the
    largest demand / limit of all; each utilisation is the larger of the two adjacent
    segments' (the public utilisation() at each segment's u)."""
    from pm_pin.drive.axis_sizing import DEFAULT_SAFETY_FACTOR as SF
    from pm_pin.drive.stepgen import StepGenerator
    from pm_pin.planning.machine_topp import machine_limits, utilisation

    m = machine("kossel_delta")
    pl = plan("kossel_delta", "helix", "all")
    na = pl.axes.n_axes
    assert set(np.unique(pl.binding_axis)) <= set(range(1, na + 1))
    for k in range(len(pl.s)):
        top = max(float(np.max(v[k])) for v in pl.utilisation.values())
        assert pl.utilisation[pl.binding[k]][k, int(pl.binding_axis[k]) - 1] == top
    gen = StepGenerator()
    lims = machine_limits(m, "all", gen, SF)
    u = np.diff(pl.x) / (2.0 * np.diff(pl.s))
    before = utilisation(pl.axes, lims, np.concatenate([u[:1], u]), pl.x, SF, gen)
    after = utilisation(pl.axes, lims, np.concatenate([u, u[-1:]]), pl.x, SF, gen)
    assert any(np.any(before[k] != after[k]) for k in before)
    for k in before:
        assert np.all(pl.utilisation[k] >= before[k]) and np.all(pl.utilisation[k] >= after[k])


def test_the_torque_utilisation_at_rest_is_over_the_drivers_peak_current_torque() -> None:
    """The paper's machine with its driver set to the rated 2 A as RMS (peak 2 sqrt 2 A).
    At the path's start (x = 0) the motors stand still; the 17HS19-2004S1's pull-out
    torque there is its holding torque T_H = 0.59 N m (24 V / 1.4 ohm = 17 A leaves the
    current bound: k_1 sqrt 2 I with k_1 = T_H / (sqrt 2 I)), not T_H / sqrt 2 as at the
    rated current as peak. Utilisation = safety factor x |T| / T_H, T the demanded
    torque there (the drive's torque for the planned effort and acceleration)."""
    from pm_pin.drive import Drive
    from pm_pin.machine.engines import PaperEngine
    from pm_pin.machine.moves import paper_rotation
    from pm_pin.planning.paper_plan import paper_machine
    from pm_pin.psus.mechanism import Mechanism

    mech = Mechanism()
    drive = Drive(current_setting="rms")
    m = paper_machine(mech, drive)
    for a in m.actuators:  # the hand calculation's motor and driver
        mo = a.drive.motor
        assert (mo.holding_torque, mo.rated_current, mo.resistance) == (0.59, 2.0, 1.4)
        assert a.drive.supply_voltage == 24.0
    eng = PaperEngine(mech)
    P, R = eng.home_pose()
    mp = plan_machine(m, paper_rotation(P, R, "xyz", 10.0), limits="drive", grid=60, engine=eng)  # type: ignore[arg-type]
    ap = mp.axes
    assert mp.x[0] == 0.0
    u0 = (mp.x[1] - mp.x[0]) / (2.0 * (mp.s[1] - mp.s[0]))
    effort = ap.force_u[0] * u0 + ap.force_0[0]
    for i, a in enumerate(m.actuators):
        T = float(a.drive.motor_torque(effort[i], 0.0, ap.d1[0, i] * u0))
        assert abs(T) > 1e-3  # a load to hold: the ratio below means something
        want = drive.safety_factor * abs(T) / 0.59
        assert mp.utilisation["torque"][0, i] == pytest.approx(want, rel=1e-9)


def _z_line() -> tuple[Machine, object]:
    """The delta's pure Z line: every carriage moves alike and its rods keep their angle,
    so the carriages' static force is the same all along it."""
    m = machine("kossel_delta")
    p0, R0 = m.task_to_pose(m.home_task)
    return m, path_from_word("line", m.task, p0, R0, delta=[0.0, 0.0, 0.05])


def test_the_step_rate_utilisation_is_speed_times_steps_per_metre_by_hand() -> None:
    """Default stepgen: 1e9 / (25 us + 25 us) = 20000 steps/s; a carriage's belt (2 mm x
    20 teeth = 40 mm a turn) under a 200-step motor at 16 microsteps: 80000 steps/m. The
    Z line binds on that rate: carriages at 0.25 m/s x (1 - guard), utilisation 0.998."""
    m, path = _z_line()
    pl = plan_machine(m, path, grid=60, limits="drive")  # type: ignore[arg-type]
    assert m.actuators[0].drive.motor.full_steps == 200
    steps_per_m, rate = 200 * 16 / (2e-3 * 20), 1e9 / (2 * 25_000)
    v = np.abs(pl.axes.velocity(pl.x))
    assert np.max(v) == pytest.approx(rate / steps_per_m * (1 - 0.002), rel=1e-6)
    util = pl.utilisation["step rate"]
    assert np.max(util) == pytest.approx(0.998, rel=1e-6)
    assert np.all(util >= v * steps_per_m / rate * (1 - 1e-9))  # max of the two sides
    assert pl.binding.count("step rate") > len(pl.s) // 2


def test_the_torque_utilisation_carries_the_safety_factor() -> None:
    """Safety factor 5: torque binds (at factor 1 it peaks at 0.26 of pull-out there), at
    the guard: demand x 5 / pull-out = 0.998, as the sizing with the same factor (another
    code path) finds it: margin 1 / 0.998."""
    m, path = _z_line()
    pl = plan_machine(m, path, grid=60, limits="drive", safety_factor=5.0)  # type: ignore[arg-type]
    assert "torque" in pl.binding
    peak = float(np.max(pl.utilisation["torque"]))
    assert peak == pytest.approx(0.998, rel=1e-6)
    rep = size_machine(m, pl.trajectory(1501), safety_factor=5.0)
    assert 1.0 / rep.margin == pytest.approx(peak, rel=1e-3)


def test_a_pose_the_motor_cannot_hold_at_rest_is_refused_at_the_hand_threshold() -> None:
    """At rest the motor gives its standstill torque T_H / sqrt 2 = 0.59 / sqrt 2 N m (the
    driver's peak current is the rated one); the planner refuses the path when safety x
    the static torque (from sizing the path held still: another code path) exceeds
    (1 - guard) of that, and plans it 5 % below."""
    from pm_pin.machine.protocol import InfeasibleMotion, PoseMotion

    m, path = _z_line()
    assert m.actuators[0].drive.motor.holding_torque == 0.59
    pp = path.evaluate(np.linspace(0.0, 1.0, 5))  # type: ignore[attr-defined]
    z = np.zeros((5, 3))
    still = TaskTrajectory(np.linspace(0.0, 1.0, 5), PoseMotion(pp.position, pp.R, z, z, z, z), "")
    T_static = float(np.max(np.abs(size_machine(m, still, safety_factor=1.0).motor_torque)))
    critical = (1 - 0.002) * (0.59 / np.sqrt(2.0)) / T_static
    with pytest.raises(InfeasibleMotion) as info:
        plan_machine(m, path, grid=30, limits="drive", safety_factor=1.05 * critical)  # type: ignore[arg-type]
    assert info.value.reason == "static_torque" and "motor 1" in str(info.value)
    pl = plan_machine(m, path, grid=30, limits="drive", safety_factor=0.95 * critical)  # type: ignore[arg-type]
    assert pl.duration > 0.0
