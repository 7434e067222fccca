"""Evaluating one candidate: the metrics agree with the commands, bad designs say why."""

from __future__ import annotations

import math

import numpy as np
import pytest
from study_helpers import small_spec

from pm_pin.drive import MOTORS, Drive
from pm_pin.machine.sizing import size_drive
from pm_pin.psus.geometry import Geometry
from pm_pin.psus.mechanism import Mechanism
from pm_pin.psus.params import MechanismParams
from pm_pin.psus.workspace import workspace_summary
from pm_pin.study.evaluate import evaluate, evaluate_candidate
from pm_pin.study.metrics import METRICS, register_metric
from pm_pin.study.sampler import Candidate
from pm_pin.study.spec import StudySpec
from pm_pin.study.task import Task, WorkspaceSettings, waypoint_path
from pm_pin.trajectory import paper_motion

ALL = tuple(METRICS)


def _task(**kw: object) -> Task:
    paper = tuple(paper_motion(m, samples=41, profile="smooth") for m in ("x", "xyz"))
    args: dict[str, object] = {"trajectories": paper, "metrics": ALL}
    args.update(kw)
    return Task(**args)  # type: ignore[arg-type]


@pytest.mark.slow
def test_workspace_metrics_are_those_of_pm_pin_workspace() -> None:
    task = _task(workspace=WorkspaceSettings(resolution_deg=3.0))
    rec = evaluate(MechanismParams(), task)
    assert rec["status"] == "ok" and rec["reason"] == "" and rec["detail"] == ""
    ref = workspace_summary(Mechanism(), resolution_deg=3.0)
    assert rec["tilt_cone_deg"] == pytest.approx(ref["tilt_cone_deg"], abs=5e-5)
    assert rec["tilt_cone_cause"] == ref["tilt_cone_cause"] == "u_joint_limit"
    lo, hi = ref["torsion_range_deg"]
    assert rec["torsion_min_deg"] == pytest.approx(lo, abs=5e-5)
    assert rec["torsion_max_deg"] == pytest.approx(hi, abs=5e-5)
    assert rec["torsion_range_deg"] == pytest.approx(hi - lo, abs=1e-4)
    assert rec["gci"] == pytest.approx(ref["gci"], abs=5e-5)
    assert rec["reachable_fraction"] == pytest.approx(ref["reachable_fraction"], abs=5e-5)
    assert rec["condition_number_min"] == pytest.approx(ref["condition_number_min"], abs=5e-5)
    assert rec["condition_number_max"] == pytest.approx(ref["condition_number_max"], abs=5e-5)
    assert rec["home_condition"] == pytest.approx(
        np.linalg.cond(Mechanism().jacobian(np.eye(3))), rel=1e-9
    )


def test_sizing_metrics_are_those_of_pm_pin_size() -> None:
    task = _task(payload_kg=2.0, metrics=("peak_force_N", "torque_margin_min", "sizing_passed"))
    drive = Drive(motor=MOTORS["nema17-42byg228"])
    rec = evaluate(MechanismParams(), task, drive)
    mech = Mechanism(MechanismParams(payload_mass=2.0))
    reports = [size_drive(mech, tr, drive) for tr in task.trajectories]
    assert rec["peak_force_N"] == max(a.peak_force_N for r in reports for a in r.axes)
    assert rec["torque_margin_min"] == min(a.torque_margin for r in reports for a in r.axes)
    assert rec["sizing_passed"] is all(r.passed for r in reports)
    light = evaluate(MechanismParams(), _task(payload_kg=0.0, metrics=("peak_force_N",)))
    assert light["peak_force_N"] < rec["peak_force_N"]  # the task's payload is carried


def test_evaluate_is_pure() -> None:
    task = _task(workspace=WorkspaceSettings(resolution_deg=6.0), metrics=("gci", "peak_force_N"))
    p = MechanismParams(L=0.29)
    assert evaluate(p, task) == evaluate(p, task)


def test_a_design_that_does_not_assemble_is_a_row_with_its_reason() -> None:
    spec = StudySpec.from_dict(small_spec())
    row = evaluate_candidate(
        spec, Candidate(7, {"rail_twist_deg": 0.0, "L_percent": -40.0, "motor": "nema17-42byg228"})
    )
    assert (row["status"], row["reason"]) == ("invalid", "does_not_assemble")
    assert "does not assemble at home" in row["detail"] and "mm" in row["detail"]
    assert row["tilt_cone_deg"] is None and row["feasible"] is False
    assert math.isnan(row["violation"])
    assert row["candidate_id"] == 7 and row["spec_hash"] == spec.hash


def test_singular_at_home() -> None:
    # a rod just long enough to meet its rail is perpendicular to it: type I singular
    b = MechanismParams()
    h2, R = 0.05, 0.15
    g = Geometry.from_dimensions(b.d, b.r, 0.3, b.h1, h2, R, b.b_angles, b.d_angles, b.a_angles)
    v = g.a[0] + g.center - g.B[0]
    dist = math.sqrt(v @ v - (g.rail_unit[0] @ v) ** 2)
    rec = evaluate(MechanismParams(h2=h2, R=R, L=dist * (1 + 1e-6)), _task())
    assert (rec["status"], rec["reason"]) == ("invalid", "singular_at_home")
    assert "type I condition number" in rec["detail"] and "> 100" in rec["detail"]
    assert all(rec[m] is None for m in ALL)


def test_a_task_pose_out_of_reach() -> None:
    far = waypoint_path("far", [[0, 0, 0], [0, 60, 0]], 1.0, 31)
    rec = evaluate(MechanismParams(), _task(trajectories=(far,), metrics=("gci",)))
    assert (rec["status"], rec["reason"]) == ("invalid", "task_unreachable")
    assert rec["detail"].startswith("far at t = ") and "leg" in rec["detail"]
    assert rec["gci"] is None


def test_a_failing_metric_is_an_error_row_not_an_exception() -> None:
    @register_metric("test_always_fails", doc="raises, for the test")
    def _boom(ctx: object) -> float:
        return 1.0 / 0.0

    try:
        rec = evaluate(MechanismParams(), _task(metrics=("test_always_fails",)))
    finally:
        del METRICS["test_always_fails"]
    assert (rec["status"], rec["reason"]) == ("error", "evaluation_error")
    assert rec["detail"] == "metric test_always_fails: ZeroDivisionError: float division by zero"


def test_feasibility_follows_the_constraints() -> None:
    spec = StudySpec.from_dict(
        small_spec(
            constraints=[{"metric": "tilt_cone_deg", "min": 40.0}, {"metric": "gci", "max": 1.0}]
        )
    )
    base = Candidate(0, {"rail_twist_deg": 0.0, "L_percent": 0.0, "motor": "nema17-17hs19-2004s1"})
    row = evaluate_candidate(spec, base)
    assert row["status"] == "ok" and row["feasible"] is False
    assert row["violation"] == pytest.approx((40.0 - row["tilt_cone_deg"]) / 40.0)
