"""Orientation workspace of any machine: tilt cone, torsion range, SO(3)-weighted maps.

The searches need only a classifier of orientations
(:class:`~pm_pin.orientation_workspace.protocol.OrientationEvaluator`: cause code,
limiting leg or actuator, condition number), so they run on the paper's closed form
(:class:`pm_pin.psus.workspace.LimitEvaluator`) and on any machine file whose task has
A B C (:class:`pm_pin.machine.orientations.ChainOrientationEvaluator`) alike:

- :mod:`~pm_pin.orientation_workspace.protocol`: the protocol, :func:`as_evaluator`;
- :mod:`~pm_pin.orientation_workspace.rays`: limits along tilt and torsion rays,
  refined by bisection, and the tilt cone;
- :mod:`~pm_pin.orientation_workspace.maps`: grids in tilt-and-torsion angles and
  their SO(3)-weighted statistics (reachable fraction, GCI);
- :mod:`~pm_pin.orientation_workspace.summary`: :func:`workspace_summary`;
- :mod:`~pm_pin.orientation_workspace.plot`: :func:`plot_workspace`.

:mod:`pm_pin.psus.workspace` re-exports all of it with the paper's classifier.
"""

from pm_pin.orientation_workspace.maps import (
    MapDigest,
    MapStats,
    ScanEstimate,
    WorkspaceMap,
    estimate_scan,
    map_digest,
    workspace_map,
)
from pm_pin.orientation_workspace.plot import plot_workspace
from pm_pin.orientation_workspace.protocol import (
    BOX_EDGE,
    CHUNK,
    OrientationEvaluator,
    as_evaluator,
    cause_label,
)
from pm_pin.orientation_workspace.rays import (
    RayLimits,
    ray_limits,
    tilt_cone,
    tilt_limits,
    torsion_limits,
)
from pm_pin.orientation_workspace.summary import WorkspaceSummary, workspace_summary

__all__ = [
    "BOX_EDGE",
    "CHUNK",
    "MapDigest",
    "MapStats",
    "OrientationEvaluator",
    "RayLimits",
    "ScanEstimate",
    "WorkspaceMap",
    "WorkspaceSummary",
    "as_evaluator",
    "cause_label",
    "estimate_scan",
    "map_digest",
    "plot_workspace",
    "ray_limits",
    "tilt_cone",
    "tilt_limits",
    "torsion_limits",
    "workspace_map",
    "workspace_summary",
]
