"""A sweep on ``dask.distributed``: submit the tasks, collect rows as they finish, retry tasks whose worker died.

:func:`connect` gives a :class:`Cluster`: by default a ``LocalCluster`` on this machine (one worker
process per core, one thread each, listening on 127.0.0.1 only, no dashboard), or a client of an
existing scheduler (``--scheduler tcp://HOST:8786``, or the scheduler file a SLURM job wrote). Every
worker gets :class:`EvalWorkerPlugin`, which keeps a :class:`~arcnav.eval.task.TaskCache` per worker
process, so the tasks of one map share its planning context.

:func:`run_sweep` keeps one task per worker thread in flight, so an interrupted sweep wastes little and
a cluster that grows (SLURM jobs starting) is used as it grows; the tasks that share a planning
context go to the workers that have built it (:class:`_Dispatch`), so a map's context is built by
as few workers as keep every worker busy. Each finished
task's row (and its run log, written by this process, so workers need not write anywhere) goes
into the :class:`~arcnav.eval.table.ResultTable` as it arrives, inside ``critical()`` (the CLI's
signal guard: Ctrl-C never tears a row). A task whose worker dies while running it (a crash, the
OOM killer, a node lost) is submitted again, at most ``retries`` more times, then recorded with
``status = "error"`` and the reason; on a ``LocalCluster`` the scheduler's own retry
(``distributed.scheduler.allowed-failures``) is turned off so that this count is exact, and its
nannies restart dead workers. On an existing cluster the scheduler's own setting applies first.

What workers must be able to read: arcnav itself (the same version: a task from another version is
refused, row ``error``), and at the same absolute paths as this machine, every map file (with a ROS
map's image), true-world file and library the sweep names, and the shipped ``primitives/`` and
``robots/`` files; a file that differs from the one the sweep was made with (its SHA-256) is
refused. Workers write nothing but arcnav's preparation cache (:mod:`arcnav.cache`): rows and logs come
back to this process.
"""
from __future__ import annotations

import contextlib
import logging
import os
import time
from collections import deque
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from contextlib import AbstractContextManager
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any, Protocol

from arcnav.errors import InputError
from arcnav.eval.table import ResultTable, log_path_for
from arcnav.eval.task import Task, TaskResult
from arcnav.textio import atomic_write_text

log = logging.getLogger(__name__)

__all__ = ["LOCAL_CLUSTER_CONFIG", "Cluster", "connect", "SweepStats", "run_sweep", "Listener", "pending_tasks", "iter_rows"]

@dataclass
class Cluster:
    """A Dask client and what to say about it; :meth:`close` ends what :func:`connect` started."""

    client: Any
    description: str
    local: Any = None          # the LocalCluster we started (None: an existing cluster)
    _config: Any = None

    def threads(self) -> int:
        try:
            return int(sum(self.client.nthreads().values()))
        except Exception:  # noqa: BLE001  (a scheduler that went away: the sweep reports it)
            return 0

    def workers(self) -> int:
        try:
            return len(self.client.nthreads())
        except Exception:  # noqa: BLE001
            return 0

    def close(self) -> None:
        with contextlib.suppress(Exception):
            self.client.close(timeout=10)
        if self.local is not None:
            with contextlib.suppress(Exception):
                self.local.close(timeout=10)
        if self._config is not None:
            self._config.__exit__(None, None, None)
            self._config = None


#: The Dask settings of arcnav's own LocalCluster (an existing cluster keeps its own; docs/sweeps.md suggests them):
#:
#: * ``allowed-failures: 0``: our own bounded retry counts exactly;
#: * no statistical profiler sampling the task thread every 10 ms (it costs the pure-Python planner and executor
#:   several per cent, and nobody reads it without a dashboard);
#: * event-loop health checks every second, not every 20 ms, and the system monitor every 2 s, not 0.5 s: on an idle
#:   LocalCluster of 2 workers the defaults cost 6 % of a core in the scheduler's process and 2.4 % in each worker
#:   (measured: 1.19 s and 0.48 s of CPU in 20 s), and every such wake-up takes the GIL from a running task; with
#:   these settings 0.2 s and 0.08 s. They only change how often Dask looks at itself (a blocked event loop is
#:   still reported after ``tick.limit``, 3 s).
LOCAL_CLUSTER_CONFIG: Mapping[str, Any] = MappingProxyType({
    "distributed.scheduler.allowed-failures": 0,
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.system-monitor.interval": "2s",
})


def _quiet_dask(verbose: bool) -> None:
    """Dask's own warnings about lost workers would break the progress bar; the sweep reports them itself."""
    level = logging.INFO if verbose else logging.CRITICAL
    for name in ("distributed", "tornado"):
        logging.getLogger(name).setLevel(level)


def connect(workers: int | None = None, scheduler: str | None = None, scheduler_file: str | None = None,
            timeout_s: float = 10.0, verbose: bool = False) -> Cluster:
    """A LocalCluster of ``workers`` processes (default: the cores) or a client of an existing scheduler.

    Raises :class:`InputError` naming the flag when the scheduler cannot be reached in ``timeout_s``.
    """
    import dask  # noqa: PLC0415
    from dask.distributed import Client, LocalCluster  # noqa: PLC0415

    from arcnav.eval.worker import PLUGIN_NAME, EvalWorkerPlugin, IgnoreInterrupt  # noqa: PLC0415
    from arcnav.signals import Interrupted, deferred, installed_guard  # noqa: PLC0415

    _quiet_dask(verbose)
    if scheduler is not None or scheduler_file is not None:
        flag, what = ("--scheduler", scheduler) if scheduler is not None else ("--scheduler-file", scheduler_file)
        if scheduler_file is not None and not Path(scheduler_file).is_file():
            raise InputError(flag, f"{scheduler_file}: no such scheduler file (dask scheduler --scheduler-file writes it)")
        try:
            client = Client(address=scheduler, scheduler_file=scheduler_file, timeout=f"{timeout_s}s",
                            set_as_default=False)
        except (OSError, TimeoutError, ValueError) as exc:
            raise InputError(flag, f"cannot reach a Dask scheduler at {what} within {timeout_s:g} s "
                                   f"({' '.join(str(exc).split())[:160]})") from None
        client.register_plugin(EvalWorkerPlugin(), name=PLUGIN_NAME)
        info = client.scheduler_info(n_workers=-1) if _takes_n_workers(client) else client.scheduler_info()
        return Cluster(client, f"the Dask scheduler at {info.get('address', what)} "
                               f"({len(info.get('workers', {}))} workers now)")
    n = int(workers) if workers is not None else (os.cpu_count() or 1)
    if n < 1:
        raise InputError("--workers", f"must be at least 1, got {n}")
    cfg = dask.config.set(LOCAL_CLUSTER_CONFIG)
    cfg.__enter__()
    # A Ctrl-C in the terminal reaches the whole process group, but it is the sweep's: the workers ignore SIGINT
    # (IgnoreInterrupt, also in the ones a nanny restarts). While the cluster starts:
    # * under the CLI's signal guard, a signal is held (deferred) and raised once the start is complete, or instead
    #   of the start's own error if it made the start fail (a worker killed by the Ctrl-C): never lost. A worker
    #   started in that window has not ignored SIGINT yet, so a terminal Ctrl-C may end it (the sweep stops anyway);
    # * without a guard (library use), SIGINT is ignored for the start, a disposition the workers inherit.
    guard = installed_guard()
    old = _ignore_sigint() if guard is None else None
    made: list[Any] = []   # what has started (closed again if the start fails or is interrupted)
    try:
        with deferred():
            # no dashboard; the scheduler's small HTTP server (health, metrics) on a free port of 127.0.0.1, not on
            # 8787 of every interface (a second sweep, or a dashboard of another cluster, would hold that)
            local = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                                 dashboard_address=None,
                                 scheduler_kwargs={"dashboard": False, "dashboard_address": "127.0.0.1:0"},
                                 silence_logs=logging.CRITICAL if not verbose else logging.INFO)
            made.append(local)
            client = Client(local, set_as_default=False)
            made.insert(0, client)
            client.register_plugin(IgnoreInterrupt(), name=IgnoreInterrupt.name)
            client.register_plugin(EvalWorkerPlugin(), name=PLUGIN_NAME)
    except BaseException as exc:
        for part in made:
            with contextlib.suppress(Exception):
                part.close(timeout=10)
        cfg.__exit__(None, None, None)
        if guard is not None and guard.first is not None and not isinstance(exc, KeyboardInterrupt):
            raise Interrupted(guard.first) from None
        raise
    finally:
        _restore_sigint(old)
    return Cluster(client, f"a LocalCluster of {n} worker process{'es' if n != 1 else ''} x 1 thread (127.0.0.1)",
                   local, cfg)


def _ignore_sigint() -> Any:
    import signal  # noqa: PLC0415
    import threading  # noqa: PLC0415

    if threading.current_thread() is not threading.main_thread():
        return None
    return signal.signal(signal.SIGINT, signal.SIG_IGN)


def _restore_sigint(old: Any) -> None:
    import signal  # noqa: PLC0415

    if old is not None:
        signal.signal(signal.SIGINT, old)


def _takes_n_workers(client: Any) -> bool:
    import inspect  # noqa: PLC0415

    return "n_workers" in inspect.signature(client.scheduler_info).parameters


class Listener(Protocol):
    """What the sweep tells its caller (the CLI's progress bar)."""

    def started(self, total: int, skipped: int, where: str) -> None: ...
    def finished(self, row: Mapping[str, Any]) -> None: ...
    def note(self, message: str) -> None: ...


@dataclass
class SweepStats:
    """What happened in a sweep."""

    total: int = 0              # tasks of the spec
    skipped: int = 0            # already in the table
    done: int = 0               # finished now (any status)
    errors: int = 0             # status "error" (the task could not run, or its worker died every time)
    retried: int = 0            # submissions after a worker died
    interrupted: bool = False
    keys: list[str] = field(default_factory=list)


def _log_file(logs: Path, t: Task) -> Path:
    return logs / (f"{t.key}.plan.json" if t.kind == "plan" else f"{t.key}.jsonl")


def _record(table: ResultTable, t: Task, res: TaskResult, logs: Path | None, attempts: int,
            critical: Callable[[], AbstractContextManager[Any]]) -> dict[str, Any]:
    row = dict(res.row)
    row["attempts"] = attempts
    with critical():
        if logs is not None and res.log_text is not None:
            f = _log_file(logs, t)
            atomic_write_text(f, res.log_text, f"the log {f}")
            row["log_path"] = log_path_for(f, table.path)
        table.append(row)
    return row


def _error_row(t: Task, reason: str) -> TaskResult:
    from datetime import UTC, datetime  # noqa: PLC0415

    return TaskResult({**t.params(), "status": "error", "success": False, "reason": reason,
                       "finished_at": datetime.now(UTC).isoformat(timespec="seconds")})


def pending_tasks(tasks: Sequence[Task], table: ResultTable, retry_errors: bool = False) -> list[Task]:
    """The tasks not yet in the table (with ``retry_errors``, also those recorded as ``error``)."""
    return [t for t in tasks if t.key not in table or (retry_errors and table.rows[t.key].get("status") == "error")]


def run_sweep(tasks: Sequence[Task], table: ResultTable, cluster: Cluster | None, *, logs: Path | None = None,
              retries: int = 3, retry_errors: bool = False, listener: Listener | None = None,
              result_timeout_s: float = 120.0,
              critical: Callable[[], AbstractContextManager[Any]] = contextlib.nullcontext,
              fn: Callable[[Task], TaskResult] | None = None,
              check: Callable[[], None] = lambda: None) -> SweepStats:
    """Run the tasks not yet in ``table`` on ``cluster`` (``None``: here, one after another); module doc.

    ``fn`` is what runs one task (:func:`remote_task`; tests pass others). A finished task whose result has not
    arrived ``result_timeout_s`` after its end is run again like one whose worker died (bounded by ``retries``).
    A KeyboardInterrupt
    (Ctrl-C, the CLI's SIGTERM) cancels what is in flight and goes on after the table is flushed. ``check``
    (the CLI's ``SignalGuard.recheck``) is called before each task here and on every turn of the wait for a
    cluster's results: it raises for a signal whose first raise library code swallowed.
    """
    if fn is None:
        from arcnav.eval.task import TaskCache, run_task  # noqa: PLC0415

        if cluster is None:
            cache = TaskCache()
            fn = lambda t: run_task(t, cache)  # noqa: E731
        else:
            from arcnav.eval.worker import remote_task  # noqa: PLC0415

            fn = remote_task
    todo = pending_tasks(tasks, table, retry_errors)
    st = SweepStats(total=len(tasks), skipped=len(tasks) - len(todo), keys=[t.key for t in tasks])
    if logs is not None:
        try:
            logs.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise InputError(str(logs), f"the log directory cannot be made ({exc.strerror or exc})") from None
    where = "this process" if cluster is None else cluster.description
    if listener is not None:
        listener.started(len(todo), st.skipped, where)

    def done(t: Task, res: TaskResult, attempts: int) -> None:
        row = _record(table, t, res, logs, attempts, critical)
        st.done += 1
        st.errors += row.get("status") == "error"
        if listener is not None:
            listener.finished(row)

    try:
        if cluster is None:
            for t in todo:
                check()
                done(t, fn(t), 1)
            check()
        else:
            _on_dask(todo, cluster, retries, done, st, listener, fn, result_timeout_s, check=check)
    except KeyboardInterrupt:
        st.interrupted = True
        raise
    finally:
        with critical():
            table.flush(force=True)
    return st


class _Dispatch:
    """Which task goes to which worker next: the tasks of one planning context (:func:`context_group`) stay on the
    workers that have built it, so each context is built by as few workers as keep them all busy.

    Each worker gets at most one task per thread at a time, submitted with a loose restriction to it
    (``workers=[addr], allow_other_workers=True``): when it dies, or another worker is idle and steals, the task
    runs elsewhere. One, not one running and one waiting: a worker that dies takes with it, as "killed"
    (``KilledWorker``), every task the scheduler had given it, so a task queued behind one that kills its
    worker would be charged for that crash and could use up its retries on a neighbour's fault. A worker
    reported dead (:meth:`lost`) gets nothing more, and the next call asks the scheduler which workers are
    left, so a retry is not sent to the dead worker's address (and from there, loosely, to a busy one).

    A free worker takes, in order: a task of a group it has already built; a task of the largest group no worker
    has started; a task of the largest group left (a second worker joins it, so the last group does not run on
    one worker while the others idle). Without known workers (an existing cluster whose workers have not started
    yet) nothing goes out: the sweep waits for one.
    """

    def __init__(self, todo: Sequence[Task], cluster: Cluster) -> None:
        from arcnav.eval.task import context_group  # noqa: PLC0415

        self.group = context_group
        self.cluster = cluster
        self.queues: dict[Any, deque[tuple[Task, int]]] = {}
        for t in todo:
            self.queues.setdefault(context_group(t), deque()).append((t, 1))
        self.warm: dict[str, set[Any]] = {}        # worker address -> the groups it has been given
        self.busy: dict[str, int] = {}             # worker address -> tasks of ours in flight there
        self.where: dict[Any, str] = {}            # future -> the worker it was given to
        self.threads: dict[str, int] = {}
        self.dead: set[str] = set()                # workers reported dead (addresses are not reused)
        self.at = -1e9

    def __bool__(self) -> bool:
        return any(self.queues.values())

    def again(self, t: Task, attempt: int) -> None:
        self.queues.setdefault(self.group(t), deque()).appendleft((t, attempt))

    def released(self, f: Any) -> None:
        w = self.where.pop(f, None)
        if w is not None and w in self.busy:
            self.busy[w] = max(0, self.busy[w] - 1)

    def lost(self, worker: str) -> None:
        """``worker`` died (a ``KilledWorker`` named it): nothing more goes there, and the next :meth:`next` asks
        the scheduler which workers are left (a dead worker's nanny starts a new one, under a new address)."""
        self.dead.add(worker)
        self.threads.pop(worker, None)
        self.at = -1e9   # (the refresh forgets what it held and built, as for any worker that left)

    def _refresh(self) -> None:
        if time.monotonic() - self.at < 1.0:
            return
        self.at = time.monotonic()
        try:
            self.threads = {str(w): int(n) for w, n in self.cluster.client.nthreads().items()
                            if str(w) not in self.dead}
        except Exception:  # noqa: BLE001  (a scheduler that went away: the futures say so)
            return
        for w in list(self.busy):
            if w not in self.threads:   # died (its nanny starts a new one, under a new address)
                self.busy.pop(w)
                self.warm.pop(w, None)

    def _take(self, w: str) -> tuple[Task, int] | None:
        live = {g: q for g, q in self.queues.items() if q}
        if not live:
            return None
        mine = [g for g in live if g in self.warm.get(w, ())]
        if mine:
            return live[max(mine, key=lambda g: len(live[g]))].popleft()
        started = set().union(*self.warm.values()) if self.warm else set()
        fresh = [g for g in live if g not in started]
        g = max(fresh or live, key=lambda g: len(live[g]))
        self.warm.setdefault(w, set()).add(g)
        return live[g].popleft()

    def next(self) -> list[tuple[Task, int, str]]:
        """The tasks to submit now, and the worker each is for (none while no worker is known)."""
        self._refresh()
        out: list[tuple[Task, int, str]] = []
        for w, n in sorted(self.threads.items(), key=lambda x: self.busy.get(x[0], 0)):
            while self.busy.get(w, 0) < n and (item := self._take(w)) is not None:
                self.busy[w] = self.busy.get(w, 0) + 1
                out.append((*item, w))
        return out


def _on_dask(todo: Sequence[Task], cluster: Cluster, retries: int, done: Callable[[Task, TaskResult, int], None],
             st: SweepStats, listener: Listener | None, fn: Callable[[Task], TaskResult],
             result_timeout_s: float = 120.0, poll_s: float = 1.0, check: Callable[[], None] = lambda: None) -> None:
    """Submit, collect, retry (module doc). Tasks go only to workers the scheduler lists, one per thread; every
    ``poll_s`` without a finished task the worker list is read again, so workers that join (SLURM jobs starting)
    get tasks at once, and a sweep that starts before any worker waits for the first."""
    import queue  # noqa: PLC0415

    from distributed.client import FutureCancelledError  # noqa: PLC0415
    from distributed.scheduler import KilledWorker  # noqa: PLC0415

    client = cluster.client
    plan = _Dispatch(todo, cluster)
    inflight: dict[Any, tuple[Task, int]] = {}
    finished: queue.Queue[Any] = queue.Queue()   # futures, as they finish (their callbacks run in Dask's thread)
    token = os.urandom(4).hex()
    waiting_since = time.monotonic()
    told = False

    def top_up() -> None:
        for t, attempt, w in plan.next():
            # loosely bound to its worker: when that dies (or another steals it), the task runs elsewhere
            f = client.submit(fn, t, key=f"arcnav-eval-{t.kind}-{t.key}-{token}-{attempt}", pure=False,
                              workers=[w], allow_other_workers=True)
            inflight[f] = (t, attempt)
            plan.where[f] = w
            f.add_done_callback(finished.put)

    def collect(f: Any) -> None:
        t, attempt = inflight.pop(f)
        plan.released(f)
        try:
            res = f.result(timeout=result_timeout_s)
        except (KilledWorker, TimeoutError) as exc:
            if isinstance(exc, KilledWorker):
                with contextlib.suppress(Exception):
                    plan.lost(str(exc.last_worker.address))
            # a worker that died while running it, or a finished task whose result never arrived (the worker
            # holding it died before it was fetched, and the scheduler did not bring it back: a sweep once
            # waited for ever there)
            lost = isinstance(exc, TimeoutError)
            with contextlib.suppress(Exception):
                f.release()
            what = (f"its result did not arrive within {result_timeout_s:g} s of its end" if lost
                    else "its worker died while running it")
            if attempt <= retries:
                st.retried += 1
                if listener is not None:
                    listener.note(f"{t.map.name} {t.query} seed {t.seed}: {what}: "
                                  f"trying again ({attempt + 1} of {retries + 1})")
                plan.again(t, attempt + 1)
                top_up()
                return
            res = _error_row(t, f"{what}, {attempt} time{'s' if attempt != 1 else ''} "
                                f"({' '.join(str(exc).split())[:200] or type(exc).__name__})")
        except FutureCancelledError:
            f.release()
            res = _error_row(t, "cancelled on the cluster")
        except Exception as exc:  # noqa: BLE001  (a failure of the cluster, not of the task: recorded)
            f.release()
            res = _error_row(t, f"{type(exc).__name__}: {' '.join(str(exc).split())[:200]}")
        else:
            f.release()   # the result is ours now: a worker that dies later must not recompute it
        top_up()          # the worker is free: its next task before this one's row is written
        done(t, res, attempt)

    top_up()
    try:
        while inflight or plan:
            check()
            if not inflight:   # no worker yet (an existing cluster), or every one died at once: wait for one
                if not told and listener is not None and time.monotonic() - waiting_since > 10.0:
                    listener.note("no Dask worker is connected to the scheduler: waiting for one to join")
                    told = True
                time.sleep(0.25)
                top_up()
                continue
            try:
                f = finished.get(timeout=poll_s)
            except queue.Empty:
                top_up()   # workers that joined meanwhile
                continue
            if f in inflight:   # (a callback of a future already collected: ignored)
                collect(f)
    finally:
        if inflight:
            with contextlib.suppress(Exception):
                client.cancel(list(inflight), force=True)
        inflight.clear()


def iter_rows(table: ResultTable, keys: Iterable[str]) -> Iterator[Mapping[str, Any]]:
    """The rows of ``keys`` (the sweep's tasks) that are in the table."""
    for k in keys:
        if k in table:
            yield table.rows[k]
