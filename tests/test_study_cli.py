"""``pm-pin study``: exit status, one-line errors naming the flag or key, the report's files."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest
import tomli_w
from study_helpers import FAST_WORKSPACE, small_spec

from pm_pin.cli import main
from pm_pin.psus.params import MechanismParams
from pm_pin.study.report import pareto_mask


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def _write(tmp_path: Path, spec: dict, name: str = "spec.toml") -> Path:
    path = tmp_path / name
    path.write_text(tomli_w.dumps(spec), encoding="utf-8")
    return path


#: A grid of 9 designs and the base, cheap enough to run in the test.
GRID = small_spec(
    variables=[
        {"field": "d_angles", "name": "rail_twist", "mode": "offset", "range_deg": [-6.0, 6.0]},
        {"field": "L", "range_percent": [-5.0, 15.0]},
    ],
    task={"trajectories": ["paper-xyz"], "samples": 21, "workspace": FAST_WORKSPACE},
    sampler={"kind": "grid", "levels": 3},
)


@pytest.fixture(scope="module")
def grid_results(tmp_path_factory: pytest.TempPathFactory) -> Path:
    tmp = tmp_path_factory.mktemp("grid")
    out = tmp / "grid.parquet"
    assert main(["study", "run", str(_write(tmp, GRID)), "--out", str(out), "--workers", "0",
                 "--no-progress"]) == 0  # fmt: skip
    return out


@pytest.mark.slow
def test_run_prints_the_counts_and_the_next_step(grid_results: Path) -> None:
    df = pd.read_parquet(grid_results)
    assert len(df) == 10 and df["is_base"].sum() == 1
    meta = json.loads((grid_results / "_study.json").read_text(encoding="utf-8"))
    assert meta["columns"] == list(df.columns)
    assert meta["spec"]["sampler"] == {"kind": "grid", "include_base": True, "levels": 3}


@pytest.mark.slow
def test_report_writes_front_best_designs_and_plots(
    grid_results: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code, out, err = run(capsys, "study", "report", str(grid_results), "--out-dir", str(tmp_path))
    assert code == 0, err
    names = {p.name for p in tmp_path.iterdir()}
    assert names >= {
        "best_gci.toml",
        "best_tilt_cone_deg.toml",
        "objectives.png",
        "pareto.csv",
        "pareto.png",
    }
    winners = {"beats_base_best_gci.toml", "beats_base_best_tilt_cone_deg.toml"}
    assert winners <= names or "0 feasible designs beat the base" in out
    df = pd.read_parquet(grid_results)
    feas = df[df["feasible"]]
    front = pd.read_csv(tmp_path / "pareto.csv")
    # the front, checked by brute force: no feasible design beats a front design in both
    for _, f in front.iterrows():
        better = (feas["tilt_cone_deg"] >= f["tilt_cone_deg"]) & (feas["gci"] >= f["gci"])
        strictly = (feas["tilt_cone_deg"] > f["tilt_cone_deg"]) | (feas["gci"] > f["gci"])
        assert not (better & strictly).any()
    assert len(front) >= 1 and f"Pareto front: {len(front)} designs" in out
    best = feas.loc[feas["gci"].idxmax()]
    params = MechanismParams.load(tmp_path / "best_gci.toml")
    assert params.L == pytest.approx(0.280 * (1 + best["L_percent"] / 100), abs=1e-15)
    assert f"candidate {int(best['candidate_id'])}" in (tmp_path / "best_gci.toml").read_text()
    # the parameter file is what every other command takes
    code, out, err = run(
        capsys, "ik", "--xyz", "0", "0", "0", "--params", str(tmp_path / "best_gci.toml")
    )
    assert code == 0, err


def test_pareto_mask_by_hand() -> None:
    values = [[1.0, 5.0], [2.0, 4.0], [1.5, 3.0], [3.0, 1.0], [2.0, 4.0], [float("nan"), 9.0]]
    assert pareto_mask(values, [1.0, 1.0]).tolist() == [True, True, False, True, True, False]
    assert pareto_mask(values, [-1.0, -1.0]).tolist() == [True, False, True, True, False, False]


def test_metrics_lists_the_registry(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "study", "metrics")
    assert code == 0 and out.splitlines()[0].startswith("tilt_cone_deg ")
    assert "sizing_passed" in out and "(bool)" in out


@pytest.mark.slow
def test_no_feasible_design_exits_1(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    spec = dict(GRID)
    spec["constraints"] = [{"metric": "tilt_cone_deg", "min": 80.0}]
    spec["sampler"] = {"kind": "grid", "levels": 1}
    out = tmp_path / "r.parquet"
    code, text, _ = run(capsys, "study", "run", str(_write(tmp_path, spec)), "--out", str(out),
                        "--workers", "0", "--no-progress")  # fmt: skip
    assert code == 1 and "0 of 2 designs feasible" in text
    code, text, _ = run(capsys, "study", "report", str(out))
    assert code == 1 and "0 feasible" in text and "Pareto front: 0 designs" in text


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--workers", "-1"], "--workers must be >= 0"),
        (["--workers", "2", "--scheduler", "tcp://127.0.0.1:1"], "exclude each other"),
        (["--batch", "0"], "--batch must be >= 1"),
        (["--flush-s", "nan"], "--flush-s must be"),
        (
            ["--scheduler", "tcp://127.0.0.1:9", "--timeout-s", "1"],
            "--scheduler: cannot reach the Dask scheduler at tcp://127.0.0.1:9",
        ),
    ],
)
def test_bad_flags_exit_2_in_one_line(
    argv: list[str], message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    spec = _write(tmp_path, GRID)
    out = tmp_path / "r.parquet"
    code, _, err = run(capsys, "study", "run", str(spec), "--out", str(out), *argv)
    assert code == 2 and message in err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert not out.exists()  # nothing written for a refused run


def test_errors_name_the_key_or_the_path(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = dict(GRID)
    bad["sampler"] = {"kind": "grid", "levels": 0}
    spec = _write(tmp_path, bad)
    code, _, err = run(capsys, "study", "run", str(spec), "--out", str(tmp_path / "r"))
    assert code == 2
    assert err == f"pm-pin study: error: {spec}: sampler.levels: must be >= 1, got 0\n"
    code, _, err = run(capsys, "study", "run", str(tmp_path / "none.toml"), "--out", "x")
    assert code == 2 and "none.toml: SPEC: file not found" in err
    code, _, err = run(capsys, "study", "report", str(tmp_path))
    assert code == 2 and "RESULTS: " in err and "not a study results folder" in err
    existing = tmp_path / "exists"
    existing.mkdir()
    (existing / "something").write_text("x", encoding="utf-8")
    code, _, err = run(capsys, "study", "run", str(_write(tmp_path, GRID, "g.toml")),
                       "--out", str(existing), "--workers", "0")  # fmt: skip
    assert code == 2 and "--out: " in err and "continue it with --resume," in err
    assert "resume=True" not in err  # the command line's words, not the API's
    code, _, err = run(capsys, "study", "run", str(_write(tmp_path, GRID, "g.toml")),
                       "--out", str(existing), "--workers", "0", "--resume")  # fmt: skip
    assert code == 2 and "not a study results folder" in err
