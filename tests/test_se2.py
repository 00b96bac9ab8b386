"""SE(2) against its group laws, the exponential map against its ODE, and textbook numbers."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from arcnav import se2

coord = st.floats(-50, 50, allow_nan=False, allow_infinity=False)
angle = st.floats(-10, 10, allow_nan=False, allow_infinity=False)
pose = st.tuples(coord, coord, angle).map(np.array)
twist = st.tuples(st.floats(-5, 5), st.floats(-5, 5), st.floats(-3.1, 3.1)).map(np.array)


def assert_pose_close(a, b, atol=1e-9):
    a, b = np.asarray(a), np.asarray(b)
    np.testing.assert_allclose(a[..., :2], b[..., :2], atol=atol)
    np.testing.assert_allclose(se2.angle_diff(a[..., 2], b[..., 2]), 0.0, atol=atol)


def test_wrap_angle_range_and_edges():
    a = np.array([-np.pi, np.pi, 3 * np.pi, -3 * np.pi, 0.0, 2 * np.pi - 1e-15, 7.0])
    w = se2.wrap_angle(a)
    assert np.all(w >= -np.pi) and np.all(w < np.pi)
    assert se2.wrap_angle(np.pi) == -np.pi
    assert isinstance(se2.wrap_angle(1.0), float)
    np.testing.assert_allclose(np.cos(w), np.cos(a), atol=1e-12)
    np.testing.assert_allclose(np.sin(w), np.sin(a), atol=1e-12)


@given(angle)
def test_wrap_scalar_is_wrap_angle(a):
    w = se2.wrap_scalar(float(a))
    assert isinstance(w, float) and -np.pi <= w < np.pi
    assert w == se2.wrap_angle(a)


def test_wrap_fast_paths_never_return_plus_pi():
    # values whose (x + pi) mod 2 pi rounds up to exactly 2 pi: a bare fast path would return +pi
    edge = [np.pi, -np.pi, 3 * np.pi, -np.nextafter(np.pi, 0.0) - np.pi, np.nextafter(-np.pi, -4.0)]
    for a in edge:
        assert -np.pi <= se2.wrap_scalar(a) < np.pi, a
    w = se2.wrap_angle(np.array(edge))
    assert np.all((w >= -np.pi) & (w < np.pi))
    fast = se2.compose_fast(np.array([0.0, 0.0, np.pi / 2]), np.array([[0.0, 0.0, np.pi / 2], [1.0, 0.0, -1e-17]]))
    assert np.all((fast[:, 2] >= -np.pi) & (fast[:, 2] < np.pi))


@given(st.lists(pose, min_size=1, max_size=5), pose)
def test_compose_fast_is_compose_bit_for_bit(bs, a):
    B = np.array(bs)
    assert np.array_equal(se2.compose_fast(a, B), se2.compose(a, B))
    assert np.array_equal(se2.compose_fast(B, B[::-1]), se2.compose(B, B[::-1]))


@given(pose, pose, pose)
def test_associativity(a, b, c):
    assert_pose_close(se2.compose(se2.compose(a, b), c), se2.compose(a, se2.compose(b, c)), atol=1e-7)


@given(pose, pose)
def test_compose_one_is_compose_on_single_poses(a, b):
    c = se2.compose_one(a, b)
    assert isinstance(c, tuple) and all(isinstance(v, float) for v in c)
    assert -np.pi <= c[2] < np.pi
    M = se2.matrix(a) @ se2.matrix(b)  # oracle: the homogeneous matrix product
    assert_pose_close(np.array(c), se2.from_matrix(M), atol=1e-8)
    assert_pose_close(np.array(c), se2.compose(a, b), atol=1e-12)


def test_compose_one_wraps_at_the_edge():
    assert se2.compose_one((0.0, 0.0, np.pi / 2), (0.0, 0.0, np.pi / 2))[2] == -np.pi
    assert se2.compose_one((0.0, 0.0, -np.pi), (0.0, 0.0, -1e-17))[2] >= -np.pi


@given(pose)
def test_identity_and_inverse(a):
    e = np.zeros(3)
    assert_pose_close(se2.compose(a, e), a)
    assert_pose_close(se2.compose(e, a), a)
    assert_pose_close(se2.compose(a, se2.inverse(a)), e, atol=1e-9)
    assert_pose_close(se2.compose(se2.inverse(a), a), e, atol=1e-9)


@given(pose, pose)
def test_inverse_of_product(a, b):
    assert_pose_close(se2.inverse(se2.compose(a, b)), se2.compose(se2.inverse(b), se2.inverse(a)), atol=1e-8)


@given(pose, pose)
def test_compose_matches_matrix_product(a, b):
    M = se2.matrix(a) @ se2.matrix(b)
    assert_pose_close(se2.from_matrix(M), se2.compose(a, b), atol=1e-8)


@given(twist)
def test_exp_matches_matrix_exponential(xi):
    X = np.array([[0.0, -xi[2], xi[0]], [xi[2], 0.0, xi[1]], [0.0, 0.0, 0.0]])
    assert_pose_close(se2.from_matrix(expm(X)), se2.exp(xi), atol=1e-9)


@given(twist)
def test_log_exp_round_trip(xi):
    np.testing.assert_allclose(se2.log(se2.exp(xi)), xi, atol=1e-8)


@given(pose)
def test_exp_log_round_trip(a):
    assert_pose_close(se2.exp(se2.log(a)), a, atol=1e-8)


@given(twist, st.floats(0.1, 3.0))
@settings(max_examples=30)
def test_exp_solves_the_body_velocity_ode(xi, t):
    """g' = g xi (constant body twist): the exponential map is the ODE's exact solution."""
    def f(_t, g):
        c, s = np.cos(g[2]), np.sin(g[2])
        return [c * xi[0] - s * xi[1], s * xi[0] + c * xi[1], xi[2]]

    sol = solve_ivp(f, (0.0, t), [0.0, 0.0, 0.0], rtol=1e-11, atol=1e-12)
    assert_pose_close(sol.y[:, -1], se2.exp(xi * t), atol=1e-7)


def test_exp_small_angle_is_continuous():
    for w in (0.0, 1e-12, 1e-6, 1e-4 - 1e-12, 1e-4, 1e-3):
        xi = np.array([1.0, 0.5, w])
        X = np.array([[0.0, -w, 1.0], [w, 0.0, 0.5], [0.0, 0.0, 0.0]])
        assert_pose_close(se2.exp(xi), se2.from_matrix(expm(X)), atol=1e-12)


def test_textbook_arc():
    """Quarter circle of radius 2, CCW: ends at (2, 2) heading +90 deg."""
    r = 2.0
    g = se2.exp([r * np.pi / 2, 0.0, np.pi / 2])
    np.testing.assert_allclose(g, [r, r, np.pi / 2], atol=1e-12)


def test_batched_broadcasting_and_apply():
    rng = np.random.default_rng(0)
    A = rng.uniform(-3, 3, (50, 3))
    B = rng.uniform(-3, 3, (50, 3))
    C = se2.compose(A, B)
    for i in range(50):
        assert_pose_close(C[i], se2.compose(A[i], B[i]))
    C1 = se2.compose(A[0], B)  # single with batch
    assert C1.shape == (50, 3)
    p = rng.uniform(-1, 1, (50, 2))
    # apply(T, p) == translation part of compose(T, [p, 0])
    q = se2.apply(A, p)
    np.testing.assert_allclose(q, se2.compose(A, np.c_[p, np.zeros(50)])[:, :2], atol=1e-12)
    np.testing.assert_allclose(se2.apply(se2.inverse(A), q), p, atol=1e-9)


def test_relative_and_chain():
    rng = np.random.default_rng(1)
    steps = rng.uniform(-1, 1, (20, 3))
    T0 = np.array([3.0, -2.0, 0.7])
    out = se2.chain(T0, steps)
    assert out.shape == (21, 3)
    for k in range(20):
        assert_pose_close(se2.relative(out[k], out[k + 1]), steps[k], atol=1e-9)


def test_bad_shapes_raise_value_error_naming_shape():
    with pytest.raises(ValueError, match=r"\(2,\)"):
        se2.compose([1.0, 2.0], [0, 0, 0])
    with pytest.raises(ValueError):
        se2.apply([0, 0, 0], [1.0, 2.0, 3.0])
    with pytest.raises(ValueError):
        se2.from_matrix(np.eye(2))


def test_pose2_value_object():
    p = se2.Pose2(1.0, 2.0, 4.0)
    assert -np.pi <= p.theta < np.pi
    q = se2.Pose2.from_array([0.5, 0.0, 0.2])
    np.testing.assert_allclose((p @ q).as_array(), se2.compose(p.as_array(), q.as_array()))
    np.testing.assert_allclose((p @ p.inverse()).as_array(), 0.0, atol=1e-12)
    with pytest.raises(ValueError):
        se2.Pose2(float("nan"), 0, 0)
    with pytest.raises(AttributeError):
        p.x = 3.0  # frozen
