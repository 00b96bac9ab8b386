"""The correction's building blocks: odd monotone maps, arc geometry, the pose warp."""
from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from arcnav import se2
from arcnav.primitives.analytic import arc_poses
from arcnav.primitives.calibration.odd_maps import MODELS, MonotoneOddMap, OddPiecewise, _pava, fit_monotone_odd
from arcnav.primitives.library import arc_parameters
from arcnav.primitives.synthetic_tracks import arc_displacement, pose_at, warp_poses


def _brute_isotonic(y, w):
    """Best non-decreasing fit over a grid of candidate level sequences (tiny inputs only)."""
    levels = sorted(set(y))
    best_cost = math.inf
    for combo in itertools.combinations_with_replacement(levels, len(y)):
        cost = sum(wi * (ci - yi) ** 2 for ci, yi, wi in zip(combo, y, w, strict=True))
        if cost < best_cost:
            best_cost = cost
    return best_cost


def test_pava_is_monotone_and_optimal_on_small_cases():
    rng = np.random.default_rng(0)
    for _ in range(20):
        y = rng.normal(size=5)
        w = rng.uniform(0.5, 2.0, size=5)
        fit = _pava(y, w)
        assert np.all(np.diff(fit) >= -1e-12)
        cost = float(np.sum(w * (fit - y) ** 2))
        # PAVA's levels are weighted means, not data values: never worse than the best data-level fit
        assert cost <= _brute_isotonic(list(y), list(w)) + 1e-12


@pytest.mark.parametrize("model", MODELS)
def test_fitted_maps_are_odd_and_monotone_on_noisy_data(model):
    rng = np.random.default_rng(1)
    x = np.radians(np.array([-20, -15, -10, -5, 5, 10, 15, 20.0])) * 0.6
    y = np.radians(20.0) * np.tanh(x / 0.15) / np.tanh(np.radians(12.0) / 0.15) + rng.normal(0, 0.01, x.size)
    g = fit_monotone_odd(x, y, np.ones_like(x), model)
    u = np.linspace(-0.5, 0.5, 2001)
    v = g(u)
    np.testing.assert_allclose(g(-u), -v, atol=1e-14)
    assert np.all(np.diff(v) >= -1e-12)
    assert g(0.0) == 0.0
    # ratio is continuous at 0 and equals g(x)/x elsewhere
    assert g.ratio(1e-13) == pytest.approx(g.ratio(1e-7), rel=1e-3)
    assert g.ratio(0.1) == pytest.approx(g(0.1) / 0.1)
    back = MonotoneOddMap.from_dict(g.to_dict())
    np.testing.assert_allclose(back(u), v)


def test_pchip_map_interpolates_monotone_data_exactly_and_extrapolates_linearly():
    x = np.array([0.1, 0.2, 0.3])
    y = np.array([0.15, 0.25, 0.3])
    g = fit_monotone_odd(np.concatenate([x, -x]), np.concatenate([y, -y]), np.ones(6), "pchip")
    np.testing.assert_allclose(g(x), y, atol=1e-15)
    np.testing.assert_allclose(g(-x), -y, atol=1e-15)
    assert g(0.4) == pytest.approx(0.3 + 0.5 * 0.1)  # last chord slope 0.5


def test_pchip_map_pools_violations_instead_of_following_them():
    g = fit_monotone_odd([0.1, 0.2, 0.3], [0.2, 0.1, 0.4], [1, 1, 1], "pchip")
    assert g(0.1) == pytest.approx(0.15) and g(0.2) == pytest.approx(0.15) and g(0.3) == pytest.approx(0.4)


def test_linear_map_is_the_weighted_least_squares_scale():
    x = np.array([0.1, 0.2, -0.3])
    y = np.array([0.2, 0.38, -0.63])
    w = np.array([1.0, 2.0, 0.5])
    g = fit_monotone_odd(x, y, w, "linear")
    assert g.params[0] == pytest.approx(np.sum(w * x * y) / np.sum(w * x * x))


def test_odd_piecewise_and_even_piecewise():
    f = OddPiecewise.fit([0.1, -0.2], [0.01, -0.03], [1, 1])
    assert f(0.0) == 0.0 and f(0.1) == pytest.approx(0.01) and f(-0.2) == pytest.approx(-0.03)
    assert f(0.05) == pytest.approx(0.005) and f(1.0) == pytest.approx(0.03)
    e = OddPiecewise.fit([0.1, -0.2], [0.5, 0.7], [1, 1], even=True)
    assert e(-0.1) == pytest.approx(0.5) and e(0.0) == pytest.approx(0.5) and e(0.2) == pytest.approx(0.7)


def test_arc_displacement_inverts_arc_parameters():
    rng = np.random.default_rng(2)
    for _ in range(200):
        s = rng.uniform(0.05, 1.0)
        dth = rng.uniform(-1.0, 1.0)
        gam = rng.uniform(-0.3, 0.3)
        d = rng.choice(["forward", "backward"])
        dx, dy, t = arc_displacement(s, dth, gam, d)
        r, g, arc = arc_parameters(dx, dy, t)
        assert t == pytest.approx(dth)
        assert g == pytest.approx(gam, abs=1e-9)
        assert arc == pytest.approx(s, rel=1e-9)
        assert r == pytest.approx(s / abs(dth), rel=1e-9)
    # straight
    np.testing.assert_allclose(arc_displacement(0.3, 0.0, 0.0, "forward"), [0.3, 0.0, 0.0])
    np.testing.assert_allclose(arc_displacement(0.3, 0.0, 0.0, "backward"), [-0.3, 0.0, 0.0])


def test_exact_arc_matches_analytic_arc_poses():
    """Independent oracle: the analytic library's arc poses end where arc_displacement says."""
    for s, dth, gam in [(0.3, 0.35, 0.05), (-0.3, -0.2, -0.02), (0.25, 0.0, 0.03)]:
        end = arc_poses(s, dth / s, gam, 33)[-1]
        want = arc_displacement(abs(s), dth, gam, "forward" if s > 0 else "backward")
        np.testing.assert_allclose(end, want, atol=1e-12)


def test_warp_keeps_the_wobble_and_moves_the_end():
    u = np.linspace(0, 1, 33)
    base = arc_poses(0.3, 0.5, 0.02, 33)
    wob = np.column_stack([0.01 * np.sin(4 * np.pi * u), 0.02 * np.sin(2 * np.pi * u), 0.05 * np.sin(2 * np.pi * u)])
    P = se2.compose(base, wob)
    end = np.array([0.33, 0.05, 0.4])
    Q = warp_poses(P, end)
    np.testing.assert_allclose(Q[0], 0.0, atol=1e-15)
    np.testing.assert_allclose(Q[-1], end)
    W_old = se2.compose(se2.inverse(se2.exp(u[:, None] * se2.log(P[-1]))), P)
    W_new = se2.compose(se2.inverse(se2.exp(u[:, None] * se2.log(end))), Q)
    np.testing.assert_allclose(W_new, W_old, atol=1e-12)
    # warping to the same end is the identity
    np.testing.assert_allclose(warp_poses(P, P[-1]), P, atol=1e-12)
    # interpolation between samples hits the samples
    np.testing.assert_allclose(pose_at(Q, u), Q, atol=1e-12)
