"""Kinematic calibration: the error model, the Jacobian, identifiability, the fit, validation
and pose planning, on simulated machines measured through Pinocchio.

The simulated measurements come from the Pinocchio model of the as-built URDF
(:mod:`pm_pin.calibration.simulate`), the fit uses the closed form: a wrong
formula on either side shows up as a failed recovery or a failed chi-squared.
The full 200-trial study is ``python benchmarks/calibration.py``; here a few
trials, seeded.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import pm_pin
from pm_pin.calibration import (
    ErrorModel,
    Measurements,
    SimulatedMachine,
    analyse,
    calibrate,
    candidate_poses,
    orientation_errors,
    plan_poses,
    random_machine,
    read_measurements,
    tilts,
    write_measurements,
)
from pm_pin.calibration.jacobian import evaluate, weights
from pm_pin.calibration.measurements import MeasurementFileError, parse_measurements
from pm_pin.errors import ConvergenceError, InvalidArgument
from pm_pin.rotations import angle_between, rotation_xyz

BOX = ((-11.0, -9.0, -8.0), (10.0, 10.0, 29.0))  # the LinuxCNC axis box of the design
SIGMA_JOINT = 0.05e-3
SIGMA_ANGLE = math.radians(0.01)


@pytest.fixture(scope="module")
def plan() -> pm_pin.calibration.PosePlan:
    return plan_poses(30, box_deg=BOX, candidates=800, random_trials=20)


def _R(angles: np.ndarray) -> np.ndarray:
    return rotation_xyz(angles[:, 0], angles[:, 1], angles[:, 2])


def _clean_holdout(sim: SimulatedMachine, rng: np.random.Generator, n: int = 60) -> Measurements:
    """Noise-free hold-out poses: the true machine's orientation for commanded joints."""
    ang = candidate_poses(pm_pin.Mechanism(), n, rng, box_deg=BOX)
    R = _R(ang)
    q = sim.commanded_joints(R)
    return Measurements.from_rotations(q, sim.true_orientation(q, R), SIGMA_JOINT, SIGMA_ANGLE)


# ------------------------------------------------------------------ the model
def test_parameter_vector_maps_to_parameters_and_back(rng: np.random.Generator) -> None:
    model = ErrorModel()
    assert len(model) == 33 and len(set(model.names)) == 33
    x = rng.uniform(-1, 1, len(model)) * model.scale
    p = model.params(x)
    assert p.as_built
    assert np.allclose(model.vector(p), x, rtol=0, atol=1e-15)
    assert np.array_equal(model.zero_offsets(x), np.array(p.slider_zero_offset))
    # rounded for a file: below a nanometre and a nano-degree, and exact through TOML
    q = model.params(x, round_for_file=True)
    assert np.abs(model.vector(q) - x).max() < 1e-11


def test_canonical_form_is_the_same_machine(rng: np.random.Generator) -> None:
    model = ErrorModel()
    x = rng.uniform(-1, 1, len(model)) * model.scale
    xc = model.canonical(x)
    assert np.all(xc[model.center_slice] == 0.0)
    assert all(abs(xc[model.index(f"b{i}_along")]) < 1e-18 for i in (1, 2, 3))
    a, b = pm_pin.Mechanism(model.params(x)), pm_pin.Mechanism(model.params(xc))
    R = _R(candidate_poses(pm_pin.Mechanism(), 50, rng, box_deg=BOX))
    q = a.ik(R) - np.array(a.params.slider_zero_offset)  # joints of machine a
    Rb = b.fk(q + np.array(b.params.slider_zero_offset), guess=R)  # machine b, same joints
    assert np.max(angle_between(Rb, R)) < 1e-12
    assert np.abs(xc - x).max() > 1e-4  # it did move something


def test_identification_jacobian_is_the_derivative(rng: np.random.Generator) -> None:
    model = ErrorModel()
    mech = pm_pin.Mechanism()
    x = rng.uniform(-1, 1, len(model)) * model.scale
    R = _R(candidate_poses(mech, 12, rng, box_deg=BOX))
    Rm = R @ pm_pin.rotations.exp_so3(rng.normal(0, 0.005, (len(R), 3)))  # residuals not 0
    q = mech.ik(R)
    k = len(R) // 2
    meas = Measurements.from_rotations(q[:k], Rm[:k], SIGMA_JOINT, SIGMA_ANGLE).concat(
        Measurements.from_tilts(q[k:], tilts(Rm[k:]), SIGMA_JOINT, SIGMA_ANGLE)
    )
    ev = evaluate(model, x, meas)
    assert ev.e.shape == (3 * k + 2 * (len(R) - k),)
    fd = np.empty_like(ev.de_dx)
    for j in range(len(model)):
        h = np.zeros(len(model))
        h[j] = 1e-4 * model.scale[j]
        fd[:, j] = (evaluate(model, x + h, meas).e - evaluate(model, x - h, meas).e) / (2 * h[j])
    assert np.abs(fd - ev.de_dx).max() <= 1e-7 * np.abs(ev.de_dx).max()
    fq = np.empty_like(ev.de_dq)
    for j in range(3):
        dq = np.zeros((len(meas), 3))
        dq[:, j] = 1e-7

        def shifted(sign: float, dq: np.ndarray = dq) -> Measurements:
            return Measurements(
                meas.joints + sign * dq,
                meas.kind,
                meas.R,
                meas.tilt,
                meas.sigma_joint,
                meas.sigma_angle,
                meas.holdout,
                meas.labels,
            )

        fq[:, j] = (evaluate(model, x, shifted(1)).e - evaluate(model, x, shifted(-1)).e) / 2e-7
    assert np.abs(fq - ev.de_dq).max() <= 1e-6 * np.abs(ev.de_dq).max()


# -------------------------------------------------------------- identifiability
def test_svd_finds_what_orientations_cannot_see(plan: pm_pin.calibration.PosePlan) -> None:
    model = ErrorModel()
    R = _R(plan.angles)
    full = Measurements.from_rotations(plan.joints, R, SIGMA_JOINT, SIGMA_ANGLE)
    ident = analyse(model, full, fix_weak=False)
    # 3 along-rail merges and 3 translations of the base: 27 of 33 seen
    assert ident.rank == 27
    assert ident.fixed == ("o1_x", "o1_y", "o1_z", "b1_along", "b2_along", "b3_along")
    for i in (1, 2, 3):  # B_i along its rail is the slider zero offset, one for one
        terms = dict(ident.merged[f"b{i}_along"].terms)
        assert terms == pytest.approx({f"zero{i}": 1.0}, abs=1e-9)
    assert "not seen" in ident.report() and "zero1" in ident.report()
    # tilts do not see a turn of the base about the vertical: one more merge
    tilt = Measurements.from_tilts(plan.joints, tilts(R), SIGMA_JOINT, SIGMA_ANGLE)
    ident_t = analyse(model, tilt, fix_weak=False)
    assert ident_t.rank == 26
    assert ident_t.fixed[6] == "rail1_side"
    # and the weakly seen combinations: rod lengths against slider zeros, first of all
    weak = analyse(model, full).fixed[6:]
    assert {"rod1", "rod2", "rod3"} <= set(weak)


# ----------------------------------------------------------------------- fit
def _noise_free_reference(
    sim: SimulatedMachine, angles: np.ndarray, fixed: tuple[str, ...]
) -> np.ndarray:
    """What the fit should find: the fit of the same poses without noise, same parameters."""
    R = _R(angles)
    q = sim.commanded_joints(R)
    clean = Measurements.from_rotations(q, sim.true_orientation(q, R), SIGMA_JOINT, SIGMA_ANGLE)
    return calibrate(clean, fix=fixed, fix_weak=False).x


def test_fit_recovers_the_machine_and_its_covariance(plan: pm_pin.calibration.PosePlan) -> None:
    rng = np.random.default_rng(2026)
    z_all, gains, chi = [], [], []
    for _ in range(3):
        truth = random_machine(rng)
        sim = SimulatedMachine(truth)
        meas = sim.measure(_R(plan.angles), rng, SIGMA_JOINT, SIGMA_ANGLE)
        res = calibrate(meas)
        model = res.model
        free = [model.index(n) for n in res.fitted]
        ref = _noise_free_reference(sim, plan.angles, res.identifiability.fixed)
        z_all.append((res.x - ref)[free] / res.std[free])
        hold = _clean_holdout(sim, rng)
        before = orientation_errors(model, np.zeros(len(model)), hold).rms_deg
        after = orientation_errors(model, res.x, hold).rms_deg
        gains.append(before / after)
        chi.append(res.validation.fit.reduced)
    # each chi-squared test may fail by chance (1 %); their mean is about 1
    assert 0.7 < np.mean(chi) < 1.4, chi
    z = np.concatenate(z_all)
    assert np.mean(np.abs(z) <= 3.0) >= 0.95, f"z-scores {np.round(z, 2)}"
    assert 0.3 < np.std(z) < 2.0  # the covariance is neither far too small nor too large
    assert min(gains) >= 10.0, f"hold-out error cut by only {gains}"


def test_low_noise_fit_recovers_the_canonical_truth(plan: pm_pin.calibration.PosePlan) -> None:
    # with tiny noise every combination the poses see is fitted, and the fit finds the
    # true machine in its canonical form: the merges are exact, Pinocchio and the closed
    # form agree
    rng = np.random.default_rng(7)
    truth = random_machine(rng)
    sim = SimulatedMachine(truth)
    meas = sim.measure(_R(plan.angles), rng, sigma_joint=1e-9, sigma_angle=1e-9)
    res = calibrate(meas, fix_weak=False)
    model = res.model
    assert len(res.fitted) == 27
    xc = model.canonical(model.vector(truth))
    free = [model.index(n) for n in res.fitted]
    assert np.abs((res.x - xc)[free] / model.scale[free]).max() < 0.05
    assert np.abs((res.x - xc)[free] / res.std[free]).max() < 4.0


def test_outliers_are_flagged_and_do_not_pull_the_fit(
    plan: pm_pin.calibration.PosePlan,
) -> None:
    rng = np.random.default_rng(31)
    sim = SimulatedMachine(random_machine(rng))
    bad = {3: math.radians(1.0), 17: math.radians(0.5)}
    meas = sim.measure(_R(plan.angles), rng, outliers=bad)
    hold = _clean_holdout(sim, rng, 40)
    robust = calibrate(meas)
    plain = calibrate(meas, loss="linear")
    assert set(robust.outliers) == {"p4", "p18"}
    assert robust.validation.explained  # with the two outliers left out
    err_robust = orientation_errors(robust.model, robust.x, hold).rms_deg
    err_plain = orientation_errors(plain.model, plain.x, hold).rms_deg
    assert err_robust < 0.6 * err_plain


class _PeriodicLeadError(SimulatedMachine):
    """A machine whose screws have a periodic lead error the model lacks (0.15 mm, 8 mm)."""

    def true_orientation(self, joints, R_hint=None):  # type: ignore[no-untyped-def]
        q = np.asarray(joints, dtype=float)
        return super().true_orientation(q + 0.15e-3 * np.sin(2 * np.pi * q / 8e-3), R_hint)


def test_unmodelled_error_is_called_out(plan: pm_pin.calibration.PosePlan) -> None:
    rng = np.random.default_rng(5)
    sim = _PeriodicLeadError(random_machine(rng))
    res = calibrate(sim.measure(_R(plan.angles), rng))
    assert not res.validation.explained
    assert "unmodelled error" in res.validation.verdict


def test_weak_combinations_kept_converge_and_pass_chi_squared_across_seeds(
    plan: pm_pin.calibration.PosePlan,
) -> None:
    """``fix_weak=False`` (``--keep-weak``) on 20 noise draws of simulated machines.

    The data follow the stated noise model exactly (same geometry model, Gaussian noise
    of the stated size), so the chi-squared test may fail only by chance: at the 1 %
    level, about 0.2 times in 20. No fitted value may sit on the fit's bound, and none
    may have a standard deviation that spans it.
    """
    bound = 40.0  # calibrate's default, in tolerances
    spans = bound / 3.0  # a 3-sigma excursion of a combination known to this would leave it
    flagged = []
    for seed in range(20):
        rng = np.random.default_rng(1000 + seed)
        sim = SimulatedMachine(random_machine(rng))
        res = calibrate(sim.measure(_R(plan.angles), rng), fix_weak=False)  # converges
        model = res.model
        free = [model.index(n) for n in res.fitted]
        assert res.at_bound == (), (seed, res.at_bound)
        moved = np.abs(res.x[free]) / model.scale[free]
        assert moved.max() < spans, (seed, res.table())
        assert (res.std[free] / model.scale[free]).max() < spans, res.table()
        # the combinations that would have run onto the bound are named, not fitted
        beyond = {n for n, why in zip(res.identifiability.fixed, res.identifiability.reasons,
                                      strict=True) if why == "beyond the bound"}  # fmt: skip
        assert {"rod1", "rod2", "rod3"} <= beyond, res.identifiability.report()
        assert res.validation.fit.dof == res.whitened.size - len(res.fitted)
        flagged.append(not res.validation.explained)
    assert sum(flagged) <= 1, f"chi-squared flagged {sum(flagged)} of 20 exact-model fits"


def test_a_parameter_left_on_its_bound_is_not_counted_as_fitted(
    plan: pm_pin.calibration.PosePlan,
) -> None:
    # a bound of half a tolerance: a machine built to +-1 tolerance must run onto it
    rng = np.random.default_rng(41)
    sim = SimulatedMachine(random_machine(rng))
    res = calibrate(sim.measure(_R(plan.angles), rng), bound=0.5)
    model = res.model
    assert res.at_bound, res.table()
    for name in res.at_bound:
        k = model.index(name)
        assert abs(abs(res.x[k]) / model.scale[k] - 0.5) < 1e-9  # on the bound
        assert res.std[k] == 0.0 and np.all(res.covariance[k] == 0.0)
        assert "bound" in res.note(name)
        entry = next(p for p in res.to_dict()["parameters"] if p["name"] == name)
        assert entry["at_bound"] and entry["std"] is None
    kept = ~np.isin(res.evaluation.pose_of_row, [int(lab[1:]) - 1 for lab in res.outliers])
    n_free = len(res.fitted) - len(res.at_bound)
    assert res.validation.fit.dof == int(kept.sum()) - n_free


def test_a_fit_that_does_not_converge_reports_its_residual(
    plan: pm_pin.calibration.PosePlan,
) -> None:
    rng = np.random.default_rng(8)
    sim = SimulatedMachine(random_machine(rng))
    meas = sim.measure(_R(plan.angles), rng)
    with pytest.raises(ConvergenceError) as info:
        calibrate(meas, fix_weak=False, max_nfev=2)
    err = info.value
    # the residual is the whitened residual norm: between the converged fit's and the design's
    model = ErrorModel()
    ev0 = evaluate(model, np.zeros(len(model)), meas)
    at_design = float(np.linalg.norm(weights(ev0, meas).apply(ev0.e)))
    best = float(np.linalg.norm(calibrate(meas, fix_weak=False, loss="linear").whitened))
    assert best <= err.residual <= at_design, (best, err.residual, at_design)
    assert f"whitened residual norm {err.residual:.4g}" in str(err)


def test_tilt_only_calibration(plan: pm_pin.calibration.PosePlan) -> None:
    rng = np.random.default_rng(17)
    sim = SimulatedMachine(random_machine(rng))
    ang = candidate_poses(pm_pin.Mechanism(), 80, rng, box_deg=BOX)
    meas = sim.measure(_R(plan.angles), rng, kind="tilt")
    hold = sim.measure(_R(ang), rng, kind="tilt", holdout=True)
    res = calibrate(meas.concat(hold))
    assert "rail1_side" in res.identifiability.fixed  # the turn about the vertical
    assert res.validation.explained, res.validation.report()
    assert res.validation.after is not None and res.validation.before is not None
    assert res.validation.after.rms_deg < res.validation.before.rms_deg


def test_calibrated_parameters_go_to_a_file_the_other_commands_read(
    plan: pm_pin.calibration.PosePlan, tmp_path: Path
) -> None:
    rng = np.random.default_rng(3)
    sim = SimulatedMachine(random_machine(rng))
    res = calibrate(sim.measure(_R(plan.angles), rng))
    path = tmp_path / "calibrated.toml"
    res.params.save(path)
    text = path.read_text()
    assert "slider_zero_offset_mm" in text and "rail_tilt_deg" in text and "_rad" not in text
    assert pm_pin.MechanismParams.load(path) == res.params
    # the file's machine is the fitted one, to well below the noise
    back = ErrorModel().vector(res.params)
    assert np.abs(back - res.x).max() < 1e-11
    assert "rod1" in res.table() and "fixed" in res.table()
    d = res.to_dict()
    assert d["validation"]["explained"] is True  # type: ignore[index]


def test_recalibration_starts_from_an_as_built_file(plan: pm_pin.calibration.PosePlan) -> None:
    # the starting point may itself be as built (last year's calibration): x is then
    # relative to it, and measuring that very machine again finds nothing to change
    rng = np.random.default_rng(12)
    truth = random_machine(rng)
    sim = SimulatedMachine(truth, design=truth)  # the controller knows the machine
    res = calibrate(sim.measure(_R(plan.angles), rng), truth)
    assert res.nominal == truth
    free = [res.model.index(n) for n in res.fitted]
    assert np.abs(res.x[free] / res.std[free]).max() < 4.0
    assert res.validation.explained
    back = res.model.vector(res.params)
    assert np.abs(back - res.x).max() < 1e-11


# ------------------------------------------------------------------ planning
def test_planned_poses_beat_random_ones(plan: pm_pin.calibration.PosePlan) -> None:
    assert len(plan.angles) == 30
    assert plan.factor > 1.1, plan.report()
    assert np.all(plan.std_plan <= plan.std_random * 1.05)
    # every pose is safe and inside the box
    mech = pm_pin.Mechanism()
    deg = plan.angles_deg
    assert np.all(deg >= np.array(BOX[0]) - 1e-9) and np.all(deg <= np.array(BOX[1]) + 1e-9)
    R = _R(plan.angles)
    rep = mech.singularity_report(R)
    assert rep.type2_condition.max() <= 5.0 and np.all(rep.det_sign == rep.det_sign[0])
    assert np.allclose(plan.joints, mech.ik(R), atol=0)
    # and a fit from them is better, on average, than from as many random poses
    rng = np.random.default_rng(99)
    cand = candidate_poses(mech, 400, rng, box_deg=BOX)
    worse = 0
    for _ in range(3):
        sim = SimulatedMachine(random_machine(rng))
        hold = _clean_holdout(sim, rng, 40)
        rand = cand[rng.choice(len(cand), 30, replace=False)]
        errs = []
        for ang in (plan.angles, rand):
            res = calibrate(sim.measure(_R(ang), rng))
            errs.append(orientation_errors(res.model, res.x, hold).rms_deg)
        worse += errs[0] > errs[1]
    assert worse <= 1


def test_planning_refuses_what_it_cannot_do() -> None:
    with pytest.raises(InvalidArgument, match="safe"):
        plan_poses(50, candidates=30)
    with pytest.raises(InvalidArgument, match="whole number"):
        plan_poses(0)
    with pytest.raises(InvalidArgument, match="box_deg"):
        candidate_poses(
            pm_pin.Mechanism(), 10, np.random.default_rng(0), box_deg=((1, 1, 1), (0, 2, 2))
        )


# -------------------------------------------------------------- measurements
def test_measurement_files_round_trip(tmp_path: Path, rng: np.random.Generator) -> None:
    mech = pm_pin.Mechanism()
    R = _R(candidate_poses(mech, 10, rng, box_deg=BOX))
    q = mech.ik(R)
    m = Measurements.from_rotations(q[:5], R[:5], 5e-5, 1e-4, holdout=[0, 1, 0, 0, 1]).concat(
        Measurements.from_tilts(q[5:], tilts(R[5:]), 4e-5, 2e-4)
    )
    path = write_measurements(tmp_path / "m.csv", m)
    back = read_measurements(path)
    assert back.kind == m.kind and back.labels == m.labels
    assert np.array_equal(back.holdout, m.holdout)
    assert np.allclose(back.joints, m.joints, rtol=0, atol=1e-15)
    assert np.nanmax(np.abs(back.R - m.R)) < 1e-15
    assert np.nanmax(np.abs(back.tilt - m.tilt)) < 1e-15
    assert np.allclose(back.sigma_angle, m.sigma_angle, rtol=1e-15)


HEADER = "pose,joint1_mm,joint2_mm,joint3_mm,a_deg,b_deg,c_deg,sigma_joint_mm,sigma_angle_deg"


@pytest.mark.parametrize(
    ("text", "where", "reason"),
    [
        ("", "m.csv", "empty"),
        (HEADER + "\n", "m.csv", "no measurement"),
        (HEADER.replace("a_deg", "a_rad") + "\np1,1,2,3,0,0,0,0.05,0.01\n", "line 1", "a_rad"),
        (HEADER + "\np1,1,x,3,0,0,0,0.05,0.01\n", "line 2, column joint2_mm", "not a number"),
        (
            HEADER + "\np1,1,2,3,0,0,0,0.05,0.01\np2,1,2,3,0,,0,0.05,0.01\n",
            "line 3, column b_deg",
            "empty",
        ),
        (HEADER + "\np1,1,2,3,0,0,0,-1,0.01\n", "line 2, column sigma_joint_mm", "> 0"),
        (HEADER + "\np1,1,2,3,0,0\n", "line 2", "6 fields"),
        (
            "pose,joint1_mm,joint2_mm,joint3_mm,sigma_joint_mm,sigma_angle_deg\np,1,2,3,1,1\n",
            "line 1",
            "no measured orientation",
        ),
        (
            HEADER + ",tilt_x_deg,tilt_y_deg\np1,1,2,3,0,0,0,0.05,0.01,1,2\n",
            "line 2",
            "both",
        ),
    ],
)
def test_bad_measurement_files_name_the_line_and_column(text: str, where: str, reason: str) -> None:
    with pytest.raises(MeasurementFileError, match=reason) as exc:
        parse_measurements(text, "m.csv")
    assert where in str(exc.value)


def test_fit_refuses_too_few_poses_and_unknown_names() -> None:
    mech = pm_pin.Mechanism()
    R = rotation_xyz(0.05, 0.02, 0.1)[None]
    m = Measurements.from_rotations(mech.ik(R), R, SIGMA_JOINT, SIGMA_ANGLE)
    with pytest.raises(InvalidArgument, match="no degree of freedom"):
        calibrate(m, fix_weak=False)
    with pytest.raises(InvalidArgument, match="every pose is marked holdout"):
        calibrate(m.with_holdout([True]))
    with pytest.raises(InvalidArgument, match="unknown 'rod9'"):
        calibrate(m, fix=("rod9",))
    with pytest.raises(InvalidArgument, match="loss"):
        calibrate(m, loss="l2")
