"""mkdocs hook: the README is the site's home page.

``docs/index.md`` is one line, ``--8<-- "README.md"``. The hook puts the README's text
in its place itself, before any markdown extension runs, and rewrites the README's
links to ``docs/...`` (relative to the repository, as on GitHub) to be relative to
the docs folder, where the home page lives. Leaving the include to
``pymdownx.snippets`` would be too late: it runs after this hook, so the links would
reach the site unchanged and point at ``docs/docs/...``.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

INCLUDE = '--8<-- "README.md"'


def readme_as_home_page(readme: str) -> str:
    """The README's markdown with its ``](docs/X)`` links made ``](X)``."""
    return re.sub(r"\]\(docs/", "](", readme)


def on_page_markdown(markdown: str, page: Any, config: Any, **_: Any) -> str:
    if page.file.src_uri != "index.md":
        return markdown
    if INCLUDE not in markdown:
        raise ValueError(f"docs/index.md must hold the line {INCLUDE}")
    root = Path(config["config_file_path"]).parent
    readme = (root / "README.md").read_text(encoding="utf-8")
    return markdown.replace(INCLUDE, readme_as_home_page(readme))
