"""The study on a real Dask cluster: two worker processes on this machine.

The same 50-candidate study gives the same Parquet rows in-process and on Dask;
a worker process killed mid-study (by its pid) still leaves every row exactly
once, also when it is the only worker (its nanny restarts it, the summary says
so); Ctrl-C on the command line is one line on stderr; the command line
reaches a running scheduler by its address; the optimiser asks the same trials
on every engine; a small version of the paper's neighbourhood study finds
designs that beat Table 1.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import tomli_w
from study_helpers import FAST_WORKSPACE, local_dask_client, small_spec

import pm_pin
from pm_pin.cli import main
from pm_pin.psus.mechanism import Mechanism
from pm_pin.psus.params import MechanismParams
from pm_pin.psus.workspace import LimitEvaluator, workspace_summary
from pm_pin.study.engines import DaskEngine
from pm_pin.study.report import write_report
from pm_pin.study.run import run_study
from pm_pin.study.spec import StudySpec
from pm_pin.study.store import load_results
from pm_pin.trajectory import paper_motion

# studies on a local Dask cluster of worker processes
pytestmark = pytest.mark.integration

SPEC = StudySpec.from_dict(small_spec())


@pytest.fixture(scope="module")
def client():
    yield from local_dask_client()


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> pd.DataFrame:
    """The small study evaluated in this process."""
    out = tmp_path_factory.mktemp("reference") / "results.parquet"
    run = run_study(SPEC, out, progress=False)
    assert run.evaluated == 50 and run.engine == "in-process"
    return load_results(out)


def _rows(path: Path) -> pd.DataFrame:
    # the one-line load a user writes, then the same order as the reference
    df = pd.read_parquet(path)
    return df.sort_values("candidate_id").reset_index(drop=True)


def test_the_reference_has_every_kind_of_row(reference: pd.DataFrame) -> None:
    assert len(reference) == 50
    assert set(reference["reason"]) >= {"", "does_not_assemble", "task_unreachable"}
    assert reference["candidate_key"].is_unique
    assert list(reference["candidate_id"]) == list(range(50))
    assert set(reference["pm_pin_version"]) == {pm_pin.__version__}
    assert set(reference["spec_hash"]) == {SPEC.hash}


def test_same_rows_in_process_and_on_dask(client, reference: pd.DataFrame, tmp_path: Path) -> None:
    engine = DaskEngine(client=client)
    assert engine.n_workers == 2
    run = run_study(SPEC, tmp_path / "dask.parquet", engine, progress=False)
    assert run.evaluated == run.written == 50
    assert run.n_tasks > 2 and run.batch > 1  # batched: fewer tasks than designs
    pd.testing.assert_frame_equal(_rows(tmp_path / "dask.parquet"), reference, check_exact=True)


def test_a_killed_worker_loses_no_row_and_duplicates_none(
    client, reference: pd.DataFrame, tmp_path: Path
) -> None:
    engine = DaskEngine(client=client)
    pids = engine.worker_pids()
    assert len(pids) == 2
    victim = sorted(pids.values())[0]
    killed: list[int] = []

    def kill_one(done: int, todo: int) -> None:
        if not killed and done >= 6:
            os.kill(victim, signal.SIGKILL)
            killed.append(done)

    run = run_study(
        SPEC, tmp_path / "killed.parquet", engine, progress=False, batch=2, on_batch=kill_one
    )
    assert killed and killed[0] < 50, "the worker was not killed mid-study"
    with pytest.raises(ProcessLookupError):
        os.kill(victim, 0)  # that process is gone
    assert run.written == 50
    df = _rows(tmp_path / "killed.parquet")
    assert df["candidate_key"].is_unique and list(df["candidate_id"]) == list(range(50))
    pd.testing.assert_frame_equal(df, reference, check_exact=True)
    client.wait_for_workers(2, timeout=60)  # the nanny restarts it for the next tests


@pytest.fixture(scope="module")
def lone_client():
    """One worker process under its nanny (as plain ``dask worker`` runs it)."""
    yield from local_dask_client(n_workers=1)


def test_the_only_worker_killed_comes_back_and_the_study_finishes(
    lone_client, tmp_path: Path
) -> None:
    spec = StudySpec.from_dict(small_spec(sampler={"kind": "sobol", "candidates": 9, "seed": 3}))
    engine = DaskEngine(client=lone_client)
    assert engine.n_workers == 1
    # the workers import this checkout's pm_pin, as the client does
    files = lone_client.run(lambda: __import__("pm_pin").__file__)
    assert set(files.values()) == {pm_pin.__file__}
    ((address, victim),) = engine.worker_pids().items()
    killed: list[int] = []

    def kill_it(done: int, todo: int) -> None:
        if not killed and done >= 3:
            os.kill(victim, signal.SIGKILL)
            killed.append(done)

    run = run_study(
        spec, tmp_path / "lone.parquet", engine, progress=False, batch=1, on_batch=kill_it
    )
    assert killed and killed[0] < 10, "the worker was not killed mid-study"
    with pytest.raises(ProcessLookupError):
        os.kill(victim, 0)
    assert run.total == run.written == 10
    df = _rows(tmp_path / "lone.parquet")
    assert df["candidate_key"].is_unique and list(df["candidate_id"]) == list(range(10))
    assert run.lost_workers == [address]
    assert run.retried_tasks >= 1  # the task it was running, at least
    assert run.lost_s > 0
    text = run.summary()
    assert f"1 worker lost, {run.retried_tasks} task" in text and "retried" in text
    assert run.to_dict()["lost_workers"] == [address]
    new_pids = DaskEngine(client=lone_client).worker_pids()
    assert len(new_pids) == 1 and victim not in new_pids.values()  # the nanny's new process


def test_ctrl_c_on_a_local_cluster_is_one_line(tmp_path: Path) -> None:
    """Ctrl-C in a terminal signals the whole process group: the client and its workers."""
    spec_file = tmp_path / "small.toml"
    spec_file.write_text(tomli_w.dumps(small_spec()), encoding="utf-8")
    out = tmp_path / "r.parquet"
    flags = ["--workers", "2", "--batch", "1", "--no-progress"]
    proc = subprocess.Popen(
        [sys.executable, "-m", "pm_pin", "study", "run", str(spec_file), "--out", str(out), *flags],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,  # its own process group, as a terminal gives a command
    )
    try:
        deadline = time.monotonic() + 120
        while not out.exists() and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)  # the folder appears once the cluster is up
        time.sleep(1.0)  # the workers are evaluating
        assert proc.poll() is None, "the study ended before it could be interrupted"
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("pm-pin study run: interrupted;") and "--resume" in lines[0]


def test_the_command_line_on_a_running_scheduler(
    client, reference: pd.DataFrame, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    spec_file = tmp_path / "small.toml"
    spec_file.write_text(tomli_w.dumps(small_spec()), encoding="utf-8")
    out = tmp_path / "cli.parquet"
    code = main(
        [
            "study",
            "run",
            str(spec_file),
            "--out",
            str(out),
            "--no-progress",
            "--scheduler",
            client.scheduler.address,
        ]
    )
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert f"on dask ({client.scheduler.address})" in captured.out
    assert "50 of 50 designs evaluated (0 already done)" in captured.out
    # the spec read from TOML is the same study: same hash, same rows
    pd.testing.assert_frame_equal(_rows(out), reference, check_exact=True)
    code = main(
        [
            "study",
            "run",
            str(spec_file),
            "--out",
            str(out),
            "--resume",
            "--no-progress",
            "--scheduler",
            client.scheduler.address,
        ]
    )
    assert code == 0
    assert "0 of 50 designs evaluated (50 already done)" in capsys.readouterr().out


def test_nsga2_asks_the_same_trials_on_every_engine(client, tmp_path: Path) -> None:
    spec = StudySpec.from_dict(
        small_spec(
            task={"trajectories": ["paper-x"], "samples": 21, "workspace": FAST_WORKSPACE},
            sampler={"kind": "nsga2", "trials": 16, "population": 8, "seed": 5},
        )
    )
    local = run_study(spec, tmp_path / "local.parquet", progress=False)
    remote = run_study(spec, tmp_path / "dask.parquet", DaskEngine(client=client), progress=False)
    assert local.total == remote.total == 17
    a, b = _rows(tmp_path / "local.parquet"), _rows(tmp_path / "dask.parquet")
    pd.testing.assert_frame_equal(a, b, check_exact=True)
    assert a["is_base"].iloc[0] and a["candidate_id"].iloc[0] == 0
    assert local.skipped == 0
    assert local.evaluated + local.repeats == 17  # a design asked twice is evaluated once
    assert len(a) == local.evaluated
    # a resumed optimiser replays every trial from the stored rows and evaluates nothing
    again = run_study(spec, tmp_path / "local.parquet", resume=True, progress=False)
    assert (again.evaluated, again.skipped) == (0, 17)


def test_the_paper_neighbourhood_has_designs_that_beat_table_1(
    client, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The first 7 designs of studies/paper_neighbourhood.toml (the full run: 1024).

    A scrambled Sobol sequence of 8 points is the first 8 of the 1024: the same designs.
    """
    path = Path(__file__).resolve().parents[1] / "studies" / "paper_neighbourhood.toml"
    data = tomllib.loads(path.read_text(encoding="utf-8"))
    data["sampler"]["candidates"] = 7
    spec = StudySpec.from_dict(data, source=str(path), root=path.parent)
    out = tmp_path / "neighbourhood.parquet"
    run_study(spec, out, DaskEngine(client=client), progress=False)
    report = write_report(out, tmp_path / "report")
    base = report.base
    assert base is not None and base["status"] == "ok"
    assert len(report.beats_base) >= 1
    best_file = tmp_path / "report" / "beats_base_balanced.toml"
    params = MechanismParams.load(best_file)
    # an independent check of the winner with the workspace code itself ...
    ref = workspace_summary(Mechanism(), resolution_deg=2.0)
    mine = workspace_summary(Mechanism(params), resolution_deg=2.0)
    assert mine["tilt_cone_deg"] > ref["tilt_cone_deg"] and mine["gci"] > ref["gci"]
    # ... the paper's four 10-degree motions stay reachable and away from singularities
    ev = LimitEvaluator(Mechanism(params))
    for name in ("x", "y", "z", "xyz"):
        R = paper_motion(name, 10.0, samples=201).R
        reason, _, _ = ev.codes(R)
        assert not reason.any(), name
        rep = Mechanism(params).singularity_report(R)
        assert np.max(rep.type1_condition) < 100 and np.max(rep.type2_condition) < 100
    # ... and the command line says the same as the study's row
    code = main(["workspace", "--params", str(best_file), "--resolution-deg", "2", "--json",
                 "--no-progress"])  # fmt: skip
    assert code == 0
    summary = json.loads(capsys.readouterr().out)
    row = report.balanced
    assert summary["tilt_cone_deg"] == pytest.approx(row["tilt_cone_deg"], abs=5e-5)
    assert summary["gci"] == pytest.approx(row["gci"], abs=5e-5)
