"""Loading a chain: its home configuration, and the closure rows that are independent.

**Home.** ``pm_pin.home`` in the closure YAML gives joint values (the rest
at neutral), checked to close every loop to :data:`HOME_TOL`. Without it the
chain is assembled from the neutral configuration (rank-revealing
Gauss-Newton / Levenberg-Marquardt, every coordinate free); if that stalls
(neutral can be a critical point of |c|: a linkage stretched flat), from a
few seeded perturbations of it; if that fails and some closures are '6d',
in two stages: every closure as a point ('3d'), then the frames aligned from
there. A chain that cannot be assembled is refused with the gap of each
closure that stays open and what the two-stage attempt found (the welds
conflict, or even the points cannot meet).

**Independent rows.** :func:`rows_on_manifold` picks a maximal set of
linearly independent rows of G = dc/dq *on the constraint manifold* (at
home, and at two projections near it when home is special), with its SVD
rank; redundant rows (a planar loop closed as '6d') are constant linear
combinations of the others there.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from pm_pin.chain.solve import RANK_RTOL
from pm_pin.errors import ConvergenceError, DescriptionError

#: A :class:`~pm_pin.chain.model.ChainModel` being loaded (not imported: it imports this module).
_Chain = Any

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

#: Largest closure residual accepted at the home configuration on loading.
HOME_TOL = 1e-9
#: Tolerance [m or rad] and iteration cap of the assembly from neutral on loading.
ASSEMBLY_TOL = 1e-12
ASSEMBLY_ITER = 300
#: Seeded restarts of the assembly, and their perturbation of neutral [rad] or [m].
ASSEMBLY_RESTARTS = 3
RESTART_RAD = 0.1


def independent_rows(G: FloatArray, rtol: float = 1e-6) -> IntArray:
    """Indices of a maximal set of linearly independent rows of G, earliest rows first.

    Greedy Gram-Schmidt: a row is kept when its part orthogonal to the kept
    rows is above ``rtol`` times the largest row norm. On the constraint
    manifold a redundant row is dependent to rounding (1e-15), while the
    rows of a well-posed chain keep parts far above 1e-6.
    """
    scale = float(np.max(np.linalg.norm(G, axis=1), initial=0.0))
    if scale == 0.0:
        return np.zeros(0, dtype=np.intp)
    basis: list[FloatArray] = []
    keep: list[int] = []
    for k, row in enumerate(G):
        r = row.astype(float).copy()
        for _ in range(2):  # twice is enough (Kahan): orthogonal to rounding
            for b in basis:
                r -= (r @ b) * b
        n = float(np.linalg.norm(r))
        if n > rtol * scale:
            basis.append(r / n)
            keep.append(k)
    return np.asarray(keep, dtype=np.intp)


def did_you_mean(name: str, names: Sequence[str]) -> str:
    """`` (did you mean 'x'?)`` for the nearest of ``names``, or an empty string."""
    close = difflib.get_close_matches(name, list(names), n=1, cutoff=0.75)
    return f" (did you mean {close[0]!r}?)" if close else ""


def svd_rank(G: FloatArray) -> int:
    """Numerical rank of G: singular values above RANK_RTOL times the largest."""
    if G.size == 0:
        return 0
    sv = np.linalg.svd(G, compute_uv=False)
    return int(np.sum(sv > RANK_RTOL * sv[0])) if sv[0] > 0 else 0


def gap(cm: _Chain, k: int, c: FloatArray) -> str:
    """How far closure k is open at the residual c, in words (m, and deg for a '6d' one)."""
    ck = c[cm._row_slices[k]]
    out = f"{np.linalg.norm(ck[:3]):.3g} m"
    return out if len(ck) == 3 else f"{out} and {np.degrees(np.linalg.norm(ck[3:])):.3g} deg"


def worst_closure(cm: _Chain, c: FloatArray) -> int:
    """Index of the closure with the largest residual."""
    norms = [float(np.linalg.norm(c[s])) for s in cm._row_slices]
    return int(np.argmax(norms)) if norms else 0


def open_closures(cm: _Chain, c: FloatArray, limit: float = 1e-9) -> str:
    """Which closures stay open at the residual c, and by how much (worst first), in words."""
    gaps = [
        (float(np.linalg.norm(c[s])), k)
        for k, s in enumerate(cm._row_slices)
        if float(np.linalg.norm(c[s])) > limit
    ]
    gaps.sort(reverse=True)
    parts = [f"{cm.spec.pairs[k][0]}-{cm.spec.pairs[k][1]} ({gap(cm, k, c)})" for _, k in gaps[:4]]
    more = f" and {len(gaps) - 4} more" if len(gaps) > 4 else ""
    return f"{len(gaps)} of {len(cm.closures)} closures stay open: " + ", ".join(parts) + more


def find_home(cm: _Chain, where: str, chain_class: type) -> tuple[FloatArray, str]:
    """(home configuration, how it was found); ``chain_class`` builds the points-only chain.

    Raises:
        DescriptionError: a YAML home that does not close, or a chain that
            cannot be assembled (module docstring).
    """
    model = cm.model
    q = pin.neutral(model)
    # joints the YAML's replacements locked (FIXED) or made balls (SPHERICAL): their zero
    # is the new model's neutral, so a home of 0 holds as it is; another value has no
    # one meaning in the new joint
    replaced: dict[str, str] = {}
    rep = getattr(cm, "replacement", None)
    if rep is not None:
        replaced.update(dict.fromkeys(rep.fixed, "FIXED"))
        replaced.update(dict.fromkeys(rep.spherical, "SPHERICAL"))
    for name, value in cm.spec.home.items():
        if name in replaced:
            if value != 0.0:
                raise DescriptionError(
                    f"{where}: pm_pin.home {name!r}",
                    f"is {value:g}, but joint_type makes the joint {replaced[name]}: only a "
                    "home of 0 (the new joint's neutral) carries over; give 0 or drop the entry",
                )
            if not model.existJointName(name):  # FIXED: gone; SPHERICAL: neutral
                continue
            joint = model.joints[model.getJointId(name)]
            if joint.nq != 1 and not (joint.nq == 2 and joint.nv == 1):
                continue  # the ball's neutral, as q already holds
        if not model.existJointName(name):
            raise DescriptionError(
                f"{where}: pm_pin.home {name!r}",
                f"no such moving joint{did_you_mean(name, model.names)}",
            )
        joint = model.joints[model.getJointId(name)]
        if joint.nq == 1:
            q[joint.idx_q] = value
        elif joint.nq == 2 and joint.nv == 1:
            q[joint.idx_q : joint.idx_q + 2] = (math.cos(value), math.sin(value))
        else:
            raise DescriptionError(
                f"{where}: pm_pin.home {name!r}", f"a {joint.shortname()} has no single home value"
            )
    c = cm._res(q)
    if cm.spec.home:
        if cm.closures and float(np.max(np.abs(c))) > HOME_TOL:
            k = worst_closure(cm, c)
            a, b = cm.spec.pairs[k]
            raise DescriptionError(
                f"{where}: closed_loop {[a, b]}",
                f"the closure is not satisfied at the home configuration: the frames are "
                f"{gap(cm, k, c)} apart (tolerance {HOME_TOL:g}); fix the joint origins "
                "or pm_pin.home",
            )
        return q, "yaml"
    if not cm.closures:
        return q, "neutral (no closures)"
    at_neutral = float(np.linalg.norm(c))
    try:
        q, how = _assemble_from_neutral(cm, q)
    except ConvergenceError as exc:
        direct = (
            f"the loops do not close from the neutral configuration (|c| "
            f"{exc.residual:.3g} after {exc.iterations} iterations; "
            f"{open_closures(cm, cm._res(cm.last_iterate))})"
        )
        if "6d" not in cm.spec.types:
            raise DescriptionError(
                f"{where}: closed_loop",
                f"no home in the YAML and {direct}. Check the joint origins and closure "
                "frames, or give pm_pin.home",
            ) from None
        try:
            q, how = _assemble_points_first(cm, chain_class)
        except DescriptionError as second:
            raise DescriptionError(
                f"{where}: closed_loop",
                f"no home in the YAML and {direct}; {second.what}. Check the joint origins "
                "and closure frames, or give pm_pin.home",
            ) from None
    if how.startswith("neutral"):
        return q, how
    return q, f"{how} (closure gap at neutral {at_neutral:.3g})"


def _assemble_from_neutral(cm: _Chain, q0: FloatArray) -> tuple[FloatArray, str]:
    """Assembly from neutral; from a few seeded perturbations of it if neutral is stuck.

    Raises the ConvergenceError of the first attempt if none converges.
    """
    try:
        q, it = cm.solve(q0, None, ASSEMBLY_TOL, ASSEMBLY_ITER, "assembly from neutral")
        if it == 0:
            return q, "neutral (it closes every loop)"
        return q, f"assembled from neutral in {it} iteration{'s' if it > 1 else ''}"
    except ConvergenceError as exc:
        first, last = exc, cm.last_iterate
    rng = np.random.default_rng(1)
    for k in range(1, ASSEMBLY_RESTARTS + 1):
        dq = rng.uniform(-RESTART_RAD, RESTART_RAD, cm.nv)
        q = np.asarray(pin.integrate(cm.model, q0, dq))
        try:
            q, it = cm.solve(q, None, ASSEMBLY_TOL, ASSEMBLY_ITER // 3, "assembly")
            return q, f"assembled from a perturbed neutral (try {k}) in {it} iteration(s)"
        except ConvergenceError:
            continue
    cm.last_iterate = last
    raise first


def _assemble_points_first(cm: _Chain, chain_class: type) -> tuple[FloatArray, str]:
    """Assemble with every '6d' closure as a '3d' one, then align the frames from there.

    Raises:
        DescriptionError: with the diagnosis (its ``where`` empty) if a stage fails.
    """
    spec = dataclasses.replace(cm.spec, types=("3d",) * len(cm.spec.types), home={})
    try:
        points = chain_class(cm.urdf, spec, cm.where, meshes=False, replace_joints=cm._replace_flag)
    except DescriptionError:
        raise DescriptionError(
            "",
            "even as points ('3d') the loops do not close: the joint origins or closure "
            "frames are inconsistent",
        ) from None
    q_points = np.array(points.q_home)
    at_points = float(np.linalg.norm(points.residual(points.q_home)))
    try:
        q, it = cm.solve(q_points, None, ASSEMBLY_TOL, ASSEMBLY_ITER // 3, "frame alignment")
    except ConvergenceError as exc:
        raise DescriptionError(
            "",
            f"as points ('3d') every loop closes (|c| {at_points:.1g} m), but the '6d' frames "
            f"cannot all be aligned from there (|c| {exc.residual:.3g} after "
            f"{exc.iterations} iterations; {open_closures(cm, cm._res(cm.last_iterate))}): "
            "the '6d' closures over-constrain the chain or disagree with its geometry",
        ) from None
    return q, f"assembled in two stages (points, then frames; {it} iterations)"


def rows_on_manifold(cm: _Chain) -> tuple[IntArray, int]:
    """(independent rows of G at home, or near it if home is special; the SVD rank there)."""
    if not cm.closures:
        return np.zeros(0, dtype=np.intp), 0
    G = cm.constraint_jacobian(cm.q_home)
    best, rank = independent_rows(G), svd_rank(G)
    if rank < cm.n_constraints:  # home may be special: look near it, on the manifold
        rng = np.random.default_rng(0)
        for _ in range(2):
            q = pin.integrate(cm.model, cm.q_home, rng.uniform(-0.05, 0.05, cm.nv))
            try:
                q = cm.solve(q, None, 1e-10, 50, "projection near home")[0]
            except ConvergenceError:
                continue
            Gk = cm.constraint_jacobian(q)
            rank_k = svd_rank(Gk)
            if rank_k > rank:
                best, rank = independent_rows(Gk), rank_k
    return best, rank
