"""``pm-pin export``: URDF + closure YAML, MJCF, LinuxCNC configuration."""

from __future__ import annotations

import argparse

from pm_pin.cli._common import (
    Parser,
    UsageError,
    add_drive_flags,
    add_params_flag,
    drive_from_args,
    load_mechanism,
    number,
    output_file,
    output_folder,
    status,
    wrote,
)


def _cmd_export_urdf(args: argparse.Namespace) -> int:
    from pm_pin.drive import joint_limits, standstill_force
    from pm_pin.psus.description import closure_yaml, urdf_string, write_description
    from pm_pin.psus.model import PsusModel

    created = output_folder(args.dir, "DIR")
    mech = load_mechanism(args)
    drive = drive_from_args(args)
    # the sliders' velocity and effort limits: the drive's, as the LinuxCNC export's
    velocity, effort = joint_limits(drive).max_velocity, standstill_force(drive)
    # what we write must load and close at home: check before writing
    PsusModel.from_strings(urdf_string(mech.params, velocity, effort), closure_yaml(mech.params))
    urdf, yaml = write_description(mech.params, args.dir, velocity, effort)
    if created:
        status("export urdf", f"created folder {args.dir}")
    wrote(
        "export urdf",
        urdf,
        f"plain URDF, the spanning tree; slider limits {velocity * 1e3:.1f} mm/s, "
        f"{effort:.1f} N from the drive",
    )
    wrote("export urdf", yaml, "loop closures and home configuration")
    return 0


def _cmd_export_mjcf(args: argparse.Namespace) -> int:
    from pm_pin.export.mjcf import write_mjcf

    output_file(args.file, "FILE")
    mech = load_mechanism(args)
    path = write_mjcf(mech.params, args.file, actuator=args.actuator)
    wrote(
        "export mjcf",
        path,
        f"MJCF: same bodies, closures as <connect> equalities, {args.actuator} "
        "actuators on the sliders",
    )
    return 0


def _cmd_export_linuxcnc(args: argparse.Namespace) -> int:
    from pm_pin.export.linuxcnc import write_linuxcnc_config

    created = output_folder(args.dir, "DIR")
    mech = load_mechanism(args)
    drive = drive_from_args(args)
    if args.min_ferror_mm > args.ferror_mm:
        raise UsageError(
            f"--min-ferror-mm {args.min_ferror_mm:g} must not exceed --ferror-mm {args.ferror_mm:g}"
        )
    paths = write_linuxcnc_config(
        args.dir,
        mech.params,
        drive,
        ferror_mm=args.ferror_mm,
        min_ferror_mm=args.min_ferror_mm,
    )
    if created:
        status("export linuxcnc", f"created folder {args.dir}")
    for p in paths:
        wrote("export linuxcnc", p)
    comp = next((p for p in paths if p.suffix == ".comp"), None)
    ini = next((p for p in paths if p.suffix == ".ini"), None)
    print(f"next: sudo halcompile --install {comp} && linuxcnc {ini}")
    return 0


def register(sub: argparse._SubParsersAction[Parser]) -> None:
    """Add this module's commands to the ``pm-pin`` parser."""
    p = sub.add_parser("export", help="write the mechanism for other tools")
    export = p.add_subparsers(dest="format", metavar="FORMAT", parser_class=Parser)
    export.required = True
    e = export.add_parser("urdf", help="plain URDF (spanning tree) + closure YAML")
    e.add_argument("dir", metavar="DIR", help="output folder (created if missing, and said so)")
    add_params_flag(e)
    add_drive_flags(e, full=False)
    e.set_defaults(func=_cmd_export_urdf)
    e = export.add_parser("linuxcnc", help="LinuxCNC 2.9 configuration and kinematics component")
    e.add_argument("dir", metavar="DIR", help="output folder (created if missing, and said so)")
    add_drive_flags(e, full=False)
    e.add_argument(
        "--ferror-mm",
        type=number(0.0, 1000.0, lo_open=True),
        default=1.0,
        help="following-error limit at full speed [mm] (1, right for a PREEMPT_RT host): tight "
        "catches a stalled motor or a lost step early; without PREEMPT_RT the threads stall "
        "now and then and the command runs ahead of the steps: for simulation only, set this "
        "and --min-ferror-mm to the joint speed times the longest stall (80 for 1 s, see "
        "docs/linuxcnc.md)",
    )
    e.add_argument(
        "--min-ferror-mm",
        type=number(0.0, 1000.0, lo_open=True),
        default=0.25,
        help="following-error limit at rest [mm] (0.25; at most --ferror-mm)",
    )
    add_params_flag(e)
    e.set_defaults(func=_cmd_export_linuxcnc)
    e = export.add_parser("mjcf", help="MJCF model for MuJoCo (the second engine)")
    e.add_argument("file", metavar="FILE", help="output .xml file")
    e.add_argument(
        "--actuator",
        choices=("motor", "position"),
        default="motor",
        help="slider actuators: force motors (default) or position servos",
    )
    add_params_flag(e)
    e.set_defaults(func=_cmd_export_mjcf)
