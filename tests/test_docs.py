"""The documentation: the site builds with warnings as errors, from the same text as
the README and the docstrings, and nothing in the project points outside it."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from html.parser import HTMLParser
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _build_site(site: Path) -> str:
    """Build the site into ``site``; return everything mkdocs printed."""
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}
    # not -q: with -q, mkdocs hides the warnings from --strict and exits 0
    proc = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "-d", str(site)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
        env=env,
    )
    log = proc.stdout + proc.stderr
    assert proc.returncode == 0, log
    warnings = [line for line in log.splitlines() if "WARNING" in line]
    assert warnings == [], "\n".join(warnings)
    return log


class _Links(HTMLParser):
    """The links inside the page's article (its text, not the navigation bar)."""

    def __init__(self) -> None:
        super().__init__()
        self.depth = 0
        self.href: str | None = None
        self.text = ""
        self.links: list[tuple[str, str]] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        if tag == "article":
            self.depth += 1
        elif tag == "a" and self.depth:
            self.href, self.text = dict(attrs).get("href") or "", ""

    def handle_endtag(self, tag: str) -> None:
        if tag == "article":
            self.depth -= 1
        elif tag == "a" and self.href is not None:
            self.links.append((" ".join(self.text.split()), self.href))
            self.href = None

    def handle_data(self, data: str) -> None:
        if self.href is not None:
            self.text += data


@pytest.mark.integration
def test_site_builds_strict(tmp_path: Path) -> None:
    site = tmp_path / "site"
    _build_site(site)
    home = (site / "index.html").read_text()
    readme = (ROOT / "README.md").read_text()
    assert "106.4625" in readme and "106.4625" in home  # the README is the home page
    # every link of the README's text to docs/X.md is a working link to X/ on the home page
    wanted = re.findall(r"\[([^\]]+)\]\(docs/([\w-]+)\.md\)", readme)
    assert len(wanted) >= 5, wanted
    parser = _Links()
    parser.feed(home)
    found = set(parser.links)
    for text, page in wanted:
        link = (" ".join(text.split()), f"{page}/")
        assert link in found, f"README link [{text}](docs/{page}.md): not {link} on the home page"
        assert (site / page / "index.html").exists(), page
    assert not [h for _, h in parser.links if h.startswith("docs/")], parser.links
    api = (site / "api" / "index.html").read_text()
    # the API reference comes from the docstrings, units and all
    assert "slider travels" in api.lower() and "[m]" in api
    for page in ("paper", "kinematics", "workspace", "dynamics", "linuxcnc"):
        assert (site / page / "index.html").exists(), page


def test_nothing_points_outside_the_project() -> None:
    tracked = subprocess.run(
        ["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout.split()
    offenders = []
    for name in tracked:
        path = ROOT / name
        if path.suffix not in {".md", ".py", ".ipynb", ".toml", ".yml", ".yaml", ".txt"}:
            continue
        if name == "tests/test_docs.py":  # this test names what it looks for
            continue
        text = path.read_text(encoding="utf-8", errors="replace")
        if "../shared" in text or "DESIGN.md" in text:
            offenders.append(name)
    assert offenders == [], offenders
