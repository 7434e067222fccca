"""The exported LinuxCNC configuration under AXIS, its default display: it starts clean.

Real LinuxCNC 2.9 and real AXIS (Tk) on a virtual X server (Xvfb). Round one's
config had no program to open, so AXIS loaded its own default one, which moves a
Z axis this machine does not have, and showed "G-Code error in axis.ngc" at every
start. The export now opens the paper's motion in A, B, C; this test starts AXIS,
waits for its window and checks that it opened that file and showed no error
dialog.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import pytest
from linuxcnc_harness import GLOBAL_LOCK, MODULES, launch
from linuxcnc_harness import clear_stale_shm as _clear_stale_shm
from linuxcnc_harness import exclusive as _exclusive
from linuxcnc_harness import linuxcnc_missing as _linuxcnc_missing
from linuxcnc_harness import proc_running as _proc_running
from linuxcnc_harness import rtapi_user as _rtapi_user
from linuxcnc_harness import skip_or_fail as _skip_or_fail
from linuxcnc_harness import stop as _stop

from pm_pin.export import linuxcnc as lcnc

# real LinuxCNC with its AXIS screen on a virtual X display
pytestmark = pytest.mark.integration

COMP = "pmpinaxis"


def _windows(env: dict[str, str]) -> list[str]:
    """Names of every X window on the display."""
    out = subprocess.run(
        ["xwininfo", "-root", "-tree"], env=env, capture_output=True, text=True, timeout=20
    ).stdout
    return [line.split('"')[1] for line in out.splitlines() if line.count('"') >= 2]


def _is_main(name: str) -> bool:
    """AXIS's main window: "<file> - AXIS <version> on <machine>" (or "... (no file)")."""
    return "AXIS " in name and " on " in name


def test_axis_starts_without_an_error_dialog(tmp_path: Path) -> None:
    missing = _linuxcnc_missing()
    for tool in ("Xvfb", "xwininfo"):
        if shutil.which(tool) is None:
            missing = missing or f"{tool} is not installed (apt-get install xvfb x11-utils)"
    if missing:
        _skip_or_fail(missing)
    folder = tmp_path / "config"
    lcnc.write_linuxcnc_config(folder, name=COMP, display="axis")
    program = (folder / lcnc.PROGRAM_NAME).read_text()
    words = re.sub(r"\([^)]*\)", "", program).split()  # G-code words, comments removed
    assert "G1" in words and not any(w[0] in "XYZ" for w in words)
    xdisplay = f":{90 + os.getpid() % 100}"
    xvfb = subprocess.Popen(
        ["Xvfb", xdisplay, "-screen", "0", "1280x1024x24", "-nolisten", "tcp"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    proc = None
    windows: list[str] = []
    try:
        with _exclusive(), _rtapi_user() as user:
            if os.path.exists(GLOBAL_LOCK):
                if _proc_running({"rtapi_app", "milltask", "linuxcncsvr"}):
                    _skip_or_fail(f"another LinuxCNC is running ({GLOBAL_LOCK} exists)")
                os.unlink(GLOBAL_LOCK)
            _clear_stale_shm()
            subprocess.run(
                ["halcompile", "--install", f"{COMP}.comp"],
                cwd=folder,
                check=True,
                capture_output=True,
                timeout=180,
            )
            fifo_dir = Path(tempfile.mkdtemp(prefix="pm_pin-rtapi-", dir="/tmp"))
            os.chown(fifo_dir, user.pw_uid, user.pw_gid)
            fifo = str(fifo_dir / "rtapi_fifo")
            env = dict(
                os.environ,
                DISPLAY=xdisplay,
                RTAPI_UID=str(user.pw_uid),
                RTAPI_FIFO_PATH=fifo,
                HOME=str(tmp_path),
            )
            log = tmp_path / "axis.log"
            try:
                with open(log, "wb") as out:
                    proc = launch(folder, env, out)
                    deadline = time.monotonic() + 90
                    while time.monotonic() < deadline and proc.poll() is None:
                        windows = _windows(env)
                        if any(_is_main(w) and lcnc.PROGRAM_NAME in w for w in windows):
                            break
                        time.sleep(0.5)
                    time.sleep(3.0)  # an error dialog would follow the program's loading
                    windows = _windows(env)
            finally:
                if proc is not None:
                    _stop(proc, f"RTAPI_FIFO_PATH={fifo}")
                if os.path.exists(GLOBAL_LOCK) and not _proc_running({"rtapi_app", "milltask"}):
                    os.unlink(GLOBAL_LOCK)
                (MODULES / f"{COMP}.so").unlink(missing_ok=True)
                shutil.rmtree(fifo_dir, ignore_errors=True)
    finally:
        xvfb.terminate()
        xvfb.wait(timeout=20)
    text = log.read_text(errors="replace")
    main = [w for w in windows if _is_main(w)]
    assert main, f"AXIS did not open its window ({windows}); log:\n{text[-3000:]}"
    assert lcnc.PROGRAM_NAME in main[0], main  # the title names the file it opened
    errors = [w for w in windows if "error" in w.lower()]
    assert errors == [], f"AXIS showed {errors}"
