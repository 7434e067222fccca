"""The numbers the README and the docs quote are the numbers the code gives today.

A figure that is cheap to compute is marked in the markdown with an HTML comment
right after it, ``32.49<!-- fig table1_tilt_cone_deg -->`` (invisible on GitHub and
on the site). This test finds every mark, recomputes the figure with the function
of that name below, prints it with the precision the text uses (as many decimals,
or as many significant digits in e-notation) and compares. A block of command
output is marked ``<!-- output of: pm-pin ARGS -->`` on the line before its fence:
the command is run in-process and its output compared line by line (numbers
below 1e-10, the rounding noise of a closure residual, only have to be as small
in both).

When the code changes a figure, this test names the file, the mark and both
values: update the text.
"""

from __future__ import annotations

import contextlib
import functools
import io
import math
import re
import shlex
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

import pm_pin
from pm_pin.cli import main
from pm_pin.psus.workspace import workspace_summary
from pm_pin.study.spec import StudySpec

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
NUMBER = r"[-+]?\d+(?:\.\d+)?(?:e[-+]?\d+)?"
MARK = re.compile(rf"({NUMBER})\s*<!-- fig (\w+) -->")
OUTPUT = re.compile(r"<!-- output of: pm-pin (.+?) -->\n```[^\n]*\n(.*?)^```", re.S | re.M)

#: The study whose balanced design the README quotes, and that design's number in it.
NEIGHBOURHOOD = ROOT / "studies" / "paper_neighbourhood.toml"
BALANCED_CANDIDATE = 222


@functools.cache
def _summary(design: str) -> dict[str, object]:
    """Workspace summary at 2 degrees, as ``pm-pin workspace --resolution-deg 2``."""
    if design == "table1":
        params = pm_pin.MechanismParams()
    else:
        spec = StudySpec.load(NEIGHBOURHOOD)
        params = spec.params_for(_candidate_values())
    return dict(workspace_summary(pm_pin.Mechanism(params), resolution_deg=2.0))


@functools.cache
def _candidate_values() -> dict[str, float]:
    spec = StudySpec.load(NEIGHBOURHOOD)
    (cand,) = [c for c in spec.candidates() if c.id == BALANCED_CANDIDATE]
    return dict(cand.values)


def _gain_percent(key: str) -> float:
    new, old = float(_summary("balanced")[key]), float(_summary("table1")[key])  # type: ignore[arg-type]
    return 100.0 * (new / old - 1.0)


FIGURES: dict[str, Callable[[], float]] = {
    "home_travel_mm": lambda: float(pm_pin.Mechanism().ik(np.eye(3))[0]) * 1e3,
    "rail_length_mm": lambda: float(pm_pin.Mechanism().geometry.rail_length[0]) * 1e3,
    "table1_tilt_cone_deg": lambda: _summary("table1")["tilt_cone_deg"],  # type: ignore[dict-item]
    "table1_gci": lambda: _summary("table1")["gci"],  # type: ignore[dict-item]
    "table1_torsion_min_deg": lambda: _summary("table1")["torsion_range_deg"][0],  # type: ignore[index]
    "balanced_rail_offset_deg": lambda: _candidate_values()["rail_angle_offset_deg"],
    "balanced_r_percent": lambda: _candidate_values()["r_percent"],
    "balanced_h2_percent": lambda: _candidate_values()["h2_percent"],
    "balanced_tilt_cone_deg": lambda: _summary("balanced")["tilt_cone_deg"],  # type: ignore[dict-item]
    "balanced_tilt_cone_gain_percent": lambda: _gain_percent("tilt_cone_deg"),
    "balanced_gci": lambda: _summary("balanced")["gci"],  # type: ignore[dict-item]
    "balanced_gci_gain_percent": lambda: _gain_percent("gci"),
    "balanced_torsion_min_deg": lambda: _summary("balanced")["torsion_range_deg"][0],  # type: ignore[index]
}


def as_printed(value: float, text: str) -> str:
    """``value`` written with the precision of ``text`` (decimals, or e-notation digits)."""
    body = text.lstrip("+-")
    sign = "+" if text.startswith("+") else ""
    if "e" in body:
        mantissa = body.split("e")[0]
        digits = len(mantissa.split(".")[1]) if "." in mantissa else 0
        return f"{value:{sign}.{digits}e}"
    digits = len(body.split(".")[1]) if "." in body else 0
    return f"{value:{sign}.{digits}f}"


def marks() -> list[tuple[str, str, str]]:
    """Every marked figure: (page, name, text as written)."""
    found = []
    for page in PAGES:
        for text, name in MARK.findall(page.read_text(encoding="utf-8")):
            found.append((page.relative_to(ROOT).as_posix(), name, text))
    return found


def test_as_printed_keeps_the_texts_precision() -> None:
    assert as_printed(0.31649, "0.3022") == "0.3165"
    assert as_printed(3.56, "+3.4") == "+3.6"
    assert as_printed(1.73e-13, "6.21e-13") == "1.73e-13"
    assert as_printed(31.0, "32") == "31"
    assert as_printed(-5.44, "-13.1") == "-5.4"


def test_every_figure_is_quoted_and_every_mark_is_known() -> None:
    names = {name for _, name, _ in marks()}
    assert names - FIGURES.keys() == set(), "marks without a function here"
    assert FIGURES.keys() - names == set(), "functions here whose figure no page quotes"


@pytest.mark.parametrize(("page", "name", "text"), marks(), ids=lambda x: str(x))
def test_quoted_figure_is_current(page: str, name: str, text: str) -> None:
    value = FIGURES[name]()
    assert math.isfinite(value)
    assert as_printed(value, text) == text, (
        f"{page}: the figure marked '{name}' reads {text}; the code gives {as_printed(value, text)}"
    )


def _same_line(doc: str, run: str) -> bool:
    a, b = doc.split(), run.split()
    if len(a) != len(b):
        return False
    for x, y in zip(a, b, strict=True):
        if x == y:
            continue
        try:
            if abs(float(x)) < 1e-10 and abs(float(y)) < 1e-10:
                continue
        except ValueError:
            pass
        return False
    return True


OUTPUTS = [
    (page.relative_to(ROOT).as_posix(), args, block)
    for page in PAGES
    for args, block in OUTPUT.findall(page.read_text(encoding="utf-8"))
]


def test_output_blocks_are_found() -> None:
    assert len(OUTPUTS) >= 1
    assert not _same_line("home: in 32 iterations", "home: in 31 iterations")
    assert _same_line("closure residual 6.21e-13", "closure residual 1.7e-13")


@pytest.mark.parametrize(("page", "args", "block"), OUTPUTS, ids=lambda x: str(x)[:40])
def test_quoted_output_is_current(
    page: str, args: str, block: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(ROOT)
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        main(shlex.split(args))
    doc_lines, run_lines = block.rstrip("\n").splitlines(), out.getvalue().rstrip("\n").splitlines()
    assert len(doc_lines) == len(run_lines), f"{page}: pm-pin {args}\n{out.getvalue()}"
    for d, r in zip(doc_lines, run_lines, strict=True):
        assert _same_line(d, r), (
            f"{page}: pm-pin {args}: the page has\n  {d}\nthe run prints\n  {r}"
        )
