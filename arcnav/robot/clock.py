"""Time bases of the control loop: wall time, or a clock that moves only when slept on."""
from __future__ import annotations

import time
from typing import Protocol

__all__ = ["Clock", "MonotonicClock", "ManualClock"]


class Clock(Protocol):
    """Time base of the control loop (seconds)."""

    def now(self) -> float: ...

    def sleep_until(self, t_s: float) -> None: ...


class MonotonicClock:
    """Wall time (``time.monotonic``) with real sleeps."""

    def now(self) -> float:
        return time.monotonic()

    def sleep_until(self, t_s: float) -> None:
        dt = t_s - time.monotonic()
        if dt > 0:
            time.sleep(dt)


class ManualClock:
    """A clock that only moves when slept on (tests, offline runs): ``sleep_until`` jumps to ``t_s``."""

    def __init__(self, start_s: float = 0.0) -> None:
        self._t = float(start_s)

    def now(self) -> float:
        return self._t

    def sleep_until(self, t_s: float) -> None:
        self._t = max(self._t, float(t_s))

    def advance(self, dt_s: float) -> None:
        self._t += max(0.0, float(dt_s))
