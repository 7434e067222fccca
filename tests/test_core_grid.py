"""The compiled core's batch of linear systems (``CoreChain.system_batch``, pmc_grid.c)
against Pinocchio's closure and frame Jacobians (``ChainModel.constraint_jacobian``,
``pin.getFrameJacobian``) and against central differences of the core's residual."""

from __future__ import annotations

from functools import cache
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from pm_pin.core.chain import singular_values
from pm_pin.errors import InvalidArgument
from pm_pin.machine.engines import ChainEngine
from pm_pin.machine.model import Machine
from pm_pin.machine.moves import path_from_word

ROOT = Path(__file__).resolve().parents[1]
MACHINES = ("hexapod", "kossel_delta", "five_bar")
_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@cache
def engine(name: str) -> ChainEngine:
    return ChainEngine(Machine.load(ROOT / "machines" / name / f"{name}.toml"))


def _solved(name: str, n: int = 4) -> np.ndarray:
    eng = engine(name)
    m = eng.machine
    p0, R0 = m.task_to_pose(m.home_task)
    poses = path_from_word("line", m.task, p0, R0).timed(0.5, n).poses
    Q, ok = eng._solve_q(poses.position, poses.R)
    assert ok.all()
    return Q


@pytest.mark.parametrize("name", MACHINES)
def test_systems_equal_pinocchio(name: str) -> None:
    eng = engine(name)
    cm, core = eng.cm, eng.cm._core
    Q = _solved(name)
    # rows in a scrambled order and a twist subset, to see that both selections are honoured
    rows = np.array(eng._rows)[::-1]
    twist = [2, 0, 4]
    A, G = core.system_batch(Q, eng.machine.tool_frame, rows, twist)
    assert G is not None
    fid = cm.model.getFrameId(eng.machine.tool_frame)
    for k, q in enumerate(Q):
        Gp = cm.constraint_jacobian(q)  # leaves q's kinematics in data
        J = pin.getFrameJacobian(cm.model, cm.data, fid, _LWA)
        scale = max(1.0, np.abs(Gp).max())
        np.testing.assert_allclose(G[k], Gp, rtol=0, atol=1e-14 * scale)
        want = np.concatenate([Gp[rows], J[twist]])
        np.testing.assert_allclose(A[k], want, rtol=0, atol=1e-14 * scale)
    A2, none = core.system_batch(Q, eng.machine.tool_frame, rows, twist, with_G=False)
    assert none is None and np.array_equal(A2, A)


def test_closure_rows_against_differences() -> None:
    eng = engine("kossel_delta")
    core = eng.cm._core
    q = _solved("kossel_delta", 2)[1]
    _, G = core.system_batch(q[None], eng.machine.tool_frame, [], [])
    assert G is not None
    h = 1e-6
    for j in range(core.nv):
        e = np.zeros(core.nv)
        e[j] = h
        fd = (core.residual(core.integrate(q, e)) - core.residual(core.integrate(q, -e))) / (2 * h)
        np.testing.assert_allclose(G[0][:, j], fd, atol=1e-8)


def test_unsolved_rows_are_nan_and_bad_arguments_refused() -> None:
    eng = engine("five_bar")
    core = eng.cm._core
    Q = _solved("five_bar", 3)
    Q[1] = np.nan
    A, G = core.system_batch(Q, eng.machine.tool_frame, eng._rows, eng._twist_rows)
    assert G is not None
    assert np.all(np.isnan(A[1])) and np.all(np.isnan(G[1]))
    assert np.all(np.isfinite(A[[0, 2]])) and np.all(np.isfinite(G[[0, 2]]))
    A0, _ = core.system_batch(Q[:0], eng.machine.tool_frame, eng._rows, eng._twist_rows)
    assert A0.shape == (0, len(eng._rows) + len(eng._twist_rows), core.nv)
    frame = eng.machine.tool_frame
    nc = core.n_constraints
    for kwargs, field in (
        ({"q": Q[:, :-1]}, "q"),
        ({"rows": [nc]}, "rows"),
        ({"rows": [-1]}, "rows"),
        ({"twist": [6]}, "twist"),
        ({"twist": [-1]}, "twist"),
        ({"frame": (core.njoints, np.eye(4)[:3].T.ravel())}, "frame"),
    ):
        args = {"q": Q, "frame": frame, "rows": eng._rows, "twist": eng._twist_rows} | kwargs
        with pytest.raises(InvalidArgument, match=field):
            core.system_batch(**args)
    # the last row and the last twist row are accepted (the bounds are inclusive)
    A1, _ = core.system_batch(Q[[0]], frame, [nc - 1], [5])
    assert A1.shape == (1, 2, core.nv)


def test_square_measures_against_numpy_and_by_hand() -> None:
    from pm_pin.core.chain import square_measures

    rng = np.random.default_rng(7)
    A = rng.standard_normal((6, 5, 5))
    A[3] = np.eye(5)[[1, 0, 2, 3, 4]]  # one row swap: det -1, A^-1 = A
    A[4, 2] = A[4, 0]  # two equal rows: exactly singular
    block, cols, xrows, ecols = [0, 2, 4], [4, 1, 0], [1, 3], [4, 0, 2]
    s1, P, s2, X = square_measures(A, block, cols, xrows, ecols)
    # equal rows give an exactly zero pivot: sign 0 (LAPACK's det may round to +-1e-17)
    assert s1[3] == -1 and s1[4] == 0 and s2[4] == 0
    assert np.all(np.isnan(X[4]))
    np.testing.assert_array_equal(X[3], A[3][np.ix_(xrows, ecols)])
    for k in range(len(A)):
        np.testing.assert_array_equal(P[k], A[k][np.ix_(block, cols)])
        if k != 4:
            assert s2[k] == np.sign(np.linalg.det(P[k]))
            assert s1[k] == np.sign(np.linalg.det(A[k]))
            want = np.linalg.solve(A[k], np.eye(5)[:, ecols])[xrows]
            np.testing.assert_allclose(X[k], want, rtol=1e-12, atol=1e-13)
    for args, field in (
        ((A[0],), "A"),
        ((A, [0, 1], [0]), "block, cols"),
        ((A, [5], [0]), "block"),
        ((A, [0], [-1]), "cols"),
        ((A, [0], [0], [5]), "xrows"),
        ((A, [0], [0], [0], [5]), "ecols"),
    ):
        full = (*args, *([[0]] * (5 - len(args))))
        with pytest.raises(InvalidArgument, match=field):
            square_measures(*full)


def test_c_entry_refuses_bad_indices_itself() -> None:
    """pmc.h: pmc_system_batch returns -1 for a row, twist row or joint out of range (a C
    caller has no Python checks before it), and writes nothing."""
    eng = engine("five_bar")
    core = eng.cm._core
    fn = core._fn["pmc_system_batch"]
    q = np.ascontiguousarray(_solved("five_bar", 2)[:1])
    joint, frame = core._frame(eng.machine.tool_frame)
    nc = core.n_constraints

    def call(rows: list[int], twist: list[int], j: int = joint) -> tuple[int, np.ndarray]:
        r = np.array(rows, dtype=np.int32)
        t = np.array(twist, dtype=np.int32)
        A = np.full((1, len(r) + len(t), core.nv), 7.0)
        err = fn(
            core._mp, 1, q.ctypes.data, j, frame.ctypes.data, len(r), r.ctypes.data,
            len(t), t.ctypes.data, core._wp, A.ctypes.data, None,
        )  # fmt: skip
        return err, A

    for rows, twist, j in (([nc], [0], joint), ([0], [6], joint), ([0], [0], core.njoints)):
        err, A = call(rows, twist, j)
        assert err == -1 and np.all(A == 7.0)
    err, A = call([nc - 1], [5])
    assert err == 0 and np.all(np.isfinite(A))
    q[0, 0] = np.nan  # counted as not solved (the return value), rows NaN
    err, A = call([0], [0])
    assert err == 1 and np.all(np.isnan(A))


# ------------------------------------------------------------- singular values (Jacobi)
def _orthogonal(rng: np.random.Generator, n: int) -> np.ndarray:
    q, r = np.linalg.qr(rng.standard_normal((n, n)))
    return q * np.sign(np.diag(r))


@pytest.mark.parametrize("shape", [(15, 15), (12, 12), (3, 3), (3, 2), (2, 5), (15, 6), (1, 4)])
def test_singular_values_equal_numpys_on_random_matrices(shape: tuple[int, int]) -> None:
    rng = np.random.default_rng(sum(shape))
    A = rng.standard_normal((40, *shape))
    A[::3] *= np.logspace(-3, 3, shape[1])  # graded columns too
    sv = singular_values(A)
    ref = np.linalg.svd(A, compute_uv=False)  # bidiagonalisation: an independent method
    assert sv.shape == ref.shape
    assert np.all(np.diff(sv, axis=1) <= 0.0)  # descending
    assert np.all(np.abs(sv - ref) <= 1e-14 * ref[:, :1])  # numpy's own error: eps * max
    well = ref[:, 0] <= 100.0 * ref[:, -1]  # well conditioned: every value to 1e-13 relative
    assert well.sum() >= 5
    np.testing.assert_allclose(sv[well], ref[well], rtol=1e-13)


def test_singular_values_by_hand() -> None:
    d = np.array([3.0, 2.0, 5e-13, 0.25])
    c, s = np.cos(0.7), np.sin(0.7)
    Q = np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])
    Q = Q @ np.array([[1, 0, 0, 0], [0, c, 0, -s], [0, 0, 1, 0], [0, s, 0, c]])
    A = np.stack([np.diag(d), Q @ np.diag(d), np.diag(d) @ Q.T])
    sv = singular_values(A)
    want = np.sort(d)[::-1]
    # columns that are orthogonal (diag, Q diag): every value to a few eps relative,
    # 5e-13 included (an error of eps * sigma_max would be 1e-3 of it)
    np.testing.assert_allclose(sv[:2], np.broadcast_to(want, (2, 4)), rtol=8e-16)
    np.testing.assert_allclose(sv[2, :3], want[:3], rtol=1e-15)
    np.testing.assert_allclose(sv[2, 3], want[3], atol=1e-15 * 3)
    assert singular_values(np.zeros((2, 3, 3))).tolist() == [[0.0] * 3] * 2


def test_singular_values_at_cond_1e8_and_rank_deficient() -> None:
    rng = np.random.default_rng(7)
    want = np.logspace(0, -8, 15)
    A = np.stack([_orthogonal(rng, 15) @ np.diag(want) @ _orthogonal(rng, 15) for _ in range(8)])
    sv = singular_values(A)
    ref = np.linalg.svd(A, compute_uv=False)
    # building A rounds by ~eps * sigma_max: the values are known to ~1e-16 absolute
    np.testing.assert_allclose(sv, np.broadcast_to(want, sv.shape), rtol=0, atol=2e-15)
    np.testing.assert_allclose(sv, ref, rtol=0, atol=2e-15)
    np.testing.assert_allclose(sv[:, 0] / sv[:, -1], 1e8, rtol=3e-7)
    # a repeated column: cond inf by the engine's rule, as numpy's values give it
    B = rng.standard_normal((5, 15, 15))
    B[:, :, 4] = B[:, :, 9]
    for vals in (singular_values(B), np.linalg.svd(B, compute_uv=False)):
        assert np.all(vals[:, -1] <= 1e-14 * vals[:, 0])
    assert np.all(singular_values(B)[:, -2] > 1e-3)


def test_singular_values_nan_rows_and_bad_shapes() -> None:
    A = np.stack([np.eye(3), np.full((3, 3), np.nan), 2.0 * np.eye(3)])
    A[1, 0, 0] = 1.0
    sv = singular_values(A)
    assert np.isnan(sv[1]).all() and sv[0].tolist() == [1.0] * 3 and sv[2].tolist() == [2.0] * 3
    assert singular_values(np.zeros((0, 4, 2))).shape == (0, 2)
    with pytest.raises(InvalidArgument, match="A"):
        singular_values(np.eye(3))


def test_singular_values_of_a_matrix_with_an_infinite_entry_are_nan() -> None:
    """+inf or -inf anywhere (not only NaN): NaN values for that matrix alone, as
    documented; its finite neighbours keep theirs (diag(3, 2): 3 and 2 by hand)."""
    A = np.zeros((3, 2, 2))
    A[:] = np.diag([3.0, 2.0])
    A[0, 1, 0] = np.inf
    A[2, 0, 1] = -np.inf
    sv = singular_values(A)
    assert np.all(np.isnan(sv[0])) and np.all(np.isnan(sv[2]))
    np.testing.assert_allclose(sv[1], [3.0, 2.0], rtol=1e-15)


@pytest.mark.parametrize("gamma", [2e-13, 1e-12, 3e-12])
def test_singular_values_of_two_columns_at_a_tiny_angle_by_hand(gamma: float) -> None:
    """A = [[1, g], [0, 1]] (and in a 3 x 3 with a third, orthogonal column): A^T A =
    [[1, g], [g, 1 + g^2]], so sigma^2 = 1 + g^2 / 2 +- g sqrt(1 + g^2 / 4) by hand,
    sigma = 1 +- g / 2 to first order. Columns this close to orthogonal must still be
    rotated: their norms (both 1) are off by g / 2 = hundreds of eps."""
    A = np.array([[[1.0, gamma], [0.0, 1.0]]])
    root = gamma * np.sqrt(1.0 + gamma**2 / 4.0)
    want = np.sqrt(1.0 + gamma**2 / 2.0 + np.array([root, -root]))
    np.testing.assert_allclose(singular_values(A)[0], want, rtol=4e-16)
    B = np.zeros((1, 3, 3))
    B[0, :2, :2] = A[0]
    B[0, 2, 2] = 0.5
    np.testing.assert_allclose(singular_values(B)[0], [*want, 0.5], rtol=4e-16)


def test_singular_values_of_a_single_row_or_column_with_an_infinite_entry_are_nan() -> None:
    """One value (min(r, c) = 1): with an infinite entry it is NaN, not inf (its norm
    would be inf: the documented rule is NaN for any non-finite entry); finite ones are
    the vector's norm, 5 for (3, 4)."""
    for A in (np.array([[[np.inf, 1.0]]]), np.array([[[1.0], [-np.inf]]])):
        assert np.isnan(singular_values(A)).all()
    assert singular_values(np.array([[[3.0, 4.0]], [[3.0, -4.0]]])).tolist() == [[5.0], [5.0]]
    assert singular_values(np.array([[[3.0], [4.0]]])).tolist() == [[5.0]]


def test_singular_values_near_the_ends_of_the_double_range() -> None:
    """Finite entries near the largest and smallest doubles: the values by hand
    (a diagonal's are its magnitudes; [[a, b]] has one, hypot(a, b)), neither overflowed
    to inf or NaN nor underflowed to 0 (within the documented 1e-150 of the largest);
    and a power-of-two scaling of an in-range matrix scales its values exactly (the
    scaling inside is exact, so nothing else changes)."""
    cases = [
        (np.array([[1e200, 1.0]]), [1e200]),
        (np.diag([1e200, 1e60]), [1e200, 1e60]),
        (np.diag([1e-200, 1e-200]), [1e-200, 1e-200]),
        (np.diag([-3e-300, 2e-300]), [3e-300, 2e-300]),
        (np.array([[3e250], [4e250]]), [5e250]),
    ]
    for A, want in cases:
        np.testing.assert_allclose(singular_values(A[None])[0], want, rtol=4e-16)
    # the documented range: a value 1e-200 of the largest is below it and comes out 0
    assert list(singular_values(np.diag([1e200, 1.0])[None])[0]) == [1e200, 0.0]
    rng = np.random.default_rng(7)
    B = rng.standard_normal((5, 4, 4))
    for k in (-600, 600):
        np.testing.assert_array_equal(
            singular_values(np.ldexp(B, k)), np.ldexp(singular_values(B), k)
        )
