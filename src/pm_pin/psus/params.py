"""Mechanism parameters: the paper's Table 1 by default, in SI units.

:class:`MechanismParams` is immutable and validated on construction: every
length is finite and positive, and the mechanism assembles at the home pose
(R = I) with every slider inside its rail. Anything else raises
:class:`~pm_pin.errors.InvalidParameters` naming the parameter.

Parameter files are TOML with the unit in every key (``d_mm = 370.0``,
``d_angles_deg = [168.0, 288.0, 48.0]``, ``platform_mass_kg = 1.2``); keys in
``_m`` and ``_rad`` are accepted too.

**As built.** Six optional fields carry how a machine as built differs from
the design (all zero by default; a file writes them only when one is not):
``b_offset_mm`` (rail starts B_i, world frame, three [x, y, z]),
``rail_tilt_deg`` (two angles per rail, [side, lift], see
:mod:`pm_pin.psus.geometry`), ``a_offset_mm`` (platform anchors, platform
frame), ``rod_length_offset_mm`` (L_i = L + offset_i), ``center_offset_mm``
(the centre joint O1) and ``slider_zero_offset_mm`` (z_i: the travel
s_i = |B_iC_i| of slider i when its joint, the machine's step count, reads
zero: s_i = joint_i + z_i). :mod:`pm_pin.calibration` identifies them.
"""

from __future__ import annotations

import math
import os
import tomllib
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from pm_pin._io import atomic_write_text
from pm_pin.errors import InvalidParameters
from pm_pin.psus.geometry import (
    PAPER_A_ANGLES_DEG,
    PAPER_B_ANGLES_DEG,
    PAPER_D_ANGLES_DEG,
    Geometry,
)

Triple = tuple[float, float, float]
Pair = tuple[float, float]
Rows3 = tuple[Triple, Triple, Triple]
Rows2 = tuple[Pair, Pair, Pair]

_ZERO3: Triple = (0.0, 0.0, 0.0)
_ZERO_ROWS3: Rows3 = (_ZERO3, _ZERO3, _ZERO3)
_ZERO_ROWS2: Rows2 = ((0.0, 0.0), (0.0, 0.0), (0.0, 0.0))


def _deg(t: Triple) -> Triple:
    return (math.radians(t[0]), math.radians(t[1]), math.radians(t[2]))


#: Lengths must lie within [MIN_LENGTH_M, MAX_LENGTH_M] [m]: a desk-top mechanism in SI
#: units; a value outside is a unit mistake (mm given as m), not a design.
MIN_LENGTH_M = 1e-4
MAX_LENGTH_M = 100.0
#: Largest mass accepted [kg].
MAX_MASS_KG = 1e4
#: Condition number kappa_II = cond(K / (R L)) above which the home pose counts as
#: type II singular (the platform could turn with the sliders locked).
HOME_MAX_TYPE2_CONDITION = 1e8

#: Fields that are lengths [m].
_LENGTHS = ("d", "r", "L", "h1", "h2", "R", "rod_diameter", "platform_thickness")
_ANGLES = ("b_angles", "d_angles", "a_angles")
_MASSES = ("platform_mass", "rod_mass", "slider_mass", "payload_mass")
#: As-built deviations: name -> (shape, kind); kind "length" [m] or "angle" [rad].
AS_BUILT_FIELDS: dict[str, tuple[tuple[int, ...], str]] = {
    "b_offset": ((3, 3), "length"),
    "rail_tilt": ((3, 2), "angle"),
    "a_offset": ((3, 3), "length"),
    "rod_length_offset": ((3,), "length"),
    "center_offset": ((3,), "length"),
    "slider_zero_offset": ((3,), "length"),
}
#: Largest as-built deviation of a point or a length [m]: beyond it the machine is
#: another design (or a unit mistake), not an as-built error of this one.
MAX_AS_BUILT_OFFSET_M = 0.05
#: Largest rail tilt [rad] (20 deg).
MAX_RAIL_TILT_RAD = math.radians(20.0)


def _mm_number(value: Any) -> float:
    """A number given to :meth:`MechanismParams.from_mm`: refuses text and booleans."""
    if isinstance(value, str | bool):
        raise TypeError(value)
    return float(value)


@dataclass(frozen=True)
class MechanismParams:
    """Geometry, working mode and inertial parameters of the 3-PSU/S mechanism.

    Geometry (paper Table 1), lengths in [m]:
        d: Side of the ground triangle B1B2B3 (0.370).
        r: Radius of the circle through the rail tops D1D2D3 (0.112).
        L: Rod length |A_i C_i| (0.280).
        h1: Height of the base platform, i.e. of D_i above the ground (0.150).
        h2: Height of the central strut above the base platform (0.200);
            the platform centre sits at H = h1 + h2.
        R: Platform radius |O1 A_i| (0.110).
        b_angles, d_angles, a_angles: Polar angles [rad] of B_i, D_i and of the
            platform anchors a_i (paper: 210/330/90, 168/288/48, 210/330/90 deg).

    Working mode:
        ik_branch: Per leg, which intersection of the rod sphere with the rail
            the slider takes: -1 is the paper's eq. (6), s = B_iE_i - C_iE_i
            (the one nearer B_i); +1 the other one.

    Inertial and visual parameters (a plausible aluminium/steel build):
        platform_mass: Aluminium disc of radius R + 15 mm, 10 mm thick [kg] (1.3).
        rod_mass: Aluminium rod of 12 mm diameter with two rod ends [kg] (0.15).
        slider_mass: Carriage with lead-screw nut [kg] (0.40).
        payload_mass: Payload fixed to the platform [kg] (0.5).
        payload_com: Payload centre of mass in the platform frame [m] ((0, 0, 0.05)).
        rod_diameter: Rod diameter [m] (0.012).
        platform_thickness: Platform disc thickness [m] (0.010).

    As built (deviations from the design above; zero by default, see the
    module docstring and :mod:`pm_pin.psus.geometry`):
        b_offset: Displacement of B_i, world frame [m], three (x, y, z).
        rail_tilt: Per rail (side, lift) angles of its direction [rad].
        a_offset: Displacement of a_i, platform frame [m], three (x, y, z).
        rod_length_offset: L_i - L [m], per leg.
        center_offset: Displacement of O1 [m], (x, y, z).
        slider_zero_offset: z_i [m]: the travel |B_iC_i| when joint i reads 0
            (joint_i = s_i - z_i; the LinuxCNC export commands joints).
    """

    d: float = 0.370
    r: float = 0.112
    L: float = 0.280
    h1: float = 0.150
    h2: float = 0.200
    R: float = 0.110
    b_angles: Triple = field(default=_deg(PAPER_B_ANGLES_DEG))
    d_angles: Triple = field(default=_deg(PAPER_D_ANGLES_DEG))
    a_angles: Triple = field(default=_deg(PAPER_A_ANGLES_DEG))
    ik_branch: tuple[int, int, int] = (-1, -1, -1)
    platform_mass: float = 1.3
    rod_mass: float = 0.15
    slider_mass: float = 0.40
    payload_mass: float = 0.5
    payload_com: Triple = (0.0, 0.0, 0.05)
    rod_diameter: float = 0.012
    platform_thickness: float = 0.010
    b_offset: Rows3 = _ZERO_ROWS3
    rail_tilt: Rows2 = _ZERO_ROWS2
    a_offset: Rows3 = _ZERO_ROWS3
    rod_length_offset: Triple = _ZERO3
    center_offset: Triple = _ZERO3
    slider_zero_offset: Triple = _ZERO3

    def __post_init__(self) -> None:
        for name, (shape, kind) in AS_BUILT_FIELDS.items():
            object.__setattr__(self, name, _as_built(name, getattr(self, name), shape, kind))
        for name in (*_ANGLES, "payload_com"):
            object.__setattr__(self, name, _triple(name, getattr(self, name)))
        for v in self.payload_com:
            if abs(v) > MAX_LENGTH_M:
                raise InvalidParameters(
                    "payload_com", f"must be within {MAX_LENGTH_M:g} m of O1, got {v!r} m"
                )
        object.__setattr__(self, "ik_branch", _branches(self.ik_branch))
        for name in _LENGTHS + _MASSES:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(
                value, int | float | np.integer | np.floating
            ):
                raise InvalidParameters(name, f"must be a number, got {value!r}")
            value = float(value)
            object.__setattr__(self, name, value)
            if not math.isfinite(value):
                raise InvalidParameters(name, f"must be finite, got {value!r}")
            if name in _LENGTHS and not MIN_LENGTH_M <= value <= MAX_LENGTH_M:
                raise InvalidParameters(
                    name,
                    f"must be within [{MIN_LENGTH_M * 1e3:g} mm, {MAX_LENGTH_M:g} m], got "
                    f"{value!r} m ({value * 1e3:g} mm)",
                )
            if name in _MASSES and not 0.0 <= value <= MAX_MASS_KG:
                raise InvalidParameters(
                    name, f"must be within [0, {MAX_MASS_KG:g}] kg, got {value!r} kg"
                )
        for i, dl in enumerate(self.rod_length_offset):
            if not MIN_LENGTH_M <= self.L + dl <= MAX_LENGTH_M:
                raise InvalidParameters(
                    "rod_length_offset",
                    f"rod {i + 1} would be {(self.L + dl) * 1e3:g} mm long (L + offset): "
                    f"outside [{MIN_LENGTH_M * 1e3:g} mm, {MAX_LENGTH_M:g} m]",
                )
        self._check_home()

    # ------------------------------------------------------------------ checks
    def _check_home(self) -> None:
        for i, j in ((0, 1), (1, 2), (2, 0)):
            if abs(math.sin(self.a_angles[j] - self.a_angles[i])) < 1e-6:
                raise InvalidParameters(
                    "a_angles", f"platform anchors {i + 1} and {j + 1} are collinear with O1"
                )
        g = self.geometry
        for i, j in ((0, 1), (1, 2), (2, 0)):
            n = float(np.linalg.norm(np.cross(g.a[i], g.a[j])))
            if n < 1e-6 * float(np.linalg.norm(g.a[i]) * np.linalg.norm(g.a[j])):
                raise InvalidParameters(
                    "a_offset", f"platform anchors {i + 1} and {j + 1} are collinear with O1"
                )
        A = g.a + g.center
        home_s: list[float] = []
        for i in range(3):
            Li = float(g.rod_lengths[i])
            v = A[i] - g.B[i]
            t = float(g.rail_unit[i] @ v)
            dist = math.sqrt(max(float(v @ v) - t * t, 0.0))
            if dist > Li:
                raise InvalidParameters(
                    "L",
                    f"the mechanism does not assemble at home: A_{i + 1} is "
                    f"{dist * 1e3:.3f} mm from rail {i + 1}, more than L = {Li * 1e3:.3f} mm "
                    f"(lengthen L by {(dist - Li) * 1e3:.3f} mm or move the rail)",
                )
            s = t + self.ik_branch[i] * math.sqrt(Li**2 - dist**2)
            length = float(g.rail_length[i])
            if s < 0.0 or s > length:
                if s < 0:
                    where = f"{(-s) * 1e3:.3f} mm before B_{i + 1}"
                else:
                    where = f"{(s - length) * 1e3:.3f} mm past D_{i + 1}"
                name = "L" if self.ik_branch[i] == -1 else "ik_branch"
                raise InvalidParameters(
                    name,
                    f"at the home pose slider {i + 1} would sit {where} "
                    f"(s = {s * 1e3:.3f} mm on a rail of {length * 1e3:.3f} mm)",
                )
            home_s.append(s)
        # conditioning at home: rods along their rails (type I) or K singular (type II)
        l = g.a - (g.B + np.array(home_s)[:, None] * g.rail_unit - g.center)  # A_i - C_i
        lu = np.einsum("ij,ij->i", l, g.rail_unit)
        for i in range(3):
            if abs(lu[i]) < 1e-9 * float(g.rod_lengths[i]):
                raise InvalidParameters(
                    "L",
                    f"rod {i + 1} is perpendicular to its rail at home (a type I singularity: "
                    "the two IK branches meet); change L or the rail",
                )
        K = np.cross(g.a, l)
        sig = np.linalg.svd(K, compute_uv=False)
        kappa = float(sig[0] / sig[-1]) if sig[-1] > 0 else math.inf
        if kappa > HOME_MAX_TYPE2_CONDITION:
            raise InvalidParameters(
                "geometry",
                f"the home pose is type II singular (kappa_II = {kappa:.3g} > "
                f"{HOME_MAX_TYPE2_CONDITION:g}): the platform can turn with the sliders locked; "
                "change the rail angles (d_angles, b_angles) or the anchor angles",
            )

    # ------------------------------------------------------------ constructors
    @classmethod
    def from_mm(cls, **kwargs: Any) -> MechanismParams:
        """Build from lengths in [mm] and angles in [deg]; masses stay in [kg].

        Example: ``MechanismParams.from_mm(d=370, r=112, L=280, h1=150, h2=200, R=110)``.
        """
        known = {f.name for f in fields(cls)}
        out: dict[str, Any] = {}
        for key, value in kwargs.items():
            if key not in known:
                known_list = ", ".join(sorted(known))
                raise InvalidParameters(key, f"unknown parameter; known: {known_list}")
            try:
                if key in _LENGTHS:
                    out[key] = _UNITS["_mm"][0](_mm_number(value))
                elif key == "payload_com":
                    out[key] = tuple(_UNITS["_mm"][0](_mm_number(v)) for v in value)
                elif key in _ANGLES:
                    out[key] = tuple(_UNITS["_deg"][0](_mm_number(v)) for v in value)
                elif key in AS_BUILT_FIELDS:
                    unit = _UNITS["_mm" if AS_BUILT_FIELDS[key][1] == "length" else "_deg"]
                    out[key] = _nested_map(value, lambda v, f=unit[0]: f(_mm_number(v)))
                else:
                    out[key] = value
            except (TypeError, ValueError):
                unit = "mm" if key in _LENGTHS or key == "payload_com" else "deg"
                raise InvalidParameters(
                    key, f"must be a number [{unit}] (or numbers, for a triple), got {value!r}"
                ) from None
        return cls(**out)

    @property
    def as_built(self) -> bool:
        """True when any as-built deviation is not zero."""
        return any(_nonzero(getattr(self, name)) for name in AS_BUILT_FIELDS)

    def nominal(self) -> MechanismParams:
        """The same design without its as-built deviations."""
        return replace(self, **{n: _zero_like(getattr(self, n)) for n in AS_BUILT_FIELDS})

    def replace(self, **changes: Any) -> MechanismParams:
        """A copy with some fields changed (SI units), validated again."""
        return replace(self, **changes)

    @property
    def geometry(self) -> Geometry:
        """The anchor points and rails (:class:`~pm_pin.psus.geometry.Geometry`)."""
        return Geometry.from_dimensions(
            self.d,
            self.r,
            self.L,
            self.h1,
            self.h2,
            self.R,
            self.b_angles,
            self.d_angles,
            self.a_angles,
            b_offset=np.array(self.b_offset),
            rail_tilt=np.array(self.rail_tilt),
            a_offset=np.array(self.a_offset),
            rod_length_offset=np.array(self.rod_length_offset),
            center_offset=np.array(self.center_offset),
        )

    # --------------------------------------------------------------- TOML I/O
    def to_toml_dict(self) -> dict[str, Any]:
        """The parameters as a TOML-ready dict with units in the keys (mm, deg, kg).

        Each number is the shortest decimal that reads back to exactly the
        same SI value, so ``from_toml_dict(p.to_toml_dict()) == p`` and a file
        a person edits shows ``210.0``, not ``210.00000000000003``. A value that
        no decimal in mm (or deg) reads back to exactly is written in m (or rad)
        instead: x / 1000 and radians(x) do not reach every double (about 2 % of
        lengths and 9 % of angles in radians have no exact decimal in mm or deg).
        The as-built fields are written only when one of their numbers is not
        zero, so a design's file is what it always was.
        """
        out: dict[str, Any] = {}
        for name, value in asdict(self).items():
            if name in AS_BUILT_FIELDS:
                if _nonzero(value):
                    kind = AS_BUILT_FIELDS[name][1]
                    unit, si = ("_mm", "_m") if kind == "length" else ("_deg", "_rad")
                    flat = np.ravel(value).tolist()
                    if any(_shortest(v, _UNITS[unit]) is None for v in flat):
                        out[f"{name}{si}"] = _as_lists(value)  # exact in SI
                    else:
                        out[f"{name}{unit}"] = _as_lists(
                            _nested_map(value, lambda v, u=_UNITS[unit]: _shortest(v, u))
                        )
            elif name in _LENGTHS or name == "payload_com":
                out.update(_in_unit(name, value, "_mm", "_m"))
            elif name in _ANGLES:
                out.update(_in_unit(name, value, "_deg", "_rad"))
            elif name in _MASSES:
                out[f"{name}_kg"] = value
            else:
                out[name] = list(value)
        return out

    @classmethod
    def from_toml_dict(cls, data: dict[str, Any], where: str = "") -> MechanismParams:
        """Inverse of :meth:`to_toml_dict`; also accepts ``_m`` and ``_rad`` keys.

        ``where`` (a file name) prefixes the key in every error.
        """

        def bad(key: str, reason: str) -> InvalidParameters:
            return InvalidParameters(key, reason, where or None)

        if not isinstance(data, dict):
            raise bad("[mechanism]", f"must be a table of parameters, got {data!r}")
        kwargs: dict[str, Any] = {}
        known = {f.name for f in fields(cls)}
        for key, value in data.items():
            name, suffix = _split_unit(key)
            if name not in known:
                raise bad(key, f"unknown key; known: {', '.join(sorted(known))}")
            allowed = _UNIT_SUFFIXES.get(name, ("",))
            if suffix not in allowed:
                want = " or ".join(f"{name}{a}" for a in allowed)
                raise bad(
                    key,
                    f"wrong or missing unit: write {want}" if suffix else f"needs a unit: {want}",
                )
            if name in kwargs:
                raise bad(key, f"{name!r} is given twice")
            to_si = _UNITS.get(suffix)
            if name in AS_BUILT_FIELDS:
                shape = AS_BUILT_FIELDS[name][0]
                if not _nested_ok(value, shape):
                    want = " x ".join(map(str, shape))
                    raise bad(key, f"must be {want} numbers (nested lists), got {value!r}")
                kwargs[name] = _nested_map(value, lambda v, f=to_si[0]: f(float(v)))
                continue
            items = value if isinstance(value, list) else [value]
            if name == "ik_branch":
                ok = all(isinstance(v, int) and not isinstance(v, bool) for v in items)
            else:
                ok = all(_is_number(v) for v in items)
            if not ok or isinstance(value, dict):
                raise bad(key, f"must be a number or a list of numbers, got {value!r}")
            conv = [v if to_si is None else to_si[0](float(v)) for v in items]
            kwargs[name] = tuple(conv) if isinstance(value, list) else conv[0]
        try:
            return cls(**kwargs)
        except InvalidParameters as exc:
            if not where:
                raise
            raise InvalidParameters(exc.parameter, exc.reason, where) from None

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> MechanismParams:
        """Read a TOML parameter file (see the module docstring for its keys).

        The file holds a ``[mechanism]`` table (or the keys at the top level,
        without any table). An empty file, another table, a value where the
        table belongs, text that is not UTF-8 or TOML: each an
        :class:`~pm_pin.errors.InvalidParameters` naming the file.
        """
        p = Path(path)
        where = str(path)
        try:
            raw = p.read_bytes()
        except FileNotFoundError:
            raise InvalidParameters(where, "parameter file not found") from None
        except IsADirectoryError:
            raise InvalidParameters(where, "is a folder, not a parameter file") from None
        except OSError as exc:
            raise InvalidParameters(where, f"cannot read: {exc.strerror}") from None
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise InvalidParameters(
                where, f"not UTF-8 text (byte {exc.start}: {exc.reason}); save it as UTF-8"
            ) from None
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise InvalidParameters(where, f"not valid TOML: {exc}") from None
        if not data:
            raise InvalidParameters(
                where,
                "the file is empty: write a [mechanism] table with the parameters that differ "
                "from the paper's Table 1 (an empty [mechanism] table means Table 1 itself)",
            )
        if "mechanism" in data:
            extra = sorted(set(data) - {"mechanism"})
            if extra:
                raise InvalidParameters(extra[0], "unknown table or key next to [mechanism]", where)
            return cls.from_toml_dict(data["mechanism"], where)
        tables = [k for k, v in data.items() if isinstance(v, dict)]
        if tables:
            raise InvalidParameters(
                f"[{tables[0]}]", "unknown table; the parameters go in [mechanism]", where
            )
        return cls.from_toml_dict(data, where)

    def toml_text(self) -> str:
        """The text of the parameter file :meth:`save` writes."""
        import tomli_w

        text = (
            "# pm_pin mechanism parameters: lengths in mm, angles in deg, masses in kg "
            "(m or rad where a value has no exact decimal in mm or deg)\n"
        )
        if self.as_built:
            text += "# as built: the *_offset and rail_tilt keys are deviations from the design\n"
        return text + tomli_w.dumps({"mechanism": self.to_toml_dict()})

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write a TOML parameter file atomically (a partial file is never left behind)."""
        atomic_write_text(Path(path), self.toml_text())


#: The unit suffixes each kind of field accepts in a parameter file.
_UNIT_SUFFIXES: dict[str, tuple[str, ...]] = {
    **{n: ("_mm", "_m") for n in (*_LENGTHS, "payload_com")},
    **{n: ("_deg", "_rad") for n in _ANGLES},
    **{n: ("_kg",) for n in _MASSES},
    **{
        n: ("_mm", "_m") if kind == "length" else ("_deg", "_rad")
        for n, (_, kind) in AS_BUILT_FIELDS.items()
    },
}

#: Unit suffix -> (to SI, from SI). One pair per unit, so files round-trip exactly.
_UNITS: dict[str, tuple[Any, Any]] = {
    "_mm": (lambda x: x / 1000.0, lambda x: x * 1000.0),
    "_m": (lambda x: x, lambda x: x),
    "_deg": (math.radians, math.degrees),
    "_rad": (lambda x: x, lambda x: x),
    "_kg": (lambda x: x, lambda x: x),
}


def _split_unit(key: str) -> tuple[str, str]:
    """``d_mm`` -> (``d``, ``_mm``); a key with no known unit suffix -> (key, "")."""
    for suffix in ("_mm", "_m", "_deg", "_rad", "_kg"):
        if key.endswith(suffix):
            return key[: -len(suffix)], suffix
    return key, ""


def _shortest(value: float, unit: tuple[Any, Any]) -> float | None:
    """The shortest decimal in the file's unit that converts back to exactly ``value``,
    or None if there is none (17 significant digits name every double there is)."""
    to_si, from_si = unit
    x = from_si(value)
    for digits in range(1, 18):
        d = float(f"{x:.{digits}g}")
        if to_si(d) == value:
            return d
    return None


def _in_unit(name: str, value: Any, unit: str, si: str) -> dict[str, Any]:
    """``{name + unit: decimals}``, or ``{name + si: value}`` when a number has no exact
    decimal in ``unit`` (a triple is written whole in one unit)."""
    many = isinstance(value, tuple | list)
    values = [float(v) for v in value] if many else [float(value)]
    decimals = [_shortest(v, _UNITS[unit]) for v in values]
    if None in decimals:
        key, numbers = f"{name}{si}", values
    else:
        key, numbers = f"{name}{unit}", decimals
    return {key: numbers if many else numbers[0]}


def _is_number(v: Any) -> bool:
    return not isinstance(v, bool) and isinstance(v, int | float | np.integer | np.floating)


def _branches(value: Any) -> tuple[int, int, int]:
    """-1/+1 per leg from one int or three; anything else is refused."""
    if isinstance(value, int | np.integer) and not isinstance(value, bool):
        value = (int(value),) * 3
    ok = (
        isinstance(value, tuple | list | np.ndarray)
        and len(value) == 3
        and all(_is_number(b) and float(b) in (-1.0, 1.0) for b in value)
    )
    if not ok:
        raise InvalidParameters(
            "ik_branch", f"must be -1 or +1, or one of them per leg (3 values), got {value!r}"
        )
    return (int(value[0]), int(value[1]), int(value[2]))


def _triple(name: str, value: Any) -> Triple:
    if isinstance(value, str | bytes) or not hasattr(value, "__iter__"):
        raise InvalidParameters(name, f"must be three numbers, got {value!r}")
    items = list(value)
    if not all(_is_number(v) for v in items):
        raise InvalidParameters(name, f"must be three numbers, got {value!r}")
    t = tuple(float(v) for v in items)
    if len(t) != 3 or not all(math.isfinite(v) for v in t):
        raise InvalidParameters(name, f"must be three finite numbers, got {value!r}")
    return (t[0], t[1], t[2])


def _nested_map(value: Any, f: Any) -> Any:
    """``value`` (a number or nested sequences of numbers) with ``f`` applied to each
    number, sequences turned into tuples."""
    if isinstance(value, list | tuple | np.ndarray):
        return tuple(_nested_map(v, f) for v in value)
    return f(value)


def _as_lists(value: Any) -> Any:
    """Nested tuples as nested lists (what a TOML reader gives back)."""
    if isinstance(value, tuple):
        return [_as_lists(v) for v in value]
    return value


def _nested_ok(value: Any, shape: tuple[int, ...]) -> bool:
    """True when ``value`` is nested lists of numbers of exactly this shape."""
    if not shape:
        return _is_number(value)
    return (
        isinstance(value, list | tuple)
        and len(value) == shape[0]
        and all(_nested_ok(v, shape[1:]) for v in value)
    )


def _nonzero(value: Any) -> bool:
    if isinstance(value, tuple):
        return any(_nonzero(v) for v in value)
    return value != 0.0


def _zero_like(value: Any) -> Any:
    if isinstance(value, tuple):
        return tuple(_zero_like(v) for v in value)
    return 0.0


def _as_built(name: str, value: Any, shape: tuple[int, ...], kind: str) -> Any:
    """An as-built deviation as nested tuples of floats, checked: shape, finite, small."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    want = " x ".join(map(str, shape))
    if not _nested_ok(value, shape):
        raise InvalidParameters(name, f"must be {want} numbers, got {value!r}")
    out = _nested_map(value, float)
    flat = np.asarray(out, dtype=float).ravel()
    if not np.all(np.isfinite(flat)):
        raise InvalidParameters(name, f"must be finite, got {value!r}")
    if kind == "length":
        big = float(np.max(np.abs(flat)))
        if big > MAX_AS_BUILT_OFFSET_M:
            raise InvalidParameters(
                name,
                f"an as-built deviation of {big * 1e3:g} mm is more than "
                f"{MAX_AS_BUILT_OFFSET_M * 1e3:g} mm: that is another design (or mm given as m)",
            )
    else:
        big = float(np.max(np.abs(flat)))
        if big > MAX_RAIL_TILT_RAD:
            raise InvalidParameters(
                name,
                f"a rail tilt of {math.degrees(big):g} deg is more than "
                f"{math.degrees(MAX_RAIL_TILT_RAD):g} deg: that is another design "
                "(or deg given as rad)",
            )
    return out
