"""Sizing of machine axes, each with its own drive: screw, belt or gear (:class:`AxisDrive`).

The one record of an axis's sizing (:class:`AxisSizing`) and the one per-axis
check (:func:`axis_records`), shared by :func:`size_axes` (any machine, a drive
per axis) and :func:`pm_pin.drive.sizing.size_profile` (the paper's three
sliders on one :class:`~pm_pin.drive.Drive`, rail friction added to the force
first). Per sample, for the joint effort f [N or N m], rate v and acceleration
a of one axis:

    T = transmission torque(f, v) + (J_rotor + J_transmission) * motor acceleration   [N m]
    margin = T_pull-out(motor speed) / (safety factor x |T|)       (its minimum: >= 1 passes)
    step rate = |v| x scale                 (the step generator's limits, with its timing)
    inertia ratio = m_eff (lead / 2 pi)^2 / J_rotor   (lead: travel or joint angle per turn)

with the pull-out torque at the driver's rated current as peak (the
:class:`~pm_pin.drive.Drive` default) and the step generator and safety
factor shared by every axis.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pm_pin._io import write_png
from pm_pin.drive.stepgen import StepGenerator, StepTimingReport, step_timing
from pm_pin.drive.transmission import AxisDrive
from pm_pin.palette import leg_colour, warning_colour

FloatArray = NDArray[np.float64]

#: Default required ratio of available to demanded torque (as :class:`~pm_pin.drive.Drive`).
DEFAULT_SAFETY_FACTOR = 1.5


@dataclass(frozen=True)
class AxisSizing:
    """Sizing of one axis along the motion: the one record of :func:`size_axes` (any
    machine) and of :func:`pm_pin.drive.sizing.size_profile` (the paper's sliders).

    Efforts are in N for a prismatic joint, N m for a revolute one.

    Attributes:
        axis: 1-based (the paper's leg number); joint: its name; kind: ``"prismatic"``
            or ``"revolute"``; effort_unit: ``"N"`` or ``"N_m"``.
        peak_effort, rms_effort: Joint effort |f| peak and RMS [N or N m].
        peak_speed_rpm: Largest motor speed [rev/min].
        peak_torque_Nm: Largest |torque| demanded at the motor [N m].
        worst_torque_Nm: Torque demanded where the margin is smallest [N m].
        available_torque_Nm: Pull-out torque at that sample's speed [N m].
        worst_time_s: When the margin is smallest [s].
        torque_margin: min T_available / (safety factor x |T|) (>= 1 passes).
        peak_step_rate_per_s: Largest step rate [steps/s].
        max_step_rate_per_s: Step generator limit [steps/s].
        step_limit: Which step-generator limit binds first.
        step_utilisation: Demand / limit of that limit (<= 1 passes).
        inertia_ratio: Load inertia reflected to the motor (the effective load at
            home, from the mass matrix on the constraint manifold) over the rotor
            inertia (steppers: keep it under about 10).
        passed: Torque margin >= 1 and step utilisation <= 1.
        binding: The constraint closest to failing, in words.
    """

    axis: int
    joint: str
    kind: str
    effort_unit: str
    peak_effort: float
    rms_effort: float
    peak_speed_rpm: float
    peak_torque_Nm: float
    worst_torque_Nm: float
    available_torque_Nm: float
    worst_time_s: float
    torque_margin: float
    peak_step_rate_per_s: float
    max_step_rate_per_s: float
    step_limit: str
    step_utilisation: float
    inertia_ratio: float
    passed: bool
    binding: str

    @property
    def utilisation(self) -> float:
        """The largest demand / limit of the axis: max(1 / margin, step utilisation)."""
        t = 1.0 / self.torque_margin if self.torque_margin > 0 else math.inf
        return max(t, self.step_utilisation)

    @property
    def peak_force_N(self) -> float:
        """:attr:`peak_effort` by the paper's name (a slider's force [N])."""
        return self.peak_effort

    @property
    def rms_force_N(self) -> float:
        """:attr:`rms_effort` by the paper's name (a slider's force [N])."""
        return self.rms_effort

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready row, the unit in every key: ``peak_effort_N`` or ``peak_effort_N_m``..."""
        row = asdict(self)
        u = row.pop("effort_unit")
        row[f"peak_effort_{u}"] = row.pop("peak_effort")
        row[f"rms_effort_{u}"] = row.pop("rms_effort")
        return row

    def slider_dict(self) -> dict[str, Any]:
        """JSON-ready row of a slider (``pm-pin size``'s keys): ``axis``, ``peak_force_N``,
        ``rms_force_N``, then the shared fields (no joint, kind or unit)."""
        row = asdict(self)
        for k in ("joint", "kind", "effort_unit"):
            del row[k]
        axis = row.pop("axis")
        peak, rms = row.pop("peak_effort"), row.pop("rms_effort")
        return {"axis": axis, "peak_force_N": peak, "rms_force_N": rms, **row}


#: The former name of :class:`AxisSizing` (one record for every axis since issue 24).
AxisCheck = AxisSizing


def axis_records(
    t: FloatArray,
    position: FloatArray,
    rate: FloatArray,
    acceleration: FloatArray,
    effort: FloatArray,
    speed: FloatArray,
    torque: FloatArray,
    available: FloatArray,
    *,
    scales: Sequence[float],
    stepgen: StepGenerator,
    safety_factor: float,
    reflected: Sequence[float],
    rotor_inertia: Sequence[float],
    joints: Sequence[str],
    kinds: Sequence[str],
) -> tuple[list[AxisSizing], list[StepTimingReport]]:
    """The per-axis checks shared by :func:`size_axes` and
    :func:`~pm_pin.drive.sizing.size_profile`, once the motor's side is known.

    Args:
        t: Times [s], (N,).
        position, rate, acceleration: Joint values [m or rad] and their rates, (N, na).
        effort: Joint efforts [N or N m], (N, na), the ones the torque is for.
        speed: Motor speed [rad/s], (N, na).
        torque: Motor torque demanded [N m], (N, na).
        available: Pull-out torque at that speed [N m], (N, na).
        scales: Steps per joint unit [steps/m or steps/rad], per axis.
        stepgen: The step generator.
        safety_factor: Required torque ratio, >= 1.
        reflected: Load inertia reflected to each motor [kg m^2].
        rotor_inertia: Each motor's rotor inertia [kg m^2].
        joints, kinds: Each axis's name and joint kind.

    Returns:
        One :class:`AxisSizing` per axis and each axis's step timing.
    """
    demand = safety_factor * np.abs(torque)
    if not (np.all(np.isfinite(demand)) and np.all(np.isfinite(available))):
        raise ValueError(
            "the torque demand or supply is not finite along the motion: check the "
            "trajectory and drive values"
        )
    with np.errstate(divide="ignore"):
        margin = np.where(demand > 0, available / demand, np.inf)
    axes, timings = [], []
    for i in range(torque.shape[1]):
        k = int(np.argmin(margin[:, i]))
        timing = step_timing(t, position[:, i], scales[i], stepgen, rate[:, i], acceleration[:, i])
        timings.append(timing)
        t_margin = float(margin[k, i])
        rpm = float(np.abs(speed[k, i])) * 60 / (2 * math.pi)
        torque_use = 1.0 / t_margin if t_margin > 0 else math.inf
        if torque_use >= timing.utilisation:
            binding = (
                f"torque at {rpm:.0f} rpm (t = {t[k]:.3f} s): needs {abs(torque[k, i]):.4f} N m "
                f"x {safety_factor:g}, motor gives {available[k, i]:.4f} N m"
            )
        else:
            binding = (
                f"step generator {timing.binding.replace('_', ' ')} "
                f"({timing.utilisation:.0%} of its limit)"
            )
        axes.append(
            AxisSizing(
                axis=i + 1,
                joint=joints[i],
                kind=kinds[i],
                effort_unit="N" if kinds[i] == "prismatic" else "N_m",
                peak_effort=float(np.max(np.abs(effort[:, i]))),
                rms_effort=float(np.sqrt(np.mean(effort[:, i] ** 2))),
                peak_speed_rpm=float(np.max(np.abs(speed[:, i]))) * 60 / (2 * math.pi),
                peak_torque_Nm=float(np.max(np.abs(torque[:, i]))),
                worst_torque_Nm=float(torque[k, i]),
                available_torque_Nm=float(available[k, i]),
                worst_time_s=float(t[k]),
                torque_margin=t_margin,
                peak_step_rate_per_s=timing.peak_step_rate,
                max_step_rate_per_s=timing.max_step_rate,
                step_limit=timing.binding,
                step_utilisation=timing.utilisation,
                inertia_ratio=reflected[i] / rotor_inertia[i],
                passed=bool(t_margin >= 1.0 and timing.utilisation <= 1.0),
                binding=binding,
            )
        )
    return axes, timings


@dataclass
class AxesReport:
    """Per-axis sizing along one motion, with the data for the plot."""

    axes: list[AxisSizing]
    drives: tuple[AxisDrive, ...]
    trajectory: str
    payload_kg: float
    safety_factor: float
    t: FloatArray
    motor_speed: FloatArray  # [rad/s], (N, na)
    motor_torque: FloatArray  # [N m], (N, na)
    step_timing: list[StepTimingReport]

    @property
    def passed(self) -> bool:
        """Every axis passes."""
        return all(a.passed for a in self.axes)

    @property
    def margin(self) -> float:
        """1 / the largest utilisation of any axis (>= 1 passes)."""
        u = max(a.utilisation for a in self.axes)
        return 1.0 / u if u > 0 else math.inf

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary, the unit in every key."""
        axes = []
        for a, d in zip(self.axes, self.drives, strict=True):
            row = a.to_dict()
            row["motor"] = d.motor.name
            row["transmission"] = d.transmission.name
            row["microsteps"] = d.microsteps
            row["supply_voltage_V"] = d.supply_voltage
            axes.append(row)
        return {
            "passed": self.passed,
            "margin": self.margin,
            "trajectory": self.trajectory,
            "payload_kg": self.payload_kg,
            "safety_factor": self.safety_factor,
            "axes": axes,
        }

    def table(self) -> str:
        """One row per axis."""
        lines = [
            f"trajectory {self.trajectory}, payload {self.payload_kg:g} kg, safety factor "
            f"{self.safety_factor:g}",
            f"{'axis':<5}{'joint':<16}{'drive':<34}{'peak':>10}{'rpm':>8}{'T_peak_Nm':>11}"
            f"{'T_avail_Nm':>11}{'margin':>8}{'steps/s':>10}{'step_use':>9}{'J_ratio':>8}  result",
        ]
        for a, d in zip(self.axes, self.drives, strict=True):
            drive = f"{d.motor.name[:21]}/{d.transmission.name[:11]}"
            unit = "N" if a.effort_unit == "N" else "Nm"
            lines.append(
                f"{a.axis:<5}{a.joint[:15]:<16}{drive:<34}{a.peak_effort:>8.2f}{unit:>2}"
                f"{a.peak_speed_rpm:>8.1f}{a.peak_torque_Nm:>11.4f}{a.available_torque_Nm:>11.4f}"
                f"{a.torque_margin:>8.2f}{a.peak_step_rate_per_s:>10.0f}{a.step_utilisation:>9.2f}"
                f"{a.inertia_ratio:>8.2f}  {'PASS' if a.passed else 'FAIL'}: {a.binding}"
            )
        return "\n".join(lines)


def size_axes(
    t: ArrayLike,
    position: ArrayLike,
    rate: ArrayLike,
    acceleration: ArrayLike,
    effort: ArrayLike,
    drives: Sequence[AxisDrive],
    *,
    effective_inertia: ArrayLike = 0.0,
    joints: Sequence[str] | None = None,
    stepgen: StepGenerator | None = None,
    safety_factor: float = DEFAULT_SAFETY_FACTOR,
    trajectory: str = "trajectory",
    payload_kg: float = 0.0,
) -> AxesReport:
    """Check each axis's drive along a motion (module docstring).

    Args:
        t: Times [s], (N,).
        position, rate, acceleration: Joint values [m or rad], rates, accelerations, (N, na).
        effort: Joint efforts [N or N m], (N, na) (inertia of every body inside).
        drives: One :class:`~pm_pin.drive.transmission.AxisDrive` per axis.
        effective_inertia: Per axis, the load inertia at the joint [kg or kg m^2].
        joints: Axis names (default ``axis1``...).
        stepgen: The step generator of every axis (default LinuxCNC-like).
        safety_factor: Required torque ratio, >= 1.
    """
    tt = np.asarray(t, dtype=float)
    pos, v, acc, f = (np.asarray(x, dtype=float) for x in (position, rate, acceleration, effort))
    na = f.shape[1]
    if len(drives) != na:
        raise ValueError(f"{len(drives)} drives for {na} axes")
    if not (math.isfinite(safety_factor) and safety_factor >= 1.0):
        raise ValueError(f"safety factor must be >= 1, got {safety_factor}")
    gen = StepGenerator() if stepgen is None else stepgen
    names = [f"axis{i + 1}" for i in range(na)] if joints is None else list(joints)
    m_eff = np.broadcast_to(np.asarray(effective_inertia, dtype=float), (na,))
    speed = np.empty_like(f)
    torque = np.empty_like(f)
    avail = np.empty_like(f)
    for i, d in enumerate(drives):
        speed[:, i] = d.motor_speed(v[:, i])
        torque[:, i] = d.motor_torque(f[:, i], v[:, i], acc[:, i])
        avail[:, i] = d.pullout_torque(speed[:, i])
    axes, timings = axis_records(
        tt,
        pos,
        v,
        acc,
        f,
        speed,
        torque,
        avail,
        scales=[d.scale for d in drives],
        stepgen=gen,
        safety_factor=safety_factor,
        reflected=[
            float(m_eff[i]) * (d.transmission.lead / (2.0 * math.pi)) ** 2
            for i, d in enumerate(drives)
        ],
        rotor_inertia=[d.motor.rotor_inertia for d in drives],
        joints=names,
        kinds=[d.joint_kind for d in drives],
    )
    return AxesReport(
        axes, tuple(drives), trajectory, payload_kg, safety_factor, tt, speed, torque, timings
    )


def plot_axes(report: AxesReport, path: str | os.PathLike[str]) -> None:
    """A PNG: per axis the demand in the torque-speed plane over its motor's pull-out
    curve (solid) and that curve over the safety factor (dashed), the worst sample starred."""
    from matplotlib.figure import Figure

    na = len(report.axes)
    fig = Figure(figsize=(5 * min(na, 3), 4 * math.ceil(na / 3)))
    axs = np.atleast_1d(fig.subplots(math.ceil(na / 3), min(na, 3))).ravel()
    for i, (a, d) in enumerate(zip(report.axes, report.drives, strict=True)):
        ax = axs[i]
        w = np.abs(report.motor_speed[:, i])
        top = max(float(np.max(w)) * 1.5, 2 * math.pi)
        ws = np.linspace(0.0, top, 300)
        T = d.pullout_torque(ws)
        rpm = 60 / (2 * math.pi)
        ax.plot(ws * rpm, T, "k-", lw=1.5, label=f"{d.motor.name} pull-out")
        ax.plot(ws * rpm, T / report.safety_factor, "k--", lw=1, label="/ safety factor")
        colour = leg_colour(i % 3)
        ax.plot(w * rpm, np.abs(report.motor_torque[:, i]), ".", ms=3, color=colour)
        k = int(np.argmin(np.abs(report.t - a.worst_time_s)))
        ax.plot(
            w[k] * rpm,
            abs(report.motor_torque[k, i]),
            "*",
            ms=12,
            mfc=colour,
            mec=warning_colour() if not a.passed else "k",
        )
        w_step = 2 * math.pi * a.max_step_rate_per_s / (d.motor.full_steps * d.microsteps)
        ax.axvline(w_step * rpm, color="gray", ls=":", lw=1.5, label="step generator limit")
        top = max(top, 1.1 * w_step)
        ax.set_title(
            f"{a.joint} ({d.transmission.name}): {'PASS' if a.passed else 'FAIL'}, "
            f"{a.binding.split(' (')[0].split(':')[0]}",
            fontsize=9,
        )
        ax.set_xlabel("motor speed [rpm]")
        ax.set_ylabel("torque [N m]")
        ax.set_xlim(0, top * rpm)
        ax.set_ylim(
            0, max(float(np.max(T)), float(np.max(np.abs(report.motor_torque[:, i])))) * 1.2
        )
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    for ax in axs[na:]:
        ax.set_visible(False)
    fig.suptitle(f"Sizing along {report.trajectory}")
    fig.tight_layout()
    write_png(fig, path)
