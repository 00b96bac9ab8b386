"""The one local process pool (arcnav.eval.pool.process_map) and the source rule that it is the only one."""
from __future__ import annotations

import os
from pathlib import Path

from source_scan import matching_lines, package_files

from arcnav.eval.pool import process_map

ROOT = Path(__file__).resolve().parents[1]


def _square_and_pid(x: int) -> tuple[int, int]:
    return x * x, os.getpid()


def test_results_come_in_the_items_order_from_worker_processes():
    seen, prog = [], []
    out = process_map(_square_and_pid, list(range(12)), 2, progress=lambda d, n: prog.append((d, n)),
                      on_result=seen.append)
    assert [r for r, _ in out] == [x * x for x in range(12)]
    assert seen == out and prog == [(i + 1, 12) for i in range(12)]
    assert os.getpid() not in {pid for _, pid in out}


def test_one_job_runs_in_this_process():
    out = process_map(_square_and_pid, [3, 4], 1)
    assert out == [(9, os.getpid()), (16, os.getpid())]
    assert process_map(_square_and_pid, [], 4) == []


def test_no_other_process_pool_in_the_package_or_the_benchmarks():
    allowed = {"arcnav/eval/pool.py",
               # measures the machine's raw parallel speed-up (a pool's start-up kept out of the timing)
               "benchmarks/bench_eval.py"}
    files = [*package_files(), *(ROOT / "benchmarks").glob("*.py")]
    assert matching_lines(r"ProcessPoolExecutor|multiprocessing|\bPool\(", files, allowed) == []


def test_no_sys_path_edits_anywhere():
    hits = [f"{p.relative_to(ROOT)}" for d in ("arcnav", "benchmarks", "tests") for p in (ROOT / d).rglob("*.py")
            if "sys.path.insert" in p.read_text() and p.name != "test_eval_pool.py"]
    assert hits == []
