"""The generic closed-chain engine at its edges: exact boundaries, defaults, error names.

Most checks run on a planar parallelogram written here (:func:`parallelogram`): two
cranks of length L on the ground, 2 D apart, joined by a coupler of length 2 D and
closed by a point ('3d') closure at the second crank's tip. Its closed form is plain:
with the driven crank at theta the other crank is at theta and the coupler's joint at
-theta (the coupler stays parallel to the ground), and at the neutral configuration
both tips are at (2 D, L, 0) in exactly the same floating-point numbers, so the closure
holds there to the last bit. Variants of the same text give the layouts the loader
accepts but the committed descriptions never use (a continuous actuated joint, no
``pm_pin.home``, inertias on a boundary, limits with lower == upper).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from pm_pin.chain import ChainModel
from pm_pin.errors import ConvergenceError, DescriptionError, InvalidArgument

L = 0.1  # crank length [m]
D = 0.15  # half the ground (and coupler) length [m]
DATA = Path(__file__).resolve().parent / "data"


def _inertial(mass: float, inertia: tuple[float, float, float] = (1e-4, 1e-4, 1e-4)) -> str:
    ixx, iyy, izz = inertia
    return (
        f'<inertial><mass value="{mass!r}"/><inertia ixx="{ixx!r}" ixy="0" ixz="0" '
        f'iyy="{iyy!r}" iyz="0" izz="{izz!r}"/></inertial>'
    )


def parallelogram(
    crank: str = "revolute",
    coupler_inertial: str | None = None,
    limit: str = '<limit lower="-4" upper="4" effort="10" velocity="10"/>',
    extra_links: str = "",
) -> str:
    """URDF text of the parallelogram (module docstring); ``crank``: the driven joint's type."""
    crank_limit = limit if crank != "continuous" else ""
    coupler = coupler_inertial if coupler_inertial is not None else _inertial(0.2)
    return f"""<?xml version="1.0"?>
<robot name="parallelogram">
  <link name="ground">{_inertial(1.0)}</link>
  <link name="crank_a_link">{_inertial(0.1)}</link>
  <link name="coupler">{coupler}</link>
  <link name="coupler_tip"/>
  <link name="crank_b_link">{_inertial(0.1)}</link>
  <link name="crank_b_tip"/>{extra_links}
  <joint name="crank_a" type="{crank}">
    <parent link="ground"/><child link="crank_a_link"/>
    <origin xyz="0 0 0"/><axis xyz="0 0 1"/>{crank_limit}
  </joint>
  <joint name="coupler_joint" type="revolute">
    <parent link="crank_a_link"/><child link="coupler"/>
    <origin xyz="0 {L!r} 0"/><axis xyz="0 0 1"/>{limit}
  </joint>
  <joint name="coupler_tip_joint" type="fixed">
    <parent link="coupler"/><child link="coupler_tip"/><origin xyz="{2 * D!r} 0 0"/>
  </joint>
  <joint name="crank_b" type="revolute">
    <parent link="ground"/><child link="crank_b_link"/>
    <origin xyz="{2 * D!r} 0 0"/><axis xyz="0 0 1"/>{limit}
  </joint>
  <joint name="crank_b_tip_joint" type="fixed">
    <parent link="crank_b_link"/><child link="crank_b_tip"/><origin xyz="0 {L!r} 0"/>
  </joint>
</robot>
"""


YAML = """closed_loop: [['coupler_tip', 'crank_b_tip']]
type: ['3d']
name_mot: ['crank_a']
"""


def load(urdf: str | None = None, yml: str = YAML, **kw) -> ChainModel:
    return ChainModel.from_strings(parallelogram() if urdf is None else urdf, yml, "pgram", **kw)


@pytest.fixture(scope="module")
def pg() -> ChainModel:
    return load()


def closed_form(cm: ChainModel, theta: float) -> np.ndarray:
    """The parallelogram's q at crank angle theta [rad] (module docstring)."""
    q = np.zeros(cm.nq)
    for name, value in (("crank_a", theta), ("crank_b", theta), ("coupler_joint", -theta)):
        q[cm.model.joints[cm.model.getJointId(name)].idx_q] = value
    return q


# ------------------------------------------------------------------ the solvers
def test_the_neutral_parallelogram_closes_exactly_and_is_its_own_projection_at_tol_zero(
    pg: ChainModel,
) -> None:
    """|c| <= tol at the boundary: |c| = 0 meets tol = 0 with no step taken."""
    assert pg.home_source == "neutral (it closes every loop)"
    assert not np.any(pg.residual(pg.q_home))  # the same floats on both sides
    q = pg.project(pg.q_home, tol=0.0)
    assert q.tobytes() == pg.q_home.tobytes()


def test_the_iteration_cap_allows_exactly_max_iter_steps(pg: ChainModel) -> None:
    q0 = pg.with_actuated(pg.q_home, [0.3])
    q, n = pg.solve(q0, pg.idx_passive, 1e-12, 50)
    assert n >= 2
    assert np.allclose(q, closed_form(pg, 0.3), atol=1e-11)
    exact = pg.project(q0, free=pg.idx_passive, tol=1e-12, max_iter=n)
    assert np.array_equal(exact, q)
    with pytest.raises(ConvergenceError) as info:
        pg.project(q0, free=pg.idx_passive, tol=1e-12, max_iter=n - 1)
    assert info.value.iterations == n - 1


def test_fk_meets_the_default_tolerance_and_the_closed_form(pg: ChainModel) -> None:
    for theta in (-0.9, 0.4, 1.2):
        q = pg.fk([theta])
        assert np.max(np.abs(pg.residual(q))) <= 1e-12  # DEFAULT_TOL
        assert np.allclose(q, closed_form(pg, theta), atol=1e-11)


def test_fk_names_the_guess_and_refuses_a_batch_of_targets(pg: ChainModel) -> None:
    bad = np.array(pg.q_home)
    bad[0] = math.nan
    with pytest.raises(InvalidArgument) as info:
        pg.fk([0.1], guess=bad)
    assert info.value.argument == "guess"
    with pytest.raises(InvalidArgument) as info:
        pg.ik("coupler_tip", [2 * D, L, 0.0], guess=bad)
    assert info.value.argument == "guess"
    with pytest.raises(InvalidArgument) as info:
        pg.fk(np.array([[0.1]]))  # one target, in a batch of one: not what fk takes
    assert info.value.argument == "actuated values"
    with pytest.raises(InvalidArgument) as info:
        pg.residual(pg.q_home[None])
    assert info.value.argument == "q"


def test_the_assembly_sign_is_the_sign_of_det_gp(pg: ChainModel) -> None:
    """Against numpy's determinant of the passive block on the independent rows."""
    for theta in (-1.0, -0.2, 0.5, 1.3):
        q = closed_form(pg, theta)
        G = pg.constraint_jacobian(q)[pg.independent_rows]
        det = np.linalg.det(G[:, pg.idx_passive])
        assert pg.assembly_sign(q) == (1 if det > 0 else -1)
