"""MJCF export and MuJoCo as a second engine (issue 8: the paper's ADAMS comparison).

The MJCF and Pinocchio round-trip tests need only pm_pin's core dependencies;
the MuJoCo tests are skipped (with the reason) when ``mujoco`` is not
installed (``pip install 'pm_pin[mujoco]'``).
"""

from __future__ import annotations

import math
import os
import sys
import xml.etree.ElementTree as ET

import numpy as np
import pytest

import pm_pin
from pm_pin.export.mjcf import mjcf_string, pinocchio_round_trip, write_mjcf
from pm_pin.psus.description import Layout, closure_frames, platform_inertia, slider_joint

try:
    import mujoco  # noqa: F401

    HAVE_MUJOCO = True
except ImportError:
    HAVE_MUJOCO = False
needs_mujoco = pytest.mark.skipif(
    not HAVE_MUJOCO, reason="mujoco is not installed (pip install 'pm_pin[mujoco]')"
)


if os.environ.get("PM_PIN_REQUIRE_MUJOCO", "") not in ("", "0"):
    # CI's guard (.ci/run sets PM_PIN_REQUIRE_MUJOCO=1): there a missing engine is a
    # failure, not a row of skips. Elsewhere the test does not exist, rather than
    # showing up as a skip that has nothing to do with the user's machine.

    def test_mujoco_present_where_required() -> None:
        """PM_PIN_REQUIRE_MUJOCO is set: mujoco must import."""
        assert HAVE_MUJOCO, "PM_PIN_REQUIRE_MUJOCO is set but mujoco cannot be imported"


@pytest.fixture(scope="module")
def params() -> pm_pin.MechanismParams:
    return pm_pin.MechanismParams()


# ---------------------------------------------------------------- the file itself
def test_mjcf_structure(params: pm_pin.MechanismParams) -> None:
    root = ET.fromstring(mjcf_string(params))
    world = root.find("worldbody")
    assert world is not None
    tops = world.findall("body")
    assert [b.get("name") for b in tops] == ["ground"]  # one root body for Pinocchio
    assert root.find("option/flag").get("contact") == "disable"
    assert root.find("default/geom").get("contype") == "0"
    assert root.find("default/geom").get("conaffinity") == "0"
    assert all(g.get("contype") in (None, "0") for g in root.iter("geom"))
    connects = root.findall("equality/connect")
    assert [(c.get("site1"), c.get("site2")) for c in connects] == [
        closure_frames(i) for i in range(3)
    ]
    sites = {s.get("name") for s in root.iter("site")}
    assert all(n in sites for i in range(3) for n in closure_frames(i))
    joints = {j.get("name"): j for j in root.iter("joint")}
    assert joints["platform_ball"].get("type") == "ball"
    lay = Layout.from_params(params)
    for i in range(3):
        j = joints[slider_joint(i)]
        assert j.get("type") == "slide"
        lo, hi = (float(x) for x in j.get("range").split())
        assert lo == 0.0 and hi == pytest.approx(lay.geometry.rail_length[i], abs=1e-12)
        assert float(j.get("ref")) == pytest.approx(lay.s_home[i], abs=1e-12)
    motors = root.findall("actuator/motor")
    assert [m.get("joint") for m in motors] == [slider_joint(i) for i in range(3)]
    assert all(m.get("gear") == "1" for m in motors)
    # the platform inertial is the description's platform_inertia (disc + payload)
    m, c, _ = platform_inertia(params)
    plat = next(b for b in root.iter("body") if b.get("name") == "platform")
    inertial = plat.find("inertial")
    assert float(inertial.get("mass")) == pytest.approx(m, abs=1e-8)  # + gimbal links
    assert np.allclose([float(x) for x in inertial.get("pos").split()], c, atol=1e-12)


def test_mjcf_options_and_determinism(params: pm_pin.MechanismParams, tmp_path) -> None:
    text = mjcf_string(params, actuator="position", platform_joint="hinges")
    root = ET.fromstring(text)
    assert [p.get("joint") for p in root.findall("actuator/position")] == [
        slider_joint(i) for i in range(3)
    ]
    assert {"platform_rx", "platform_ry", "platform_rz"} <= {
        j.get("name") for j in root.iter("joint")
    }
    assert root.find("actuator/motor") is None
    path = write_mjcf(params, tmp_path / "pm.xml")
    assert path.read_text() == mjcf_string(params)
    with pytest.raises(ValueError, match="actuator"):
        mjcf_string(params, actuator="servo")  # type: ignore[arg-type]


@pytest.mark.parametrize("platform_joint", ["ball", "hinges"])
def test_pinocchio_reads_our_mjcf(params: pm_pin.MechanismParams, platform_joint: str) -> None:
    """Pinocchio's MJCF reader gives the URDF model's masses and our three closures."""
    rt = pinocchio_round_trip(params, platform_joint)  # type: ignore[arg-type]
    mjcf_total, urdf_total = rt.total_mass
    expected = (
        params.platform_mass + params.payload_mass + 3 * (params.rod_mass + params.slider_mass)
    )
    moving = sum(a for a, _ in rt.mass.values())
    assert moving == pytest.approx(expected, abs=1e-7)  # + 1e-9 kg per massless joint link
    assert mjcf_total == pytest.approx(urdf_total, abs=1e-12)
    assert rt.fixed_mass[0] == pytest.approx(rt.fixed_mass[1], abs=1e-12)
    for name, (a, b) in rt.mass.items():
        assert a == pytest.approx(b, abs=1e-12), name
    assert max(rt.inertia_difference.values()) < 1e-10  # 12-decimal file numbers
    # the closures: rod end (0, 0, L) on the rod's second U joint, slider origin
    assert len(rt.closures) == 3
    for i, (j1, p1, j2, p2) in enumerate(rt.closures):
        assert (j1, j2) == (f"u{i + 1}_2", slider_joint(i))
        assert np.allclose(p1, [0.0, 0.0, params.L], atol=1e-12)
        assert np.allclose(p2, 0.0, atol=1e-12)
    assert rt.closure_residual_home < 1e-11
    assert rt.frame_difference < 1e-11  # same frames as the URDF at random poses
    nq = 13 if platform_joint == "ball" else 12
    assert (rt.model.nq, rt.model.nv) == (nq, 12)


# ------------------------------------------------------------------------ MuJoCo
def test_missing_mujoco_says_how_to_install(monkeypatch: pytest.MonkeyPatch) -> None:
    from pm_pin.export import mujoco_engine

    monkeypatch.setitem(sys.modules, "mujoco", None)  # import mujoco -> ImportError
    with pytest.raises(ImportError, match=r"pip install 'pm_pin\[mujoco\]'"):
        mujoco_engine.import_mujoco()


@needs_mujoco
def test_mujoco_loads_assembled(params: pm_pin.MechanismParams) -> None:
    from pm_pin.export.mujoco_engine import MujocoMechanism

    eng = MujocoMechanism(params)
    m = eng.model
    assert (m.nq, m.nv, m.neq, m.nu) == (13, 12, 3, 3)
    assert float(np.sum(m.body_mass)) == pytest.approx(
        pinocchio_round_trip(params).total_mass[1], abs=1e-9
    )
    assert np.max(np.abs(eng.closure_residual())) < 1e-11  # qpos0 is assembled
    assert np.allclose(eng.travels(), Layout.from_params(params).s_home, atol=1e-12)
    assert np.allclose(eng.rotation(), np.eye(3), atol=1e-15)


@needs_mujoco
@pytest.mark.parametrize("motion", ["x", "xyz"])
def test_kinematic_cross_check_newton(mech: pm_pin.Mechanism, motion: str) -> None:
    from pm_pin.export.mujoco_engine import KINEMATIC_TOL_NEWTON, kinematic_cross_check

    kc = kinematic_cross_check(mech, motion, samples=11, method="newton")
    assert kc.max_error < KINEMATIC_TOL_NEWTON
    assert np.max(kc.closure_residual) < 1e-12
    assert kc.command_error.max() < KINEMATIC_TOL_NEWTON
    # the motion really moved the platform
    assert kc.command_error.max() < 1e-3 < math.radians(10.0)
    assert pm_pin.rotations.angle_between(kc.R_mujoco[-1], np.eye(3)) > math.radians(9.0)


@needs_mujoco
def test_kinematic_cross_check_settle(mech: pm_pin.Mechanism) -> None:
    """MuJoCo's own dynamics and constraint solver settle to pm_pin's FK."""
    from pm_pin.export.mujoco_engine import (
        KINEMATIC_TOL_SETTLE,
        KINEMATIC_TOL_SETTLE_GRAVITY,
        kinematic_cross_check,
    )

    kc = kinematic_cross_check(mech, "xyz", samples=11, method="settle")
    assert kc.max_error < KINEMATIC_TOL_SETTLE
    assert np.max(np.abs(kc.s_mujoco - kc.s_command)) < 1e-9  # servos reached their targets
    assert np.all(kc.steps < 4000)  # every sample came to rest
    grav = kinematic_cross_check(mech, "y", samples=6, method="settle", gravity=True)
    assert grav.max_error < KINEMATIC_TOL_SETTLE_GRAVITY
    assert np.max(grav.closure_residual) < 1e-8


@needs_mujoco
def test_kinematic_cross_check_detects_a_geometry_change(mech: pm_pin.Mechanism) -> None:
    """A MuJoCo model with rods 0.1 mm longer disagrees far beyond the tolerance."""
    from pm_pin.export.mujoco_engine import KINEMATIC_TOL_SETTLE, kinematic_cross_check

    other = mech.params.replace(L=mech.params.L + 1e-4)
    kc = kinematic_cross_check(mech, "xyz", samples=3, method="newton", mujoco_params=other)
    assert kc.command_error.max() > 1e4 * KINEMATIC_TOL_SETTLE


@needs_mujoco
def test_dynamic_cross_check(mech: pm_pin.Mechanism) -> None:
    """pm_pin's inverse-dynamics forces, applied open loop, make MuJoCo follow the motion."""
    from pm_pin.export.mujoco_engine import DYNAMIC_TOL, dynamic_cross_check

    assert mech.params.payload_mass > 0.0
    dc = dynamic_cross_check(mech, "xyz", dt=2e-4, integrator="RK4")
    assert dc.max_error < DYNAMIC_TOL
    assert np.max(np.abs(dc.s_mujoco - dc.s_plan)) < 1e-5  # [m]
    assert np.max(dc.closure_residual) < 1e-6  # [m]; 2e-9 on MuJoCo 4.0, 2.6e-7 on 3.3
    assert pm_pin.rotations.angle_between(dc.R_mujoco[-1], np.eye(3)) > math.radians(9.0)
    # the same run with forces that ignore the payload falls away from the plan
    wrong = dynamic_cross_check(mech, "xyz", force_params=mech.params.replace(payload_mass=0.0))
    assert wrong.max_error > 1e3 * DYNAMIC_TOL
    # and so does the run with the static forces alone: the inertial terms are checked too
    static = dynamic_cross_check(mech, "xyz", inertia=False)
    assert static.max_error > 1e3 * DYNAMIC_TOL


@needs_mujoco
def test_static_forces(mech: pm_pin.Mechanism) -> None:
    from pm_pin.export.mujoco_engine import STATIC_FORCE_TOL, static_force_check

    sc = static_force_check(mech)
    assert sc.max_difference < STATIC_FORCE_TOL
    assert np.all(np.abs(sc.force_pm_pin) > 1.0)  # real loads, not zeros
    assert np.max(sc.qacc_check) < 1e-2  # MuJoCo holds still under these forces
    light = static_force_check(pm_pin.Mechanism(mech.params.replace(payload_mass=0.0)), sc.R)
    # the payload counts off home (at home its weight passes through O1 into the strut)
    assert np.max(np.abs(light.force_mujoco - sc.force_mujoco)) > 0.2
    # without payload the platform's weight acts at O1 and the A_i heights sum to 3 H for
    # every R, so each slider holds a constant (m_rod / 2 + m_slider) g u_z,i: both engines
    p = mech.params
    uz = mech.geometry.rail_unit[:, 2]
    assert np.allclose(light.force_mujoco, (0.5 * p.rod_mass + p.slider_mass) * 9.81 * uz)


@needs_mujoco
def test_paper_curves_and_plot(mech: pm_pin.Mechanism, tmp_path) -> None:
    """The paper's Fig. 5 (closed form) against Fig. 6 (multibody engine, platform driven)."""
    from pm_pin.export.mujoco_engine import (
        PAPER_CURVES_TOL_MM,
        largest_difference_mm,
        mujoco_paper_curves,
        plot_engine_comparison,
    )

    curves = mujoco_paper_curves(mech, samples=11)
    assert list(curves) == ["x", "y", "z", "xyz"]
    for t, s_cf, s_mj in curves.values():
        assert t.shape == (11,) and s_cf.shape == s_mj.shape == (11, 3)
        assert np.ptp(s_mj, axis=0).max() > 4e-3  # the sliders moved by millimetres
    diff = largest_difference_mm(curves)
    assert diff < PAPER_CURVES_TOL_MM
    assert diff == pytest.approx(
        max(np.max(np.abs(c - m)) for _, c, m in curves.values()) * 1e3, rel=1e-12
    )
    png = plot_engine_comparison(curves, tmp_path / "engines.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
