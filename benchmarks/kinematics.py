"""Closed-form kinematics benchmark: each figure with its floor, from the same run.

One core (BLAS pinned to one thread), medians of repeated runs; the machine is
shared, so read the ratios. Prints:

- batch IK at 10^5, 10^6 and 4x10^6 poses [M poses/s] and its peak extra memory
  [B/pose], against the time to copy the input once (the memory floor);
- warm single-pose FK in a 1 kHz servo loop, the numpy backend and the compiled
  one (``Mechanism.servo_fk``: Newton and its certificate in one C call), against that
  C call alone through ctypes;
- batch FK from a nearby guess;
- ``fk_all`` (every assembly mode with det K sign, branches and home flag),
  against its own polynomial solve (the 16-point FFT and the companion roots).

    python benchmarks/kinematics.py [--quick]
"""

from __future__ import annotations

import argparse
import statistics
import time
import tracemalloc

import _bench  # first: it pins BLAS to one thread before numpy loads
import numpy as np

import pm_pin
from pm_pin.rotations import tilt_torsion
from pm_pin.trajectory import paper_motion


def _poses(rng: np.random.Generator, n: int, tilt: float = 0.35) -> np.ndarray:
    return tilt_torsion(
        rng.uniform(0, 2 * np.pi, n), rng.uniform(0, tilt, n), rng.uniform(-0.2, 0.2, n)
    )


def batch_ik(mech: pm_pin.Mechanism, rng: np.random.Generator, sizes: list[int]) -> None:
    for n in sizes:
        R = _poses(rng, n)
        mech.ik(R[:1000], on_unreachable="mask")
        reps = 7 if n <= 10**6 else 3
        t_ik = _bench.median_time(lambda R=R: mech.ik(R, on_unreachable="mask"), reps)
        t_copy = _bench.median_time(lambda R=R: R.copy(), reps)
        tracemalloc.start()
        s, ok = mech.ik(R, on_unreachable="mask")
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        extra = (peak - s.nbytes - ok.nbytes) / n
        print(
            f"batch IK {n:>9,} poses: {n / t_ik / 1e6:6.1f} M poses/s, {extra:5.1f} B/pose "
            f"extra | floor: copying the input {n / t_copy / 1e6:6.1f} M poses/s "
            f"(ratio {t_ik / t_copy:4.1f}x; targets >= 45 M/s, <= 32 B/pose)"
        )


def warm_fk(mech: pm_pin.Mechanism) -> None:
    traj = paper_motion("xyz", samples=1001)
    s = mech.ik(traj.R)
    k = mech.kinematics

    def loop(step) -> list[int]:
        lat = []
        for _ in range(5):
            prev = traj.R[0]
            for sk in s:
                t0 = time.perf_counter_ns()
                prev = step(sk, prev)
                lat.append(time.perf_counter_ns() - t0)
        return lat

    py_mech = pm_pin.Mechanism(mech.params, backend="python")
    py = loop(lambda sk, prev: py_mech.fk(sk, guess=prev))
    line = f"warm single FK (1 kHz loop): numpy backend {statistics.median(py) / 1e3:5.2f} us"
    if mech.backend == "c":
        comp = loop(mech.servo_fk)
        # the floor: the kernel's certified Newton alone through ctypes, inputs already in
        # its call buffers
        kern = k._kernel
        args = kern._fk_args(1e-15, 30, 100.0, True)
        bare = []
        for _ in range(5):
            prev = traj.R[0]
            for sk, Rk in zip(s, traj.R, strict=True):
                kern._s[:] = sk
                kern._G33[...] = prev
                t0 = time.perf_counter_ns()
                kern._fk(*args)
                bare.append(time.perf_counter_ns() - t0)
                prev = Rk
        line += (
            f", servo_fk (compiled) {statistics.median(comp) / 1e3:5.2f} us | floor: the "
            f"kernel's call through ctypes {statistics.median(bare) / 1e3:5.2f} us "
            "(target: compiled <= 3)"
        )
    else:
        line += " (no compiled core: the compiled path is off)"
    print(line)


def batch_fk(mech: pm_pin.Mechanism, rng: np.random.Generator) -> None:
    m = 100_000
    Rb = _poses(rng, m, 0.3)
    sb, ok = mech.ik(Rb, on_unreachable="mask")
    Rb, sb = Rb[ok], sb[ok]
    guess = pm_pin.rotation_xyz(0.01, -0.01, 0.01) @ Rb
    t_fk = _bench.median_time(lambda: mech.fk(sb, guess=guess), 5)
    t_ik = _bench.median_time(lambda: mech.ik(Rb, on_unreachable="mask"), 5)
    err = float(np.max(pm_pin.rotations.angle_between(mech.fk(sb, guess=guess), Rb)))
    print(
        f"batch FK {len(sb):,} poses: {len(sb) / t_fk / 1e3:6.0f} k poses/s, max error "
        f"{err:.1e} rad | anchor: batch IK of the same poses {len(sb) / t_ik / 1e3:6.0f} k/s"
    )


def fk_all(mech: pm_pin.Mechanism) -> None:
    k = mech.kinematics
    s0 = mech.ik(pm_pin.rotation_xyz(0.17, 0.17, 0.17))
    for _ in range(50):
        k.fk_all(s0)
    t_all = _bench.median_time(lambda: k.fk_all(s0), 500)
    # the floor: what any method of this kind must do, a degree-8 polynomial from 16
    # samples and its roots
    g = np.random.default_rng(1).normal(size=16)

    def solve() -> None:
        c = np.fft.fft(g) / 16
        comp = np.zeros((8, 8), dtype=complex)
        comp[0, :] = -c[1:9] / c[0]
        comp[np.arange(1, 8), np.arange(7)] = 1.0
        np.linalg.eigvals(comp)

    t_roots = _bench.median_time(solve, 500)
    modes = k.fk_all(s0)
    print(
        f"fk_all: {t_all * 1e6:6.1f} us, {len(modes)} real modes with det K, branches, "
        f"home flag | floor: its polynomial solve {t_roots * 1e6:5.1f} us "
        f"(ratio {t_all / t_roots:4.1f}x; target <= 200 us)"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="smaller batches (10^5, 10^6)")
    args = parser.parse_args()
    mech = pm_pin.Mechanism()
    rng = np.random.default_rng(0)
    batch_ik(mech, rng, [10**5, 10**6] if args.quick else [10**5, 10**6, 4 * 10**6])
    warm_fk(mech)
    batch_fk(mech, rng)
    fk_all(mech)


if __name__ == "__main__":
    main()
