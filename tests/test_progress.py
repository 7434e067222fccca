"""The shared progress helper: a heartbeat line where stderr is not a terminal."""

from __future__ import annotations

import io
import os
import subprocess
import sys
import time

from pm_pin._progress import Heartbeat, progress


def test_heartbeat_lines_say_done_total_elapsed_and_time_left() -> None:
    out = io.StringIO()  # not a terminal
    with progress(10, "study", "designs", stream=out) as bar:
        assert isinstance(bar, Heartbeat)
        bar.every_s = 0.0  # every update prints
        for _ in range(4):
            time.sleep(0.01)
            bar.update(1)
    lines = out.getvalue().splitlines()
    assert lines[0].startswith("pm-pin study: 1 / 10 designs (10.0 %), ") and "left" in lines[0]
    assert lines[3].startswith("pm-pin study: 4 / 10 designs (40.0 %)")
    assert len(lines) == 5 and "\r" not in out.getvalue()  # the closing line, no bar redraws


def test_a_short_run_says_nothing_and_disabled_says_nothing() -> None:
    out = io.StringIO()
    with progress(10, "workspace", "poses", stream=out) as bar:
        bar.update(10)  # well inside the interval
    with progress(10, "workspace", "poses", enabled=False, stream=out) as bar:
        bar.update(10)
    assert out.getvalue() == ""


def test_workspace_prints_a_heartbeat_to_a_log() -> None:
    env = {**os.environ, "PM_PIN_HEARTBEAT_S": "0"}
    proc = subprocess.run(
        [sys.executable, "-m", "pm_pin", "workspace", "--resolution-deg", "6", "--json"],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    beats = [ln for ln in proc.stderr.splitlines() if ln.startswith("pm-pin workspace: ")]
    assert any(" poses (" in ln and "elapsed" in ln for ln in beats), proc.stderr
