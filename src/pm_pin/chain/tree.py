"""Checks of a URDF that Pinocchio and yourdfpy do not make.

Pinocchio builds a corrupted model from a URDF that is not a tree (a link with
two parents) without raising, and an interleaved joint order silently gives
wrong results; yourdfpy raises an unhelpful error. urdfdom turns a NaN mass
into 1e-9 kg and accepts a negative one, an inertia that no body has, a NaN
origin and limits with lower > upper. :func:`check_urdf_tree` reads the XML
itself (structure and values) and :func:`check_depth_first` checks the built
model. Every refusal is a :class:`~pm_pin.errors.DescriptionError` naming the
file and the element.

**Values.** Every number the loader uses (origins, axes, limits, masses,
inertias) must parse and be finite. A mass must be > 0, except a zero mass
with a zero inertia tensor: a massless link, as exporters write it (the same
as no ``<inertial>``). The inertia tensor (about the centre of mass) must be
a body's: symmetric positive semi-definite with its principal moments
obeying the triangle inequality (a point mass, tensor 0, is accepted). A
revolute or prismatic joint's limits need lower <= upper. A ``<mimic>``
coupling is recorded in :attr:`UrdfTree.mimic` (the loader decides what to
do with it).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from pm_pin.errors import DescriptionError

#: URDF joint types the loader accepts (every one Pinocchio's URDF parser knows).
SUPPORTED_JOINTS = frozenset({"revolute", "continuous", "prismatic", "fixed", "floating", "planar"})
#: Relative tolerance of the inertia checks (eigenvalues, triangle inequality) [-].
INERTIA_RTOL = 1e-9


@dataclass(frozen=True)
class UrdfTree:
    """The link/joint structure of a URDF, checked to be one tree.

    Attributes:
        root: Name of the root link.
        links: Link names in file order.
        joints: Per joint (file order): (name, type, parent link, child link).
        parent_of: Child link -> (joint name, parent link).
        mimic: Joint -> (joint it mimics, multiplier [-], offset [m] or [rad]),
            for the joints with a ``<mimic>`` element.
    """

    root: str
    links: tuple[str, ...]
    joints: tuple[tuple[str, str, str, str], ...]
    parent_of: dict[str, tuple[str, str]]
    mimic: dict[str, tuple[str, float, float]] = field(default_factory=dict)


def _floats(el: ET.Element | None, attr: str, n: int, at: str, default: str | None) -> list[float]:
    """The ``n`` finite numbers of attribute ``attr`` of ``el`` (``default`` when absent)."""
    text = None if el is None else el.get(attr)
    if text is None:
        if default is None:
            tag = "element" if el is None else f"<{el.tag}>"
            raise DescriptionError(at, f"{tag} has no {attr!r} attribute")
        text = default
    try:
        values = [float(x) for x in text.split()]
    except ValueError:
        raise DescriptionError(at, f"{attr}={text!r} is not {n} number(s)") from None
    if len(values) != n:
        raise DescriptionError(at, f"{attr}={text!r} must hold {n} number(s), got {len(values)}")
    if not all(math.isfinite(v) for v in values):
        raise DescriptionError(at, f"{attr}={text!r} must be finite (no NaN or infinity)")
    return values


def _check_origin(el: ET.Element, at: str) -> None:
    origin = el.find("origin")
    if origin is not None:
        _floats(origin, "xyz", 3, f"{at} <origin>", "0 0 0")
        _floats(origin, "rpy", 3, f"{at} <origin>", "0 0 0")


def _check_inertial(link: ET.Element, at: str) -> None:
    """Mass and inertia of one link (module docstring)."""
    inertial = link.find("inertial")
    if inertial is None:
        return
    _check_origin(inertial, at)
    (mass,) = _floats(inertial.find("mass"), "value", 1, f"{at} <mass>", None)
    I_el = inertial.find("inertia")
    keys = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
    ii = {k: _floats(I_el, k, 1, f"{at} <inertia>", "0")[0] for k in keys}
    I = np.array(
        [
            [ii["ixx"], ii["ixy"], ii["ixz"]],
            [ii["ixy"], ii["iyy"], ii["iyz"]],
            [ii["ixz"], ii["iyz"], ii["izz"]],
        ]
    )
    zero_inertia = not np.any(I)
    if mass < 0.0 or (mass == 0.0 and not zero_inertia):
        raise DescriptionError(
            f"{at} <mass>",
            f"mass {mass:g} kg must be > 0 (a massless link has mass 0 and a zero inertia, "
            "or no <inertial>)",
        )
    if zero_inertia:
        return
    moments = np.linalg.eigvalsh(I)  # principal moments [kg m^2], ascending
    scale = float(np.max(np.abs(moments)))
    if moments[0] < -INERTIA_RTOL * scale:
        raise DescriptionError(
            f"{at} <inertia>",
            f"not positive semi-definite: principal moments {moments.tolist()} kg m^2 "
            "(no body has a negative moment of inertia)",
        )
    if moments[0] + moments[1] < moments[2] - INERTIA_RTOL * scale:
        raise DescriptionError(
            f"{at} <inertia>",
            f"principal moments {moments.tolist()} kg m^2 break the triangle inequality "
            f"(I1 + I2 = {moments[0] + moments[1]:.6g} < I3 = {moments[2]:.6g}): no body "
            "has this inertia",
        )


def _check_joint_values(el: ET.Element, kind: str, at: str) -> tuple[str, float, float] | None:
    """Origin, axis and limits of one joint; its ``<mimic>`` as (joint, multiplier, offset)."""
    _check_origin(el, at)
    if kind in ("revolute", "continuous", "prismatic"):
        axis = _floats(el.find("axis"), "xyz", 3, f"{at} <axis>", "1 0 0")
        if not any(axis):
            raise DescriptionError(f"{at} <axis>", "the axis is the zero vector")
    limit = el.find("limit")
    if limit is not None:
        values = {
            k: _floats(limit, k, 1, f"{at} <limit>", "0")[0]
            for k in ("lower", "upper", "effort", "velocity")
        }
        if kind in ("revolute", "prismatic") and values["lower"] > values["upper"]:
            unit = "m" if kind == "prismatic" else "rad"
            raise DescriptionError(
                f"{at} <limit>",
                f"lower {values['lower']:g} {unit} > upper {values['upper']:g} {unit}: swap them",
            )
    mimic = el.find("mimic")
    if mimic is None:
        return None
    primary = mimic.get("joint")
    if not primary:
        raise DescriptionError(f"{at} <mimic>", "has no joint attribute")
    (mult,) = _floats(mimic, "multiplier", 1, f"{at} <mimic>", "1")
    (offset,) = _floats(mimic, "offset", 1, f"{at} <mimic>", "0")
    return primary, mult, offset


def check_urdf_tree(urdf: str, where: str = "URDF") -> UrdfTree:
    """Parse ``urdf`` text and check it is a single tree.

    Checks: well-formed XML with a ``<robot>`` root; unique link and joint
    names; every joint names an existing parent and child link; no link has
    two parents; exactly one root link; every link is reachable from it (no
    cycle); joint types are ones Pinocchio and URDF both know; the values of
    origins, axes, limits, masses and inertias (module docstring); a
    ``<mimic>`` names an existing joint.

    Raises:
        DescriptionError: naming ``where`` and the offending element.
    """
    try:
        root = ET.fromstring(urdf)
    except ET.ParseError as exc:
        raise DescriptionError(where, f"not well-formed XML: {exc}") from None
    if root.tag != "robot":
        raise DescriptionError(where, f"root element is <{root.tag}>, expected <robot>")
    links: list[str] = []
    for el in root.findall("link"):
        name = el.get("name")
        if not name:
            raise DescriptionError(where, "a <link> has no name")
        if name in links:
            raise DescriptionError(f"{where}: link {name!r}", "link name used twice")
        _check_inertial(el, f"{where}: link {name!r}")
        links.append(name)
    link_set = set(links)
    joints: list[tuple[str, str, str, str]] = []
    parent_of: dict[str, tuple[str, str]] = {}
    mimic: dict[str, tuple[str, float, float]] = {}
    seen: set[str] = set()
    for el in root.findall("joint"):
        name = el.get("name") or ""
        kind = el.get("type") or ""
        at = f"{where}: joint {name!r}"
        if not name:
            raise DescriptionError(where, "a <joint> has no name")
        if name in seen:
            raise DescriptionError(at, "joint name used twice")
        seen.add(name)
        if kind not in SUPPORTED_JOINTS:
            raise DescriptionError(
                at, f"type {kind!r} not supported (use one of {sorted(SUPPORTED_JOINTS)})"
            )
        coupling = _check_joint_values(el, kind, at)
        if coupling is not None:
            mimic[name] = coupling
        p_el, c_el = el.find("parent"), el.find("child")
        parent = None if p_el is None else p_el.get("link")
        child = None if c_el is None else c_el.get("link")
        for role, link in (("parent", parent), ("child", child)):
            if not link:
                raise DescriptionError(at, f"has no <{role} link=...>")
            if link not in link_set:
                raise DescriptionError(at, f"{role} link {link!r} does not exist")
        assert parent is not None and child is not None
        if child in parent_of:
            other, other_parent = parent_of[child]
            raise DescriptionError(
                f"{where}: link {child!r}",
                f"has two parents: {other_parent!r} (joint {other!r}) and {parent!r} "
                f"(joint {name!r}); a URDF must be a tree: cut the loop and put the "
                "closure in the YAML",
            )
        parent_of[child] = (name, parent)
        joints.append((name, kind, parent, child))
    roots = [link for link in links if link not in parent_of]
    if len(roots) != 1:
        raise DescriptionError(
            where,
            f"expected one root link, found {len(roots)}: {roots}"
            + (" (the links form a cycle)" if not roots else ""),
        )
    children: dict[str, list[str]] = {}
    for _, _, parent, child in joints:
        children.setdefault(parent, []).append(child)
    reached, stack = {roots[0]}, [roots[0]]
    while stack:
        for c in children.get(stack.pop(), []):
            if c not in reached:
                reached.add(c)
                stack.append(c)
    lost = [link for link in links if link not in reached]
    if lost:
        raise DescriptionError(where, f"links not reachable from root {roots[0]!r}: {lost}")
    for name, (primary, _, _) in mimic.items():
        if primary not in seen:
            raise DescriptionError(
                f"{where}: joint {name!r} <mimic>",
                f"mimics joint {primary!r}, which does not exist",
            )
    return UrdfTree(roots[0], tuple(links), tuple(joints), parent_of, mimic)


def check_depth_first(model: pin.Model, where: str = "model") -> None:
    """Check the joints of ``model`` are numbered depth-first.

    Each joint's parent must be the previous joint or one of its ancestors
    (then every subtree is a contiguous range), and ``model.check`` must pass.
    Pinocchio's algorithms assume this order; an interleaved order silently
    gives wrong results (e.g. ``crba``).

    Raises:
        DescriptionError: naming the first joint out of order.
    """
    parents = list(model.parents)
    for j in range(1, model.njoints):
        p = parents[j]
        a = j - 1
        while a != p and a != 0:
            a = parents[a]
        if p >= j or a != p:
            raise DescriptionError(
                f"{where}: joint {model.names[j]!r}",
                f"joint order is not depth-first: its parent {model.names[p]!r} (#{p}) "
                f"is not the previous joint {model.names[j - 1]!r} or one of its ancestors",
            )
    if not model.check(model.createData()):
        raise DescriptionError(where, "pinocchio Model.check failed (inconsistent model)")


#: Frame kinds in the order :func:`frame_id` prefers them when several share a name.
_FRAME_PREFERENCE = (
    pin.FrameType.BODY,
    pin.FrameType.FIXED_JOINT,
    pin.FrameType.OP_FRAME,
    pin.FrameType.SENSOR,
    pin.FrameType.JOINT,
)


def frame_id(model: pin.Model, name: str) -> int:
    """Id of the frame called ``name`` in ``model``, -1 if there is none.

    URDF lets a joint and a link share a name; Pinocchio then has a ``JOINT`` (or
    ``FIXED_JOINT``) frame and a ``BODY`` frame of that name, and its
    ``getFrameId(name)`` refuses. Both sit at the same place on the same joint (a
    URDF link's frame is its parent joint's frame), so the link's frame is taken:
    the first match in the order BODY, FIXED_JOINT, OP_FRAME, SENSOR, JOINT.
    """
    if not model.existFrame(name):
        return -1
    try:  # one frame of that name: Pinocchio's own lookup (the hot path)
        return int(model.getFrameId(name))
    except ValueError:
        pass
    found: dict[object, int] = {}
    for k, frame in enumerate(model.frames):
        if frame.name == name:
            found.setdefault(frame.type, k)
    for kind in _FRAME_PREFERENCE:
        if kind in found:
            return found[kind]
    return next(iter(found.values()), -1)
