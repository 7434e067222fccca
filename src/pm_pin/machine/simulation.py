"""A mechanism under its stepper motors: constrained forward dynamics with the motor law.

Each motor pulls its joint towards the commanded value through the
torque-angle law and its transmission; rotor and transmission inertia are
added to the actuated coordinates as reflected (armature) inertia
J (2 pi / l)^2; the closed chain is integrated by
:meth:`pm_pin.chain.dynamics.ChainDynamics.simulate`. One effort closure
(:func:`stepper_effort`) serves both:

- :func:`simulate_drive`: the 3-PSU/S under the paper's
  :class:`~pm_pin.drive.Drive` (:meth:`~pm_pin.drive.Drive.commanded_force`,
  rail friction included), through its engine's forward dynamics
  (:meth:`pm_pin.machine.engines.PaperEngine.simulate`, the closed chain's);
- :func:`simulate_machine_drive`: any machine file following a plan, each
  actuator under its own :class:`~pm_pin.drive.transmission.AxisDrive`
  (:meth:`~pm_pin.drive.transmission.AxisDrive.commanded_effort`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pm_pin.chain.dynamics import SimulationResult
from pm_pin.drive.drive import Drive
from pm_pin.machine.protocol import FloatArray

if TYPE_CHECKING:  # pragma: no cover
    from pm_pin.machine.engines import MechanismLike, PaperSimulation
    from pm_pin.machine.model import Machine
    from pm_pin.machine.moves import TaskPath

#: A stepper law: (commanded, actual, rate) per axis -> (effort, lost-step flags).
StepperLaw = Callable[[ArrayLike, ArrayLike, ArrayLike], tuple[FloatArray, NDArray[np.bool_]]]


def stepper_effort(
    command: Callable[[float], ArrayLike],
    law: StepperLaw,
    idx: ArrayLike,
    offset: ArrayLike,
    lost: NDArray[np.bool_],
    idx_v: ArrayLike | None = None,
) -> Callable[[float, FloatArray, FloatArray], FloatArray]:
    """The ``effort(t, q, v)`` of :meth:`~pm_pin.chain.dynamics.ChainDynamics.simulate`
    for steppers: the law of the command at t, the actual values (q at ``idx`` plus
    ``offset``) and their rates (v at ``idx_v``), or-ing its flags into ``lost``.

    Args:
        command: ``command(t) -> (na,)`` commanded actuator values [m or rad].
        law: The motors' law (e.g. :meth:`pm_pin.drive.Drive.commanded_force`).
        idx: The actuated coordinates in q.
        offset: Actuator value at the joints' zero [m or rad], (na,).
        lost: (na,) flags, updated in place.
        idx_v: The actuated coordinates in v (default ``idx``: the same for a chain
            without spherical or free joints; a hexapod's ball joints make them differ).
    """
    iv = idx if idx_v is None else idx_v

    def effort(t: float, q: FloatArray, v: FloatArray) -> FloatArray:
        force, lag = law(command(t), q[idx] + offset, v[iv])
        lost[:] |= lag
        return force

    return effort


def simulate_drive(
    mech: MechanismLike,
    command: Callable[[float], ArrayLike],
    duration: float,
    drive: Drive | None = None,
    dt: float = 5e-4,
    R0: ArrayLike | None = None,
    kp: float | None = None,
    kd: float | None = None,
) -> PaperSimulation:
    """Simulate ``mech`` for ``duration`` [s] from rest at R0 (default home) under steppers.

    Args:
        mech: The paper's Mechanism or its :class:`~pm_pin.machine.engines.PaperEngine`
            (a machine file runs under :func:`simulate_machine_drive`).
        command: ``command(t) -> (3,)`` commanded slider travels [m].
        drive: The drive of every axis (default :class:`~pm_pin.drive.Drive`).
        dt: Time step [s]; kp, kd: Baumgarte gains (see
            :meth:`pm_pin.chain.dynamics.ChainDynamics.simulate`).

    Returns:
        The simulation, with ``lost_steps`` per axis (a rotor that lagged its
        command by more than 90 electrical degrees at some time): the closed
        chain's :class:`~pm_pin.psus.dynamics.MechanismSimulation`.

    Raises:
        EngineUnsupported: ``mech`` is a machine file's engine.
    """
    from pm_pin.machine.engines import EngineUnsupported, PaperEngine, as_engine

    eng = as_engine(mech)
    if not isinstance(eng, PaperEngine):
        raise EngineUnsupported(
            type(eng).__name__,
            "simulate_drive",
            "it runs the paper's mechanism; "
            "a machine file runs under pm_pin.machine.simulation.simulate_machine_drive",
        )
    drv = Drive() if drive is None else drive
    idx, offset, idx_v = eng.actuated_coordinates()
    na = eng.n_actuated
    lost = np.zeros(na, dtype=bool)
    effort = stepper_effort(command, drv.commanded_force, idx, offset, lost, idx_v)
    start = None if R0 is None else (eng.home_pose()[0], R0)
    res = eng.simulate(
        duration, effort, dt, start, armature=np.full(na, drv.reflected_armature()), kp=kp, kd=kd
    )
    return replace(res, lost_steps=tuple(bool(x) for x in lost))


class TimedTaskPath(Protocol):
    """What a run needs of a plan (e.g. :class:`pm_pin.planning.machine_topp.MachinePlan`,
    a layer above): its path, its duration [s] and s, s', s'' at times [s]."""

    @property
    def path(self) -> TaskPath: ...

    @property
    def duration(self) -> float: ...

    def state(self, t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]: ...


@dataclass(frozen=True)
class MachineDriveRun:
    """A machine plan run under its steppers (:func:`simulate_machine_drive`).

    Attributes:
        result: The chain's simulation (t [s], q, v, efforts, closure drift).
        commanded: Commanded actuator values at ``result.t`` [m or rad], (N, na).
        actual: Actuator values reached [m or rad], (N, na).
        lost_steps: Per actuator, whether its rotor lagged more than one full
            step (90 electrical degrees) at some time.
    """

    result: SimulationResult
    commanded: FloatArray
    actual: FloatArray
    lost_steps: tuple[bool, ...]

    @property
    def lag(self) -> FloatArray:
        """Commanded - actual [m or rad], (N, na)."""
        return self.commanded - self.actual


def simulate_machine_drive(
    machine: Machine,
    plan: TimedTaskPath,
    dt: float = 5e-4,
    settle: float = 0.0,
    kp: float | None = None,
    kd: float | None = None,
) -> MachineDriveRun:
    """Run ``plan`` on ``machine`` from rest at its start under every actuator's stepper.

    The command is the chain's IK of the plan's poses on a grid of step ``dt``
    (the start pose held before, the end pose after), linear in between; each
    actuator follows :meth:`~pm_pin.drive.transmission.AxisDrive.commanded_effort`
    with its reflected armature.

    Args:
        dt: Time step [s] (and the command's grid).
        settle: Time simulated after the plan's end [s].
        kp, kd: Baumgarte gains (see :meth:`pm_pin.chain.dynamics.ChainDynamics.simulate`).
    """
    from pm_pin.machine.engines import ChainEngine

    eng = ChainEngine(machine)
    drives = [a.drive for a in machine.actuators]
    n = max(math.ceil(plan.duration / dt) + 1, 2)
    tt = np.linspace(0.0, plan.duration, n)
    pp = plan.path.evaluate(np.clip(plan.state(tt)[0], 0.0, 1.0))
    Q, ok = eng._solve_q(pp.position, pp.R)
    if not np.all(ok):  # pragma: no cover - a plan's poses were all reached
        raise ValueError(f"the plan's pose at t = {tt[int(np.argmin(ok))]:.4f} s is out of reach")
    cm = machine.cm
    offset = np.asarray(machine._offset, dtype=float)
    target = Q[:, cm._idx_actuated_q] + offset
    cols = range(target.shape[1])

    def command(t: float) -> FloatArray:
        return np.array([np.interp(t, tt, target[:, i]) for i in cols])

    def law(q_cmd: ArrayLike, q: ArrayLike, qd: ArrayLike) -> tuple[FloatArray, NDArray[np.bool_]]:
        rows = zip(drives, *(np.asarray(x, dtype=float) for x in (q_cmd, q, qd)), strict=True)
        out = [d.commanded_effort(c, x, v) for d, c, x, v in rows]
        return np.array([float(f) for f, _ in out]), np.array([bool(b) for _, b in out])

    lost = np.zeros(len(drives), dtype=bool)
    # q and v index the actuated joints differently past a ball joint (4 q, 3 v)
    effort = stepper_effort(command, law, cm._idx_actuated_q, offset, lost, cm.idx_actuated)
    arm = np.array([d.reflected_armature() for d in drives])
    res = eng.dynamics.simulate(
        Q[0], plan.duration + float(settle), effort, dt, armature=arm, kp=kp, kd=kd
    )
    commanded = np.stack([command(float(t)) for t in res.t])
    actual = res.q[:, cm._idx_actuated_q] + offset
    return MachineDriveRun(res, commanded, actual, tuple(bool(x) for x in lost))
