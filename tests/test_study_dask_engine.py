"""The Dask engine's bookkeeping on a real local cluster of worker processes.

``DaskEngine.run`` is driven here with small functions of the test's own (pickled by
value, so the workers need no test module): a batch that cancels its own task a given
number of times (the resubmit limit, met exactly), a worker killed by its pid whose
nanny brings it back (the time it was down, against the test's own clock), and a
worker process started from another copy of pm_pin with another version (refused on
connection, naming it).
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
from study_helpers import local_dask_client

import pm_pin
from pm_pin.errors import InvalidArgument
from pm_pin.study.engines import MAX_SUBMITS, DaskEngine, Faults

# studies on a local Dask cluster of worker processes
pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def client() -> Iterator[Any]:
    yield from local_dask_client()


# ---------------------------------------------------------------- the resubmit limit
def _cancelling(times: int, tally: Path) -> Callable[[Any, list[int]], int]:
    """A task function: batch [0] cancels its own task (``force``: for every client)
    the first ``times`` times it runs, counted in the file ``tally``; every batch
    returns 10 x its one number."""

    def fn(shared: Any, batch: list[int]) -> int:
        import time

        from distributed import Future, get_client, get_worker

        if batch == [0]:
            with open(tally, "a", encoding="utf-8") as f:
                f.write("x")
            with open(tally, encoding="utf-8") as f:
                calls = len(f.read())
            if calls <= times:
                c = get_client()
                c.cancel([Future(get_worker().get_current_task(), c)], force=True)
                time.sleep(0.5)  # the client hears of the cancel before this returns
        return 10 * batch[0]

    return fn


def test_a_batch_cancelled_one_time_less_than_the_limit_is_submitted_again(
    client: Any, tmp_path: Path
) -> None:
    # MAX_SUBMITS = 4 submissions: three come back cancelled, the fourth runs
    assert MAX_SUBMITS == 4
    tally = tmp_path / "calls"
    faults = Faults()
    engine = DaskEngine(client=client)
    got = dict(engine.run(_cancelling(3, tally), None, [[i] for i in range(6)], faults))
    assert got == {i: 10 * i for i in range(6)}
    assert tally.read_text(encoding="utf-8") == "xxxx"  # batch 0 ran four times
    assert faults.retried_tasks == 3 and faults.lost_workers == []


def test_a_batch_cancelled_as_often_as_the_limit_stops_the_run(client: Any, tmp_path: Path) -> None:
    tally = tmp_path / "calls"
    engine = DaskEngine(client=client)
    with pytest.raises(RuntimeError, match="batch 0 came back cancelled 4 times"):
        dict(engine.run(_cancelling(4, tally), None, [[i] for i in range(6)], Faults()))
    assert tally.read_text(encoding="utf-8") == "xxxx"  # no fifth submission


# ---------------------------------------------------------------- a worker lost and back
def _gated(gate: Path, last: int) -> Callable[[Any, list[int]], int]:
    """A task function: 0.2 s per batch; batch ``last`` waits (up to 60 s) until the
    file ``gate`` exists, so the run goes on as long as the test wants."""

    def fn(shared: Any, batch: list[int]) -> int:
        import os
        import time

        time.sleep(0.2)
        if batch[0] == last:
            deadline = time.monotonic() + 60.0
            while not os.path.exists(gate) and time.monotonic() < deadline:
                time.sleep(0.02)
        return batch[0]

    return fn


def test_a_lost_worker_is_down_until_its_nanny_brings_it_back_not_to_the_end(
    client: Any, tmp_path: Path
) -> None:
    engine = DaskEngine(client=client)
    pids = engine.worker_pids()
    assert len(pids) == 2
    victim_address, victim = sorted(pids.items())[0]
    before = set(pids)
    gate = tmp_path / "gate"
    seen: dict[str, float] = {}

    def watch() -> None:
        # the test's clock: when a worker not there before has joined
        deadline = time.monotonic() + 90.0
        while "kill" not in seen and time.monotonic() < deadline:
            time.sleep(0.01)
        while time.monotonic() < deadline:
            if set(client.scheduler_info()["workers"]) - before:
                seen["back"] = time.time()
                break
            time.sleep(0.02)
        time.sleep(1.5)  # the run goes on for 1.5 s with both workers
        gate.touch()

    watcher = threading.Thread(target=watch, daemon=True)
    watcher.start()
    faults = Faults()
    n = 20
    got: list[int] = []
    for _, result in engine.run(_gated(gate, n - 1), None, [[i] for i in range(n)], faults):
        got.append(result)
        if len(got) == 1:
            seen["kill"] = time.time()
            os.kill(victim, signal.SIGKILL)
    end = time.time()
    watcher.join(timeout=90.0)
    assert sorted(got) == list(range(n))
    assert "back" in seen, "the nanny did not restart the worker"
    assert faults.lost_workers == [victim_address]
    assert faults.retried_tasks >= 1
    # down from its death (after the kill) until it joined again (before the watcher saw
    # it); counted to the end of the run it would be 1.5 s longer at least
    down_by_test = seen["back"] - seen["kill"]
    assert 0.0 < faults.down_s <= down_by_test + 0.05
    assert end - seen["kill"] >= faults.down_s + 1.4
    client.wait_for_workers(2, timeout=60)


# ---------------------------------------------------------------- another version
def test_a_worker_of_another_pm_pin_version_is_refused_by_its_address(
    client: Any, tmp_path: Path
) -> None:
    # a third worker, a plain process joining the scheduler, imports a copy of pm_pin
    # whose version says 0.0.0-other; the client's own workers run this checkout
    copy = tmp_path / "other"
    shutil.copytree(
        Path(pm_pin.__file__).parent, copy / "pm_pin", ignore=shutil.ignore_patterns("__pycache__")
    )
    init = copy / "pm_pin" / "__init__.py"
    text = init.read_text(encoding="utf-8")
    line = f'__version__ = "{pm_pin.__version__}"'
    assert text.count(line) == 1
    init.write_text(text.replace(line, '__version__ = "0.0.0-other"'), encoding="utf-8")
    env = {**os.environ, "PYTHONPATH": str(copy)}
    before = set(client.scheduler_info()["workers"])
    flags = ["--nthreads", "1", "--no-nanny", "--no-dashboard"]
    worker = subprocess.Popen(
        [sys.executable, "-m", "distributed.cli.dask_worker", client.scheduler.address, *flags],
        cwd=tmp_path,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        client.wait_for_workers(3, timeout=60)
        (other,) = set(client.scheduler_info()["workers"]) - before
        with pytest.raises(InvalidArgument) as info:
            DaskEngine(client=client)
        message = str(info.value)
        assert f"worker {other} runs pm_pin 0.0.0-other" in message
        assert f"this client {pm_pin.__version__} (1 of 3 workers differ)" in message
    finally:
        worker.send_signal(signal.SIGTERM)
        try:
            worker.wait(timeout=30)
        except subprocess.TimeoutExpired:
            worker.kill()
            worker.wait()
    deadline = time.monotonic() + 30
    while len(client.scheduler_info()["workers"]) > 2 and time.monotonic() < deadline:
        time.sleep(0.05)
    DaskEngine(client=client)  # the two of this checkout again: accepted
