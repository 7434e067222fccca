"""``pm-pin plan``: the fastest timing of a path under the drive's limits, and its G-code.

The timing is the machine planner's on the paper's machine
(:func:`pm_pin.planning.paper_plan.plan_paper`); the CSV, G-code, jerk limit and
simulation are built from it as before.

Exit status: 0 when the plan is made (and, with ``--gcode``, LinuxCNC's
exported limits let it run on time; with ``--simulate``, no step is lost);
1 when no timing can run the path (the message says where and why), when the
program would be clipped by the machine's limits (each one named: those of
``pm-pin export linuxcnc``, or with ``--linuxcnc DIR`` those of the
configuration written for the program),
or when the simulation loses a step; 2 for bad input.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import sys
from collections.abc import Callable
from typing import Any

import numpy as np

from pm_pin import validate
from pm_pin.cli._common import (
    Parser,
    UsageError,
    add_drive_flags,
    add_motion_flags,
    add_params_flag,
    drive_from_args,
    load_mechanism,
    number,
    output_file,
    output_folder,
    wrote,
)


def _machine_planner(*args: Any, **kw: Any) -> Any:
    from pm_pin.planning.paper_plan import plan_paper

    return plan_paper(*args, **kw)


#: The planner behind ``pm-pin plan``: the machine path on the paper's machine
#: (:func:`pm_pin.planning.paper_plan.plan_paper`); it takes and returns what
#: :func:`pm_pin.planning.topp.time_optimal` does.
PLANNER: Callable[..., Any] = _machine_planner


def _waypoints(values: list[str]) -> np.ndarray:
    rows = []
    for k, v in enumerate(values):
        parts = v.split(",")
        try:
            row = [float(x) for x in parts]
        except ValueError:
            raise UsageError(
                f"--waypoints-deg: waypoint {k + 1} {v!r} is not three numbers A,B,C"
            ) from None
        if len(row) != 3:
            raise UsageError(f"--waypoints-deg: waypoint {k + 1} {v!r} is not three numbers A,B,C")
        rows.append(row)
    if len(rows) < 2:
        raise UsageError("--waypoints-deg needs at least two waypoints A,B,C")
    return validate.finite_array(rows, "--waypoints-deg", (3,), "deg")


def _path(args: argparse.Namespace) -> Any:
    from pm_pin.planning.path import path_from_spec, waypoint_path

    if args.waypoints_deg is not None:
        if args.trajectory is not None:
            raise UsageError("give the path one way: --trajectory or --waypoints-deg, not both")
        pts = _waypoints(args.waypoints_deg)
        return waypoint_path(xyz_deg=pts, interpolation=args.interpolation, name="waypoints")
    spec = "paper-xyz" if args.trajectory is None else args.trajectory
    try:
        return path_from_spec(spec, args.amplitude_deg, args.interpolation)
    except ValueError as exc:
        raise UsageError(f"--trajectory: {exc}") from None


def _csv(plan: Any) -> str:
    from pm_pin.planning.plot import grid_speed
    from pm_pin.rotations import euler_xyz

    if plan.timing is plan.optimal:
        # the grid points are the timing's own knots: their exact times, s' and the s'' of the
        # segment that starts there (interpolated times, off by ~1e-7 s, can land in the
        # segment before and carry its s'')
        t, sd, sdd = plan.grid_t, plan.optimal.s_dot, plan.optimal.s_ddot
        sdd_before = np.concatenate([sdd[:1], sdd[:-1]])  # that of the segment ending there
    else:  # jerk-limited: s'' is continuous, so the time of each grid point may be interpolated
        t, sd = grid_speed(plan)
        _, _, sdd = plan.timing.state(t)
        sdd_before = sdd
    ps = plan.path.evaluate(plan.grid)
    abc = np.degrees(euler_xyz(ps.R))
    w, wd, wd_before = ps.omega(sd), ps.omega_dot(sd, sdd), ps.omega_dot(sd, sdd_before)
    travel = plan.travel * 1e3
    rate = plan.dynamics.velocity(sd**2) * 1e3
    util = np.max(np.stack([np.max(u, axis=1) for u in plan.utilisation.values()]), axis=0)
    out = io.StringIO()
    wr = csv.writer(out, lineterminator="\n")
    wr.writerow(
        [
            "t_s",
            "s",
            "s_dot_per_s",
            "s_ddot_per_s2",
            "alpha_deg",
            "beta_deg",
            "gamma_deg",
            "omega_x_rad_s",
            "omega_y_rad_s",
            "omega_z_rad_s",
            "omega_dot_x_rad_s2",
            "omega_dot_y_rad_s2",
            "omega_dot_z_rad_s2",
            "omega_dot_before_x_rad_s2",
            "omega_dot_before_y_rad_s2",
            "omega_dot_before_z_rad_s2",
            "s1_mm",
            "s2_mm",
            "s3_mm",
            "v1_mm_s",
            "v2_mm_s",
            "v3_mm_s",
            "optimum_binding",
            "optimum_binding_slider",
            "optimum_utilisation",
        ]
    )
    for k in range(len(plan.grid)):
        wr.writerow(
            [
                *(repr(float(v)) for v in (t[k], plan.grid[k], sd[k], sdd[k], *abc[k], *w[k])),
                *(repr(float(v)) for v in (*wd[k], *wd_before[k], *travel[k], *rate[k])),
                plan.binding[k],
                int(plan.binding_axis[k]),
                repr(float(util[k])),
            ]
        )
    return out.getvalue()


def _cmd_plan(args: argparse.Namespace) -> int:
    from pm_pin._io import OutputSet
    from pm_pin.errors import InfeasiblePath
    from pm_pin.psus.mechanism import Mechanism

    for flag in ("out", "gcode", "plot"):
        if getattr(args, flag):
            output_file(getattr(args, flag), f"--{flag}")
    if args.linuxcnc:
        if not args.gcode:
            raise UsageError(
                "--linuxcnc writes a configuration for the --gcode program: give --gcode"
            )
        output_folder(args.linuxcnc, "--linuxcnc")
    mech = load_mechanism(args)
    if args.payload_kg is not None:
        mech = Mechanism(mech.params.replace(payload_mass=args.payload_kg))
    drive = drive_from_args(args)
    grid = int(args.grid)
    jerk = None if args.max_jerk_mm_s3 is None else args.max_jerk_mm_s3 * 1e-3
    segment = args.segment_ms * 1e-3
    path = _path(args)
    try:
        plan = PLANNER(mech, path, drive, limits=args.limits, grid=grid, max_jerk=jerk)
    except InfeasiblePath as exc:
        sys.stderr.write(f"pm-pin plan: {exc}\n")
        return 1
    result: dict[str, Any] = plan.summary()
    failed: list[str] = []
    program = None
    machine = None
    if args.gcode:
        from pm_pin.export.gcode import gcode_program, limits_for_plan, machine_check
        from pm_pin.export.linuxcnc import machine_limits

        program = gcode_program(plan.timing, mech, segment)
        machine = machine_limits(mech.params, drive)
        if args.linuxcnc:
            machine = limits_for_plan(plan.timing, mech, machine, segment_s=segment)
        clips = machine_check(plan.timing, mech, machine, segment)
        result["gcode_clips"] = [str(c) for c in clips]
        which = "this configuration's" if args.linuxcnc else "pm-pin export linuxcnc's"
        failed += [f"{which} limit {c}" for c in clips]
    if args.simulate:
        from pm_pin.machine.simulation import simulate_drive

        sim = simulate_drive(mech, plan.timing.command(mech), plan.duration + 0.05, drive, dt=2e-4)
        command = plan.timing.command(mech)
        err = np.array([sim.travels()[k] - command(t) for k, t in enumerate(sim.t)])
        result["simulation"] = {
            "lost_steps": list(sim.lost_steps),
            "max_tracking_error_um": (np.max(np.abs(err), axis=0) * 1e6).tolist(),
        }
        if any(sim.lost_steps):
            lost = [i + 1 for i, x in enumerate(sim.lost_steps) if x]
            failed.append(
                f"the stepper simulation loses steps on slider(s) {lost}: try --max-jerk-mm-s3"
            )
    # compute first, then write every file or none
    with OutputSet() as staged:
        if args.out:
            staged.add_text(args.out, _csv(plan))
        if args.gcode and program is not None:
            staged.add_text(args.gcode, program)
        if args.plot:
            from pm_pin.planning.plot import plan_figure

            staged.add_png(args.plot, plan_figure(plan))
        staged.commit()
    if args.linuxcnc and machine is not None:
        from pm_pin.export.linuxcnc import write_linuxcnc_config

        for written in write_linuxcnc_config(args.linuxcnc, mech.params, drive, limits=machine):
            result.setdefault("linuxcnc_files", []).append(str(written))
    for flag, name in (("out", "CSV"), ("gcode", "G-code"), ("plot", "plot")):
        if getattr(args, flag):
            wrote("plan", getattr(args, flag), name)
    for written in result.get("linuxcnc_files", []):
        wrote("plan", written, "LinuxCNC configuration with A/B/C limits for this program")
    if args.json:
        result["grid"] = {
            "s": plan.grid.tolist(),
            "t_s": plan.grid_t.tolist(),
            "s_dot_per_s": np.sqrt(plan.x).tolist(),
            "binding": list(plan.binding),
            "binding_slider": plan.binding_axis.tolist(),
        }
        print(json.dumps(result))
    else:
        _print_text(plan, result, args)
    for msg in failed:
        sys.stderr.write(f"pm-pin plan: {msg}\n")
    return 1 if failed else 0


def _print_text(plan: Any, result: dict[str, Any], args: argparse.Namespace) -> None:
    lim = plan.limits
    d = lim.drive
    which = {
        "all": "every limit (the drive's, and the joint speed and acceleration of pm-pin "
        "export linuxcnc)",
        "drive": "the drive limits (motor, screw and step generator)",
    }.get(lim.name, f"the {lim.name} limits")
    print(
        f"{plan.path.name}: {plan.duration:.4f} s under {which} "
        f"(motor {d.motor.name}, screw {d.screw.name}, {d.microsteps} microsteps, "
        f"{d.supply_voltage:g} V, safety factor {d.safety_factor:g}; {len(plan.grid)} grid points)"
    )
    if plan.timing is not plan.optimal:
        print(f"time-optimal {plan.optimal.duration:.4f} s before the jerk limit")
    travel = result["slider_travel_mm"]
    peak = result["peak_slider_speed_mm_s"]
    print(
        "slider travel [mm]: "
        + ", ".join(f"{v:.2f}" for v in travel)
        + "; peak speed [mm/s]: "
        + ", ".join(f"{v:.1f}" for v in peak)
    )
    print(
        "binding (grid points): "
        + ", ".join(f"{k}: {v}" for k, v in result["binding_grid_points"].items())
    )
    print(
        "peak demand / limit: "
        + ", ".join(f"{k} {v:.3f}" for k, v in result["peak_utilisation"].items())
    )
    if "simulation" in result:
        sim = result["simulation"]
        print(
            "stepper simulation: lost steps "
            + ("none" if not any(sim["lost_steps"]) else str(sim["lost_steps"]))
            + "; max tracking error [um]: "
            + ", ".join(f"{v:.1f}" for v in sim["max_tracking_error_um"])
        )


def register(sub: argparse._SubParsersAction[Parser]) -> None:
    """Add this module's commands to the ``pm-pin`` parser."""
    p = sub.add_parser(
        "plan",
        help="the fastest timing of a path under the drive's limits (exit 1 if none, or if "
        "the exported LinuxCNC machine would clip it)",
        description="Time-optimal path parameterisation (TOPP-RA) of an orientation path "
        "under the motor torque, step rate and (by default) the LinuxCNC joint limits.",
    )
    p.add_argument(
        "--trajectory",
        default=None,
        help="paper-x, paper-y, paper-z, paper-xyz (default) or a CSV file (columns t_s, "
        "alpha_deg, beta_deg, gamma_deg: its poses are the path, its times are dropped)",
    )
    p.add_argument(
        "--waypoints-deg",
        nargs="+",
        metavar="A,B,C",
        help="waypoints as X-Y-Z angles [deg], e.g. 0,0,0 5,-3,2 10,10,10",
    )
    p.add_argument(
        "--interpolation",
        choices=("so3", "xyz"),
        default="so3",
        help="between waypoints: a rotation spline on SO(3) (default) or a spline in the angles",
    )
    add_motion_flags(p, flags=("amplitude",))
    p.add_argument(
        "--limits",
        choices=("all", "drive"),
        default="all",
        help="all: the drive and the joint speed/acceleration pm-pin export linuxcnc writes "
        "(default); drive: motor, screw and step generator only",
    )
    p.add_argument(
        "--grid",
        type=number(10, 100_000, integer=True),
        default=400,
        help="grid points along the path (400)",
    )
    p.add_argument(
        "--max-jerk-mm-s3",
        type=number(0.0, lo_open=True),
        help="slider jerk limit [mm/s^3], by smoothing the time-optimal timing (default: none)",
    )
    add_drive_flags(p)
    p.add_argument(
        "--payload-kg", type=number(0.0, 1e4), help="payload mass [kg] (default: params)"
    )
    p.add_argument("--json", action="store_true", help="print the plan as JSON (units in keys)")
    p.add_argument("--plot", metavar="FILE", help="s'(s) with its limit curves and bindings (PNG)")
    p.add_argument(
        "--out",
        metavar="CSV",
        help="the timed path at the grid points (loadable by --trajectory of size and plan)",
    )
    p.add_argument("--gcode", metavar="FILE", help="LinuxCNC program: timed G1 segments in G93")
    p.add_argument(
        "--segment-ms",
        type=number(1.0, 1000.0),
        default=10.0,
        help="G-code segment time [ms] (10; the servo period is 1 ms)",
    )
    p.add_argument(
        "--linuxcnc",
        metavar="DIR",
        help="also write a LinuxCNC configuration whose A/B/C speed and acceleration limits "
        "let the --gcode program run on time (joint limits as pm-pin export linuxcnc writes)",
    )
    p.add_argument(
        "--simulate",
        action="store_true",
        help="run the stepper simulation on the plan and report lost steps and tracking error",
    )
    add_params_flag(p)
    p.set_defaults(func=_cmd_plan)
