"""``pm-pin machine workspace MACHINE.toml``: the reachable task space, slice by slice.

The slices follow the task letters (:func:`pm_pin.machine.workspace.default_slices`):
X-Y at several heights for X Y Z, the X-Y plane for X Y, A-B at home for A B C,
X-Y and A-B at home for X Y Z A B C. Each point is classified by the first
limit it meets (no assembly, actuator range, joint limit, type I / type II
singularity). The map is estimated first (a few points timed) and refused past
``--max-time-s`` or ``--max-memory-mib`` with the estimate. Exit status: 0, or 2
for bad input (including a map over the budget).

With ``--orientations`` (a task with A B C) it also searches the orientation
workspace at the home position (:mod:`pm_pin.machine.orientations`): the tilt
cone, the torsion range at zero tilt, and over a grid in azimuth, tilt and torsion
the SO(3)-weighted reachable fraction, GCI, condition numbers and causes, with the
polar plot (``--orientation-plot``). ``pm-pin workspace`` is that search on the
paper's engine (:func:`orientation_run`, :func:`print_orientations`).
"""

from __future__ import annotations

import argparse
import json
import math
from typing import TYPE_CHECKING

from pm_pin.cli._common import Parser, UsageError, finite, number, output_file, status, wrote

if TYPE_CHECKING:  # pragma: no cover
    from pm_pin.machine.engines import ChainEngine, PaperEngine
    from pm_pin.orientation_workspace import OrientationEvaluator, WorkspaceSummary


def orientation_run(
    engine: ChainEngine | PaperEngine,
    evaluator: OrientationEvaluator,
    resolution_deg: float,
    ray_step_deg: float,
    progress: bool,
    max_bytes: int | None,
    plot: str | None,
) -> WorkspaceSummary:
    """The orientation searches of ``engine``'s machine with ``evaluator``, and their polar
    plot to ``plot`` (PNG) if given: what ``--orientations`` and ``pm-pin workspace`` run."""
    from pm_pin.machine.orientations import orientation_summary
    from pm_pin.orientation_workspace import plot_workspace

    summary = orientation_summary(
        engine,
        resolution_deg=resolution_deg,
        ray_step_deg=ray_step_deg,
        progress=progress,
        max_bytes=max_bytes,
        evaluator=evaluator,
    )
    if plot:
        plot_workspace(summary, plot)
    return summary


def print_orientations(summary: WorkspaceSummary, title: str) -> None:
    """The orientation searches in five lines (``pm-pin workspace``'s text)."""
    lo, hi = summary["torsion_range_deg"]
    c_lo, c_hi = summary["torsion_limit_causes"]
    gci = "none reachable" if summary["gci"] is None else f"{summary['gci']:.4f}"
    print(f"Orientation workspace of {title}")
    print(
        f"  tilt cone (every azimuth, zero torsion): {summary['tilt_cone_deg']:.2f} deg, "
        f"limited by {summary['tilt_cone_cause']}"
    )
    print(f"  torsion range at zero tilt: [{lo:.2f}, {hi:.2f}] deg, limited by {c_lo} / {c_hi}")
    print(f"  reachable fraction of the box (SO(3) volume): {summary['reachable_fraction']:.4f}")
    print(f"  global conditioning index (GCI): {gci}")


def _cmd_workspace(args: argparse.Namespace) -> int:
    from pm_pin.machine import workspace as ws
    from pm_pin.machine.engines import ChainEngine
    from pm_pin.machine.model import Machine
    from pm_pin.machine.orientations import estimate_seconds, orientation_evaluator

    if args.plot:
        output_file(args.plot, "--plot")
    if args.orientation_plot:
        if not args.orientations:
            raise UsageError("--orientation-plot needs --orientations")
        output_file(args.orientation_plot, "--orientation-plot")
    m = Machine.load(args.machine)
    eng = ChainEngine(m)
    ev = None
    if args.orientations:
        if not {"A", "B", "C"} <= set(m.task):
            raise UsageError(
                f"--orientations needs a task with A B C; {m.name}'s is {' '.join(m.task)}"
            )
        ev = orientation_evaluator(eng, args.max_condition)
    levels = tuple(v * 1e-3 for v in finite(args.levels_mm, "--levels-mm"))
    slices = ws.default_slices(
        eng,
        span=args.span_mm * 1e-3,
        step=args.step_mm * 1e-3,
        span_angle=math.radians(args.span_deg),
        step_angle=math.radians(args.step_deg),
        levels=levels,
    )
    est = ws.estimate(eng, slices)
    if est.bytes > args.max_memory_mib * 2**20:
        raise UsageError(
            f"the map needs more than --max-memory-mib {args.max_memory_mib:g}: {est.text()}"
        )
    if est.seconds > args.max_time_s:
        raise UsageError(
            f"the map would take longer than --max-time-s {args.max_time_s:g}: {est.text()}; "
            "raise --max-time-s to run it anyway, or coarsen --step-mm / --step-deg"
        )
    if ev is not None:
        n_or, t_or = estimate_seconds(ev, args.orientation_resolution_deg, args.ray_step_deg)
        if est.seconds + t_or > args.max_time_s:
            raise UsageError(
                f"the map and the orientation searches would take longer than --max-time-s "
                f"{args.max_time_s:g}: {est.text()}, and {n_or} orientations, about "
                f"{t_or:.1f} s; raise --max-time-s, or coarsen --orientation-resolution-deg / "
                "--ray-step-deg"
            )
        if t_or > 10.0:
            status("machine workspace", f"{n_or} orientations, about {t_or:.1f} s (measured)")
    if est.seconds > 10.0:
        status("machine workspace", est.text())
    maps = [ws.map_slice(eng, s, args.max_condition) for s in slices]
    out = ws.summary(eng, maps)
    out["max_condition"] = args.max_condition
    orient = None
    if ev is not None:
        orient = orientation_run(
            eng,
            ev,
            args.orientation_resolution_deg,
            args.ray_step_deg,
            not args.no_progress,
            int(args.max_memory_mib * 2**20),
            args.orientation_plot,
        )
        out["orientations"] = dict(orient)
    if args.plot:
        ws.plot(maps, args.plot, f"{m.name}: reachable task space and its limits")
    if args.json:
        print(json.dumps(out))
    else:
        print(f"{m.name}: workspace of {' '.join(m.task)} ({len(maps)} slices)")
        for row in out["slices"]:
            area = next(v for k, v in row.items() if k.startswith("reachable_area"))
            unit = "deg^2" if row["axes"][0] in "ABC" else "mm^2"
            causes = ", ".join(f"{k} {v:.0%}" for k, v in row["boundary_causes"].items())
            print(
                f"  {row['name']}: {area:.6g} {unit} reachable "
                f"({row['reachable_fraction']:.1%} of {row['points']} points); "
                f"boundary limited by {causes or 'the box edge'}"
            )
        if "volume_mm3" in out:
            lo, hi = out["volume_z_range_mm"]
            print(f"  volume between Z = {lo:g} and {hi:g} mm: {out['volume_mm3']:.6g} mm^3")
        if orient is not None:
            print_orientations(orient, f"{m.name} at its home position")
    if args.plot:
        wrote("machine workspace", args.plot, "slices coloured by limiting cause")
    if args.orientation_plot:
        wrote("machine workspace", args.orientation_plot, "polar tilt map and torsion plot")
    return 0


def register(msub: argparse._SubParsersAction[Parser]) -> None:
    """Add ``workspace`` to ``pm-pin machine``'s sub-commands."""
    p = msub.add_parser(
        "workspace", help="the reachable task space in slices, with the cause at each boundary"
    )
    p.add_argument("machine", metavar="MACHINE.toml", help="the machine file")
    p.add_argument(
        "--span-mm",
        type=number(0.0, 1e4, lo_open=True),
        default=150.0,
        help="half-width of the position slices about home [mm] (150)",
    )
    p.add_argument(
        "--step-mm",
        type=number(0.01, 1e3),
        default=5.0,
        help="grid step of the position slices [mm] (5)",
    )
    p.add_argument(
        "--span-deg",
        type=number(0.0, 180.0, lo_open=True),
        default=40.0,
        help="half-width of the orientation slices about home [deg] (40)",
    )
    p.add_argument(
        "--step-deg",
        type=number(0.01, 90.0),
        default=1.0,
        help="grid step of the orientation slices [deg] (1)",
    )
    p.add_argument(
        "--levels-mm",
        nargs="+",
        type=float,
        default=[-100.0, -50.0, 0.0, 50.0, 100.0],
        help="X Y Z machines: heights of the X-Y slices about home Z [mm] (-100 -50 0 50 100)",
    )
    p.add_argument(
        "--max-condition",
        type=number(1.0),
        default=1e4,
        help="type I / type II condition-number threshold (1e4: [G; J] mixes m and rad)",
    )
    p.add_argument(
        "--max-time-s",
        type=number(0.0, lo_open=True),
        default=600.0,
        help="time budget [s] (600): a map estimated to take longer is refused with the estimate",
    )
    p.add_argument(
        "--max-memory-mib",
        type=number(1.0, 1e7),
        default=2048.0,
        help="memory budget [MiB] (2048)",
    )
    p.add_argument(
        "--orientations",
        action="store_true",
        help="also search the orientation workspace at the home position (a task with A B "
        "C): tilt cone and torsion range (bisected rays), and over a grid in azimuth, tilt "
        "and torsion the SO(3)-weighted reachable fraction, GCI, condition numbers and "
        "causes, as `pm-pin workspace` does for the paper (JSON key 'orientations')",
    )
    p.add_argument(
        "--orientation-resolution-deg",
        type=number(0.0, 10.0, lo_open=True),
        default=5.0,
        help="--orientations: grid step of the azimuth-tilt-torsion map [deg] (5; at most 10)",
    )
    p.add_argument(
        "--ray-step-deg",
        type=number(0.0, 10.0, lo_open=True),
        default=1.0,
        help="--orientations: scan step of the tilt and torsion rays before bisection [deg] (1)",
    )
    p.add_argument(
        "--orientation-plot",
        metavar="FILE",
        help="--orientations: the polar tilt map and torsion plot (PNG)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.add_argument("--plot", metavar="FILE", help="one panel per slice, colour per cause (PNG)")
    p.set_defaults(func=_cmd_workspace)
