"""The closure YAML: which frames close the loops, how, and which joints are actuated.

The convention is Gepetto's ``example-parallel-robots`` one, the nearest thing
to a standard for closed chains described as a URDF tree plus a sidecar file:

- ``closed_loop``: a list of ``[frame_a, frame_b]`` pairs that must coincide;
- ``type``: per pair, ``'3d'`` (the frame origins coincide: a spherical joint
  at the cut) or ``'6d'`` (the frames coincide: the cut link is welded back);
- ``name_mot``: the actuated joints;
- ``joint_name`` / ``joint_type`` (optional): joints the loader replaces by
  another kind: ``SPHERICAL`` (a ball joint at the joint's origin),
  ``UJOINT_AB`` (two revolutes about the local axes A then B, each one of
  X/Y/Z, named ``<joint>_A`` and ``<joint>_B``), ``FIXED`` (locked at 0);
  see :mod:`pm_pin.chain.replace`;

plus pm_pin's own optional keys under ``pm_pin`` (``home``: joint name -> value
[m] or [rad]; anything else is kept in :attr:`ClosureSpec.extras` for the
client that wrote it). Types are lower-cased ('3D' is '3d'), replacement
kinds upper-cased. Any other top-level key is refused (a typo would
otherwise be silently ignored), as is a value of the wrong type.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import yaml

from pm_pin.errors import DescriptionError

#: Closure types and the number of scalar constraints each imposes.
CLOSURE_ROWS = {"3d": 3, "6d": 6}
#: Top-level keys of a closure YAML.
KEYS = ("closed_loop", "type", "name_mot", "joint_name", "joint_type", "pm_pin")
#: Joint replacements of ``joint_type`` (``UJOINT_AB`` with A, B in X, Y, Z, A != B).
REPLACEMENTS = ("SPHERICAL", "FIXED", *(f"UJOINT_{a}{b}" for a in "XYZ" for b in "XYZ" if a != b))


@dataclass(frozen=True)
class ClosureSpec:
    """The contents of a closure YAML.

    Attributes:
        pairs: Per closure, the two frame names that must coincide.
        types: Per closure, ``'3d'`` or ``'6d'`` (lower case).
        actuated: Names of the actuated joints (``name_mot``), in order.
        replace_names, replace_types: ``joint_name``/``joint_type``.
        home: Joint name -> home value [m] or [rad] (``pm_pin.home``); may be empty.
        extras: The other keys under ``pm_pin``, for the client that wrote them.
        source: The YAML's file (or label) in error messages; None when not known
            (the loader then names the description).
    """

    pairs: tuple[tuple[str, str], ...]
    types: tuple[str, ...]
    actuated: tuple[str, ...]
    replace_names: tuple[str, ...] = ()
    replace_types: tuple[str, ...] = ()
    home: dict[str, float] = field(default_factory=dict)
    extras: dict[str, Any] = field(default_factory=dict)
    source: str | None = field(default=None, compare=False)

    # the typed extras a client reads: checked here, as the keys above, naming the
    # file, the key and the value
    def _extra_at(self, key: str, where: str | None) -> str:
        label = where or self.source or "closure YAML"
        return f"{label}: pm_pin.{key}"

    def extra_name(self, key: str, default: str, where: str | None = None) -> str:
        """``pm_pin.<key>`` as one name (``default`` when absent).

        Raises:
            DescriptionError: the value is not a string.
        """
        value = self.extras.get(key, default)
        if not isinstance(value, str):
            raise DescriptionError(
                self._extra_at(key, where), f"must be a name (a string), got {value!r}"
            )
        return value

    def extra_names(
        self, key: str, default: Sequence[str], count: int | None = None, where: str | None = None
    ) -> tuple[str, ...]:
        """``pm_pin.<key>`` as a list of names (``default`` when absent), of ``count`` if given.

        Raises:
            DescriptionError: not a list of strings, or not ``count`` of them.
        """
        value = self.extras.get(key, list(default))
        if not isinstance(value, list) or not all(isinstance(s, str) for s in value):
            raise DescriptionError(
                self._extra_at(key, where), f"must be a list of names, got {value!r}"
            )
        if count is not None and len(value) != count:
            raise DescriptionError(
                self._extra_at(key, where), f"must list {count} names, got {value!r}"
            )
        return tuple(value)

    def extra_numbers(
        self,
        key: str,
        default: Sequence[float],
        count: int,
        unit: str,
        where: str | None = None,
    ) -> tuple[float, ...]:
        """``pm_pin.<key>`` as ``count`` finite numbers in ``unit`` (``default`` when absent).

        Raises:
            DescriptionError: not a list of ``count`` finite numbers (a string or a
                boolean is not a number).
        """
        value = self.extras.get(key, list(default))
        at = self._extra_at(key, where)
        if not isinstance(value, list) or len(value) != count:
            raise DescriptionError(at, f"must list {count} numbers [{unit}], got {value!r}")
        return tuple(_number(v, f"{at}[{k}]", unit) for k, v in enumerate(value))


def _number(value: Any, at: str, unit: str) -> float:
    """``value`` as a finite float; else a DescriptionError at ``at`` naming the value."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise DescriptionError(at, f"must be a number [{unit}], got {value!r}")
    if not math.isfinite(value):
        raise DescriptionError(at, f"must be finite, got {value!r}")
    return float(value)


def _string_list(data: dict[str, Any], key: str, where: str, required: bool) -> list[str]:
    if key not in data or data[key] is None:
        if required:
            raise DescriptionError(where, f"missing key {key!r}")
        return []
    value = data[key]
    if not isinstance(value, list) or not all(isinstance(s, str) for s in value):
        raise DescriptionError(f"{where}: {key}", f"must be a list of names, got {value!r}")
    return list(value)


def parse_closure_yaml(text: str, where: str | None = None) -> ClosureSpec:
    """Read a closure YAML (module docstring for the keys).

    ``where`` names the YAML (its path) in error messages, here and in the
    loader's (:attr:`ClosureSpec.source`); default ``"closure YAML"``.

    Raises:
        DescriptionError: on invalid YAML, a missing key, a value of the wrong
            type, an unknown closure type or a length mismatch, naming the key.
    """
    source = where
    where = "closure YAML" if where is None else where
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise DescriptionError(where, f"not valid YAML: {exc}") from None
    if not isinstance(data, dict):
        raise DescriptionError(where, "expected a mapping at the top level")
    unknown = [str(k) for k in data if k not in KEYS]
    if unknown:
        raise DescriptionError(
            where, f"unknown key(s) {unknown}: the keys of a closure YAML are {list(KEYS)}"
        )
    if "closed_loop" not in data:
        raise DescriptionError(where, "missing key 'closed_loop'")
    loops = data["closed_loop"]
    if not isinstance(loops, list) or not all(
        isinstance(p, list) and len(p) == 2 and all(isinstance(s, str) for s in p) for p in loops
    ):
        raise DescriptionError(
            f"{where}: closed_loop", f"must be a list of [frame, frame] pairs, got {loops!r}"
        )
    for k, (a, b) in enumerate(loops):
        if a == b:
            raise DescriptionError(
                f"{where}: closed_loop[{k}]", f"closes frame {a!r} on itself: name two frames"
            )
    types_raw = data.get("type")
    if not isinstance(types_raw, list) or not all(isinstance(t, str) for t in types_raw):
        raise DescriptionError(f"{where}: type", f"must be a list of '3d'/'6d', got {types_raw!r}")
    types = [t.lower() for t in types_raw]
    if len(types) != len(loops):
        raise DescriptionError(
            f"{where}: type", f"{len(types)} types for {len(loops)} closed_loop pairs"
        )
    for k, t in enumerate(types):
        if t not in CLOSURE_ROWS:
            raise DescriptionError(
                f"{where}: type[{k}]",
                f"closure type {types_raw[k]!r} not supported (use one of {sorted(CLOSURE_ROWS)})",
            )
    actuated = _string_list(data, "name_mot", where, required=True)
    if len(set(actuated)) != len(actuated):
        raise DescriptionError(f"{where}: name_mot", f"a joint is named twice: {actuated}")
    names = _string_list(data, "joint_name", where, required=False)
    jtypes = _string_list(data, "joint_type", where, required=False)
    if len(names) != len(jtypes):
        raise DescriptionError(
            f"{where}: joint_type", f"{len(jtypes)} types for {len(names)} joint_name entries"
        )
    if len(set(names)) != len(names):
        raise DescriptionError(f"{where}: joint_name", f"a joint is named twice: {names}")
    jtypes = [t.upper() for t in jtypes]
    for k, t in enumerate(jtypes):
        if t not in REPLACEMENTS:
            raise DescriptionError(
                f"{where}: joint_type[{k}]",
                f"replacement {t!r} for joint {names[k]!r} not known: use SPHERICAL, FIXED or "
                "UJOINT_AB (A, B two different axes among X, Y, Z)",
            )
    extras = data.get("pm_pin")
    if extras is None:
        extras = {}
    if not isinstance(extras, dict):
        raise DescriptionError(f"{where}: pm_pin", f"must be a mapping, got {extras!r}")
    extras = dict(extras)
    home_raw = extras.pop("home", None)
    if home_raw is None:
        home_raw = {}
    if not isinstance(home_raw, dict):
        raise DescriptionError(
            f"{where}: pm_pin.home", f"must map joint names to numbers, got {home_raw!r}"
        )
    home: dict[str, float] = {}
    for key, value in home_raw.items():
        home[str(key)] = _number(value, f"{where}: pm_pin.home.{key}", "m] or [rad")
    return ClosureSpec(
        pairs=tuple((p[0], p[1]) for p in loops),
        types=tuple(types),
        actuated=tuple(actuated),
        replace_names=tuple(names),
        replace_types=tuple(jtypes),
        home=home,
        extras=extras,
        source=source,
    )
