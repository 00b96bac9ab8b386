"""The clearance cost (issue 22): the plans' minimum clearance with and without it, and what it costs.

    python benchmarks/bench_clearance.py [--libraries gm,default] [--time-limit 5]

Queries: three on ``maps/wall_corner.yaml`` (goal tolerance 0.25 m / 0.25 rad). For each library
(the GM-built one and the shipped default) and each setting (``clearance_cost`` 0, and the
default), prints per query the cycles, the expansions and the exact (python-fcl) minimum
clearance of the swept body, then the medians and the ratio of planning times, with the library,
the budget and the machine's load beside them.
"""
from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
QUERIES = (((2.0, 3.0, 0.0), (11.0, 9.0, 0.0)), ((1.0, 1.0, 90.0), (12.0, 4.0, -90.0)),
           ((3.0, 10.0, 0.0), (9.0, 2.0, -90.0)))
LIBRARIES = {"gm": ROOT / "primitives" / "robophysical.gm-sim.json",
             "default": ROOT / "primitives" / "robophysical.calibrated.json"}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--libraries", default="gm,default")
    ap.add_argument("--time-limit", type=float, default=5.0)
    a = ap.parse_args(argv)
    from arcnav.maps.load import load_map
    from arcnav.planning.planner import plan_query
    from arcnav.planning.problem import PlannerOptions, PlanningContext, Query
    from arcnav.primitives.library import load_library

    m = load_map(ROOT / "maps" / "wall_corner.yaml")
    print(f"load average at the start {os.getloadavg()[0]:.2f}; budget {a.time_limit:g} s per query")
    for name in a.libraries.split(","):
        lib = load_library(LIBRARIES.get(name, Path(name)))
        times: dict[str, list[float]] = {}
        for label, kw in (("no clearance cost", {"clearance_cost": 0.0}), ("default", {})):
            ctx = PlanningContext(m, lib, PlannerOptions(time_limit_s=a.time_limit, **kw), name)
            ctx.prepare()
            clear, cyc, t = [], [], []
            for s, g in QUERIES:
                q = Query((s[0], s[1], math.radians(s[2])), (g[0], g[1], math.radians(g[2])), 0.25, 0.25)
                try:
                    p = plan_query(ctx, q)
                except Exception as exc:  # noqa: BLE001 - a benchmark reports and goes on
                    print(f"  {name:8s} {label:18s} {s} -> {g}: no plan ({exc})")
                    continue
                clear.append(float(p.stats["min_clearance_m"]))
                cyc.append(p.cycles)
                t.append(p.planning_time_s)
                print(f"  {name:8s} {label:18s} {s} -> {g}: {p.cycles} cycles, {p.expansions} expansions, "
                      f"min clearance {clear[-1]:.3f} m, {p.planning_time_s:.3f} s")
            times[label] = t
            if clear:
                print(f"{name} ({lib.robot.get('name', '')}) {label}: median min clearance "
                      f"{statistics.median(clear):.3f} m, median cycles {statistics.median(cyc):g}, median planning "
                      f"{statistics.median(t):.3f} s; load {os.getloadavg()[0]:.2f}")
        if times.get("default") and times.get("no clearance cost"):
            r = statistics.median(times["default"]) / statistics.median(times["no clearance cost"])
            print(f"{name}: planning time with the cost / without: x{r:.2f} (medians, same process)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
