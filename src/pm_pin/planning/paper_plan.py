"""``pm-pin plan`` on the machine path: the paper's plan timed by the planner of any machine.

:func:`plan_paper` takes what :func:`pm_pin.planning.topp.time_optimal` takes and
returns its :class:`~pm_pin.planning.topp.Plan`, but the timing is that of
:func:`pm_pin.planning.machine_topp.plan_machine` on the paper's machine: the
closed form as the machine path's engine
(:class:`~pm_pin.machine.engines.PaperEngine`), and a
:class:`~pm_pin.machine.model.Machine` built from the mechanism's own chain and
the CLI's :class:`~pm_pin.drive.Drive` (:func:`paper_machine`: the same actuators
as ``machines/psus_paper``, with the drive, joint limits and rail friction given).

The adapter then builds the paper's outputs from that timing (x = s'^2 on the
grid): the timed path (:func:`~pm_pin.planning.timing.from_grid`), the slider
coefficients (the machine path's, as a
:class:`~pm_pin.planning.constraints.PathDynamics`), the utilisation and binding
limit per grid point (the paper's models, so the CSV's numbers and names are
today's), the jerk-limited timing (:func:`~pm_pin.planning.jerk.limit_jerk`, on
the optimum) and with them the G-code and the simulation.

What is the paper's own, and why:

- the pose checks (:func:`~pm_pin.planning.feasibility.check_poses`): its rail
  margin and its messages, which the CLI prints; the machine planner then checks
  again, and a refusal of its own is raised as :class:`~pm_pin.errors.InfeasiblePath`;
- ``passes`` counts the machine planner's solver passes (it has no gain bound to
  stop early: 4 where the paper's planner makes 1 on paper-xyz, the same timing);
- ``controllable`` (the plot's bound only) is the controllable set of the machine
  planner's rows re-picked at the plan's speeds.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from pm_pin.drive.drive import Drive
from pm_pin.drive.limits import JointLimits
from pm_pin.drive.transmission import AxisDrive
from pm_pin.errors import InfeasiblePath
from pm_pin.planning.constraints import (
    DEFAULT_GUARD,
    LimitSet,
    PathDynamics,
    PlanLimits,
    plan_limits,
)
from pm_pin.planning.feasibility import DEFAULT_MAX_CONDITION, _xyz_deg
from pm_pin.planning.limits.base import FloatArray
from pm_pin.planning.path import OrientationPath, PathSamples
from pm_pin.planning.topp import Plan, _checked_poses, _plan_on_grid

if TYPE_CHECKING:  # pragma: no cover
    from pm_pin.machine.engines import MechanismLike
    from pm_pin.machine.model import Machine
    from pm_pin.machine.moves import PathPoses
    from pm_pin.planning.machine_topp import MachinePlan


#: The paper planner's stopping rule: a later pass only while it could gain 1e-4 of the
#: duration (:func:`pm_pin.planning.topp.time_optimal`); without it the machine planner
#: makes every pass and finds plans up to that much faster (3e-5 on paper-x, 200 points).
PAPER_MIN_GAIN = 1e-4


class OrientationTaskPath:
    """A paper orientation path as a machine :class:`~pm_pin.machine.moves.TaskPath`:
    the platform centre fixed at ``center`` [m], the rotation that of ``path``."""

    def __init__(self, path: OrientationPath, center: FloatArray) -> None:
        self.orientation = path
        self.name = path.name
        self.center = np.asarray(center, dtype=float)

    def evaluate(self, s: FloatArray) -> PathPoses:
        """Poses and their s-derivatives at ``s`` (no translation)."""
        from pm_pin.machine.moves import PathPoses

        ps = self.orientation.evaluate(np.asarray(s, dtype=float))
        z = np.zeros((len(ps), 3))
        P = np.broadcast_to(self.center, (len(ps), 3)).copy()
        return PathPoses(ps.s, P, ps.R, z, ps.w, z, ps.w_s)


def paper_machine(mech: MechanismLike, drive: Drive, joints: JointLimits | None = None) -> Machine:
    """The paper's machine for ``mech`` and ``drive``: its chain, three slider actuators
    (travel 0 .. rail length [m], offsets as ``machines/psus_paper``), each on an
    :class:`~pm_pin.drive.transmission.AxisDrive` of ``drive`` (its peak current the
    driver's, :attr:`~pm_pin.drive.Drive.phase_current_peak`) and ``joints``' speed and acceleration
    (default: none, i.e. unbounded); built by the engine
    (:meth:`~pm_pin.machine.engines.PaperEngine.as_machine`)."""
    from pm_pin.machine.engines import as_engine

    axis = AxisDrive(
        drive.motor,
        drive.screw,
        drive.microsteps,
        drive.supply_voltage,
        peak_current=drive.phase_current_peak,
    )
    vmax = np.inf if joints is None else joints.max_velocity
    amax = np.inf if joints is None else joints.max_acceleration
    return as_engine(mech).as_machine(axis, float(vmax), float(amax))


def plan_paper(
    mech: MechanismLike,
    path: OrientationPath,
    drive: Drive | None = None,
    *,
    limits: LimitSet = "all",
    grid: int = 400,
    joints: JointLimits | None = None,
    guard: float = DEFAULT_GUARD,
    max_condition: float = DEFAULT_MAX_CONDITION,
    max_jerk: float | None = None,
) -> Plan:
    """The paper's :class:`~pm_pin.planning.topp.Plan` of ``path``, timed by the machine
    planner (module docstring); arguments as :func:`~pm_pin.planning.topp.time_optimal`.

    Raises:
        InfeasiblePath: A pose no timing can run, or a force a motor cannot hold at rest.
    """
    from pm_pin.machine.engines import as_engine
    from pm_pin.machine.protocol import InfeasibleMotion
    from pm_pin.planning.machine_topp import plan_machine

    eng = as_engine(mech)
    lim = plan_limits(drive, limits, joints, guard)
    d = lim.drive
    s, samples = _checked_poses(eng, path, lim, grid, max_condition)
    n = len(s)
    machine = paper_machine(eng, d, lim.joints)
    task_path = OrientationTaskPath(path, eng.home_pose()[0])
    try:
        mp = plan_machine(
            machine,
            task_path,  # type: ignore[arg-type]
            limits=lim.name,  # type: ignore[arg-type]
            grid=n,
            stepgen=d.stepgen,
            safety_factor=d.safety_factor,
            guard=lim.guard,
            max_condition=np.inf,  # the paper's check_poses has run
            engine=eng,  # type: ignore[arg-type]
            rail_viscous=d.rail_viscous,
            rail_coulomb=d.rail_coulomb,
            min_gain=PAPER_MIN_GAIN,
        )
    except InfeasibleMotion as exc:
        k = exc.sample
        detail = str(exc).split(": ", 1)[-1]
        raise InfeasiblePath(float(s[k]), _xyz_deg(samples.R[k]), exc.reason, 0, detail) from None
    return plan_from_machine(eng, path, samples, mp, lim, max_jerk, machine)


def plan_from_machine(
    mech: MechanismLike,
    path: OrientationPath,
    samples: PathSamples,
    mp: MachinePlan,
    lim: PlanLimits,
    max_jerk: float | None,
    machine: Machine,
) -> Plan:
    """The adapter: the paper's :class:`Plan` from a :class:`MachinePlan` ``mp`` of
    ``path`` (module docstring)."""
    from pm_pin.planning.limits import Relinearisation, Torque
    from pm_pin.planning.machine_topp import build, machine_limits
    from pm_pin.planning.toppra_adapter import solve_grid

    ap, s, x = mp.axes, mp.s, mp.x
    pd = PathDynamics(samples, ap.position, ap.d1, ap.d2, ap.force_u, ap.force_x, ap.force_0)
    d = lim.drive
    lims = machine_limits(
        machine, lim.name, d.stepgen, d.safety_factor, d.rail_viscous, d.rail_coulomb
    )
    torque = next(t for t in lims if isinstance(t, Torque))
    speed = torque.motor_speed_per_rate(ap.d1) * np.sqrt(x)[:, None]
    _, upper = solve_grid(build(ap, lims, lim.guard, Relinearisation(speed * 1.01 + 1e-9)), s)
    return _plan_on_grid(mech, path, pd, lim, s, x, upper, mp.passes, max_jerk)
