"""A content-keyed disk cache for preparation that depends only on its inputs (swept footprints, tables).

Entries live under the user's cache directory (``platformdirs.user_cache_dir("arcnav")``,
``ARCNAV_CACHE_DIR`` overrides it), one file per entry, named by the SHA-256 of
everything the value depends on: the entry's kind and format version, arcnav's
version and the caller's key material (the library content, the settings).
Nothing is trusted: an entry is used only when its header (magic, format, the
same key) and the SHA-256 of its payload check out and the caller's ``decode``
accepts it; anything else (a truncated file, a flipped byte, an entry of an
older format, a FIFO or a device where an entry should be: such paths are
opened non-blocking and refused unless they are regular files) is logged,
rebuilt and replaced. Entries are written atomically
(a temporary file in the same directory, fsync, rename), so processes that
build the same entry at the same time never read a half-written one; the last
rename wins and both wrote the same bytes. Payloads are bytes the caller
encodes (WKB geometry, ``numpy.save`` arrays without pickle): a cache file is
data, never code.

:class:`DiskCache` ``(None)`` is a cache that stores nothing (``--no-cache``).

:meth:`DiskCache.get_or_build_shared` builds a list of independent entries *cooperatively*: processes
of one machine (the workers of a sweep, two ``arcnav plan`` at once) that need the same missing entries
at the same time each build a different share of them instead of every one building all. Before
building an entry a process claims it (a ``.claim`` file beside the entry, created exclusively, holding
host, pid and time); entries another process has claimed are left to it and read back once written. A
claim whose process has gone (same host, pid not alive) or that is older than ``stale_s`` is broken
and the entry built here, so a killed worker never stalls the others: the worst case is the work done
twice, never a wrong or a missing value (both would write the same bytes).
"""
from __future__ import annotations

import contextlib
import hashlib
import io
import json
import logging
import os
import socket
import stat
import struct
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
from numpy.typing import NDArray

from arcnav.textio import atomic_write_bytes

__all__ = ["DiskCache", "default_cache_dir", "content_key", "pack_arrays", "unpack_arrays"]

log = logging.getLogger(__name__)
T = TypeVar("T")

_MAGIC = b"ARCNAVC1"
_HEADER = struct.Struct("<8s32s32sQ")  # magic, key (sha256), payload sha256, payload length


def default_cache_dir() -> Path:
    """``$ARCNAV_CACHE_DIR`` or the user's cache directory for arcnav."""
    env = os.environ.get("ARCNAV_CACHE_DIR")
    if env:
        return Path(env)
    import platformdirs  # noqa: PLC0415

    return Path(platformdirs.user_cache_dir("arcnav", appauthor=False))


def _canonical(obj: Any) -> Any:
    if isinstance(obj, Mapping):
        return {str(k): _canonical(v) for k, v in sorted(obj.items(), key=lambda kv: str(kv[0]))}
    if isinstance(obj, (list, tuple)):
        return [_canonical(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return {"__array__": obj.dtype.str, "shape": list(obj.shape),
                "sha256": hashlib.sha256(np.ascontiguousarray(obj).tobytes()).hexdigest()}
    if isinstance(obj, (np.floating, float)):
        return float(obj).hex()      # exact: 0.1 and 0.1000000001 are different keys
    if isinstance(obj, (np.integer, int, bool, str)) or obj is None:
        return obj.item() if isinstance(obj, np.generic) else obj
    if isinstance(obj, bytes):
        return {"__bytes__": hashlib.sha256(obj).hexdigest()}
    raise TypeError(f"cannot key a cache entry on {type(obj).__name__}")


def content_key(kind: str, version: int, material: Any) -> bytes:
    """The 32-byte key of an entry: SHA-256 of kind, format version, arcnav's version and ``material``."""
    from arcnav import __version__  # noqa: PLC0415

    doc = json.dumps({"kind": kind, "version": int(version), "arcnav": __version__, "key": _canonical(material)},
                     sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(doc.encode("utf-8")).digest()


def pack_arrays(arrays: Mapping[str, NDArray[Any]]) -> bytes:
    """Arrays as bytes (``numpy.savez``, no pickle)."""
    buf = io.BytesIO()
    np.savez(buf, allow_pickle=False, **{k: np.asarray(v) for k, v in arrays.items()})
    return buf.getvalue()


def unpack_arrays(data: bytes, names: Sequence[str] | None = None) -> dict[str, NDArray[Any]]:
    """The arrays of :func:`pack_arrays` (raises ``ValueError`` on anything else; never unpickles)."""
    with np.load(io.BytesIO(data), allow_pickle=False) as z:
        out = {k: z[k] for k in z.files}
    if names is not None and set(names) != set(out):
        raise ValueError(f"expected arrays {sorted(names)}, got {sorted(out)}")
    return out


class DiskCache:
    """Entries under ``root`` (``None``: a cache that never stores or finds anything)."""

    def __init__(self, root: str | os.PathLike[str] | None) -> None:
        self.root = None if root is None else Path(root)
        self.hits = 0
        self.misses = 0
        self.rejected = 0

    @classmethod
    def default(cls, enabled: bool = True) -> DiskCache:
        return cls(default_cache_dir() if enabled else None)

    @property
    def enabled(self) -> bool:
        return self.root is not None

    def path_of(self, kind: str, key: bytes) -> Path:
        assert self.root is not None
        h = key.hex()
        return self.root / kind / h[:2] / f"{h}.bin"

    def _read(self, path: Path, key: bytes) -> bytes | None:
        try:
            raw = _read_regular(path)
        except FileNotFoundError:
            return None
        except _NotRegular as exc:
            log.warning("cache entry %s is not a regular file (%s): ignoring it, rebuilding the entry", path, exc)
            self.rejected += 1
            return None
        except OSError as exc:
            log.warning("cache entry %s cannot be read (%s): rebuilding it", path, exc)
            return None
        n = _HEADER.size
        if len(raw) < n:
            log.warning("cache entry %s is truncated: rebuilding it", path)
            self.rejected += 1
            return None
        magic, k, digest, length = _HEADER.unpack(raw[:n])
        payload = raw[n:]
        if magic != _MAGIC or k != key or length != len(payload) or hashlib.sha256(payload).digest() != digest:
            log.warning("cache entry %s is corrupt or stale: rebuilding it", path)
            self.rejected += 1
            return None
        return payload

    def get_or_build(self, kind: str, version: int, material: Any, build: Callable[[], T],
                     encode: Callable[[T], bytes], decode: Callable[[bytes], T]) -> T:
        """The cached value for ``(kind, version, material)``, else ``build()`` (and store it)."""
        if self.root is None:
            return build()
        key = content_key(kind, version, material)
        path = self.path_of(kind, key)
        found, cached = self._lookup(path, key, decode)
        if found:
            return cached  # type: ignore[return-value]
        self.misses += 1
        value = build()
        self._store(path, key, encode(value))
        return value

    def _store(self, path: Path, key: bytes, data: bytes) -> None:
        header = _HEADER.pack(_MAGIC, key, hashlib.sha256(data).digest(), len(data))
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            # the write goes to a new temporary file renamed over the entry: a FIFO or device at the entry's
            # path is replaced, never opened (nothing here can block on it)
            with contextlib.suppress(FileNotFoundError):
                mode = path.lstat().st_mode
                if not stat.S_ISREG(mode):
                    log.info("cache entry %s is %s: replacing it", path, _file_kind(mode))
            atomic_write_bytes(path, header + data)
        except Exception as exc:  # noqa: BLE001  (OSError, OutputError: a read-only cache must not stop a plan)
            log.warning("cannot write the cache entry %s (%s): going on without it", path, exc)

    def _lookup(self, path: Path, key: bytes, decode: Callable[[bytes], T]) -> tuple[bool, T | None]:
        """``(True, value)`` for a sound entry (counted as a hit), else ``(False, None)``."""
        payload = self._read(path, key)
        if payload is None:
            return False, None
        try:
            value = decode(payload)
        except Exception as exc:  # noqa: BLE001  (a payload the decoder refuses is rebuilt, never trusted)
            log.warning("cache entry %s does not decode (%s): rebuilding it", path, exc)
            self.rejected += 1
            return False, None
        self.hits += 1
        return True, value

    def get_or_build_shared(self, kind: str, version: int, items: Sequence[tuple[Any, Callable[[], T]]],
                            encode: Callable[[T], bytes], decode: Callable[[bytes], T], *,
                            stale_s: float = 30.0, poll_s: float = 0.01) -> list[T]:
        """The values of ``items`` (``(material, build)`` pairs, each an entry of ``kind``), built cooperatively
        with the other processes that need them now (module doc); in the order of ``items``.

        Without a root, every ``build()`` runs here. ``stale_s`` is how old a claim may be before it is broken
        (a claim's process on this host that is no longer alive is broken at once).
        """
        if self.root is None:
            return [build() for _, build in items]
        keys = [content_key(kind, version, material) for material, _ in items]
        paths = [self.path_of(kind, k) for k in keys]
        out: dict[int, T] = {}
        waiting: list[int] = []
        for i, (_, build) in enumerate(items):
            found, value = self._lookup(paths[i], keys[i], decode)
            if found:
                out[i] = value  # type: ignore[assignment]
            elif self._claim(paths[i], stale_s):
                out[i] = self._build_claimed(paths[i], keys[i], build, encode, decode)
            else:
                waiting.append(i)
        while waiting:
            still: list[int] = []
            for i in waiting:
                found, value = self._lookup(paths[i], keys[i], decode)
                if found:
                    out[i] = value  # type: ignore[assignment]
                elif self._claim(paths[i], stale_s):      # its claimant finished without writing, died or stalled
                    out[i] = self._build_claimed(paths[i], keys[i], items[i][1], encode, decode)
                else:
                    still.append(i)
            waiting = still
            if waiting:
                time.sleep(poll_s)
        return [out[i] for i in range(len(items))]

    def _build_claimed(self, path: Path, key: bytes, build: Callable[[], T], encode: Callable[[T], bytes],
                       decode: Callable[[bytes], T]) -> T:
        try:
            # looked up again now that it is ours: the process that held it may have written it and let go
            # between our first look and our claim (it writes before it lets go)
            found, value = self._lookup(path, key, decode)
            if found:
                return value  # type: ignore[return-value]
            self.misses += 1
            value = build()
            self._store(path, key, encode(value))
        finally:
            with contextlib.suppress(OSError):
                _claim_path(path).unlink()
        return value

    def _claim(self, path: Path, stale_s: float) -> bool:
        """Claim the entry at ``path`` for this process (True), or leave it to the live process that holds it."""
        claim = _claim_path(path)
        me = f"{socket.gethostname()} {os.getpid()} {time.time():.3f}\n".encode()
        for _ in range(2):
            try:
                claim.parent.mkdir(parents=True, exist_ok=True)
                fd = os.open(claim, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                if not _claim_is_dead(claim, stale_s):
                    return False
                log.debug("breaking the stale claim %s", claim)
                with contextlib.suppress(OSError):
                    claim.unlink()
                continue
            except OSError as exc:        # a read-only or full cache: build here, unshared
                log.debug("cannot claim %s (%s): building it here", path, exc)
                return True
            with contextlib.suppress(OSError):
                os.write(fd, me)
            os.close(fd)
            return True
        return True

    def clear(self) -> int:
        """Delete every entry; return how many."""
        if self.root is None or not self.root.exists():
            return 0
        n = 0
        for p in self.root.rglob("*.bin"):
            with contextlib.suppress(OSError):
                p.unlink()
                n += 1
        for p in self.root.rglob("*.claim"):
            with contextlib.suppress(OSError):
                p.unlink()
        return n


class _NotRegular(OSError):
    """A cache path that is a FIFO, a device, a socket or a directory: never opened for reading."""


def _read_regular(path: Path) -> bytes:
    """The bytes of the regular file at ``path``; :class:`_NotRegular` for anything else, without blocking.

    Opened with ``O_NONBLOCK`` (a FIFO opens at once instead of waiting for a writer; the flag does not
    change reads of a regular file) and checked with ``fstat`` on the open descriptor, so a FIFO or a
    device put in the cache directory (by accident, or to hang ``arcnav plan``) is refused, never read.
    """
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0) | getattr(os, "O_BINARY", 0)
    fd = os.open(path, flags)
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise _NotRegular(f"{_file_kind(st.st_mode)}")
        chunks: list[bytes] = []
        while True:
            chunk = os.read(fd, max(1 << 16, st.st_size + 1))
            if not chunk:
                return b"".join(chunks)
            chunks.append(chunk)
    finally:
        os.close(fd)


def _file_kind(mode: int) -> str:
    for test, name in ((stat.S_ISFIFO, "a FIFO"), (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                       (stat.S_ISSOCK, "a socket"), (stat.S_ISDIR, "a directory")):
        if test(mode):
            return name
    return "not a regular file"


def _claim_path(entry: Path) -> Path:
    return entry.with_suffix(".claim")


def _claim_is_dead(claim: Path, stale_s: float) -> bool:
    """Whether the claim at ``claim`` may be broken: its process (on this host) is gone, or it is ``stale_s`` old."""
    try:
        text = _read_regular(claim).decode("utf-8", errors="replace").split()
        age = time.time() - claim.stat().st_mtime
    except FileNotFoundError:
        return True            # released meanwhile: try again
    except _NotRegular as exc:
        log.warning("cache claim %s is not a regular file (%s): breaking it", claim, exc)
        return True            # not a claim any process made (a FIFO would hang whoever read it)
    except OSError:
        return False
    if age > stale_s:
        return True
    if len(text) >= 2 and text[0] == socket.gethostname():
        try:
            pid = int(text[1])
        except ValueError:
            return age > 1.0   # a claim being written, or garbage: give it a moment
        if pid == os.getpid():
            return False       # our own (another thread): wait for it
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return True
        except OSError:
            return False       # alive, another user's
        return False
    return len(text) < 2 and age > 1.0
