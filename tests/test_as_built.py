"""As-built parameters: a machine whose anchors, rails, rods, centre and slider zeros
are off the design, through every layer that takes parameters.

The closed form is checked against two other paths that share none of its code:
the Pinocchio model loaded from the as-built URDF (closed-loop IK and FK solved on
the closures) and the C kinematics of the LinuxCNC component compiled with gcc.
"""

from __future__ import annotations

import math
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

import pm_pin
from pm_pin import MechanismParams
from pm_pin.errors import InvalidParameters
from pm_pin.psus import ckernel
from pm_pin.psus.geometry import rail_frame, tilted_direction
from pm_pin.rotations import angle_between, euler_xyz, rotation_xyz, tilt_torsion


def as_built(rng: np.random.Generator, scale: float = 1.0) -> MechanismParams:
    """A random machine as built, within a few tenths of a mm and of a degree."""
    mm, deg = 1e-3 * scale, math.radians(1.0) * scale
    return MechanismParams(
        b_offset=tuple(map(tuple, rng.uniform(-0.5, 0.5, (3, 3)) * mm)),
        rail_tilt=tuple(map(tuple, rng.uniform(-0.3, 0.3, (3, 2)) * deg)),
        a_offset=tuple(map(tuple, rng.uniform(-0.5, 0.5, (3, 3)) * mm)),
        rod_length_offset=tuple(rng.uniform(-0.2, 0.2, 3) * mm),
        center_offset=tuple(rng.uniform(-0.5, 0.5, 3) * mm),
        slider_zero_offset=tuple(rng.uniform(-0.5, 0.5, 3) * mm),
    )


def _poses(rng: np.random.Generator, n: int, tilt_deg: float = 15.0) -> np.ndarray:
    return tilt_torsion(
        rng.uniform(0, 2 * np.pi, n),
        np.radians(rng.uniform(0, tilt_deg, n)),
        np.radians(rng.uniform(-8, 20, n)),
    )


# ------------------------------------------------------------------ parameters
def test_as_built_files_round_trip_exactly(tmp_path: Path, rng: np.random.Generator) -> None:
    keys = (
        "b_offset",
        "rail_tilt",
        "a_offset",
        "rod_length_offset",
        "center_offset",
        "slider_zero_offset",
    )
    for k in range(5):
        p = as_built(rng)  # arbitrary doubles: some have no exact value in mm or deg
        path = tmp_path / f"p{k}.toml"
        p.save(path)
        q = MechanismParams.load(path)
        assert q == p and q.as_built
        text = path.read_text()
        assert all(re.search(rf"^{key}_(mm|m|deg|rad) = ", text, re.M) for key in keys)
    assert p.nominal() == MechanismParams()
    # values given in mm and deg (as a calibration writes them) stay in mm and deg
    r = MechanismParams.from_mm(
        b_offset=[[0.1, -0.25, 0.0]] * 3,
        rail_tilt=[[0.12, -0.3]] * 3,
        rod_length_offset=[0.2, 0.0, -0.15],
        slider_zero_offset=[0.31, -0.42, 0.05],
    )
    r.save(tmp_path / "mm.toml")
    text = (tmp_path / "mm.toml").read_text()
    assert "b_offset_mm = " in text and "rail_tilt_deg = " in text and "_rad" not in text
    assert "0.31," in text  # the numbers a person wrote
    assert MechanismParams.load(tmp_path / "mm.toml") == r


def test_design_files_stay_as_they_were(tmp_path: Path) -> None:
    # a file of the design, as every earlier pm_pin wrote it, reads as the design and
    # saves back to the same text: no as-built key appears
    path = tmp_path / "design.toml"
    MechanismParams().save(path)
    text = path.read_text()
    assert "offset" not in text and "tilt" not in text
    p = MechanismParams.load(path)
    assert p == MechanismParams() and not p.as_built
    p.save(tmp_path / "again.toml")
    assert (tmp_path / "again.toml").read_text() == text
    # an old hand-written file with a few keys
    (tmp_path / "old.toml").write_text("[mechanism]\nL_mm = 281.0\nd_angles_deg = [168, 288, 48]\n")
    assert MechanismParams.load(tmp_path / "old.toml").L == 0.281


@pytest.mark.parametrize(
    ("text", "key", "reason"),
    [
        ("b_offset_mm = [0.1, 0.2, 0.3]", "b_offset_mm", "3 x 3 numbers"),
        ("rail_tilt_deg = [[0.1, 0.2, 0.3], [0, 0], [0, 0]]", "rail_tilt_deg", "3 x 2"),
        ("rod_length_offset = [0.1, 0.2, 0.3]", "rod_length_offset", "needs a unit"),
        ("center_offset_mm = [60.0, 0, 0]", "center_offset", "more than 50 mm"),
        ("rail_tilt_rad = [[0.5, 0], [0, 0], [0, 0]]", "rail_tilt", "more than 20 deg"),
        ("slider_zero_offset_mm = ['a', 0, 0]", "slider_zero_offset_mm", "numbers"),
    ],
)
def test_bad_as_built_keys_are_named(tmp_path: Path, text: str, key: str, reason: str) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(f"[mechanism]\n{text}\n")
    with pytest.raises(InvalidParameters, match=reason) as exc:
        MechanismParams.load(path)
    assert key in str(exc.value) and str(path) in str(exc.value)


def test_rail_directions_stay_unit_vectors() -> None:
    g = MechanismParams().geometry
    for u0 in g.rail_unit:
        side, lift = rail_frame(u0)
        frame = np.stack([u0, side, lift])
        assert np.allclose(frame @ frame.T, np.eye(3), atol=1e-15)
        assert abs(side[2]) < 1e-15  # side is horizontal
        for t1, t2 in ((0.01, -0.02), (0.3, 0.2), (-0.1, 0.3)):
            u = tilted_direction(u0, t1, t2)
            assert abs(np.linalg.norm(u) - 1.0) < 1e-15
            # the angles are what they say: lift from the side plane, side within it
            assert math.asin(float(u @ lift)) == pytest.approx(t2, abs=1e-14)
            assert math.atan2(float(u @ side), float(u @ u0)) == pytest.approx(t1, abs=1e-14)


# --------------------------------------------------------------- closed form
def test_closed_form_agrees_with_pinocchio_on_the_as_built_urdf(rng: np.random.Generator) -> None:
    p = as_built(rng, scale=4.0)  # larger than a real machine's errors: a sharper test
    mech = pm_pin.Mechanism(p)
    assert abs(mech.kinematics._nu) > 1e-3, "the anchors should not be coplanar with O1"
    cm = mech.pinocchio()
    R = _poses(rng, 12)
    s = mech.ik(R)
    for k in range(len(R)):
        q = cm.ik(R[k])
        assert np.abs(cm.travels(q) - s[k]).max() < 1e-10
        qf = cm.fk_travels(s[k], guess=q)
        assert angle_between(cm.platform_rotation(qf), R[k]) < 1e-10
    # the rods have their own lengths and the centre joint sits where it was built
    g = mech.geometry
    A = g.platform_points(R)
    C = g.slider_points(s)
    assert np.abs(np.linalg.norm(A - C, axis=-1) - g.rod_lengths).max() < 1e-12
    assert np.allclose(g.rod_lengths, p.L + np.array(p.rod_length_offset), rtol=0, atol=1e-15)


def test_every_assembly_mode_with_non_coplanar_anchors(rng: np.random.Generator) -> None:
    mech = pm_pin.Mechanism(as_built(rng, scale=4.0))
    R = _poses(rng, 40, tilt_deg=25.0)
    s, ok = mech.ik(R, on_unreachable="mask")
    assert ok.sum() > 20
    for Rk, sk in zip(R[ok], s[ok], strict=True):
        modes = mech.fk_all(sk)
        assert min(angle_between(Rk, m.R) for m in modes) < 1e-10
        assert all(m.residual_m < 1e-12 for m in modes)
        assert sum(m.home_mode for m in modes) >= 1


# ------------------------------------------------------------ C kinematics
_MAIN = r"""
#include <stdio.h>
int main(void)
{
    double abc[3], q[3], back[3];
    int leg, it, code;
    while (scanf("%lf %lf %lf", &abc[0], &abc[1], &abc[2]) == 3) {
        q[0] = q[1] = q[2] = 0.0;
        back[0] = back[1] = back[2] = 0.0;
        code = pmk_ik_deg(abc, q, &leg);
        if (code == 0)
            code = pmk_fk_deg(q, back, &it);
        printf("%d %.17g %.17g %.17g %.17g %.17g %.17g\n", code, q[0], q[1], q[2], back[0],
               back[1], back[2]);
    }
    return 0;
}
"""


@pytest.mark.integration
def test_c_kinematics_commands_the_as_built_joints(
    tmp_path: Path, rng: np.random.Generator
) -> None:
    gcc = shutil.which("gcc")
    if gcc is None:
        pytest.skip("gcc is not installed")
    p = as_built(rng, scale=2.0)
    mech = pm_pin.Mechanism(p)
    src = tmp_path / "k.c"
    src.write_text("#include <math.h>\n" + ckernel.kinematics_c_source(p) + _MAIN)
    flags = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic"]
    subprocess.run([gcc, *flags, "-o", str(tmp_path / "k"), str(src), "-lm"], check=True)
    R = _poses(rng, 200)
    abc = np.degrees(euler_xyz(R))
    text = "".join(f"{a!r} {b!r} {c!r}\n" for a, b, c in abc.tolist())
    out = subprocess.run(
        [str(tmp_path / "k")], input=text, capture_output=True, text=True, check=True
    ).stdout
    rows = np.array([[float(v) for v in line.split()] for line in out.splitlines()])
    s, ok = mech.ik(R, on_unreachable="mask")
    assert ok.sum() > 150 and np.all(rows[ok, 0] == 0)
    joints = (s[ok] - np.array(p.slider_zero_offset)) * 1e3
    assert np.abs(rows[ok, 1:4] - joints).max() < 1e-9  # joints = travels - zero offsets
    assert np.abs(rows[ok, 4:7] - abc[ok]).max() < 1e-9  # and back: FK from the joints
    assert np.abs(np.array(p.slider_zero_offset)).max() > 1e-4, "the offsets must matter"


def test_linuxcnc_limits_are_joints_of_the_as_built_machine(rng: np.random.Generator) -> None:
    from pm_pin.export import linuxcnc as lcnc

    p = as_built(rng)
    mech = pm_pin.Mechanism(p)
    lim = lcnc.machine_limits(p)
    z = np.array(p.slider_zero_offset) * 1e3
    assert np.array(lim.joint_home_mm) == pytest.approx(mech.ik(np.eye(3)) * 1e3 - z, abs=1e-12)
    rail = mech.geometry.rail_length * 1e3
    assert np.array(lim.joint_min_mm) == pytest.approx(1.0 - z, abs=1e-12)
    assert np.array(lim.joint_max_mm) == pytest.approx(rail - 1.0 - z, abs=1e-12)
    ini = lcnc.ini_source(p, lcnc.Drive(), lim)
    assert "zero offset" in ini and "As built" in ini


def test_mjcf_of_the_as_built_machine_closes_and_moves_as_built(
    rng: np.random.Generator,
) -> None:
    pytest.importorskip("mujoco")
    from pm_pin.export.mujoco_engine import (
        KINEMATIC_TOL_NEWTON,
        MujocoMechanism,
        kinematic_cross_check,
    )

    p = as_built(rng, scale=4.0)
    eng = MujocoMechanism(p)
    assert np.max(np.abs(eng.closure_residual())) < 1e-11  # qpos0 is assembled
    mech = pm_pin.Mechanism(p)
    assert np.allclose(eng.travels(), mech.ik(np.eye(3)), atol=1e-12)
    kc = kinematic_cross_check(mech, "xyz", samples=5, method="newton")
    assert kc.max_error < KINEMATIC_TOL_NEWTON


def test_rotation_of_the_design_is_unchanged_by_zero_offsets() -> None:
    # the design written as an as-built set with every deviation zero is the design
    p = MechanismParams(b_offset=((0.0, 0.0, 0.0),) * 3, rail_tilt=((0.0, 0.0),) * 3)
    assert p == MechanismParams() and not p.as_built
    R = rotation_xyz(0.1, -0.05, 0.08)
    assert np.array_equal(pm_pin.Mechanism(p).ik(R), pm_pin.Mechanism().ik(R))
