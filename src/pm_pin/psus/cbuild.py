"""Small C shared libraries built on first use with the system's compiler, and cached.

A library is keyed by a hash of its source, the compiler and the flags, and kept in
:func:`cache_dir`; it is written atomically, so a half-built one is never loaded.
Without a compiler, or where the build fails, the callers get None and run their
Python fallback. Used by :mod:`pm_pin.psus.compiled` (the servo-loop C kinematics),
:mod:`pm_pin.psus.cbatch` (the batch inverse kinematics) and :mod:`pm_pin.psus.cdynamics`
(the one-motion inverse dynamics' kinematics).
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path


def cache_dir() -> Path:
    """Where built libraries are kept: ``$PM_PIN_CACHE_DIR`` or ``~/.cache/pm_pin``."""
    env = os.environ.get("PM_PIN_CACHE_DIR")
    return Path(env) if env else Path.home() / ".cache" / "pm_pin"


def find_compiler(compiler: str | None = None) -> str | None:
    """The C compiler to use: ``compiler``, else ``$CC``, else ``cc`` or ``gcc`` on the path."""
    return compiler or os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")


def build_library(
    source: str, cc: str, stem: str, flags: tuple[str, ...] = ("-O2",)
) -> Path | None:
    """The shared library of ``source`` built with ``cc`` (cached by a hash of both), or None.

    None when the build fails or the cache directory cannot be written.
    """
    digest = hashlib.sha256(" ".join((source, cc, *flags)).encode()).hexdigest()[:20]
    lib = cache_dir() / f"{stem}_{digest}.so"
    if lib.exists():
        return lib
    try:
        lib.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=lib.parent) as tmp:
            src = Path(tmp) / f"{stem}.c"
            src.write_text(source)
            out = Path(tmp) / lib.name
            proc = subprocess.run(
                [cc, *flags, "-shared", "-fPIC", "-o", str(out), str(src), "-lm"],
                capture_output=True,
                text=True,
                timeout=120,
            )
            if proc.returncode != 0:
                return None
            os.replace(out, lib)  # atomic: a half-built library is never loaded
    except (OSError, subprocess.TimeoutExpired):
        return None
    return lib
