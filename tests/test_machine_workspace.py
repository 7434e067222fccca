"""The workspace of any machine against closed forms written from the machines' parameters.

- delta: a carriage's height is j_i = Z + sqrt(L^2 - |R e_i - (X, Y)|^2) (lineardeltakins),
  reachable where every rod reaches (|R e_i - (X, Y)| <= L) and every j_i is in its range;
- five-bar: the effector is reachable where it lies in both annuli b - a <= |p - M_i| <= a + b
  and each proximal angle (elbows outwards) is in its range;
- the paper's 3-PSU/S: the chain engine on its machine file against the closed-form
  evaluator behind ``pm-pin workspace`` (rod reach and rails).

Points within one grid step of the oracle's boundary are not compared (either answer
is right at the grid's resolution); everywhere else the classes must agree.
"""

from __future__ import annotations

import math
from functools import cache
from pathlib import Path

import numpy as np
import pytest

from pm_pin.machine import workspace as ws
from pm_pin.machine.engines import ChainEngine, PaperEngine
from pm_pin.machine.model import Machine

ROOT = Path(__file__).resolve().parents[1]


@cache
def engine(name: str) -> ChainEngine:
    return ChainEngine(Machine.load(ROOT / "machines" / name / f"{name}.toml"))


def _interior(oracle: np.ndarray) -> np.ndarray:
    """Points whose 8 neighbours have the oracle's class too (edges of the grid excluded)."""
    same = np.zeros_like(oracle, dtype=bool)
    same[1:-1, 1:-1] = True
    for di in (-1, 0, 1):
        for dj in (-1, 0, 1):
            sh = np.roll(np.roll(oracle, di, axis=0), dj, axis=1)
            same &= sh == oracle
    return same


def _compare(m: ws.SliceMap, oracle: np.ndarray, compared: float = 0.7) -> None:
    ok = m.cause == ws.Cause.OK
    inner = _interior(oracle)
    assert inner.sum() > compared * oracle.size
    bad = inner & (ok != oracle)
    where = [(m.slice.u[j], m.slice.v[i], m.cause[i, j]) for i, j in np.argwhere(bad)]
    assert not np.any(bad), where[:5]
    # the areas on the same grid: only boundary points may differ
    assert abs(m.area - oracle.sum() * m.cell) <= (~inner).sum() * m.cell


def delta_oracle(eng: ChainEngine, X: np.ndarray, Y: np.ndarray, Z: float) -> np.ndarray:
    R, L = 0.120, 0.250  # machines/generate.py KOSSEL
    ok = np.ones(X.shape, dtype=bool)
    for i, deg in enumerate((90.0, 210.0, 330.0)):
        e = np.array([math.cos(math.radians(deg)), math.sin(math.radians(deg))])
        d2 = (R * e[0] - X) ** 2 + (R * e[1] - Y) ** 2
        j = Z + np.sqrt(np.maximum(L * L - d2, 0.0))
        ok &= (d2 <= L * L) & (j >= eng.lower[i]) & (j <= eng.upper[i])
    return ok


@pytest.mark.parametrize("z_mm", [-60.0, 0.0, 80.0])
def test_the_delta_reaches_the_xy_region_of_its_closed_form(z_mm: float) -> None:
    eng = engine("kossel_delta")
    sl = ws.default_slices(eng, span=0.16, step=0.008, levels=(z_mm * 1e-3,))[0]
    m = ws.map_slice(eng, sl)
    V, U = np.meshgrid(sl.v, sl.u, indexing="ij")
    _compare(m, delta_oracle(eng, U, V, z_mm * 1e-3))
    # the limiting causes are those of the closed form: rods that cannot reach, and rails
    assert set(np.unique(m.boundary_cause[m.boundary])) <= {
        ws.Cause.NO_ASSEMBLY,
        ws.Cause.ACTUATOR_RANGE,
    }


def test_the_delta_area_converges_to_the_closed_forms() -> None:
    """The map's area at 8 mm against the closed form's area at 0.5 mm (3 %)."""
    eng = engine("kossel_delta")
    sl = ws.default_slices(eng, span=0.16, step=0.008, levels=(0.0,))[0]
    m = ws.map_slice(eng, sl)
    g = np.arange(-0.16, 0.16 + 1e-9, 0.0005)
    Xf, Yf = np.meshgrid(g, g)
    fine = delta_oracle(eng, Xf, Yf, 0.0).sum() * 0.0005**2
    assert m.area == pytest.approx(fine, rel=0.03)


def five_bar_oracle(eng: ChainEngine, X: np.ndarray, Y: np.ndarray) -> np.ndarray:
    """Annuli, motor ranges, and the assembly mode of home: the distal links E_i -> P turn
    the same way as at home (their cross product keeps its sign; zero is type II)."""
    ok, cross, _ = five_bar_parts(eng, X, Y)
    return ok & (cross * _home_cross() > 0)


def five_bar_parts(
    eng: ChainEngine, X: np.ndarray, Y: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The annuli and motor ranges (elbows outwards), the distal links' cross product and
    the motor angles [rad] (..., 2)."""
    s, a, b = 0.120, 0.150, 0.200  # machines/generate.py FIVE_BAR
    ok = np.ones(X.shape, dtype=bool)
    elbows, angles = [], []
    for i, (mx, side) in enumerate(((-s / 2, 1.0), (s / 2, -1.0))):
        dx, dy = X - mx, Y
        d = np.hypot(dx, dy)
        ok &= (d >= b - a) & (d <= a + b)
        x = (a * a - b * b + d * d) / (2 * d)
        h = np.sqrt(np.maximum(a * a - x * x, 0.0))
        ex, ey = x * dx / d - side * h * dy / d, x * dy / d + side * h * dx / d
        th = np.arctan2(ey, ex)
        th = eng.lower[i] + np.mod(th - eng.lower[i], 2 * math.pi)
        ok &= th <= eng.upper[i]
        angles.append(th)
        elbows.append((mx + ex, ey))
    (x1, y1), (x2, y2) = elbows
    cross = (X - x1) * (Y - y2) - (Y - y1) * (X - x2)
    return ok, cross, np.stack(angles, axis=-1)


def _home_cross() -> float:
    """The same cross product at home (0, 220 mm), elbows outwards."""
    s, a, b, P = 0.120, 0.150, 0.200, np.array([0.0, 0.220])
    E = []
    for mx, side in ((-s / 2, 1.0), (s / 2, -1.0)):
        dv = P - np.array([mx, 0.0])
        d = float(np.hypot(*dv))
        x = (a * a - b * b + d * d) / (2 * d)
        h = math.sqrt(a * a - x * x)
        u = dv / d
        E.append(np.array([mx, 0.0]) + x * u + side * h * np.array([-u[1], u[0]]))
    r1, r2 = P - E[0], P - E[1]
    return float(r1[0] * r2[1] - r1[1] * r2[0])


def test_the_five_bar_reaches_its_annuli_within_its_motor_ranges() -> None:
    eng = engine("five_bar")
    sl = ws.default_slices(eng, span=0.2, step=0.008)[0]
    m = ws.map_slice(eng, sl)
    V, U = np.meshgrid(sl.v, sl.u, indexing="ij")
    oracle = five_bar_oracle(eng, U, V)
    _compare(m, oracle)
    # without the motor ranges the region is the annuli's intersection: wider
    s, a, b = 0.120, 0.150, 0.200
    d1, d2 = np.hypot(U + s / 2, V), np.hypot(U - s / 2, V)
    annuli = (d1 >= b - a) & (d1 <= a + b) & (d2 >= b - a) & (d2 <= a + b)
    assert oracle.sum() < annuli.sum()
    assert np.any(m.cause == ws.Cause.ACTUATOR_RANGE)


def test_the_papers_chain_agrees_with_its_closed_form_evaluator() -> None:
    """ChainEngine on psus_paper.toml against pm-pin workspace's LimitEvaluator (reach, rails)."""
    from pm_pin.psus.mechanism import Mechanism
    from pm_pin.psus.workspace import LimitEvaluator, WorkspaceLimits

    eng = engine("psus_paper")
    sl = ws.default_slices(eng, span_angle=math.radians(44.0), step_angle=math.radians(3.0))[0]
    m = ws.map_slice(eng, sl, max_condition=1e12)
    _, R = ws.task_poses(eng, ws._slice_task(eng, sl).reshape(-1, 3))
    ev = LimitEvaluator(Mechanism(), WorkspaceLimits.unlimited())
    oracle = (ev.evaluate(R).reason == 0).reshape(m.cause.shape)
    assert 0.2 < oracle.mean() < 0.9
    _compare(m, oracle, compared=0.6)
    # the closed-form engine through the same slice: the same classes where both apply
    paper = ws.map_slice(PaperEngine(Mechanism()), sl, 1e12, WorkspaceLimits.unlimited())
    inner = _interior(oracle)
    assert np.array_equal((paper.cause == 0)[inner], oracle[inner])
    assert np.allclose(paper.actuated[oracle], m.actuated[oracle], atol=1e-9)


def test_the_papers_slice_takes_its_threshold_for_both_singularity_types() -> None:
    """The paper engine's slice with max_condition placed between its points' kappa_II:
    each point the loose map (1e12) found reachable is type I where that map's kappa_I
    exceeds the threshold, else type II where its kappa_II does, else reachable (the
    paper's precedence), both types occurring."""
    from pm_pin.psus.mechanism import Mechanism

    eng = PaperEngine(Mechanism())
    sl = ws.default_slices(eng, span_angle=math.radians(44.0), step_angle=math.radians(3.0))[0]
    first = ws.map_slice(eng, sl, 1e12)
    ok = first.cause == ws.Cause.OK
    kmax = float(np.quantile(first.type2[ok], 0.7))
    m = ws.map_slice(eng, sl, kmax)
    t1, t2 = first.type1 > kmax, first.type2 > kmax
    want = np.where(
        t1, ws.Cause.TYPE1_SINGULARITY, np.where(t2, ws.Cause.TYPE2_SINGULARITY, ws.Cause.OK)
    )
    assert np.array_equal(m.cause[ok], want[ok])
    assert {int(ws.Cause.TYPE2_SINGULARITY), int(ws.Cause.OK)} <= set(want[ok].tolist())


def test_a_map_over_its_time_budget_is_refused_with_the_estimate() -> None:
    from pm_pin.errors import InvalidArgument

    eng = engine("five_bar")
    sl = ws.default_slices(eng, span=0.2, step=0.001)
    est = ws.estimate(eng, sl)
    assert est.n_points == 401 * 401
    with pytest.raises(InvalidArgument, match=r"max_time_s.*task points"):
        ws.map_workspace(eng, sl, max_time_s=est.seconds / 10)


def test_compiled_map_causes_equal_the_rule_at_each_point_and_the_cell() -> None:
    """Each point's cause from the map's own solved q, re-measured point by point by
    :meth:`pose_measures` (numpy's SVD and det) and classified by the module's rule
    (type I over type II; another working or assembly mode than home's counts), with
    kmax placed between the points' condition numbers so that both types occur."""
    eng = engine("kossel_delta")
    sl0 = ws.default_slices(eng, span=0.02, step=0.004, levels=(0.0,))[0]
    sl = ws.Slice(sl0.name, sl0.axes, sl0.u, sl0.v[:3] * 0.5, sl0.base)  # dv != du
    first = ws.map_slice(eng, sl)
    assert first.cell == pytest.approx((sl.u[1] - sl.u[0]) * (sl.v[1] - sl.v[0]), rel=1e-12)
    assert first.cell != pytest.approx((sl.u[1] - sl.u[0]) ** 2)
    ok = first.cause == ws.Cause.OK
    kmax = float(np.median(first.type1[ok]))
    m = ws.map_slice(eng, sl, max_condition=kmax)
    Q = eng.grid_q
    rows = eng._twist_rows
    cols = [rows.index("XYZABC".index(k)) for k in sl.axes]
    *_, home2, home1, _ = eng.pose_measures(np.asarray(eng.cm.q_home), cols)
    seen = set()
    for i, j in np.argwhere(ok):  # the points the first map found reachable
        _, k1, k2, s2, s1, _ = eng.pose_measures(Q[i, j], cols)
        t1 = not k1 <= kmax or (home1 != 0 and s1 != home1)
        t2 = not k2 <= kmax or (home2 != 0 and s2 != home2)
        want = ws.Cause.TYPE1_SINGULARITY if t1 else ws.Cause.TYPE2_SINGULARITY if t2 else 0
        assert m.cause[i, j] == want, (i, j, k1, k2, kmax)
        seen.add(int(want))
    assert int(ws.Cause.TYPE1_SINGULARITY) in seen and len(seen) >= 2


def test_points_beyond_the_alignment_of_the_distal_links_are_type_2() -> None:
    """The five-bar's map: where the map's motors are the closed form's (elbows outwards,
    in range) but the distal links turn the other way than at home (the closed form's
    cross product changed sign: another assembly mode, well conditioned), the cause is a
    type II singularity; where they turn as at home and G_p is well conditioned, the
    point is reachable."""
    eng = engine("five_bar")
    sl = ws.default_slices(eng, span=0.2, step=0.008)[0]
    m = ws.map_slice(eng, sl)
    V, U = np.meshgrid(sl.v, sl.u, indexing="ij")
    in_range, cross, th = five_bar_parts(eng, U, V)
    with np.errstate(invalid="ignore"):  # the motors where the map solved: the closed form's
        same = np.all(np.abs(m.actuated - th) < 1e-7, axis=-1)
    other = same & in_range & (cross * _home_cross() < 0) & (m.type2 < 1e3)
    assert other.sum() >= 1
    assert np.all(m.cause[other] == ws.Cause.TYPE2_SINGULARITY)
    home_mode = same & in_range & (cross * _home_cross() > 0) & (m.type2 < 1e3) & (m.type1 < 1e3)
    assert home_mode.sum() > 100
    assert np.all(m.cause[home_mode] == ws.Cause.OK)


def _five_bar_with_elbow_limit(tmp_path: Path, upper: float) -> ChainEngine:
    """The five-bar's files with the upper URDF limit of its passive joint elbow1 [rad]."""
    src = ROOT / "machines" / "five_bar"
    for f in src.iterdir():
        text = f.read_text()
        if f.suffix == ".urdf":
            head, sep, rest = text.partition('<joint name="elbow1"')
            old = 'upper="3.141592653589793"'
            assert sep and old in rest.split("</joint>")[0]
            text = head + sep + rest.replace(old, f'upper="{upper!r}"', 1)
        (tmp_path / f.name).write_text(text)
    return ChainEngine(Machine.load(tmp_path / "five_bar.toml"))


def test_a_passive_joint_a_hair_past_its_urdf_limit_is_a_joint_limit(tmp_path: Path) -> None:
    """elbow1 limited to 0.3 rad in the URDF: every solved point with its motors in range
    is a joint limit exactly where the map's own q puts elbow1 more than 1e-9 rad past
    0.3 (some of them by less than 1e-2 rad), never where it is within."""
    lim = 0.3
    eng = _five_bar_with_elbow_limit(tmp_path, lim)
    sl = ws.default_slices(eng, span=0.12, step=0.003)[0]
    m = ws.map_slice(eng, sl)
    q = eng.grid_q[..., eng.cm.model.joints[eng.cm.model.getJointId("elbow1")].idx_q]
    with np.errstate(invalid="ignore"):
        in_range = np.all((m.actuated >= eng.lower) & (m.actuated <= eng.upper), axis=-1)
        past = q - lim
    hair = in_range & (past > 1e-9) & (past < 1e-2)
    assert hair.sum() >= 3
    assert np.all(m.cause[in_range & (past > 1e-9)] == ws.Cause.JOINT_LIMIT)
    assert not np.any(m.cause[in_range & (past <= 0.0)] == ws.Cause.JOINT_LIMIT)
    assert np.any(m.cause == ws.Cause.OK)


def test_a_boundary_point_takes_the_first_checked_cause_of_its_neighbours() -> None:
    """A hand-made 3 x 3 map: the centre is reachable, its neighbours below, above, left and
    right are unreachable by joint limit, no assembly, type II and actuator range; the
    first-checked cause among them (no assembly, 1) is its boundary cause, whatever the
    order the neighbours are visited in."""
    sl = ws.Slice("hand", ("X", "Y"), np.arange(3.0), np.arange(3.0), np.zeros(2))
    C = ws.Cause
    for below, above, left, right in [(3, 1, 6, 2), (6, 3, 2, 1), (1, 6, 3, 2), (2, 3, 1, 6)]:
        cause = np.zeros((3, 3), dtype=np.int8)
        cause[0, 1], cause[2, 1], cause[1, 0], cause[1, 2] = below, above, left, right
        f = np.zeros((3, 3))
        m = ws.SliceMap(sl, cause, f, f, f, np.zeros((3, 3, 2)))
        assert m.boundary[1, 1] and m.boundary_cause[1, 1] == C.NO_ASSEMBLY
        # the corners: reachable, two unreachable neighbours each, the lower cause wins
        assert m.boundary_cause[0, 0] == min(below, left)
        assert m.boundary_cause[2, 2] == min(above, right)
        assert not np.any(m.boundary[cause > 0])


def test_task_poses_turn_by_rz_ry_rx_of_a_b_c() -> None:
    """The hexapod's task A B C [rad] as R = Rz(C) Ry(B) Rx(A), the elementary rotations
    written out here; X Y Z are the position."""
    eng = engine("hexapod")
    t = np.array([[0.01, -0.02, 0.3, 0.3, -0.2, 0.1], [0.0, 0.0, 0.25, -0.1, 0.4, 0.7]])
    P, R = ws.task_poses(eng, t)

    def rx(a: float) -> np.ndarray:
        c, s = math.cos(a), math.sin(a)
        return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])

    def ry(a: float) -> np.ndarray:
        c, s = math.cos(a), math.sin(a)
        return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])

    def rz(a: float) -> np.ndarray:
        c, s = math.cos(a), math.sin(a)
        return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])

    np.testing.assert_allclose(P, t[:, :3], atol=0)
    for k, (a, b, c) in enumerate(t[:, 3:]):
        np.testing.assert_allclose(R[k], rz(c) @ ry(b) @ rx(a), atol=1e-14)


def test_the_estimates_bytes_are_the_maps_arrays() -> None:
    """The estimate's memory against the bytes the mapped slices really hold (cause,
    type I, type II, dexterity, the machine values)."""
    eng = engine("five_bar")
    slices = ws.default_slices(eng, span=0.02, step=0.004)
    est = ws.estimate(eng, slices)
    maps = [ws.map_slice(eng, s) for s in slices]
    held = sum(
        m.cause.nbytes + m.type1.nbytes + m.type2.nbytes + m.dexterity.nbytes + m.actuated.nbytes
        for m in maps
    )
    assert est.n_points == sum(s.n_points for s in slices) == 121
    assert est.bytes == held
