"""``pm-pin machine workspace MACHINE.toml``: the reachable task space, slice by slice.

The slices follow the task letters (:func:`pm_pin.machine.workspace.default_slices`):
X-Y at several heights for X Y Z, the X-Y plane for X Y, A-B at home for A B C,
X-Y and A-B at home for X Y Z A B C. Each point is classified by the first
limit it meets (no assembly, actuator range, joint limit, type I / type II
singularity). The map is estimated first (a few points timed) and refused past
``--max-time-s`` or ``--max-memory-mib`` with the estimate. Exit status: 0, or 2
for bad input (including a map over the budget).
"""

from __future__ import annotations

import argparse
import json
import math

from pm_pin.cli._common import Parser, UsageError, finite, number, output_file, status, wrote


def _cmd_workspace(args: argparse.Namespace) -> int:
    from pm_pin.machine import workspace as ws
    from pm_pin.machine.engines import ChainEngine
    from pm_pin.machine.model import Machine

    if args.plot:
        output_file(args.plot, "--plot")
    m = Machine.load(args.machine)
    eng = ChainEngine(m)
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
    if est.seconds > 10.0:
        status("machine workspace", est.text())
    maps = [ws.map_slice(eng, s, args.max_condition) for s in slices]
    out = ws.summary(eng, maps)
    out["max_condition"] = args.max_condition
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
    if args.plot:
        wrote("machine workspace", args.plot, "slices coloured by limiting cause")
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
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.add_argument("--plot", metavar="FILE", help="one panel per slice, colour per cause (PNG)")
    p.set_defaults(func=_cmd_workspace)
