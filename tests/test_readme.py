"""The README's Python examples run as written.

Every ```python block of README.md is executed, in the order it appears, in one
namespace (a reader pasting them one after the other into one session), with the
working directory a fresh temporary folder, so a block that names something not
defined above it, or a file that is not there, fails this test.
"""

from __future__ import annotations

import re
from pathlib import Path

import matplotlib
import pytest

ROOT = Path(__file__).resolve().parents[1]
BLOCK = re.compile(r"^```python\n(.*?)^```", re.DOTALL | re.MULTILINE)


def python_blocks(markdown: str) -> list[str]:
    """The code of every ```python block of ``markdown``, in order."""
    return BLOCK.findall(markdown)


def test_python_blocks_are_found() -> None:
    blocks = python_blocks((ROOT / "README.md").read_text(encoding="utf-8"))
    assert len(blocks) >= 3, "the README's tour has at least three Python blocks"
    assert python_blocks("x\n```python\na = 1\n```\n```sh\nb\n```\n") == ["a = 1\n"]


def test_readme_python_blocks_run_in_order(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    matplotlib.use("Agg")  # a block may draw; there is no screen
    monkeypatch.chdir(tmp_path)
    namespace: dict[str, object] = {"__name__": "__readme__"}
    blocks = python_blocks((ROOT / "README.md").read_text(encoding="utf-8"))
    for k, code in enumerate(blocks, start=1):
        try:
            exec(compile(code, f"README.md, python block {k}", "exec"), namespace)
        except Exception as exc:
            pytest.fail(f"README python block {k} fails: {type(exc).__name__}: {exc}\n{code}")
