"""The benchmarks' one result writer (arcnav.eval.table.write_result_rows): JSON and Parquet, atomic, clean values."""
from __future__ import annotations

import json
import math

import numpy as np
import pyarrow.parquet as pq
import pytest

from arcnav.eval.table import BENCH_FORMAT, write_result_rows

ROWS = [{"map": "a", "time_s": 0.5, "phases_s": {"search": 0.1, "smooth": math.nan}, "pose": np.array([1.0, 2.0])},
        {"map": "b", "time_s": np.float64(math.inf), "solved": True}]


def test_json_rows_with_their_metadata(tmp_path):
    p = tmp_path / "out.json"
    write_result_rows(p, ROWS, library="default", load_start=1.25)
    doc = json.loads(p.read_text())
    assert doc["format"] == BENCH_FORMAT and doc["version"] == 1 and doc["library"] == "default"
    assert doc["runs"][0] == {"map": "a", "time_s": 0.5, "phases_s": {"search": 0.1, "smooth": None}, "pose": [1.0, 2.0]}
    assert doc["runs"][1] == {"map": "b", "time_s": None, "solved": True}


def test_parquet_rows_with_their_metadata(tmp_path):
    p = tmp_path / "out.parquet"
    write_result_rows(p, ROWS, library="default")
    t = pq.read_table(p)
    rows = t.to_pylist()
    assert [r["map"] for r in rows] == ["a", "b"] and rows[1]["time_s"] is None and rows[0]["solved"] is None
    assert json.loads(rows[0]["phases_s"]) == {"search": 0.1, "smooth": None}
    meta = json.loads(t.schema.metadata[b"arcnav.bench"])
    assert meta["format"] == BENCH_FORMAT and meta["library"] == "default"


def test_a_failed_write_leaves_the_old_file(tmp_path):
    p = tmp_path / "out.json"
    write_result_rows(p, ROWS[:1])
    before = p.read_text()

    class Unserialisable:
        def __repr__(self) -> str:
            raise RuntimeError("no")

    with pytest.raises(RuntimeError):
        write_result_rows(p, [{"x": Unserialisable()}])
    assert p.read_text() == before
