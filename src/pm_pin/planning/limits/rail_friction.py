"""Motor torque with the rails' friction added to each slider's force (one limit class).

The paper's sliders run on rails whose friction opposes the motion:
``F_rail = c v + F_c sign(v)`` (:meth:`pm_pin.drive.Drive.rail_friction_force`,
c [N s/m] viscous, F_c [N] Coulomb). :class:`RailFrictionTorque` is the
:class:`~pm_pin.planning.limits.torque.Torque` limit of every axis with that
force added to the load, as :func:`pm_pin.planning.constraints.build_rows` does
for the paper's planner:

- Coulomb: on a grid point where the slider moves in direction d (+1, -1), the
  load's constant part becomes ``F_0 + F_c d``; where it may rest (d = 0) none.
- Viscous: ``c |d1| sqrt(x)`` is not linear in x; it is bounded above by its
  tangent at x0, ``sqrt(x) <= (x + x0) / (2 sqrt(x0))``, on the rows that the
  friction pushes towards their limit (the others keep it out: it only helps
  them). x0 is the previous pass's solution where the state gives one
  (:attr:`~pm_pin.planning.limits.base.Relinearisation.x_tangent`), else the
  tightest speed cap of the grid point.

With both frictions zero its rows are those of :class:`Torque`. The plan's
torque utilisation adds the same force (:meth:`load_force`).
"""

from __future__ import annotations

import numpy as np

from pm_pin import validate
from pm_pin.drive.transmission import AxisDrive
from pm_pin.planning.constraints import _directions
from pm_pin.planning.limits.base import FloatArray, LimitContext, RowBlock
from pm_pin.planning.limits.torque import Torque, torque_pieces


class RailFrictionTorque(Torque):
    """|T(F + F_rail)| <= T_po / safety factor (module docstring); reported as ``"torque"``.

    Args:
        drives: Per axis.
        safety_factor: Required torque ratio.
        max_step_rate: The step generator's top rate [steps/s].
        viscous: Rail viscous friction c [N s/m] (per unit of the joint's rate), >= 0.
        coulomb: Rail Coulomb friction F_c [N], >= 0.
    """

    def __init__(
        self,
        drives: tuple[AxisDrive, ...],
        safety_factor: float,
        max_step_rate: float,
        viscous: float = 0.0,
        coulomb: float = 0.0,
    ) -> None:
        super().__init__(drives, safety_factor, max_step_rate)
        self.viscous = validate.number(viscous, "rail viscous friction", "N s/m", lo=0.0)
        self.coulomb = validate.number(coulomb, "rail Coulomb friction", "N", lo=0.0)

    def load_force(self, effort: FloatArray, rate: FloatArray) -> FloatArray:
        """The joint effort plus the rail friction at ``rate`` [N] (N, na)."""
        return effort + self.viscous * rate + self.coulomb * np.sign(rate)

    def rows(self, ctx: LimitContext) -> tuple[list[RowBlock], FloatArray | None]:
        p, st = ctx.path, ctx.state
        n, na = p.d1.shape
        keep, sf = ctx.keep, self.safety_factor
        cw = self.motor_speed_per_rate(p.d1)
        ad1 = np.abs(p.d1)
        w_cap = cw * np.sqrt(np.minimum(ctx.x_speed, 1e12))
        w_hi = w_cap if st.speed_hi is None else np.minimum(st.speed_hi, w_cap)
        rest = st.rest(n)
        dirs = _directions(p.d1, rest)
        bands_of = [b.band(w_hi[:, i]) for i, b in enumerate(self.bands)]
        cap = np.full((n, na), np.inf)
        if not st.outer:
            for i, bands in enumerate(self.bands):
                with np.errstate(divide="ignore", invalid="ignore"):
                    cap[:, i] = np.where(
                        cw[:, i] > 0,
                        (bands.speed[bands_of[i]] / np.where(cw[:, i] > 0, cw[:, i], 1)) ** 2,
                        np.inf,
                    )
        # the tangent point of the viscous bound: the tightest cap of the grid point
        x_cap = np.minimum(np.min(np.minimum(ctx.x_speed, cap), axis=1), 1e12)
        if st.x_tangent is None:
            x0 = x_cap
        else:
            x0 = np.maximum(np.asarray(st.x_tangent, dtype=float), 1e-6 * x_cap)
        sq0 = np.sqrt(np.maximum(x0, 1e-12))
        out: list[RowBlock] = []
        for i, (d, bands) in enumerate(zip(self.drives, self.bands, strict=True)):
            band = np.zeros_like(bands_of[i]) if st.outer else bands_of[i]
            for j, sgn, sigma, k, extra, drag, G, a, b in torque_pieces(
                d, bands, band, keep, sf, p, i, cw
            ):
                F0 = p.force_0[:, i] + self.coulomb * sgn
                c = sigma * (k * F0 + drag * sgn) + extra - G
                gamma = sigma * sgn * k * self.viscous * ad1[:, i]
                if self.viscous > 0 and sgn != 0.0:
                    up = gamma > 0  # friction pushes this row towards its limit
                    b = b + np.where(up, gamma / (2.0 * sq0), 0.0)
                    c = c + np.where(up, gamma * sq0 / 2.0, 0.0)
                out.append(RowBlock(a / G, b / G, c / G, dirs[:, i, j], self.name, i + 1))
        return out, cap
