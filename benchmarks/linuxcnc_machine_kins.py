"""Benchmark of the generated any-machine LinuxCNC kinematics, timed in C (targets, hexapod:
inverse <= 2 us, warm forward <= 10 us per call).

Builds the host harness of :func:`pm_pin.export.linuxcnc_machine.harness_source` (the
component's own C: the core, the generated model header, pmm_kins.c) with gcc -O2 and
-Os (LinuxCNC builds modules with -Os), and prints per call, CPU time (fair on a loaded
host), the median of repeated runs: IK warm and FK warm (each call at the same pose,
from its own last solution: the IK is given that solution's working mode, as the
component does (pmc_options.guess_mode), so a guess that solves the task costs its
residual, no Jacobian), IK on a moving pose (a triangle wave of 0.01 mm or deg steps:
the system at the guess, Newton steps and the mode check at the solution), and in the
same run the floor, the bare tree FK (pmc_forward) of the same model; then the Python
chain engine's Machine.ik / fk per call beside it.

The same harness is built a second time with the block plans taken out of the model
header (the dense LU throughout), and the two run interleaved, so the comparison sees
one load.

Figures on the hexapod (2 shared cores, load average 0.1-0.3, floor 0.57-0.59 us),
three runs: -O2 IK 0.94-0.97 us (2 us target met; 2.0 us before the known mode, its
Jacobian and factorisation then made at every call), moving IK 6.45-6.73 us (dense LU
8.43-8.82), warm FK 2.93-3.08 us (target 10 us); -Os IK 1.03-1.12 us, moving 7.06-7.51
us. At a fixed pose the dense and block builds do the same work (no factorisation);
on a moving pose the IK system is 6 x 6 plus five 3 x 3 blocks (pm_pin.core.blocks).

    python benchmarks/linuxcnc_machine_kins.py [--machine machines/hexapod/hexapod.toml]
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from pm_pin.export import linuxcnc_machine as lm
from pm_pin.machine.model import Machine

ROOT = Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> int:
    """Build, time and print; 0 when every call succeeded."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--machine", default=str(ROOT / "machines/hexapod/hexapod.toml"))
    ap.add_argument("--calls", type=int, default=20000)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args(argv)
    if shutil.which("gcc") is None:
        print("gcc not found")
        return 1
    m = Machine.load(args.machine)
    name = lm.component_name(m)
    tu = np.array([1e3 if u == "mm" else 180 / np.pi for u in m.task_units()])
    home = m.home_task * tu
    pose = np.zeros(6)
    for k, letter in enumerate(m.task):
        pose["XYZABC".index(letter)] = home[k] + (5.0 if letter in "XYZ" else 2.0)
    line = f"t {args.calls} " + " ".join(repr(float(x)) for x in pose) + "\n"
    with tempfile.TemporaryDirectory() as tmp:
        header = lm.model_header(m, name)
        # the same component with the dense LU throughout (no block plans): the baseline
        dense = re.sub(r"\.(ik|fk)_blocks = &pmm_(ik|fk)_blocks", r".\1_blocks = NULL", header)
        print(f"load average {os.getloadavg()[0]:.1f}; block plans: {header.count('pmc_blocks ')}")
        dirs = {"blocks": Path(tmp) / "blocks", "dense LU": Path(tmp) / "dense"}
        for what, d in dirs.items():
            d.mkdir()
            for fname, text in lm.core_sources().items():
                (d / fname).write_text(text)
            (d / "pmm_model.h").write_text(header if what == "blocks" else dense)
            (d / "pmm_kins.c").write_text(lm.kins_source())
            (d / "h.c").write_text(lm.harness_source(name))
        for opt in ("-O2", "-Os"):
            exes = {}
            for what, d in dirs.items():
                exes[what] = d / f"h{opt}"
                subprocess.run(
                    ["gcc", "-std=c99", "-D_POSIX_C_SOURCE=199309L", opt, "-o", str(exes[what]),
                     "h.c", "-lm"],
                    cwd=d,
                    check=True,
                )  # fmt: skip
            rows: dict[str, list[list[float]]] = {w: [] for w in exes}
            for _ in range(args.repeats):  # interleaved: both see the same load
                for what, exe in exes.items():
                    out = subprocess.run([str(exe)], input=line, capture_output=True, text=True)
                    f = out.stdout.split()
                    if int(f[0]) != 0:
                        print(f"a call failed: {out.stdout}")
                        return 1
                    rows[what].append([float(x) for x in f[1:5]])
            for what in exes:
                ik, fk, tree, moving = np.median(rows[what], axis=0)
                print(
                    f"{m.name} {opt} {what}: IK {ik:.2f} us, warm FK {fk:.2f} us per call, IK "
                    f"on a moving pose {moving:.2f} us (floor: tree FK {tree:.2f} us; CPU "
                    f"time, median of {args.repeats})"
                )
    task = home / tu + np.where([k in "XYZ" for k in m.task], 5e-3, np.radians(2.0))
    q = m.ik_q(task)
    qa = m.from_joint(m.cm.actuated(q))
    n = 300
    t0 = time.process_time()
    for _ in range(n):
        m.ik_q(task, q)
    t_ik = (time.process_time() - t0) / n
    t0 = time.process_time()
    for _ in range(n):
        m.fk_q(qa, q)
    t_fk = (time.process_time() - t0) / n
    print(
        f"{m.name} Python chain engine (Machine.ik_q / fk_q, warm): "
        f"IK {1e6 * t_ik:.1f} us, FK {1e6 * t_fk:.1f} us per call"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
