"""Mutation testing for pm_pin: seed one realistic mistake at a time, see if the tests notice.

Each mutant in ``tools/mutants.toml`` names a source file (under ``src/pm_pin``), an
exact snippet of its text that must occur exactly once, the text that replaces it and
the kind of mistake it stands for (a sign, 2 pi for pi, a dropped efficiency, ...).
Mutants are written against the code's text, not its line numbers, so the list
survives unrelated edits; a snippet that no longer matches once is reported as
*stale* and has to be updated by hand.

For every mutant the tool copies ``src/`` to a fresh temporary folder, applies the
mutant there (never in the working tree), puts the copy first on ``PYTHONPATH`` and
runs the tests mapped to the mutant's module with a timeout, from a temporary working
folder (so Hypothesis's example database of the working tree is not touched). A
mutant of the compiled core's C (``core/_kinematics.c``, ``core/pmc*``) has the copy's
extension ``pm_pin.core._kinematics`` rebuilt from the mutated sources first (setup.py's
sources and flags, :func:`rebuild_extension`); one that does not compile is killed. A
failing test *kills* the mutant. With ``--whole-suite`` a mutant that the module's
tests let through then meets the rest of the suite (``-x``, every test file but those
that only compare the source text with this list: :data:`NOT_KILLERS`); only a mutant
that passes everything *survives*. Mutants whose
reason for being harmless is written down in ``tests/EQUIVALENT_MUTANTS.md`` are
*equivalent* and not run (``--check-equivalent`` runs them to confirm that they
survive). The kill rate of a module is killed / (mutants - equivalent - stale).

Usage (from the repository root)::

    python tools/mutate.py --check                  # every snippet matches once (seconds)
    python tools/mutate.py                          # run every mutant, report per module
    python tools/mutate.py --module drive --module cli
    python tools/mutate.py --id screw-reflected-pi  # one mutant
    python tools/mutate.py --id drive-lag-unclipped --tests tests/test_stepper_simulation.py
    python tools/mutate.py --fail-under 90 --json report.json   # the scheduled run

Exit status: 0, or 1 when a module's kill rate is below ``--fail-under``, a snippet is
stale or a test run could not start (bad test arguments, a baseline that fails).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shlex
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import tomllib
from collections.abc import Iterable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src"
PACKAGE = SRC / "pm_pin"
MUTANTS_FILE = ROOT / "tools" / "mutants.toml"
#: More lists, one per package, read after MUTANTS_FILE (same layout; kinds come from it).
MUTANTS_DIR = ROOT / "tools" / "mutants"
EQUIVALENT_FILE = ROOT / "tests" / "EQUIVALENT_MUTANTS.md"

#: Test files that never count as a kill: they fail when the source text changes
#: (the mutant list's own snippet checks), not when the behaviour does.
NOT_KILLERS = ("tests/test_mutation.py",)

#: Exit codes of pytest: 0 all passed, 1 some failed, 2 interrupted, 3 internal
#: error, 4 usage error, 5 no tests collected.
_PYTEST_FAILED = (1, 2, 3)


# ----------------------------------------------------------------- the list
@dataclass(frozen=True)
class Module:
    """A group of source files reported together, with the tests that cover them.

    Attributes:
        name: Report name (``drive``, ``psus/closed_form``, ...).
        files: Paths under ``src/pm_pin``; a path ending in ``/`` is a folder prefix.
        tests: pytest arguments; those starting with ``tests/`` are paths in the repository.
    """

    name: str
    files: tuple[str, ...]
    tests: tuple[str, ...]

    def covers(self, path: str) -> int:
        """Length of the longest of ``files`` that matches ``path`` (0: none)."""
        best = 0
        for f in self.files:
            if path == f or (f.endswith("/") and path.startswith(f)):
                best = max(best, len(f))
        return best


@dataclass(frozen=True)
class Mutant:
    """One seeded mistake.

    Attributes:
        id: Unique name, used on the command line and in EQUIVALENT_MUTANTS.md.
        file: Source file under ``src/pm_pin``.
        kind: The kind of mistake (one of the list's ``kinds``).
        find: Exact text to replace; must occur exactly once in the file.
        replace: Its replacement.
        module: The :class:`Module` it is reported under.
        tests: pytest arguments (the module's unless the mutant gives its own).
        note: Optional comment.
    """

    id: str
    file: str
    kind: str
    find: str
    replace: str
    module: str
    tests: tuple[str, ...]
    note: str = ""


@dataclass(frozen=True)
class MutantList:
    """Everything ``tools/mutants.toml`` holds, checked for consistency."""

    kinds: tuple[str, ...]
    modules: dict[str, Module]
    mutants: list[Mutant]


def _read_lists(path: Path, more: Path | None) -> list[tuple[Path, dict[str, Any]]]:
    files = [path] + (sorted(more.glob("*.toml")) if more is not None and more.is_dir() else [])
    return [(f, tomllib.loads(f.read_text(encoding="utf-8"))) for f in files]


def load_mutants(path: Path = MUTANTS_FILE, more: Path | None = MUTANTS_DIR) -> MutantList:
    """Read and validate the mutant list (unique ids, known kinds, a module per file).

    The list is ``path`` and then every ``*.toml`` of the folder ``more`` in name order;
    each may define modules and mutants, and ``kinds`` is taken from ``path``.
    """
    lists = _read_lists(path, more)
    kinds = tuple(lists[0][1]["kinds"])
    modules: dict[str, Module] = {}
    for f, data in lists:
        for name, spec in data.get("module", {}).items():
            if name in modules:
                raise ValueError(f"{f}: module {name!r} is defined twice")
            modules[name] = Module(name, tuple(spec["files"]), tuple(spec["tests"]))
    mutants: list[Mutant] = []
    seen: set[str] = set()
    for path, data in lists:
        for raw in data.get("mutant", []):
            mid = raw["id"]
            if mid in seen:
                raise ValueError(f"{path}: mutant id {mid!r} is used twice")
            seen.add(mid)
            if raw["kind"] not in kinds:
                raise ValueError(f"{path}: mutant {mid!r} has unknown kind {raw['kind']!r}")
            if raw["find"] == raw["replace"]:
                raise ValueError(f"{path}: mutant {mid!r} replaces its snippet by itself")
            owners = sorted(modules.values(), key=lambda m: -m.covers(raw["file"]))
            if not owners or owners[0].covers(raw["file"]) == 0:
                raise ValueError(f"{path}: no module covers {raw['file']!r} (mutant {mid!r})")
            module = owners[0]
            tests = tuple(raw.get("tests", module.tests))
            mutants.append(
                Mutant(
                    mid,
                    raw["file"],
                    raw["kind"],
                    raw["find"],
                    raw["replace"],
                    module.name,
                    tests,
                    raw.get("note", ""),
                )
            )
    return MutantList(kinds, modules, mutants)


def load_equivalent(path: Path = EQUIVALENT_FILE) -> dict[str, str]:
    """Mutant id -> reason, from the table rows ``| `id` | reason |`` of EQUIVALENT_MUTANTS.md."""
    out: dict[str, str] = {}
    if not path.exists():
        return out
    for line in path.read_text(encoding="utf-8").splitlines():
        m = re.match(r"^\|\s*`([^`]+)`\s*\|(.*)\|\s*$", line)
        if m:
            out[m.group(1)] = m.group(2).strip()
    return out


def snippet_count(mutant: Mutant, src: Path = SRC) -> int:
    """How often the mutant's snippet occurs in its file (1 when it is usable)."""
    path = src / "pm_pin" / mutant.file
    if not path.exists():
        return 0
    return path.read_text(encoding="utf-8").count(mutant.find)


def snippet_line(mutant: Mutant, src: Path = SRC) -> int:
    """Line number (1-based) where the snippet starts, 0 if it is not there."""
    text = (src / "pm_pin" / mutant.file).read_text(encoding="utf-8")
    k = text.find(mutant.find)
    return text.count("\n", 0, k) + 1 if k >= 0 else 0


def check_list(lst: MutantList, equivalent: dict[str, str]) -> list[str]:
    """Problems that make the list unusable as it stands (empty when all is well)."""
    problems = []
    ids = {m.id for m in lst.mutants}
    for m in lst.mutants:
        n = snippet_count(m)
        if n != 1:
            problems.append(
                f"stale: {m.id} ({m.file}): snippet found {n} times, must be once: "
                f"{m.find.strip().splitlines()[0][:70]!r}"
            )
        elif m.file.endswith(".py"):
            text = (PACKAGE / m.file).read_text(encoding="utf-8").replace(m.find, m.replace)
            try:
                compile(text, m.file, "exec")
            except SyntaxError as exc:
                problems.append(f"invalid: {m.id}: the mutated file does not compile ({exc})")
    for mid in equivalent:
        if mid not in ids:
            problems.append(f"{EQUIVALENT_FILE.name} lists {mid!r}, which is not in the list")
    for mod in lst.modules.values():
        for arg in mod.tests:
            path = arg.split("::")[0]
            if path.startswith("tests/") and not (ROOT / path).exists():
                problems.append(f"module {mod.name}: test path {path!r} does not exist")
    return problems


# --------------------------------------------------------------- running
@dataclass
class Outcome:
    """What happened to one mutant.

    ``status`` is one of ``killed`` (a test failed, or the tests no longer
    collect, which the clean run showed they do), ``timeout`` (counted as killed:
    the mistake made the tests hang), ``survived``, ``equivalent`` or ``stale``
    (the snippet no longer matches its file once).
    """

    id: str
    module: str
    file: str
    kind: str
    status: str
    seconds: float = 0.0
    detail: str = ""
    line: int = 0

    @property
    def killed(self) -> bool:
        return self.status in ("killed", "timeout")


def _pytest_args(tests: Sequence[str]) -> list[str]:
    return [str(ROOT / a) if a.startswith("tests/") else a for a in tests]


def _copy_src(dest: Path) -> Path:
    shutil.copytree(SRC, dest / "src", ignore=shutil.ignore_patterns("__pycache__", "*.egg-info"))
    return dest / "src"


#: The compiled core's folder under ``src/pm_pin`` (setup.py's extension ``_kinematics``).
CORE = "core/"


def _extension_sources(core: Path) -> tuple[list[Path], list[Path]]:
    """The C sources and headers of ``pm_pin.core._kinematics`` in ``core``, as setup.py
    lists them: ``_kinematics.c`` and every ``pmc_*.c``; the headers ``pmc*.h``."""
    sources = [core / "_kinematics.c", *sorted(core.glob("pmc_*.c"))]
    return sources, sorted(core.glob("pmc*.h"))


def builds_extension(file: str) -> bool:
    """True where ``file`` (under ``src/pm_pin``) is a source or header of the extension."""
    if not file.startswith(CORE) or "/" in file[len(CORE) :]:
        return False
    sources, headers = _extension_sources(PACKAGE / "core")
    return file[len(CORE) :] in {p.name for p in sources + headers}


def rebuild_extension(src: Path) -> str:
    """Rebuild ``pm_pin.core._kinematics`` of the source tree ``src`` from its own C files,
    in place (over the copied build), with setup.py's sources, macro and flags and
    Python's; returns "" when it built, else why not (the compiler's first lines).

    Without it a copy of ``src/`` would keep the working tree's library, built from the
    unmutated sources: a C mutant would never run.
    """
    import hashlib
    import sysconfig

    core = src / "pm_pin" / "core"
    sources, _ = _extension_sources(core)
    psus = b"".join((core / n).read_bytes() for n in ("pmc_psus.h", "pmc_psus.c"))
    out = core / f"_kinematics{sysconfig.get_config_var('EXT_SUFFIX')}"
    cc = shlex.split(os.environ.get("CC") or sysconfig.get_config_var("CC") or "cc")
    py_flags = shlex.split(sysconfig.get_config_var("CFLAGS") or "")
    cmd = [
        *cc,
        *(f for f in py_flags if f != "-g"),  # Python's flags, no debug information
        *shlex.split(sysconfig.get_config_var("CCSHARED") or "-fPIC"),
        "-std=c99",
        "-O3",
        "-fno-math-errno",  # setup.py's extra_compile_args
        f"-I{sysconfig.get_paths()['include']}",
        f'-DPMC_PSUS_SOURCE_HASH="{hashlib.sha256(psus).hexdigest()}"',
        "-shared",
        "-o",
        str(out),
        *map(str, sources),
        "-lm",
    ]
    out.unlink(missing_ok=True)
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return f"the compiler did not run ({exc})"
    if proc.returncode != 0 or not out.is_file():
        errors = [ln for ln in proc.stderr.splitlines() if "error" in ln] or [proc.stderr]
        return " | ".join(e.strip() for e in errors[:2])[:300]
    return ""


def _first_failure(output: str) -> str:
    for line in output.splitlines():
        if line.startswith(("FAILED ", "ERROR ")):
            word, _, where = line.split(" - ")[0].partition(" ")
            k = where.find("tests/")  # pytest names it relative to the temporary folder
            return f"{word} {where[k:] if k >= 0 else where}"
    return ""


def run_tests(
    tests: Sequence[str],
    mutant: Mutant | None = None,
    timeout: float = 600.0,
    stop_early: bool = True,
    rebuild: bool | None = None,
) -> tuple[str, float, str]:
    """Run pytest on a temporary copy of ``src/`` (with ``mutant`` applied, if given).

    The copy's compiled core is rebuilt from the copy's C sources where ``rebuild`` is
    true; None (the default): where the mutant is in one of them (:func:`builds_extension`).
    A mutant whose sources do not compile *fails* (detail: the compiler's error).
    Returns ``(status, seconds, detail)`` with status ``passed``, ``failed``,
    ``timeout`` or ``error``; ``detail`` names the first failing test, or what went wrong.
    """
    if rebuild is None:
        rebuild = mutant is not None and builds_extension(mutant.file)
    with tempfile.TemporaryDirectory(prefix="pm_pin-mutant-") as tmp:
        work = Path(tmp)
        src = _copy_src(work)
        t_build = time.monotonic()
        if mutant is not None:
            target = src / "pm_pin" / mutant.file
            text = target.read_text(encoding="utf-8")
            if text.count(mutant.find) != 1:
                return "error", 0.0, "snippet does not match exactly once"
            target.write_text(text.replace(mutant.find, mutant.replace), encoding="utf-8")
        if rebuild:
            why = rebuild_extension(src)
            if why:
                seconds = time.monotonic() - t_build
                if mutant is None:
                    return "error", seconds, f"the clean C sources do not build: {why}"
                return "failed", seconds, f"the mutant does not compile: {why}"
        env = dict(os.environ)
        env["PYTHONPATH"] = str(src) + (
            os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else ""
        )
        env.update(
            MPLBACKEND="Agg",
            OMP_NUM_THREADS="1",
            OPENBLAS_NUM_THREADS="1",
            MKL_NUM_THREADS="1",
            PM_PIN_MUTANT=mutant.id if mutant else "",
        )
        cmd = [
            sys.executable,
            "-m",
            "pytest",
            "-q",
            "-p",
            "no:cacheprovider",
            "--rootdir",
            str(ROOT),
            "-c",
            str(ROOT / "pyproject.toml"),
            *(["-x"] if stop_early else []),
            *_pytest_args(tests),
        ]
        t0 = t_build
        proc = subprocess.Popen(
            cmd,
            cwd=work,
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            start_new_session=True,  # its own process group: a timeout ends its children too
        )
        try:
            output, _ = proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate()
            return "timeout", time.monotonic() - t0, f"no result after {timeout:.0f} s"
        seconds = time.monotonic() - t0
    if proc.returncode == 0:
        return "passed", seconds, ""
    if proc.returncode in _PYTEST_FAILED:
        return "failed", seconds, _first_failure(output) or output.strip().splitlines()[-1]
    tail = " | ".join(output.strip().splitlines()[-3:])
    return "error", seconds, f"pytest exit {proc.returncode}: {tail}"


def rest_of_suite(tests: Sequence[str]) -> tuple[str, ...]:
    """pytest arguments for every test file not in ``tests`` and not in :data:`NOT_KILLERS`."""
    skip = {a.split("::")[0] for a in tests if a.startswith("tests/")}
    skip |= set(NOT_KILLERS)
    files = sorted(p.relative_to(ROOT).as_posix() for p in (ROOT / "tests").glob("test_*.py"))
    return tuple(f for f in files if f not in skip)


def run_mutant(mutant: Mutant, timeout: float, suite_timeout: float | None = None) -> Outcome:
    """Apply ``mutant`` to a copy of the source tree and run its tests.

    With ``suite_timeout`` [s], a mutant the module's tests let through is run against
    the rest of the suite too (:func:`rest_of_suite`), stopping at the first failure.
    """
    line = snippet_line(mutant)
    out = Outcome(mutant.id, mutant.module, mutant.file, mutant.kind, "stale", line=line)
    if snippet_count(mutant) != 1:
        out.detail = f"snippet found {snippet_count(mutant)} times"
        return out
    status, seconds, detail = run_tests(mutant.tests, mutant, timeout)
    if status == "passed" and suite_timeout is not None:
        rest = rest_of_suite(mutant.tests)
        status, more, detail = run_tests(rest, mutant, suite_timeout)
        seconds += more
        if status != "passed":
            detail = f"(rest of the suite) {detail}"
    out.seconds, out.detail = seconds, detail
    if status == "error":
        # the clean run with the same arguments passed: the mutant broke the collection
        # (a test module that builds a mechanism at import time, say)
        out.detail = f"the tests did not collect: {detail}"
        status = "failed"
    out.status = {"failed": "killed", "passed": "survived"}.get(status, status)
    return out


# ---------------------------------------------------------------- report
@dataclass
class ModuleReport:
    """Counts of one module."""

    module: str
    mutants: int = 0
    killed: int = 0
    survived: int = 0
    equivalent: int = 0
    stale: int = 0
    survivors: list[str] = field(default_factory=list)

    @property
    def counted(self) -> int:
        return self.killed + self.survived

    @property
    def kill_rate(self) -> float:
        return 100.0 * self.killed / self.counted if self.counted else 100.0


def summarise(outcomes: Iterable[Outcome]) -> dict[str, ModuleReport]:
    """Per-module counts, modules in name order."""
    reps: dict[str, ModuleReport] = {}
    for o in outcomes:
        r = reps.setdefault(o.module, ModuleReport(o.module))
        r.mutants += 1
        if o.killed:
            r.killed += 1
        elif o.status == "survived":
            r.survived += 1
            r.survivors.append(o.id)
        elif o.status == "equivalent":
            r.equivalent += 1
        else:
            r.stale += 1
    return dict(sorted(reps.items()))


def format_report(reps: dict[str, ModuleReport], outcomes: list[Outcome]) -> str:
    """The table per module, then the survivors and the stale mutants with details."""
    head = f"{'module':<20}{'mutants':>8}{'killed':>8}{'equiv':>7}{'surv':>6}{'stale':>7}"
    head += f"{'kill rate':>11}"
    lines = [head, "-" * len(head)]
    total = ModuleReport("total")
    for r in reps.values():
        lines.append(
            f"{r.module:<20}{r.mutants:>8}{r.killed:>8}{r.equivalent:>7}{r.survived:>6}"
            f"{r.stale:>7}{r.kill_rate:>10.1f}%"
        )
        for name in ("mutants", "killed", "survived", "equivalent", "stale"):
            setattr(total, name, getattr(total, name) + getattr(r, name))
    lines.append("-" * len(head))
    lines.append(
        f"{'total':<20}{total.mutants:>8}{total.killed:>8}{total.equivalent:>7}"
        f"{total.survived:>6}{total.stale:>7}{total.kill_rate:>10.1f}%"
    )
    for title, status in (("survivors", "survived"), ("stale", "stale")):
        rows = [o for o in outcomes if o.status == status]
        if rows:
            lines += ["", f"{title}:"]
            lines += [
                f"  {o.id:<34} {o.file}:{o.line} ({o.kind}){': ' + o.detail if o.detail else ''}"
                for o in rows
            ]
    return "\n".join(lines)


# -------------------------------------------------------------------- CLI
def _select(lst: MutantList, ids: list[str], modules: list[str]) -> list[Mutant]:
    chosen = lst.mutants
    if modules:
        unknown = set(modules) - set(lst.modules)
        if unknown:
            raise SystemExit(f"unknown module(s) {sorted(unknown)}; known: {sorted(lst.modules)}")
        chosen = [m for m in chosen if m.module in modules]
    if ids:
        known = {m.id for m in lst.mutants}
        unknown = set(ids) - known
        if unknown:
            raise SystemExit(f"unknown mutant id(s) {sorted(unknown)}")
        chosen = [m for m in chosen if m.id in ids]
    return chosen


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; see the module docstring."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--check", action="store_true", help="only check the list (no test runs)")
    ap.add_argument("--list", action="store_true", help="print the mutants and exit")
    ap.add_argument("--module", action="append", default=[], help="run this module only")
    ap.add_argument("--id", action="append", default=[], help="run this mutant only")
    ap.add_argument(
        "--tests",
        metavar="ARGS",
        help="run these pytest arguments instead of each module's tests (quoted, split "
        "like a shell): does this test alone kill these mutants?",
    )
    ap.add_argument("--jobs", "-j", type=int, default=1, help="mutants run at once (1)")
    ap.add_argument(
        "--timeout-factor",
        type=float,
        default=4.0,
        help="a mutant's timeout is this times its tests' clean run, at least 60 s (4)",
    )
    ap.add_argument(
        "--check-equivalent",
        action="store_true",
        help="run the mutants of EQUIVALENT_MUTANTS.md too (they should survive)",
    )
    ap.add_argument(
        "--whole-suite",
        action="store_true",
        help="a mutant that survives its module's tests meets the rest of the suite (-x) "
        "before it counts as a survivor",
    )
    ap.add_argument("--fail-under", type=float, help="exit 1 if a module's kill rate is below")
    ap.add_argument("--json", metavar="FILE", help="write every outcome and the table as JSON")
    args = ap.parse_args(argv)

    lst = load_mutants()
    equivalent = load_equivalent()
    problems = check_list(lst, equivalent)
    if args.list:
        for m in lst.mutants:
            mark = " [equivalent]" if m.id in equivalent else ""
            print(f"{m.module:<18} {m.id:<36} {m.kind}{mark}")
        return 0
    if args.check:
        for p in problems:
            print(p)
        print(
            f"{len(lst.mutants)} mutants in {len(lst.modules)} modules, "
            f"{len(equivalent)} equivalent: {'OK' if not problems else f'{len(problems)} problems'}"
        )
        return 1 if problems else 0

    fatal = [p for p in problems if not p.startswith("stale:")]
    if fatal:
        print("\n".join(fatal))
        return 1
    chosen = _select(lst, args.id, args.module)
    if args.tests:
        override = tuple(shlex.split(args.tests))
        chosen = [replace(m, tests=override) for m in chosen]
    # a clean run of each test set first: it must pass, and it sets the timeout; where C
    # mutants are run, on the compiled core rebuilt the way theirs will be
    compiled = any(builds_extension(m.file) for m in chosen)
    budgets: dict[tuple[str, ...], float] = {}
    for tests in dict.fromkeys(m.tests for m in chosen):
        status, seconds, detail = run_tests(
            tests, None, timeout=1800.0, stop_early=False, rebuild=compiled
        )
        if status != "passed":
            print(f"the clean run of {' '.join(tests)} did not pass ({status}): {detail}")
            return 1
        budgets[tests] = max(60.0, args.timeout_factor * seconds)
        print(f"clean run {seconds:6.1f} s: {' '.join(tests)}", flush=True)

    suite_budget: float | None = None
    if args.whole_suite and chosen:
        everything = rest_of_suite(())
        status, seconds, detail = run_tests(
            everything, None, timeout=3600.0, stop_early=False, rebuild=compiled
        )
        if status != "passed":
            print(f"the clean run of the whole suite did not pass ({status}): {detail}")
            return 1
        suite_budget = max(120.0, args.timeout_factor * seconds)
        print(f"clean run {seconds:6.1f} s: the whole suite", flush=True)

    def one(m: Mutant) -> Outcome:
        if m.id in equivalent and not args.check_equivalent:
            return Outcome(m.id, m.module, m.file, m.kind, "equivalent", line=snippet_line(m))
        o = run_mutant(m, budgets[m.tests], suite_budget)
        if m.id in equivalent and o.status == "survived":
            o.status = "equivalent"
        print(f"{o.status:<10} {o.seconds:6.1f} s  {m.id}  {o.detail}", flush=True)
        return o

    t0 = time.monotonic()
    with ThreadPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        outcomes = list(pool.map(one, chosen))
    elapsed = time.monotonic() - t0
    reps = summarise(outcomes)
    print()
    print(format_report(reps, outcomes))
    print(f"\n{len(outcomes)} mutants in {elapsed / 60:.1f} min")
    if args.json:
        Path(args.json).write_text(
            json.dumps(
                {
                    "elapsed_s": round(elapsed, 1),
                    "modules": {
                        k: {**asdict(r), "kill_rate": round(r.kill_rate, 2)}
                        for k, r in reps.items()
                    },
                    "outcomes": [asdict(o) for o in outcomes],
                },
                indent=2,
            )
            + "\n",
            encoding="utf-8",
        )
    bad = [
        r for r in reps.values() if args.fail_under is not None and r.kill_rate < args.fail_under
    ]
    for r in bad:
        print(f"module {r.module}: kill rate {r.kill_rate:.1f} % < {args.fail_under:g} %")
    failed = bool(bad) or any(o.status == "stale" for o in outcomes)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
