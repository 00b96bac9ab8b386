"""The derived constants of the shipped gait are what the model's own criteria give."""
from __future__ import annotations

import math

import numpy as np

from arcnav.gm import default_gait, get_robot
from arcnav.gm.analysis import is_strictly_monotone, profile_turning
from arcnav.gm.calibrate import straight_displacements, straight_start_phase
from arcnav.gm.robot import symmetric_profile

ROBOT = get_robot("robophysical")
GAIT = default_gait(ROBOT)
EQUAL = GAIT.with_(normal_load="equal")   # delta and the first profile were chosen under equal loads (docs sec. 4, 5)


def test_start_phases_are_the_roots_of_the_lateral_offset():
    for direction, stored in (("forward", GAIT.start_phase_rad), ("backward", GAIT.backward_start_phase_rad)):
        assert straight_start_phase(ROBOT, GAIT, direction) == pytest_approx(stored)
        dy = straight_displacements(ROBOT, GAIT, np.array([stored - 0.2, stored + 0.2]), direction, 384)[:, 1]
        assert dy[0] * dy[1] < 0  # a genuine sign change, not a flat zero


def pytest_approx(x):  # (helper, not a test)
    import pytest

    return pytest.approx(x, abs=1e-6)


def test_body_leg_phase_is_the_fastest_straight_gait():
    deltas = np.concatenate([np.arange(0.0, 360.0, 10.0), [112.0, 114.0]])
    best = math.degrees(GAIT.body_leg_phase_rad)
    dist = []
    for d in np.concatenate([[best], deltas]):
        g = EQUAL.with_(body_leg_phase_rad=math.radians(float(d)))
        e = straight_displacements(ROBOT, g, np.array([0.0]), "forward", 192)[0]
        dist.append(math.hypot(e[0], e[1]))
    assert dist[0] >= max(dist[1:])


def test_a_larger_beta_would_not_be_monotone():
    a3 = np.arange(0.0, 20.01, 2.5)
    d = profile_turning(ROBOT, EQUAL, [symmetric_profile(20.0), symmetric_profile(35.0)], a3, 0.0, "forward", 192)
    assert is_strictly_monotone(d[0, :, 2])
    assert not is_strictly_monotone(d[1, :, 2])
