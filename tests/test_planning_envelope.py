"""The band parabolas lie under the true pull-out curve, sampled densely, and hug it at the top."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pm_pin.drive import MOTORS, Drive
from pm_pin.errors import InvalidArgument
from pm_pin.planning.envelope import torque_bands

TOP = 2 * math.pi * Drive().stepgen.max_step_rate / (200 * 8)  # 12.5 rev/s [rad/s]


CASES = [(name, 24.0) for name in MOTORS] + [
    ("nema17-17hs19-2004s1", 12.0),
    ("nema23-23cs22c-400z", 48.0),
]


@pytest.mark.parametrize(("name", "voltage"), CASES)
def test_every_band_parabola_is_under_the_true_curve(name: str, voltage: float) -> None:
    motor = MOTORS[name]
    drive = Drive(motor=motor, supply_voltage=voltage)
    try:
        bands = torque_bands(drive)
    except ValueError as exc:  # a motor that gives nothing at top speed at this voltage
        assert "no torque" in str(exc)
        return
    w = np.linspace(0.0, TOP, 6_001)  # 7.5x finer than the bands, and not on their grid
    true = drive.pullout_torque(w)
    for t in range(len(bands)):
        inside = w <= bands.speed[t]
        parabola = bands.t0[t] - bands.k[t] * w[inside] ** 2
        assert np.all(parabola <= true[inside] + 1e-15), f"band {t} rises above the curve"
    # the tightest parabola at each speed (its band's, anchored just above it) stays within
    # 1 % of the holding torque of the curve, where the curve falls fastest
    inner = bands.inner(w)
    assert np.all(inner <= true + 1e-15)
    assert np.all(inner >= true - 0.01 * motor.holding_torque)


def test_the_band_of_a_speed_holds_it() -> None:
    drive = Drive()
    bands = torque_bands(drive)
    assert bands.speed_max == TOP
    speeds = np.array([0.0, 1e-15, 1e-3, 10.0, 33.3, TOP * 0.999, TOP])  # 1e-15: paper-y
    idx = bands.band(speeds)
    assert np.all(bands.speed[idx] >= speeds)
    assert np.all(idx == 0) or np.all(bands.speed[np.maximum(idx - 1, 0)][1:] < speeds[1:])
    # the standstill torque at rest, and zero slope on the flat part of the curve
    assert bands.t0[0] == pytest.approx(float(drive.pullout_torque(0.0)))
    assert bands.k[1] == 0.0


def test_a_motor_without_torque_at_top_speed_is_refused() -> None:
    with pytest.raises(ValueError, match="no torque"):
        torque_bands(Drive(motor=MOTORS["nema17-42byg228"], supply_voltage=3.0))
    with pytest.raises(InvalidArgument, match="speed_max"):
        torque_bands(Drive(), -1.0)


def test_band_zero_holds_rest_only() -> None:
    # bands [0, w_t] with w_t = t * step: a speed is in the first band whose top it does not
    # exceed (a top met within rounding counts as met); band 0 holds w = 0 and nothing else
    bands = torque_bands(Drive())
    step = bands.speed_max / (len(bands) - 1)
    w = np.array([0.0, 1e-300, 1e-20, 1e-12 * step, step * (1 - 1e-12), step, 1.5 * step, -1e-20])
    assert bands.band(w).tolist() == [0, 1, 1, 1, 1, 1, 2, 1]
    assert bands.band(np.array([2.0 * bands.speed_max])).tolist() == [len(bands) - 1]
