"""Closed-chain engine timings: every robot of example-parallel-robots, our own chains, the
paper's mechanism, and Gepetto's toolbox where it can run. Medians, BLAS on one thread.

Run:  python benchmarks/chain.py [--samples N] [--toolbox-calls K] [--no-toolbox]

Per robot (meshes off), all from the home configuration (assembled on loading):

- FK cold: actuated joints moved by +0.05 rad (+5 mm prismatic) from home, solved from
  home by ``cm.fk`` (which keeps no warm start: the toolbox's protocol below);
- IK cold: the pose of one frame (the body of the last joint, or ``platform_centre``)
  at that FK solution, solved from home by ``cm.ik`` (the toolbox's protocol);
- FK warm: along a path of N samples (each actuator a sine of 0.05 rad / 5 mm, out of
  phase), each from the previous solution, by a servo (``cm.servo()``: it owns the
  warm start);
- IK warm: the pose of that frame along the same path, each from the previous solution,
  by a servo.

The paper's mechanism: closed-loop FK and IK along a 1 kHz trajectory of the paper's kind
(targets 67 us and 50 us median), by a servo (``cm.servo()``), and the floor from the same run: one
``pin.forwardKinematics`` + ``computeJointJacobians`` + ``updateFramePlacement`` +
``getFrameJacobian``.

Toolbox (toolbox-parallel-robots + example-parallel-robots' own loader, pin 3.3.1, in the
benchmark-only venv /tmp/toolbox_venv33, never a dependency; built with ``python3 -m venv
/tmp/toolbox_venv33 && /tmp/toolbox_venv33/bin/pip install pin==3.3.1 scipy casadi
qpsolvers pyyaml`` and the two Gepetto repositories' sources on its path, e.g. a ``.pth``
file in its site-packages naming their checkouts): its loader on the same files (the
paper's mechanism too, as ``description/`` ships it), its mount
(``closedLoopMountProximal``) for q*, then FK = ``closedLoopForwardKinematicsScipy`` with
the motors at q* + 0.05 from q*, IK = ``closedLoopInverseKinematicsScipy`` of the frame's
pose there from q*; residual norms reported. The script prints
``toolbox: not available (reason)`` when that venv is absent or fails.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import _bench  # first: it pins BLAS to one thread before numpy loads
import numpy as np
import pinocchio as pin

from pm_pin import Mechanism, rotation_xyz
from pm_pin.chain import ChainModel

DATA = Path(__file__).resolve().parents[1] / "tests" / "data"
TOOLBOX_PYTHON = Path("/tmp/toolbox_venv33/bin/python")
STEP_RAD, STEP_M = 0.05, 0.005

#: name -> (URDF, YAML) under tests/data; the robots that load (docs/robots.md).
ROBOTS = {
    "5bar_linkage": "example_parallel_robots/5bar_linkage",
    "5bar_linkage_iso3d": "example_parallel_robots/5bar_linkage_iso3d",
    "5bar_linkage_iso6d": "example_parallel_robots/5bar_linkage_iso6d",
    "battobot_6d": "example_parallel_robots/battobot_6d",
    "cassie_like": "example_parallel_robots/cassie_like",
    "digit_like": "example_parallel_robots/digit_like",
    "digit_like_2legs": "example_parallel_robots/digit_like_2legs",
    "digit_like_2legs_6D": "example_parallel_robots/digit_like_2legs_6D",
    "digit_like_2legs_old": "example_parallel_robots/digit_like_2legs_old",
    "disney_like": "example_parallel_robots/disney_like",
    "old/digit_like_2legs": "example_parallel_robots/old/digit_like_2legs",
    "robot_delta": "example_parallel_robots/robot_delta",
    "talos_like": "example_parallel_robots/talos_like",
    "true_talos_2_legs": "example_parallel_robots/true_talos_2_legs",
    "wl16_like": "example_parallel_robots/wl16_like",
    "own/four_bar": "own/four_bar",
    "own/agile_eye": "own/agile_eye",
    "own/stewart": "own/stewart",
    # the paper's 3-PSU/S as the project ships it (description/, from `pm-pin export`)
    "paper/pm_pin": "../../description",
}


def _files(folder: str) -> tuple[Path, Path]:
    """The URDF and closure YAML of a robot folder (``robot.yaml``, else the only one)."""
    d = (DATA / folder).resolve()
    urdf = next(iter(sorted(d.glob("*.urdf"))))
    yaml = d / "robot.yaml"
    return urdf, yaml if yaml.exists() else next(iter(sorted(d.glob("*.yaml"))))


def _load(folder: str) -> ChainModel:
    urdf, yaml = _files(folder)
    return ChainModel.from_files(urdf, yaml, meshes=False)


def _ik_frame(cm: ChainModel) -> str:
    if cm.model.existFrame("platform_centre"):
        return "platform_centre"
    j = cm.model.njoints - 1
    return next(f.name for f in cm.model.frames if f.parentJoint == j and f.type == pin.BODY)


def _steps(cm: ChainModel) -> np.ndarray:
    return np.array(
        [
            STEP_M
            if cm.model.joints[cm.model.getJointId(n)].shortname().startswith("JointModelP")
            else STEP_RAD
            for n in cm.actuated_names
        ]
    )


def _median_us(times: list[float]) -> float:
    return statistics.median(times) * 1e6


def bench_robot(name: str, samples: int) -> dict[str, object]:
    cm = _load(ROBOTS[name])
    home = np.array(cm.q_home)
    qa0, step = cm.actuated(home), _steps(cm)
    out: dict[str, object] = {"robot": name, "nq": cm.nq, "nv": cm.nv}
    # FK cold, the toolbox's protocol
    target = qa0 + step
    cold = []
    try:
        for _ in range(20):
            t0 = time.perf_counter()
            q = cm.fk(target, home)
            cold.append(time.perf_counter() - t0)
        out["fk_cold_us"] = _median_us(cold)
        out["fk_cold_residual"] = float(np.linalg.norm(cm.residual(q)))
        # IK cold, the toolbox's protocol: the frame's pose there, solved from home
        frame = _ik_frame(cm)
        M = pin.updateFramePlacement(cm.model, cm.data, cm.model.getFrameId(frame))
        p, R = np.array(M.translation), np.array(M.rotation)
        cold = []
        for _ in range(20):
            t0 = time.perf_counter()
            cm.ik(frame, p, R, home)
            cold.append(time.perf_counter() - t0)
        out["ik_cold_us"] = _median_us(cold)
    except Exception as exc:  # near a singularity: say so, go on
        out["cold_error"] = str(exc).splitlines()[0][:120]
    # warm along a path
    phase = np.linspace(0.0, np.pi, len(qa0), endpoint=False)
    theta = np.linspace(0.0, 2 * np.pi, samples)[:, None]
    path = qa0 + step * np.sin(theta + phase)
    try:
        Q = cm.fk_path(path[:1])
        warm, servo = [], cm.servo(Q[0])
        for qa in path:
            t0 = time.perf_counter()
            servo.fk(qa)
            warm.append(time.perf_counter() - t0)
        out["fk_warm_us"] = _median_us(warm)
        Q = cm.fk_path(path)
        frame = _ik_frame(cm)
        fid = cm.model.getFrameId(frame)
        poses = []
        for qk in Q:
            cm.residual(qk)
            M = pin.updateFramePlacement(cm.model, cm.data, fid)
            poses.append((np.array(M.translation), np.array(M.rotation)))
        iks, servo = [], cm.servo(Q[0])
        for p, R in poses:
            t0 = time.perf_counter()
            servo.ik(frame, p, R)
            iks.append(time.perf_counter() - t0)
        out["ik_frame"] = frame
        out["ik_warm_us"] = _median_us(iks)
    except Exception as exc:  # a robot near a singularity: say so, go on
        out["warm_error"] = str(exc).splitlines()[0][:120]
    return out


def bench_mechanism(samples: int, repeats: int = 3) -> dict[str, float]:
    mech = Mechanism()
    cm = mech.pinocchio()
    t = np.linspace(0.0, 1.0, samples)
    amp = np.radians(10.0)
    R = rotation_xyz(
        amp * np.sin(2 * np.pi * t), amp * np.sin(4 * np.pi * t), amp * np.sin(2 * np.pi * t + 1)
    )
    S = mech.ik(R)
    q_start = cm.fk(S[0])
    fk, ik = [], []
    for _ in range(repeats):
        servo = cm.servo(q_start)
        for s in S:
            t0 = time.perf_counter()
            servo.fk(s)
            fk.append(time.perf_counter() - t0)
        servo = cm.servo(q_start)
        for Rn in R:
            t0 = time.perf_counter()
            servo.ik(Rn)
            ik.append(time.perf_counter() - t0)
    m, d, fid = cm.model, cm.data, cm.platform_frame
    lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED

    def floor() -> None:
        pin.forwardKinematics(m, d, q_start)
        pin.computeJointJacobians(m, d)
        pin.updateFramePlacement(m, d, fid)
        pin.getFrameJacobian(m, d, fid, lwa)

    err = max(float(np.max(np.abs(cm.travels(cm.ik(Rn)) - mech.ik(Rn)))) for Rn in R[::50])
    return {
        "fk_us": _median_us(fk),
        "ik_us": _median_us(ik),
        "floor_us": _bench.median_time(floor, 20000) * 1e6,
        "max_travel_error_m": err,
    }


#: Run in the toolbox's venv (pin 3.3.1); prints one JSON line per robot.
TOOLBOX_SCRIPT = r"""
import contextlib, io, json, statistics, sys, time, types
import numpy as np
import pinocchio as pin
stub = types.ModuleType("pinocchio.casadi")  # no PyPI pin has pinocchio.casadi: the casadi
stub.Model = type("NoCasadiModel", (), {})   # paths are not used, the import must succeed
sys.modules["pinocchio.casadi"] = stub
pin.casadi = stub
from pinocchio.robot_wrapper import RobotWrapper

def _no_meshes(filename, *args, **kwargs):  # the test data ships no meshes
    return RobotWrapper(pin.buildModelFromUrdf(filename), pin.GeometryModel(), pin.GeometryModel())

RobotWrapper.BuildFromURDF = staticmethod(_no_meshes)
from example_parallel_robots.loader_tools import completeRobotLoader
from toolbox_parallel_robots.constraints import constraintsResidual
from toolbox_parallel_robots.forward_kinematics import closedLoopForwardKinematicsScipy
from toolbox_parallel_robots.inverse_kinematics import closedLoopInverseKinematicsScipy
from toolbox_parallel_robots.mounting import closedLoopMountProximal

class QArr(np.ndarray):  # their FK tests `q_prec == []`, which numpy >= 2 refuses
    def __eq__(self, other):
        if isinstance(other, list) and not other:
            return False
        return np.ndarray.__eq__(self, other)

def quiet(fn):
    with contextlib.redirect_stdout(io.StringIO()):
        return fn()

def timed(fn, n):
    ts, out = [], None
    for _ in range(n):
        t0 = time.perf_counter(); out = quiet(fn); ts.append(time.perf_counter() - t0)
    return out, statistics.median(ts) * 1e6

jobs = json.loads(sys.argv[1])
for job in jobs:
    r = {"robot": job["robot"]}
    try:
        model, cms, act, _, _ = quiet(lambda: completeRobotLoader(
            job["dir"], job["urdf"], job["yaml"], False))
        data = model.createData()
        cds = [c.createData() for c in cms]
        res = lambda q: float(np.linalg.norm(constraintsResidual(model, data, cms, cds, q)))
        qs = quiet(lambda: closedLoopMountProximal(model, data, cms, cds, max_it=100))
        r["mount_residual"] = res(qs)
        steps = np.array([job["step"][n] for n in (model.names[i] for i in act.mot_joints_ids)])
        qmot = qs[act.mot_ids_q] + steps
        q_fk, r["fk_us"] = timed(lambda: closedLoopForwardKinematicsScipy(
            model, data, cms, cds, act, qmot, qs.view(QArr)), job["calls"])
        q_fk = np.asarray(q_fk)
        r["fk_residual"] = res(q_fk)
        fid = model.getFrameId(job["frame"])
        pin.framesForwardKinematics(model, data, q_fk)
        target = pin.SE3(data.oMf[fid])
        q_ik, r["ik_us"] = timed(lambda: closedLoopInverseKinematicsScipy(
            model, data, cms, cds, target, qs, name_eff=job["frame"]), job["calls"])
        pin.framesForwardKinematics(model, data, np.asarray(q_ik))
        r["ik_residual"] = res(np.asarray(q_ik))
        r["ik_pose_error"] = float(np.linalg.norm(pin.log6(target.actInv(data.oMf[fid])).vector))
    except Exception as exc:
        r["error"] = repr(exc)[:160]
    print(json.dumps(r), flush=True)
"""


def bench_toolbox(calls: int) -> tuple[dict[str, dict[str, object]], str]:
    """Toolbox results per robot, or ({}, the reason it cannot run)."""
    if not TOOLBOX_PYTHON.exists():
        return {}, f"{TOOLBOX_PYTHON} is absent (the module docstring says how to build it)"
    jobs = []
    for name, folder in ROBOTS.items():
        if folder.startswith("own/"):  # ours only: the toolbox has no closed form to meet
            continue
        cm = _load(folder)
        urdf, yaml = _files(folder)
        jobs.append(
            {
                "robot": name,
                "dir": str(urdf.parent) + "/",
                "urdf": urdf.name,
                "yaml": yaml.name,
                "frame": _ik_frame(cm),
                "step": dict(zip(cm.actuated_names, _steps(cm).tolist(), strict=True)),
                "calls": calls,
            }
        )
    with tempfile.NamedTemporaryFile("w", suffix=".py", delete=False) as fh:
        fh.write(TOOLBOX_SCRIPT)
        script = fh.name
    try:
        proc = subprocess.run(
            [str(TOOLBOX_PYTHON), script, json.dumps(jobs)],
            capture_output=True,
            text=True,
            timeout=3600,
            env={"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "PATH": "/usr/bin:/bin"},
        )
    except (OSError, subprocess.TimeoutExpired) as exc:
        return {}, f"running {TOOLBOX_PYTHON} failed: {exc}"
    finally:
        Path(script).unlink(missing_ok=True)
    results = {}
    for line in proc.stdout.splitlines():
        if line.startswith("{"):
            r = json.loads(line)
            results[r["robot"]] = r
    if not results:
        tail = (proc.stderr.strip().splitlines() or ["no output"])[-1]
        return {}, f"the toolbox venv did not run: {tail[:160]}"
    return results, ""


def _fmt(x: object, spec: str = "9.1f") -> str:
    return format(x, spec) if isinstance(x, float) else f"{'-':>9s}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=200, help="samples of the warm paths (200)")
    ap.add_argument("--toolbox-calls", type=int, default=5, help="toolbox calls per robot (5)")
    ap.add_argument("--no-toolbox", action="store_true", help="skip the toolbox")
    args = ap.parse_args()

    mech = bench_mechanism(max(args.samples, 1000))
    print("The paper's 3-PSU/S on the chain engine (1 kHz trajectory, median per call):")
    print(f"  closed-loop FK {mech['fk_us']:7.1f} us  (target <= 67)")
    print(f"  closed-loop IK {mech['ik_us']:7.1f} us  (target <= 50)")
    print(
        f"  floor: FK + joint Jacobians + one frame Jacobian {mech['floor_us']:.2f} us; "
        f"IK vs closed form max {mech['max_travel_error_m']:.1e} m"
    )

    tb: dict[str, dict[str, object]] = {}
    reason = "skipped (--no-toolbox)"
    if not args.no_toolbox:
        tb, reason = bench_toolbox(args.toolbox_calls)
    print()
    head = (
        f"{'robot':22s} {'nq/nv':>7s} {'FK cold':>9s} {'IK cold':>9s} {'FK warm':>9s} "
        f"{'IK warm':>9s} | "
        f"{'tb FK':>9s} {'tb FK res':>9s} {'tb IK':>9s} {'tb IK res':>9s}  (us; res = |c|)"
    )
    print(head)
    for name in ROBOTS:
        r = bench_robot(name, args.samples)
        t = tb.get(name, {})
        print(
            f"{name:22s} {r['nq']:>3d}/{r['nv']:<3d} {_fmt(r.get('fk_cold_us'))} "
            f"{_fmt(r.get('ik_cold_us'))} {_fmt(r.get('fk_warm_us'))} "
            f"{_fmt(r.get('ik_warm_us'))} | "
            f"{_fmt(t.get('fk_us'))} "
            f"{_fmt(t.get('fk_residual'), '9.1e')} {_fmt(t.get('ik_us'))} "
            f"{_fmt(t.get('ik_residual'), '9.1e')}"
            + (f"  [ours: {r.get('cold_error') or r['warm_error']}]" if "warm_error" in r else "")
            + (f"  [toolbox: {t['error']}]" if "error" in t else "")
        )
    if not tb:
        print(f"toolbox: not available ({reason})")


if __name__ == "__main__":
    sys.exit(main())
