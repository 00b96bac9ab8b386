"""How long the viz takes on large maps: Rerun recordings and the plan PNG.

Run from the repository root::

    python benchmarks/bench_viz.py [--repeats 5]

Prints the median of the repeats for: a map-only recording, a plan recording
(short and long plans), and the plan PNG, on a synthetic 1000 x 1000 map with
2000 box obstacles and (when ``../shared/maps-real`` is present) the Nav2
warehouse map. The baseline, run in the same process, is a bare recording
holding only the occupancy raster as one ``rr.Image``: the ratio says what
the rest (outlines, plan, timelines, blueprint) costs on top.
"""
from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import rerun as rr
import shapely
from shapely.geometry import box

from arcnav import se2
from arcnav.maps.model import Map
from arcnav.primitives.analytic import analytic_library
from arcnav.viz.plan_png import render_plan_png
from arcnav.viz.rerun_log import log_map_recording, log_plan_recording

REAL = Path(__file__).resolve().parents[1].parent / "shared" / "maps-real"


def synthetic_map(n: int = 1000, res: float = 0.05, n_boxes: int = 2000, seed: int = 0) -> Map:
    rng = np.random.default_rng(seed)
    size = n * res
    lo = rng.uniform(0, size - 1.0, size=(n_boxes, 2))
    wh = rng.uniform(0.1, 1.0, size=(n_boxes, 2))
    obst = shapely.union_all([box(x, y, x + w, y + h) for (x, y), (w, h) in zip(lo, wh, strict=True)])
    rows, cols = np.mgrid[0:n, 0:n]
    occ = shapely.contains_xy(obst, (cols + 0.5) * res, (rows + 0.5) * res)
    return Map(source="synthetic-1000", format="arcnav", resolution_m=res, origin_xy_m=(0.0, 0.0),
               occupied=occ, unknown=np.zeros_like(occ), obstacles=obst)


def chained_plan(lib, start, n_cycles: int, rng: np.random.Generator) -> dict:
    prims = [p for p in lib.primitives if p.direction == "forward"]
    pose = np.asarray(start, dtype=float)
    steps, path = [], [pose]
    for _ in range(n_cycles):
        p = prims[int(rng.integers(len(prims)))]
        end = se2.compose(pose, p.displacement)
        steps.append({"primitive": p.id, "a3_deg": p.a3_deg, "k1": p.k1, "direction": p.direction,
                      "start_pose": pose.tolist(), "end_pose": end.tolist()})
        path.extend(se2.compose(pose, p.poses)[1:])
        pose = end
    return {"format": "arcnav.plan", "version": 1, "status": "solved", "map": "bench", "library": "analytic",
            "planner": "chain", "start": list(start), "goal": pose.tolist(),
            "goal_tolerance": {"xy_m": 0.25, "theta_rad": float(np.pi)}, "steps": steps,
            "path": np.array(path).tolist(), "cycles": n_cycles, "length_m": 0.0,
            "planning_time_s": 0.0, "expansions": 0}


def bare_image_recording(path: Path, m: Map) -> None:
    rec = rr.RecordingStream("arcnav-bench", recording_id="bench", send_properties=False)
    rec.save(str(path))
    rec.log("world/map/occupancy", rr.Image(m.occupied.astype(np.uint8) * 255, color_model="L"), static=True)
    rec.flush()
    rec.disconnect()


def median_s(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    lib = analytic_library()
    maps = [synthetic_map()]
    if (REAL / "warehouse.yaml").exists():
        from arcnav.maps.load import load_map

        maps.append(load_map(REAL / "warehouse.yaml"))
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        for m in maps:
            free = np.argwhere(~m.occupied)
            c = m.cell_center(*free[len(free) // 2])
            rng = np.random.default_rng(0)
            short = chained_plan(lib, (float(c[0]), float(c[1]), 0.0), 30, rng)
            long = chained_plan(lib, (float(c[0]), float(c[1]), 0.0), 1000, rng)
            base = median_s(lambda: bare_image_recording(d / "b.rrd", m), args.repeats)
            t_map = median_s(lambda: log_map_recording(d / "m.rrd", m), args.repeats)
            t_short = median_s(lambda: log_plan_recording(d / "p.rrd", m, short, lib), args.repeats)
            t_long = median_s(lambda: log_plan_recording(d / "l.rrd", m, long, lib), args.repeats)
            t_png = median_s(lambda: render_plan_png(d / "p.png", m, short, lib), args.repeats)
            h, w = m.shape
            print(f"{m.source}: {w} x {h} cells, {int(shapely.get_num_coordinates(m.obstacles))} outline vertices")
            print(f"  baseline: image-only .rrd   {base * 1e3:8.1f} ms")
            print(f"  map recording               {t_map * 1e3:8.1f} ms  ({t_map / base:6.1f} x baseline)")
            print(f"  plan recording, 30 cycles   {t_short * 1e3:8.1f} ms  ({t_short / base:6.1f} x baseline)")
            print(f"  plan recording, 1000 cycles {t_long * 1e3:8.1f} ms  ({t_long / base:6.1f} x baseline)")
            print(f"  plan PNG                    {t_png * 1e3:8.1f} ms  "
                  f"({(d / 'p.png').stat().st_size / 1024:.0f} kB)")
            print(f"  .rrd sizes: map {(d / 'm.rrd').stat().st_size / 1024:.0f} kB, "
                  f"plan {(d / 'p.rrd').stat().st_size / 1024:.0f} kB, long plan {(d / 'l.rrd').stat().st_size / 1024:.0f} kB")


if __name__ == "__main__":
    main()
