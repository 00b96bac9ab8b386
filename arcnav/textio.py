"""Reading a user's text file with errors that name it (the one place that does this)."""
from __future__ import annotations

from os import PathLike
from pathlib import Path

from arcnav.errors import InputError

__all__ = ["read_text_file"]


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
