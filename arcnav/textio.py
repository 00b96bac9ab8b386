"""Files in and out: reading a user's text file with errors that name it, and writing outputs
so that nothing half-written is ever left (the one place that does either).

Writing: :func:`atomic_write_text` / :func:`atomic_write_bytes` and the
:func:`atomic_output` context manager (for writers that want a path, such as
matplotlib, Pillow or Rerun) write a temporary file in the target's directory,
flush and fsync it, then rename it over the target, so a reader (or a
concurrent writer) only ever sees the old file or the whole new one.
:func:`check_writable` proves an output path can be written before a long job
starts. :class:`LineLog` appends JSON-lines records that are flushed and
fsynced one by one and never leaves a torn last line: a write that fails part
way is cut back to the last whole line before the error is raised.
"""
from __future__ import annotations

import contextlib
import json
import os
import stat
import tempfile
from collections.abc import Iterator
from os import PathLike
from pathlib import Path
from typing import Any

from arcnav.errors import InputError

__all__ = ["read_text_file", "read_document", "read_mapping", "OutputError", "atomic_write_text", "atomic_write_bytes", "atomic_output",
           "check_writable", "LineLog"]


class OutputError(InputError):
    """An output file cannot be written (exit 2 at the CLI, one line naming the file)."""


def _umask() -> int:
    """The process's umask, read without changing it where the OS says it (Linux), else by setting it back."""
    with contextlib.suppress(OSError, ValueError), open("/proc/self/status", encoding="ascii") as fh:
        for line in fh:
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _reason(exc: BaseException) -> str:
    return getattr(exc, "strerror", None) or str(exc) or type(exc).__name__


@contextlib.contextmanager
def atomic_output(path: str | PathLike[str], source: str | None = None) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success it replaces ``path`` atomically.

    Whatever the body writes to the yielded path is fsynced and renamed over
    ``path`` when the body returns; if the body raises, the temporary file is
    removed and ``path`` is untouched. OS errors become :class:`OutputError`
    naming ``source`` (default: the path).
    """
    p = Path(path)
    src = str(p) if source is None else source
    try:
        # the temporary name keeps the target's suffix (writers such as matplotlib pick the format from it)
        fd, tmp_name = tempfile.mkstemp(prefix=f".{p.stem}.", suffix=f".tmp{p.suffix}", dir=p.parent if str(p.parent) else ".")
    except OSError as exc:
        raise OutputError(src, f"cannot be written ({_reason(exc)})") from None
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        yield tmp
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        # mkstemp makes the file 0600; the output gets the mode a plain open() would give it (the umask's), or
        # the mode of the file it replaces
        try:
            mode = stat.S_IMODE(os.stat(p).st_mode)
        except OSError:
            mode = 0o666 & ~_umask()
        os.chmod(tmp, mode)
        os.replace(tmp, p)
        with contextlib.suppress(OSError):  # make the rename itself durable
            dfd = os.open(p.parent if str(p.parent) else ".", os.O_RDONLY)
            try:
                os.fsync(dfd)
            finally:
                os.close(dfd)
    except OSError as exc:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise OutputError(src, f"cannot be written ({_reason(exc)})") from None
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


def atomic_write_bytes(path: str | PathLike[str], data: bytes, source: str | None = None) -> None:
    """Write ``data`` to ``path`` atomically (see :func:`atomic_output`)."""
    with atomic_output(path, source) as tmp, open(tmp, "wb") as fh:
        fh.write(data)
        fh.flush()


def atomic_write_text(path: str | PathLike[str], text: str, source: str | None = None) -> None:
    """Write UTF-8 ``text`` to ``path`` atomically (see :func:`atomic_output`)."""
    atomic_write_bytes(path, text.encode("utf-8"), source)


def check_writable(path: str | PathLike[str], source: str | None = None) -> None:
    """Raise :class:`OutputError` unless a file can be created at ``path`` now.

    The directory must exist, ``path`` must not be a directory, and a file must
    actually be creatable beside it (this catches read-only file systems and
    permissions even for root, which ``os.access`` does not).
    """
    p = Path(path)
    src = str(p) if source is None else source
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.exists():
        raise OutputError(src, f"directory {parent} does not exist")
    if not parent.is_dir():
        raise OutputError(src, f"{parent} is not a directory")
    if p.is_dir():
        raise OutputError(src, "is a directory")
    if p.exists() and not p.is_file():
        raise OutputError(src, "exists and is not a regular file")
    try:
        fd, tmp_name = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".probe", dir=parent)
    except OSError as exc:
        raise OutputError(src, f"cannot be written ({_reason(exc)})") from None
    os.close(fd)
    with contextlib.suppress(OSError):
        os.unlink(tmp_name)


class LineLog:
    """A log of text lines, each flushed (and fsynced) as it is written, never torn.

    ``LineLog.open(path)`` truncates (or creates) ``path``. :meth:`write_line`
    writes one whole line with ``os.write`` (looping over short writes); if any
    write fails, the file is cut back to the end of the last whole line and an
    :class:`OutputError` naming the file is raised, and the log is marked broken
    (later writes raise at once). ``fsync`` per line makes each line survive a
    power loss once written; turn it off for fast tests of long logs.
    """

    def __init__(self, fd: int, name: str, fsync: bool = True) -> None:
        self._fd: int | None = fd
        self.name = name
        self.fsync = bool(fsync)
        self._good = 0
        self.broken: str | None = None
        self.lines = 0

    @classmethod
    def open(cls, path: str | PathLike[str], source: str | None = None, fsync: bool = True) -> LineLog:
        p = Path(path)
        src = str(p) if source is None else source
        if p.is_dir():
            raise OutputError(src, "is a directory")
        try:
            fd = os.open(p, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        except OSError as exc:
            raise OutputError(src, f"cannot be written ({_reason(exc)})") from None
        return cls(fd, src, fsync=fsync)

    @property
    def closed(self) -> bool:
        return self._fd is None

    def write_line(self, line: str) -> None:
        """Append ``line`` plus a newline (``line`` must not contain one)."""
        if self._fd is None:
            raise OutputError(self.name, "the log is closed")
        if self.broken is not None:
            raise OutputError(self.name, f"cannot be written ({self.broken})")
        data = (line.rstrip("\n") + "\n").encode("utf-8")
        view = memoryview(data)
        done = 0
        try:
            while done < len(data):
                n = os.write(self._fd, view[done:])
                if n <= 0:
                    raise OSError(28, "no space left on device")
                done += n
            if self.fsync:
                os.fsync(self._fd)
        except OSError as exc:
            self.broken = _reason(exc)
            with contextlib.suppress(OSError):
                os.ftruncate(self._fd, self._good)
                os.lseek(self._fd, self._good, os.SEEK_SET)
            raise OutputError(self.name, f"cannot be written ({self.broken}); it ends with the last whole line") from None
        self._good += len(data)
        self.lines += 1

    def close(self) -> None:
        """Close the file (idempotent)."""
        if self._fd is not None:
            fd, self._fd = self._fd, None
            with contextlib.suppress(OSError):
                os.close(fd)

    def __enter__(self) -> LineLog:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def read_text_file(path: str | PathLike[str], what: str, source: str | None = None,
                   max_bytes: int | None = None) -> str:
    """The UTF-8 text of ``path`` (a BOM is dropped).

    Raises :class:`InputError` naming ``source`` (default: the path) when the file is
    missing, a directory or not a regular file, larger than ``max_bytes``, unreadable,
    empty, or not UTF-8. ``what`` names the kind of file expected ("map file",
    "primitive library file", ...) for the directory message.
    """
    p = Path(path)
    src = str(p) if source is None else source
    try:
        if not p.exists():
            raise InputError(src, "no such file")
        if p.is_dir():
            raise InputError(src, f"is a directory, not a {what}")
        if not p.is_file():
            raise InputError(src, "is not a regular file")
        if max_bytes is not None:
            size = p.stat().st_size
            if size > max_bytes:
                raise InputError(src, f"file is {size} bytes, too large for a {what}")
        data = p.read_bytes()
    except InputError:
        raise
    except (OSError, ValueError) as exc:
        raise InputError(src, f"cannot be read ({getattr(exc, 'strerror', None) or exc})") from None
    if not data.strip():
        raise InputError(src, "file is empty")
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise InputError(src, f"is not UTF-8 text (byte {exc.start})") from None


def read_document(path: str | PathLike[str], what: str, fmt: str | None = None) -> Any:
    """The parsed JSON or YAML document of a file (``fmt`` ``"json"`` / ``"yaml"``; default by the
    suffix: ``.json`` is JSON, anything else YAML).

    Raises :class:`InputError` naming the file: those of :func:`read_text_file`,
    ``not valid JSON: <why> at line L column C`` or ``not valid YAML at line L``.
    """
    p = Path(path)
    text = read_text_file(p, what)
    kind = fmt if fmt is not None else ("json" if p.suffix.lower() == ".json" else "yaml")
    if kind == "json":
        try:
            return json.loads(text)
        except json.JSONDecodeError as exc:
            raise InputError(p, f"not valid JSON: {exc.msg} at line {exc.lineno} column {exc.colno}") from None
    import yaml  # noqa: PLC0415

    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        raise InputError(p, f"not valid YAML{where}") from None


def read_mapping(path: str | PathLike[str], what: str, fmt: str | None = None) -> dict[str, Any]:
    """:func:`read_document` of a file whose document must be a mapping (``InputError`` otherwise)."""
    data = read_document(path, what, fmt)
    if not isinstance(data, dict):
        raise InputError(Path(path), f"must contain a mapping, got {type(data).__name__}")
    return data
