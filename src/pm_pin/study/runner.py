"""The machinery of one run: its counts, its progress bar, and batches to the engine.

:class:`Runner` evaluates a list of candidates on the engine in batches, stores
the rows and keeps the :class:`StudyRun` counts; the samplers
(:func:`pm_pin.study.run.run_study`) and the optimisers
(:mod:`pm_pin.study.optimize`) both drive it.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from pm_pin.study.engines import Engine, Faults, InProcessEngine, batch_size
from pm_pin.study.evaluate import evaluate_batch
from pm_pin.study.sampler import Candidate
from pm_pin.study.store import ResultStore

if TYPE_CHECKING:  # pragma: no cover
    from pm_pin.study.spec import StudySpec

#: ``on_batch(done, todo)`` after each batch is stored: designs evaluated so far by this
#: run, and how many it has to evaluate (an optimiser: its trials, with the base).
BatchCallback = Callable[[int, int], None]


@dataclass
class StudyRun:
    """What one run did.

    Attributes:
        engine: The engine's name; n_workers: its workers.
        total: Candidates of the study (for an optimiser: trials, plus the base).
        skipped: Candidates already in the store when the run started (resume).
        repeats: Optimiser trials that asked for a design this run had evaluated already.
        evaluated: Candidates evaluated by this run.
        written: Rows this run wrote (evaluated minus rows delivered twice).
        status_counts: Rows of this run per status (ok, invalid, error).
        n_tasks, batch: Tasks submitted and candidates per task.
        wall_s: Wall time of the evaluation [s].
        busy_s: Time the workers spent evaluating, summed over tasks [s].
        lost_workers: Workers that died while running this run's tasks (addresses).
        retried_tasks: Tasks run again because their worker died.
        lost_s: Worker time the losses cost [s]: while a worker was missing, and the
            retried tasks' work thrown away (each counted at the mean task time, an
            upper bound). Not counted as overhead.
        out: The results folder.
    """

    engine: str
    n_workers: int
    total: int = 0
    skipped: int = 0
    repeats: int = 0
    evaluated: int = 0
    written: int = 0
    status_counts: dict[str, int] = field(default_factory=dict)
    n_tasks: int = 0
    batch: int = 1
    wall_s: float = 0.0
    busy_s: float = 0.0
    lost_workers: list[str] = field(default_factory=list)
    retried_tasks: int = 0
    lost_s: float = 0.0
    out: str = ""

    @property
    def designs_per_s(self) -> float:
        """Evaluated designs per second of wall time."""
        return self.evaluated / self.wall_s if self.wall_s > 0 else 0.0

    @property
    def overhead_fraction(self) -> float:
        """Share of the workers' wall time not spent evaluating (scheduling, transfer,
        idling), leaving out the time lost workers cost (:attr:`lost_s`)."""
        capacity = self.wall_s * self.n_workers - self.lost_s
        return max(0.0, 1.0 - self.busy_s / capacity) if capacity > 0 else 0.0

    def summary(self) -> str:
        """One paragraph for the command line."""
        counts = ", ".join(f"{v} {k}" for k, v in sorted(self.status_counts.items())) or "none"
        per_task = self.busy_s / self.n_tasks if self.n_tasks else 0.0
        again = f", {self.repeats} asked again" if self.repeats else ""
        lost = ""
        if self.lost_workers or self.retried_tasks:
            n = len(self.lost_workers)
            lost = (
                f"; {n} worker{'s' if n != 1 else ''} lost, {self.retried_tasks} "
                f"task{'s' if self.retried_tasks != 1 else ''} retried ({self.lost_s:.1f} s "
                "of worker time lost, not counted as overhead)"
            )
        return (
            f"{self.evaluated} of {self.total} designs evaluated ({self.skipped} already "
            f"done{again}) "
            f"in {self.wall_s:.1f} s on {self.engine}: {self.designs_per_s:.2f} designs/s; "
            f"rows: {counts}; {self.n_tasks} tasks of {self.batch} design(s), "
            f"{per_task:.2f} s of work each, overhead {self.overhead_fraction:.1%} of the "
            f"worker time{lost}; results in {self.out}"
        )

    def to_dict(self) -> dict[str, Any]:
        """The counts as JSON-ready data (seconds, designs)."""
        return {
            "engine": self.engine,
            "n_workers": self.n_workers,
            "total": self.total,
            "skipped": self.skipped,
            "repeats": self.repeats,
            "evaluated": self.evaluated,
            "written": self.written,
            "status_counts": dict(self.status_counts),
            "n_tasks": self.n_tasks,
            "batch": self.batch,
            "wall_s": self.wall_s,
            "busy_s": self.busy_s,
            "designs_per_s": self.designs_per_s,
            "overhead_fraction": self.overhead_fraction,
            "lost_workers": list(self.lost_workers),
            "retried_tasks": self.retried_tasks,
            "lost_s": self.lost_s,
            "out": self.out,
        }


def progress_bar(total: int, initial: int, enabled: bool | None) -> Any:
    """The run's progress: a bar on a terminal, a heartbeat line on stderr otherwise."""
    from pm_pin._progress import progress

    return progress(total, "study", "designs", enabled=enabled, initial=initial)


class Runner:
    """What a run shares: engine, store, progress bar, counts (samplers and optimisers)."""

    def __init__(
        self,
        spec: StudySpec,
        store: ResultStore,
        engine: Engine,
        stats: StudyRun,
        bar: Any,
        batch: int | None,
        on_batch: BatchCallback | None,
        stop: threading.Event | None = None,
    ) -> None:
        self.spec = spec
        self.store = store
        self.engine = engine
        self.stats = stats
        self.bar = bar
        self.batch = batch
        self.on_batch = on_batch
        self.stop = stop
        self.todo = 0

    def evaluate(self, cands: list[Candidate], keep: bool = True) -> dict[str, dict[str, Any]]:
        """Evaluate ``cands`` on the engine and store their rows; returns them by key
        (``keep=False``: returns nothing, for studies too big to hold in memory)."""
        if not cands:
            return {}
        size = self.batch or (
            1
            if isinstance(self.engine, InProcessEngine)
            else batch_size(len(cands), self.stats.n_workers)
        )
        self.stats.batch = size
        batches = [cands[i : i + size] for i in range(0, len(cands), size)]
        self.stats.n_tasks += len(batches)
        out: dict[str, dict[str, Any]] = {}
        faults = Faults()
        t0 = time.perf_counter()
        busy_before, tasks_done = self.stats.busy_s, 0
        try:
            for _, (rows, busy) in self.engine.run(
                evaluate_batch, self.spec, batches, faults, self.stop
            ):
                tasks_done += 1
                self.stats.busy_s += busy
                self.stats.evaluated += len(rows)
                self.stats.written += self.store.add(rows)
                for row in rows:
                    if keep:
                        out[row["candidate_key"]] = row
                    counts = self.stats.status_counts
                    counts[row["status"]] = counts.get(row["status"], 0) + 1
                self.bar.update(len(rows))
                if self.on_batch is not None:
                    self.on_batch(self.stats.evaluated, self.todo)
        finally:
            self.stats.wall_s += time.perf_counter() - t0
        mean_task = (self.stats.busy_s - busy_before) / tasks_done if tasks_done else 0.0
        self.stats.lost_workers += faults.lost_workers
        self.stats.retried_tasks += faults.retried_tasks
        self.stats.lost_s += faults.down_s + faults.retried_tasks * mean_task
        return out
