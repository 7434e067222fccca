"""The engines' bookkeeping, without a cluster: batch sizes, stop, resubmits, lost workers.

:class:`~pm_pin.study.engines.DaskEngine` talks to Dask through a handful of
client calls (``submit``, ``run``, ``run_on_scheduler``, ``nthreads``, ...). Here
a fake client answers them with what a cluster would say, so that each rule of
the engine is checked against a count worked out by hand: how many times a
task that keeps coming back cancelled is submitted, which worker removals cost
the run a worker and for how long, which worker versions are refused. The real
cluster runs in ``tests/test_study_dask.py``.
"""

from __future__ import annotations

import threading
from typing import Any

import pytest

from pm_pin import __version__
from pm_pin.errors import InvalidArgument
from pm_pin.study.engines import MAX_SUBMITS, DaskEngine, Faults, InProcessEngine, batch_size


# ---------------------------------------------------------------- batch sizes
@pytest.mark.parametrize(
    ("todo", "workers", "expected"),
    [
        (0, 2, 1),  # nothing to do: still a valid size
        (7, 2, 1),  # ceil(7 / 8)
        (9, 2, 2),  # ceil(9 / 8): rounded up, not down
        (100, 2, 13),  # ceil(100 / 8)
        (128, 2, 16),
        (1000, 2, 16),  # at most 16 designs a task
        (1000, 0, 16),  # no worker counted: as one
    ],
)
def test_batch_size_by_hand(todo: int, workers: int, expected: int) -> None:
    assert batch_size(todo, workers) == expected


# ---------------------------------------------------------------- in process
def test_in_process_engine_is_one_worker_and_stops_before_a_batch() -> None:
    engine = InProcessEngine()
    assert engine.n_workers == 1
    calls: list[list[int]] = []

    def fn(shared: Any, batch: list[int]) -> int:
        calls.append(batch)
        return sum(batch)

    assert list(engine.run(fn, None, [[1, 2], [3]])) == [(0, 3), (1, 3)]
    stop = threading.Event()
    it = engine.run(fn, None, [[4], [5]], stop=stop)
    assert next(it) == (0, 4)
    stop.set()
    with pytest.raises(KeyboardInterrupt):
        next(it)
    assert calls == [[1, 2], [3], [4]]  # the second batch of the stopped run never ran


# ---------------------------------------------------------------- a fake cluster
class _Future:
    def __init__(self, key: str, status: str, result: Any = None) -> None:
        self.key, self.status, self._result = key, status, result

    def result(self) -> Any:
        return self._result

    def release(self) -> None:
        pass


class _AsCompleted:
    """dask.distributed.as_completed, for futures that are done when submitted."""

    def __init__(self) -> None:
        self._queue: list[_Future] = []

    def add(self, fut: _Future) -> None:
        self._queue.append(fut)

    def is_empty(self) -> bool:
        return not self._queue

    def next_batch(self, block: bool = False) -> list[_Future]:
        out, self._queue = self._queue, []
        return out

    def clear(self) -> None:
        self._queue = []


class _Scheduler:
    def __init__(self, events: list[tuple[float, dict[str, Any]]]) -> None:
        self.events = events
        self.address = "tcp://fake:8786"

    def get_events(self, topic: str) -> list[tuple[float, dict[str, Any]]]:
        assert topic == "all"
        return self.events


class _Client:
    """Answers the calls DaskEngine makes; ``statuses``: what each submit comes back as."""

    def __init__(
        self,
        versions: dict[str, str] | None = None,
        statuses: list[str] | None = None,
        events: list[tuple[float, dict[str, Any]]] | None = None,
    ) -> None:
        self.versions = versions or {"tcp://w1:1": __version__}
        self.statuses = list(statuses or [])
        self.scheduler = _Scheduler(events or [])
        self.submitted = 0
        self.cancelled: list[Any] = []

    def wait_for_workers(self, n: int, timeout: float) -> None:
        pass

    def run(self, fn: Any, wait: bool = True) -> dict[str, Any]:
        return dict(self.versions)

    def nthreads(self) -> dict[str, int]:
        return {w: 1 for w in self.versions}

    def run_on_scheduler(self, fn: Any, **kwargs: Any) -> Any:
        if kwargs:  # the event log: the scheduler object is passed first
            return fn(self.scheduler, **kwargs)
        return 0.0  # the scheduler's clock

    def submit(self, fn: Any, shared: Any, batch: Any, pure: bool, retries: int) -> _Future:
        self.submitted += 1
        status = self.statuses.pop(0) if self.statuses else "finished"
        return _Future(f"task-{self.submitted}", status, fn(shared, batch))

    def cancel(self, futures: list[Any]) -> None:
        self.cancelled += futures


@pytest.fixture
def fake_dask(monkeypatch: pytest.MonkeyPatch) -> None:
    import dask.distributed

    monkeypatch.setattr(dask.distributed, "as_completed", _AsCompleted)


def _double(shared: Any, batch: list[int]) -> list[int]:
    return [2 * b for b in batch]


def test_a_cancelled_task_is_submitted_again_and_counted(fake_dask: None) -> None:
    client = _Client(statuses=["cancelled", "lost", "finished"])
    engine = DaskEngine(client=client)
    faults = Faults()
    assert list(engine.run(_double, None, [[1, 2]], faults)) == [(0, [2, 4])]
    assert client.submitted == 3  # twice again after a cancel and a loss
    assert faults.retried_tasks == 2 and faults.lost_workers == []


def test_a_task_cancelled_every_time_is_given_up_after_max_submits(fake_dask: None) -> None:
    client = _Client(statuses=["cancelled"] * 10)
    engine = DaskEngine(client=client)
    with pytest.raises(RuntimeError, match=f"cancelled {MAX_SUBMITS} times"):
        list(engine.run(_double, None, [[1]]))
    assert client.submitted == MAX_SUBMITS == 4


def test_lost_workers_and_their_down_time_from_the_event_log(fake_dask: None) -> None:
    client = _Client()
    engine = DaskEngine(client=client)
    # task keys of this run are task-1 and task-2 (one batch each)
    client.scheduler.events = [
        (-1.0, {"action": "remove-worker", "worker": "old", "processing-tasks": ["task-1"]}),
        (10.0, {"action": "remove-worker", "worker": "w1", "processing-tasks": ["task-1"]}),
        (13.5, {"action": "add-worker", "worker": "w1b"}),
        (
            20.0,
            {
                "action": "remove-worker",
                "worker": "w2",
                "processing-tasks": ["task-2"],
                "expected": True,  # retired on purpose: no loss
            },
        ),
        (21.0, {"action": "remove-worker", "worker": "w3", "processing-tasks": ["other"]}),
        (22.0, "not a dict"),
    ]
    faults = Faults()
    assert len(list(engine.run(_double, None, [[1], [2]], faults))) == 2
    assert faults.lost_workers == ["w1"]
    assert faults.retried_tasks == 1
    assert faults.down_s == pytest.approx(3.5)  # until the next worker joined


def test_a_worker_lost_for_good_is_down_until_the_end(fake_dask: None) -> None:
    import time

    client = _Client()
    engine = DaskEngine(client=client)
    t = time.time() - 5.0
    client.scheduler.events = [
        (t, {"action": "remove-worker", "worker": "w1", "processing-tasks": ["task-1"]}),
    ]
    faults = Faults()
    list(engine.run(_double, None, [[1]], faults))
    assert faults.lost_workers == ["w1"]
    assert 5.0 <= faults.down_s < 60.0


def test_workers_of_another_version_are_refused() -> None:
    client = _Client(versions={"tcp://w1:1": __version__, "tcp://w2:1": "0.0.1"})
    with pytest.raises(InvalidArgument) as info:
        DaskEngine(client=client)
    msg = str(info.value)
    assert "tcp://w2:1" in msg and "0.0.1" in msg and "1 of 2 workers" in msg, msg


def test_a_local_cluster_needs_a_worker() -> None:
    with pytest.raises(InvalidArgument, match="workers must be >= 1, got 0"):
        DaskEngine(n_workers=0, timeout_s=5.0)
