"""An independent reference for ``fk(s, guess)``'s contract: continuation from the guess.

The library's forward kinematics from a guess G returns the pose reached by following
the straight travel path from G's own travels to the target, or refuses. This module
follows the same path another way, for many guesses at once: a dense fixed-step
homotopy in numpy whose predictor is an Euler step omega = J^-1 ds and whose corrector
is Newton on the *slider travels* (s_target - ik(R), with the actuation Jacobian J),
where the library's corrector is Newton on the rod lengths. It uses nothing of the
library but ``ik_status``, ``jacobian`` and ``singularity_report``.

Shared by ``tests/test_closed_form.py`` (a few thousand guesses) and
``benchmarks/fk_continuation.py`` (10^5).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

import pm_pin
from pm_pin.rotations import exp_so3


@dataclass
class Track:
    """The reference tracks of a batch of (guess, target travels) pairs.

    Attributes:
        R: The pose at the end of each track, (n, 3, 3) (meaningless where not ``clear``).
        clear: The guess is reachable, and along the whole track the legs close, no IK
            branch changes, det K keeps its sign and kappa_II stays <= the threshold.
        max_kappa: The largest kappa_II met along the track, (n,) (inf where the guess is
            unreachable).
        reachable: The guess has travels of its own (each leg's root on its rail).
    """

    R: np.ndarray
    clear: np.ndarray
    max_kappa: np.ndarray
    reachable: np.ndarray


def guess_travels(
    mech: pm_pin.Mechanism, G: np.ndarray, s: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The guesses' own travels: per leg the IK root of G nearer the target travel.

    Returns (travels (n, 3), branch (n, 3) of -1/+1, reachable (n,))."""
    lo = mech.kinematics.ik_status(G, -1)
    hi = mech.kinematics.ik_status(G, 1)
    with np.errstate(invalid="ignore"):
        up = np.abs(hi.s - s) < np.abs(lo.s - s)
    s0 = np.where(up, hi.s, lo.s)
    status = np.where(up, hi.status, lo.status)
    return s0, np.where(up, 1.0, -1.0), np.all(status == 0, axis=1) & np.all(np.isfinite(s0), 1)


def _ik_branch(mech: pm_pin.Mechanism, R: np.ndarray, b: np.ndarray) -> np.ndarray:
    lo = mech.kinematics.ik_status(R, -1, check=False).s
    hi = mech.kinematics.ik_status(R, 1, check=False).s
    return np.where(b > 0, hi, lo)


def track(
    mech: pm_pin.Mechanism,
    G: np.ndarray,
    s: np.ndarray,
    steps: int = 240,
    corrections: int = 3,
    max_condition: float = 100.0,
) -> Track:
    """Follow every track from (G, its own travels) to the travels ``s`` [m], (n, 3)."""
    n = len(G)
    s0, b, reachable = guess_travels(mech, G, s)
    R = G.copy()
    clear = reachable.copy()
    max_kappa = np.where(reachable, 1.0, math.inf)
    sign0 = np.zeros(n)
    branch0 = np.zeros((n, 3))
    eye = np.eye(3)
    for k in range(steps + 1):
        lam = k / steps
        target = s0 + lam * (s - s0)
        idx = np.flatnonzero(clear)
        if k:
            for _ in range(corrections + 1):  # an Euler predictor, then Newton on travels
                sk = _ik_branch(mech, R[idx], b[idx])
                good = np.all(np.isfinite(sk), axis=1)
                Rg = np.where(good[:, None, None], R[idx], eye)
                J, sing = _jacobian(mech, Rg, np.where(good[:, None], sk, 0.0))
                bad = ~good | sing
                ds = np.where(bad[:, None], 0.0, target[idx] - np.where(good[:, None], sk, 0.0))
                with np.errstate(invalid="ignore"):
                    omega = np.linalg.solve(np.where(bad[:, None, None], eye, J), ds[..., None])
                R[idx] = exp_so3(omega[..., 0]) @ R[idx]
                clear[idx[bad]] = False
        idx = np.flatnonzero(clear)
        sk = _ik_branch(mech, R[idx], b[idx])
        ok = np.all(np.isfinite(sk), axis=1) & (np.max(np.abs(sk - target[idx]), axis=1) < 1e-9)
        clear[idx[~ok]] = False
        idx = idx[ok]
        rep = mech.singularity_report(R[idx], sk[ok])
        max_kappa[idx] = np.maximum(max_kappa[idx], rep.type2_condition)
        if k == 0:
            sign0[idx] = rep.det_sign
            branch0[idx] = rep.branch
        changed = (rep.det_sign != sign0[idx]) | np.any(rep.branch != branch0[idx], axis=1)
        clear[idx[changed | (rep.type2_condition > max_condition)]] = False
    return Track(R=R, clear=clear, max_kappa=max_kappa, reachable=reachable)


def _jacobian(
    mech: pm_pin.Mechanism, R: np.ndarray, s: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """J = D^-1 K at (R, s) [m/rad] and where it is unusable (singular or NaN)."""
    J, sing = mech.jacobian(R, s, 1e12, on_singular="flag")
    return np.nan_to_num(J), sing | ~np.all(np.isfinite(J), axis=(1, 2))


def random_cases(
    mech: pm_pin.Mechanism, n: int, seed: int, lo_deg: float = 0.1, hi_deg: float = 20.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """n reachable poses R (tilt up to 40 deg), their travels, and guesses lo..hi deg off."""
    rng = np.random.default_rng(seed)
    out: list[np.ndarray] = []
    while sum(len(x) for x in out) < n:
        axis = rng.normal(size=(2 * n, 3))
        axis /= np.linalg.norm(axis, axis=1, keepdims=True)
        R = exp_so3(axis * rng.uniform(0.0, math.radians(40.0), size=(2 * n, 1)))
        _, ok = mech.ik(R, on_unreachable="mask")
        out.append(R[ok])
    R = np.concatenate(out)[:n]
    s = mech.ik(R)
    axis = rng.normal(size=(n, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    off = np.radians(rng.uniform(lo_deg, hi_deg, size=(n, 1)))
    return R, s, exp_so3(axis * off) @ R
