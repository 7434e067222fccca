"""Workspace maps and their SO(3)-weighted statistics: :mod:`pm_pin.orientation_workspace.maps`,
re-exported (a ``Mechanism`` builds the paper's :class:`~pm_pin.psus.workspace.LimitEvaluator`)."""

from pm_pin.orientation_workspace.maps import (
    DEFAULT_MAX_BYTES,
    ESTIMATED_POSES_PER_S,
    MAX_RESOLUTION_DEG,
    MapDigest,
    MapStats,
    ScanEstimate,
    WorkspaceMap,
    estimate_scan,
    map_digest,
    workspace_map,
)

__all__ = [
    "DEFAULT_MAX_BYTES",
    "ESTIMATED_POSES_PER_S",
    "MAX_RESOLUTION_DEG",
    "MapDigest",
    "MapStats",
    "ScanEstimate",
    "WorkspaceMap",
    "estimate_scan",
    "map_digest",
    "workspace_map",
]
