"""One ROS 2 context per process: init, nodes, spinning, shutdown.

rclpy's own signal handlers are not installed (``SignalHandlerOptions.NO``): the CLI's
:class:`~arcnav.signals.SignalGuard` turns SIGINT and SIGTERM into one safe stop,
as ``arcnav run`` does. :meth:`RosSession.spin` therefore waits in short slices, each inside
the guard's ``critical()`` block, so a signal is raised within ``slice_s`` and only between
slices (never inside rclpy's C++), and the nodes' own shutdown (stop the robot, release it,
say so on the status topics) runs before the context is shut down.

Discovery is whatever the environment says (``ROS_DOMAIN_ID``,
``ROS_AUTOMATIC_DISCOVERY_RANGE``); ``domain_id`` overrides the domain (the tests use one
per process with ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``).
"""
from __future__ import annotations

import contextlib
import logging
import time
from collections.abc import Callable, Sequence
from contextlib import AbstractContextManager
from typing import Any, TypeVar

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

__all__ = ["RosSession", "node_log"]

N = TypeVar("N", bound=Node)

log = logging.getLogger(__name__)


class RosSession:
    """A context, an executor and the nodes added to it (a context manager)."""

    def __init__(self, args: Sequence[str] | None = None, domain_id: int | None = None,
                 critical: Callable[[], AbstractContextManager[Any]] | None = None) -> None:
        """``critical``: entered around every slice of spinning (the CLI's ``SignalGuard.critical``), so a
        signal is raised between slices, never inside rclpy (pybind11 turns an exception raised in its
        C++ into a RuntimeError and leaves the executor in a bad state)."""
        self.critical = critical or contextlib.nullcontext
        self.context = Context()
        rclpy.init(args=["arcnav", *args] if args is not None else None, context=self.context, domain_id=domain_id,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.nodes: list[Node] = []

    def add(self, node: N) -> N:
        self.nodes.append(node)
        self.executor.add_node(node)
        return node

    def spin_once(self, timeout_s: float = 0.05) -> None:
        with self.critical():
            self.executor.spin_once(timeout_sec=timeout_s)

    def spin(self, until: Callable[[], bool] | None = None, timeout_s: float | None = None, slice_s: float = 0.05) -> bool:
        """Spin until ``until()`` is true (True) or ``timeout_s`` passed (False); forever without either."""
        t_end = None if timeout_s is None else time.monotonic() + timeout_s
        while self.context.ok():
            if until is not None and until():
                return True
            if t_end is not None and time.monotonic() >= t_end:
                return False
            self.spin_once(slice_s)
        return until() if until is not None else False

    def close(self) -> None:
        """Shut every node down (its own ``shutdown()`` first, when it has one), then the context."""
        for node in reversed(self.nodes):
            stop: Any = getattr(node, "shutdown", None)
            if callable(stop):
                try:
                    stop()
                except Exception as exc:  # noqa: BLE001  (every node gets its shutdown)
                    log.warning("%s: shutdown failed: %s", node.get_name(), exc)
        with contextlib.suppress(Exception):
            self.executor.shutdown(timeout_sec=1.0)
        for node in reversed(self.nodes):
            with contextlib.suppress(Exception):
                node.destroy_node()
        self.nodes.clear()
        with contextlib.suppress(Exception):
            rclpy.try_shutdown(context=self.context)

    def __enter__(self) -> RosSession:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def node_log(node: Node, level: str, message: str) -> None:
    """Log ``message`` on ``node``'s logger at ``level`` (rclpy wants one severity per call site)."""
    logger = node.get_logger()
    if level == "error":
        logger.error(message)
    elif level == "warning":
        logger.warning(message)
    else:
        logger.info(message)
