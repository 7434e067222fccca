"""The rows the planner hands the solver: what they claim about the drive, checked independently.

The independent side: slider forces from ``Mechanism.inverse_dynamics`` at the
motion (omega, omega_dot) itself, slider rates from the Jacobian, torque from
``Drive.motor_torque`` (the model ``size`` uses) and ``Drive.pullout_torque`` itself.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from pm_pin.drive import SCREWS, Drive, StepGenerator
from pm_pin.planning.constraints import build_rows, path_dynamics, plan_limits
from pm_pin.planning.path import paper_path, waypoint_path
from pm_pin.planning.topp import _solve_rows


def _truth(mech, drive, ps, u, x):  # type: ignore[no-untyped-def]
    """Torque demand / available, step rate / limit, slider speed [m/s] and accel [m/s^2]."""
    sd = np.sqrt(x)
    omega = ps.w * sd[:, None]
    omega_dot = ps.w * u[:, None] + ps.w_s * x[:, None]
    dyn = mech.dynamics()
    st = dyn.motion_state(ps.R, omega, omega_dot)
    force = mech.inverse_dynamics(ps.R, omega, omega_dot) + drive.rail_friction_force(st.sdot)
    bare = replace(drive, rail_viscous=0.0, rail_coulomb=0.0)  # friction is in the force now
    torque = bare.motor_torque(force, st.sdot, st.sddot)
    avail = drive.pullout_torque(drive.motor_speed(st.sdot))
    torque_use = drive.safety_factor * np.abs(torque) / avail
    step_use = np.abs(st.sdot) * drive.steps_per_m / drive.stepgen.max_step_rate
    return torque_use, step_use, st.sdot, st.sddot


def test_forces_are_affine_in_u_and_x(mech) -> None:  # type: ignore[no-untyped-def]
    ps = waypoint_path(xyz_deg=[[0, 0, 0], [6, -3, 2], [2, 5, 9]]).evaluate(np.linspace(0, 1, 25))
    pd = path_dynamics(mech, ps)
    rng = np.random.default_rng(3)
    u = rng.uniform(-50, 50, len(ps))
    x = rng.uniform(0, 20, len(ps))
    omega = ps.w * np.sqrt(x)[:, None]
    omega_dot = ps.w * u[:, None] + ps.w_s * x[:, None]
    direct = mech.inverse_dynamics(ps.R, omega, omega_dot)
    assert np.abs(pd.force(u, x) - direct).max() <= 1e-9 * max(1.0, np.abs(direct).max())
    # and the slider motion: ds/dt = J omega
    J = mech.jacobian(ps.R)
    assert np.allclose(pd.velocity(x), np.einsum("nij,nj->ni", J, omega), atol=1e-12)


DRIVES = {
    "default": Drive(),
    "ball screw, friction": Drive(
        screw=SCREWS["sfu1204"], rail_coulomb=3.0, rail_viscous=20.0, supply_voltage=36.0
    ),
    "fine lead, stepgen accel": Drive(
        screw=SCREWS["tr8x2"], stepgen=StepGenerator(maxaccel=3.0), safety_factor=2.0
    ),
}


@pytest.mark.parametrize("name", list(DRIVES))
def test_rows_never_admit_a_motion_the_drive_cannot_make(mech, name: str) -> None:  # type: ignore[no-untyped-def]
    drive = DRIVES[name]
    lim = plan_limits(drive, "drive")
    ps = paper_path("xyz").evaluate(np.linspace(0, 1, 41))
    pd = path_dynamics(mech, ps)
    rows = build_rows(pd, lim)
    rng = np.random.default_rng(7)
    admitted = 0
    for _ in range(40):
        x = rng.uniform(0, 1, len(ps)) * rows.x_cap
        u = rng.uniform(-1, 1, len(ps)) * 400.0 * rng.uniform(0, 1)
        ok = np.all((rows.values(u, x) <= 0.0) | ~rows.active, axis=1) & (x <= rows.x_cap)
        torque_use, step_use, _, acc = _truth(mech, drive, ps, u, x)
        assert np.all(torque_use[ok] <= 1.0), f"{name}: a row admitted {torque_use[ok].max():.4f}"
        assert np.all(step_use[ok] <= 1.0)
        if drive.stepgen.maxaccel > 0:
            assert np.all(np.abs(acc[ok]) <= drive.stepgen.maxaccel * (1 + 1e-12))
        admitted += int(ok.sum())
    assert admitted > 200, "the sample must exercise admitted motions"


def test_driving_rows_are_tight(mech) -> None:  # type: ignore[no-untyped-def]
    """On the boundary of a driving torque row the true demand is at the limit (less the guard)."""
    drive = Drive()
    lim = plan_limits(drive, "drive")
    ps = paper_path("xyz").evaluate(np.linspace(0.05, 0.95, 31))
    pd = path_dynamics(mech, ps)
    x = 0.5 * build_rows(pd, lim).x_cap
    speed = 2 * np.pi * np.abs(pd.d1) / drive.screw.lead * np.sqrt(x)[:, None]
    rows = build_rows(pd, lim, speed_hi=speed)
    # the most restrictive u > 0 at this x: accelerate until a row is met
    a, b, c = rows.a, rows.b, rows.c
    with np.errstate(divide="ignore", invalid="ignore"):
        u_row = np.where(rows.active & (a > 0), -(b * x[:, None] + c) / a, np.inf)
    u = np.min(u_row, axis=1)
    torque_use, _, _, _ = _truth(mech, drive, ps, u, x)
    top = np.max(torque_use, axis=1)
    assert np.all(top <= 1.0)
    assert np.all(top >= (1 - lim.guard) * 0.995), top.min()


def test_joint_limits_rows_and_caps(mech) -> None:  # type: ignore[no-untyped-def]
    lim = plan_limits(Drive(), "all")
    ps = paper_path("xyz").evaluate(np.linspace(0, 1, 21))
    pd = path_dynamics(mech, ps)
    rows = build_rows(pd, lim)
    x = rows.x_cap
    v = np.abs(pd.velocity(x)).max(axis=1)
    # at the cap some slider moves at the joint speed limit (80 mm/s) less the guard
    assert np.allclose(v, 0.080 * (1 - lim.guard), rtol=1e-9)
    kinds = set(rows.kind)
    assert {"torque", "joint acceleration"} <= kinds
    u = np.full(len(ps), 1e4)
    assert np.all(np.any(rows.values(u, 0 * x) > 0, axis=1)), "a huge s'' must break a row"


def test_rows_at_rest_use_the_screws_rest_branch(mech) -> None:  # type: ignore[no-untyped-def]
    """At s' = 0 the drive's model drives the load whatever the force (no back-driving)."""
    drive = DRIVES["ball screw, friction"]
    lim = plan_limits(drive, "drive")
    ps = paper_path("xyz").evaluate(np.linspace(0, 1, 41))
    pd = path_dynamics(mech, ps)
    rest = np.ones(len(ps), dtype=bool)
    rows = build_rows(pd, lim, speed_hi=np.zeros((len(ps), 3)), at_rest=rest)
    x = np.zeros(len(ps))
    admitted = 0
    for u in np.linspace(-3000.0, 3000.0, 61):
        uu = np.full(len(ps), u)
        ok = np.all((rows.values(uu, x) <= 0.0) | ~rows.active, axis=1)
        torque_use, _, _, _ = _truth(mech, drive, ps, uu, x)
        assert np.all(torque_use[ok] <= 1.0), f"u = {u}: admitted {torque_use[ok].max():.4f}"
        admitted += int(ok.sum())
    assert admitted > 100
    # the default rows put the rest branch at the two ends of the path
    ends = build_rows(pd, lim)
    for u in (-3000.0, -300.0, 300.0, 3000.0):
        uu = np.full(len(ps), u)
        ok = np.all((ends.values(uu, x) <= 0.0) | ~ends.active, axis=1)
        torque_use, _, _, _ = _truth(mech, drive, ps, uu, x)
        assert np.all(torque_use[[0, -1]][ok[[0, -1]]] <= 1.0)


def test_a_timing_that_stops_inside_the_path_meets_the_rest_model_there(mech) -> None:  # type: ignore[no-untyped-def]
    """Band speeds of 0 at an inner grid point (as a pass takes them from a previous
    solution that stopped there) cap s'^2 at 0: the timing stops there, and it is solved
    again with that point's rest rows. At s' = 0 the drive's model takes the driving
    branch whatever the force, so braking into the stop and starting out of it must fit
    the torque of that branch: checked with the inverse dynamics and the drive's own
    torque model on the solution's own s'' on both sides of the stop."""
    drive = Drive()
    lim = plan_limits(drive, "drive")
    s = np.linspace(0.0, 1.0, 201)
    ps = paper_path("x").evaluate(s)
    pd = path_dynamics(mech, ps)
    cw = 2.0 * np.pi * np.abs(pd.d1) / drive.screw.lead
    speed = cw * np.sqrt(build_rows(pd, lim).x_cap)[:, None]
    k = 100
    speed[k] = 0.0
    x, _, _ = _solve_rows(pd, lim, s, speed_hi=speed)
    assert x is not None
    assert x[k] == 0.0 and np.all(x[1:k] > 0.0) and np.all(x[k + 1 : -1] > 0.0)
    u = np.diff(x) / (2.0 * np.diff(s))
    worst = 0.0
    for uu in (np.concatenate([u, u[-1:]]), np.concatenate([u[:1], u])):  # after, before
        torque_use, _, sdot, _ = _truth(mech, drive, ps, uu, np.maximum(x, 0.0))
        assert np.all(sdot[k] == 0.0)
        worst = max(worst, float(torque_use[k].max()))
    assert 0.99 < worst <= 1.0  # the torque binds at the stop, within the rest model
