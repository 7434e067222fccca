"""The orientation searches of any machine (pm_pin.orientation_workspace, issue 24).

- ``pm-pin workspace`` is an alias of the machine path (``PaperEngine``'s evaluator
  through ``cli.machine_workspace.orientation_run``): its JSON, text and plot equal a
  direct ``psus.workspace.workspace_summary(Mechanism(params), ...)``, the text as the
  command printed it before it became an alias (the format written out here);
- the searches are generic: an evaluator that offers only the protocol (``codes``)
  gives the same map as the paper's fast column path;
- the chain evaluator (chain IK on ``machines/psus_paper``, no closed form) classifies
  reachable / unreachable as the closed form does away from the boundary, and its
  condition number is the closed form's cond(J);
- a pose that Newton from home misreads is solved again by continuation;
- the hexapod's tilt cone at home is bounded by its leg travel, and one ray's limit is
  the bisection of leg lengths computed by hand from the genhexkins points.
"""

from __future__ import annotations

import json
import math
import re
from functools import cache
from pathlib import Path

import numpy as np
import pytest

from pm_pin import Mechanism, MechanismParams
from pm_pin.cli import main
from pm_pin.errors import InvalidArgument
from pm_pin.machine.engines import ChainEngine, PaperEngine
from pm_pin.machine.model import Machine
from pm_pin.machine.orientations import ChainOrientationEvaluator, orientation_evaluator
from pm_pin.machine.workspace import Cause
from pm_pin.orientation_workspace import (
    OrientationEvaluator,
    as_evaluator,
    map_digest,
    tilt_cone,
    tilt_limits,
    workspace_summary,
)
from pm_pin.psus.workspace import LimitEvaluator, Reason, WorkspaceLimits, plot_workspace
from pm_pin.rotations import tilt_torsion

ROOT = Path(__file__).resolve().parents[1]


@cache
def engine(name: str) -> ChainEngine:
    return ChainEngine(Machine.load(ROOT / "machines" / name / f"{name}.toml"))


def _same(a: object, b: object, path: str = "") -> None:
    """Equal strings and structure, numbers to 1e-9 relative (elapsed times skipped)."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and set(a) == set(b), (path, a, b)
        for k in a:
            if not k.endswith("elapsed_s"):
                _same(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, list):
        assert isinstance(b, list) and len(a) == len(b), path
        for i, (u, v) in enumerate(zip(a, b, strict=True)):
            _same(u, v, f"{path}[{i}]")
    elif isinstance(a, float) and isinstance(b, float):
        assert a == pytest.approx(b, rel=1e-9, abs=0.0), path
    else:
        assert a == b, path


def _old_text(s: dict, mech: Mechanism) -> str:
    """``pm-pin workspace``'s text as its own code printed it before the alias."""
    lo, hi = s["torsion_range_deg"]
    c_lo, c_hi = s["torsion_limit_causes"]
    return (
        f"Orientation workspace of {mech!r}\n"
        f"  tilt cone (every azimuth, zero torsion): {s['tilt_cone_deg']:.2f} deg, "
        f"limited by {s['tilt_cone_cause']}\n"
        f"  torsion range at zero tilt: [{lo:.2f}, {hi:.2f}] deg, limited by {c_lo} / {c_hi}\n"
        f"  reachable fraction of the box (SO(3) volume): {s['reachable_fraction']:.4f}\n"
        f"  global conditioning index (GCI): {s['gci']:.4f}\n"
    )


@pytest.mark.parametrize(
    ("params", "flags", "limits"),
    [
        (None, [], WorkspaceLimits()),
        (
            MechanismParams(L=0.27, rod_diameter=0.010),
            ["--rail-margin-mm", "5", "--u-joint-max-deg", "40", "--max-condition", "80"],
            WorkspaceLimits(
                rail_margin=0.005,
                u_joint_max=math.radians(40.0),
                max_type1_condition=80.0,
                max_type2_condition=80.0,
            ),
        ),
    ],
    ids=["default", "params-file"],
)
def test_pm_pin_workspace_is_the_direct_summary(tmp_path, capsys, params, flags, limits) -> None:
    argv = ["workspace", "--resolution-deg", "6", "--no-progress", *flags]
    if params is not None:
        params.save(tmp_path / "p.toml")
        argv += ["--params", str(tmp_path / "p.toml")]
    assert main([*argv, "--json", "--plot", str(tmp_path / "alias.png")]) == 0
    alias = json.loads(capsys.readouterr().out)
    assert main(argv) == 0
    text = capsys.readouterr().out
    mech = Mechanism(params)
    direct = workspace_summary(mech, resolution_deg=6.0, limits=limits)
    _same(alias, json.loads(json.dumps(direct)))
    assert text == _old_text(direct, mech)
    # and against what the command printed before it was an alias (the old code's run)
    golden = ROOT / "tests" / "data" / "workspace_golden"
    case = "default" if params is None else "params-file"
    _same(alias, json.loads((golden / f"{case}.json").read_text()))
    assert text == (golden / f"{case}.txt").read_text()
    plot_workspace(direct, tmp_path / "direct.png")
    assert (tmp_path / "alias.png").read_bytes() == (tmp_path / "direct.png").read_bytes()


class _CodesOnly:
    """The protocol and nothing else (no ``codes_columns``): the generic scan's path."""

    def __init__(self, ev: LimitEvaluator) -> None:
        self._ev = ev
        self.reasons = ev.reasons
        self.cause_colors = ev.cause_colors

    def codes(self, R):
        return self._ev.codes(R)

    def limits_report(self):
        return {}


def test_the_scan_through_codes_equals_the_column_path() -> None:
    ev = LimitEvaluator(Mechanism())
    slow = _CodesOnly(ev)
    assert isinstance(slow, OrientationEvaluator) and not hasattr(slow, "codes_columns")
    a = map_digest(ev, resolution=math.radians(6.0))
    b = map_digest(slow, resolution=math.radians(6.0))
    assert np.array_equal(a.reason0, b.reason0)
    np.testing.assert_allclose(a.stats.cause_volume, b.stats.cause_volume, rtol=1e-12)
    assert a.stats.gci() == pytest.approx(b.stats.gci(), rel=1e-12)
    assert b.stats.reachable_fraction() > 0.0


def test_evaluators_follow_the_protocol() -> None:
    mech = Mechanism()
    assert not isinstance(mech, OrientationEvaluator)
    assert isinstance(as_evaluator(mech), LimitEvaluator)
    assert isinstance(PaperEngine(mech).orientation_evaluator(None), LimitEvaluator)
    chain = orientation_evaluator(engine("hexapod"))
    assert isinstance(chain, ChainOrientationEvaluator)
    assert isinstance(chain, OrientationEvaluator)
    assert as_evaluator(chain, "ignored") is chain
    with pytest.raises(TypeError, match="orientation_evaluator"):
        as_evaluator(object())
    with pytest.raises(InvalidArgument, match="five_bar's task X Y has no A B C"):
        orientation_evaluator(engine("five_bar"))


def _rot(axis: int, a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    i, j = [k for k in range(3) if k != axis]
    M = np.eye(3)
    M[i, i], M[i, j], M[j, i], M[j, j] = c, -s, s, c
    return M


def test_chain_ik_classifies_the_paper_as_its_closed_form() -> None:
    """Away from the boundary (a pose whose six 2-degree neighbours share its class by the
    closed form) both say reachable or not alike; at the boundary the first failing check
    differs by definition (the chain reports no assembly before an actuator range, its
    singularities are cond [G; J] and cond G_p above 1e4 where the closed form's are the
    determinant's sign, and its URDF has no joint cones or clearances: hence the closed
    form's reach-and-rails limits here)."""
    paper = LimitEvaluator(Mechanism(), WorkspaceLimits.unlimited())
    chain = ChainOrientationEvaluator(engine("psus_paper"))
    rng = np.random.default_rng(1)
    n = 300
    R = tilt_torsion(
        rng.uniform(0.0, 2.0 * math.pi, n),
        rng.uniform(0.0, math.radians(60.0), n),
        rng.uniform(-1.2, 1.2, n),
    )
    d = math.radians(2.0)
    near = [R @ _rot(ax, s * d) for ax in range(3) for s in (1.0, -1.0)]
    ok = np.stack([paper.codes(p)[0] == 0 for p in [R, *near]])
    clear = np.all(ok == ok[0], axis=0)
    assert 50 < np.count_nonzero(clear & ok[0]) < np.count_nonzero(clear) - 50
    code, _, kappa = chain.codes(R)
    p_code, _, p_kappa = paper.codes(R)
    assert np.array_equal((code == 0)[clear], (p_code == 0)[clear])
    both = (code == 0) & (p_code == 0)
    # the chain's cond of ds/d(omega) (from [G; J]) is the closed form's cond(J)
    np.testing.assert_allclose(kappa[both], p_kappa[both], rtol=1e-7)


def test_a_pose_newton_from_home_misreads_is_solved_again_by_continuation() -> None:
    """Newton from home lands this pose (68 deg of tilt) in an assembly with a universal
    joint turned by pi, read as a type I singularity; the continuation along the geodesic
    from home in 10-degree steps finds the working mode's solution, beyond a type II
    singularity as the closed form says (det K of the other sign)."""
    ev = ChainOrientationEvaluator(engine("psus_paper"))
    R = tilt_torsion(4.9335162932332315, 1.1888933737611431, -1.1066584654895446)[None]
    first = ev._classify(*ev._solve(R))[0]
    assert first[0] == Cause.TYPE1_SINGULARITY
    assert ev.codes(R)[0][0] == Cause.TYPE2_SINGULARITY
    paper = LimitEvaluator(Mechanism(), WorkspaceLimits.unlimited())
    assert paper.codes(R)[0][0] == Reason.TYPE2_SINGULARITY


def _hexapod_points() -> tuple[np.ndarray, np.ndarray]:
    """Base and platform joint centres [m] of the hexapod, from its file's genhexkins lines."""
    text = (ROOT / "machines" / "hexapod" / "hexapod.toml").read_text(encoding="utf-8")
    pts = {}
    for kind, i, x, y, z in re.findall(r"(base|platform)\.(\d)\.x/y/z = (\S+) (\S+) (\S+)", text):
        pts[kind, int(i)] = np.array([float(x), float(y), float(z)]) * 1e-3
    base = np.array([pts["base", i] for i in range(6)])
    plat = np.array([pts["platform", i] for i in range(6)])
    return base, plat


def test_the_hexapod_tilt_cone_is_bounded_by_leg_travel() -> None:
    eng = engine("hexapod")
    ev = ChainOrientationEvaluator(eng)
    cone, az, at = tilt_cone(ev, n_azimuth=12, step=math.radians(1.0), azimuth_tol=0.01)
    assert at.cause(0) == "actuator_range" and 1 <= at.leg[0] <= 6
    assert math.radians(10.0) < cone < math.radians(80.0)
    # one ray by hand: leg lengths |p + R b_i - a_i| at the home position, bisected
    base, plat = _hexapod_points()
    p = np.array([0.0, 0.0, 0.25])  # the file's home X Y Z
    lo_len, hi_len = eng.lower, eng.upper

    def out_of_range(tilt: float) -> np.ndarray:
        R = tilt_torsion(az, tilt, 0.0)
        length = np.linalg.norm(p + plat @ R.T - base, axis=1)
        return (length < lo_len) | (length > hi_len)

    def inside(tilt: float) -> bool:
        return not np.any(out_of_range(tilt))

    home = np.linalg.norm(p + plat - base, axis=1)
    np.testing.assert_allclose(home, eng.machine.ik(eng.machine.home_task), atol=1e-9)
    lo, hi = 0.0, math.radians(89.0)
    assert inside(lo) and not inside(hi)
    while hi - lo > 1e-9:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if inside(mid) else (lo, mid)
    ray = tilt_limits(ev, [az], step=math.radians(1.0))
    assert ray.limit[0] == pytest.approx(lo, abs=2e-7)
    assert ray.cause(0) == "actuator_range"
    assert ray.leg[0] == np.flatnonzero(out_of_range(hi))[0] + 1  # the leg, 1..6


@pytest.mark.slow  # three hexapod searches, about 10 s
def test_machine_workspace_orientations_cli(tmp_path, capsys) -> None:
    png = tmp_path / "o.png"
    argv = ["machine", "workspace", str(ROOT / "machines/hexapod/hexapod.toml")]
    argv += ["--step-mm", "30", "--step-deg", "10", "--orientations", "--no-progress"]
    argv += ["--orientation-resolution-deg", "10", "--ray-step-deg", "2"]
    assert main([*argv, "--json", "--orientation-plot", str(png)]) == 0
    out = json.loads(capsys.readouterr().out)
    o = out["orientations"]
    assert o["tilt_cone_cause"] == "actuator_range" and 10.0 < o["tilt_cone_deg"] < 80.0
    assert o["torsion_range_deg"][0] < 0.0 < o["torsion_range_deg"][1]
    assert 0.0 < o["reachable_fraction"] < 1.0 and 0.0 < o["gci"] <= 1.0
    assert o["limits"]["position_mm"] == [0.0, 0.0, 250.0]
    assert png.stat().st_size > 10_000
    direct = workspace_summary(
        ChainOrientationEvaluator(engine("hexapod")), resolution_deg=10.0, ray_step_deg=2.0
    )
    _same(o, json.loads(json.dumps(direct)))
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert "Orientation workspace of hexapod at its home position" in text
    assert f"tilt cone (every azimuth, zero torsion): {o['tilt_cone_deg']:.2f} deg" in text
