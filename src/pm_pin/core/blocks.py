"""Block-triangular plans of the core's square Newton systems, from the chain's structure.

The IK of a parallel machine solves the closures and the tool's task together over every
joint; FK solves the closures over the passive joints. Which entries of those systems can
be nonzero follows from the tree alone: a closure row moves with the joints that carry
either of its two frames (their supports: the joint and its ancestors), a task row with
the joints that carry the task's frame; every other entry is zero in every configuration
(the core writes exact zeros there). Where the task fixes the tool's pose, such a system
often decouples: a hexapod's six legs, given the platform, are independent, and its
21 x 21 IK system is one 6 x 6 block (the task rows on the leg that carries the
platform) followed by five 3 x 3 blocks (each other leg's closure on that leg's joints).

:func:`block_plan` finds that ordering once, in the Dulmage-Mendelsohn way: a perfect
matching of rows to columns (augmenting paths), then the strongly connected components
of the dependency graph it induces (Tarjan), emitted dependencies first, which puts the
permuted system in block lower-triangular form. The core (pmc_blocks.c) then takes the
working-mode sign as the product of the diagonal blocks' determinant signs (times the
permutations' sign) and solves a step block by block. It checks the plan on every
matrix it factors (the dense LU runs where an entry above the blocks is not zero), so a
plan can cost time but never a wrong step or mode.

Indices: rows of a system are its solver rows in order, then its task rows; columns its
free velocities in order (all of them for IK, the passive ones for FK), as pmc_solve.c
orders them.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from pm_pin.core.export import CoreArrays

BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.int32]

#: Rows of a task of each kind (enum pmc_task_kind: 1 position, 2 rotation, 3 pose).
TASK_ROWS = {1: 3, 2: 3, 3: 6}
_NV = {1: 1, 2: 1, 3: 1, 4: 3, 5: 3, 6: 6, 7: 3, 8: 2}  # enum pmc_joint_kind -> nv


@dataclass(frozen=True)
class BlockPlan:
    """A block-triangular ordering of a square system (pmc.h's pmc_blocks).

    Attributes:
        row: (n,) the system's row at each position.
        col: (n,) the system's column at each position.
        start: (nblocks + 1,) block k holds positions start[k] .. start[k + 1] - 1.
        sign: the sign (+1 / -1) of the two permutations together: det A = sign *
            prod det(block).
        task_joint: the IK task's joint it was found for (-1: the FK system).
        task_kind: that task's kind (enum pmc_task_kind; 0: FK).
    """

    row: IntArray
    col: IntArray
    start: IntArray
    sign: int
    task_joint: int
    task_kind: int

    @property
    def sizes(self) -> list[int]:
        """The diagonal blocks' sizes, in order."""
        return [int(x) for x in np.diff(self.start)]


def supports(a: CoreArrays) -> list[frozenset[int]]:
    """Per joint, the velocity indices that move its frame: the joint's and its ancestors'."""
    nj = len(a.parent)
    out: list[frozenset[int]] = [frozenset()]
    for j in range(1, nj):
        c0 = int(a.idx_v[j])
        own = frozenset(range(c0, c0 + _NV[int(a.kind[j])]))
        out.append(out[int(a.parent[j])] | own)
    return out


def pattern(a: CoreArrays, task: tuple[int, int] | None = None) -> BoolArray:
    """The structural pattern of a solver's square-or-not system: rows the solver rows then
    the task's rows, columns every velocity (IK, ``task`` = (joint, kind)) or the passive
    ones (FK, ``task`` None). True: the entry may be nonzero; False: zero everywhere."""
    sup = supports(a)
    closure_cols: list[frozenset[int]] = []
    for k, rows in enumerate(a.closure_kind):
        ja, jb = (int(x) for x in np.asarray(a.closure_joint).reshape(-1, 2)[k])
        closure_cols += [sup[ja] | sup[jb]] * int(rows)
    row_cols = [closure_cols[int(r)] for r in a.solver_rows]
    if task is not None:
        row_cols += [sup[task[0]]] * TASK_ROWS[task[1]]
    cols = list(range(a.nv)) if task is not None else [int(v) for v in a.passive_v]
    P = np.zeros((len(row_cols), len(cols)), dtype=bool)
    for i, rc in enumerate(row_cols):
        for j, c in enumerate(cols):
            P[i, j] = c in rc
    return P


def _perfect_matching(P: BoolArray) -> list[int] | None:
    """match[i] = the column of row i in a perfect matching of a square pattern (augmenting
    paths), or None where none exists (structurally singular)."""
    n = P.shape[0]
    adj = [list(np.flatnonzero(P[i])) for i in range(n)]
    row_of = [-1] * n

    def augment(i: int, seen: list[bool]) -> bool:
        for j in adj[i]:
            if not seen[j]:
                seen[j] = True
                if row_of[j] < 0 or augment(row_of[j], seen):
                    row_of[j] = i
                    return True
        return False

    for i in range(n):
        if not augment(i, [False] * n):
            return None
    match = [0] * n
    for j, i in enumerate(row_of):
        match[i] = j
    return match


def _components(P: BoolArray, match: Sequence[int]) -> list[list[int]]:
    """Strongly connected components (Tarjan) of the graph row i -> row matched to column j
    for P[i, j], in emission order: every component after those it depends on."""
    n = P.shape[0]
    row_of = [0] * n
    for i, j in enumerate(match):
        row_of[j] = i
    succ = [[row_of[j] for j in np.flatnonzero(P[i])] for i in range(n)]
    index = [-1] * n
    low = [0] * n
    on_stack = [False] * n
    stack: list[int] = []
    out: list[list[int]] = []
    counter = [0]

    def visit(v: int) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack[v] = True
        for w in succ[v]:
            if index[w] < 0:
                visit(w)
                low[v] = min(low[v], low[w])
            elif on_stack[w]:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack[w] = False
                comp.append(w)
                if w == v:
                    break
            out.append(sorted(comp))

    limit = sys.getrecursionlimit()
    sys.setrecursionlimit(max(limit, 4 * n + 100))
    try:
        for v in range(n):
            if index[v] < 0:
                visit(v)
    finally:
        sys.setrecursionlimit(limit)
    return out


def _parity(p: Sequence[int]) -> int:
    """The sign of a permutation (+1 even, -1 odd), by its cycles."""
    seen = [False] * len(p)
    sign = 1
    for i in range(len(p)):
        if not seen[i]:
            j, length = i, 0
            while not seen[j]:
                seen[j] = True
                j = p[j]
                length += 1
            if length % 2 == 0:
                sign = -sign
    return sign


def plan_of_pattern(P: BoolArray, task_joint: int = -1, task_kind: int = 0) -> BlockPlan | None:
    """The block lower-triangular ordering of a square pattern, or None where it has no
    use: not square, structurally singular (no perfect matching) or one block only."""
    P = np.asarray(P, dtype=bool)
    if P.ndim != 2 or P.shape[0] != P.shape[1] or P.shape[0] == 0:
        return None
    match = _perfect_matching(P)
    if match is None:
        return None
    comps = _components(P, match)
    if len(comps) < 2:
        return None
    row = [i for comp in comps for i in comp]
    col = [match[i] for i in row]
    start = np.cumsum([0] + [len(c) for c in comps])
    return BlockPlan(
        np.array(row, dtype=np.int32),
        np.array(col, dtype=np.int32),
        start.astype(np.int32),
        _parity(row) * _parity(col),
        task_joint,
        task_kind,
    )


def block_plan(a: CoreArrays, task: tuple[int, int] | None = None) -> BlockPlan | None:
    """The plan of a chain's IK system for ``task`` = (joint, kind), or of its FK system
    (``task`` None); None where the system does not split (or is not square)."""
    P = pattern(a, task)
    if task is None:
        return plan_of_pattern(P)
    return plan_of_pattern(P, int(task[0]), int(task[1]))
