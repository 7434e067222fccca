"""The calibration's stated rules at their exact boundaries, on noise-free simulated poses.

The measurements are the true machine's orientations (Pinocchio, no noise) at the
design's commanded joints, so every whitened residual after the fit is small
except where a known error was put. Each rule of the module docstrings is then
checked where it bites: the outlier threshold (chi-squared with 3 degrees of
freedom for a full orientation, 2 for tilts, below 0.001 / N), the robust loss's
``f_scale``, the units of the reports (mm, deg).
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from scipy.stats import chi2

from pm_pin.calibration import (
    Measurements,
    SimulatedMachine,
    calibrate,
    plan_poses,
    random_machine,
)
from pm_pin.rotations import exp_so3, rotation_xyz

BOX = ((-11.0, -9.0, -8.0), (10.0, 10.0, 29.0))
SIGMA_JOINT = 0.05e-3
SIGMA_ANGLE = math.radians(0.01)
N = 30


@pytest.fixture(scope="module")
def clean() -> tuple[np.ndarray, np.ndarray]:
    """Commanded joints [m] (N, 3) and the true machine's orientations there, noise-free."""
    plan = plan_poses(N, box_deg=BOX, candidates=800, random_trials=20)
    R = rotation_xyz(plan.angles[:, 0], plan.angles[:, 1], plan.angles[:, 2])
    sim = SimulatedMachine(random_machine(np.random.default_rng(11)))
    q = sim.commanded_joints(R)
    return q, sim.true_orientation(q, R)


def _with_errors(clean: tuple[np.ndarray, np.ndarray], errors: dict[int, np.ndarray]):  # type: ignore[no-untyped-def]
    q, R = clean
    Rm = R.copy()
    for k, rotvec in errors.items():
        Rm[k] = exp_so3(np.asarray(rotvec) * SIGMA_ANGLE) @ Rm[k]
    return Measurements.from_rotations(q, Rm, SIGMA_JOINT, SIGMA_ANGLE)


def _per_pose_chi2(res) -> np.ndarray:  # type: ignore[no-untyped-def]
    r = res.whitened
    return np.bincount(res.evaluation.pose_of_row, weights=r * r, minlength=N)


@pytest.fixture(scope="module")
def two_bad(clean: tuple[np.ndarray, np.ndarray]):  # type: ignore[no-untyped-def]
    # pose p5 off by 10.2 sigma about x, pose p12 by 9.0 sigma about y
    meas = _with_errors(clean, {4: np.array([10.2, 0, 0]), 11: np.array([0, 9.0, 0])})
    return meas, calibrate(meas)


def test_outlier_threshold_is_per_pose_with_three_degrees_of_freedom(two_bad) -> None:  # type: ignore[no-untyped-def]
    _, res = two_bad
    per = _per_pose_chi2(res)
    # where the two poses landed: p5 between the 0.001/N and 1e-6/N quantiles of chi2(3),
    # p12 below the 0.001/N one but above both the 0.001 quantile of chi2(3) and the
    # 0.001/N one of chi2(2): flagged by a threshold not divided by N, or by 2 degrees of
    # freedom, and not by the stated rule
    assert chi2.isf(1e-3 / N, 3) < per[4] < chi2.isf(1e-6 / N, 3), per[4]
    assert chi2.isf(1e-3, 3) < per[11] < chi2.isf(1e-3 / N, 3), per[11]
    assert chi2.isf(1e-3 / N, 2) < per[11], per[11]
    assert np.sort(per)[-3] < chi2.isf(1e-3, 3)  # the clean poses are far from any rule
    assert res.outliers == ("p5",)
    assert res.validation.outliers == 1


def test_huge_f_scale_is_plain_least_squares(two_bad) -> None:  # type: ignore[no-untyped-def]
    meas, robust = two_bad
    plain = calibrate(meas, loss="linear")
    wide = calibrate(meas, f_scale=1e9)  # huber's linear part never reached
    free = [plain.model.index(n) for n in plain.fitted]
    scale = plain.model.scale[free]
    assert np.abs((wide.x - plain.x)[free] / scale).max() < 1e-6
    assert np.abs((robust.x - plain.x)[free] / scale).max() > 1e-3  # f_scale 3 is robust
    assert wide.loss == ("huber", 1e9)


def test_the_table_is_in_mm_and_deg(two_bad) -> None:  # type: ignore[no-untyped-def]
    _, res = two_bad
    lines = {line.split()[0]: line.split() for line in res.table().splitlines()[1:]}
    for name in ("rod1", "rail2_lift", "zero3", "a1_x"):
        k = res.model.index(name)
        p = res.model.parameters[k]
        factor = 1e3 if p.kind == "length" else 180.0 / math.pi
        row = lines[name]
        if name in res.fitted:
            assert float(row[2]) == pytest.approx(res.std[k] * factor, abs=1e-4)
        assert float(row[1]) == pytest.approx(res.x[k] * factor, abs=1e-4)
        assert row[3 if name in res.fitted else 2] == ("mm" if p.kind == "length" else "deg")


def test_f_scale_must_be_positive(clean: tuple[np.ndarray, np.ndarray]) -> None:
    from pm_pin.errors import InvalidArgument

    meas = _with_errors(clean, {})
    for bad in (0.0, -1.0, math.inf):
        with pytest.raises(InvalidArgument, match="f_scale"):
            calibrate(meas, f_scale=bad)


def test_a_combination_known_to_worse_than_a_third_of_the_bound_is_fixed(
    clean: tuple[np.ndarray, np.ndarray],
) -> None:
    from pm_pin.calibration import ErrorModel, analyse
    from pm_pin.calibration.identifiability import BEYOND_BOUND

    model = ErrorModel()
    meas = _with_errors(clean, {})
    free = analyse(model, meas, fix_weak=False)  # no bound: every weak one is fitted
    worst = max(d.std_tolerances for d in free.weak)
    bound = 2.0 * worst  # the worst is inside the bound but beyond a third of it
    ident = analyse(model, meas, fix_weak=False, bound=bound)
    beyond = [n for n, why in zip(ident.fixed, ident.reasons, strict=True) if why == BEYOND_BOUND]
    assert beyond, ident.report()
    assert max(ident.weak_fixed[n].std_tolerances for n in beyond) == pytest.approx(worst)
    assert all(ident.weak_fixed[n].std_tolerances > bound / 3.0 for n in beyond)
    assert all(d.std_tolerances <= bound / 3.0 for d in ident.weak)


# ---------------------------------------------------------------- identifiability
def test_weak_fix_choice_by_kind_then_largest_share() -> None:
    from pm_pin.calibration.identifiability import _weak_choice

    names = ["rod1", "rod2", "zero1", "b1_side"]
    # every share >= half the largest: a rod first, and of the rods the larger share
    assert _weak_choice(np.array([0.6, -1.0, 0.9, 0.7]), names) == 1
    assert _weak_choice(np.array([-0.9, 0.6, 1.0, 0.7]), names) == 0
    # a rod below half the largest share is no candidate: then B_i, before a zero offset
    assert _weak_choice(np.array([0.4, 0.1, 1.0, 0.55]), names) == 3
    assert _weak_choice(np.array([0.4, 0.1, 1.0, 0.45]), names) == 2


def test_the_weakest_combination_is_fixed_first(clean: tuple[np.ndarray, np.ndarray]) -> None:
    from pm_pin.calibration import ErrorModel, analyse

    model = ErrorModel()
    meas = _with_errors(clean, {})
    kept = analyse(model, meas, fix_weak=False)
    fixed = analyse(model, meas)
    weak = [n for n, why in zip(fixed.fixed, fixed.reasons, strict=True) if why == "weak"]
    stds = [fixed.weak_fixed[n].std_tolerances for n in weak]
    assert len(stds) >= 3
    # the first is the weakest of all; removing a column can only make the worst
    # remaining combination better known (interlacing), so the sequence never rises
    assert stds[0] == pytest.approx(max(d.std_tolerances for d in kept.weak))
    assert all(b <= a * (1 + 1e-9) for a, b in itertools.pairwise(stds))


def test_condition_number_and_parameters_fixed_by_request(
    clean: tuple[np.ndarray, np.ndarray],
) -> None:
    from pm_pin.calibration import ErrorModel, analyse
    from pm_pin.calibration.identifiability import scaled_jacobian

    model = ErrorModel()
    meas = _with_errors(clean, {})
    ident = analyse(model, meas, fix=("rod2",))
    assert dict(zip(ident.fixed, ident.reasons, strict=True))["rod2"] == "by request"
    J = scaled_jacobian(model, np.zeros(len(model)), meas)
    free = [model.index(n) for n in ident.free]
    assert ident.condition == pytest.approx(np.linalg.cond(J[:, free]), rel=1e-9)
    assert ident.condition > 1.0


# ---------------------------------------------------------------- measurements
def test_measurement_checks_at_their_boundaries() -> None:
    from pm_pin.errors import InvalidArgument

    q = np.full((2, 3), 0.1)
    with pytest.raises(InvalidArgument, match="within"):
        Measurements.from_tilts(q, [[0.0, 0.0], [math.pi / 2, 0.0]], 1e-5, 1e-4)
    Measurements.from_tilts(q, [[0.0, 0.0], [math.pi / 2 - 1e-9, 0.0]], 1e-5, 1e-4)
    with pytest.raises(InvalidArgument, match="> 0"):
        Measurements.from_tilts(q, np.zeros((2, 2)), [1e-5, 0.0], 1e-4)
    with pytest.raises(InvalidArgument, match="> 0"):
        Measurements.from_rotations(q, np.stack([np.eye(3)] * 2), 1e-5, 0.0)


def test_residual_rows_are_three_per_orientation_two_per_tilt() -> None:
    q = np.full((5, 3), 0.1)
    rot = Measurements.from_rotations(q[:2], np.stack([np.eye(3)] * 2), 1e-5, 1e-4)
    tilt = Measurements.from_tilts(q[2:], np.zeros((3, 2)), 1e-5, 1e-4)
    assert rot.concat(tilt).residual_rows == 3 * 2 + 2 * 3


@pytest.mark.parametrize(
    ("header", "row", "where", "words"),
    [
        (
            "joint1_mm,joint2_mm,joint3_mm,tilt_x_deg,tilt_y_deg,sigma_joint_mm,sigma_angle_deg",
            "1,2,3,0,90,0.05,0.01",
            "line 2, column tilt_y_deg",
            "within (-90, 90), got 90",
        ),
        (
            "joint1_mm,joint2_mm,joint3_mm,a_deg,b_deg,c_deg,sigma_joint_mm,sigma_angle_deg,x_mm",
            "1,2,3,0,0,0,0.05,0.01,4",
            "line 1",
            "unknown column 'x_mm'",
        ),
    ],
)
def test_measurement_files_name_the_column(header: str, row: str, where: str, words: str) -> None:
    from pm_pin.calibration.measurements import MeasurementFileError, parse_measurements

    with pytest.raises(MeasurementFileError) as info:
        parse_measurements(f"{header}\n{row}\n", "m.csv")
    msg = str(info.value)
    assert msg.startswith(f"m.csv, {where}: ") and words in msg, msg


# ---------------------------------------------------------------- the error model
def test_tolerances_are_refused_at_50() -> None:
    from pm_pin.calibration import Tolerances
    from pm_pin.errors import InvalidArgument

    assert Tolerances(rod_mm=49.999).rod_mm == 49.999
    for bad in (50.0, 0.0):
        with pytest.raises(InvalidArgument, match="rod_mm"):
            Tolerances(rod_mm=bad)


def test_rounded_for_a_file_angles_are_whole_nanodegrees() -> None:
    from pm_pin.calibration import ErrorModel

    model = ErrorModel()
    x = np.random.default_rng(5).uniform(-1, 1, len(model)) * model.scale
    p = model.params(x, round_for_file=True)
    tilt_deg = np.degrees(np.array(p.rail_tilt)) * 1e9
    assert np.abs(tilt_deg - np.round(tilt_deg)).max() < 1e-3
    rod_nm = np.array(p.rod_length_offset) * 1e12  # lengths: whole 1e-9 mm
    assert np.abs(rod_nm - np.round(rod_nm)).max() < 1e-3


def test_random_machines_fill_plus_minus_one_tolerance() -> None:
    from pm_pin.calibration import ErrorModel

    model = ErrorModel()
    rng = np.random.default_rng(8)
    u = np.array([model.vector(random_machine(rng)) / model.scale for _ in range(20)])
    assert np.abs(u).max() <= 1.0 + 1e-9
    assert u.min() < -0.9 and u.max() > 0.9  # uniform over the whole +-1, both signs
    assert abs(float(np.mean(u))) < 0.1


# ---------------------------------------------------------------- pose planning
BIG_BOX = ((-30.0, -30.0, -40.0), (30.0, 30.0, 60.0))


def test_candidates_keep_the_rail_margin_at_both_ends_and_the_home_mode() -> None:
    import pm_pin
    from pm_pin.calibration import candidate_poses

    mech = pm_pin.Mechanism()
    ang = candidate_poses(
        mech, 2000, np.random.default_rng(1), BIG_BOX, max_condition=1e9, rail_margin=0.03
    )
    R = rotation_xyz(ang[:, 0], ang[:, 1], ang[:, 2])
    s = mech.ik(R)
    # (in this box, a quarter of the reachable poses put a slider within 30 mm of its
    # rail's top, and a third are in the other assembly mode)
    assert len(ang) > 500
    assert s.min() >= 0.03 and (mech.geometry.rail_length - s).min() >= 0.03
    rep = mech.singularity_report(R, s)
    assert np.all(rep.det_sign == mech.kinematics.home_det_sign)


def test_a_plan_is_the_same_every_time_and_its_factor_is_the_stated_root() -> None:
    a = plan_poses(6, candidates=200, random_trials=3)
    b = plan_poses(6, candidates=200, random_trials=3)
    c = plan_poses(6, candidates=200, random_trials=3, rng=np.random.default_rng(0))
    assert np.array_equal(a.angles, b.angles) and np.array_equal(a.angles, c.angles)
    p = len(a.parameters)
    # (det M_plan / det M_random)^(1 / 2p)
    assert a.factor == pytest.approx(math.exp(a.log_det - a.random_log_det) ** (1 / (2 * p)))


def test_plan_joints_are_the_readings_of_an_as_built_controller() -> None:
    import pm_pin

    mech = pm_pin.Mechanism(random_machine(np.random.default_rng(3)))
    z = np.array(mech.params.slider_zero_offset)
    assert np.abs(z).min() > 1e-6
    plan = plan_poses(4, mech, candidates=200, random_trials=2)
    R = rotation_xyz(plan.angles[:, 0], plan.angles[:, 1], plan.angles[:, 2])
    # the joint reading is the travel less the slider's zero offset
    assert np.allclose(plan.joints + z, mech.ik(R), rtol=0, atol=1e-12)


def test_exchange_leaves_no_single_swap_that_helps() -> None:
    from itertools import product

    from pm_pin.calibration.planning import select_d_optimal

    def logdet(J: np.ndarray, idx: list[int]) -> float:
        M = np.eye(J.shape[2]) + sum(J[k].T @ J[k] for k in idx)
        return float(np.linalg.slogdet(M)[1])

    greedy_not_best = 0
    for seed in range(12):
        # 12 candidates of unequal information for 4 parameters, 4 chosen
        size = np.random.default_rng(seed + 100).uniform(0.2, 3.0, (12, 1, 1))
        J = np.random.default_rng(seed).normal(size=(12, 1, 4)) * size
        chosen = select_d_optimal(J, 4)
        best = logdet(J, chosen)
        for slot, k in product(range(4), range(12)):
            if k not in chosen:
                swapped = [*chosen[:slot], k, *chosen[slot + 1 :]]
                assert logdet(J, swapped) <= best + 1e-9, (seed, chosen, swapped)
        greedy = select_d_optimal(J, 4, max_sweeps=0)
        greedy_not_best += logdet(J, greedy) < best - 1e-9
    assert greedy_not_best >= 1  # the exchange had work to do


def test_choose_measured_tilt_poses() -> None:
    from pm_pin.calibration import ErrorModel, analyse
    from pm_pin.calibration.identifiability import scaled_jacobian
    from pm_pin.calibration.measurements import tilts
    from pm_pin.calibration.planning import choose_measured, select_d_optimal

    plan = plan_poses(12, box_deg=BOX, candidates=400, random_trials=2)
    R = rotation_xyz(plan.angles[:, 0], plan.angles[:, 1], plan.angles[:, 2])
    meas = Measurements.from_tilts(plan.joints, tilts(R), SIGMA_JOINT, SIGMA_ANGLE)
    model = ErrorModel()
    free = [model.index(n) for n in analyse(model, meas, fix_weak=False).free]
    J = scaled_jacobian(model, np.zeros(len(model)), meas)[:, free].reshape(12, 2, len(free))
    assert choose_measured(meas, 5, model) == sorted(select_d_optimal(J, 5))


# ---------------------------------------------------------------- validation
def _rank_one_case(param: str, tolerances: float):  # type: ignore[no-untyped-def]
    """Poses measured on the model moved by ``tolerances`` of ``param`` alone: their
    residual against the design is (to second order) e = J_k delta, so its chi-squared
    under a covariance S0 + c J_k J_k^T is delta^2 a / (1 + c a), a = J_k^T S0^-1 J_k
    (Sherman-Morrison)."""
    from pm_pin.calibration import ErrorModel
    from pm_pin.calibration.jacobian import evaluate, weights

    model = ErrorModel()
    plan = plan_poses(12, box_deg=BOX, candidates=400, random_trials=2)
    R0 = rotation_xyz(plan.angles[:, 0], plan.angles[:, 1], plan.angles[:, 2])
    base = Measurements.from_rotations(plan.joints, R0, SIGMA_JOINT, SIGMA_ANGLE)
    k = model.index(param)
    x = np.zeros(len(model))
    x[k] = tolerances * model.scale[k]
    meas = Measurements.from_rotations(
        plan.joints, evaluate(model, x, base).R, SIGMA_JOINT, SIGMA_ANGLE
    )
    ev = evaluate(model, np.zeros(len(model)), meas)
    Wj = weights(ev, meas).apply(ev.de_dx[:, k])
    return model, meas, k, x[k], float(Wj @ Wj)


def test_a_weak_parameter_left_at_the_design_counts_one_tolerance() -> None:
    from pm_pin.calibration.validation import validate_fit

    model, meas, k, delta, a = _rank_one_case("rod1", 2.0)
    n = len(model)
    none = np.zeros(len(meas), dtype=bool)
    val = validate_fit(model, np.zeros(n), np.zeros((n, n)), meas, none, 0, [k], meas.subset(none))
    c = model.scale[k] ** 2  # one tolerance, as a variance
    assert val.fit.chi2 == pytest.approx(delta**2 * a / (1.0 + c * a), rel=1e-2)
    assert 3.0 < val.fit.chi2 < 5.0  # about (2 tolerances / 1 tolerance)^2


def test_the_hold_out_prediction_carries_the_fitted_covariance() -> None:
    from pm_pin.calibration.validation import validate_fit

    model, meas, k, delta, a = _rank_one_case("a2_y", 1.0)
    n = len(model)
    cov = np.zeros((n, n))
    c = (0.5 * model.scale[k]) ** 2  # the fit knew a2_y to half a tolerance
    cov[k, k] = c
    fit_set = meas.subset(np.arange(4))
    val = validate_fit(model, np.zeros(n), cov, fit_set, np.zeros(4, dtype=bool), 0, [], meas)
    assert val.holdout is not None
    assert val.holdout.dof == meas.residual_rows
    assert val.holdout.chi2 == pytest.approx(delta**2 * a / (1.0 + c * a), rel=1e-2)
    assert val.holdout.chi2 < 0.2 * delta**2 * a  # the covariance matters here


def test_orientation_errors_and_improvement_in_degrees() -> None:
    from pm_pin.calibration.validation import ChiSquared, OrientationErrors, Validation

    before = OrientationErrors.of(np.radians([0.3, 0.4]))  # rms sqrt((0.09 + 0.16) / 2)
    after = OrientationErrors.of(np.radians([0.03, 0.04]))
    assert before.rms_deg == pytest.approx(math.sqrt(0.125))
    assert before.max_deg == pytest.approx(0.4)
    fit = ChiSquared.of(10.0, 12)
    val = Validation(fit, 0, fit, before, after, True, "")
    assert val.improvement == pytest.approx(10.0)  # ten times better after
    assert "0.3536 -> 0.0354 deg" in val.report() and "(10.0x better)" in val.report()
