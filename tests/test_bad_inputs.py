"""A catalogue of bad inputs: each is refused with the right error, a message that names
the cause, and no file left behind.

One table per class of defect (the eight classes of the bad-input issue). To add a
case, add a row: an id, a callable (library cases) or an argv (command-line cases),
the error type or exit status, and a text the message must contain.
"""

from __future__ import annotations

import math
import os
import re
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import pm_pin
from pm_pin import (
    AssemblyModeChange,
    ConvergenceError,
    DescriptionError,
    InvalidArgument,
    InvalidParameters,
    MechanismParams,
    NotAssemblable,
    rotation_xyz,
    rotation_z,
)
from pm_pin.chain.dynamics import ForceProfile
from pm_pin.chain.spec import parse_closure_yaml
from pm_pin.cli import main
from pm_pin.drive import MOTORS, SCREWS, Drive
from pm_pin.drive.sizing import size_profile
from pm_pin.drive.transmission import AxisDrive
from pm_pin.machine.engines import ChainEngine, EngineUnsupported, as_engine
from pm_pin.machine.model import Machine
from pm_pin.machine.simulation import simulate_drive
from pm_pin.planning.jog import jog
from pm_pin.planning.limits import RailFrictionTorque
from pm_pin.planning.path import paper_path
from pm_pin.planning.topp import time_optimal
from pm_pin.psus.dynamics import RailFriction
from pm_pin.psus.model import PsusModel
from pm_pin.psus.workspace import LimitEvaluator, evaluate_limits, workspace_map
from pm_pin.rotations import exp_so3
from pm_pin.trajectory import from_rotations, paper_motion, ramp

MECH = pm_pin.Mechanism()
DRIVES = tuple(
    a.drive
    for a in Machine.load(
        Path(__file__).resolve().parents[1] / "machines/psus_paper/psus_paper.toml"
    ).actuators
)


def _plan_min_gain(min_gain: float) -> object:
    from pm_pin.machine.moves import paper_rotation
    from pm_pin.planning.machine_topp import plan_machine

    m = Machine.load(Path(__file__).resolve().parents[1] / "machines/psus_paper/psus_paper.toml")
    return plan_machine(m, paper_rotation(np.zeros(3), EYE, "x", 10.0), min_gain=min_gain)


#: The numpy reference kinematics (the no-compiler path), for the rows that hold it too.
MECH_PY = pm_pin.Mechanism(backend="python")
EYE = np.eye(3)
NOT_ROT = 2.0 * EYE
REFLECT = np.diag([1.0, 1.0, -1.0])
S_HOME = MECH.ik(EYE)
#: Travels where each leg closes alone, but not the three together.
S_NO_POSE = np.array([0.04499614, 0.02777226, 0.05866767])
#: A pose and a far guess from which Newton lands on the other side of det K.
R_FAR = exp_so3([0.294, -0.093, 0.169])
G_FAR = exp_so3([-0.877, -1.646, -2.034]) @ R_FAR
#: The platform turning through the torsion singularity (-13.78 deg) at zero tilt.
S_THROUGH = MECH.ik(rotation_z(np.radians([-10.0, -12.0, -14.0, -16.0])))
COMMITTED = Path(__file__).resolve().parents[1] / "description"


def _profile(field: str, value: float) -> ForceProfile:
    """A resting force profile of 11 samples with ``value`` put into ``field``, sample 3."""
    arrs = {
        "t": np.linspace(0.0, 1.0, 11),
        "force": np.ones((11, 3)),
        "s": np.full((11, 3), 0.1),
        "sdot": np.zeros((11, 3)),
        "sddot": np.zeros((11, 3)),
    }
    arr = arrs[field]
    if arr.ndim == 1:
        arr[3] = value
    else:
        arr[3, 1] = value
    return ForceProfile(**arrs)


STUDIES = Path(__file__).resolve().parents[1] / "studies"
MACHINES = Path(__file__).resolve().parents[1] / "machines"
DELTA = str(MACHINES / "kossel_delta" / "kossel_delta.toml")
FIVE_BAR = str(MACHINES / "five_bar" / "five_bar.toml")
HEXAPOD = str(MACHINES / "hexapod" / "hexapod.toml")
#: Coarse task slices of the hexapod with its orientations' grid at 1 deg (minutes of chain IK).
HEXAPOD_COARSE = ["--step-mm", "50", "--step-deg", "10", "--orientation-resolution-deg", "1"]


def _cm() -> Any:
    return MECH.pinocchio()


def _chain_engine(name: str) -> ChainEngine:
    return ChainEngine(Machine.load(MACHINES / name / f"{name}.toml"))


class _ProtocolOnly:
    """A MechanismModel and nothing more: a chain engine's protocol methods only."""

    def __init__(self, eng: ChainEngine) -> None:
        for k in (
            "name", "task", "n_actuated", "lower", "upper", "payload_kg", "units", "home_pose",
            "ik_poses", "fk_path", "motion", "conditioning", "actuation_jacobian",
            "effective_inertia",
        ):  # fmt: skip
            setattr(self, k, getattr(eng, k))


Case = tuple[str, Callable[[], Any], type[BaseException], str]

# ------------------------------------------------------------------ 1. not what they claim
NOT_ROTATIONS: list[Case] = [
    ("ik-scaled", lambda: MECH.ik(NOT_ROT), InvalidArgument, "not a rotation matrix"),
    ("ik-reflection", lambda: MECH.ik(REFLECT), InvalidArgument, "reflection"),
    ("ik-complex", lambda: MECH.ik(EYE * (1 + 0j)), InvalidArgument, "complex"),
    ("ik-shape", lambda: MECH.ik(np.eye(2)), InvalidArgument, "(..., 3, 3)"),
    ("ik-strings", lambda: MECH.ik([["a"] * 3] * 3), InvalidArgument, "numbers"),
    ("ik-nan", lambda: MECH.ik(np.full((3, 3), np.nan)), InvalidArgument, "NaN"),
    ("ik-batch-one-bad", lambda: MECH.ik(np.stack([EYE, NOT_ROT])), InvalidArgument, "pose (1,)"),
    ("ik-status", lambda: MECH.ik_status(NOT_ROT), InvalidArgument, "not a rotation"),
    ("jacobian", lambda: MECH.jacobian(NOT_ROT), InvalidArgument, "not a rotation"),
    ("jacobian-inverse", lambda: MECH.jacobian_inverse(REFLECT), InvalidArgument, "reflection"),
    ("singularity", lambda: MECH.singularity_report(NOT_ROT), InvalidArgument, "rotation"),
    ("fk-guess", lambda: MECH.fk(S_HOME, guess=NOT_ROT), InvalidArgument, "guess is not a rot"),
    # the servo loop's compiled FK checks as the Python one does (Newton from a matrix
    # that is not a rotation would return one that is not either)
    (
        "servo-fk-guess",
        lambda: MECH.servo_fk(S_HOME, NOT_ROT),
        InvalidArgument,
        "guess is not a rot",
    ),
    ("servo-fk-reflection", lambda: MECH.servo_fk(S_HOME, REFLECT), InvalidArgument, "reflection"),
    (
        "servo-fk-guess-nan",
        lambda: MECH.servo_fk(S_HOME, np.full((3, 3), np.nan)),
        InvalidArgument,
        "NaN",
    ),
    (
        "servo-fk-guess-shape",
        lambda: MECH.servo_fk(S_HOME, np.eye(4)),
        InvalidArgument,
        "(..., 3, 3)",
    ),
    (
        "servo-fk-guess-list",
        lambda: MECH.servo_fk(S_HOME, NOT_ROT.tolist()),
        InvalidArgument,
        "not a rot",
    ),
    (
        "fk-batch-guess",
        lambda: MECH.fk(np.stack([S_HOME] * 2), guess=REFLECT),
        InvalidArgument,
        "guess is a reflection",
    ),
    (
        "fk-trajectory-guess",
        lambda: MECH.fk_trajectory(S_HOME[None], guess=NOT_ROT),
        InvalidArgument,
        "guess",
    ),
    ("model-ik", lambda: _cm().ik(NOT_ROT), InvalidArgument, "not a rotation"),
    ("model-configuration", lambda: _cm().configuration(REFLECT, S_HOME), InvalidArgument, "refl"),
    ("dynamics", lambda: MECH.inverse_dynamics(NOT_ROT), InvalidArgument, "not a rotation"),
    (
        "motion-state",
        lambda: MECH.dynamics().motion_state(REFLECT),
        InvalidArgument,
        "reflection",
    ),
    (
        "trajectory",
        lambda: from_rotations([0.0, 1.0, 2.0], np.stack([EYE, NOT_ROT, EYE])),
        InvalidArgument,
        "not a rotation",
    ),
    ("workspace-evaluate", lambda: LimitEvaluator(MECH).evaluate(NOT_ROT), InvalidArgument, "rot"),
    ("workspace-limits", lambda: evaluate_limits(MECH, REFLECT), InvalidArgument, "reflection"),
    # the planner's entry points take the paper's Mechanism or an engine (as_engine)
    (
        "jog-not-a-mechanism",
        lambda: jog("psus_paper", EYE, EYE),
        InvalidArgument,
        "must be the paper's Mechanism or an engine (ChainEngine, PaperEngine), got str",
    ),
    (
        "stepper-run-of-a-machine-engine",
        lambda: simulate_drive(_chain_engine("psus_paper"), lambda t: np.zeros(3), 0.01),
        EngineUnsupported,
        "ChainEngine.simulate_drive is not available",
    ),
    (
        "paper-planner-on-a-machine-engine",
        lambda: time_optimal(_chain_engine("psus_paper"), paper_path("x"), grid=20),
        InvalidArgument,
        "the paper's planner runs the paper's mechanism, got ChainEngine",
    ),
    (
        "engine-without-the-planners-calls",
        lambda: as_engine(_ProtocolOnly(_chain_engine("five_bar"))),
        InvalidArgument,
        "has the protocol but not why_unreachable, ik_checked, leg_conditioning",
    ),
]

# ------------------------------------------------------------------ 2. numbers never validated
R1 = rotation_xyz(0.1, 0.0, 0.0)
NUMBERS: list[Case] = [
    ("omega-nan", lambda: MECH.inverse_dynamics(R1, [np.nan, 0, 0]), InvalidArgument, "omega"),
    (
        "omega-dot-inf",
        lambda: MECH.inverse_dynamics(R1, 0.0, [np.inf, 0, 0]),
        InvalidArgument,
        "omega_dot",
    ),
    ("omega-scalar", lambda: MECH.inverse_dynamics(R1, 0.5), InvalidArgument, "scalar 0"),
    (
        "omega-broadcast",
        lambda: MECH.inverse_dynamics(np.stack([R1, R1]), np.zeros((3, 3))),
        InvalidArgument,
        "does not broadcast",
    ),
    (
        "max-condition-nan",
        lambda: MECH.jacobian(R1, max_condition=np.nan),
        InvalidArgument,
        "max_condition",
    ),
    ("max-condition-low", lambda: MECH.jacobian(R1, max_condition=0.5), InvalidArgument, ">= 1"),
    (
        "max-step-nan",
        lambda: MECH.fk_trajectory(S_HOME[None], max_step_rad=np.nan),
        InvalidArgument,
        "max_step_rad",
    ),
    (
        "max-step-negative",
        lambda: MECH.fk_trajectory(S_HOME[None], max_step_rad=-1.0),
        InvalidArgument,
        "max_step_rad",
    ),
    ("fk-tol-nan", lambda: MECH.fk(S_HOME, tol=np.nan), InvalidArgument, "tol"),
    ("fk-max-iter", lambda: MECH.fk(S_HOME, max_iter=0), InvalidArgument, "max_iter"),
    # a float cap of the default's value: not taken for the default (the servo FK's shortcut)
    (
        "fk-max-iter-float",
        lambda: MECH.kinematics.fk(S_HOME, EYE, max_iter=30.0),
        InvalidArgument,
        "max_iter must be an integer",
    ),
    ("fk-travels-nan", lambda: MECH.fk([np.nan, 0.1, 0.1]), InvalidArgument, "NaN"),
    (
        "servo-fk-travels-nan",
        lambda: MECH.servo_fk(np.array([np.nan, 0.1, 0.1]), EYE),
        InvalidArgument,
        "NaN",
    ),
    ("servo-fk-travels-shape", lambda: MECH.servo_fk([0.1, 0.1], EYE), InvalidArgument, "shape"),
    ("servo-fk-travels-text", lambda: MECH.servo_fk("abc", EYE), InvalidArgument, "s"),
    (
        "jacobian-broadcast",
        lambda: MECH.jacobian(np.stack([R1] * 2), np.stack([S_HOME] * 3)),
        InvalidArgument,
        "do not broadcast",
    ),
    (
        "jacobian-foreign-travels",
        lambda: MECH.jacobian(R1, S_HOME),
        InvalidArgument,
        "does not close",
    ),
    (
        "amplitude-nan",
        lambda: paper_motion("xyz", amplitude_deg=np.nan),
        InvalidArgument,
        "amplitude_deg",
    ),
    ("duration-inf", lambda: paper_motion("xyz", duration_s=np.inf), InvalidArgument, "duration_s"),
    ("samples-one", lambda: paper_motion("xyz", samples=1), InvalidArgument, "samples"),
    ("samples-float", lambda: paper_motion("xyz", samples=2.5), InvalidArgument, "integer"),  # type: ignore[arg-type]
    ("ramp-profile", lambda: ramp([0.0], 1.0, 1.0, "cubic"), InvalidArgument, "profile"),  # type: ignore[arg-type]
    ("ramp-duration", lambda: ramp([0.0], 1.0, 0.0), InvalidArgument, "duration"),
    ("branch-zero", lambda: MECH.ik(R1, branch=0), InvalidArgument, "-1 or +1"),
    ("branch-nan", lambda: MECH.ik(R1, branch=[1, np.nan, 1]), InvalidArgument, "branch"),
    (
        "on-unreachable",
        lambda: MECH.ik(R1, on_unreachable="ignore"),
        InvalidArgument,
        "on_unreachable",
    ),  # type: ignore[call-overload]
    (
        "on-singular",
        lambda: MECH.jacobian(R1, on_singular="ignore"),
        InvalidArgument,
        "on_singular",
    ),  # type: ignore[call-overload]
    ("friction-negative", lambda: RailFriction(viscous=-1.0), InvalidArgument, "viscous"),
    (
        "rail-friction-limit-negative",
        lambda: RailFrictionTorque(DRIVES, 2.0, 1e4, coulomb=-1.0),
        InvalidArgument,
        "rail Coulomb friction",
    ),
    ("drive-voltage-nan", lambda: Drive(supply_voltage=np.nan), ValueError, "supply voltage"),
    (
        "axis-drive-peak-current-zero",
        lambda: AxisDrive(DRIVES[0].motor, DRIVES[0].transmission, peak_current=0.0),
        ValueError,
        "peak current",
    ),
    ("plan-min-gain-negative", lambda: _plan_min_gain(-1e-4), InvalidArgument, "min_gain"),
    (
        "map-coarse",
        lambda: workspace_map(MECH, resolution=math.radians(90)),
        InvalidArgument,
        "coarser than",
    ),
    (
        "map-resolution-nan",
        lambda: workspace_map(MECH, resolution=np.nan),
        InvalidArgument,
        "resolution",
    ),
    (
        "map-range",
        lambda: workspace_map(MECH, tilt_range=(1.0, 0.0)),
        InvalidArgument,
        "tilt_range",
    ),
    (
        "times-decrease",
        lambda: from_rotations([0.0, 2.0, 1.0], np.stack([EYE] * 3)),
        InvalidArgument,
        "increase",
    ),
    (
        "profile-force-nan",
        lambda: size_profile(_profile("force", np.nan)),
        InvalidArgument,
        "profile.force contains NaN or infinity at index (3, 1) (in N)",
    ),
    (
        "profile-rate-inf",
        lambda: size_profile(_profile("sdot", np.inf)),
        InvalidArgument,
        "profile.sdot contains NaN or infinity at index (3, 1) (in m/s)",
    ),
    (
        "profile-travel-nan",
        lambda: size_profile(_profile("s", np.nan)),
        InvalidArgument,
        "profile.s contains NaN or infinity",
    ),
    (
        "profile-time-nan",
        lambda: size_profile(_profile("t", np.nan)),
        InvalidArgument,
        "profile.t contains NaN or infinity at index (3,) (in s)",
    ),
    (
        "profile-times-repeat",
        lambda: size_profile(_profile("t", 0.2)),
        InvalidArgument,
        "profile.t must increase: sample 3 is not after sample 2",
    ),
]

# ------------------------------------------------------------------ 3. the wrong assembly mode
MODES: list[Case] = [
    (
        "fk-guess-off-rail",
        lambda: MECH.fk(MECH.ik(R_FAR), guess=G_FAR),
        AssemblyModeChange,
        "guess would sit at",
    ),
    (
        "fk-batch-other-mode",
        lambda: MECH.fk(np.stack([MECH.ik(R_FAR)] * 2), np.stack([G_FAR] * 2)),
        AssemblyModeChange,
        "pose (0,)",
    ),
    (
        # a guess at kappa_II = 190 (torsion -13.4 deg at zero tilt): the track from its
        # own travels starts too near the type II singularity to name a mode, though
        # plain Newton from it reaches home
        "fk-guess-near-type2",
        lambda: MECH.fk(S_HOME, rotation_z(np.radians(-13.4))),
        AssemblyModeChange,
        "at 0 % of the way from the guess's own travels",
    ),
    (
        "fk-guess-near-type2-python",  # the numpy reference refuses it the same way
        lambda: MECH_PY.fk(S_HOME, rotation_z(np.radians(-13.4))),
        AssemblyModeChange,
        "at 0 % of the way from the guess's own travels",
    ),
    (
        "fk-batch-guess-near-type2-python",
        lambda: MECH_PY.fk(np.stack([S_HOME, S_HOME]), rotation_z(np.radians(-13.4))),
        AssemblyModeChange,
        "the guess's own travels",
    ),
    (
        "fk-guess-unreachable",
        lambda: MECH.fk(S_HOME, guess=rotation_xyz(math.pi, 0.0, 0.0)),
        AssemblyModeChange,
        "no slider travels of its own",
    ),
    (
        "fk-trajectory-crossing",
        lambda: MECH.fk_trajectory(MECH.ik(R_FAR)[None], G_FAR, math.pi, 1e12),
        AssemblyModeChange,
        "sign of det K changes from the guess",
    ),
    (
        "fk-trajectory-through-singularity",
        lambda: MECH.fk_trajectory(S_THROUGH, rotation_z(np.radians(-10.0))),
        AssemblyModeChange,
        "so near a type II singularity",
    ),
    (
        "fk-trajectory-jump",
        lambda: MECH.fk_trajectory(
            MECH.ik(np.stack([EYE, rotation_xyz(0.2, 0.2, 0.2)])), max_step_rad=0.05
        ),
        AssemblyModeChange,
        "nearest assembly mode",
    ),
]

# ------------------------------------------------------------------ 4. not assemblable
ASSEMBLY: list[Case] = [
    ("fk-all-no-pose", lambda: MECH.fk_all(S_NO_POSE), NotAssemblable, "no platform orientation"),
    ("fk-no-pose", lambda: MECH.fk(S_NO_POSE), NotAssemblable, "no platform orientation"),
    (
        "fk-batch-no-pose",
        lambda: MECH.fk(np.stack([S_HOME, S_NO_POSE])),
        NotAssemblable,
        "pose (1,)",
    ),
    ("fk-off-rail", lambda: MECH.fk([0.3, 0.1, 0.1]), NotAssemblable, "outside its rail"),
    (
        "servo-fk-off-rail",
        lambda: MECH.servo_fk(np.array([0.3, 0.1, 0.1]), EYE),
        NotAssemblable,
        "rail",
    ),
    ("fk-all-leg", lambda: MECH.fk_all([0.0, 0.0, 0.0]), NotAssemblable, "cannot close"),
    (
        "fk-trajectory-no-pose",
        lambda: MECH.fk_trajectory(S_NO_POSE[None]),
        NotAssemblable,
        "no platform",
    ),
    (
        "model-fk-off-rail",
        lambda: _cm().fk_travels([0.3, 0.1, 0.1]),
        NotAssemblable,
        "outside its rail",
    ),
    ("model-fk-nan", lambda: _cm().fk_travels([np.nan, 0.1, 0.1]), InvalidArgument, "NaN"),
    ("model-fk-length", lambda: _cm().fk_travels([0.1, 0.1]), InvalidArgument, "shape"),
    (
        "fk-far-guess",
        lambda: MECH.fk(
            MECH.ik(R1), guess=rotation_xyz(math.pi, 0, 0), max_iter=1, keep_mode=False
        ),
        ConvergenceError,
        "mm",
    ),
]

# ------------------------------------------------------------------ 5. parameters
PARAMS: list[Case] = [
    ("branch-none", lambda: MechanismParams(ik_branch=None), InvalidParameters, "ik_branch"),  # type: ignore[arg-type]
    ("branch-value", lambda: MechanismParams(ik_branch=(1, 0, 1)), InvalidParameters, "-1 or +1"),  # type: ignore[arg-type]
    ("length-string", lambda: MechanismParams(d="0.37"), InvalidParameters, "'d'"),  # type: ignore[arg-type]
    ("from-mm-text", lambda: MechanismParams.from_mm(d="abc"), InvalidParameters, "'d'"),
    (
        "from-mm-angle-text",
        lambda: MechanismParams.from_mm(d_angles=(1, "x", 3)),
        InvalidParameters,
        "'d_angles': must be a number [deg]",
    ),
    ("motor-preset", lambda: MOTORS["nema17"], KeyError, "nema17-17hs19-2004s1"),
    ("screw-preset", lambda: SCREWS["tr8"], KeyError, "did you mean 'tr8x8'"),
    ("mass-bool", lambda: MechanismParams(payload_mass=True), InvalidParameters, "payload_mass"),
    ("length-huge", lambda: MechanismParams(d=1e300), InvalidParameters, "within"),
    ("length-nan", lambda: MechanismParams(L=np.nan), InvalidParameters, "finite"),
    ("length-negative", lambda: MechanismParams(R=-0.1), InvalidParameters, "'R'"),
    ("mass-huge", lambda: MechanismParams(rod_mass=1e9), InvalidParameters, "rod_mass"),
    (
        "angles-strings",
        lambda: MechanismParams(a_angles=("1", 2, 3)),
        InvalidParameters,
        "three numbers",
    ),  # type: ignore[arg-type]
    ("angles-two", lambda: MechanismParams(b_angles=(1.0, 2.0)), InvalidParameters, "three"),  # type: ignore[arg-type]
    (
        "home-type2",
        lambda: MechanismParams.from_mm(d_angles=(210.0, 330.0, 90.0)),
        InvalidParameters,
        "type II singular",
    ),
    (
        "anchors-collinear",
        lambda: MechanismParams.from_mm(a_angles=(0.0, 180.0, 90.0)),
        InvalidParameters,
        "collinear",
    ),
    (
        "no-assembly",
        lambda: MechanismParams.from_mm(L=100.0),
        InvalidParameters,
        "does not assemble",
    ),
    ("from-mm-unknown", lambda: MechanismParams.from_mm(q=3), InvalidParameters, "unknown"),
]

#: Parameter files: (id, bytes of the file, text the error names).
PARAM_FILES: list[tuple[str, bytes, str]] = [
    ("string-number", b'[mechanism]\nd_mm = "371"\n', "d_mm"),
    ("bool-mass", b"[mechanism]\npayload_mass_kg = true\n", "payload_mass_kg"),
    ("value-for-table", b"mechanism = 5\n", "[mechanism]"),
    ("empty", b"", "empty"),
    ("unknown-table", b"[motor]\nname = 'x'\n", "[motor]"),
    ("table-beside", b"[mechanism]\nd_mm = 370.0\n[other]\nx = 1\n", "other"),
    ("unknown-key", b"[mechanism]\nbogus_mm = 3\n", "bogus_mm"),
    ("no-unit", b"[mechanism]\nL = 0.28\n", "needs a unit"),
    ("wrong-unit", b"[mechanism]\nd_angles_mm = [1, 2, 3]\n", "wrong or missing unit"),
    ("list-for-number", b"[mechanism]\nd_mm = [1, 2]\n", "'d'"),
    ("two-angles", b"[mechanism]\nd_angles_deg = [1.0, 2.0]\n", "three"),
    ("not-utf8", b"[mechanism]\nd_mm = 370.0 # \xff\xfe\n", "UTF-8"),
    ("bad-toml", b"[mechanism\nd_mm = 1\n", "not valid TOML"),
    ("twice", b"[mechanism]\nL_mm = 270\nL_m = 0.27\n", "twice"),
    ("negative", b"[mechanism]\nL_mm = -3\n", "'L'"),
    ("table-in-table", b"[mechanism]\nd_mm = {x = 1}\n", "d_mm"),
]

# ------------------------------------------------------------------ 6. descriptions
YAML_OK = (COMMITTED / "pm_pin.yaml").read_text()
URDF_OK = (COMMITTED / "pm_pin.urdf").read_text()
#: The committed description's slider 1 limits and first slider travel at zero, as written.
_SLIDER1_LOWER, _SLIDER1_UPPER = re.search(
    r'<joint name="slider1_joint".*?<limit lower="([^"]+)" upper="([^"]+)"',
    (COMMITTED / "pm_pin.urdf").read_text(encoding="utf-8"),
    re.S,
).groups()
_SLIDER1_LIMIT = f'<limit lower="{_SLIDER1_LOWER}" upper="{_SLIDER1_UPPER}"'
_TRAVEL0 = re.search(
    r"travel_at_zero: \[([^,]+),", (COMMITTED / "pm_pin.yaml").read_text(encoding="utf-8")
).group(1)


def _paper_files(old: str, new: str, in_urdf: bool = False) -> Callable[[], Any]:
    """The paper's loader on the committed description with ``old`` replaced by ``new``,
    from files ``bad_psus.urdf`` and ``bad_psus.yaml`` in a folder of their own."""

    def call() -> Any:
        import tempfile

        text = URDF_OK if in_urdf else YAML_OK
        assert old in text, old
        with tempfile.TemporaryDirectory() as folder:
            urdf, yml = Path(folder) / "bad_psus.urdf", Path(folder) / "bad_psus.yaml"
            urdf.write_text(URDF_OK.replace(old, new) if in_urdf else URDF_OK)
            yml.write_text(YAML_OK if in_urdf else YAML_OK.replace(old, new))
            return PsusModel.from_files(urdf, yml, meshes=False)

    return call


_PLATFORM_JOINTS = "platform_joints: ['platform_rx', 'platform_ry', 'platform_rz']"
DESCRIPTIONS: list[Case] = [
    (
        "yaml-type-numbers",
        lambda: parse_closure_yaml("closed_loop: [[a, b]]\ntype: [3]\nname_mot: [j]"),
        DescriptionError,
        "type",
    ),
    (
        "yaml-name-mot-string",
        lambda: parse_closure_yaml("closed_loop: [[a, b]]\ntype: ['3d']\nname_mot: j"),
        DescriptionError,
        "name_mot",
    ),
    (
        "yaml-home-nan",
        lambda: parse_closure_yaml(
            "closed_loop: []\ntype: []\nname_mot: []\npm_pin: {home: {j: .nan}}"
        ),
        DescriptionError,
        "finite",
    ),
    (
        "yaml-home-string",
        lambda: parse_closure_yaml(
            "closed_loop: []\ntype: []\nname_mot: []\npm_pin: {home: {j: x}}"
        ),
        DescriptionError,
        "number",
    ),
    ("yaml-not-mapping", lambda: parse_closure_yaml("- 1\n- 2\n"), DescriptionError, "mapping"),
    (
        "yaml-bad-type",
        lambda: parse_closure_yaml("closed_loop: [[a, b]]\ntype: ['4d']\nname_mot: [j]"),
        DescriptionError,
        "not supported",
    ),
    (
        "yaml-twice",
        lambda: parse_closure_yaml("closed_loop: []\ntype: []\nname_mot: [j, j]"),
        DescriptionError,
        "named twice",
    ),
    (
        "psus-6d",
        lambda: PsusModel.from_strings(
            (COMMITTED / "pm_pin.urdf").read_text(),
            YAML_OK.replace("'3d', '3d', '3d'", "'3d', '6d', '3d'"),
        ),
        DescriptionError,
        "'6d' not supported by the 3-PSU/S",
    ),
    # the paper's loader, from files: the chain's checks, naming the file, key and value
    (
        "psus-home-nan",
        _paper_files("    u1_1: 0", "    u1_1: .nan"),
        DescriptionError,
        "bad_psus.yaml: pm_pin.home.u1_1: must be finite, got nan",
    ),
    (
        "psus-home-string",
        _paper_files("    u1_1: 0", "    u1_1: abc"),
        DescriptionError,
        "bad_psus.yaml: pm_pin.home.u1_1: must be a number [m] or [rad], got 'abc'",
    ),
    (
        "psus-limit-swapped",
        _paper_files(
            _SLIDER1_LIMIT, f'<limit lower="{_SLIDER1_UPPER}" upper="{_SLIDER1_LOWER}"', True
        ),
        DescriptionError,
        "bad_psus.urdf (URDF): joint 'slider1_joint' <limit>: lower 0.105946 m > upper -0.106463",
    ),
    (
        "psus-platform-joints-number",
        _paper_files(_PLATFORM_JOINTS, "platform_joints: 5"),
        DescriptionError,
        "bad_psus.yaml: pm_pin.platform_joints: must be a list of names, got 5",
    ),
    (
        "psus-platform-joints-two",
        _paper_files(_PLATFORM_JOINTS, "platform_joints: ['platform_rx', 'platform_ry']"),
        DescriptionError,
        "bad_psus.yaml: pm_pin.platform_joints: must list 3 names, got ['platform_rx', 'pla",
    ),
    (
        "psus-platform-frame-number",
        _paper_files("platform_frame: platform", "platform_frame: 5"),
        DescriptionError,
        "bad_psus.yaml: pm_pin.platform_frame: must be a name (a string), got 5",
    ),
    (
        "psus-travel-string",
        _paper_files("travel_at_zero: [", "travel_at_zero: ['far', "),
        DescriptionError,
        "bad_psus.yaml: pm_pin.travel_at_zero: must list 3 numbers [m], got ['far', 0.1",
    ),
    (
        "psus-travel-bool",
        _paper_files(f"travel_at_zero: [{_TRAVEL0}", "travel_at_zero: [true"),
        DescriptionError,
        "bad_psus.yaml: pm_pin.travel_at_zero[0]: must be a number [m], got True",
    ),
]


def _run(case: Case, tmp_path: Path) -> None:
    _, call, error, needle = case
    before = set(tmp_path.iterdir())
    with pytest.raises(error) as info:
        call()
    assert needle in str(info.value), f"{info.value!s} does not name {needle!r}"
    assert set(tmp_path.iterdir()) == before


ALL = NOT_ROTATIONS + NUMBERS + MODES + ASSEMBLY + PARAMS + DESCRIPTIONS


@pytest.mark.parametrize("case", ALL, ids=[c[0] for c in ALL])
def test_library_refuses(case: Case, tmp_path: Path) -> None:
    _run(case, tmp_path)


@pytest.mark.parametrize(("name", "data", "needle"), PARAM_FILES, ids=[c[0] for c in PARAM_FILES])
def test_parameter_file_refused(name: str, data: bytes, needle: str, tmp_path: Path) -> None:
    path = tmp_path / "p.toml"
    path.write_bytes(data)
    with pytest.raises(InvalidParameters) as info:
        MechanismParams.load(path)
    text = str(info.value)
    assert needle in text and str(path) in text, text
    # the command line says the same in one line, exit 2, naming the file
    code, err = _cli(["ik", "--xyz", "0", "0", "0", "--params", str(path)])
    assert code == 2 and str(path) in err and len(err.strip().splitlines()) == 1, err


def test_description_not_utf8(tmp_path: Path) -> None:
    (tmp_path / "r.urdf").write_bytes((COMMITTED / "pm_pin.urdf").read_bytes() + b"<!-- \xff -->")
    (tmp_path / "r.yaml").write_text(YAML_OK)
    with pytest.raises(DescriptionError, match="UTF-8"):
        PsusModel.from_files(tmp_path / "r.urdf", tmp_path / "r.yaml")


# ------------------------------------------------------------------ 7. the command line
def _cli(argv: list[str]) -> tuple[int, str]:
    import contextlib
    import io

    err = io.StringIO()
    out = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        code = main(argv)
    return code, err.getvalue()


#: (id, argv, exit status, text stderr must contain). ``{tmp}`` is the test's folder.
CLI: list[tuple[str, list[str], int, str]] = [
    ("ik-nan", ["ik", "--xyz", "nan", "0", "0"], 2, "argument --xyz: must be finite"),
    ("ik-word", ["ik", "--xyz", "a", "0", "0"], 2, "argument --xyz: must be a number"),
    ("ik-unreachable", ["ik", "--xyz", "60", "0", "0"], 2, "cannot reach"),
    ("ik-branch", ["ik", "--xyz", "0", "0", "0", "--branch", "2"], 2, "--branch"),
    ("fk-nan", ["fk", "100", "nan", "100"], 2, "must be finite"),
    ("fk-no-pose", ["fk", "44.99614", "27.77226", "58.66767"], 2, "no platform orientation"),
    ("fk-off-rail", ["fk", "300", "100", "100"], 2, "outside its rail"),
    (
        "reproduce-duration-inf",
        ["reproduce", "--out", "{tmp}/r", "--duration-s", "inf"],
        2,
        "argument --duration-s",
    ),
    (
        "reproduce-amplitude-nan",
        ["reproduce", "--out", "{tmp}/r", "--amplitude-deg", "nan"],
        2,
        "argument --amplitude-deg",
    ),
    (
        "reproduce-samples",
        ["reproduce", "--out", "{tmp}/r", "--samples", "1"],
        2,
        "argument --samples",
    ),
    (
        "reproduce-unreachable",
        ["reproduce", "--out", "{tmp}/r", "--amplitude-deg", "25", "--no-mujoco"],
        2,
        "nothing was written",
    ),
    (
        "reproduce-out-is-file",
        ["reproduce", "--out", "{tmp}/file.txt", "--no-mujoco"],
        2,
        "not a folder",
    ),
    ("size-samples", ["size", "--samples", "1"], 2, "argument --samples"),
    ("size-voltage", ["size", "--supply-voltage-v", "-1"], 2, "argument --supply-voltage-v"),
    ("size-motor", ["size", "--motor", "nema99"], 2, "unknown motor"),
    ("size-trajectory", ["size", "--trajectory", "{tmp}/none.csv"], 2, "none.csv' not found"),
    ("size-payload", ["size", "--payload-kg", "nan"], 2, "argument --payload-kg"),
    ("size-motor-typo", ["size", "--motr", "x"], 2, "pm-pin size: error: unknown flag --motr"),
    (
        "ik-mistyped-flag",
        ["ik", "--xzy", "10", "10", "10"],
        2,
        "pm-pin ik: error: unknown flag --xzy (did you mean --xyz?)",
    ),
    (
        "chain-fk-mistyped-flag",
        ["chain", "fk", "a.urdf", "a.yaml", "--value", "1", "--relatve"],
        2,
        "pm-pin chain fk: error: unknown flag --relatve (did you mean --relative?)",
    ),
    ("export-unwritable", ["export", "mjcf", "/proc/pm_pin.xml"], 2, "'/proc/pm_pin.xml'"),
    (
        "workspace-too-long",
        ["workspace", "--resolution-deg", "0.05"],
        2,
        "about 15,565 s; raise --max-time-s",
    ),
    ("workspace-condition", ["workspace", "--max-condition", "nan"], 2, "argument --max-condition"),
    ("workspace-cone", ["workspace", "--u-joint-max-deg", "200"], 2, "argument --u-joint-max-deg"),
    ("workspace-coarse", ["workspace", "--resolution-deg", "90"], 2, "argument --resolution-deg"),
    (
        "workspace-fine",
        ["workspace", "--resolution-deg", "0.05", "--max-memory-mib", "100"],
        2,
        "poses",
    ),
    ("verify-nan", ["verify", "--xyz", "0", "nan", "0"], 2, "argument --xyz"),
    (
        "view-margin",
        ["view", "--html", "{tmp}/v.html", "--rail-margin-mm", "-1"],
        2,
        "--rail-margin-mm",
    ),
    (
        "export-microsteps",
        ["export", "linuxcnc", "{tmp}/l", "--microsteps", "0"],
        2,
        "--microsteps",
    ),
    ("export-urdf-onto-file", ["export", "urdf", "{tmp}/file.txt"], 2, "file.txt"),
    (
        "machine-export-linuxcnc-display",
        ["machine", "export", "linuxcnc", FIVE_BAR, "{tmp}/l", "--display", ""],
        2,
        "display must be one line",
    ),
    (
        "machine-export-linuxcnc-name",
        ["machine", "export", "linuxcnc", FIVE_BAR, "{tmp}/l", "--name", "Bad-Name"],
        2,
        "component name 'Bad-Name'",
    ),
    (
        "params-missing",
        ["ik", "--xyz", "0", "0", "0", "--params", "{tmp}/none.toml"],
        2,
        "not found",
    ),
    ("params-folder", ["ik", "--xyz", "0", "0", "0", "--params", "{tmp}"], 2, "folder"),
    (
        "machine-size-helix-in-a-plane",
        ["machine", "size", FIVE_BAR, "--trajectory", "helix"],
        2,
        "helix rises along Z: the task needs Z",
    ),
    (
        "machine-size-rotation-of-a-delta",
        ["machine", "size", DELTA, "--trajectory", "paper-x"],
        2,
        "the task has no A B C",
    ),
    (
        "machine-size-delta-count",
        ["machine", "size", DELTA, "--delta-mm", "1", "2"],
        2,
        "--delta-mm takes 3 numbers (X Y Z), got 2",
    ),
    (
        "machine-size-unknown-move",
        ["machine", "size", DELTA, "--trajectory", "spiral"],
        2,
        "--trajectory",
    ),
    (
        "machine-size-csv-columns",
        ["machine", "size", DELTA, "--trajectory", "{tmp}/file.txt"],
        2,
        "needs a CSV header with columns t_s, X_mm, Y_mm, Z_mm",
    ),
    (
        "machine-size-off-the-limits",  # a motion no drive can run: exit 1, where and why
        ["machine", "size", DELTA, "--delta-mm", "0", "0", "400"],
        1,
        "actuator carriage1 at",
    ),
    (
        "machine-plan-simulate-dt-without-simulate",  # a time step for no simulation
        ["machine", "plan", DELTA, "--simulate-dt-ms", "0.5"],
        2,
        "--simulate-dt-ms is the time step of --simulate: give --simulate",
    ),
    (
        "machine-plan-simulate-dt-too-coarse",
        ["machine", "plan", DELTA, "--simulate", "--simulate-dt-ms", "5"],
        2,
        "argument --simulate-dt-ms: must be <= 2, got 5",
    ),
    (
        "machine-workspace-over-the-time-budget",  # estimated first, refused with the flag
        ["machine", "workspace", FIVE_BAR, "--step-mm", "0.5", "--max-time-s", "1"],
        2,
        "raise --max-time-s to run it anyway",
    ),
    (
        "machine-workspace-level-nan",
        ["machine", "workspace", DELTA, "--levels-mm", "0", "nan"],
        2,
        "--levels-mm",
    ),
    (
        "machine-workspace-plot-folder-missing",
        ["machine", "workspace", FIVE_BAR, "--plot", "{tmp}/nope/map.png"],
        2,
        "--plot",
    ),
    (
        "machine-workspace-orientations-without-abc",  # no orientation to search
        ["machine", "workspace", FIVE_BAR, "--orientations"],
        2,
        "--orientations needs a task with A B C; five_bar's is X Y",
    ),
    (
        "machine-workspace-orientation-plot-alone",
        ["machine", "workspace", FIVE_BAR, "--orientation-plot", "{tmp}/o.png"],
        2,
        "--orientation-plot needs --orientations",
    ),
    (
        "machine-workspace-orientations-over-the-time-budget",  # timed, then refused
        ["machine", "workspace", HEXAPOD, "--orientations", *HEXAPOD_COARSE, "--max-time-s", "5"],
        2,
        "coarsen --orientation-resolution-deg",
    ),
    (
        "study-out-exists",  # the command line's words (--resume), not the API's (resume=True)
        ["study", "run", str(STUDIES / "drive_and_rod.toml"), "--out", "{tmp}", "--workers", "0"],
        2,
        "exists: continue it with --resume, or choose another --out",
    ),
]


@pytest.mark.parametrize(("name", "argv", "status", "needle"), CLI, ids=[c[0] for c in CLI])
def test_command_line_refuses(
    name: str, argv: list[str], status: int, needle: str, tmp_path: Path
) -> None:
    (tmp_path / "file.txt").write_text("a file, not a folder\n")
    before = sorted(tmp_path.rglob("*"))
    code, err = _cli([a.replace("{tmp}", str(tmp_path)) for a in argv])
    assert code == status, err
    assert needle in err, err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    assert sorted(tmp_path.rglob("*")) == before  # nothing written, not even a temp file


BIG = ("--samples", "400000")  # big CSVs: staging takes long enough to be caught


@pytest.mark.integration
def test_sigterm_during_reproduce_leaves_no_temp_file(tmp_path: Path) -> None:
    """Stop reproduce while it writes (its big CSVs are being staged): no file, no temp file."""
    out = tmp_path / "out"
    env = {**os.environ, "MPLBACKEND": "Agg"}
    proc = subprocess.Popen(
        [sys.executable, "-m", "pm_pin", "reproduce", "--out", str(out), "--no-mujoco", *BIG],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if list(tmp_path.glob(".*.tmp")) or list(tmp_path.rglob(".*.tmp")):
            break  # staging has begun
        time.sleep(0.005)
    assert proc.poll() is None, "reproduce finished before it could be stopped"
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err
    assert "terminated" in err
    assert not list(tmp_path.rglob("*.tmp")) and not out.exists()


# ------------------------------------------------------------------ 8. resources
def test_map_too_large_is_refused_with_the_estimate() -> None:
    with pytest.raises(InvalidArgument) as info:
        workspace_map(MECH, resolution=math.radians(0.05))
    text = str(info.value)
    assert "46,694,887,200 poses" in text and "MiB" in text and "workspace_summary" in text


def test_catalogue_size() -> None:
    n = len(ALL) + len(PARAM_FILES) + len(CLI) + 3
    assert n >= 80, n
