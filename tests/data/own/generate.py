"""Write pm_pin's own closed chains: URDF trees + closure YAMLs (example-parallel-robots style).

    python tests/data/own/generate.py      # rewrites the files next to this script

- ``four_bar``: a planar crank-rocker four-bar, closed as a '6d' weld behind a pin
  (three redundant closure rows), home given in the YAML;
- ``four_bar_shared``: the same four-bar with every joint named as its child link and a
  tool on a revolute that the YAML locks (``FIXED``);
- ``agile_eye``: a 3-RRR spherical wrist with 90 deg links (Gosselin's agile eye),
  two legs closed as '6d' welds behind the platform's revolutes;
- ``stewart``: a 6-UPS Stewart platform, U joints and the first leg's ball written
  as revolutes that the YAML replaces (``UJOINT_XY``, ``SPHERICAL``), five '3d' closures;
- ``stewart_sps.yaml``: the same URDF with ball joints at the base (6-SPS): every leg
  can spin about its own axis (six idle DOF).

Every number is SI (m, rad, kg). The geometry constants are at the top; the tests
(tests/test_chain_own.py) check each chain against a closed form written there.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent

#: Four-bar: ground d, crank a, coupler b, rocker c [m]; home crank angle [rad].
FOUR_BAR = {"a": 0.10, "b": 0.35, "c": 0.30, "d": 0.40, "theta_home": math.radians(60.0)}
#: Agile eye: radius of the joint origins on the axes [m].
EYE_RADIUS = 0.10
#: Stewart: base and platform radii [m], home height [m], joint angles [deg].
STEWART = {
    "base_radius": 0.25,
    "platform_radius": 0.15,
    "height": 0.30,
    "base_deg": (-15.0, 15.0, 105.0, 135.0, 225.0, 255.0),
    "platform_deg": (-45.0, 45.0, 75.0, 165.0, 195.0, 285.0),
}


def _f(x: float) -> str:
    s = f"{x:.12f}".rstrip("0").rstrip(".")
    return "0" if s in ("-0", "") else s


def _v(xs) -> str:
    return " ".join(_f(float(x)) for x in xs)


def _rpy(R: np.ndarray) -> np.ndarray:
    """URDF roll-pitch-yaw of R = Rz(yaw) Ry(pitch) Rx(roll)."""
    pitch = math.atan2(-R[2, 0], math.hypot(R[0, 0], R[1, 0]))
    if math.hypot(R[0, 0], R[1, 0]) < 1e-12:
        return np.array([math.atan2(-R[1, 2], R[1, 1]), pitch, 0.0])
    return np.array([math.atan2(R[2, 1], R[2, 2]), pitch, math.atan2(R[1, 0], R[0, 0])])


def _cyl_inertia(m: float, r: float, length: float) -> tuple[float, float, float]:
    side = m * (3 * r * r + length * length) / 12.0
    return side, side, 0.5 * m * r * r


def link(
    name: str,
    mass: float = 0.0,
    com=(0.0, 0.0, 0.0),
    inertia=(0.0, 0.0, 0.0),
    shape: str = "",
    shape_xyz=(0.0, 0.0, 0.0),
    shape_rpy=(0.0, 0.0, 0.0),
) -> str:
    out = [f'  <link name="{name}">']
    if mass > 0:
        ixx, iyy, izz = inertia
        out += [
            "    <inertial>",
            f'      <origin xyz="{_v(com)}" rpy="0 0 0"/>',
            f'      <mass value="{_f(mass)}"/>',
            f'      <inertia ixx="{_f(ixx)}" ixy="0" ixz="0" iyy="{_f(iyy)}" iyz="0" '
            f'izz="{_f(izz)}"/>',
            "    </inertial>",
        ]
    if shape:
        for tag in ("visual", "collision"):
            out += [
                f"    <{tag}>",
                f'      <origin xyz="{_v(shape_xyz)}" rpy="{_v(shape_rpy)}"/>',
                f"      <geometry>{shape}</geometry>",
                f"    </{tag}>",
            ]
    out.append("  </link>")
    return "\n".join(out)


def joint(
    name: str,
    kind: str,
    parent: str,
    child: str,
    xyz=(0.0, 0.0, 0.0),
    rpy=(0.0, 0.0, 0.0),
    axis=None,
    limit: tuple[float, float] | None = None,
) -> str:
    out = [
        f'  <joint name="{name}" type="{kind}">',
        f'    <parent link="{parent}"/>',
        f'    <child link="{child}"/>',
        f'    <origin xyz="{_v(xyz)}" rpy="{_v(rpy)}"/>',
    ]
    if axis is not None:
        out.append(f'    <axis xyz="{_v(axis)}"/>')
    if limit is None and kind == "revolute":
        limit = (-2 * math.pi, 2 * math.pi)
    if limit is not None:
        out.append(
            f'    <limit lower="{_f(limit[0])}" upper="{_f(limit[1])}" effort="100" velocity="10"/>'
        )
    out.append("  </joint>")
    return "\n".join(out)


def robot(name: str, parts: list[str], comment: str) -> str:
    return (
        '<?xml version="1.0"?>\n'
        f"<!-- {comment}\n     Written by tests/data/own/generate.py; SI units. -->\n"
        f'<robot name="{name}">\n' + "\n".join(parts) + "\n</robot>\n"
    )


def _bar(name: str, length: float, mass: float, r: float = 0.008) -> str:
    """A bar along the link's x axis, from its origin to x = length."""
    ixx, iyy, izz = _cyl_inertia(mass, r, length)
    return link(
        name,
        mass,
        (length / 2, 0, 0),
        (izz, ixx, iyy),
        f'<cylinder radius="{_f(r)}" length="{_f(length)}"/>',
        (length / 2, 0, 0),
        (0, math.pi / 2, 0),
    )


# ---------------------------------------------------------------- four-bar
def four_bar_angles(theta: float) -> tuple[float, float]:
    """(coupler angle phi, rocker angle psi) [rad] of the open crank-rocker branch at theta.

    Loop: a e(theta) + b e(phi) = d e(0) + c e(psi) (e(x) = (cos x, sin x)).
    """
    a, b, c, d = (FOUR_BAR[k] for k in "abcd")
    A = np.array([a * math.cos(theta), a * math.sin(theta)])
    D = np.array([d, 0.0])
    AD = D - A
    L = float(np.linalg.norm(AD))
    # the coupler end B: |B - A| = b, |B - D| = c; B above the line A -> D
    x = (b * b - c * c + L * L) / (2 * L)
    h = math.sqrt(b * b - x * x)
    u = AD / L
    B = A + x * u + h * np.array([-u[1], u[0]])
    phi = math.atan2(B[1] - A[1], B[0] - A[0])
    psi = math.atan2(B[1] - D[1], B[0] - D[0])
    return phi, psi


def four_bar() -> tuple[str, str]:
    a, b, c, d = (FOUR_BAR[k] for k in "abcd")
    z = (0, 0, 1)
    parts = [
        link(
            "ground",
            2.0,
            (d / 2, 0, -0.01),
            (0.01, 0.03, 0.04),
            '<box size="0.5 0.04 0.02"/>',
            (d / 2, 0, -0.02),
        ),
        joint("crank", "revolute", "ground", "crank_link", axis=z, limit=(-10.0, 10.0)),
        _bar("crank_link", a, 0.2),
        joint("coupler_joint", "revolute", "crank_link", "coupler", (a, 0, 0.01), axis=z),
        _bar("coupler", b, 0.5),
        joint("coupler_tip_fixed", "fixed", "coupler", "coupler_tip", (b, 0, 0)),
        link("coupler_tip"),
        joint("rocker", "revolute", "ground", "rocker_link", (d, 0, 0.01), axis=z),
        _bar("rocker_link", c, 0.4),
        joint("rocker_pin", "revolute", "rocker_link", "pin", (c, 0, 0), axis=z),
        link("pin", 0.01, inertia=(1e-7, 1e-7, 1e-7)),
    ]
    theta = FOUR_BAR["theta_home"]
    phi, psi = four_bar_angles(theta)
    urdf = robot("four_bar", parts, "Planar crank-rocker four-bar, cut at the coupler-rocker pin.")
    yml = (
        "# pm_pin's own four-bar (tests/data/own/generate.py): the coupler tip is welded\n"
        "# to the pin behind the rocker's last revolute, a planar loop closed as '6d'.\n"
        "closed_loop: [['coupler_tip', 'pin']]\n"
        "type: ['6d']\n"
        "name_mot: ['crank']\n"
        "pm_pin:\n"
        "  home:\n"
        f"    crank: {_f(theta)}\n"
        f"    coupler_joint: {_f(phi - theta)}\n"
        f"    rocker: {_f(psi)}\n"
        f"    rocker_pin: {_f(phi - psi)}\n"
    )
    return urdf, yml


def four_bar_shared() -> tuple[str, str]:
    """The four-bar with every joint named as its child link (URDF allows it), plus a tool.

    The tool hangs from the coupler by a revolute joint ``tool`` that the YAML locks
    (``FIXED``), as CAD exporters write rigid parts: the loader must rebuild the model
    with joint and link names shared.
    """
    a, b, c, d = (FOUR_BAR[k] for k in "abcd")
    z = (0, 0, 1)
    parts = [
        link(
            "ground",
            2.0,
            (d / 2, 0, -0.01),
            (0.01, 0.03, 0.04),
            '<box size="0.5 0.04 0.02"/>',
            (d / 2, 0, -0.02),
        ),
        joint("crank", "revolute", "ground", "crank", axis=z, limit=(-10.0, 10.0)),
        _bar("crank", a, 0.2),
        joint("coupler", "revolute", "crank", "coupler", (a, 0, 0.01), axis=z),
        _bar("coupler", b, 0.5),
        joint("coupler_tip", "fixed", "coupler", "coupler_tip", (b, 0, 0)),
        link("coupler_tip"),
        joint("tool", "revolute", "coupler", "tool", (b / 3, 0.02, 0), (0.3, -0.2, 0.5), (1, 0, 0)),
        link("tool", 0.3, (0.01, 0.02, 0.03), (2e-4, 3e-4, 4e-4), '<sphere radius="0.02"/>'),
        joint("rocker", "revolute", "ground", "rocker", (d, 0, 0.01), axis=z),
        _bar("rocker", c, 0.4),
        joint("pin", "revolute", "rocker", "pin", (c, 0, 0), axis=z),
        link("pin", 0.01, inertia=(1e-7, 1e-7, 1e-7)),
    ]
    theta = FOUR_BAR["theta_home"]
    phi, psi = four_bar_angles(theta)
    urdf = robot(
        "four_bar_shared",
        parts,
        "The four-bar with joints named as their child links, and a tool the YAML locks.",
    )
    yml = (
        "# pm_pin's own four-bar with shared joint and link names (tests/data/own/generate.py):\n"
        "# the revolute 'tool' is locked by joint_type FIXED.\n"
        "closed_loop: [['coupler_tip', 'pin']]\n"
        "type: ['6d']\n"
        "name_mot: ['crank']\n"
        "joint_name: ['tool']\n"
        "joint_type: ['FIXED']\n"
        "pm_pin:\n"
        "  home:\n"
        f"    crank: {_f(theta)}\n"
        f"    coupler: {_f(phi - theta)}\n"
        f"    rocker: {_f(psi)}\n"
        f"    pin: {_f(phi - psi)}\n"
    )
    return urdf, yml


# --------------------------------------------------------------- agile eye
#: Per leg: base axis u, intermediate axis w and platform axis v at home (world frame).
EYE_AXES = [
    ((1, 0, 0), (0, 1, 0), (0, 0, 1)),
    ((0, 1, 0), (0, 0, 1), (1, 0, 0)),
    ((0, 0, 1), (1, 0, 0), (0, 1, 0)),
]


def agile_eye() -> tuple[str, str]:
    r = EYE_RADIUS
    parts = [link("base", 3.0, (0, 0, -0.2), (0.02, 0.02, 0.02), '<sphere radius="0.02"/>')]
    for i, (u, w, v) in enumerate(EYE_AXES, 1):
        u, w, v = (np.array(x, dtype=float) for x in (u, w, v))
        parts += [
            joint(f"act{i}", "revolute", "base", f"prox{i}", axis=u, limit=(-3.0, 3.0)),
            link(
                f"prox{i}",
                0.1,
                r * (u + w) / 2,
                (1e-4, 1e-4, 1e-4),
                '<sphere radius="0.012"/>',
                r * w,
            ),
            joint(f"mid{i}", "revolute", f"prox{i}", f"dist{i}", r * w, axis=w),
            link(
                f"dist{i}",
                0.1,
                r * (v - w) / 2,
                (1e-4, 1e-4, 1e-4),
                '<sphere radius="0.01"/>',
                r * (v - w),
            ),
        ]
        child = "platform" if i == 1 else f"cup{i}"
        parts.append(joint(f"plat{i}", "revolute", f"dist{i}", child, r * (v - w), axis=v))
        if i > 1:
            parts.append(link(f"cup{i}", 0.01, inertia=(1e-7, 1e-7, 1e-7)))
    v1 = np.array(EYE_AXES[0][2], dtype=float)
    parts.append(
        link("platform", 0.3, -r * v1, (5e-4, 5e-4, 5e-4), '<box size="0.06 0.06 0.01"/>', -r * v1)
    )
    parts += [
        joint("platform_centre_fixed", "fixed", "platform", "platform_centre", -r * v1),
        link("platform_centre"),
    ]
    for i in (2, 3):
        v = np.array(EYE_AXES[i - 1][2], dtype=float)
        parts += [
            joint(f"seat{i}_fixed", "fixed", "platform", f"seat{i}", r * (v - v1)),
            link(f"seat{i}"),
        ]
    urdf = robot("agile_eye", parts, "3-RRR spherical wrist (agile eye), 90 deg links.")
    yml = (
        "# pm_pin's own agile eye (tests/data/own/generate.py): every axis passes through\n"
        "# the origin; legs 2 and 3 are welded to the platform behind their last revolute.\n"
        "closed_loop: [['cup2', 'seat2'], ['cup3', 'seat3']]\n"
        "type: ['6d', '6d']\n"
        "name_mot: ['act1', 'act2', 'act3']\n"
    )
    return urdf, yml


# ----------------------------------------------------------------- Stewart
def stewart_points() -> tuple[np.ndarray, np.ndarray]:
    """Base points B_i (world) and platform points P_i (platform frame) [m], (6, 3) each."""
    rb, rp = STEWART["base_radius"], STEWART["platform_radius"]
    B = np.array(
        [
            [rb * math.cos(math.radians(a)), rb * math.sin(math.radians(a)), 0.0]
            for a in STEWART["base_deg"]
        ]
    )
    P = np.array(
        [
            [rp * math.cos(math.radians(a)), rp * math.sin(math.radians(a)), 0.0]
            for a in STEWART["platform_deg"]
        ]
    )
    return B, P


def _frame_along(d: np.ndarray) -> np.ndarray:
    """A rotation whose z axis is the unit vector d."""
    z = d / np.linalg.norm(d)
    x = np.cross((0.0, 1.0, 0.0), z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def stewart() -> tuple[str, str, str]:
    B, P = stewart_points()
    h = STEWART["height"]
    top = P + np.array([0.0, 0.0, h])
    parts = [
        link(
            "base",
            10.0,
            (0, 0, -0.01),
            (0.1, 0.1, 0.2),
            '<cylinder radius="0.28" length="0.02"/>',
            (0, 0, -0.01),
        )
    ]
    R1 = None
    for i in range(6):
        n = i + 1
        d = top[i] - B[i]
        L0 = float(np.linalg.norm(d))
        R = _frame_along(d)
        if n == 1:
            R1 = R
        parts += [
            joint(f"u{n}", "revolute", "base", f"cyl{n}", B[i], _rpy(R), axis=(1, 0, 0)),
            link(
                f"cyl{n}",
                1.0,
                (0, 0, 0.12),
                _cyl_inertia(1.0, 0.02, 0.24),
                '<cylinder radius="0.02" length="0.24"/>',
                (0, 0, 0.12),
            ),
            joint(f"p{n}", "prismatic", f"cyl{n}", f"rod{n}", axis=(0, 0, 1), limit=(-0.1, 0.1)),
            link(
                f"rod{n}",
                0.5,
                (0, 0, L0 - 0.1),
                _cyl_inertia(0.5, 0.012, 0.2),
                '<cylinder radius="0.012" length="0.2"/>',
                (0, 0, L0 - 0.1),
            ),
            joint(f"tip{n}_fixed", "fixed", f"rod{n}", f"tip{n}", (0, 0, L0)),
            link(f"tip{n}"),
        ]
    assert R1 is not None
    parts += [
        joint("s1", "revolute", "tip1", "platform", rpy=_rpy(R1.T), axis=(1, 0, 0)),
        link(
            "platform",
            4.0,
            -P[0],
            (0.03, 0.03, 0.05),
            '<cylinder radius="0.17" length="0.02"/>',
            -P[0],
        ),
        joint("platform_centre_fixed", "fixed", "platform", "platform_centre", -P[0]),
        link("platform_centre"),
    ]
    for i in range(1, 6):
        parts += [
            joint(f"anchor{i + 1}_fixed", "fixed", "platform", f"anchor{i + 1}", P[i] - P[0]),
            link(f"anchor{i + 1}"),
        ]
    urdf = robot("stewart", parts, "6-UPS Stewart platform; the platform hangs on leg 1's ball.")
    common = (
        "closed_loop: [" + ", ".join(f"['tip{n}', 'anchor{n}']" for n in range(2, 7)) + "]\n"
        "type: [" + ", ".join(["'3d'"] * 5) + "]\n"
        "name_mot: [" + ", ".join(f"'p{n}'" for n in range(1, 7)) + "]\n"
    )
    names = "joint_name: [" + ", ".join(f"'u{n}'" for n in range(1, 7)) + ", 's1']\n"
    ups = (
        "# pm_pin's own 6-UPS Stewart platform (tests/data/own/generate.py): the URDF writes\n"
        "# the U joints and leg 1's ball as revolutes; the YAML makes them what they are.\n"
        + common
        + names
        + "joint_type: ["
        + ", ".join(["'UJOINT_XY'"] * 6)
        + ", 'SPHERICAL']\n"
    )
    sps = (
        "# The same Stewart URDF with ball joints at the base (6-SPS): each leg can spin\n"
        "# about its own axis, six idle DOF (tests/data/own/generate.py).\n"
        + common
        + names
        + "joint_type: ["
        + ", ".join(["'SPHERICAL'"] * 7)
        + "]\n"
    )
    return urdf, ups, sps


def files() -> dict[str, str]:
    """File name -> text of every file this script writes."""
    fb_urdf, fb_yaml = four_bar()
    eye_urdf, eye_yaml = agile_eye()
    st_urdf, st_ups, st_sps = stewart()
    sh_urdf, sh_yaml = four_bar_shared()
    return {
        "four_bar/robot.urdf": fb_urdf,
        "four_bar/robot.yaml": fb_yaml,
        "four_bar_shared/robot.urdf": sh_urdf,
        "four_bar_shared/robot.yaml": sh_yaml,
        "agile_eye/robot.urdf": eye_urdf,
        "agile_eye/robot.yaml": eye_yaml,
        "stewart/robot.urdf": st_urdf,
        "stewart/robot.yaml": st_ups,
        "stewart/stewart_sps.yaml": st_sps,
    }


def main() -> None:
    for name, text in files().items():
        path = HERE / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
        print(f"wrote {path.relative_to(HERE)}")


if __name__ == "__main__":
    main()
