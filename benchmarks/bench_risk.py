"""The effect of ``--risk K`` on the shipped scenario maps and a Berlin sample.

Usage: ``python benchmarks/bench_risk.py [--k 0,3,6,10] [--berlin 10]``

For each K: the footprint margin (K times one cycle's deviation from the
library's sigma), how many queries are solved, and the clearance the robot's
own (K = 0) swept body keeps along each plan (minimum over the plan; the
table gives the smallest and the median over queries), and cycles.
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

from arcnav.errors import InputError, NoSolutionError
from arcnav.maps import load_map
from arcnav.planning.bench import select_queries
from arcnav.planning.planner import plan_query
from arcnav.planning.problem import PlannerOptions, PlanningContext, Query
from arcnav.primitives.library import default_library_path, load_library

ROOT = Path(__file__).resolve().parents[1]


def _usable(ctx: PlanningContext, s) -> bool:
    """The benchmark's query filter: valid input and the robot fits at the start."""
    try:
        ctx.validate_query(Query(s.start, s.goal, s.goal_tol_xy_m, min(s.goal_tol_theta_rad, math.pi)))
    except InputError:
        return False
    return ctx.fits_at(s.start)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--k", default="0,3,6,10")
    ap.add_argument("--berlin", type=int, default=10)
    a = ap.parse_args(argv)
    ks = [float(v) for v in a.k.split(",")]
    lib = load_library(default_library_path())
    sets = [(str(p), None) for p in sorted((ROOT / "maps").glob("*.yaml"))]
    berlin = ROOT.parent / "shared" / "maps-real" / "Berlin_0_256.map"
    if berlin.exists() and a.berlin > 0:
        sets.append((str(berlin), 0.5))
    fp_cache: dict = {}
    print(f"library {default_library_path()}")
    print(f"{'K':>4} {'margin_m':>9} {'solved':>8} {'clear_min':>9} {'clear_med':>9} {'cycles_med':>10}")
    for k in ks:
        solved = n = 0
        clear, cyc = [], []
        margin = 0.0
        for path, res in sets:
            m = load_map(path, resolution_m=res)
            base = PlanningContext(m, lib, PlannerOptions(), footprint_cache=fp_cache)
            ctx = PlanningContext(m, lib, PlannerOptions(risk_k=k), footprint_cache=fp_cache)
            margin = ctx.margin_m
            if res is None:
                scen = list(m.scenarios)
            else:
                pool = [s for s in m.scenarios if _usable(base, s)]
                scen = select_queries(pool, res, a.berlin, 8.0, 40.0)
            for s in scen:
                n += 1
                q = Query(s.start, s.goal, s.goal_tol_xy_m, min(s.goal_tol_theta_rad, math.pi))
                try:
                    p = plan_query(ctx, q, map_name=path)
                except (NoSolutionError, InputError):
                    continue
                solved += 1
                cyc.append(p.cycles)
                clear.append(min(base.exact.min_distance_m(base.cycles.footprint(st.control),
                                                           st.start_pose) for st in p.steps))
        print(f"{k:>4g} {margin:>9.3f} {solved:>4}/{n:<3} {min(clear) if clear else float('nan'):>9.3f} "
              f"{np.median(clear) if clear else float('nan'):>9.3f} {np.median(cyc) if cyc else float('nan'):>10.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
