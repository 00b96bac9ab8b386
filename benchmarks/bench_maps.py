"""How long the map readers take on the real maps and on large vector maps.

Run from the repository root::

    python benchmarks/bench_maps.py [--repeats 5]

Prints the median of the repeats for: reading each real map with
``load_map`` (Nav2 warehouse 1006 x 1674 and tb3_sandbox, Moving AI Berlin
with its 930 scenarios), the raster -> merged-boxes geometry step alone on the
warehouse, rasterising the shipped forest map, and a synthetic 30 x 30 m map
with 400 obstacles at 0.02 m (2.25 M cells). Baselines run in the same
process: for ROS maps, Pillow decoding the image into a numpy array (what any
reader must do); for vector maps, a brute-force ``shapely.intersects`` of
every cell box (on a 0.05 m raster of the forest, the largest where that is
bearable). The ratio is reader time / baseline time.
"""
from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import shapely
from PIL import Image

from arcnav.maps import load_map
from arcnav.maps.raster import cells_to_geometry, rasterize

REPO = Path(__file__).resolve().parents[1]
REAL = REPO.parent / "shared" / "maps-real"


def median_time(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def synthetic_map(path: Path, n: int = 400, seed: int = 0) -> None:
    rng = np.random.default_rng(seed)
    lines = ["format: arcnav.map", "version: 1", "bounds: [0, 0, 30, 30]", "resolution_m: 0.02", "obstacles:", "  circles:"]
    for x, y, r in zip(*rng.uniform([1, 1, 0.1], [29, 29, 0.4], size=(n // 2, 3)).T, strict=True):
        lines.append(f"    - {{centre: [{x:.3f}, {y:.3f}], radius_m: {r:.3f}}}")
    lines.append("  boxes:")
    for x, y, a, b, yaw in zip(*rng.uniform([1, 1, 0.2, 0.2, 0], [29, 29, 1.5, 1.5, 180], size=(n // 2, 5)).T, strict=True):
        lines.append(f"    - {{centre: [{x:.3f}, {y:.3f}], size: [{a:.3f}, {b:.3f}], yaw_deg: {yaw:.1f}}}")
    path.write_text("\n".join(lines) + "\n")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    r = args.repeats
    print(f"median of {r} repeats (seconds)")
    if REAL.is_dir():
        for name in ("warehouse", "tb3_sandbox"):
            y = REAL / f"{name}.yaml"
            t = median_time(lambda: load_map(y), r)
            base = median_time(lambda: np.asarray(Image.open(REAL / f"{name}.pgm").convert("L")), r)
            m = load_map(y)
            print(f"load_map {name:12s} {m.shape[1]}x{m.shape[0]}: {t:.3f} s  (Pillow decode {base:.4f} s, ratio {t / base:.1f})")
        m = load_map(REAL / "warehouse.yaml")
        t = median_time(lambda: cells_to_geometry(m.occupied, m.origin_xy_m, m.resolution_m), r)
        print(f"cells_to_geometry warehouse: {t:.3f} s ({len(m.obstacles.geoms)} polygons)")
        t = median_time(lambda: load_map(REAL / "Berlin_0_256.map", resolution_m=0.5), r)
        print(f"load_map Berlin_0_256 + 930 scenarios: {t:.3f} s")
    else:
        print(f"(no {REAL}: real-map figures skipped)")
    forest = load_map(REPO / "maps" / "forest.yaml")
    t = median_time(lambda: rasterize(forest.obstacles, forest.origin_xy_m, forest.resolution_m, forest.shape), r)
    h, w = forest.shape
    rr_, cc = np.meshgrid(np.arange(h), np.arange(w), indexing="ij")
    res, (x0, y0) = forest.resolution_m, forest.origin_xy_m
    eps = 1e-9 * res

    def brute() -> np.ndarray:
        cells = shapely.box(x0 + cc.ravel() * res + eps, y0 + rr_.ravel() * res + eps,
                            x0 + (cc.ravel() + 1) * res - eps, y0 + (rr_.ravel() + 1) * res - eps)
        return shapely.intersects(forest.obstacles, cells).reshape(h, w)

    base = median_time(brute, max(1, r // 2))
    same = bool((brute() == rasterize(forest.obstacles, forest.origin_xy_m, res, forest.shape)).all())
    print(f"rasterize forest {w}x{h}: {t:.3f} s  (per-cell shapely {base:.3f} s, ratio {t / base:.2f}, identical: {same})")
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "big.yaml"
        synthetic_map(p)
        t = median_time(lambda: load_map(p), r)
        m = load_map(p)
        print(f"load_map synthetic 400 obstacles {m.shape[1]}x{m.shape[0]}: {t:.3f} s")


if __name__ == "__main__":
    main()
