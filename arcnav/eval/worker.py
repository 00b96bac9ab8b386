"""What runs on a Dask worker: the plugin that holds a worker's :class:`~arcnav.eval.task.TaskCache`, and the
task function (this module imports ``distributed``; :mod:`arcnav.eval.engine` imports it only for a sweep)."""
from __future__ import annotations

import contextlib
import signal
import threading
from typing import Any

from distributed import WorkerPlugin, get_worker

from arcnav.eval.task import Task, TaskCache, TaskResult, run_task

__all__ = ["PLUGIN_NAME", "EvalWorkerPlugin", "IgnoreInterrupt", "remote_task"]

PLUGIN_NAME = "arcnav-eval"


class EvalWorkerPlugin(WorkerPlugin):
    """One :class:`TaskCache` per worker process (the maps, libraries and planning contexts its tasks share)."""

    idempotent = True
    name = PLUGIN_NAME

    def setup(self, worker: Any) -> None:
        self.cache = TaskCache()

    def teardown(self, worker: Any) -> None:
        self.cache = TaskCache()


class IgnoreInterrupt(WorkerPlugin):
    """The workers of arcnav's own LocalCluster ignore SIGINT: a Ctrl-C in the terminal reaches the whole process
    group, and it is the sweep's (the driver stops them), not theirs to die of with a traceback each."""

    idempotent = True
    name = "arcnav-eval-ignore-sigint"

    def setup(self, worker: Any) -> None:
        if threading.current_thread() is threading.main_thread():
            signal.signal(signal.SIGINT, signal.SIG_IGN)


def remote_task(t: Task) -> TaskResult:
    """What a worker runs: :func:`~arcnav.eval.task.run_task` with the worker's cache (a fresh one elsewhere)."""
    cache = None
    with contextlib.suppress(ValueError):   # not inside a worker
        cache = getattr(get_worker().plugins.get(PLUGIN_NAME), "cache", None)
    return run_task(t, cache)
