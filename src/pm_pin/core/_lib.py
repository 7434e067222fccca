"""Loading the compiled core: the shared library of ``pm_pin.core._kinematics``, via ctypes.

The extension is built at install time (setup.py, optional). Where it is missing (no C
compiler at install) :func:`library` returns None and :func:`warn_unavailable` says so,
once per process, in one line.
"""

from __future__ import annotations

import ctypes
import importlib
import warnings

#: The ABI version of the C sources these bindings were written for (pmc_abi_version()).
ABI_VERSION = 1

_state: dict[str, object] = {}


class CoreUnavailableWarning(RuntimeWarning):
    """The compiled core is not built: the numpy/Pinocchio path runs instead (slower)."""


def _load() -> tuple[ctypes.CDLL | None, str]:
    try:
        mod = importlib.import_module("pm_pin.core._kinematics")
    except ImportError as exc:
        return None, f"pm_pin.core._kinematics is not built ({exc})"
    try:
        lib = ctypes.CDLL(mod.__file__)
        version = lib.pmc_abi_version()
    except (OSError, AttributeError, TypeError) as exc:
        return None, f"{mod.__file__} cannot be loaded ({exc})"
    if version != ABI_VERSION:
        return None, f"{mod.__file__} has ABI {version}, these bindings need {ABI_VERSION}"
    return lib, ""


def library() -> ctypes.CDLL | None:
    """The loaded core library, or None where it is not built (see :func:`reason`)."""
    if "lib" not in _state:
        _state["lib"], _state["reason"] = _load()
    lib = _state["lib"]
    return lib if isinstance(lib, ctypes.CDLL) else None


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
        f"pm_pin: compiled kinematics unavailable ({reason()}; reinstall with a C compiler "
        "to build it): chain FK/IK run on the slower numpy/Pinocchio path",
        CoreUnavailableWarning,
        stacklevel=3,
    )
