"""An external pose tracker: ``t,x,y,theta`` lines on a localhost UDP port, the newest fresh fix."""
from __future__ import annotations

import logging
import math
import socket
from collections.abc import Sequence

from arcnav import se2
from arcnav.errors import InputError
from arcnav.robot.clock import Clock, MonotonicClock

__all__ = ["UdpTracker"]

log = logging.getLogger(__name__)


class UdpTracker:
    """External pose fixes from a UDP socket on localhost.

    Each datagram holds one or more lines ``t,x,y,theta`` (s, m, m, rad; world
    frame); malformed lines are counted (``rejected``) and logged, never
    raised. :meth:`latest` returns the newest fix (largest ``t``) if it arrived
    within ``max_age_s`` (by ``clock``), with ``sigma`` ``(x_m, y_m, theta_rad)``.

    Parameters
    ----------
    port : int
        UDP port to bind (0: any free port; read it back from ``port``).
    sigma : (3,) floats
        Standard deviation of a fix (m, m, rad), as the tracker states it.
    max_age_s : float
        Fixes older than this are ignored.
    """

    def __init__(self, port: int = 0, host: str = "127.0.0.1", sigma: Sequence[float] = (0.005, 0.005, 0.01),
                 max_age_s: float = 1.0, clock: Clock | None = None) -> None:
        self.sigma = tuple(float(s) for s in sigma)
        if len(self.sigma) != 3 or any(not (s > 0 and math.isfinite(s)) for s in self.sigma):
            raise InputError("tracker", f"sigma must be three positive numbers, got {sigma!r}")
        self.max_age_s = float(max_age_s)
        self.clock: Clock = clock or MonotonicClock()
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self._sock.bind((host, int(port)))
        except OSError as exc:
            self._sock.close()
            raise InputError(f"udp://{host}:{port}", f"cannot bind the tracker socket ({exc.strerror or exc})") from None
        self._sock.setblocking(False)
        self.host, self.port = self._sock.getsockname()[:2]
        self._fix: tuple[float, tuple[float, float, float]] | None = None
        self._received_s = -math.inf
        self.rejected = 0
        self.accepted = 0

    def poll(self) -> None:
        """Drain the socket, keeping the newest fix."""
        while True:
            try:
                data = self._sock.recv(65536)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                return
            for line in data.decode("utf-8", "replace").splitlines():
                if not line.strip():
                    continue
                try:
                    t, x, y, th = (float(v) for v in line.split(","))
                    if not all(math.isfinite(v) for v in (t, x, y, th)):
                        raise ValueError("not finite")
                except ValueError:
                    self.rejected += 1
                    log.warning("tracker: ignored line %r (want t,x,y,theta)", line[:80])
                    continue
                self.accepted += 1
                if self._fix is None or t >= self._fix[0]:
                    self._fix = (t, (x, y, float(se2.wrap_angle(th))))
                    self._received_s = self.clock.now()

    def latest(self) -> tuple[float, tuple[float, float, float], tuple[float, float, float]] | None:
        """``(t, pose, sigma)`` of the newest fresh fix, or ``None``."""
        self.poll()
        if self._fix is None or self.clock.now() - self._received_s > self.max_age_s:
            return None
        return self._fix[0], self._fix[1], self.sigma  # type: ignore[return-value]

    def close(self) -> None:
        self._sock.close()
