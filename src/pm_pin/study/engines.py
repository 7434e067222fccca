"""Where candidates are evaluated: in this process, or on a Dask cluster (local or remote).

Both engines take the same call, ``engine.run(fn, shared, batches)``, and yield
``(batch index, fn(shared, batch))`` as batches finish; ``shared`` (the study
spec, tens of kilobytes pickled) travels with each task, so a worker that starts
late or is restarted has it too. The evaluation is a pure function, so the rows
are the same whatever the engine: only their arrival order differs.

:class:`DaskEngine` starts a :class:`dask.distributed.LocalCluster` of worker
*processes* (one thread each: the evaluation is numpy and Python, which a GIL
would serialise) or connects to a running scheduler (``tcp://host:8786``). Dask
reschedules the tasks of a worker that dies, on the others or on the worker its
nanny restarts (a study waits for one when none is left); a task cancelled on
the way is submitted again, and the results store drops any row delivered twice.
The workers lost and the tasks run again are counted (:class:`Faults`). A remote
cluster's workers must run the same pm_pin version as the client, which is
checked on connection.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any, Protocol

from pm_pin.errors import InvalidArgument
from pm_pin.study.evaluate import software_version


@dataclass
class Faults:
    """What went wrong on the cluster during a run, and what it cost.

    Attributes:
        lost_workers: Addresses of the workers that died while running this run's tasks.
        retried_tasks: Tasks run again because their worker died (or that were
            cancelled and submitted again).
        down_s: Worker time missing [s]: for each lost worker, the time until a
            worker joined again (a nanny's restart), or until the end of the run.
    """

    lost_workers: list[str] = field(default_factory=list)
    retried_tasks: int = 0
    down_s: float = 0.0


class Engine(Protocol):
    """What :func:`pm_pin.study.run.run_study` needs of an engine."""

    name: str

    @property
    def n_workers(self) -> int:
        """Workers evaluating in parallel."""
        ...

    def run(
        self,
        fn: Callable[[Any, list[Any]], Any],
        shared: Any,
        batches: list[list[Any]],
        faults: Faults | None = None,
        stop: threading.Event | None = None,
    ) -> Iterator[tuple[int, Any]]:
        """``(index, fn(shared, batches[index]))`` for every batch, in completion order;
        ``faults`` is updated with the workers lost on the way. Once ``stop`` is set,
        raises KeyboardInterrupt at the next safe point (between results)."""
        ...

    def close(self) -> None:
        """Release what the engine started."""
        ...


class InProcessEngine:
    """Evaluate in the calling process, one batch after the other (tests, small studies)."""

    name = "in-process"

    @property
    def n_workers(self) -> int:
        """Always 1."""
        return 1

    def run(
        self,
        fn: Callable[[Any, list[Any]], Any],
        shared: Any,
        batches: list[list[Any]],
        faults: Faults | None = None,
        stop: threading.Event | None = None,
    ) -> Iterator[tuple[int, Any]]:
        """Run the batches in order (nothing is lost here: ``faults`` stays as it is);
        ``stop`` is looked at before each batch."""
        for i, batch in enumerate(batches):
            if stop is not None and stop.is_set():
                raise KeyboardInterrupt
            yield i, fn(shared, batch)

    def close(self) -> None:
        """Nothing to release."""

    def __enter__(self) -> InProcessEngine:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def ignore_interrupt_plugin() -> Any:
    """A Dask worker plugin that makes the worker process ignore SIGINT (Ctrl-C).

    A local cluster's workers share the terminal's process group with the client,
    so Ctrl-C interrupts each of them mid-task, and each prints its traceback; the
    client stops them instead. Registered plugins also reach restarted workers.
    (Built on call: ``distributed`` is imported only when a cluster is used.)
    """
    from distributed import WorkerPlugin

    class IgnoreInterrupt(WorkerPlugin):  # type: ignore[misc]
        idempotent = True

        def setup(self, worker: Any) -> None:
            import signal
            import threading

            if threading.current_thread() is threading.main_thread():
                signal.signal(signal.SIGINT, signal.SIG_IGN)

    return IgnoreInterrupt()


class DaskEngine:
    """Evaluate on Dask workers.

    Args:
        scheduler: Address of a running scheduler (``tcp://host:8786``); ``None``
            starts a local cluster of ``n_workers`` processes.
        n_workers: Worker processes of the local cluster (default: the CPU count).
        client: An existing :class:`dask.distributed.Client` to use (left open by
            :meth:`close`); ``scheduler`` and ``n_workers`` are then ignored.
        timeout_s: How long to wait for the scheduler and its workers [s].
    """

    def __init__(
        self,
        scheduler: str | None = None,
        n_workers: int | None = None,
        client: Any = None,
        timeout_s: float = 30.0,
    ) -> None:
        import os

        from dask.distributed import Client, LocalCluster

        self._own = client is None
        self._cluster = None
        if client is not None:
            self.client = client
            self.name = f"dask ({client.scheduler.address})"
        elif scheduler is not None:
            try:
                self.client = Client(scheduler, timeout=timeout_s)
            except (OSError, TimeoutError) as exc:
                raise InvalidArgument(
                    "scheduler", f"cannot reach the Dask scheduler at {scheduler}: {exc}"
                ) from None
            self.name = f"dask ({scheduler})"
        else:
            n = (os.cpu_count() or 1) if n_workers is None else n_workers
            if n < 1:
                raise InvalidArgument("workers", f"must be >= 1, got {n}")
            self._cluster = LocalCluster(
                n_workers=n,
                threads_per_worker=1,
                processes=True,
                dashboard_address=":0",  # any free port: a second cluster does not collide
            )
            self.client = Client(self._cluster)
            self.name = f"dask local cluster ({n} worker processes)"
            # Ctrl-C reaches every process of the terminal's group: the workers leave it
            # to this process, which stops them (one line, no worker tracebacks)
            self.client.register_plugin(ignore_interrupt_plugin(), name="pm-pin-ignore-sigint")
        try:
            self.client.wait_for_workers(1, timeout=timeout_s)
            self._check_versions()
        except BaseException:
            self.close()
            raise

    def _check_versions(self) -> None:
        mine = software_version()
        theirs = self.client.run(software_version)
        wrong = {addr: v for addr, v in theirs.items() if v != mine}
        if wrong:
            addr, v = next(iter(wrong.items()))
            raise InvalidArgument(
                "scheduler",
                f"worker {addr} runs pm_pin {v}, this client {mine} ({len(wrong)} of "
                f"{len(theirs)} workers differ): install the same version on every worker",
            )

    @property
    def n_workers(self) -> int:
        """Threads across the cluster's workers now (a local cluster: its processes)."""
        return max(1, sum(self.client.nthreads().values()))

    def worker_pids(self) -> dict[str, int]:
        """Process id of every worker, by address."""
        import os

        return self.client.run(os.getpid)

    def run(
        self,
        fn: Callable[[Any, list[Any]], Any],
        shared: Any,
        batches: list[list[Any]],
        faults: Faults | None = None,
        stop: threading.Event | None = None,
    ) -> Iterator[tuple[int, Any]]:
        """Yield ``(index, result)`` as batches finish; ``shared`` goes with every task.

        At most 4 tasks per worker thread (and at least 16) are in flight: a study
        of a million designs does not put a million tasks on the scheduler at once.
        A task whose worker dies is run again by Dask; one that comes back
        cancelled is submitted again (up to :data:`MAX_SUBMITS` times). An error
        raised by ``fn`` itself is raised here. At the end, ``faults`` gets the
        workers lost and the tasks run again (from the scheduler's event log).
        ``stop`` is looked at every :data:`POLL_S` while waiting: once it is set,
        the tasks in flight are cancelled and KeyboardInterrupt is raised.
        """
        from dask.distributed import as_completed

        if not batches:
            return
        t0 = self._scheduler_time()
        pending = iter(range(len(batches)))
        live: dict[str, tuple[int, Any]] = {}  # key -> (batch index, future)
        submits: dict[int, int] = {}
        keys: set[str] = set()
        resubmitted = 0
        futures = as_completed()

        def submit(i: int) -> None:
            submits[i] = submits.get(i, 0) + 1
            fut = self.client.submit(fn, shared, batches[i], pure=False, retries=2)
            live[fut.key] = (i, fut)
            keys.add(fut.key)
            futures.add(fut)

        def submit_next() -> None:
            for i in pending:
                submit(i)
                return

        for _ in range(max(16, 4 * self.n_workers)):
            submit_next()

        def finished() -> Iterator[Any]:
            while not futures.is_empty():
                done = futures.next_batch(block=False)
                if not done:
                    if stop is not None and stop.is_set():
                        raise KeyboardInterrupt
                    time.sleep(POLL_S)
                yield from done

        try:
            for fut in finished():
                i, _ = live.pop(fut.key)
                status = fut.status
                if status == "finished":
                    result = fut.result()
                    fut.release()
                    submit_next()
                    yield i, result
                elif status in ("cancelled", "lost"):
                    fut.release()
                    if submits[i] >= MAX_SUBMITS:
                        raise RuntimeError(
                            f"task of batch {i} came back {status} {submits[i]} times: "
                            "the cluster keeps losing its work"
                        )
                    resubmitted += 1
                    submit(i)
                else:  # the task raised: a bug in the evaluation, or KilledWorker
                    raise fut.exception()
        finally:
            futures.clear()
            if live:
                self.client.cancel([f for _, f in live.values()])
            live.clear()
        if faults is not None:
            self._count_faults(faults, t0, keys, resubmitted)

    def _scheduler_time(self) -> float | None:
        """The scheduler's clock [s] (its event log's), or None if it runs no functions."""

        def now() -> float:  # defined here: pickled by value, the scheduler needs no pm_pin
            import time

            return time.time()

        try:
            return float(self.client.run_on_scheduler(now))
        except Exception:
            return None

    def _count_faults(
        self, faults: Faults, t0: float | None, keys: set[str], resubmitted: int
    ) -> None:
        """Workers that died during the run while processing its tasks (``keys``).

        Read from the scheduler's event log: each unexpected ``remove-worker`` with
        the tasks it was processing, and the next ``add-worker`` (a nanny's restart,
        or any other worker joining) that ends the loss.
        """

        def worker_events(
            dask_scheduler: Any, since: float
        ) -> list[tuple[float, str, str, list[str]]]:
            # run on the scheduler (pickled by value): plain data, the scheduler's time last
            import time

            out: list[tuple[float, str, str, list[str]]] = []
            for t, msg in dask_scheduler.get_events("all"):
                if t < since or not isinstance(msg, dict):
                    continue
                action = msg.get("action")
                if action == "add-worker":
                    out.append((float(t), action, str(msg.get("worker", "")), []))
                elif action == "remove-worker" and not msg.get("expected", False):
                    tasks = [str(k) for k in msg.get("processing-tasks", ())]
                    out.append((float(t), action, str(msg.get("worker", "")), tasks))
            out.append((time.time(), "now", "", []))
            return out

        faults.retried_tasks += resubmitted
        if t0 is None:
            return
        try:
            events = self.client.run_on_scheduler(worker_events, since=t0)
        except Exception:
            return
        retried = 0
        for k, (t, action, worker, tasks) in enumerate(events):
            if action != "remove-worker":
                continue
            mine = len(keys.intersection(tasks))
            if not mine:
                continue
            retried += mine
            faults.lost_workers.append(worker)
            back = next((e[0] for e in events[k + 1 :] if e[1] == "add-worker"), None)
            end = events[-1][0] if back is None else back
            faults.down_s += max(0.0, end - t)
        faults.retried_tasks += retried

    def close(self) -> None:
        """Close the client and the local cluster, when this engine started them.

        A local cluster is closed quietly: the warnings its workers log about the
        tasks they were running (cancelled on Ctrl-C) are no news to the caller.
        """
        if not self._own:
            return
        if self._cluster is None:
            self.client.close()
            return
        import logging

        def quiet() -> None:  # on each worker: only errors from here on
            import logging

            logging.getLogger("distributed").setLevel(logging.ERROR)

        log = logging.getLogger("distributed")
        level = log.level
        try:
            self.client.run(quiet, wait=True)
        except Exception:  # a worker gone already has nothing to say
            pass
        log.setLevel(logging.ERROR)
        try:
            self.client.close()
            self._cluster.close()
        finally:
            log.setLevel(level)

    def __enter__(self) -> DaskEngine:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


#: How often a waiting run looks at its ``stop`` flag [s].
POLL_S = 0.05

#: Times a batch is submitted before a run gives up on a cluster that keeps cancelling it.
MAX_SUBMITS = 4


def batch_size(n_todo: int, n_workers: int, tasks_per_worker: int = 4, largest: int = 16) -> int:
    """Candidates per task: enough tasks to balance the workers, few enough to keep
    the scheduling overhead (about 2 ms a task) below 1 % of a 0.1-1 s evaluation."""
    if n_todo <= 0:
        return 1
    return max(1, min(largest, math.ceil(n_todo / (max(1, n_workers) * tasks_per_worker))))
