"""The study's small rules, each at its boundary and against a hand calculation.

Objectives and constraints (signs, relative violations, NaN), the samplers
(seeds, the unit cube to the design ranges, grid levels, the base row), the
spec's checks and its hash, the variables' units, the task's defaults and
units, the results store's bookkeeping (duplicates, resume, atomic parts), the
run counts. Cheap: no design is evaluated unless said.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from study_helpers import small_spec

from pm_pin.study.objectives import Constraint, Objective
from pm_pin.study.sampler import SamplerSpec, sample, unit_to_values
from pm_pin.study.spec import InvalidStudySpec, StudySpec
from pm_pin.study.variables import Categorical, Continuous


# ---------------------------------------------------------------- objectives, constraints
def test_objective_signs() -> None:
    assert Objective("gci", "maximize").sign == 1.0
    assert Objective("peak_force_N", "minimize").sign == -1.0


def test_constraint_violations_are_relative_to_the_bound() -> None:
    assert Constraint("peak_force_N", max=10.0).violation(12.0) == pytest.approx(0.2)
    assert Constraint("peak_force_N", max=10.0).violation(10.0) == 0.0
    assert Constraint("gci", min=4.0).violation(3.0) == pytest.approx(0.25)
    assert Constraint("gci", min=4.0).violation(4.0) == 0.0
    assert Constraint("gci", min=4.0, max=5.0).violation(6.0) == pytest.approx(0.2)
    assert Constraint("sizing_passed", equals=True).violation(False) == 1.0
    # a metric that could not be computed is never feasible
    assert Constraint("gci", min=4.0).violation(math.nan) == math.inf
    assert Constraint("gci", max=4.0).violation(None) == math.inf


# ---------------------------------------------------------------- samplers
X = Continuous("L", None, "percent", "percent", -40.0, 20.0, None, "L")
MOTOR = Categorical("motor", ("nema17-17hs19-2004s1", "nema23-23cs22c-400z"), "motor")


def test_unit_cube_to_design_values() -> None:
    out = unit_to_values((X, MOTOR), np.array([0.25, 0.75]))
    assert out == {"L_percent": -40.0 + 0.25 * 60.0, "motor": "nema23-23cs22c-400z"}
    assert unit_to_values((X, MOTOR), np.array([0.0, 0.49]))["motor"] == "nema17-17hs19-2004s1"
    assert unit_to_values((X, MOTOR), np.array([1.0, 1.0]))["motor"] == "nema23-23cs22c-400z"


def test_a_one_level_grid_takes_the_middle() -> None:
    cands = sample(SamplerSpec("grid", levels=1, include_base=False), (X,), {"L_percent": 0.0})
    assert [c.values for c in cands] == [{"L_percent": -10.0}]
    assert not any(c.is_base for c in cands)  # no base row asked for, none marked


@pytest.mark.parametrize("kind", ["lhs", "sobol"])
def test_sequences_follow_their_seed(kind: str) -> None:
    def values(seed: int) -> list[float]:
        s = SamplerSpec(kind, candidates=8, seed=seed, include_base=False)
        return [c.values["L_percent"] for c in sample(s, (X,), {})]

    assert values(5) == values(5)
    assert values(5) != values(6) and values(0) != values(6)
    assert len(values(5)) == 8 and all(-40.0 <= v <= 20.0 for v in values(5))


def test_a_range_must_not_be_empty() -> None:
    variables = small_spec()["variables"]
    variables[1]["range_percent"] = [5.0, 5.0]
    with pytest.raises(InvalidStudySpec) as info:
        StudySpec.from_dict(small_spec(variables=variables))
    assert info.value.key == "variables[1].range_percent" and "below high 5" in info.value.reason


def test_optimiser_defaults() -> None:
    nsga = StudySpec.from_dict(small_spec(sampler={"kind": "nsga2", "trials": 10})).sampler
    assert (nsga.population, nsga.seed, nsga.include_base) == (20, 0, True)
    tpe = StudySpec.from_dict(small_spec(sampler={"kind": "tpe", "trials": 10})).sampler
    assert tpe.batch == 8


# ---------------------------------------------------------------- the spec
def _spec_error(**sections: object) -> InvalidStudySpec:
    with pytest.raises(InvalidStudySpec) as info:
        StudySpec.from_dict(small_spec(**sections))
    return info.value


def test_one_variable_per_value() -> None:
    variables = [*small_spec()["variables"], {"field": "L", "name": "L2", "range_mm": [250, 300]}]
    err = _spec_error(variables=variables)
    assert err.key == "variables[3]" and "variables[1] already sets L" in err.reason


def test_objective_direction_defaults_to_the_metrics_better_side() -> None:
    spec = StudySpec.from_dict(
        small_spec(objectives=[{"metric": "peak_force_N"}, {"metric": "gci"}])
    )
    assert [o.direction for o in spec.objectives] == ["minimize", "maximize"]


def test_base_drive_keys_set_their_fields() -> None:
    base = {"drive": {"supply_voltage_V": 36.0, "safety_factor": 1.7, "microsteps": 4}}
    drive = StudySpec.from_dict(small_spec(base=base)).base_drive
    assert (drive.supply_voltage, drive.safety_factor, drive.microsteps) == (36.0, 1.7, 4)


def test_value_variables_start_from_the_base_in_their_unit() -> None:
    from pm_pin.psus.params import MechanismParams

    variables = [
        {"field": "L", "range_mm": [250.0, 320.0]},
        {"field": "d_angles", "element": 2, "range_deg": [100.0, 140.0]},
    ]
    spec = StudySpec.from_dict(small_spec(variables=variables))
    base = spec.candidates()[0]
    p = MechanismParams()
    assert base.is_base
    assert base.values["L_mm"] == pytest.approx(p.L * 1e3)
    assert base.values["d_angles_2_deg"] == pytest.approx(math.degrees(p.d_angles[1]))


def test_percent_ranges_stop_above_minus_100() -> None:
    variables = small_spec()["variables"]
    variables[1]["range_percent"] = [-100.0, 10.0]
    err = _spec_error(variables=variables)
    assert err.key == "variables[1].range_percent" and "<= 0" in err.reason
    variables[1]["range_percent"] = [-99.0, 10.0]
    StudySpec.from_dict(small_spec(variables=variables))


def test_variables_round_trip_through_their_tables() -> None:
    from pm_pin.psus.params import MechanismParams
    from pm_pin.study.variables import parse_variable

    v = parse_variable({"field": "d_angles", "element": 3, "range_deg": [1.0, 2.0]}, "v", None)  # type: ignore[arg-type]
    assert v.element == 2 and v.to_dict()["element"] == 3
    assert parse_variable(v.to_dict(), "v", MechanismParams()) == v


# ---------------------------------------------------------------- the task
def test_task_defaults_and_units() -> None:
    from pm_pin.trajectory import paper_motion

    task = StudySpec.from_dict(small_spec()).task
    # the paper's motions at 10 deg, 1 s, with the spec's 41 samples, smooth profile
    ref = paper_motion("x", 10.0, 1.0, 41, "smooth")
    assert np.array_equal(task.trajectories[0].R, ref.R)
    ws = {"rail_margin_mm": 2.0, "u_joint_max_deg": 40.0}
    raw = {"trajectories": ["paper-x"], "workspace": ws}
    lim = StudySpec.from_dict(small_spec(task=raw)).task.workspace.limits
    assert lim.rail_margin == pytest.approx(0.002)
    assert lim.u_joint_max == pytest.approx(math.radians(40.0))
    assert lim.strut_diameter == pytest.approx(0.030)  # pm-pin workspace's 30 mm


def test_task_digest_sees_the_rates() -> None:
    from dataclasses import replace

    from pm_pin.study.task import Task

    task = StudySpec.from_dict(small_spec()).task
    tr = task.trajectories[0]
    faster = replace(tr, omega=2.0 * tr.omega)
    assert Task((faster,)).digest() != Task((tr,)).digest()
    assert Task((replace(tr, omega_dot=-tr.omega_dot),)).digest() != Task((tr,)).digest()


def test_two_paths_of_one_name_are_refused() -> None:
    path = {"name": "p", "waypoints_deg": [[0, 0, 0], [5, 0, 0]], "segment_s": 1.0}
    err = _spec_error(task={"paths": [path, dict(path)]})
    assert err.key == "task" and "two trajectories are named 'p'" in err.reason


# ---------------------------------------------------------------- evaluation
def test_sizing_passes_only_if_every_trajectory_does() -> None:
    from pm_pin.drive import MOTORS, Drive
    from pm_pin.machine.sizing import size_drive
    from pm_pin.psus.mechanism import Mechanism
    from pm_pin.psus.params import MechanismParams
    from pm_pin.study.evaluate import evaluate
    from pm_pin.study.task import Task, waypoint_path
    from pm_pin.trajectory import paper_motion

    easy = paper_motion("x", 5.0, 2.0, 41, "smooth")
    hard = waypoint_path("snap", [[0, 0, 0], [8, 0, 0]], 0.08, 41)
    drive = Drive(motor=MOTORS["nema17-42byg228"])
    mech = Mechanism(MechanismParams())
    passed = [size_drive(mech, tr, drive).passed for tr in (easy, hard)]
    assert passed == [True, False]  # one each way, by pm-pin size's own function
    rec = evaluate(MechanismParams(), Task((easy, hard), metrics=("sizing_passed",)), drive)
    assert rec["status"] == "ok" and rec["sizing_passed"] is False


def test_a_type_one_singular_home_names_its_leg_and_condition() -> None:
    import re

    from pm_pin.psus.geometry import Geometry
    from pm_pin.psus.mechanism import Mechanism
    from pm_pin.psus.params import MechanismParams
    from pm_pin.study.evaluate import evaluate
    from pm_pin.study.task import Task
    from pm_pin.trajectory import paper_motion

    # every rod just long enough to reach its rail (perpendicular to it at home: type I
    # singular), then legs 1 and 3 given 10 mm more as built: leg 2 alone is singular
    b = MechanismParams()
    g = Geometry.from_dimensions(
        b.d, b.r, 0.3, b.h1, 0.05, 0.15, b.b_angles, b.d_angles, b.a_angles
    )
    v = g.a[1] + g.center - g.B[1]
    L = math.sqrt(v @ v - (g.rail_unit[1] @ v) ** 2) * (1 + 1e-6)
    p = MechanismParams(h2=0.05, R=0.15, L=L, rod_length_offset=(0.01, 0.0, 0.01))
    task = Task((paper_motion("x", 5.0, 1.0, 11, "smooth"),), metrics=("gci",))
    rec = evaluate(p, task)
    assert rec["reason"] == "singular_at_home"
    m = re.fullmatch(r"type I condition number (\S+) of leg (\d) at home > 100", rec["detail"])
    assert m is not None, rec["detail"]
    rep = Mechanism(p).singularity_report(np.eye(3)[None])
    leg = int(m.group(2))
    assert leg == 2
    assert float(m.group(1)) == pytest.approx(float(rep.type1_condition[0, leg - 1]), rel=1e-3)
    assert float(rep.type1_condition[0, leg - 1]) > 100.0


# ---------------------------------------------------------------- the results store
def _rows(store, keys: list[str]) -> list[dict]:  # type: ignore[no-untyped-def]
    out = []
    for k in keys:
        row = dict.fromkeys(store.schema.names)
        row.update(candidate_id=int(k, 16) % 1000, candidate_key=k, status="ok", reason="")
        out.append(row)
    return out


def test_store_keeps_one_row_per_key_and_numbers_its_parts(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from pm_pin.study.store import ResultStore, load_results

    spec = StudySpec.from_dict(small_spec())
    out = tmp_path / "r.parquet"
    with ResultStore(out, spec, flush_rows=100) as store:
        assert store.add(_rows(store, ["00a1", "00a2", "00a1"])) == 2  # twice in one buffer
        store.flush()
        assert store.add(_rows(store, ["00a2", "00b3"])) == 1  # once on disk already
    assert store.written == 3
    with ResultStore(out, spec, resume=True) as again:
        assert again.done_keys == {"00a1", "00a2", "00b3"}
        assert again.add(_rows(again, ["00c4", "00a1"])) == 1
    names = sorted(p.name[:10] for p in out.glob("part-*.parquet"))
    assert names == ["part-00000", "part-00001", "part-00002"]  # a part per flush, in order
    df = load_results(out)
    assert sorted(df["candidate_key"]) == ["00a1", "00a2", "00b3", "00c4"]


def test_a_part_cut_short_before_its_rename_is_not_a_part(tmp_path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    import os

    from pm_pin.study.store import ResultStore

    spec = StudySpec.from_dict(small_spec())
    out = tmp_path / "r.parquet"
    store = ResultStore(out, spec, flush_rows=100)
    store.add(_rows(store, ["00a1", "00a2"]))

    def killed(src: object, dst: object) -> None:
        raise KeyboardInterrupt  # the run dies between writing the bytes and the rename

    monkeypatch.setattr(os, "replace", killed)
    with pytest.raises(KeyboardInterrupt):
        store.flush()
    monkeypatch.undo()
    assert list(out.glob("part-*")) == []  # nothing a reader would load
    # a stale temporary file of such a kill is removed when the run resumes
    stale = out / ".part-00000-deadbeef.parquet.x1y2.tmp"
    stale.write_bytes(b"half a part")
    ResultStore(out, spec, resume=True).close()
    assert not stale.exists()


def test_a_part_is_written_once_flush_rows_are_buffered(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from pm_pin.study.store import ResultStore

    spec = StudySpec.from_dict(small_spec())
    out = tmp_path / "r.parquet"
    store = ResultStore(out, spec, flush_rows=2, flush_seconds=1e9)
    store.add(_rows(store, ["00a1"]))
    assert list(out.glob("part-*")) == []
    store.add(_rows(store, ["00a2"]))
    assert len(list(out.glob("part-*.parquet"))) == 1  # the second row filled the part
    store.close()


def test_results_load_in_candidate_order(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from pm_pin.study.store import ResultStore, load_results

    spec = StudySpec.from_dict(small_spec())
    out = tmp_path / "r.parquet"
    with ResultStore(out, spec, flush_rows=1) as store:  # a part per row, last id first
        for key in ("00ff", "0080", "0001"):
            store.add(_rows(store, [key]))
    assert list(load_results(out)["candidate_id"]) == [1, 128, 255]


# ---------------------------------------------------------------- runs
def test_an_optimiser_run_counts_its_trials_and_the_base(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from pm_pin.study.run import run_study
    from pm_pin.study.store import load_results

    spec = StudySpec.from_dict(small_spec(sampler={"kind": "tpe", "trials": 3, "seed": 1}))
    run = run_study(spec, tmp_path / "r.parquet", progress=False)
    assert run.total == 4 and run.evaluated == 4 and run.written == 4  # 3 trials + the base
    df = load_results(tmp_path / "r.parquet")
    assert list(df["candidate_id"]) == [0, 1, 2, 3]  # trial n is candidate n + 1
    assert list(df["is_base"]) == [True, False, False, False]
    again = run_study(spec, tmp_path / "r.parquet", resume=True, progress=False)
    assert again.total == 4 and again.skipped == 4 and again.evaluated == 0


def test_overhead_leaves_out_the_time_lost_workers_cost() -> None:
    from pm_pin.study.runner import StudyRun

    run = StudyRun("dask", n_workers=2, wall_s=10.0, busy_s=12.0, lost_s=4.0)
    # 2 workers x 10 s, 4 s of them missing: 16 s of capacity, 12 s of work
    assert run.overhead_fraction == pytest.approx(0.25)
    assert StudyRun("x", 1, wall_s=0.0).overhead_fraction == 0.0


def test_rows_delivered_twice_are_written_once_and_counted(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from pm_pin.study.engines import InProcessEngine
    from pm_pin.study.run import run_study
    from pm_pin.study.store import load_results

    class Twice(InProcessEngine):
        """Delivers every batch two times (a retried task whose first result arrived)."""

        def run(self, fn, shared, batches, faults=None, stop=None):  # type: ignore[no-untyped-def]
            for i, batch in enumerate(batches):
                result = fn(shared, batch)
                yield i, result
                yield i, result

    spec = StudySpec.from_dict(small_spec(sampler={"kind": "sobol", "candidates": 2, "seed": 3}))
    run = run_study(spec, tmp_path / "r.parquet", Twice(), progress=False)
    assert run.total == 3 and run.evaluated == 6 and run.written == 3
    assert len(load_results(tmp_path / "r.parquet")) == 3


def test_batches_cover_every_candidate_and_lost_time_counts_retries(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from pm_pin.study.engines import InProcessEngine
    from pm_pin.study.run import run_study

    class Faulty(InProcessEngine):
        """Reports a worker down for 1.5 s and two tasks run again."""

        def run(self, fn, shared, batches, faults=None, stop=None):  # type: ignore[no-untyped-def]
            yield from super().run(fn, shared, batches, faults, stop)
            faults.lost_workers.append("tcp://w:1")
            faults.retried_tasks += 2
            faults.down_s += 1.5

    spec = StudySpec.from_dict(small_spec(sampler={"kind": "sobol", "candidates": 4, "seed": 3}))
    run = run_study(spec, tmp_path / "r.parquet", Faulty(), progress=False, batch=2)
    assert run.total == 5 and run.evaluated == 5  # batches of 2, 2 and 1
    assert run.n_tasks == 3 and run.batch == 2
    assert run.lost_workers == ["tcp://w:1"] and run.retried_tasks == 2
    # each retried task counted at the mean task time
    assert run.lost_s == pytest.approx(1.5 + 2 * run.busy_s / run.n_tasks)


def test_status_counts_are_the_rows_statuses(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from pm_pin.study.run import run_study
    from pm_pin.study.store import load_results

    variables = small_spec()["variables"][1:2]  # L from -40 % (does not assemble) to +20 %
    spec = StudySpec.from_dict(
        small_spec(variables=variables, sampler={"kind": "grid", "levels": 2})
    )
    run = run_study(spec, tmp_path / "r.parquet", progress=False)
    df = load_results(tmp_path / "r.parquet")
    assert set(df["reason"]) >= {"does_not_assemble"}
    assert run.status_counts == {str(k): int(v) for k, v in df["status"].value_counts().items()}
    assert set(run.status_counts) <= {"ok", "invalid", "error"}


# ---------------------------------------------------------------- optimisers
def test_optimiser_search_space_and_seeds() -> None:
    from pm_pin.study.optimize import create_study, distributions

    def first_asks(seed: int, kind: str = "nsga2") -> list[dict]:
        spec = StudySpec.from_dict(small_spec(sampler={"kind": kind, "trials": 4, "seed": seed}))
        study, dists = create_study(spec), distributions(spec)
        return [study.ask(dists).params for _ in range(3)]

    spec = StudySpec.from_dict(small_spec(sampler={"kind": "tpe", "trials": 4}))
    dists = distributions(spec)
    assert (dists["L_percent"].low, dists["L_percent"].high) == (-40.0, 20.0)
    assert (dists["rail_twist_deg"].low, dists["rail_twist_deg"].high) == (-8.4, 8.4)
    assert list(dists["motor"].choices) == ["nema17-17hs19-2004s1", "nema23-23cs22c-400z"]
    for kind in ("nsga2", "tpe"):
        assert first_asks(1, kind) == first_asks(1, kind)
        assert first_asks(1, kind) != first_asks(2, kind)


def test_constraint_violations_reach_the_sampler() -> None:
    from pm_pin.study.optimize import MAX_VIOLATION, _tell, create_study, distributions

    constraints = [
        {"metric": "sizing_passed", "equals": True},
        {"metric": "gci", "min": 0.5},
        {"metric": "peak_force_N", "max": 100.0},
    ]
    spec = StudySpec.from_dict(
        small_spec(constraints=constraints, sampler={"kind": "tpe", "trials": 2})
    )
    study, dists = create_study(spec), distributions(spec)
    row = {
        "status": "ok",
        "tilt_cone_deg": 30.0,
        "gci": 0.4,
        "sizing_passed": False,
        "peak_force_N": 50.0,
    }
    trial = study.ask(dists)
    _tell(study, trial, row, spec)
    assert trial.constraints == {
        "0_sizing_passed": 1.0,
        "1_gci": pytest.approx(0.2),
        "2_peak_force_N": 0.0,
    }
    trial = study.ask(dists)
    _tell(study, trial, {**row, "sizing_passed": True, "peak_force_N": math.nan}, spec)
    # a constraint metric that could not be computed: the largest violation told
    assert trial.constraints["0_sizing_passed"] == 0.0
    assert trial.constraints["2_peak_force_N"] == MAX_VIOLATION


# ---------------------------------------------------------------- the report
def test_pareto_mask_of_many_rows_against_brute_force() -> None:
    from pm_pin.study.report import pareto_mask

    rng = np.random.default_rng(2)
    values = np.round(rng.normal(size=(700, 2)), 1)  # ties and dominated rows in every block
    signs = np.array([1.0, -1.0])
    F = values * signs
    expected = [
        not any(np.all(F[j] >= F[i]) and np.any(F[j] > F[i]) for j in range(len(F)))
        for i in range(len(F))
    ]
    assert pareto_mask(values, signs).tolist() == expected
    assert 0 < sum(expected) < 50


def _table(rows: list[dict]):  # type: ignore[no-untyped-def]
    import pandas as pd

    return pd.DataFrame(rows)


OBJ = (Objective("gci", "maximize"), Objective("peak_force_N", "minimize"))


def test_best_beating_and_balanced_by_hand() -> None:
    from pm_pin.study.report import _versus, balanced, beating, best_per_objective

    base = {"candidate_id": 0, "status": "ok", "feasible": True, "gci": 0.5, "peak_force_N": 100.0}
    rows = [
        base,
        # ties on gci: the lowest candidate id is the best
        {"candidate_id": 3, "status": "ok", "feasible": True, "gci": 0.8, "peak_force_N": 90.0},
        {"candidate_id": 2, "status": "ok", "feasible": True, "gci": 0.8, "peak_force_N": 99.0},
        # as good as the base on force: does not beat it
        {"candidate_id": 4, "status": "ok", "feasible": True, "gci": 0.9, "peak_force_N": 100.0},
        {"candidate_id": 5, "status": "ok", "feasible": True, "gci": 0.6, "peak_force_N": 50.0},
        {"candidate_id": 6, "status": "ok", "feasible": False, "gci": 2.0, "peak_force_N": 1.0},
    ]
    df = _table(rows)
    best = best_per_objective(df, OBJ)
    assert int(best["gci"]["candidate_id"]) == 4 and int(best["peak_force_N"]["candidate_id"]) == 5
    ties = best_per_objective(df[df["candidate_id"] != 4], OBJ)
    assert int(ties["gci"]["candidate_id"]) == 2
    win = beating(df, OBJ, df.iloc[0])
    assert sorted(win["candidate_id"]) == [2, 3, 5]
    # smallest relative gains: id 3: min(0.6, 0.1); id 2: min(0.6, 0.01); id 5: min(0.2, 0.5)
    assert int(balanced(win, OBJ, df.iloc[0])["candidate_id"]) == 5
    text = _versus(df.iloc[4], df.iloc[0], OBJ)
    assert text == "gci 0.6 (base 0.5, +20.0 %); peak_force_N 50 (base 100, -50.0 %)"


def test_a_best_design_file_names_its_own_motor(tmp_path) -> None:  # type: ignore[no-untyped-def]
    import tomllib

    import pandas as pd

    from pm_pin.study.report import _params_toml, objectives_of

    spec = StudySpec.from_dict(small_spec())
    meta = {"spec": spec.normalized, "name": "small", "spec_hash": spec.hash, "pm_pin_version": "x"}
    row = pd.Series(
        {
            "candidate_id": 7,
            "candidate_key": "abc",
            "rail_twist_deg": 2.0,
            "L_percent": 10.0,
            "motor": "nema23-23cs22c-400z",
            "tilt_cone_deg": 30.0,
            "gci": 0.5,
        }
    )
    text = _params_toml(meta, row, objectives_of(meta), None, "best gci")
    drive_line = next(line for line in text.splitlines() if line.startswith("# drive:"))
    assert drive_line.startswith("# drive: motor nema23-23cs22c-400z, screw ")
    params = tomllib.loads(text)["mechanism"]
    base = spec.base_params
    assert params["L_mm"] == pytest.approx(base.L * 1.1 * 1e3)  # +10 % of the base rods


def test_the_tilt_cone_scans_360_over_the_resolution_azimuths() -> None:
    from pm_pin.drive import Drive
    from pm_pin.psus.mechanism import Mechanism
    from pm_pin.psus.workspace import LimitEvaluator, tilt_cone
    from pm_pin.study.metrics import EvalContext
    from pm_pin.study.task import Task, WorkspaceSettings

    # WorkspaceSettings: the resolution "also sets the number of azimuths of the
    # tilt-cone scan (360 / step)". At 30 deg that is 12; which of the paper's three
    # equal minima the search settles on depends on them, so the azimuth tells.
    mech = Mechanism()
    ws = WorkspaceSettings(resolution_deg=30.0)
    cone, azimuth, _ = EvalContext(mech, Task(workspace=ws), Drive()).tilt_cone

    def scan(n_azimuth: int):  # type: ignore[no-untyped-def]
        return tilt_cone(
            LimitEvaluator(mech, ws.limits),
            0.0,
            n_azimuth=n_azimuth,
            max_tilt=math.radians(90.0),
            step=math.radians(ws.ray_step_deg),
            tol=math.radians(ws.ray_tol_deg),
            azimuth_tol=math.radians(ws.azimuth_tol_deg),
        )

    ref = scan(12)
    assert cone == ref[0] and azimuth == ref[1]
    half = scan(6)
    assert abs(half[1] - ref[1]) > math.radians(10.0)  # the test can tell 6 from 12
