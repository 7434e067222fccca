"""A table of named presets whose missing key says which names there are."""

from __future__ import annotations

import difflib
from typing import TypeVar

V = TypeVar("V")


class Presets(dict[str, V]):
    """A ``dict`` of presets by name; ``table["typo"]`` raises a ``KeyError`` listing them.

    Args:
        what: What the presets are, for the message (``motor``, ``lead screw``).
    """

    def __init__(self, what: str, items: dict[str, V]) -> None:
        super().__init__(items)
        self.what = what

    def __missing__(self, key: str) -> V:
        close = difflib.get_close_matches(str(key), list(self), n=1, cutoff=0.4)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise KeyError(
            f"unknown {self.what} preset {key!r}{hint}; the presets are: {', '.join(self)}"
        )
