"""Small file helpers: write through a temporary file so nothing is left half-written."""

from __future__ import annotations

import io
import os
import tempfile
from pathlib import Path
from typing import Any


def _named(exc: OSError, target: Path) -> OSError:
    """The same error naming the file the caller asked for, not the temporary file."""
    return type(exc)(exc.errno, exc.strerror or str(exc), os.fspath(target))


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file in the same folder and a rename.

    An ``OSError`` names ``path`` (not the temporary file).
    """
    p = Path(path)
    try:
        _atomic_write(p, data)
    except OSError as exc:
        raise _named(exc, p) from None


def _atomic_write(p: Path, data: bytes) -> None:
    p.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=p.parent, prefix=f".{p.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())  # the data is on disk before the rename makes it visible
        # mkstemp makes the file private (0600); give it the usual umask mode
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, p)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def atomic_write_text(path: str | os.PathLike[str], text: str) -> None:
    """Write UTF-8 ``text`` to ``path`` atomically (see :func:`atomic_write_bytes`)."""
    atomic_write_bytes(path, text.encode("utf-8"))


def png_bytes(fig: Any, dpi: float | None = 110) -> bytes:
    """A matplotlib figure rendered to PNG; ``dpi=None`` keeps the figure's own resolution."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", **({} if dpi is None else {"dpi": dpi}))
    return buf.getvalue()


def write_png(fig: Any, path: str | os.PathLike[str], dpi: float | None = 110) -> Path:
    """Render a matplotlib figure to PNG and write it atomically; returns the path."""
    p = Path(path)
    atomic_write_bytes(p, png_bytes(fig, dpi))
    return p


def _existing_ancestor(p: Path) -> Path:
    q = p.resolve().parent
    while not q.exists():
        q = q.parent
    return q


class OutputSet:
    """Files written together or not at all.

    Each file is staged as a temporary file (written and flushed to disk) in
    the nearest folder that exists; :meth:`commit` creates the missing folders
    and renames every file into place. Leaving the ``with`` block by an
    exception (including Ctrl-C, or SIGTERM turned into ``SystemExit`` by the
    command line) removes every staged file: a command that fails, or is
    stopped, writes nothing.

    Example::

        with OutputSet() as out:
            out.add_text(folder / "a.csv", text)
            out.add_png(folder / "a.png", fig)
            written = out.commit()
    """

    def __init__(self) -> None:
        self._staged: list[tuple[str, Path]] = []
        self.created_folders: list[Path] = []

    def add_bytes(self, path: str | os.PathLike[str], data: bytes) -> Path:
        """Stage ``data`` for ``path``; returns the path it will have (an ``OSError`` names it)."""
        target = Path(path)
        if target.is_dir():
            raise IsADirectoryError(f"{target} is a folder, not a file")
        try:
            return self._stage(target, data)
        except OSError as exc:
            raise _named(exc, target) from None

    def _stage(self, target: Path, data: bytes) -> Path:
        fd, tmp = tempfile.mkstemp(
            dir=_existing_ancestor(target), prefix=f".{target.name}.", suffix=".tmp"
        )
        self._staged.append((tmp, target))
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        return target

    def add_text(self, path: str | os.PathLike[str], text: str) -> Path:
        """Stage UTF-8 ``text`` for ``path``."""
        return self.add_bytes(path, text.encode("utf-8"))

    def add_png(self, path: str | os.PathLike[str], fig: Any, dpi: float | None = 110) -> Path:
        """Stage a matplotlib figure as PNG for ``path``."""
        return self.add_bytes(path, png_bytes(fig, dpi))

    def commit(self) -> list[Path]:
        """Create the missing folders and move every staged file into place; returns the paths."""
        out = []
        for tmp, target in self._staged:
            try:
                folder = target.parent
                if not folder.exists():
                    folder.mkdir(parents=True)
                    self.created_folders.append(folder)
                os.replace(tmp, target)
            except OSError as exc:
                raise _named(exc, target) from None
            out.append(target)
        self._staged.clear()
        return out

    def discard(self) -> None:
        """Remove every staged file."""
        for tmp, _ in self._staged:
            Path(tmp).unlink(missing_ok=True)
        self._staged.clear()

    def __enter__(self) -> OutputSet:
        return self

    def __exit__(self, *exc: object) -> None:
        self.discard()
