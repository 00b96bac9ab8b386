"""The fast checker against two exact oracles on the real maps: zero misses, false alarms counted.

Run with ``pytest tests/test_collision_realmaps.py -s`` to see the counts.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import shapely

from arcnav.collision import FclWorld, RasterChecker, StrTreeChecker, cycle_footprints
from arcnav.maps import load_map
from arcnav.primitives.analytic import analytic_library
from arcnav.primitives.library import PrimitiveLibrary

MAPS_DIR = Path(__file__).resolve().parents[1].parent / "shared" / "maps-real"
MAPS = [("warehouse.yaml", None), ("tb3_sandbox.yaml", None), ("Berlin_0_256.map", 0.2), ("Denver_1_256.map", 0.2)]
N_POSES = 5000

pytestmark = pytest.mark.skipif(not MAPS_DIR.is_dir(), reason="needs ../shared/maps-real beside the repository")


def gm_library():
    try:
        import arcnav.gm as gm
    except ImportError:
        return None
    if not hasattr(gm, "body_shape"):
        return None
    robot = gm.get_robot("robophysical")
    base = analytic_library(body_length_m=robot.body_length_m, body_width_m=robot.body_width_m,
                            a3_deg=[-20.0, 0.0, 12.0])
    rd = dict(gm.robot_to_dict(robot), body_length_m=robot.body_length_m, body_width_m=robot.body_width_m)
    return PrimitiveLibrary(robot=rd, gait=gm.gait_to_dict(gm.default_gait(robot)), provenance=base.provenance,
                            primitives=base.primitives)


@pytest.fixture(scope="module")
def footprints():
    lib = analytic_library(a3_deg=[-20.0, -8.0, 0.0, 15.0])
    fps = dict(cycle_footprints(lib, ["f-20.0_k0.0", "f+0.0_k0.0", "b-8.0_k0.0", "f+15.0_k0.0"], margin_m=0.02))
    glib = gm_library()
    if glib is not None:
        for pid, fp in cycle_footprints(glib, margin_m=0.02).items():
            fps["gm:" + pid] = fp
    return fps


def random_poses(m, n, rng):
    """80 % with the position in a random free cell, 20 % anywhere in (and just around) the map."""
    free = np.argwhere(~m.occupied)
    k_free = int(0.8 * n)
    cells = free[rng.integers(0, len(free), k_free)]
    xy_free = m.cell_center(cells[:, 0], cells[:, 1]) + rng.uniform(-0.5, 0.5, (k_free, 2)) * m.resolution_m
    x0, y0, x1, y1 = m.bounds
    pad = 0.02 * max(x1 - x0, y1 - y0)
    xy_any = np.stack([rng.uniform(x0 - pad, x1 + pad, n - k_free), rng.uniform(y0 - pad, y1 + pad, n - k_free)], 1)
    xy = np.concatenate([xy_free, xy_any])
    return np.c_[xy, rng.uniform(-np.pi, np.pi, n)]


@pytest.mark.parametrize("name,res", MAPS, ids=[m[0] for m in MAPS])
def test_raster_checker_never_misses_a_collision(name, res, footprints):
    m = load_map(MAPS_DIR / name, resolution_m=res)
    rc = RasterChecker(m, footprints)
    fw = FclWorld(m)
    st = StrTreeChecker(m, footprints)
    rng = np.random.default_rng(sum(map(ord, name)))
    P = random_poses(m, N_POSES, rng)
    idx = rng.integers(0, len(footprints), N_POSES)
    fast_free = rc.check(P, idx)
    polys = rc.footprints
    fcl_free = np.array([not fw.collides(polys[i], p) for p, i in zip(P, idx, strict=True)])
    str_free = st.check(P, idx)

    miss_fcl = np.flatnonzero(fast_free & ~fcl_free)
    miss_str = np.flatnonzero(fast_free & ~str_free)
    assert miss_fcl.size == 0, f"{name}: raster says free, FCL collides at {P[miss_fcl[:3]].tolist()}"
    assert miss_str.size == 0, f"{name}: raster says free, shapely collides at {P[miss_str[:3]].tolist()}"
    # The two exact oracles agree except on touching contacts.
    disagree = np.flatnonzero(fcl_free != str_free)
    if disagree.size:
        x0, y0, x1, y1 = m.bounds
        outside = shapely.box(x0 - 1e3, y0 - 1e3, x1 + 1e3, y1 + 1e3).difference(shapely.box(x0, y0, x1, y1))
        blocked = shapely.union_all([m.obstacles, outside])
        from shapely import affinity
        for k in disagree:
            c, s = np.cos(P[k, 2]), np.sin(P[k, 2])
            g = affinity.affine_transform(polys[idx[k]], [c, -s, s, c, P[k, 0], P[k, 1]])
            assert shapely.distance(g, blocked) < 1e-9
    truly_free = int(fcl_free.sum())
    false_alarms = int((~fast_free & fcl_free).sum())
    print(f"\n{name} (res {m.resolution_m} m, {len(footprints)} footprints): {N_POSES} poses, "
          f"{truly_free} truly free, raster free {int(fast_free.sum())}, misses 0, "
          f"false alarms {false_alarms} ({100.0 * false_alarms / max(truly_free, 1):.1f} % of the free ones), "
          f"FCL/shapely disagreements {disagree.size}")
    assert truly_free > 300 and (~fcl_free).sum() > 300  # both outcomes well represented
    # A false alarm is a near miss: by construction the checked cells lie within
    # 2 sqrt(2) res (position quantisation) + rho * (D + D / 2n) (heading bin
    # of width D, n rotation samples, polygonal buffers) of the true footprint.
    fa = np.flatnonzero(~fast_free & fcl_free)
    D = rc.bin_width_rad
    rho = max(float(np.sqrt((np.asarray(fp.exterior.coords) ** 2).sum(axis=1)).max()) for fp in polys)
    slack = 2 * np.sqrt(2) * m.resolution_m + rho * (D + D / 8) / np.cos(np.pi / 32) + 1e-6
    dist = np.array([fw.min_distance_m(polys[idx[k]], P[k]) for k in fa])
    assert np.all(dist <= slack), f"{name}: false alarm {dist.max():.3f} m from any obstacle (slack {slack:.3f} m)"
    if fa.size:
        print(f"   false alarms lie {np.median(dist):.3f} m (median) / {dist.max():.3f} m (max) from the nearest "
              f"obstacle; bound {slack:.3f} m")
