"""The compiled core: closed-chain kinematics in plain C, for any chain.

The C sources (``pmc_*.c``, ``pmc.h``: C99, no allocation, no Python headers) take the
chain as data (:mod:`pm_pin.core.export`): one build serves every URDF + closure YAML.
They compute the tree's forward kinematics, joint and frame Jacobians, the closure
residuals and Jacobians, and Newton FK and IK with the guess as an argument (no state
kept between calls). :class:`CoreChain` is the Python face (ctypes, numpy buffers).

Built at install time as ``pm_pin.core._kinematics`` (setup.py); where no C compiler
was found :func:`available` is False and pm_pin warns once that the numpy/Pinocchio path
runs instead. docs/core.md says why it is built this way.
"""

from __future__ import annotations

from pm_pin.core._lib import CoreUnavailableWarning, library, reason, warn_unavailable
from pm_pin.core.export import CoreArrays, UnsupportedModel

__all__ = [
    "CoreArrays",
    "CoreChain",
    "CoreUnavailableWarning",
    "UnsupportedModel",
    "available",
    "reason",
]


warn_unavailable()  # once per process, where the build is missing


def available() -> bool:
    """True where the compiled core is built and loads."""
    return library() is not None


def __getattr__(name: str) -> object:
    if name == "CoreChain":
        from pm_pin.core.chain import CoreChain

        return CoreChain
    raise AttributeError(f"module 'pm_pin.core' has no attribute {name!r}")
