"""The compiled core (pm_pin.core) against Rhoban's placo, on the same URDFs and targets.

Run:  python benchmarks/core.py [--samples N] [--repeats K] [--rounds R] [--no-placo]

Robots: 5bar_linkage and robot_delta (example-parallel-robots), the paper's 3-PSU/S as
``description/`` ships it, and our 6-UPS Stewart platform (tests/data/own/stewart).
Per robot, meshes off, from the home configuration:

- FK warm: a path of N samples (each actuator between home and home + 0.05 rad / 5 mm,
  a sine out of phase with the others), each solved from the previous solution;
- FK cold: actuators at home + 0.05 rad / + 5 mm, solved from home, K times;
- IK warm: the pose of one frame (``platform_centre``, else the body of the last joint)
  along that FK path, each from the previous solution; IK cold: the pose at the cold FK
  target, from home.

Ours: ``CoreChain.fk`` / ``ik`` (the guess is an argument) to |c| <= 1e-12, one Python
call per solve (row ``core``); the largest |c| over every solution, evaluated by
Pinocchio through ``ChainModel.residual``, is printed. Row ``batch``: the same solves in
``fk_batch`` / ``ik_batch`` calls of 10 solves (warm: ``path=True``), the time per solve,
i.e. with the Python around each call amortised (nearer what a C caller, e.g. a LinuxCNC
component, pays). For reference the Python engine (``ChainModel.fk`` / ``ik``,
with its warm start) is timed on the same targets (row ``python``).

placo (Rhoban, PyPI placo 0.10.2 with its own pin 3.8) runs in a benchmark-only venv,
never a dependency of pm_pin::

    python3 -m venv /tmp/placo-venv && /tmp/placo-venv/bin/pip install placo pyyaml

The benchmark starts benchmarks/_placo_worker.py there as a subprocess and gives it, per
robot, the URDF without meshes (placo needs every mesh file it names) and with the
closure YAML's joint replacements written out as chains of revolutes (a U joint as two,
a ball as three, FIXED as fixed), the closures, the actuated joints, the home
configuration and the same targets. In placo a '3d' closure is a hard relative-position
task and a '6d' closure a hard relative-position plus relative-orientation task, masked
to the rows our model finds independent (x, y, yaw for the planar loops: placo's QP
fails on the redundant rows of a hard '6d' closure of a planar loop); its floating base
is masked, limits are off; FK masks the actuated joints, IK adds a frame task (hard where
our IK system is square, soft otherwise: a pose of a 2-DOF robot over-determines it).
placo reports the error from before its last step, so the worker evaluates |c| itself:
each timed placo call is exactly the number of ``solve`` steps that reaches |c| <= 1e-12
(found in an untimed pass from the same state), and its residual is checked after.

Timing: both processes are pinned to one core; the rounds alternate (ours, placo, ours,
...) and every figure is a median over all the calls of all rounds [us].
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import _bench  # noqa: F401 - first: it pins BLAS to one thread before numpy loads
import numpy as np
import pinocchio as pin

from pm_pin.chain import ChainModel
from pm_pin.core import CoreChain

ROOT = Path(__file__).resolve().parents[1]
PLACO_PYTHON = Path("/tmp/placo-venv/bin/python")
WORKER = Path(__file__).resolve().parent / "_placo_worker.py"
STEP_RAD, STEP_M = 0.05, 0.005
TOL = 1e-12

#: name -> (URDF, closure YAML), relative to the repository
ROBOTS = {
    "5bar_linkage": "tests/data/example_parallel_robots/5bar_linkage",
    "robot_delta": "tests/data/example_parallel_robots/robot_delta",
    "paper 3-PSU/S": "description",
    "own/stewart": "tests/data/own/stewart",
}


def _files(folder: str) -> tuple[Path, Path]:
    d = ROOT / folder
    urdf = next(iter(sorted(d.glob("*.urdf"))))
    yml = d / "robot.yaml"
    return urdf, yml if yml.exists() else next(iter(sorted(d.glob("*.yaml"))))


def _ik_frame(cm: ChainModel) -> str:
    if cm.model.existFrame("platform_centre"):
        return "platform_centre"
    j = cm.model.njoints - 1
    return next(f.name for f in cm.model.frames if f.parentJoint == j and f.type == pin.BODY)


def _steps(cm: ChainModel) -> np.ndarray:
    short = [cm.model.joints[cm.model.getJointId(n)].shortname() for n in cm.actuated_names]
    return np.array([STEP_M if s.startswith("JointModelP") else STEP_RAD for s in short])


# ------------------------------------------------------------ the URDF placo reads
def placo_urdf(cm: ChainModel) -> str:
    """The URDF without meshes, with the YAML's replacements as revolute chains."""
    root = ET.fromstring(cm.urdf)
    for link in root.findall("link"):
        for tag in ("visual", "collision"):
            for el in link.findall(tag):
                link.remove(el)
    joints = {j.get("name"): j for j in root.findall("joint")}
    for name, kind in zip(cm.spec.replace_names, cm.spec.replace_types, strict=True):
        j = joints[name]
        if kind == "FIXED":
            j.set("type", "fixed")
            for tag in ("axis", "limit"):
                for el in j.findall(tag):
                    j.remove(el)
            continue
        axes = {"X": "1 0 0", "Y": "0 1 0", "Z": "0 0 1"}
        letters = kind.split("_")[1] if kind.startswith("UJOINT") else "XYZ"
        parent, child = j.find("parent").get("link"), j.find("child").get("link")
        origin = j.find("origin")
        root.remove(j)
        links = [parent] + [f"{name}_{a}_link" for a in letters[:-1]] + [child]
        for k, a in enumerate(letters):
            if k < len(letters) - 1:
                ET.SubElement(root, "link", name=links[k + 1])
            sub = ET.SubElement(root, "joint", name=f"{name}_{a}", type="continuous")
            ET.SubElement(sub, "parent", link=links[k])
            ET.SubElement(sub, "child", link=links[k + 1])
            if k == 0 and origin is not None:
                sub.append(origin)
            ET.SubElement(sub, "axis", xyz=axes[a])
    return ET.tostring(root, encoding="unicode")


def placo_home(cm: ChainModel) -> dict[str, float]:
    """Our home as placo's joint values: 1-DOF joints by name, a ball as X, Y, Z angles."""
    out: dict[str, float] = {}
    q = cm.q_home
    for j in range(1, cm.model.njoints):
        jm, name = cm.model.joints[j], cm.model.names[j]
        if jm.nq == 1:
            out[name] = float(q[jm.idx_q])
        elif jm.shortname() == "JointModelSpherical":
            R = pin.Quaternion(q[jm.idx_q : jm.idx_q + 4]).matrix()  # R = Rx(a) Ry(b) Rz(c)
            out[f"{name}_X"] = float(np.arctan2(-R[1, 2], R[2, 2]))
            out[f"{name}_Y"] = float(np.arcsin(np.clip(R[0, 2], -1.0, 1.0)))
            out[f"{name}_Z"] = float(np.arctan2(-R[0, 1], R[0, 0]))
        else:
            raise ValueError(f"no placo home for joint {name!r} ({jm.shortname()})")
    return out


def placo_closures(cm: ChainModel) -> list[list[Any]]:
    """Per closure: kind, frames, and the axes of its independent rows (frame a's axes)."""
    rows = set(cm.independent_rows.tolist())
    out, start = [], 0
    for c in cm.closures:
        mine = [r - start for r in range(start, start + c.rows) if r in rows]
        pos = "".join("xyz"[r] for r in mine if r < 3)
        ori = "".join("xyz"[r - 3] for r in mine if r >= 3)
        out.append([c.kind, c.names[0], c.names[1], pos, ori])
        start += c.rows
    return out


# ------------------------------------------------------------------- the problem
class Problem:
    """One robot's targets, ours and the Python engine's timings."""

    def __init__(self, name: str, samples: int) -> None:
        self.name = name
        urdf, yml = _files(ROBOTS[name])
        self.cm = cm = ChainModel.from_files(urdf, yml, meshes=False)
        self.core = CoreChain.from_chain(cm)
        self.home = np.array(cm.q_home)
        qa0, step = cm.actuated(self.home), _steps(cm)
        phase = np.linspace(0.0, np.pi, len(qa0), endpoint=False)
        theta = np.linspace(0.0, 2 * np.pi, samples)[:, None]
        self.fk_path = qa0 + step * 0.5 * (1.0 + np.sin(theta + phase))
        self.fk_cold = qa0 + step
        self.frame = _ik_frame(cm)
        self.q_path = self.core.fk_batch(self.fk_path, self.home, path=True)
        if not self.q_path.ok.all():
            raise RuntimeError(f"{name}: the FK path does not converge")
        self.q_cold = self.core.fk(self.fk_cold, self.home)
        self.ik_path = [self.core.frame_placement(q, self.frame) for q in self.q_path.q]
        self.ik_cold = self.core.frame_placement(self.q_cold, self.frame)
        # hard IK task in placo where the system is square (one solution near the guess)
        self.ik_hard = len(cm.independent_rows) + 6 == cm.nv

    def job(self) -> dict[str, Any]:
        cm = self.cm
        return {
            "cmd": "setup",
            "robot": self.name,
            "urdf": placo_urdf(cm),
            "closures": placo_closures(cm),
            "actuated": list(cm.actuated_names),
            "home": placo_home(cm),
            "frame": self.frame,
            "ik_hard": self.ik_hard,
            "fk_path": self.fk_path.tolist(),
            "fk_cold": self.fk_cold.tolist(),
            "ik_path": [T.tolist() for T in self.ik_path],
            "ik_cold": self.ik_cold.tolist(),
        }

    def round_ours(self, repeats: int) -> tuple[dict[str, list[float]], dict[str, float]]:
        cc, cm, perf = self.core, self.cm, time.perf_counter
        times: dict[str, list[float]] = {
            k: [] for k in ("fk_warm", "ik_warm", "fk_cold", "ik_cold")
        }
        sols: dict[str, list[np.ndarray]] = {k: [] for k in times}
        q = self.q_path.q[0]
        for qa in self.fk_path:
            t0 = perf()
            q = cc.fk(qa, q)
            times["fk_warm"].append(perf() - t0)
            sols["fk_warm"].append(q)
        q = self.q_path.q[0]
        for T in self.ik_path:
            p, R = T[:3, 3], T[:3, :3]
            t0 = perf()
            q = cc.ik(self.frame, p, R, q)
            times["ik_warm"].append(perf() - t0)
            sols["ik_warm"].append(q)
        p, R = self.ik_cold[:3, 3], self.ik_cold[:3, :3]
        for _ in range(repeats):
            t0 = perf()
            q = cc.fk(self.fk_cold, self.home)
            times["fk_cold"].append(perf() - t0)
            sols["fk_cold"].append(q)
            t0 = perf()
            q = cc.ik(self.frame, p, R, self.home)
            times["ik_cold"].append(perf() - t0)
            sols["ik_cold"].append(q)
        res = {k: max(float(np.linalg.norm(cm.residual(s))) for s in v) for k, v in sols.items()}
        return times, res

    def round_batch(self, repeats: int, chunk: int = 10) -> dict[str, list[float]]:
        """The same solves in compiled batches (``fk_batch`` / ``ik_batch``, the warm ones
        with ``path=True``) of ``chunk`` solves: per chunk, the time per solve (a median over
        chunks, like the single calls, is robust to the process being preempted)."""
        cc, perf = self.core, time.perf_counter
        P = np.array([T[:3, 3] for T in self.ik_path])
        R = np.array([T[:3, :3] for T in self.ik_path])
        out: dict[str, list[float]] = {k: [] for k in ("fk_warm", "ik_warm", "fk_cold", "ik_cold")}

        def timed(key: str, fn: Any, *args: Any, **kwargs: Any) -> Any:
            t0 = perf()
            res = fn(*args, **kwargs)
            out[key].append((perf() - t0) / len(res.q))
            if not res.ok.all():
                raise RuntimeError(f"{self.name}: a batch {key} sample failed")
            return res

        q = self.q_path.q[0]
        for k in range(0, len(self.fk_path), chunk):
            q = timed("fk_warm", cc.fk_batch, self.fk_path[k : k + chunk], q, path=True).q[-1]
        q = self.q_path.q[0]
        for k in range(0, len(P), chunk):
            Pk, Rk = P[k : k + chunk], R[k : k + chunk]
            q = timed("ik_warm", cc.ik_batch, self.frame, Pk, Rk, q, path=True).q[-1]
        n = max(1, min(chunk, repeats))
        cold_qa = np.repeat(self.fk_cold[None], n, axis=0)
        cold_p = np.repeat(self.ik_cold[None, :3, 3], n, axis=0)
        cold_R = np.repeat(self.ik_cold[None, :3, :3], n, axis=0)
        for _ in range(max(1, repeats // n)):
            timed("fk_cold", cc.fk_batch, cold_qa, self.home)
            timed("ik_cold", cc.ik_batch, self.frame, cold_p, cold_R, self.home)
        return out

    def round_python(self, repeats: int) -> dict[str, list[float]]:
        cm, perf = self.cm, time.perf_counter
        times: dict[str, list[float]] = {
            k: [] for k in ("fk_warm", "ik_warm", "fk_cold", "ik_cold")
        }
        q = self.q_path.q[0]
        for qa in self.fk_path:
            t0 = perf()
            q = cm.fk(qa, q)
            times["fk_warm"].append(perf() - t0)
        q = self.q_path.q[0]
        for T in self.ik_path:
            t0 = perf()
            q = cm.ik(self.frame, T[:3, 3], T[:3, :3], q)
            times["ik_warm"].append(perf() - t0)
        for _ in range(repeats):
            cm.clear_warm_start()
            t0 = perf()
            cm.fk(self.fk_cold, self.home)
            times["fk_cold"].append(perf() - t0)
            cm.clear_warm_start()
            t0 = perf()
            cm.ik(self.frame, self.ik_cold[:3, 3], self.ik_cold[:3, :3], self.home)
            times["ik_cold"].append(perf() - t0)
        return times


class Placo:
    """The placo worker in its own venv (module docstring), one JSON line per job."""

    def __init__(self) -> None:
        self.proc = subprocess.Popen(
            [str(PLACO_PYTHON), str(WORKER)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
            env={"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "PATH": "/usr/bin:/bin"},
        )

    def ask(self, job: dict[str, Any]) -> dict[str, Any]:
        assert self.proc.stdin is not None and self.proc.stdout is not None
        self.proc.stdin.write(json.dumps(job) + "\n")
        self.proc.stdin.flush()
        line = self.proc.stdout.readline()
        if not line:
            raise RuntimeError("the placo worker exited")
        return json.loads(line)

    def close(self) -> None:
        if self.proc.stdin is not None:
            self.proc.stdin.close()
        self.proc.wait(timeout=30)


def _us(times: list[float]) -> float:
    return statistics.median(times) * 1e6


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=100, help="samples of the warm paths (100)")
    ap.add_argument("--repeats", type=int, default=20, help="cold calls per round (20)")
    ap.add_argument("--rounds", type=int, default=3, help="alternated rounds (3)")
    ap.add_argument("--no-placo", action="store_true", help="skip placo")
    args = ap.parse_args()
    cpu = min(os.sched_getaffinity(0))
    os.sched_setaffinity(0, {cpu})  # one core, inherited by the placo worker

    placo: Placo | None = None
    reason = "skipped (--no-placo)"
    if not args.no_placo:
        if PLACO_PYTHON.exists():
            placo = Placo()
        else:
            reason = f"{PLACO_PYTHON} is absent (the module docstring says how to build it)"
    keys = ("fk_warm", "ik_warm", "fk_cold", "ik_cold")
    print(f"one core (cpu {cpu}), medians over {args.rounds} alternated rounds [us]; "
          f"|c| <= {TOL:g} required")  # fmt: skip
    head = f"{'robot':14s} {'':8s}" + "".join(f"{k.replace('_', ' '):>10s}" for k in keys)
    print(head + f"{'max |c|':>10s}  steps (placo)")
    for name in ROBOTS:
        prob = Problem(name, args.samples)
        if placo is not None:
            ans = placo.ask(prob.job())
            if "error" in ans:
                print(f"{name}: placo setup failed: {ans['error']}")
        ours = {k: [] for k in keys}
        pyth = {k: [] for k in keys}
        batch = {k: [] for k in keys}
        theirs: dict[str, list[float]] = {k: [] for k in keys}
        res_ours = dict.fromkeys(keys, 0.0)
        res_placo, fails, steps = dict.fromkeys(keys, 0.0), dict.fromkeys(keys, 0), {}
        placo_ok = placo is not None and "error" not in ans
        for _ in range(args.rounds):
            t, r = prob.round_ours(args.repeats)
            for k in keys:
                ours[k] += t[k]
                res_ours[k] = max(res_ours[k], r[k])
            if placo_ok:
                got = placo.ask({"cmd": "round", "robot": name, "repeats": args.repeats})
                if "error" in got:
                    print(f"{name}: placo failed: {got['error']}")
                    placo_ok = False
                else:
                    for k in keys:
                        theirs[k] += got["times"][k]
                        res_placo[k] = max(res_placo[k], got["residual"][k])
                        fails[k] += got["failures"][k]
                        steps[k] = statistics.median(got["steps"][k])
            p = prob.round_python(args.repeats)
            b = prob.round_batch(args.repeats)
            for k in keys:
                pyth[k] += p[k]
                batch[k] += b[k]
        print(f"{name:14s} {'core':8s}" + "".join(f"{_us(ours[k]):10.1f}" for k in keys)
              + f"{max(res_ours.values()):10.1e}")  # fmt: skip
        print(f"{'':14s} {'batch':8s}" + "".join(f"{_us(batch[k]):10.1f}" for k in keys)
              + "  (core, batches of 10 solves: per solve)")  # fmt: skip
        print(f"{'':14s} {'python':8s}" + "".join(f"{_us(pyth[k]):10.1f}" for k in keys))
        if placo_ok:
            print(
                f"{'':14s} {'placo':8s}" + "".join(f"{_us(theirs[k]):10.1f}" for k in keys)
                + f"{max(res_placo.values()):10.1e}  "
                + " ".join(f"{k}={steps[k]:g}" for k in keys)
                + ("" if not any(fails.values()) else f"  FAILED {fails}")
            )  # fmt: skip
            ratios = "".join(f"{_us(ours[k]) / _us(theirs[k]):10.2f}" for k in keys)
            print(f"{'':14s} {'ratio':8s}" + ratios + "  (core / placo)")
    if placo is not None:
        placo.close()
    else:
        print(f"placo: not available ({reason})")


if __name__ == "__main__":
    sys.exit(main())
