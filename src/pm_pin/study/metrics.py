"""The metrics a design study can record: one registry, one function per metric.

Each metric is a function of an :class:`EvalContext` (one candidate design:
its mechanism, its drive and the task) registered under a name that carries
its unit (``tilt_cone_deg``, ``peak_force_N``). The context computes what
several metrics share once (the workspace map, the tilt cone, the sizing runs)
and only when a metric asks for it, so a study that records only the tilt cone
pays for no sizing run.

A new metric is one function in one place::

    @register_metric("time_optimal_duration_s", better="min", needs_trajectories=True,
                     doc="Duration of the time-optimal plan along the task [s]")
    def _time_optimal(ctx: EvalContext) -> float:
        from pm_pin.planning.time_optimal import ...   # the planner of issue 14
        return ...

and every spec, engine, Parquet column and report picks it up.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING, Literal

import numpy as np

from pm_pin.drive.drive import Drive
from pm_pin.machine.engines import MechanismLike, PaperEngine, as_paper_engine
from pm_pin.orientation_workspace import (
    OrientationEvaluator,
    RayLimits,
    WorkspaceMap,
    tilt_cone,
    workspace_map,
)
from pm_pin.orientation_workspace import torsion_limits as _torsion_limits

if TYPE_CHECKING:  # pragma: no cover
    from pm_pin.drive.sizing import SizingReport
    from pm_pin.psus.mechanism import Mechanism
    from pm_pin.study.task import Task

MetricKind = Literal["float", "bool", "str"]
MetricValue = float | bool | str


class EvalContext:
    """One candidate under evaluation; shared intermediate results are computed once, lazily.

    Attributes:
        engine: The candidate's engine (its mechanism, payload of the task applied,
            behind the protocol: :class:`~pm_pin.machine.engines.PaperEngine`).
        task: The task.
        drive: The drive of every axis.
    """

    def __init__(self, mech: MechanismLike, task: Task, drive: Drive) -> None:
        self.engine: PaperEngine = as_paper_engine(mech, "a design study")
        self.task = task
        self.drive = drive

    @property
    def mech(self) -> Mechanism:
        """The candidate's mechanism (the engine's; for metrics of the paper's own)."""
        return self.engine.mech

    @cached_property
    def evaluator(self) -> OrientationEvaluator:
        """The limit checks of the task's workspace settings (the engine's classifier)."""
        return self.engine.orientation_evaluator(self.task.workspace.limits)

    @cached_property
    def workspace_map(self) -> WorkspaceMap:
        """The map over the workspace box at the task's resolution."""
        ws = self.task.workspace
        return workspace_map(
            self.evaluator,
            resolution=math.radians(ws.resolution_deg),
            tilt_range=(math.radians(ws.tilt_box_deg[0]), math.radians(ws.tilt_box_deg[1])),
            torsion_range=(
                math.radians(ws.torsion_box_deg[0]),
                math.radians(ws.torsion_box_deg[1]),
            ),
        )

    @cached_property
    def tilt_cone(self) -> tuple[float, float, RayLimits]:
        """``(cone [rad], azimuth of its minimum [rad], limits of that ray)``, zero torsion."""
        ws = self.task.workspace
        n_azimuth = max(1, round(2.0 * math.pi / math.radians(ws.resolution_deg)))
        return tilt_cone(
            self.evaluator,
            0.0,
            n_azimuth=n_azimuth,
            max_tilt=math.radians(ws.tilt_box_deg[1]),
            step=math.radians(ws.ray_step_deg),
            tol=math.radians(ws.ray_tol_deg),
            azimuth_tol=math.radians(ws.azimuth_tol_deg),
        )

    @cached_property
    def torsion(self) -> tuple[RayLimits, RayLimits]:
        """The (lower, upper) torsion limits at zero tilt, searched over +-180 deg."""
        ws = self.task.workspace
        return _torsion_limits(
            self.evaluator,
            0.0,
            0.0,
            step=math.radians(ws.ray_step_deg),
            tol=math.radians(ws.ray_tol_deg),
        )

    @cached_property
    def task_condition(self) -> np.ndarray:
        """cond(J) at every sample of every task trajectory (NaN where unreachable)."""
        parts = [self.evaluator.codes(tr.R)[2] for tr in self.task.trajectories]
        return np.concatenate(parts) if parts else np.zeros(0)

    @cached_property
    def sizing(self) -> list[SizingReport]:
        """The drive sized along each task trajectory."""
        from pm_pin.machine.sizing import size_drive

        return [size_drive(self.engine, tr, self.drive) for tr in self.task.trajectories]


@dataclass(frozen=True)
class Metric:
    """A registered metric.

    Attributes:
        name: Column name, with the unit (``tilt_cone_deg``).
        fn: ``fn(ctx) -> value``.
        kind: ``"float"``, ``"bool"`` or ``"str"`` (only floats can be objectives).
        better: ``"max"`` or ``"min"`` when one direction is naturally better, else ``None``.
        needs_trajectories: The metric is undefined for a task without trajectories.
        doc: One line for ``pm-pin study`` help and the docs.
    """

    name: str
    fn: Callable[[EvalContext], MetricValue]
    kind: MetricKind
    better: Literal["max", "min"] | None
    needs_trajectories: bool
    doc: str


#: Every metric a study can record, by name.
METRICS: dict[str, Metric] = {}


def register_metric(
    name: str,
    *,
    doc: str,
    kind: MetricKind = "float",
    better: Literal["max", "min"] | None = None,
    needs_trajectories: bool = False,
) -> Callable[[Callable[[EvalContext], MetricValue]], Callable[[EvalContext], MetricValue]]:
    """Decorator: register ``fn(ctx)`` as metric ``name`` (see the module docstring)."""
    if not name.isidentifier():
        raise ValueError(f"metric name must be an identifier, got {name!r}")

    def deco(fn: Callable[[EvalContext], MetricValue]) -> Callable[[EvalContext], MetricValue]:
        METRICS[name] = Metric(name, fn, kind, better, needs_trajectories, doc)
        return fn

    return deco


# ------------------------------------------------------------------ workspace


@register_metric(
    "tilt_cone_deg",
    better="max",
    doc="largest tilt reachable in every azimuth at zero torsion [deg]",
)
def _tilt_cone(ctx: EvalContext) -> float:
    return math.degrees(ctx.tilt_cone[0])


@register_metric("tilt_cone_cause", kind="str", doc="what limits the tilt cone (a Reason label)")
def _tilt_cone_cause(ctx: EvalContext) -> str:
    return ctx.tilt_cone[2].cause(0)


@register_metric("torsion_min_deg", doc="lower torsion limit at zero tilt [deg]")
def _torsion_min(ctx: EvalContext) -> float:
    return math.degrees(float(ctx.torsion[0].limit[0]))


@register_metric("torsion_max_deg", doc="upper torsion limit at zero tilt [deg]")
def _torsion_max(ctx: EvalContext) -> float:
    return math.degrees(float(ctx.torsion[1].limit[0]))


@register_metric(
    "torsion_range_deg", better="max", doc="width of the torsion range at zero tilt [deg]"
)
def _torsion_range(ctx: EvalContext) -> float:
    lower, upper = ctx.torsion
    return math.degrees(float(upper.limit[0] - lower.limit[0]))


@register_metric(
    "gci",
    better="max",
    doc="global conditioning index: Haar-weighted mean of 1/cond(J) over the reachable map",
)
def _gci(ctx: EvalContext) -> float:
    wm = ctx.workspace_map
    return wm.gci() if bool(np.any(wm.reason == 0)) else math.nan


@register_metric(
    "reachable_fraction", better="max", doc="reachable share of the box's SO(3) volume"
)
def _reachable_fraction(ctx: EvalContext) -> float:
    return ctx.workspace_map.reachable_fraction()


def _map_conditions(ctx: EvalContext) -> np.ndarray:
    wm = ctx.workspace_map
    return wm.jacobian_condition[wm.reason == 0].astype(float)


@register_metric("condition_number_min", doc="smallest cond(J) over the reachable map")
def _cond_min(ctx: EvalContext) -> float:
    k = _map_conditions(ctx)
    return float(k.min()) if k.size else math.nan


@register_metric("condition_number_max", better="min", doc="largest cond(J) over the reachable map")
def _cond_max(ctx: EvalContext) -> float:
    k = _map_conditions(ctx)
    return float(k.max()) if k.size else math.nan


@register_metric("home_condition", better="min", doc="cond(J) at the home pose")
def _home_condition(ctx: EvalContext) -> float:
    return float(ctx.evaluator.codes(np.eye(3)[None])[2][0])


# ------------------------------------------------------------------ task


@register_metric(
    "task_condition_max",
    better="min",
    needs_trajectories=True,
    doc="largest cond(J) along the task trajectories",
)
def _task_condition_max(ctx: EvalContext) -> float:
    return float(np.max(ctx.task_condition))


@register_metric(
    "peak_force_N",
    better="min",
    needs_trajectories=True,
    doc="largest slider force along the task, over the axes [N]",
)
def _peak_force(ctx: EvalContext) -> float:
    return max(a.peak_force_N for rep in ctx.sizing for a in rep.axes)


@register_metric(
    "peak_torque_Nm",
    better="min",
    needs_trajectories=True,
    doc="largest motor torque demanded along the task [N m]",
)
def _peak_torque(ctx: EvalContext) -> float:
    return max(a.peak_torque_Nm for rep in ctx.sizing for a in rep.axes)


@register_metric(
    "torque_margin_min",
    better="max",
    needs_trajectories=True,
    doc="smallest torque margin T_available / (safety factor x T) along the task (>= 1 passes)",
)
def _torque_margin(ctx: EvalContext) -> float:
    return min(a.torque_margin for rep in ctx.sizing for a in rep.axes)


@register_metric(
    "step_utilisation_max",
    better="min",
    needs_trajectories=True,
    doc="largest step-generator demand / limit along the task (<= 1 passes)",
)
def _step_use(ctx: EvalContext) -> float:
    return max(a.step_utilisation for rep in ctx.sizing for a in rep.axes)


@register_metric(
    "sizing_passed",
    kind="bool",
    needs_trajectories=True,
    doc="every axis has torque and step-rate margin along every task trajectory",
)
def _sizing_passed(ctx: EvalContext) -> bool:
    return all(rep.passed for rep in ctx.sizing)
