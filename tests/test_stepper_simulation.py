"""The mechanism under stepper motors, against an independent integration of its motion.

:func:`pm_pin.machine.simulate_drive` integrates the closed chain in Pinocchio
(constrained forward dynamics, Baumgarte, semi-implicit Euler) with the motor law of
:meth:`pm_pin.drive.Drive.commanded_force`. Here the same motion is integrated another
way: in slider coordinates, by a fourth-order Runge-Kutta scheme, with the slider-space
mass matrix and the forces needed to follow the command taken from the closed-form
inverse dynamics along the commanded path (the rotor lags the command by microns, so
linearising about it costs nothing measurable), and with the motor and the lead screw
written out here from their datasheet formulas:

    F = (2 pi / l) eta T_max(omega) sin(N_r (2 pi / l) (s_cmd - s)) - c ds/dt - F_c sign(ds/dt),

the electrical lag capped at 90 deg (past which a real stepper loses steps), eta the
screw's forward efficiency (Shigley), T_max the pull-out torque at the motor speed
omega = 2 pi (ds/dt) / l (pm_pin's motor model, which test_drive.py checks against a
brute-force search), and the rotor and screw inertia reflected to the slider as
(J_rotor + pi/32 rho L D^4) (2 pi / l)^2. The two agree on the lag s_cmd - s along the
whole run, with rail friction on; the lost-step flags agree with the lag found here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

import pm_pin
from pm_pin.drive import Drive, StepperMotor
from pm_pin.machine import simulate_drive
from pm_pin.trajectory import OrientationTrajectory, from_euler_xyz, ramp

#: The default drive's numbers, from the datasheets (tr8x8 screw, 17HS19-2004S1 motor).
LEAD = 0.008  # [m/rev]
SCREW_D, PITCH, MU, FLANK = 0.008, 0.002, 0.15, math.radians(15.0)
SCREW_LENGTH, STEEL = 0.25, 7850.0
ROTOR_TEETH = 200 // 4  # 1.8 deg motor: 50 rotor teeth
VISCOUS, COULOMB = 30.0, 4.0  # rail friction [N s/m], [N]
AMPLITUDE = np.radians([5.0, -4.0, 6.0])  # the commanded rotation [rad] (X, Y, Z angles)
DT = 1e-4


def _screw_efficiency() -> float:
    lam = math.atan(LEAD / (math.pi * (SCREW_D - PITCH / 2)))
    rho = math.atan(MU / math.cos(FLANK))
    return math.tan(lam) / math.tan(lam + rho)


def _command(t: np.ndarray, t_move: float) -> OrientationTrajectory:
    cols = [ramp(t, a, t_move, "smooth") for a in AMPLITUDE]
    q, qd, qdd = (np.stack([c[i] for c in cols], axis=-1) for i in range(3))
    return from_euler_xyz(t, q, qd, qdd)


@dataclass
class Run:
    """One motion, simulated both ways.

    Attributes:
        lag_lib: s_cmd - s of :func:`simulate_drive` at every step [m], (N, 3).
        lag_ref: The same from the independent integration.
        lost: :func:`simulate_drive`'s lost-step flags.
        elec_ref: The electrical lag of the independent integration [rad], (N, 3).
    """

    lag_lib: np.ndarray
    lag_ref: np.ndarray
    lost: tuple[bool, ...]
    elec_ref: np.ndarray


def _run(motor_kwargs: dict[str, float] | None, t_move: float, t_end: float) -> Run:
    """Command the platform through AMPLITUDE in t_move [s] (quintic), simulate to t_end."""
    mech = pm_pin.Mechanism()
    motor = Drive().motor if motor_kwargs is None else StepperMotor("test", **motor_kwargs)
    drive = Drive(motor=motor, rail_viscous=VISCOUS, rail_coulomb=COULOMB)
    n = round(t_end / DT)
    grid = np.arange(2 * n + 1) * (DT / 2)  # steps and half steps
    path = _command(grid, t_move)
    dyn = mech.dynamics()
    st = dyn.motion_state(path.R, path.omega, path.omega_dot)
    s_cmd = st.s

    def command(t: float) -> np.ndarray:
        return s_cmd[round(2 * t / DT)]

    res = simulate_drive(mech, command, t_end, drive, dt=DT)

    # slider-space dynamics along the commanded path: f = F_req + M (s'' - s''_cmd)
    f_req = dyn.inverse_dynamics(path.R, path.omega, path.omega_dot)
    jinv = mech.jacobian_inverse(path.R)
    M = np.stack(
        [
            dyn.inverse_dynamics(path.R, path.omega, path.omega_dot + jinv[:, :, k]) - f_req
            for k in range(3)
        ],
        axis=-1,
    )
    j_drive = motor.rotor_inertia + math.pi / 32 * STEEL * SCREW_LENGTH * SCREW_D**4
    m_arm = j_drive * (2 * math.pi / LEAD) ** 2
    m_inv = np.linalg.inv(M + m_arm * np.eye(3))
    eta = _screw_efficiency()
    k_elec = ROTOR_TEETH * 2 * math.pi / LEAD  # electrical angle per metre of lag

    def accel(j: int, s: np.ndarray, sd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        elec = k_elec * (s_cmd[j] - s)
        torque = motor.pullout_torque(2 * math.pi * sd / LEAD, 24.0)
        push = 2 * math.pi / LEAD * eta * torque * np.sin(np.clip(elec, -math.pi / 2, math.pi / 2))
        f = push - VISCOUS * sd - COULOMB * np.sign(sd)
        return st.sddot[j] + m_inv[j] @ (f - f_req[j] - m_arm * st.sddot[j]), elec

    s, sd = s_cmd[0].copy(), np.zeros(3)
    S, E = [s.copy()], []
    for k in range(n):
        j = 2 * k
        a1, elec = accel(j, s, sd)
        a2, _ = accel(j + 1, s + DT / 2 * sd, sd + DT / 2 * a1)
        a3, _ = accel(j + 1, s + DT / 2 * (sd + DT / 2 * a1), sd + DT / 2 * a2)
        a4, _ = accel(j + 2, s + DT * (sd + DT / 2 * a2), sd + DT * a3)
        s = s + DT * sd + DT**2 / 6 * (a1 + a2 + a3)
        sd = sd + DT / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
        S.append(s.copy())
        E.append(elec)
    E.append(k_elec * (s_cmd[2 * n] - s))
    return Run(s_cmd[::2] - res.travels(), s_cmd[::2] - np.array(S), res.lost_steps, np.array(E))


def test_tracking_lag_matches_an_independent_integration() -> None:
    run = _run(None, t_move=0.15, t_end=0.2)
    peak = float(np.max(np.abs(run.lag_ref)))
    # friction and inertia hold the rotors back by microns (a full step is 40 um)
    assert 1e-6 < peak < 2e-5
    diff = float(np.max(np.abs(run.lag_lib - run.lag_ref)))
    assert diff < 0.1 * peak, f"lag differs by {diff:.3g} m (peak {peak:.3g} m)"
    assert run.lost == (False, False, False)
    assert np.max(np.abs(run.elec_ref)) < 0.5 * math.pi / 2  # within half a step


def test_lost_steps_match_an_independent_integration() -> None:
    # A weak motor on a fast move: the third rotor falls more than one full step (90
    # electrical degrees) behind, less than two, and catches up before the end.
    weak = dict(
        holding_torque=0.2, rated_current=1.0, resistance=2.0, inductance=0.002, rotor_inertia=20e-7
    )
    run = _run(weak, t_move=0.080, t_end=0.13)
    steps_behind = np.max(np.abs(run.elec_ref), axis=0) / (math.pi / 2)
    assert steps_behind[0] < 0.8 and steps_behind[1] < 0.8
    assert 1.1 < steps_behind[2] < 1.8
    assert np.all(np.abs(run.elec_ref[-1]) < 0.5 * math.pi / 2)  # caught up
    assert run.lost == (False, False, True)
    peak = float(np.max(np.abs(run.lag_ref)))
    diff = float(np.max(np.abs(run.lag_lib - run.lag_ref)))
    assert diff < 0.15 * peak, f"lag differs by {diff:.3g} m (peak {peak:.3g} m)"


def test_the_default_baumgarte_gains_are_the_documented_ones_and_explicit_gains_are_used() -> None:
    """Default gains are critically damped at omega_b = 2 pi / (20 dt): kp = omega_b^2,
    kd = 2 omega_b. Passing those numbers gives the default run bit for bit; passing others
    (kd much softer) lets the closures drift more."""
    mech = pm_pin.Mechanism()
    dt = 5e-4
    s_home = mech.ik(np.eye(3))

    def hold(t: float) -> np.ndarray:
        return s_home + 2e-4 * math.sin(40.0 * t)

    w_b = 2.0 * math.pi / (20.0 * dt)
    default = simulate_drive(mech, hold, 0.05, dt=dt)
    explicit = simulate_drive(mech, hold, 0.05, dt=dt, kp=w_b**2, kd=2.0 * w_b)
    np.testing.assert_array_equal(default.q, explicit.q)
    np.testing.assert_array_equal(default.closure_drift, explicit.closure_drift)
    soft = simulate_drive(mech, hold, 0.05, dt=dt, kp=w_b**2, kd=0.0)
    assert not np.array_equal(soft.q, default.q)
