"""The ``toppra`` adapter: given rows on a grid, the largest feasible s'^2 at every point.

Every planner of this package (:func:`pm_pin.planning.topp.time_optimal` for the
paper's mechanism, :func:`pm_pin.planning.machine_topp.plan_machine` for any
machine) builds its limits as rows a u + b x + c <= 0 per grid point
(:class:`~pm_pin.planning.constraints.Rows`) and solves them here:

- :func:`solver_rows`: the active rows only, padded to one width, each segment
  also given the rows of its end point (x_k+1 = x_k + 2 ds u_k: toppra's
  interpolation scheme, so the timing meets every limit at every grid point from
  either side);
- :class:`GridRows`: a ``toppra`` ``LinearConstraint`` that hands those rows back
  as built (toppra's order: a, b, c, F, g, ubound, xbound, with F = I and g = 0),
  defined once at module level;
- :func:`solve_grid`: TOPP-RA's reachability analysis with its seidel LP solver,
  each row scaled to max(|a|, |b|) = 1 first.
"""

from __future__ import annotations

import contextlib
import logging
from collections.abc import Iterator
from typing import Any

import numpy as np
from toppra.constraint import DiscretizationType, LinearConstraint

from pm_pin.planning.constraints import Rows
from pm_pin.planning.limits.base import FloatArray


@contextlib.contextmanager
def quiet_toppra() -> Iterator[None]:
    """Silence toppra's logger below ERROR for the duration (it warns on every infeasible LP)."""
    log = logging.getLogger("toppra")
    level = log.level
    log.setLevel(logging.ERROR)
    try:
        yield
    finally:
        log.setLevel(level)


def solver_rows(rows: Rows, s: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Active rows only, padded to one width; then each segment also gets its end's rows.

    Returns:
        a, b, c, each (N, 2 M) for N grid points s [-] and at most M active rows per point.
    """
    act = rows.active
    order = np.argsort(~act, axis=1, kind="stable")
    count = act.sum(axis=1)
    m = int(count.max())
    idx = order[:, :m]
    idx = np.where(np.arange(m)[None, :] < count[:, None], idx, idx[:, :1])
    a = np.take_along_axis(rows.a, idx, axis=1)
    b = np.take_along_axis(rows.b, idx, axis=1)
    c = np.take_along_axis(rows.c, idx, axis=1)
    # a row with no u and no x (a slider at rest with no force) is a constant: the seidel
    # solver cannot take it; it holds (c <= 0 was checked), so replace it by -x - 1 <= 0
    flat = (np.abs(a) + np.abs(b)) < 1e-14
    a = np.where(flat, 0.0, a)
    b = np.where(flat, -1.0, b)
    c = np.where(flat, -1.0, c)
    ds = np.diff(s)[:, None]
    a2 = np.concatenate([a, np.concatenate([a[1:] + 2.0 * ds * b[1:], a[-1:]])], axis=1)
    b2 = np.concatenate([b, np.concatenate([b[1:], b[-1:]])], axis=1)
    c2 = np.concatenate([c, np.concatenate([c[1:], c[-1:]])], axis=1)
    return a2, b2, c2


class GridPath:
    """What toppra needs of a path when the grid and the rows are given: its interval."""

    def __init__(self, s: FloatArray) -> None:
        self.path_interval = np.array([s[0], s[-1]], dtype=float)
        self.dof = 1

    def __call__(self, *args: Any, **kwargs: Any) -> Any:  # pragma: no cover
        raise NotImplementedError("the planner's grid path is not evaluated by toppra")


class GridRows(LinearConstraint):  # type: ignore[misc]  # toppra ships no type hints
    """Rows a u + b x + c <= 0 (N, M) and x bounds (N, 2), returned as given."""

    def __init__(self, a: FloatArray, b: FloatArray, c: FloatArray, xbound: FloatArray) -> None:
        super().__init__()
        self.identical = True
        self.set_discretization_type(DiscretizationType.Collocation)
        self._params = (a, b, c, np.eye(a.shape[1]), np.zeros(a.shape[1]), None, xbound)

    def compute_constraint_params(self, path: Any, gridpoints: Any, *args: Any, **kw: Any) -> Any:
        """The rows as built (toppra's order)."""
        return self._params


def solve_grid(rows: Rows, s: FloatArray) -> tuple[FloatArray | None, FloatArray]:
    """x = s'^2 [1/s^2] at the grid points (None if infeasible), and the controllable x bounds."""
    import toppra.algorithm as algo

    a, b, c = solver_rows(rows, s)
    # each row scaled to max(|a|, |b|) = 1 (the same inequality): the seidel solver's
    # tolerances are absolute, and rows of an axis that hardly moves are tiny otherwise
    size = np.maximum(np.abs(a), np.abs(b))
    norm = np.where(size > 1e-300, size, 1.0)
    a, b, c = a / norm, b / norm, c / norm
    xbound = np.column_stack([np.zeros(len(s)), rows.x_cap])
    with quiet_toppra():
        inst = algo.TOPPRA(
            [GridRows(a, b, c, xbound)], GridPath(s), gridpoints=s, solver_wrapper="seidel"
        )
        _, sd, _, K = inst.compute_parameterization(0.0, 0.0, return_data=True)
    upper = np.asarray(K, dtype=float)[:, 1] if K is not None else np.full(len(s), np.nan)
    if sd is None or inst.problem_data.return_code.name != "Ok":
        return None, upper
    return np.maximum(np.asarray(sd, dtype=float), 0.0) ** 2, upper
