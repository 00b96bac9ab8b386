"""Calibration with the GM robot: markers from the simulated chain, and the physical fit."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from arcnav import gm
from arcnav.primitives.build import build_library
from arcnav.primitives.calibration import (
    calibrate_library,
    library_checks,
    measure_library,
    paper_default_library,
    physical_fit,
)
from arcnav.primitives.library import load_library
from arcnav.primitives.measure import MeasureOptions, aggregate, measure_trials
from arcnav.primitives.synthetic_tracks import (
    TrackNoise,
    TrialSpread,
    marker_model_for,
    primitive_at,
    synthetic_trials,
)

ROOT = Path(__file__).resolve().parents[1]
GM_SIM = ROOT / "primitives" / "robophysical.gm-sim.json"


@pytest.fixture(scope="module")
def sim():
    lib = load_library(GM_SIM)
    keep = [p for p in lib.select(0.0, "forward") if p.a3_deg % 2 == 0]
    return lib.with_primitives(keep)


def _tracks(lib, a3s, seed, n_trials=5, spread=TrialSpread(math.radians(0.4), 0.01, math.radians(0.2), n_cycles=3)):
    mk = marker_model_for(lib)
    trials = synthetic_trials(lib, a3s, np.random.default_rng(seed), n_trials=n_trials, markers=mk, spread=spread,
                              noise=TrackNoise(marker_sigma_m=0.002))
    return aggregate(measure_trials(trials, MeasureOptions(period_s=lib.period_s)))


def test_gm_library_is_measured_with_the_chain_markers(sim):
    mk = marker_model_for(sim)
    assert type(mk).__name__ == "_GMMarkers"
    p = sim.by_id("f+20.0_k0.0")
    shape = gm.body_shape(gm.robot_from_dict(dict(sim.robot)), gm.gait_from_dict(dict(sim.gait)),
                          20.0, 0.0, "forward", np.array([0.0, 1.0]))
    np.testing.assert_allclose(mk.markers_body(p, np.array([0.0, 1.0])), shape.markers)


def test_gm_round_trip_through_chain_markers(sim):
    """Tracks of a 'robot' (the paper-statement calibration of the GM library, markers on the chain)
    calibrate the plain GM library back to it, measured like the robot, between the measured amplitudes too."""
    robot = paper_default_library(sim).library
    # 3 deg measured too: the 'robot's gamma reaches the paper's 4 deg bound there (the calibration clips the GM
    # library's larger gamma), a kink no interpolation between 0 and 6 deg can follow
    meas = _tracks(robot, [0.0, 3.0, 6.0, 12.0, 20.0], seed=3)
    res = calibrate_library(sim, meas, {"source": "calibrated"}, compare_models=False)
    check = [primitive_at(res.library, a, 0.0, "forward") for a in (4.0, 6.0, 10.0, 16.0, 20.0)]
    truth = [primitive_at(robot, a, 0.0, "forward") for a in (4.0, 6.0, 10.0, 16.0, 20.0)]
    got = measure_library(res.library, primitives=check)
    want = measure_library(robot, primitives=truth)
    for p, q in zip(check, truth, strict=True):
        a, b = got[p.id], want[q.id]
        assert a.dtheta_rad == pytest.approx(b.dtheta_rad, abs=math.radians(0.5)), p.a3_deg
        assert a.curvature_per_m == pytest.approx(b.curvature_per_m, rel=0.06), p.a3_deg
        assert a.gamma_rad == pytest.approx(b.gamma_rad, abs=math.radians(0.7)), p.a3_deg   # 0.65 at 4 (the kink)
        assert a.arc_length_m == pytest.approx(b.arc_length_m, rel=0.04), p.a3_deg
    assert library_checks(res.library)["k1=0,forward"]["monotone_dtheta"]


def test_physical_fit_recovers_the_gait_parameters_of_a_gm_robot(sim):
    robot = gm.robot_from_dict(dict(sim.robot))
    gait0 = gm.gait_from_dict(dict(sim.gait))
    true_phase = gait0.body_leg_phase_rad + 0.6
    true_gait = gait0.with_(body_leg_phase_rad=true_phase, duty_factor=0.6)
    truth = build_library(robot, true_gait, a3_deg=[-20.0, -10.0, 0.0, 10.0, 20.0], k1_values=(0.0,),
                          directions=("forward",), steps_per_cycle=180)
    meas = _tracks(truth, [10.0, 20.0], seed=5, n_trials=4)
    plain = calibrate_library(sim, meas, {"source": "calibrated"}, compare_models=False)
    grid = {"body_leg_phase_rad": [true_phase - 0.6, true_phase, true_phase + 0.6],
            "duty_factor": [0.5, 0.6], "leg_template": ["antiphase"]}
    out = physical_fit(sim, meas, plain=plain, grid=grid, refine=False)
    assert out["parameters"]["body_leg_phase_rad"] == pytest.approx(true_phase)
    assert out["parameters"]["duty_factor"] == pytest.approx(0.6)
    assert out["grid_scores"][0]["score"] < 0.5 * out["grid_scores"][1]["score"]
    assert "explains_better_than_correction" in out and out["correction_score"] >= 0


def test_auto_marker_model_follows_the_measured_marker_separation(sim):
    from arcnav.primitives.measure import marker_separation_m
    from arcnav.primitives.synthetic_tracks import RigidMarkers, markers_matching

    gm_trials = synthetic_trials(sim, [0.0, 10.0], np.random.default_rng(0), n_trials=1, markers=marker_model_for(sim))
    mk, desc = markers_matching(sim, marker_separation_m(gm_trials))
    assert type(mk).__name__ == "_GMMarkers" and desc.startswith("GMMarkers")
    axis = RigidMarkers(0.55, -0.55)
    ax_trials = synthetic_trials(sim, [0.0, 10.0], np.random.default_rng(0), n_trials=1, markers=axis)
    mk, desc = markers_matching(sim, marker_separation_m(ax_trials))
    assert isinstance(mk, RigidMarkers) and desc.startswith("axis")
    assert mk.head_x_m == pytest.approx(0.55, abs=0.003) and mk.tail_x_m == pytest.approx(-0.55, abs=0.003)
