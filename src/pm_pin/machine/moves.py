"""Motions of a machine's tool frame: paths in task space, timed ones, and CSV files.

A :class:`TaskPath` is geometry: the tool frame's pose at a path parameter
s in [0, 1] with its first and second derivatives per unit s (linear dp, dp_s
[m]; angular w, w_s [rad], world frame), so that along any timing

    velocity = dp s',   acceleration = dp s'' + dp_s s'^2
    omega    = w s',    omega_dot    = w s''  + w_s s'^2

Built-in paths (lengths in m here, mm on the command line), each from home:

- :func:`line`: a straight line by a displacement;
- :func:`circle`: a circle in the XY plane through home (centre at home - r X),
  one turn;
- :func:`helix`: the circle rising by ``pitch`` along Z in its turn;
- :func:`paper_rotation`: the paper's motions, the X-Y-Z moving-axes angles
  ramping together from 0 to the amplitude, the position held.

:meth:`TaskPath.timed` times a path with the smooth (quintic) profile over a
duration, from rest to rest; :func:`load_task_csv` reads a timed task-space
file (``t_s`` and one column per task letter with its unit: ``X_mm``, ``A_deg``,
...), its rates from a cubic spline through the samples (not-a-knot ends).
"""

from __future__ import annotations

import csv
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from pm_pin import validate
from pm_pin.errors import InvalidArgument
from pm_pin.machine.protocol import FloatArray, PoseMotion
from pm_pin.trajectory import PAPER_MOTIONS, from_euler_xyz, ramp


@dataclass(frozen=True)
class PathPoses:
    """A path evaluated at parameters s (N samples; see the module docstring)."""

    s: FloatArray
    position: FloatArray
    R: FloatArray
    dp: FloatArray
    w: FloatArray
    dp_s: FloatArray
    w_s: FloatArray

    def __len__(self) -> int:
        return len(self.s)

    def motion(self, s_dot: ArrayLike, s_ddot: ArrayLike) -> PoseMotion:
        """The pose motion for path speeds s' [1/s] and accelerations s'' [1/s^2], (N,)."""
        sd = np.asarray(s_dot, dtype=float).reshape(-1, 1)
        sdd = np.asarray(s_ddot, dtype=float).reshape(-1, 1)
        return PoseMotion(
            self.position,
            self.R,
            self.dp * sd,
            self.w * sd,
            self.dp * sdd + self.dp_s * sd**2,
            self.w * sdd + self.w_s * sd**2,
        )


@dataclass(frozen=True)
class TaskTrajectory:
    """A timed tool-frame motion: times [s], the pose motion, and a name."""

    t: FloatArray
    poses: PoseMotion
    name: str


class TaskPath:
    """A tool-frame path (module docstring): position [m] and rotation at s in [0, 1].

    Args:
        name: Label.
        start: Position at s = 0 [m], (3,); R0: its rotation.
        kind: ``"line"``, ``"circle"``, ``"helix"`` or ``"rotation"``.
        delta: Line displacement [m] (3,); radius, pitch [m] for circle and helix;
            angles [rad] (3,) of the X-Y-Z moving axes for a rotation.
    """

    def __init__(
        self,
        name: str,
        start: ArrayLike,
        R0: ArrayLike,
        kind: str,
        delta: ArrayLike = (0.0, 0.0, 0.0),
        radius: float = 0.0,
        pitch: float = 0.0,
    ) -> None:
        self.name, self.kind = name, kind
        self.start = np.asarray(start, dtype=float)
        self.R0 = np.asarray(R0, dtype=float)
        self.delta = np.asarray(delta, dtype=float)
        self.radius, self.pitch = float(radius), float(pitch)

    @property
    def moves_position(self) -> bool:
        """Whether the path moves the position (else only the orientation)."""
        return self.kind != "rotation"

    def evaluate(self, s: ArrayLike) -> PathPoses:
        """Poses and their derivatives at ``s`` [-], each in [0, 1]."""
        ss = validate.finite_array(s, "s").reshape(-1)
        if ss.size and (ss.min() < -1e-12 or ss.max() > 1 + 1e-12):
            raise InvalidArgument("s", "must lie in [0, 1]")
        ss = np.clip(ss, 0.0, 1.0)
        n = len(ss)
        zero = np.zeros((n, 3))
        R = np.broadcast_to(self.R0, (n, 3, 3)).copy()
        if self.kind == "line":
            p = self.start + ss[:, None] * self.delta
            return PathPoses(ss, p, R, np.broadcast_to(self.delta, (n, 3)).copy(), zero, zero, zero)
        if self.kind in ("circle", "helix"):
            th = 2.0 * math.pi * ss
            r, k = self.radius, 2.0 * math.pi
            c, si = np.cos(th), np.sin(th)
            rise = self.pitch if self.kind == "helix" else 0.0
            p = self.start + np.column_stack([r * (c - 1.0), r * si, rise * ss])
            dp = np.column_stack([-r * k * si, r * k * c, np.full(n, rise)])
            dps = np.column_stack([-r * k * k * c, -r * k * k * si, np.zeros(n)])
            return PathPoses(ss, p, R, dp, zero, dps, zero)
        # rotation: the paper's angles linear in s, R0 @ Rx Ry Rz
        th = ss[:, None] * self.delta
        tr = from_euler_xyz(ss, th, np.broadcast_to(self.delta, (n, 3)), np.zeros((n, 3)))
        Rw = np.einsum("ij,njk->nik", self.R0, tr.R)
        w = np.einsum("ij,nj->ni", self.R0, tr.omega)
        ws = np.einsum("ij,nj->ni", self.R0, tr.omega_dot)
        p = np.broadcast_to(self.start, (n, 3)).copy()
        return PathPoses(ss, p, Rw, zero, w, zero, ws)

    def timed(self, duration: float, samples: int = 201) -> TaskTrajectory:
        """The path from rest to rest in ``duration`` [s], smooth (quintic) profile."""
        T = validate.positive(duration, "duration", "s")
        n = validate.integer(samples, "samples", lo=2, hi=10_000_000)
        t = np.linspace(0.0, T, n)
        s, sd, sdd = ramp(t, 1.0, T, "smooth")
        return TaskTrajectory(t, self.evaluate(s).motion(sd, sdd), self.name)


def line(start: ArrayLike, R0: ArrayLike, delta: ArrayLike) -> TaskPath:
    """A straight line from ``start`` [m] by ``delta`` [m] (3,), orientation R0 held."""
    d = validate.finite_array(delta, "delta", (3,), "m")
    if float(np.linalg.norm(d)) == 0.0:
        raise InvalidArgument("delta", "must not be zero: the line would not move")
    return TaskPath("line", start, R0, "line", delta=d)


def circle(start: ArrayLike, R0: ArrayLike, radius: float) -> TaskPath:
    """One turn of a circle of ``radius`` [m] in the XY plane through ``start``."""
    r = validate.positive(radius, "radius", "m")
    return TaskPath("circle", start, R0, "circle", radius=r)


def helix(start: ArrayLike, R0: ArrayLike, radius: float, pitch: float) -> TaskPath:
    """The circle rising by ``pitch`` [m] along Z in its one turn."""
    r = validate.positive(radius, "radius", "m")
    h = validate.number(pitch, "pitch", "m")
    return TaskPath("helix", start, R0, "helix", radius=r, pitch=h)


def paper_rotation(
    start: ArrayLike, R0: ArrayLike, name: str = "xyz", amplitude_deg: float = 10.0
) -> TaskPath:
    """The paper's motion ``name`` (x, y, z, xyz) about the home orientation R0."""
    validate.choice(name, "name", PAPER_MOTIONS)
    amp = validate.number(amplitude_deg, "amplitude_deg", "deg", -180.0, 180.0)
    if amp == 0.0:
        raise InvalidArgument("amplitude_deg", "must not be 0: the path would not move")
    mask = np.array([axis in name for axis in "xyz"], dtype=float)
    return TaskPath(f"paper-{name}", start, R0, "rotation", delta=math.radians(amp) * mask)


def _omega_of_rpy(
    a: FloatArray, b: FloatArray, c: FloatArray, d1: FloatArray, d2: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """World angular velocity and acceleration of R = Rz(c) Ry(b) Rx(a) from the angles'
    rates d1 (N, 3) and accelerations d2 (N, 3)."""
    n = len(a)
    ez = np.tile([0.0, 0.0, 1.0], (n, 1))
    ey = np.column_stack([-np.sin(c), np.cos(c), np.zeros(n)])  # Rz(c) e_y
    ex = np.column_stack([np.cos(c) * np.cos(b), np.sin(c) * np.cos(b), -np.sin(b)])  # Rz Ry e_x
    ad, bd, cd = d1[:, 0:1], d1[:, 1:2], d1[:, 2:3]
    w_z = cd * ez
    w_zy = w_z + bd * ey
    omega = w_zy + ad * ex
    omega_dot = (
        d2[:, 2:3] * ez
        + d2[:, 1:2] * ey
        + d2[:, 0:1] * ex
        + bd * np.cross(w_z, ey)
        + ad * np.cross(w_zy, ex)
    )
    return omega, omega_dot


def load_task_csv(
    path: str | os.PathLike[str],
    task: tuple[str, ...],
    rest_position: ArrayLike,
    rest_R: ArrayLike,
) -> TaskTrajectory:
    """A timed task-space motion from a CSV file (module docstring).

    Columns: ``t_s`` and, per task letter, ``X_mm`` .. ``Z_mm`` / ``A_deg`` ..
    ``C_deg`` (A B C: R = Rz(C) Ry(B) Rx(A)); others are ignored. The
    coordinates not in the task stay at ``rest_position`` / ``rest_R``.
    """
    from scipy.interpolate import CubicSpline

    from pm_pin.machine.file import LETTER_UNIT

    p = Path(path)
    try:
        with p.open(newline="", encoding="utf-8") as fh:
            rows = list(csv.DictReader(fh))
    except FileNotFoundError:
        raise InvalidArgument(str(p), "trajectory file not found") from None
    except UnicodeDecodeError:
        raise InvalidArgument(str(p), "is not a UTF-8 text file") from None
    need = ["t_s"] + [f"{k}_{LETTER_UNIT[k]}" for k in task]
    if not rows or any(k not in rows[0] for k in need):
        raise InvalidArgument(str(p), f"needs a CSV header with columns {', '.join(need)}")
    try:
        data = np.array([[float(r[k]) for k in need] for r in rows])
    except (TypeError, ValueError) as exc:
        raise InvalidArgument(str(p), f"has a value that is not a number ({exc})") from None
    if not np.all(np.isfinite(data)):
        row = int(np.argmax(~np.isfinite(data).all(axis=1)))
        raise InvalidArgument(str(p), f"has NaN or infinity in data row {row + 1}")
    t = data[:, 0]
    if len(t) < 4 or np.any(np.diff(t) <= 0):
        raise InvalidArgument(str(p), "needs at least 4 rows with t_s strictly increasing")
    scale = np.array([1e-3 if LETTER_UNIT[k] == "mm" else math.pi / 180 for k in task])
    x = data[:, 1:] * scale
    sp = CubicSpline(t, x, axis=0)
    x1, x2 = sp(t, 1), sp(t, 2)
    n = len(t)
    pos = np.tile(np.asarray(rest_position, dtype=float), (n, 1))
    vel = np.zeros((n, 3))
    acc = np.zeros((n, 3))
    for j, k in enumerate(task):
        if k in "XYZ":
            i = "XYZ".index(k)
            pos[:, i], vel[:, i], acc[:, i] = x[:, j], x1[:, j], x2[:, j]
    R = np.tile(np.asarray(rest_R, dtype=float), (n, 1, 1))
    omega = np.zeros((n, 3))
    omega_dot = np.zeros((n, 3))
    if "A" in task:
        j = task.index("A")
        a, b, c = x[:, j], x[:, j + 1], x[:, j + 2]
        from pm_pin.machine.model import rpy_matrix

        R = np.stack([rpy_matrix(*abc) for abc in zip(a, b, c, strict=True)])
        omega, omega_dot = _omega_of_rpy(a, b, c, x1[:, j : j + 3], x2[:, j : j + 3])
    return TaskTrajectory(t, PoseMotion(pos, R, vel, omega, acc, omega_dot), p.stem or "csv")


#: The built-in move words of ``pm-pin machine size|plan --trajectory``.
MOVE_WORDS = ("line", "circle", "helix", *(f"paper-{m}" for m in PAPER_MOTIONS))


def path_from_word(
    word: str,
    task: tuple[str, ...],
    start: ArrayLike,
    R0: ArrayLike,
    *,
    delta: ArrayLike | None = None,
    radius: float = 0.02,
    pitch: float = 0.01,
    amplitude_deg: float = 10.0,
) -> TaskPath:
    """A built-in path of a machine with task letters ``task``, from its home pose.

    ``line`` moves by ``delta`` [m] (3,) (default 20 mm along the first position
    letter); ``circle`` and ``helix`` need X and Y (helix also Z); ``paper-*``
    needs A B C. A component of ``delta`` along a letter outside the task is refused.
    """
    validate.choice(word, "trajectory", MOVE_WORDS)
    pos = [k for k in task if k in "XYZ"]
    if word.startswith("paper-"):
        if "A" not in task:
            raise InvalidArgument("trajectory", f"{word} rotates the tool: the task has no A B C")
        return paper_rotation(start, R0, word[len("paper-") :], amplitude_deg)
    if not pos:
        raise InvalidArgument(
            "trajectory", f"{word} moves the position: the task {''.join(task)} has no X Y Z"
        )
    if word == "line":
        if delta is None:
            d = np.zeros(3)
            d["XYZ".index(pos[0])] = 0.02
        else:
            d = validate.finite_array(delta, "delta", (3,), "m")
            for i, k in enumerate("XYZ"):
                if d[i] != 0.0 and k not in task:
                    raise InvalidArgument("delta", f"moves {k}, which is not in the task")
        return line(start, R0, d)
    if not {"X", "Y"} <= set(pos):
        raise InvalidArgument("trajectory", f"{word} lies in the XY plane: the task needs X and Y")
    if word == "circle":
        return circle(start, R0, radius)
    if "Z" not in pos:
        raise InvalidArgument("trajectory", "helix rises along Z: the task needs Z")
    return helix(start, R0, radius, pitch)
