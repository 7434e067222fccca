"""The input checks of :mod:`pm_pin.validate`, at their exact boundaries.

Each check is tried just inside and just outside its limit (a tolerance, an open or a
closed end, a shape), in both of the rotation check's paths (plain floats for one
(3, 3) float array, numpy for the rest), and the messages are read for the field and the
index they name.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from pm_pin import validate
from pm_pin.errors import InvalidArgument
from pm_pin.rotations import rotation_xyz


def _near_rotation(err: float) -> np.ndarray:
    """A matrix whose max |R^T R - I| entry is ``err`` (the first column scaled)."""
    R = rotation_xyz(0.3, -0.2, 0.5)
    scale = math.sqrt(1.0 + err)  # |a|^2 - 1 = err
    return R @ np.diag([scale, 1.0, 1.0])


@pytest.mark.parametrize("err", [1e-8, 1e-7, 1e-6])
def test_a_near_rotation_past_the_tolerance_is_refused_on_both_paths(err: float) -> None:
    M = _near_rotation(err)
    assert np.abs(M.T @ M - np.eye(3)).max() == pytest.approx(err, rel=1e-6)
    with pytest.raises(InvalidArgument, match=r"not a rotation matrix"):
        validate.rotation(M)  # the plain-float path, then the worded general check
    with pytest.raises(InvalidArgument, match=r"not a rotation matrix \(pose \(1,\)\)"):
        validate.rotations(np.stack([np.eye(3), M]))  # the numpy path, naming the pose


def test_a_rotation_inside_the_tolerance_is_accepted() -> None:
    M = _near_rotation(0.5 * validate.ROTATION_TOL)
    assert validate.rotation(M) is M
    assert validate.rotations(M[None]).shape == (1, 3, 3)


def test_unit_columns_that_are_not_orthogonal_are_refused() -> None:
    t = 0.1  # columns a = x, b = y, c = (sin t, 0, cos t): unit, b orthogonal, det > 0
    M = np.array([[1.0, 0.0, math.sin(t)], [0.0, 1.0, 0.0], [0.0, 0.0, math.cos(t)]])
    assert np.linalg.det(M) > 0
    assert not validate.rows_are_rotation(M.tolist())
    with pytest.raises(InvalidArgument, match="not a rotation matrix"):
        validate.rotation(M)


def test_a_reflection_is_refused_on_both_paths() -> None:
    F = np.diag([1.0, 1.0, -1.0])
    assert not validate.rows_are_rotation(F.tolist())
    with pytest.raises(InvalidArgument, match=r"reflection.*det = -1"):
        validate.rotation(F)
    with pytest.raises(InvalidArgument, match=r"reflection, not a rotation \(pose \(2,\)\)"):
        validate.rotations(np.stack([np.eye(3), np.eye(3), F]))


def test_infinity_in_a_short_vector_is_refused_and_its_index_named() -> None:
    assert validate.all_finite(np.array([1.0, 2.0]))
    assert not validate.all_finite(np.array([1.0, math.inf]))
    assert not validate.all_finite(np.array([-math.inf, 1.0]))
    with pytest.raises(InvalidArgument, match=r"NaN or infinity at index \(1,\) \(in m\)"):
        validate.finite_array([0.0, math.inf, math.nan], "s", unit="m")


def test_complex_and_boolean_arrays_are_refused_by_name() -> None:
    with pytest.raises(InvalidArgument, match=r"^s is complex"):
        validate.finite_array(np.array([1.0 + 0j, 2.0]), "s")
    with pytest.raises(InvalidArgument, match=r"^s must hold numbers, got an array of bool"):
        validate.finite_array(np.array([True, False]), "s")


def test_every_trailing_dimension_is_checked() -> None:
    assert validate.real_array(np.zeros((2, 3, 3)), "R", (3, 3)).shape == (2, 3, 3)
    with pytest.raises(InvalidArgument, match=r"must have shape \(\.\.\., 3, 3\), got \(4, 3\)"):
        validate.real_array(np.zeros((4, 3)), "R", (3, 3))
    with pytest.raises(InvalidArgument, match=r"got \(3,\)"):
        validate.real_array(np.zeros(3), "R", (3, 3))


def test_open_and_closed_ends_of_a_number() -> None:
    assert validate.number(0.0, "x", lo=0.0) == 0.0  # closed: the end itself is in
    assert validate.number(5.0, "x", hi=5.0) == 5.0
    with pytest.raises(InvalidArgument, match=r"^x must be > 0"):
        validate.positive(0.0, "x")
    with pytest.raises(InvalidArgument, match=r"^x must be < 5, got 5"):
        validate.number(5.0, "x", hi=5.0, hi_open=True)
    with pytest.raises(InvalidArgument, match=r"^x must be >= 1 \(in mm\), got 0\.5"):
        validate.number(0.5, "x", "mm", lo=1.0)
    with pytest.raises(InvalidArgument, match=r"^x must be finite"):
        validate.number(math.nan, "x", lo=0.0, hi=1.0)  # NaN fails no comparison: caught first


def test_integers_refuse_booleans_and_floats_and_keep_both_ends() -> None:
    assert validate.integer(np.int64(3), "n", lo=3, hi=3) == 3
    with pytest.raises(InvalidArgument, match=r"^n must be an integer, got True"):
        validate.integer(True, "n")
    with pytest.raises(InvalidArgument, match=r"^n must be an integer, got 2\.0"):
        validate.integer(2.0, "n")
    with pytest.raises(InvalidArgument, match=r"^n must be <= 3, got 4"):
        validate.integer(4, "n", hi=3)
    with pytest.raises(InvalidArgument, match=r"^n must be >= 3, got 2"):
        validate.integer(2, "n", lo=3)


def test_broadcast_drops_exactly_the_trailing_dimensions() -> None:
    a, b = np.zeros((4, 3)), np.zeros((1, 3))
    assert validate.broadcast("a", a, "b", b, tail=1) == (4,)
    assert validate.broadcast("a", np.zeros((2, 3, 3)), "b", np.zeros(3), tail=1) == (2, 3)
    with pytest.raises(InvalidArgument, match=r"^a, b batch shapes \(4,\) and \(2,\)"):
        validate.broadcast("a", a, "b", np.zeros((2, 3)), tail=1)
