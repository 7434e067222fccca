"""Study results on disk: a Parquet dataset, one row per candidate, never half-written.

The results ``PATH`` (e.g. ``results.parquet``) is a folder:

- ``part-00000-<digest>.parquet``, ...: the rows, written in parts as results
  arrive. Each part is written to a hidden temporary file, flushed to disk and
  renamed into place, so a part is either whole or absent, whatever kills the
  run;
- ``_study.json``: the spec (canonical form), its hash, the pm_pin version and
  the column list.

Readers skip names starting with ``_`` or ``.``, so the rows load in one line::

    pandas.read_parquet("results.parquet")
    polars.read_parquet("results.parquet/*.parquet")

The writer is idempotent on the candidate's key: a row whose key is already on
disk or in the buffer is dropped, so a result delivered twice (a retried task,
a resumed run) is stored once. A run resumed on the same folder skips every key
it finds there; it refuses a folder written for another spec or pm_pin version.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from pm_pin._io import atomic_write_bytes, atomic_write_text
from pm_pin.errors import InvalidArgument
from pm_pin.study.evaluate import software_version
from pm_pin.study.metrics import METRICS
from pm_pin.study.variables import Categorical

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd
    import pyarrow as pa

    from pm_pin.study.spec import StudySpec

META = "_study.json"
FORMAT = "pm_pin study results"


def row_schema(spec: StudySpec) -> pa.Schema:
    """The Arrow schema of a study's rows (the column order of :func:`evaluate_candidate`)."""
    import pyarrow as pa

    kinds = {"float": pa.float64(), "bool": pa.bool_(), "str": pa.string()}
    cols: list[tuple[str, pa.DataType]] = [
        ("candidate_id", pa.int64()),
        ("candidate_key", pa.string()),
        ("is_base", pa.bool_()),
    ]
    for v in spec.variables:
        cols.append((v.column, pa.string() if isinstance(v, Categorical) else pa.float64()))
    cols += [("status", pa.string()), ("reason", pa.string()), ("detail", pa.string())]
    cols += [(m, kinds[METRICS[m].kind]) for m in spec.task.metrics]
    cols += [
        ("feasible", pa.bool_()),
        ("violation", pa.float64()),
        ("pm_pin_version", pa.string()),
        ("spec_hash", pa.string()),
    ]
    return pa.schema(cols)


def read_meta(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The ``_study.json`` of a results folder (InvalidArgument ``results`` if it is not one)."""
    p = Path(path)
    meta = p / META
    if not p.is_dir() or not meta.is_file():
        raise InvalidArgument(
            "results", f"{p} is not a study results folder (no {META}); write one with run_study"
        )
    try:
        data = json.loads(meta.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InvalidArgument("results", f"{meta} cannot be read: {exc}") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise InvalidArgument("results", f"{meta} is not a {FORMAT} file")
    return data


def load_results(path: str | os.PathLike[str]) -> pd.DataFrame:
    """Every row of a results folder, ordered by candidate id (pandas)."""
    import pandas as pd

    read_meta(path)
    if not _parts(Path(path)):
        return pd.DataFrame(columns=read_meta(path)["columns"])
    df = pd.read_parquet(path)
    return df.sort_values("candidate_id", kind="stable").reset_index(drop=True)


def _parts(p: Path) -> list[Path]:
    return sorted(p.glob("part-*.parquet"))


class ResultsExist(InvalidArgument):
    """The results folder ``out`` exists and the run was not asked to resume it.

    Attributes:
        path: The folder.
    """

    def __init__(self, path: Path) -> None:
        self.path = path
        super().__init__(
            "out", f"{path} exists: continue it with resume=True, or choose another folder"
        )


class ResultStore:
    """The writer of a results folder (see the module docstring).

    Args:
        path: The results folder.
        spec: The study.
        resume: Continue an existing folder (same spec hash and pm_pin version);
            without it an existing ``path`` is refused.
        flush_rows: Write a part once this many rows are buffered.
        flush_seconds: ... or once the oldest buffered row is this old [s].
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        spec: StudySpec,
        resume: bool = False,
        flush_rows: int = 256,
        flush_seconds: float = 10.0,
    ) -> None:
        self.path = Path(path)
        self.spec = spec
        self.schema = row_schema(spec)
        self.flush_rows = max(1, int(flush_rows))
        self.flush_seconds = float(flush_seconds)
        self._buffer: list[dict[str, Any]] = []
        self._buffer_since = 0.0
        self._buffered: set[str] = set()
        self.written = 0
        if self.path.is_dir() and not any(self.path.iterdir()):
            self.path.rmdir()  # an empty folder (a run killed before its first write) is no study
        if self.path.exists():
            if not resume:
                raise ResultsExist(self.path)
            self._check_resumable()
            for stale in self.path.glob(".part-*.tmp"):  # a write cut short by a kill
                stale.unlink(missing_ok=True)
            self._done = self._read_keys()
        else:
            self.path.mkdir(parents=True)
            meta = {
                "format": FORMAT,
                "format_version": 1,
                "spec_hash": spec.hash,
                "pm_pin_version": software_version(),
                "name": spec.name,
                "source": spec.source,
                "columns": self.schema.names,
                "spec": spec.normalized,
            }
            atomic_write_text(self.path / META, json.dumps(meta, indent=1) + "\n")
            self._done = set()
        self._next_part = len(_parts(self.path))

    def _check_resumable(self) -> None:
        try:
            meta = read_meta(self.path)
        except InvalidArgument as exc:
            raise InvalidArgument("out", exc.reason) from None
        if meta.get("spec_hash") != self.spec.hash:
            raise InvalidArgument(
                "resume",
                f"{self.path} holds results of another spec (hash {meta.get('spec_hash')}, "
                f"this spec {self.spec.hash}): resume with the spec that wrote it, or choose "
                "another results folder",
            )
        if meta.get("pm_pin_version") != software_version():
            raise InvalidArgument(
                "resume",
                f"{self.path} was written by pm_pin {meta.get('pm_pin_version')}, this is "
                f"{software_version()}: results of two versions would mix; choose another "
                "results folder",
            )

    def _read_keys(self) -> set[str]:
        import pyarrow.parquet as pq

        keys: set[str] = set()
        for part in _parts(self.path):
            keys.update(pq.read_table(part, columns=["candidate_key"]).column(0).to_pylist())
        return keys

    # ------------------------------------------------------------------ API
    @property
    def done_keys(self) -> frozenset[str]:
        """Keys of every row on disk or buffered."""
        return frozenset(self._done | self._buffered)

    def existing_rows(self) -> dict[str, dict[str, Any]]:
        """The rows on disk, by key (the optimiser's resume replays them)."""
        import pyarrow.parquet as pq

        out: dict[str, dict[str, Any]] = {}
        for part in _parts(self.path):
            for row in pq.read_table(part, schema=self.schema).to_pylist():
                out[row["candidate_key"]] = row
        return out

    def add(self, rows: list[dict[str, Any]]) -> int:
        """Buffer the rows whose key is new (flushing when due); returns how many were new."""
        new = 0
        for row in rows:
            key = row["candidate_key"]
            if key in self._done or key in self._buffered:
                continue
            if not self._buffer:
                self._buffer_since = time.monotonic()
            self._buffer.append(row)
            self._buffered.add(key)
            new += 1
        if len(self._buffer) >= self.flush_rows or (
            self._buffer and time.monotonic() - self._buffer_since >= self.flush_seconds
        ):
            self.flush()
        return new

    def flush(self) -> None:
        """Write the buffered rows as one part (atomically)."""
        if not self._buffer:
            return
        import pyarrow as pa
        import pyarrow.parquet as pq

        table = pa.Table.from_pylist(self._buffer, schema=self.schema)
        keys = "".join(r["candidate_key"] for r in self._buffer)
        digest = hashlib.sha256(keys.encode("ascii")).hexdigest()[:8]
        buf = io.BytesIO()
        pq.write_table(table, buf)
        name = f"part-{self._next_part:05d}-{digest}.parquet"
        atomic_write_bytes(self.path / name, buf.getvalue())
        self._next_part += 1
        self.written += len(self._buffer)
        self._done |= self._buffered
        self._buffer.clear()
        self._buffered.clear()

    def close(self) -> None:
        """Flush what is buffered."""
        self.flush()

    def __enter__(self) -> ResultStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
