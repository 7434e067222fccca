"""``pm-pin study``: design studies (run a spec, report its results, list the metrics).

``pm-pin study run SPEC --out DIR`` exits 0 when it finished and at least one
design is feasible, 1 when none is, 2 for bad input, 130 when interrupted
(what was finished is kept: run again with ``--resume``). ``pm-pin study
report DIR`` exits 0 when it found a Pareto front, 1 when no design is feasible.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
from collections.abc import Callable
from typing import Any

from pm_pin.cli._common import Parser, UsageError, wrote
from pm_pin.errors import InvalidArgument

#: Library argument names that are flags of ``study run`` (their errors name the flag).
_FLAGS = ("out", "resume", "scheduler", "workers", "results")


def _as_usage(exc: InvalidArgument) -> Exception:
    from pm_pin.study.store import ResultsExist

    if isinstance(exc, ResultsExist):  # the library's words are resume=True
        return UsageError(
            f"--out: {exc.path} exists: continue it with --resume, or choose another --out"
        )
    if exc.argument == "results":
        return UsageError(f"RESULTS: {exc.reason}")
    if exc.argument in _FLAGS:
        return UsageError(f"--{exc.argument}: {exc.reason}")
    return exc


def _on_signal(stop: threading.Event) -> Callable[[int, object], None]:
    """A SIGINT/SIGTERM handler: the first asks the run to stop at its next safe
    point (a KeyboardInterrupt raised at any bytecode can land in a library's
    callback, which swallows it); a second one interrupts at once."""

    def handler(signum: int, frame: object) -> None:
        if stop.is_set():
            raise KeyboardInterrupt
        stop.set()

    return handler


def _engine(args: argparse.Namespace) -> Any:
    from pm_pin.study.engines import DaskEngine, InProcessEngine

    if args.scheduler is not None:
        if args.workers is not None:
            raise UsageError(
                "--workers and --scheduler exclude each other: a remote cluster "
                "has the workers it has"
            )
        if not 0.0 < args.timeout_s < 1e6:
            raise UsageError(f"--timeout-s must be a number of seconds > 0, got {args.timeout_s}")
        return DaskEngine(scheduler=args.scheduler, timeout_s=args.timeout_s)
    if args.workers is not None and args.workers < 0:
        raise UsageError(f"--workers must be >= 0 (0: in this process), got {args.workers}")
    if args.workers == 0:
        return InProcessEngine()
    return DaskEngine(n_workers=args.workers)


def _cmd_run(args: argparse.Namespace) -> int:
    from pm_pin.study.run import StudyInterrupted, run_study
    from pm_pin.study.spec import StudySpec
    from pm_pin.study.store import load_results

    spec = StudySpec.load(args.spec)
    if args.batch is not None and args.batch < 1:
        raise UsageError(f"--batch must be >= 1, got {args.batch}")
    if not 0.0 < args.flush_s < 1e6:
        raise UsageError(f"--flush-s must be a number of seconds > 0, got {args.flush_s}")
    stop = threading.Event()
    before = {sig: signal.signal(sig, _on_signal(stop)) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        engine = _engine(args)
        try:
            run = run_study(
                spec,
                args.out,
                engine,
                resume=args.resume,
                progress=False if args.no_progress else None,
                batch=args.batch,
                flush_seconds=args.flush_s,
                stop=stop,
            )
        finally:
            engine.close()
    except InvalidArgument as exc:
        raise _as_usage(exc) from None
    except StudyInterrupted as exc:
        sys.stderr.write(
            f"pm-pin study run: interrupted; {exc.run.written} new rows are in {args.out} "
            f"({exc.run.evaluated} designs evaluated): run again with --resume to finish\n"
        )
        return 130
    finally:
        for sig, handler in before.items():
            signal.signal(sig, handler)
    print(run.summary())
    df = load_results(args.out)
    n_feasible = int(df["feasible"].astype(bool).sum()) if len(df) else 0
    print(f"{n_feasible} of {len(df)} designs feasible; next: pm-pin study report {args.out}")
    return 0 if n_feasible else 1


def _cmd_report(args: argparse.Namespace) -> int:
    from pm_pin.study.report import write_report

    try:
        report = write_report(args.results, args.out_dir)
    except InvalidArgument as exc:
        raise _as_usage(exc) from None
    print(report.text())
    for path in report.files:
        wrote("study report", path)
    return 0 if len(report.front) or (report.feasible and not report.objectives) else 1


def _cmd_metrics(args: argparse.Namespace) -> int:
    from pm_pin.study.metrics import METRICS

    width = max(len(n) for n in METRICS)
    for name, m in METRICS.items():
        better = {"max": "higher is better", "min": "lower is better"}.get(m.better or "", "")
        extra = ", ".join(x for x in (m.kind if m.kind != "float" else "", better) if x)
        print(f"{name:<{width}}  {m.doc}" + (f" ({extra})" if extra else ""))
    return 0


def register(sub: argparse._SubParsersAction[Parser]) -> None:
    """Add ``pm-pin study`` and its subcommands."""
    p = sub.add_parser(
        "study", help="design studies: many geometries and drives, in-process or on Dask"
    )
    group = p.add_subparsers(dest="study_command", metavar="SUBCOMMAND", parser_class=Parser)
    group.required = True

    r = group.add_parser(
        "run",
        help="evaluate a study spec, streaming the rows to a Parquet folder "
        "(exit 1 if no design is feasible)",
    )
    r.add_argument("spec", metavar="SPEC", help="the study spec (TOML)")
    r.add_argument("--out", required=True, metavar="DIR", help="results folder (a Parquet dataset)")
    r.add_argument(
        "--workers",
        type=int,
        help="worker processes of the local Dask cluster (default: the CPU count; 0: "
        "evaluate in this process)",
    )
    r.add_argument(
        "--scheduler", metavar="ADDR", help="a running Dask scheduler, e.g. tcp://host:8786"
    )
    r.add_argument(
        "--timeout-s",
        type=float,
        default=30.0,
        help="how long to wait for the --scheduler and its first worker [s] (30)",
    )
    r.add_argument(
        "--resume", action="store_true", help="continue --out, skipping the designs it holds"
    )
    r.add_argument(
        "--batch", type=int, help="designs per Dask task (default: 4 tasks per worker, <= 16)"
    )
    r.add_argument(
        "--flush-s",
        type=float,
        default=10.0,
        help="write a Parquet part at least this often [s] (10): all a kill -9 can lose",
    )
    r.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    r.set_defaults(func=_cmd_run)

    q = group.add_parser(
        "report",
        help="Pareto front, best design per objective as --params files, plots "
        "(exit 1 if no design is feasible)",
    )
    q.add_argument("results", metavar="RESULTS", help="results folder of pm-pin study run")
    q.add_argument(
        "--out-dir", metavar="DIR", help="where to write (default: RESULTS_report beside it)"
    )
    q.set_defaults(func=_cmd_report)

    m = group.add_parser("metrics", help="list the metrics a spec can record")
    m.set_defaults(func=_cmd_metrics)
