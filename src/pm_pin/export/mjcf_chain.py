"""MJCF (MuJoCo XML) of any closed chain, built from its Pinocchio model, and MuJoCo's efforts.

:func:`chain_mjcf` writes one MuJoCo model of a :class:`~pm_pin.chain.ChainModel`
(the tree after the closure YAML's joint replacements), so that MuJoCo and
Pinocchio read the same bodies:

- **Bodies** are the Pinocchio joints: one ``<body>`` per joint, placed by the
  joint placement (position and quaternion in its parent's frame at the
  neutral configuration), with the joint's ``<inertial>``: Pinocchio's body
  inertia (the URDF links it moves, fixed links lumped in) as mass, centre of
  mass and full inertia about it [kg, m, kg m^2] (``inertiafromgeom="false"``:
  the drawn geoms carry no mass). Nothing is rounded but the 15 significant
  digits of the numbers.
- **Joints**: revolute (any axis, also continuous) ``hinge``, prismatic
  ``slide``, spherical ``ball``; all unlimited and without damping, armature
  or friction (Pinocchio's inverse dynamics has none), at their neutral
  value: qpos0 is the neutral configuration.
- **Massless bodies.** MuJoCo refuses a moving body whose own mass or
  principal inertia is below 1e-15. A body with no mass at all (the cross of
  a universal joint written as two revolutes, a gimbal link) that has exactly
  one child and carries none of the exported sites is *merged into its child*:
  its joint moves into the child's body, anchor and axis expressed in that
  body's frame at neutral. MuJoCo applies a body's joints one after the
  other, each in the frame the previous ones left, so
  P_a R_a(q_a) P_b R_b(q_b) = (P_a P_b) (P_b^-1 R_a P_b) R_b: the merge is
  exact. Ball joints are not merged: MuJoCo takes a ball's velocity in the
  final frame of its body, so a ball must be the last joint of a body.
  A body that cannot be merged (a massless leaf, a massless body carrying a
  closure frame, a point mass) gets the smallest mass and inertia MuJoCo
  accepts (:data:`FLOOR_MASS`, :data:`FLOOR_INERTIA`), and the export says so
  in ``notes``: then the model is no longer exact.
- **Closures** become equality constraints between two ``<site>`` s at the
  closure's frames: ``'3d'`` a ``connect``, ``'6d'`` a ``weld``; solver
  reference and impedance as the paper's model (:data:`SOLREF`, :data:`SOLIMP`).
- **Actuators**: a ``motor`` per actuated joint (``name_mot`` order), gear 1 and
  no control range: its control is the joint effort [N] or [N m].
- Options: Pinocchio's gravity, contacts off, ``jacobian="dense"`` (``efc_J``
  is a plain (nefc, nv) matrix), Newton solver.

**Efforts from MuJoCo** (:func:`mujoco_efforts`). For a state (q, v, a) on the
constraint manifold ``mj_inverse`` runs with the equalities active. Its
``qfrc_inverse`` is M a + c - qfrc_passive - qfrc_constraint, where
qfrc_constraint is what MuJoCo's *soft* constraint model makes of the given
acceleration (it depends on solref/solimp and, as MuJoCo's constraint
acceleration is J a without the velocity product term, is not the rigid
closure force). So the sum ``qfrc_inverse + qfrc_constraint`` is taken: MuJoCo's
own M a + c (no passive forces in this model), whatever the soft model did.
The rigid equations of motion S^T f + J_eq^T lambda = M a + c, with S the
actuated dofs and J_eq MuJoCo's equality Jacobian (``efc_J`` rows of type
equality), are then solved for the efforts f and the closure forces lambda in
least squares (lambda is not unique where closure rows are redundant; f is,
for independent actuators). The residual of that solve, relative to |M a + c|,
is returned with f: it is zero up to rounding when the motion obeys MuJoCo's
dynamics in the directions no actuator or closure acts on (idle motions).
"""

from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pm_pin._io import atomic_write_text
from pm_pin.chain.closures import PointClosure
from pm_pin.export.mjcf import SOLIMP, SOLREF, TIMESTEP, quat_from_matrix

if TYPE_CHECKING:  # pragma: no cover
    from pm_pin.chain.model import ChainModel

FloatArray = NDArray[np.float64]

#: Below this mass [kg] a body has no mass at all (MuJoCo's mjMINVAL is 1e-15).
MASSLESS = 1e-15
#: Mass [kg] and principal inertia [kg m^2] given to a body MuJoCo would refuse
#: and that cannot be merged into its child (reported in ``notes``).
FLOOR_MASS = 1e-12
FLOOR_INERTIA = 1e-14

_HINGE = ("JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned")
_CONTINUOUS = (
    "JointModelRUBX",
    "JointModelRUBY",
    "JointModelRUBZ",
    "JointModelRevoluteUnboundedUnaligned",
)
_SLIDE = ("JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned")


@dataclass(frozen=True)
class MjJoint:
    """One MuJoCo joint of the export: which Pinocchio joint it is and how its values map.

    Attributes:
        pin_joint: Index of the Pinocchio joint.
        name: Joint name (the Pinocchio joint's).
        kind: ``"hinge"``, ``"slide"`` or ``"ball"``.
        continuous: A continuous revolute (Pinocchio's q is (cos, sin)).
    """

    pin_joint: int
    name: str
    kind: str
    continuous: bool = False


@dataclass(frozen=True)
class ChainMjcf:
    """An MJCF export of a chain and the map from Pinocchio's coordinates to MuJoCo's.

    Attributes:
        xml: The MJCF text.
        joints: The MuJoCo joints, in Pinocchio's joint order.
        actuated: The actuated joints' names (``name_mot`` order); the motor of
            each is ``<name>_motor``.
        equalities: Name of each closure's equality, in closure order.
        notes: What is not exact (bodies given a floor mass), empty when all is.
    """

    xml: str
    joints: tuple[MjJoint, ...]
    actuated: tuple[str, ...]
    equalities: tuple[str, ...]
    notes: tuple[str, ...] = ()

    def state(
        self, mj_model: Any, cm: ChainModel, q: ArrayLike, v: ArrayLike, a: ArrayLike
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """MuJoCo's qpos, qvel, qacc for Pinocchio's q (nq,), v and a (nv,) of ``cm``."""
        import mujoco

        qv, vv, av = (np.asarray(x, dtype=float) for x in (q, v, a))
        qpos, qvel, qacc = np.zeros(mj_model.nq), np.zeros(mj_model.nv), np.zeros(mj_model.nv)
        for jt in self.joints:
            pj = cm.model.joints[jt.pin_joint]
            iq, iv = int(pj.idx_q), int(pj.idx_v)
            jid = mujoco.mj_name2id(mj_model, mujoco.mjtObj.mjOBJ_JOINT, jt.name)
            aq, av_ = int(mj_model.jnt_qposadr[jid]), int(mj_model.jnt_dofadr[jid])
            if jt.kind == "ball":
                x, y, z, w = qv[iq : iq + 4]  # Pinocchio (x, y, z, w), MuJoCo (w, x, y, z)
                qpos[aq : aq + 4] = np.array([w, x, y, z]) / math.sqrt(
                    w * w + x * x + y * y + z * z
                )
                qvel[av_ : av_ + 3] = vv[iv : iv + 3]  # both: angular velocity, child frame
                qacc[av_ : av_ + 3] = av[iv : iv + 3]
                continue
            qpos[aq] = math.atan2(qv[iq + 1], qv[iq]) if jt.continuous else qv[iq]
            qvel[av_], qacc[av_] = vv[iv], av[iv]
        return qpos, qvel, qacc


def _n(x: float) -> str:
    """A number with 17 significant digits: reads back to the same double."""
    s = repr(float(x))
    return "0" if s in ("0.0", "-0.0") else s


def _nv(v: ArrayLike) -> str:
    return " ".join(_n(x) for x in np.ravel(v))


def _kind(short: str) -> tuple[str, bool]:
    if short in _HINGE:
        return "hinge", False
    if short in _CONTINUOUS:
        return "hinge", True
    if short in _SLIDE:
        return "slide", False
    if short.startswith("JointModelSpherical"):
        return "ball", False
    raise ValueError(
        f"joint kind {short} has no MuJoCo counterpart in this export "
        "(revolute, continuous, prismatic and spherical joints are mapped)"
    )


def _axis(joint: Any, short: str) -> FloatArray:
    if short.endswith(("RX", "PX", "RUBX")):
        return np.array([1.0, 0.0, 0.0])
    if short.endswith(("RY", "PY", "RUBY")):
        return np.array([0.0, 1.0, 0.0])
    if short.endswith(("RZ", "PZ", "RUBZ")):
        return np.array([0.0, 0.0, 1.0])
    return np.array(joint.extract().axis, dtype=float)


def _name_for(model: Any, j: int) -> str:
    """The URDF link a joint moves (its first BODY frame), or the joint's name."""
    import pinocchio as pin

    for f in model.frames:
        if f.type == pin.FrameType.BODY and f.parentJoint == j and f.placement.isIdentity():
            return str(f.name)
    return f"{model.names[j]}_body"


def chain_mjcf(
    cm: ChainModel,
    extra_sites: tuple[str, ...] = (),
    name: str | None = None,
    timestep: float = TIMESTEP,
) -> ChainMjcf:
    """The MJCF model of chain ``cm`` (module docstring).

    Args:
        cm: The chain (its Pinocchio model after joint replacements, with the
            inertias it holds now: a payload added to them is exported).
        extra_sites: Frames to write as sites besides the closure frames
            (a tool frame, for instance).
        name: Model name (default: the Pinocchio model's).
        timestep: Simulation time step [s].

    Raises:
        ValueError: a joint kind MuJoCo has no counterpart for here (planar,
            free-flyer, translation, universal as one joint).
    """
    import pinocchio as pin

    model = cm.model
    nj = model.njoints
    children: dict[int, list[int]] = {j: [] for j in range(nj)}
    for j in range(1, nj):
        children[int(model.parents[j])].append(j)
    site_frames: list[int] = []
    for fa, fb in cm.closure_frames:
        site_frames += [fa, fb]
    for fname in extra_sites:
        site_frames.append(cm._frame_id(fname))
    site_frames = list(dict.fromkeys(site_frames))
    frames_on = {j: [f for f in site_frames if model.frames[f].parentJoint == j] for j in range(nj)}

    def massless(j: int) -> bool:
        return float(model.inertias[j].mass) < MASSLESS

    merged = {
        j
        for j in range(1, nj)
        if massless(j) and len(children[j]) == 1 and not frames_on[j] and model.joints[j].nv == 1
    }
    notes: list[str] = []
    used_names: set[str] = set()

    def unique(base: str) -> str:
        out, k = base, 1
        while out in used_names:
            k += 1
            out = f"{base}_{k}"
        used_names.add(out)
        return out

    root = ET.Element("mujoco", model=name or model.name or "chain")
    ET.SubElement(root, "compiler", angle="radian", inertiafromgeom="false", autolimits="true")
    g = np.asarray(model.gravity.linear, dtype=float)
    opt = ET.SubElement(
        root,
        "option",
        timestep=_n(timestep),
        gravity=_nv(g),
        integrator="implicitfast",
        solver="Newton",
        iterations="100",
        ls_iterations="50",
        tolerance="1e-12",
        jacobian="dense",
    )
    ET.SubElement(opt, "flag", contact="disable")
    scale = _scale(model)
    default = ET.SubElement(root, "default")
    ET.SubElement(default, "geom", contype="0", conaffinity="0", rgba="0.55 0.6 0.7 1")
    ET.SubElement(default, "site", size=_n(0.15 * scale), rgba="0.9 0.4 0.1 1")
    world = ET.SubElement(root, "worldbody")
    mj_joints: list[MjJoint] = []
    site_names: dict[int, str] = {}

    def add_sites(body: ET.Element, j: int) -> None:
        for f in frames_on[j]:
            fr = model.frames[f]
            sname = unique(str(fr.name))
            site_names[f] = sname
            ET.SubElement(
                body,
                "site",
                name=sname,
                pos=_nv(fr.placement.translation),
                quat=_nv(quat_from_matrix(np.asarray(fr.placement.rotation))),
            )

    def emit(parent: ET.Element, j: int, placement: Any, pending: list[tuple[int, Any]]) -> None:
        """Body of joint j under ``parent``; ``pending``: merged joints (index, placement
        of j's frame in theirs) that move into this body first."""
        if j in merged:
            child = children[j][0]
            below = model.jointPlacements[child]
            emit(
                parent,
                child,
                placement * below,
                [(k, P * below) for k, P in pending] + [(j, below)],
            )
            return
        body = ET.SubElement(
            parent,
            "body",
            name=unique(_name_for(model, j)),
            pos=_nv(placement.translation),
            quat=_nv(quat_from_matrix(np.asarray(placement.rotation))),
        )
        for k, P in [*pending, (j, pin.SE3.Identity())]:
            add_joint(body, k, P)
        add_inertial(body, j)
        add_geoms(body, j)
        add_sites(body, j)
        for c in children[j]:
            emit(body, c, model.jointPlacements[c], [])

    def add_joint(body: ET.Element, k: int, P: Any) -> None:
        jm = model.joints[k]
        short = jm.shortname()
        kind, continuous = _kind(short)
        Pinv = P.inverse()  # the joint's frame seen from the body's
        attrs = {"name": str(model.names[k]), "type": kind, "pos": _nv(Pinv.translation)}
        if kind != "ball":
            attrs["axis"] = _nv(np.asarray(Pinv.rotation) @ _axis(jm, short))
        ET.SubElement(body, "joint", **attrs)
        mj_joints.append(MjJoint(k, str(model.names[k]), kind, continuous))

    def add_inertial(body: ET.Element, j: int) -> None:
        Y = model.inertias[j]
        m = float(Y.mass)
        c = np.asarray(Y.lever, dtype=float)
        Ic = np.asarray(Y.inertia, dtype=float)
        eig = np.linalg.eigvalsh(Ic)
        if m < MASSLESS or float(eig[0]) < MASSLESS:
            notes.append(
                f"body of joint {model.names[j]!r} (mass {m:.3g} kg, smallest principal "
                f"inertia {float(eig[0]):.3g} kg m^2) given at least {FLOOR_MASS:g} kg and "
                f"{FLOOR_INERTIA:g} kg m^2: MuJoCo refuses lighter moving bodies"
            )
            m = max(m, FLOOR_MASS)
            Ic = Ic + FLOOR_INERTIA * np.eye(3)
        ET.SubElement(
            body,
            "inertial",
            pos=_nv(c),
            mass=_n(m),
            fullinertia=_nv([Ic[0, 0], Ic[1, 1], Ic[2, 2], Ic[0, 1], Ic[0, 2], Ic[1, 2]]),
        )

    def add_geoms(body: ET.Element, j: int) -> None:
        r = 0.05 * scale
        ET.SubElement(body, "geom", type="sphere", size=_n(1.6 * r))
        ends = [np.asarray(model.jointPlacements[c].translation) for c in children[j]]
        ends += [np.asarray(model.frames[f].placement.translation) for f in frames_on[j]]
        for e in ends:
            if float(np.linalg.norm(e)) > 1e-9:
                ET.SubElement(body, "geom", type="capsule", size=_n(r), fromto=_nv([0, 0, 0, *e]))

    add_sites(world, 0)
    for c in children[0]:
        emit(world, c, model.jointPlacements[c], [])

    eq = ET.SubElement(root, "equality")
    eq_names = []
    for k, (closure, (fa, fb)) in enumerate(zip(cm.closures, cm.closure_frames, strict=True)):
        tag = "connect" if type(closure) is PointClosure else "weld"
        ename = f"closure{k + 1}"
        eq_names.append(ename)
        ET.SubElement(
            eq,
            tag,
            name=ename,
            site1=site_names[fa],
            site2=site_names[fb],
            solref=_nv(SOLREF),
            solimp=_nv(SOLIMP),
        )
    act = ET.SubElement(root, "actuator")
    for jname in cm.actuated_names:
        ET.SubElement(act, "motor", name=f"{jname}_motor", joint=jname, gear="1")
    ET.indent(root)
    xml = ET.tostring(root, encoding="unicode") + "\n"
    return ChainMjcf(xml, tuple(mj_joints), tuple(cm.actuated_names), tuple(eq_names), tuple(notes))


def _scale(model: Any) -> float:
    """A length for the drawn geoms [m]: a tenth of the largest joint offset."""
    offsets = [
        float(np.linalg.norm(model.jointPlacements[j].translation)) for j in range(1, model.njoints)
    ]
    return max(0.1 * max(offsets, default=0.1), 1e-3)


def write_chain_mjcf(
    path: str | os.PathLike[str], cm: ChainModel, extra_sites: tuple[str, ...] = ()
) -> ChainMjcf:
    """Write :func:`chain_mjcf` of ``cm`` to ``path`` atomically; returns the export."""
    out = chain_mjcf(cm, extra_sites)
    atomic_write_text(Path(path), out.xml)
    return out


def mujoco_model(export: ChainMjcf) -> tuple[Any, Any]:
    """MuJoCo's model and data of an export (imports ``mujoco``)."""
    from pm_pin.export.mujoco_engine import import_mujoco

    mujoco = import_mujoco()
    m = mujoco.MjModel.from_xml_string(export.xml)
    return m, mujoco.MjData(m)


def mujoco_efforts(
    export: ChainMjcf,
    mj_model: Any,
    mj_data: Any,
    cm: ChainModel,
    q: ArrayLike,
    v: ArrayLike,
    a: ArrayLike,
) -> tuple[FloatArray, float, float]:
    """Actuator efforts [N] or [N m] MuJoCo's dynamics needs for the motion (q, v, a).

    Pinocchio's state of ``cm`` is mapped to MuJoCo's, ``mj_inverse`` runs with
    the equalities active, and S^T f + J_eq^T lambda = M a + c is solved
    (module docstring).

    Returns:
        (f in ``name_mot`` order, relative residual of the solve, largest
        equality violation MuJoCo sees at q [m or rad]).
    """
    import mujoco

    m, d = mj_model, mj_data
    qpos, qvel, qacc = export.state(m, cm, q, v, a)
    d.qpos[:], d.qvel[:], d.qacc[:] = qpos, qvel, qacc
    mujoco.mj_inverse(m, d)
    tau = np.array(d.qfrc_inverse) + np.array(d.qfrc_constraint)
    rows = np.flatnonzero(np.asarray(d.efc_type[: d.nefc]) == mujoco.mjtConstraint.mjCNSTR_EQUALITY)
    J = np.array(d.efc_J[: d.nefc * m.nv]).reshape(d.nefc, m.nv)[rows]
    violation = float(np.max(np.abs(np.asarray(d.efc_pos)[rows]), initial=0.0))
    S = np.zeros((len(export.actuated), m.nv))
    for k, jname in enumerate(export.actuated):
        jid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, jname)
        S[k, int(m.jnt_dofadr[jid])] = 1.0
    A = np.concatenate([S.T, J.T], axis=1)
    x = np.linalg.lstsq(A, tau, rcond=None)[0]
    scale = max(float(np.linalg.norm(tau)), 1e-300)
    residual = float(np.linalg.norm(A @ x - tau)) / scale
    return x[: len(export.actuated)], residual, violation
