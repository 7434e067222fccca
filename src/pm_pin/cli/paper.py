"""The paper's figures and the 3D view: ``pm-pin reproduce`` and ``pm-pin view``."""

from __future__ import annotations

import argparse

from pm_pin.cli._common import (
    Parser,
    add_motion_flags,
    add_params_flag,
    load_mechanism,
    motion_from_args,
    number,
    output_file,
    output_folder,
    status,
    wrote,
)


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from pm_pin.reproduce import reproduce

    output_folder(args.out, "--out")
    mech = load_mechanism(args)
    res = reproduce(
        args.out,
        mech,
        args.amplitude_deg,
        args.duration_s,
        int(args.samples),
        args.profile,
        mujoco=not args.no_mujoco,
    )
    print(f"The paper's Fig. 5 on {mech!r}:")
    print(res.table())
    for folder in res.created_folders:
        status("reproduce", f"created folder {folder}")
    for m in res.motions.values():
        wrote("reproduce", m.csv_path, f"slider travels of {m.trajectory.name}")
        wrote("reproduce", m.png_path, f"plot of {m.trajectory.name}")
    if res.figure_path is not None:
        wrote("reproduce", res.figure_path, "all four motions")
    if res.html_path is not None:
        wrote("reproduce", res.html_path, "animation of the combined motion; open it in a browser")
    if res.engines_path is not None:
        wrote("reproduce", res.engines_path, "closed form against MuJoCo, the paper's Fig. 5 vs 6")
    if res.engines_max_difference_mm is not None:
        print(
            f"closed form vs MuJoCo: largest slider travel difference "
            f"{res.engines_max_difference_mm:.2e} mm over the four motions"
        )
    elif res.engines_skipped:
        print(f"MuJoCo comparison skipped: {res.engines_skipped}")
    return 0


def _cmd_view(args: argparse.Namespace) -> int:
    import signal
    import time

    from pm_pin.psus.viz import Overlays, open_viewer, write_html

    if args.html:
        output_file(args.html, "--html")
    mech = load_mechanism(args)
    traj = motion_from_args(args)
    overlays = Overlays(rail_margin_m=args.rail_margin_mm * 1e-3)
    if args.html:
        path = write_html(args.html, traj, mech, overlays)
        wrote("view", path, "self-contained; open it in any browser, FILE#t=0.5 pauses at 0.5 s")
        return 0

    def stop(signum: int, frame: object) -> None:
        raise KeyboardInterrupt

    # Ctrl-C and a plain kill both stop the viewer and its server subprocess
    # (SIGINT may have been ignored by a parent shell that backgrounded us).
    signal.signal(signal.SIGINT, stop)
    signal.signal(signal.SIGTERM, stop)
    viewer, url = open_viewer(mech, traj, overlays)
    print(f"meshcat viewer at {url} (Ctrl-C to stop)", flush=True)
    try:
        while True:
            time.sleep(0.2)
    except KeyboardInterrupt:
        print("stopping the viewer", flush=True)
    finally:
        viewer.close()
    return 0


def register(sub: argparse._SubParsersAction[Parser]) -> None:
    """Add this module's commands to the ``pm-pin`` parser."""
    p = sub.add_parser("reproduce", help="the paper's Fig. 5: CSV and PNG per motion")
    p.add_argument(
        "--out",
        metavar="DIR",
        default="pm_pin_reproduce",
        help="output folder (default: ./pm_pin_reproduce)",
    )
    # every paper motion: no --trajectory; the paper's own ramp by default
    add_motion_flags(
        p,
        profile="linear",
        flags=("profile", "amplitude", "duration", "samples"),
        profile_help=" here, as in the paper's Fig. 5 (the dynamic commands ramp smoothly)",
    )
    p.add_argument(
        "--no-mujoco", action="store_true", help="skip the MuJoCo run of the paper's motions"
    )
    add_params_flag(p)
    p.set_defaults(func=_cmd_reproduce)

    p = sub.add_parser("view", help="meshcat animation: live viewer, or a self-contained HTML file")
    p.add_argument("--html", metavar="FILE", help="write an offline HTML animation instead")
    add_motion_flags(p)
    p.add_argument(
        "--rail-margin-mm",
        type=number(0.0, 1000.0),
        default=10.0,
        help="colour a leg red within this distance of a rail end [mm] (10)",
    )
    add_params_flag(p)
    p.set_defaults(func=_cmd_view)
