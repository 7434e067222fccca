"""Limits along tilt and torsion rays: :mod:`pm_pin.orientation_workspace.rays`, re-exported
(a ``Mechanism`` builds the paper's :class:`~pm_pin.psus.workspace.LimitEvaluator`)."""

from pm_pin.orientation_workspace.rays import (
    PoseFn,
    RayLimits,
    _tilt_torsion_fast,
    _tt_entries,
    ray_limits,
    tilt_cone,
    tilt_limits,
    torsion_limits,
)

__all__ = [
    "PoseFn",
    "RayLimits",
    "_tilt_torsion_fast",
    "_tt_entries",
    "ray_limits",
    "tilt_cone",
    "tilt_limits",
    "torsion_limits",
]
