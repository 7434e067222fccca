"""Headless LinuxCNC driver: runs a JSON plan of MDI commands and programs, writes JSON results.

This script is the ``[DISPLAY] DISPLAY`` program of a headless LinuxCNC run.
The ``linuxcnc`` script starts it as ``prog -ini FILE`` and shuts LinuxCNC
down when it exits. It runs under Debian's ``/usr/bin/python3``, whose
``linuxcnc`` and ``hal`` modules talk to the running controller, so it uses
the standard library only and never imports pm_pin (or numpy).

Environment:
    PM_PIN_LCNC_PLAN: Path of the plan (JSON, below).
    PM_PIN_LCNC_RESULT: Path the results are written to (JSON, atomically).

Plan::

    {"timeout_s": 20,                       # per wait
     "pins": ["pmpinkins.fk-iterations"],   # HAL pins read at every snapshot
     "steps": [{"mdi": "G0 A5 B-3 C2"},
               {"program": "/abs/path/prog.ngc", "every": 1}]}

It puts the machine out of E-stop, turns it on, homes all joints, then runs
the steps in MDI (``mdi``) or AUTO (``program``) mode, waiting for each to
finish and for the joints to settle, and takes a snapshot after each. A step
that LinuxCNC refuses is recorded with its errors and the run continues (after
an abort).

Positions come from one servo cycle. The configuration must load the sampler
of :func:`sampler_hal_source` (a ``sampler`` FIFO in the servo thread, after
motion): every servo cycle it records the A/B/C commands, the joint commands,
the joint feedback and following errors, and the joints and pose of the
kinematics component's last forward kinematics call (motion's feedback pose),
tagged with a mark this driver sets. A reader thread drains the FIFO with
full double precision (``halsampler`` prints 6 decimals). A snapshot's
positions are the last row of a short window at rest; a program step keeps
every ``every``-th row of the whole run (``rows``, fields in ``ROW_FIELDS``
order). LinuxCNC's status channel (``linuxcnc.stat``) is read only for states,
never for positions: its axis and joint feedback can come from different
cycles on a busy host.
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
import threading
import time
import traceback
from typing import Any

#: What the sampler records every servo cycle, in column order: a row field, its
#: HAL pins (``{comp}``: the kinematics component) and the sampler type.
SAMPLED: list[tuple[str, list[str], str]] = [
    ("axis_cmd_deg", [f"axis.{a}.pos-cmd" for a in "abc"], "f"),
    ("joint_cmd_mm", [f"joint.{i}.pos-cmd" for i in range(3)], "f"),
    ("joint_fb_mm", [f"joint.{i}.pos-fb" for i in range(3)], "f"),
    ("ferror_mm", [f"joint.{i}.f-error" for i in range(3)], "f"),
    ("fk_joint_mm", [f"{{comp}}.fk-joint-{i}" for i in range(3)], "f"),
    ("axis_fb_deg", [f"{{comp}}.fk-{a}" for a in "abc"], "f"),
    ("fk_failed", ["{comp}.fk-failed"], "b"),
]
#: A row as the driver writes it: the sampler's sample number (one a servo
#: cycle), then the sampled fields; (name, width).
ROW_FIELDS: list[tuple[str, int]] = [("cycle", 1)] + [(n, len(p)) for n, p, _ in SAMPLED]
#: The mark column (s32, last) and the signal the driver's mark pin joins.
MARK_SIGNAL = "pm-pin-mark"
#: Rows the FIFO holds (16 s at a 1 ms servo period) while the reader is held up.
SAMPLER_DEPTH = 16384


def sampler_hal_source(comp: str, depth: int = SAMPLER_DEPTH) -> str:
    """HAL text of the sampler this driver reads (a further ``HALFILE``).

    Args:
        comp: Name of the kinematics component (``[KINS] KINEMATICS``).
        depth: FIFO depth [rows, one a servo cycle].
    """
    cfg = "".join(kind * len(pins) for _, pins, kind in SAMPLED) + "s"
    lines = [
        "# Every servo cycle, after motion: commands and feedback of that one cycle.",
        f"loadrt sampler depth={int(depth)} cfg={cfg}",
        "addf sampler.0 servo-thread",
    ]
    col = 0
    for _, pins, _ in SAMPLED:
        for pin in pins:
            name = pin.format(comp=comp)
            lines.append(f"net pm-pin-rec-{col} {name} => sampler.0.pin.{col}")
            col += 1
    lines.append(f"net {MARK_SIGNAL} => sampler.0.pin.{col}")
    return "\n".join(lines) + "\n"


def _write_json(path: str, data: dict[str, Any]) -> None:
    folder = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=".lcnc-result.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as fh:
            json.dump(data, fh, indent=1)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


class Recorder:
    """Reads the sampler's FIFO in a thread; keeps the rows of the marked windows."""

    def __init__(self, hal: Any, comp: Any, mark_pin: str) -> None:
        cfg = "".join(kind * len(pins) for _, pins, kind in SAMPLED) + "s"
        self.stream = hal.stream(comp, hal.sampler_base, cfg)
        self.comp = comp
        self.mark_pin = mark_pin
        self.lock = threading.Lock()
        self.windows: dict[int, list[list[Any]]] = {}
        self.keep_every: dict[int, int] = {}
        self.last_mark = 0
        self.last_cycle: int | None = None
        self.gaps = 0  # cycles missing between rows read (FIFO overruns)
        self.max_ferror_mm = 0.0  # every row read, marked or not
        self.next_mark = 1
        self.stopping = False
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        while not self.stopping:
            row = self.stream.read()
            if row is None:
                time.sleep(0.003)
                continue
            cycle = int(self.stream.sampleno)
            mark = int(row[-1])
            with self.lock:
                # a full FIFO loses rows (while nobody reads, before the first
                # window, it always does): count the losses inside windows
                lost = self.last_cycle is not None and cycle != self.last_cycle + 1
                self.last_cycle = cycle
                self.last_mark = mark
                self.max_ferror_mm = max(self.max_ferror_mm, *(abs(v) for v in row[9:12]))
                window = self.windows.get(mark)
                if window is None:
                    continue
                self.gaps += lost
                if not window or cycle - window[0][0] >= self.keep_every[mark] * len(window):
                    window.append([cycle, *row[:-1]])

    def open(self, every: int = 1) -> int:
        """Start a window (its rows are kept from now on); its mark."""
        mark = self.next_mark
        self.next_mark += 1
        with self.lock:
            self.windows[mark] = []
            self.keep_every[mark] = max(1, int(every))
        self.comp[self.mark_pin] = mark
        return mark

    def _wait(self, what: str, ready: Any, timeout_s: float) -> None:
        deadline = time.monotonic() + timeout_s
        while True:
            with self.lock:
                if ready():
                    return
            if time.monotonic() > deadline or not self.thread.is_alive():
                raise TimeoutError(f"sampler: timed out waiting for {what}")
            time.sleep(0.005)

    def close(
        self, mark: int, min_rows: int, timeout_s: float, still: bool = False
    ) -> list[list[Any]]:
        """End a window once it holds ``min_rows`` rows and every row of it is read.

        With ``still``, the last ``min_rows`` rows must also have the same commands
        and feedback (the machine at rest in cycles, not by the status channel).
        """

        def ready() -> bool:
            rows = self.windows[mark][-min_rows:]
            if len(rows) < min_rows:
                return False
            return not still or all(r[1:10] == rows[-1][1:10] for r in rows)

        self._wait(f"{min_rows} rows{' at rest' if still else ''}", ready, timeout_s)
        self.comp[self.mark_pin] = 0
        # rows come in order: once an unmarked one is read, the window is complete
        self._wait("the window to end", lambda: self.last_mark == 0, timeout_s)
        with self.lock:
            return self.windows.pop(mark)

    def stop(self) -> None:
        self.stopping = True
        self.thread.join(timeout=5)


def row_fields(row: list[Any]) -> dict[str, Any]:
    """One row as named fields (lists of three, or a scalar)."""
    out: dict[str, Any] = {}
    k = 0
    for name, width in ROW_FIELDS:
        out[name] = row[k] if width == 1 else list(row[k : k + width])
        k += width
    return out


class Driver:
    """Drives one running LinuxCNC through its Python module."""

    def __init__(self, timeout_s: float, pins: list[str]) -> None:
        import hal
        import linuxcnc

        self.lc = linuxcnc
        self.hal = hal
        # hal.get_value() needs this process to be a HAL component.
        name = f"pm-pin-driver-{os.getpid()}"
        self.halcomp = hal.component(name)
        self.halcomp.newpin("mark", hal.HAL_S32, hal.HAL_OUT)
        self.halcomp.ready()
        hal.connect(f"{name}.mark", MARK_SIGNAL)
        self.recorder = Recorder(hal, self.halcomp, "mark")
        self.timeout_s = timeout_s
        self.pins = pins
        self.stat = linuxcnc.stat()
        self.cmd = linuxcnc.command()
        self.err = linuxcnc.error_channel()
        self.errors: list[str] = []

    # ------------------------------------------------------------ helpers
    def poll(self) -> Any:
        self.stat.poll()
        return self.stat

    def drain_errors(self) -> list[str]:
        """Messages that arrived on the error channel since the last call."""
        new = []
        while True:
            msg = self.err.poll()
            if not msg:
                break
            new.append(str(msg[1]))
        self.errors.extend(new)
        return new

    def wait(self, what: str, predicate: Any, timeout_s: float | None = None) -> None:
        deadline = time.monotonic() + (self.timeout_s if timeout_s is None else timeout_s)
        while True:
            s = self.poll()
            if predicate(s):
                return
            if time.monotonic() > deadline:
                raise TimeoutError(f"timed out waiting for {what}; errors so far: {self.errors}")
            time.sleep(0.02)

    def read_pins(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for name in self.pins:
            try:
                out[name] = self.hal.get_value(name)
            except Exception as exc:  # a missing pin is reported, not fatal
                out[name] = f"error: {exc}"
        return out

    def snapshot(self) -> dict[str, Any]:
        """Positions of one servo cycle (the last of 5 alike: at rest), states and pins."""
        mark = self.recorder.open()
        rows = self.recorder.close(mark, 5, self.timeout_s, still=True)
        s = self.poll()
        snap = row_fields(rows[-1])
        snap.update(
            {
                "t": time.monotonic(),
                "homed": list(s.homed[:3]),
                "task_state": s.task_state,
                "motion_mode": s.motion_mode,
                "pins": self.read_pins(),
            }
        )
        return snap

    def settle(self) -> None:
        """Wait until motion is idle and the step generators have caught up."""
        lc = self.lc
        self.wait(
            "motion to finish",
            lambda s: s.interp_state == lc.INTERP_IDLE and s.queue == 0 and s.inpos,
        )
        self.wait(
            "joints to settle",
            lambda s: all(abs(s.joint[i]["ferror_current"]) < 0.01 for i in range(3)),
        )

    def complete(self, what: str) -> None:
        """Wait for the last command; a timeout is fatal (a refused command is not)."""
        if self.cmd.wait_complete(self.timeout_s) == -1:
            raise TimeoutError(
                f"LinuxCNC did not complete {what} in {self.timeout_s} s; errors: {self.errors}"
            )

    def set_mode(self, mode: int) -> None:
        self.cmd.mode(mode)
        self.complete(f"mode {mode}")
        self.wait(f"mode {mode}", lambda s: s.task_mode == mode)

    # -------------------------------------------------------------- steps
    def start(self) -> dict[str, Any]:
        lc = self.lc
        self.wait("LinuxCNC status", lambda s: True, timeout_s=self.timeout_s)
        self.cmd.state(lc.STATE_ESTOP_RESET)
        self.complete("E-stop reset")
        self.cmd.state(lc.STATE_ON)
        self.complete("machine on")
        self.wait("machine on", lambda s: s.task_state == lc.STATE_ON)
        self.set_mode(lc.MODE_MANUAL)
        self.cmd.teleop_enable(0)
        self.complete("joint mode")
        self.cmd.home(-1)
        self.complete("homing")
        self.wait("all joints homed", lambda s: all(s.homed[:3]))
        self.set_mode(lc.MODE_MDI)
        self.settle()
        snap = self.snapshot()
        snap["errors"] = self.drain_errors()
        return snap

    def recover(self) -> None:
        """After a refused command: abort, and back to MDI with the machine on."""
        lc = self.lc
        self.cmd.abort()
        self.complete("abort")
        s = self.poll()
        if s.task_state != lc.STATE_ON:
            self.cmd.state(lc.STATE_ON)
            self.complete("machine on")
        self.set_mode(lc.MODE_MDI)

    def mdi(self, command: str) -> dict[str, Any]:
        self.drain_errors()
        before = self.snapshot()
        self.cmd.mdi(command)
        self.complete(command)
        self.settle()
        time.sleep(0.1)
        errors = self.drain_errors()
        snap = self.snapshot()
        snap.update({"mdi": command, "errors": errors, "before": before})
        if errors:
            self.recover()
        return snap

    def program(self, path: str, every: int) -> dict[str, Any]:
        """Run a program in AUTO; every ``every``-th servo cycle's row from start to settled."""
        lc = self.lc
        self.drain_errors()
        self.set_mode(lc.MODE_AUTO)
        self.cmd.program_open(path)
        self.complete(f"opening {path}")
        mark = self.recorder.open(every)
        self.cmd.auto(lc.AUTO_RUN, 0)
        deadline = time.monotonic() + self.timeout_s
        started = False
        while time.monotonic() < deadline:
            s = self.poll()
            if s.interp_state != lc.INTERP_IDLE:
                started = True
            if started and s.interp_state == lc.INTERP_IDLE and s.queue == 0:
                break
            time.sleep(0.02)
        else:
            raise TimeoutError(f"program {path} did not finish; errors: {self.errors}")
        self.settle()
        rows = self.recorder.close(mark, 1, self.timeout_s)
        errors = self.drain_errors()
        snap = self.snapshot()
        snap.update({"program": path, "errors": errors, "rows": rows})
        self.set_mode(lc.MODE_MDI)
        return snap

    def sampler_report(self) -> dict[str, Any]:
        """How the recording went: cycles lost, largest following error seen."""
        rec = self.recorder
        with rec.lock:
            report = {"gaps": rec.gaps, "max_ferror_mm": rec.max_ferror_mm}
        report["overruns"] = self.hal.get_value("sampler.0.overruns")
        return report

    def shutdown(self) -> None:
        lc = self.lc
        self.cmd.state(lc.STATE_OFF)
        self.complete("machine off")
        self.recorder.stop()


def _drop_own_folder() -> None:
    """Keep ``import linuxcnc`` from finding pm_pin's ``linuxcnc.py`` next to this file."""
    here = os.path.dirname(os.path.abspath(__file__))
    sys.path[:] = [p for p in sys.path if os.path.abspath(p or os.curdir) != here]


def main(argv: list[str]) -> int:
    """Run the plan named by ``PM_PIN_LCNC_PLAN``; 0 on success (refused steps included)."""
    _drop_own_folder()
    plan_path = os.environ.get("PM_PIN_LCNC_PLAN")
    result_path = os.environ.get("PM_PIN_LCNC_RESULT")
    if not plan_path or not result_path:
        print("linuxcnc_driver: set PM_PIN_LCNC_PLAN and PM_PIN_LCNC_RESULT", file=sys.stderr)
        return 2
    result: dict[str, Any] = {"ok": False, "argv": argv, "steps": []}
    try:
        with open(plan_path) as fh:
            plan = json.load(fh)
        drv = Driver(float(plan.get("timeout_s", 20.0)), list(plan.get("pins", [])))
        result["home"] = drv.start()
        for step in plan["steps"]:
            if "mdi" in step:
                result["steps"].append(drv.mdi(step["mdi"]))
            elif "program" in step:
                every = int(step.get("every", 1))
                result["steps"].append(drv.program(step["program"], every))
            else:
                raise ValueError(f"unknown step {step!r}")
        result["all_errors"] = drv.errors
        result["sampler"] = drv.sampler_report()
        result["row_fields"] = ROW_FIELDS
        drv.shutdown()
        result["ok"] = True
        return 0
    except Exception:
        result["fatal"] = traceback.format_exc()
        return 1
    finally:
        _write_json(result_path, result)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
