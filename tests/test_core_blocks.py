"""Block-triangular Newton systems of the compiled core (pm_pin.core.blocks, pmc_blocks.c).

Independent references: a hand-built block lower-triangular matrix whose determinant
sign is worked out by hand (and by numpy's LU), numpy's dense solve, Pinocchio's own
Jacobians for the structural pattern (every entry the plan takes as zero is zero at
random configurations), the hexapod's legs counted by hand, and the dense LU path of the
same core (``blocks=False``) for solutions, statuses and working modes.
"""

from __future__ import annotations

import ctypes
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from pm_pin.core import available
from pm_pin.core.blocks import BlockPlan, block_plan, pattern, plan_of_pattern, supports
from pm_pin.core.export import CoreArrays
from pm_pin.errors import ConvergenceError

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_core import ROBOTS, _ik_frame, chain

pytestmark = pytest.mark.skipif(not available(), reason="the compiled core is not built")

ROOT = Path(__file__).resolve().parents[1]
MACHINES = sorted(str(p.relative_to(ROOT)) for p in (ROOT / "machines").glob("*/*.toml"))


_BUILT: dict[str, object] = {}


def _lib():
    """pmc_blocks.c as shipped beside the imported package, compiled here on its own
    (plain C99, a shared library): what this file tests is that source, not a build of
    it."""
    import shutil
    import subprocess
    import tempfile

    if "lib" in _BUILT:
        return _BUILT["lib"]
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no C compiler")
    import pm_pin.core

    src = Path(pm_pin.core.__file__).parent  # the package imported (its sources beside it)
    out = Path(tempfile.mkdtemp(prefix="pm_pin-blocks-")) / "libpmc_blocks.so"
    subprocess.run(
        [cc, "-std=c99", "-O2", "-fPIC", "-shared", f"-I{src}", str(src / "pmc_blocks.c"),
         "-lm", "-o", str(out)],
        check=True, capture_output=True, text=True,
    )  # fmt: skip
    lib = ctypes.CDLL(str(out))
    lib.pmc_blocks_factor.restype = ctypes.c_int
    lib.pmc_blocks_factor.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int,
                                      ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p,
                                      ctypes.c_void_p, ctypes.c_void_p, ctypes.c_double,
                                      ctypes.c_void_p]  # fmt: skip
    lib.pmc_blocks_solve.restype = None
    lib.pmc_blocks_solve.argtypes = [ctypes.c_void_p] * 6
    _BUILT["lib"] = lib
    return lib


def _factor(plan: BlockPlan, A: np.ndarray, rtol: float = 1e-13):
    """pmc_blocks_factor on a plain matrix: (status, sign, F, piv, the C struct)."""
    from pm_pin.core.chain import _c_blocks

    b, keep = _c_blocks(plan)
    n = len(plan.row)
    A = np.ascontiguousarray(A, dtype=float)
    F, piv, cidx = np.zeros((n, n)), np.zeros(n, np.int32), np.zeros(n, np.int32)
    sign = ctypes.c_int(7)
    st = _lib().pmc_blocks_factor(ctypes.addressof(b), A.ctypes.data, n, None, None,
                                  F.ctypes.data, piv.ctypes.data, ctypes.byref(sign), rtol,
                                  cidx.ctypes.data)  # fmt: skip
    return st, sign.value, F, piv, (b, keep)


def _solve(plan: BlockPlan, F, piv, held, rhs: np.ndarray) -> np.ndarray:
    n = len(plan.row)
    rhs = np.ascontiguousarray(rhs, dtype=float)
    x, tmp = np.zeros(n), np.zeros(n)
    _lib().pmc_blocks_solve(ctypes.addressof(held[0]), F.ctypes.data, piv.ctypes.data,
                            rhs.ctypes.data, x.ctypes.data, tmp.ctypes.data)  # fmt: skip
    return x


# --------------------------------------------------------- a matrix done by hand
#: block lower-triangular, blocks of 2, 1 and 3, each irreducible (no permutation makes
#: it triangular): det [[1, 2], [3, 1]] = 1 - 6 = -5 (its first pivot takes a row swap),
#: det [[4]] = 4, det [[1, 2, 0], [0, -1, 1], [5, 0, 2]] = 1 (-2 - 0) - 2 (0 - 5) = 8:
#: det = (-5)(4)(8) = -160; the entries below the blocks are arbitrary
A_BLOCKED = np.array([
    [1.0, 2.0, 0.0, 0.0, 0.0, 0.0],
    [3.0, 1.0, 0.0, 0.0, 0.0, 0.0],
    [7.0, -1.0, 4.0, 0.0, 0.0, 0.0],
    [1.0, 0.5, 2.0, 1.0, 2.0, 0.0],
    [-3.0, 0.0, 1.0, 0.0, -1.0, 1.0],
    [2.0, 2.0, -2.0, 5.0, 0.0, 2.0],
])  # fmt: skip
ROW = [1, 0, 2, 3, 4, 5]  # one transposition of the rows: odd
COL = [0, 1, 2, 3, 4, 5]
HAND_PLAN = BlockPlan(np.array(ROW, np.int32), np.array(COL, np.int32),
                      np.array([0, 2, 3, 6], np.int32), -1, -1, 0)  # fmt: skip


def _scrambled() -> np.ndarray:
    """A with A[ROW[i]][COL[j]] = A_BLOCKED[i][j]: det A = +160 (one row swap)."""
    A = np.zeros((6, 6))
    for i in range(6):
        for j in range(6):
            A[ROW[i], COL[j]] = A_BLOCKED[i, j]
    return A


def test_a_hand_built_block_triangular_matrix_gives_its_determinant_sign_and_solves() -> None:
    A = _scrambled()
    assert np.sign(np.linalg.det(A)) == 1  # numpy's LU agrees with the hand figure
    st, sign, F, piv, held = _factor(HAND_PLAN, A)
    assert (st, sign) == (0, 1)
    b = np.array([1.0, -2.0, 0.5, 3.0, 0.0, -1.0])
    np.testing.assert_allclose(_solve(HAND_PLAN, F, piv, held, b), np.linalg.solve(A, b),
                               rtol=1e-14, atol=1e-14)  # fmt: skip
    # the plan found from the pattern alone: the same sign, the same step
    found = plan_of_pattern(A != 0.0)
    assert found is not None and found.sizes == [2, 1, 3]
    st, sign, F, piv, held = _factor(found, A)
    assert (st, sign) == (0, 1)
    np.testing.assert_allclose(
        _solve(found, F, piv, held, b), np.linalg.solve(A, b), rtol=1e-14, atol=1e-14
    )
    # a negative second block flips it: det [[-4]]
    A2 = A.copy()
    A2[ROW[2], COL[2]] = -4.0
    assert _factor(HAND_PLAN, A2)[:2] == (0, -1)
    # an odd size (where counting the positive pivots instead of the negative ones would
    # flip the sign): the first two blocks alone, det = (-5)(4) = -20
    three = BlockPlan(np.arange(3, dtype=np.int32), np.arange(3, dtype=np.int32),
                      np.array([0, 2, 3], np.int32), 1, -1, 0)  # fmt: skip
    assert _factor(three, A_BLOCKED[:3, :3])[:2] == (0, -1)


def test_a_matrix_off_its_plan_or_singular_in_a_block_goes_to_the_dense_lu() -> None:
    A = _scrambled()
    off = A.copy()
    off[ROW[0], COL[2]] = 1e-300  # above the diagonal blocks, however small
    assert _factor(HAND_PLAN, off)[0] == 1
    below = A.copy()
    below[ROW[5], COL[0]] = 1e300  # below them: allowed (a pivot is then relatively tiny)
    assert _factor(HAND_PLAN, below, rtol=0.0)[0] == 0
    sing = A.copy()
    sing[ROW[2], COL[2]] = 0.0  # the 1 x 1 block singular
    assert _factor(HAND_PLAN, sing)[:2] == (1, 0)
    rel = A.copy()
    rel[ROW[2], COL[2]] = 6e-13 * 7.0  # not above 1e-13 of max|A| = 7 (x6): singular
    assert _factor(HAND_PLAN, rel, rtol=1e-12)[0] == 1
    assert _factor(HAND_PLAN, rel, rtol=1e-13)[0] == 0
    nan = A.copy()
    nan[ROW[5], COL[0]] = np.nan
    assert _factor(HAND_PLAN, nan)[0] == 1


def test_a_pattern_without_a_split_or_a_matching_has_no_plan() -> None:
    assert plan_of_pattern(np.ones((4, 4), bool)) is None  # one block
    P = np.eye(3, dtype=bool)
    P[:, 0] = True
    P[1, 1] = False  # rows 0..2 need columns {0}, {0}, {0, 2}: no perfect matching
    P[2, 2] = True
    assert plan_of_pattern(P) is None
    assert plan_of_pattern(np.ones((2, 3), bool)) is None  # not square
    assert plan_of_pattern(np.eye(3, dtype=bool)).sizes == [1, 1, 1]


# --------------------------------------------------------------- chains' plans
def _machine(path: str):
    from pm_pin.machine.model import Machine

    return Machine.load(ROOT / path)


def _tool_task(m) -> tuple[int, int]:
    fid = m.cm.model.getFrameId(m.tool_frame)
    kind = {(True, False): 1, (False, True): 2, (True, True): 3}[
        (any(k in m.task for k in "XYZ"), "A" in m.task)
    ]
    return int(m.cm.model.frames[fid].parentJoint), kind


def test_the_hexapod_splits_into_the_platform_leg_and_five_legs() -> None:
    m = _machine("machines/hexapod/hexapod.toml")
    cm, a = m.cm, CoreArrays.from_chain(m.cm)
    plan = block_plan(a, _tool_task(m))
    # by hand: the task's 6 rows move with leg 1's U (2), slider (1) and ball (3), which
    # carry the platform; each other leg's 3 closure rows with the platform and its own
    # U and slider: one 6 x 6 block, then five of 3 x 3
    assert plan is not None and plan.sizes == [6, 3, 3, 3, 3, 3]
    leg1 = set()
    for name in ("u1_a", "u1_b", "leg1", "s1"):
        jm = cm.model.joints[cm.model.getJointId(name)]
        leg1 |= set(range(jm.idx_v, jm.idx_v + jm.nv))
    assert set(plan.col[:6]) == leg1
    assert set(plan.row[:6]) == set(range(len(a.solver_rows), len(a.solver_rows) + 6))
    for k, leg in enumerate(range(2, 7)):
        cols = set()
        for name in (f"u{leg}_a", f"u{leg}_b", f"leg{leg}"):
            jm = cm.model.joints[cm.model.getJointId(name)]
            cols |= set(range(jm.idx_v, jm.idx_v + jm.nv))
        assert set(plan.col[6 + 3 * k : 9 + 3 * k]) == cols
    # FK: the passive system couples every leg through the platform
    assert block_plan(a, None) is None
    # a position-only task is not square (15 + 3 rows, 21 columns): no plan
    assert block_plan(a, (_tool_task(m)[0], 1)) is None


def test_a_two_legged_robot_splits_its_fk_by_leg() -> None:
    cm = chain("digit_like_2legs")
    plan = block_plan(CoreArrays.from_chain(cm), None)
    assert plan is not None and len(plan.sizes) >= 2
    assert sum(plan.sizes) == len(cm.independent_rows)


_PATTERN_CASES = ["own/stewart", "own/agile_eye", "paper/description", "5bar_linkage",
                  "digit_like_2legs", "battobot_6d"]  # fmt: skip


@pytest.mark.parametrize("name", _PATTERN_CASES)
def test_every_entry_the_pattern_takes_as_zero_is_zero_in_pinocchios_jacobians(
    name: str, rng: np.random.Generator
) -> None:
    cm = chain(name)
    a = CoreArrays.from_chain(cm)
    frame = _ik_frame(cm)
    fid = cm.model.getFrameId(frame)
    joint = int(cm.model.frames[fid].parentJoint)
    P_ik, P_fk = pattern(a, (joint, 3)), pattern(a, None)
    sup = supports(a)
    for _ in range(3):
        q = np.asarray(pin.integrate(cm.model, cm.q_home, rng.normal(0.0, 0.5, cm.nv)))
        _, G = cm.residual_and_jacobian(q)  # the Python engine, on Pinocchio
        Gs = np.asarray(G)[np.asarray(cm.independent_rows)]
        pin.computeJointJacobians(cm.model, cm.data, q)
        pin.updateFramePlacements(cm.model, cm.data)
        J = pin.getFrameJacobian(cm.model, cm.data, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        S = np.vstack([Gs, J])
        assert np.all(S[~P_ik] == 0.0)
        assert np.all(Gs[:, a.passive_v][~P_fk] == 0.0)
        outside = [k for k in range(cm.nv) if k not in sup[joint]]
        assert np.all(J[:, outside] == 0.0)
    # and the pattern is not everything: the chain has zeros to exploit
    assert not P_ik.all()


# ------------------------------------------------------ block path = dense path
def _pairs():
    from pm_pin.core import CoreChain

    out = []
    for name in ("own/stewart", "own/agile_eye", "paper/description", "5bar_linkage"):
        cm = chain(name)
        frame = _ik_frame(cm)
        out.append((name, cm, frame, CoreChain.from_chain(cm), CoreChain.from_chain(cm, False)))
    for path in MACHINES:
        m = _machine(path)
        out.append((path, m.cm, m.tool_frame, CoreChain.from_chain(m.cm),
                    CoreChain.from_chain(m.cm, False)))  # fmt: skip
    return out


def _targets(cm, frame: str, rng: np.random.Generator, n: int):
    """Frame poses at FK solutions of random actuated steps (reachable), some far."""
    fid = cm.model.getFrameId(frame)
    qa0 = cm.actuated(cm.q_home)
    for k in range(n):
        scale = 0.02 if k < n - 2 else 0.3  # the last two: far, some out of reach
        try:
            q = cm.fk(qa0 + rng.normal(0.0, scale, qa0.shape), cm.q_home)
        except ConvergenceError:
            continue
        cm.residual(q)
        M = pin.updateFramePlacement(cm.model, cm.data, fid)
        yield np.array(M.translation), np.array(M.rotation)


def _run(cc, frame, p, R, guess, kind):
    pos, rot = (p, R) if kind == 3 else ((p, None) if kind == 1 else (None, R))
    try:
        q = cc.ik(frame, pos, rot, guess).copy()
    except ConvergenceError:
        q = None
    r = cc.report
    return q, r.status, r.mode, r.mode_guess


def test_block_and_dense_paths_give_the_same_solutions_statuses_and_modes(
    rng: np.random.Generator,
) -> None:
    used = 0
    for name, cm, frame, cb, cd in _pairs():
        joint = int(cm.model.frames[cm.model.getFrameId(frame)].parentJoint)
        kinds = [k for k in (1, 2, 3) if cb.plan(joint, k) is not None]
        used += len(kinds)
        for p, R in _targets(cm, frame, rng, 6):
            for kind in kinds:
                qb, *sb = _run(cb, frame, p, R, cm.q_home, kind)
                qd, *sd = _run(cd, frame, p, R, cm.q_home, kind)
                assert sb == sd, (name, kind)
                if qb is not None:
                    np.testing.assert_allclose(qb, qd, rtol=0, atol=1e-12, err_msg=name)
    assert used >= 5  # the stewart, hexapod, agile eye, paper and five-bar tasks split


def test_fk_with_a_plan_equals_the_dense_fk(rng: np.random.Generator) -> None:
    from pm_pin.core import CoreChain

    cm = chain("digit_like_2legs")
    cb, cd = CoreChain.from_chain(cm), CoreChain.from_chain(cm, False)
    assert cb._m.fk_blocks is not None and cd._m.fk_blocks is None
    qa0 = cm.actuated(cm.q_home)
    for _ in range(4):
        qa = qa0 + rng.normal(0.0, 0.05, qa0.shape)
        got = []
        for cc in (cb, cd):
            try:
                q = cc.fk(qa, cm.q_home).copy()
            except ConvergenceError:
                q = None
            got.append((q, cc.report.status, cc.report.mode, cc.report.mode_guess))
        assert got[0][1:] == got[1][1:]
        if got[0][0] is not None:
            np.testing.assert_allclose(got[0][0], got[1][0], rtol=0, atol=1e-12)


def test_the_plans_sign_is_the_one_the_solver_reports() -> None:
    """The block path runs (the mode is the plan's sign times the blocks'): the same
    plan with its sign flipped reports the opposite working mode at the guess."""
    from pm_pin.core import CoreChain
    from pm_pin.core.chain import _c_blocks

    m = _machine("machines/hexapod/hexapod.toml")
    cc = CoreChain.from_chain(m.cm)
    joint, kind = _tool_task(m)
    M = cc.frame_placement(m.cm.q_home, m.tool_frame)
    cc.ik(m.tool_frame, M[:3, 3], M[:3, :3], m.cm.q_home)
    right = cc.report.mode_guess
    assert right in (-1, 1)
    good = cc.plan(joint, kind)
    flipped = BlockPlan(good.row, good.col, good.start, -good.sign, joint, kind)
    held = _c_blocks(flipped)
    cc._plans[(joint, kind)] = held
    cc._task_key = None
    cc.ik(m.tool_frame, M[:3, 3], M[:3, :3], m.cm.q_home)
    assert cc.report.mode_guess == -right


def test_the_model_check_refuses_a_plan_that_does_not_fit() -> None:
    from pm_pin.core import CoreChain
    from pm_pin.core.chain import _c_blocks

    m = _machine("machines/hexapod/hexapod.toml")
    cc = CoreChain.from_chain(m.cm)
    joint, kind = _tool_task(m)
    good = cc.plan(joint, kind)
    check = cc._fn["pmc_check"]
    row_dup = good.row.copy()
    row_dup[1] = row_dup[0]

    def plan(row=good.row, col=good.col, start=good.start, sign=1, j=joint, k=kind):
        return BlockPlan(np.asarray(row), np.asarray(col), np.asarray(start), sign, j, k)

    bad = {
        "a row twice": plan(row=row_dup),
        "a column out of range": plan(col=np.r_[good.col[:-1], 21]),
        "blocks not increasing": plan(start=np.r_[0, 6, 6, 12, 15, 18, 21]),
        "blocks short of n": plan(start=np.r_[0, 6, 9, 12, 15, 18, 20]),
        "a sign of 0": plan(sign=0),
        "kind 4": plan(k=4),
        "a position task (18 rows)": plan(k=1),
        "joint out of range": plan(j=len(cc.arrays.parent)),
        "joint -1": plan(j=-1),
    }  # fmt: skip
    plain = _lib().pmc_blocks_check  # the shipped source's check, compiled here
    plain.restype, plain.argtypes = ctypes.c_int, [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int]
    for why, p in bad.items():
        held = _c_blocks(p)  # the struct and the arrays it points into
        cc._m.ik_blocks = ctypes.addressof(held[0])
        assert check(cc._mp) == 8, why
        assert plain(cc._mp, ctypes.addressof(held[0]), 0) == 8, why
    held = _c_blocks(good)
    cc._m.ik_blocks = ctypes.addressof(held[0])
    assert check(cc._mp) == 0
    assert plain(cc._mp, ctypes.addressof(held[0]), 0) == 0
    assert plain(cc._mp, ctypes.addressof(held[0]), 1) == 8  # not an FK plan
    # an IK plan given as the FK one: refused (FK plans carry joint -1, kind 0)
    cc._m.fk_blocks = ctypes.addressof(held[0])
    assert check(cc._mp) == 8
    held2 = _c_blocks(plan(j=-1, k=0))
    cc._m.fk_blocks = ctypes.addressof(held2[0])
    assert check(cc._mp) == 8  # n = 21 is not the 15 passive velocities
    cc._m.fk_blocks = None
    assert check(cc._mp) == 0
    assert ROBOTS  # the shared table loaded
