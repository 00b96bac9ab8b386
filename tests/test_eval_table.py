"""arcnav eval's result table: a valid Parquet file at every moment, a journal that keeps every row of a sweep
killed outright (SIGKILL) and is folded in by the next run, one writer at a time, a table that is not ours is
exit 2 with one line."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from eval_fixtures import cli, write_tiny_map

from arcnav.errors import InputError
from arcnav.eval.table import NAMES, ResultTable, read_rows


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


def test_a_sweep_killed_outright_keeps_every_finished_row_and_the_same_command_completes(tmp_path):
    """SIGKILL (the OOM killer, a lost SSH session's kill -9): no handler runs; the journal has every row."""
    write_tiny_map(tmp_path)
    spec = tmp_path / "sweep.yaml"
    spec.write_text("kind: run\nmaps: [tiny.yaml]\nseeds: 0-9\nturn_scale: [1.3]\n")
    cmd = [sys.executable, "-m", "arcnav.cli.main", "eval", str(spec), "--in-process", "--no-figures"]
    p = subprocess.Popen(cmd, cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    journal = tmp_path / "sweep.parquet.journal"
    t0 = time.monotonic()
    while time.monotonic() - t0 < 120 and p.poll() is None and (not journal.exists() or journal.read_text().count("\n") < 3):
        time.sleep(0.02)
    p.send_signal(signal.SIGKILL)
    p.communicate(timeout=60)
    assert p.returncode == -signal.SIGKILL
    kept = journal.read_text().count("\n")
    assert 3 <= kept < 10
    done = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    n = int(done.stderr.split(" already in the table")[0].rsplit(", ", 1)[1])
    assert n >= kept and f"{10 - n} tasks to run" in done.stderr
    rows = read_rows(tmp_path / "sweep.parquet")
    assert sorted(r["seed"] for r in rows) == list(range(10)) and not journal.exists()
    assert all(r["log_path"] and (tmp_path / r["log_path"]).exists() for r in rows)
