"""Checks of what users pass in: one helper per kind of input, used at every boundary.

Each helper returns the input as the array or number the library works with,
or raises :class:`~pm_pin.errors.InvalidArgument` naming the argument and the
reason. The library calls them where a public function takes its input, never
deep inside a computation, so a hot loop that already knows its input is clean
can skip them (``check=False`` where a function offers it).

Rotations: a matrix R is accepted when it is real, finite, orthonormal to
:data:`ROTATION_TOL` (max |R^T R - I| over the entries) and has det R > 0
(det = +1 then follows). A reflection (det = -1), a scaled rotation or a
complex matrix is refused.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pm_pin.errors import InvalidArgument

FloatArray = NDArray[np.float64]

#: Largest |R^T R - I| entry accepted for a rotation matrix [-].
ROTATION_TOL = 1e-9

_FLOAT64 = np.dtype(np.float64)


def all_finite(arr: FloatArray) -> bool:
    """True if every entry of the float array ``arr`` is finite (no NaN, no infinity).

    A short vector is summed in plain floats (a few times faster than numpy's
    test): a NaN or an infinity makes the sum non-finite, and a sum that
    overflows from finite entries is decided by numpy's test.
    """
    if arr.ndim == 1 and arr.shape[0] <= 64 and math.isfinite(sum(arr.tolist())):
        return True
    return bool(np.isfinite(arr).all())


def _real_array(x: ArrayLike, name: str) -> FloatArray:
    """x as a float64 array; refuses complex, boolean, object and string input."""
    if type(x) is np.ndarray and (x.dtype is _FLOAT64 or x.dtype == np.float64):  # the common case
        return x
    try:
        arr = np.asarray(x)
    except (ValueError, TypeError) as exc:  # ragged sequences
        raise InvalidArgument(name, f"is not an array of numbers ({exc})") from None
    if arr.dtype.kind == "c":
        raise InvalidArgument(name, "is complex; pm_pin takes real numbers only")
    if arr.dtype.kind not in "iuf":
        raise InvalidArgument(name, f"must hold numbers, got an array of {arr.dtype}")
    return np.asarray(arr, dtype=np.float64)


def real_array(x: ArrayLike, name: str, tail: Sequence[int] = ()) -> FloatArray:
    """A real array whose last dimensions are ``tail``, not checked for NaN (a cheap check)."""
    arr = _real_array(x, name)
    tail = tuple(tail)
    if tail and (arr.ndim < len(tail) or arr.shape[arr.ndim - len(tail) :] != tail):
        want = "(..., " + ", ".join(map(str, tail)) + ")"
        raise InvalidArgument(name, f"must have shape {want}, got {arr.shape}")
    return arr


def finite_array(x: ArrayLike, name: str, tail: Sequence[int] = (), unit: str = "") -> FloatArray:
    """A real, finite array whose last dimensions are ``tail`` (e.g. (3,) or (3, 3))."""
    arr = real_array(x, name, tail)
    if not all_finite(arr):
        bad = np.argwhere(~np.isfinite(arr))[0]
        where = f" at index {tuple(int(i) for i in bad)}" if arr.ndim else ""
        raise InvalidArgument(name, f"contains NaN or infinity{where}{_u(unit)}")
    return arr


def _index(flat: int, shape: tuple[int, ...]) -> tuple[int, ...]:
    return tuple(int(i) for i in np.unravel_index(flat, shape))


def _u(unit: str) -> str:
    return f" (in {unit})" if unit else ""


def rotations(x: ArrayLike, name: str = "R", tol: float = ROTATION_TOL) -> FloatArray:
    """Rotation matrices (..., 3, 3): real, finite, orthonormal to ``tol``, det > 0."""
    R = finite_array(x, name, (3, 3))
    if R.size == 0:
        return R
    flat = R.reshape(-1, 3, 3)
    err = np.abs(np.einsum("nji,njk->nik", flat, flat) - np.eye(3)).max(axis=(1, 2))
    worst = int(np.argmax(err))
    if err[worst] > tol:
        where = f" (pose {_index(worst, R.shape[:-2])})" if R.ndim > 2 else ""
        raise InvalidArgument(
            name,
            f"is not a rotation matrix{where}: max |R^T R - I| = {err[worst]:.3g} > {tol:g}",
        )
    det = np.linalg.det(flat)
    if np.any(det <= 0.0):
        k = int(np.argmax(det <= 0.0))
        where = f" (pose {_index(k, R.shape[:-2])})" if R.ndim > 2 else ""
        raise InvalidArgument(
            name, f"is a reflection, not a rotation{where}: det = {det[k]:.6g} (must be +1)"
        )
    return R


def rows_are_rotation(rows: list[list[float]], tol: float = ROTATION_TOL) -> bool:
    """True if the 3x3 matrix of plain-float ``rows`` passes :func:`rotations`' check
    (max |R^T R - I| <= ``tol``, det R > 0); False also for NaN."""
    (a0, b0, c0), (a1, b1, c1), (a2, b2, c2) = rows  # columns a, b, c of R
    lo = -tol  # each entry of R^T R - I within [-tol, tol] (False for NaN), no abs or max
    return (
        lo <= a0 * a0 + a1 * a1 + a2 * a2 - 1.0 <= tol
        and lo <= b0 * b0 + b1 * b1 + b2 * b2 - 1.0 <= tol
        and lo <= c0 * c0 + c1 * c1 + c2 * c2 - 1.0 <= tol
        and lo <= a0 * b0 + a1 * b1 + a2 * b2 <= tol
        and lo <= a0 * c0 + a1 * c1 + a2 * c2 <= tol
        and lo <= b0 * c0 + b1 * c1 + b2 * c2 <= tol
        and a0 * (b1 * c2 - b2 * c1) - b0 * (a1 * c2 - a2 * c1) + c0 * (a1 * b2 - a2 * b1) > 0.0
    )


def rotation(x: ArrayLike, name: str = "R", tol: float = ROTATION_TOL) -> FloatArray:
    """One rotation matrix (3, 3), checked as :func:`rotations` does; a (3, 3) float array
    is checked in plain floats, faster than numpy for one matrix."""
    if type(x) is np.ndarray and x.shape == (3, 3) and x.dtype == np.float64:
        if rows_are_rotation(x.tolist(), tol):  # else the general check words it
            return x
    R = rotations(x, name, tol)
    if R.shape != (3, 3):
        raise InvalidArgument(name, f"must be one rotation matrix (3, 3), got shape {R.shape}")
    return R


def number(
    x: Any,
    name: str,
    unit: str = "",
    lo: float | None = None,
    hi: float | None = None,
    lo_open: bool = False,
    hi_open: bool = False,
) -> float:
    """A finite real number within [lo, hi] (open ends with ``lo_open``/``hi_open``)."""
    if isinstance(x, bool) or not isinstance(x, int | float | np.integer | np.floating):
        if isinstance(x, np.ndarray) and x.ndim == 0 and x.dtype.kind in "iuf":
            x = x.item()
        else:
            raise InvalidArgument(name, f"must be a number{_u(unit)}, got {x!r}")
    v = float(x)
    if not math.isfinite(v):
        raise InvalidArgument(name, f"must be finite{_u(unit)}, got {v!r}")
    if lo is not None and (v < lo or (lo_open and v == lo)):
        op = ">" if lo_open else ">="
        raise InvalidArgument(name, f"must be {op} {lo:g}{_u(unit)}, got {v:g}")
    if hi is not None and (v > hi or (hi_open and v == hi)):
        op = "<" if hi_open else "<="
        raise InvalidArgument(name, f"must be {op} {hi:g}{_u(unit)}, got {v:g}")
    return v


def positive(x: Any, name: str, unit: str = "") -> float:
    """A finite number > 0."""
    return number(x, name, unit, lo=0.0, lo_open=True)


def integer(x: Any, name: str, lo: int | None = None, hi: int | None = None) -> int:
    """An int within [lo, hi] (numpy integers accepted; bools and floats refused)."""
    if isinstance(x, bool) or not isinstance(x, int | np.integer):
        raise InvalidArgument(name, f"must be an integer, got {x!r}")
    v = int(x)
    if lo is not None and v < lo:
        raise InvalidArgument(name, f"must be >= {lo}, got {v}")
    if hi is not None and v > hi:
        raise InvalidArgument(name, f"must be <= {hi}, got {v}")
    return v


def choice(x: Any, name: str, choices: Sequence[Any]) -> Any:
    """One of ``choices``."""
    if x not in choices:
        raise InvalidArgument(name, f"must be one of {list(choices)}, got {x!r}")
    return x


def broadcast(
    name_a: str, a: FloatArray, name_b: str, b: FloatArray, tail: int = 0
) -> tuple[int, ...]:
    """The common batch shape of two arrays (their shapes minus ``tail`` trailing dimensions)."""
    sa = a.shape[: a.ndim - tail] if tail else a.shape
    sb = b.shape[: b.ndim - tail] if tail else b.shape
    try:
        return tuple(np.broadcast_shapes(sa, sb))
    except ValueError:
        raise InvalidArgument(
            f"{name_a}, {name_b}",
            f"batch shapes {sa} and {sb} do not broadcast (use equal shapes, or 1 where one "
            "value serves every pose)",
        ) from None
