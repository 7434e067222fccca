"""What the closed-form kinematics returns and takes: results, settings, input checks.

Every module of :mod:`pm_pin.psus.kinematics` shares these; the public names are
re-exported by :mod:`pm_pin.psus.closed_form`.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pm_pin import validate

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

#: Default threshold on the type I and type II condition numbers.
DEFAULT_MAX_CONDITION = 1e6
#: Forward kinematics: rod-length residual tolerance [m]. Near-singular poses turn a
#: residual into a larger angle error (1e-13 m left up to 2e-11 rad); 1e-15 m keeps
#: the pose within about 1e-13 rad and costs at most one more Newton step.
FK_TOL = 1e-15
#: Largest kappa_II the forward kinematics accepts by default: nearer a type II
#: singularity the slider travels cannot tell the two nearby modes apart.
DEFAULT_FK_MAX_CONDITION = 100.0


class LegStatus(IntEnum):
    """Why a leg can or cannot reach a pose (codes used in batch status arrays)."""

    OK = 0
    ROD_TOO_SHORT = 1  #: the rod cannot meet its rail: distance from A_i to the rail > L
    BEFORE_RAIL_START = 2  #: the slider would sit below B_i (s_i < 0)
    BEYOND_RAIL_END = 3  #: the slider would sit past D_i (s_i > |B_iD_i|)


_REASON = {
    LegStatus.ROD_TOO_SHORT: "rod_too_short",
    LegStatus.BEFORE_RAIL_START: "before_rail_start",
    LegStatus.BEYOND_RAIL_END: "beyond_rail_end",
}


@dataclass(frozen=True)
class IKResult:
    """Everything the closed-form IK knows about a batch of poses.

    Attributes:
        s: Slider travels [m], ``(..., 3)``; NaN where the rod cannot meet its rail.
        status: :class:`LegStatus` codes per leg, ``(..., 3)``.
        distance: Distance from A_i to rail i [m], ``(..., 3)``.
    """

    s: FloatArray
    status: NDArray[np.int8]
    distance: FloatArray

    @property
    def valid(self) -> BoolArray:
        """True where every leg reaches, ``(...)``."""
        return np.all(self.status == LegStatus.OK, axis=-1)


@dataclass(frozen=True)
class SingularityReport:
    """Conditioning of a batch of poses (see the module docstring).

    Attributes:
        type1_condition: kappa_I per leg, L / |l_i . u_i| (1 at best, inf at a
            type I singularity), ``(..., 3)``.
        type2_condition: kappa_II = cond(K / (R L)) (inf at a type II
            singularity), ``(...)``.
        det_sign: Sign of det K: which side of the type II singularity, ``(...)``.
        branch: Per leg, the IK branch the pose lies on: -1 where l_i . u_i > 0
            (the paper's), +1 otherwise, ``(..., 3)``.
    """

    type1_condition: FloatArray
    type2_condition: FloatArray
    det_sign: NDArray[np.int8]
    branch: NDArray[np.int8]

    def singular(self, max_condition: float = DEFAULT_MAX_CONDITION) -> BoolArray:
        """True where either condition number exceeds ``max_condition``, ``(...)``."""
        return (np.max(self.type1_condition, axis=-1) > max_condition) | (
            self.type2_condition > max_condition
        )


@dataclass(frozen=True)
class AssemblyMode:
    """One real assembly mode of the mechanism for given slider travels.

    Attributes:
        R: Platform orientation, (3, 3).
        jacobian_det_sign: Sign of det K (+1 or -1): the side of the type II
            singularity this mode lies on.
        branch: Per leg, the IK branch (-1 the paper's, +1 the other) that
            gives back these slider travels from ``R``.
        type2_condition: kappa_II at this mode (large near a type II singularity).
        residual_m: Largest rod-length error |A_i C_i| - L of the polished pose [m].
        home_mode: True when this is the mechanism's own assembly mode: the IK
            branches of its working mode and the sign of det K it has at home
            (so a trajectory from home that crosses no singularity stays here).
    """

    R: FloatArray
    jacobian_det_sign: int
    branch: tuple[int, int, int]
    type2_condition: float
    residual_m: float
    home_mode: bool


def _as_rotations(R: ArrayLike, check: bool = True, name: str = "R") -> FloatArray:
    """Rotation matrices (..., 3, 3), checked by :func:`pm_pin.validate.rotations`.

    ``check=False`` (for hot loops whose input is known to be clean) keeps only
    the shape check.
    """
    if check:
        return validate.rotations(R, name)
    return validate.real_array(R, name, (3, 3))


def _as_travels(s: ArrayLike, name: str = "s") -> FloatArray:
    return validate.finite_array(s, name, (3,), "m")


def _max_condition(x: float) -> float:
    return validate.number(x, "max_condition", lo=1.0)


def _first_index(mask: BoolArray) -> tuple[int, ...]:
    idx = np.argwhere(mask)[0]
    return tuple(int(i) for i in idx)


def _cross_rows(a: FloatArray, b: FloatArray) -> FloatArray:
    """Cross product along axis 0 of component-major arrays, (3, ...) x (3, ...)."""
    return np.stack(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )
