"""The result table: one Parquet file, one row per task, written as rows arrive; nothing finished is lost.

``TABLE.parquet`` holds one row per finished task (:data:`COLUMNS`: the task's inputs, its outcome,
its figures, the path of its run log), keyed by :attr:`arcnav.eval.task.Task.key`. It is always a
whole, valid Parquet file: :class:`ResultTable` rewrites it atomically (a temporary file beside it,
fsync, rename; :func:`arcnav.textio.atomic_output`) at most every ``flush_s`` seconds while rows
arrive, and once more when the sweep ends or is interrupted, so a reader (``pyarrow.parquet.read_table``,
pandas, DuckDB, ``arcnav eval report``) sees the old table or the new one, never a torn one.

Between two rewrites each arriving row is first appended, whole and fsynced, to the journal
``TABLE.parquet.journal`` (JSON lines, :class:`arcnav.textio.LineLog`); :meth:`ResultTable.open`
folds a journal left by a sweep that was killed (SIGKILL, a power loss) into the table before
anything else, so even then every row that arrived is kept. ``TABLE.parquet.lock`` (an ``flock``)
keeps two sweeps from writing one table at once: the sweep that holds it unlinks it before it lets
go, and a sweep that acquires it checks that the file it locked is still the one at that path (else
it opens the path again), so a sweep that opened the file just before another's close never shares
the table with a third.

A row's ``log_path`` is relative to the table's directory (:func:`log_path_for`; absolute when
the log is not under the table's parent's parent), so the table and its logs can be read, moved
or copied together from anywhere: :func:`log_file` turns it back into a path.

Columns may be added in later versions, never renamed or dropped; a table written by an older
version is read and rewritten with the current columns (absent ones empty).
"""
from __future__ import annotations

import contextlib
import json
import logging
import math
import os
import time
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path
from typing import Any

from arcnav.errors import InputError
from arcnav.textio import LineLog, atomic_output, check_writable

log = logging.getLogger(__name__)

__all__ = ["write_result_rows", "BENCH_FORMAT",
           "COLUMNS", "TIMING_COLUMNS", "TABLE_FORMAT", "TABLE_VERSION", "ResultTable", "read_rows", "outcome",
           "log_path_for", "log_file"]

TABLE_FORMAT = "arcnav.eval"
TABLE_VERSION = 1

# (name, arrow type): the task, its outcome, its figures, where and how it ran
COLUMNS: tuple[tuple[str, str], ...] = (
    ("key", "string"), ("arcnav_version", "string"), ("spec", "string"), ("kind", "string"),
    ("map", "string"), ("map_name", "string"), ("map_sha256", "string"), ("resolution_m", "float64"),
    ("query", "string"), ("start_x_m", "float64"), ("start_y_m", "float64"), ("start_theta_rad", "float64"),
    ("goal_x_m", "float64"), ("goal_y_m", "float64"), ("goal_theta_rad", "float64"),
    ("tol_xy_m", "float64"), ("tol_theta_rad", "float64"),
    ("library", "string"), ("library_name", "string"), ("library_sha256", "string"),
    ("planner", "string"), ("time_limit_s", "float64"), ("seed", "int64"), ("weight", "float64"), ("risk_k", "float64"),
    ("clearance_m", "float64"),
    ("robot", "string"), ("mode", "string"), ("turn_scale", "float64"), ("drift_m", "float64"), ("noise", "float64"),
    ("tracker", "bool"), ("terrain", "string"), ("friction", "float64"), ("world", "string"), ("max_cycles", "int64"),
    ("command", "string"),
    # outcome
    ("status", "string"), ("success", "bool"), ("reason", "string"), ("true_reached", "bool"), ("collisions", "int64"),
    ("cycles", "int64"), ("replans", "int64"), ("contacts", "int64"),
    ("final_error_m", "float64"), ("final_error_theta_rad", "float64"), ("estimate_error_m", "float64"),
    ("plan_cycles", "int64"), ("plan_length_m", "float64"), ("length_m", "float64"),
    ("min_clearance_m", "float64"), ("body_clearance_m", "float64"), ("margin_m", "float64"),
    ("direction_changes", "int64"),
    ("expansions", "int64"), ("turn_flips", "int64"), ("smooth_evaluations", "int64"), ("smooth_stopped", "string"),
    ("plan_cost", "float64"), ("verify_failed", "bool"), ("corrections", "int64"), ("backoffs", "int64"),
    ("faults", "int64"),
    # figures of time (they vary with the machine and its load; everything above does not)
    ("planning_time_s", "float64"), ("replanning_time_median_s", "float64"), ("step_time_median_s", "float64"),
    ("wall_s", "float64"),
    # where and how it ran
    ("worker", "string"), ("finished_at", "string"), ("attempts", "int64"), ("log_path", "string"),
)
NAMES = tuple(n for n, _ in COLUMNS)
# what differs between two runs of the same task (machine, load, where it ran); everything else must not
TIMING_COLUMNS = frozenset({"planning_time_s", "replanning_time_median_s", "step_time_median_s", "wall_s", "worker",
                            "finished_at", "attempts", "log_path", "spec"})


def outcome(row: Mapping[str, Any]) -> dict[str, Any]:
    """The row without its :data:`TIMING_COLUMNS`: what a seeded task must reproduce exactly."""
    return {k: row.get(k) for k in NAMES if k not in TIMING_COLUMNS}


def log_path_for(log: str | os.PathLike[str], table_path: str | os.PathLike[str]) -> str:
    """The ``log_path`` column for ``log``: relative to the table's directory (module doc), POSIX separators."""
    log_abs = Path(log).resolve()
    base = Path(table_path).resolve().parent
    try:
        rel = os.path.relpath(log_abs, base)
    except ValueError:   # another drive
        return log_abs.as_posix()
    if rel.startswith(os.pardir + os.sep + os.pardir + os.sep) or rel == os.pardir + os.sep + os.pardir:
        return log_abs.as_posix()
    return Path(rel).as_posix()


def log_file(row: Mapping[str, Any], table_path: str | os.PathLike[str]) -> Path | None:
    """The run log / plan file of a row of the table at ``table_path`` (``None`` when it kept none)."""
    lp = row.get("log_path")
    if not lp:
        return None
    p = Path(str(lp))
    return p if p.is_absolute() else Path(table_path).parent / p


def _schema() -> Any:
    import pyarrow as pa  # noqa: PLC0415

    types = {"string": pa.string(), "float64": pa.float64(), "int64": pa.int64(), "bool": pa.bool_()}
    return pa.schema([(n, types[t]) for n, t in COLUMNS],
                     metadata={"format": TABLE_FORMAT, "version": str(TABLE_VERSION)})


def _clean(v: Any) -> Any:
    """JSON/Arrow-ready scalars: numpy values to Python, non-finite floats to None."""
    if v is None or isinstance(v, (str, bool)):
        return v
    if hasattr(v, "item"):   # numpy scalar
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def _normalise(row: Mapping[str, Any]) -> dict[str, Any]:
    return {n: _clean(row.get(n)) for n in NAMES}


def read_rows(path: str | os.PathLike[str]) -> list[dict[str, Any]]:
    """The rows of a result table (a Parquet file written by :class:`ResultTable`); InputError naming it otherwise."""
    import pyarrow as pa  # noqa: PLC0415
    import pyarrow.parquet as pq  # noqa: PLC0415

    p = Path(path)
    if not p.exists():
        raise InputError(str(path), "no such table")
    try:
        tab = pq.read_table(p)
    except (pa.ArrowException, OSError) as exc:
        raise InputError(str(path), f"is not a readable Parquet table ({' '.join(str(exc).split())})") from None
    meta = tab.schema.metadata or {}
    if meta.get(b"format") != TABLE_FORMAT.encode():
        raise InputError(str(path), f"is a Parquet file but not an {TABLE_FORMAT} result table (no 'format' metadata)")
    if "key" not in tab.column_names:
        raise InputError(str(path), "has no 'key' column")
    return [_normalise(r) for r in tab.to_pylist()]


class ResultTable:
    """The table of a sweep, open for appending rows (module doc). Use :meth:`open` (and ``with``)."""

    def __init__(self, path: Path, rows: dict[str, dict[str, Any]], journal: LineLog | None, lock_fd: int,
                 flush_s: float) -> None:
        self.path = path
        self.rows = rows
        self._journal: LineLog | None = journal
        self._lock_fd: int | None = lock_fd
        self.flush_s = float(flush_s)
        self._dirty = False
        self._last = time.monotonic()
        self.writes = 0

    @property
    def journal_path(self) -> Path:
        return self.path.with_name(self.path.name + ".journal")

    @classmethod
    def open(cls, path: str | os.PathLike[str], flush_s: float = 2.0, fsync: bool = True) -> ResultTable:
        """Open (or create) the table at ``path``: lock it, read it, fold in a journal left behind."""
        import fcntl  # noqa: PLC0415

        p = Path(path)
        check_writable(p, str(path))
        lock = p.with_name(p.name + ".lock")
        fd = _lock(lock, str(path), fcntl)
        try:
            rows: dict[str, dict[str, Any]] = {}
            if p.exists():
                for r in read_rows(p):
                    rows[str(r["key"])] = r
            jpath = p.with_name(p.name + ".journal")
            recovered = 0
            if jpath.exists():   # a journal is newer than the table it sits beside (a row run again with --retry-errors)
                for r in _journal_rows(jpath):
                    if r.get("key"):
                        nr = _normalise(r)
                        if rows.get(str(r["key"])) != nr:
                            rows[str(r["key"])] = nr
                            recovered += 1
            tab = cls(p, rows, None, fd, flush_s)
            if recovered or (jpath.exists() and not p.exists()):
                log.warning("%s: %d row(s) recovered from the journal a stopped sweep left", p, recovered)
                tab._write()
            tab._journal = LineLog.open(jpath, str(jpath), fsync=fsync)
            return tab
        except BaseException:
            with contextlib.suppress(OSError):
                os.close(fd)
            raise

    def __enter__(self) -> ResultTable:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __contains__(self, key: object) -> bool:
        return key in self.rows

    def __len__(self) -> int:
        return len(self.rows)

    def append(self, row: Mapping[str, Any]) -> None:
        """Add a finished task's row: journalled now, in the Parquet file at the next flush."""
        r = _normalise(row)
        if self._journal is None:
            raise ValueError("the table is closed")
        self._journal.write_line(json.dumps(r, allow_nan=False))
        self.rows[str(r["key"])] = r
        self._dirty = True
        self.flush(force=False)

    def flush(self, force: bool = True) -> None:
        """Rewrite the Parquet file now (``force``) or when ``flush_s`` has passed since the last rewrite."""
        if not self._dirty and self.path.exists():
            return
        if not force and time.monotonic() - self._last < self.flush_s:
            return
        self._write()

    def _write(self) -> None:
        import pyarrow as pa  # noqa: PLC0415
        import pyarrow.parquet as pq  # noqa: PLC0415

        t0 = time.monotonic()
        tab = pa.Table.from_pylist(list(self.rows.values()), schema=_schema())
        with atomic_output(self.path, str(self.path)) as tmp:
            pq.write_table(tab, tmp, compression="zstd")
        self._dirty = False
        self.writes += 1
        self._last = time.monotonic()
        # a big table is rewritten less often: at most ~10 % of the time goes to rewriting it
        self.flush_s = max(self.flush_s, 10.0 * (self._last - t0))

    def close(self) -> None:
        """Write the table, drop the journal (every row is in the table now), release the lock.

        The lock file is unlinked while the lock is still held, and only then is its descriptor closed:
        a sweep that opened the old file meanwhile and gets its lock after the close finds that the
        path no longer names the file it locked, and starts again (:func:`_lock`).
        """
        try:
            if self._journal is not None:
                self.flush(force=True)
                self._journal.close()
                self._journal = None
                with contextlib.suppress(OSError):
                    self.journal_path.unlink()
        finally:
            if self._lock_fd is not None:
                with contextlib.suppress(OSError):
                    self.path.with_name(self.path.name + ".lock").unlink()   # still holding the lock
                with contextlib.suppress(OSError):
                    os.close(self._lock_fd)                                  # releases it
                self._lock_fd = None

    def select(self, keys: Iterable[str]) -> list[dict[str, Any]]:
        """The rows of ``keys`` that are in the table, in the order given."""
        return [self.rows[k] for k in keys if k in self.rows]


_LOCK_ATTEMPTS = 20


def _lock(lock: Path, source: str, fcntl: Any) -> int:
    """An open descriptor of ``lock`` holding its ``flock``; :class:`InputError` when another sweep holds it.

    A lock file is unlinked by the sweep that holds it when it closes (:meth:`ResultTable.close`), so a
    lock taken on a descriptor opened before that names a file that is gone: after acquiring, the
    descriptor's file must still be the one at ``lock`` (same device and inode), else it is closed and
    the path opened again (a new file, or the one another sweep has just created and locked).
    """
    for _ in range(_LOCK_ATTEMPTS):
        try:
            fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            raise InputError(source, f"cannot be locked ({exc.strerror or exc})") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            raise InputError(source, f"another arcnav eval is writing this table (it holds {lock})") from None
        try:
            held = os.fstat(fd)
            now = os.stat(lock)
        except FileNotFoundError:
            now = None
        except OSError:
            os.close(fd)
            raise
        if now is not None and (held.st_dev, held.st_ino) == (now.st_dev, now.st_ino):
            return fd
        log.debug("%s: the lock file was replaced while it was being locked: locking it again", lock)
        os.close(fd)
    raise InputError(source, f"cannot be locked ({lock} keeps being replaced)")


def _journal_rows(path: Path) -> Iterator[dict[str, Any]]:
    """The whole lines of a journal (a torn last line, from a kill mid-write, is skipped)."""
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError as exc:
        raise InputError(str(path), f"cannot be read ({exc.strerror or exc})") from None
    for line in text.splitlines():
        with contextlib.suppress(json.JSONDecodeError):
            r = json.loads(line)
            if isinstance(r, dict):
                yield r


# -- benchmark results -------------------------------------------------------------------

BENCH_FORMAT = "arcnav.bench"
BENCH_VERSION = 1


def _deep_clean(v: Any) -> Any:
    """:func:`_clean` through dicts, lists, tuples and numpy arrays."""
    if isinstance(v, Mapping):
        return {str(k): _deep_clean(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_deep_clean(x) for x in v]
    if hasattr(v, "tolist") and not hasattr(v, "is_integer"):   # a numpy array (not a numpy float)
        return _deep_clean(v.tolist())
    if isinstance(v, os.PathLike):
        return os.fspath(v)
    return _clean(v)


def write_result_rows(path: str | os.PathLike[str], rows: Iterable[Mapping[str, Any]], what: str = "--json",
                      **meta: Any) -> None:
    """Write a benchmark's result rows, the one writer of the benchmarks' tables (atomically: a reader sees the
    old file or the new one).

    ``*.parquet``: one row per result (the columns are the union of the rows' keys; nested values as JSON text;
    ``meta`` in the schema's metadata under ``arcnav.bench``). Anything else: one JSON document
    ``{"format": "arcnav.bench", "version": 1, ...meta, "runs": [rows]}``. Non-finite numbers are written as null.
    ``what`` names the output in errors (the flag).
    """
    out = Path(path)
    data = [{str(k): _deep_clean(v) for k, v in r.items()} for r in rows]
    meta_c = {str(k): _deep_clean(v) for k, v in meta.items()}
    if out.suffix.lower() == ".parquet":
        import pyarrow as pa  # noqa: PLC0415
        import pyarrow.parquet as pq  # noqa: PLC0415

        cols: dict[str, None] = {}
        for r in data:
            cols.update(dict.fromkeys(r))
        flat = [{c: (json.dumps(r.get(c), default=str) if isinstance(r.get(c), (dict, list)) else r.get(c))
                 for c in cols} for r in data]
        table = pa.Table.from_pylist(flat) if flat else pa.table({})
        doc = {"format": BENCH_FORMAT, "version": BENCH_VERSION, **meta_c}
        table = table.replace_schema_metadata({b"arcnav.bench": json.dumps(doc, default=str).encode()})
        with atomic_output(out, f"{what} {out}") as tmp:
            pq.write_table(table, str(tmp))
        return
    from arcnav.textio import atomic_write_text  # noqa: PLC0415

    doc = {"format": BENCH_FORMAT, "version": BENCH_VERSION, **meta_c, "runs": data}
    atomic_write_text(out, json.dumps(doc, indent=1, default=str, allow_nan=False) + "\n", f"{what} {out}")
