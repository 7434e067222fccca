"""``pm-pin machine verify|ik|fk|view|export mjcf MACHINE.toml`` and ``pm-pin chain export mjcf``.

A machine file (:mod:`pm_pin.machine.file`) names a chain, its task
coordinates and its actuators. Units on this command line: X Y Z in mm, A B C
in deg (R = Rz(C) Ry(B) Rx(A)); prismatic actuators in mm, revolute ones in
deg. ``--json`` prints the same numbers with the unit in every key. Exit
status: 0 ok; 1 when the check fails (``verify``: not verified; ``ik``/``fk``:
no solution from home in its working mode, or actuated values outside the
limits); 2 for bad input (one line on stderr).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import TYPE_CHECKING, Any

import numpy as np

from pm_pin.cli._common import (
    Parser,
    UsageError,
    add_sweep_flags,
    finite,
    output_file,
    status,
    wrote,
)

if TYPE_CHECKING:  # pragma: no cover
    from pm_pin.machine.model import Machine


def _load(args: argparse.Namespace) -> Machine:
    from pm_pin.machine.model import Machine

    return Machine.load(args.machine)


def _factors(units: list[str]) -> np.ndarray:
    """SI per display unit: mm -> 1e-3 m, deg -> pi/180 rad."""
    return np.array([1e-3 if u == "mm" else math.pi / 180.0 for u in units])


def _values(m: Machine, values: list[float], flag: str, n: int, names: list[str]) -> np.ndarray:
    if len(values) != n:
        raise UsageError(f"{flag} takes {n} numbers ({', '.join(names)}), got {len(values)}")
    return np.array(finite(values, flag))


def _task_display(m: Machine, task_si: np.ndarray) -> dict[str, float]:
    units = m.task_units()
    shown = task_si / _factors(units)
    return {f"{k}_{u}": float(v) for k, u, v in zip(m.task, units, shown, strict=True)}


def _actuated_display(m: Machine, act_si: np.ndarray) -> dict[str, float]:
    units = m.units()
    shown = act_si / _factors(units)
    return {f"{a.joint}_{u}": float(v) for a, u, v in zip(m.actuators, units, shown, strict=True)}


def _limit_problem(m: Machine, act_si: np.ndarray) -> str | None:
    from pm_pin.errors import JointLimitViolation

    try:
        m.check_limits(act_si)
    except JointLimitViolation as exc:
        return str(exc)
    return None


def _print_pair(m: Machine, task_si: np.ndarray, act_si: np.ndarray, what: str) -> None:
    print(f"{m.name}: {what}")
    for key, v in _task_display(m, task_si).items():
        letter, unit = key.split("_", 1)
        print(f"  {letter} {v:14.6f} {unit}")
    for a, (_, v), unit in zip(
        m.actuators, _actuated_display(m, act_si).items(), m.units(), strict=True
    ):
        print(f"  {a.joint:<24s} {v:14.6f} {unit}")


def _cmd_verify(args: argparse.Namespace) -> int:
    from pm_pin.chain.mobility import format_mobility_table

    m = _load(args)
    report = m.verify()
    if args.json:
        out = {
            "machine": m.name,
            "task": list(m.task),
            "verified": report["verified"],
            "dof": report["dof"],
            "actuated": m.n_actuated,
            "home_fk_error_mm": report["home_fk_error_mm"],
            "home_fk_error_deg": report["home_fk_error_deg"],
            "home_ik_error_mm_or_deg": report["home_ik_error"],
            "home_within_limits": report["home_within_limits"],
            "uncommanded_motion_mm": report["uncommanded_motion_mm"],
            "orientation_change_deg": report["orientation_change_deg"],
            "problems": report["problems"],
            "mobility": {
                k: v
                for k, v in report.items()
                if k
                in (
                    "jacobian_dof",
                    "idle_dof",
                    "uncontrolled_dof",
                    "gruebler_dof",
                    "redundant_constraints",
                    "constraint_rows",
                    "singularity_margin",
                    "near_singular",
                    "closure_residual",
                    "nv",
                    "parts",
                )
            },
        }
        print(json.dumps(out))
    else:
        print(f"{m.name} ({args.machine}): task {' '.join(m.task)}, tool frame {m.tool_frame}")
        print(format_mobility_table(report), end="")
        print(
            f"home: FK error {report['home_fk_error_mm']:.3g} mm / "
            f"{report['home_fk_error_deg']:.3g} deg, IK error {report['home_ik_error']:.3g} "
            f"(mm or deg), within limits: {report['home_within_limits']}"
        )
        print(
            f"uncommanded position moves {report['uncommanded_motion_mm']:.3g} mm; "
            + (
                f"orientation changes {report['orientation_change_deg']:.3g} deg"
                if "A" not in m.task
                else "orientation commanded"
            )
        )
        for p in report["problems"]:
            print(f"problem: {p}")
        print("verified" if report["verified"] else "NOT verified")
    return 0 if report["verified"] else 1


def _cmd_ik(args: argparse.Namespace) -> int:
    from pm_pin.errors import ConvergenceError

    m = _load(args)
    names = [f"{k} [{u}]" for k, u in zip(m.task, m.task_units(), strict=True)]
    task = _values(m, args.task, "--task", len(m.task), names) * _factors(m.task_units())
    try:
        act = m.ik(task)
    except ConvergenceError as exc:
        sys.stderr.write(f"pm-pin machine ik: no solution: {exc}\n")
        return 1
    return _report(args, m, task, act, "IK from home")


def _cmd_fk(args: argparse.Namespace) -> int:
    from pm_pin.errors import ConvergenceError

    m = _load(args)
    names = [f"{a.joint} [{u}]" for a, u in zip(m.actuators, m.units(), strict=True)]
    act = _values(m, args.values, "--values", m.n_actuated, names) * _factors(m.units())
    try:
        task = m.fk(act)
    except ConvergenceError as exc:
        sys.stderr.write(f"pm-pin machine fk: no solution: {exc}\n")
        return 1
    return _report(args, m, task, act, "FK from home")


def _report(
    args: argparse.Namespace, m: Machine, task: np.ndarray, act: np.ndarray, what: str
) -> int:
    problem = _limit_problem(m, act)
    if args.json:
        out: dict[str, Any] = {
            "machine": m.name,
            "task": _task_display(m, task),
            "actuated": _actuated_display(m, act),
            "within_limits": problem is None,
        }
        print(json.dumps(out))
    else:
        _print_pair(m, task, act, what)
    if problem is not None:
        sys.stderr.write(f"pm-pin machine {args.machine_command}: outside the limits: {problem}\n")
        return 1
    return 0


def _cmd_view(args: argparse.Namespace) -> int:
    from pm_pin.chain.scene import actuator_sweep, write_html

    m = _load(args)
    path = output_file(args.html, "--html")
    for flag in ("amplitude_deg", "amplitude_mm"):
        value = getattr(args, flag)
        if not (math.isfinite(value) and value >= 0):
            raise UsageError(
                f"--{flag.replace('_', '-')} must be a finite number >= 0, got {value}"
            )
    times = Q = None
    if args.sweep:
        times, Q = actuator_sweep(m.cm, math.radians(args.amplitude_deg), args.amplitude_mm * 1e-3)
    write_html(path, m.cm, Q, times, title=f"pm_pin machine: {m.name}")
    wrote("machine view", path, "self-contained; open it in any browser")
    return 0


def _cmd_export_mjcf(args: argparse.Namespace) -> int:
    from pm_pin.export.mjcf_chain import write_chain_mjcf

    m = _load(args)
    path = output_file(args.file, "FILE")
    out = write_chain_mjcf(path, m.cm, extra_sites=(m.tool_frame,))
    _say_written("machine export mjcf", path, out.notes)
    return 0


def _cmd_export_linuxcnc(args: argparse.Namespace) -> int:
    from pm_pin.export.linuxcnc_machine import component_name, write_machine_linuxcnc

    m = _load(args)
    paths = write_machine_linuxcnc(
        m, args.dir, name=args.name, display=args.display, steppers=not args.loop_back
    )
    name = args.name or component_name(m)
    print(f"machine export linuxcnc: wrote {len(paths)} files to {args.dir}")
    print(f"  sudo halcompile --install {args.dir}/{name}.comp && linuxcnc {args.dir}/{name}.ini")
    return 0


def _cmd_chain_export_mjcf(args: argparse.Namespace) -> int:
    from pm_pin.chain.model import ChainModel
    from pm_pin.export.mjcf_chain import write_chain_mjcf

    cm = ChainModel.from_files(
        args.urdf, args.yaml, meshes=False, replace_joints=not args.no_replace
    )
    path = output_file(args.file, "FILE")
    out = write_chain_mjcf(path, cm)
    _say_written("chain export mjcf", path, out.notes)
    return 0


def _say_written(command: str, path: str, notes: tuple[str, ...]) -> None:
    wrote(command, path, "MJCF: bodies, exact inertias, closures as equalities, gear-1 motors")
    for note in notes:
        status(command, f"note: {note}")


def register_chain_export(csub: argparse._SubParsersAction[Parser]) -> None:
    """Add ``pm-pin chain export mjcf URDF YAML FILE`` to ``pm-pin chain``'s sub-commands."""
    p = csub.add_parser("export", help="write the chain for another tool (mjcf: MuJoCo)")
    esub = p.add_subparsers(dest="export_format", metavar="FORMAT", parser_class=Parser)
    esub.required = True
    e = esub.add_parser("mjcf", help="MJCF model for MuJoCo, built from the Pinocchio model")
    e.add_argument("urdf", metavar="URDF", help="the URDF tree")
    e.add_argument("yaml", metavar="YAML", help="its closure YAML (example-parallel-robots style)")
    e.add_argument("file", metavar="FILE", help="the MJCF file to write")
    e.add_argument(
        "--no-replace",
        action="store_true",
        help="keep the URDF's joints (ignore the YAML's joint_name/joint_type replacements)",
    )
    e.set_defaults(func=_cmd_chain_export_mjcf)


def register(sub: argparse._SubParsersAction[Parser]) -> None:
    """Add ``pm-pin machine`` and its sub-commands to the ``pm-pin`` parser."""
    machine = sub.add_parser(
        "machine", help="a machine file (chain + task + actuators): verify, ik, fk, view, export"
    )
    msub = machine.add_subparsers(dest="machine_command", metavar="COMMAND", parser_class=Parser)
    msub.required = True

    def common(p: argparse.ArgumentParser, json_flag: bool = True) -> None:
        p.add_argument("machine", metavar="MACHINE.toml", help="the machine file")
        if json_flag:
            p.add_argument("--json", action="store_true", help="print JSON (mm, deg in the keys)")

    p = msub.add_parser("verify", help="mobility at home, home consistency, limits")
    common(p)
    p.set_defaults(func=_cmd_verify)

    p = msub.add_parser("ik", help="actuated values for task coordinates (from home)")
    common(p)
    p.add_argument(
        "--task",
        nargs="+",
        type=float,
        required=True,
        metavar="V",
        help="task coordinates in the machine's order: X Y Z in mm, A B C in deg",
    )
    p.set_defaults(func=_cmd_ik)

    p = msub.add_parser("fk", help="task coordinates for actuated values (from home)")
    common(p)
    p.add_argument(
        "--values",
        nargs="+",
        type=float,
        required=True,
        metavar="V",
        help="actuated values in the file's order: mm (prismatic) or deg (revolute)",
    )
    p.set_defaults(func=_cmd_fk)

    p = msub.add_parser("view", help="a self-contained meshcat HTML page of the machine")
    common(p, json_flag=False)
    p.add_argument("--html", required=True, metavar="FILE", help="the HTML file to write")
    add_sweep_flags(p)
    p.set_defaults(func=_cmd_view)

    p = msub.add_parser("export", help="write the machine for another tool (mjcf: MuJoCo)")
    esub = p.add_subparsers(dest="export_format", metavar="FORMAT", parser_class=Parser)
    esub.required = True
    e = esub.add_parser("mjcf", help="MJCF model for MuJoCo (payload included, tool frame a site)")
    e.add_argument("machine", metavar="MACHINE.toml", help="the machine file")
    e.add_argument("file", metavar="FILE", help="the MJCF file to write")
    e.set_defaults(func=_cmd_export_mjcf)
    e = esub.add_parser(
        "linuxcnc", help="LinuxCNC 2.9: kinematics component on the C core, HAL, INI"
    )
    e.add_argument("machine", metavar="MACHINE.toml", help="the machine file")
    e.add_argument("dir", metavar="DIR", help="the folder to write")
    e.add_argument("--name", default=None, help="component name (default: <machine>_kins)")
    e.add_argument(
        "--display", default="axis", metavar="PROG",
        help="[DISPLAY] DISPLAY, started as 'PROG -ini FILE' (default: axis)",
    )  # fmt: skip
    e.add_argument(
        "--loop-back", action="store_true",
        help="each joint's command looped back as its feedback, no step generators "
        "(a kinematics check)",
    )  # fmt: skip
    e.set_defaults(func=_cmd_export_linuxcnc)

    from pm_pin.cli import machine_motion, machine_workspace

    machine_motion.register(msub)
    machine_workspace.register(msub)
