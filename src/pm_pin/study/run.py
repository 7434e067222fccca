"""Run a study: candidates to an engine in batches, rows streamed to the results store.

:func:`run_study` is the one entry point for every sampler and engine::

    spec = StudySpec.load("study.toml")
    with DaskEngine(n_workers=2) as engine:
        run = run_study(spec, "results.parquet", engine)
    print(run.summary())

A grid, LHS or Sobol study evaluates every candidate not already in the store
(so ``resume=True`` after an interruption evaluates only what is missing); an
optimiser (:mod:`pm_pin.study.optimize`) asks for a generation of trials,
evaluates it, tells the results and asks again. Progress goes to stderr: a
tqdm bar with designs/s and the time left on a terminal, a heartbeat line
(done / total, elapsed, time left) every 10 s elsewhere; none with
``progress=False``.
"""

from __future__ import annotations

import os
import threading
from typing import TYPE_CHECKING

from pm_pin.study.engines import Engine, InProcessEngine
from pm_pin.study.runner import BatchCallback, Runner, StudyRun, progress_bar
from pm_pin.study.store import ResultStore

if TYPE_CHECKING:  # pragma: no cover
    from pm_pin.study.spec import StudySpec

__all__ = ["StudyInterrupted", "StudyRun", "run_study"]


class StudyInterrupted(KeyboardInterrupt):
    """Ctrl-C or SIGTERM during a run; what was finished is on disk. ``run``: the counts."""

    def __init__(self, run: StudyRun) -> None:
        self.run = run
        super().__init__(f"interrupted after {run.written} new rows")


def run_study(
    spec: StudySpec,
    out: str | os.PathLike[str],
    engine: Engine | None = None,
    resume: bool = False,
    progress: bool | None = None,
    batch: int | None = None,
    on_batch: BatchCallback | None = None,
    flush_rows: int = 256,
    flush_seconds: float = 10.0,
    stop: threading.Event | None = None,
) -> StudyRun:
    """Evaluate a study and stream its rows to the results folder ``out``.

    Args:
        spec: The study.
        out: The results folder (a Parquet dataset, see :mod:`pm_pin.study.store`).
        engine: Where to evaluate (default: :class:`InProcessEngine`).
        resume: Continue ``out`` (written by the same spec and version), skipping
            the candidates it holds; without it an existing ``out`` is refused.
        progress: Progress on stderr (``None`` or ``True``): a bar on a terminal, else a
            heartbeat line every 10 s; ``False``: none.
        batch: Candidates per task (default: 1 in-process; on Dask, enough tasks
            for 4 per worker, at most 16 candidates each).
        on_batch: ``on_batch(done, todo)`` after each finished batch.
        flush_rows: Rows per Parquet part.
        flush_seconds: A part is written at least this often while rows arrive [s]
            (what a SIGKILL can lose; Ctrl-C and SIGTERM lose nothing).
        stop: Set it (from a signal handler, another thread) to stop the run at the
            next safe point, as Ctrl-C does: between results, never inside a
            library's callback where a KeyboardInterrupt could be swallowed.

    Returns:
        The :class:`StudyRun` counts. Ctrl-C (or ``stop``) raises
        :class:`StudyInterrupted` after writing every finished row.
    """
    eng: Engine = InProcessEngine() if engine is None else engine
    stats = StudyRun(engine=eng.name, n_workers=eng.n_workers, out=str(out))
    store = ResultStore(
        out, spec, resume=resume, flush_rows=flush_rows, flush_seconds=flush_seconds
    )
    try:
        if spec.sampler.optimiser:
            from pm_pin.study.optimize import run_optimiser

            stats.total = spec.sampler.trials + int(spec.sampler.include_base)
            bar = progress_bar(stats.total, 0, progress)
            with bar:
                run_optimiser(Runner(spec, store, eng, stats, bar, batch, on_batch, stop))
        else:
            cands = spec.candidates()
            done = store.done_keys
            todo = [c for c in cands if c.key not in done]
            stats.total = len(cands)
            stats.skipped = len(cands) - len(todo)
            with progress_bar(len(cands), stats.skipped, progress) as bar:
                runner = Runner(spec, store, eng, stats, bar, batch, on_batch, stop)
                runner.todo = len(todo)
                runner.evaluate(todo, keep=False)
    except KeyboardInterrupt:
        store.close()
        raise StudyInterrupted(stats) from None
    finally:
        store.close()
    return stats
