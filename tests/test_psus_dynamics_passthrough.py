"""psus Dynamics forwards to its chain's dynamics with the arguments it was given.

Oracles independent of the forwarding: the Baumgarte law of the closures
(G a + dG/dt v = -kp c - kd G v, dG/dt by central differences of the closure
Jacobian), and the kinetic energy of a one-slider motion (the slider rates from
central differences of FK in travels) for the effective inertia, at a pose off home.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from pm_pin import rotation_xyz
from pm_pin.psus.mechanism import Mechanism


@pytest.fixture(scope="module")
def mech() -> Mechanism:
    return Mechanism()


def test_forward_dynamics_keeps_kp_and_kd_apart(mech) -> None:
    dyn, cm = mech.dynamics(), mech.pinocchio()
    q = cm.ik(rotation_xyz(0.1, -0.05, 0.08)).copy()
    q[cm.idx_actuated[0]] += 1e-3  # off the closures: c != 0
    c, G = cm.residual_and_jacobian(q)
    rng = np.random.default_rng(3)
    v = rng.normal(size=cm.nv) * 0.05  # not tangent: G v != 0
    h = 1e-6
    dG = (
        cm.residual_and_jacobian(pin.integrate(cm.model, q, v * h))[1]
        - cm.residual_and_jacobian(pin.integrate(cm.model, q, -v * h))[1]
    ) / (2 * h)
    kp, kd = 400.0, 7.0
    a = dyn.forward_dynamics(q, v, np.array([1.0, -2.0, 0.5]), kp, kd)
    want = -dG @ v - kd * (G @ v) - kp * c
    assert np.linalg.norm(G @ a - want) < 1e-5 * np.linalg.norm(want)
    # the defaults are no stabilisation: G a = -dG/dt v
    a0 = dyn.forward_dynamics(q, v, np.zeros(3))
    assert np.linalg.norm(G @ a0 + dG @ v) < 1e-5 * np.linalg.norm(dG @ v)


def test_effective_inertia_off_home_is_twice_the_kinetic_energy_of_one_slider(mech) -> None:
    dyn, cm = mech.dynamics(), mech.pinocchio()
    R = rotation_xyz(0.12, 0.07, -0.1)
    s = mech.ik(R)
    q = cm.fk_travels(s, cm.ik(R))
    got = dyn.effective_inertia(q)
    h = 1e-6
    for k in range(3):
        e = np.zeros(3)
        e[k] = h
        v = pin.difference(cm.model, cm.fk_travels(s - e, q), cm.fk_travels(s + e, q)) / (2 * h)
        ke = pin.computeKineticEnergy(cm.model, cm.data, q, v)
        assert got[k] == pytest.approx(2.0 * ke, rel=1e-6)
    assert not np.allclose(got, dyn.effective_inertia(cm.q_home), rtol=1e-4)
