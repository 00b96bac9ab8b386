"""The executor's pose estimate: SE(2) group laws, Monte-Carlo covariance, the Kalman update, dead reckoning."""
from __future__ import annotations

import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from arcnav import se2
from arcnav.execution.estimator import Estimate, compose_jacobians, cycle_displacement, predict, update
from arcnav.planning.plan import make_steps
from arcnav.primitives.analytic import analytic_library, arc_poses

finite = st.floats(-5.0, 5.0, allow_nan=False)
angle = st.floats(-math.pi, math.pi, allow_nan=False, exclude_max=True)
pose_st = st.tuples(finite, finite, angle)
disp_st = st.tuples(st.floats(-0.5, 0.5), st.floats(-0.2, 0.2), st.floats(-0.6, 0.6))


@given(pose_st, disp_st, disp_st)
def test_two_predictions_equal_one_with_the_composed_displacement(p, d1, d2):
    est = Estimate.at(p, (0.01, 0.02, 0.03))
    zero = (0.0, 0.0, 0.0)
    a = predict(predict(est, d1, zero), d2, zero)
    b = predict(est, se2.compose(np.array(d1), np.array(d2)), zero)
    assert np.allclose(a.pose[:2], b.pose[:2], atol=1e-9)
    assert abs(se2.angle_diff(a.pose[2], b.pose[2])) < 1e-9
    # without process noise the covariance is transported the same way (chain rule of the Jacobians)
    assert np.allclose(a.cov, b.cov, atol=1e-12)


@given(pose_st, disp_st)
def test_jacobians_match_finite_differences(p, d):
    p, d = np.array(p), np.array(d)
    jx, jd = compose_jacobians(p, d)
    h = 1e-6
    for j in range(3):
        e = np.zeros(3)
        e[j] = h
        num_x = (se2.compose(p + e, d) - se2.compose(p - e, d)) / (2 * h)
        num_d = (se2.compose(p, d + e) - se2.compose(p, d - e)) / (2 * h)
        num_x[2] = se2.angle_diff(se2.compose(p + e, d)[2], se2.compose(p - e, d)[2]) / (2 * h)
        num_d[2] = se2.angle_diff(se2.compose(p, d + e)[2], se2.compose(p, d - e)[2]) / (2 * h)
        assert np.allclose(num_x, jx[:, j], atol=1e-5)
        assert np.allclose(num_d, jd[:, j], atol=1e-5)


def test_predicted_covariance_matches_monte_carlo():
    rng = np.random.default_rng(0)
    prior = Estimate.at((1.0, -2.0, 0.7), (0.02, 0.01, 0.03))
    d = np.array([0.3, 0.02, 0.25])
    sig = np.array([0.004, 0.006, 0.02])
    pred = predict(prior, d, sig)
    n = 200_000
    x = prior.pose + rng.normal(size=(n, 3)) * prior.sigma
    dd = d + rng.normal(size=(n, 3)) * sig
    y = se2.compose(x, dd)
    err = np.c_[y[:, :2] - pred.pose[:2], se2.angle_diff(y[:, 2], pred.pose[2])]
    emp = np.cov(err.T)
    # first-order propagation: within a few per cent for these small angles
    assert np.allclose(emp, pred.cov, rtol=0.05, atol=2e-6)
    assert np.allclose(err.mean(axis=0), 0.0, atol=1e-3)


def test_update_with_equal_covariances_lands_halfway():
    sig = (0.1, 0.2, 0.3)
    pred = Estimate.at((1.0, 2.0, 0.4), sig)
    z = (1.6, 1.0, 0.8)
    post = update(pred, z, sig)
    assert np.allclose(post.pose, [1.3, 1.5, 0.6], atol=1e-12)
    assert np.allclose(post.cov, np.diag(np.square(sig)) / 2.0, atol=1e-12)


def test_update_halfway_across_the_angle_wrap():
    pred = Estimate.at((0.0, 0.0, math.pi - 0.1), (0.1, 0.1, 0.1))
    post = update(pred, (0.0, 0.0, -math.pi + 0.1), (0.1, 0.1, 0.1))
    # halfway through +pi, not through 0
    assert abs(se2.angle_diff(post.pose[2], math.pi)) < 1e-12
    assert -math.pi <= post.pose[2] < math.pi


def test_perfect_observation_replaces_the_prediction():
    pred = Estimate.at((0.0, 0.0, 0.0), (0.1, 0.1, 0.1))
    post = update(pred, (0.5, -0.2, 1.0), (0.0, 0.0, 0.0))
    assert np.allclose(post.pose, [0.5, -0.2, 1.0], atol=1e-12)
    assert np.allclose(post.cov, 0.0, atol=1e-12)


def test_dead_reckoning_equals_chaining_the_plan():
    lib = analytic_library(step_m=0.3, n_poses=17)
    controls = [(12.0, 0.0, "forward"), (12.0, 0.0, "forward"), (-7.25, 0.0, "forward"), (0.0, 0.0, "backward"),
                (19.5, 0.0, "backward"), (3.3, 0.0, "forward")]
    start = (1.0, 2.0, 3.0)
    steps = make_steps(lib, start, controls)
    est = Estimate.at(start)
    for (a3, k1, d), stp in zip(controls, steps, strict=True):
        est = predict(est, cycle_displacement(lib, a3, k1, d), (0.01, 0.01, 0.01))
        assert np.allclose(est.pose[:2], stp.end_pose[:2], atol=1e-12)
        assert abs(se2.angle_diff(est.pose[2], stp.end_pose[2])) < 1e-12
    # the heading variance of dead reckoning adds up cycle by cycle
    assert math.isclose(est.cov[2, 2], len(controls) * 0.01 ** 2, rel_tol=1e-12)


def test_part_of_a_cycle_is_the_arc_that_far():
    # exact arcs: half a cycle at A3 = 10 deg is the arc of half the length
    lib = analytic_library(step_m=0.4, n_poses=33)
    half = cycle_displacement(lib, 10.0, 0.0, "forward", 0.5)
    exact = arc_poses(0.2, math.radians(10.0) / 0.4, 0.0, 2)[-1]
    assert np.allclose(half, exact, atol=1e-3)
    assert np.allclose(cycle_displacement(lib, 10.0, 0.0, "forward", 0.0), 0.0)
    whole, _ = lib.interpolate(10.0, 0.0, "forward")
    assert np.allclose(cycle_displacement(lib, 10.0, 0.0, "forward", 1.0), whole)
