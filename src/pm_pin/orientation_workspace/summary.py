"""The workspace in a few numbers: tilt cone, torsion range, GCI, reachable fraction."""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pm_pin import validate
from pm_pin.orientation_workspace.maps import MapDigest, map_digest
from pm_pin.orientation_workspace.protocol import as_evaluator
from pm_pin.orientation_workspace.rays import RayLimits, tilt_cone, tilt_limits, torsion_limits

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int8]


class WorkspaceSummary(dict[str, Any]):
    """The JSON-ready summary of :func:`workspace_summary` (a plain ``dict`` for ``json``).

    It also carries the data behind it, for :func:`plot_workspace`, as attributes
    that ``json.dumps`` does not see:

    Attributes:
        digest: The :class:`~pm_pin.orientation_workspace.maps.MapDigest` of the box's grid.
        boundary_azimuth: Azimuths [rad] of the refined tilt boundary at zero torsion.
        boundary: Its :class:`RayLimits`.
        torsion_rays: The (lower, upper) :class:`RayLimits` of the torsion range at zero tilt.
    """

    digest: MapDigest
    boundary_azimuth: FloatArray
    boundary: RayLimits
    torsion_rays: tuple[RayLimits, RayLimits]


def _leg(leg: int) -> int | None:
    """Leg (actuator) 1..n, or None where none limits alone (a type II singularity, the box
    edge)."""
    return leg if leg > 0 else None


def _r4(x: float) -> float:
    return round(float(x), 4)


def workspace_summary(
    mech: Any,
    resolution_deg: float = 1.0,
    limits: Any = None,
    tilt_box_deg: tuple[float, float] = (0.0, 90.0),
    torsion_box_deg: tuple[float, float] = (-90.0, 90.0),
    progress: bool = False,
    max_bytes: int | None = None,
    ray_step_deg: float = 0.25,
) -> WorkspaceSummary:
    """How far the platform tilts and turns, where it is limited and by what.

    Args:
        mech: The paper's mechanism (its limits ``limits``, default
            :class:`~pm_pin.psus.workspace.WorkspaceLimits`), or any
            :class:`~pm_pin.orientation_workspace.protocol.OrientationEvaluator`
            (``limits`` then ignored; :func:`~pm_pin.orientation_workspace.protocol.as_evaluator`).
        resolution_deg: Grid step of the workspace map [deg] (also the azimuth
            step of the tilt-cone scan before its refinement).
        limits: The limits of the evaluator that ``mech`` builds.
        tilt_box_deg: Tilt range of the map [deg] (its upper end bounds the tilt searches).
        torsion_box_deg: Torsion range of the map [deg].
        progress: Report progress on stderr: a tqdm bar on a terminal, else a heartbeat
            line every 10 s (:func:`pm_pin._progress.progress`).
        max_bytes: Memory budget [bytes] of the grid scan: the grid's statistics are
            streamed (:func:`~pm_pin.orientation_workspace.maps.map_digest`), so memory grows
            with the square of 1 / resolution; past the budget the call is refused
            with the estimate.
        ray_step_deg: Scan step of the tilt and torsion rays before their bisection [deg]
            (0.25; a failing sliver thinner than this can be missed).

    Returns:
        A :class:`WorkspaceSummary` (a dict) with, among others:
        ``tilt_cone_deg`` (the largest tilt reachable in every azimuth at zero
        torsion, bisected to 1e-7 rad), ``tilt_cone_cause`` (a cause label of the
        evaluator, or ``"box_edge"``), ``torsion_range_deg`` ([lo, hi] at zero tilt,
        searched over +-180 deg), ``torsion_limit_causes``, ``tilt_cone_leg`` and
        ``torsion_limit_legs`` (leg or actuator 1..n, or None where none limits
        alone: a type II singularity or the box edge),
        ``gci`` (Haar-weighted
        mean of 1 / cond(J) over the reachable grid poses), ``reachable_fraction``
        (reachable share of the box's SO(3) volume), ``reachable_fraction_unweighted``
        (share of grid poses), ``unreachable_causes`` (share of the box's volume
        per limiting reason) and the ``limits`` used.
    """
    t0 = time.perf_counter()
    ev = as_evaluator(mech, limits)
    step = math.radians(validate.positive(ray_step_deg, "ray_step_deg", "deg"))
    res = math.radians(validate.positive(resolution_deg, "resolution_deg", "deg"))
    tilt_box = (math.radians(tilt_box_deg[0]), math.radians(tilt_box_deg[1]))
    torsion_box = (math.radians(torsion_box_deg[0]), math.radians(torsion_box_deg[1]))
    wm = map_digest(
        ev,
        resolution=res,
        tilt_range=tilt_box,
        torsion_range=torsion_box,
        progress=progress,
        max_bytes=max_bytes,
    )
    max_tilt = tilt_box[1]
    boundary = tilt_limits(ev, wm.azimuth, 0.0, max_tilt=max_tilt, step=step)
    cone, cone_az, at = tilt_cone(ev, 0.0, n_azimuth=wm.azimuth.size, max_tilt=max_tilt, step=step)
    lower, upper = torsion_limits(ev, 0.0, 0.0, step=step)
    stats = wm.stats
    reachable = stats.n_reachable > 0
    imax = int(np.argmax(boundary.limit))
    causes = {k: round(v, 6) for k, v in stats.cause_fractions().items() if k != "ok" and v > 0.0}
    out = WorkspaceSummary(
        {
            "tilt_cone_deg": _r4(math.degrees(cone)),
            "tilt_cone_cause": at.cause(0),
            "tilt_cone_leg": _leg(int(at.leg[0])),
            "tilt_cone_azimuth_deg": _r4(math.degrees(cone_az)),
            "max_tilt_deg": _r4(math.degrees(boundary.limit[imax])),
            "max_tilt_azimuth_deg": _r4(math.degrees(wm.azimuth[imax])),
            "torsion_range_deg": [
                _r4(math.degrees(lower.limit[0])),
                _r4(math.degrees(upper.limit[0])),
            ],
            "torsion_limit_causes": [lower.cause(0), upper.cause(0)],
            "torsion_limit_legs": [_leg(int(lower.leg[0])), _leg(int(upper.leg[0]))],
            "gci": _r4(stats.gci()) if reachable else None,
            "gci_weighting": "sin(tilt)",
            "reachable_fraction": _r4(stats.reachable_fraction()),
            "reachable_fraction_unweighted": _r4(stats.reachable_fraction(weighted=False)),
            "condition_number_min": _r4(stats.kappa_min) if reachable else None,
            "condition_number_max": _r4(stats.kappa_max) if reachable else None,
            "unreachable_causes": causes,
            "box": {
                "azimuth_deg": [0.0, 360.0],
                "tilt_deg": [float(tilt_box_deg[0]), float(tilt_box_deg[1])],
                "torsion_deg": [float(torsion_box_deg[0]), float(torsion_box_deg[1])],
                "resolution_deg": float(resolution_deg),
                "n_poses": wm.n_poses,
            },
            "limits": ev.limits_report(),
            "map_elapsed_s": round(wm.elapsed, 3),
            "elapsed_s": round(time.perf_counter() - t0, 3),
        }
    )
    out.digest = wm
    out.boundary_azimuth = wm.azimuth
    out.boundary = boundary
    out.torsion_rays = (lower, upper)
    return out
