"""What the benchmarks that are specs over ``arcnav eval`` share (bench_planner.py, bench_executor.py).

A benchmark ships its sweep as ``benchmarks/specs/NAME.yaml``. Its script (1) reads that spec and lays
its own command-line settings over it (:func:`load_template`), (2) writes the result beside the table,
with every path made absolute (:func:`write_spec`), so that the sweep that ran is on disk next to its
results, (3) runs ``arcnav eval SPEC --out TABLE`` in a child process (:func:`run_eval`: the progress bar,
the summary and the figures are arcnav eval's own), and (4) reads the rows of each entry of the spec
back from the table (:func:`rows_of_each`) to print the benchmark's own figures. ``--table TABLE`` skips
(1)-(3) and reports a table some ``arcnav eval`` of the shipped spec wrote.

The table is resumable, as every ``arcnav eval`` table is: running the same benchmark again with the
same code and settings runs nothing, and its timings are then those measured when the rows were
made. :func:`run_eval` says how many rows were already in the table; ``fresh`` deletes the table (and
its logs) first, for timings measured now.
"""
from __future__ import annotations

import copy
import os
import shutil
import subprocess
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml

SPECS = Path(__file__).resolve().parent / "specs"


def load_template(name: str) -> dict[str, Any]:
    """The shipped spec ``benchmarks/specs/NAME.yaml`` as a mapping, every path in it made absolute."""
    path = SPECS / f"{name}.yaml"
    doc = yaml.safe_load(path.read_text(encoding="utf-8"))
    return absolute_paths(doc, path.parent)


def absolute_paths(doc: Mapping[str, Any], base: Path) -> dict[str, Any]:
    """A copy of a spec with its ``maps`` (files, globs, ``path`` / ``world`` of entries) and library files,
    at the top and in every ``tasks`` entry, made absolute against ``base`` (the spec's directory)."""

    def ab(p: str) -> str:
        return p if os.path.isabs(p) else str((base / p).resolve(strict=False))

    def fix(d: dict[str, Any]) -> None:
        for k in ("maps", "map"):
            if k in d:
                items = d[k] if isinstance(d[k], list) else [d[k]]
                out: list[Any] = []
                for it in items:
                    if isinstance(it, str):
                        out.append(ab(it))
                    elif isinstance(it, Mapping):
                        it = dict(it)
                        for f in ("path", "world"):
                            if isinstance(it.get(f), str):
                                it[f] = ab(it[f])
                        out.append(it)
                    else:
                        out.append(it)
                d[k] = out
        for k in ("libraries", "library"):
            if k in d:
                items = d[k] if isinstance(d[k], list) else [d[k]]
                d[k] = [x if x == "default" or not isinstance(x, str) else ab(x) for x in items]

    out = copy.deepcopy(dict(doc))
    fix(out)
    for e in out.get("tasks") or []:
        if isinstance(e, dict):
            fix(e)
    return out


def write_spec(doc: Mapping[str, Any], path: Path) -> Path:
    """Write the spec the benchmark runs (YAML) to ``path``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("# written by a benchmark script from benchmarks/specs/ and its settings\n"
                    + yaml.safe_dump(dict(doc), sort_keys=False), encoding="utf-8")
    return path


def _siblings(table: Path) -> list[Path]:
    stem = table.name[: -len(".parquet")] if table.name.endswith(".parquet") else table.name
    return [table, table.with_name(stem + ".logs"), table.with_name(stem + ".figures"),
            table.with_name(table.name + ".journal")]


def run_eval(spec: Path, table: Path, workers: int | None, fresh: bool = False, extra: Sequence[str] = ()) -> int:
    """``arcnav eval SPEC --out TABLE [--workers N]`` in a child process (this Python); its exit code.

    ``fresh``: delete the table, its journal, logs and figures first (they are this benchmark's own output).
    """
    if fresh:
        for p in _siblings(table):
            if p.is_dir():
                shutil.rmtree(p)
            elif p.exists():
                p.unlink()
    before = 0
    if table.exists():
        from arcnav.eval.table import read_rows  # noqa: PLC0415

        before = len(read_rows(table))
    if before:
        print(f"{table} already holds {before} rows: the tasks among them are not run again (their timings are "
              "from when they ran; --fresh for a new table)", flush=True)
    cmd = [sys.executable, "-m", "arcnav.cli.main", "eval", str(spec), "--out", str(table)]
    if workers is not None:
        cmd += ["--workers", str(workers)]
    cmd += list(extra)
    print("$ " + " ".join(["arcnav", *cmd[3:]]), flush=True)
    return subprocess.run(cmd, check=False).returncode


def rows_of_each(spec: Path, table: Path) -> list[list[dict[str, Any]]]:
    """The rows of each entry of ``spec`` (each ``tasks`` entry, or its one product) in ``table``, in task order.

    Rows are found by the keys of the spec's tasks (:func:`arcnav.eval.spec.expand_each`), so other sweeps'
    rows in the same table, and rows computed by other code, are left out; a task not in the table is missing.
    """
    from arcnav.eval.spec import expand_each, load_spec  # noqa: PLC0415
    from arcnav.eval.table import read_rows  # noqa: PLC0415

    by_key = {str(r["key"]): r for r in read_rows(table)}
    return [[by_key[t.key] for t in group if t.key in by_key] for group in expand_each(load_spec(spec))]


def load_line() -> str:
    """The load average now, for the figures' record."""
    try:
        a, b, c = os.getloadavg()
    except OSError:
        return "load average unknown"
    return f"load average {a:.2f} {b:.2f} {c:.2f} on {os.cpu_count()} cores"


def sweep(spec: Path, table: Path, workers: int | None, fresh: bool, no_run: bool) -> int | None:
    """Run the sweep (unless ``no_run``), printing its time and the load after it; None when the table is there
    to read, else an exit code (the sweep failed, or there is no table)."""
    t0 = time.perf_counter()
    if not no_run:
        code = run_eval(spec, table, workers, fresh)
        if code not in (0, 1):
            return code
        print(f"sweep: {time.perf_counter() - t0:.0f} s; " + load_line() + " (after)", flush=True)
    if not table.exists():
        print(f"{table}: no table (run without --no-run)")
        return 2
    return None


def sweep_rows(spec: Path, table: Path, workers: int | None, fresh: bool, no_run: bool) -> list[list[dict[str, Any]]] | int:
    """:func:`sweep`, then each spec entry's rows (:func:`rows_of_each`), or the exit code."""
    code = sweep(spec, table, workers, fresh, no_run)
    return code if code is not None else rows_of_each(spec, table)
