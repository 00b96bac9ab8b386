"""Indoor benchmark: generated building floors with doorways, the shipped maps and the warehouse map.

Usage (from the repository root)::

    python benchmarks/bench_indoor.py [--floors 6] [--queries 8] [--time-limit 5] [--planners all]
        [--workers 2] [--out benchmarks/results/indoor]

What it runs, in one process pool on this machine, with the default library:

* ``--floors`` building floors from :func:`arcnav.maps.floorplan.generate_floor`, seeds 0..N-1,
  alternately 3 x 2 and 4 x 3 rooms of 5-9 m, walls 0.1-0.3 m, one or two doors of 0.8-1.4 m
  per shared wall, furniture; written as ROS YAML + PGM at 0.05 m/cell (``--out``);
  ``--queries`` queries per floor whose start and goal are in different rooms (every path
  crosses a door), start heading random, goal heading free, 0.3 m tolerance;
* the shipped ``maps/*.yaml`` scenarios and ``../shared/maps-real/warehouse.yaml`` with
  ``--queries`` random far-apart queries (heading free);
* every planner named (default: the lattice and every OMPL baseline this wheel can construct),
  each with ``--time-limit`` seconds. Every planner checks the same swept body: the control
  baselines test the lattice's successor footprints, the geometric ones the straight cycle's
  swept footprint from each state, and every returned plan is verified with python-fcl.

Prints per map set and planner: success (and the share of the queries any planner solved),
median and p95 planning time, expansions per second (lattice), median cycles; then the goals
(success >= 98 % of what any planner solves, median <= 0.3 s, p95 <= 2 s) and whether they
are met. Timings are wall-clock on whatever else runs on the machine; the CPU-time columns
(``time.process_time`` of the worker around each plan) are what the machine's load hardly changes.
"""
from __future__ import annotations

import argparse
import glob
import math
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from arcnav.eval.pool import process_map
from arcnav.eval.table import write_result_rows
from arcnav.goal_tolerance import ANY_HEADING_RAD  # door queries: any heading, asked for (the figures of docs/planner.md)

ROOT = Path(__file__).resolve().parents[1]
REAL = ROOT.parent / "shared" / "maps-real"


def _floor_jobs(n_floors: int, out: Path, doors: tuple[float, float] = (0.8, 1.4)) -> list[tuple[str, str, int]]:
    from arcnav.maps.floorplan import generate_floor, write_ros_map  # noqa: PLC0415

    jobs = []
    out.mkdir(parents=True, exist_ok=True)
    for seed in range(n_floors):
        cols, rows = (3, 2) if seed % 2 == 0 else (4, 3)
        f = generate_floor(seed, cols=cols, rows=rows, door_m=doors)
        path = write_ros_map(f, out / f"floor_{seed:02d}.yaml")
        jobs.append(("floors", str(path), seed))
    return jobs


def _queries(kind: str, path: str, seed: int, m, ctx, n: int, doors: tuple[float, float]):
    from arcnav.maps.floorplan import door_queries, generate_floor  # noqa: PLC0415

    rng = np.random.default_rng(1000 + seed)
    if kind == "floors":
        cols, rows = (3, 2) if seed % 2 == 0 else (4, 3)
        f = generate_floor(seed, cols=cols, rows=rows, door_m=doors)
        return [(s, g, 0.3, ANY_HEADING_RAD) for s, g in door_queries(f, rng, n, fits=ctx.fits_at)]
    if kind == "shipped" and m.scenario is not None:
        sc = m.scenario
        return [(sc.start, sc.goal, sc.goal_tol_xy_m, sc.goal_tol_theta_rad)]
    x0, y0, x1, y1 = m.bounds
    out = []
    for _ in range(20000):
        if len(out) == n:
            break
        s = (rng.uniform(x0, x1), rng.uniform(y0, y1), rng.uniform(-math.pi, math.pi))
        g = (rng.uniform(x0, x1), rng.uniform(y0, y1), 0.0)
        if math.hypot(s[0] - g[0], s[1] - g[1]) < 0.4 * math.hypot(x1 - x0, y1 - y0):
            continue
        if ctx.fits_at(s) and ctx.fits_at((g[0], g[1], 0.0)) and ctx.fits_at((g[0], g[1], math.pi / 2)):
            out.append((s, g, 0.3, ANY_HEADING_RAD))
    return out


def _one_map(args: tuple[str, str, int, list[str], int, float, tuple[float, float]]) -> list[dict]:
    kind, path, seed, planners, n_queries, time_limit, doors = args
    from arcnav.errors import InputError, NoSolutionError  # noqa: PLC0415
    from arcnav.maps import load_map  # noqa: PLC0415
    from arcnav.planning.planner import plan_query  # noqa: PLC0415
    from arcnav.planning.problem import PlannerOptions, PlanningContext, Query  # noqa: PLC0415
    from arcnav.primitives.library import default_library_path, load_library  # noqa: PLC0415

    lib = load_library(default_library_path())
    m = load_map(path)
    t0 = time.perf_counter()
    ctx = PlanningContext(m, lib, PlannerOptions(time_limit_s=time_limit), "default")
    ctx.prepare()
    prep = time.perf_counter() - t0
    rows = []
    for qi, (s, g, tol, tol_th) in enumerate(_queries(kind, path, seed, m, ctx, n_queries, doors)):
        q = Query(tuple(s), tuple(g), tol, tol_th)
        for pl in planners:
            t = time.perf_counter()
            c = time.process_time()
            row = {"set": kind, "map": Path(path).stem, "query": qi, "planner": pl, "prep_s": prep}
            try:
                r = plan_query(ctx, q, pl)
                row.update(solved=True, time_s=r.planning_time_s, wall_s=time.perf_counter() - t,
                           cpu_s=time.process_time() - c, cycles=r.cycles, expansions=r.expansions)
            except (NoSolutionError, InputError) as exc:
                row.update(solved=False, time_s=time.perf_counter() - t, wall_s=time.perf_counter() - t,
                           cpu_s=time.process_time() - c, reason=str(getattr(exc, "reason", exc))[:120])
            rows.append(row)
    return rows


def _table(rows: list[dict], planners: list[str]) -> tuple[list[str], dict]:
    lines, figures = [], {}
    by_set: dict[str, list[dict]] = {}
    for r in rows:
        by_set.setdefault(r["set"], []).append(r)
    lines.append(f"{'set':8s} {'planner':16s} {'solved':>10s} {'of any':>7s} {'median s':>9s} {'p95 s':>7s} "
                 f"{'cpu med':>8s} {'cpu p95':>8s} {'exp/s':>7s} {'cycles':>7s}")
    for st, rs in by_set.items():
        keys = {(r["map"], r["query"]) for r in rs}
        any_ok = {(r["map"], r["query"]) for r in rs if r["solved"]}
        for pl in planners:
            pr = [r for r in rs if r["planner"] == pl]
            ok = [r for r in pr if r["solved"]]
            ts = [r["time_s"] for r in pr]
            of_any = 100.0 * len([r for r in ok if (r["map"], r["query"]) in any_ok]) / max(1, len(any_ok))
            exps = sum(r.get("expansions", 0) for r in ok)
            tsum = sum(r["time_s"] for r in ok)
            med = statistics.median(ts) if ts else float("nan")
            p95 = float(np.percentile(ts, 95)) if ts else float("nan")
            cs = [r.get("cpu_s", math.nan) for r in pr]
            cmed = statistics.median(cs) if cs else float("nan")
            cp95 = float(np.percentile(cs, 95)) if cs else float("nan")
            cyc = statistics.median(r["cycles"] for r in ok) if ok else float("nan")
            lines.append(f"{st:8s} {pl:16s} {len(ok):4d}/{len(pr):<5d} {of_any:6.1f}% {med:9.3f} {p95:7.3f} "
                         f"{cmed:8.3f} {cp95:8.3f} {(exps / tsum if tsum and exps else 0):7.0f} {cyc:7.1f}")
            figures[(st, pl)] = {"solved": len(ok), "n": len(pr), "of_any_pct": of_any, "median_s": med, "p95_s": p95,
                                 "cpu_median_s": cmed, "cpu_p95_s": cp95,
                                 "queries": len(keys), "any": len(any_ok)}
    return lines, figures


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--floors", type=int, default=6)
    ap.add_argument("--queries", type=int, default=8)
    ap.add_argument("--time-limit", type=float, default=5.0)
    ap.add_argument("--planners", default="all")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--no-shipped", action="store_true", help="floors only")
    ap.add_argument("--doors", default="0.8,1.4", metavar="LO,HI", help="clear door widths of the floors (m)")
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "indoor")
    args = ap.parse_args(argv)
    from arcnav.planning.planner import available_planners  # noqa: PLC0415

    lo, hi = (float(v) for v in args.doors.split(","))
    doors = (lo, hi)
    planners = list(available_planners()) if args.planners == "all" else [p.strip() for p in args.planners.split(",")]
    jobs = [(k, p, s, planners, args.queries, args.time_limit, doors) for k, p, s in _floor_jobs(args.floors, args.out, doors)]
    if not args.no_shipped:
        shipped = sorted(glob.glob(str(ROOT / "maps" / "*.yaml")))
        jobs += [("shipped", p, 0, planners, args.queries, args.time_limit, doors) for p in shipped]
        if (REAL / "warehouse.yaml").exists():
            jobs.append(("warehouse", str(REAL / "warehouse.yaml"), 0, planners, args.queries, args.time_limit, doors))
    t0 = time.perf_counter()
    rows = [r for rs in process_map(_one_map, jobs, max(1, args.workers)) for r in rs]
    wall = time.perf_counter() - t0
    write_result_rows(args.out / "results.json", rows, "--out")
    lines, fig = _table(rows, planners)
    print(f"indoor benchmark: {args.floors} floors x {args.queries} door-crossing queries, shipped maps, warehouse; "
          f"{args.time_limit:g} s limit; {len(planners)} planners; {wall:.0f} s wall on {args.workers} workers")
    print("every planner checks the lattice's swept-body footprints; every plan verified with python-fcl")
    print("\n".join(lines))
    all_lines, all_fig = _table([dict(r, set="all") for r in rows], planners)
    print("\n".join(all_lines[1:]))
    goals_met = True
    for st in ("floors", "all"):
        lat = (fig if st == "floors" else all_fig).get((st, "lattice"))
        if lat:
            ok = lat["of_any_pct"] >= 98.0 and lat["median_s"] <= 0.3 and lat["p95_s"] <= 2.0
            goals_met = goals_met and ok
            print(f"goals ({st}): success {lat['of_any_pct']:.1f} % of what any planner solves (>= 98), "
                  f"median {lat['median_s']:.3f} s (<= 0.3), p95 {lat['p95_s']:.3f} s (<= 2): {'met' if ok else 'NOT met'}"
                  f" (CPU time: median {lat['cpu_median_s']:.3f} s, p95 {lat['cpu_p95_s']:.3f} s; "
                  f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)")
    # the rule: the default planner never fails, inside its limit, a query a baseline solves inside it
    solved_by: dict[tuple[str, int], list[str]] = {}
    for r in rows:
        if r["solved"] and r["planner"] != "lattice":
            solved_by.setdefault((r["map"], r["query"]), []).append(r["planner"])
    fails = [r for r in rows if r["planner"] == "lattice" and not r["solved"]]
    lost = [r for r in fails if (r["map"], r["query"]) in solved_by]
    print(f"queries a baseline solved and the lattice did not: {len(lost)}")
    for r in fails:
        by = solved_by.get((r["map"], r["query"]), [])
        print(f"  lattice failed: {r['map']} query {r['query']}: {r.get('reason')}"
              + (f" (solved by {', '.join(by)})" if by else " (no planner solved it)"))
    return 0 if goals_met and not lost else 1


if __name__ == "__main__":
    sys.exit(main())
