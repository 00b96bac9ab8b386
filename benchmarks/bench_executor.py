"""Closed loop vs open loop on the shipped scenarios, over seeds, with a systematic model error: a spec over ``arcnav eval``.

Usage (from the repository root)::

    python benchmarks/bench_executor.py [--seeds 20] [--turn-scale 1.2] [--noise 1.0] [--maps maps/*.yaml]
        [--workers 2] [--out DIR] [--fresh] [--no-run]

The sweep is ``benchmarks/specs/executor.yaml`` (defaults are its values); this script lays its
flags over it, writes the result to ``DIR/executor.yaml``, runs ``arcnav eval DIR/executor.yaml --out
DIR/executor.parquet`` (a LocalCluster of ``--workers`` processes; arcnav eval prints its own
progress, summary and figures, and keeps every run's log in ``DIR/executor.logs/``) and then prints
the benchmark's figures from the table.

For every shipped ``maps/*.yaml`` scenario the lattice planner plans with the default library, and
for each seed the plan is run on the simulated robot (library sigma x ``--noise`` per cycle, the
robot turning ``--turn-scale`` x what the library says, tracker 1 cm / 1 deg) twice: open loop (the
plan's controls replayed, observations ignored) and closed loop (estimate, A3 correction,
replanning). The true world is the planning map. Each run is one task, so the plan is made once
per run (the lattice is deterministic: the same plan each time). Prints per map and mode: success
(true pose within the goal tolerance and no body collision), median final true position error,
median cycles, total replans, median per-cycle executor step time (ms, cycles with no replan) and
median replanning time (ms): each the median over the runs of the run's own median (the table
keeps one per run); then the same over all maps, and the ratio of the closed loop's median step
time to the open loop's (same sweep). Failures are listed by kind (a body collision with the
world, the true pose outside the tolerance although the executor stopped, or the executor's
reason). Times are wall-clock under whatever else runs (the load average is printed before and
after). Running again with the same code and settings runs nothing and reports the rows already
in the table; ``--fresh`` starts a new table.
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from evalspec import load_line, load_template, sweep_rows, write_spec  # noqa: E402


def build_spec(a: argparse.Namespace) -> dict[str, Any]:
    """The shipped spec with this script's flags laid over it."""
    doc = load_template("executor")
    if a.seeds is not None:
        doc["seeds"] = f"0-{a.seeds - 1}"
    if a.turn_scale is not None:
        doc["turn_scale"] = a.turn_scale
    if a.noise is not None:
        doc["noise"] = a.noise
    if a.maps:
        doc["maps"] = [os.path.abspath(p) for p in a.maps]
    return doc


def _med(v: Sequence[float]) -> float:
    return statistics.median(v) if v else float("nan")


def _nums(rows: Sequence[Mapping[str, Any]], col: str) -> list[float]:
    return [float(r[col]) for r in rows if r.get(col) is not None]


def row_line(name: str, mode: str, rows: Sequence[Mapping[str, Any]]) -> str:
    ok = sum(1 for r in rows if r.get("success"))
    replans = int(sum(_nums(rows, "replans")))
    n_replan_runs = sum(1 for r in rows if r.get("replanning_time_median_s") is not None)
    return (f"{name:16s} {mode:6s} success {ok:3d}/{len(rows):<3d} final error median {_med(_nums(rows, 'final_error_m')):6.3f} m  "
            f"cycles median {_med(_nums(rows, 'cycles')):5.1f}  replans {replans:4d}  "
            f"step {1e3 * _med(_nums(rows, 'step_time_median_s')):7.2f} ms  "
            f"replanning {1e3 * _med(_nums(rows, 'replanning_time_median_s')):8.1f} ms ({n_replan_runs} runs replanned)")


def failure_kind(r: Mapping[str, Any]) -> str:
    if r.get("status") == "error":
        return "could not run: " + str(r.get("reason"))[:60]
    if (r.get("collisions") or 0) > 0:
        return "collision"
    if r.get("status") in ("reached", "finished"):
        return "true pose outside the tolerance"
    return str(r.get("reason") or r.get("status"))[:80]


def report(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    modes = list(dict.fromkeys(str(r["mode"]) for r in rows))
    lines = []
    for mp in dict.fromkeys(str(r["map_name"]) for r in rows):
        for mode in modes:
            mr = [r for r in rows if r["map_name"] == mp and r["mode"] == mode]
            if not mr:
                continue
            lines.append(row_line(mp, mode, mr))
            why: dict[str, int] = {}
            for r in mr:
                if not r.get("success"):
                    k = failure_kind(r)
                    why[k] = why.get(k, 0) + 1
            if why:
                lines.append("    failures: " + "; ".join(f"{n} x {k}" for k, n in sorted(why.items(), key=lambda kv: -kv[1])))
    lines += ["", "all maps:"]
    for mode in modes:
        lines.append(row_line("all", mode, [r for r in rows if r["mode"] == mode]))
    so = _med(_nums([r for r in rows if r["mode"] == "open"], "step_time_median_s"))
    sc = _med(_nums([r for r in rows if r["mode"] == "closed"], "step_time_median_s"))
    if so == so and sc == sc:
        lines.append(f"closed / open median step time: {sc / so:.1f} x ({1e3 * sc:.2f} ms vs {1e3 * so:.3f} ms)")
    return lines


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").split("\n")[0])
    ap.add_argument("--seeds", type=int, default=None, help="seeds 0..N-1 (the spec: 20)")
    ap.add_argument("--turn-scale", type=float, default=None, help="the robot turns F x the library (the spec: 1.2)")
    ap.add_argument("--noise", type=float, default=None, help="noise, K x the library's sigma (the spec: 1.0)")
    ap.add_argument("--maps", nargs="*", default=None, help="map files (the spec: maps/*.yaml)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default="/tmp/arcnav-bench")
    ap.add_argument("--fresh", action="store_true", help="start a new table (delete DIR/executor.parquet first)")
    ap.add_argument("--no-run", action="store_true", help="run nothing: report what the table holds for these settings")
    a = ap.parse_args(argv)
    if a.seeds is not None and a.seeds < 1:
        ap.error("--seeds must be at least 1")
    out = Path(a.out)
    doc = build_spec(a)
    spec = write_spec(doc, out / "executor.yaml")
    table = out / "executor.parquet"
    print(f"library default, turn scale {doc['turn_scale']}, noise {doc['noise']} x sigma, seeds {doc['seeds']}; "
          + load_line() + " (before)", flush=True)
    groups = sweep_rows(spec, table, a.workers, a.fresh, a.no_run)
    if isinstance(groups, int):
        return groups
    (rows,) = groups
    print()
    print("\n".join(report(rows)))
    span = sorted(str(r.get("finished_at")) for r in rows if r.get("finished_at"))
    if span:
        print(f"\n{len(rows)} runs, finished {span[0]} .. {span[-1]}; table {table}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
