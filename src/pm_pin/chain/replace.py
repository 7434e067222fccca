"""Joint replacements of the closure YAML: rebuild a Pinocchio model joint by joint.

Descriptions exported from CAD (onshape-to-robot and the like) can only say
"revolute", so the closure YAML's ``joint_name`` / ``joint_type`` lists say
what a joint really is. :func:`replace_joints` rebuilds the model in the
original joint order (so it stays depth-first), each joint at its original
placement with its original inertia, limits, friction and damping, except:

- ``SPHERICAL``: a ``JointModelSpherical`` at the joint's placement (the
  joint's axis is dropped; the ball's centre is the joint's origin);
- ``UJOINT_AB`` (A, B among X, Y, Z): two revolutes, ``<name>_A`` about the
  local axis A at the joint's placement and ``<name>_B`` about the local axis
  B of the first, at the same origin; the second carries the body. The
  joint's own frame becomes the two joint frames ``<name>_A`` and
  ``<name>_B``; every other frame on the joint moves to ``<name>_B``;
- ``FIXED``: the joint is locked at 0: its child body (inertia, frames and
  geometry) joins its parent's, where the joint put it at 0, and its own frame
  becomes a ``FIXED_JOINT`` frame (what ``pin.buildReducedModel`` gives, without
  its name lookups, which fail where a joint and a link share a name, as URDF
  allows).

Frames keep their names, placements and types, so closures find them in the
new model; geometry objects follow their frames. A replaced joint is
looked up by name, after the other replacements, so the order of the YAML
lists does not matter. This is the semantics of Gepetto's
``example-parallel-robots`` loader for the same keys, written from its
description.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from pm_pin.chain.home import did_you_mean
from pm_pin.errors import DescriptionError

_AXIS_JOINT = {"X": pin.JointModelRX, "Y": pin.JointModelRY, "Z": pin.JointModelRZ}


@dataclass(frozen=True)
class Replacement:
    """What :func:`replace_joints` did.

    Attributes:
        spherical: Joints that became spherical joints.
        universal: Per joint that became a U joint, the names of its two revolutes.
        fixed: Joints that were locked at 0.
    """

    spherical: tuple[str, ...] = ()
    universal: tuple[tuple[str, str, str], ...] = ()
    fixed: tuple[str, ...] = ()

    def summary(self) -> str:
        """One line: how many joints of each kind were replaced."""
        parts = []
        if self.spherical:
            parts.append(f"{len(self.spherical)} -> spherical")
        if self.universal:
            parts.append(f"{len(self.universal)} -> universal")
        if self.fixed:
            parts.append(f"{len(self.fixed)} fixed")
        return ", ".join(parts) if parts else "none"


def _limits(model: pin.Model, j: int) -> dict[str, np.ndarray]:
    jm = model.joints[j]
    q = slice(jm.idx_q, jm.idx_q + jm.nq)
    v = slice(jm.idx_v, jm.idx_v + jm.nv)
    return {
        "min_effort": np.array(model.lowerEffortLimit[v]),
        "max_effort": np.array(model.upperEffortLimit[v]),
        "min_velocity": np.array(model.lowerVelocityLimit[v]),
        "max_velocity": np.array(model.upperVelocityLimit[v]),
        "min_config": np.array(model.lowerPositionLimit[q]),
        "max_config": np.array(model.upperPositionLimit[q]),
        "margin": np.array(model.positionLimitMargin[q]),
        "min_friction": np.array(model.lowerDryFrictionLimit[v]),
        "max_friction": np.array(model.upperDryFrictionLimit[v]),
        "damping": np.array(model.damping[v]),
        "armature": np.array(model.armature[v]),
    }


def _add(
    new: pin.Model,
    parent: int,
    joint: pin.JointModel,
    placement: pin.SE3,
    name: str,
    lim: dict[str, np.ndarray],
) -> int:
    """Add ``joint`` with the limits ``lim`` of a one-DOF (repeated) or same-size joint."""
    nq, nv = joint.nq, joint.nv

    def fit(x: np.ndarray, n: int, big: float) -> np.ndarray:
        return x if len(x) == n else np.full(n, x[0] if len(x) else big)

    inf = np.finfo(float).max
    if nq == len(lim["min_config"]):
        lo, hi, margin = lim["min_config"], lim["max_config"], lim["margin"]
    else:  # a new kind of joint: its own default bounds
        lo, hi, margin = np.full(nq, -inf), np.full(nq, inf), np.zeros(nq)
    jid = new.addJoint(
        parent,
        joint,
        placement,
        name,
        fit(lim["min_effort"], nv, -inf),
        fit(lim["max_effort"], nv, inf),
        fit(lim["min_velocity"], nv, -inf),
        fit(lim["max_velocity"], nv, inf),
        lo,
        hi,
        margin,
        fit(lim["min_friction"], nv, 0.0),
        fit(lim["max_friction"], nv, 0.0),
        fit(lim["damping"], nv, 0.0),
    )
    arm = np.array(new.armature)
    arm[new.joints[jid].idx_v : new.joints[jid].idx_v + nv] = fit(lim["armature"], nv, 0.0)
    new.armature = arm
    return int(jid)


def replace_joints(
    model: pin.Model,
    names: Sequence[str],
    kinds: Sequence[str],
    geometry: Sequence[pin.GeometryModel] = (),
    where: str = "closure YAML",
) -> tuple[pin.Model, list[pin.GeometryModel], Replacement]:
    """Rebuild ``model`` with the joints ``names`` replaced by ``kinds`` (module docstring).

    Args:
        model: A model built from a URDF (not modified).
        names: Joint names (``joint_name``).
        kinds: ``SPHERICAL``, ``FIXED`` or ``UJOINT_AB`` per name (``joint_type``).
        geometry: Geometry models of ``model``; they are rebuilt for the new model
            (objects re-attached by frame name).
        where: For error messages.

    Returns:
        (new model, its geometry models, what was replaced).

    Raises:
        DescriptionError: a name that is not a joint of the model, or a joint
            that cannot be replaced (only one-DOF joints can).
    """
    todo: dict[str, str] = {}
    for name, kind in zip(names, kinds, strict=True):
        if not model.existJointName(name):
            raise DescriptionError(
                f"{where}: joint_name {name!r}",
                f"no such moving joint{did_you_mean(name, model.names)}",
            )
        jm = model.joints[model.getJointId(name)]
        if jm.nv != 1:
            raise DescriptionError(
                f"{where}: joint_name {name!r}",
                f"is a {jm.shortname()} with {jm.nv} DOF; only one-DOF joints can be replaced",
            )
        todo[name] = kind.upper()
    new = pin.Model()
    new.name = model.name
    new.gravity = model.gravity
    # old joint id -> new joint id carrying its body, and the old joint's frame in that
    # joint's frame (identity but below a FIXED joint: the locked joint's placement at 0)
    idmap = {0: 0}
    offset = {0: pin.SE3.Identity()}
    new.appendBodyToJoint(0, model.inertias[0], pin.SE3.Identity())  # the root link's mass
    neutral = model.createData()
    pin.forwardKinematics(model, neutral, pin.neutral(model))
    firsts: dict[int, int] = {}  # old joint id of a U joint -> id of its first revolute
    spherical, universal = [], []
    for j in range(1, model.njoints):
        name = model.names[j]
        kind = todo.get(name, "")
        old_parent = int(model.parents[j])
        parent = idmap[old_parent]
        placement = offset[old_parent] * model.jointPlacements[j]
        lim = _limits(model, j)
        if kind == "FIXED":  # its body joins the parent's, where the joint puts it at 0
            idmap[j], offset[j] = parent, offset[old_parent] * neutral.liMi[j]
            new.appendBodyToJoint(parent, model.inertias[j], offset[j])
            continue
        if kind == "SPHERICAL":
            jid = _add(new, parent, pin.JointModelSpherical(), placement, name, lim)
            spherical.append(name)
        elif kind.startswith("UJOINT_"):
            a, b = kind[-2], kind[-1]
            ja = _add(new, parent, _AXIS_JOINT[a](), placement, f"{name}_{a}", lim)
            jid = _add(new, ja, _AXIS_JOINT[b](), pin.SE3.Identity(), f"{name}_{b}", lim)
            firsts[j] = ja
            universal.append((name, f"{name}_{a}", f"{name}_{b}"))
        else:
            jid = _add(new, parent, model.joints[j], placement, name, lim)
        new.appendBodyToJoint(jid, model.inertias[j], pin.SE3.Identity())
        idmap[j], offset[j] = jid, pin.SE3.Identity()
    frame_map = {0: 0}
    for k in range(1, model.nframes):
        f = model.frames[k]
        pj = int(f.parentJoint)
        pf = frame_map.get(int(f.parentFrame), 0)
        if f.type == pin.FrameType.JOINT and pj in firsts:
            ja, jb = firsts[pj], idmap[pj]
            fa = new.addFrame(
                pin.Frame(new.names[ja], ja, pf, pin.SE3.Identity(), pin.FrameType.JOINT),
                False,
            )
            frame_map[k] = new.addFrame(
                pin.Frame(new.names[jb], jb, fa, pin.SE3.Identity(), pin.FrameType.JOINT),
                False,
            )
            continue
        kind_f, inertia = f.type, f.inertia
        if kind_f == pin.FrameType.JOINT and todo.get(model.names[pj]) == "FIXED":
            # a locked joint's frame, as Pinocchio's URDF parser writes a fixed joint's:
            # it carries its child body's inertia
            kind_f, inertia = pin.FrameType.FIXED_JOINT, model.inertias[pj]
        frame_map[k] = new.addFrame(
            pin.Frame(f.name, idmap[pj], pf, offset[pj] * f.placement, kind_f, inertia), False
        )
    geoms = []
    for g in geometry:  # re-attached through the frame map: names may be shared
        ng = pin.GeometryModel()
        for obj in g.geometryObjects:
            o = obj.copy()
            o.parentFrame = frame_map[int(obj.parentFrame)]
            o.parentJoint = new.frames[o.parentFrame].parentJoint
            o.placement = offset[int(obj.parentJoint)] * obj.placement
            ng.addGeometryObject(o)
        geoms.append(ng)
    fixed = [n for n, k in todo.items() if k == "FIXED"]  # the YAML's order
    return new, geoms, Replacement(tuple(spherical), tuple(universal), tuple(fixed))
