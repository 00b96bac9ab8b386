"""What the search checker's resolution costs and buys: the default (field 0.025 m, discs 0.05 m) against
the coarser settings of earlier releases (field 0.05 m, discs 0.1 m), in one process, queries alternating.

Usage (from the repository root)::

    python benchmarks/bench_checker_resolution.py [--queries 20] [--floors 3]

* Berlin_0_256 and Denver_1_256 at 0.5 m/cell, ``--queries`` .scen queries each (8-40 m, as
  ``bench_planner.py`` selects them): success, median planning time and expansions per second of the
  default lattice with each setting; the ratio of the medians (same queries, same process, alternating,
  so the machine's load hits both alike);
* ``--floors`` generated floors with narrow doors (0.8-1.05 m clear) and 6 door-crossing queries each:
  success with each setting (the reason for the finer default).
"""
from __future__ import annotations

import argparse
import math
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from arcnav.goal_tolerance import ANY_HEADING_RAD  # door queries: any heading, asked for (the figures of docs/planner.md)

ROOT = Path(__file__).resolve().parents[1]
REAL = ROOT.parent / "shared" / "maps-real"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--queries", type=int, default=20)
    ap.add_argument("--floors", type=int, default=3)
    ap.add_argument("--time-limit", type=float, default=5.0)
    ap.add_argument("--other", default="0.05,0.1", metavar="FIELD_M,DISC_M",
                    help="the setting compared with the default (default: the earlier coarse one)")
    args = ap.parse_args(argv)
    of, od = (float(v) for v in args.other.split(","))
    from arcnav.errors import NoSolutionError  # noqa: PLC0415
    from arcnav.maps import load_map  # noqa: PLC0415
    from arcnav.maps.floorplan import door_queries, generate_floor, write_ros_map  # noqa: PLC0415
    from arcnav.planning import bench  # noqa: PLC0415
    from arcnav.planning.planner import plan_query  # noqa: PLC0415
    from arcnav.planning.problem import PlannerOptions, PlanningContext, Query  # noqa: PLC0415
    from arcnav.primitives.library import default_library_path, load_library  # noqa: PLC0415

    lib = load_library(default_library_path())
    settings = {"fine (default)": PlannerOptions(time_limit_s=args.time_limit),
                f"other ({of:g}/{od:g})": PlannerOptions(time_limit_s=args.time_limit, field_resolution_m=of,
                                                         disc_spacing_m=od)}

    def run(m, queries) -> dict[str, list[tuple[bool, float, int]]]:
        ctxs = {k: PlanningContext(m, lib, o, "default") for k, o in settings.items()}
        for c in ctxs.values():
            c.prepare()
        out: dict[str, list[tuple[bool, float, int]]] = {k: [] for k in settings}
        for i, q in enumerate(queries):
            names = list(settings) if i % 2 == 0 else list(settings)[::-1]
            for k in names:
                t = time.perf_counter()
                try:
                    p = plan_query(ctxs[k], q, "lattice")
                    out[k].append((True, p.planning_time_s, p.expansions))
                except NoSolutionError:
                    out[k].append((False, time.perf_counter() - t, 0))
        return out

    def report(name: str, res: dict[str, list[tuple[bool, float, int]]]) -> None:
        meds = {}
        for k, rs in res.items():
            ok = [r for r in rs if r[0]]
            meds[k] = statistics.median(r[1] for r in rs) if rs else math.nan
            eps = sum(r[2] for r in ok) / max(1e-9, sum(r[1] for r in ok))
            print(f"{name:16s} {k:18s} solved {len(ok):3d}/{len(rs):<3d} median {meds[k]:.3f} s  {eps:7.0f} exp/s")
        a, b = meds.values()
        print(f"{name:16s} median default / other = {a / b:.2f}")

    for path in (REAL / "Berlin_0_256.map", REAL / "Denver_1_256.map"):
        if not path.exists():
            print(f"{path} missing: skipped")
            continue
        m = load_map(str(path), resolution_m=0.5)
        probe = PlanningContext(m, lib, settings["fine (default)"], "default")
        scen = bench.usable_scenarios(m, probe, bench.select_queries(m.scenarios, 0.5, 4 * args.queries, 8.0, 40.0))
        idx = np.unique(np.linspace(0, len(scen) - 1, args.queries).round().astype(int))
        qs = [Query(scen[i].start, scen[i].goal, scen[i].goal_tol_xy_m, min(scen[i].goal_tol_theta_rad, math.pi))
              for i in idx]
        report(path.stem, run(m, qs))
    with tempfile.TemporaryDirectory() as tmp:
        agg: dict[str, list[tuple[bool, float, int]]] = {k: [] for k in settings}
        for seed in range(10, 10 + args.floors):
            f = generate_floor(seed, cols=4, rows=3, door_m=(0.8, 1.05))
            m = load_map(write_ros_map(f, Path(tmp) / f"f{seed}.yaml"))
            probe = PlanningContext(m, lib, settings["fine (default)"], "default")
            qs = [Query(s, g, 0.3, ANY_HEADING_RAD) for s, g in door_queries(f, np.random.default_rng(seed), 6, fits=probe.fits_at)]
            for k, v in run(m, qs).items():
                agg[k].extend(v)
        report("narrow doors", agg)
    return 0


if __name__ == "__main__":
    sys.exit(main())
