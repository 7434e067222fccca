"""MuJoCo against Pinocchio on every chain pm_pin loads: the actuator efforts of a smooth motion.

Each chain is exported to MJCF from its Pinocchio model (pm_pin.export.mjcf_chain);
a smooth actuated motion (a sine per actuator, its own phase) is solved by the
chain's FK, velocities and accelerations come from the chain's velocity map
(ChainDynamics.motion); MuJoCo's inverse dynamics (its own mass matrix, bias
forces and equality Jacobian) and Pinocchio's constrained inverse dynamics
(V^T rnea) must give the same efforts to 1e-6 relative. The two share only the
state (q, v, a) and the body data the export copied.
"""

from __future__ import annotations

import math
import re
import subprocess
import sys
from functools import cache
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("mujoco")

from pm_pin.chain import ChainDynamics, ChainModel
from pm_pin.export.mjcf_chain import (
    ChainMjcf,
    chain_mjcf,
    mujoco_efforts,
    mujoco_model,
)
from pm_pin.machine.model import Machine

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_chain_robots import FILES, NEAR_SINGULAR, load

ROOT = Path(__file__).resolve().parents[1]
MACHINES = ("psus_paper", "kossel_delta", "hexapod", "five_bar")
#: Robots of example-parallel-robots the chain loader refuses, so there is nothing to map.
NOT_LOADED = {
    "kangaroo_like": "its '6d' closures over-constrain the loops (the chain loader refuses it)",
    "kangaroo_like_2legs": "its loops do not close even as points (refused by the loader)",
    "kangaroo_like_2leg": "ships no closure YAML",
    "disney_robot": "its YAML names a joint the URDF spells differently (refused by the loader)",
}
RTOL = 1e-6


@cache
def chain(name: str) -> ChainModel:
    if name.startswith("machine/"):
        m = Machine.load(ROOT / "machines" / name[8:] / f"{name[8:]}.toml")
        return m.cm
    return load(name)


def _smooth_motion(cm: ChainModel, scale: float) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """(q, actuated rates, actuated accelerations) at 9 times of a 1 s sine motion."""
    na = len(cm.idx_actuated)
    prismatic = [
        cm.model.joints[cm.model.getJointId(n)].shortname().startswith("JointModelP")
        for n in cm.actuated_names
    ]
    amp = scale * np.where(prismatic, 0.005, 0.05)
    phase = np.random.default_rng(1).uniform(0.0, 2.0 * math.pi, na)
    w = 2.0 * math.pi
    ts = np.linspace(0.0, 1.0, 9)
    qa0 = cm.actuated(cm.q_home)
    QA = qa0 + amp * (np.sin(w * ts[:, None] + phase) - np.sin(phase))
    Q = cm.fk_path(QA)
    return [
        (q, amp * w * np.cos(w * t + phase), -amp * w * w * np.sin(w * t + phase))
        for t, q in zip(ts, Q, strict=True)
    ]


def _compare(cm: ChainModel, export: ChainMjcf, scale: float) -> tuple[float, float, float]:
    """Largest |f_mujoco - f_pinocchio| / max |f_pinocchio|, solve residual, violation."""
    m, d = mujoco_model(export)
    dyn = ChainDynamics(cm)
    worst = fmax = residual = violation = 0.0
    for q, qd, qdd in _smooth_motion(cm, scale):
        v, a, V = dyn.motion(q, qd, qdd)
        f_pin = dyn.efforts(q[None], v[None], a[None], V[None])[0]
        f_mj, res, vio = mujoco_efforts(export, m, d, cm, q, v, a)
        worst = max(worst, float(np.max(np.abs(f_mj - f_pin))))
        fmax = max(fmax, float(np.max(np.abs(f_pin))))
        residual, violation = max(residual, res), max(violation, vio)
    return worst / fmax, residual, violation


CHAINS = sorted(FILES) + [f"machine/{n}" for n in MACHINES]


@pytest.mark.parametrize("name", CHAINS)
def test_mujoco_efforts_match_pinocchio(name: str) -> None:
    cm = chain(name)
    export = chain_mjcf(cm)
    assert export.notes == (), export.notes  # every body mapped exactly
    rel, residual, violation = _compare(cm, export, 0.002 if name in NEAR_SINGULAR else 1.0)
    assert rel < RTOL
    assert residual < 1e-9  # MuJoCo's dynamics accept the motion where no force acts
    assert violation < 1e-9  # MuJoCo's own kinematics close the loops at q [m or rad]


@pytest.mark.parametrize("name", sorted(NOT_LOADED))
def test_robots_not_loaded_are_not_mapped(name: str) -> None:
    pytest.skip(f"{name}: {NOT_LOADED[name]}")


@pytest.mark.parametrize("name", ["machine/hexapod", "digit_like", "own/four_bar"])
def test_a_wrong_inertia_is_seen(name: str) -> None:
    """One body's mass 1 % off in the MJCF: the efforts no longer agree."""
    cm = chain(name)
    export = chain_mjcf(cm)
    masses = [
        (m.start(), m.end(), float(m.group(1))) for m in re.finditer(r'mass="([^"]+)"', export.xml)
    ]
    start, end, heaviest = max(masses, key=lambda t: t[2])
    xml = export.xml[:start] + f'mass="{heaviest * 1.01!r}"' + export.xml[end:]
    wrong = ChainMjcf(xml, export.joints, export.actuated, export.equalities)
    rel, _, _ = _compare(cm, wrong, 1.0)
    assert rel > 1e3 * RTOL


def test_merged_massless_bodies_keep_their_joints() -> None:
    """The Stewart's U-joint crosses are massless: merged, every joint is still there."""
    import mujoco

    cm = chain("machine/hexapod")
    export = chain_mjcf(cm)
    m, _ = mujoco_model(export)
    assert m.njnt == cm.model.njoints - 1
    assert m.nv == cm.nv
    assert m.nbody - 1 < cm.model.njoints - 1  # fewer bodies than joints: some merged
    names = {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, k) for k in range(m.njnt)}
    assert names == {str(n) for n in cm.model.names[1:]}


def test_cli_exports_load_in_mujoco(tmp_path: Path) -> None:
    import mujoco

    robot = ROOT / "tests" / "data" / "own" / "stewart"
    out = tmp_path / "stewart.xml"
    run = subprocess.run(
        [
            sys.executable,
            "-m",
            "pm_pin",
            "chain",
            "export",
            "mjcf",
            str(robot / "robot.urdf"),
            str(robot / "robot.yaml"),
            str(out),
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    assert run.returncode == 0, run.stderr
    m = mujoco.MjModel.from_xml_path(str(out))
    assert m.nu == 6 and m.neq == 5
    out2 = tmp_path / "kossel.xml"
    run = subprocess.run(
        [
            sys.executable,
            "-m",
            "pm_pin",
            "machine",
            "export",
            "mjcf",
            str(ROOT / "machines" / "kossel_delta" / "kossel_delta.toml"),
            str(out2),
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    assert run.returncode == 0, run.stderr
    m2 = mujoco.MjModel.from_xml_path(str(out2))
    assert m2.nu == 3 and m2.neq == 2
    assert mujoco.mj_name2id(m2, mujoco.mjtObj.mjOBJ_SITE, "effector") >= 0
    run = subprocess.run(
        [
            sys.executable,
            "-m",
            "pm_pin",
            "chain",
            "export",
            "mjcf",
            "nope.urdf",
            "nope.yaml",
            str(tmp_path / "x.xml"),
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    assert run.returncode == 2 and len(run.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "x.xml").exists()


# ---------------------------------------------------------------- variants of the five-bar
def _five_bar_variant(
    tmp_path: Path,
    continuous: bool = False,
    massless: bool = False,
    point_mass: bool = False,
    turned: bool = False,
) -> Path:
    """The five-bar machine's URDF with its elbows continuous, or its first proximal
    link without mass or inertia, or with its mass and no inertia, or its first motor's
    frame turned 0.7 rad about its axis (the YAML is copied beside it); returns the URDF."""
    src = ROOT / "machines" / "five_bar"
    text = (src / "five_bar.urdf").read_text(encoding="utf-8")
    if continuous:
        for j in ("elbow1", "elbow2"):
            old = f'<joint name="{j}" type="revolute">'
            assert old in text
            text = text.replace(old, f'<joint name="{j}" type="continuous">')
    if massless:
        start = text.index('<link name="proximal1">')
        head, tail = text[:start], text[start:]
        end = tail.index("</inertial>") + len("</inertial>")
        tail = tail[: tail.index("<inertial>")] + tail[end:]  # no inertial: no mass at all
        text = head + tail
    if turned:
        old = '<origin xyz="-0.06 0 0" rpy="0 0 0"/>'
        assert text.count(old) == 1
        text = text.replace(old, '<origin xyz="-0.06 0 0" rpy="0 0 0.7"/>')
    if point_mass:
        old = (
            '<inertia ixx="0.00011623249579098775" ixy="0.00011194006861500963" ixz="0" '
            'iyy="0.0001120075042090122" iyz="0" izz="0.00022608"/>'
        )
        assert text.count(old) == 1
        text = text.replace(old, '<inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>')
    (tmp_path / "five_bar.urdf").write_text(text, encoding="utf-8")
    (tmp_path / "five_bar.yaml").write_bytes((src / "five_bar.yaml").read_bytes())
    return tmp_path / "five_bar.urdf"


def test_continuous_joints_map_cos_sin_to_their_angle(tmp_path: Path) -> None:
    urdf = _five_bar_variant(tmp_path, continuous=True)
    cm = ChainModel.from_files(urdf, urdf.with_suffix(".yaml"), meshes=False)
    assert cm.model.nq == cm.model.nv + 2  # two (cos, sin) joints
    export = chain_mjcf(cm)
    assert sum(j.continuous for j in export.joints) == 2
    rel, residual, violation = _compare(cm, export, 1.0)
    assert rel < RTOL and residual < 1e-9 and violation < 1e-9


@pytest.mark.parametrize("turned", [False, True])
def test_a_massless_link_with_an_offset_child_is_merged_exactly(
    tmp_path: Path, turned: bool
) -> None:
    import mujoco

    # turned: the merged joint's frame is rotated, so placements no longer commute
    urdf = _five_bar_variant(tmp_path, massless=True, turned=turned)
    cm = ChainModel.from_files(urdf, urdf.with_suffix(".yaml"), meshes=False)
    assert float(cm.model.inertias[cm.model.getJointId("motor1")].mass) == 0.0
    export = chain_mjcf(cm)
    assert export.notes == ()  # merged, not given a floor mass
    m, _ = mujoco_model(export)
    assert m.nbody - 1 == cm.model.njoints - 2  # motor1's body went into elbow1's
    motor1 = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "motor1")
    elbow1 = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "elbow1")
    assert m.jnt_bodyid[motor1] == m.jnt_bodyid[elbow1]
    # the elbow sits 150 mm from the motor along the link: motor1's anchor in the body
    # frame is that far from the body's origin
    assert float(np.linalg.norm(m.jnt_pos[motor1])) == pytest.approx(
        math.hypot(0.1050606088515389, 0.10706198423223787)
    )
    rel, residual, violation = _compare(cm, export, 1.0)
    assert rel < RTOL and residual < 1e-9 and violation < 1e-9


def test_a_massless_link_carrying_a_site_is_kept_with_a_floor_mass(tmp_path: Path) -> None:
    import mujoco

    urdf = _five_bar_variant(tmp_path, massless=True)
    cm = ChainModel.from_files(urdf, urdf.with_suffix(".yaml"), meshes=False)
    export = chain_mjcf(cm, extra_sites=("proximal1",))
    m, _ = mujoco_model(export)
    assert m.nbody - 1 == cm.model.njoints - 1  # not merged
    # the site (named apart from its body, "proximal1") is on motor1's body
    sites = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_SITE, k) for k in range(m.nsite)]
    assert m.nsite == 3 and "proximal1_2" in sites, sites
    site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "proximal1_2")
    motor1 = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "motor1")
    assert m.site_bodyid[site] == m.jnt_bodyid[motor1]
    assert len(export.notes) == 1 and "'motor1'" in export.notes[0]


def test_a_point_mass_link_gets_the_floor_inertia_and_a_note(tmp_path: Path) -> None:
    urdf = _five_bar_variant(tmp_path, point_mass=True)
    cm = ChainModel.from_files(urdf, urdf.with_suffix(".yaml"), meshes=False)
    export = chain_mjcf(cm)
    assert len(export.notes) == 1 and "smallest principal inertia 0 kg m^2" in export.notes[0]
    m, _ = mujoco_model(export)  # MuJoCo refuses a moving body without inertia
    assert m.nbody - 1 == cm.model.njoints - 1


def test_the_residual_is_what_no_effort_or_closure_force_can_explain() -> None:
    """An acceleration off the chain's dynamics in its idle directions (the spins of the
    S-P-S legs of pm_pin's own Stewart platform): the solve's residual is the part of
    M a + c outside the span of the actuator and equality directions, relative to
    |M a + c|; here by projection on the null space of [S; J_eq], with M and c from
    MuJoCo's forward pass (not mj_inverse)."""
    import mujoco
    from scipy.linalg import null_space

    cm = chain("own/stewart_sps")
    export = chain_mjcf(cm)
    m, d = mujoco_model(export)
    dyn = ChainDynamics(cm)
    q, qd, qdd = _smooth_motion(cm, 1.0)[3]
    v, a, _ = dyn.motion(q, qd, qdd)
    a_off = a + np.random.default_rng(4).normal(0.0, 1.0, a.shape)
    _, consistent, _ = mujoco_efforts(export, m, d, cm, q, v, a)
    _, residual, _ = mujoco_efforts(export, m, d, cm, q, v, a_off)
    qpos, qvel, qacc = export.state(m, cm, q, v, a_off)
    d.qpos[:], d.qvel[:], d.qacc[:] = qpos, qvel, qacc
    mujoco.mj_forward(m, d)
    M = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, M)
    tau = M @ qacc + np.array(d.qfrc_bias)
    rows = np.asarray(d.efc_type[: d.nefc]) == mujoco.mjtConstraint.mjCNSTR_EQUALITY
    J = np.array(d.efc_J[: d.nefc * m.nv]).reshape(d.nefc, m.nv)[rows]
    S = np.zeros((m.nu, m.nv))
    S[np.arange(m.nu), m.jnt_dofadr[m.actuator_trnid[:, 0]]] = 1.0
    N = null_space(np.vstack([S, J]))
    assert N.shape[1] == 6  # the legs' spins
    expected = float(np.linalg.norm(N.T @ tau) / np.linalg.norm(tau))
    assert consistent < 1e-9 and expected > 1e-7  # rounding gives 1e-15
    assert residual == pytest.approx(expected, rel=1e-6)
