"""The one local process pool of arcnav, for work that is a list of function calls rather than a sweep of tasks.

A sweep of plans or runs goes through ``arcnav eval`` (:mod:`arcnav.eval.engine`: Dask, a result
table, resumption). Work that is one function over a list -- the trials of a calibration experiment
(:mod:`arcnav.sim.experiment`), the transition pairs (:mod:`arcnav.sim.transitions`), a benchmark's
maps -- goes through :func:`process_map` here: results in the order of the items, a progress callback,
and the workers ignore SIGINT (a Ctrl-C reaches this process, which shuts the pool down and re-raises).
"""
from __future__ import annotations

import multiprocessing
import signal
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from typing import TypeVar

__all__ = ["process_map"]

T = TypeVar("T")
R = TypeVar("R")


def _worker_init() -> None:   # the parent handles Ctrl-C; a worker killed mid-task would lose its result silently
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def process_map(fn: Callable[[T], R], items: Sequence[T], jobs: int,
                progress: Callable[[int, int], None] | None = None, on_result: Callable[[R], None] | None = None,
                start_method: str | None = None) -> list[R]:
    """``[fn(x) for x in items]`` on ``jobs`` worker processes (in this process when ``jobs <= 1``).

    ``fn`` and the items must pickle (a module-level function). ``on_result(r)`` and then
    ``progress(done, total)`` are called after each result, in the items' order (a benchmark writes its
    rows as they come). ``start_method``: ``fork``, ``spawn`` or ``forkserver`` (default: the platform's).
    """
    n = len(items)
    out: list[R] = []

    def got(r: R) -> None:
        out.append(r)
        if on_result is not None:
            on_result(r)
        if progress is not None:
            progress(len(out), n)

    if jobs <= 1 or n <= 1:
        for x in items:
            got(fn(x))
        return out
    ctx = multiprocessing.get_context(start_method) if start_method else None
    with ProcessPoolExecutor(max_workers=min(int(jobs), n), mp_context=ctx, initializer=_worker_init) as ex:
        for r in ex.map(fn, items):
            got(r)
    return out
