"""RailFrictionTorque: the torque rows with the rails' friction, against the drive's own model.

The oracle is :meth:`~pm_pin.drive.transmission.AxisDrive.motor_torque` of the load
plus the friction force written out here (c v + F_c sign v): where the viscous
bound touches (x = x0) the tightest row equals (T + K w^2 - G) / G, G = T0 (1 - guard)
/ safety factor, with the holding-torque parabola (band 0) of an outer state.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from pm_pin.machine.model import Machine
from pm_pin.planning.limits import AxisPath, LimitContext, RailFrictionTorque, Relinearisation

MACHINE = Path(__file__).resolve().parents[1] / "machines/psus_paper/psus_paper.toml"
N = 5
SF = 2.0
GUARD = 0.01


@pytest.fixture(scope="module")
def drive():
    return Machine.load(MACHINE).actuators[0].drive


def _path(drive, d1: float, force: float) -> AxisPath:
    z = np.zeros((N, 1))
    return AxisPath(np.linspace(0.0, 1.0, N), z, z + d1, z, z, z, z + force, (drive,))


def _worst(lim, ap, x: float, x_speed: float = 1e3, x_tangent=None) -> float:
    """The tightest active row value at the middle grid point, at u = 0 and s'^2 = x."""
    st = Relinearisation(outer=True, x_tangent=None if x_tangent is None else np.full(N, x_tangent))
    ctx = LimitContext(ap, GUARD, np.full((N, 1), x_speed), st)
    blocks, _ = lim.rows(ctx)
    k = N // 2
    vals = [b.b[k] * x + b.c[k] for b in blocks if b.active[k]]
    return max(vals)


def _oracle(lim, drive, d1: float, force: float, x: float, viscous: float, coulomb: float):
    v = d1 * math.sqrt(x)
    load = force + viscous * v + coulomb * np.sign(v)
    T = float(drive.motor_torque(np.array([load]), np.array([v]), np.array([0.0]))[0])
    b = lim.bands[0]
    w = 2.0 * math.pi * abs(v) / drive.transmission.lead
    G = b.t0[0] * (1 - GUARD) / SF
    return (abs(T) + b.k[0] * (1 - GUARD) / SF * w**2 - G) / G


@pytest.mark.parametrize(
    ("d1", "force", "viscous", "coulomb"),
    [(0.02, 10.0, 40.0, 5.0), (0.02, -3.0, 0.0, 7.0), (-0.015, 6.0, 0.0, 2.5)],
)
def test_the_tightest_row_is_the_drives_torque_with_friction(drive, d1, force, viscous, coulomb):
    """Driving with both frictions (exact at the tangent), driving through the Coulomb
    friction against a helping load, and braking (back-driven screw, Coulomb only)."""
    lim = RailFrictionTorque((drive,), SF, 50_000.0, viscous, coulomb)
    x0 = 9.0
    got = _worst(lim, _path(drive, d1, force), x0, x_tangent=x0)
    assert got == pytest.approx(_oracle(lim, drive, d1, force, x0, viscous, coulomb), rel=1e-12)
    # and the frictionless truth is lower: the friction is in the rows
    if coulomb > 0:
        assert got > _oracle(lim, drive, d1, force, x0, 0.0, 0.0) + 1e-6


def test_the_viscous_bound_is_above_the_truth_off_its_tangent(drive) -> None:
    lim = RailFrictionTorque((drive,), SF, 50_000.0, viscous=60.0, coulomb=0.0)
    ap = _path(drive, 0.02, 4.0)
    for x in (1.0, 4.0, 16.0):
        got = _worst(lim, ap, x, x_tangent=4.0)
        want = _oracle(lim, drive, 0.02, 4.0, x, 60.0, 0.0)
        assert got > want if x != 4.0 else got == pytest.approx(want, rel=1e-12)


def test_without_a_tangent_the_bound_touches_at_the_speed_cap(drive) -> None:
    lim = RailFrictionTorque((drive,), SF, 50_000.0, viscous=60.0)
    ap = _path(drive, 0.02, 4.0)
    got = _worst(lim, ap, 2.5, x_speed=2.5)
    assert got == pytest.approx(_oracle(lim, drive, 0.02, 4.0, 2.5, 60.0, 0.0), rel=1e-12)


def test_load_force_adds_both_frictions_against_the_motion() -> None:
    lim = RailFrictionTorque.__new__(RailFrictionTorque)
    lim.viscous, lim.coulomb = 3.0, 2.0
    f = lim.load_force(np.array([[1.0, 1.0, 1.0]]), np.array([[0.5, -0.5, 0.0]]))
    assert f.tolist() == [[1.0 + 1.5 + 2.0, 1.0 - 1.5 - 2.0, 1.0]]


def test_a_tangent_at_rest_is_raised_to_a_millionth_of_the_cap(drive) -> None:
    """x0 = max(x_tangent, 1e-6 x_cap): a previous solution that stops there still gives
    a finite bound, touching at 1e-6 of the cap (1e-3 here)."""
    lim = RailFrictionTorque((drive,), SF, 50_000.0, viscous=60.0)
    ap = _path(drive, 0.02, 4.0)
    got = _worst(lim, ap, 1e-3, x_speed=1e3, x_tangent=0.0)
    assert got == pytest.approx(_oracle(lim, drive, 0.02, 4.0, 1e-3, 60.0, 0.0), rel=1e-12)
