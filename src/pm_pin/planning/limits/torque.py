"""Motor torque under the pull-out curve, per axis, through its transmission.

Per axis with drive (motor, transmission; rotor and transmission inertia J):

    T = k F + J (2 pi / lead) a (+ drag against the motion),   |T| <= T_po(w) / safety factor

with k = lead / (2 pi eta) where the motor drives the load and lead eta' / (2 pi)
where the load back-drives it (eta' the screw's back-drive efficiency, the
belt's or gear's efficiency), lead the travel or joint angle per motor turn.
The pull-out torque is replaced by the parabola of the speed band each grid
point is given (:mod:`pm_pin.planning.envelope`), and the band's top speed is
imposed as an x cap. The direction pieces are those of
:func:`pm_pin.planning.constraints.build_rows` (both branches where the motion
drives, the back-driving one where it brakes; every direction where the axis
may turn or rest between grid points).
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np
from numpy.typing import NDArray

from pm_pin.drive.screw import LeadScrew
from pm_pin.drive.transmission import AxisDrive
from pm_pin.planning.constraints import _directions
from pm_pin.planning.envelope import TorqueBands, _cached_bands
from pm_pin.planning.limits.base import AxisPath, FloatArray, Limit, LimitContext, RowBlock


def top_motor_speed(drive: AxisDrive, max_step_rate: float) -> float:
    """Motor speed at the step generator's top rate [rad/s]."""
    return 2.0 * math.pi * max_step_rate / (drive.motor.full_steps * drive.microsteps)


def coefficients(drive: AxisDrive) -> tuple[float, float, float, float]:
    """(k driving, k back-driven, drag torque [N m], inertia per joint acceleration)."""
    tr = drive.transmission
    back = tr.backdrive_efficiency if isinstance(tr, LeadScrew) else tr.efficiency
    drag = tr.preload_torque + tr.bearing_torque if isinstance(tr, LeadScrew) else 0.0
    kp = tr.lead / (2.0 * math.pi * tr.efficiency)
    km = tr.lead * back / (2.0 * math.pi)
    inertia = (drive.motor.rotor_inertia + tr.inertia) * 2.0 * math.pi / tr.lead
    return kp, km, drag, inertia


def torque_pieces(
    d: AxisDrive,
    bands: TorqueBands,
    band: NDArray[np.intp],
    keep: float,
    sf: float,
    p: AxisPath,
    i: int,
    cw: FloatArray,
) -> Iterator[tuple[int, float, float, float, float, float, FloatArray, FloatArray, FloatArray]]:
    """The pieces of axis ``i``'s torque rows (module docstring): for each direction ``j``
    of sign ``sgn`` (+1, -1, 0: at rest) and each of its pieces (sign ``sigma``, screw
    factor ``k`` driving or back-driven, torque ``extra`` [N m]), with the axis's ``drag``
    [N m], its available torque ``G`` [N m] (the band's holding torque times the limits'
    ``keep`` over the safety factor ``sf``) and the row's ``a``, ``b`` (its x coefficient with
    the speed term: ``cw`` [rad/s per unit path rate] the motor speed per path rate).
    The constant term is the caller's (rail friction adds its own)."""
    G = bands.t0[band] * keep / sf
    K = bands.k[band] * keep / sf
    kp, km, drag, inertia = coefficients(d)
    Lu, Lx = inertia * p.d1[:, i], inertia * p.d2[:, i]
    wx = K * cw[:, i] ** 2
    for j, sgn in enumerate((1.0, -1.0, 0.0)):
        if sgn == 0.0:
            pieces = [(1.0, kp, drag), (-1.0, kp, drag)]
        else:
            pieces = [(sgn, kp, 0.0), (sgn, km, 0.0), (-sgn, km, 0.0)]
        for sigma, k, extra in pieces:
            a = sigma * (k * p.force_u[:, i] + Lu)
            b = sigma * (k * p.force_x[:, i] + Lx) + wx
            yield j, sgn, sigma, k, extra, drag, G, a, b


class Torque(Limit):
    """|T| <= T_po / safety factor (module docstring).

    Args:
        drives: Per axis.
        safety_factor: Required torque ratio.
        max_step_rate: The step generator's top rate [steps/s]: the bands reach its speed.
    """

    name = "torque"
    speed_limit = False

    def __init__(self, drives: tuple[AxisDrive, ...], safety_factor: float, max_step_rate: float):
        self.drives, self.safety_factor = drives, safety_factor
        self.bands: list[TorqueBands] = [
            _cached_bands(
                d.motor,
                d.supply_voltage,
                d.phase_current_peak,
                top_motor_speed(d, max_step_rate),
                801,
            )
            for d in drives
        ]

    def motor_speed_per_rate(self, d1: FloatArray) -> FloatArray:
        """Motor speed per sqrt(x), (N, na) [rad]."""
        lead = np.array([d.transmission.lead for d in self.drives])
        return 2.0 * math.pi * np.abs(d1) / lead

    def band_index(self, ctx: LimitContext) -> NDArray[np.intp]:
        """Per grid point and axis (N, na), the speed band whose parabola the rows take:
        the smallest holding the pass's speed (capped by the x caps), band 0 (the
        holding torque) in the outer solve."""
        p, st = ctx.path, ctx.state
        cw = self.motor_speed_per_rate(p.d1)
        w_cap = cw * np.sqrt(np.minimum(ctx.x_speed, 1e12))
        w_hi = w_cap if st.speed_hi is None else np.minimum(st.speed_hi, w_cap)
        band = np.stack([b.band(w_hi[:, i]) for i, b in enumerate(self.bands)], axis=1)
        return np.zeros_like(band) if st.outer else band

    def rows(self, ctx: LimitContext) -> tuple[list[RowBlock], FloatArray | None]:
        p, st = ctx.path, ctx.state
        n, na = p.d1.shape
        keep, sf = ctx.keep, self.safety_factor
        cw = self.motor_speed_per_rate(p.d1)
        rest = st.rest(n)
        dirs = _directions(p.d1, rest)
        out: list[RowBlock] = []
        cap = np.full((n, na), np.inf)
        bands_of = self.band_index(ctx)
        for i, (d, bands) in enumerate(zip(self.drives, self.bands, strict=True)):
            band = bands_of[:, i]
            if not st.outer:
                with np.errstate(divide="ignore", invalid="ignore"):
                    cap[:, i] = np.where(
                        cw[:, i] > 0,
                        (bands.speed[band] / np.where(cw[:, i] > 0, cw[:, i], 1)) ** 2,
                        np.inf,
                    )
            for j, sgn, sigma, k, extra, drag, G, a, b in torque_pieces(
                d, bands, band, keep, sf, p, i, cw
            ):
                c = sigma * k * p.force_0[:, i] + sigma * drag * sgn + extra - G
                out.append(RowBlock(a / G, b / G, c / G, dirs[:, i, j], self.name, i + 1))
        return out, cap
