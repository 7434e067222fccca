"""``pm-pin chain verify|fk|ik|view URDF YAML``: any closed chain described as URDF + closure YAML.

Units on this command line: revolute joints in deg, prismatic joints in mm,
positions in mm, orientations as roll-pitch-yaw in deg (URDF's convention,
R = Rz(yaw) Ry(pitch) Rx(roll)). JSON output is SI (m, rad) with the unit in
every key. Exit status: 0 ok; 1 when the check fails (``verify``: the chain
can move with its actuators locked other than by idle motions, or does not
close; ``fk``/``ik``: no solution from home in its working mode); 2 for bad
input (one line on stderr).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import math
import signal
import sys
import time
from typing import TYPE_CHECKING, Any

import numpy as np

from pm_pin.cli._common import Parser, UsageError, add_sweep_flags, finite, wrote

if TYPE_CHECKING:  # pragma: no cover
    from pm_pin.chain.model import ChainModel


def _load(args: argparse.Namespace, meshes_default: bool = True) -> ChainModel:
    from pm_pin.chain.model import ChainModel

    meshes = meshes_default and not args.no_meshes
    return ChainModel.from_files(
        args.urdf,
        args.yaml,
        package_dirs=args.package_dir or None,
        meshes=meshes,
        replace_joints=not args.no_replace,
    )


def _prismatic(cm: ChainModel, name: str) -> bool:
    return bool(cm.model.joints[cm.model.getJointId(name)].shortname().startswith("JointModelP"))


def _display_values(cm: ChainModel, values: np.ndarray) -> list[tuple[str, float, str]]:
    """Actuated values [m or rad] as (name, value, unit) in mm or deg."""
    out = []
    for name, v in zip(cm.actuated_names, values.tolist(), strict=True):
        if _prismatic(cm, name):
            out.append((name, v * 1e3, "mm"))
        else:
            out.append((name, math.degrees(v), "deg"))
    return out


def _from_display(cm: ChainModel, values: list[float]) -> np.ndarray:
    if len(values) != len(cm.actuated_names):
        raise UsageError(
            f"--values takes {len(cm.actuated_names)} numbers (name_mot: "
            f"{', '.join(cm.actuated_names)}), got {len(values)}"
        )
    return np.array(
        [
            v * 1e-3 if _prismatic(cm, n) else math.radians(v)
            for n, v in zip(cm.actuated_names, values, strict=True)
        ]
    )


def _frame_pose(cm: ChainModel, q: np.ndarray, frame: str) -> dict[str, Any]:
    import pinocchio as pin

    fid = cm._frame_id(frame)
    cm.residual(q)
    M = pin.updateFramePlacement(cm.model, cm.data, fid)
    return {
        "frame": frame,
        "position_m": [float(x) for x in M.translation],
        "rpy_rad": [float(x) for x in pin.rpy.matrixToRpy(M.rotation)],
    }


def _print_solution(
    cm: ChainModel, q: np.ndarray, frame: str | None, what: str, relative: bool = False
) -> None:
    residual = float(np.max(np.abs(cm.residual(q)), initial=0.0))
    print(f"{what}: closure residual {residual:.2g} (m or rad)")
    values = cm.actuated(q)
    offsets = dict(
        (name, (v, u)) for name, v, u in _display_values(cm, values - cm.actuated(cm.q_home))
    )
    head = f"  {'actuator':<32s} {'absolute':>12s}"
    print(head + (f" {'from home':>12s}" if relative else "") + "  (absolute: the joint value)")
    for name, v, unit in _display_values(cm, values):
        extra = f" {offsets[name][0]:12.6f}" if relative else ""
        print(f"  {name:<32s} {v:12.6f}{extra} {unit}")
    if frame is not None:
        pose = _frame_pose(cm, q, frame)
        xyz = ", ".join(f"{1e3 * x:.6f}" for x in pose["position_m"])
        rpy = ", ".join(f"{math.degrees(x):.6f}" for x in pose["rpy_rad"])
        print(f"  frame {frame}: position ({xyz}) mm, roll-pitch-yaw ({rpy}) deg")


def _solution_json(
    cm: ChainModel, q: np.ndarray, frame: str | None, relative: bool = False
) -> dict[str, Any]:
    out: dict[str, Any] = {
        "actuated": list(cm.actuated_names),
        "actuated_values_si": [float(x) for x in cm.actuated(q)],
        "actuated_values_are": "absolute",
        "q": [float(x) for x in q],
        "closure_residual": float(np.max(np.abs(cm.residual(q)), initial=0.0)),
    }
    if relative:
        offsets = cm.actuated(q) - cm.actuated(cm.q_home)
        out["actuated_offsets_from_home_si"] = [float(x) for x in offsets]
    if frame is not None:
        out["pose"] = _frame_pose(cm, q, frame)
    return out


def _cmd_verify(args: argparse.Namespace) -> int:
    from pm_pin.chain.mobility import format_mobility_table, mobility_report

    cm = _load(args, meshes_default=False)
    report = mobility_report(cm)
    report["home_source"] = cm.home_source
    report["replacements"] = cm.replacement.summary()
    report["mimic_joints"] = sorted(cm.mimic)
    ok = report["uncontrolled_dof"] == 0 and report["closure_residual"] <= 1e-9
    report["verified"] = bool(ok)
    if args.json:
        print(json.dumps(report))
    else:
        print(f"{args.urdf} + {args.yaml}")
        print(f"home: {cm.home_source}; joint replacements: {cm.replacement.summary()}")
        print(format_mobility_table(report), end="")
        print("verified" if ok else "NOT verified: the chain moves with its actuators locked")
    return 0 if ok else 1


def _cmd_fk(args: argparse.Namespace) -> int:
    from pm_pin.errors import ConvergenceError

    cm = _load(args, meshes_default=False)
    values = _from_display(cm, finite(args.values, "--values"))
    if args.relative:
        values = cm.actuated(cm.q_home) + values
    try:
        q = cm.fk(values)
    except ConvergenceError as exc:
        sys.stderr.write(f"pm-pin chain fk: no solution: {exc}\n")
        return 1
    if args.json:
        print(json.dumps(_solution_json(cm, q, args.frame, args.relative)))
    else:
        _print_solution(cm, q, args.frame, "closed-loop FK from home", args.relative)
    return 0


def _cmd_ik(args: argparse.Namespace) -> int:
    import pinocchio as pin

    from pm_pin.errors import ConvergenceError

    cm = _load(args, meshes_default=False)
    if args.position_mm is None and args.rpy_deg is None:
        raise UsageError("give --position-mm, --rpy-deg or both")
    position = None
    if args.position_mm is not None:
        position = np.array(finite(args.position_mm, "--position-mm")) * 1e-3
    rotation = None
    if args.rpy_deg is not None:
        rotation = pin.rpy.rpyToMatrix(*np.radians(finite(args.rpy_deg, "--rpy-deg")))
    try:
        q = cm.ik(args.frame, position, rotation)
    except ConvergenceError as exc:
        sys.stderr.write(f"pm-pin chain ik: no solution: {exc}\n")
        return 1
    if args.json:
        print(json.dumps(_solution_json(cm, q, args.frame)))
    else:
        _print_solution(cm, q, args.frame, f"closed-loop IK of frame {args.frame!r} from home")
    return 0


def _cmd_view(args: argparse.Namespace) -> int:
    from pm_pin.chain.scene import ChainScene, actuator_sweep, write_html

    cm = _load(args)
    for flag in ("amplitude_deg", "amplitude_mm"):
        value = getattr(args, flag)
        if not (math.isfinite(value) and value >= 0):
            raise UsageError(
                f"--{flag.replace('_', '-')} must be a finite number >= 0, got {value}"
            )
    times = Q = None
    if args.sweep:
        times, Q = actuator_sweep(cm, math.radians(args.amplitude_deg), args.amplitude_mm * 1e-3)
    title = f"pm_pin: {cm.model.name}"
    if args.html:
        path = write_html(args.html, cm, Q, times, title=title)
        wrote("chain view", path, "self-contained; open it in any browser")
        return 0
    import meshcat

    def stop(signum: int, frame: object) -> None:
        raise KeyboardInterrupt

    signal.signal(signal.SIGINT, stop)
    signal.signal(signal.SIGTERM, stop)
    with contextlib.redirect_stdout(io.StringIO()):  # meshcat prints the URL itself
        vis = meshcat.Visualizer()
    proc = vis.window.server_proc
    try:
        scene = ChainScene(cm, vis, title=title)
        if Q is not None:
            scene.animate(Q, times)
        print(f"meshcat viewer at {vis.url()} (Ctrl-C to stop)", flush=True)
        while True:
            time.sleep(0.2)
    except KeyboardInterrupt:
        print("stopping the viewer", flush=True)
    finally:
        if proc is not None and proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)
    return 0


def _common(p: argparse.ArgumentParser, meshes: bool) -> None:
    p.add_argument("urdf", metavar="URDF", help="the URDF tree")
    p.add_argument("yaml", metavar="YAML", help="its closure YAML (example-parallel-robots style)")
    p.add_argument("--json", action="store_true", help="print the result as JSON (SI units)")
    p.add_argument(
        "--no-replace",
        action="store_true",
        help="keep the URDF's joints (ignore the YAML's joint_name/joint_type replacements)",
    )
    if meshes:
        p.add_argument("--no-meshes", action="store_true", help="load no geometry (a skeleton)")
        p.add_argument(
            "--package-dir",
            action="append",
            metavar="DIR",
            help="folder to resolve package:// mesh paths in (repeatable)",
        )
    else:
        p.set_defaults(no_meshes=True, package_dir=None)


def register(sub: argparse._SubParsersAction[Parser]) -> None:
    """Add ``pm-pin chain`` and its sub-commands to the ``pm-pin`` parser."""
    chain = sub.add_parser(
        "chain", help="any closed chain (URDF + closure YAML): verify, fk, ik, view"
    )
    csub = chain.add_subparsers(dest="chain_command", metavar="COMMAND", parser_class=Parser)
    csub.required = True

    p = csub.add_parser("verify", help="load, assemble and print the mobility table")
    _common(p, meshes=False)
    p.set_defaults(func=_cmd_verify)

    p = csub.add_parser("fk", help="closed-loop FK from home for actuated joint values")
    _common(p, meshes=False)
    p.add_argument(
        "--values",
        nargs="+",
        type=float,
        required=True,
        metavar="V",
        help="actuated joint values in name_mot order: deg (revolute) or mm (prismatic)",
    )
    p.add_argument("--relative", action="store_true", help="values are offsets from home")
    p.add_argument("--frame", metavar="NAME", help="also print this frame's pose")
    p.set_defaults(func=_cmd_fk)

    p = csub.add_parser("ik", help="closed-loop IK from home for a frame's position/orientation")
    _common(p, meshes=False)
    p.add_argument("--frame", required=True, metavar="NAME", help="the frame to place")
    p.add_argument("--position-mm", nargs=3, type=float, metavar=("X", "Y", "Z"))
    p.add_argument("--rpy-deg", nargs=3, type=float, metavar=("ROLL", "PITCH", "YAW"))
    p.set_defaults(func=_cmd_ik)

    p = csub.add_parser("view", help="meshcat view: live, or a self-contained HTML file")
    _common(p, meshes=True)
    p.add_argument("--html", metavar="FILE", help="write an offline HTML page instead")
    add_sweep_flags(p)
    p.set_defaults(func=_cmd_view)

    from pm_pin.cli.machine import register_chain_export

    register_chain_export(csub)
