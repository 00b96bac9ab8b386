"""SIGINT and SIGTERM as one safe stop: never inside a bus transaction, never during the shutdown.

:class:`SignalGuard` installs handlers for SIGINT (Ctrl-C) and SIGTERM
(systemd, ``docker stop``, ``timeout``). The first signal raises
:class:`Interrupted` (a :class:`KeyboardInterrupt`, so code that already
handles Ctrl-C handles both) at the next safe point:

* outside any :meth:`SignalGuard.critical` block, at once (a planner or a
  sleep is interrupted where it is);
* inside one (a bus transaction: the bus enters ``critical()`` around every
  SDK call), when the block ends, so the SDK's port is never left busy.

After that first raise, and inside :meth:`SignalGuard.holding` (the
shutdown: stop the robot, torque off, the log's final line), every further
signal is only recorded (:attr:`SignalGuard.received`): a second Ctrl-C
cannot cut the shutdown short. Exit code ``128 + signal``: 130 for SIGINT,
143 for SIGTERM (:attr:`Interrupted.exit_code`).

Installing handlers is process state, so only the CLI does it (in the main
thread, for the duration of one command: ``with SignalGuard() as guard:``).

C code that calls back into Python (python-fcl's broad-phase callbacks, OMPL's
validity checkers) must not receive the exception: Cython swallows an
exception raised in a callback ("Exception ignored in ..."), so the stop would
be lost. Such calls run inside :func:`deferred`, which holds signals for the
block while a guard is installed (and does nothing otherwise).

Other code swallows it too: a library's bare ``except:``, a ``__del__``. CI
saw one: every Cython module with memoryviews registers its memoryview type
with ``collections.abc.Sequence`` when it is imported, inside a bare
``except: pass`` (Cython's ``MemoryView.pyx``), so a Ctrl-C that arrived
during the executor's first ``from scipy import ndimage`` went nowhere and the
run reached its goal. So a loop that must stop also calls
:meth:`SignalGuard.recheck` at its safe points (the executor before every
cycle, a sweep before every task, the planning service between requests),
which raises again for any signal received while the loop is still running.

Threads: Python runs signal handlers in the main thread, and only the main
thread can be interrupted by the raise. So :meth:`SignalGuard.critical` (and
:func:`deferred`) only count in the main thread; in any other thread (the
planning service's connection threads) they do nothing, and that thread is
stopped by the main thread's code (``arcnav serve --socket`` lets each
connection finish the answer under way).

That one
registry of the installed guard is the module's only state, as process-wide
as the signal handlers themselves.
"""
from __future__ import annotations

import contextlib
import logging
import signal
import threading
from collections.abc import Iterator, Sequence
from types import FrameType
from typing import Any

__all__ = ["Interrupted", "SignalGuard", "deferred", "installed_guard"]

log = logging.getLogger(__name__)

_INSTALLED: list[SignalGuard] = []   # the guard whose handlers are installed (innermost last)


def installed_guard() -> SignalGuard | None:
    """The guard whose handlers are installed now, or ``None`` (library use, no CLI command running)."""
    return _INSTALLED[-1] if _INSTALLED else None


def deferred() -> contextlib.AbstractContextManager[None]:
    """A block no signal interrupts while a guard is installed (module doc); raised when the block ends."""
    return _INSTALLED[-1].critical() if _INSTALLED else contextlib.nullcontext()


class Interrupted(KeyboardInterrupt):
    """A SIGINT or SIGTERM asked the program to stop."""

    def __init__(self, signum: int) -> None:
        self.signum = int(signum)
        super().__init__(self.signal_name)

    @property
    def signal_name(self) -> str:
        try:
            return signal.Signals(self.signum).name
        except ValueError:
            return f"signal {self.signum}"

    @property
    def exit_code(self) -> int:
        return 128 + self.signum


class SignalGuard:
    """Handlers for ``signals`` that stop safely (module doc). Use as a context manager."""

    def __init__(self, signals: Sequence[int] = (signal.SIGINT, signal.SIGTERM)) -> None:
        self.signals = tuple(int(s) for s in signals)
        self.received: list[int] = []
        self._depth = 0
        self._holding = 0
        self._raised = False
        self._old: dict[int, Any] = {}

    # -- installation -------------------------------------------------------------------
    def install(self) -> SignalGuard:
        for s in self.signals:
            self._old[s] = signal.signal(s, self._handle)
        _INSTALLED.append(self)
        return self

    def restore(self) -> None:
        for s, h in self._old.items():
            with contextlib.suppress(ValueError, TypeError):
                signal.signal(s, h)
        self._old.clear()
        if self in _INSTALLED:
            _INSTALLED.remove(self)

    def __enter__(self) -> SignalGuard:
        return self.install()

    def __exit__(self, *exc: object) -> None:
        self.restore()

    # -- state ------------------------------------------------------------------------
    @property
    def first(self) -> int | None:
        """The first signal received, or ``None``."""
        return self.received[0] if self.received else None

    @property
    def exit_code(self) -> int | None:
        return None if self.first is None else 128 + self.first

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        self.received.append(int(signum))
        if self._raised or self._holding or self._depth:
            log.info("signal %d held (%s)", signum, "shutdown" if self._holding else "in a transaction")
            return
        self._raised = True
        raise Interrupted(signum)

    def _raise_pending(self) -> None:
        if self.received and not self._raised and not self._holding and not self._depth:
            self._raised = True
            raise Interrupted(self.received[0])

    # -- blocks -----------------------------------------------------------------------
    @contextlib.contextmanager
    def critical(self) -> Iterator[None]:
        """A block no signal interrupts; a signal that arrived in it is raised when it ends normally.

        Outside the main thread it does nothing (module doc: the signal cannot interrupt that thread).
        """
        if threading.current_thread() is not threading.main_thread():
            yield
            return
        self._depth += 1
        try:
            yield
        finally:
            self._depth -= 1
        self._raise_pending()

    @contextlib.contextmanager
    def holding(self) -> Iterator[None]:
        """A block (the shutdown) during which every signal is only recorded; nothing is raised after it."""
        self._holding += 1
        try:
            yield
        finally:
            self._holding -= 1

    def recheck(self) -> None:
        """Raise :class:`Interrupted` if any signal was received, even one already raised (module doc).

        For a loop's safe points: the loop is still running, so a raise that
        happened was swallowed on its way (third-party code), and the stop it
        asked for must not be lost. Does nothing inside a critical or a holding
        block.
        """
        if self.received and not self._holding and not self._depth:
            if self._raised:
                log.warning("a %s raised earlier did not stop the loop (swallowed on its way): raising it again",
                            Interrupted(self.received[0]).signal_name)
            self._raised = True
            raise Interrupted(self.received[0])
