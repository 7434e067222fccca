"""The machine file: a closed chain, its task coordinates, actuators and drives, in TOML.

A machine file names a chain (URDF + closure YAML, paths relative to the
file), the frame the task coordinates are of, and per actuated joint its
limits and drive. Units are in every key, as in the parameter files: lengths
``_mm``, angles ``_deg``, masses ``_kg``, rates ``_mm_s`` / ``_deg_s``,
accelerations ``_mm_s2`` / ``_deg_s2``. Every refusal is a
:class:`~pm_pin.errors.DescriptionError` whose ``where`` is ``FILE: key`` and
whose message quotes the value. The format, with every key (docs/machines.md
has the same text)::

    [machine]
    name = "kossel"                 # a label
    description = "..."             # optional
    urdf = "kossel.urdf"            # the chain, relative to this file
    closures = "kossel.yaml"        # its closure YAML (example-parallel-robots style)
    tool_frame = "effector"         # a frame of the URDF: the task coordinates are its pose
    task = ["X", "Y", "Z"]          # LinuxCNC letters, in this order, each at most once
    payload_kg = 0.2                # optional: a point mass at the tool frame's origin

    [home]                          # home in task coordinates, one key per task letter
    X_mm = 0.0
    Y_mm = 0.0
    Z_mm = 100.0

    [[actuator]]                    # one table per name_mot joint, in name_mot order
    joint = "carriage1"
    offset_mm = 319.3               # machine value = URDF joint value + offset (default 0)
    home_mm = 319.3                 # the machine value at home
    min_mm = 150.0                  # position limits (machine values)
    max_mm = 450.0
    max_velocity_mm_s = 300.0
    max_acceleration_mm_s2 = 3000.0
    [actuator.drive]
    motor = "nema17-17hs19-2004s1"  # a pm_pin.drive.MOTORS preset, or an inline table
    microsteps = 16                 # optional (default 8)
    supply_V = 24.0                 # optional (default 24)
    belt = { pitch_mm = 2.0, teeth = 20 }   # prismatic: belt (or pitch_diameter_mm) ...
    # screw = "tr8x8"                       # ... or a pm_pin.drive.SCREWS preset / table
    # gear_ratio = 5.0                      # revolute: motor turns per joint turn ...
    # direct = true                         # ... or the motor on the joint

Prismatic joints take ``_mm`` keys and revolute joints ``_deg`` keys. An
inline motor is ``{ name, holding_torque_N_m, rated_current_A, resistance_ohm,
inductance_mH, rotor_inertia_g_cm2, full_steps }``; an inline screw
``{ name, lead_mm, diameter_mm, kind, friction }``; a belt ``{ pitch_mm,
teeth }`` or ``{ pitch_diameter_mm }``, optionally ``efficiency``; a gear
``gear_efficiency`` next to ``gear_ratio``.

**Task coordinates.** X Y Z are the tool frame's origin in the world frame
[mm]; A B C its orientation [deg], A about X, B about Y, C about Z of the
world, composed R = Rz(C) Ry(B) Rx(A) (roll A, pitch B, yaw C: URDF's rpy and
LinuxCNC's ``PmRpy``, the convention genhexkins uses; checked against
genhexkins later). A B C are given all together or not at all; the position
letters may be any subset (X Y for a planar machine): the coordinates not in
the task are not commanded (a planar machine's Z, a delta's orientation), and
:meth:`~pm_pin.machine.model.Machine.verify` checks that they do not move.
"""

from __future__ import annotations

import math
import os
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pm_pin.drive.motor import MOTORS, StepperMotor
from pm_pin.drive.screw import SCREWS, LeadScrew
from pm_pin.drive.transmission import AxisDrive, Belt, Gearbox
from pm_pin.errors import DescriptionError

#: The task letters, in LinuxCNC's order.
LETTERS = ("X", "Y", "Z", "A", "B", "C")
#: Unit of each letter on the file and the command line, and its factor to SI.
LETTER_UNIT = {"X": "mm", "Y": "mm", "Z": "mm", "A": "deg", "B": "deg", "C": "deg"}
_TO_SI = {"mm": 1e-3, "deg": math.pi / 180.0}

MACHINE_KEYS = ("name", "description", "urdf", "closures", "tool_frame", "task", "payload_kg")
_ACTUATOR_KEYS = ("joint", "offset", "home", "min", "max", "max_velocity", "max_acceleration")


@dataclass(frozen=True)
class ActuatorSpec:
    """One actuated joint of a machine file (SI: m or rad).

    Attributes:
        joint: The URDF joint (a ``name_mot`` entry).
        kind: ``"prismatic"`` or ``"revolute"`` (from the unit of its keys).
        offset: Machine value minus URDF joint value [m] or [rad].
        home: Machine value at home [m] or [rad].
        lower, upper: Position limits of the machine value [m] or [rad].
        max_velocity: [m/s] or [rad/s]; max_acceleration: [m/s^2] or [rad/s^2].
        drive: The motor and transmission.
    """

    joint: str
    kind: str
    offset: float
    home: float
    lower: float
    upper: float
    max_velocity: float
    max_acceleration: float
    drive: AxisDrive


@dataclass(frozen=True)
class MachineSpec:
    """The contents of a machine file (SI units; paths resolved).

    Attributes:
        path: The machine file.
        name, description: Labels.
        urdf, closures: The chain's files.
        tool_frame: The frame whose pose the task coordinates are.
        task: The task letters, in LinuxCNC order.
        home_task: Home, per task letter [m] or [rad].
        payload: Point mass at the tool frame [kg].
        actuators: Per actuated joint, in file order.
    """

    path: Path
    name: str
    description: str
    urdf: Path
    closures: Path
    tool_frame: str
    task: tuple[str, ...]
    home_task: tuple[float, ...]
    payload: float
    actuators: tuple[ActuatorSpec, ...]


class _Reader:
    """Key checks that name the file, the key and the value."""

    def __init__(self, where: str) -> None:
        self.where = where

    def bad(self, key: str, what: str) -> DescriptionError:
        return DescriptionError(f"{self.where}: {key}", what)

    def table(self, data: Any, key: str, required: bool = True) -> dict[str, Any]:
        if data is None and not required:
            return {}
        if not isinstance(data, dict):
            raise self.bad(key, f"must be a table, got {data!r}")
        return data

    def known(self, data: dict[str, Any], key: str, allowed: set[str]) -> None:
        for k in data:
            if k not in allowed:
                raise self.bad(
                    f"{key}.{k}" if key else k,
                    f"unknown key (value {data[k]!r}); known: {', '.join(sorted(allowed))}",
                )

    def string(self, data: dict[str, Any], key: str, prefix: str, required: bool = True) -> str:
        if key not in data:
            if required:
                raise self.bad(f"{prefix}{key}", "missing")
            return ""
        value = data[key]
        if not isinstance(value, str) or (required and not value.strip()):
            raise self.bad(f"{prefix}{key}", f"must be a non-empty string, got {value!r}")
        return value

    def number(
        self,
        data: dict[str, Any],
        key: str,
        prefix: str,
        lo: float | None = None,
        lo_open: bool = False,
        default: float | None = None,
    ) -> float:
        if key not in data:
            if default is None:
                raise self.bad(f"{prefix}{key}", "missing")
            return default
        value = data[key]
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.bad(f"{prefix}{key}", f"must be a number, got {value!r}")
        x = float(value)
        if not math.isfinite(x):
            raise self.bad(f"{prefix}{key}", f"must be finite, got {value!r}")
        if lo is not None and (x <= lo if lo_open else x < lo):
            op = ">" if lo_open else ">="
            raise self.bad(f"{prefix}{key}", f"must be {op} {lo:g}, got {value!r}")
        return x

    def whole(self, data: dict[str, Any], key: str, prefix: str, default: int) -> int:
        if key not in data:
            return default
        value = data[key]
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise self.bad(f"{prefix}{key}", f"must be a whole number >= 1, got {value!r}")
        return int(value)


def _read_toml(path: Path) -> dict[str, Any]:
    where = str(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise DescriptionError(where, "machine file not found") from None
    except IsADirectoryError:
        raise DescriptionError(where, "is a folder, not a machine file") from None
    except OSError as exc:
        raise DescriptionError(where, f"cannot read: {exc.strerror}") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise DescriptionError(where, f"not UTF-8 text (byte {exc.start}: {exc.reason})") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise DescriptionError(where, f"not valid TOML: {exc}") from None


def load_machine_spec(path: str | os.PathLike[str]) -> MachineSpec:
    """Read and check a machine file (module docstring); the chain is not loaded here.

    Raises:
        DescriptionError: ``FILE: key`` and what is wrong with its value.
    """
    p = Path(path)
    data = _read_toml(p)
    r = _Reader(str(path))
    r.known(data, "", {"machine", "home", "actuator"})
    mach = r.table(data.get("machine"), "[machine]")
    r.known(mach, "machine", set(MACHINE_KEYS))
    name = r.string(mach, "name", "machine.")
    description = r.string(mach, "description", "machine.", required=False)
    files = []
    for key in ("urdf", "closures"):
        rel = r.string(mach, key, "machine.")
        f = (p.parent / rel).resolve()
        if not f.is_file():
            raise r.bad(f"machine.{key}", f"no such file {rel!r} (relative to the machine file)")
        files.append(f)
    tool = r.string(mach, "tool_frame", "machine.")
    task = _task(r, mach.get("task"))
    payload = r.number(mach, "payload_kg", "machine.", lo=0.0, default=0.0)
    home = r.table(data.get("home"), "[home]")
    want = {f"{k}_{LETTER_UNIT[k]}" for k in task}
    for k in home:
        if k not in want:
            raise r.bad(
                f"home.{k}",
                f"not a task coordinate of this machine (value {home[k]!r}); the home keys "
                f"are {', '.join(sorted(want))}",
            )
    home_task = tuple(
        r.number(home, f"{k}_{LETTER_UNIT[k]}", "home.") * _TO_SI[LETTER_UNIT[k]] for k in task
    )
    acts = data.get("actuator")
    if not isinstance(acts, list) or not acts:
        raise r.bad("[[actuator]]", f"give one [[actuator]] table per actuated joint, got {acts!r}")
    actuators = tuple(_actuator(r, a, i + 1) for i, a in enumerate(acts))
    joints = [a.joint for a in actuators]
    for i, j in enumerate(joints):
        if j in joints[:i]:
            raise r.bad(f"actuator {i + 1}.joint", f"{j!r} is given twice")
    return MachineSpec(
        p, name, description, files[0], files[1], tool, task, home_task, payload, actuators
    )


def _task(r: _Reader, value: Any) -> tuple[str, ...]:
    if value is None:
        raise r.bad("machine.task", "missing: a list of LinuxCNC letters, e.g. ['X', 'Y', 'Z']")
    if not isinstance(value, list) or not value or not all(isinstance(v, str) for v in value):
        raise r.bad("machine.task", f"must be a list of letters X Y Z A B C, got {value!r}")
    letters = [v.upper() for v in value]
    for v in letters:
        if v not in LETTERS:
            raise r.bad("machine.task", f"{v!r} is not one of X Y Z A B C (value {value!r})")
    if len(set(letters)) != len(letters):
        raise r.bad("machine.task", f"a letter is given twice: {value!r}")
    if letters != [k for k in LETTERS if k in letters]:
        raise r.bad("machine.task", f"write the letters in the order X Y Z A B C, got {value!r}")
    angles = [k for k in letters if k in "ABC"]
    if angles and len(angles) != 3:
        raise r.bad(
            "machine.task",
            f"give A, B and C together or none of them (an orientation is three angles), "
            f"got {value!r}",
        )
    return tuple(letters)


def _actuator(r: _Reader, a: Any, n: int) -> ActuatorSpec:
    pre = f"actuator {n}."
    a = r.table(a, f"actuator {n}")
    joint = r.string(a, "joint", pre)
    units = {k.rsplit("_", 1)[-1] for k in a if k.startswith(("home_", "min_", "max_", "offset_"))}
    units -= {"s", "s2"}
    if units == {"mm"}:
        kind, u = "prismatic", "mm"
    elif units == {"deg"}:
        kind, u = "revolute", "deg"
    else:
        raise r.bad(
            f"actuator {n} ({joint})",
            "every length key in _mm (prismatic joint) or every angle key in _deg (revolute "
            f"joint), not both and not neither; got keys {sorted(a)}",
        )
    allowed = (
        {"joint", "drive"}
        | {f"{k}_{u}" for k in ("offset", "home", "min", "max")}
        | {f"max_velocity_{u}_s", f"max_acceleration_{u}_s2"}
    )
    r.known(a, f"actuator {n}", allowed)
    si = _TO_SI[u]
    offset = r.number(a, f"offset_{u}", pre, default=0.0) * si
    home = r.number(a, f"home_{u}", pre) * si
    lower = r.number(a, f"min_{u}", pre) * si
    upper = r.number(a, f"max_{u}", pre) * si
    if not lower < upper:
        raise r.bad(f"{pre}max_{u}", f"must be above min_{u} ({lower / si:g}), got {upper / si:g}")
    if not lower <= home <= upper:
        raise r.bad(
            f"{pre}home_{u}", f"{home / si:g} lies outside min..max {lower / si:g}..{upper / si:g}"
        )
    vmax = r.number(a, f"max_velocity_{u}_s", pre, lo=0.0, lo_open=True) * si
    amax = r.number(a, f"max_acceleration_{u}_s2", pre, lo=0.0, lo_open=True) * si
    drive = _drive(r, a.get("drive"), f"{pre}drive.", kind)
    return ActuatorSpec(joint, kind, offset, home, lower, upper, vmax, amax, drive)


def _motor(r: _Reader, value: Any, key: str) -> StepperMotor:
    if isinstance(value, str):
        if value not in MOTORS:
            raise r.bad(key, f"no motor preset {value!r}; presets: {', '.join(sorted(MOTORS))}")
        return MOTORS[value]
    t = r.table(value, key)
    fields = {
        "holding_torque_N_m": 1.0,
        "rated_current_A": 1.0,
        "resistance_ohm": 1.0,
        "inductance_mH": 1e-3,
        "rotor_inertia_g_cm2": 1e-7,
    }
    r.known(t, key, {"name", "full_steps", *fields})
    vals = {k: r.number(t, k, f"{key}.", lo=0.0, lo_open=True) * f for k, f in fields.items()}
    try:
        return StepperMotor(
            r.string(t, "name", f"{key}.", required=False) or "inline",
            vals["holding_torque_N_m"],
            vals["rated_current_A"],
            vals["resistance_ohm"],
            vals["inductance_mH"],
            vals["rotor_inertia_g_cm2"],
            full_steps=r.whole(t, "full_steps", f"{key}.", 200),
        )
    except ValueError as exc:
        raise r.bad(key, str(exc)) from None


def _screw(r: _Reader, value: Any, key: str) -> LeadScrew:
    if isinstance(value, str):
        if value not in SCREWS:
            raise r.bad(key, f"no screw preset {value!r}; presets: {', '.join(sorted(SCREWS))}")
        return SCREWS[value]
    t = r.table(value, key)
    r.known(t, key, {"name", "lead_mm", "diameter_mm", "kind", "friction"})
    kind = t.get("kind", "trapezoidal")
    if kind not in ("trapezoidal", "ball"):
        raise r.bad(f"{key}.kind", f"must be 'trapezoidal' or 'ball', got {kind!r}")
    try:
        return LeadScrew(
            r.string(t, "name", f"{key}.", required=False) or "inline",
            lead=r.number(t, "lead_mm", f"{key}.", lo=0.0, lo_open=True) * 1e-3,
            diameter=r.number(t, "diameter_mm", f"{key}.", lo=0.0, lo_open=True) * 1e-3,
            kind=kind,
            friction=r.number(t, "friction", f"{key}.", lo=0.0, default=0.15),
        )
    except ValueError as exc:
        raise r.bad(key, str(exc)) from None


def _belt(r: _Reader, value: Any, key: str) -> Belt:
    t = r.table(value, key)
    r.known(t, key, {"name", "pitch_mm", "teeth", "pitch_diameter_mm", "efficiency"})
    name = r.string(t, "name", f"{key}.", required=False) or "belt"
    eff = r.number(t, "efficiency", f"{key}.", lo=0.0, lo_open=True, default=0.95)
    try:
        if "pitch_diameter_mm" in t:
            if "pitch_mm" in t or "teeth" in t:
                raise r.bad(key, f"give pitch_mm and teeth, or pitch_diameter_mm, not both: {t!r}")
            d = r.number(t, "pitch_diameter_mm", f"{key}.", lo=0.0, lo_open=True) * 1e-3
            return Belt.from_pitch_diameter(name, d, efficiency=eff)
        pitch = r.number(t, "pitch_mm", f"{key}.", lo=0.0, lo_open=True) * 1e-3
        if "teeth" not in t:
            raise r.bad(f"{key}.teeth", "missing (the drive pulley's tooth count)")
        teeth = r.whole(t, "teeth", f"{key}.", 1)
        return Belt.from_teeth(name, pitch, teeth, efficiency=eff)
    except ValueError as exc:
        if isinstance(exc, DescriptionError):
            raise
        raise r.bad(key, str(exc)) from None


def _drive(r: _Reader, value: Any, pre: str, kind: str) -> AxisDrive:
    key = pre.rstrip(".")
    t = r.table(value, key)
    allowed = {"motor", "microsteps", "supply_V"}
    allowed |= (
        {"screw", "belt"} if kind == "prismatic" else {"gear_ratio", "gear_efficiency", "direct"}
    )
    r.known(t, key, allowed)
    if "motor" not in t:
        raise r.bad(f"{pre}motor", "missing: a pm_pin.drive.MOTORS preset or an inline table")
    motor = _motor(r, t["motor"], f"{pre}motor")
    if kind == "prismatic":
        if ("screw" in t) == ("belt" in t):
            raise r.bad(key, f"a prismatic joint takes one of screw or belt, got keys {sorted(t)}")
        tr: LeadScrew | Belt | Gearbox = (
            _screw(r, t["screw"], f"{pre}screw")
            if "screw" in t
            else _belt(r, t["belt"], f"{pre}belt")
        )
    else:
        direct = t.get("direct", False)
        if not isinstance(direct, bool):
            raise r.bad(f"{pre}direct", f"must be true or false, got {direct!r}")
        if direct == ("gear_ratio" in t):
            raise r.bad(
                key, f"a revolute joint takes gear_ratio or direct = true, got keys {sorted(t)}"
            )
        if direct:
            tr = Gearbox.direct()
        else:
            ratio = r.number(t, "gear_ratio", pre, lo=0.0, lo_open=True)
            eff = r.number(t, "gear_efficiency", pre, lo=0.0, lo_open=True, default=0.9)
            try:
                tr = Gearbox("gear", ratio, eff)
            except ValueError as exc:
                raise r.bad(f"{pre}gear_efficiency", str(exc)) from None
    microsteps = r.whole(t, "microsteps", pre, 8)
    supply = r.number(t, "supply_V", pre, lo=0.0, lo_open=True, default=24.0)
    return AxisDrive(motor, tr, microsteps, supply)
