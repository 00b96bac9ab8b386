"""Goal connection with continuous A3 (analytic.one_shot) against brute force by repeated composition."""
from __future__ import annotations

import math

import numpy as np
import pytest

from arcnav import se2
from arcnav.planning.analytic import MAX_POWER, FineTable, one_shot
from arcnav.planning.goal import GoalRegion
from arcnav.primitives.library import default_library_path, load_library


@pytest.fixture(scope="module")
def tables():
    lib = load_library(default_library_path())
    k1 = lib.select()[0].k1
    out = [FineTable.build(lib, k1, "forward", step_deg=0.5)]
    if lib.select(k1, "backward"):
        out.append(FineTable.build(lib, k1, "backward", step_deg=0.5))
    return out


def _ends_by_composition(tab: FineTable, pose, n: int) -> np.ndarray:
    """End poses ``(len(a3), 3)`` of ``n`` cycles of each A3, composing one cycle at a time."""
    p = np.broadcast_to(np.asarray(pose, dtype=float), tab.disp.shape).copy()
    for _ in range(n):
        p = se2.compose(p, tab.disp)
    return p


def _brute_force(pose, goal, tol_xy, tol_th, tables, n_max):
    """Every (n, direction, a3) that ends within 0.98 of the tolerance, with its score."""
    out = {}
    for tab in tables:
        for n in range(1, n_max + 1):
            e = _ends_by_composition(tab, pose, n)
            dxy = np.hypot(e[:, 0] - goal[0], e[:, 1] - goal[1])
            dth = np.zeros_like(dxy) if tol_th >= math.pi else np.abs(se2.angle_diff(e[:, 2], goal[2]))
            ok = (dxy <= 0.98 * tol_xy) & (dth <= 0.98 * tol_th)
            score = dxy / tol_xy + (dth / tol_th if tol_th < math.pi else 0.0)
            for i in np.flatnonzero(ok):
                out[(n, tab.direction, float(tab.a3_deg[i]))] = float(score[i])
    return out


def test_powers_are_repeated_composition(tables):
    for tab in tables:
        for m in (1, 2, 5, MAX_POWER):
            np.testing.assert_allclose(tab.after(np.zeros(3), m)[m - 1], _ends_by_composition(tab, (0, 0, 0), m),
                                       atol=1e-9)


@pytest.mark.parametrize("tol_th", [math.radians(10), math.radians(30), math.pi])
def test_one_shot_matches_brute_force(tables, tol_th):
    rng = np.random.default_rng(7)
    step = float(np.median(np.hypot(tables[0].disp[:, 0], tables[0].disp[:, 1])))
    found = 0
    for _ in range(60):
        pose = np.array([rng.uniform(-5, 5), rng.uniform(-5, 5), rng.uniform(-math.pi, math.pi)])
        # a goal near what 1-3 cycles of some A3 reach, perturbed
        tab = tables[rng.integers(len(tables))]
        n = int(rng.integers(1, 4))
        e = _ends_by_composition(tab, pose, n)[rng.integers(len(tab.a3_deg))]
        goal = e + np.array([rng.normal(0, 0.1 * step), rng.normal(0, 0.1 * step), rng.normal(0, 0.1)])
        goal[2] = se2.wrap_angle(goal[2])
        tol_xy = 0.15 * step
        cands = one_shot(pose, GoalRegion(tuple(goal), tol_xy, tol_th), tables, n_max=3)
        ref = _brute_force(pose, goal, tol_xy, tol_th, tables, 3)
        assert bool(cands) == bool(ref)
        if not ref:
            continue
        found += 1
        best_n = min(k[0] for k in ref)
        assert len(cands[0]) == best_n  # fewest cycles first
        keys = []
        for c in cands:
            assert len({ctl for ctl in c}) == 1  # one constant A3 per candidate
            a3, _, d = c[0]
            key = (len(c), d, a3)
            assert key in ref, key  # every candidate really ends in the tolerance
            keys.append(key)
        # per (n, direction): the three best of brute force, in order of score
        for n in {k[0] for k in keys}:
            for d in {k[1] for k in keys}:
                got = [k for k in keys if k[0] == n and k[1] == d]
                want = sorted((s, k) for k, s in ref.items() if k[0] == n and k[1] == d)[:3]
                assert [ref[k] for k in got] == pytest.approx([s for s, _ in want], abs=1e-9)
        # ordered by cycles, then score
        order = [(len(c), ref[(len(c), c[0][2], c[0][0])]) for c in cands]
        assert order == sorted(order)
    assert found >= 20
