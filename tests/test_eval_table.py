"""arcnav eval's result table: a valid Parquet file at every moment, a journal that keeps every row of a sweep
killed outright (SIGKILL) and is folded in by the next run, one writer at a time, a table that is not ours is
exit 2 with one line."""
from __future__ import annotations

import os

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from eval_fixtures import TINY_MAP, cli, write_tiny_map

from arcnav.errors import InputError
from arcnav.eval.table import NAMES, ResultTable, log_file, log_path_for, read_rows


def _row(i: int, **kw) -> dict:
    return {"key": f"k{i:03d}", "kind": "run", "map": "m.yaml", "map_name": "m", "seed": i, "status": "reached",
            "success": True, "final_error_m": 0.01 * i, "cycles": 10 + i, **kw}


def _kill(tab: ResultTable) -> None:
    """What SIGKILL leaves: the journal's lines, no last rewrite of the table, the lock released by the kernel."""
    tab._journal.close()
    os.close(tab._lock_fd)
    tab._lock_fd, tab._journal = None, None


def test_rows_are_journalled_at_once_and_a_killed_sweeps_journal_is_folded_in(tmp_path):
    p = tmp_path / "t.parquet"
    tab = ResultTable.open(p, flush_s=1e9)   # no rewrite of the Parquet file while rows arrive
    tab.append(_row(0))
    tab.flush()                               # the table holds row 0 ...
    for i in range(1, 4):
        tab.append(_row(i))                   # ... the journal rows 0-3
    assert [r["key"] for r in read_rows(p)] == ["k000"]
    _kill(tab)
    with open(tab.journal_path, "a") as fh:   # a write cut short by the kill
        fh.write('{"key": "k004", "stat')
    with ResultTable.open(p) as tab2:
        assert sorted(tab2.rows) == ["k000", "k001", "k002", "k003"]
        assert [r["key"] for r in read_rows(p)] == ["k000", "k001", "k002", "k003"]   # rewritten at once
    assert not tab.journal_path.exists()
    assert read_rows(p)[3]["cycles"] == 13 and read_rows(p)[3]["final_error_m"] == pytest.approx(0.03)


def test_a_journal_row_replaces_the_tables_older_row_of_the_same_task(tmp_path):
    p = tmp_path / "t.parquet"
    with ResultTable.open(p) as tab:
        tab.append(_row(0, status="error", success=False, reason="its worker died"))
    tab = ResultTable.open(p, flush_s=1e9)
    tab.append(_row(0))   # --retry-errors ran it again, then the sweep was killed
    _kill(tab)
    assert read_rows(p)[0]["status"] == "error"
    with ResultTable.open(p):
        pass
    (r,) = read_rows(p)
    assert r["status"] == "reached" and r["reason"] is None


def test_values_are_stored_as_plain_columns(tmp_path):
    p = tmp_path / "t.parquet"
    with ResultTable.open(p) as tab:
        tab.append(_row(0, final_error_m=np.float64(0.25), cycles=np.int64(7), planning_time_s=float("nan"),
                        not_a_column="dropped"))
    t = pq.read_table(p)
    assert t.schema.metadata[b"format"] == b"arcnav.eval" and tuple(t.column_names) == NAMES
    assert t.schema.field("cycles").type == pa.int64() and t.schema.field("success").type == pa.bool_()
    (r,) = read_rows(p)
    assert r["final_error_m"] == 0.25 and r["cycles"] == 7 and r["planning_time_s"] is None


def test_one_writer_at_a_time(tmp_path):
    p = tmp_path / "t.parquet"
    with ResultTable.open(p), pytest.raises(InputError, match="another arcnav eval is writing this table"):
        ResultTable.open(p)
    with ResultTable.open(p):   # released
        pass


def test_a_table_that_is_not_ours_is_exit_2_with_one_line(tmp_path, capsys):
    other = tmp_path / "other.parquet"
    pq.write_table(pa.table({"x": [1, 2]}), other)
    junk = tmp_path / "junk.parquet"
    junk.write_bytes(b"PAR1 not really")
    for path, message in ((other, "not an arcnav.eval result table"), (junk, "not a readable Parquet table"),
                          (tmp_path / "none.parquet", "no such table")):
        code, out, err = cli(["eval", "report", path, "--no-figures"], capsys)
        assert code == 2 and len(err.strip().splitlines()) == 1 and message in err, err
        if path.exists():   # and a sweep refuses to append to it, leaving it as it was
            before = path.read_bytes()
            write_tiny_map(tmp_path)
            code, _, err = cli(["eval", "--maps", tmp_path / "tiny.yaml", "--out", path, "--in-process"], capsys)
            assert code == 2 and message in err and path.read_bytes() == before


class _FakeCluster:
    """What :class:`_Dispatch` asks of a cluster: its workers and their threads."""

    def __init__(self, workers):
        self.client = self
        self.workers = workers

    def nthreads(self):
        return dict(self.workers)


def test_the_tasks_of_one_planning_context_go_to_the_workers_that_built_it(tmp_path):
    from arcnav.eval.engine import _Dispatch
    from arcnav.eval.spec import expand, sweep_from_dict
    from arcnav.eval.task import context_group

    write_tiny_map(tmp_path, "a.yaml")
    write_tiny_map(tmp_path, "b.yaml", TINY_MAP.replace("[3.5, 1.1]", "[3.4, 1.1]"))
    tasks = expand(sweep_from_dict({"maps": ["a.yaml", "b.yaml"], "seeds": "0-5"}, "s", tmp_path), version="v")
    ga, gb = context_group(tasks[0]), context_group(tasks[-1])
    assert ga != gb and {context_group(t) for t in tasks} == {ga, gb}
    d = _Dispatch(tasks, _FakeCluster({"w1": 1, "w2": 1}))
    first = d.next()   # one per worker thread, each worker on a map of its own
    assert len(first) == 2 and {w for *_, w in first} == {"w1", "w2"}
    by = {w: {context_group(t) for t, _, ww in first if ww == w} for w in ("w1", "w2")}
    assert by["w1"] != by["w2"] and all(len(g) == 1 for g in by.values())
    assert d.next() == []   # every worker is full
    inflight, done = [], []

    def submit(items):
        for t, _, w in items:
            f = object()
            d.where[f] = w
            inflight.append((f, t, w))

    submit(first)
    while inflight:   # the tasks finish in the order they went out; each frees its worker's slot
        f, t, w = inflight.pop(0)
        d.released(f)
        done.append((w, context_group(t)))
        submit(d.next())
    assert sorted(g == ga for _, g in done) == [False] * 6 + [True] * 6   # every task ran once
    pairs = {(w, g) for w, g in done}
    assert len(pairs) <= 3   # each map's context built by one worker (a second joins only for the last tasks)
    assert [g for w, g in done if w == "w1"][:5] == [next(iter(by["w1"]))] * 5
    d.again(tasks[0], 2)   # a task to try again goes first
    assert d.next()[0][:2] == (tasks[0], 2)
    # no worker yet (an existing cluster whose workers have not started): nothing goes out until one joins
    cluster = _FakeCluster({})
    d = _Dispatch(tasks, cluster)
    assert d.next() == []
    cluster.workers["w1"] = 1
    d.at = -1e9
    assert [w for *_, w in d.next()] == ["w1"]


def test_a_worker_holds_one_task_per_thread_and_a_dead_worker_gets_nothing_more(tmp_path):
    # a worker that dies takes every task the scheduler had given it as "killed": a task queued behind one that
    # kills its worker would be charged for that crash, so no worker ever holds more tasks than it runs
    from arcnav.eval.engine import _Dispatch
    from arcnav.eval.spec import expand, sweep_from_dict

    write_tiny_map(tmp_path, "a.yaml")
    tasks = expand(sweep_from_dict({"maps": ["a.yaml"], "seeds": "0-9"}, "s", tmp_path), version="v")
    cluster = _FakeCluster({"w1": 1, "w2": 3})
    d = _Dispatch(tasks, cluster)
    first = d.next()
    assert sorted(w for *_, w in first) == ["w1", "w2", "w2", "w2"]
    for f, (_, _, w) in enumerate(first):
        d.where[f] = w
    assert d.next() == []
    # w1 dies running its task; the scheduler may still list it for a moment, and its nanny starts w3
    (f1,) = [f for f, (*_, w) in enumerate(first) if w == "w1"]
    d.released(f1)
    d.lost("w1")
    d.again(first[f1][0], 2)
    assert d.next() == []          # w1 is dead and w2 is full: the retry waits (not sent, loosely, to w2)
    cluster.workers["w3"] = 1
    d.at = -1e9                    # (the next refresh of the worker list)
    (retry,) = d.next()
    assert retry[:2] == (first[f1][0], 2) and retry[2] == "w3"
    d.where["r"] = "w3"
    d.released(1)                  # a task of w2 finishes: w2 takes one more, w1 still nothing
    assert [w for *_, w in d.next()] == ["w2"]


def test_a_rows_log_path_is_relative_to_the_table_and_resolves_from_anywhere(tmp_path, monkeypatch):
    table = tmp_path / "a" / "sweep.parquet"
    inside, beside = tmp_path / "a" / "sweep.parquet.logs" / "k.jsonl", tmp_path / "b" / "k.jsonl"
    far = tmp_path.parent / "elsewhere" / "k.jsonl"
    table.parent.mkdir()
    assert log_path_for(inside, table) == "sweep.parquet.logs/k.jsonl"
    assert log_path_for(beside, table) == "../b/k.jsonl"
    assert log_path_for(far, table) == far.resolve().as_posix()        # two levels up or more: absolute
    for where in (tmp_path, tmp_path / "a", tmp_path.parent):            # whatever the reader's directory
        monkeypatch.chdir(where)
        for f in (inside, beside, far):
            assert log_file({"log_path": log_path_for(f, table)}, table).resolve() == f.resolve()
    assert log_file({"log_path": None}, table) is None and log_file({}, table) is None
