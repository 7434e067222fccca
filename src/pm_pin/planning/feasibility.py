"""Where a path cannot be run at any speed, said before any timing is sought.

Checked at every grid point, in this order, and reported at the first point
that fails (:class:`~pm_pin.errors.InfeasiblePath` with s, the pose and why):

1. every leg reaches the pose (the closed-form IK);
2. with every limit (``all``): the sliders stay within the joint limits the
   LinuxCNC export writes (the rails less ``rail_margin_mm`` at each end);
3. the pose is not at or near a singularity (type I or II condition number
   above ``max_condition``), and det K keeps its sign along the path (a sign
   change between grid points is a crossing of the type II singularity);
4. (:func:`check_static`) each motor can hold the pose at rest and start
   moving: the torque rows at u = x = 0.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from pm_pin.errors import InfeasiblePath
from pm_pin.planning.constraints import PathDynamics, PlanLimits, Rows
from pm_pin.planning.path import PathSamples
from pm_pin.rotations import euler_xyz

if TYPE_CHECKING:  # pragma: no cover
    from pm_pin.machine.engines import MechanismLike

#: Default largest type I / type II condition number a planned path may reach.
DEFAULT_MAX_CONDITION = 100.0


def _xyz_deg(R: np.ndarray) -> tuple[float, float, float]:
    a = np.round(np.degrees(euler_xyz(R)), 9) + 0.0  # no "-0.000" in messages
    return (float(a[0]), float(a[1]), float(a[2]))


def check_poses(
    mech: MechanismLike,
    samples: PathSamples,
    lim: PlanLimits,
    max_condition: float = DEFAULT_MAX_CONDITION,
) -> None:
    """Raise :class:`~pm_pin.errors.InfeasiblePath` at the first pose no timing can run.

    ``mech``: the paper's Mechanism or an engine (:func:`~pm_pin.machine.engines.as_engine`);
    the poses are the path's orientations about the engine's home position.
    """
    from pm_pin.machine.engines import as_engine

    eng = as_engine(mech)
    R, s = samples.R, samples.s
    P = np.broadcast_to(eng.home_pose()[0], (len(R), 3))
    travel, valid = eng.ik_poses(P, R)
    if not np.all(valid):
        n = int(np.argmin(valid))
        why = eng.why_unreachable(P[n], R[n])
        if why is not None:
            raise InfeasiblePath(
                float(s[n]),
                _xyz_deg(R[n]),
                "unreachable",
                why[0],
                f"{why[1]} (outside the workspace)",
            )
    if lim.joints is not None:
        rail_margin_mm = lim.joints.rail_margin_mm
        margin = rail_margin_mm * 1e-3
        lo, rail = eng.lower + margin, eng.upper  # the rails: travel 0 .. rail length
        low = travel < lo
        high = travel > rail - margin
        bad = low | high
        if np.any(bad):
            n, i = (int(v) for v in np.argwhere(bad)[0])
            side = (
                f"{(lo[i] - travel[n, i]) * 1e3:.3f} mm below its lower joint limit "
                f"{lo[i] * 1e3:g} mm"
                if low[n, i]
                else f"{(travel[n, i] - rail[i] + margin) * 1e3:.3f} mm past its upper joint "
                f"limit {(rail[i] - margin) * 1e3:.3f} mm"
            )
            raise InfeasiblePath(
                float(s[n]),
                _xyz_deg(R[n]),
                "rail_limit",
                i + 1,
                f"slider {i + 1} would sit at {travel[n, i] * 1e3:.3f} mm, {side} (the rail less "
                f"{rail_margin_mm:g} mm at each end, as pm-pin export linuxcnc writes; "
                "--limits drive drops it)",
            )
    rep = eng.leg_conditioning(P, R, travel)
    k1 = np.max(rep.type1, axis=1)
    k2 = rep.type2
    bad = (k1 > max_condition) | (k2 > max_condition) | ~np.isfinite(k1) | ~np.isfinite(k2)
    if np.any(bad):
        n = int(np.argmax(bad))
        if k1[n] > max_condition or not np.isfinite(k1[n]):
            leg = int(np.argmax(rep.type1[n])) + 1
            why = (
                f"type I singularity: rod {leg} nearly perpendicular to its rail (condition "
                f"number {k1[n]:.4g} > {max_condition:g})"
            )
            axis = leg
        else:
            why = (
                f"type II singularity: the platform could turn with the sliders locked "
                f"(condition number {k2[n]:.4g} > {max_condition:g})"
            )
            axis = 0
        raise InfeasiblePath(
            float(s[n]), _xyz_deg(R[n]), "singular", axis, why + "; the forces would not be bounded"
        )
    sign = rep.det_sign
    if np.any(sign != sign[0]):
        n = int(np.argmax(sign != sign[0]))
        raise InfeasiblePath(
            float(s[n]),
            _xyz_deg(R[n]),
            "mode_change",
            0,
            f"det K changes sign between s = {s[n - 1]:.4f} and {s[n]:.4f}: the path crosses "
            "the type II singularity (the mechanism would change assembly mode)",
        )


def check_static(pd: PathDynamics, lim: PlanLimits, rows_at_rest: Rows) -> None:
    """Raise :class:`~pm_pin.errors.InfeasiblePath` where a motor cannot hold the pose at rest.

    ``rows_at_rest``: the rows built with every torque band at zero speed, whose
    parabola is the holding torque (``build_rows(pd, lim, speed_hi=0)``).
    """
    rows = rows_at_rest
    bad = rows.active & (rows.c > 0.0)
    if not np.any(bad):
        return
    n, m = (int(v) for v in np.argwhere(bad)[0])
    R, s = pd.samples.R, pd.samples.s
    i = int(rows.axis[m]) - 1
    drv = lim.drive
    hold = lim.bands.t0[0] * (1.0 - lim.guard) / drv.safety_factor
    need = (rows.c[n, m] + 1.0) * hold
    raise InfeasiblePath(
        float(s[n]),
        _xyz_deg(R[n]),
        "static_torque",
        i + 1,
        f"motor {i + 1} cannot hold the pose even at rest: the slider force "
        f"{pd.force_0[n, i]:.2f} N needs {need:.4f} N m at the motor, more than its standstill "
        f"torque {lim.bands.pullout[0]:.4f} N m (holding torque {drv.motor.holding_torque:g} "
        f"N m, current set as {drv.current_setting}) / safety factor {drv.safety_factor:g} "
        f"(= {hold:.4f} N m with the planner's guard); use a stronger motor, a finer lead, "
        "a lower safety factor or a lighter payload",
    )
