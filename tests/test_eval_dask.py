"""arcnav eval on a LocalCluster of 2 workers: a sweep gives the rows of its tasks run one by one here; a worker
killed mid-sweep loses no row; a task that kills its worker every time is recorded as failed, with the reason;
re-running a finished spec runs nothing; an interrupted sweep leaves a valid table that the same command
completes; an unreachable scheduler is exit 2 with one line."""
from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from eval_fixtures import cli, write_tiny_map

from arcnav.eval.engine import connect, run_sweep
from arcnav.eval.spec import expand, load_spec, sweep_from_dict
from arcnav.eval.table import ResultTable, log_file, outcome, read_rows
from arcnav.eval.task import TaskCache, TaskResult, run_task
from arcnav.eval.worker import remote_task
from arcnav.signals import Interrupted, SignalGuard


@pytest.fixture(scope="module")
def cluster():
    c = connect(workers=2)
    yield c
    c.close()


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    """Four closed-loop runs on the tiny map and, run one by one in this process, their rows."""
    d = tmp_path_factory.mktemp("sweep")
    write_tiny_map(d)
    tasks = expand(sweep_from_dict({"kind": "run", "maps": ["tiny.yaml"], "seeds": "0-3", "turn_scale": [1.3]}, "s", d))
    cache = TaskCache()
    return d, tasks, {t.key: run_task(t, cache).row for t in tasks}


class _Rows:
    def __init__(self, on_row=None):
        self.rows, self.notes, self.on_row = [], [], on_row

    def started(self, total, skipped, where):
        self.total = total

    def finished(self, row):
        self.rows.append(row)
        if self.on_row is not None:
            self.on_row(row)

    def note(self, message):
        self.notes.append(message)


def test_a_sweep_gives_the_rows_of_its_tasks_run_one_by_one(cluster, sweep, tmp_path):
    d, tasks, alone = sweep
    with ResultTable.open(tmp_path / "t.parquet") as tab:
        st = run_sweep(tasks, tab, cluster)
    assert st.done == 4 and st.errors == 0 and st.retried == 0
    rows = {r["key"]: r for r in read_rows(tmp_path / "t.parquet")}
    assert set(rows) == set(alone)
    for k, r in rows.items():
        assert outcome(r) == outcome(alone[k])
        assert r["worker"] != alone[k]["worker"]   # ran elsewhere
    assert {r["worker"] for r in rows.values()} <= {f"{socket.gethostname()}:{p}" for p in cluster.client.run(os.getpid).values()}


def test_killing_a_worker_mid_sweep_still_yields_every_row(cluster, sweep, tmp_path):
    d, tasks, alone = sweep
    client = cluster.client
    killed = []

    def slow(t):   # seed 0 ends first; the other worker is then 1.5 s into seed 1's 2.5 s
        time.sleep(1.0 if t.seed != 1 else 2.5)
        return remote_task(t)

    def kill_one(row):   # when the first row arrives: the worker that did not send it, in the middle of a task
        if killed:
            return
        finished_pid = int(row["worker"].rsplit(":", 1)[1])
        (pid,) = [p for p in client.run(os.getpid).values() if p != finished_pid]
        os.kill(pid, signal.SIGKILL)
        killed.append(pid)

    listener = _Rows(kill_one)
    with ResultTable.open(tmp_path / "t.parquet") as tab:
        st = run_sweep(tasks, tab, cluster, retries=2, listener=listener, fn=slow)
    assert killed and st.retried >= 1 and st.errors == 0
    rows = {r["key"]: r for r in read_rows(tmp_path / "t.parquet")}
    assert set(rows) == set(alone) and all(r["status"] != "error" for r in rows.values())
    assert max(r["attempts"] for r in rows.values()) == 2
    for k, r in rows.items():
        assert outcome(r) == outcome(alone[k])   # a retried task gives the same row
    assert any("its worker died" in n for n in listener.notes)
    client.wait_for_workers(2, timeout=60)   # the nanny restarted it


def test_a_task_that_kills_its_worker_every_time_is_recorded_as_failed(cluster, sweep, tmp_path):
    d, tasks, alone = sweep
    bad = tasks[1].key

    def poison(t):
        if t.key == bad:
            os._exit(3)
        return remote_task(t)

    with ResultTable.open(tmp_path / "t.parquet") as tab:
        st = run_sweep(tasks[:2], tab, cluster, retries=1, fn=poison)
    rows = {r["key"]: r for r in read_rows(tmp_path / "t.parquet")}
    assert st.errors == 1 and len(rows) == 2
    assert rows[bad]["status"] == "error" and rows[bad]["attempts"] == 2
    assert "its worker died while running it, 2 times" in rows[bad]["reason"]
    assert rows[bad]["seed"] == tasks[1].seed and rows[bad]["command"]   # every parameter is still there
    assert outcome(rows[tasks[0].key]) == outcome(alone[tasks[0].key])
    cluster.client.wait_for_workers(2, timeout=60)


def test_a_task_queued_behind_one_that_kills_its_worker_is_not_charged_for_it(sweep, tmp_path):
    # one worker, the poisoned task first: were the second task sent to the worker while the first ran, the
    # scheduler would report both as killed when the worker died (every task a dead worker held), and the
    # innocent task would use up its retries on its neighbour's crash
    d, tasks, alone = sweep
    bad, good = tasks[1], tasks[0]

    def poison(t):
        if t.key == bad.key:
            os._exit(3)
        return remote_task(t)

    one = connect(workers=1)
    try:
        with ResultTable.open(tmp_path / "t.parquet") as tab:
            st = run_sweep([bad, good], tab, one, retries=1, fn=poison)
    finally:
        one.close()
    rows = {r["key"]: r for r in read_rows(tmp_path / "t.parquet")}
    assert st.errors == 1 and st.retried == 1
    assert rows[bad.key]["status"] == "error" and rows[bad.key]["attempts"] == 2
    assert rows[good.key]["attempts"] == 1 and outcome(rows[good.key]) == outcome(alone[good.key])


class _SlowToArrive:
    """A task result that takes ``delay_s`` to unpickle in the client: a result that does not arrive in time."""

    def __init__(self, res, delay_s):
        self.res, self.delay_s = res, delay_s

    def __reduce__(self):
        return (_arrive, (self.res, self.delay_s))


def _arrive(res, delay_s):
    time.sleep(delay_s)
    return res


def test_a_result_that_does_not_arrive_is_run_again_then_recorded(cluster, sweep, tmp_path):
    # a sweep once waited for ever on a finished task's result (its worker died before it was fetched)
    d, tasks, alone = sweep
    marker = tmp_path / "first-attempt-done"

    def late_once(t):
        res = remote_task(t)
        if t.key == tasks[0].key and not marker.exists():
            marker.write_text("")
            return _SlowToArrive(res, 4.0)
        return res

    listener = _Rows()
    with ResultTable.open(tmp_path / "t.parquet") as tab:
        st = run_sweep(tasks[:2], tab, cluster, retries=1, fn=late_once, listener=listener, result_timeout_s=1.0)
    rows = {r["key"]: r for r in read_rows(tmp_path / "t.parquet")}
    assert st.errors == 0 and st.retried == 1 and len(rows) == 2
    assert rows[tasks[0].key]["attempts"] == 2 and outcome(rows[tasks[0].key]) == outcome(alone[tasks[0].key])
    assert any("did not arrive within 1 s" in n for n in listener.notes)

    def always_late(t):
        return _SlowToArrive(remote_task(t), 2.5)

    with ResultTable.open(tmp_path / "u.parquet") as tab:
        st = run_sweep(tasks[2:3], tab, cluster, retries=1, fn=always_late, result_timeout_s=1.0)
    (row,) = read_rows(tmp_path / "u.parquet")
    assert st.errors == 1 and row["status"] == "error" and row["attempts"] == 2
    assert "its result did not arrive within 1 s of its end, 2 times" in row["reason"]


def test_an_interrupted_sweep_leaves_a_valid_table_that_the_same_sweep_completes(cluster, sweep, tmp_path):
    d, tasks, alone = sweep

    def stop(row):
        raise KeyboardInterrupt

    with ResultTable.open(tmp_path / "t.parquet") as tab, pytest.raises(KeyboardInterrupt):
        run_sweep(tasks, tab, cluster, listener=_Rows(stop))
    first = read_rows(tmp_path / "t.parquet")
    assert len(first) == 1 and outcome(first[0]) == outcome(alone[first[0]["key"]])
    assert not (tmp_path / "t.parquet.journal").exists()
    with ResultTable.open(tmp_path / "t.parquet") as tab:
        st = run_sweep(tasks, tab, cluster)
    assert st.skipped == 1 and st.done == 3
    assert {r["key"] for r in read_rows(tmp_path / "t.parquet")} == set(alone)


def test_rerunning_a_finished_spec_runs_nothing(cluster, tmp_path, capsys):
    write_tiny_map(tmp_path)
    spec = tmp_path / "sweep.yaml"
    spec.write_text("kind: run\nmaps: [tiny.yaml]\nseeds: 0-1\nmodes: [closed, open]\nturn_scale: [1.3]\n")
    addr = cluster.local.scheduler_address
    code, out, err = cli(["eval", spec, "--scheduler", addr, "--no-figures"], capsys)
    assert code == 0, err
    table = tmp_path / "sweep.parquet"
    rows = read_rows(table)
    assert len(rows) == 4 and all(r["log_path"] for r in rows)
    assert "4 tasks to run" in err and "closed" in out and "open" in out and "table: " in out
    stamp = table.stat().st_mtime_ns
    code, out, err = cli(["eval", spec, "--scheduler", "tcp://127.0.0.1:9", "--no-figures"], capsys)
    assert code == 0, err   # nothing to run: no scheduler needed
    assert "all 4 tasks are already in" in err and table.stat().st_mtime_ns == stamp
    assert read_rows(table) == rows
    code, out, err = cli(["eval", spec, "--seeds", "0-2", "--scheduler", addr, "--no-figures", "--no-logs"], capsys)
    assert code == 0 and "2 tasks to run, 4 already in the table" in err
    assert len(read_rows(table)) == 6


def test_an_unreachable_scheduler_is_exit_2_with_one_line(tmp_path, capsys):
    write_tiny_map(tmp_path)
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    code, out, err = cli(["eval", "--maps", tmp_path / "tiny.yaml", "--out", tmp_path / "t.parquet",
                          "--scheduler", f"tcp://127.0.0.1:{port}", "--connect-timeout", "1"], capsys)
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and err.startswith("arcnav: error: --scheduler: cannot reach"), err
    assert "Traceback" not in err
    assert read_rows(tmp_path / "t.parquet") == [] if (tmp_path / "t.parquet").exists() else True


def _start_and_stop(cmd, cwd, journal, sig, lines=2):
    """Start a sweep, wait until ``lines`` rows are journalled, send ``sig``; (exit code, stderr)."""
    p = subprocess.Popen(cmd, cwd=cwd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    t0 = time.monotonic()
    while time.monotonic() - t0 < 120 and p.poll() is None and (not journal.exists() or journal.read_text().count("\n") < lines):
        time.sleep(0.02)
    p.send_signal(sig)
    _, err = p.communicate(timeout=60)
    return p.returncode, err


def test_sigint_and_sigkill_leave_every_finished_row_and_the_same_command_completes(tmp_path, capsys):
    write_tiny_map(tmp_path)
    spec = tmp_path / "sweep.yaml"
    spec.write_text("kind: run\nmaps: [tiny.yaml]\nseeds: 0-11\nturn_scale: [1.3]\n")
    args = ["eval", str(spec), "--in-process", "--no-figures"]
    cmd = [sys.executable, "-m", "arcnav.cli.main", *args]
    table, journal = tmp_path / "sweep.parquet", tmp_path / "sweep.parquet.journal"
    # Ctrl-C: the handler cancels, writes the table, drops the journal, says how to go on
    code, err = _start_and_stop(cmd, tmp_path, journal, signal.SIGINT)
    assert code == 130, err
    assert "interrupted (SIGINT)" in err and "a valid table" in err and "Traceback" not in err
    n = len(read_rows(table))
    assert 2 <= n < 12 and not journal.exists()
    # kill -9 (the OOM killer, a lost session): no handler runs; the journal keeps every row that arrived
    code, err = _start_and_stop(cmd, tmp_path, journal, signal.SIGKILL)
    assert code == -signal.SIGKILL
    kept = journal.read_text().count("\n")
    assert kept >= 2 and len(read_rows(table)) <= n + kept   # the last rows may be in the journal only
    code, out, err = cli(args, capsys)   # the same command, from another directory (pytest's)
    assert code == 0, err
    assert f"{12 - n - kept} tasks to run, {n + kept} already in the table" in err
    rows = read_rows(table)
    assert sorted(r["seed"] for r in rows) == list(range(12)) and not journal.exists()
    # every row's log_path is relative to the table, whichever directory wrote it
    assert all(r["log_path"] and not Path(r["log_path"]).is_absolute() and log_file(r, table).exists() for r in rows)
    assert load_spec(spec).name == "sweep"


def test_a_seeded_sweep_gives_the_same_table_on_1_and_2_workers(cluster, sweep, tmp_path, capsys):
    """The CLI's own LocalCluster (--workers 1) and the 2-worker cluster: where a task ran changes none of its outcome."""
    d, tasks, alone = sweep
    spec = d / "sweep.yaml"
    spec.write_text("kind: run\nmaps: [tiny.yaml]\nseeds: 0-3\nturn_scale: [1.3]\n")
    tables = {}
    for n, where in ((1, ["--workers", "1"]), (2, ["--scheduler", cluster.local.scheduler_address])):
        out = tmp_path / f"w{n}.parquet"
        code, stdout, err = cli(["eval", spec, *where, "--out", out, "--no-figures", "--no-logs"], capsys)
        assert code == 0, err
        assert (f"on a LocalCluster of {n} worker process" if n == 1 else "(2 workers now)") in err and "4 tasks to run" in err
        tables[n] = {r["key"]: r for r in read_rows(out)}
    assert set(tables[1]) == set(tables[2]) == set(alone)
    assert len({r["worker"] for r in tables[1].values()}) == 1 and len({r["worker"] for r in tables[2].values()}) == 2
    for k in alone:
        assert outcome(tables[1][k]) == outcome(tables[2][k]) == outcome(alone[k])


class _SwallowsASignal(_Rows):
    """A listener that, at the first row, runs code swallowing what it raises (a library's bare ``except:``)
    while a SIGINT arrives: the guard's Interrupted goes nowhere."""

    def finished(self, row):
        super().finished(row)
        if len(self.rows) == 1:
            try:
                os.kill(os.getpid(), signal.SIGINT)
                time.sleep(0.05)
            except BaseException:  # noqa: BLE001, S110  (the third-party code under test)
                pass


@pytest.mark.parametrize("where, recheck", [("here", True), ("here", False), ("dask", True)])
def test_a_signal_swallowed_on_its_way_still_stops_the_sweep(cluster, sweep, tmp_path, where, recheck):
    d, tasks, alone = sweep
    listener = _SwallowsASignal()
    with SignalGuard() as guard, ResultTable.open(tmp_path / "t.parquet") as tab:
        kw = {"listener": listener, "fn": lambda t: TaskResult(alone[t.key]),
              **({"check": guard.recheck} if recheck else {})}
        if recheck:
            with pytest.raises(Interrupted):
                run_sweep(tasks, tab, None if where == "here" else cluster, **kw)
        else:   # the control: without the second look the stop is lost and every task runs
            run_sweep(tasks, tab, None, **kw)
    assert guard.received == [signal.SIGINT]
    rows = read_rows(tmp_path / "t.parquet")
    if not recheck:
        assert len(rows) == 4
    elif where == "here":
        assert len(rows) == 1      # stopped before the next task
    else:
        assert 1 <= len(rows) < 4 and all(outcome(r) == outcome(alone[r["key"]]) for r in rows)
