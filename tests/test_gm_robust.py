"""The robust turning profile: the same turning sense under equal and static normal loads.

The criterion of ``arcnav.gm.robust`` (docs/gm-analysis.md sec. 4): straight at A3 = 0, exact CW/CCW
mirrors, the same sign at every A3 in [1, 20] deg and ``|dtheta|`` strictly increasing under every load
model of the criterion and every k1; the chosen profile is checked here at the library's resolution.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from arcnav.gm import default_gait, get_robot
from arcnav.gm.analysis import is_strictly_monotone, profile_turning
from arcnav.gm.integrate import simulate_three_wave
from arcnav.gm.physics_reference import plant_profiles
from arcnav.gm.robot import ROBUST_TURNING_PROFILE, robust_family_profile, symmetric_series_profile
from arcnav.gm.robust import linear_slopes, load_model_variants, robust_profile_search, sphere_members, verify_profile

ROBOT = get_robot("robophysical")
GAIT = default_gait(ROBOT)
A3 = np.arange(0.0, 20.0 + 1e-9, 1.0)


def _turning(profile, model, k1, direction="forward", steps=384):
    g = GAIT.with_(normal_load=model, turning_profile=profile)
    return np.degrees(profile_turning(ROBOT, g, [profile], A3, k1, direction, steps)[0, :, 2])


@pytest.mark.parametrize("k1", [0.0, 0.2, 0.4])
def test_the_robust_profile_turns_the_same_way_under_equal_and_static_loads(k1):
    curves = {m: _turning(ROBUST_TURNING_PROFILE, m, k1) for m in ("equal", "static")}
    for m, v in curves.items():
        assert abs(v[0]) < 1e-8, m                       # straight at A3 = 0
        assert np.all(v[1:] > 0), (m, v)                 # CCW at every A3 in [1, 20] under both models
        assert is_strictly_monotone(v), (m, v)           # |dtheta| strictly increasing
    assert min(curves["equal"][-1], curves["static"][-1]) > 8.0   # what the choice achieved at A3 = 20 (docs)


def test_the_robust_profile_turns_backward_exactly_opposite_and_mirrors_exactly():
    for m in ("equal", "static"):
        fwd = _turning(ROBUST_TURNING_PROFILE, m, 0.2, "forward", 192)
        bwd = _turning(ROBUST_TURNING_PROFILE, m, 0.2, "backward", 192)
        np.testing.assert_allclose(bwd, -fwd, atol=1e-8)   # f(pi - phi) = f(phi): the reversed shape sequence
        g = GAIT.with_(normal_load=m, turning_profile=ROBUST_TURNING_PROFILE)
        res = simulate_three_wave(ROBOT, g, [(s * math.radians(14.0), 0.4, "backward") for s in (1, -1)],
                                  steps_per_cycle=192, poses_per_cycle=2)
        np.testing.assert_allclose(res.displacement[1], res.displacement[0] * [1, -1, -1], atol=1e-9)


def test_the_first_shipped_profile_fails_the_criterion():
    """The profile the first libraries used turns CCW with equal loads and CW at small A3 with static ones."""
    first = plant_profiles()["-0.733 + 0.267 cos 2phi (first shipped)"]
    eq = _turning(first, "equal", 0.0, steps=192)
    st = _turning(first, "static", 0.0, steps=192)
    assert np.all(eq[1:] > 0) and is_strictly_monotone(eq)
    assert st[1] < 0 and st[-1] < 0


def test_small_amplitude_slopes_predict_the_sign_at_one_degree():
    """The coarse search prunes members by the sign of ``c K_1 + b K_cos2`` (sin(phi) has no linear term)."""
    variants = [v for v in load_model_variants(ROBOT, GAIT) if v.in_criterion]
    slopes = linear_slopes(variants, (0.0,), 192)
    profs = [*plant_profiles().values(), ROBUST_TURNING_PROFILE, symmetric_series_profile(-0.5, 0.8, 0.3)]
    for prof in profs:
        terms = {h: amp for h, amp, _ in getattr(prof, "terms", ())}
        c = prof.offset
        b = terms.get(2, prof.sin_amplitude if prof.kind == "harmonic" and prof.harmonic == 2 else 0.0)
        for v in variants:
            sl = slopes[(v.name, 0.0)]
            pred = c * sl[0] + b * sl[2]
            got = np.degrees(profile_turning(v.robot, v.gait, [prof], np.array([1.0]), 0.0, "forward", 192,
                                             normalise=False)[0, 0, 2])
            if abs(pred) < 1e-6:            # A3 sin(phi): no linear term, and it turns exactly zero
                assert abs(got) < 1e-8
                continue
            assert np.sign(got) == np.sign(pred), (v.name, prof.describe(), got, pred)
            if abs(pred) >= 0.1:             # not a near-cancellation: the linear term dominates at 1 deg
                assert got == pytest.approx(pred, rel=0.2), (v.name, prof.describe(), got, pred)


def test_a_coarse_search_returns_a_member_that_passes_the_full_check():
    sr = robust_profile_search(ROBOT, GAIT, coarse_deg=30.0, refine_deg=15.0, n_refine=1, coarse_a3_deg=(0, 1, 5, 10, 20),
                               fine_a3_deg=(0, 1, 5, 10, 15, 20), steps_per_cycle=96, k1_values=(0.0, 0.4))
    assert sr.chosen is not None and sr.robust[sr.chosen]
    assert sr.robust.sum() < len(sr.members)             # the criterion rejects members: it has teeth
    chk = verify_profile(load_model_variants(ROBOT, GAIT), sr.chosen_profile, k1_values=(0.0, 0.4),
                         directions=("forward",), a3_deg=np.array([0, 1, 5, 10, 15, 20.0]), steps_per_cycle=96)
    assert chk.robust and chk.straight_max_deg < 1e-6 and chk.mirror_max < 1e-8
    # the recorded choice is a grid member of the full search (theta 70, psi 325 on the 2.5-deg refinement)
    u = sphere_members(2.5, (70.0, 325.0), 0.0)[0]
    np.testing.assert_allclose(symmetric_series_profile(*u).value(A3), robust_family_profile(70.0, 325.0).value(A3),
                               atol=1e-8)
