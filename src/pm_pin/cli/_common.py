"""What every ``pm-pin`` command shares: the parser class, usage errors, loading the mechanism."""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any, NoReturn, TypeVar

if TYPE_CHECKING:  # pragma: no cover
    from pm_pin.psus.mechanism import Mechanism

T = TypeVar("T")


class Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line on stderr and exit status 2."""

    def error(self, message: str) -> NoReturn:
        sys.stderr.write(f"{self.prog}: error: {message} (see {self.prog} --help)\n")
        raise SystemExit(2)


def _subcommands(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    return {}


def unknown_flag(parser: argparse.ArgumentParser, argv: Sequence[str]) -> str | None:
    """The error for the first ``--flag`` its (sub)command does not know, with the closest one.

    argparse reports a mistyped flag under a subcommand as ``pm-pin: error:
    unrecognized arguments``, or only that a required flag is missing; this
    names the subcommand and suggests the flag meant (``difflib``), e.g.
    ``pm-pin ik: error: unknown flag --xzy (did you mean --xyz?)``.
    Returns ``None`` when every flag is known (argparse then does the rest).
    """
    import difflib

    current = parser
    for token in argv:
        if token == "--":
            break
        subs = _subcommands(current)
        if token in subs:
            current = subs[token]
            continue
        if not token.startswith("--") or len(token) == 2:
            continue
        flag = token.split("=", 1)[0]
        known = [o for o in current._option_string_actions if o.startswith("--")]
        if flag in known or [o for o in known if o.startswith(flag)]:
            continue  # exact, or an abbreviation argparse accepts (or reports as ambiguous)
        close = difflib.get_close_matches(flag, known, n=1, cutoff=0.6)
        hint = f" (did you mean {close[0]}?)" if close else ""
        return f"{current.prog}: error: unknown flag {flag}{hint} (see {current.prog} --help)"
    return None


class UsageError(Exception):
    """Bad input found after parsing."""


def status(command: str, message: str) -> None:
    """A status line on stderr (``pm-pin COMMAND: message``); stdout is for results only.

    Every command reports the files it wrote, progress and warnings this way,
    so that ``pm-pin ... --json > out.json`` keeps only the result.
    """
    sys.stderr.write(f"pm-pin {command}: {message}\n")
    sys.stderr.flush()


def wrote(command: str, path: object, what: str = "") -> None:
    """The status line for a written file: ``pm-pin COMMAND: wrote PATH (what)``."""
    status(command, f"wrote {path}" + (f" ({what})" if what else ""))


def add_params_flag(p: argparse.ArgumentParser) -> None:
    """``--params FILE`` on a command that builds the mechanism."""
    p.add_argument(
        "--params", metavar="FILE", help="TOML parameter file (default: the paper's Table 1)"
    )


def load_mechanism(args: argparse.Namespace) -> Mechanism:
    """The mechanism of ``--params`` (default: the paper's Table 1)."""
    from pm_pin.psus.mechanism import Mechanism
    from pm_pin.psus.params import MechanismParams

    params = MechanismParams() if args.params is None else MechanismParams.load(args.params)
    return Mechanism(params)


def preset(table: dict[str, T], name: str, what: str) -> T:
    """A drive preset by name, or a usage error listing the names."""
    if name not in table:
        raise UsageError(f"unknown {what} {name!r}; choose one of {', '.join(table)}")
    return table[name]


def finite(values: Sequence[float], what: str) -> list[float]:
    """Floats, or a usage error naming ``what`` if one is NaN or infinite."""
    out = [float(v) for v in values]
    if not all(math.isfinite(v) for v in out):
        raise UsageError(f"{what} must be finite numbers, got {out}")
    return out


# ------------------------------------------------------------------ flag types
def number(
    lo: float | None = None,
    hi: float | None = None,
    lo_open: bool = False,
    integer: bool = False,
) -> Callable[[str], float]:
    """An argparse ``type``: a finite number within [lo, hi] (``lo_open``: > lo).

    argparse names the flag as the user typed it in the error, e.g.
    ``argument --duration-s: must be finite, got inf``.
    """

    def parse(text: str) -> float:
        try:
            value = int(text) if integer else float(text)
        except ValueError:
            kind = "an integer" if integer else "a number"
            raise argparse.ArgumentTypeError(f"must be {kind}, got {text!r}") from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"must be finite, got {text!r}")
        if lo is not None and (value < lo or (lo_open and value == lo)):
            raise argparse.ArgumentTypeError(
                f"must be {'>' if lo_open else '>='} {lo:g}, got {text}"
            )
        if hi is not None and value > hi:
            raise argparse.ArgumentTypeError(f"must be <= {hi:g}, got {text}")
        return value

    parse.__name__ = "integer" if integer else "number"  # argparse shows it in messages
    return parse


def alias(p: argparse.ArgumentParser, old: str, dest: str, **kwargs: Any) -> None:
    """A hidden old spelling of a flag (kept for one release; not in ``--help``)."""
    p.add_argument(old, dest=dest, help=argparse.SUPPRESS, default=argparse.SUPPRESS, **kwargs)


# ------------------------------------------------------------------ flag groups
#: Samples of a motion, the same for every command that takes one.
DEFAULT_SAMPLES = 401


#: The motion flags :func:`add_motion_flags` can add.
MOTION_FLAGS = ("trajectory", "profile", "amplitude", "duration", "samples")


def add_motion_flags(
    p: argparse.ArgumentParser,
    profile: str = "smooth",
    flags: tuple[str, ...] = MOTION_FLAGS,
    profile_help: str = "",
) -> None:
    """--trajectory, --profile, --amplitude-deg, --duration-s, --samples (same everywhere).

    ``flags`` picks some of them (:data:`MOTION_FLAGS`) for a command that
    defines the others its own way; ``profile`` is the default ramp and
    ``profile_help`` says why, where it is not ``smooth``.
    """
    if "trajectory" in flags:
        p.add_argument(
            "--trajectory",
            default="paper-xyz",
            help="paper-x, paper-y, paper-z, paper-xyz or a CSV file "
            "(t_s, alpha_deg, beta_deg, gamma_deg); default paper-xyz",
        )
    if "profile" in flags:
        p.add_argument(
            "--profile",
            choices=("smooth", "linear"),
            default=profile,
            help="ramp of the paper's motions: 'smooth' (a quintic: finite acceleration) or "
            "'linear' (the paper's constant rate; infinite acceleration at its ends); "
            f"default {profile}{profile_help}",
        )
    if "amplitude" in flags:
        p.add_argument(
            "--amplitude-deg",
            type=number(-180.0, 180.0),
            default=10.0,
            help="rotation of the paper's motions [deg] (10)",
        )
    if "duration" in flags:
        p.add_argument(
            "--duration-s",
            type=number(0.0, lo_open=True),
            default=1.0,
            help="duration of the paper's motions [s] (1: 10 deg/s)",
        )
    if "samples" in flags:
        p.add_argument(
            "--samples",
            type=number(2, 10_000_000, integer=True),
            default=DEFAULT_SAMPLES,
            help=f"samples of the motion ({DEFAULT_SAMPLES})",
        )


def motion_from_args(args: argparse.Namespace) -> Any:
    """The :class:`~pm_pin.trajectory.OrientationTrajectory` the motion flags describe."""
    from pm_pin.trajectory import from_spec

    return from_spec(
        args.trajectory, args.amplitude_deg, args.duration_s, int(args.samples), args.profile
    )


def add_drive_flags(p: argparse.ArgumentParser, full: bool = True) -> None:
    """Motor, screw and driver flags; ``full`` adds supply, safety factor, stepgen, friction."""
    p.add_argument(
        "--motor",
        default="nema17-17hs19-2004s1",
        help="motor preset (pm_pin.drive.MOTORS; default nema17-17hs19-2004s1)",
    )
    p.add_argument(
        "--screw", default="tr8x8", help="lead screw preset (pm_pin.drive.SCREWS; default tr8x8)"
    )
    p.add_argument(
        "--microsteps", type=number(1, 256, integer=True), default=8, help="driver microsteps (8)"
    )
    p.add_argument(
        "--base-period-ns",
        type=number(1, 10_000_000, integer=True),
        default=25_000,
        help="LinuxCNC base thread period [ns] (25000)",
    )
    if not full:
        return
    p.add_argument(
        "--supply-voltage-v",
        type=number(0.0, 1000.0, lo_open=True),
        default=24.0,
        help="driver supply [V] (24)",
    )
    alias(p, "--supply-voltage", "supply_voltage_v", type=number(0.0, 1000.0, lo_open=True))
    p.add_argument(
        "--safety-factor", type=number(1.0, 100.0), default=1.5, help="torque safety factor (1.5)"
    )
    p.add_argument(
        "--rail-viscous-n-s-per-m",
        type=number(0.0, 1e6),
        default=0.0,
        help="rail viscous friction [N s/m] (0)",
    )
    alias(p, "--rail-viscous", "rail_viscous_n_s_per_m", type=number(0.0, 1e6))
    p.add_argument(
        "--rail-coulomb-n", type=number(0.0, 1e6), default=0.0, help="rail Coulomb friction [N] (0)"
    )
    alias(p, "--rail-coulomb", "rail_coulomb_n", type=number(0.0, 1e6))


def drive_from_args(args: argparse.Namespace) -> Any:
    """The :class:`~pm_pin.drive.Drive` the drive flags describe."""
    from pm_pin.drive import MOTORS, SCREWS, Drive, StepGenerator

    motor, screw = preset(MOTORS, args.motor, "motor"), preset(SCREWS, args.screw, "screw")
    extra = {}
    if hasattr(args, "supply_voltage_v"):
        extra = {
            "supply_voltage": args.supply_voltage_v,
            "safety_factor": args.safety_factor,
            "rail_viscous": args.rail_viscous_n_s_per_m,
            "rail_coulomb": args.rail_coulomb_n,
        }
    return Drive(
        motor=motor,
        screw=screw,
        microsteps=int(args.microsteps),
        stepgen=StepGenerator(base_period_ns=int(args.base_period_ns)),
        **extra,
    )


# ------------------------------------------------------------------ output paths
def output_file(path: str, flag: str) -> str:
    """An output file whose folder exists (a typo in a path is refused, not created)."""
    from pathlib import Path

    p = Path(path)
    if p.is_dir():
        raise UsageError(f"{flag} {path}: is a folder; give a file name")
    if not p.parent.exists():
        raise UsageError(f"{flag} {path}: folder {p.parent} does not exist; create it first")
    return path


def output_folder(path: str, flag: str) -> bool:
    """Check an output folder: refused if it is a file; returns True if it will be created."""
    from pathlib import Path

    p = Path(path)
    if p.exists() and not p.is_dir():
        raise UsageError(f"{flag} {path}: exists and is not a folder")
    return not p.exists()


def add_sweep_flags(p: argparse.ArgumentParser) -> None:
    """``--sweep`` and its amplitudes, for the commands that draw a chain (``view``)."""
    p.add_argument("--sweep", action="store_true", help="animate each actuator in turn around home")
    p.add_argument(
        "--amplitude-deg",
        type=float,
        default=math.degrees(0.2),
        help="sweep amplitude of revolute actuators [deg] (default 11.46: 0.2 rad)",
    )
    p.add_argument(
        "--amplitude-mm",
        type=float,
        default=20.0,
        help="sweep amplitude of prismatic actuators [mm] (default 20)",
    )
