"""Robot description of the mechanism: a plain URDF tree plus a loop-closure YAML.

URDF describes trees only, so the four closed chains are written as one
spanning tree, cut at the three slider spherical joints; the cuts go into a
sidecar YAML that follows the convention of Gepetto's
``example-parallel-robots`` (``closed_loop`` frame pairs, their ``type``,
``name_mot`` for the actuated joints, ``joint_name``/``joint_type`` for joints a
loader may replace), plus our own keys under ``pm_pin``.

**The tree** (lengths in [m], world frame O-xyz of :mod:`pm_pin.psus.geometry`)::

    base_link (massless root) ─ ground (fixed)
    ground ─ strut (fixed, on the base platform at z = h1, up to O1 at z = H)
    │        └ platform_rx ─ platform_gimbal_x ─ platform_ry ─ platform_gimbal_y
    │                         ─ platform_rz ─ platform          (spherical joint at O1)
    │                           └ u{i}_1 ─ ujoint{i}_cross ─ u{i}_2 ─ rod{i}
    │                                                         └ rod{i}_ball (fixed)
    └ rail{i} (fixed, frame at B_i, z along u_i)
             └ slider{i} (prismatic along z, the actuated joint) ─ slider{i}_socket (fixed)

- The platform's spherical joint is three concurrent revolute joints about X,
  then the moved Y, then the moved Z, joined by two massless links, so the
  platform frame is R = Rx(alpha) Ry(beta) Rz(gamma) (the paper's eq. 1) with
  (alpha, beta, gamma) the three joint values [rad].
- The slider joint ``slider{i}_joint`` counts from the home travel: its value
  is s_i - s_home,i [m] with s_i = |B_iC_i| the travel (limits the rail's
  ends, -s_home,i .. |B_iD_i| - s_home,i); the slider frame is at
  C_i = B_i + s_i u_i. So every joint is zero at the assembled home pose, and
  a viewer that opens the file at zero shows the mechanism closed.
  :func:`travel_at_zero` gives s_home (also in the YAML). The joints' velocity
  and effort limits are the drive's (:func:`urdf_string`).
- The root link is a massless ``base_link`` (what ROS tools expect); the
  ground hangs from it by a fixed joint. No link shares a joint's name.
- An as-built parameter set (:mod:`pm_pin.psus.params`) is written as built:
  rails from its B_i along its u_i, anchors at its a_i, the spherical joint at
  its O1 (the strut stays the design's), rods of their own lengths L_i.
- Leg i's rod hangs from the platform by a universal joint at A_i: the first
  axis (fixed in the platform) lies in the platform plane, perpendicular to the
  rod at home, ``x_i = unit(e_z x l_i)`` with l_i = C_i - A_i at home; the
  second (fixed in the rod) is perpendicular to both, ``y_i = l_i/|l_i| x x_i``.
  The rod frame has z along the rod, so the U joint is as far as it can be from
  its singularity (rod along the first axis) at home.
- Each loop is cut at C_i: the frames ``rod{i}_ball`` (at the rod end, z = L in
  the rod frame) and ``slider{i}_socket`` (at the slider origin) must coincide:
  a 3D point constraint (``'3d'``), i.e. the spherical joint.

**Home.** Every joint angle is 0 and the sliders sit at the closed-form home
travel (106.4625 mm for the paper's geometry): this configuration is the
assembled mechanism at R = I. The YAML records it under ``pm_pin: home``.

**Body models** (nominal parts of a plausible aluminium/steel build; fixed
parts do not enter the dynamics, their inertias are for completeness):

- platform: aluminium disc of radius R + 15 mm and ``platform_thickness``,
  mass ``platform_mass``, mid-plane through O1 and the A_i; plus the payload, a
  uniform 50 mm cube of ``payload_mass`` centred at ``payload_com``; one
  combined inertial (mass, centre of mass, inertia about it).
- rod: solid cylinder of ``rod_diameter`` and length L, mass ``rod_mass`` (rod
  ends included), centre of mass at mid-length.
- slider: box carriage 40 x 40 mm across the rail, 50 mm along it, mass
  ``slider_mass``, centred on C_i.
- rail: 20 x 20 mm solid aluminium bar (2700 kg/m^3) from B_i to D_i.
- strut: solid steel cylinder (7850 kg/m^3) of radius 15 mm and height h2.
- ground: steel plate (10 mm) under the ground triangle; the base platform
  (aluminium disc of radius r + 10 mm, top at z = h1) and a pedestal are
  drawn on the ground link but carry no inertia of their own.
- joint links (gimbal links of the central ball joint, U-joint crosses,
  ball and socket frames): massless, written with 1e-9 kg and 1e-12 kg m^2 so
  that every tool accepts them; their primitives show the joint hardware.

Output is deterministic: numbers are written with 12 decimals, trailing zeros
stripped, so regenerating gives byte-identical files.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from pm_pin._io import OutputSet
from pm_pin.psus.geometry import Geometry
from pm_pin.psus.params import MechanismParams

FloatArray = NDArray[np.float64]

#: File names written by :func:`write_description`.
URDF_NAME = "pm_pin.urdf"
YAML_NAME = "pm_pin.yaml"
#: Version of the description layout (bump when names or frames change).
FORMAT_VERSION = 2

ROBOT_NAME = "pm_pin_3psu_s"
PLATFORM_JOINTS = ("platform_rx", "platform_ry", "platform_rz")
PLATFORM_LINK = "platform"
GROUND_LINK = "ground"
#: The massless root link ROS tools expect; the ground hangs from it by a fixed joint.
ROOT_LINK = "base_link"

#: Mass [kg] and principal inertia [kg m^2] written for massless joint links.
MASSLESS_KG = 1e-9
MASSLESS_INERTIA = 1e-12

_RHO_ALU = 2700.0  # [kg/m^3]
_RHO_STEEL = 7850.0  # [kg/m^3]
_PLATFORM_MARGIN = 0.015  # disc radius beyond R [m]
_PAYLOAD_CUBE = 0.05  # payload cube side [m]
_SLIDER_BOX = (0.04, 0.04, 0.05)  # carriage [m]: across, across, along the rail
_RAIL_SECTION = 0.02  # rail bar side [m]
#: Radius of the central strut drawn and weighed in the description [m]; the
#: workspace's rod-strut clearance uses the same strut.
STRUT_RADIUS = 0.015
_STRUT_RADIUS = STRUT_RADIUS
_PLATE_THICKNESS = 0.01  # ground plate and base platform [m]
_BALL_RADIUS = 0.02  # central ball joint [m]


def slider_joint(i: int) -> str:
    """Name of the actuated prismatic joint of leg ``i`` (0..2) (its link is ``slider{i}``)."""
    return f"slider{i + 1}_joint"


def ujoint_joints(i: int) -> tuple[str, str]:
    """Names of the two revolute joints of leg ``i``'s universal joint (0..2)."""
    return (f"u{i + 1}_1", f"u{i + 1}_2")


def closure_frames(i: int) -> tuple[str, str]:
    """The two frames of leg ``i``'s loop closure (0..2): (rod end, slider socket)."""
    return (f"rod{i + 1}_ball", f"slider{i + 1}_socket")


# --------------------------------------------------------------------------- numbers
def _f(x: float) -> str:
    """Fixed-point text of ``x`` with the fewest digits that read back as ``x`` exactly, so
    the description holds the geometry :class:`MechanismParams` computes to the last bit."""
    s = np.format_float_positional(float(x), unique=True, trim="-")
    return "0" if s in ("0", "-0") else s


def _v(v: FloatArray | tuple[float, ...]) -> str:
    return " ".join(_f(x) for x in v)


def _unit(v: FloatArray) -> FloatArray:
    return v / np.linalg.norm(v)


def rpy_from_matrix(M: FloatArray) -> tuple[float, float, float]:
    """URDF roll-pitch-yaw [rad] of a rotation: M = Rz(yaw) Ry(pitch) Rx(roll)."""
    pitch = math.atan2(-M[2, 0], math.hypot(M[0, 0], M[1, 0]))
    if math.hypot(M[0, 0], M[1, 0]) < 1e-12:  # gimbal lock: put everything in roll
        return (math.atan2(-M[1, 2], M[1, 1]), pitch, 0.0)
    return (math.atan2(M[2, 1], M[2, 2]), pitch, math.atan2(M[1, 0], M[0, 0]))


# ----------------------------------------------------------------------- the layout
@dataclass(frozen=True)
class Layout:
    """Where every frame of the description sits at home, world frame [m].

    Attributes:
        geometry: The anchor points and rails.
        s_home: Slider travels at the home pose (R = I) [m], (3,).
        rail_frames: Orientation of rail i's frame (z along u_i), (3, 3, 3).
        ujoint_frames: Orientation of rod i's frame at home (x: first U axis,
            y: second U axis, z: along the rod from A_i to C_i), (3, 3, 3).
    """

    geometry: Geometry
    s_home: FloatArray
    rail_frames: FloatArray
    ujoint_frames: FloatArray

    @classmethod
    def from_params(cls, params: MechanismParams) -> Layout:
        """Compute the home layout; the home travels by eq. (4)-(6) at R = I."""
        g = params.geometry
        s_home = np.empty(3)
        rails = np.empty((3, 3, 3))
        ujoints = np.empty((3, 3, 3))
        ez = np.array([0.0, 0.0, 1.0])
        for i in range(3):
            u = g.rail_unit[i]
            A = g.a[i] + g.center
            t = float(u @ (A - g.B[i]))
            dist2 = float((A - g.B[i]) @ (A - g.B[i])) - t * t
            s_home[i] = t + params.ik_branch[i] * math.sqrt(float(g.rod_lengths[i]) ** 2 - dist2)
            x = _unit(np.cross(ez, u))
            rails[i] = np.stack([x, np.cross(u, x), u], axis=1)
            C = g.B[i] + s_home[i] * u
            z = _unit(C - A)
            xu = _unit(np.cross(ez, z))
            ujoints[i] = np.stack([xu, np.cross(z, xu), z], axis=1)
        return cls(g, s_home, rails, ujoints)


# ------------------------------------------------------------------ inertia helpers
def _box_inertia(m: float, x: float, y: float, z: float) -> FloatArray:
    return np.diag([m * (y * y + z * z), m * (x * x + z * z), m * (x * x + y * y)]) / 12.0


def _cylinder_inertia(m: float, radius: float, length: float) -> FloatArray:
    """Solid cylinder along z about its centre [kg m^2]."""
    t = m * (3.0 * radius**2 + length**2) / 12.0
    return np.diag([t, t, 0.5 * m * radius**2])


def _shift(m: float, c: FloatArray) -> FloatArray:
    """Parallel-axis term m (|c|^2 I - c c^T)."""
    return m * (float(c @ c) * np.eye(3) - np.outer(c, c))


def platform_inertia(params: MechanismParams) -> tuple[float, FloatArray, FloatArray]:
    """Mass [kg], centre of mass [m] (platform frame) and inertia about it [kg m^2].

    Disc of radius R + 15 mm and ``platform_thickness`` centred at O1 plus a
    uniform 50 mm payload cube centred at ``payload_com``.
    """
    rp = params.R + _PLATFORM_MARGIN
    mp, ml = params.platform_mass, params.payload_mass
    pc = np.asarray(params.payload_com, dtype=float)
    m = mp + ml
    c = pc * ml / m if m > 0.0 else np.zeros(3)
    I_disc = _cylinder_inertia(mp, rp, params.platform_thickness)
    I_load = _box_inertia(ml, _PAYLOAD_CUBE, _PAYLOAD_CUBE, _PAYLOAD_CUBE)
    inertia = I_disc + _shift(mp, -c) + I_load + _shift(ml, pc - c)
    return m, c, inertia


# ------------------------------------------------------------------- XML builders
def _origin(xyz: FloatArray | tuple[float, ...], rpy: tuple[float, ...] = (0.0, 0.0, 0.0)) -> str:
    return f'<origin xyz="{_v(xyz)}" rpy="{_v(rpy)}"/>'


def _inertial(m: float, com: FloatArray | tuple[float, ...], inertia: FloatArray) -> list[str]:
    I = inertia
    return [
        "    <inertial>",
        f"      {_origin(com)}",
        f'      <mass value="{_f(m)}"/>',
        f'      <inertia ixx="{_f(I[0, 0])}" ixy="{_f(I[0, 1])}" ixz="{_f(I[0, 2])}" '
        f'iyy="{_f(I[1, 1])}" iyz="{_f(I[1, 2])}" izz="{_f(I[2, 2])}"/>',
        "    </inertial>",
    ]


def _massless() -> list[str]:
    return _inertial(MASSLESS_KG, (0.0, 0.0, 0.0), np.eye(3) * MASSLESS_INERTIA)


def _shape(kind: str, size: tuple[float, ...]) -> str:
    if kind == "box":
        return f'<box size="{_v(size)}"/>'
    if kind == "cylinder":
        return f'<cylinder radius="{_f(size[0])}" length="{_f(size[1])}"/>'
    return f'<sphere radius="{_f(size[0])}"/>'


def _geometry(
    name: str,
    shapes: list[tuple[str, tuple[float, ...], FloatArray | tuple[float, ...], tuple[float, ...]]],
    material: str,
) -> list[str]:
    """Visual and collision elements, one per (kind, size, xyz, rpy)."""
    out: list[str] = []
    for tag in ("visual", "collision"):
        for n, (kind, size, xyz, rpy) in enumerate(shapes):
            out.append(f'    <{tag} name="{name}_{tag}{n}">')
            out.append(f"      {_origin(xyz, rpy)}")
            out.append(f"      <geometry>{_shape(kind, size)}</geometry>")
            if tag == "visual":
                out.append(f'      <material name="{material}"/>')
            out.append(f"    </{tag}>")
    return out


def _link(name: str, body: list[str]) -> list[str]:
    return [f'  <link name="{name}">', *body, "  </link>"]


def _joint(
    name: str,
    kind: str,
    parent: str,
    child: str,
    xyz: FloatArray | tuple[float, ...],
    rpy: tuple[float, ...] = (0.0, 0.0, 0.0),
    axis: tuple[float, float, float] | None = None,
    limit: tuple[float, float, float, float] | None = None,
) -> list[str]:
    out = [
        f'  <joint name="{name}" type="{kind}">',
        f'    <parent link="{parent}"/>',
        f'    <child link="{child}"/>',
        f"    {_origin(xyz, rpy)}",
    ]
    if axis is not None:
        out.append(f'    <axis xyz="{_v(axis)}"/>')
    if limit is not None:
        lo, hi, effort, velocity = limit
        out.append(
            f'    <limit lower="{_f(lo)}" upper="{_f(hi)}" '
            f'effort="{_f(effort)}" velocity="{_f(velocity)}"/>'
        )
    out.append("  </joint>")
    return out


_MATERIALS = {
    "steel": (0.55, 0.57, 0.6, 1.0),
    "aluminium": (0.78, 0.8, 0.83, 1.0),
    "platform": (0.2, 0.45, 0.75, 1.0),
    "payload": (0.85, 0.55, 0.15, 1.0),
    "rod": (0.75, 0.2, 0.2, 1.0),
    "slider": (0.2, 0.6, 0.3, 1.0),
    "joint": (0.15, 0.15, 0.15, 1.0),
}

#: The slider limits of the default drive (:class:`pm_pin.drive.Drive`), as the
#: LinuxCNC export writes them: joint speed [m/s] (``joint_limits().max_velocity``)
#: and the force at standstill [N] (``standstill_force()``). A test keeps them equal;
#: ``pm-pin export urdf`` writes those of the drive its flags choose.
SLIDER_VELOCITY_M_S = 0.08
SLIDER_EFFORT_N = 214.0664440099242
_REVOLUTE_EFFORT = 0.0  # passive joints
_REVOLUTE_VELOCITY = 10.0  # [rad/s]


def urdf_string(
    params: MechanismParams,
    slider_velocity_m_s: float = SLIDER_VELOCITY_M_S,
    slider_effort_n: float = SLIDER_EFFORT_N,
) -> str:
    """The plain URDF (no xacro) of the mechanism's spanning tree, as text.

    ``slider_velocity_m_s`` [m/s] and ``slider_effort_n`` [N] are the slider
    joints' ``<limit velocity effort>``: pass the drive's (default: the default
    drive's, :data:`SLIDER_VELOCITY_M_S`, :data:`SLIDER_EFFORT_N`).

    See the module docstring for the tree, the frames and the body models. The
    all-zero configuration is the assembled mechanism at R = I (a slider joint
    counts from the home travel, :func:`travel_at_zero`).
    """
    for name, value in (
        ("slider_velocity_m_s", slider_velocity_m_s),
        ("slider_effort_n", slider_effort_n),
    ):
        if not (math.isfinite(value) and value > 0.0):
            raise ValueError(f"{name} must be a finite value > 0, got {value!r}")
    lay = Layout.from_params(params)
    g = lay.geometry
    rod_r = 0.5 * params.rod_diameter
    out = [
        '<?xml version="1.0"?>',
        "<!-- Generated by pm_pin.psus.description from MechanismParams; do not edit by hand.",
        "     3-PSU/S rotational parallel mechanism as a spanning tree; loop closures",
        f"     (spherical joints at the sliders) are in the sidecar {YAML_NAME}. SI units. -->",
        f'<robot name="{ROBOT_NAME}">',
    ]
    for name, rgba in _MATERIALS.items():
        out.append(f'  <material name="{name}"><color rgba="{_v(rgba)}"/></material>')

    # ground: steel plate under the ground triangle, base platform and pedestal (visual only)
    plate_r = params.d / math.sqrt(3.0) + 0.02
    plate_m = _RHO_STEEL * math.pi * plate_r**2 * _PLATE_THICKNESS
    base_r = params.r + 0.01
    ground_shapes = [
        ("cylinder", (plate_r, _PLATE_THICKNESS), (0.0, 0.0, -0.5 * _PLATE_THICKNESS), (0, 0, 0)),
        (
            "cylinder",
            (base_r, _PLATE_THICKNESS),
            (0.0, 0.0, params.h1 - 0.5 * _PLATE_THICKNESS),
            (0, 0, 0),
        ),
        ("cylinder", (0.03, params.h1), (0.0, 0.0, 0.5 * params.h1), (0, 0, 0)),
    ]
    out += [f'  <link name="{ROOT_LINK}"/>']
    out += _joint(f"{ROOT_LINK}_to_{GROUND_LINK}", "fixed", ROOT_LINK, GROUND_LINK, (0.0, 0.0, 0.0))
    out += _link(
        GROUND_LINK,
        _inertial(
            plate_m,
            (0.0, 0.0, -0.5 * _PLATE_THICKNESS),
            _cylinder_inertia(plate_m, plate_r, _PLATE_THICKNESS),
        )
        + _geometry(GROUND_LINK, ground_shapes, "steel"),
    )

    # central strut and the platform's spherical joint
    strut_m = _RHO_STEEL * math.pi * _STRUT_RADIUS**2 * params.h2
    out += _joint("strut_fixed", "fixed", GROUND_LINK, "strut", (0.0, 0.0, params.h1))
    out += _link(
        "strut",
        _inertial(
            strut_m,
            (0.0, 0.0, 0.5 * params.h2),
            _cylinder_inertia(strut_m, _STRUT_RADIUS, params.h2),
        )
        + _geometry(
            "strut",
            [("cylinder", (_STRUT_RADIUS, params.h2), (0.0, 0.0, 0.5 * params.h2), (0, 0, 0))],
            "steel",
        ),
    )
    rev_limit = (-math.pi, math.pi, _REVOLUTE_EFFORT, _REVOLUTE_VELOCITY)
    chain = [
        # the spherical joint sits at O1 (on the strut's axis for the design; where it
        # was built for an as-built parameter set)
        (
            "platform_rx",
            "strut",
            "platform_gimbal_x",
            g.center - [0.0, 0.0, params.h1],
            (1.0, 0.0, 0.0),
        ),
        ("platform_ry", "platform_gimbal_x", "platform_gimbal_y", (0.0, 0.0, 0.0), (0.0, 1.0, 0.0)),
        ("platform_rz", "platform_gimbal_y", PLATFORM_LINK, (0.0, 0.0, 0.0), (0.0, 0.0, 1.0)),
    ]
    for k, (jname, parent, child, xyz, axis) in enumerate(chain):
        out += _joint(jname, "revolute", parent, child, xyz, axis=axis, limit=rev_limit)
        if child == PLATFORM_LINK:
            break
        radius = _BALL_RADIUS if k == 0 else 0.6 * _BALL_RADIUS
        out += _link(
            child,
            _massless() + _geometry(child, [("sphere", (radius,), (0, 0, 0), (0, 0, 0))], "joint"),
        )

    m, com, inertia = platform_inertia(params)
    rp = params.R + _PLATFORM_MARGIN
    shapes = [("cylinder", (rp, params.platform_thickness), (0.0, 0.0, 0.0), (0, 0, 0))]
    body = _inertial(m, com, inertia) + _geometry(PLATFORM_LINK, shapes, "platform")
    if params.payload_mass > 0.0:
        cube = (_PAYLOAD_CUBE,) * 3
        body += _geometry(
            "payload", [("box", cube, np.asarray(params.payload_com), (0, 0, 0))], "payload"
        )
    out += _link(PLATFORM_LINK, body)

    # per leg: universal joint, rod, ball; rail, slider, socket
    sx, sy, sz = _SLIDER_BOX
    rail_fixed: list[str] = []
    for i in range(3):
        n = i + 1
        L = float(g.rod_lengths[i])  # the design's L, or this rod's as built
        rod_I = _cylinder_inertia(params.rod_mass, rod_r, L)
        u1, u2 = ujoint_joints(i)
        ball, socket = closure_frames(i)
        F = lay.ujoint_frames[i]
        cross = f"ujoint{n}_cross"
        out += _joint(
            u1,
            "revolute",
            PLATFORM_LINK,
            cross,
            g.a[i],
            rpy_from_matrix(F),
            axis=(1.0, 0.0, 0.0),
            limit=rev_limit,
        )
        out += _link(
            cross,
            _massless()
            + _geometry(
                cross, [("cylinder", (0.004, 0.03), (0, 0, 0), (0.0, 0.5 * math.pi, 0.0))], "joint"
            ),
        )
        out += _joint(
            u2, "revolute", cross, f"rod{n}", (0.0, 0.0, 0.0), axis=(0.0, 1.0, 0.0), limit=rev_limit
        )
        out += _link(
            f"rod{n}",
            _inertial(params.rod_mass, (0.0, 0.0, 0.5 * L), rod_I)
            + _geometry(
                f"rod{n}", [("cylinder", (rod_r, L), (0.0, 0.0, 0.5 * L), (0, 0, 0))], "rod"
            ),
        )
        out += _joint(f"{ball}_fixed", "fixed", f"rod{n}", ball, (0.0, 0.0, L))
        out += _link(
            ball,
            _massless()
            + _geometry(ball, [("sphere", (params.rod_diameter,), (0, 0, 0), (0, 0, 0))], "joint"),
        )

        rail_len = float(g.rail_length[i])
        rail_m = _RHO_ALU * _RAIL_SECTION**2 * rail_len
        rail_fixed += _joint(
            f"rail{n}_fixed",
            "fixed",
            GROUND_LINK,
            f"rail{n}",
            g.B[i],
            rpy_from_matrix(lay.rail_frames[i]),
        )
        rail_fixed += _link(
            f"rail{n}",
            _inertial(
                rail_m,
                (0.0, 0.0, 0.5 * rail_len),
                _box_inertia(rail_m, _RAIL_SECTION, _RAIL_SECTION, rail_len),
            )
            + _geometry(
                f"rail{n}",
                [
                    (
                        "box",
                        (_RAIL_SECTION, _RAIL_SECTION, rail_len),
                        (0.0, 0.0, 0.5 * rail_len),
                        (0, 0, 0),
                    )
                ],
                "aluminium",
            ),
        )
        # the joint's zero is the home travel: at all-zero joint values the URDF is
        # the assembled mechanism at R = I (what RViz and yourdfpy show by default)
        s0 = float(lay.s_home[i])
        rail_fixed += _joint(
            slider_joint(i),
            "prismatic",
            f"rail{n}",
            f"slider{n}",
            (0.0, 0.0, s0),
            axis=(0.0, 0.0, 1.0),
            limit=(-s0, rail_len - s0, slider_effort_n, slider_velocity_m_s),
        )
        rail_fixed += _link(
            f"slider{n}",
            _inertial(
                params.slider_mass, (0.0, 0.0, 0.0), _box_inertia(params.slider_mass, sx, sy, sz)
            )
            + _geometry(f"slider{n}", [("box", _SLIDER_BOX, (0.0, 0.0, 0.0), (0, 0, 0))], "slider"),
        )
        rail_fixed += _joint(f"{socket}_fixed", "fixed", f"slider{n}", socket, (0.0, 0.0, 0.0))
        rail_fixed += _link(
            socket,
            _massless()
            + _geometry(
                socket,
                [("cylinder", (1.5 * params.rod_diameter, 0.01), (0, 0, 0), (0, 0, 0))],
                "joint",
            ),
        )
    out += rail_fixed
    out.append("</robot>")
    return "\n".join(out) + "\n"


def home_configuration(params: MechanismParams) -> dict[str, float]:
    """Joint values at home, by URDF joint name: all 0 (angles [rad], sliders [m]).

    A slider joint's value is its travel from home, s_i - s_home,i: the joint's
    zero is the home travel (:func:`travel_at_zero`).
    """
    home = {name: 0.0 for name in PLATFORM_JOINTS}
    for i in range(3):
        for name in ujoint_joints(i):
            home[name] = 0.0
    for i in range(3):
        home[slider_joint(i)] = 0.0
    return home


def travel_at_zero(params: MechanismParams) -> tuple[float, float, float]:
    """Slider travels |B_iC_i| [m] at the slider joints' zero: the home travels."""
    s = Layout.from_params(params).s_home
    return (float(s[0]), float(s[1]), float(s[2]))


def _ylist(items: list[str]) -> str:
    return "[" + ", ".join(f"'{s}'" for s in items) + "]"


def closure_yaml(params: MechanismParams) -> str:
    """The sidecar YAML: closures, actuated joints, joint replacements, home, units.

    Keys of the ``example-parallel-robots`` convention:

    - ``closed_loop``: per leg, the pair of frames that must coincide,
      ``[rod{i}_ball, slider{i}_socket]``;
    - ``type``: ``'3d'`` per pair (point constraint: a spherical joint);
    - ``name_mot``: the actuated (prismatic slider) joints;
    - ``joint_name`` / ``joint_type``: the platform's three revolute joints,
      ``FIXED, FIXED, SPHERICAL``: a loader may replace them by one spherical
      joint (they are concurrent at O1 and zero at home).

    Our own keys, under ``pm_pin``: format version, units, the platform frame,
    the home configuration (joint name -> value in [m] or [rad]; all zero),
    ``travel_at_zero``: the slider travels s_i [m] at the slider joints' zero
    (travel = joint value + travel_at_zero) and per leg the names of its joints.
    """
    home = home_configuration(params)
    lines = [
        "# Generated by pm_pin.psus.description from MechanismParams; do not edit by hand.",
        f"# Loop closures of {URDF_NAME} (example-parallel-robots convention) and pm_pin extras.",
        "closed_loop: [" + ", ".join(_ylist(list(closure_frames(i))) for i in range(3)) + "]",
        "type: ['3d', '3d', '3d']",
        "name_mot: " + _ylist([slider_joint(i) for i in range(3)]),
        "joint_name: " + _ylist(list(PLATFORM_JOINTS)),
        "joint_type: ['FIXED', 'FIXED', 'SPHERICAL']",
        "pm_pin:",
        f"  format_version: {FORMAT_VERSION}",
        f"  urdf: {URDF_NAME}",
        "  units: {length: m, angle: rad, mass: kg}",
        f"  platform_frame: {PLATFORM_LINK}",
        "  platform_joints: " + _ylist(list(PLATFORM_JOINTS)),
        "  rotation_convention: 'R = Rx(platform_rx) Ry(platform_ry) Rz(platform_rz)'",
        "  actuated_coordinate: 'slider travel s_i = |B_i C_i| [m] = joint value + travel_at_zero'",
        "  travel_at_zero: [" + ", ".join(_f(s) for s in travel_at_zero(params)) + "]",
        "  home:",
    ]
    lines += [f"    {name}: {_f(value)}" for name, value in home.items()]
    lines.append("  legs:")
    for i in range(3):
        ball, socket = closure_frames(i)
        lines += [
            f"    - slider: {slider_joint(i)}",
            "      ujoint: " + _ylist(list(ujoint_joints(i))),
            f"      closure: {_ylist([ball, socket])}",
        ]
    return "\n".join(lines) + "\n"


def write_description(
    params: MechanismParams,
    out_dir: str | os.PathLike[str],
    slider_velocity_m_s: float = SLIDER_VELOCITY_M_S,
    slider_effort_n: float = SLIDER_EFFORT_N,
) -> tuple[Path, Path]:
    """Write ``pm_pin.urdf`` and ``pm_pin.yaml`` into ``out_dir`` (created if needed).

    Both files are written together or not at all (:class:`pm_pin._io.OutputSet`).

    Returns:
        The paths of the URDF and of the YAML.
    """
    out = Path(out_dir)
    urdf_path, yaml_path = out / URDF_NAME, out / YAML_NAME
    urdf = urdf_string(params, slider_velocity_m_s, slider_effort_n)
    closures = closure_yaml(params)
    with OutputSet() as staged:  # both files or neither
        staged.add_text(urdf_path, urdf)
        staged.add_text(yaml_path, closures)
        staged.commit()
    return urdf_path, yaml_path
