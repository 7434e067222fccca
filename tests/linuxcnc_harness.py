"""Running the real headless LinuxCNC 2.9 from a test: one helper, shared by the test modules.

:func:`run_linuxcnc` writes a configuration of the generated kind into a
folder, installs its kinematics component with ``halcompile --install``, and
starts LinuxCNC with :mod:`pm_pin.export.linuxcnc_driver` as its display,
which homes and runs the given MDI commands and programs and writes its
results as JSON.

It needs root (``halcompile --install`` writes into
``/usr/lib/linuxcnc/modules``). As root, LinuxCNC only starts with
``RTAPI_UID`` naming another user and ``RTAPI_FIFO_PATH`` (a socket path) in a
folder that user owns: the run uses a system user ``pmpin``, created with
``useradd --system`` if absent and removed again if the run created it. Only
one LinuxCNC can run per machine (``/tmp/linuxcnc.lock``, fixed shared-memory
keys), so a run holds an exclusive lock and skips if another LinuxCNC is
running; every wait has a timeout. Shared memory a killed LinuxCNC left behind is
removed before and after every run (:func:`clear_stale_shm`). It installs its
component under the name ``pmpintest`` so that a ``pmpinkins`` the user
installed is not overwritten, and removes it afterwards.

Every run loads the driver's sampler (:func:`pm_pin.export.linuxcnc_driver.sampler_hal_source`,
a further ``HALFILE``), so that the driver reports commands and feedback of one
servo cycle; :func:`rows` turns a program step's rows into arrays. Unless told
otherwise, the run's following-error limits are those of
:func:`pm_pin.export.linuxcnc.non_realtime_ferror_mm`: the tests run on shared
hosts without a realtime kernel, and check where the machine goes, not how
tightly it tracks in real time.

Set ``PM_PIN_REQUIRE_LINUXCNC=1`` (CI does) to turn the skips for a missing
LinuxCNC, gcc or root into failures.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import pwd
import shutil
import signal
import subprocess
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from pm_pin.export import linuxcnc as lcnc
from pm_pin.export import linuxcnc_driver

REQUIRE = os.environ.get("PM_PIN_REQUIRE_LINUXCNC", "") not in ("", "0")
COMP = "pmpintest"
RTAPI_USER = "pmpin"
GLOBAL_LOCK = "/tmp/linuxcnc.lock"
TEST_LOCK = "/tmp/pm_pin-linuxcnc-test.lock"
MODULES = Path("/usr/lib/linuxcnc/modules")
SAMPLER_HAL = "sampler.hal"
RUN_TIMEOUT_S = 180.0  # one LinuxCNC run [s]; its waits have their own timeouts
STOP_GRACE_S = 30.0  # [s] for LinuxCNC's own clean-up after SIGTERM, then SIGKILL
NML_FILE = Path("/usr/share/linuxcnc/linuxcnc.nml")  # the default [EMC] NML_FILE
MOTION_SHM_KEY = 100  # motmod's default key
HAL_SHM_KEY = 0x48414C32  # "HAL2"
RTAPI_SHM_KEY = 0x48484C34  # uspace RTAPI's shared data
SAMPLER_SHM_KEY = 0x48534130  # hal.sampler_base: the sampler's FIFO 0
LCNC_PROCESSES = {"rtapi_app", "milltask", "linuxcncsvr", "io", "halcmd", "linuxcnc", "realtime"}


def skip_or_fail(reason: str) -> None:
    if REQUIRE:
        pytest.fail(f"PM_PIN_REQUIRE_LINUXCNC is set but {reason}")
    pytest.skip(reason)


def linuxcnc_missing() -> str | None:
    for tool in ("linuxcnc", "halcompile"):
        if shutil.which(tool) is None:
            return (
                f"LinuxCNC is not installed ({tool} not found; apt-get install "
                "--no-install-recommends linuxcnc-uspace linuxcnc-uspace-dev)"
            )
    probe = subprocess.run(
        ["/usr/bin/python3", "-c", "import linuxcnc, hal"], capture_output=True, timeout=30
    )
    if probe.returncode != 0:
        return "Debian's /usr/bin/python3 cannot import the linuxcnc module"
    if os.geteuid() != 0:
        return "needs root: halcompile --install writes into /usr/lib/linuxcnc/modules"
    return None


def proc_running(names: set[str], env_marker: str | None = None) -> list[int]:
    """Pids of live (not zombie) processes with one of these names (and this env entry)."""
    pids = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
            name = stat[stat.index("(") + 1 : stat.rindex(")")]
            state = stat[stat.rindex(")") + 2]
            if name not in names or state == "Z":
                continue
            if env_marker is not None and env_marker.encode() not in (d / "environ").read_bytes():
                continue
            pids.append(int(d.name))
        except (OSError, ValueError):
            continue
    return pids


@contextlib.contextmanager
def exclusive(timeout_s: float = 300.0) -> Iterator[None]:
    with open(TEST_LOCK, "w") as fh:
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if time.monotonic() > deadline:
                    pytest.fail(f"another test run held {TEST_LOCK} for {timeout_s} s")
                time.sleep(0.5)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


@contextlib.contextmanager
def rtapi_user() -> Iterator[pwd.struct_passwd]:
    created = False
    try:
        user = pwd.getpwnam(RTAPI_USER)
    except KeyError:
        subprocess.run(
            ["useradd", "--system", "--no-create-home", "--shell", "/usr/sbin/nologin", RTAPI_USER],
            check=True,
            timeout=30,
        )
        created = True
        user = pwd.getpwnam(RTAPI_USER)
    try:
        yield user
    finally:
        if created:
            subprocess.run(["userdel", RTAPI_USER], check=False, timeout=30)


def launch(folder: Path, env: dict[str, str], out: Any) -> subprocess.Popen[bytes]:
    """Start ``linuxcnc -r pm_pin.ini`` in ``folder`` (its own session), output to ``out``."""
    return subprocess.Popen(
        ["linuxcnc", "-r", str(folder / "pm_pin.ini")],
        cwd=folder,
        env=env,
        stdin=subprocess.DEVNULL,
        stdout=out,
        stderr=subprocess.STDOUT,
        start_new_session=True,
    )


def shm_keys() -> set[int]:
    """SysV shared-memory keys of a LinuxCNC run: NML buffers, motion, HAL, RTAPI, sampler."""
    keys = {MOTION_SHM_KEY, HAL_SHM_KEY, RTAPI_SHM_KEY, SAMPLER_SHM_KEY}
    with contextlib.suppress(OSError):
        for line in NML_FILE.read_text().splitlines():
            f = line.split()  # B name SHMEM host size neut 0 buffer-number max-procs key ...
            if len(f) > 9 and f[0] == "B" and f[2] == "SHMEM":
                keys.add(int(f[9]))
    return keys


def clear_stale_shm() -> list[int]:
    """Remove LinuxCNC's shared memory that no process holds; the keys removed.

    A LinuxCNC killed before its clean-up (the AXIS test's, when shutting down
    under load takes longer than the grace period) leaves its segments behind,
    and the next run attaches to them: its task then waits for I/O replies of
    the old run's serial numbers ("Command to IO level ... timed out"). Called
    with the test lock held and no LinuxCNC running, so an unattached segment
    is stale.
    """
    keys = shm_keys()
    removed = []
    with contextlib.suppress(OSError):
        for line in Path("/proc/sysvipc/shm").read_text().splitlines()[1:]:
            f = line.split()  # key shmid perms size cpid lpid nattch ...
            if int(f[0]) in keys and int(f[6]) == 0:
                subprocess.run(["ipcrm", "-m", f[1]], check=False, capture_output=True, timeout=10)
                removed.append(int(f[0]))
    return removed


def stop(proc: subprocess.Popen[bytes], marker: str) -> None:
    """End the LinuxCNC we started: its process group, any stray process of ours, its memory."""
    if proc.poll() is None:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(timeout=STOP_GRACE_S)
        except subprocess.TimeoutExpired:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=15)
    # rtapi_app and friends may have left the group; ours carry our fifo path
    for pid in proc_running(LCNC_PROCESSES, marker):
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGKILL)
    clear_stale_shm()


def run_linuxcnc(
    folder: Path,
    steps: list[dict[str, Any]],
    pins: list[str],
    timeout_s: float = 20.0,
    **config: Any,
) -> dict[str, Any]:
    """Run LinuxCNC once on a generated configuration in ``folder``; the driver's results.

    ``steps`` and ``pins`` as in :mod:`pm_pin.export.linuxcnc_driver`; ``config``
    goes to :func:`pm_pin.export.linuxcnc.write_linuxcnc_config` (the component
    is always named ``pmpintest``, the display is the driver and the sampler's
    HAL file is added; ``ferror_mm`` and ``min_ferror_mm`` default to
    :func:`~pm_pin.export.linuxcnc.non_realtime_ferror_mm` of the limits).
    """
    missing = linuxcnc_missing()
    if missing:
        skip_or_fail(missing)
    with exclusive(), rtapi_user() as user:
        if os.path.exists(GLOBAL_LOCK):
            if proc_running({"rtapi_app", "milltask", "linuxcncsvr"}):
                skip_or_fail(f"another LinuxCNC is running ({GLOBAL_LOCK} exists)")
            os.unlink(GLOBAL_LOCK)  # stale: its LinuxCNC is gone
        driver = Path(lcnc.__file__).with_name("linuxcnc_driver.py")
        display = folder / "display.sh"
        display.write_text(f'#!/bin/sh\nexec /usr/bin/python3 -P "{driver}" "$@"\n')
        display.chmod(0o755)
        if "ferror_mm" not in config:
            limits = config.get("limits") or lcnc.machine_limits(
                config.get("params"), config.get("drive")
            )
            ferror = lcnc.non_realtime_ferror_mm(limits)
            config.update(ferror_mm=ferror, min_ferror_mm=ferror)
        (folder / SAMPLER_HAL).write_text(linuxcnc_driver.sampler_hal_source(COMP))
        halfiles = [*config.pop("halfiles", ()), SAMPLER_HAL]
        lcnc.write_linuxcnc_config(
            folder, name=COMP, display=str(display), halfiles=halfiles, **config
        )
        plan = {"timeout_s": timeout_s, "pins": pins, "steps": steps}
        (folder / "plan.json").write_text(json.dumps(plan))
        installed = MODULES / f"{COMP}.so"
        fifo_dir = Path(tempfile.mkdtemp(prefix="pm_pin-rtapi-", dir="/tmp"))
        os.chown(fifo_dir, user.pw_uid, user.pw_gid)
        fifo = str(fifo_dir / "rtapi_fifo")
        log = folder / "linuxcnc.log"
        result_file = folder / "result.json"
        try:
            subprocess.run(
                ["halcompile", "--install", f"{COMP}.comp"],
                cwd=folder,
                check=True,
                capture_output=True,
                timeout=180,
            )
            env = {k: v for k, v in os.environ.items() if k != "DISPLAY"}
            env.update(
                RTAPI_UID=str(user.pw_uid),
                RTAPI_FIFO_PATH=fifo,
                PM_PIN_LCNC_PLAN=str(folder / "plan.json"),
                PM_PIN_LCNC_RESULT=str(result_file),
            )
            clear_stale_shm()  # a killed earlier run's, if any
            rc, elapsed = _run_once(folder, env, log, f"RTAPI_FIFO_PATH={fifo}")
        finally:
            installed.unlink(missing_ok=True)
            shutil.rmtree(fifo_dir, ignore_errors=True)
        text = log.read_text(errors="replace")
        if rc is None:
            pytest.fail(f"LinuxCNC did not finish in {RUN_TIMEOUT_S} s; log:\n{text[-3000:]}")
        if not result_file.exists():
            pytest.fail(f"the driver wrote no result (rc {rc}); log:\n{text[-3000:]}")
        result: dict[str, Any] = json.loads(result_file.read_text())
        result.update(rc=rc, log=text, elapsed_s=elapsed, folder=str(folder))
        return result


def _run_once(
    folder: Path, env: dict[str, str], log: Path, marker: str
) -> tuple[int | None, float]:
    """One LinuxCNC run, stopped and cleaned up after; its exit code (None: timed out) and [s]."""
    proc = None
    t0 = time.monotonic()
    try:
        with open(log, "wb") as out:
            proc = launch(folder, env, out)
            try:
                rc: int | None = proc.wait(timeout=RUN_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                rc = None
    finally:
        if proc is not None:
            stop(proc, marker)
        if os.path.exists(GLOBAL_LOCK) and not proc_running({"rtapi_app", "milltask"}):
            os.unlink(GLOBAL_LOCK)
    return rc, time.monotonic() - t0


def rows(step: dict[str, Any]) -> dict[str, np.ndarray]:
    """A program step's rows by field: ``cycle`` (n,) [servo cycles], the rest (n, 3) or (n,)."""
    table = np.array(step["rows"], dtype=float)
    out: dict[str, np.ndarray] = {}
    k = 0
    for name, width in linuxcnc_driver.ROW_FIELDS:
        out[name] = table[:, k] if width == 1 else table[:, k : k + width]
        k += width
    return out
