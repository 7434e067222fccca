"""The generated LinuxCNC configuration: its files, its C kinematics, and a headless run.

Three layers:

1. The generator (pure Python): INI and HAL contents, full-precision numbers,
   a safe axis box, speed limits that keep the joints within the step rate.
2. The C kinematics compiled with gcc into a host test harness (the same text
   that goes into the ``.comp``) and compared with pm_pin's Python kinematics
   to 1e-9 mm / 1e-9 deg over hundreds of poses, errors included.
3. An end-to-end run of real LinuxCNC 2.9 (Debian ``linuxcnc-uspace``): the
   component is built with ``halcompile --install``, LinuxCNC starts with a
   script as its display (:mod:`pm_pin.export.linuxcnc_driver`) that homes, runs MDI
   moves and a G1 program, then tries a pose outside the workspace.

The end-to-end run (:mod:`linuxcnc_harness`) needs root, a lock and a
system user; see that module. Set ``PM_PIN_REQUIRE_LINUXCNC=1`` (CI does) to
turn the skips for a missing LinuxCNC, gcc or root into failures.
"""

from __future__ import annotations

import configparser
import contextlib
import ctypes
import dataclasses
import math
import re
import shutil
import subprocess
from pathlib import Path
from typing import Any

import linuxcnc_harness as harness_mod
import numpy as np
import pytest
from linuxcnc_harness import COMP, rows, run_linuxcnc
from linuxcnc_harness import skip_or_fail as _skip_or_fail

import pm_pin
from pm_pin.drive import Drive, StepGenerator
from pm_pin.errors import ConvergenceError, InvalidParameters, NotAssemblable
from pm_pin.export import linuxcnc as lcnc
from pm_pin.export import linuxcnc_driver
from pm_pin.psus import ckernel
from pm_pin.psus.closed_form import LegStatus
from pm_pin.rotations import (
    euler_xyz,
    exp_so3,
    rotation_x,
    rotation_xyz,
    rotation_y,
    tilt_torsion,
)

# real LinuxCNC 2.9 runs the exported machine
pytestmark = pytest.mark.integration

TOL_MM = 1e-9
TOL_DEG = 1e-9
FK_MAX_ITER = ckernel.FK_MAX_ITERATIONS
CODES = ckernel.ERROR_CODES
IK_CODE = {
    LegStatus.ROD_TOO_SHORT: CODES["IK_ROD_TOO_SHORT"],
    LegStatus.BEFORE_RAIL_START: CODES["IK_BEFORE_RAIL_START"],
    LegStatus.BEYOND_RAIL_END: CODES["IK_BEYOND_RAIL_END"],
}


def _read_ini(path: Path) -> configparser.ConfigParser:
    ini = configparser.ConfigParser(
        comment_prefixes=("#", ";"), inline_comment_prefixes=None, interpolation=None
    )
    ini.optionxform = str  # type: ignore[assignment,method-assign]
    ini.read(path)
    return ini


def _deg_pose(angles_deg: np.ndarray) -> np.ndarray:
    a = np.radians(np.asarray(angles_deg, dtype=float))
    return rotation_xyz(a[..., 0], a[..., 1], a[..., 2])


# =================================================================== generator
@pytest.fixture(scope="module")
def config(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[Path]]:
    out = tmp_path_factory.mktemp("lcnc_config")
    return out, lcnc.write_linuxcnc_config(out)


def test_files_written(config: tuple[Path, list[Path]]) -> None:
    out, paths = config
    names = sorted(p.name for p in paths)
    assert names == sorted(
        ["pm_pin.ini", "pm_pin.hal", "pmpinkins.comp", "pm_pin.tbl", "pm_pin.var", "paper_xyz.ngc"]
    )
    assert all(p.parent == out and p.stat().st_size >= 0 for p in paths)
    assert not list(out.glob(".*.tmp")), "atomic writes left a temporary file"


def test_ini_numbers_come_from_the_models(config: tuple[Path, list[Path]], mech: Any) -> None:
    out, _ = config
    ini = _read_ini(out / "pm_pin.ini")
    drive = Drive()
    assert ini["KINS"]["KINEMATICS"] == "pmpinkins"
    assert ini["KINS"]["JOINTS"] == "3"
    assert ini["TRAJ"]["COORDINATES"].split() == ["A", "B", "C"]
    assert ini["TRAJ"]["LINEAR_UNITS"] == "mm" and ini["TRAJ"]["ANGULAR_UNITS"] == "degree"
    assert int(ini["EMCMOT"]["BASE_PERIOD"]) == drive.stepgen.base_period_ns
    home = mech.ik(np.eye(3)) * 1e3
    rail = mech.geometry.rail_length * 1e3
    v_step = drive.stepgen.max_step_rate / drive.steps_per_mm
    for i in range(3):
        j = ini[f"JOINT_{i}"]
        assert float(j["SCALE"]) == drive.steps_per_mm
        # the home position is written exactly (it is what homing sets)
        assert float(j["HOME"]) == home[i] and float(j["HOME_OFFSET"]) == home[i]
        assert float(j["HOME_SEARCH_VEL"]) == 0.0
        assert 0.0 < float(j["MIN_LIMIT"]) < home[i] < float(j["MAX_LIMIT"]) < rail[i]
        assert float(j["MAX_VELOCITY"]) <= float(j["STEPGEN_MAXVEL"]) <= v_step
        assert float(j["MAX_ACCELERATION"]) < float(j["STEPGEN_MAXACCEL"])
    for letter in "ABC":
        a = ini[f"AXIS_{letter}"]
        assert float(a["MIN_LIMIT"]) < 0.0 < float(a["MAX_LIMIT"])
        assert float(a["MAX_VELOCITY"]) > 0.0 and float(a["MAX_ACCELERATION"]) > 0.0


def test_hal_closes_the_loop_on_stepgen_feedback(config: tuple[Path, list[Path]]) -> None:
    out, _ = config
    hal = (out / "pm_pin.hal").read_text()
    assert "loadrt [KINS]KINEMATICS" in hal
    assert "loadrt stepgen step_type=0,0,0" in hal
    for i in range(3):
        assert re.search(rf"stepgen\.{i}\.position-fb => joint\.{i}\.motor-pos-fb", hal)
        assert re.search(rf"joint\.{i}\.motor-pos-cmd => stepgen\.{i}\.position-cmd", hal)
        assert f"setp stepgen.{i}.position-scale [JOINT_{i}]SCALE" in hal


def test_further_hal_files_follow_the_generated_one(tmp_path: Path) -> None:
    lcnc.write_linuxcnc_config(tmp_path, halfiles=["pinout.hal", "sampler.hal"])
    text = (tmp_path / "pm_pin.ini").read_text()
    hal = text[text.index("[HAL]") : text.index("[KINS]")]
    files = re.findall(r"^HALFILE = (\S+)$", hal, re.M)
    assert files == ["pm_pin.hal", "pinout.hal", "sampler.hal"]
    with pytest.raises(ValueError, match="HAL file"):
        lcnc.write_linuxcnc_config(tmp_path, halfiles=["a.hal\nDISPLAY = x"])


def test_sampler_records_every_pin_once_in_its_own_column() -> None:
    text = linuxcnc_driver.sampler_hal_source("pmpinkins", depth=64)
    cfg = re.search(r"loadrt sampler depth=64 cfg=(\w+)", text).group(1)  # type: ignore[union-attr]
    widths = sum(w for _, w in linuxcnc_driver.ROW_FIELDS) - 1  # less the cycle number
    assert len(cfg) == widths + 1 <= 21  # and the mark; LinuxCNC's HAL_STREAM_MAX_PINS
    nets = re.findall(r"^net (\S+) (\S+)? ?=> sampler\.0\.pin\.(\d+)$", text, re.M)
    assert [int(col) for *_, col in nets] == list(range(len(cfg)))
    sources = [src for _, src, _ in nets]
    assert sources[-1] == "" and len(set(sources[:-1])) == len(cfg) - 1
    assert {"joint.2.pos-fb", "axis.c.pos-cmd", "pmpinkins.fk-joint-2", "pmpinkins.fk-c"} <= set(
        sources
    )
    assert text.index("loadrt sampler") < text.index("addf sampler.0 servo-thread")


def test_non_realtime_following_error_is_the_joint_speed_times_the_stall() -> None:
    lim = lcnc.machine_limits()
    assert lcnc.non_realtime_ferror_mm(lim) == pytest.approx(80.0)  # 80 mm/s for 1 s
    assert lcnc.non_realtime_ferror_mm(lim, stall_s=0.25) == pytest.approx(20.0)
    with pytest.raises(ValueError, match="stall_s"):
        lcnc.non_realtime_ferror_mm(lim, stall_s=0.0)
    # the export keeps the tight limits of a realtime host
    ini = lcnc.ini_source(pm_pin.MechanismParams(), Drive(), lim)
    assert "FERROR = 1.0\n" in ini and "MIN_FERROR = 0.25\n" in ini


def test_comp_carries_the_geometry_at_full_precision(mech: Any) -> None:
    text = lcnc.comp_source()
    g = mech.geometry
    assert text.startswith('component pmpinkins "')
    for sym in ("kinematicsForward", "kinematicsInverse", "kinematicsType"):
        assert f"EXPORT_SYMBOL({sym});" in text
    assert "KINEMATICS_BOTH" in text and "KINS_NOT_SWITCHABLE" in text
    L = re.search(r"\.L = \{([^}]+)\}", text).group(1)  # type: ignore[union-attr]
    assert [float(v) for v in L.split(",")] == (g.rod_lengths * 1e3).tolist()
    rail = re.search(r"\.rail = \{([^}]+)\}", text).group(1)  # type: ignore[union-attr]
    assert [float(v) for v in rail.split(",")] == (g.rail_length * 1e3).tolist()


def test_comp_compiles_with_halcompile(tmp_path: Path) -> None:
    # no root needed: --compile builds the module in place without installing it
    if shutil.which("halcompile") is None:
        _skip_or_fail("halcompile is not installed (apt-get install linuxcnc-uspace-dev)")
    (tmp_path / "pmpinkins.comp").write_text(lcnc.comp_source())
    run = subprocess.run(
        ["halcompile", "--compile", "pmpinkins.comp"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=180,
    )
    assert run.returncode == 0, run.stdout + run.stderr
    assert (tmp_path / "pmpinkins.so").exists()


def test_var_file_is_kept_on_regeneration(tmp_path: Path) -> None:
    lcnc.write_linuxcnc_config(tmp_path)
    (tmp_path / "pm_pin.var").write_text("5220\t1.0\n")
    paths = lcnc.write_linuxcnc_config(tmp_path)
    assert (tmp_path / "pm_pin.var").read_text() == "5220\t1.0\n"
    assert tmp_path / "pm_pin.var" not in paths


def test_bad_names_and_display_are_refused(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="component name"):
        lcnc.write_linuxcnc_config(tmp_path, name="Bad-Name")
    with pytest.raises(ValueError, match="display"):
        lcnc.write_linuxcnc_config(tmp_path, display="axis\nDISPLAY = x")


def test_home_that_is_not_safe_is_refused() -> None:
    # The paper's home has a type II condition of about 5.2: below that bound
    # no box exists, which is how a geometry singular at home is caught before
    # it leaves LinuxCNC's A/B/C feedback stuck.
    with pytest.raises(InvalidParameters, match="home pose is not safe"):
        lcnc.axis_box(max_condition=4.0)


def test_servo_period_is_whole_base_periods() -> None:
    base = Drive().stepgen.base_period_ns
    for bad in (base // 2, 20 * base + 1):
        with pytest.raises(ValueError, match="whole multiple of the base period"):
            lcnc.machine_limits(servo_period_ns=bad)
    assert lcnc.machine_limits(servo_period_ns=20 * base).servo_period_ns == 20 * base


@pytest.mark.parametrize(
    ("rod_mm", "margin_mm"),
    [(224.0, 20.0), (364.0, 2.0)],  # home travel 194.5 mm (rail 212.4 mm), and 1.19 mm
    ids=["home-above-the-upper-joint-limit", "home-below-the-lower-joint-limit"],
)
def test_home_outside_the_joint_limits_is_refused(rod_mm: float, margin_mm: float) -> None:
    p = dataclasses.replace(pm_pin.MechanismParams(), L=rod_mm * 1e-3)
    with pytest.raises(InvalidParameters, match="outside the joint limits"):
        lcnc.machine_limits(p, rail_margin_mm=margin_mm)
    if rod_mm < 280.0:  # with a margin the home clears, the short-rod machine runs
        lim = lcnc.machine_limits(p, rail_margin_mm=0.5)
        assert np.all(np.array(lim.joint_home_mm) < np.array(lim.joint_max_mm))
        home_mm = pm_pin.Mechanism(p).ik(np.eye(3)) * 1e3
        assert np.allclose(lim.joint_home_mm, home_mm, rtol=0.0, atol=1e-9)


def test_axis_box_is_safe_inside(mech: Any, rng: np.random.Generator) -> None:
    lim = lcnc.machine_limits()
    lo, hi = np.array(lim.axis_min_deg), np.array(lim.axis_max_deg)
    assert np.all(hi - lo >= 15.0), f"box too small to be useful: {lo} .. {hi}"
    x = rng.uniform(lo, hi, size=(20000, 3))
    R = _deg_pose(x)
    s, valid = mech.ik(R, on_unreachable="mask")
    assert np.all(valid)
    smm = s * 1e3
    assert np.all(smm >= np.array(lim.joint_min_mm)) and np.all(smm <= np.array(lim.joint_max_mm))
    rep = mech.singularity_report(R, s)
    assert np.all(rep.det_sign == mech.kinematics.home_det_sign)
    assert rep.type2_condition.max() <= lim.max_condition
    assert rep.type1_condition.max() <= lim.max_condition
    # the type II singularity at zero tilt, C of about -13.5 deg, is outside the box
    assert lo[2] > -13.0


def test_axis_speed_limits_keep_joints_within_the_step_rate(
    mech: Any, rng: np.random.Generator
) -> None:
    lim = lcnc.machine_limits()
    lo, hi = np.array(lim.axis_min_deg), np.array(lim.axis_max_deg)
    n = 4000
    x = rng.uniform(lo + 0.5, hi - 0.5, size=(n, 3))
    # every axis at its speed limit (the worst case is a corner of the cube)
    v = lim.axis_max_velocity * rng.choice([-1.0, 1.0], size=(n, 3))
    a = lim.axis_max_acceleration * rng.choice([-1.0, 1.0], size=(n, 3))
    h = 1e-3  # [s]
    s = [mech.ik(_deg_pose(x + v * t + 0.5 * a * t * t)) * 1e3 for t in (-h, 0.0, h)]
    rate = np.abs(s[2] - s[0]) / (2 * h)
    accel = np.abs(s[2] - 2 * s[1] + s[0]) / h**2
    assert rate.max() <= lim.joint_max_velocity * (1 + 1e-6)
    assert accel.max() <= lim.joint_max_acceleration * (1 + 1e-3)
    # and the bound is not absurdly loose
    assert rate.max() >= 0.3 * lim.joint_max_velocity


def test_machine_limits_by_hand() -> None:
    lim = lcnc.machine_limits()
    # 200 full steps x 8 / 8 mm = 200 steps/mm; steplen + stepspace = 2 x 25 us: 20 000 /s
    assert lim.scale == 200.0 and lim.max_step_rate == 20_000.0
    assert lim.joint_max_velocity == pytest.approx(0.8 * 20_000 / 200)  # 80 mm/s
    assert lim.stepgen_max_velocity == pytest.approx(1.1 * 80.0)
    assert lim.joint_max_acceleration == pytest.approx(80.0 / 0.1)  # full speed in 0.1 s
    box = ((-5.0, -5.0, -5.0), (5.0, 5.0, 5.0))
    full = lcnc.machine_limits(velocity_fraction=1.0, axis_limits_deg=box)
    assert full.stepgen_max_velocity == pytest.approx(100.0)  # never above the step rate
    acc = lcnc.machine_limits(drive=Drive(stepgen=StepGenerator(maxaccel=2.5)), axis_limits_deg=box)
    assert acc.joint_max_acceleration == pytest.approx(2500.0)  # 2.5 m/s^2 in mm/s^2


def _euler_rates(th: np.ndarray) -> np.ndarray:
    """E with omega = E d(A, B, C)/dt for R = Rx(A) Ry(B) Rz(C): columns e_x, Rx e_y, Rx Ry e_z."""
    Rx = rotation_x(th[0])
    Rxy = Rx @ rotation_y(th[1])
    return np.stack([np.array([1.0, 0.0, 0.0]), Rx[:, 1], Rxy[:, 2]], axis=1)


def test_joint_rate_bounds_from_the_analytic_jacobian(mech: Any) -> None:
    # G = max_i sum_k |ds_i/dth_k| and C2 = max_i sum_kl |d2s_i/dth_k dth_l| over the
    # 9 x 9 x 9 grid of the box [mm/deg, mm/deg^2]: ds/dth = J E (the closed-form Jacobian
    # and the Euler-rate map), the second derivatives by central differences of it.
    lo, hi = (-5.0, -4.0, -3.0), (6.0, 5.0, 9.0)
    lim = lcnc.machine_limits(axis_limits_deg=(lo, hi))
    axes = [np.linspace(lo[k], hi[k], 9) for k in range(3)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)

    def ds_dth(a_deg: np.ndarray) -> np.ndarray:
        th = np.radians(a_deg)
        return mech.jacobian(rotation_xyz(*th)) @ _euler_rates(th) * 1e3 * math.pi / 180

    gain = curvature = 0.0
    h = 1e-3  # [deg]
    for a in grid:
        gain = max(gain, float(np.max(np.sum(np.abs(ds_dth(a)), axis=1))))
        hess = np.stack(
            [(ds_dth(a + h * e) - ds_dth(a - h * e)) / (2 * h) for e in np.eye(3)], axis=-1
        )  # (joint, k, l)
        curvature = max(curvature, float(np.max(np.sum(np.abs(hess), axis=(1, 2)))))
    assert lim.joint_rate_gain == pytest.approx(gain, rel=1e-6)
    assert lim.joint_rate_curvature == pytest.approx(curvature, rel=2e-3)
    # |ds/dt| <= G v and |d2s/dt2| <= G a + C2 v^2 for axis speeds v and accelerations a
    v = lim.joint_max_velocity / gain
    if curvature * v**2 > 0.5 * lim.joint_max_acceleration:
        v = math.sqrt(0.5 * lim.joint_max_acceleration / curvature)
    assert lim.axis_max_velocity == pytest.approx(v, rel=2e-3)
    a = (lim.joint_max_acceleration - curvature * v**2) / gain
    assert lim.axis_max_acceleration == pytest.approx(a, rel=2e-3)


def test_axis_box_of_the_papers_geometry() -> None:
    # as the module docstring publishes it: A in [-11, 10], B in [-9, 10], C in [-8, 29] deg
    lim = lcnc.machine_limits()
    assert lim.axis_min_deg == (-11.0, -9.0, -8.0)
    assert lim.axis_max_deg == (10.0, 10.0, 29.0)


# ============================================================ C harness (gcc)
_HARNESS_MAIN = r"""
#include <stdio.h>
/* Commands on stdin, one per line; answers on stdout, one per line:
 *   ik A B C               -> code leg s0 s1 s2
 *   fk s0 s1 s2 A B C      -> code iterations A B C      (pmk_fk_deg)
 *   fn s0 s1 s2 A B C      -> code iterations            (no retry)
 *   fm s0 s1 s2 A B C      -> code iterations R00 .. R22 (no retry, the matrix)
 */
int main(void)
{
    char op[4];
    while (scanf("%3s", op) == 1) {
        if (op[0] == 'i') {
            double abc[3], s[3] = {0.0, 0.0, 0.0};
            int leg = -9, code;
            if (scanf("%lf %lf %lf", &abc[0], &abc[1], &abc[2]) != 3) return 2;
            code = pmk_ik_deg(abc, s, &leg);
            printf("%d %d %.17g %.17g %.17g\n", code, leg, s[0], s[1], s[2]);
        } else {
            double s[3], abc[3], R[9];
            int it = -1, code;
            if (scanf("%lf %lf %lf", &s[0], &s[1], &s[2]) != 3) return 2;
            if (scanf("%lf %lf %lf", &abc[0], &abc[1], &abc[2]) != 3) return 2;
            if (op[1] == 'k') {
                code = pmk_fk_deg(s, abc, &it);
                printf("%d %d %.17g %.17g %.17g\n", code, it, abc[0], abc[1], abc[2]);
            } else {
                const double deg = 3.14159265358979323846 / 180.0;
                pmc_psus_rotation_xyz(abc[0] * deg, abc[1] * deg, abc[2] * deg, R);
                code = pmc_psus_fk_working_mode(&pmk_geometry, s, R, &it);
                if (op[1] == 'm')
                    printf("%d %d %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g\n",
                           code, it, R[0], R[1], R[2], R[3], R[4], R[5], R[6], R[7], R[8]);
                else
                    printf("%d %d\n", code, it);
            }
        }
    }
    return 0;
}
"""


class Harness:
    """The generated C kinematics compiled for the host, driven through a pipe."""

    def __init__(self, exe: Path) -> None:
        self.exe = exe

    def run(self, lines: list[str]) -> list[list[float]]:
        out = subprocess.run(
            [str(self.exe)],
            input="".join(line + "\n" for line in lines),
            capture_output=True,
            text=True,
            timeout=60,
            check=True,
        ).stdout.splitlines()
        assert len(out) == len(lines)
        return [[float(v) for v in line.split()] for line in out]

    def ik(self, angles_deg: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        rows = self.run([f"ik {a!r} {b!r} {c!r}" for a, b, c in np.asarray(angles_deg).tolist()])
        arr = np.array(rows)
        return arr[:, 0].astype(int), arr[:, 1].astype(int), arr[:, 2:]

    def fk(
        self, s_mm: np.ndarray, guess_deg: np.ndarray, retry: bool = True
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        op = "fk" if retry else "fn"
        lines = [
            f"{op} " + " ".join(repr(float(v)) for v in (*s, *g))
            for s, g in zip(np.asarray(s_mm), np.asarray(guess_deg), strict=True)
        ]
        arr = np.array(self.run(lines))
        angles = arr[:, 2:] if retry else np.full((len(arr), 3), np.nan)
        return arr[:, 0].astype(int), arr[:, 1].astype(int), angles

    def fk_matrix(
        self, s_mm: np.ndarray, guess_deg: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Newton in the working mode without the retry: codes, iterations, matrices (N, 3, 3)."""
        lines = [
            "fm " + " ".join(repr(float(v)) for v in (*s, *g))
            for s, g in zip(np.asarray(s_mm), np.asarray(guess_deg), strict=True)
        ]
        arr = np.array(self.run(lines))
        return arr[:, 0].astype(int), arr[:, 1].astype(int), arr[:, 2:].reshape(-1, 3, 3)


def _build_harness(folder: Path, params: Any = None) -> Harness:
    """Compile the C kinematics of ``params`` (default: the paper's) with the test main."""
    gcc = shutil.which("gcc")
    if gcc is None:
        _skip_or_fail("gcc is not installed (apt-get install gcc)")
    src = folder / "harness.c"
    src.write_text("#include <math.h>\n" + ckernel.kinematics_c_source(params) + _HARNESS_MAIN)
    exe = folder / "harness"
    flags = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic"]
    subprocess.run([str(gcc), *flags, "-o", str(exe), str(src), "-lm"], check=True, timeout=120)
    return Harness(exe)


@pytest.fixture(scope="module")
def harness(tmp_path_factory: pytest.TempPathFactory) -> Harness:
    return _build_harness(tmp_path_factory.mktemp("harness"))


def _poses(rng: np.random.Generator, n: int, max_tilt_deg: float = 35.0) -> np.ndarray:
    """n random orientations as A, B, C [deg], tilts up to max_tilt and torsions -10..40."""
    R = tilt_torsion(
        rng.uniform(0, 2 * np.pi, n),
        np.radians(rng.uniform(0, max_tilt_deg, n)),
        np.radians(rng.uniform(-10, 40, n)),
    )
    return np.degrees(euler_xyz(R))


def test_c_ik_agrees_with_python(harness: Harness, mech: Any, rng: np.random.Generator) -> None:
    angles = np.concatenate([_poses(rng, 600, 60.0), np.zeros((1, 3))])
    code, leg, s_c = harness.ik(angles)
    res = mech.ik_status(_deg_pose(angles))
    ok = res.valid
    assert 150 < ok.sum() < len(angles) - 100, "the sample must have both kinds of pose"
    assert np.all(code[ok] == 0) and np.all(leg[ok] == -1)
    err = np.abs(s_c[ok] - res.s[ok] * 1e3)
    assert err.max() <= TOL_MM, f"IK disagrees by {err.max():.3g} mm"
    for k in np.flatnonzero(~ok):
        first = int(np.flatnonzero(res.status[k] != LegStatus.OK)[0])
        assert leg[k] == first
        assert code[k] == IK_CODE[LegStatus(int(res.status[k, first]))]
        assert np.all(s_c[k] == 0.0), "s must not be written on failure"


def test_c_ik_refuses_non_finite(harness: Harness) -> None:
    code, _, _ = harness.ik(np.array([[math.nan, 0.0, 0.0], [0.0, math.inf, 0.0]]))
    assert np.all(code == CODES["IK_NOT_FINITE"])


def _working_mode_sample(mech: Any, rng: np.random.Generator, n: int) -> np.ndarray:
    angles = _poses(rng, 4 * n, 30.0)
    R = _deg_pose(angles)
    s, ok = mech.ik(R, on_unreachable="mask")
    rep = mech.singularity_report(R[ok], s[ok])
    good = (rep.type2_condition < 200) & (rep.det_sign == mech.kinematics.home_det_sign)
    return angles[ok][good][:n]


def test_c_fk_agrees_with_python_warm_start(
    harness: Harness, mech: Any, rng: np.random.Generator
) -> None:
    truth = _working_mode_sample(mech, rng, 500)
    assert len(truth) == 500
    s_m = mech.ik(_deg_pose(truth))
    guess = truth + rng.uniform(-2.0, 2.0, truth.shape)
    code, iters, abc = harness.fk(s_m * 1e3, guess)
    assert np.all(code == 0)
    # the component runs plain Newton from the guess (it refuses rather than tracks)
    py = np.array(
        [
            np.degrees(euler_xyz(mech.fk(s, guess=_deg_pose(g), keep_mode=False)))
            for s, g in zip(s_m, guess, strict=True)
        ]
    )
    err_py = np.abs(abc - py).max()
    err_truth = np.abs(abc - truth).max()
    assert err_py <= TOL_DEG, f"FK disagrees with Python by {err_py:.3g} deg"
    assert err_truth <= TOL_DEG, f"FK misses the pose by {err_truth:.3g} deg"
    assert iters.max() <= 5, f"warm start within 2 deg took {iters.max()} iterations"


def test_c_fk_cold_start_in_the_axis_box(
    harness: Harness, mech: Any, rng: np.random.Generator
) -> None:
    lim = lcnc.machine_limits()
    truth = rng.uniform(lim.axis_min_deg, lim.axis_max_deg, size=(300, 3))
    s_mm = mech.ik(_deg_pose(truth)) * 1e3
    code, iters, abc = harness.fk(s_mm, np.zeros_like(truth))
    assert np.all(code == 0)
    assert np.abs(abc - truth).max() <= TOL_DEG
    assert iters.max() <= 8


def test_c_fk_at_servo_rate_needs_one_or_two_iterations(harness: Harness, mech: Any) -> None:
    # 1 kHz servo loop along a 10 deg/s motion: the previous pose is 0.01 deg away
    t = np.linspace(0.0, 1.0, 1001)
    path = np.stack([10 * t, -6 * t, 8 * t], axis=1)
    s_mm = mech.ik(_deg_pose(path)) * 1e3
    code, iters, abc = harness.fk(s_mm[1:], path[:-1])
    assert np.all(code == 0)
    assert np.abs(abc - path[1:]).max() <= TOL_DEG
    assert iters.max() <= 2


def test_c_fk_never_returns_a_wrong_pose(
    harness: Harness, mech: Any, rng: np.random.Generator
) -> None:
    # Random travels (many do not assemble) and random guesses: every success
    # must close every leg to the travels, in the working mode.
    rail = mech.geometry.rail_length * 1e3
    s_mm = rng.uniform(0.0, rail, size=(600, 3))
    guess = rng.uniform(-30.0, 30.0, size=(600, 3))
    code, _, abc = harness.fk(s_mm, guess)
    ok = code == 0
    assert 30 < ok.sum() < len(ok) - 30, "the sample must have both outcomes"
    assert set(code[~ok].tolist()) <= {v for k, v in CODES.items() if k.startswith("FK_")}
    R = _deg_pose(abc[ok])
    back = mech.ik(R) * 1e3
    assert np.abs(back - s_mm[ok]).max() <= 1e-8
    rep = mech.singularity_report(R, back * 1e-3)
    assert np.all(rep.det_sign == mech.kinematics.home_det_sign)
    assert np.all(rep.branch == np.array(mech.params.ik_branch))
    # where it fails, Python finds no working-mode pose near the guess either, or the
    # C solver would have had to leave the working mode
    for k in np.flatnonzero(~ok)[:40]:
        with contextlib.suppress(ConvergenceError, NotAssemblable):
            Rp = mech.fk(s_mm[k] * 1e-3, guess=_deg_pose(guess[k]))
            rep = mech.singularity_report(Rp, s_mm[k] * 1e-3)
            in_mode = rep.det_sign == mech.kinematics.home_det_sign and np.all(
                rep.branch == np.array(mech.params.ik_branch)
            )
            assert not in_mode, f"C failed ({code[k]}) where Python found the working mode"


def test_c_fk_refuses_other_assembly_modes(harness: Harness, mech: Any) -> None:
    s = mech.ik(_deg_pose(np.array([5.0, -3.0, 4.0])))
    modes = [m for m in mech.fk_all(s) if not m.home_mode]
    assert modes, "expected assembly modes besides the working one"
    guesses = np.array([np.degrees(euler_xyz(m.R)) for m in modes])
    s_mm = np.repeat(s[None] * 1e3, len(modes), axis=0)
    code, iters, _ = harness.fk(s_mm, guesses, retry=False)
    assert np.all(code == CODES["FK_OTHER_MODE"])
    assert np.all(iters == 0)
    # with the retry from home the public call finds the working mode instead
    code, _, abc = harness.fk(s_mm, guesses)
    assert np.all(code == 0)
    assert np.abs(abc - [5.0, -3.0, 4.0]).max() <= TOL_DEG


def test_c_ik_before_the_rail_start(tmp_path: Path) -> None:
    # A longer rod on a lower platform: sliders also run off the bottom of their rails.
    params = lcnc.MechanismParams(L=0.26, h2=0.15)
    harness = _build_harness(tmp_path, params)
    mech = pm_pin.Mechanism(params)
    rng = np.random.default_rng(8)
    angles = np.degrees(euler_xyz(exp_so3(rng.uniform(-0.8, 0.8, size=(3000, 3)))))
    code, leg, s_c = harness.ik(angles)
    res = mech.ik_status(_deg_pose(angles))
    first_bad = [
        int(res.status[k, np.flatnonzero(res.status[k] != LegStatus.OK)[0]])
        for k in np.flatnonzero(~res.valid)
    ]
    assert first_bad.count(LegStatus.BEFORE_RAIL_START) >= 10
    ok = res.valid
    assert np.all(code[ok] == 0) and np.abs(s_c[ok] - res.s[ok] * 1e3).max() <= TOL_MM
    for k in np.flatnonzero(~ok):
        first = int(np.flatnonzero(res.status[k] != LegStatus.OK)[0])
        assert leg[k] == first
        assert code[k] == IK_CODE[LegStatus(int(res.status[k, first]))]


#: A short-rod geometry with both IK roots of every leg on the rail: leg 1 works on the
#: far root, and some travels have an assembly mode on the home side of det K with a leg
#: on its other root (which the paper's geometry never has).
BOTH_ROOTS = lcnc.MechanismParams.from_mm(
    d=250, r=180, L=122, h1=250, h2=21, R=145, ik_branch=(1, -1, -1)
)


@pytest.mark.parametrize("geometry", ["paper", "both_roots"])
def test_c_newton_is_the_python_newton(
    harness: Harness, tmp_path: Path, rng: np.random.Generator, geometry: str
) -> None:
    # Random travels on the rails and guesses up to 140 deg away, where the first steps
    # are longer than 1 rad and are cut to 1 rad: the C iteration is pm_pin's numpy
    # Newton (the "python" backend's reference) step for step, and a pose it reaches
    # outside the working mode (an IK branch or the sign of det K other than at home) is
    # refused.
    params = lcnc.MechanismParams() if geometry == "paper" else BOTH_ROOTS
    h = harness if geometry == "paper" else _build_harness(tmp_path, params)
    mech = pm_pin.Mechanism(params, backend="python")
    kin = mech.kinematics
    n = 300
    home = mech.ik(np.eye(3))
    s = np.where(
        rng.uniform(size=(n, 1)) < 0.5,
        home + rng.uniform(-0.01, 0.01, (n, 3)),  # near home: most assemble
        rng.uniform(0.0, mech.geometry.rail_length, (n, 3)),
    )
    s = np.clip(s, 0.0, mech.geometry.rail_length)
    axes = rng.normal(size=(n, 3))
    turn = rng.uniform(0.0, 2.4, n)
    guess_deg = np.degrees(
        euler_xyz(exp_so3(axes / np.linalg.norm(axes, axis=1)[:, None] * turn[:, None]))
    )
    code, iters, Rc = h.fk_matrix(s * 1e3, guess_deg)
    seen = {"working": 0, "other_branch": 0, "other_det": 0, "failed": 0}
    for k in range(n):
        py = kin._newton(s[k].tolist(), _deg_pose(guess_deg[k]).tolist(), 1e-13, FK_MAX_ITER)
        if py.R is None:
            assert code[k] in (CODES["FK_NO_CONVERGENCE"], CODES["FK_SINGULAR"]), k
            seen["failed"] += 1
            continue
        rep = mech.singularity_report(np.array(py.R), s[k])
        on_branch = bool(np.all(rep.branch == np.array(params.ik_branch)))
        if on_branch and rep.det_sign == kin.home_det_sign:
            assert code[k] == 0 and iters[k] == py.iterations, k
            assert np.abs(Rc[k] - np.array(py.R)).max() < 1e-12
            seen["working"] += 1
        else:
            assert code[k] == CODES["FK_OTHER_MODE"], k
            seen["other_det" if rep.det_sign != kin.home_det_sign else "other_branch"] += 1
    assert seen["working"] >= 20 and seen["failed"] >= 3, seen
    # the paper's far roots are all past the rail ends: there the mode differs only in det K
    assert seen["other_det"] >= 3 and seen["other_branch"] >= (3 if geometry == "both_roots" else 0)


def test_c_fk_keeps_whole_turns_of_the_guess(harness: Harness, mech: Any) -> None:
    truth = np.array([5.0, -3.0, 4.0])
    s_mm = mech.ik(_deg_pose(truth))[None] * 1e3
    code, _, abc = harness.fk(s_mm, np.array([[365.5, -2.5, -355.0]]))
    assert code[0] == 0
    assert np.abs(abc[0] - (truth + np.array([360.0, 0.0, -360.0]))).max() <= TOL_DEG


def test_c_fk_refuses_joints_off_the_rails(harness: Harness, mech: Any) -> None:
    rail = float(mech.geometry.rail_length[0] * 1e3)
    home = mech.ik(np.eye(3))[0] * 1e3
    bad = np.array(
        [[-0.01, home, home], [home, rail + 0.01, home], [home, home, math.nan], [math.inf, 1, 1]]
    )
    code, _, abc = harness.fk(bad, np.full((4, 3), 1.5))
    assert np.all(code == CODES["FK_JOINT_OUT_OF_RANGE"])
    assert np.all(abc == 1.5), "the pose must be left untouched on failure"


def test_shared_memory_of_a_killed_run_is_removed() -> None:
    # A segment under one of LinuxCNC's keys that no process holds, as a LinuxCNC
    # killed before its clean-up leaves it: the harness removes it before the next run.
    if shutil.which("ipcrm") is None:
        _skip_or_fail("ipcrm is not installed (util-linux)")
    libc = ctypes.CDLL(None, use_errno=True)
    key = max(harness_mod.shm_keys() - {harness_mod.MOTION_SHM_KEY})
    with harness_mod.exclusive():
        shmid = libc.shmget(key, 4096, 0o1600 | 0o2000)  # IPC_CREAT | IPC_EXCL, 0600
        if shmid < 0:
            pytest.skip(f"key {key:#x} is in use (a LinuxCNC is running)")
        try:
            assert key in harness_mod.clear_stale_shm()
            table = Path("/proc/sysvipc/shm").read_text().splitlines()[1:]
            assert str(shmid) not in {line.split()[1] for line in table}
        finally:
            libc.shmctl(shmid, 0, None)  # IPC_RMID, if it is still there


# ======================================================= end-to-end LinuxCNC
MDI_MOVES = [
    "G0 A5 B-3 C4",
    "G1 A-4 B6 C-2 F600",
    "G0 A10 B0 C0",
    "G0 A0 B10 C0",
    "G0 A0 B0 C10",
]
UNREACHABLE = "G0 A60"
AFTER = "G0 A2 B2 C2"
PROGRAM = """(pm_pin end-to-end: a short G1 program, angles in deg, F in deg/min)
G90 G94
G1 A4 B0 C0 F480
G1 A4 B4 C0
G1 A0 B4 C6
G1 A-3 B-3 C9
G0 A0 B0 C0
M2
"""
PROGRAM_END = [0.0, 0.0, 0.0]
PINS = [
    f"{COMP}.{p}"
    for p in (
        "fk-iterations",
        "fk-iterations-max",
        "fk-failed",
        "fk-error",
        "fk-calls",
        "fk-fail-count",
        "fk-fail-count-homed",
        "ik-failed",
        "ik-error",
        "ik-error-leg",
        "ik-fail-count",
    )
]


@pytest.fixture(scope="module")
def lcnc_run(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """Run LinuxCNC once on the generated configuration; the driver's results."""
    folder = tmp_path_factory.mktemp("lcnc_run")
    (folder / "moves.ngc").write_text(PROGRAM)
    steps: list[dict[str, Any]] = [{"mdi": m} for m in MDI_MOVES]
    steps += [{"program": str(folder / "moves.ngc"), "every": 1}]
    steps += [{"mdi": UNREACHABLE}, {"mdi": AFTER}]
    # The harness's following-error limits ride through the stalls of a busy host
    # without a realtime kernel (non_realtime_ferror_mm): these tests check where
    # the moves land and what the kinematics computed, not real-time tracking.
    return run_linuxcnc(folder, steps, PINS)


def _step(run: dict[str, Any], key: str, value: str) -> dict[str, Any]:
    return next(s for s in run["steps"] if s.get(key) == value)


def _target(command: str) -> np.ndarray:
    words = dict(re.findall(r"([ABC])(-?[\d.]+)", command))
    return np.array([float(words.get(k, 0.0)) for k in "ABC"])


def _feedback_tolerance_deg(mech: Any, angles_deg: np.ndarray, joint_tol_mm: float) -> float:
    """Largest angle error [deg] that joint errors up to joint_tol_mm can cause at a pose.

    |d theta| <= |J^-1|_inf |ds|_inf, with the Euler-angle rates from omega.
    """
    h = 1e-6
    x = np.asarray(angles_deg, dtype=float)
    Jth = np.stack(
        [
            (mech.ik(_deg_pose(x + h * e)) - mech.ik(_deg_pose(x - h * e))) * 1e3 / (2 * h)
            for e in np.eye(3)
        ],
        axis=1,
    )  # [mm/deg]
    return float(np.abs(np.linalg.inv(Jth)).sum(axis=1).max() * joint_tol_mm)


def test_linuxcnc_ran_the_whole_plan(lcnc_run: dict[str, Any]) -> None:
    assert lcnc_run["ok"], lcnc_run.get("fatal", "") + lcnc_run["log"][-2000:]
    assert lcnc_run["rc"] == 0, lcnc_run["log"][-2000:]
    assert len(lcnc_run["steps"]) == len(MDI_MOVES) + 3


#: Joint commands against pm_pin's IK of the commanded pose [mm]: rounding only.
JOINT_CMD_TOL_MM = 1e-12
#: pm_pin's IK of a feedback pose against the joints it came from [mm]: the C Newton
#: stops once every rod-length residual is under ckernel.FK_TOLERANCE_MM (1e-10 mm).
FK_JOINT_TOL_MM = 10 * ckernel.FK_TOLERANCE_MM


def _joint_tolerance_mm() -> float:
    # stepgen emits whole steps; we allow one step of 1/SCALE mm (the log of a
    # run on the CI machine shows errors of about 1e-4 step: stepgen's
    # position-fb keeps its accumulator's sub-step fraction)
    return 1.0 / Drive().steps_per_mm


def test_linuxcnc_homes_at_the_home_pose(lcnc_run: dict[str, Any], mech: Any) -> None:
    home = lcnc_run["home"]
    assert home["homed"] == [1, 1, 1]
    expect = mech.ik(np.eye(3)) * 1e3
    assert np.abs(np.array(home["joint_fb_mm"]) - expect).max() <= _joint_tolerance_mm()
    assert np.abs(np.array(home["axis_fb_deg"])).max() <= 1e-6


@pytest.mark.parametrize("command", MDI_MOVES)
def test_linuxcnc_mdi_lands_where_pm_pin_says(
    lcnc_run: dict[str, Any], mech: Any, command: str
) -> None:
    step = _step(lcnc_run, "mdi", command)
    assert step["errors"] == []
    target = _target(command)
    expect = mech.ik(_deg_pose(target)) * 1e3
    # joint command: LinuxCNC ran our C inverse kinematics on the commanded pose (the
    # closed form in C and in numpy differ by rounding, about 1e-14 mm)
    assert np.abs(np.array(step["joint_cmd_mm"]) - expect).max() <= JOINT_CMD_TOL_MM
    assert np.abs(np.array(step["axis_cmd_deg"]) - target).max() <= 1e-9
    # the feedback pose is the forward kinematics of this very cycle's joint feedback
    assert step["fk_joint_mm"] == step["joint_fb_mm"] and not step["fk_failed"]
    # joint feedback: the step generators' count, within one step
    jtol = _joint_tolerance_mm()
    assert np.abs(np.array(step["joint_fb_mm"]) - expect).max() <= jtol
    # A/B/C feedback: our forward kinematics of that count, within what one step allows
    atol = _feedback_tolerance_deg(mech, target, jtol)
    assert atol < 0.05  # about 0.011 deg for one 5 um step of the default drive
    fb = np.array(step["axis_fb_deg"])
    assert np.abs(fb - target).max() <= atol, f"feedback {fb} for {target} (tol {atol:.2g})"


def test_linuxcnc_program_feedback_follows_the_motion(lcnc_run: dict[str, Any], mech: Any) -> None:
    step = next(s for s in lcnc_run["steps"] if "program" in s)
    assert step["errors"] == []
    r = rows(step)
    cmd, fb, joints = r["axis_cmd_deg"], r["axis_fb_deg"], r["joint_fb_mm"]
    # one row every servo cycle, none lost, for the whole program (about 2 s)
    assert len(cmd) > 1000 and np.all(np.diff(r["cycle"]) == 1)
    assert lcnc_run["sampler"]["gaps"] == 0
    # the program visited its waypoints (A up to 4, B up to 4, C up to 9 deg)
    assert cmd[:, 0].max() >= 3.9 and cmd[:, 1].max() >= 3.9 and cmd[:, 2].max() >= 8.9
    assert fb[:, 2].max() >= 8.9, "A/B/C feedback did not follow (stuck?)"
    # In every row the feedback pose is our forward kinematics of the joint feedback
    # of that same cycle: it was given exactly those joints, and pm_pin's IK of the
    # pose gives them back to the Newton tolerance.
    assert not r["fk_failed"].any()
    assert np.array_equal(r["fk_joint_mm"], joints)
    back = mech.ik(_deg_pose(fb)) * 1e3
    assert np.abs(back - joints).max() <= FK_JOINT_TOL_MM
    # and the joints moved while the rows were taken (the check is not of a still machine)
    assert np.ptp(joints, axis=0).min() > 1.0
    jtol = _joint_tolerance_mm()
    assert np.abs(np.array(step["joint_fb_mm"]) - mech.ik(np.eye(3)) * 1e3).max() <= jtol
    assert np.abs(np.array(step["axis_fb_deg"]) - PROGRAM_END).max() <= 1e-3


def test_linuxcnc_program_commands_are_our_ik_every_cycle(
    lcnc_run: dict[str, Any], mech: Any
) -> None:
    # In coordinated mode motion runs the inverse kinematics on each cycle's A/B/C
    # command and passes the joints through its cubic interpolator, a uniform B-spline
    # at its knots, two cycles late: joint_cmd[k] = (q[k-3] + 4 q[k-2] + q[k-1]) / 6 with
    # q = IK(axis_cmd). pm_pin's IK of the recorded commands reproduces every row's
    # joint commands so, to rounding, while the joints move at up to tens of mm/s.
    r = rows(next(s for s in lcnc_run["steps"] if "program" in s))
    assert np.all(np.diff(r["cycle"]) == 1)
    q = mech.ik(_deg_pose(r["axis_cmd_deg"])) * 1e3
    spline = (q[:-3] + 4 * q[1:-2] + q[2:-1]) / 6
    err = np.abs(r["joint_cmd_mm"][3:] - spline).max()
    assert err <= JOINT_CMD_TOL_MM, f"joint commands off pm_pin's IK by {err:.3g} mm"
    speed = np.abs(np.diff(r["joint_cmd_mm"], axis=0)).max() * 1e3  # [mm/s], 1 ms cycles
    assert speed > 10.0
    # one cycle off, the same comparison fails by far: the rows are of one cycle each
    assert np.abs(r["joint_cmd_mm"][4:] - spline[:-1]).max() > 1e3 * JOINT_CMD_TOL_MM


def test_linuxcnc_refuses_a_pose_outside_the_workspace(lcnc_run: dict[str, Any], mech: Any) -> None:
    step = _step(lcnc_run, "mdi", UNREACHABLE)
    assert not mech.ik(_deg_pose(_target(UNREACHABLE)), on_unreachable="mask")[1]
    text = " | ".join(step["errors"])
    assert "fails kinematicsInverse" in text, text
    assert "exceed A's positive limit" in text, text
    # nothing moved
    before = step["before"]
    assert step["joint_fb_mm"] == pytest.approx(before["joint_fb_mm"], abs=1e-9)
    assert step["axis_cmd_deg"] == pytest.approx(before["axis_cmd_deg"], abs=1e-9)
    pins = step["pins"]
    assert pins[f"{COMP}.ik-fail-count"] >= 1
    assert pins[f"{COMP}.ik-error-leg"] == 3  # slider 3 would pass D_3
    # and the machine still obeys afterwards
    after = _step(lcnc_run, "mdi", AFTER)
    assert after["errors"] == []
    assert np.abs(np.array(after["axis_fb_deg"]) - _target(AFTER)).max() <= 1e-3


def test_linuxcnc_forward_kinematics_pins(lcnc_run: dict[str, Any]) -> None:
    at_home = lcnc_run["home"]["pins"]
    pins = lcnc_run["steps"][-1]["pins"]
    assert pins[f"{COMP}.fk-calls"] - at_home[f"{COMP}.fk-calls"] > 1000, (
        "the servo loop should call FK every 1 ms"
    )
    # While homing, motion calls FK with the joints still at 0 mm (offsets not yet
    # applied), which does not assemble: those calls fail, as they must. After
    # homing, not one call may fail.
    assert pins[f"{COMP}.fk-fail-count"] == at_home[f"{COMP}.fk-fail-count"]
    # the counter a user watches counts only once homed: zero right after homing, and after
    assert at_home[f"{COMP}.fk-fail-count-homed"] == 0
    assert pins[f"{COMP}.fk-fail-count-homed"] == 0
    assert not pins[f"{COMP}.fk-failed"]
    # warm started from the previous servo cycle's pose (3 seen here; cold starts
    # from home need up to 6 in the axis box)
    assert 1 <= pins[f"{COMP}.fk-iterations-max"] <= 5
