"""The engines' rules that need no cluster: batch sizes by hand, the in-process engine's
stop, a local cluster's worker count. Resubmits, lost workers and version checks are
tested on a real cluster, with a worker killed by its pid, in ``tests/test_study_dask.py``.
"""

from __future__ import annotations

import threading
from typing import Any

import pytest

from pm_pin.errors import InvalidArgument
from pm_pin.study.engines import DaskEngine, InProcessEngine, batch_size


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


def test_a_local_cluster_needs_a_worker() -> None:
    with pytest.raises(InvalidArgument, match="workers must be >= 1, got 0"):
        DaskEngine(n_workers=0, timeout_s=5.0)
