"""``pm-pin machine size MACHINE.toml``: size every drive of any machine along a motion.

The motion is a built-in move from home (``line``, ``circle``, ``helix`` for
machines with X Y (Z), ``paper-x|y|z|xyz`` for machines with A B C; smooth
profile over ``--duration-s``) or a task-space CSV (``t_s`` and ``X_mm`` ..
``C_deg`` per task letter). Exit status as ``pm-pin size``: 0 every axis
passes, 1 one fails or the motion leaves the workspace or the limits, 2 bad input.

``pm-pin machine plan MACHINE.toml``: the fastest timing of a built-in move under
every actuator's limits, sized again along the timed plan; with ``--simulate``
the plan is also run under the steppers
(:func:`pm_pin.machine.simulation.simulate_machine_drive`). Exit status as
``pm-pin plan``: 0 the plan is made, sized again with a margin (and, with
``--simulate``, no step is lost); 1 no timing runs the path, the sizing fails,
or the simulation loses a step; 2 bad input.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from typing import TYPE_CHECKING, Any

import numpy as np

from pm_pin.cli._common import Parser, UsageError, finite, number, output_file, wrote

if TYPE_CHECKING:  # pragma: no cover
    from pm_pin.machine.model import Machine
    from pm_pin.machine.moves import TaskPath
    from pm_pin.planning.machine_topp import MachinePlan

#: Time simulated after the plan's end under ``--simulate`` [s] (as ``pm-pin plan``).
SETTLE_S = 0.05


def _path(args: argparse.Namespace, m: Machine) -> TaskPath:
    from pm_pin.machine.moves import path_from_word

    p0, R0 = m.task_to_pose(m.home_task)
    delta = None
    if args.delta_mm is not None:
        pos = [k for k in m.task if k in "XYZ"]
        if len(args.delta_mm) != len(pos):
            raise UsageError(
                f"--delta-mm takes {len(pos)} numbers ({' '.join(pos)}), got {len(args.delta_mm)}"
            )
        d = [0.0, 0.0, 0.0]
        for k, v in zip(pos, finite(args.delta_mm, "--delta-mm"), strict=True):
            d["XYZ".index(k)] = v * 1e-3
        delta = d
    try:
        return path_from_word(
            args.trajectory,
            m.task,
            p0,
            R0,
            delta=delta,
            radius=args.radius_mm * 1e-3,
            pitch=args.pitch_mm * 1e-3,
            amplitude_deg=args.amplitude_deg,
        )
    except ValueError as exc:
        raise UsageError(f"--trajectory: {exc}") from None


def _cmd_size(args: argparse.Namespace) -> int:
    from pm_pin.drive.axis_sizing import plot_axes
    from pm_pin.machine.model import Machine
    from pm_pin.machine.moves import load_task_csv
    from pm_pin.machine.protocol import InfeasibleMotion
    from pm_pin.machine.size import size_machine

    if args.plot:
        output_file(args.plot, "--plot")
    m = Machine.load(args.machine)
    if os.path.isfile(args.trajectory):
        try:
            traj = load_task_csv(args.trajectory, m.task, *m.task_to_pose(m.home_task))
        except ValueError as exc:
            raise UsageError(f"--trajectory: {exc}") from None
    else:
        traj = _path(args, m).timed(args.duration_s, int(args.samples))
    try:
        report = size_machine(m, traj, safety_factor=args.safety_factor)
    except InfeasibleMotion as exc:
        sys.stderr.write(f"pm-pin machine size: {exc}\n")
        return 1
    if args.plot:
        plot_axes(report, args.plot)
    if args.json:
        out: dict[str, Any] = {"machine": m.name, **report.to_dict()}
        print(json.dumps(out))
    else:
        print(f"{m.name} ({args.machine})")
        print(report.table())
        print(
            f"PASS: every axis has torque and step-rate margin (margin {report.margin:.3f})"
            if report.passed
            else "FAIL: "
            + "; ".join(f"{a.joint}: {a.binding}" for a in report.axes if not a.passed)
        )
    if args.plot:
        wrote("machine size", args.plot, "forces, torques and margins per actuator")
    return 0 if report.passed else 1


def _jerk_limits(args: argparse.Namespace, m: Machine) -> list[float] | None:
    """Per-actuator jerk limits in SI [m/s^3] or [rad/s^3] from the flags in the
    machine file's units (mm/s^3 for prismatic, deg/s^3 for revolute actuators)."""
    given = {"mm": args.max_jerk_mm_s3, "deg": args.max_jerk_deg_s3}
    if all(v is None for v in given.values()):
        return None
    units = m.units()
    for unit, value in given.items():
        if value is None and unit in units:
            raise UsageError(
                f"--max-jerk-{unit}-s3: {m.name} has {unit} actuators; give their jerk limit too"
            )
        if value is not None and unit not in units:
            raise UsageError(f"--max-jerk-{unit}-s3: {m.name} has no {unit} actuator")
    si = {"mm": 1e-3, "deg": math.pi / 180.0}  # per mm, per deg
    return [float(given[u] or 0.0) * si[u] for u in units]


def _cmd_plan(args: argparse.Namespace) -> int:
    from pm_pin.machine.model import Machine
    from pm_pin.machine.protocol import InfeasibleMotion
    from pm_pin.machine.size import size_machine
    from pm_pin.planning.machine_topp import plan_machine

    if args.gcode:
        output_file(args.gcode, "--gcode")
    if args.simulate_dt_ms is not None and not args.simulate:
        raise UsageError("--simulate-dt-ms is the time step of --simulate: give --simulate")
    m = Machine.load(args.machine)
    if os.path.isfile(args.trajectory):
        raise UsageError("--trajectory: machine plan takes a built-in path (a CSV path: not yet)")
    path = _path(args, m)
    jerk = _jerk_limits(args, m)
    try:
        plan = plan_machine(m, path, limits=args.limits, grid=int(args.grid), max_jerk=jerk)
        check = size_machine(m, plan.trajectory(2001))
    except InfeasibleMotion as exc:
        sys.stderr.write(f"pm-pin machine plan: {exc}\n")
        return 1
    out = plan.summary()
    out["size_margin"] = check.margin
    out["size_passed"] = check.passed
    failed: list[str] = []  # besides a failed sizing (the text says FAIL; exit 1 as before)
    if args.simulate:
        dt = 2e-4 if args.simulate_dt_ms is None else args.simulate_dt_ms * 1e-3
        out["simulation"] = _simulation(m, plan, dt)
        lost = [
            a.joint for a, x in zip(m.actuators, out["simulation"]["lost_steps"], strict=True) if x
        ]
        if lost:
            flags = " and ".join(f"--max-jerk-{u}-s3" for u in sorted(set(m.units()), reverse=True))
            failed.append(f"the stepper simulation loses steps on {', '.join(lost)}: try {flags}")
    if args.gcode:
        from pm_pin._io import atomic_write_text
        from pm_pin.export.gcode import machine_gcode_program

        atomic_write_text(args.gcode, machine_gcode_program(plan, m, args.segment_ms * 1e-3))
        sys.stderr.write(f"pm-pin machine plan: wrote {args.gcode} (G-code, G93 timed G1)\n")
    if args.json:
        print(json.dumps(out))
    else:
        print(
            f"{m.name}: {path.name} in {plan.duration:.4f} s with the {args.limits} limits "
            f"({len(plan.s)} grid points, {plan.passes} passes)"
        )
        if jerk is not None:
            print(f"jerk-limited: the time-optimal timing takes {plan.optimal_duration:.4f} s")
        print(
            "binding (grid points): "
            + ", ".join(f"{k}: {v}" for k, v in out["binding_grid_points"].items())
        )
        print(
            "peak demand / limit: "
            + ", ".join(f"{k} {v:.3f}" for k, v in out["peak_utilisation"].items())
        )
        print(f"sized again: {'PASS' if check.passed else 'FAIL'}, margin {check.margin:.4f}")
        if "simulation" in out:
            _print_simulation(m, out["simulation"])
    for msg in failed:
        sys.stderr.write(f"pm-pin machine plan: {msg}\n")
    return 0 if check.passed and not failed else 1


def _simulation(m: Machine, plan: MachinePlan, dt: float) -> dict[str, Any]:
    """``plan`` run on ``m`` under its steppers for ``dt`` [s] steps: the JSON's
    ``simulation`` object (lags in full steps of each actuator, mm or deg in the keys)."""
    from pm_pin.cli.machine import _actuated_display
    from pm_pin.machine.simulation import simulate_machine_drive

    run = simulate_machine_drive(m, plan, dt=dt, settle=SETTLE_S)
    # one full step of joint travel [m] or [rad]: a lag past it is a lost step
    step = np.array([a.drive.transmission.lead / a.drive.motor.full_steps for a in m.actuators])
    lag = np.max(np.abs(run.lag), axis=0)
    return {
        "lost_steps": list(run.lost_steps),
        "max_tracking_error_full_steps": (lag / step).tolist(),
        "max_tracking_error": _actuated_display(m, lag),
        "final_actuated": _actuated_display(m, run.actual[-1]),
        "max_closure_drift_m_or_rad": run.result.max_drift,
        "dt_s": dt,
        "settle_s": SETTLE_S,
    }


def _print_simulation(m: Machine, sim: dict[str, Any]) -> None:
    lost = [a.joint for a, x in zip(m.actuators, sim["lost_steps"], strict=True) if x]
    print(
        f"stepper simulation ({sim['dt_s'] * 1e3:g} ms steps, {sim['settle_s']:g} s settling): "
        f"lost steps {', '.join(lost) if lost else 'none'}; "
        f"closure drift {sim['max_closure_drift_m_or_rad']:.3g} (m or rad)"
    )
    errors = zip(m.actuators, sim["max_tracking_error"].values(), m.units(), strict=True)
    for (a, err, unit), steps in zip(errors, sim["max_tracking_error_full_steps"], strict=True):
        print(f"  {a.joint:<24s} max tracking error {err:10.4g} {unit} = {steps:6.3f} full steps")


def add_move_flags(p: argparse.ArgumentParser) -> None:
    """The flags of a built-in move or a CSV (``size`` and ``plan``)."""
    p.add_argument(
        "--trajectory",
        default="line",
        help="line (default), circle, helix, paper-x|y|z|xyz, or a CSV file (t_s, X_mm.., A_deg..)",
    )
    p.add_argument(
        "--delta-mm",
        nargs="+",
        type=float,
        metavar="D",
        help="line: displacement per position letter [mm] (default 20 mm along the first)",
    )
    p.add_argument(
        "--radius-mm",
        type=number(0.0, lo_open=True),
        default=20.0,
        help="circle, helix: radius [mm] (20)",
    )
    p.add_argument(
        "--pitch-mm", type=number(), default=10.0, help="helix: rise in one turn [mm] (10)"
    )
    p.add_argument(
        "--amplitude-deg",
        type=number(-180.0, 180.0),
        default=10.0,
        help="paper-*: angle [deg] (10)",
    )


def register(msub: argparse._SubParsersAction[Parser]) -> None:
    """Add ``size`` to ``pm-pin machine``'s sub-commands."""
    p = msub.add_parser("size", help="size every drive along a motion (exit 1 if one fails)")
    p.add_argument("machine", metavar="MACHINE.toml", help="the machine file")
    add_move_flags(p)
    p.add_argument(
        "--duration-s",
        type=number(0.0, lo_open=True),
        default=1.0,
        help="duration of a built-in move [s] (1), smooth profile",
    )
    p.add_argument(
        "--samples",
        type=number(2, 10_000_000, integer=True),
        default=201,
        help="samples of a built-in move (201)",
    )
    p.add_argument(
        "--safety-factor",
        type=number(1.0),
        default=1.5,
        help="required ratio of available to demanded torque (1.5)",
    )
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.add_argument("--plot", metavar="FILE", help="torque-speed demand per axis (PNG)")
    p.set_defaults(func=_cmd_size)

    p = msub.add_parser("plan", help="the fastest timing of a path under every actuator's limits")
    p.add_argument("machine", metavar="MACHINE.toml", help="the machine file")
    add_move_flags(p)
    p.add_argument(
        "--limits",
        choices=("all", "drive"),
        default="all",
        help="all: drives and the file's joint speed/acceleration (default); drive",
    )
    p.add_argument(
        "--grid",
        type=number(10, 100_000, integer=True),
        default=200,
        help="grid points along the path (200)",
    )
    p.add_argument(
        "--max-jerk-mm-s3",
        type=number(1e-6, 1e12),
        default=None,
        help="jerk limit of the prismatic actuators [mm/s^3]: the optimum smoothed",
    )
    p.add_argument(
        "--max-jerk-deg-s3",
        type=number(1e-6, 1e12),
        default=None,
        help="jerk limit of the revolute actuators [deg/s^3]: the optimum smoothed",
    )
    p.add_argument("--json", action="store_true", help="print the plan as JSON")
    p.add_argument(
        "--gcode",
        metavar="FILE",
        help="LinuxCNC program in the machine's task letters: timed G1 segments in G93",
    )
    p.add_argument(
        "--segment-ms",
        type=number(1.0, 1000.0),
        default=10.0,
        help="G-code segment time [ms] (10)",
    )
    p.add_argument(
        "--simulate",
        action="store_true",
        help="run the plan under every actuator's stepper and report lost steps, the largest "
        "tracking error per actuator [mm or deg, and full steps] and the closure drift "
        "(exit 1 if a step is lost)",
    )
    p.add_argument(
        "--simulate-dt-ms",
        type=number(0.01, 2.0),
        default=None,
        help="time step of --simulate [ms] (0.2)",
    )
    p.set_defaults(func=_cmd_plan)
