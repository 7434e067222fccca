"""Dynamics benchmark: each figure with its floor, from the same run.

One core (BLAS pinned to one thread), medians; the machine is shared, so read
the ratios. Prints:

- inverse dynamics of one motion (R, omega, omega_dot), against one ``pin.rnea``
  on the same model (the floor: the recursive pass every method needs), saying
  which kernel ran ("c": the compiled core's, :mod:`pm_pin.core.psus`; "python": the
  plain-float kernel, also timed on its own as the fallback's figure);
- inverse dynamics of a 1000-sample trajectory per sample, against a loop of
  ``pin.rnea`` over the same samples;
- one step of the forward simulation, against one ``pin.constraintDynamics``;
- a full sizing run of the paper's motion (an anchor for what a user waits for).

    python benchmarks/dynamics.py
"""

from __future__ import annotations

import _bench  # first: it pins BLAS to one thread before numpy loads
import numpy as np
import pinocchio as pin

import pm_pin
from pm_pin.drive import Drive
from pm_pin.machine.sizing import size_drive
from pm_pin.trajectory import paper_motion


def main() -> None:
    mech = pm_pin.Mechanism()
    dyn = mech.dynamics()
    model, data = dyn.model, dyn.data

    R = pm_pin.rotation_xyz(0.1, -0.05, 0.2)
    w, wd = np.array([0.3, -0.2, 0.5]), np.array([1.0, 2.0, -1.0])
    st = dyn.motion_state(R, w, wd)
    q, v, a = st.q[0], st.v[0], st.a[0]
    for _ in range(100):
        dyn.inverse_dynamics(R, w, wd)
    t_one = _bench.median_time(lambda: dyn.inverse_dynamics(R, w, wd), 3000)
    t_rnea = _bench.median_time(lambda: pin.rnea(model, data, q, v, a), 3000)
    dpy = pm_pin.Mechanism(backend="python").dynamics()
    t_py = _bench.median_time(lambda: dpy.inverse_dynamics(R, w, wd), 1000)
    print(
        f"inverse dynamics, one motion ({dyn.backend}): {t_one * 1e6:6.1f} us | floor: "
        f"pin.rnea {t_rnea * 1e6:5.2f} us (ratio {t_one / t_rnea:5.1f}x; target <= 7 us); "
        f"python backend {t_py * 1e6:6.1f} us"
    )

    traj = paper_motion("xyz", samples=1000, profile="smooth")
    dyn.trajectory_forces(traj)
    t_id = _bench.median_time(lambda: dyn.trajectory_forces(traj), 11)
    stb = dyn.motion_state(traj.R, traj.omega, traj.omega_dot)

    def rnea_loop() -> None:
        for k in range(len(traj)):
            pin.rnea(model, data, stb.q[k], stb.v[k], stb.a[k])

    t_loop = _bench.median_time(rnea_loop, 11)
    n = len(traj)
    print(
        f"inverse dynamics, {n} samples: {t_id / n * 1e6:6.2f} us/sample | floor: a loop "
        f"of pin.rnea {t_loop / n * 1e6:5.2f} us/sample (ratio {t_id / t_loop:4.1f}x; "
        "target <= 7 us/sample)"
    )

    f0 = mech.inverse_dynamics(np.eye(3))
    steps = 2000
    t_sim = _bench.median_time(
        lambda: dyn.simulate(steps * 5e-4, dt=5e-4, slider_force=lambda t, q, v: f0), 5
    )
    q0 = dyn.motion_state(np.eye(3)).q[0]
    v0 = np.zeros(dyn.nv)
    tau = np.zeros(dyn.nv)
    tau[dyn.idx_actuated] = f0
    cmodels, cdatas, prox = dyn.cm.constraint_models, dyn._cdatas, dyn._prox
    t_cd = _bench.median_time(
        lambda: pin.constraintDynamics(model, data, q0, v0, tau, cmodels, cdatas, prox), 3000
    )
    print(
        f"forward simulation, {steps} steps: {t_sim / steps * 1e6:6.1f} us/step | floor: "
        f"pin.constraintDynamics {t_cd * 1e6:5.2f} us (ratio {t_sim / steps / t_cd:4.1f}x; "
        "target <= 12 us)"
    )

    paper = paper_motion("xyz", samples=401, profile="smooth")
    size_drive(mech, paper, Drive())
    t_size = _bench.median_time(lambda: size_drive(mech, paper, Drive()), 7)
    print(f"full sizing run of the paper's motion (401 samples): {t_size * 1e3:7.1f} ms")


if __name__ == "__main__":
    main()
