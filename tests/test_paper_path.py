"""The paper's commands and the machine path on the paper's machine give the same numbers.

``pm-pin size``, ``plan`` and ``workspace`` keep their own front ends; these tests
hold their library calls to the machine path (PaperEngine with
``machines/psus_paper``) to 1e-9 relative where both answer the same question
(rail friction included: :class:`~pm_pin.planning.limits.RailFrictionTorque`).
``tools/paperpath_compare.py`` prints the same comparison.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from pm_pin.drive import Drive
from pm_pin.machine.engines import PaperEngine
from pm_pin.machine.model import Machine
from pm_pin.machine.moves import TaskTrajectory, paper_rotation
from pm_pin.machine.protocol import PoseMotion
from pm_pin.machine.size import size_machine
from pm_pin.machine.sizing import size_drive
from pm_pin.machine.workspace import Cause, Slice, map_slice, task_poses
from pm_pin.planning import time_optimal
from pm_pin.planning.machine_topp import plan_machine
from pm_pin.planning.path import path_from_spec
from pm_pin.psus.mechanism import Mechanism
from pm_pin.psus.workspace import LimitEvaluator, WorkspaceLimits
from pm_pin.trajectory import paper_motion

MACHINE = Path(__file__).resolve().parents[1] / "machines/psus_paper/psus_paper.toml"


@pytest.fixture(scope="module")
def mech() -> Mechanism:
    return Mechanism()


@pytest.fixture(scope="module")
def machine() -> Machine:
    return Machine.load(MACHINE)


def test_size_through_the_machine_file_drives_equals_pm_pin_size(mech, machine) -> None:
    """The machine file's drives are the paper's default drive: the same margins."""
    drive = Drive()
    traj = paper_motion("y", duration_s=0.5, samples=101, profile="smooth")
    old = size_drive(mech, traj, drive)
    z = np.zeros((len(traj.t), 3))
    task = TaskTrajectory(traj.t, PoseMotion(z, traj.R, z, traj.omega, z, traj.omega_dot), "y")
    new = size_machine(
        machine,
        task,
        stepgen=drive.stepgen,
        safety_factor=drive.safety_factor,
        engine=PaperEngine(mech),  # type: ignore[arg-type]
    )
    for a, b in zip(old.axes, new.axes, strict=True):
        assert b.torque_margin == pytest.approx(a.torque_margin, rel=1e-9)
        assert b.step_utilisation == pytest.approx(a.step_utilisation, rel=1e-9)
        assert b.peak_effort == pytest.approx(a.peak_effort, rel=1e-9)


def _plans(mech, machine, limits, drive, name="xyz", grid=60):
    old = time_optimal(
        mech, path_from_spec(f"paper-{name}", 10.0, "smooth"), drive, limits=limits, grid=grid
    )
    eng = PaperEngine(mech)
    P, R = eng.home_pose()
    new = plan_machine(
        machine,
        paper_rotation(P, R, name, 10.0),
        limits=limits,
        grid=grid,
        engine=eng,  # type: ignore[arg-type]
        rail_viscous=drive.rail_viscous,
        rail_coulomb=drive.rail_coulomb,
    )
    return old, new


@pytest.mark.parametrize(("limits", "name"), [("drive", "xyz"), ("all", "x")])
def test_plan_duration_equals_the_machine_planners_without_rail_friction(
    mech, machine, limits, name
) -> None:
    old, new = _plans(mech, machine, limits, Drive(), name)
    assert float(new.t[-1]) == pytest.approx(old.optimal.duration, rel=1e-9)
    # the grid's speeds too, not only their sum (s' = sqrt(x))
    assert np.sqrt(new.x) == pytest.approx(old.optimal.s_dot, rel=1e-6, abs=1e-9)


@pytest.mark.parametrize(
    ("limits", "viscous", "coulomb"),
    [("drive", 0.0, 5.0), ("drive", 20.0, 0.0), ("all", 30.0, 3.0)],
)
def test_rail_friction_plans_equal_the_papers(mech, machine, limits, viscous, coulomb) -> None:
    """With rail friction (RailFrictionTorque) both planners give the same timing, and it is
    slower than the frictionless one where the motors bind (by 1.7e-4 relative at 5 N
    Coulomb on paper-xyz)."""
    drive = Drive(rail_viscous=viscous, rail_coulomb=coulomb)
    old, new = _plans(mech, machine, limits, drive, grid=200)
    free, _ = _plans(mech, machine, limits, Drive(), grid=200)
    assert float(new.t[-1]) == pytest.approx(old.optimal.duration, rel=1e-9)
    assert np.sqrt(new.x) == pytest.approx(old.optimal.s_dot, rel=1e-6, abs=1e-9)
    if limits == "drive":  # the motors bind: friction costs time
        assert float(new.t[-1]) > free.optimal.duration * (1.0 + 1e-5)
    else:  # the joint speed binds on paper-xyz: friction costs none
        assert float(new.t[-1]) == pytest.approx(free.optimal.duration, rel=1e-9)
    # the torque utilisation carries the friction too (the paper's from its sampled
    # pull-out table, the machine's from the curve: within a sample's drop)
    assert np.max(new.utilisation["torque"]) == pytest.approx(
        np.max(old.utilisation["torque"]), rel=1e-4
    )


def test_workspace_slice_uses_the_papers_evaluator(mech) -> None:
    """The machine path's A-B map classifies each pose as ``pm-pin workspace`` does."""
    eng = PaperEngine(mech)
    u = np.radians(np.arange(-40.0, 40.0 + 1e-9, 8.0))
    mp = map_slice(eng, Slice("A-B", ("A", "B"), u, u, np.zeros(3)))
    A, B = np.meshgrid(u, u, indexing="ij")
    T = np.stack([A.ravel(), B.ravel(), np.zeros(A.size)], axis=1)
    _, R = task_poses(eng, T)
    direct = LimitEvaluator(
        mech, WorkspaceLimits(max_type1_condition=1e4, max_type2_condition=1e4)
    ).evaluate(R)
    assert 0.1 < np.mean(direct.reason == 0) < 0.95  # a boundary crosses the slice
    assert np.mean(mp.cause == Cause.OK) == pytest.approx(np.mean(direct.reason == 0), rel=1e-9)


def _cli_plan(tmp_path, capsys, tag: str, *argv: str) -> tuple[dict, list[list[str]], str]:
    from pm_pin.cli import main

    out, gcode = tmp_path / f"{tag}.csv", tmp_path / f"{tag}.ngc"
    assert main(["plan", *argv, "--json", "--out", str(out), "--gcode", str(gcode)]) in (0, 1)
    res = json.loads(capsys.readouterr().out)
    return res, list(csv.reader(out.open())), gcode.read_text()


def _numbers_equal(a, b, where: str = "") -> None:
    """Every number of a and b equal to 1e-9 relative, every string equal."""
    if isinstance(a, dict):
        assert set(a) == set(b), where
        for k in a:
            _numbers_equal(a[k], b[k], f"{where}.{k}")
    elif isinstance(a, list):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _numbers_equal(x, y, f"{where}[{i}]")
    elif isinstance(a, str):
        try:
            fa, fb = float(a), float(b)
        except ValueError:
            assert a == b, where
        else:
            assert fb == pytest.approx(fa, rel=1e-9, abs=1e-12), where
    elif isinstance(a, float | int) and not isinstance(a, bool):
        assert b == pytest.approx(a, rel=1e-9, abs=1e-12), where
    else:
        assert a == b, where


@pytest.mark.parametrize(
    "argv",
    [
        ("--grid", "120"),
        ("--grid", "100", "--limits", "drive", "--rail-coulomb-n", "5", "--rail-viscous", "20"),
        ("--grid", "100", "--max-jerk-mm-s3", "4000", "--trajectory", "paper-x", "--simulate"),
    ],
)
def test_pm_pin_plan_on_the_machine_path_gives_todays_outputs(tmp_path, capsys, argv) -> None:
    """``pm-pin plan`` through the machine planner (the default PLANNER) against the
    paper's own planner (time_optimal) on the same arguments: the JSON (solver passes
    included), the CSV and the G-code equal to 1e-9."""
    from pm_pin.cli import plan as cli_plan

    assert cli_plan.PLANNER is not time_optimal
    new = _cli_plan(tmp_path, capsys, "new", *argv)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(cli_plan, "PLANNER", time_optimal)
        old = _cli_plan(tmp_path, capsys, "old", *argv)
    assert old[0]["solver_passes"] >= 1  # compared with the rest: the same stopping rule
    _numbers_equal(old[0], new[0], "json")
    _numbers_equal(old[1], new[1], "csv")
    assert len(old[1]) == int(argv[1]) + 1  # header and one row per grid point
    assert new[2] == old[2]  # the G-code text itself


@pytest.mark.parametrize(
    ("drive", "name"),
    [
        (Drive(rail_coulomb=5.0), "xyz"),
        (Drive(current_setting="rms"), "xyz"),
        (Drive(current_setting="rms"), "x"),
        (Drive(safety_factor=2.0), "xyz"),
        (Drive(), "x"),
    ],
    ids=["coulomb-5N", "rms-current", "rms-current-x", "safety-2", "default-x"],
)
def test_plan_paper_takes_every_drive_setting_to_the_machine_planner(mech, drive, name) -> None:
    """Each setting changes the paper's plan (against the default drive), and plan_paper
    gives the same duration as time_optimal with it. On paper-x at 200 points the
    machine planner's later passes would gain 3e-5; the paper's stopping rule
    (min_gain) stops both after the same passes."""
    from pm_pin.planning.paper_plan import plan_paper

    path = path_from_spec(f"paper-{name}", 10.0, "smooth")
    old = time_optimal(mech, path, drive, limits="drive", grid=200)
    if drive != Drive():
        base = time_optimal(mech, path, Drive(), limits="drive", grid=200)
        assert abs(old.duration / base.duration - 1.0) > 1e-5
    new = plan_paper(mech, path, drive, limits="drive", grid=200)
    assert new.duration == pytest.approx(old.duration, rel=1e-9)
    assert new.passes == old.passes
    np.testing.assert_allclose(new.x, old.x, rtol=1e-9, atol=1e-12 * float(np.max(old.x)))


def test_plan_paper_makes_the_papers_later_passes_where_they_gain(mech) -> None:
    """At 12 V on paper-x (100 points) the paper's planner re-picks its torque bands:
    its stopping rule (a later pass while it may gain 1e-4 of the duration) allows 4
    passes. plan_paper's stopping rule is that one, so it makes as many passes and
    finds the same timing; a looser rule would stop after the first."""
    from pm_pin.planning.paper_plan import plan_paper

    path = path_from_spec("paper-x", 10.0, "smooth")
    drive = Drive(supply_voltage=12.0)
    old = time_optimal(mech, path, drive, limits="drive", grid=100)
    assert old.passes >= 2  # the case this test is for: later passes that gain
    new = plan_paper(mech, path, drive, limits="drive", grid=100)
    assert new.passes == old.passes
    assert new.duration == pytest.approx(old.duration, rel=1e-9)


def test_outside_its_engine_nothing_touches_the_papers_mechanism() -> None:
    """At run time, not by names: a Mechanism that records every attribute read made
    from pm_pin code outside ``psus/`` and ``machine/engines.py`` goes through the paper's
    planner (``plan_paper`` with a jerk limit, ``time_optimal``), sizing, a jog, its
    G-code, the stepper simulation and a design study's metrics: none is recorded. The
    same probe sees a read made from a module of the package (the check can fail)."""
    import sys

    from pm_pin.drive.drive import Drive as PaperDrive
    from pm_pin.export.gcode import gcode_program
    from pm_pin.machine.simulation import simulate_drive
    from pm_pin.planning.jog import jog
    from pm_pin.planning.paper_plan import plan_paper
    from pm_pin.planning.path import paper_path
    from pm_pin.rotations import rotation_xyz
    from pm_pin.study.metrics import EvalContext
    from pm_pin.study.task import Task

    seen: list[tuple[str, int, str]] = []

    class Probe(Mechanism):
        def __getattribute__(self, name: str):  # any attribute
            f = sys._getframe(1)
            where = f.f_code.co_filename.replace("\\", "/")
            if "/pm_pin/" in where and not name.startswith("__"):
                rel = where.split("/pm_pin/", 1)[1]
                if not rel.startswith("psus/") and rel != "machine/engines.py":
                    seen.append((rel, f.f_lineno, name))
            return object.__getattribute__(self, name)

    probe = Probe()
    plan = plan_paper(probe, paper_path("xyz"), grid=60, max_jerk=20.0)
    time_optimal(probe, paper_path("x"), grid=40)
    size_drive(probe, paper_motion("xyz", samples=101))
    jog(probe, np.eye(3), rotation_xyz(0.05, 0.02, 0.0), samples=20)
    gcode_program(plan.timing, probe)
    simulate_drive(probe, lambda t: np.full(3, 0.1), 0.004)
    ctx = EvalContext(probe, Task(), PaperDrive())
    _ = ctx.tilt_cone, ctx.torsion
    assert seen == [], seen[:10]
    # the probe itself: a read made from code filed under planning/ is recorded
    eval(compile("probe.params", "src/pm_pin/planning/any.py", "eval"), {"probe": probe})
    assert seen == [("planning/any.py", 1, "params")]
