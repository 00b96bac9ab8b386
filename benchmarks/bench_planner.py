"""Benchmark of the planners on the Moving AI street maps (the issue's goals), in one run on 2 cores.

Usage (from the repository root)::

    python benchmarks/bench_planner.py [--queries 50] [--time-limit 5] [--out DIR] [--workers 2]
        [--sample 10] [--planners lattice,ompl-rrt,...]

What it measures, with the default robophysical library at 0.5 m/cell:

1. every planner on Berlin_0_256 and Denver_1_256 (one worker process per map),
   ``--queries`` .scen queries each (8-connected optimal length 8-40 m, where the
   robot fits at the start, spread evenly by length): success, planning time
   median / IQR / p95, cycles, length, clearance, direction changes, expansions;
   OMPL-format logs in ``--out`` (read them with ``ompl.tools.readBenchmarkLog``);
2. on a sample (every k-th solved query, ``--sample`` per map): the cost of the
   default weighted search against the weight-1 search with a 60 s limit;
3. the risk margin: the default planner at ``--risk`` K = 0, 1, 2, 3 on the
   same sample (success, margin, median minimum clearance, cycles).

Timings are wall-clock on whatever else the machine runs; the ratios are
within one run.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
REAL = ROOT.parent / "shared" / "maps-real"
MAPS = [REAL / "Berlin_0_256.map", REAL / "Denver_1_256.map"]
BASELINES = "lattice,ompl-rrt,ompl-kpiece,ompl-est,ompl-sst,ompl-rrtconnect,ompl-rrtstar"


def _round(v: float | None, nd: int) -> float | None:
    return None if v is None else round(v, nd)


def plan_cost(plan, ctx) -> float:
    """The search's cost of a plan (cycles, backward and switch penalties, turning, arc excess, steering change)."""
    return ctx.costs.plan_cost([s.control for s in plan.steps])


def _one_map(args: tuple[str, list[str], int, float, int, str]) -> dict:
    path, planners, n_queries, time_limit, n_sample, out = args
    from arcnav.errors import NoSolutionError
    from arcnav.planning import bench
    from arcnav.planning.planner import available_planners, plan_query
    from arcnav.planning.problem import PlannerOptions, PlanningContext, Query
    from arcnav.primitives.library import default_library_path, load_library

    lib_path = default_library_path()
    lib = load_library(lib_path)
    avail = set(available_planners())
    names = [p for p in planners if p in avail]
    opts = PlannerOptions(time_limit_s=time_limit)
    res = bench.run_benchmark([path], names, lib, str(lib_path), opts, resolution_m=0.5, n_queries=n_queries)
    logs = bench.write_ompl_log(res, Path(out) / f"{Path(path).stem}.log")
    table = bench.format_table(res)
    ms = res.sets[0]
    # 2. weight-1 cost on a sample of queries the default solved
    solved = [r.query for r in ms.runs if r.planner == "lattice" and r.solved]
    step = max(1, len(solved) // max(1, n_sample))
    sample = solved[::step][:n_sample]
    from arcnav.maps import load_map

    m = load_map(path, resolution_m=0.5)
    ctx_w = PlanningContext(m, lib, opts, str(lib_path))
    ctx_1 = PlanningContext(m, lib, PlannerOptions(weight=1.0, time_limit_s=60.0), str(lib_path))
    ctx_w.prepare()
    ctx_1.prepare()
    rows = []
    for qi in sample:
        s = ms.queries[qi]
        q = Query(s.start, s.goal, s.goal_tol_xy_m, min(s.goal_tol_theta_rad, math.pi))
        pw = plan_query(ctx_w, q)
        try:
            p1 = plan_query(ctx_1, q)
            rows.append({"query": qi, "cost_w": plan_cost(pw, ctx_w), "cost_1": plan_cost(p1, ctx_w),
                         "t_w": pw.planning_time_s, "t_1": p1.planning_time_s, "exp_w": pw.expansions, "exp_1": p1.expansions})
        except NoSolutionError as exc:
            rows.append({"query": qi, "cost_w": plan_cost(pw, ctx_w), "cost_1": None, "reason": exc.reason})
    # 3. risk margin
    risk = []
    base = ctx_w  # K = 0 footprints: the clearance the robot itself keeps
    for k in (0.0, 1.0, 2.0, 3.0):
        ctx_k = PlanningContext(m, lib, PlannerOptions(risk_k=k, time_limit_s=time_limit), str(lib_path))
        ctx_k.prepare()
        ok, clear, cyc = 0, [], []
        for qi in sample:
            s = ms.queries[qi]
            try:
                p = plan_query(ctx_k, Query(s.start, s.goal, s.goal_tol_xy_m, min(s.goal_tol_theta_rad, math.pi)))
            except NoSolutionError:
                continue
            ok += 1
            clear.append(min(base.exact.min_distance_m(base.cycles.footprint(st.control), st.start_pose)
                             for st in p.steps) if p.steps else float("nan"))
            cyc.append(p.cycles)
        risk.append({"k": k, "margin_m": ctx_k.margin_m, "solved": ok, "n": len(sample),
                     "clearance_median_m": float(np.median(clear)) if clear else None,  # of the K = 0 footprint
                     "cycles_median": float(np.median(cyc)) if cyc else None})
    return {"map": Path(path).stem, "table": table, "logs": [str(p) for p in logs], "weight": rows, "risk": risk,
            "result": bench.result_to_dict(res)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--queries", type=int, default=50)
    ap.add_argument("--time-limit", type=float, default=5.0)
    ap.add_argument("--sample", type=int, default=10)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--planners", default=BASELINES)
    ap.add_argument("--out", default="/tmp/arcnav-bench")
    a = ap.parse_args(argv)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    planners = [p.strip() for p in a.planners.split(",") if p.strip()]
    t0 = time.perf_counter()
    jobs = [(str(p), planners, a.queries, a.time_limit, a.sample, str(out)) for p in MAPS]
    with ProcessPoolExecutor(max_workers=a.workers) as ex:
        results = list(ex.map(_one_map, jobs))
    for r in results:
        print(r["table"])
        print(f"OMPL logs: {', '.join(r['logs'])}")
        w = [x for x in r["weight"] if x.get("cost_1") is not None]
        if w:
            ratio = np.array([x["cost_w"] / x["cost_1"] for x in w])
            print(f"{r['map']}: default (weight 1.5) cost / weight-1 cost over {len(w)} sampled queries: "
                  f"median {np.median(ratio):.3f}, max {ratio.max():.3f}; weight-1 median time "
                  f"{np.median([x['t_1'] for x in w]):.3f} s vs {np.median([x['t_w'] for x in w]):.3f} s")
        for k in r["risk"]:
            print(f"{r['map']}: risk K={k['k']:g}: margin {k['margin_m']:.3f} m, solved {k['solved']}/{k['n']}, "
                  f"median min clearance (K=0 body) {_round(k['clearance_median_m'], 3)} m, "
                  f"median cycles {k['cycles_median']}")
        print()
    (out / "bench_planner.json").write_text(json.dumps(results, indent=1, default=float) + "\n")
    print(f"total {time.perf_counter() - t0:.1f} s; per-run JSON in {out / 'bench_planner.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
