"""Which poses to measure: the set of N that shows the parameters best.

**Candidates** (:func:`candidate_poses`): orientations drawn uniformly in a box
of the paper's X-Y-Z angles (for a machine under LinuxCNC, its axis box, so
that every pose can be commanded), kept where the design's working mode holds
with margin: every slider at least ``rail_margin`` inside its rail, the type I
and type II condition numbers at most ``max_condition`` and det K of the home
pose's sign. The margin on the type II condition is tighter than LinuxCNC's
(5, not 20): near the type II singularity the orientation of a machine as
built moves by degrees for tenths of a millimetre of error (on the paper's
geometry, at kappa_II = 10 an as-built machine within the default tolerances
may not assemble at all at the design's joints). Such a pose is the most
"informative" for the linearised criterion below, and the least trustworthy:
the planner would pick it, and the fit would leave its linear range.

**Criterion.** A pose k adds J_k^T J_k to the information matrix of the
parameters to fit (J_k: its whitened, tolerance-scaled rows of the
identification Jacobian at the design, :mod:`~pm_pin.calibration.jacobian`).
Before any measurement each parameter is known to about its tolerance, so the
information starts at the identity (in tolerance units) and after the poses it
is M = I + sum_k J_k^T J_k, whose inverse is the covariance of the estimate.
We maximise log det M (**Bayesian D-optimality**: the volume of the confidence
ellipsoid, invariant to how the parameters are combined; with the prior, a
combination the poses can never see well does not dominate the choice, and
the poses go to what they can improve beyond the tolerances). The factor
reported against random poses is (det M_plan / det M_random)^(1 / 2p): how
many times smaller the geometric mean of the p standard deviations is, for the
same number of poses. (Without the prior, ``prior=1e-6``, the plan maximises
the plain D-criterion; on the paper's machine it then spends poses on the
near-degenerate rod length / slider zero combinations, which the fit fixes
anyway, and predicts the hold-out poses about 10 % worse.)

**Algorithm.** Greedy, then exchange (Fedorov): starting from the prior, add,
N times, the candidate with the largest gain log det(I + J_k M^-1 J_k^T); then,
while it helps, swap a chosen pose for the candidate that gains most in its
place. Finally the poses are put in travelling order (nearest neighbour from
home), for the G-code program that visits them.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from pm_pin.calibration.identifiability import analyse, scaled_jacobian
from pm_pin.calibration.measurements import Measurements
from pm_pin.calibration.model import ErrorModel
from pm_pin.errors import InvalidArgument
from pm_pin.psus.mechanism import Mechanism
from pm_pin.rotations import rotation_xyz

FloatArray = NDArray[np.float64]

#: Prior information per parameter, in tolerance units: 1 = "known to +-1 tolerance"
#: before any measurement (module docstring).
PRIOR = 1.0

#: Default box of the paper's X-Y-Z angles [deg] for candidates: (lower, upper).
DEFAULT_BOX_DEG = ((-10.0, -9.0, -8.0), (10.0, 10.0, 25.0))


def candidate_poses(
    mech: Mechanism,
    n: int,
    rng: np.random.Generator,
    box_deg: tuple[tuple[float, float, float], tuple[float, float, float]] = DEFAULT_BOX_DEG,
    max_condition: float = 5.0,
    rail_margin: float = 2e-3,
) -> FloatArray:
    """Up to ``n`` safe orientations (module docstring) as X-Y-Z angles [rad], (k, 3).

    Args:
        mech: The machine as believed (the design before a calibration).
        n: Orientations to draw (those that are not safe are dropped).
        rng: Random generator.
        box_deg: (lower, upper) X-Y-Z angles [deg].
        max_condition: Largest type I and type II condition number.
        rail_margin: Smallest distance of a slider from its rail's ends [m].
    """
    lo, hi = (np.asarray(b, dtype=float) for b in box_deg)
    if lo.shape != (3,) or hi.shape != (3,) or not np.all(lo < hi):
        raise InvalidArgument(
            "box_deg", f"must be (lower[3], upper[3]) with lower < upper, got {box_deg}"
        )
    if n < 1:
        raise InvalidArgument("n", f"must be >= 1, got {n}")
    # whole 1e-4 deg, as a G-code program writes them: the joints planned are the ones run
    ang = np.radians(np.round(rng.uniform(lo, hi, size=(n, 3)), 4))
    R = rotation_xyz(ang[:, 0], ang[:, 1], ang[:, 2])
    s, ok = mech.ik(R, on_unreachable="mask")
    rail = mech.geometry.rail_length
    ok &= np.all((s >= rail_margin) & (s <= rail - rail_margin), axis=-1)
    idx = np.flatnonzero(ok)
    if len(idx):
        rep = mech.singularity_report(R[idx], s[idx])
        good = (
            (rep.det_sign == mech.kinematics.home_det_sign)
            & (rep.type2_condition <= max_condition)
            & (rep.type1_condition.max(axis=-1) <= max_condition)
        )
        idx = idx[good]
    return ang[idx]


@dataclass(frozen=True)
class PosePlan:
    """A planned set of poses.

    Attributes:
        angles: X-Y-Z angles [rad] of the poses, in visiting order, (N, 3).
        joints: Joints [m] the design commands for them, (N, 3).
        log_det: log det M of the plan (M in tolerance units).
        random_log_det: log det M of random sets of N of the same candidates
            (median of ``trials``).
        factor: (det M_plan / det M_random)^(1 / 2p) (module docstring).
        std_plan: Standard deviation of each parameter planned for with the plan
            (prior included) [tolerances], (p,).
        std_random: The same with random poses (median over the trials), (p,).
        parameters: Names of the p parameters planned for.
        candidates: Number of safe candidates the plan chose from.
    """

    angles: FloatArray
    joints: FloatArray
    log_det: float
    random_log_det: float
    factor: float
    std_plan: FloatArray
    std_random: FloatArray
    parameters: tuple[str, ...]
    candidates: int

    @property
    def angles_deg(self) -> FloatArray:
        """X-Y-Z angles [deg], (N, 3)."""
        return np.degrees(self.angles)

    def report(self) -> str:
        """The plan against random poses, in words."""
        return (
            f"pose plan: {len(self.angles)} poses chosen from {self.candidates} safe candidates "
            f"(D-optimal, greedy + exchange) for {len(self.parameters)} parameters; their "
            f"standard deviations are {self.factor:.2f}x smaller (geometric mean) than with "
            f"{len(self.angles)} random poses; the parameter they pin down least "
            f"({self.parameters[int(np.argmax(self.std_plan))]}) stays uncertain to "
            f"{np.max(self.std_plan):.3g} x its tolerance (1 sigma) with these poses, "
            f"{np.max(self.std_random):.3g} x with random ones (1 = no better than before "
            "measuring)"
        )


def _logdet(M: FloatArray) -> float:
    sign, val = np.linalg.slogdet(M)
    return float(val) if sign > 0 else -math.inf


def _gains(J: FloatArray, Minv: FloatArray) -> FloatArray:
    """log det(I + J_k M^-1 J_k^T) for every candidate, J (C, d, p)."""
    C, d, p = J.shape
    JM = (J.reshape(C * d, p) @ Minv).reshape(C, d, p)
    S = np.matmul(JM, np.swapaxes(J, 1, 2))
    S += np.eye(d)
    sign, val = np.linalg.slogdet(S)
    return np.where(sign > 0, val, -np.inf)


def select_d_optimal(
    J: FloatArray, n: int, prior: float = PRIOR, max_sweeps: int = 20
) -> list[int]:
    """Indices of ``n`` of the candidates J (C, d, p) maximising
    log det(prior I + sum J_k^T J_k)."""
    C, _, p = J.shape
    if n > C:
        raise InvalidArgument("n", f"asks for {n} poses from {C} candidates")
    M = prior * np.eye(p)
    chosen: list[int] = []
    taken = np.zeros(C, dtype=bool)
    for _ in range(n):
        g = _gains(J, np.linalg.inv(M))
        g[taken] = -np.inf
        k = int(np.argmax(g))
        chosen.append(k)
        taken[k] = True
        M = M + J[k].T @ J[k]
    for _ in range(max_sweeps):
        improved = False
        for slot in range(n):
            k = chosen[slot]
            Mm = M - J[k].T @ J[k]
            Minv = np.linalg.inv(Mm)
            g = _gains(J, Minv)
            g[taken] = -np.inf
            j = int(np.argmax(g))
            keep = float(_gains(J[k : k + 1], Minv)[0])
            if g[j] > keep + 1e-9:
                chosen[slot] = j
                taken[k], taken[j] = False, True
                M = Mm + J[j].T @ J[j]
                improved = True
        if not improved:
            break
    return chosen


def _tour(angles: FloatArray) -> list[int]:
    """Nearest-neighbour visiting order from home (0, 0, 0)."""
    left = list(range(len(angles)))
    order: list[int] = []
    here = np.zeros(3)
    while left:
        d = [float(np.linalg.norm(angles[k] - here)) for k in left]
        k = left.pop(int(np.argmin(d)))
        order.append(k)
        here = angles[k]
    return order


def plan_poses(
    n: int,
    mech: Mechanism | None = None,
    *,
    rng: np.random.Generator | None = None,
    candidates: int = 1500,
    box_deg: tuple[tuple[float, float, float], tuple[float, float, float]] = DEFAULT_BOX_DEG,
    max_condition: float = 5.0,
    rail_margin: float = 2e-3,
    sigma_joint: float = 0.05e-3,
    sigma_angle: float = math.radians(0.01),
    kind: str = "rotation",
    model: ErrorModel | None = None,
    random_trials: int = 30,
    prior: float = PRIOR,
    progress: Callable[[str], None] | None = None,
) -> PosePlan:
    """Plan ``n`` poses to measure (module docstring).

    Args:
        n: Poses to plan.
        mech: The machine as believed (default: the paper's design).
        rng: Random generator for the candidates and the random comparison
            (default: seeded with 0, so a plan is reproducible).
        candidates: Candidate orientations to draw.
        box_deg: (lower, upper) X-Y-Z angles of the candidates [deg]
            (:func:`candidate_poses`).
        max_condition: Largest type I and type II condition number of a
            candidate (:func:`candidate_poses`).
        rail_margin: Smallest distance of a slider from its rail's ends [m]
            (:func:`candidate_poses`).
        sigma_joint: Joint noise expected [m].
        sigma_angle: Orientation noise expected per axis [rad].
        kind: ``"rotation"`` or ``"tilt"``: what will be measured.
        model: Error model (default: the one of ``mech.params``).
        random_trials: Random sets to compare with.
        prior: Information per parameter before measuring, in tolerance units
            (module docstring).
        progress: Called with a line of text at each stage.
    """
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise InvalidArgument("n", f"must be a whole number of poses >= 1, got {n!r}")
    mech = Mechanism() if mech is None else mech
    rng = np.random.default_rng(0) if rng is None else rng
    model = ErrorModel(mech.params) if model is None else model
    say = progress or (lambda _msg: None)
    say(f"planning: {candidates} candidate poses in the box {box_deg} deg")
    ang = candidate_poses(mech, candidates, rng, box_deg, max_condition, rail_margin)
    if len(ang) < n:
        raise InvalidArgument(
            "n",
            f"only {len(ang)} of {candidates} candidate poses are safe in the box {box_deg} deg "
            f"(condition <= {max_condition:g}); ask for fewer poses or a larger box",
        )
    R = rotation_xyz(ang[:, 0], ang[:, 1], ang[:, 2])
    joints = mech.ik(R) - np.asarray(mech.params.slider_zero_offset)
    if kind == "rotation":
        meas = Measurements.from_rotations(joints, R, sigma_joint, sigma_angle)
    elif kind == "tilt":
        from pm_pin.calibration.measurements import tilts

        meas = Measurements.from_tilts(joints, tilts(R), sigma_joint, sigma_angle)
    else:
        raise InvalidArgument("kind", f"must be 'rotation' or 'tilt', got {kind!r}")
    # the parameters the poses can see at all (the structural gauge fixed), planned for
    ident = analyse(model, meas, fix_weak=False)
    free = [model.index(p) for p in ident.free]
    Jall = scaled_jacobian(model, np.zeros(len(model)), meas)[:, free]
    d = 3 if kind == "rotation" else 2
    J = Jall.reshape(len(ang), d, len(free))
    say(f"planning: D-optimal choice of {n} of {len(ang)} safe poses (greedy, then exchange)")
    if not (math.isfinite(prior) and prior > 0):
        raise InvalidArgument("prior", f"must be > 0, got {prior!r}")
    chosen = select_d_optimal(J, n, prior)
    order = [chosen[k] for k in _tour(ang[chosen])]

    def info(idx: list[int] | NDArray[np.int64]) -> FloatArray:
        Jk = J[np.asarray(idx)]
        return np.einsum("cip,ciq->pq", Jk, Jk) + prior * np.eye(Jk.shape[2])

    M = info(order)
    p = len(free)
    ld = _logdet(M)
    rand_ld, rand_std = [], []
    for _ in range(random_trials):
        idx = rng.choice(len(ang), size=n, replace=False)
        Mr = info(idx)
        rand_ld.append(_logdet(Mr))
        rand_std.append(np.sqrt(np.diag(np.linalg.inv(Mr))))
    rld = float(np.median(rand_ld))
    factor = math.exp((ld - rld) / (2 * p))
    return PosePlan(
        angles=ang[order],
        joints=joints[order],
        log_det=ld,
        random_log_det=rld,
        factor=factor,
        std_plan=np.sqrt(np.diag(np.linalg.inv(M))),
        std_random=np.median(np.array(rand_std), axis=0),
        parameters=ident.free,
        candidates=len(ang),
    )


def plan_csv(plan: PosePlan) -> str:
    """The plan as CSV: pose, target X-Y-Z angles [deg], commanded joints [mm].

    It shares the pose and joint columns of a measurement file
    (:mod:`pm_pin.calibration.measurements`, which reads the ``target_*``
    columns and ignores them): add the measured orientation (``a_deg, b_deg,
    c_deg`` or the tilts), ``sigma_joint_mm`` and ``sigma_angle_deg`` (and the
    joints as read, if they differ) and it is one.
    """
    lines = ["pose,target_a_deg,target_b_deg,target_c_deg,joint1_mm,joint2_mm,joint3_mm"]
    for k in range(len(plan.angles)):
        a = [f"{v:.4f}" for v in np.degrees(plan.angles[k])]
        q = [repr(float(v * 1e3)) for v in plan.joints[k]]
        lines.append(",".join([f"p{k + 1}", *a, *q]))
    return "\n".join(lines) + "\n"


def choose_measured(meas: Measurements, n: int, model: ErrorModel | None = None) -> list[int]:
    """Indices of the ``n`` most informative of measured poses (D-optimal, as above).

    For ``pm-pin calibrate --poses-plan N``: fit the N poses that show the
    parameters best and keep the others to validate.
    """
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= len(meas):
        raise InvalidArgument("n", f"must be a whole number in [1, {len(meas)}], got {n!r}")
    model = ErrorModel() if model is None else model
    ident = analyse(model, meas, fix_weak=False)
    free = [model.index(p) for p in ident.free]
    Jall = scaled_jacobian(model, np.zeros(len(model)), meas)[:, free]
    rows = np.where(meas.is_rotation, 3, 2)
    # poses of both kinds: a tilt pose's third row is zero (it adds nothing)
    J = np.zeros((len(meas), 3, len(free)))
    at = 0
    for k, d in enumerate(rows):
        J[k, :d] = Jall[at : at + d]
        at += d
    return sorted(select_d_optimal(J, n))


def plan_gcode(plan: PosePlan, feed_deg_per_min: float, dwell_s: float = 2.0) -> str:
    """A LinuxCNC program that visits the plan's poses and dwells at each (to measure).

    Axes A, B, C are the paper's X-Y-Z angles [deg] (:mod:`pm_pin.export.linuxcnc`);
    moves are G1 at ``feed_deg_per_min`` [deg/min], straight lines in A, B, C
    (inside a box of safe poses every point of them is safe), a ``G4`` dwell of
    ``dwell_s`` [s] at each pose, and back home at the end. The program runs in exact
    stop mode (``G61``): every move ends at its pose before the dwell starts, with no
    blending into the next one.
    """
    if not (math.isfinite(feed_deg_per_min) and feed_deg_per_min > 0):
        raise InvalidArgument("feed_deg_per_min", f"must be > 0, got {feed_deg_per_min!r}")
    if not (math.isfinite(dwell_s) and dwell_s >= 0):
        raise InvalidArgument("dwell_s", f"must be >= 0, got {dwell_s!r}")
    f = f"{feed_deg_per_min:g}"
    out = [
        f"(pm_pin calibration plan: {len(plan.angles)} poses, D-optimal; measure the platform "
        "during each dwell)",
        "(axes A B C: the paper's X-Y-Z moving-axes angles [deg]; F in deg/min; G4 P in s)",
        "G21 G90 G94 G61",
        "G0 A0 B0 C0",
    ]
    for k, a in enumerate(np.degrees(plan.angles)):
        out.append(f"(pose p{k + 1} of {len(plan.angles)})")
        out.append(f"G1 A{a[0]:.4f} B{a[1]:.4f} C{a[2]:.4f} F{f}")
        out.append(f"G4 P{dwell_s:g}")
    out += [f"G1 A0 B0 C0 F{f}", "M2"]
    return "\n".join(out) + "\n"
