"""LinuxCNC for any machine file: the generated kinematics against independent oracles.

- The generated C (core + machine header + pmm_kins.c) in a host harness, against the
  Python chain engine (Machine.ik / fk) and, for the delta, LinuxCNC's own
  lineardeltakins (its Python module, under /usr/bin/python3).
- Real headless LinuxCNC (integration): the same MDI program on the delta under our
  component and under lineardeltakins (R = 120 mm, L = 250 mm, the machine file's
  geometry), joint commands read from HAL (joint.N.motor-pos-cmd) after every move;
  and on the hexapod under our component and under genhexkins (the machine file's
  header points), X Y Z and A B C moves, no conversion of A B C.
"""

from __future__ import annotations

import json
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import linuxcnc_harness as lh
import numpy as np
import pytest

from pm_pin.export import linuxcnc_machine as lm
from pm_pin.export.linuxcnc import NON_RT_STALL_S
from pm_pin.machine.model import Machine

ROOT = Path(__file__).resolve().parents[1]
DELTA = ROOT / "machines" / "kossel_delta" / "kossel_delta.toml"
HEXAPOD = ROOT / "machines" / "hexapod" / "hexapod.toml"
#: lineardeltakins geometry of the delta (machine file's header; checked below).
DELTA_R_MM, DELTA_L_MM = 120.0, 250.0


class Harness:
    """The generated kinematics compiled into the host harness, one process."""

    def __init__(self, machine: Machine, folder: Path) -> None:
        if shutil.which("gcc") is None:
            lh.skip_or_fail("gcc is not installed")
        name = lm.component_name(machine)
        folder.mkdir(parents=True, exist_ok=True)
        for fname, text in lm.core_sources().items():
            (folder / fname).write_text(text)
        (folder / "pmm_model.h").write_text(lm.model_header(machine, name))
        (folder / "pmm_kins.c").write_text(lm.kins_source())
        (folder / "harness.c").write_text(lm.harness_source(name))
        exe = folder / "harness"
        subprocess.run(
            ["gcc", "-std=c99", "-D_POSIX_C_SOURCE=199309L", "-O2", "-Wall", "-Werror",
             "-o", str(exe), "harness.c", "-lm"],
            cwd=folder, check=True, timeout=120,
        )  # fmt: skip
        self.n = machine.n_actuated
        self.proc = subprocess.Popen(
            [str(exe)], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True
        )

    def ask(self, line: str) -> tuple[int, np.ndarray]:
        assert self.proc.stdin and self.proc.stdout
        self.proc.stdin.write(line + "\n")
        self.proc.stdin.flush()
        out = self.proc.stdout.readline().split()
        return int(out[0]), np.array([float(x) for x in out[1:]])

    def ik(self, pose: np.ndarray) -> tuple[int, np.ndarray]:
        return self.ask("i " + " ".join(repr(float(x)) for x in pose))

    def fk(self, joints: np.ndarray, previous: np.ndarray) -> tuple[int, np.ndarray]:
        return self.ask("f " + " ".join(repr(float(x)) for x in [*joints, *previous]))

    def close(self) -> None:
        self.proc.kill()
        self.proc.wait(timeout=10)


def _pose6(machine: Machine, task: np.ndarray) -> np.ndarray:
    """LinuxCNC's six coordinates [mm, deg] of task coordinates [mm, deg]."""
    p = np.zeros(6)
    for k, letter in enumerate(machine.task):
        p["XYZABC".index(letter)] = task[k]
    return p


def _units(machine: Machine) -> tuple[np.ndarray, np.ndarray]:
    t = np.array([1e3 if u == "mm" else 180 / math.pi for u in machine.task_units()])
    j = np.array([1e3 if u == "mm" else 180 / math.pi for u in machine.units()])
    return t, j


@pytest.mark.parametrize("path", [DELTA, HEXAPOD], ids=["delta", "hexapod"])
def test_harness_matches_the_chain_engine(path: Path, tmp_path: Path) -> None:
    """IK and warm FK of the generated C agree with the Python chain engine on a walk of
    poses, and FK refuses joints past their limits and IK an unreachable pose."""
    m = Machine.load(path)
    tu, ju = _units(m)
    h = Harness(m, tmp_path)
    try:
        rng = np.random.default_rng(3)
        home = m.home_task * tu
        step = np.array([8.0 if k in "XYZ" else 2.0 for k in m.task])
        task, q, prev = home.copy(), m.cm.q_home, _pose6(m, home)
        for _ in range(12):
            task = home + np.clip(task - home + rng.uniform(-1, 1, len(task)) * step, -30, 30)
            status, joints = h.ik(_pose6(m, task))
            q = m.ik_q(task / tu, q)
            want = m.from_joint(m.cm.actuated(q)) * ju
            assert status == 0
            np.testing.assert_allclose(joints, want, atol=1e-7, rtol=0)
            status, pose = h.fk(joints, prev)
            assert status == 0
            np.testing.assert_allclose(pose, _pose6(m, task), atol=1e-7, rtol=0)
            prev = pose
        low = m.limits.lower * ju
        status, _ = h.fk(low - 1.0, prev)  # 1 mm below every limit
        assert status == lm.PMM_E_LIMIT
        status, _ = h.ik(_pose6(m, home + 1000.0))  # a metre away
        assert status != 0
    finally:
        h.close()


def _lineardeltakins(calls: list[str]) -> list[list[float]]:
    """Results of LinuxCNC's lineardeltakins Python module (R, L of the delta)."""
    code = (
        "import json, sys, lineardeltakins as k\n"
        f"k.set_geometry({DELTA_R_MM}, {DELTA_L_MM})\n"
        "print(json.dumps([list(eval('k.' + c)) for c in json.loads(sys.stdin.read())]))\n"
    )
    try:
        out = subprocess.run(
            ["/usr/bin/python3", "-c", code], input=json.dumps(calls), capture_output=True,
            text=True, timeout=60, check=True,
        )  # fmt: skip
    except (FileNotFoundError, subprocess.CalledProcessError) as exc:
        lh.skip_or_fail(f"LinuxCNC's lineardeltakins Python module is unavailable: {exc}")
    result: list[list[float]] = json.loads(out.stdout)
    return result


def test_delta_harness_matches_lineardeltakins(tmp_path: Path) -> None:
    """The delta's generated IK and FK agree with lineardeltakins to 1e-6 mm: its joint 0
    at 90 deg, joint 1 at 210 deg, joint 2 at 330 deg (counter-clockwise seen from +Z;
    the man page says 'clockwise') are the machine file's carriages 1, 2, 3."""
    m = Machine.load(DELTA)
    home = m.home_actuated * 1e3
    assert home == pytest.approx([math.sqrt(DELTA_L_MM**2 - DELTA_R_MM**2)] * 3, abs=1e-9)
    poses = [(0, 0, 0), (40, 0, 0), (0, 40, 0), (-30, -20, 30), (25, -35, -50), (10, 20, -30)]
    theirs = _lineardeltakins([f"inverse({x}, {y}, {z})" for x, y, z in poses])
    h = Harness(m, tmp_path)
    try:
        prev = np.zeros(6)
        for pose, joints_ref in zip(poses, theirs, strict=True):
            status, joints = h.ik(np.array([*pose, 0, 0, 0], dtype=float))
            assert status == 0
            np.testing.assert_allclose(joints, joints_ref, atol=1e-6, rtol=0)
            status, back = h.fk(np.array(joints_ref), prev)
            assert status == 0
            np.testing.assert_allclose(back[:3], pose, atol=1e-6, rtol=0)
            prev = back
        # the towers: moving towards 90, 210, 330 deg raises joint 0, 1, 2 the most
        for k, ang in enumerate((90, 210, 330)):
            a = math.radians(ang)
            status, joints = h.ik(np.array([40 * math.cos(a), 40 * math.sin(a), 0, 0, 0, 0]))
            assert status == 0 and int(np.argmax(joints)) == k
    finally:
        h.close()


# ------------------------------------------------------------- real LinuxCNC
COMP = "pmpinmtest"


def _run_linuxcnc(
    folder: Path, n_joints: int, mdi: list[str], comp: bool, timeout_s: float = 30.0
) -> dict[str, Any]:
    """One headless LinuxCNC run of ``folder/COMP.ini`` with our driver (``timeout_s``: its
    wait for any one step [s]); its result."""
    missing = lh.linuxcnc_missing()
    if missing:
        lh.skip_or_fail(missing)
    driver = Path(lm.__file__).with_name("linuxcnc_machine_driver.py")
    display = folder / "display.sh"
    display.write_text(f'#!/bin/sh\nexec /usr/bin/python3 -P "{driver}"\n')
    display.chmod(0o755)
    (folder / "plan.json").write_text(
        json.dumps({"timeout_s": timeout_s, "joints": n_joints, "mdi": mdi})
    )
    installed = lh.MODULES / f"{COMP}.so"
    with lh.exclusive(), lh.rtapi_user() as user:
        if os.path.exists(lh.GLOBAL_LOCK):
            if lh.proc_running({"rtapi_app", "milltask", "linuxcncsvr"}):
                lh.skip_or_fail(f"another LinuxCNC is running ({lh.GLOBAL_LOCK} exists)")
            os.unlink(lh.GLOBAL_LOCK)
        fifo_dir = Path(tempfile.mkdtemp(prefix="pm_pin-rtapi-", dir="/tmp"))
        os.chown(fifo_dir, user.pw_uid, user.pw_gid)
        fifo = str(fifo_dir / "rtapi_fifo")
        log = folder / "linuxcnc.log"
        proc = None
        try:
            if comp:
                subprocess.run(
                    ["nice", "halcompile", "--install", f"{COMP}.comp"], cwd=folder, check=True,
                    capture_output=True, timeout=300,
                )  # fmt: skip
            env = {k: v for k, v in os.environ.items() if k != "DISPLAY"}
            env.update(
                RTAPI_UID=str(user.pw_uid), RTAPI_FIFO_PATH=fifo,
                PM_PIN_LCNC_PLAN=str(folder / "plan.json"),
                PM_PIN_LCNC_RESULT=str(folder / "result.json"),
            )  # fmt: skip
            with open(log, "wb") as out:
                proc = subprocess.Popen(
                    ["nice", "linuxcnc", "-r", str(folder / f"{COMP}.ini")], cwd=folder,
                    env=env, stdin=subprocess.DEVNULL, stdout=out, stderr=subprocess.STDOUT,
                    start_new_session=True,
                )  # fmt: skip
                t0 = time.monotonic()
                try:
                    rc = proc.wait(timeout=150)
                except subprocess.TimeoutExpired:
                    rc = None
                elapsed = time.monotonic() - t0
        finally:
            if proc is not None:
                lh.stop(proc, f"RTAPI_FIFO_PATH={fifo}")
            if os.path.exists(lh.GLOBAL_LOCK) and not lh.proc_running({"rtapi_app", "milltask"}):
                os.unlink(lh.GLOBAL_LOCK)
            installed.unlink(missing_ok=True)
            shutil.rmtree(fifo_dir, ignore_errors=True)
    text = log.read_text(errors="replace")
    if rc is None:
        pytest.fail(f"LinuxCNC did not finish in 150 s; log:\n{text[-3000:]}")
    result_file = folder / "result.json"
    if not result_file.exists():
        pytest.fail(f"the driver wrote no result (rc {rc}); log:\n{text[-3000:]}")
    result: dict[str, Any] = json.loads(result_file.read_text())
    result.update(rc=rc, log=text, elapsed_s=elapsed)
    if not result.get("ok"):
        pytest.fail(f"driver failed: {result.get('fatal')}\nlog:\n{text[-3000:]}")
    return result


@pytest.mark.integration
def test_delta_in_linuxcnc_matches_lineardeltakins(tmp_path: Path) -> None:
    """The same MDI program in real LinuxCNC, our component vs lineardeltakins on the same
    INI and HAL: every move's joint commands (HAL joint.N.motor-pos-cmd) agree to 1e-6 mm,
    and the commanded task position is the program's."""
    m = Machine.load(DELTA)
    box = lm.axis_box(m)
    mdi = lm.program_lines(m, box)
    ours, theirs = tmp_path / "ours", tmp_path / "theirs"
    common: dict[str, Any] = {"name": COMP, "display": "./display.sh", "box": box}
    common["steppers"] = False  # joints looped back: only the kinematics differ
    lm.write_machine_linuxcnc(m, ours, **common)
    lm.write_machine_linuxcnc(
        m, theirs, **common, kinematics="lineardeltakins",
        kinematics_setup=[f"setp lineardeltakins.R {DELTA_R_MM}",
                          f"setp lineardeltakins.L {DELTA_L_MM}"],
    )  # fmt: skip
    a = _run_linuxcnc(ours, 3, mdi, comp=True)
    b = _run_linuxcnc(theirs, 3, mdi, comp=False)
    assert a["errors"] == [] and b["errors"] == [], (a["errors"], b["errors"])
    assert len(a["moves"]) == len(b["moves"]) == len(mdi) >= 5
    for mine, ref, line in zip(a["moves"], b["moves"], mdi, strict=True):
        np.testing.assert_allclose(mine["motor_pos_cmd"], ref["motor_pos_cmd"], atol=1e-6, rtol=0)
        target = [float(w[1:]) for w in line.split()[1:]]
        np.testing.assert_allclose(mine["task_cmd"][:3], target, atol=1e-9, rtol=0)
    spread = np.ptp([mv["motor_pos_cmd"] for mv in a["moves"]], axis=0)
    assert np.all(spread > 10.0)  # the poses do move every joint


# ------------------------------------------------------------- hexapod vs genhexkins
#: genhexkins' forward-kinematics settings in the comparison (its LinuxCNC 2.9 defaults,
#: read with ``halcmd show pin genhexkins``; set explicitly so a changed default shows):
#: iterations end below 1e-9 [mm], fail past 120 iterations or an error above 500 [mm].
GENHEX_FK = {"convergence-criterion": 1e-9, "limit-iterations": 120, "max-error": 500.0}


def _genhexkins_points(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Base and platform joint points [mm] (6 x 3 each, genhexkins' joint order) from the
    machine file's header ('base.N.x/y/z = x y z    platform.N.x/y/z = x y z')."""
    base, plat = np.full((6, 3), np.nan), np.full((6, 3), np.nan)
    for line in path.read_text().splitlines():
        words = line.lstrip("# ").split()
        if len(words) == 10 and words[0].startswith("base.") and words[5].startswith("platform."):
            n = int(words[0].split(".")[1])
            base[n] = [float(w) for w in words[2:5]]
            plat[n] = [float(w) for w in words[7:10]]
    assert not np.isnan(base).any() and not np.isnan(plat).any(), "header lacks some points"
    return base, plat


def _rpy_legs(
    base: np.ndarray, plat: np.ndarray, pose: np.ndarray, fixed_axes: bool = True
) -> np.ndarray:
    """Leg lengths [mm] at pose X Y Z [mm], A B C [deg] with R = Rz(C) Ry(B) Rx(A)
    (``fixed_axes=False``: R = Rx(A) Ry(B) Rz(C), the other order, for contrast)."""
    a, b, c = np.radians(pose[3:6])
    rx = np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])
    ry = np.array([[math.cos(b), 0, math.sin(b)], [0, 1, 0], [-math.sin(b), 0, math.cos(b)]])
    rz = np.array([[math.cos(c), -math.sin(c), 0], [math.sin(c), math.cos(c), 0], [0, 0, 1]])
    rot = rz @ ry @ rx if fixed_axes else rx @ ry @ rz
    tips = pose[:3] + plat @ rot.T
    result: np.ndarray = np.linalg.norm(tips - base, axis=1)
    return result


def _hexapod_program(m: Machine, box: tuple[np.ndarray, np.ndarray]) -> list[str]:
    """The export's program, then A, B, C alone (positive and negative) and a mixed pose."""
    lo, hi = box
    home = m.home_task * _units(m)[0]
    lines = lm.program_lines(m, box)[:-1]
    for k in (3, 4, 5):
        for f in (0.6, -0.6):
            t = home.copy()
            t[k] = home[k] + f * (hi[k] - home[k] if f > 0 else home[k] - lo[k])
            lines.append("G0 " + " ".join(f"{ax}{v:.4f}" for ax, v in zip(m.task, t, strict=True)))
    mixed = home + np.array([0.4, -0.3, 0.5, 0.5, -0.5, 0.5]) * (hi - home)
    lines.append("G0 " + " ".join(f"{ax}{v:.4f}" for ax, v in zip(m.task, mixed, strict=True)))
    lines.append(lm.program_lines(m, box)[-1])
    return lines


def test_hexapod_header_points_are_the_machine() -> None:
    """The genhexkins points in the file's header are the URDF's: the chain engine's IK
    equals |base - (P + R platform)| with R = Rz(C) Ry(B) Rx(A), at home and tilted."""
    m = Machine.load(HEXAPOD)
    base, plat = _genhexkins_points(HEXAPOD)
    tu, ju = _units(m)
    q = m.cm.q_home
    for pose in ([0, 0, 250, 0, 0, 0], [10, -20, 240, 8, 0, 0], [-5, 15, 260, 0, -7, 12],
                 [12, 9, 255, -6, 9, -11]):  # fmt: skip
        t = np.array(pose, dtype=float)
        q = m.ik_q(t / tu, q)
        legs = m.from_joint(m.cm.actuated(q)) * ju
        np.testing.assert_allclose(legs, _rpy_legs(base, plat, t), atol=1e-7, rtol=0)
        if np.count_nonzero(t[3:]) > 1:  # the check sees the sense and order of rotations
            flipped = t * [1, 1, 1, -1, -1, -1]
            assert np.max(np.abs(legs - _rpy_legs(base, plat, flipped))) > 1.0
            assert np.max(np.abs(legs - _rpy_legs(base, plat, t, fixed_axes=False))) > 0.01


@pytest.mark.integration
def test_hexapod_in_linuxcnc_matches_genhexkins(tmp_path: Path) -> None:
    """The same MDI program (X Y Z and A B C moves) in real LinuxCNC, our component vs
    genhexkins with the header's base and platform points, on the same INI and HAL: every
    move's leg lengths (HAL joint.N.motor-pos-cmd) agree to 1e-6 mm with no conversion
    of A B C, and genhexkins' own equal |base - (P + Rz(C) Ry(B) Rx(A) platform)|."""
    m = Machine.load(HEXAPOD)
    base, plat = _genhexkins_points(HEXAPOD)
    box = lm.axis_box(m)
    mdi = _hexapod_program(m, box)
    setup = [
        f"setp genhexkins.{part}.{n}.{ax} {float(pts[n, k])!r}"
        for part, pts in (("base", base), ("platform", plat))
        for n in range(6)
        for k, ax in enumerate("xyz")
    ]
    setup += [f"setp genhexkins.{k} {v}" for k, v in GENHEX_FK.items()]
    setup += ["setp genhexkins.spindle-offset 0", "setp genhexkins.tool-offset 0"]
    ours, theirs = tmp_path / "ours", tmp_path / "theirs"
    common: dict[str, Any] = {"name": COMP, "display": "./display.sh", "box": box}
    common["steppers"] = False  # joints looped back: only the kinematics differ
    lm.write_machine_linuxcnc(m, ours, **common)
    lm.write_machine_linuxcnc(m, theirs, **common, kinematics="genhexkins", kinematics_setup=setup)
    a = _run_linuxcnc(ours, 6, mdi, comp=True)
    b = _run_linuxcnc(theirs, 6, mdi, comp=False)
    assert a["errors"] == [] and b["errors"] == [], (a["errors"], b["errors"])
    assert len(a["moves"]) == len(b["moves"]) == len(mdi) >= 12
    home = lm._world_home(m)
    home_legs = _rpy_legs(base, plat, home)
    # [TRAJ] HOME starts genhexkins' iterative FK after homing (from 0 it stays at 0)
    np.testing.assert_allclose(b["homed_task"], home, atol=1e-6, rtol=0)
    np.testing.assert_allclose(a["homed_task"], home, atol=1e-6, rtol=0)
    worst = 0.0
    for mine, ref, line in zip(a["moves"], b["moves"], mdi, strict=True):
        target = np.array([float(w[1:]) for w in line.split()[1:]])
        # joint_cmd: leg lengths; motor_pos_cmd: the same less the home legs (the loop
        # back reads 0 at homing, so LinuxCNC's motor offset is the home length)
        np.testing.assert_allclose(ref["joint_cmd"], _rpy_legs(base, plat, target),
                                   atol=1e-6, rtol=0, err_msg=line)  # fmt: skip
        np.testing.assert_allclose(np.subtract(ref["joint_cmd"], ref["motor_pos_cmd"]),
                                   home_legs, atol=1e-9, rtol=0)  # fmt: skip
        np.testing.assert_allclose(mine["motor_pos_cmd"], ref["motor_pos_cmd"], atol=1e-6,
                                   rtol=0, err_msg=line)  # fmt: skip
        np.testing.assert_allclose(mine["task_cmd"], target, atol=1e-9, rtol=0, err_msg=line)
        np.testing.assert_allclose(ref["task_cmd"], target, atol=1e-9, rtol=0, err_msg=line)
        worst = max(worst, float(np.max(np.abs(np.subtract(mine["motor_pos_cmd"],
                                                           ref["motor_pos_cmd"])))))  # fmt: skip
    print(f"largest leg difference, pm_pin vs genhexkins: {worst:.3g} mm")
    spread = np.ptp([mv["motor_pos_cmd"] for mv in a["moves"]], axis=0)
    assert np.all(spread > 5.0)  # the poses do move every leg
    angles = np.array([mv["task_cmd"][3:6] for mv in a["moves"]])
    assert np.all(np.ptp(angles, axis=0) > 5.0)  # and turn about every axis


# ------------------------------------------------------------- five-bar and the paper's machine
FIVE_BAR = ROOT / "machines" / "five_bar" / "five_bar.toml"
PAPER = ROOT / "machines" / "psus_paper" / "psus_paper.toml"
#: The five-bar's dimensions (machines/generate.py, FIVE_BAR) [mm]: motors at (-60, 0) and
#: (60, 0), proximal links 150, distal links 200.
FB_MOTOR_X, FB_PROXIMAL, FB_DISTAL = (-60.0, 60.0), 150.0, 200.0


def _five_bar_ik(x: float, y: float) -> np.ndarray:
    """Motor angles [deg] from +X of the five-bar at effector (x, y) [mm], closed form.

    Motor i's elbow is where the circle of the proximal link about the motor meets the
    circle of the distal link about the effector; of the two, the machine's working mode
    (elbows outwards): elbow 1 left of the line motor 1 -> effector (angle + gamma),
    elbow 2 right of motor 2 -> effector (angle - gamma), gamma the angle at the motor in
    the triangle motor, elbow, effector (law of cosines)."""
    out = []
    for mx, side in zip(FB_MOTOR_X, (1.0, -1.0), strict=True):
        d = math.hypot(x - mx, y)
        gamma = math.acos((FB_PROXIMAL**2 + d * d - FB_DISTAL**2) / (2 * FB_PROXIMAL * d))
        out.append(math.degrees(math.atan2(y, x - mx) + side * gamma))
    return np.array(out)


def _rpy(abc_deg: np.ndarray) -> np.ndarray:
    """R = Rz(C) Ry(B) Rx(A) of A B C [deg] (the machine files' convention)."""
    a, b, c = np.radians(abc_deg)
    rx = np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])
    ry = np.array([[math.cos(b), 0, math.sin(b)], [0, 1, 0], [-math.sin(b), 0, math.cos(b)]])
    rz = np.array([[math.cos(c), -math.sin(c), 0], [math.sin(c), math.cos(c), 0], [0, 0, 1]])
    result: np.ndarray = rz @ ry @ rx
    return result


def _paper_ik(abc_deg: np.ndarray) -> np.ndarray:
    """Slider travels [mm] of the paper's mechanism at A B C [deg]: pm_pin's closed-form
    IK on the numpy reference (Mechanism, backend='python'; not the C chain core)."""
    from pm_pin.psus.mechanism import Mechanism

    s: np.ndarray = Mechanism(backend="python").ik(_rpy(abc_deg)) * 1e3
    return s


def _target(line: str) -> np.ndarray:
    """The coordinates of a G0 / G1 line (its F word left out)."""
    return np.array([float(w[1:]) for w in line.split()[1:] if w[0] != "F"])


def test_five_bar_oracle_is_the_machine_file() -> None:
    """The closed form gives the machine file's home motor angles at its home (0, 220) mm,
    and the other elbow mode (sides swapped) does not: the oracle's mode is the file's."""
    m = Machine.load(FIVE_BAR)
    tu, ju = _units(m)
    home = m.home_task * tu
    np.testing.assert_allclose(_five_bar_ik(*home), m.home_actuated * ju, atol=1e-9, rtol=0)
    q = m.cm.q_home
    for xy in ((30.0, 200.0), (-40.0, 250.0), (10.0, 160.0)):
        q = m.ik_q(np.array(xy) / tu, q)
        np.testing.assert_allclose(
            _five_bar_ik(*xy), m.from_joint(m.cm.actuated(q)) * ju, atol=1e-7, rtol=0
        )


@pytest.mark.parametrize("path", [FIVE_BAR, PAPER], ids=["five_bar", "psus_paper"])
def test_harness_matches_the_closed_forms(path: Path, tmp_path: Path) -> None:
    """The generated C of the five-bar and of the paper's machine against the closed
    forms (five-bar: two circle intersections; paper: Mechanism on numpy) to 1e-6 mm or
    deg on the export's program poses, and its FK returns the pose."""
    m = Machine.load(path)
    oracle = _five_bar_ik if path == FIVE_BAR else (lambda *abc: _paper_ik(np.array(abc)))
    h = Harness(m, tmp_path)
    try:
        prev = np.zeros(6)
        for line in lm.program_lines(m, lm.axis_box(m)):
            t = _target(line)
            status, joints = h.ik(_pose6(m, t))
            assert status == 0, line
            np.testing.assert_allclose(joints, oracle(*t), atol=1e-6, rtol=0, err_msg=line)
            status, pose = h.fk(joints, prev)
            assert status == 0, line
            np.testing.assert_allclose(pose, _pose6(m, t), atol=1e-7, rtol=0, err_msg=line)
            prev = pose
    finally:
        h.close()


def _export_cli(path: Path, folder: Path, loop_back: bool) -> list[str]:
    """``pm-pin machine export linuxcnc`` (a subprocess) into ``folder``; the MDI program:
    the exported .ngc's G0 moves, then G1 moves back through the same poses, then home."""
    cmd = [sys.executable, "-m", "pm_pin", "machine", "export", "linuxcnc", str(path),
           str(folder), "--name", COMP, "--display", "./display.sh"]  # fmt: skip
    if loop_back:
        cmd.append("--loop-back")
    subprocess.run(cmd, check=True, capture_output=True, timeout=120)
    g0 = [ln for ln in (folder / f"{COMP}.ngc").read_text().splitlines() if ln.startswith("G0 ")]
    feed = "F1200" if "X" in g0[0] else "F600"  # [mm/min] or [deg/min]
    g1 = [ln.replace("G0 ", "G1 ", 1) + " " + feed for ln in reversed(g0[1:-1])]
    return g0[:-1] + g1 + g0[-1:]


def _check_moves(
    result: dict[str, Any], mdi: list[str], oracle: Any, home: np.ndarray, spread: float = 10.0
) -> float:
    """Every move's joint commands against the oracle to 1e-6 [mm or deg]: LinuxCNC's joint
    positions, and HAL's joint.N.motor-pos-cmd, which homing offset to read 0 at home (the
    feedback reads 0 at start-up) so the oracle's change from ``home`` [task units]; every
    joint's commands over the program spread more than ``spread``; the largest
    difference."""
    assert result["errors"] == [], result["errors"]
    assert len(result["moves"]) == len(mdi)
    at_home = oracle(*home)
    worst = 0.0
    for move, line in zip(result["moves"], mdi, strict=True):
        want = oracle(*_target(line))
        np.testing.assert_allclose(move["joint_cmd"], want, atol=1e-6, rtol=0, err_msg=line)
        motor = np.asarray(move["motor_pos_cmd"])
        np.testing.assert_allclose(motor, want - at_home, atol=1e-6, rtol=0, err_msg=line)
        worst = max(worst, float(np.max(np.abs(motor - (want - at_home)))))
    moved = np.ptp([mv["motor_pos_cmd"] for mv in result["moves"]], axis=0)
    assert np.all(moved > spread), moved  # the program moves every joint
    return worst


@pytest.mark.integration
def test_five_bar_in_linuxcnc_through_stepgen(tmp_path: Path) -> None:
    """The five-bar as ``pm-pin machine export linuxcnc`` writes it (software step
    generators, the loop closed on their count) runs a G0 / G1 program in real LinuxCNC:
    after every move the motor commands (HAL joint.N.motor-pos-cmd [deg]) equal the
    closed-form IK to 1e-6 deg, and the step generators' feedback (motor-pos-fb) is within
    one step of the command."""
    m = Machine.load(FIVE_BAR)
    mdi = _export_cli(FIVE_BAR, tmp_path, loop_back=False)
    assert "stepgen" in (tmp_path / f"{COMP}.hal").read_text()
    # Without a realtime kernel the base thread (the pulses) stalls while the servo thread
    # runs on: the count lags the command by up to the speed times the stall. Only the
    # following-error limits are widened to that (pm_pin.export.linuxcnc's reasoning).
    ini = tmp_path / f"{COMP}.ini"
    ferror = float(max(a.max_velocity for a in m.actuators) * _units(m)[1][0] * NON_RT_STALL_S)
    text = re.sub(r"^(MIN_)?FERROR = .*$", lambda g: f"{g[1] or ''}FERROR = {ferror!r}",
                  ini.read_text(), flags=re.M)  # fmt: skip
    ini.write_text(text)
    result = _run_linuxcnc(tmp_path, 2, mdi, comp=True)
    worst = _check_moves(result, mdi, _five_bar_ik, m.home_task * _units(m)[0])
    step = _units(m)[1] / np.array([a.drive.scale for a in m.actuators])  # [deg per step]
    lag = max(float(np.max(np.abs(np.subtract(mv["motor_pos_fb"], mv["motor_pos_cmd"]))
                               / step)) for mv in result["moves"])  # fmt: skip
    for move in result["moves"]:
        np.testing.assert_allclose(_target(move["mdi"]), move["task_cmd"][:2], atol=1e-9, rtol=0)
    print(f"five-bar: largest |cmd - closed form| {worst:.3g} deg; "
          f"largest |stepgen fb - cmd| {lag:.3g} steps")  # fmt: skip
    assert lag <= 1.0


@pytest.mark.integration
def test_paper_machine_in_linuxcnc_matches_the_closed_form(tmp_path: Path) -> None:
    """The paper's machine file, exported by ``pm-pin machine export linuxcnc --loop-back``,
    runs a G0 / G1 program of A B C moves in real LinuxCNC: after every move the slider
    commands (HAL joint.N.motor-pos-cmd [mm]) equal pm_pin's closed-form paper IK on numpy
    to 1e-6 mm, and the commanded A B C are the program's."""
    mdi = _export_cli(PAPER, tmp_path, loop_back=True)
    assert "stepgen" not in (tmp_path / f"{COMP}.hal").read_text()
    result = _run_linuxcnc(tmp_path, 3, mdi, comp=True)
    home = Machine.load(PAPER).home_task * 180 / math.pi
    worst = _check_moves(result, mdi, lambda *abc: _paper_ik(np.array(abc)), home)
    for move in result["moves"]:
        np.testing.assert_allclose(move["task_cmd"][3:6], _target(move["mdi"]), atol=1e-9,
                                   rtol=0)  # fmt: skip
    print(f"psus_paper: largest |cmd - closed form| {worst:.3g} mm")


@pytest.mark.integration
def test_a_move_longer_than_the_drivers_wait_is_recorded_at_its_end(tmp_path: Path) -> None:
    """The driver records a move's joint commands once motion is idle and in position, not
    when ``wait_complete`` gives up: a G1 of the paper's machine that takes about 1.8 times
    the driver's wait (its end read by the test right after) still records the closed-form
    IK of its end point. (``wait_complete`` returns -1 after its timeout, mid-move; the
    in-position wait then gives the move as long again.)"""
    mdi = _export_cli(PAPER, tmp_path, loop_back=True)
    wait_s = 5.0
    start, end = _target(mdi[0]), _target(mdi[1])  # home, then a pose inside the box
    span = float(np.linalg.norm(end - start))  # [deg]: the A B C path of one G1
    feed = span * 60.0 / (1.8 * wait_s)  # [deg/min]: the move takes 1.8 wait_s
    slow = mdi[1].replace("G0 ", "G1 ", 1) + f" F{feed:.4f}"
    result = _run_linuxcnc(tmp_path, 3, [slow, mdi[0]], comp=True, timeout_s=wait_s)
    home = Machine.load(PAPER).home_task * 180 / math.pi
    _check_moves(result, [slow, mdi[0]], lambda *abc: _paper_ik(np.array(abc)), home, 1.0)


def _ini_values(text: str, section: str) -> dict[str, str]:
    part = text.split(f"[{section}]\n", 1)[1].split("\n[", 1)[0]
    return dict(ln.split(" = ", 1) for ln in part.splitlines() if " = " in ln)


def test_ini_scale_and_limits_are_the_drives(tmp_path: Path) -> None:
    """The INI's joint SCALE is the drive's steps per unit by hand (paper: 200 full steps x
    8 microsteps / 8 mm lead of a Tr8x8 = 200 steps/mm; five-bar: 200 x 16 x 5:1 gear / 360
    deg), and its joint limits are the machine file's min / max."""
    for path, scale, lo_hi in ((PAPER, 200.0, (0.0, 212.40825341574853)),
                               (FIVE_BAR, 200 * 16 * 5 / 360, (74.4594307073458,
                                                               194.4594307073458))):  # fmt: skip
        m = Machine.load(path)
        lm.write_machine_linuxcnc(m, tmp_path / m.name, name=COMP, box=lm.axis_box(m))
        j0 = _ini_values((tmp_path / m.name / f"{COMP}.ini").read_text(), "JOINT_0")
        assert float(j0["SCALE"]) == pytest.approx(scale, rel=1e-12)
        assert (float(j0["MIN_LIMIT"]), float(j0["MAX_LIMIT"])) == pytest.approx(lo_hi, abs=1e-9)


def test_base_period_is_stepgens_default_where_the_joints_fit(tmp_path: Path) -> None:
    """The five-bar's joints need 8000 steps/s (200 x 16 x 5 steps/rev at 180 deg/s, by
    hand): under the 10000 steps/s of two 50000 ns periods with 5 % to spare, so its base
    period is stepgen's default 50000 ns (no period change for stepgen to re-round its
    step length to, the start-up race a non-realtime run showed at 45000 ns) and the
    generators stop just under 10000 steps/s. The paper's (16000 steps/s) gets a shorter
    period with the full 1.25 headroom at 2.2 periods a step, by hand: 22000 ns."""
    five, paper = Machine.load(FIVE_BAR), Machine.load(PAPER)
    assert [a.max_velocity * a.drive.scale for a in five.actuators] == pytest.approx([8000.0] * 2)
    base, rates = lm.stepgen_timing(five)
    assert base == 50_000 and rates == pytest.approx([9990.0, 9990.0])
    base, rates = lm.stepgen_timing(paper)
    assert base == math.floor(1e9 / (2.2 * 1.25 * 16000) / 1000) * 1000 == 22_000
    assert rates == pytest.approx([20000.0] * 3)
    lm.write_machine_linuxcnc(five, tmp_path / "f", name=COMP, box=lm.axis_box(five))
    ini = (tmp_path / "f" / f"{COMP}.ini").read_text()
    j0 = _ini_values(ini, "JOINT_0")
    assert float(j0["STEPGEN_MAXVEL"]) * float(j0["SCALE"]) == pytest.approx(9990.0)
    assert re.search(r"^BASE_PERIOD = 50000$", ini, re.M)


def test_harness_fk_refuses_joints_past_the_upper_limit(tmp_path: Path) -> None:
    """FK refuses joints 1 mm above a limit (the walk test checks below), and accepts them
    within FK_LIMIT_MARGIN of it: the paper's machine at home, slider 1 moved."""
    m = Machine.load(PAPER)
    h = Harness(m, tmp_path)
    try:
        home = m.home_actuated * 1e3
        for past in (1.0, 500.0):  # 500 mm: no assembly there; the limit is said, not that
            joints = np.array([m.limits.upper[0] * 1e3 + past, *home[1:]])
            status, _ = h.fk(joints, np.zeros(6))
            assert status == lm.PMM_E_LIMIT, past
        status, pose = h.fk(home, np.zeros(6))
        assert status == 0
        np.testing.assert_allclose(pose, np.zeros(6), atol=1e-9)
    finally:
        h.close()


def test_default_component_name() -> None:
    """The default component is '<machine name>_kins' (the module docstring's name)."""
    assert lm.component_name(Machine.load(FIVE_BAR)) == "five_bar_kins"
    assert lm.component_name(Machine.load(PAPER)) == "psus_paper_kins"
