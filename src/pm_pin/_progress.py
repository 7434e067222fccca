"""Progress of a long run on stderr: a tqdm bar on a terminal, a heartbeat line elsewhere.

A bar redraws itself with carriage returns, which a log file or a CI job shows
as one line at the end, if at all; so where stderr is not a terminal the run
prints a plain line every :data:`HEARTBEAT_S` seconds instead::

    pm-pin workspace: 1,204,000 / 4,390,200 poses (27.4 %), 10 s elapsed, about 26 s left

and one line when it ends (if it printed any before). ``PM_PIN_HEARTBEAT_S``
in the environment sets the interval [s].
"""

from __future__ import annotations

import os
import sys
import time
from typing import IO, Any

#: Seconds between heartbeat lines when stderr is not a terminal.
HEARTBEAT_S = 10.0


def _seconds(s: float) -> str:
    """A duration in words: ``42 s``, ``3 min 05 s``, ``2 h 07 min``."""
    s = max(0.0, s)
    if s < 60:
        return f"{s:.0f} s"
    if s < 3600:
        return f"{int(s // 60)} min {int(s % 60):02d} s"
    return f"{int(s // 3600)} h {int(s % 3600 // 60):02d} min"


class Heartbeat:
    """Counts work done and prints ``done / total, elapsed, time left`` every ``every_s`` [s].

    Used as :func:`progress` returns it: a context manager with ``update(n)``,
    like a tqdm bar.
    """

    def __init__(
        self,
        total: int,
        label: str,
        unit: str,
        initial: int = 0,
        every_s: float = HEARTBEAT_S,
        stream: IO[str] | None = None,
    ) -> None:
        self.total = int(total)
        self.label = label
        self.unit = unit
        self.n = int(initial)
        self.every_s = float(every_s)
        self.stream = sys.stderr if stream is None else stream
        self._start = time.monotonic()
        self._last = self._start
        self._start_n = self.n
        self.lines = 0

    def line(self) -> str:
        """The status line for now."""
        elapsed = time.monotonic() - self._start
        share = f" ({100.0 * self.n / self.total:.1f} %)" if self.total > 0 else ""
        text = (
            f"pm-pin {self.label}: {self.n:,} / {self.total:,} {self.unit}{share}, "
            f"{_seconds(elapsed)} elapsed"
        )
        done_here = self.n - self._start_n
        if 0 < done_here and self.n < self.total:
            left = elapsed / done_here * (self.total - self.n)
            text += f", about {_seconds(left)} left"
        return text

    def _emit(self) -> None:
        self.stream.write(self.line() + "\n")
        self.stream.flush()
        self.lines += 1
        self._last = time.monotonic()

    def update(self, n: int = 1) -> None:
        """``n`` more done; prints a line if ``every_s`` has passed since the last one."""
        self.n += int(n)
        if time.monotonic() - self._last >= self.every_s:
            self._emit()

    def close(self) -> None:
        """The closing line, if the run printed any before it (a short run stays quiet)."""
        if self.lines:
            self._emit()

    def __enter__(self) -> Heartbeat:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class _Silent:
    def update(self, n: int = 1) -> None:
        pass

    def close(self) -> None:
        pass

    def __enter__(self) -> _Silent:
        return self

    def __exit__(self, *exc: object) -> None:
        pass


def progress(
    total: int,
    label: str,
    unit: str,
    enabled: bool | None = None,
    initial: int = 0,
    stream: IO[str] | None = None,
) -> Any:
    """A progress reporter for ``total`` units of work (``update(n)``; a context manager).

    Args:
        total: Units of work.
        label: The command it reports for (``workspace``, ``study``), after ``pm-pin``.
        unit: What is counted (``poses``, ``designs``).
        enabled: ``False``: nothing; ``True`` or ``None``: a tqdm bar when
            ``stream`` is a terminal, else a :class:`Heartbeat` line every
            :data:`HEARTBEAT_S` seconds (``PM_PIN_HEARTBEAT_S`` overrides it).
        initial: Units already done.
        stream: Where to write (default stderr).
    """
    out = sys.stderr if stream is None else stream
    if enabled is False:
        return _Silent()
    if out.isatty():
        from tqdm import tqdm

        return tqdm(
            total=total,
            initial=initial,
            file=out,
            desc=label,
            unit=f" {unit}",
            smoothing=0.1,
            dynamic_ncols=True,
        )
    every = HEARTBEAT_S
    env = os.environ.get("PM_PIN_HEARTBEAT_S")
    if env:
        try:
            every = max(0.0, float(env))
        except ValueError:
            pass  # a malformed setting keeps the default
    return Heartbeat(total, label, unit, initial, every, out)
