"""Circle fit and per-trial measurement against exact arcs (analytic library as the oracle)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from arcnav.primitives.analytic import analytic_library
from arcnav.primitives.circlefit import fit_circle, taubin_fit
from arcnav.primitives.measure import MeasureOptions, aggregate, measure_trial, measure_trials
from arcnav.primitives.synthetic_tracks import (
    RigidMarkers,
    TrackNoise,
    TrialSpread,
    primitive_at,
    primitive_trial,
    synthetic_trials,
)
from arcnav.primitives.tracks import Trial


def _lib():
    return analytic_library(a3_deg=tuple(np.arange(-20.0, 20.5, 5.0)),
                            dtheta_rad=lambda a: math.radians(0.9 * a),
                            gamma_rad=lambda a: math.radians(a / 8.0), step_m=0.3)


def _arc_points(n, r, c, a0, a1, rng, sigma=0.0):
    a = np.linspace(a0, a1, n)
    p = np.column_stack([c[0] + r * np.cos(a), c[1] + r * np.sin(a)])
    return p + sigma * rng.standard_normal(p.shape)


def test_taubin_and_geometric_fit_exact_circle():
    rng = np.random.default_rng(0)
    p = _arc_points(50, 1.7, (0.3, -2.0), 0.2, 1.1, rng)
    c, r = taubin_fit(p)
    np.testing.assert_allclose(c, [0.3, -2.0], atol=1e-9)
    assert r == pytest.approx(1.7, abs=1e-9)
    f = fit_circle(p)
    assert f.radius_m == pytest.approx(1.7, abs=1e-9) and f.orientation == 1 and not f.straight
    assert f.arc_span_rad == pytest.approx(0.9, abs=1e-9)
    assert fit_circle(p[::-1]).orientation == -1


def test_robust_fit_ignores_outliers_that_pull_the_algebraic_fit():
    rng = np.random.default_rng(1)
    p = _arc_points(200, 1.0, (0.0, 0.0), 0.0, 1.5, rng, sigma=0.002)
    bad = rng.choice(200, 12, replace=False)
    p[bad] += rng.uniform(0.2, 0.4, (12, 1)) * np.array([[1.0, 1.0]])
    _, r_alg = taubin_fit(p)
    f = fit_circle(p)
    assert abs(f.radius_m - 1.0) < 0.01
    assert abs(r_alg - 1.0) > 2 * abs(f.radius_m - 1.0)


def test_collinear_points_are_straight():
    rng = np.random.default_rng(2)
    t = np.linspace(0, 1, 40)
    p = np.column_stack([t, 0.5 * t]) + 1e-4 * rng.standard_normal((40, 2))
    f = fit_circle(p)
    assert f.straight and f.curvature_per_m == 0.0


@pytest.mark.parametrize("direction", ["forward", "backward"])
@pytest.mark.parametrize("a3", [-20.0, -5.0, 10.0, 20.0])
def test_noise_free_trial_measures_the_exact_arc(a3, direction):
    lib = _lib()
    p = primitive_at(lib, a3, 0.0, direction)
    m = measure_trial(primitive_trial(p, lib.period_s, RigidMarkers.for_length(lib.body_length_m)),
                      MeasureOptions(period_s=lib.period_s))
    assert m.usable and not m.straight
    assert m.dtheta_rad == pytest.approx(p.dtheta_rad, abs=1e-9)
    assert m.dtheta_endpoint_rad == pytest.approx(p.dtheta_rad, abs=1e-9)
    assert m.radius_m == pytest.approx(p.radius_m, rel=1e-7)
    assert m.gamma_rad == pytest.approx(p.gamma_rad, abs=1e-9)
    assert m.arc_length_m == pytest.approx(p.arc_length_m, rel=1e-7)
    assert math.copysign(1.0, m.curvature_per_m) == math.copysign(1.0, p.dtheta_rad)


def test_straight_trial_has_no_radius_and_is_flagged():
    lib = _lib()
    p = primitive_at(lib, 0.0, 0.0, "forward")
    m = measure_trial(primitive_trial(p, lib.period_s, RigidMarkers.for_length(lib.body_length_m)),
                      MeasureOptions(period_s=lib.period_s))
    assert m.usable and m.straight and m.radius_m is None and "straight" in m.flags
    assert m.arc_length_m == pytest.approx(p.arc_length_m, rel=1e-6)
    assert m.dtheta_rad == pytest.approx(0.0, abs=1e-9) and m.gamma_rad == pytest.approx(0.0, abs=1e-9)


def test_too_short_trial_is_flagged_unusable():
    lib = _lib()
    p = primitive_at(lib, 10.0, 0.0, "forward")
    tr = primitive_trial(p, lib.period_s, RigidMarkers.for_length(lib.body_length_m), n_cycles=1)
    short = Trial(tr.trial_id, tr.a3_deg, tr.k1, tr.direction, tr.t_s[:20], tr.head_xy_m[:20], tr.tail_xy_m[:20])
    m = measure_trial(short, MeasureOptions(period_s=lib.period_s))
    assert not m.usable and any(f.startswith("too_short") for f in m.flags)
    few = Trial("few", 10, 0, "forward", tr.t_s[:8], tr.head_xy_m[:8], tr.tail_xy_m[:8])
    assert not measure_trial(few, MeasureOptions(period_s=lib.period_s)).usable


def test_dropouts_lost_marker_outliers_and_wobble_do_not_bias():
    """Imperfect tracks of a known cycle (no trial spread) measure close to the exact arc."""
    lib = _lib()
    rng = np.random.default_rng(5)
    noise = TrackNoise(marker_sigma_m=0.003, drop_frame_prob=0.1, miss_marker_prob=0.05,
                       lost_stretch_prob=1.0, lost_stretch_cycles=0.5, outlier_prob=0.02, outlier_m=0.3)
    spread = TrialSpread(dtheta_rad=0.0, arc_length_rel=0.0, gamma_rad=0.0, wobble_m=0.03)
    trials = synthetic_trials(lib, [15.0], rng, n_trials=6, noise=noise, spread=spread)
    ms = measure_trials(trials, MeasureOptions(period_s=lib.period_s))
    p = primitive_at(lib, 15.0, 0.0, "forward")
    for m in ms:
        assert m.usable
        assert any(f.startswith("outliers_rejected") for f in m.flags)
        assert m.dtheta_rad == pytest.approx(p.dtheta_rad, abs=math.radians(0.3))
        assert m.radius_m == pytest.approx(p.radius_m, rel=0.03)
        assert m.gamma_rad == pytest.approx(p.gamma_rad, abs=math.radians(0.6))


def test_aggregate_is_mean_and_sample_std_per_setting():
    lib = _lib()
    rng = np.random.default_rng(7)
    trials = synthetic_trials(lib, [10.0, -10.0], rng, n_trials=4, noise=TrackNoise.none(),
                              spread=TrialSpread(dtheta_rad=math.radians(1.5), wobble_m=0.0))
    ms = measure_trials(trials, MeasureOptions(period_s=lib.period_s))
    agg = {g.a3_deg: g for g in aggregate(ms)}
    assert set(agg) == {10.0, -10.0}
    for a3, g in agg.items():
        mine = [m for m in ms if m.a3_deg == a3]
        assert g.n_trials == 4
        assert g.dtheta_rad == pytest.approx(np.mean([m.dtheta_rad for m in mine]))
        assert g.dtheta_std_rad == pytest.approx(np.std([m.dtheta_rad for m in mine], ddof=1))
        assert g.radius_m == pytest.approx(np.mean([m.radius_m for m in mine]))
        assert g.radius_std_m == pytest.approx(np.std([m.radius_m for m in mine], ddof=1))
        assert g.radius_from == "mean_radius"
    assert agg[10.0].dtheta_rad > 0 > agg[-10.0].dtheta_rad


def test_wrong_gait_period_and_a_robot_that_does_not_move_are_flagged():
    lib = _lib()
    trials = synthetic_trials(lib, [10.0], np.random.default_rng(9), n_trials=2,
                              spread=TrialSpread(wobble_m=0.03), noise=TrackNoise(marker_sigma_m=0.001))
    right = measure_trials(trials, MeasureOptions(period_s=lib.period_s))
    wrong = measure_trials(trials, MeasureOptions(period_s=0.65 * lib.period_s))
    assert not any(f.startswith("period_mismatch") for m in right for f in m.flags)
    for m in wrong:
        (flag,) = [f for f in m.flags if f.startswith("period_mismatch")]
        assert float(flag.split(":")[1].rstrip("s")) == pytest.approx(lib.period_s, rel=0.05)
    rng = np.random.default_rng(1)
    t = np.linspace(0, 30, 300)
    still = Trial("still", 0.0, 0.0, "forward", t, np.array([0.6, 0.0]) + 0.001 * rng.standard_normal((300, 2)),
                  np.array([-0.6, 0.0]) + 0.001 * rng.standard_normal((300, 2)))
    m = measure_trial(still, MeasureOptions(period_s=10.0))
    assert not m.usable and any(f.startswith("not_moving") for f in m.flags)


def test_standing_still_before_and_after_the_run_is_trimmed():
    lib = _lib()
    p = primitive_at(lib, 15.0, 0.0, "forward")
    tr = primitive_trial(p, lib.period_s, RigidMarkers.for_length(lib.body_length_m, 0.02), n_cycles=3)
    n0, n1 = 40, 25  # 1.3 and 0.8 cycles of standing (30 frames per 10 s cycle)
    dt = tr.t_s[1] - tr.t_s[0]
    t = np.concatenate([np.arange(n0) * dt, n0 * dt + tr.t_s, n0 * dt + tr.t_s[-1] + (1 + np.arange(n1)) * dt])
    head = np.concatenate([np.repeat(tr.head_xy_m[:1], n0, 0), tr.head_xy_m, np.repeat(tr.head_xy_m[-1:], n1, 0)])
    tail = np.concatenate([np.repeat(tr.tail_xy_m[:1], n0, 0), tr.tail_xy_m, np.repeat(tr.tail_xy_m[-1:], n1, 0)])
    padded = Trial("idle", 15.0, 0.0, "forward", t, head, tail)
    opt = MeasureOptions(period_s=lib.period_s)
    m = measure_trial(padded, opt)
    assert any(f.startswith("trimmed_idle") for f in m.flags)
    assert m.dtheta_rad == pytest.approx(p.dtheta_rad, abs=math.radians(0.05))
    assert m.radius_m == pytest.approx(p.radius_m, rel=0.005)
    untrimmed = measure_trial(padded, MeasureOptions(period_s=lib.period_s, trim_idle=False))
    assert abs(untrimmed.dtheta_rad - p.dtheta_rad) > 5 * abs(m.dtheta_rad - p.dtheta_rad)
    clean = measure_trial(tr, opt)
    assert not any(f.startswith("trimmed_idle") for f in clean.flags)


@pytest.mark.parametrize("direction", ["forward", "backward"])
def test_closed_form_circle_tracks_independent_of_the_library_code(direction):
    """Markers written down in closed form (no SE(2) or library code): a body on a circle of radius R
    turning w per second, heading offset from the tangent by gamma, markers at +-L/2."""
    R, T, L, gam = 1.3, 8.0, 1.1, math.radians(2.5)
    w = math.radians(17.0) / T * (1 if direction == "forward" else -1)
    t = np.arange(0.0, 3 * T + 1e-9, 1 / 25)
    phi = 0.4 + w * t
    p = R * np.column_stack([np.cos(phi), np.sin(phi)]) + np.array([3.0, -2.0])
    travel = phi + math.copysign(math.pi / 2, w)          # direction of motion along the circle
    tangent = travel + (math.pi if direction == "backward" else 0.0)
    heading = tangent - gam
    u = np.column_stack([np.cos(heading), np.sin(heading)])
    tr = Trial("cf", 17.0, 0.0, direction, t, p + 0.5 * L * u, p - 0.5 * L * u)
    m = measure_trial(tr, MeasureOptions(period_s=T))
    assert m.usable and not m.straight and m.flags == ()
    assert m.dtheta_rad == pytest.approx(w * T, abs=1e-6)
    assert m.radius_m == pytest.approx(R, rel=1e-6)
    assert m.gamma_rad == pytest.approx(gam, abs=1e-6)
    assert m.arc_length_m == pytest.approx(R * abs(w) * T, rel=1e-6)
