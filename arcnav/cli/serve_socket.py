"""The Unix-socket side of ``arcnav serve --socket``: many clients at once, each in its own thread.

* Each accepted connection is served by a thread of its own (at most ``max_clients`` at once; one
  more is told ``busy`` in one error line and closed), so a client that stalls blocks nobody else.
* A connection idle for ``idle_timeout_s`` (no complete request line) is closed after an error line
  saying so; a client that hangs up, resets or sends garbage ends only its own connection.
* The main thread only accepts. On SIGINT/SIGTERM (raised there by the signal guard) it stops
  accepting, closes the reading side of every connection (a blocked read sees end of stream) and
  waits for each thread to write the answer it is working on, then the service exits 130/143.

Memory: glibc's malloc arenas are capped at two (:func:`limit_malloc_arenas`), so a thread per
connection does not make the RSS grow with every new thread's arena.

Requests are answered concurrently: :class:`~arcnav.planning.service.Planner` is safe for threads, and
the compiled search releases the GIL.
"""
from __future__ import annotations

import contextlib
import errno
import logging
import socket
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from arcnav.errors import InputError
from arcnav.planning.serve_protocol import ServeLimits, encode_response, error_response, read_line

__all__ = ["SocketOptions", "serve_socket", "limit_malloc_arenas"]

log = logging.getLogger(__name__)

#: accept() errors that pass when connections close (out of descriptors or buffers): wait, do not stop
_TRANSIENT_ACCEPT = {errno.EMFILE, errno.ENFILE, errno.ENOBUFS, errno.ENOMEM, errno.ECONNABORTED}


@dataclass(frozen=True)
class SocketOptions:
    """How many clients at once, how long one may be idle, and how long a stop waits for answers."""

    max_clients: int = 64
    idle_timeout_s: float = 120.0
    drain_timeout_s: float = 60.0   # beyond the longest plan a request may ask for, the stop gives up waiting

    def __post_init__(self) -> None:
        if isinstance(self.max_clients, bool) or not isinstance(self.max_clients, int) or not 1 <= self.max_clients <= 4096:
            raise InputError("--max-clients", f"must be an integer in 1 .. 4096, got {self.max_clients!r}")
        if not 0.0 < float(self.idle_timeout_s) <= 86400.0:
            raise InputError("--idle-timeout", f"must be in (0, 86400] s, got {self.idle_timeout_s!r}")
        if not 0.0 < float(self.drain_timeout_s) <= 1e6:
            raise InputError("drain_timeout_s", f"must be in (0, 1e6] s, got {self.drain_timeout_s!r}")


class _Connection:
    """One client: its socket, its thread, and whether a request of it is being answered."""

    def __init__(self, conn: socket.socket, number: int) -> None:
        self.conn = conn
        self.number = number
        self.busy = False
        self.thread: threading.Thread | None = None

    def close_reading(self) -> None:
        with contextlib.suppress(OSError):
            self.conn.shutdown(socket.SHUT_RD)


def _send(conn: socket.socket, text: str) -> bool:
    """Write one line; ``False`` if the client is gone (hung up, reset, or not reading until the timeout)."""
    try:
        conn.sendall(text.encode("utf-8"))
        return True
    except (BrokenPipeError, ConnectionResetError, TimeoutError, OSError):
        return False


def _serve_client(c: _Connection, ready_line: str, answer_line: Callable[[bytes], str | None],
                  limits: ServeLimits, opts: SocketOptions, stopping: threading.Event) -> None:
    conn = c.conn
    try:
        conn.settimeout(opts.idle_timeout_s)
        if not _send(conn, ready_line):
            return
        with conn.makefile("rb") as rf:
            while not stopping.is_set():
                try:
                    line = read_line(rf, limits.max_line_bytes)
                except TimeoutError:
                    _send(conn, encode_response(error_response(
                        f"idle for {opts.idle_timeout_s:g} s: closing the connection")))
                    return
                except (ConnectionResetError, OSError):
                    return
                if line is None:
                    return   # the client closed its side (or the service is stopping)
                c.busy = True
                try:
                    out = answer_line(line)
                    if out is not None and not _send(conn, out):
                        log.info("client %d went away before its answer", c.number)
                        return
                finally:
                    c.busy = False
    except Exception:   # never let one connection's trouble reach the service
        log.exception("client %d: connection failed", c.number)
    finally:
        with contextlib.suppress(OSError):
            conn.close()


def limit_malloc_arenas(arenas: int = 2) -> bool:
    """Cap glibc's malloc arenas for this process (``mallopt(M_ARENA_MAX)``); ``False`` where there is no glibc.

    glibc gives each new thread an arena of its own (up to eight per core), and memory freed in one is not
    reused by another: with a thread per connection the service's RSS grew 29 MB over 15 000 requests from
    20 clients, and 5.5 MB with two arenas (``benchmarks/bench_serve_soak.py``). Call it before the
    connection threads start; it changes nothing for the planning, which releases the GIL in one thread
    per request either way.
    """
    import ctypes  # noqa: PLC0415
    import ctypes.util  # noqa: PLC0415

    name = ctypes.util.find_library("c")
    if not name:
        return False
    try:
        libc = ctypes.CDLL(name)
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    m_arena_max = -8   # <malloc.h>
    return bool(mallopt(ctypes.c_int(m_arena_max), ctypes.c_int(int(arenas))))


def serve_socket(path: Path, ready_line: str, answer_line: Callable[[bytes], str | None],
                 check: Callable[[], None], limits: ServeLimits | None = None,
                 opts: SocketOptions | None = None, announce: Callable[[str], None] | None = None) -> None:
    """Accept clients on a Unix-domain socket at ``path`` until a signal (module doc); remove it at exit.

    ``answer_line`` maps a request line to its response line (:func:`~arcnav.planning.serve_protocol.answer_line`
    bound to the planner); ``check`` runs between accepts (the signal guard's ``recheck``); ``announce``
    writes the ready line once the socket listens (stdout).
    """
    limits = limits or ServeLimits()
    opts = opts or SocketOptions()
    if not limit_malloc_arenas():
        log.info("malloc arenas not capped (no glibc): RSS may grow with many connection threads")
    if path.exists():
        path.unlink()   # a stale socket of an earlier service (checked to be a socket by the caller)
    srv = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    conns: list[_Connection] = []
    stopping = threading.Event()
    lock = threading.Lock()
    count = 0
    try:
        srv.bind(str(path))
        srv.listen(socket.SOMAXCONN)
        if announce is not None:
            announce(ready_line)
        while True:
            check()
            try:
                conn, _ = srv.accept()
            except OSError as exc:
                if exc.errno not in _TRANSIENT_ACCEPT:
                    raise
                log.warning("accept: %s (waiting for connections to close)", exc.strerror)
                time.sleep(0.1)
                continue
            count += 1
            with lock:
                conns[:] = [c for c in conns if c.thread is not None and c.thread.is_alive()]
                full = len(conns) >= opts.max_clients
            if full:
                conn.settimeout(1.0)
                _send(conn, encode_response(error_response(
                    f"busy: {opts.max_clients} clients are connected (the limit, --max-clients); try again")))
                with contextlib.suppress(OSError):
                    conn.close()
                log.warning("client %d refused: %d clients connected", count, opts.max_clients)
                continue
            c = _Connection(conn, count)
            c.thread = threading.Thread(target=_serve_client, name=f"serve-client-{count}", daemon=True,
                                        args=(c, ready_line, answer_line, limits, opts, stopping))
            with lock:
                conns.append(c)
            c.thread.start()
    finally:
        stopping.set()
        srv.close()
        path.unlink(missing_ok=True)
        with lock:
            live = [c for c in conns if c.thread is not None and c.thread.is_alive()]
        busy = sum(c.busy for c in live)
        if live:
            log.info("stopping: %d connection(s) open, %d answer(s) under way", len(live), busy)
        for c in live:
            c.close_reading()   # a thread waiting for a line sees end of stream; one answering finishes first
        for c in live:
            assert c.thread is not None
            c.thread.join(opts.drain_timeout_s)
            if c.thread.is_alive():
                log.warning("client %d: its answer was not written within %g s", c.number, opts.drain_timeout_s)
