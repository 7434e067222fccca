"""The arrays the compiled core reads, exported from a Pinocchio model and its closures.

One build of the C core serves every chain: the tree (parents, joint kinds, axes, joint
placements, q/v indices), the closures ('3d' points and '6d' frames: the two joints, the
two frame placements) and the actuated joints are data, taken from ``pin.Model`` and
from a :class:`~pm_pin.chain.model.ChainModel`'s closure list. Joint kinds the core does
not know raise :class:`UnsupportedModel` (the Python path serves those chains).

Placements are 12 doubles: the rotation row-major, then the translation [m].
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int32]

# enum pmc_joint_kind of pmc.h
REVOLUTE, REVOLUTE_UNB, PRISMATIC, SPHERICAL, SPHERICAL_ZYX = 1, 2, 3, 4, 5
FREEFLYER, TRANSLATION, UNIVERSAL = 6, 7, 8
_AXES = {"X": (1.0, 0.0, 0.0), "Y": (0.0, 1.0, 0.0), "Z": (0.0, 0.0, 1.0)}
_FIXED_KIND = {
    "JointModelSpherical": SPHERICAL,
    "JointModelSphericalZYX": SPHERICAL_ZYX,
    "JointModelFreeFlyer": FREEFLYER,
    "JointModelTranslation": TRANSLATION,
}


class UnsupportedModel(ValueError):
    """A model the compiled core cannot run (a joint kind it does not know).

    The message names the joint and its kind; such a chain runs on the Python path.
    """


def se3_row(M: pin.SE3) -> FloatArray:
    """An SE3 as the core's 12 doubles: rotation row-major, then translation [m]."""
    return np.concatenate([np.asarray(M.rotation).ravel(), np.asarray(M.translation)])


def joint_kind(joint: Any, name: str = "?") -> tuple[int, FloatArray]:
    """The core's kind of a Pinocchio joint model, and its axes (6,: axis, second axis).

    Raises:
        UnsupportedModel: a joint kind the core does not implement.
    """
    short = joint.shortname()
    axes = np.zeros(6)
    for prefix, kind in (
        ("JointModelRUB", REVOLUTE_UNB),
        ("JointModelR", REVOLUTE),
        ("JointModelP", PRISMATIC),
    ):
        if short.startswith(prefix) and short[len(prefix) :] in _AXES:
            axes[:3] = _AXES[short[len(prefix) :]]
            return kind, axes
    unaligned = {
        "JointModelRevoluteUnaligned": REVOLUTE,
        "JointModelRevoluteUnboundedUnaligned": REVOLUTE_UNB,
        "JointModelPrismaticUnaligned": PRISMATIC,
    }
    if short in unaligned:  # the axis is the motion subspace (not every binding exposes it)
        jd = joint.createData()
        q = np.array([1.0, 0.0]) if joint.nq == 2 else np.zeros(1)
        joint.calc(jd, q)
        S = np.asarray(jd.S, dtype=float).reshape(6)
        axes[:3] = S[:3] if short == "JointModelPrismaticUnaligned" else S[3:]
        return unaligned[short], axes
    if short == "JointModelUniversal":
        ext = joint.extract()
        axes[:3], axes[3:] = np.asarray(ext.axis1, float), np.asarray(ext.axis2, float)
        return UNIVERSAL, axes
    if short in _FIXED_KIND:
        return _FIXED_KIND[short], axes
    raise UnsupportedModel(
        f"joint {name!r} is a {short}, which the compiled core does not implement (it runs "
        "revolute, continuous, prismatic, spherical, spherical ZYX, universal, translation "
        "and free-flyer joints): this chain runs on the Python path"
    )


@dataclass
class CoreArrays:
    """Everything the C model struct points to (int32 and float64, C-contiguous).

    Attributes (shapes; units):
        parent, kind, idx_q, idx_v: (njoints,) the tree;
        placement: (njoints, 12) joint placements in the parent [m];
        axis: (njoints, 6) joint axes (unit), the second for universal joints;
        closure_kind: (k,) 3 or 6 rows; closure_joint: (k, 2); closure_frame: (k, 24);
        solver_rows: the closure rows the Newton steps use (the independent rows);
        actuated_joint: joint ids of the actuated joints; passive_v: passive velocity indices;
        nq, nv, nrows: sizes.
    """

    parent: IntArray
    kind: IntArray
    idx_q: IntArray
    idx_v: IntArray
    placement: FloatArray
    axis: FloatArray
    closure_kind: IntArray
    closure_joint: IntArray
    closure_frame: FloatArray
    solver_rows: IntArray
    actuated_joint: IntArray
    passive_v: IntArray
    nq: int
    nv: int
    nrows: int

    @classmethod
    def from_model(
        cls,
        model: pin.Model,
        closures: Sequence[tuple[int, int, pin.SE3, int, pin.SE3]] = (),
        solver_rows: Sequence[int] | None = None,
        actuated_joints: Sequence[int] = (),
    ) -> CoreArrays:
        """From a ``pin.Model`` and closures given as (rows, joint_a, placement_a, joint_b,
        placement_b), rows 3 ('3d') or 6 ('6d'). ``solver_rows`` default: every row."""
        nj = int(model.njoints)
        parent = np.full(nj, -1, dtype=np.int32)
        kind = np.zeros(nj, dtype=np.int32)
        idx_q = np.zeros(nj, dtype=np.int32)
        idx_v = np.zeros(nj, dtype=np.int32)
        placement = np.zeros((nj, 12))
        axis = np.zeros((nj, 6))
        placement[0] = se3_row(pin.SE3.Identity())
        for j in range(1, nj):
            jm = model.joints[j]
            parent[j] = model.parents[j]
            kind[j], axis[j] = joint_kind(jm, model.names[j])
            idx_q[j], idx_v[j] = jm.idx_q, jm.idx_v
            placement[j] = se3_row(model.jointPlacements[j])
        ck = np.array([c[0] for c in closures], dtype=np.int32)
        cj = np.array([(c[1], c[3]) for c in closures], dtype=np.int32).reshape(-1, 2)
        cf = np.array([np.concatenate([se3_row(c[2]), se3_row(c[4])]) for c in closures]).reshape(
            -1, 24
        )
        nrows = int(ck.sum())
        rows = np.arange(nrows) if solver_rows is None else np.sort(np.asarray(solver_rows))
        act = np.asarray(actuated_joints, dtype=np.int32)
        act_v = {int(model.joints[int(j)].idx_v) for j in act}
        passive = np.array([k for k in range(model.nv) if k not in act_v], dtype=np.int32)
        return cls(
            parent,
            kind,
            idx_q,
            idx_v,
            placement,
            axis,
            ck,
            cj,
            cf,
            rows.astype(np.int32),
            act,
            passive,
            int(model.nq),
            int(model.nv),
            nrows,
        )

    @classmethod
    def from_chain(cls, cm: Any) -> CoreArrays:
        """From a :class:`~pm_pin.chain.model.ChainModel`: its tree, closures, independent
        rows (the rows its solvers step on) and actuated joints."""
        model = cm.model
        closures = [
            (c.rows, c.joint_a, c.placement_a, c.joint_b, c.placement_b) for c in cm.closures
        ]
        act = [int(model.getJointId(n)) for n in cm.actuated_names]
        return cls.from_model(model, closures, np.asarray(cm.independent_rows), act)
