"""Write pm_pin's shipped machines: a machine file (TOML), a URDF tree and a closure YAML each.

    python machines/generate.py        # rewrites the files under machines/ and the pictures

- ``psus_paper``: the paper's 3-PSU/S (Table 1), its URDF and YAML written by
  :func:`pm_pin.psus.description.write_description`; task A B C;
- ``kossel_delta``: a linear delta (Kossel type), three vertical carriages on
  towers at 90, 210 and 330 deg (lineardeltakins' joints 0, 1, 2), each arm
  pair as one rod with a universal joint at each end; task X Y Z;
- ``hexapod``: a Gough-Stewart platform, six UPS legs; task X Y Z A B C;
- ``five_bar``: a planar five-bar with two rotary steppers; task X Y.

Every URDF is written so that all joints are zero at the machine's home (the
chain closes there), with every link frame parallel to the world frame at home
(joint axes and inertias are written in world directions). Numbers are written
with 17 significant digits, so a file reads back to the doubles computed here.
The parameters of each machine are the constants below; docs/machines.md says
what they mean.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
PICTURES = ROOT / "docs" / "img" / "machines"

#: Kossel delta: delta radius R (carriage arm joint to effector arm joint, horizontal),
#: arm length L, effector offset (centre to its arm joint), carriage travel either
#: side of home, all [mm]; tower angles [deg] in lineardeltakins' joint order.
KOSSEL = {
    "R_mm": 120.0,
    "L_mm": 250.0,
    "effector_offset_mm": 30.0,
    "travel_mm": 150.0,
    "tower_deg": (90.0, 210.0, 330.0),
}
#: Hexapod: base and platform joint radii, home height of the platform frame [mm];
#: joint angles [deg], leg k from base joint k to platform joint k.
HEXAPOD = {
    "base_radius_mm": 200.0,
    "platform_radius_mm": 120.0,
    "height_mm": 250.0,
    "base_deg": (-10.0, 10.0, 110.0, 130.0, 230.0, 250.0),
    "platform_deg": (-50.0, 50.0, 70.0, 170.0, 190.0, 290.0),
    "stroke_mm": 80.0,
}
#: Five-bar: motor spacing, proximal and distal link lengths, home effector position [mm].
FIVE_BAR = {
    "motor_spacing_mm": 120.0,
    "proximal_mm": 150.0,
    "distal_mm": 200.0,
    "home_xy_mm": (0.0, 220.0),
}

MOTOR = "nema17-17hs19-2004s1"


# ---------------------------------------------------------------- URDF helpers
def _n(x: float) -> str:
    s = repr(float(x))
    return "0" if s in ("0.0", "-0.0") else s.removesuffix(".0")


def _v(xs: np.ndarray | tuple[float, ...] | list[float]) -> str:
    return " ".join(_n(float(x)) for x in xs)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def _inertial(m: float, com: np.ndarray, inertia: np.ndarray) -> list[str]:
    I = inertia
    return [
        "    <inertial>",
        f'      <origin xyz="{_v(com)}" rpy="0 0 0"/>',
        f'      <mass value="{_n(m)}"/>',
        f'      <inertia ixx="{_n(I[0, 0])}" ixy="{_n(I[0, 1])}" ixz="{_n(I[0, 2])}" '
        f'iyy="{_n(I[1, 1])}" iyz="{_n(I[1, 2])}" izz="{_n(I[2, 2])}"/>',
        "    </inertial>",
    ]


def rod_inertia(m: float, direction: np.ndarray, length: float, radius: float) -> np.ndarray:
    """Solid cylinder about its centre [kg m^2], axis ``direction``, world axes."""
    d = _unit(direction)
    axial = 0.5 * m * radius**2
    side = m * (3 * radius**2 + length**2) / 12.0
    return side * (np.eye(3) - np.outer(d, d)) + axial * np.outer(d, d)


def box_inertia(m: float, x: float, y: float, z: float) -> np.ndarray:
    return np.diag([m * (y * y + z * z), m * (x * x + z * z), m * (x * x + y * y)]) / 12.0


def link(
    name: str,
    mass: float = 0.0,
    com: np.ndarray | None = None,
    inertia: np.ndarray | None = None,
    shapes: list[tuple[str, np.ndarray, np.ndarray]] | None = None,
) -> str:
    """A link; ``shapes``: (geometry XML, xyz, rpy) drawn in it."""
    out = [f'  <link name="{name}">']
    if mass > 0:
        out += _inertial(mass, np.zeros(3) if com is None else com, inertia)
    for geom, xyz, rpy in shapes or []:
        out += [
            "    <visual>",
            f'      <origin xyz="{_v(xyz)}" rpy="{_v(rpy)}"/>',
            f"      <geometry>{geom}</geometry>",
            "    </visual>",
        ]
    out.append("  </link>")
    return "\n".join(out)


def joint(
    name: str,
    kind: str,
    parent: str,
    child: str,
    xyz: np.ndarray,
    axis: np.ndarray | None = None,
    limit: tuple[float, float] | None = None,
) -> str:
    out = [
        f'  <joint name="{name}" type="{kind}">',
        f'    <parent link="{parent}"/>',
        f'    <child link="{child}"/>',
        f'    <origin xyz="{_v(xyz)}" rpy="0 0 0"/>',
    ]
    if axis is not None:
        out.append(f'    <axis xyz="{_v(_unit(np.asarray(axis, dtype=float)))}"/>')
    if kind in ("revolute", "prismatic"):
        lo, hi = limit if limit is not None else (-math.pi, math.pi)
        out.append(f'    <limit lower="{_n(lo)}" upper="{_n(hi)}" effort="1000" velocity="10"/>')
    out.append("  </joint>")
    return "\n".join(out)


def cylinder_between(
    a: np.ndarray, b: np.ndarray, radius: float
) -> tuple[str, np.ndarray, np.ndarray]:
    """A drawn cylinder from a to b (in the link's frame)."""
    d = b - a
    length = float(np.linalg.norm(d))
    u = d / length
    pitch = math.acos(max(-1.0, min(1.0, float(u[2]))))
    yaw = math.atan2(float(u[1]), float(u[0]))
    return (
        f'<cylinder radius="{_n(radius)}" length="{_n(length)}"/>',
        (a + b) / 2,
        np.array([0.0, pitch, yaw]),
    )


def robot(name: str, parts: list[str], comment: str) -> str:
    return (
        '<?xml version="1.0"?>\n'
        f"<!-- {comment}\n     Written by machines/generate.py; SI units (m, rad, kg). -->\n"
        f'<robot name="{name}">\n' + "\n".join(parts) + "\n</robot>\n"
    )


def _ylist(items: list[str]) -> str:
    return "[" + ", ".join(f"'{s}'" for s in items) + "]"


def _toml_actuator(
    joint_name: str,
    unit: str,
    offset: float,
    lo: float,
    hi: float,
    vmax: float,
    amax: float,
    drive: list[str],
) -> str:
    lines = [
        "[[actuator]]",
        f'joint = "{joint_name}"',
        f"offset_{unit} = {_n(offset)}",
        f"home_{unit} = {_n(offset)}",
        f"min_{unit} = {_n(lo)}",
        f"max_{unit} = {_n(hi)}",
        f"max_velocity_{unit}_s = {_n(vmax)}",
        f"max_acceleration_{unit}_s2 = {_n(amax)}",
        "[actuator.drive]",
        *drive,
        "",
    ]
    return "\n".join(lines)


def _toml(
    header: list[str], machine: dict[str, str], home: dict[str, float], actuators: list[str]
) -> str:
    out = [*header, "[machine]"]
    out += [f"{k} = {v}" for k, v in machine.items()]
    out += ["", "[home]"]
    out += [f"{k} = {_n(v)}" for k, v in home.items()]
    out.append("")
    return "\n".join(out) + "\n" + "\n".join(actuators)


# ---------------------------------------------------------------- Kossel delta
def kossel() -> dict[str, str]:
    p = KOSSEL
    R, L, re_ = p["R_mm"] * 1e-3, p["L_mm"] * 1e-3, p["effector_offset_mm"] * 1e-3
    h0 = math.sqrt(L * L - R * R)  # carriage height above the effector at home
    ez = np.array([0.0, 0.0, 1.0])
    parts = [
        link("base_link"),
        joint("frame_fixed", "fixed", "base_link", "frame", np.zeros(3)),
    ]
    frame_shapes = []
    for th in p["tower_deg"]:
        e = np.array([math.cos(math.radians(th)), math.sin(math.radians(th)), 0.0])
        top = (R + re_ + 0.02) * e
        frame_shapes.append(
            cylinder_between(top + np.array([0, 0, -0.1]), top + np.array([0, 0, 0.5]), 0.01)
        )
    parts.append(
        link("frame", 5.0, np.array([0, 0, 0.2]), box_inertia(5.0, 0.4, 0.4, 0.6), frame_shapes)
    )
    closures, ends = [], []
    m_arm, r_arm, m_car, m_eff, m_tip = 0.03, 0.003, 0.1, 0.15, 0.002
    eff_shapes = [('<cylinder radius="0.04" length="0.008"/>', np.zeros(3), np.zeros(3))]
    for i, th in enumerate(p["tower_deg"], 1):
        e = np.array([math.cos(math.radians(th)), math.sin(math.radians(th)), 0.0])
        t = np.cross(ez, e)  # tangential: the parallelogram's hinge direction
        C = (R + re_) * e + h0 * ez  # carriage arm joint at home
        E = re_ * e  # effector arm joint at home
        d = E - C  # along the arm, carriage -> effector
        n = _unit(np.cross(t, d))  # the U joints' inner axis, across the arm
        lim = (-p["travel_mm"] * 1e-3, p["travel_mm"] * 1e-3)
        parts += [
            joint(f"carriage{i}", "prismatic", "frame", f"carriage{i}_link", C, ez, lim),
            link(
                f"carriage{i}_link",
                m_car,
                np.zeros(3),
                box_inertia(m_car, 0.04, 0.04, 0.03),
                [('<box size="0.04 0.04 0.03"/>', np.zeros(3), np.zeros(3))],
            ),
            joint(
                f"arm{i}_top_a",
                "revolute",
                f"carriage{i}_link",
                f"arm{i}_top_cross",
                np.zeros(3),
                t,
            ),
            link(f"arm{i}_top_cross"),
            joint(f"arm{i}_top_b", "revolute", f"arm{i}_top_cross", f"arm{i}", np.zeros(3), n),
            link(
                f"arm{i}",
                m_arm,
                d / 2,
                rod_inertia(m_arm, d, L, r_arm),
                [cylinder_between(np.zeros(3), d, r_arm)],
            ),
            joint(f"arm{i}_bottom_b", "revolute", f"arm{i}", f"arm{i}_bottom_cross", d, n),
            link(f"arm{i}_bottom_cross"),
        ]
        if i == 1:  # leg 1 carries the effector
            parts += [
                joint(
                    "arm1_bottom_a",
                    "revolute",
                    "arm1_bottom_cross",
                    "effector_mount",
                    np.zeros(3),
                    t,
                ),
                link("effector_mount", m_tip, np.zeros(3), box_inertia(m_tip, 0.01, 0.01, 0.01)),
                joint("effector_fixed", "fixed", "effector_mount", "effector", -E),
                link(
                    "effector",
                    m_eff,
                    np.zeros(3),
                    box_inertia(m_eff, 0.08, 0.08, 0.008),
                    eff_shapes,
                ),
            ]
        else:
            parts += [
                joint(
                    f"arm{i}_bottom_a",
                    "revolute",
                    f"arm{i}_bottom_cross",
                    f"arm{i}_tip",
                    np.zeros(3),
                    t,
                ),
                link(f"arm{i}_tip", m_tip, np.zeros(3), box_inertia(m_tip, 0.01, 0.01, 0.01)),
            ]
            ends.append((f"effector_joint{i}", E))
            closures.append([f"arm{i}_tip", f"effector_joint{i}"])
    for name, E in ends:
        parts += [joint(f"{name}_fixed", "fixed", "effector", name, E), link(name)]
    urdf = robot(
        "kossel_delta",
        parts,
        "Kossel-type linear delta: three vertical carriages, each arm pair as one rod with a\n"
        "     universal joint at each end (outer axes tangential): the effector only translates.",
    )
    yml = "\n".join(
        [
            "# Closures of kossel_delta.urdf (machines/generate.py): arms 2 and 3 welded to the",
            "# effector at their universal joints; arm 1 carries the effector in the tree.",
            "closed_loop: [" + ", ".join(_ylist(c) for c in closures) + "]",
            "type: ['6d', '6d']",
            "name_mot: ['carriage1', 'carriage2', 'carriage3']",
            "",
        ]
    )
    drive = [f'motor = "{MOTOR}"', "microsteps = 16", "belt = { pitch_mm = 2.0, teeth = 20 }"]
    h0_mm = h0 * 1e3
    acts = [
        _toml_actuator(
            f"carriage{i}",
            "mm",
            h0_mm,
            h0_mm - p["travel_mm"],
            h0_mm + p["travel_mm"],
            300.0,
            3000.0,
            drive,
        )
        for i in (1, 2, 3)
    ]
    toml = _toml(
        [
            "# Kossel-type linear delta (machines/generate.py). Units in every key: mm, deg, kg.",
            f"# lineardeltakins: R = {_n(p['R_mm'])} mm (delta radius), L = {_n(p['L_mm'])} mm "
            "(arm length); joints 1, 2, 3 here are its joints 0, 1, 2",
            "# (towers at 90, 210, 330 deg); a carriage's value is its arm joint's height above",
            "# the plane Z = 0 of the effector's arm joints, as lineardeltakins counts it.",
        ],
        {
            "name": '"kossel_delta"',
            "description": '"Kossel-type linear delta, belt-driven carriages"',
            "urdf": '"kossel_delta.urdf"',
            "closures": '"kossel_delta.yaml"',
            "tool_frame": '"effector"',
            "task": '["X", "Y", "Z"]',
            "payload_kg": "0.05",
        },
        {"X_mm": 0.0, "Y_mm": 0.0, "Z_mm": 0.0},
        acts,
    )
    return {"kossel_delta.urdf": urdf, "kossel_delta.yaml": yml, "kossel_delta.toml": toml}


# ---------------------------------------------------------------- hexapod
def hexapod_points() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Base joints b_k (world), platform joints p_k (platform frame) [m], home platform origin."""
    p = HEXAPOD
    rb, rp, h = p["base_radius_mm"] * 1e-3, p["platform_radius_mm"] * 1e-3, p["height_mm"] * 1e-3

    def ring(r: float, angles: tuple[float, ...]) -> np.ndarray:
        a = np.radians(angles)
        return np.stack([r * np.cos(a), r * np.sin(a), np.zeros(6)], axis=1)

    return ring(rb, p["base_deg"]), ring(rp, p["platform_deg"]), np.array([0.0, 0.0, h])


def hexapod() -> dict[str, str]:
    p = HEXAPOD
    B, P, O = hexapod_points()
    ez = np.array([0.0, 0.0, 1.0])
    parts = [
        link("base_link"),
        joint("base_fixed", "fixed", "base_link", "base", np.zeros(3)),
        link(
            "base",
            10.0,
            np.array([0, 0, -0.01]),
            box_inertia(10.0, 0.5, 0.5, 0.02),
            [('<cylinder radius="0.23" length="0.02"/>', np.array([0, 0, -0.01]), np.zeros(3))],
        ),
    ]
    closures = []
    lengths = []
    m_cyl, m_rod, r_leg = 0.6, 0.3, 0.015
    stroke = p["stroke_mm"] * 1e-3
    for k in range(6):
        i = k + 1
        top = O + P[k]
        d = top - B[k]
        length = float(np.linalg.norm(d))
        lengths.append(length)
        u = d / length
        a1 = _unit(np.cross(ez, u))
        a2 = np.cross(u, a1)
        low, high = 0.45 * length, 0.55 * length
        parts += [
            joint(f"u{i}_a", "revolute", "base", f"u{i}_cross", B[k], a1),
            link(f"u{i}_cross"),
            joint(f"u{i}_b", "revolute", f"u{i}_cross", f"cylinder{i}", np.zeros(3), a2),
            link(
                f"cylinder{i}",
                m_cyl,
                u * low / 2,
                rod_inertia(m_cyl, u, low, r_leg * 1.4),
                [cylinder_between(np.zeros(3), u * low, r_leg * 1.4)],
            ),
            joint(
                f"leg{i}", "prismatic", f"cylinder{i}", f"rod{i}", np.zeros(3), u, (-stroke, stroke)
            ),
            link(
                f"rod{i}",
                m_rod,
                u * (length - high / 2),
                rod_inertia(m_rod, u, high, r_leg),
                [cylinder_between(u * (length - high), d, r_leg)],
            ),
        ]
        if k == 0:
            parts += [
                joint("s1", "revolute", "rod1", "platform_mount", d, ez),
                link("platform_mount", 1e-3, np.zeros(3), box_inertia(1e-3, 0.01, 0.01, 0.01)),
                joint("platform_fixed", "fixed", "platform_mount", "platform", -P[0]),
                link(
                    "platform",
                    3.0,
                    np.zeros(3),
                    np.diag([3.0 * 0.14**2 / 4, 3.0 * 0.14**2 / 4, 3.0 * 0.14**2 / 2]),
                    [('<cylinder radius="0.14" length="0.012"/>', np.zeros(3), np.zeros(3))],
                ),
            ]
        else:
            parts += [joint(f"tip{i}_fixed", "fixed", f"rod{i}", f"tip{i}", d), link(f"tip{i}")]
            closures.append([f"tip{i}", f"anchor{i}"])
    for k in range(1, 6):
        parts += [
            joint(f"anchor{k + 1}_fixed", "fixed", "platform", f"anchor{k + 1}", P[k]),
            link(f"anchor{k + 1}"),
        ]
    urdf = robot(
        "hexapod",
        parts,
        "Gough-Stewart hexapod: six UPS legs (U at the base, prismatic actuator, ball at the\n"
        "     platform); leg 1's ball is written as a revolute that the YAML makes SPHERICAL.",
    )
    yml = "\n".join(
        [
            "# Closures of hexapod.urdf (machines/generate.py): legs 2..6 meet the platform at",
            "# ball joints ('3d'); leg 1 carries the platform through its ball joint s1.",
            "closed_loop: [" + ", ".join(_ylist(c) for c in closures) + "]",
            "type: ['3d', '3d', '3d', '3d', '3d']",
            "name_mot: " + _ylist([f"leg{i}" for i in range(1, 7)]),
            "joint_name: ['s1']",
            "joint_type: ['SPHERICAL']",
            "",
        ]
    )
    drive = [f'motor = "{MOTOR}"', "microsteps = 8", 'screw = "sfu1204"']
    acts = [
        _toml_actuator(
            f"leg{k + 1}",
            "mm",
            lengths[k] * 1e3,
            (lengths[k] - stroke) * 1e3,
            (lengths[k] + stroke) * 1e3,
            50.0,
            500.0,
            drive,
        )
        for k in range(6)
    ]
    header = [
        "# Gough-Stewart hexapod (machines/generate.py). Units in every key: mm, deg, kg.",
        "# A leg's value is its length between the U centre at the base and the ball centre at",
        "# the platform, genhexkins' joint (joint N there = leg N+1 here). genhexkins parameters:",
    ]
    for k in range(6):
        header.append(
            f"#   base.{k}.x/y/z = {_v(B[k] * 1e3)}    platform.{k}.x/y/z = {_v(P[k] * 1e3)}"
        )
    toml = _toml(
        header,
        {
            "name": '"hexapod"',
            "description": '"Gough-Stewart platform, six ball-screw legs"',
            "urdf": '"hexapod.urdf"',
            "closures": '"hexapod.yaml"',
            "tool_frame": '"platform"',
            "task": '["X", "Y", "Z", "A", "B", "C"]',
            "payload_kg": "1.0",
        },
        {
            "X_mm": 0.0,
            "Y_mm": 0.0,
            "Z_mm": float(O[2] * 1e3),
            "A_deg": 0.0,
            "B_deg": 0.0,
            "C_deg": 0.0,
        },
        acts,
    )
    return {"hexapod.urdf": urdf, "hexapod.yaml": yml, "hexapod.toml": toml}


# ---------------------------------------------------------------- five-bar
def five_bar_home() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Motors M1, M2, elbows E1, E2 at home [m] (elbows outwards), effector at home_xy."""
    p = FIVE_BAR
    s, a, b = p["motor_spacing_mm"] * 1e-3, p["proximal_mm"] * 1e-3, p["distal_mm"] * 1e-3
    P = np.array([*p["home_xy_mm"], 0.0]) * 1e-3
    M = [np.array([-s / 2, 0.0, 0.0]), np.array([s / 2, 0.0, 0.0])]
    E = []
    for Mi, side in zip(M, (1.0, -1.0), strict=True):
        dvec = P - Mi
        dist = float(np.linalg.norm(dvec))
        x = (a * a - b * b + dist * dist) / (2 * dist)
        h = math.sqrt(a * a - x * x)
        u = dvec / dist
        w = np.array([-u[1], u[0], 0.0])
        E.append(Mi + x * u + side * h * w)  # left elbow left of M1 -> P, right elbow right
    return M[0], M[1], E[0], E[1]


def five_bar() -> dict[str, str]:
    p = FIVE_BAR
    M1, M2, E1, E2 = five_bar_home()
    P = np.array([*p["home_xy_mm"], 0.0]) * 1e-3
    ez = np.array([0.0, 0.0, 1.0])
    parts = [
        link("base_link"),
        joint("base_fixed", "fixed", "base_link", "base", np.zeros(3)),
        link(
            "base",
            2.0,
            np.zeros(3),
            box_inertia(2.0, 0.2, 0.05, 0.02),
            [('<box size="0.2 0.05 0.02"/>', np.array([0, 0, -0.02]), np.zeros(3))],
        ),
    ]
    homes = []
    m_prox, m_dist, r = 0.12, 0.1, 0.006
    for i, (M, E) in enumerate(((M1, E1), (M2, E2)), 1):
        a_vec, b_vec = E - M, P - E
        homes.append(math.degrees(math.atan2(a_vec[1], a_vec[0])))
        z_dist = np.array([0.0, 0.0, 0.01 * i])  # distal links in two layers
        parts += [
            joint(f"motor{i}", "revolute", "base", f"proximal{i}", M, ez, (-math.pi, math.pi)),
            link(
                f"proximal{i}",
                m_prox,
                a_vec / 2,
                rod_inertia(m_prox, a_vec, float(np.linalg.norm(a_vec)), r),
                [cylinder_between(np.zeros(3), a_vec, r)],
            ),
            joint(f"elbow{i}", "revolute", f"proximal{i}", f"distal{i}", a_vec, ez),
            link(
                f"distal{i}",
                m_dist,
                b_vec / 2,
                rod_inertia(m_dist, b_vec, float(np.linalg.norm(b_vec)), r),
                [cylinder_between(z_dist, b_vec + z_dist, r)],
            ),
        ]
    parts += [
        joint("effector_fixed", "fixed", "distal1", "effector", P - E1),
        link("effector"),
        joint("tip2_fixed", "fixed", "distal2", "tip2", P - E2),
        link("tip2"),
    ]
    urdf = robot(
        "five_bar",
        parts,
        "Planar five-bar: two motors on the base, proximal and distal links, the two distal\n"
        "     links pinned at the effector (cut there: a '3d' closure in the plane).",
    )
    yml = "\n".join(
        [
            "# Closure of five_bar.urdf (machines/generate.py): distal 2's tip is pinned to the",
            "# effector on distal 1 (a point closure; its row along Z is redundant in the plane).",
            "closed_loop: [['effector', 'tip2']]",
            "type: ['3d']",
            "name_mot: ['motor1', 'motor2']",
            "",
        ]
    )
    drive = [f'motor = "{MOTOR}"', "microsteps = 16", "gear_ratio = 5.0"]
    acts = [
        _toml_actuator(
            f"motor{i}",
            "deg",
            homes[i - 1],
            homes[i - 1] - 60.0,
            homes[i - 1] + 60.0,
            180.0,
            1800.0,
            drive,
        )
        for i in (1, 2)
    ]
    toml = _toml(
        [
            "# Planar five-bar (machines/generate.py). Units in every key: mm, deg, kg.",
            "# A motor's value is its proximal link's angle from +X [deg] (URDF joint + offset).",
        ],
        {
            "name": '"five_bar"',
            "description": '"Planar five-bar, two geared rotary steppers"',
            "urdf": '"five_bar.urdf"',
            "closures": '"five_bar.yaml"',
            "tool_frame": '"effector"',
            "task": '["X", "Y"]',
            "payload_kg": "0.02",
        },
        {"X_mm": p["home_xy_mm"][0], "Y_mm": p["home_xy_mm"][1]},
        acts,
    )
    return {"five_bar.urdf": urdf, "five_bar.yaml": yml, "five_bar.toml": toml}


# ---------------------------------------------------------------- the paper's 3-PSU/S
def psus_paper(folder: Path) -> dict[str, str]:
    """The machine file of the paper's mechanism; writes its URDF and YAML into ``folder``."""
    from pm_pin.psus import description
    from pm_pin.psus.params import MechanismParams

    params = MechanismParams()
    description.write_description(params, folder)
    rails = params.geometry.rail_length
    acts = []
    for i, s0 in enumerate(description.travel_at_zero(params)):
        acts.append(
            _toml_actuator(
                description.slider_joint(i),
                "mm",
                s0 * 1e3,
                0.0,
                float(rails[i]) * 1e3,
                80.0,
                800.0,
                [f'motor = "{MOTOR}"', "microsteps = 8", 'screw = "tr8x8"'],
            )
        )
    toml = _toml(
        [
            "# The paper's 3-PSU/S, Table 1 geometry (machines/generate.py). Units: mm, deg, kg.",
            "# A slider's value is its travel |B_iC_i| from the rail start (URDF joint + offset).",
            "# A B C: R = Rz(C) Ry(B) Rx(A) of the platform frame (not the paper's X-Y-Z Euler",
            "# angles R = Rx(alpha) Ry(beta) Rz(gamma): see docs/machines.md). The 0.5 kg payload",
            "# is in the URDF's platform inertial already (MechanismParams.payload_mass).",
        ],
        {
            "name": '"psus_paper"',
            "description": '"The paper\'s 3-PSU/S rotational platform (Li, Yu and Liu), Table 1"',
            "urdf": f'"{description.URDF_NAME}"',
            "closures": f'"{description.YAML_NAME}"',
            "tool_frame": '"platform"',
            "task": '["A", "B", "C"]',
            "payload_kg": "0.0",
        },
        {"A_deg": 0.0, "B_deg": 0.0, "C_deg": 0.0},
        acts,
    )
    return {"psus_paper.toml": toml}


# ---------------------------------------------------------------- pictures
def picture(machine_file: Path, png: Path) -> None:
    """The home pose skeleton: joint origins joined parent to child, closure pairs marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import pinocchio as pin

    from pm_pin._io import write_png
    from pm_pin.machine.model import Machine

    m = Machine.load(machine_file)
    cm = m.cm
    q = m.fk_q(m.home_actuated)
    pin.forwardKinematics(cm.model, cm.data, q)
    pin.updateFramePlacements(cm.model, cm.data)
    fig = plt.figure(figsize=(5.5, 5.0))
    ax = fig.add_subplot(projection="3d")
    pts = []
    act = set(cm.actuated_names)
    actuated_points = []
    for j in range(1, cm.model.njoints):
        b = np.array(cm.data.oMi[j].translation) * 1e3
        if cm.model.parents[j] > 0:
            a = np.array(cm.data.oMi[int(cm.model.parents[j])].translation) * 1e3
            ax.plot(*zip(a, b, strict=True), color="0.35", lw=1.5)
            pts.append(a)
        if cm.model.names[j] in act:
            actuated_points.append(b)
        else:
            ax.scatter(*b, color="tab:blue", s=10)
        pts.append(b)
    for b in actuated_points:
        ax.scatter(*b, color="tab:red", s=30)
    for fa, fb in cm.closure_frames:
        for f in (fa, fb):
            j = cm.model.frames[f].parentJoint
            a = np.array(cm.data.oMi[j].translation) * 1e3
            b = np.array(cm.data.oMf[f].translation) * 1e3
            ax.plot(*zip(a, b, strict=True), color="0.35", lw=1.5)
            pts.append(b)
        ax.scatter(
            *(np.array(cm.data.oMf[fa].translation) * 1e3), color="tab:orange", s=40, marker="x"
        )
    tool = np.array(cm.data.oMf[cm.model.getFrameId(m.tool_frame)].translation) * 1e3
    ax.scatter(*tool, color="tab:green", s=60, marker="*")
    P = np.array(pts)
    centre, half = (P.max(0) + P.min(0)) / 2, float((P.max(0) - P.min(0)).max()) / 2 + 10
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
    ax.set_xlabel("X [mm]")
    ax.set_ylabel("Y [mm]")
    if float(np.ptp(P[:, 2])) < 1e-6 * half:  # a planar machine: seen from above
        ax.view_init(elev=90.0, azim=-90.0)
        ax.set_zticks([])
    else:
        ax.set_zlabel("Z [mm]")
    ax.set_title(
        f"{m.name} at home: actuated joints red, closures x, tool frame {m.tool_frame} *",
        fontsize=8,
    )
    fig.tight_layout()
    write_png(fig, png)
    plt.close(fig)


def main() -> None:
    for name, files in (
        ("kossel_delta", kossel()),
        ("hexapod", hexapod()),
        ("five_bar", five_bar()),
    ):
        for fname, text in files.items():
            (HERE / name).mkdir(exist_ok=True)
            (HERE / name / fname).write_text(text, encoding="utf-8")
    folder = HERE / "psus_paper"
    folder.mkdir(exist_ok=True)
    for fname, text in psus_paper(folder).items():
        (folder / fname).write_text(text, encoding="utf-8")
    PICTURES.mkdir(parents=True, exist_ok=True)
    for name in ("psus_paper", "kossel_delta", "hexapod", "five_bar"):
        picture(HERE / name / f"{name}.toml", PICTURES / f"{name}.png")


if __name__ == "__main__":
    main()
