"""``pm-pin size``: stepper and lead-screw sizing along a motion."""

from __future__ import annotations

import argparse
import json

from pm_pin.cli._common import (
    Parser,
    UsageError,
    add_drive_flags,
    add_motion_flags,
    add_params_flag,
    drive_from_args,
    load_mechanism,
    motion_from_args,
    number,
    output_file,
    wrote,
)
from pm_pin.trajectory import RATE_ERROR_MAX, RATE_ERROR_WARN, check_rates


def _cmd_size(args: argparse.Namespace) -> int:
    from pm_pin.machine.sizing import plot_sizing, size_drive
    from pm_pin.psus.mechanism import Mechanism

    if args.plot:
        output_file(args.plot, "--plot")
    mech = load_mechanism(args)
    if args.payload_kg is not None:
        mech = Mechanism(mech.params.replace(payload_mass=args.payload_kg))
    drive = drive_from_args(args)
    traj = motion_from_args(args)
    try:
        check_rates(traj, args.max_rate_error_percent / 100)
    except ValueError as exc:
        raise UsageError(f"{exc} (or allow it with --max-rate-error-percent)") from None
    report = size_drive(mech, traj, drive, max_rate_error=None)
    if args.plot:
        plot_sizing(report, args.plot)
        wrote("size", args.plot, "torque-speed plot")
    if args.json:
        print(json.dumps(report.to_dict()))
    else:
        print(report.table())
        print(
            "PASS: every axis has torque and step-rate margin"
            if report.passed
            else "FAIL: "
            + "; ".join(f"axis {a.axis}: {a.binding}" for a in report.axes if not a.passed)
        )
    return 0 if report.passed else 1


def register(sub: argparse._SubParsersAction[Parser]) -> None:
    """Add this module's commands to the ``pm-pin`` parser."""
    p = sub.add_parser(
        "size", help="stepper and lead-screw sizing along a motion (exit 1 if it fails)"
    )
    add_motion_flags(p)
    add_drive_flags(p)
    p.add_argument(
        "--payload-kg", type=number(0.0, 1e4), help="payload mass [kg] (default: params)"
    )
    p.add_argument(
        "--max-rate-error-percent",
        type=number(0.0, 1000.0),
        default=100 * RATE_ERROR_MAX,
        help="a CSV trajectory without rate columns: the largest estimated error of the "
        f"rates taken from its angles [%%] ({100 * RATE_ERROR_MAX:g}; warns above "
        f"{100 * RATE_ERROR_WARN:g})",
    )
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.add_argument("--plot", metavar="FILE", help="torque-speed curve with the demand (PNG)")
    add_params_flag(p)
    p.set_defaults(func=_cmd_size)
