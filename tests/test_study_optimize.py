"""The optimisers: seeded and reproducible, resumable by replay, constraints respected."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest
from study_helpers import FAST_WORKSPACE, small_spec

from pm_pin.study.report import pareto_front, write_report
from pm_pin.study.run import run_study
from pm_pin.study.spec import StudySpec

# each test runs a whole optimiser study in this process
pytestmark = pytest.mark.slow

TASK = {"trajectories": ["paper-x"], "samples": 21, "workspace": FAST_WORKSPACE}


def _tpe(seed: int) -> StudySpec:
    return StudySpec.from_dict(
        small_spec(task=TASK, sampler={"kind": "tpe", "trials": 12, "batch": 4, "seed": seed})
    )


def test_tpe_is_seeded_and_resumes_by_replay(tmp_path: Path) -> None:
    a = run_study(_tpe(11), tmp_path / "a.parquet", progress=False)
    run_study(_tpe(11), tmp_path / "b.parquet", progress=False, batch=3)  # batching is no input
    run_study(_tpe(12), tmp_path / "c.parquet", progress=False)
    ra, rb, rc = (
        pd.read_parquet(tmp_path / f"{x}.parquet")
        .sort_values("candidate_id")
        .reset_index(drop=True)
        for x in "abc"
    )
    pd.testing.assert_frame_equal(ra, rb, check_exact=True)
    assert not ra.drop(columns="spec_hash").equals(rc.drop(columns="spec_hash"))
    assert a.total == 13 and a.evaluated + a.repeats == 13
    again = run_study(_tpe(11), tmp_path / "a.parquet", resume=True, progress=False)
    assert again.evaluated == 0


def test_the_front_of_an_optimiser_respects_the_constraints(tmp_path: Path) -> None:
    spec = StudySpec.from_dict(
        small_spec(
            task=TASK,
            constraints=[{"metric": "torsion_range_deg", "min": 80.0}],
            sampler={"kind": "nsga2", "trials": 16, "population": 8, "seed": 2},
        )
    )
    out = tmp_path / "r.parquet"
    run_study(spec, out, progress=False)
    df = pd.read_parquet(out)
    front = pareto_front(df, spec.objectives)
    assert len(front) >= 1
    assert (front["torsion_range_deg"] >= 80.0).all()
    ok = df[df["status"] == "ok"]
    assert (ok["feasible"] == (ok["torsion_range_deg"] >= 80.0)).all()
    report = write_report(out, tmp_path / "report")
    assert len(report.front) == len(front)
    assert set(report.front["candidate_key"]) == set(front["candidate_key"])
