"""Which conservative checker should the search use: the disc cover or the heading-bin raster?

Usage (from the repository root)::

    python benchmarks/bench_search_checker.py [--queries 20] [--poses 3000] [--repeats 3]

On Berlin_0_256 and Denver_1_256 at 0.5 m/cell with the default library and
planner options, in one process:

1. **the search's access pattern**: "every successor footprint from one start
   pose" (one expansion) for ``--poses`` poses (the start poses of the
   queries' plans' cycles, plus random poses in free cells): the disc cover
   (:meth:`arcnav.collision.search.SearchChecker.check_all`, the planner's)
   against :meth:`arcnav.collision.raster.RasterChecker.check` on the same
   pose repeated per footprint; median microseconds per expansion, and the
   false-alarm rate (successors reported blocked that python-fcl finds free)
   of each;
2. **the planner benchmark**: ``--queries`` .scen queries per map (8-40 m,
   as :mod:`arcnav.planning.bench` selects them) planned with the default
   planner twice per query, alternating, once with each checker answering
   the search's expansions (continuous-A3 cycles, the goal flood and the
   smoothing always use the disc cover, which the raster cannot serve):
   success, median planning time, cycles. The raster context's footprints
   are rasterised once per map (not timed).

Timings are medians over ``--repeats`` passes of one process on whatever else
the machine runs; compare the two within one run.
"""
from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
REAL = ROOT.parent / "shared" / "maps-real"


def _queries(m: Any, ctx: Any, n: int) -> list[Any]:
    from arcnav.planning.bench import select_queries, usable_scenarios
    from arcnav.planning.problem import Query

    return [Query(s.start, s.goal, s.goal_tol_xy_m, min(s.goal_tol_theta_rad, math.pi))
            for s in select_queries(usable_scenarios(m, ctx, m.scenarios), 0.5, n, 8.0, 40.0)]


def _raster_context(m: Any, lib: Any, opts: Any, fp: dict) -> Any:
    """A planning context whose search expansions are answered by a RasterChecker."""
    from arcnav.collision.raster import RasterChecker
    from arcnav.collision.search import CycleChecker
    from arcnav.planning.problem import PlanningContext

    ctx = PlanningContext(m, lib, opts, "default", footprint_cache=fp)
    disc = ctx.cycles
    raster = RasterChecker(m, disc.footprints, n_heading_bins=72)
    idx = np.arange(len(disc.footprints))

    class RasterCycles(CycleChecker):
        def check_all(self, pose: Any) -> Any:
            return raster.check(np.repeat(np.asarray(pose, dtype=float)[None, :], len(idx), axis=0), idx)

    rc = RasterCycles(disc.index, disc.dfield, disc.successors, disc.footprints, disc.margin_m, disc.shape_slack_m)
    ctx.__dict__["cycles"] = rc  # replaces the cached part before anything else is built from it
    ctx.prepare()
    return ctx, raster


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--queries", type=int, default=20)
    ap.add_argument("--poses", type=int, default=3000)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args(argv)
    from arcnav.errors import NoSolutionError
    from arcnav.maps import load_map
    from arcnav.planning.planner import plan_query
    from arcnav.planning.problem import PlannerOptions, PlanningContext
    from arcnav.primitives.library import default_library_path, load_library

    lib = load_library(default_library_path())
    opts = PlannerOptions()
    fp: dict = {}
    rng = np.random.default_rng(0)
    for name in ("Berlin_0_256.map", "Denver_1_256.map"):
        m = load_map(str(REAL / name), resolution_m=0.5)
        disc_ctx = PlanningContext(m, lib, opts, "default", footprint_cache=fp)
        disc_ctx.prepare()
        t0 = time.perf_counter()
        raster_ctx, raster = _raster_context(m, lib, opts, fp)
        t_raster = time.perf_counter() - t0
        qs = _queries(m, disc_ctx, args.queries)
        # -- 2. the planner, alternating the two contexts per query
        times: dict[str, list[list[float]]] = {"disc": [[] for _ in qs], "raster": [[] for _ in qs]}
        cycles: dict[str, list[int | None]] = {"disc": [None] * len(qs), "raster": [None] * len(qs)}
        starts = []
        for _ in range(args.repeats):
            for i, q in enumerate(qs):
                for label, ctx in (("disc", disc_ctx), ("raster", raster_ctx)):
                    try:
                        p = plan_query(ctx, q)
                    except NoSolutionError:
                        continue
                    times[label][i].append(p.planning_time_s)
                    cycles[label][i] = p.cycles
                    if label == "disc" and len(starts) < args.poses:
                        starts.extend(st.start_pose for st in p.steps)
        # -- 1. one expansion: every successor from one pose
        free = np.argwhere(~m.occupied)
        k = max(0, args.poses - len(starts))
        pick = free[rng.integers(len(free), size=k)]
        rand = np.column_stack([m.origin_xy_m[0] + (pick[:, 1] + rng.random(k)) * m.resolution_m,
                                m.origin_xy_m[1] + (pick[:, 0] + rng.random(k)) * m.resolution_m,
                                rng.uniform(-math.pi, math.pi, k)])
        P = np.concatenate([np.array(starts[:args.poses]).reshape(-1, 3), rand])
        disc = disc_ctx.cycles
        n = len(disc.footprints)
        idx = np.arange(n)
        t_disc, t_rast = [], []
        for _ in range(args.repeats):
            t = time.perf_counter()
            fd = np.array([disc.check_all(p) for p in P])
            t_disc.append((time.perf_counter() - t) / len(P))
            t = time.perf_counter()
            fr = np.array([raster.check(np.repeat(p[None, :], n, axis=0), idx) for p in P])
            t_rast.append((time.perf_counter() - t) / len(P))
        exact = disc_ctx.exact
        truth = np.array([[not exact.collides(disc.footprints[j], p) for j in range(n)] for p in P])
        miss_d, miss_r = int((fd & ~truth).sum()), int((fr & ~truth).sum())
        fa_d = float((~fd & truth).sum() / max(1, truth.sum()))
        fa_r = float((~fr & truth).sum() / max(1, truth.sum()))
        print(f"{Path(name).stem}: {len(P)} poses x {n} successors; raster built in {t_raster:.2f} s")
        td, tr = statistics.median(t_disc), statistics.median(t_rast)
        print(f"  one expansion (all successors from one pose): disc {1e6 * td:.1f} us, "
              f"raster {1e6 * tr:.1f} us (raster / disc {tr / td:.2f})")
        print(f"  false alarms (blocked where FCL finds the cycle free): disc {100 * fa_d:.1f} %, raster {100 * fa_r:.1f} %; "
              f"misses disc {miss_d}, raster {miss_r}")
        for label in ("disc", "raster"):
            solved = [i for i in range(len(qs)) if times[label][i]]
            med = statistics.median(statistics.median(times[label][i]) for i in solved) if solved else float("nan")
            cyc = [cycles[label][i] for i in solved]
            print(f"  planner with {label:6s}: solved {len(solved)}/{len(qs)}, median planning time {med:.3f} s, "
                  f"median cycles {statistics.median(cyc) if cyc else float('nan')}")
        both = [i for i in range(len(qs)) if times["disc"][i] and times["raster"][i]]
        if both:
            r = [statistics.median(times["raster"][i]) / statistics.median(times["disc"][i]) for i in both]
            print(f"  raster / disc planning time per query: median {statistics.median(r):.2f} over {len(both)} queries")
    return 0


if __name__ == "__main__":
    sys.exit(main())
