"""Plan quality of the default lattice planner: turn-sense flips, cycles, planning time.

Usage (from the repository root)::

    python benchmarks/bench_plan_quality.py [--queries 10] [--settings 0:0:0,1.5:0.2:0,1.5:0.2:1]

Runs the lattice planner with the default library on the shipped ``maps/*.yaml``
scenarios and on ``--queries`` .scen queries each of Berlin_0_256 and
Denver_1_256 (0.5 m/cell, 8-40 m, chosen by :func:`arcnav.planning.bench.select_queries`),
once per setting ``arc_excess_cost:steer_change_cost:smooth[:smooth_evaluations]`` (the first one is the
baseline; ``0:0:0`` is the planner before this change), all in one process.
A turn-sense flip is a CCW cycle followed by a CW one (or the reverse), straight
cycles in between ignored. Prints per setting: solved, total flips / total cycles
(flips per cycle), median flips, total cycles and the ratio against the first
setting on the queries every setting solved, median planning time and its ratio.
"""
from __future__ import annotations

import argparse
import itertools
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
REAL = ROOT.parent / "shared" / "maps-real"


def flips(plan) -> int:
    """Sign changes of A3 over the plan's turning cycles (|A3| >= 0.05 deg)."""
    senses = [1 if s.a3_deg > 0 else -1 for s in plan.steps if abs(s.a3_deg) >= 0.05]
    return sum(1 for a, b in itertools.pairwise(senses) if a != b)


def queries(n_real: int):
    """``(map path, Map, [Query, ...])`` of the shipped maps and the Moving AI maps."""
    from arcnav.maps import load_map
    from arcnav.planning.bench import select_queries
    from arcnav.planning.problem import Query

    out = []
    for p in sorted((ROOT / "maps").glob("*.yaml")):
        m = load_map(str(p))
        out.append((p, m, [Query(s.start, s.goal, s.goal_tol_xy_m, min(s.goal_tol_theta_rad, math.pi))
                           for s in m.scenarios]))
    for name in ("Berlin_0_256.map", "Denver_1_256.map"):
        p = REAL / name
        if not p.exists() or n_real <= 0:
            continue
        m = load_map(str(p), resolution_m=0.5)
        out.append((p, m, [Query(s.start, s.goal, s.goal_tol_xy_m, min(s.goal_tol_theta_rad, math.pi))
                           for s in select_queries(m.scenarios, 0.5, 3 * n_real, 8.0, 40.0)]))
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--queries", type=int, default=10, help="Moving AI queries per map (usable ones)")
    ap.add_argument("--settings", default="0:0:0,1.5:0:0,1.5:0.1:0,1.5:0.2:0,1.5:0.1:1,1.5:0.2:1",
                    help="comma-separated arc_excess_cost:steer_change_cost:smooth(0/1)[:smooth_evaluations]")
    ap.add_argument("--time-limit", type=float, default=5.0)
    args = ap.parse_args(argv)
    from arcnav.errors import InputError, NoSolutionError
    from arcnav.planning.planner import plan_query
    from arcnav.planning.problem import PlannerOptions, PlanningContext
    from arcnav.primitives.library import default_library_path, load_library

    lib = load_library(default_library_path())
    settings = []
    for item in args.settings.split(","):
        ae, sc, sm, *bud = item.split(":")
        settings.append((float(ae), float(sc), bool(int(sm)), int(bud[0]) if bud else PlannerOptions().smooth_evaluations))
    sets = queries(args.queries)
    results: dict[tuple, dict] = {}
    fp_cache: dict = {}
    for path, m, qs in sets:
        ctxs = {}
        for st in settings:
            kw = dict(arc_excess_cost=st[0], steer_change_cost=st[1], smooth=st[2], smooth_evaluations=st[3],
                      time_limit_s=args.time_limit)
            ctxs[st] = PlanningContext(m, lib, PlannerOptions(**kw), str(default_library_path()), footprint_cache=fp_cache)
            ctxs[st].prepare()
        usable = 0
        for qi, q in enumerate(qs):
            try:
                next(iter(ctxs.values())).validate_query(q)
            except InputError:
                continue
            if not next(iter(ctxs.values())).fits_at(q.start):
                continue
            usable += 1
            if path.suffix == ".map" and usable > args.queries:
                break
            for st, ctx in ctxs.items():
                try:
                    plan = plan_query(ctx, q, map_name=str(path))
                    results[(path.stem, qi, st)] = dict(flips=flips(plan), cycles=plan.cycles,
                                                        time=plan.planning_time_s)
                except NoSolutionError:
                    results[(path.stem, qi, st)] = None
        print(f"{path.stem}: {min(usable, args.queries) if path.suffix == '.map' else usable} queries", file=sys.stderr)
    keys = sorted({(a, b) for a, b, _ in results})
    common = [k for k in keys if all(results.get((k[0], k[1], st)) for st in settings)]
    base = settings[0]
    b_cyc = sum(results[(*k, base)]["cycles"] for k in common)
    b_time = np.median([results[(*k, base)]["time"] for k in common]) if common else float("nan")
    print(f"{len(keys)} queries ({len(common)} solved by every setting); figures over those {len(common)}")
    print(f"{'arc_excess':>10} {'steer_chg':>9} {'smooth':>6} {'budget':>6} {'solved':>6} {'flips':>6} {'flips/cyc':>9} {'med flips':>9} "
          f"{'cycles':>7} {'x base':>7} {'med t ms':>8} {'x base':>7}")
    for st in settings:
        sol = sum(1 for k in keys if results.get((*k, st)))
        R = [results[(*k, st)] for k in common]
        fl = sum(r["flips"] for r in R)
        cy = sum(r["cycles"] for r in R)
        t = float(np.median([r["time"] for r in R])) if R else float("nan")
        print(f"{st[0]:>10g} {st[1]:>9g} {int(st[2]):>6} {st[3]:>6g} {sol:>6} {fl:>6} {fl / max(1, cy):>9.3f} "
              f"{np.median([r['flips'] for r in R]) if R else float('nan'):>9.1f} {cy:>7} {cy / max(1, b_cyc):>7.3f} "
              f"{1e3 * t:>8.1f} {t / b_time:>7.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
