"""Any-machine benchmark (issue 24): sizing and planning on the chain engine, with its floor.

Prints, from one run (medians of a few repeats, one thread; the machine is shared,
so compare ratios): sizing a 1000-sample move of the hexapod (goal <= 100 ms)
next to the bare chain IK of the same 1000 poses (one ``ik_batch`` call of the
compiled core, each from the last); a 200-point plan of the delta's helix and
the hexapod's line (goal <= 100 ms) next to the IK of its 200 grid poses; a
workspace map of ~10^5 task points (the delta's X-Y slice at home Z, 1 mm grid;
goal <= 5 s) next to its compiled grid walk alone (``CoreChain.ik_grid``: the
same Newton solves, nothing measured), and the paper's A-B slice of 10^5 points
through the closed form.

Measured (r3-speed, 2-core machine at load ~1-2): sizing 76 ms, of which the
IK is 7-13 ms, the stacked joint states ~20 ms, the drives' own sizing
(``drive.axis_sizing``: the step schedules) 23-25 ms; plans 48-53 ms (the
delta's helix, the hexapod's line). The delta's 10^5-point map: 9-10 s with the
measures from Pinocchio point by point; with [G; J] and the signs and solves in
the compiled core (``system_batch``, ``square_measures``) and the cheaper Newton
steps of the walk, about 5.3 s of CPU time (measured at load 10-12, where wall
times mean little): the walk 2.8-3.2 s (its ~39000 points out of reach each take
the 20 Newton steps the map allows before they count as unreachable), the
measures ~2 s, most of it the stacked SVDs of the condition numbers (numpy's,
0.9 + 0.6 s CPU; the core's one-sided Jacobi, ``singular_values``, is 1.3-1.6x that
on these 15 x 15 and 12 x 12 systems and runs only the dexterity's 3 x 3 SVDs: 0.04 s
vs 0.11 s). At load 8-11 a whole map measured 22-25 s wall for 6.8-7.5 s CPU.
Three runs of this script at load 1.7-2.1 (the merged tree, nothing else in the
foreground): sizing 64-69 ms (bare IK 5-6 ms), plans 35-38 ms and 46-49 ms, the map
4.3-4.5 s (its walk alone 2.5-2.6 s), the paper's slice 0.38-0.40 s. Before:
313 ms, 182-256 ms and 92 s.

    python benchmarks/machine.py
"""

from __future__ import annotations

import time
from pathlib import Path

import _bench  # first: it pins BLAS to one thread before numpy loads
import numpy as np

from pm_pin.machine.engines import ChainEngine
from pm_pin.machine.model import Machine
from pm_pin.machine.moves import path_from_word
from pm_pin.machine.size import size_machine
from pm_pin.planning.machine_topp import plan_machine

ROOT = Path(__file__).resolve().parents[1] / "machines"


def _median(f, repeats: int = 3) -> float:  # type: ignore[no-untyped-def]
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        f()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def _ik_floor(m: Machine, poses) -> float:  # type: ignore[no-untyped-def]
    return _median(lambda: ChainEngine(m).ik_poses(poses.position, poses.R))


def main() -> None:
    _ = _bench
    hexa = Machine.load(ROOT / "hexapod" / "hexapod.toml")
    p0, R0 = hexa.task_to_pose(hexa.home_task)
    traj = path_from_word("line", hexa.task, p0, R0).timed(1.0, 1000)
    t_size = _median(lambda: size_machine(hexa, traj))
    floor = _ik_floor(hexa, traj.poses)
    print(
        f"hexapod: sizing 1000 samples {t_size * 1e3:.0f} ms (goal 100); bare chain IK of "
        f"the same poses {floor * 1e3:.0f} ms ({t_size / floor:.2f} x)"
    )
    for name, word in (("kossel_delta", "helix"), ("hexapod", "line")):
        m = Machine.load(ROOT / name / f"{name}.toml")
        p0, R0 = m.task_to_pose(m.home_task)
        path = path_from_word(word, m.task, p0, R0)
        t_plan = _median(lambda m=m, path=path: plan_machine(m, path, grid=200))
        pp = path.evaluate(np.linspace(0.0, 1.0, 200))
        floor = _median(lambda m=m, pp=pp: ChainEngine(m).ik_poses(pp.position, pp.R))
        print(
            f"{name}: 200-point plan of the {word} {t_plan * 1e3:.0f} ms (goal 100); bare "
            f"chain IK of its grid {floor * 1e3:.0f} ms ({t_plan / floor:.2f} x)"
        )


def workspace() -> None:
    """The 10^5-point maps (run once each: they are long on the chain engine)."""
    import math

    from pm_pin.machine import workspace as ws
    from pm_pin.machine.engines import PaperEngine
    from pm_pin.psus.mechanism import Mechanism

    delta = ChainEngine(Machine.load(ROOT / "kossel_delta" / "kossel_delta.toml"))
    sl = ws.default_slices(delta, span=0.16, step=0.001, levels=(0.0,))[0]
    t0 = time.perf_counter()
    ws.map_slice(delta, sl)
    t_map = time.perf_counter() - t0
    # the floor: the compiled grid walk alone (the same Newton solves, nothing measured)
    P, R = ws.task_poses(delta, ws._slice_task(delta, sl).reshape(-1, 3))
    shape = (len(sl.v), len(sl.u))
    t0 = time.perf_counter()
    solved = delta.solve_grid(P.reshape(*shape, 3), R.reshape(*shape, 3, 3))
    t_newton = time.perf_counter() - t0
    n_ok = -1 if solved is None else int(solved.sum())
    print(
        f"kossel_delta: workspace map of {sl.n_points} task points {t_map:.1f} s (goal 5); "
        f"its grid's Newton walk alone ({n_ok} solved) {t_newton:.1f} s"
    )
    paper = PaperEngine(Mechanism())
    sl = ws.default_slices(paper, span_angle=math.radians(40.0), step_angle=math.radians(0.253))[0]
    t_p = _median(lambda: ws.map_slice(paper, sl, 100.0))
    print(f"psus (closed form): workspace map of {sl.n_points} task points {t_p:.2f} s")


if __name__ == "__main__":
    main()
    workspace()
