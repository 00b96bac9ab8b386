"""Closed loop past obstacles the planner does not know: random crates on the planned route.

Usage (from the repository root)::

    python benchmarks/bench_hidden.py [--crates 3] [--seeds 3] [--maps maps/*.yaml] [--contact-radius 0.25]
        [--workers 2]

For every shipped ``maps/*.yaml`` scenario the default planner plans once on the
planning map; then ``--crates`` hidden crates (0.3-0.8 m squares at a random
yaw, seeded) are placed one at a time on that plan's route (at 35-80 % of its
length, up to 0.25 m beside it, never within 1.5 m of the start or goal), each
making a true world the planner does not know, and the simulated robot runs
the plan in closed loop over ``--seeds`` noise seeds (tracker on, library
noise). A run succeeds when the true pose ends within the goal tolerance with
no body overlap with the true world (antenna touches are allowed: they are how
the robot finds the crate). Prints per map: success, runs with a body
collision, median contacts, replans and cycles; then the totals.
"""
from __future__ import annotations

import argparse
import glob
import math
import statistics
import sys
from pathlib import Path

import numpy as np

from arcnav.eval.pool import process_map

ROOT = Path(__file__).resolve().parents[1]


def _crate_worlds(m, plan, n: int, rng: np.random.Generator):
    """``n`` (world map, crate polygon) pairs: the planning map plus one crate on the plan's route."""
    import shapely  # noqa: PLC0415
    from shapely import affinity  # noqa: PLC0415

    from arcnav.maps import raster  # noqa: PLC0415
    from arcnav.maps.model import Map  # noqa: PLC0415

    path = np.asarray(plan.path)
    seg = np.hypot(np.diff(path[:, 0]), np.diff(path[:, 1]))
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    total = float(cum[-1])
    out = []
    for _ in range(200):
        if len(out) == n:
            break
        s = rng.uniform(0.35, 0.8) * total
        i = int(np.searchsorted(cum, s))
        i = min(max(i, 1), len(path) - 1)
        x, y, th = path[i]
        off = rng.uniform(-0.25, 0.25)
        cx, cy = x - off * math.sin(th), y + off * math.cos(th)
        if min(math.hypot(cx - plan.start[0], cy - plan.start[1]), math.hypot(cx - plan.goal[0], cy - plan.goal[1])) < 1.5:
            continue
        side = rng.uniform(0.3, 0.8)
        crate = affinity.rotate(shapely.box(cx - side / 2, cy - side / 2, cx + side / 2, cy + side / 2),
                                rng.uniform(0, 90), origin=(cx, cy))
        occ = np.array(m.occupied) | raster.rasterize(crate, m.origin_xy_m, m.resolution_m, m.shape)
        obstacles = raster.as_multipolygon(shapely.union_all([m.obstacles, crate]))
        w = Map(m.source, m.format, m.resolution_m, m.origin_xy_m, occ, m.unknown, obstacles, m.scenarios, dict(m.meta))
        out.append((w, crate))
    return out


def _one_map(args: tuple[str, int, int, float, int, tuple[float, float] | None, float]) -> list[dict]:
    mp, n_crates, n_seeds, radius, seed0, checker, risk = args
    from arcnav.execution.runner import run  # noqa: PLC0415
    from arcnav.execution.step import ExecEnv, ExecutorOptions, start  # noqa: PLC0415
    from arcnav.maps import load_map  # noqa: PLC0415
    from arcnav.planning.planner import plan_query  # noqa: PLC0415
    from arcnav.planning.problem import PlannerOptions, Query  # noqa: PLC0415
    from arcnav.primitives.library import default_library_path, load_library  # noqa: PLC0415
    from arcnav.robot.simulated import SimulatedRobot  # noqa: PLC0415

    lib = load_library(default_library_path())
    m = load_map(mp)
    sc = m.scenario
    env = ExecEnv(m, lib, PlannerOptions(), map_name=mp)
    q = Query(sc.start, sc.goal, sc.goal_tol_xy_m, sc.goal_tol_theta_rad)
    plan = plan_query(env.context(()), q)
    route = plan   # the crates go on the default planner's route, whatever --checker says
    if checker is not None or risk > 0:
        fr, ds = checker if checker is not None else (PlannerOptions().field_resolution_m, PlannerOptions().disc_spacing_m)
        env = ExecEnv(m, lib, PlannerOptions(field_resolution_m=fr, disc_spacing_m=ds, risk_k=risk), map_name=mp)
        plan = plan_query(env.context(()), q)
    rng = np.random.default_rng(seed0 + sum(map(ord, Path(mp).name)))
    rows = []
    for ci, (world, _crate) in enumerate(_crate_worlds(m, route, n_crates, rng)):
        for seed in range(n_seeds):
            bot = SimulatedRobot(world, lib, np.random.default_rng(seed), sc.start)
            res = run(bot, start(plan), env, ExecutorOptions(contact_radius_m=radius))
            f = res.final
            rows.append({"map": Path(mp).stem, "crate": ci, "seed": seed, "status": f["status"],
                         "success": bool(f.get("success")), "collisions": int(f.get("collisions", 0)),
                         "contacts": int(f["contacts"]), "replans": int(f["replans"]), "cycles": int(f["cycles"]),
                         "reason": f["reason"]})
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--crates", type=int, default=3)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--maps", nargs="*", default=sorted(glob.glob(str(ROOT / "maps" / "*.yaml"))))
    ap.add_argument("--contact-radius", type=float, default=0.25)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0, help="seed of the crate placement")
    ap.add_argument("--risk", type=float, default=0.0, help="the executor plans with this --risk K (crates stay put)")
    ap.add_argument("--checker", default=None, metavar="FIELD_M,DISC_M",
                    help="the executor plans with this search-checker resolution (crates stay on the default's route)")
    args = ap.parse_args(argv)
    checker = None if args.checker is None else tuple(float(v) for v in args.checker.split(","))
    jobs = [(mp, args.crates, args.seeds, args.contact_radius, args.seed, checker, args.risk) for mp in args.maps]
    results = process_map(_one_map, jobs, max(1, args.workers))
    allrows = [r for rows in results for r in rows]
    print(f"hidden crates: {args.crates} per map x {args.seeds} seeds, contact disc radius {args.contact_radius} m")
    print(f"{'map':18s} {'success':>9s} {'collided':>9s} {'contacts':>9s} {'replans':>8s} {'cycles':>7s}")
    for rows in results:
        if not rows:
            continue
        ok = sum(r["success"] for r in rows)
        col = sum(r["collisions"] > 0 for r in rows)
        print(f"{rows[0]['map']:18s} {ok:4d}/{len(rows):<4d} {col:9d} {statistics.median(r['contacts'] for r in rows):9.1f} "
              f"{statistics.median(r['replans'] for r in rows):8.1f} {statistics.median(r['cycles'] for r in rows):7.1f}")
    ok = sum(r["success"] for r in allrows)
    col = sum(r["collisions"] > 0 for r in allrows)
    print(f"{'all':18s} {ok:4d}/{len(allrows):<4d} {col:9d}")
    for r in allrows:
        if not r["success"]:
            print(f"  fail {r['map']} crate {r['crate']} seed {r['seed']}: {r['status']}, {r['collisions']} body "
                  f"collisions, {r['reason']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
