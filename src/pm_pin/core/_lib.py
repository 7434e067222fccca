"""Loading the compiled core: the shared library of ``pm_pin.core._kinematics``, via ctypes.

The extension is built at install time (setup.py, optional). Where it is missing (no C
compiler at install) :func:`library` returns None and :func:`warn_unavailable` says so,
once per process, in one line.
"""

from __future__ import annotations

import ctypes
import importlib
import warnings
from typing import Any

#: The ABI version of the C sources these bindings were written for (pmc_abi_version()).
ABI_VERSION = 4

_state: dict[str, object] = {}


class CoreUnavailableWarning(RuntimeWarning):
    """The compiled core is not built: chain FK/IK run in Python instead (about 10x slower)."""


def _open(path: str) -> tuple[ctypes.CDLL | None, str]:
    """The shared library at ``path`` if it loads and has the ABI these bindings need
    (:data:`ABI_VERSION`), else None and why, in one line."""
    try:
        lib = ctypes.CDLL(path)
        version = lib.pmc_abi_version()
    except (OSError, AttributeError, TypeError) as exc:
        return None, f"{path} cannot be loaded ({exc})"
    if version != ABI_VERSION:
        return None, f"{path} has ABI {version}, these bindings need {ABI_VERSION}"
    return lib, ""


def _load() -> tuple[ctypes.CDLL | None, str]:
    try:
        mod = importlib.import_module("pm_pin.core._kinematics")
    except ImportError as exc:
        return None, f"pm_pin.core._kinematics is not built ({exc})"
    lib, why = _open(mod.__file__)
    if lib is None:
        return None, why
    if not all(hasattr(mod, f) for f in ("context", "fk", "ik")):
        return None, f"{mod.__file__} has no fast entry points (rebuild pm_pin)"
    _state["module"] = mod
    return lib, ""


def library() -> ctypes.CDLL | None:
    """The loaded core library, or None where it is not built (see :func:`reason`)."""
    if "lib" not in _state:
        _state["lib"], _state["reason"] = _load()
    lib = _state["lib"]
    return lib if isinstance(lib, ctypes.CDLL) else None


def module() -> Any:
    """The extension module ``pm_pin.core._kinematics`` (its METH_FASTCALL solvers ``fk`` /
    ``ik``), or None where the core is not loaded."""
    return _state["module"] if library() is not None else None


def reason() -> str:
    """Why the core is unavailable ("" when it is loaded)."""
    library()
    return str(_state["reason"])


def warn_unavailable() -> None:
    """Warn once per process, in one line, that the compiled core is missing and what follows."""
    if library() is not None or _state.get("warned"):
        return
    _state["warned"] = True
    warnings.warn(
        f"pm_pin: the compiled kinematics core is not built ({reason()}); chain FK/IK run "
        "in Python, about 10x slower (reinstall pm_pin with a C compiler to build it)",
        CoreUnavailableWarning,
        stacklevel=3,
    )
