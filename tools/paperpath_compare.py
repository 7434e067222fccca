"""How far the paper's commands are from the machine path on the paper's machine.

Runs ``pm-pin size``, ``plan`` and ``workspace``'s library calls (the paper's own
path) and the same questions through the machine path
(:class:`~pm_pin.machine.engines.PaperEngine` with ``machines/psus_paper``),
and prints each number of both with their relative difference.

    PYTHONPATH=src python tools/paperpath_compare.py [--grid N] [--resolution-deg X]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def rel(a: float, b: float) -> float:
    """|a - b| / max(|a|, |b|) (0 when both are 0)."""
    den = max(abs(a), abs(b))
    return 0.0 if den == 0 else abs(a - b) / den


def row(name: str, old: float, new: float) -> None:
    print(f"  {name:<44}{old:>16.9g}{new:>16.9g}{rel(old, new):>12.2e}")


def compare_size() -> None:
    from pm_pin.drive import Drive
    from pm_pin.machine.engines import PaperEngine
    from pm_pin.machine.model import Machine
    from pm_pin.machine.moves import TaskTrajectory
    from pm_pin.machine.protocol import PoseMotion
    from pm_pin.machine.size import size_machine
    from pm_pin.machine.sizing import size_drive
    from pm_pin.psus.mechanism import Mechanism
    from pm_pin.trajectory import paper_motion

    mech, drive = Mechanism(), Drive()
    traj = paper_motion("xyz", profile="smooth")
    old = size_drive(mech, traj, drive)
    m = Machine.load(ROOT / "machines/psus_paper/psus_paper.toml")
    z = np.zeros((len(traj.t), 3))
    task = TaskTrajectory(traj.t, PoseMotion(z, traj.R, z, traj.omega, z, traj.omega_dot), "xyz")
    new = size_machine(
        m,
        task,
        stepgen=drive.stepgen,
        safety_factor=drive.safety_factor,
        engine=PaperEngine(mech),  # type: ignore[arg-type]
    )
    print("size (paper-xyz, smooth): size_drive vs size_machine on PaperEngine + psus_paper")
    for a, b in zip(old.axes, new.axes, strict=True):
        row(f"axis {a.axis} torque margin", a.torque_margin, b.torque_margin)
        row(f"axis {a.axis} peak force N", a.peak_effort, b.peak_effort)


def compare_plan(grid: int, limits: str, coulomb_N: float = 0.0) -> None:
    from pm_pin.drive import Drive
    from pm_pin.machine.engines import PaperEngine
    from pm_pin.machine.model import Machine
    from pm_pin.machine.moves import paper_rotation
    from pm_pin.planning import time_optimal
    from pm_pin.planning.machine_topp import plan_machine
    from pm_pin.planning.path import path_from_spec
    from pm_pin.psus.mechanism import Mechanism

    mech = Mechanism()
    t0 = time.perf_counter()
    path = path_from_spec("paper-xyz", 10.0, "smooth")
    drive = Drive(rail_coulomb=coulomb_N)
    old = time_optimal(mech, path, drive, limits=limits, grid=grid)  # type: ignore[arg-type]
    t_old = time.perf_counter() - t0
    m = Machine.load(ROOT / "machines/psus_paper/psus_paper.toml")
    eng = PaperEngine(mech)
    P, R = eng.home_pose()
    t0 = time.perf_counter()
    new = plan_machine(
        m,
        paper_rotation(P, R, "xyz", 10.0),
        limits=limits,
        grid=grid,
        engine=eng,  # type: ignore[arg-type]
        rail_coulomb=coulomb_N,
    )
    t_new = time.perf_counter() - t0
    print(
        f"plan (paper-xyz, grid {grid}, limits {limits}, rail Coulomb {coulomb_N:g} N): "
        f"time_optimal {t_old:.2f} s vs "
        f"plan_machine on PaperEngine {t_new:.2f} s"
    )
    row("duration s", float(old.duration), float(new.t[-1]))
    row("passes", float(old.passes), float(new.passes))


def compare_workspace(res_deg: float) -> None:
    from pm_pin.machine.engines import PaperEngine
    from pm_pin.machine.workspace import Cause, Slice, map_slice
    from pm_pin.psus.mechanism import Mechanism
    from pm_pin.psus.workspace import LimitEvaluator, WorkspaceLimits, workspace_summary

    mech = Mechanism()
    old = workspace_summary(mech, resolution_deg=res_deg, progress=False)
    print(
        f"workspace (resolution {res_deg:g} deg): the paper's summary; the machine path's A-B map"
    )
    for k in ("tilt_cone_deg", "reachable_fraction", "gci"):
        print(f"  {k:<44}{old[k]!s:>16}{'(no such output)':>28}")
    eng = PaperEngine(mech)
    u = np.radians(np.arange(-40.0, 40.0 + 1e-9, res_deg))
    sl = Slice("A-B", ("A", "B"), u, u, np.zeros(3))
    mp = map_slice(eng, sl)
    from pm_pin.machine.workspace import task_poses

    T = np.stack(np.meshgrid(u, u, indexing="ij"), -1)
    T = np.concatenate([T.reshape(-1, 2), np.zeros((T.size // 2, 1))], axis=1)
    _, Rs = task_poses(eng, T)
    ev = LimitEvaluator(mech, WorkspaceLimits(max_type1_condition=1e4, max_type2_condition=1e4))
    direct = ev.evaluate(Rs)
    ok_old = float(np.mean(direct.reason == 0))
    row(
        "A-B slice reachable fraction (same evaluator)",
        ok_old,
        float(np.mean(mp.cause == Cause.OK)),
    )


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--grid", type=int, default=200)
    p.add_argument("--resolution-deg", type=float, default=4.0)
    a = p.parse_args(argv)
    print(f"  {'quantity':<44}{'paper path':>16}{'machine path':>16}{'rel diff':>12}")
    compare_size()
    compare_plan(a.grid, "drive")
    compare_plan(a.grid, "all")
    compare_plan(a.grid, "drive", 5.0)
    compare_workspace(a.resolution_deg)
    return 0


if __name__ == "__main__":
    sys.exit(main())
