"""A timed trajectory as a LinuxCNC G-code program in A/B/C, and whether the machine keeps up.

:func:`gcode_program` samples a :class:`~pm_pin.planning.TimedPath` (a plan's
timing) every ``segment_s`` seconds and writes one ``G1`` per interval in
inverse-time feed mode (``G93``: ``F`` is the inverse of the move's time in
minutes, ``F = 60 / dt``), so each short straight segment in A/B/C, the
paper's X-Y-Z moving-axes angles [deg], takes the time the plan gives it.
Blending (``G64``, as fast as possible) keeps the machine moving through the
segment ends instead of stopping at each; the segments of a smooth path meet
at small angles, so the corners it cuts are far below a step.

LinuxCNC plans the program in A/B/C and slows it down wherever a segment would
exceed an axis's ``MAX_VELOCITY`` or ``MAX_ACCELERATION`` or the trajectory's
``MAX_LINEAR_VELOCITY``/``ACCELERATION`` (for a rotary-only machine these are
[deg/s] and [deg/s^2]); the step generators clip at ``STEPGEN_MAXVEL`` and
``STEPGEN_MAXACCEL``. :func:`machine_check` lists every limit of a
:class:`~pm_pin.export.linuxcnc.MachineLimits` the program would meet, with the
numbers. The A/B/C limits that ``pm-pin export linuxcnc`` writes are those
that keep any move in the axis box within the joint limits, which a planned
path, using the joints to the full, exceeds: :func:`limits_for_plan` raises
them to what the program needs (with headroom), leaving the joint and step
generator limits alone. Such a configuration runs the program as planned; its
A/B/C limits no longer protect the joints for arbitrary moves.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from pm_pin import validate
from pm_pin._io import atomic_write_text
from pm_pin.export.linuxcnc import MachineLimits
from pm_pin.rotations import euler_xyz

if TYPE_CHECKING:  # pragma: no cover
    from pm_pin.machine.engines import MechanismLike
    from pm_pin.machine.model import Machine
    from pm_pin.planning.machine_topp import MachinePlan
    from pm_pin.planning.timing import TimedPath

FloatArray = NDArray[np.float64]

#: Default segment duration [s].
DEFAULT_SEGMENT_S = 0.01
#: A/B/C acceleration, in units of v_peak / segment time, that lets LinuxCNC's parabolic
#: blends reach each segment's speed (:func:`limits_for_plan`).
BLEND_ACCELERATION_FACTOR = 2.5


@dataclass(frozen=True)
class ProgramSamples:
    """The program's segment ends.

    Attributes:
        t: Times [s], (K + 1,).
        abc_deg: A, B, C [deg], (K + 1, 3).
        travel_mm: Slider travels [mm], (K + 1, 3).
    """

    t: FloatArray
    abc_deg: FloatArray
    travel_mm: FloatArray

    @property
    def segment_velocity(self) -> FloatArray:
        """A/B/C rate on each segment [deg/s], (K, 3)."""
        return np.diff(self.abc_deg, axis=0) / np.diff(self.t)[:, None]


def program_samples(
    timing: TimedPath, mech: MechanismLike, segment_s: float = DEFAULT_SEGMENT_S
) -> ProgramSamples:
    """The segment ends of the program for ``timing``: every ``segment_s`` [s] (rounded to fit)."""
    dt = validate.positive(segment_s, "segment_s", "s")
    n = max(1, math.ceil(timing.duration / dt - 1e-9))
    t = np.linspace(0.0, timing.duration, n + 1)
    R = timing.samples(t)[0].R
    abc = np.degrees(np.unwrap(euler_xyz(R), axis=0))
    return ProgramSamples(t, abc, _travel(mech, R) * 1e3)


def _travel(mech: MechanismLike, R: FloatArray) -> FloatArray:
    """Slider travels [m] (N, 3) of orientations R (N, 3, 3), through the engine."""
    from pm_pin.machine.engines import as_engine

    eng = as_engine(mech)
    return eng.ik_checked(np.broadcast_to(eng.home_pose()[0], (len(R), 3)), R)


def gcode_program(
    timing: TimedPath,
    mech: MechanismLike,
    segment_s: float = DEFAULT_SEGMENT_S,
    title: str | None = None,
) -> str:
    """The G-code text: ``G0`` to the start pose, then timed ``G1`` segments in ``G93``.

    Args:
        timing: The timed path (e.g. ``plan.timing``).
        mech: The mechanism (for the joint travels in the header).
        segment_s: Segment duration [s] (the servo period is 1 ms: keep several of them).
        title: First comment line.
    """
    ps = program_samples(timing, mech, segment_s)
    dt = np.diff(ps.t)
    head = title or f"pm_pin timed path {timing.path.name}"
    lines = [
        f"({_comment(head)})",
        f"(duration {timing.duration:.6f} s in {len(dt)} segments of {dt[0] * 1e3:.3f} ms; "
        "A B C in deg, the X-Y-Z moving-axes angles)",
        "(G93 inverse time: each F is 1 / the segment time in minutes)",
        "G90 G94 G17",
        "G64",
        "G0 " + _abc(ps.abc_deg[0]),
        "G93",
    ]
    for k in range(len(dt)):
        lines.append(f"G1 {_abc(ps.abc_deg[k + 1])} F{60.0 / dt[k]:.6f}")
    lines += ["G94", "M2", ""]
    return "\n".join(lines)


def _abc(v: FloatArray) -> str:
    a = np.round(v, 6) + 0.0  # no "-0.000000"
    return f"A{a[0]:.6f} B{a[1]:.6f} C{a[2]:.6f}"


def _comment(text: str) -> str:
    return text.replace("(", "[").replace(")", "]").replace("\n", " ")


def write_gcode(
    path: str | os.PathLike[str],
    timing: TimedPath,
    mech: MechanismLike,
    segment_s: float = DEFAULT_SEGMENT_S,
) -> Path:
    """Write :func:`gcode_program` to ``path`` atomically; returns the path."""
    text = gcode_program(timing, mech, segment_s)
    p = Path(path)
    atomic_write_text(p, text)
    return p


@dataclass(frozen=True)
class Clip:
    """One machine limit the program would meet.

    Attributes:
        setting: The INI setting, e.g. ``"[AXIS_B] MAX_VELOCITY"``.
        limit: Its value (unit in ``unit``).
        needed: What the program needs.
        unit: Unit of both.
        time_s: When it needs it most [s].
        effect: What LinuxCNC does about it.
    """

    setting: str
    limit: float
    needed: float
    unit: str
    time_s: float
    effect: str

    def __str__(self) -> str:
        return (
            f"{self.setting} = {self.limit:.4g} {self.unit}, the program needs "
            f"{self.needed:.4g} {self.unit} at t = {self.time_s:.3f} s: {self.effect}"
        )


def _peak(values: FloatArray, t: FloatArray) -> tuple[float, float]:
    k = int(np.argmax(values))
    return float(values[k]), float(t[k])


def machine_check(
    timing: TimedPath,
    mech: MechanismLike,
    limits: MachineLimits,
    segment_s: float = DEFAULT_SEGMENT_S,
) -> list[Clip]:
    """Every limit of ``limits`` the program for ``timing`` would meet (empty: it keeps up).

    Velocities are those of the program's segments; accelerations the change
    of segment velocity between neighbours over their mean duration, and at
    least 2 v / dt, what LinuxCNC's parabolic blends need to reach a segment's
    speed v (see :func:`limits_for_plan`); joint speeds and accelerations are
    the plan's own (the sliders' motion).
    """
    ps = program_samples(timing, mech, segment_s)
    dt = np.diff(ps.t)
    vel = ps.segment_velocity  # (K, 3)
    t_seg = ps.t[:-1] + dt / 2
    acc = (
        np.diff(np.vstack([np.zeros(3), vel, np.zeros(3)]), axis=0)
        / np.concatenate([dt[:1], (dt[1:] + dt[:-1]) / 2, dt[-1:]])[:, None]
    )
    t_acc = ps.t
    # a parabolic blend reaches a segment's speed v only with an acceleration limit of 2 v / dt
    blend = 2.0 * np.abs(vel) / dt[:, None]
    acc_need = np.maximum(np.abs(acc), np.vstack([blend, blend[-1:]]))
    slow = "LinuxCNC slows the program down (longer than planned)"
    clips: list[Clip] = []
    lo, hi = np.array(limits.axis_min_deg), np.array(limits.axis_max_deg)
    for k, letter in enumerate("ABC"):
        if ps.abc_deg[:, k].min() < lo[k] or ps.abc_deg[:, k].max() > hi[k]:
            out = np.maximum(lo[k] - ps.abc_deg[:, k], ps.abc_deg[:, k] - hi[k])
            worst, when = _peak(out, ps.t)
            bound = lo[k] if ps.abc_deg[:, k].min() < lo[k] else hi[k]
            clips.append(
                Clip(
                    f"[AXIS_{letter}] {'MIN' if bound == lo[k] else 'MAX'}_LIMIT",
                    float(bound),
                    float(bound - worst if bound == lo[k] else bound + worst),
                    "deg",
                    when,
                    "LinuxCNC refuses the program (outside the soft limits)",
                )
            )
        need, when = _peak(np.abs(vel[:, k]), t_seg)
        if need > limits.axis_max_velocity:
            clips.append(
                Clip(
                    f"[AXIS_{letter}] MAX_VELOCITY",
                    limits.axis_max_velocity,
                    need,
                    "deg/s",
                    when,
                    slow,
                )
            )
        need, when = _peak(acc_need[:, k], t_acc)
        if need > limits.axis_max_acceleration:
            clips.append(
                Clip(
                    f"[AXIS_{letter}] MAX_ACCELERATION",
                    limits.axis_max_acceleration,
                    need,
                    "deg/s^2",
                    when,
                    slow,
                )
            )
    need, when = _peak(np.linalg.norm(vel, axis=1), t_seg)
    if need > limits.axis_max_velocity:
        clips.append(
            Clip("[TRAJ] MAX_LINEAR_VELOCITY", limits.axis_max_velocity, need, "deg/s", when, slow)
        )
    need, when = _peak(np.linalg.norm(acc_need, axis=1), t_acc)
    if need > limits.axis_max_acceleration:
        clips.append(
            Clip(
                "[TRAJ] MAX_LINEAR_ACCELERATION",
                limits.axis_max_acceleration,
                need,
                "deg/s^2",
                when,
                slow,
            )
        )
    # the sliders: the plan's own motion, densely
    tt = np.linspace(0.0, timing.duration, max(2001, 4 * len(ps.t)))
    s_mm = _travel(mech, timing.samples(tt)[0].R) * 1e3
    v_mm = np.gradient(s_mm, tt, axis=0)
    a_mm = np.gradient(v_mm, tt, axis=0)
    for i in range(3):
        jlo, jhi = limits.joint_min_mm[i], limits.joint_max_mm[i]
        if s_mm[:, i].min() < jlo or s_mm[:, i].max() > jhi:
            over = np.maximum(jlo - s_mm[:, i], s_mm[:, i] - jhi)
            worst, when = _peak(over, tt)
            clips.append(
                Clip(
                    f"[JOINT_{i}] MIN_LIMIT/MAX_LIMIT",
                    float(jlo if s_mm[:, i].min() < jlo else jhi),
                    float(s_mm[:, i].min() if s_mm[:, i].min() < jlo else s_mm[:, i].max()),
                    "mm",
                    when,
                    "LinuxCNC refuses the program (a joint outside its soft limits)",
                )
            )
        need, when = _peak(np.abs(v_mm[:, i]), tt)
        for setting, value, effect in (
            (f"[JOINT_{i}] MAX_VELOCITY", limits.joint_max_velocity, "above the joint's rating"),
            (
                f"[JOINT_{i}] STEPGEN_MAXVEL",
                limits.stepgen_max_velocity,
                "the step generator clips it: following error",
            ),
        ):
            if need > value * (1 + 1e-9):
                clips.append(Clip(setting, value, need, "mm/s", when, effect))
        need, when = _peak(np.abs(a_mm[:, i]), tt)
        for setting, value, effect in (
            (
                f"[JOINT_{i}] MAX_ACCELERATION",
                limits.joint_max_acceleration,
                "above the joint's rating",
            ),
            (
                f"[JOINT_{i}] STEPGEN_MAXACCEL",
                limits.stepgen_max_acceleration,
                "the step generator clips it: following error",
            ),
        ):
            if need > value * (1 + 1e-3):
                clips.append(Clip(setting, value, need, "mm/s^2", when, effect))
    return clips


def limits_for_plan(
    timing: TimedPath,
    mech: MechanismLike,
    limits: MachineLimits,
    headroom: float = 1.5,
    segment_s: float = DEFAULT_SEGMENT_S,
) -> MachineLimits:
    """``limits`` with the A/B/C speed and acceleration raised so LinuxCNC runs the program on time.

    Speed: ``headroom`` x the program's fastest segment (A, B, C and their
    vector). Acceleration: the larger of ``headroom`` x the program's and
    ``BLEND_ACCELERATION_FACTOR`` x v_peak / segment time. LinuxCNC blends
    rotary-only segments parabolically (its planner, ``tp.c``, does no tangent
    continuation once A, B or C move) at half the acceleration limit, and a
    blend may use only part of a segment, so a segment reaches its speed only
    when that limit is of order 2 v / dt. The planner uses it only to step
    between neighbouring segments' speeds, a little each time; the joints keep
    the plan's motion. Joint, step generator and position limits are kept: if
    the plan needs more there, :func:`machine_check` still says so.
    """
    k = validate.number(headroom, "headroom", lo=1.0)
    ps = program_samples(timing, mech, segment_s)
    dt = np.diff(ps.t)
    vel = ps.segment_velocity
    acc = (
        np.diff(np.vstack([np.zeros(3), vel, np.zeros(3)]), axis=0)
        / np.concatenate([dt[:1], (dt[1:] + dt[:-1]) / 2, dt[-1:]])[:, None]
    )
    v_need = float(np.max(np.linalg.norm(vel, axis=1)))
    a_need = float(np.max(np.linalg.norm(acc, axis=1)))
    a_blend = BLEND_ACCELERATION_FACTOR * v_need / float(np.min(dt))
    return replace(
        limits,
        axis_max_velocity=max(limits.axis_max_velocity, k * v_need),
        axis_max_acceleration=max(limits.axis_max_acceleration, k * a_need, a_blend),
    )


def machine_gcode_program(
    plan: MachinePlan,
    machine: Machine,
    segment_s: float = DEFAULT_SEGMENT_S,
    title: str | None = None,
) -> str:
    """A machine plan as G-code in the machine's task letters, the format of :func:`gcode_program`.

    ``G0`` to the start, then ``G1`` segments of ``segment_s`` [s] (rounded to fit the
    plan) in ``G93`` inverse time; X Y Z in mm, A B C in deg (R = Rz(C) Ry(B) Rx(A),
    unwrapped along the path), each segment ending on the plan's pose at its time.
    """
    dt = validate.positive(segment_s, "segment_s", "s")
    n = max(1, math.ceil(plan.duration / dt - 1e-9))
    t = np.linspace(0.0, plan.duration, n + 1)
    s = np.clip(plan.state(t)[0], 0.0, 1.0)
    pp = plan.path.evaluate(s)
    task = np.stack([machine.pose_to_task(p, R) for p, R in zip(pp.position, pp.R, strict=True)])
    units = machine.task_units()
    rot = [u == "deg" for u in units]
    if any(rot):
        task[:, rot] = np.unwrap(task[:, rot], axis=0)
    shown = np.where(rot, np.degrees(task), task * 1e3)
    steps = np.diff(t)
    letters = machine.task

    def words(v: FloatArray) -> str:
        a = np.round(v, 6) + 0.0
        return " ".join(f"{k}{x:.6f}" for k, x in zip(letters, a, strict=True))

    head = title or f"pm_pin machine plan {machine.name}: {plan.path.name}"
    unit_text = ", ".join(f"{k} in {u}" for k, u in zip(letters, units, strict=True))
    lines = [
        f"({_comment(head)})",
        f"(duration {plan.duration:.6f} s in {len(steps)} segments of {steps[0] * 1e3:.3f} ms; "
        f"{unit_text})",
        "(G93 inverse time: each F is 1 / the segment time in minutes)",
        "G90 G94 G17",
        "G64",
        "G0 " + words(shown[0]),
        "G93",
    ]
    for k in range(len(steps)):
        lines.append(f"G1 {words(shown[k + 1])} F{60.0 / steps[k]:.6f}")
    lines += ["G94", "M2", ""]
    return "\n".join(lines)
