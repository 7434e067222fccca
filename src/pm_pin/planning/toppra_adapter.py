"""The ``toppra`` adapter: given rows on a grid, the largest feasible s'^2 at every point.

:class:`GridRows` is a ``toppra`` ``LinearConstraint`` that hands back rows
already built (toppra's order: a, b, c, F, g, ubound, xbound, with F = I and
g = 0 so each row reads a u + b x + c <= 0), defined once at module level;
:func:`solve_grid` runs TOPP-RA's reachability analysis with its seidel LP
solver on them, each segment with the rows of both its end points
(:func:`pm_pin.planning.topp._solver_rows`).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from toppra.constraint import DiscretizationType, LinearConstraint

from pm_pin.planning.constraints import Rows
from pm_pin.planning.limits.base import FloatArray
from pm_pin.planning.topp import _GridPath, _quiet_toppra, _solver_rows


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
    """x = s'^2 at the grid points (None if infeasible), and the controllable x upper bounds."""
    import toppra.algorithm as algo

    a, b, c = _solver_rows(rows, s)
    # each row scaled to max(|a|, |b|) = 1 (the same inequality): the seidel solver's
    # tolerances are absolute, and rows of an axis that hardly moves are tiny otherwise
    size = np.maximum(np.abs(a), np.abs(b))
    norm = np.where(size > 1e-300, size, 1.0)
    a, b, c = a / norm, b / norm, c / norm
    xbound = np.column_stack([np.zeros(len(s)), rows.x_cap])
    with _quiet_toppra():
        inst = algo.TOPPRA(
            [GridRows(a, b, c, xbound)], _GridPath(s), gridpoints=s, solver_wrapper="seidel"
        )
        _, sd, _, K = inst.compute_parameterization(0.0, 0.0, return_data=True)
    upper = np.asarray(K, dtype=float)[:, 1] if K is not None else np.full(len(s), np.nan)
    if sd is None or inst.problem_data.return_code.name != "Ok":
        return None, upper
    return np.maximum(np.asarray(sd, dtype=float), 0.0) ** 2, upper
