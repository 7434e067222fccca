"""The ``pm-pin`` command line: millimetres and degrees in and out, units in every name.

Exit status: 0 on success, 1 when a check the command makes fails, 2 for bad
input (a one-line message on stderr naming the flag or file, never a
traceback), 3 for an internal error (a bug: one line, and the traceback with
``PM_PIN_DEBUG=1``), 130 after Ctrl-C and 143 after SIGTERM. A command that
fails or is stopped writes no file. One module per group of commands; each
adds its parsers in ``register``.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import traceback
import warnings
from collections.abc import Sequence

from pm_pin import __version__
from pm_pin.cli import (
    calibrate,
    chain,
    export,
    kinematics,
    machine,
    paper,
    plan,
    sizing,
    study,
    workspace,
)
from pm_pin.cli._common import Parser, UsageError, unknown_flag
from pm_pin.errors import PmPinError

#: The command modules, in the order ``pm-pin --help`` lists them.
COMMANDS = (kinematics, paper, export, sizing, plan, workspace, chain, machine, study, calibrate)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``pm-pin`` (exposed for tests and docs)."""
    parser = Parser(
        prog="pm-pin",
        description="Kinematics, models and reports for the 3-PSU/S rotational parallel "
        "mechanism (Li, Yu and Liu). Lengths in mm and angles in deg on this command line.",
    )
    parser.add_argument("--version", action="version", version=f"pm-pin {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    sub.required = True
    for module in COMMANDS:
        module.register(sub)
    return parser


class Terminated(BaseException):
    """SIGTERM arrived: unwind like Ctrl-C, so that staged files are removed."""


def _terminate(signum: int, frame: object) -> None:
    raise Terminated


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``pm-pin``; returns the exit status."""
    parser = build_parser()
    tokens = sys.argv[1:] if argv is None else list(argv)
    bad_flag = unknown_flag(parser, tokens)
    if bad_flag is not None:
        sys.stderr.write(bad_flag + "\n")
        return 2
    try:
        args = parser.parse_args(tokens)
    except SystemExit as exc:  # --help, or a flag refused by argparse (one line, status 2)
        return int(exc.code or 0)
    previous = signal.signal(signal.SIGTERM, _terminate)
    shown = warnings.showwarning

    def _warn_line(message: Warning | str, category: type[Warning], *rest: object) -> None:
        text = str(message).splitlines()[0] if str(message) else category.__name__
        sys.stderr.write(f"pm-pin {args.command}: warning: {text}\n")

    warnings.showwarning = _warn_line  # one line, no source line, like the errors
    try:
        return int(args.func(args))
    except (PmPinError, ValueError, UsageError, OSError) as exc:
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        sys.stderr.write(f"pm-pin {args.command}: error: {msg}\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write("pm-pin: interrupted\n")
        return 130
    except Terminated:
        sys.stderr.write("pm-pin: terminated\n")
        return 143
    except Exception as exc:  # a bug: one line, not a traceback (unless asked)
        if os.environ.get("PM_PIN_DEBUG"):
            traceback.print_exc()
        sys.stderr.write(
            f"pm-pin {args.command}: internal error ({type(exc).__name__}: {exc}); please "
            "report it (PM_PIN_DEBUG=1 shows the traceback)\n"
        )
        return 3
    finally:
        warnings.showwarning = shown
        signal.signal(signal.SIGTERM, previous)


__all__ = ["build_parser", "main"]
