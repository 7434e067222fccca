"""``pm-pin workspace``: tilt cone, torsion range and conditioning.

A thin alias of ``pm-pin machine workspace --orientations`` on the paper's machine:
the mechanism of ``--params`` as the machine path's engine
(:class:`~pm_pin.machine.engines.PaperEngine`), whose evaluator is the paper's
:class:`~pm_pin.psus.workspace.LimitEvaluator` with the flags' limits, through the
same searches and printing (:func:`pm_pin.cli.machine_workspace.orientation_run`),
at the paper's ray step (0.25 deg). Its outputs are those of
``workspace_summary(Mechanism(params), ...)``.
"""

from __future__ import annotations

import argparse
import json
import math

from pm_pin.cli._common import (
    Parser,
    UsageError,
    add_params_flag,
    load_mechanism,
    number,
    output_file,
    status,
    wrote,
)

#: The paper's scan step of the rays before bisection [deg].
PAPER_RAY_STEP_DEG = 0.25


def _cmd_workspace(args: argparse.Namespace) -> int:
    from pm_pin.cli.machine_workspace import orientation_run, print_orientations
    from pm_pin.machine.engines import PaperEngine
    from pm_pin.psus.workspace import WorkspaceLimits, estimate_scan

    if args.plot:
        output_file(args.plot, "--plot")
    mech = load_mechanism(args)
    est = estimate_scan(math.radians(args.resolution_deg))
    budget = int(args.max_memory_mib * 2**20)
    if est.digest_bytes + est.block_bytes > budget:
        raise UsageError(
            f"--resolution-deg {args.resolution_deg:g} needs more than --max-memory-mib "
            f"{args.max_memory_mib:g}: {est.text()}"
        )
    if est.seconds > args.max_time_s:
        raise UsageError(
            f"--resolution-deg {args.resolution_deg:g} would take longer than --max-time-s "
            f"{args.max_time_s:g}: {est.text()}; raise --max-time-s to run it anyway"
        )
    if est.seconds > 10.0:
        status("workspace", est.text())
    limits = WorkspaceLimits(
        rail_margin=args.rail_margin_mm * 1e-3,
        u_joint_max=math.radians(args.u_joint_max_deg),
        s_joint_max=math.radians(args.s_joint_max_deg),
        strut_diameter=args.strut_diameter_mm * 1e-3,
        max_type1_condition=args.max_condition,
        max_type2_condition=args.max_condition,
    )
    engine = PaperEngine(mech)
    summary = orientation_run(
        engine,
        engine.orientation_evaluator(limits),
        args.resolution_deg,
        PAPER_RAY_STEP_DEG,
        not args.no_progress,
        budget,
        args.plot,
    )
    if args.json:
        print(json.dumps(summary))
    else:
        print_orientations(summary, repr(mech))
    if args.plot:
        wrote("workspace", args.plot, "polar tilt map and torsion plot")
    return 0


def register(sub: argparse._SubParsersAction[Parser]) -> None:
    """Add this module's commands to the ``pm-pin`` parser."""
    p = sub.add_parser(
        "workspace",
        help="orientation workspace: tilt cone, torsion range, conditioning",
        description="The paper's orientation workspace: tilt cone and torsion range (bisected "
        "rays), and over a grid in azimuth, tilt and torsion the SO(3)-weighted reachable "
        "fraction, GCI and condition numbers. Any machine whose task has A B C gets the same "
        "searches from `pm-pin machine workspace MACHINE.toml --orientations`; this command "
        "runs them on the paper's closed form. The task-grid slices of any machine (A-B "
        "slices for this one) are `pm-pin machine workspace "
        "machines/psus_paper/psus_paper.toml`.",
    )
    p.add_argument(
        "--resolution-deg",
        type=number(0.0, 10.0, lo_open=True),
        default=1.0,
        help="map grid step [deg] (1; at most 10: a coarser grid misses whole regions)",
    )
    p.add_argument(
        "--max-memory-mib",
        type=number(16.0, 1e7),
        default=2048.0,
        help="memory budget of the scan [MiB] (2048): a finer grid is refused with the estimate",
    )
    p.add_argument(
        "--max-time-s",
        type=number(0.0, lo_open=True),
        default=600.0,
        help="time budget of the scan [s] (600): a grid estimated to take longer is refused "
        "with the estimate",
    )
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.add_argument("--plot", metavar="FILE", help="write the polar tilt map and torsion plot (PNG)")
    p.add_argument(
        "--rail-margin-mm",
        type=number(0.0, 1000.0),
        default=0.0,
        help="free travel kept at each rail end [mm] (0)",
    )
    p.add_argument(
        "--u-joint-max-deg",
        type=number(0.0, 180.0),
        default=45.0,
        help="cone half-angle of the universal joints at the platform [deg] (45)",
    )
    p.add_argument(
        "--s-joint-max-deg",
        type=number(0.0, 180.0),
        default=30.0,
        help="cone half-angle of the spherical joints at the sliders [deg] (30)",
    )
    p.add_argument(
        "--strut-diameter-mm",
        type=number(0.0, 1000.0),
        default=30.0,
        help="central strut diameter for the rod-strut clearance [mm] (30, as described)",
    )
    p.add_argument(
        "--max-condition",
        type=number(1.0),
        default=100.0,
        help="type I / type II condition-number threshold (100)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    add_params_flag(p)
    p.set_defaults(func=_cmd_workspace)
