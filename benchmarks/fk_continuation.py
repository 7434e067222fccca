"""FK from a guess against an independent continuation, at full size (10^5 guesses).

``Mechanism.fk(s, guess)`` returns the pose reached by following the straight travel
path from the guess's own travels to ``s``, or refuses. Here random reachable poses
(tilt up to 40 deg) get guesses 0.1 to 20 deg off; the reference tracker of
``tests/continuation_reference.py`` (a dense fixed-step homotopy, Newton on the travels)
follows every track, and each ``fk`` answer is compared with its end. Prints:

- answers in another mode (a pose that is not the reference's end of a clear track,
  or any pose where the track is not clear): the contract wants 0;
- refusals, and how many of them had a clear track;
- the fraction of calls that take the certified fast path (one plain Newton solve,
  proved by the bound to be the continuation's end);
- the median time of one ``fk`` call with a guess, and of a 1 kHz servo loop's call.

    python benchmarks/fk_continuation.py [--n 100000] [--seed 0]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import _bench  # noqa: F401  (first: it pins BLAS to one thread before numpy loads)

import pm_pin
from pm_pin.rotations import angle_between
from pm_pin.trajectory import paper_motion

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

import continuation_reference as ref


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--n", type=int, default=100_000, help="guesses")
    parser.add_argument("--seed", type=int, default=0, help="random seed")
    parser.add_argument("--steps", type=int, default=160, help="reference tracker's steps")
    args = parser.parse_args()
    mech = pm_pin.Mechanism()
    kin = mech.kinematics
    _R, s, G = ref.random_cases(mech, args.n, args.seed)
    t0 = time.perf_counter()
    tr = ref.track(mech, G, s, steps=args.steps)
    t_ref = time.perf_counter() - t0
    newton = kin._newton  # counted: the solves outside the compiled fast path
    calls = [0]

    def counted(*a: object, **k: object) -> object:
        calls[0] += 1
        return newton(*a, **k)  # type: ignore[arg-type]

    kin._newton = counted  # type: ignore[method-assign]
    wrong = unclear_returned = refused = refused_clear = fast = 0
    times = []
    for k in range(args.n):
        calls[0] = 0
        t1 = time.perf_counter()
        try:
            Rk = mech.fk(s[k], G[k])
        except pm_pin.PmPinError:
            times.append(time.perf_counter() - t1)
            refused += 1
            refused_clear += bool(tr.clear[k])
            continue
        times.append(time.perf_counter() - t1)
        fast += calls[0] <= 1  # the kernel's one call (0 solves here), or one solve
        if not tr.clear[k]:
            unclear_returned += 1
        elif float(angle_between(Rk, tr.R[k])) > 1e-8:
            wrong += 1
    n_clear = int(tr.clear.sum())
    print(
        f"{args.n} guesses 0.1..20 deg off (seed {args.seed}); reference tracks: {n_clear} "
        f"clear, {int((~tr.reachable).sum())} from an unreachable guess ({t_ref:.0f} s)"
    )
    print(
        f"answers in another mode: {wrong} on a clear track, {unclear_returned} where the "
        "track is not clear (both 0 by contract)"
    )
    print(
        f"refused: {refused} ({100 * refused / args.n:.2f} %), of which {refused_clear} on "
        f"a clear track ({100 * refused_clear / max(n_clear, 1):.2f} % of the clear ones)"
    )
    print(f"certified fast path (one Newton solve): {100 * fast / args.n:.1f} % of the calls")
    print(f"fk with a guess: median {statistics.median(times) * 1e6:.0f} us a call")
    # the warm start: a 1 kHz servo loop, each guess the pose returned before
    traj = paper_motion("xyz", samples=1001)
    st = mech.ik(traj.R)
    lat, servo_fast = [], 0
    for _ in range(5):
        prev = traj.R[0]
        for sk in st:
            calls[0] = 0
            t1 = time.perf_counter_ns()
            prev = kin.fk(sk, guess=prev)
            lat.append(time.perf_counter_ns() - t1)
            servo_fast += calls[0] <= 1
    kin._newton = newton  # type: ignore[method-assign]
    print(
        f"warm single FK (1 kHz loop): median {statistics.median(lat) / 1e3:.2f} us, "
        f"{100 * servo_fast / len(lat):.1f} % on the certified fast path"
    )
    return 1 if wrong + unclear_returned else 0


if __name__ == "__main__":
    raise SystemExit(main())
