"""Calibration of a robot that turns the other way than its model: synthetic oracle and the MuJoCo plant.

Nothing may assume that A3 > 0 turns CCW: ``arcnav calibrate`` fits the sense of the turning from the
data (docs/calibration.md, "A robot that turns the other way").
"""
from __future__ import annotations

import json
import math

import numpy as np
import pytest
from sim_helpers import DT_S, GM_LIB, gm_library

from arcnav.cli.main import run as cli
from arcnav.primitives.calibration import calibrate_library, library_checks
from arcnav.primitives.library import Primitive, load_library, save_library
from arcnav.primitives.measure import MeasureOptions, aggregate, measure_trials
from arcnav.primitives.synthetic_tracks import TrialSpread, synthetic_trials
from arcnav.primitives.tracks import read_tracks


def _mirrored(lib):
    """The library turning the other way: every cycle's poses mirrored (y, theta negated)."""
    out = []
    for p in lib.primitives:
        q = np.array(p.poses, dtype=float)
        q[:, 1] *= -1.0
        q[:, 2] *= -1.0
        out.append(Primitive.from_displacement(p.id, p.a3_deg, p.k1, p.direction, q, sigma=p.sigma))
    return lib.with_primitives(out)


def _k1_zero(lib):
    """The library's k1 = 0 primitives only (a third of the work for the calibration)."""
    return lib.with_primitives([p for p in lib.primitives if p.k1 == 0.0])


def _select(lib, a3, direction="forward"):
    return next(p for p in lib.select(0.0, direction) if abs(p.a3_deg - a3) < 1e-9)


def test_calibration_follows_a_robot_turning_the_other_way():
    sim = _k1_zero(load_library(GM_LIB))
    truth = _mirrored(sim)
    trials = []
    for d in ("forward", "backward"):
        trials += synthetic_trials(truth, [-20, -10, 10, 20], np.random.default_rng(1), direction=d, n_trials=2,
                                   spread=TrialSpread(dtheta_rad=math.radians(0.2), arc_length_rel=0.01))
    meas = aggregate(measure_trials(trials, MeasureOptions(period_s=sim.period_s)))
    res = calibrate_library(sim, meas, {"source": "test"}, compare_models=False)
    cal = res.library
    for d in ("forward", "backward"):
        for a3 in (5.0, 10.0, 15.0, 20.0, -12.0):
            c, s, t = _select(cal, a3, d), _select(sim, a3, d), _select(truth, a3, d)
            assert np.sign(c.dtheta_rad) == -np.sign(s.dtheta_rad), (d, a3)          # the sense follows the data
            assert math.degrees(abs(c.dtheta_rad - t.dtheta_rad)) < max(1.0, 0.1 * math.degrees(abs(t.dtheta_rad))), (d, a3)
            assert c.arc_length_m == pytest.approx(t.arc_length_m, rel=0.12)
    checks = library_checks(cal)
    assert checks["k1=0,forward"]["dtheta_sign"] == -library_checks(sim)["k1=0,forward"]["dtheta_sign"] == -1
    assert all(v["monotone_dtheta"] for k, v in checks.items() if k.startswith("k1=0,"))
    assert res.warnings and "opposite sign" in res.warnings[0]


def test_plant_tracks_calibrate_to_their_own_heading_change(tmp_path, capsys):
    tracks, cal, png, sim = tmp_path / "plant.csv", tmp_path / "cal.json", tmp_path / "fig.png", tmp_path / "sim.json"
    save_library(_k1_zero(gm_library()), sim)
    assert cli(["sim", "experiment", "--library", str(sim), "--a3", "-10,0,10", "--k1", "0", "--direction", "forward",
                "--trials", "2", "--cycles", "2", "--timestep-s", str(DT_S), "--out", str(tracks), "--plot", str(png)]) == 0
    assert png.stat().st_size > 10_000
    assert cli(["calibrate", str(tracks), "--library", str(sim), "--out", str(cal)]) == 0, capsys.readouterr().err
    lib = load_library(cal)
    # an independent measurement of the same tracks: the tail-to-head heading, last frame minus first, per cycle
    independent: dict[float, list[float]] = {}
    for tr in read_tracks(tracks):
        d = tr.head_xy_m - tr.tail_xy_m
        h = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
        independent.setdefault(tr.a3_deg, []).append((h[-1] - h[0]) / round(tr.duration_s / lib.period_s))
    gm = gm_library()
    for a3 in (-10.0, 10.0):
        want = math.degrees(float(np.mean(independent[a3])))
        got = math.degrees(_select(lib, a3).dtheta_rad)
        assert abs(got - want) < max(1.0, 0.1 * abs(want)), (a3, got, want)
        # the shipped (robust, issue 12) profile turns the GM's way on the plant too; the old profile, whose sign
        # rested on equal loads, turned the other way (the opposite-sense calibration: the synthetic test above)
        assert np.sign(got) == np.sign(_select(gm, a3).dtheta_rad)
    prov = json.loads(cal.read_text())["provenance"]
    assert prov["fitted_to"]["n_trials_used"] == 6


def test_turn_labels_come_from_the_heading_change_not_the_sign_of_a3():
    from arcnav.planning.plan import make_steps, rle_sequence

    cw = _mirrored(_k1_zero(load_library(GM_LIB)))           # A3 > 0 turns CW here
    assert _select(cw, 10.0).sense == "CW" and _select(cw, -10.0).sense == "CCW"
    steps = make_steps(cw, (0.0, 0.0, 0.0), [(10.0, 0.0, "forward")] * 2 + [(-6.0, 0.0, "forward")])
    assert rle_sequence(steps) == "CW A3=10deg x2, CCW A3=6deg x1"
