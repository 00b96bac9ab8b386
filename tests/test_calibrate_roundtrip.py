"""Round trips: synthetic tracks of a known library calibrate a different simulation back to it."""
from __future__ import annotations

import math

import numpy as np
import pytest

from arcnav.errors import InputError
from arcnav.primitives.analytic import analytic_library
from arcnav.primitives.calibration import calibrate_library, library_checks, measure_library
from arcnav.primitives.library import library_from_dict, library_to_dict
from arcnav.primitives.measure import MeasureOptions, aggregate, measure_trials
from arcnav.primitives.synthetic_tracks import TrackNoise, TrialSpread, primitive_at, synthetic_trials

A3S = tuple(np.arange(-20.0, 20.01, 2.5))


def _sim():
    # The "simulation": linear and too weak in heading, slightly wrong gamma, constant step.
    return analytic_library(a3_deg=A3S, dtheta_rad=lambda a: math.radians(0.6 * a),
                            gamma_rad=lambda a: math.radians(a / 20.0), step_m=0.3)


def _truth(sigma=None):
    # The "robot": saturating heading, decaying step, larger gamma.
    return analytic_library(
        a3_deg=A3S, dtheta_rad=lambda a: math.radians(20.0) * math.tanh(a / 12.0) / math.tanh(20.0 / 12.0),
        gamma_rad=lambda a: math.radians(a / 8.0), step_m=lambda a: 0.3 * (1.0 - 0.1 * (a / 20.0) ** 2),
        sigma=sigma)


def _measure(truth, a3s, rng, n_trials=5, spread=TrialSpread(), noise=TrackNoise(), direction="forward"):
    trials = synthetic_trials(truth, a3s, rng, n_trials=n_trials, noise=noise, spread=spread, direction=direction)
    return aggregate(measure_trials(trials, MeasureOptions(period_s=truth.period_s)))


@pytest.fixture(scope="module")
def calibrated():
    truth = _truth()
    meas = _measure(truth, [0.0, 5.0, 10.0, 15.0, 20.0], np.random.default_rng(11), n_trials=6,
                    spread=TrialSpread(dtheta_rad=math.radians(0.5), arc_length_rel=0.01, gamma_rad=math.radians(0.2)))
    res = calibrate_library(_sim(), meas, {"source": "calibrated", "fitted_to": "test"}, compare_models=True)
    return truth, meas, res


@pytest.mark.parametrize("a3", [5.0, 7.5, 10.0, 12.5, 15.0, 20.0, -10.0, -17.5])
def test_calibrated_library_reproduces_the_known_library(calibrated, a3):
    truth, _, res = calibrated
    for direction in ("forward", "backward"):
        p = primitive_at(res.library, a3, 0.0, direction)
        q = primitive_at(truth, a3, 0.0, direction)
        assert p.dtheta_rad == pytest.approx(q.dtheta_rad, abs=math.radians(0.6)), direction
        assert 1.0 / p.radius_m == pytest.approx(1.0 / q.radius_m, rel=0.06, abs=0.01), direction
        assert p.arc_length_m == pytest.approx(q.arc_length_m, rel=0.04), direction
        assert p.gamma_rad == pytest.approx(q.gamma_rad, abs=math.radians(0.5)), direction


def test_straight_step_comes_from_the_straight_trials(calibrated):
    truth, meas, res = calibrated
    p = res.library.by_id("f+0.0_k0.0")
    assert p.dtheta_rad == 0.0 and p.radius_m is None
    assert p.arc_length_m == pytest.approx(truth.by_id("f+0.0_k0.0").arc_length_m, rel=0.02)


def test_calibrated_library_is_mirror_symmetric_monotone_and_valid(calibrated):
    _, _, res = calibrated
    checks = library_checks(res.library)
    for key, c in checks.items():
        assert c["monotone_dtheta"] and c["monotone_curvature"], key
        assert c["mirror_max_error"] < 1e-9, key
    assert checks["k1=0,forward"]["dtheta_sign"] == 1 and checks["k1=0,backward"]["dtheta_sign"] == -1
    back = library_from_dict(library_to_dict(res.library), "calibrated")  # passes the file validation
    assert back.provenance["source"] == "calibrated" and len(back) == len(_sim())
    for p in res.library:
        assert p.sigma is not None and p.sigma.dtheta_rad > 0
        assert p.extra["calibration"]["sim_dtheta_rad"] == pytest.approx(_sim().by_id(p.id).dtheta_rad)


def test_residuals_are_small_at_the_measured_points_and_smaller_than_the_simulation(calibrated):
    _, meas, res = calibrated
    fit = res.fit_dict()
    assert len(fit["residuals"]) == len(meas)
    s, s0 = fit["residual_summary"], fit["simulation_residual_summary"]
    assert s["rms_dtheta_rad"] < math.radians(0.1)
    assert s["rms_dtheta_rad"] < 0.05 * s0["rms_dtheta_rad"]
    assert s["rms_curvature_per_m"] < 0.05 * s0["rms_curvature_per_m"]
    assert s["rms_gamma_rad"] < math.radians(0.2)
    assert set(fit["candidates"]) == {"pchip", "tanh", "linear"}
    # the model that cannot saturate fits worst
    assert fit["candidates"]["linear"]["rms_dtheta_rad"] > fit["candidates"]["pchip"]["rms_dtheta_rad"]


def test_recalibrating_to_its_own_tracks_changes_nothing():
    """A simulation measured perfectly (noise-free, no spread) calibrates to itself."""
    sim = _sim()
    meas = _measure(sim, [0.0, 5.0, 10.0, 20.0], np.random.default_rng(4), n_trials=2,
                    spread=TrialSpread(0.0, 0.0, 0.0, wobble_m=0.0), noise=TrackNoise.none())
    res = calibrate_library(sim, meas, {"source": "calibrated"}, compare_models=False)
    for p, q in zip(res.library, sim, strict=True):
        np.testing.assert_allclose(p.displacement, q.displacement, atol=2e-4)


def test_trial_spread_becomes_sigma():
    truth = _truth()
    spread = TrialSpread(dtheta_rad=math.radians(1.5), arc_length_rel=0.0, gamma_rad=0.0, wobble_m=0.01)
    meas = _measure(truth, [10.0, 20.0], np.random.default_rng(8), n_trials=16, spread=spread,
                    noise=TrackNoise(marker_sigma_m=0.001, outlier_prob=0.0, lost_stretch_prob=0.0))
    res = calibrate_library(_sim(), meas, {"source": "calibrated"}, compare_models=False)
    for a3 in (10.0, 20.0):
        sig = res.library.by_id(f"f{a3:+.1f}_k0.0").sigma
        assert sig.dtheta_rad == pytest.approx(math.radians(1.5), rel=0.35)
        # heading spread at fixed arc length moves the end sideways by about s/2 per radian
        assert sig.dy_m == pytest.approx(0.5 * 0.3 * sig.dtheta_rad, rel=0.2)


def test_backward_trials_get_their_own_correction():
    truth = _truth()
    rng = np.random.default_rng(21)
    spread = TrialSpread(math.radians(0.3), 0.01, math.radians(0.1))
    meas = (_measure(truth, [5.0, 10.0, 20.0], rng, n_trials=3, spread=spread)
            + _measure(truth, [-10.0, 20.0], rng, n_trials=3, spread=spread, direction="backward"))
    res = calibrate_library(_sim(), meas, {"source": "calibrated"}, compare_models=False)
    assert set(res.correction.per_setting) == {(0.0, "forward"), (0.0, "backward")}
    p, q = res.library.by_id("b+15.0_k0.0"), truth.by_id("b+15.0_k0.0")
    assert p.dtheta_rad == pytest.approx(q.dtheta_rad, abs=math.radians(0.6))


def test_measurements_the_library_cannot_use_are_reported_or_rejected():
    truth = _truth()
    meas = _measure(truth, [10.0, 20.0], np.random.default_rng(2), n_trials=2)
    sim = analytic_library(a3_deg=(-10.0, 0.0, 10.0), dtheta_rad=lambda a: math.radians(0.6 * a))
    res = calibrate_library(sim, meas, {"source": "calibrated"}, compare_models=False)
    assert [u["a3_deg"] for u in res.unused] == [20.0] and "outside" in res.unused[0]["reason"]
    other = analytic_library(a3_deg=(-10.0, 0.0, 10.0), k1_values=(0.4,))
    with pytest.raises(InputError, match="no measurement matches"):
        calibrate_library(other, meas, {"source": "calibrated"})


def test_opposite_turning_sense_is_warned_about():
    truth = _truth()
    meas = _measure(truth, [10.0, 20.0], np.random.default_rng(3), n_trials=2)
    flipped = analytic_library(a3_deg=A3S, dtheta_rad=lambda a: math.radians(-0.6 * a))
    res = calibrate_library(flipped, meas, {"source": "calibrated"}, compare_models=False)
    assert len(res.warnings) == 2 and "opposite sign" in res.warnings[0]
    assert res.fit_dict()["warnings"] == list(res.warnings)
    assert not calibrate_library(_sim(), meas, {"source": "calibrated"}, compare_models=False).warnings


def test_like_with_like_measurement_of_a_library_is_its_own_arc():
    sim = _sim()
    got = measure_library(sim, primitives=sim.select(0.0, "forward"))
    for p in sim.select(0.0, "forward"):
        m = got[p.id]
        assert m.dtheta_rad == pytest.approx(p.dtheta_rad, abs=1e-9)
        if p.radius_m is None:
            assert m.straight
        else:
            assert m.radius_m == pytest.approx(p.radius_m, rel=1e-6)
