"""How often the default planner reports a goal pocket, and whether any such report was wrong.

Usage (from the repository root)::

    python benchmarks/bench_pockets.py [--queries 400] [--time-limit 5] [--recheck-limit 30]

On Berlin_0_256 and Denver_1_256 at 0.5 m/cell, up to ``--queries`` .scen
queries per map of 4-80 m (where the robot fits at the start), spread evenly
by length: the default planner with its backward goal search (``GoalFlood``).
Every query it reports as a pocket is planned again without the backward
search and a ``--recheck-limit`` second limit; a plan found then would be a
wrong report. Prints solved / pocket / other failures per map and the recheck.
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MAPS = [ROOT.parent / "shared" / "maps-real" / "Berlin_0_256.map", ROOT.parent / "shared" / "maps-real" / "Denver_1_256.map"]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--queries", type=int, default=400)
    ap.add_argument("--time-limit", type=float, default=5.0)
    ap.add_argument("--recheck-limit", type=float, default=30.0)
    a = ap.parse_args(argv)

    from arcnav.errors import InputError, NoSolutionError
    from arcnav.maps import load_map
    from arcnav.planning import bench
    from arcnav.planning import planner as P
    from arcnav.planning.lattice import GoalPocket
    from arcnav.planning.problem import PlannerOptions, PlanningContext, Query
    from arcnav.primitives.library import default_library_path, load_library

    lib = load_library(default_library_path())
    wrong = 0
    for path in MAPS:
        m = load_map(str(path), resolution_m=0.5)
        ctx = PlanningContext(m, lib, PlannerOptions(time_limit_s=a.time_limit), str(default_library_path()))
        ctx.prepare()

        def query(s):  # noqa: ANN001, ANN202
            return Query(s.start, s.goal, s.goal_tol_xy_m, min(s.goal_tol_theta_rad, math.pi))

        def usable(s) -> bool:  # noqa: ANN001
            try:
                ctx.validate_query(query(s))
            except InputError:
                return False
            return ctx.fits_at(s.start)

        qs = bench.select_queries([s for s in m.scenarios if usable(s)], 0.5, a.queries, 4.0, 80.0)
        solved, pockets, other, t_pocket = 0, [], [], []
        t0 = time.perf_counter()
        for i, s in enumerate(qs):
            t1 = time.perf_counter()
            try:
                P.plan_query(ctx, query(s))
                solved += 1
            except GoalPocket:
                pockets.append(i)
                t_pocket.append(time.perf_counter() - t1)
            except NoSolutionError as exc:
                other.append(f"{i}: {exc.reason[:70]}")
        print(f"{path.stem}: {len(qs)} queries of 4-80 m, {solved} solved, {len(pockets)} pockets "
              f"(reported in {', '.join(f'{t:.1f}' for t in t_pocket)} s), {len(other)} other failures "
              f"({time.perf_counter() - t0:.0f} s)")
        for o in other:
            print(f"  other: {o}")
        ctx_r = PlanningContext(m, lib, PlannerOptions(time_limit_s=a.recheck_limit, pocket_search=False),
                                str(default_library_path()))
        for i in pockets:
            try:
                p = P.plan_query(ctx_r, query(qs[i]), verify=False)
                wrong += 1
                print(f"  pocket {i}: WRONG, planned without the backward search ({p.cycles} cycles)")
            except NoSolutionError as exc:
                print(f"  pocket {i}: confirmed, without the backward search: {exc.reason[:80]}")
    print(f"wrong pocket reports: {wrong}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
