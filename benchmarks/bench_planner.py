"""Benchmark of the planners on the Moving AI street maps (the issue's goals): a spec over ``arcnav eval``.

Usage (from the repository root)::

    python benchmarks/bench_planner.py [--queries 50] [--sample 10] [--time-limit 5] [--workers 2]
        [--planners lattice,ompl-rrt,...] [--out DIR] [--fresh] [--no-run]

The sweep is ``benchmarks/specs/planner.yaml`` (defaults are its values), with the default
robophysical library at 0.5 m/cell on Berlin_0_256 and Denver_1_256; this script lays its flags over
it, writes the result to ``DIR/planner.yaml``, runs ``arcnav eval DIR/planner.yaml --out
DIR/planner.parquet`` (a LocalCluster of ``--workers`` processes; arcnav eval prints its own progress,
summary and figures) and then prints, from the table:

1. per map, every planner on ``--queries`` .scen queries (8-connected optimal length 8-40 m, where
   the robot fits at the start, spread evenly by length): success, success of the queries any
   planner solved, planning time median / IQR / p95 (of every run, solved or not, as OMPL's
   benchmarks count it), and of the solved plans cycles, length, clearance, direction changes,
   expansions; the fastest OMPL baseline's median as a multiple of the lattice's (both from the
   same sweep); whether the lattice solves every query any planner solves. OMPL-format logs
   ``DIR/planner-ompl-MAP.log`` (``ompl.tools.readBenchmarkLog`` reads them);
2. on a sample of ``--sample`` queries per map (spread by length, as the queries are): the cost of
   the default weighted search (weight 1.5) against the weight-1 search with a 60 s limit;
3. the risk margin: the default planner at K = 0, 1, 2, 3 on the same sample (margin, success,
   median minimum clearance of the robot's own body (the K = 0 footprint), median cycles).

Timings are wall-clock on whatever else the machine runs (the load average is printed before and
after); compare the ratios within one sweep, not medians across runs. Running the script again with
the same code and settings runs nothing (the table is resumable) and reports the rows already
there; ``--fresh`` starts a new table.
"""
from __future__ import annotations

import argparse
import statistics
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from evalspec import load_line, load_template, sweep_rows, write_spec  # noqa: E402


def _nums(rows: Sequence[Mapping[str, Any]], col: str) -> list[float]:
    return [float(r[col]) for r in rows if r.get(col) is not None]


def _med(v: Sequence[float]) -> float:
    return float(np.median(v)) if len(v) else float("nan")


def _q(v: Sequence[float], q: float) -> float:
    return float(np.percentile(v, q)) if len(v) else float("nan")


def _split_entry(doc: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any], dict[str, Any]]:
    """The spec's three entries: every planner; the weight-1 sample; the risk sample (see the spec)."""
    tasks = doc["tasks"]
    every = next(e for e in tasks if len(e.get("planners", [])) > 1)
    weight1 = next(e for e in tasks if e.get("weight") in (1, 1.0, [1], [1.0]))
    risk = next(e for e in tasks if isinstance(e.get("risk"), list) and len(e["risk"]) > 1)
    return every, weight1, risk


def build_spec(a: argparse.Namespace) -> dict[str, Any]:
    """The shipped spec with this script's flags laid over it."""
    from arcnav.planning.planner import available_planners  # noqa: PLC0415

    doc = load_template("planner")
    every, weight1, risk = _split_entry(doc)
    if a.queries is not None:
        doc["queries"] = a.queries
    if a.time_limit is not None:
        doc["time_limit_s"] = a.time_limit     # the weight-1 search keeps its own (60 s) limit
    if a.sample is not None:
        weight1["queries"] = risk["queries"] = a.sample
    if a.planners is not None:
        every["planners"] = [p.strip() for p in a.planners.split(",") if p.strip()]
    avail = set(available_planners())
    missing = [p for p in every["planners"] if p not in avail]
    if missing:
        print(f"not bound by the installed OMPL wheel, left out: {', '.join(missing)}")
        every["planners"] = [p for p in every["planners"] if p in avail]
    if "lattice" not in every["planners"]:
        raise SystemExit("bench_planner: --planners must include lattice (the ratios are against it)")
    return doc


def planner_table(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """Section 1: per map and planner, and the ratios against the fastest OMPL baseline."""
    head = (f"{'map':<14} {'planner':<16} {'succ':>9} {'of-any':>7} {'t_med':>7} {'t_IQR':>7} {'t_p95':>7} "
            f"{'cycles':>7} {'len_m':>7} {'clear_m':>7} {'dirchg':>6} {'expand':>7}")
    lines = [head, "-" * len(head)]
    maps = list(dict.fromkeys(str(r["map_name"]) for r in rows))
    planners = list(dict.fromkeys(str(r["planner"]) for r in rows))
    for mp in maps:
        mr = [r for r in rows if r["map_name"] == mp and r.get("status") != "error"]
        any_solved = {r["query"] for r in mr if r.get("success")}
        med_t: dict[str, tuple[float, int]] = {}
        for p in planners:
            pr = [r for r in mr if r["planner"] == p]
            ok = [r for r in pr if r.get("success")]
            t = _nums(pr, "planning_time_s")
            med_t[p] = (_med(t), len(ok))
            of_any = 100.0 * sum(1 for r in ok if r["query"] in any_solved) / len(any_solved) if any_solved else float("nan")
            dirchg = statistics.fmean(_nums(ok, "direction_changes")) if ok else float("nan")
            lines.append(f"{mp[:14]:<14} {p:<16} {len(ok):>4}/{len(pr):<4} {of_any:>6.1f}% {_med(t):>7.3f} "
                         f"{_q(t, 75) - _q(t, 25):>7.3f} {_q(t, 95):>7.3f} {_med(_nums(ok, 'cycles')):>7.1f} "
                         f"{_med(_nums(ok, 'length_m')):>7.2f} {_med(_nums(ok, 'min_clearance_m')):>7.3f} {dirchg:>6.2f} "
                         f"{_med(_nums(ok, 'expansions')):>7.0f}")
        lat = [r for r in mr if r["planner"] == "lattice"]
        lat_solved = {r["query"] for r in lat if r.get("success")}
        base = [(p, t) for p, (t, n) in med_t.items() if p.startswith("ompl-") and n > 0]
        if base and "lattice" in med_t:
            bp, bt = min(base, key=lambda x: x[1])
            ratio = bt / max(1e-9, med_t["lattice"][0])
            solved_b = med_t[bp][1]
            n_b = sum(1 for r in mr if r["planner"] == bp)
            lines.append(f"{mp}: fastest OMPL baseline {bp} median {bt:.3f} s = {ratio:.1f} x the lattice median "
                         f"{med_t['lattice'][0]:.3f} s (it solves {solved_b}/{n_b} = {100 * solved_b / max(1, n_b):.0f} %)")
        missed = sorted(any_solved - lat_solved)
        lines.append(f"{mp}: the lattice solves {len(lat_solved)} of the {len(any_solved)} queries any planner solves"
                     + (" (every one)" if not missed else f"; not: {', '.join(missed[:8])}"))
        errs = [r for r in rows if r["map_name"] == mp and r.get("status") == "error"]
        if errs:
            lines.append(f"{mp}: {len(errs)} task(s) could not run, e.g. {errs[0]['reason']}")
    return lines


def weight_lines(default: Sequence[Mapping[str, Any]], weight1: Sequence[Mapping[str, Any]]) -> list[str]:
    """Section 2: the default's cost over the weight-1 search's on the sample (pairs by map and query)."""
    lines = []
    w1 = {(r["map_name"], r["query"]): r for r in weight1}
    for mp in dict.fromkeys(str(r["map_name"]) for r in default):
        pairs = [(r, w1[(mp, r["query"])]) for r in default if r["map_name"] == mp and (mp, r["query"]) in w1]
        both = [(a, b) for a, b in pairs if a.get("success") and b.get("success")]
        unsolved = [b for a, b in pairs if not b.get("success")]
        if not both:
            lines.append(f"{mp}: no sampled query solved by both the default and the weight-1 search")
            continue
        ratio = np.array([float(a["plan_cost"]) / float(b["plan_cost"]) for a, b in both])
        lines.append(f"{mp}: default (weight 1.5) cost / weight-1 cost over {len(both)} sampled queries: median "
                     f"{np.median(ratio):.3f}, max {ratio.max():.3f}; weight-1 median time "
                     f"{_med([float(b['planning_time_s']) for _, b in both]):.3f} s vs "
                     f"{_med([float(a['planning_time_s']) for a, _ in both]):.3f} s"
                     + (f"; weight 1 did not solve {len(unsolved)} ({unsolved[0]['reason'][:60]})" if unsolved else ""))
    return lines


def risk_lines(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """Section 3: per map and risk K, the margin, success, body clearance and cycles."""
    lines = []
    for mp in dict.fromkeys(str(r["map_name"]) for r in rows):
        for k in sorted({float(r["risk_k"]) for r in rows if r["map_name"] == mp}):
            kr = [r for r in rows if r["map_name"] == mp and float(r["risk_k"]) == k]
            ok = [r for r in kr if r.get("success")]
            margin = next((float(r["margin_m"]) for r in kr if r.get("margin_m") is not None), float("nan"))
            lines.append(f"{mp}: risk K={k:g}: margin {margin:.3f} m, solved {len(ok)}/{len(kr)}, median min clearance "
                         f"(K=0 body) {_med(_nums(ok, 'body_clearance_m')):.3f} m, median cycles {_med(_nums(ok, 'cycles')):.1f}")
    return lines


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--queries", type=int, default=None, help="queries per map (the spec: 50)")
    ap.add_argument("--sample", type=int, default=None, help="sampled queries per map for weight 1 and risk (the spec: 10)")
    ap.add_argument("--time-limit", type=float, default=None, help="planning time limit, s (the spec: 5)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--planners", default=None, help="comma-separated (the spec: lattice and the OMPL planners)")
    ap.add_argument("--out", default="/tmp/arcnav-bench")
    ap.add_argument("--fresh", action="store_true", help="start a new table (delete DIR/planner.parquet first)")
    ap.add_argument("--no-run", action="store_true", help="run nothing: report what the table holds for these settings")
    a = ap.parse_args(argv)
    out = Path(a.out)
    spec = write_spec(build_spec(a), out / "planner.yaml")
    table = out / "planner.parquet"
    print(load_line() + " (before)", flush=True)
    groups = sweep_rows(spec, table, a.workers, a.fresh, a.no_run)
    if isinstance(groups, int):
        return groups
    every, weight1, risk = groups
    print()
    print("1. every planner (weight 1.5, risk 0): " + f"{len(every)} plans")
    print("\n".join(planner_table(every)))
    from arcnav.eval.report import ompl_log  # noqa: PLC0415

    logs = ompl_log(every, out / "planner-ompl.log") if every else []
    if logs:
        print(f"OMPL logs: {', '.join(str(p) for p in logs)}")
    print()
    print("2. weight 1.5 against weight 1 (60 s limit) on the sample")
    print("\n".join(weight_lines([r for r in risk if float(r["risk_k"]) == 0.0], weight1)))
    print()
    print("3. the risk margin on the sample")
    print("\n".join(risk_lines(risk)))
    span = sorted(str(r.get("finished_at")) for r in every + weight1 + risk if r.get("finished_at"))
    if span:
        print(f"\nrows finished {span[0]} .. {span[-1]}; table {table}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
