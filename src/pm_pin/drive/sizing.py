"""Will these motors move this platform along this motion, and with what margin?

:func:`size_profile` takes the slider forces and motions along a trajectory (from
the mechanism's dynamics: :func:`pm_pin.machine.sizing.size_drive` does both),
turns each slider's force and motion into motor torque and speed through the
lead screw, and compares them with what the stepper
can give at that speed, with a safety factor, and with the step generator's
limits. Each axis passes or fails with the constraint that binds.

Torque demanded at the motor, per sample (units [N m]):

    T = screw torque for (f + rail friction) at ds/dt      (load, thread, preload, bearings)
      + (J_rotor + J_screw) * 2 pi / l * d2s/dt2            (drive inertia)

The inertia of the slider, rods, platform and payload is already inside the
force f from the dynamics. Margin = T_available(speed) / (safety factor x
|T|), its minimum along the motion; the axis passes when the margin is at
least 1 and the step generator keeps up.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pm_pin import validate
from pm_pin._io import write_png
from pm_pin.drive.axis_sizing import AxisSizing, axis_records
from pm_pin.drive.drive import Drive
from pm_pin.drive.stepgen import StepTimingReport
from pm_pin.errors import InvalidArgument
from pm_pin.palette import leg_colour, warning_colour

if TYPE_CHECKING:  # pragma: no cover
    from pm_pin.chain.dynamics import ForceProfile

FloatArray = NDArray[np.float64]


@dataclass
class SizingReport:
    """Per-axis sizing along one trajectory, with the data for the plot."""

    axes: list[AxisSizing]
    drive: Drive
    trajectory: str
    payload_kg: float
    profile: ForceProfile
    motor_speed: FloatArray  # [rad/s], (N, 3)
    motor_torque: FloatArray  # [N m], (N, 3)
    step_timing: list[StepTimingReport] = field(default_factory=list)  # per axis

    @property
    def passed(self) -> bool:
        """Every axis passes."""
        return all(a.passed for a in self.axes)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary, the unit in every key (N, N m, rpm, steps/s, V, kg)."""
        d = self.drive
        return {
            "passed": self.passed,
            "trajectory": self.trajectory,
            "payload_kg": self.payload_kg,
            "motor": d.motor.name,
            "screw": d.screw.name,
            "microsteps": d.microsteps,
            "supply_voltage_V": d.supply_voltage,
            "safety_factor": d.safety_factor,
            "current_setting": d.current_setting,
            "phase_current_peak_A": d.phase_current_peak,
            "available_torque_from": self.available_torque_from(),
            "steps_per_mm": d.steps_per_mm,
            "screw_self_locking": d.screw.self_locking,
            "screw_efficiency": d.screw.efficiency,
            "axes": [a.slider_dict() for a in self.axes],
        }

    def available_torque_from(self) -> str:
        """In words, where ``available_torque_Nm`` comes from: the current setting it assumes."""
        d = self.drive
        setting = "peak" if d.current_setting == "peak" else "RMS"
        return (
            f"pull-out torque at {d.supply_voltage:g} V with the rated current "
            f"{d.motor.rated_current:g} A set as the driver's {setting} current "
            f"({d.phase_current_peak:.3g} A peak per phase)"
        )

    def table(self) -> str:
        """A human-readable table, one row per axis."""
        d = self.drive
        lines = [
            f"motor {d.motor.name}, screw {d.screw.name} (lead {d.screw.lead * 1e3:g} mm, "
            f"efficiency {d.screw.efficiency:.2f}"
            f"{', self-locking' if d.screw.self_locking else ''}), {d.microsteps} microsteps, "
            f"{d.supply_voltage:g} V, safety factor {d.safety_factor:g}; trajectory "
            f"{self.trajectory}, payload {self.payload_kg:g} kg",
            f"{'axis':<5}{'peak_N':>8}{'rms_N':>8}{'rpm':>8}{'T_peak_Nm':>11}"
            f"{'T_worst_Nm':>11}{'T_avail_Nm':>11}{'margin':>8}{'steps/s':>10}{'step_use':>9}"
            f"{'J_ratio':>8}  result",
            "(T_worst: the demand where the margin is smallest; T_avail: the "
            f"{self.available_torque_from()}, at that speed; "
            "margin = T_avail / (safety factor x |T_worst|))",
        ]
        for a in self.axes:
            lines.append(
                f"{a.axis:<5}{a.peak_force_N:>8.2f}{a.rms_force_N:>8.2f}{a.peak_speed_rpm:>8.1f}"
                f"{a.peak_torque_Nm:>11.4f}{abs(a.worst_torque_Nm):>11.4f}"
                f"{a.available_torque_Nm:>11.4f}{a.torque_margin:>8.2f}"
                f"{a.peak_step_rate_per_s:>10.0f}{a.step_utilisation:>9.2f}"
                f"{a.inertia_ratio:>8.2f}  "
                f"{'PASS' if a.passed else 'FAIL'}: {a.binding}"
            )
        return "\n".join(lines)


#: The fields of a force profile, with their units, in the order they are checked.
_PROFILE_FIELDS = (("t", "s"), ("s", "m"), ("sdot", "m/s"), ("sddot", "m/s^2"), ("force", "N"))


def _check_profile(profile: ForceProfile) -> None:
    """Refuse a profile with a NaN or infinite entry, or times that do not increase,
    naming the field and the sample (:class:`~pm_pin.errors.InvalidArgument`)."""
    n = len(profile.t)
    for name, unit in _PROFILE_FIELDS:
        arr = validate.finite_array(getattr(profile, name), f"profile.{name}", unit=unit)
        if len(arr) != n:
            raise InvalidArgument(f"profile.{name}", f"has {len(arr)} samples, the times have {n}")
    steps = np.diff(np.asarray(profile.t, dtype=float))
    if np.any(steps <= 0.0):
        k = int(np.argmax(steps <= 0.0))
        raise InvalidArgument(
            "profile.t", f"must increase: sample {k + 1} is not after sample {k} [s]"
        )


def size_profile(
    profile: ForceProfile,
    drive: Drive | None = None,
    effective_mass: ArrayLike = 0.0,
    payload_kg: float = 0.0,
) -> SizingReport:
    """Size each axis of a force profile with ``drive``.

    Args:
        profile: Slider forces and motions along the trajectory, without rail
            friction (the drive adds ``rail_viscous`` and ``rail_coulomb``).
        drive: The drive of every axis (default :class:`~pm_pin.drive.Drive`).
        effective_mass: Per axis, the load mass the slider feels [kg] (for the
            inertia ratio), scalar or (n_axes,).
        payload_kg: Payload mass [kg], for the report.
    """
    drv = Drive() if drive is None else drive
    _check_profile(profile)
    n_axes = profile.force.shape[1]
    force = profile.force + drv.rail_friction_force(profile.sdot)
    prof = replace(profile, force=force)
    # the friction is in the force now: the drive adds only screw and inertia terms
    bare = replace(drv, rail_viscous=0.0, rail_coulomb=0.0)
    speed = drv.motor_speed(prof.sdot)
    torque = bare.motor_torque(prof.force, prof.sdot, prof.sddot)
    avail = drv.pullout_torque(speed)
    m_eff = np.broadcast_to(np.asarray(effective_mass, dtype=float), (n_axes,))
    axes, timings = axis_records(
        prof.t,
        prof.s,
        prof.sdot,
        prof.sddot,
        prof.force,
        speed,
        torque,
        avail,
        scales=[drv.steps_per_m] * n_axes,
        stepgen=drv.stepgen,
        safety_factor=drv.safety_factor,
        reflected=[drv.screw.reflected_inertia(float(m_eff[i])) for i in range(n_axes)],
        rotor_inertia=[drv.motor.rotor_inertia] * n_axes,
        joints=[f"slider{i + 1}" for i in range(n_axes)],
        kinds=["prismatic"] * n_axes,
    )
    return SizingReport(axes, drv, prof.name, payload_kg, prof, speed, torque, timings)


def _step_utilisations(r: StepTimingReport) -> dict[str, float]:
    """Demand / limit of each step-generator limit of one axis."""
    gap = r.direction_change_s / r.min_direction_gap_s if r.min_direction_gap_s > 0 else math.inf
    return {
        "step rate": r.peak_step_rate / r.max_step_rate,
        "acceleration": r.peak_accel / r.max_accel if math.isfinite(r.max_accel) else 0.0,
        "direction change": gap,
    }


def plot_sizing(report: SizingReport, path: str | os.PathLike[str]) -> None:
    """Write :func:`sizing_figure` of ``report`` to ``path`` as PNG."""
    write_png(sizing_figure(report), path)


def sizing_figure(report: SizingReport) -> Any:
    """A figure of every limit ``size`` checks, the binding one marked, per axis.

    Left: the torque-speed plane, with the pull-out curve, the same divided by
    the safety factor, the step generator's speed limit (its step rate through
    the screw and microstepping) and each axis's demand, the sample that binds
    it starred. Right: each limit's use per axis, demand / limit (1 = the limit;
    torque: safety factor x |T| / T_available at the worst sample), the binding
    one per axis outlined. The legend of the curves sits under the left
    panel, off the curves.
    """
    from matplotlib.figure import Figure  # no pyplot: the user's backend is left alone

    d = report.drive
    w_step = d.max_motor_speed()
    rpm_step = w_step * 60 / (2 * math.pi)
    w_top = max(float(np.max(np.abs(report.motor_speed))) * 1.5, 1.15 * w_step, 2 * math.pi * 2)
    w = np.linspace(0.0, w_top, 400)
    T = d.pullout_torque(w)
    rpm = w * 60 / (2 * math.pi)
    fig = Figure(figsize=(13, 6))
    ax, ax2 = fig.subplots(1, 2, gridspec_kw={"width_ratios": [3, 2]})
    current = "peak" if d.current_setting == "peak" else "RMS"
    ax.plot(
        rpm,
        T,
        "k-",
        lw=2,
        label=f"{d.motor.name} pull-out at {d.supply_voltage:g} V, rated current as {current}",
    )
    ax.plot(rpm, T / d.safety_factor, "k--", lw=1, label=f"/ safety factor {d.safety_factor:g}")
    ax.axvline(rpm_step, color="gray", ls=":", lw=1.5)
    ax.axvspan(rpm_step, rpm[-1], color="gray", alpha=0.12, lw=0)
    ax.text(
        rpm_step,
        0.02,
        f" step generator: {d.stepgen.max_step_rate:,.0f} steps/s = {rpm_step:.0f} rpm",
        transform=ax.get_xaxis_transform(),
        va="bottom",
        fontsize=8,
        color="dimgray",
    )
    top = max(float(np.max(T)), float(np.max(np.abs(report.motor_torque)))) * 1.3
    demand = np.abs(report.motor_torque)
    small = float(np.max(demand)) < 0.1 * float(np.max(T))
    for i, a in enumerate(report.axes):
        colour = leg_colour(i)
        verdict = "pass" if a.passed else "FAIL"
        speed_rpm = np.abs(report.motor_speed[:, i]) * 60 / (2 * math.pi)
        ax.plot(
            speed_rpm,
            demand[:, i],
            ".",
            ms=3,
            color=colour,
            label=f"axis {i + 1} demand ({verdict}: {a.binding.split(' (')[0]})",
        )
        k = int(np.argmin(np.abs(report.profile.t - a.worst_time_s)))
        timing = report.step_timing[i] if report.step_timing else None
        if timing is not None and a.binding.startswith("step generator"):
            k = int(np.argmax(speed_rpm))  # the step limit binds at the peak speed
        ax.plot(
            speed_rpm[k],
            max(demand[k, i], top * 1e-4 if small else 0.0),
            "*",
            ms=14,
            mfc=colour,
            mec=warning_colour() if not a.passed else "k",
            mew=1.2,
            zorder=5,
        )
    ax.set_xlabel("motor speed [rpm]")
    ax.set_ylabel("torque [N m]")
    ax.set_title(f"Sizing along {report.trajectory} (screw {d.screw.name}); * = binding sample")
    ax.set_xlim(0, rpm[-1])
    if small:  # small demand: a log axis shows it
        ax.set_yscale("log")
        ax.set_ylim(max(float(np.min(demand[demand > 0], initial=top)) / 2, top * 1e-4), top)
    else:
        ax.set_ylim(0, top)
    ax.grid(True, alpha=0.3)
    # under the panel: inside it, any corner covers the pull-out curve or the demand
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=2, frameon=False)

    names = ["torque", "step rate", "acceleration", "direction change"]
    x = np.arange(len(names))
    width = 0.8 / max(len(report.axes), 1)
    for i, a in enumerate(report.axes):
        uses = {"torque": 1.0 / a.torque_margin if a.torque_margin > 0 else math.inf}
        if report.step_timing:
            uses.update(_step_utilisations(report.step_timing[i]))
        vals = np.array([min(uses.get(n, 0.0), 10.0) for n in names])
        binding = "torque" if a.binding.startswith("torque") else a.step_limit.replace("_", " ")
        bars = ax2.bar(x + (i - 1) * width, vals, width, color=leg_colour(i), label=f"axis {i + 1}")
        for n, bar in zip(names, bars, strict=True):
            if n == binding:
                bar.set_edgecolor(warning_colour() if not a.passed else "k")
                bar.set_linewidth(2.0)
    ax2.axhline(1.0, color=warning_colour(), lw=1.2, ls="--")
    ax2.text(len(names) - 0.5, 1.0, "limit", color=warning_colour(), va="bottom", ha="right")
    ax2.set_xticks(x, names, fontsize=8)
    ax2.set_ylabel("demand / limit")
    ax2.set_title("Every limit size checks (outlined: the binding one)", fontsize=10)
    ax2.grid(True, axis="y", alpha=0.3)
    from matplotlib.patches import Patch  # plain swatches: a binding bar's outline is no key

    ax2.legend(
        handles=[
            Patch(color=leg_colour(i), label=f"axis {a.axis}") for i, a in enumerate(report.axes)
        ],
        fontsize=8,
    )
    fig.tight_layout()
    return fig
