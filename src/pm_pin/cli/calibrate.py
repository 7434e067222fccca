"""``pm-pin calibrate``: plan the poses to measure, then fit the machine as built.

Two forms:

- ``pm-pin calibrate plan N``: N poses to measure (D-optimal in the LinuxCNC
  axis box of the machine), as a CSV (``--csv``) and a G-code program that
  visits them (``--ngc``);
- ``pm-pin calibrate MEASUREMENTS.csv``: the fit, its identifiability and
  validation report, the calibrated parameters (``--out PARAMS.toml``) and,
  with ``--export DIR``, everything regenerated from them (URDF + YAML, MJCF,
  LinuxCNC configuration, a before/after sizing table). Exit status 1 when the
  model does not explain the data (the files are written all the same: the
  calibrated machine is still the better one).

This module also writes the regenerated files (it sits above every layer it
needs: description, MJCF, LinuxCNC, sizing).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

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


def _progress(args: argparse.Namespace) -> Any:
    if args.quiet:
        return None

    def say(msg: str) -> None:
        sys.stderr.write(f"pm-pin calibrate: {msg}\n")
        sys.stderr.flush()

    return say


# ------------------------------------------------------------------ the plan
def _cmd_plan(args: argparse.Namespace) -> int:
    import numpy as np

    from pm_pin._io import OutputSet
    from pm_pin.calibration.planning import plan_csv, plan_gcode, plan_poses
    from pm_pin.export.linuxcnc import machine_limits

    if args.count is None:
        raise UsageError("plan needs the number of poses: pm-pin calibrate plan N")
    try:
        n = int(args.count)
    except ValueError:
        raise UsageError(f"N must be a whole number of poses, got {args.count!r}") from None
    if not 1 <= n <= 10_000:
        raise UsageError(f"N must be within [1, 10000] poses, got {n}")
    for flag in ("out", "export", "poses_plan"):
        if getattr(args, flag) is not None:
            raise UsageError(f"--{flag.replace('_', '-')} is for a fit, not for a plan")
    for path, flag in ((args.csv, "--csv"), (args.ngc, "--ngc")):
        if path is not None:
            output_file(path, flag)
    say = _progress(args)
    mech = load_mechanism(args)
    drive = drive_from_args(args)
    if say:
        say("the machine's LinuxCNC axis box and speed limits")
    lim = machine_limits(mech.params, drive)
    box = (lim.axis_min_deg, lim.axis_max_deg)
    plan = plan_poses(
        n,
        mech,
        rng=np.random.default_rng(int(args.seed)),
        candidates=int(args.candidates),
        box_deg=box,
        max_condition=args.max_condition,
        sigma_joint=args.sigma_joint_mm * 1e-3,
        sigma_angle=math.radians(args.sigma_angle_deg),
        kind=args.kind,
        progress=say,
    )
    # like the export's own program: a joint moves up to sqrt(3) x faster than one axis
    feed = math.floor(min(600.0, 0.9 * 60.0 * lim.axis_max_velocity / math.sqrt(3.0)))
    written: list[str] = []
    with OutputSet() as out:
        if args.csv:
            out.add_text(args.csv, plan_csv(plan))
        if args.ngc:
            out.add_text(args.ngc, plan_gcode(plan, feed, args.dwell_s))
        written = [str(p) for p in out.commit()]
    if args.json:
        print(
            json.dumps(
                {
                    "poses": [
                        {
                            "pose": f"p{k + 1}",
                            "abc_deg": [float(v) for v in plan.angles_deg[k]],
                            "joint_mm": [float(v) * 1e3 for v in plan.joints[k]],
                        }
                        for k in range(len(plan.angles))
                    ],
                    "factor_vs_random": plan.factor,
                    "parameters": list(plan.parameters),
                    "box_deg": [list(box[0]), list(box[1])],
                    "feed_deg_per_min": feed,
                    "written": written,
                }
            )
        )
        return 0
    print(plan.report())
    print(
        f"axis box [deg]: A {box[0][0]:g}..{box[1][0]:g}, B {box[0][1]:g}..{box[1][1]:g}, "
        f"C {box[0][2]:g}..{box[1][2]:g}; kappa <= {args.max_condition:g}"
    )
    print(
        f"{'pose':<5} {'A_deg':>9} {'B_deg':>9} {'C_deg':>9} {'joint1_mm':>10} "
        f"{'joint2_mm':>10} {'joint3_mm':>10}"
    )
    for k in range(len(plan.angles)):
        a = plan.angles_deg[k]
        q = plan.joints[k] * 1e3
        print(
            f"p{k + 1:<4} {a[0]:>9.4f} {a[1]:>9.4f} {a[2]:>9.4f} {q[0]:>10.4f} {q[1]:>10.4f} "
            f"{q[2]:>10.4f}"
        )
    for p in written:
        wrote("calibrate plan", p)
    if not written:
        print("(give --csv FILE and --ngc FILE to write the plan and its G-code program)")
    return 0


# ------------------------------------------------------------------- the fit
def _sizing_table(before: Any, after: Any) -> str:
    """Before/after sizing along the paper's combined motion, one row per axis."""
    lines = [
        "Sizing along the paper's combined motion (paper-xyz, smooth): design -> as built",
        f"{'axis':<5} {'peak_N':>17} {'rpm':>17} {'T_peak_Nm':>19} {'margin':>17} "
        f"{'step_use':>15}  result",
    ]
    for a, b in zip(before.axes, after.axes, strict=True):
        lines.append(
            f"{a.axis:<5} {a.peak_force_N:>7.3f} -> {b.peak_force_N:>7.3f} "
            f"{a.peak_speed_rpm:>7.1f} -> {b.peak_speed_rpm:>7.1f} "
            f"{a.peak_torque_Nm:>8.4f} -> {b.peak_torque_Nm:>8.4f} "
            f"{a.torque_margin:>7.2f} -> {b.torque_margin:>7.2f} "
            f"{a.step_utilisation:>6.3f} -> {b.step_utilisation:>6.3f}  "
            f"{'PASS' if b.passed else 'FAIL'}"
        )
    return (
        "\n".join(lines)
        + "\n\n"
        + "design:\n"
        + before.table()
        + "\n\nas built:\n"
        + after.table()
        + "\n"
    )


def regenerate(out: Any, folder: Path, params: Any, nominal: Any, drive: Any) -> None:
    """Stage, in ``out`` (an OutputSet), everything that follows from calibrated ``params``.

    ``folder/pm_pin.toml`` (the parameters), ``folder/description/pm_pin.urdf`` and
    ``.yaml``, ``folder/pm_pin.xml`` (MJCF), ``folder/linuxcnc/`` (the LinuxCNC 2.9
    configuration, its C kinematics with the as-built numbers) and
    ``folder/sizing.txt`` (design against as built).
    """
    from pm_pin.export import linuxcnc as lcnc
    from pm_pin.export.mjcf import mjcf_string
    from pm_pin.machine.sizing import size_drive
    from pm_pin.psus.description import URDF_NAME, YAML_NAME, closure_yaml, urdf_string
    from pm_pin.psus.mechanism import Mechanism
    from pm_pin.psus.model import PsusModel
    from pm_pin.trajectory import paper_motion

    urdf, yaml = urdf_string(params), closure_yaml(params)
    PsusModel.from_strings(urdf, yaml)  # what we write must load and close at home
    out.add_text(folder / "pm_pin.toml", params.toml_text())
    out.add_text(folder / "description" / URDF_NAME, urdf)
    out.add_text(folder / "description" / YAML_NAME, yaml)
    out.add_text(folder / "pm_pin.xml", mjcf_string(params))
    lim = lcnc.machine_limits(params, drive)
    cnc = folder / "linuxcnc"
    out.add_text(cnc / lcnc.INI_NAME, lcnc.ini_source(params, drive, lim))
    out.add_text(cnc / lcnc.HAL_NAME, lcnc.hal_source(params, drive))
    out.add_text(cnc / lcnc.PROGRAM_NAME, lcnc.program_source(lim))
    out.add_text(cnc / f"{lcnc.COMPONENT_NAME}.comp", lcnc.comp_source(params))
    out.add_text(cnc / lcnc.TOOL_TABLE_NAME, "; pm_pin: no tools (a rotational platform)\n")
    if not (cnc / lcnc.VAR_NAME).exists():
        out.add_text(cnc / lcnc.VAR_NAME, "")
    traj = paper_motion("xyz", profile="smooth")
    before = size_drive(Mechanism(nominal), traj, drive)
    after = size_drive(Mechanism(params), traj, drive)
    out.add_text(folder / "sizing.txt", _sizing_table(before, after))


def _cmd_fit(args: argparse.Namespace) -> int:
    import numpy as np

    from pm_pin._io import OutputSet
    from pm_pin.calibration import Tolerances, calibrate, read_measurements
    from pm_pin.calibration.model import ErrorModel
    from pm_pin.calibration.planning import choose_measured

    if args.count is not None:
        raise UsageError(
            f"unexpected {args.count!r} after {args.target}: give one measurement file "
            "(or 'plan N' to plan the poses)"
        )
    for flag in ("csv", "ngc"):
        if getattr(args, flag) is not None:
            raise UsageError(f"--{flag} is for a plan (pm-pin calibrate plan N), not for a fit")
    if args.out:
        output_file(args.out, "--out")
    created = output_folder(args.export, "--export") if args.export else False
    say = _progress(args)
    meas = read_measurements(args.target)
    mech = load_mechanism(args)
    tol = Tolerances(
        anchor_mm=args.anchor_tol_mm,
        rail_deg=args.rail_tol_deg,
        platform_anchor_mm=args.platform_anchor_tol_mm,
        rod_mm=args.rod_tol_mm,
        zero_mm=args.zero_tol_mm,
        center_mm=args.center_tol_mm,
    )
    if args.poses_plan is not None:
        pool = np.flatnonzero(~meas.holdout)
        if args.poses_plan > len(pool):
            raise UsageError(
                f"--poses-plan {args.poses_plan}: the file has only {len(pool)} poses to fit "
                "from (rows with holdout = 0)"
            )
        if say:
            say(f"choosing the {args.poses_plan} most informative of {len(pool)} poses to fit")
        pick = choose_measured(
            meas.subset(pool), int(args.poses_plan), ErrorModel(mech.params, tol)
        )
        hold = np.ones(len(meas), dtype=bool)
        hold[pool[pick]] = False
        meas = meas.with_holdout(hold)
    result = calibrate(
        meas,
        mech.params,
        tolerances=tol,
        loss=args.loss,
        f_scale=args.f_scale_sigma,
        fix=tuple(args.fix or ()),
        fix_weak=not args.keep_weak,
        weak_limit=args.weak_limit_tol,
        progress=say,
    )
    written: list[str] = []
    with OutputSet() as out:
        if args.out:
            out.add_text(args.out, result.params.toml_text())
        if args.export:
            if say:
                say(f"regenerating the description, MJCF, LinuxCNC and sizing in {args.export}")
            regenerate(out, Path(args.export), result.params, mech.params, drive_from_args(args))
        written = [str(p) for p in out.commit()]
    ok = result.validation.explained
    if args.json:
        d = result.to_dict()
        d["written"] = written
        d["fit_poses"] = int((~meas.holdout).sum())
        d["holdout_poses"] = int(meas.holdout.sum())
        print(json.dumps(d))
        return 0 if ok else 1
    print(
        f"{len(meas)} poses from {args.target}: {int((~meas.holdout).sum())} fitted, "
        f"{int(meas.holdout.sum())} held out"
    )
    print(result.identifiability.report())
    print(result.table())
    if result.outliers:
        print(f"outlier poses (left out of the chi-squared test): {', '.join(result.outliers)}")
    print(result.validation.report())
    if created:
        status("calibrate", f"created folder {args.export}")
    for p in written:
        wrote("calibrate", p)
    if args.out:
        print(f"next: pm-pin export linuxcnc DIR --params {args.out} (or any command's --params)")
    return 0 if ok else 1


def _cmd_calibrate(args: argparse.Namespace) -> int:
    if args.target == "plan":
        return _cmd_plan(args)
    return _cmd_fit(args)


def register(sub: argparse._SubParsersAction[Parser]) -> None:
    """Add this module's commands to the ``pm-pin`` parser."""
    p = sub.add_parser(
        "calibrate",
        help="kinematic calibration: plan poses to measure, fit the machine as built "
        "(exit 1 if the model does not explain the data)",
        description="pm-pin calibrate plan N: N poses to measure (CSV, G-code). "
        "pm-pin calibrate MEASUREMENTS.csv: fit the as-built parameters (columns pose, "
        "joint1_mm..joint3_mm, a_deg b_deg c_deg or tilt_x_deg tilt_y_deg, sigma_joint_mm, "
        "sigma_angle_deg, holdout; see pm_pin.calibration.measurements).",
    )
    p.add_argument(
        "target",
        metavar="MEASUREMENTS.csv|plan",
        help="the measurement file to fit, or the word 'plan' (then N) to plan the poses "
        "(a file named plan: write ./plan)",
    )
    p.add_argument("count", nargs="?", metavar="N", help="poses to plan (with 'plan')")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    add_params_flag(p)
    add_drive_flags(p, full=False)
    fit = p.add_argument_group("fit (pm-pin calibrate MEASUREMENTS.csv)")
    fit.add_argument(
        "--out", metavar="PARAMS.toml", help="write the calibrated parameters (TOML, for --params)"
    )
    fit.add_argument(
        "--export",
        metavar="DIR",
        help="write everything regenerated from the calibration into DIR: pm_pin.toml, "
        "description/ (URDF + YAML), pm_pin.xml (MJCF), linuxcnc/, sizing.txt (design vs as built)",
    )
    fit.add_argument(
        "--poses-plan",
        type=number(1, 100_000, integer=True),
        metavar="N",
        help="fit the N most informative poses of the file (D-optimal) and validate on the others",
    )
    fit.add_argument(
        "--loss",
        choices=("huber", "soft_l1", "cauchy", "arctan", "linear"),
        default="huber",
        help="robust loss of the least squares (huber: quadratic within --f-scale-sigma, "
        "linear beyond)",
    )
    fit.add_argument(
        "--f-scale-sigma",
        type=number(0.0, 1e3, lo_open=True),
        default=3.0,
        help="where the robust loss turns linear, in standard deviations (3)",
    )
    fit.add_argument(
        "--fix",
        nargs="+",
        metavar="NAME",
        help="parameters to keep at the design (b1_side, rod2...)",
    )
    fit.add_argument(
        "--weak-limit-tol",
        type=number(0.0, 1e6, lo_open=True),
        default=1.0,
        help="fix combinations the poses know worse than this many tolerances (1)",
    )
    fit.add_argument(
        "--keep-weak",
        action="store_true",
        help="fit weakly seen combinations instead of fixing them (as effective values; "
        "those known to worse than a third of the fit's bound stay fixed, named)",
    )
    for flag, default, what in (
        ("--anchor-tol-mm", 0.5, "rail starts B_i [mm]"),
        ("--rail-tol-deg", 0.3, "rail directions [deg]"),
        ("--platform-anchor-tol-mm", 0.3, "platform anchors a_i [mm]"),
        ("--rod-tol-mm", 0.2, "rod lengths [mm]"),
        ("--zero-tol-mm", 0.5, "slider zero offsets [mm]"),
        ("--center-tol-mm", 0.5, "centre joint O1 [mm]"),
    ):
        fit.add_argument(
            flag,
            type=number(0.0, 50.0, lo_open=True),
            default=default,
            help=f"tolerance of the {what} ({default:g}): the scale of that parameter",
        )
    plan = p.add_argument_group("plan (pm-pin calibrate plan N)")
    plan.add_argument("--csv", metavar="FILE", help="write the poses (pose, target angles, joints)")
    plan.add_argument("--ngc", metavar="FILE", help="write a G-code program that visits them")
    plan.add_argument(
        "--kind",
        choices=("rotation", "tilt"),
        default="rotation",
        help="what will be measured: the full orientation (rotation) or the two tilts",
    )
    plan.add_argument(
        "--sigma-joint-mm",
        type=number(0.0, 10.0, lo_open=True),
        default=0.05,
        help="expected joint noise [mm] (0.05)",
    )
    plan.add_argument(
        "--sigma-angle-deg",
        type=number(0.0, 10.0, lo_open=True),
        default=0.01,
        help="expected orientation noise per axis [deg] (0.01)",
    )
    plan.add_argument(
        "--candidates",
        type=number(10, 1_000_000, integer=True),
        default=1500,
        help="candidate poses to choose from (1500)",
    )
    plan.add_argument(
        "--max-condition",
        type=number(1.0, 1e6),
        default=5.0,
        help="largest type I/II condition number of a pose (5: away from singularities, "
        "where a machine as built may differ most)",
    )
    plan.add_argument(
        "--seed",
        type=number(0, 2**32 - 1, integer=True),
        default=0,
        help="random seed of the candidates (0)",
    )
    plan.add_argument(
        "--dwell-s",
        type=number(0.0, 3600.0),
        default=2.0,
        help="dwell at each pose in the G-code, to measure [s] (2)",
    )
    p.set_defaults(func=_cmd_calibrate)
