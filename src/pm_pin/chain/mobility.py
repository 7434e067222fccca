"""Mobility of any closed chain: two independent counts of its degrees of freedom.

1. **Grübler-Kutzbach**, from the parts and joints the model really contains:
   M = 6 n - sum_j c_j, with n the parts other than ground and c_j the
   constraints of joint j (revolute and prismatic 5, universal 4, spherical 3,
   planar 3, floating 0, fixed 6). The joints are recognised in the Pinocchio
   model, not read from a list: a chain of revolute joints whose axes meet at
   one point, joined by massless links (< :data:`MASSLESS_KG`), is one
   universal (two axes) or spherical (three axes) joint; a fixed joint counts
   when its child link has mass (a part bolted to its parent; massless child
   links are frames). Each closure is a joint at the cut with its true
   constraint count: '3d' a spherical joint (3), '6d' a weld (fixed, 6).
   Grübler's count cannot see special geometry: parallel axes or a planar loop
   make constraints redundant, and then M + redundant = the true mobility.
   Pinocchio joints of other kinds count 6 - nv (a universal 4, a
   translation 3).
2. **Rank of the closure Jacobian** G (rows x nv) at the configuration: the
   mobility is nv - rank G; rows - rank G constraints are redundant. With the
   actuated joints locked (rows selecting their velocities) what is left is
   motion the actuators do not control: *idle* motions that move no joint
   centre and no closure point (a rod spinning about its own axis between two
   ball joints) are harmless and counted apart; any other is a singularity
   or an under-actuated chain. A joint's centre is the point the joint
   turns about, as a point of the body it moves: the common point of the
   axes for a universal or spherical joint (also one made of revolutes), the
   joint's origin (on its axis) for a revolute or prismatic joint; a '3d'
   closure's point is the common origin of its two frames, and a '6d' weld
   has none (the welded bodies move as one). Ranks are numerical: a singular
   value counts when it is above ``rtol`` times the largest one.

The singularity margin is the smallest relevant singular value of
[G; S_actuated] relative to its largest: it drops to 0 where the chain can
move with the actuators locked (a type II, parallel singularity).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from pm_pin.chain.model import ChainModel, FloatArray

#: A body lighter than this [kg] is a joint's massless link, not a part.
MASSLESS_KG = 1e-6
#: Relative tolerance for the numerical rank.
DEFAULT_RTOL = 1e-9
#: Smallest relative singular value [-] below which a pose is reported as near-singular.
NEAR_SINGULAR = 1e-3
#: Constraints removed by each joint type (Grübler-Kutzbach).
CONSTRAINTS = {
    "revolute": 5,
    "prismatic": 5,
    "universal": 4,
    "spherical": 3,
    "planar": 3,
    "translation": 3,
    "floating": 0,
    "fixed": 6,
}
#: Constraints of each closure kind, and the joint it stands for.
CLOSURE_JOINT = {"3d": "spherical", "6d": "fixed"}


def _axis_lines(cm: ChainModel, q: FloatArray) -> dict[int, tuple[FloatArray, FloatArray]]:
    """World line (point, unit direction) of each one-DOF revolute joint at q."""
    m, d = cm.model, cm.data
    pin.computeJointJacobians(m, d, q)
    lines = {}
    for j in range(1, m.njoints):
        if m.joints[j].nv != 1:
            continue
        col = pin.getJointJacobian(m, d, j, pin.ReferenceFrame.WORLD)[:, m.joints[j].idx_v]
        v, w = col[:3], col[3:]
        nw = float(np.linalg.norm(w))
        if nw > 1e-12:  # twist (v, w) at the world origin: point p = w x v / |w|^2
            lines[j] = (np.cross(w, v) / nw**2, w / nw)
    return lines


def _meeting_point(lines: list[tuple[FloatArray, FloatArray]]) -> FloatArray:
    """The point nearest to every line (least squares) [m], world frame."""
    A = np.zeros((3, 3))
    b = np.zeros(3)
    for p, u in lines:
        P = np.eye(3) - np.outer(u, u)
        A += P
        b += P @ p
    return np.asarray(np.linalg.lstsq(A, b, rcond=None)[0])


def _concurrent(lines: list[tuple[FloatArray, FloatArray]], tol: float = 1e-9) -> bool:
    """True if the lines meet at one point (to ``tol`` [m]) and are not parallel."""
    x = _meeting_point(lines)
    if any(np.linalg.norm(np.cross(lines[0][1], u)) < 1e-6 for _, u in lines[1:]):
        return False
    return all(np.linalg.norm((np.eye(3) - np.outer(u, u)) @ (x - p)) < tol for p, u in lines)


def _kind(joint: Any) -> str:
    short = joint.shortname()
    if short.startswith("JointModelP") and joint.nv == 1:
        return "prismatic"
    if short == "JointModelFreeFlyer":
        return "floating"
    if short == "JointModelPlanar":
        return "planar"
    if short.startswith("JointModelSpherical"):
        return "spherical"
    if short == "JointModelUniversal":
        return "universal"
    if short == "JointModelTranslation":
        return "translation"
    if joint.nv == 1:
        return "revolute"
    return f"other ({short}, {joint.nv} DOF)"


def _constraints(kind: str, nv: int) -> int:
    return CONSTRAINTS.get(kind, 6 - nv)


def _body_frame(m: pin.Model, j: int) -> int:
    """The first BODY frame carried by joint j (the link the joint moves)."""
    for k, f in enumerate(m.frames):
        if f.type == pin.FrameType.BODY and f.parentJoint == j:
            return k
    return 0  # pragma: no cover


def count_joints(cm: ChainModel, q: ArrayLike | None = None) -> dict[str, Any]:
    """Parts and joints by type, recognised in the Pinocchio model (module docstring).

    Returns:
        ``{"parts": n, "joints": {type: count}, "joint_list": [(type, names)],
        "part_list": [link names], "centres": [(joint id, centre (3,) [m])]}``:
        ``centres`` holds each recognised joint's centre (world frame, at q)
        and the body (joint id) it is a point of, closures' points included.
    """
    m, d = cm.model, cm.data
    qv = np.array(cm.q_home if q is None else q, dtype=float)
    lines = _axis_lines(cm, qv)  # leaves the kinematics of qv in data
    children: dict[int, list[int]] = {}
    for j in range(1, m.njoints):
        children.setdefault(int(m.parents[j]), []).append(j)
    joint_list: list[tuple[str, list[str]]] = []
    centres: list[tuple[int, FloatArray]] = []
    constraints = 0
    used: set[int] = set()
    internal: set[int] = set()  # massless links inside a universal or spherical joint
    for j in range(1, m.njoints):
        if j in used:
            continue
        kind = _kind(m.joints[j])
        chain = [j]
        if kind == "revolute":
            while (
                len(chain) < 3
                and m.inertias[chain[-1]].mass < MASSLESS_KG
                and len(children.get(chain[-1], [])) == 1
            ):
                nxt = children[chain[-1]][0]
                if nxt not in lines or not _concurrent([lines[k] for k in [*chain, nxt]]):
                    break
                chain.append(nxt)
            kind = {1: "revolute", 2: "universal", 3: "spherical"}[len(chain)]
        joint_list.append((kind, [m.names[k] for k in chain]))
        nv = sum(m.joints[k].nv for k in chain)
        constraints += _constraints(kind, nv)
        if len(chain) > 1:
            centre = _meeting_point([lines[k] for k in chain])
        else:
            centre = np.array(d.oMi[j].translation)
        centres.append((chain[-1], centre))
        used.update(chain)
        internal.update(chain[:-1])
    # every body a joint moves is a part, but the massless links inside a U or S joint
    parts = [m.frames[_body_frame(m, j)].name for j in range(1, m.njoints) if j not in internal]
    # the root link's own mass: what the universe carries beyond its fixed children
    fixed_on_root = [
        f for f in m.frames if f.type == pin.FrameType.FIXED_JOINT and f.parentJoint == 0
    ]
    root_kg = m.inertias[0].mass - sum(f.inertia.mass for f in fixed_on_root)
    for k, f in enumerate(m.frames):
        if k == 0:
            continue
        parent = m.frames[f.parentFrame]
        if (
            root_kg < MASSLESS_KG
            and f.parentJoint == 0
            and parent.parentFrame == 0
            and parent.type == pin.FrameType.BODY
        ):
            continue  # welded to a massless root link (ROS's base_link): no joint of parts
        if f.type == pin.FrameType.FIXED_JOINT and f.inertia.mass >= MASSLESS_KG:
            joint_list.append(("fixed", [f.name]))
            constraints += CONSTRAINTS["fixed"]
            child = [g.name for g in m.frames if g.parentFrame == k]
            parts.append(child[0] if child else f.name)
    pin.updateFramePlacements(m, d)
    for (a, b), kind, closure in zip(cm.spec.pairs, cm.spec.types, cm.closures, strict=True):
        joint_list.append((CLOSURE_JOINT[kind], [f"{a}={b}"]))
        constraints += closure.rows
        if kind == "3d":
            for fid in (closure.fa, closure.fb):
                centres.append((int(m.frames[fid].parentJoint), np.array(d.oMf[fid].translation)))
    counts = dict.fromkeys(("spherical", "universal", "prismatic", "revolute", "fixed"), 0)
    for kind, _ in joint_list:
        counts[kind] = counts.get(kind, 0) + 1
    return {
        "parts": len(parts),
        "joints": counts,
        "constraints": constraints,
        "joint_list": joint_list,
        "part_list": parts,
        "centres": centres,
    }


def singular_values(M: FloatArray) -> FloatArray:
    """Singular values of M, largest first."""
    if M.size == 0:
        return np.zeros(0)
    return np.asarray(np.linalg.svd(M, compute_uv=False))


def numerical_rank(M: FloatArray, rtol: float = DEFAULT_RTOL) -> tuple[int, FloatArray]:
    """(rank, singular values): singular values above ``rtol`` times the largest count."""
    sv = singular_values(M)
    if sv.size == 0 or sv[0] == 0.0:
        return 0, sv
    return int(np.sum(sv > rtol * sv[0])), sv


def _selector(nv: int, idx: ArrayLike) -> FloatArray:
    ii = np.asarray(idx, dtype=np.intp)
    S = np.zeros((len(ii), nv))
    S[np.arange(len(ii)), ii] = 1.0
    return S


def connection_point_jacobian(
    cm: ChainModel, q: FloatArray, centres: list[tuple[int, FloatArray]] | None = None
) -> FloatArray:
    """Velocity of every joint centre and '3d' closure point per joint velocity, (3k, nv).

    Each centre moves with its body (``centres`` from :func:`count_joints`,
    computed at q when not given): v_c = v_j + omega_j x (c - p_j), world frame.
    """
    m, d = cm.model, cm.data
    if centres is None:
        centres = count_joints(cm, q)["centres"]
    pin.computeJointJacobians(m, d, q)
    lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    blocks = []
    for j, c in centres:
        J = pin.getJointJacobian(m, d, j, lwa)
        r = c - d.oMi[j].translation
        blocks.append(J[:3] - np.cross(r, J[3:].T).T)  # v + omega x r = v - r x omega
    return np.concatenate(blocks) if blocks else np.zeros((0, cm.nv))


def mobility_report(
    cm: ChainModel, q: ArrayLike | None = None, rtol: float = DEFAULT_RTOL
) -> dict[str, Any]:
    """The mobility of ``cm`` at q (default: home), as a JSON-ready dict.

    Keys: ``parts``, ``joints`` (by type, closures included), ``closures`` (by
    kind), ``actuated``, ``gruebler_dof`` (6 n - sum c), ``constraint_rows``,
    ``constraint_rank``, ``redundant_constraints``, ``jacobian_dof`` (nv -
    rank G), ``dof_with_actuators_locked``, ``idle_dof``, ``uncontrolled_dof``
    (locked minus idle), ``singularity_margin``, ``near_singular``,
    ``closure_residual``, ``warnings``, ``singular_values``, ``joint_list``,
    ``part_list``.
    """
    qv = np.array(cm.q_home if q is None else cm.check_configuration(q), dtype=float)
    counted = count_joints(cm, qv)
    gruebler = 6 * counted["parts"] - counted["constraints"]
    c, G = cm.residual_and_jacobian(qv)
    nv, na = cm.nv, len(cm.idx_actuated)
    rank, sv = numerical_rank(G, rtol)
    locked = np.vstack([G, _selector(nv, cm.idx_actuated)])
    rank_locked, sv_locked = numerical_rank(locked, rtol)
    P = connection_point_jacobian(cm, qv, counted["centres"])
    rank_idle, _ = numerical_rank(np.vstack([locked, P]), rtol)
    dof_locked = nv - rank_locked
    idle = nv - rank_idle  # locked motions that move no joint centre or closure point
    expected = nv - idle  # rank of [G; S] where the chain is controlled
    scale = float(sv_locked[0]) if sv_locked.size and sv_locked[0] > 0 else 1.0
    margin = float(sv_locked[expected - 1] / scale) if 0 < expected <= len(sv_locked) else 0.0
    residual = float(np.max(np.abs(c), initial=0.0))
    warnings = []
    if residual > 1e-9:
        warnings.append(f"q does not satisfy the closures: max residual {residual:.3g} (m or rad)")
    if rank < G.shape[0]:
        warnings.append(
            f"closure Jacobian rank {rank} < {G.shape[0]} rows: "
            f"{G.shape[0] - rank} redundant constraints"
        )
    if dof_locked - idle > 0:
        warnings.append(
            f"{dof_locked - idle} DOF left with the actuators locked: a singularity or an "
            "under-actuated chain"
        )
    elif margin < NEAR_SINGULAR:
        warnings.append(
            f"near a parallel (type II) singularity: with the actuators locked the smallest "
            f"relative singular value is {margin:.3g}"
        )
    if idle:
        warnings.append(f"{idle} idle DOF (moving no joint centre, e.g. a rod spinning)")
    closures = {k: cm.spec.types.count(k) for k in sorted(set(cm.spec.types))}
    return {
        "model": cm.model.name,
        "nq": cm.nq,
        "nv": nv,
        "parts": counted["parts"],
        "joints": counted["joints"],
        "closures": closures,
        "actuated": na,
        "gruebler_dof": int(gruebler),
        "constraint_rows": int(G.shape[0]),
        "constraint_rank": rank,
        "redundant_constraints": int(G.shape[0] - rank),
        "jacobian_dof": int(nv - rank),
        "dof_with_actuators_locked": int(dof_locked),
        "idle_dof": int(idle),
        "uncontrolled_dof": int(dof_locked - idle),
        "singularity_margin": margin,
        "near_singular": bool(margin < NEAR_SINGULAR),
        "rank_rtol": rtol,
        "closure_residual": residual,
        "singular_values": [float(x) for x in sv],
        "warnings": warnings,
        "joint_list": [[kind, names] for kind, names in counted["joint_list"]],
        "part_list": counted["part_list"],
    }


def format_mobility_table(d: dict[str, Any]) -> str:
    """The report of :func:`mobility_report` as a short text table."""
    joints = ", ".join(f"{n} {k}" for k, n in d["joints"].items() if n)
    closures = ", ".join(f"{n} x {k}" for k, n in d["closures"].items()) or "none"
    rows = [
        ("model", d["model"]),
        ("coordinates nq / nv", f"{d['nq']} / {d['nv']}"),
        ("moving parts", d["parts"]),
        ("joints (closures included)", joints),
        ("closures", closures),
        ("actuated joints", d["actuated"]),
        ("Gruebler-Kutzbach DOF", d["gruebler_dof"]),
        ("closure rows / rank", f"{d['constraint_rows']} / {d['constraint_rank']}"),
        ("redundant constraints", d["redundant_constraints"]),
        ("DOF by Jacobian rank", d["jacobian_dof"]),
        ("DOF with actuators locked", d["dof_with_actuators_locked"]),
        ("  of which idle", d["idle_dof"]),
        ("singularity margin", f"{d['singularity_margin']:.3g}"),
        ("closure residual", f"{d['closure_residual']:.3g}"),
    ]
    width = max(len(k) for k, _ in rows)
    lines = [f"{k:<{width}}  {v}" for k, v in rows]
    lines += [f"WARNING: {w}" for w in d["warnings"]]
    return "\n".join(lines) + "\n"
