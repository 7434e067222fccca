"""Trajectory helpers: the paper's motions, angular rates against finite differences."""

from __future__ import annotations

import numpy as np
import pytest

from pm_pin.errors import RateEstimateWarning
from pm_pin.rotations import euler_xyz, log_so3, rotation_xyz
from pm_pin.trajectory import (
    PAPER_MOTIONS,
    RATE_COLUMNS,
    check_rates,
    from_euler_xyz,
    from_rotations,
    from_spec,
    load_csv,
    paper_motion,
    ramp,
)


@pytest.mark.parametrize("name", PAPER_MOTIONS)
def test_paper_motion_ends_at_ten_degrees(name: str) -> None:
    traj = paper_motion(name)
    assert traj.t[0] == 0.0 and traj.t[-1] == 1.0 and len(traj) == 101
    expected = np.radians([10.0 if axis in name else 0.0 for axis in "xyz"])
    assert np.allclose(euler_xyz(traj.R[-1]), expected, atol=1e-14)
    assert np.allclose(traj.R[0], np.eye(3))
    assert np.allclose(traj.euler_xyz[50], expected / 2)


def test_combined_motion_is_eq_1() -> None:
    traj = paper_motion("xyz", samples=11)
    a = np.radians(np.linspace(0, 10, 11))
    assert np.allclose(traj.R, rotation_xyz(a, a, a))


def _fd_omega(t: np.ndarray, R: np.ndarray) -> np.ndarray:
    """World angular velocity by central differences: log(R(t+h) R(t-h)^T) / 2h."""
    return np.array(
        [log_so3(R[k + 1] @ R[k - 1].T) / (t[k + 1] - t[k - 1]) for k in range(1, len(t) - 1)]
    )


@pytest.mark.parametrize("profile", ["linear", "smooth"])
def test_omega_and_its_rate_match_finite_differences(profile: str) -> None:
    t = np.linspace(0.0, 1.0, 8001)
    rng = np.random.default_rng(1)
    amp = rng.uniform(-0.5, 0.5, 3)
    cols = [ramp(t, a, 1.0, profile) for a in amp]
    q, qd, qdd = (np.stack([c[i] for c in cols], axis=1) for i in range(3))
    traj = from_euler_xyz(t, q, qd, qdd)
    w_fd = _fd_omega(t, traj.R)
    assert np.allclose(traj.omega[1:-1], w_fd, atol=1e-6)
    if profile == "smooth":
        wd_fd = np.gradient(traj.omega, t, axis=0)
        assert np.allclose(traj.omega_dot[2:-2], wd_fd[2:-2], atol=1e-5)
        assert np.allclose(traj.omega[[0, -1]], 0.0)


def test_smooth_ramp_derivatives() -> None:
    t = np.linspace(0, 2, 4001)
    v, vd, vdd = ramp(t, 3.0, 2.0, "smooth")
    assert v[-1] == pytest.approx(3.0) and v[0] == 0.0
    assert np.allclose(np.gradient(v, t)[1:-1], vd[1:-1], atol=1e-5)
    assert np.allclose(np.gradient(vd, t)[1:-1], vdd[1:-1], atol=1e-4)


def test_from_rotations_recovers_omega() -> None:
    traj = paper_motion("xyz", samples=401, profile="smooth")
    back = from_rotations(traj.t, traj.R)
    assert np.allclose(back.omega, traj.omega, atol=1e-4)


def test_load_csv(tmp_path) -> None:
    path = tmp_path / "motion.csv"
    t = np.linspace(0, 1, 51)
    rows = "\n".join(f"{x},{5 * x},{-3 * x},{x}" for x in t)
    path.write_text("t_s,alpha_deg,beta_deg,gamma_deg\n" + rows + "\n")
    traj = load_csv(path)
    assert np.allclose(np.degrees(traj.euler_xyz[-1]), [5, -3, 1])
    bad = tmp_path / "bad.csv"
    bad.write_text("time,a,b,c\n0,0,0,0\n")
    with pytest.raises(ValueError, match="t_s, alpha_deg"):
        load_csv(bad)
    with pytest.raises(ValueError, match="not found"):
        load_csv(tmp_path / "none.csv")


def test_bad_arguments() -> None:
    with pytest.raises(ValueError, match="unknown motion"):
        paper_motion("w")
    with pytest.raises(ValueError, match="duration"):
        ramp([0.0], 1.0, 0.0)
    with pytest.raises(ValueError, match="profile"):
        ramp([0.0], 1.0, 1.0, "cubic")  # type: ignore[arg-type]


def test_linear_ramp_rate_is_amplitude_over_duration() -> None:
    t = np.array([-0.5, 0.0, 1.0, 2.0, 2.5])
    v, vd, vdd = ramp(t, 3.0, 2.0, "linear")
    assert v.tolist() == [0.0, 0.0, 1.5, 3.0, 3.0]
    assert vd.tolist() == [0.0, 1.5, 1.5, 1.5, 0.0]
    assert vdd.tolist() == [0.0] * 5
    v, vd, vdd = ramp(np.array([-0.5, 2.5]), 3.0, 2.0, "smooth")
    assert v.tolist() == [0.0, 3.0] and vd.tolist() == [0.0, 0.0] and vdd.tolist() == [0.0, 0.0]


def test_from_rotations_weights_uneven_steps() -> None:
    # a constant-acceleration turn about a fixed axis, sampled unevenly: the weighted
    # central difference is exact to second order, omega(t) = a t about x
    rng = np.random.default_rng(3)
    t = np.cumsum(rng.uniform(0.5e-3, 2e-3, 400))
    a = 2.0
    R = rotation_xyz(0.5 * a * t**2, 0.0, 0.0)
    traj = from_rotations(t, R)
    assert np.allclose(traj.omega[1:-1, 0], a * t[1:-1], rtol=0, atol=1e-9)


def test_trajectory_words_keep_their_profile() -> None:
    smooth = from_spec("paper-x", 10.0, 1.0, 51, "smooth")
    assert np.allclose(smooth.omega, paper_motion("x", 10.0, 1.0, 51, "smooth").omega)
    assert smooth.omega[0, 0] == 0.0 and np.max(np.abs(smooth.omega_dot)) > 0.0


def test_repeated_sample_times_are_refused() -> None:
    t = np.array([0.0, 0.1, 0.1, 0.2])
    z = np.zeros((4, 3))
    with pytest.raises(ValueError, match="increase strictly"):
        from_euler_xyz(t, z, z, z)


def _write(path, traj, rates: bool) -> None:  # type: ignore[no-untyped-def]
    cols = ["t_s", "alpha_deg", "beta_deg", "gamma_deg"]
    data = [traj.t[:, None], np.degrees(traj.euler_xyz)]
    if rates:
        cols += list(RATE_COLUMNS)
        data += [traj.omega, traj.omega_dot]
    np.savetxt(path, np.hstack(data), delimiter=",", header=",".join(cols), comments="")


def test_load_csv_takes_the_files_own_rates(tmp_path) -> None:
    traj = paper_motion("xyz", samples=21, profile="smooth")
    path = tmp_path / "rates.csv"
    _write(path, traj, rates=True)
    back = load_csv(path)
    np.testing.assert_allclose(back.omega_dot, traj.omega_dot, rtol=1e-15, atol=1e-15)
    assert back.rate_error == 0.0
    # some rate columns but not all: refused, naming the missing ones
    text = path.read_text().replace("omega_dot_z_rad_s2", "spare")
    path.write_text(text)
    with pytest.raises(ValueError, match="not omega_dot_z_rad_s2"):
        load_csv(path)


def test_estimated_rates_carry_their_error(tmp_path) -> None:
    """Angles only: the estimate tracks the true error (smooth) and flags a jump (linear)."""
    for samples in (51, 401):
        traj = paper_motion("xyz", samples=samples, profile="smooth")
        path = tmp_path / f"smooth{samples}.csv"
        _write(path, traj, rates=False)
        back = load_csv(path)
        true = np.max(np.abs(back.omega_dot - traj.omega_dot)) / np.max(np.abs(traj.omega_dot))
        assert 0.5 * true < back.rate_error < 2.0 * true
    linear = paper_motion("xyz", samples=401, profile="linear")
    _write(tmp_path / "linear.csv", linear, rates=False)
    assert load_csv(tmp_path / "linear.csv").rate_error > 0.2  # the ramp's ends: a step


def test_check_rates_refuses_and_warns() -> None:
    traj = paper_motion("xyz", samples=101, profile="smooth")
    estimated = from_rotations(traj.t, traj.R, "sampled")  # ~5 %
    check_rates(traj)  # exact rates: silent
    with pytest.warns(RateEstimateWarning, match="sampled"):
        check_rates(estimated)
    with pytest.raises(ValueError, match="omega_dot_x_rad_s2"):
        check_rates(estimated, max_error=0.01)
    few = from_rotations(traj.t[:4], traj.R[:4])
    assert few.rate_error == np.inf
    with pytest.raises(ValueError, match="fewer than 5 samples"):
        check_rates(few)


def test_a_missing_trajectory_file_is_named_not_found(tmp_path) -> None:
    with pytest.raises(ValueError, match="not found") as info:
        from_spec(str(tmp_path / "missing.csv"))
    assert "missing.csv" in str(info.value) and "unknown" not in str(info.value)
    with pytest.raises(ValueError, match="unknown trajectory"):
        from_spec("paper-w")


@pytest.mark.parametrize("n", [11, 21, 41, 101])
def test_a_constant_rate_rotation_has_no_rate_error_from_its_round_off(n: int) -> None:
    """0.5 rad/s about X, sampled: the rates are exact (omega = (0.5, 0, 0), omega_dot = 0)
    but for round-off, so the estimated error is ~0, not the round-off divided by itself
    (it came out 0.88-1.5 with an exact zero test, and sizing refused the file)."""
    t = np.linspace(0.0, 0.4, n)
    traj = from_rotations(t, rotation_xyz(0.5 * t, 0.0 * t, 0.0 * t))
    np.testing.assert_allclose(traj.omega, np.tile([0.5, 0.0, 0.0], (n, 1)), atol=1e-9)
    np.testing.assert_allclose(traj.omega_dot, 0.0, atol=1e-6)
    assert traj.rate_error < 1e-3
    # an acceleration well above the floor is still measured: 0.5 t^2 about X (exact
    # omega_dot 1 rad/s^2) keeps its end-sample estimate, 3a/4 against a: 25 %
    traj2 = from_rotations(t, rotation_xyz(0.5 * t**2, 0.0 * t, 0.0 * t))
    assert traj2.rate_error == pytest.approx(0.25, rel=1e-3)
    # and so does a slow one, 1e-6 rad/s^2 from 0.3 rad: far above the round-off floor
    # (1e4 eps / dt^2 ~ 1e-8 rad/s^2 at dt = 4 ms), so not hidden under it
    traj3 = from_rotations(t, rotation_xyz(0.3 + 0.5e-6 * t**2, 0.0 * t, 0.0 * t))
    assert traj3.rate_error == pytest.approx(0.25, rel=1e-3)
