"""Collision checking speed: batched raster vs python-fcl per pose vs a shapely STRtree.

Run from the repository root::

    python benchmarks/bench_collision.py [--repeats 5] [--poses 20000] [--big 1000000]

For each real map in ``../shared/maps-real`` (Nav2 warehouse and tb3_sandbox,
Moving AI Berlin and Denver at 0.2 m per cell) and each footprint set (the
analytic 1.2 m x 0.3 m robot; the GM robophysical body when ``arcnav.gm`` is
available) it draws ``--poses`` start poses (80 % in free cells, 20 % anywhere
around the map, random headings and primitives) and times, on exactly those
poses, in one process:

* ``RasterChecker.check`` (one batched call),
* ``FclWorld.collides`` in a Python loop (one call per pose),
* ``StrTreeChecker.check`` (one batched call per footprint),

each as the median of ``--repeats`` runs, and prints poses per second and the
ratios raster / FCL and raster / STRtree. It also checks the answers (misses
must be 0; false alarms are counted), times the raster check on ``--big``
poses (throughput at scale) and on small batches (one search expansion).
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from arcnav.collision import FclWorld, RasterChecker, StrTreeChecker, cycle_footprints
from arcnav.maps import load_map
from arcnav.primitives.analytic import analytic_library
from arcnav.primitives.library import PrimitiveLibrary

REAL = Path(__file__).resolve().parents[1].parent / "shared" / "maps-real"
MAPS = [("warehouse.yaml", None), ("tb3_sandbox.yaml", None), ("Berlin_0_256.map", 0.2), ("Denver_1_256.map", 0.2)]


def median_time(fn: Callable[[], Any], repeats: int) -> tuple[float, Any]:
    times, out = [], None
    for _ in range(repeats):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times), out


def footprint_sets() -> dict[str, dict[str, Any]]:
    sets: dict[str, dict[str, Any]] = {}
    lib = analytic_library(a3_deg=np.arange(-20.0, 21.0, 5.0))
    sets["analytic 1.2x0.3 m (18 prims)"] = cycle_footprints(lib, margin_m=0.02)
    try:
        import arcnav.gm as gm
    except ImportError:
        gm = None
    if gm is not None and hasattr(gm, "body_shape"):
        robot = gm.get_robot("robophysical")
        base = analytic_library(body_length_m=robot.body_length_m, body_width_m=robot.body_width_m,
                                a3_deg=[-20.0, -10.0, 0.0, 10.0, 20.0])
        rd = dict(gm.robot_to_dict(robot), body_length_m=robot.body_length_m, body_width_m=robot.body_width_m)
        glib = PrimitiveLibrary(robot=rd, gait=gm.gait_to_dict(gm.default_gait(robot)), provenance=base.provenance,
                                primitives=base.primitives)
        sets[f"GM {robot.name} body (10 prims)"] = cycle_footprints(glib, margin_m=0.02)
    return sets


def random_poses(m: Any, n: int, rng: np.random.Generator) -> np.ndarray:
    free = np.argwhere(~m.occupied)
    k_free = int(0.8 * n)
    cells = free[rng.integers(0, len(free), k_free)]
    xy_free = m.cell_center(cells[:, 0], cells[:, 1]) + rng.uniform(-0.5, 0.5, (k_free, 2)) * m.resolution_m
    x0, y0, x1, y1 = m.bounds
    pad = 0.02 * max(x1 - x0, y1 - y0)
    xy_any = np.stack([rng.uniform(x0 - pad, x1 + pad, n - k_free), rng.uniform(y0 - pad, y1 + pad, n - k_free)], 1)
    return np.c_[np.concatenate([xy_free, xy_any]), rng.uniform(-np.pi, np.pi, n)]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--poses", type=int, default=20000)
    ap.add_argument("--big", type=int, default=1_000_000)
    args = ap.parse_args(argv)
    if not REAL.is_dir():
        print(f"needs {REAL}", file=sys.stderr)
        return 2
    rng = np.random.default_rng(0)
    sets = footprint_sets()
    rows = []
    for name, res in MAPS:
        m = load_map(REAL / name, resolution_m=res)
        for set_name, fps in sets.items():
            t0 = time.perf_counter()
            rc = RasterChecker(m, fps)
            t_rc = time.perf_counter() - t0
            t0 = time.perf_counter()
            fw = FclWorld(m)
            t_fw = time.perf_counter() - t0
            t0 = time.perf_counter()
            st = StrTreeChecker(m, fps)
            t_st = time.perf_counter() - t0
            P = random_poses(m, args.poses, rng)
            idx = rng.integers(0, len(fps), args.poses)
            polys = rc.footprints
            bodies = [fw.body(p) for p in polys]

            def fcl_loop() -> np.ndarray:
                return np.array([not fw.collides(bodies[i], p) for p, i in zip(P, idx, strict=True)])

            t_r, free_r = median_time(lambda: rc.check(P, idx), args.repeats)
            t_f, free_f = median_time(fcl_loop, args.repeats)
            t_s, free_s = median_time(lambda: st.check(P, idx), args.repeats)
            misses = int((free_r & ~free_f).sum())
            false_alarms = int((~free_r & free_f).sum())
            oracle_disagree = int((free_f != free_s).sum())
            big = random_poses(m, args.big, rng)
            big_idx = rng.integers(0, len(fps), args.big)
            t_big, _ = median_time(lambda: rc.check(big, big_idx), args.repeats)
            small = {}
            for b in (64, 4096):
                Pb, ib = P[:b], idx[:b]
                n_calls = max(1, 20000 // b)
                t_b, _ = median_time(lambda: [rc.check(Pb, ib) for _ in range(n_calls)], args.repeats)
                small[b] = b * n_calls / t_b
            row = {
                "map": f"{name} ({m.shape[1]}x{m.shape[0]} @ {m.resolution_m} m)", "set": set_name,
                "raster": args.poses / t_r, "fcl": args.poses / t_f, "str": args.poses / t_s,
                "raster_big": args.big / t_big, "small": small,
                "misses": misses, "false_alarms": false_alarms, "free": int(free_f.sum()),
                "disagree": oracle_disagree, "build": (t_rc, t_fw, t_st),
            }
            rows.append(row)
            print(f"{row['map']} | {set_name}")
            print(f"  build s: raster {t_rc:.2f}, fcl {t_fw:.2f}, strtree {t_st:.2f}")
            print(f"  poses/s on the same {args.poses} poses (median of {args.repeats}): raster {row['raster']:,.0f}, "
                  f"FCL per pose {row['fcl']:,.0f}, STRtree batched {row['str']:,.0f}")
            print(f"  ratios: raster/FCL {row['raster'] / row['fcl']:.0f}x, raster/STRtree {row['raster'] / row['str']:.1f}x, "
                  f"STRtree/FCL {row['str'] / row['fcl']:.1f}x")
            print(f"  raster on {args.big:,} poses: {row['raster_big']:,.0f} poses/s; batches of 64: {small[64]:,.0f}/s, "
                  f"of 4096: {small[4096]:,.0f}/s")
            print(f"  answers: {row['free']} truly free, misses {misses}, false alarms {false_alarms} "
                  f"({100.0 * false_alarms / max(row['free'], 1):.1f} %), FCL vs STRtree disagreements {oracle_disagree}")
            sys.stdout.flush()
    print("\nsummary (poses/s)")
    print(f"{'map':44s} {'footprints':30s} {'raster':>11s} {'raster 1M':>11s} {'FCL':>9s} {'STRtree':>9s} {'R/FCL':>7s} {'R/STR':>6s}")
    for r in rows:
        print(f"{r['map']:44s} {r['set']:30s} {r['raster']:11,.0f} {r['raster_big']:11,.0f} {r['fcl']:9,.0f} "
              f"{r['str']:9,.0f} {r['raster'] / r['fcl']:6.0f}x {r['raster'] / r['str']:5.1f}x")
    bad = [r for r in rows if r["misses"]]
    if bad:
        print("MISSES: the raster checker said free where FCL collides", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
