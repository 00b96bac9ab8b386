"""What the ROS nodes add: plan latency through ``arcnav ros planner``, the executor's loop through topics.

Usage (from the repository root, the '.[ros]' extra installed)::

    python benchmarks/bench_ros.py [--goals 10] [--time-scale 200] [--runs 3]

1. **Planner.** The warehouse map (``../shared/maps-real/warehouse.yaml``) is published as an
   OccupancyGrid (``arcnav.ros.convert.grid_from_map``, what ``arcnav ros map`` publishes) through the
   package's planner client (``arcnav.ros.client.PlannerClient``); ``--goals`` goals (aisle to aisle) are sent one at a time on
   ``goal_pose``. Per goal: the latency from publishing the goal to receiving the
   ``nav_msgs/Path`` (parse, plan, verify, markers, JSON, transport), and the time
   ``plan_query`` takes for the same query on the same prepared context in this process (the
   baseline). Prints medians and their ratio, and the map's preparation time (once per map).
2. **Executor.** ``--runs`` runs of the wall-corner scenario through the demo graph (driver node,
   pose topic, antenna topics) with cycles played ``--time-scale`` x real time. Per cycle: the
   loop period (from one cycle's end to the next, on the driver's clock) against the driver's
   playback time of a cycle; the difference is what the topics, the waits and the executor's
   step add. Prints medians.

Everything runs in one process on localhost-only discovery (its own ROS domain).
"""
from __future__ import annotations

import argparse
import math
import os
import statistics
import time
from pathlib import Path

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"

REPO = Path(__file__).resolve().parents[1]
WAREHOUSE = REPO.parent / "shared" / "maps-real" / "warehouse.yaml"


def bench_planner(n_goals: int, domain: int) -> None:
    import numpy as np

    from arcnav.maps import load_map
    from arcnav.planning.planner import plan_query
    from arcnav.planning.problem import Query
    from arcnav.ros.client import PlannerClient
    from arcnav.ros.convert import grid_from_map
    from arcnav.ros.planner_node import PlannerNode
    from arcnav.ros.session import RosSession

    aisles = [(-5.5, -18.0, math.pi / 2), (2.0, -18.0, math.pi / 2), (9.5, -18.0, math.pi / 2), (-4.0, -1.0, 0.0),
              (3.0, 2.0, 0.0), (-12.0, 0.0, math.pi / 2)]
    with RosSession(domain_id=domain) as s:
        planner = s.add(PlannerNode(namespace="/bench", context=s.context))
        c = PlannerClient(s, "/bench")
        c.pub_map.publish(grid_from_map(load_map(WAREHOUSE)))
        s.spin(lambda: planner.last_status.get("state") == "ready", 120)
        prep = planner.setup.prepared
        assert prep is not None
        print(f"planner: warehouse {prep.map.shape[1]} x {prep.map.shape[0]} cells prepared in {prep.preparation_time_s:.2f} s "
              f"(once per map message)")
        lat, base, cycles = [], [], []
        start = aisles[0]
        c.start(start)
        s.spin(timeout_s=0.3)
        rng = np.random.default_rng(0)
        for k in range(n_goals):
            goal = aisles[1 + int(rng.integers(len(aisles) - 1))]
            n = len(c.paths)
            t0 = time.perf_counter()
            c.goal(goal)
            if not s.spin(lambda n=n: len(c.paths) > n, 60):
                print(f"  goal {k}: no plan ({c.status[-1]['message']})")
                continue
            lat.append(time.perf_counter() - t0)
            t1 = time.perf_counter()
            p = plan_query(prep.context, Query(start, goal), "lattice")  # the node's default tolerance: 0.25 m, 0.25 rad
            base.append(time.perf_counter() - t1)
            cycles.append(p.cycles)
        ml, mb = statistics.median(lat), statistics.median(base)
        print(f"planner: {len(lat)} goals, {statistics.median(cycles):.0f} cycles (median): goal -> Path median {ml * 1e3:.0f} ms, "
              f"plan_query alone {mb * 1e3:.0f} ms, ratio {ml / mb:.2f}")


def bench_executor(runs: int, time_scale: float, domain: int) -> None:
    import numpy as np

    from arcnav.ros.demo import DemoGraph
    from arcnav.ros.session import RosSession

    periods, steps, overhead = [], [], []
    for r in range(runs):
        with RosSession(domain_id=domain) as s:
            g = DemoGraph(s, str(REPO / "maps" / "wall_corner.yaml"), time_scale=time_scale, seed=r,
                          namespace=f"/bench{r}")
            s.spin(g.ready, 120)
            g.send_scenario()
            s.spin(lambda: bool(g.executor.results), 300)
            res = g.executor.results[-1]
            t = np.array([x["t_s"] for x in res.records])
            play = g.sim.library.period_s / time_scale
            d = np.diff(t)
            periods.extend(d.tolist())
            overhead.extend((d - play).tolist())
            steps.extend(x["step_time_s"] for x in res.records if not x["replanned"])
            print(f"executor run {r}: {res.final['status']}, {res.final['cycles']} cycles, {res.final['replans']} replans")
    play = 4.0 / time_scale
    print(f"executor: {len(periods)} cycles at {time_scale:g} x real time (playback {play * 1e3:.0f} ms): loop period median "
          f"{statistics.median(periods) * 1e3:.1f} ms, of which topics and waits {statistics.median(overhead) * 1e3:.1f} ms "
          f"and the executor's step {statistics.median(steps) * 1e3:.2f} ms (cycles without a replan)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--goals", type=int, default=10)
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--time-scale", type=float, default=200.0)
    a = ap.parse_args()
    domain = 1 + os.getpid() % 100
    bench_planner(a.goals, domain)
    bench_executor(a.runs, a.time_scale, domain)


if __name__ == "__main__":
    main()
