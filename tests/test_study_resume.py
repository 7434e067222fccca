"""Interrupted studies: what was finished stays on disk whole, --resume does only the rest."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pyarrow.parquet as pq
import pytest
import tomli_w
from study_helpers import small_spec

from pm_pin.cli import main
from pm_pin.errors import InvalidArgument
from pm_pin.study.metrics import METRICS, register_metric
from pm_pin.study.run import StudyInterrupted, run_study
from pm_pin.study.spec import StudySpec
from pm_pin.study.store import ResultStore, load_results

SRC = Path(__file__).resolve().parents[1] / "src"

#: The keys of every design the counting metric saw, in evaluation order.
EVALUATED: list[float] = []


@pytest.fixture
def counting_spec():
    """The small study with a metric that counts its evaluations (a real side effect)."""

    @register_metric("test_evaluation_count", doc="counts evaluations, for the test")
    def _count(ctx: object) -> float:
        EVALUATED.append(1.0)
        return float(len(EVALUATED))

    EVALUATED.clear()
    study = small_spec()["study"]
    study["metrics"] = [*study["metrics"], "test_evaluation_count"]
    yield StudySpec.from_dict(small_spec(study=study))
    del METRICS["test_evaluation_count"]


@pytest.mark.slow
def test_resume_evaluates_only_what_is_missing(counting_spec: StudySpec, tmp_path: Path) -> None:
    out = tmp_path / "results.parquet"

    def interrupt(done: int, todo: int) -> None:
        if done == 23:
            raise KeyboardInterrupt  # what Ctrl-C does in the middle of a run

    with pytest.raises(StudyInterrupted) as info:
        run_study(counting_spec, out, progress=False, flush_rows=5, on_batch=interrupt)
    assert info.value.run.written == 23
    on_disk = load_results(out)
    assert len(on_disk) == 23 and on_disk["candidate_key"].is_unique
    n_valid = int((on_disk["status"] == "ok").sum())
    assert len(EVALUATED) == n_valid  # metrics run only for valid designs

    with pytest.raises(InvalidArgument, match="exists: continue it with resume=True") as info:
        run_study(counting_spec, out, progress=False)
    assert "--" not in str(info.value)  # the API's words, not the command line's
    EVALUATED.clear()
    run = run_study(counting_spec, out, resume=True, progress=False)
    assert (run.skipped, run.evaluated) == (23, 27)
    final = load_results(out)
    assert list(final["candidate_id"]) == list(range(50)) and final["candidate_key"].is_unique
    assert set(final["candidate_key"]) == {c.key for c in counting_spec.candidates()}
    # the count of metric evaluations: exactly the valid designs that were missing
    missing = final[~final["candidate_key"].isin(on_disk["candidate_key"])]
    assert len(EVALUATED) == int((missing["status"] == "ok").sum()) > 0
    # and a finished study resumed evaluates nothing
    EVALUATED.clear()
    again = run_study(counting_spec, out, resume=True, progress=False)
    assert (again.skipped, again.evaluated, len(EVALUATED)) == (50, 0, 0)


def test_resume_refuses_another_spec(tmp_path: Path) -> None:
    spec = StudySpec.from_dict(small_spec(sampler={"kind": "sobol", "candidates": 1, "seed": 3}))
    out = tmp_path / "r.parquet"
    run_study(spec, out, progress=False)
    other = StudySpec.from_dict(small_spec(sampler={"kind": "sobol", "candidates": 2, "seed": 3}))
    with pytest.raises(InvalidArgument, match="another spec") as info:
        ResultStore(out, other, resume=True)
    assert info.value.argument == "resume"


def _spec_file(tmp_path: Path) -> Path:
    path = tmp_path / "small.toml"
    path.write_text(tomli_w.dumps(small_spec()), encoding="utf-8")
    return path


def _start(args: list[str], cwd: Path) -> subprocess.Popen[str]:
    """``python ARGS`` with this tree's pm_pin and the test helpers importable."""
    path = [str(SRC), str(Path(__file__).resolve().parent), os.environ.get("PYTHONPATH", "")]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(path))
    return subprocess.Popen(
        [sys.executable, *args], cwd=cwd, env=env, text=True,
        stdout=subprocess.PIPE, stderr=subprocess.PIPE,
    )  # fmt: skip


def _wait_for(
    path: Path, proc: subprocess.Popen[str], timeout: float = 60.0, prefix: bool = False
) -> None:
    """Wait until ``path`` exists (or, with ``prefix``, a file whose name starts with it)."""
    t0 = time.monotonic()
    while not (path.exists() or (prefix and list(path.parent.glob(path.name + "*")))):
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() - t0 < timeout, f"{path} never appeared"
        time.sleep(0.05)


@pytest.mark.integration
def test_sigterm_keeps_the_finished_rows_and_resume_completes(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    spec_file = _spec_file(tmp_path)
    out = tmp_path / "results.parquet"
    proc = _start(
        ["-m", "pm_pin", "study", "run", str(spec_file), "--out", str(out), "--workers", "0",
         "--flush-s", "0.2"],
        tmp_path,
    )  # fmt: skip
    _wait_for(out / "part-00000-", proc, prefix=True)  # some designs are done
    proc.send_signal(signal.SIGTERM)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, (stdout, stderr)
    assert stderr.startswith("pm-pin study run: interrupted; ") and "--resume" in stderr
    assert "Traceback" not in stderr
    done = load_results(out)
    assert 0 < len(done) < 50 and f"{len(done)} new rows" in stderr
    code = main(["study", "run", str(spec_file), "--out", str(out), "--workers", "0",
                 "--resume", "--no-progress"])  # fmt: skip
    text = capsys.readouterr().out
    assert code == 0
    assert f"{50 - len(done)} of 50 designs evaluated ({len(done)} already done)" in text
    final = load_results(out)
    assert list(final["candidate_id"]) == list(range(50)) and final["candidate_key"].is_unique


KILL_SCRIPT = """
import sys
from study_helpers import small_spec
from pm_pin.study.run import run_study
from pm_pin.study.spec import StudySpec
run_study(StudySpec.from_dict(small_spec()), sys.argv[1], progress=False, flush_rows=1)
"""


@pytest.mark.integration
def test_a_killed_run_leaves_only_whole_parts(tmp_path: Path) -> None:
    out = tmp_path / "results.parquet"
    script = tmp_path / "run.py"
    script.write_text(KILL_SCRIPT, encoding="utf-8")
    proc = _start([str(script), str(out)], tmp_path)
    t0 = time.monotonic()
    while len(list(out.glob("part-*.parquet"))) < 4:  # a few parts written, more on the way
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() - t0 < 60, "no parts written"
        time.sleep(0.01)
    proc.kill()  # SIGKILL: no handler, no flush, no clean-up
    proc.communicate(timeout=30)
    parts = sorted(out.glob("part-*.parquet"))
    for part in parts:
        assert pq.read_table(part).num_rows == 1  # whole: footer and all
    rows = pd.read_parquet(out)
    assert len(rows) == len(parts) and rows["candidate_key"].is_unique
    spec = StudySpec.from_dict(small_spec())
    run = run_study(spec, out, resume=True, progress=False)
    assert run.skipped == len(parts) and run.evaluated == 50 - len(parts)
    assert not list(out.glob(".*.tmp"))  # a temporary file cut short by the kill is gone
    final = load_results(out)
    assert list(final["candidate_id"]) == list(range(50))
