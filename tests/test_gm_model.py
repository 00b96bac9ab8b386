"""The GM model: kinematics, the Coulomb solver, symmetries, rate independence, integration."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from arcnav import se2
from arcnav.gm import body_shape, default_gait, get_robot, shape_bases
from arcnav.gm.chain import kinematics
from arcnav.gm.forces import dissipated_power, solve_body_velocity, solve_body_velocity_scipy
from arcnav.gm.integrate import body_velocity, foot_problem, integrate_twists, simulate_three_wave
from arcnav.gm.robot import Gait, TurningProfile
from arcnav.gm.shape import three_wave_path

ROBOT = get_robot("robophysical")
GAIT = default_gait(ROBOT)
STEPS = 128  # coarse but adequate for symmetry tests (the library uses 384)


def _mirror(d):
    d = np.asarray(d, dtype=float)
    return d * np.array([1.0, -1.0, -1.0])


def _random_instants(rng, n, gait=GAIT, k1=0.2):
    phi = rng.uniform(0, 2 * np.pi, n)
    a = gait.amplitude_rad
    w = np.stack([a * np.cos(phi), a * np.sin(phi), rng.uniform(-0.35, 0.35, n)], axis=-1)
    dw = rng.normal(size=(n, 3))
    return w, dw, shape_bases(ROBOT.n_segments, gait.k0, k1)


def test_shape_bases_match_the_seed_formulae():
    S = shape_bases(5, 1.0, 0.0)
    j = np.arange(1, 5)
    np.testing.assert_allclose(S[0], np.sin(2 * np.pi * j / 5))
    np.testing.assert_allclose(S[1], np.cos(2 * np.pi * j / 5))
    np.testing.assert_allclose(S[2], 1.0)  # k1 = 0: the turning wave bends every joint alike
    S4 = shape_bases(5, 1.0, 0.4)
    np.testing.assert_allclose(S4[2], S4[2][::-1])  # S3 is symmetric about the body's middle


def test_chain_geometry_in_body_frame():
    rng = np.random.default_rng(0)
    w, _, B = _random_instants(rng, 20)
    kin = kinematics(ROBOT, GAIT, B, w)
    np.testing.assert_allclose(kin.seg_centers.mean(axis=1), 0.0, atol=1e-12)
    np.testing.assert_allclose(kin.seg_headings.mean(axis=1), 0.0, atol=1e-12)
    # consecutive centres are Ls/2 (u_j + u_{j+1}) apart, whatever the frame
    u = np.stack([np.cos(kin.seg_headings), np.sin(kin.seg_headings)], -1)
    gap = kin.seg_centers[:, :-1] - kin.seg_centers[:, 1:]
    np.testing.assert_allclose(gap, ROBOT.segment_length_m / 2 * (u[:, :-1] + u[:, 1:]), atol=1e-12)
    # hips are W apart, feet a leg length from their hips
    np.testing.assert_allclose(np.linalg.norm(kin.hips[:, :, 0] - kin.hips[:, :, 1], axis=-1), ROBOT.hip_width_m)
    np.testing.assert_allclose(np.linalg.norm(kin.feet - kin.hips, axis=-1), ROBOT.leg_length_m)


def test_foot_velocities_match_finite_differences():
    rng = np.random.default_rng(1)
    w, dw, B = _random_instants(rng, 40)
    h = 1e-6
    kin = kinematics(ROBOT, GAIT, B, w, dw[:, None])
    kp = kinematics(ROBOT, GAIT, B, w + h * dw)
    km = kinematics(ROBOT, GAIT, B, w - h * dw)
    same = (kp.stance == km.stance).all(axis=(1, 2))  # skip instants straddling a contact switch
    assert same.sum() > 30
    fd = (kp.feet - km.feet) / (2 * h)
    np.testing.assert_allclose(kin.dfeet[same, 0], fd[same], atol=1e-7)


def test_antiphase_has_half_the_feet_in_stance():
    rng = np.random.default_rng(2)
    w, _, B = _random_instants(rng, 50)
    st = kinematics(ROBOT, GAIT, B, w).stance
    np.testing.assert_array_equal(st[:, :, 0], ~st[:, :, 1])


def test_newton_solver_agrees_with_scipy_minimize():
    rng = np.random.default_rng(3)
    w, dw, B = _random_instants(rng, 25)
    p, u, wt = foot_problem(ROBOT, GAIT, B, w, dw)
    for eps_rel, tol in ((1e-3, 1e-6), (1e-6, 1e-4)):
        xi = solve_body_velocity(p, u, wt, eps_rel=eps_rel)
        ref = solve_body_velocity_scipy(p, u, wt, eps_rel=eps_rel)
        scale = np.abs(xi).max(axis=0)
        assert np.all(np.abs(xi - ref) <= tol * scale + 1e-12), (eps_rel, np.abs(xi - ref).max(axis=0))


def test_newton_solver_is_converged_at_the_default_smoothing():
    rng = np.random.default_rng(6)
    w, dw, B = _random_instants(rng, 200)
    p, u, wt = foot_problem(ROBOT, GAIT, B, w, dw)
    xi = solve_body_velocity(p, u, wt)
    long = solve_body_velocity(p, u, wt, iters_per_eps=6, final_iters=15)
    np.testing.assert_allclose(xi, long, atol=2e-5 * np.abs(long).max())


def test_solution_is_the_minimum_of_dissipated_power():
    rng = np.random.default_rng(4)
    w, dw, B = _random_instants(rng, 30)
    p, u, wt = foot_problem(ROBOT, GAIT, B, w, dw)
    xi = solve_body_velocity(p, u, wt)
    P0 = dissipated_power(xi, p, u, wt)
    for _ in range(20):
        d = rng.normal(size=xi.shape) * 1e-3 * np.abs(xi).max(axis=0)
        assert np.all(dissipated_power(xi + d, p, u, wt) >= P0 - 1e-12)


@pytest.mark.parametrize("c", [0.05, 3.0, 41.0])
def test_rate_independence(c):
    rng = np.random.default_rng(5)
    w, dw, B = _random_instants(rng, 30)
    xi = body_velocity(ROBOT, GAIT, B, w, dw)
    # exact for the smoothed problem (eps scales with the speed); the fixed Newton count leaves ~1e-8 (up to
    # 2e-7 with static loads, where a lightly loaded swing foot can nearly stick)
    np.testing.assert_allclose(body_velocity(ROBOT, GAIT, B, w, c * dw), c * xi, rtol=5e-7, atol=1e-12 * c)
    # and reversing the shape velocity reverses the body velocity (Coulomb is odd in velocity)
    np.testing.assert_allclose(body_velocity(ROBOT, GAIT, B, w, -dw), -xi, rtol=1e-7, atol=1e-12)


def test_cycle_displacement_does_not_depend_on_the_period():
    """Integrating in time with period T (phi_dot = 2 pi / T) gives the same cycle."""
    S = 96
    phi = (np.arange(S) + 0.5) * 2 * np.pi / S
    w, dw = three_wave_path(GAIT, math.radians(12), "forward", phi)
    B = shape_bases(ROBOT.n_segments, GAIT.k0, 0.2)
    ends = []
    for period in (0.7, 4.0, 30.0):
        rate = 2 * np.pi / period
        xi_t = body_velocity(ROBOT, GAIT, B, w, dw * rate)          # per second
        ends.append(integrate_twists(xi_t[None], period / S)[0, -1])  # dt = T / S
    np.testing.assert_allclose(ends[0], ends[1], atol=1e-10)
    np.testing.assert_allclose(ends[2], ends[1], atol=1e-10)


@pytest.mark.parametrize("direction", ["forward", "backward"])
@pytest.mark.parametrize("k1", [0.0, 0.4])
def test_minus_a3_is_the_exact_mirror_of_plus_a3(direction, k1):
    a3s = [3.0, 11.0, 20.0]
    cases = [(math.radians(a), k1, direction) for a in a3s] + [(-math.radians(a), k1, direction) for a in a3s]
    res = simulate_three_wave(ROBOT, GAIT, cases, steps_per_cycle=STEPS, poses_per_cycle=9)
    pos, neg = res.displacement[:3], res.displacement[3:]
    assert np.abs(pos[:, 2]).min() > math.radians(1.0)  # they do turn
    np.testing.assert_allclose(neg, _mirror(pos), atol=1e-9)
    np.testing.assert_allclose(res.poses[3:], _mirror(res.poses[:3]), atol=1e-9)


def test_body_shape_of_minus_a3_is_the_mirror_image():
    phases = np.linspace(0, 2 * np.pi, 9)
    a = body_shape(ROBOT, GAIT, 14.0, 0.2, "forward", phases)
    b = body_shape(ROBOT, GAIT, -14.0, 0.2, "forward", phases)
    flip = np.array([1.0, -1.0])
    np.testing.assert_allclose(b.seg_centers, a.seg_centers * flip, atol=1e-12)
    np.testing.assert_allclose(b.seg_headings, -a.seg_headings, atol=1e-12)
    np.testing.assert_allclose(b.feet[:, :, ::-1], a.feet * flip, atol=1e-12)  # left <-> right
    np.testing.assert_array_equal(b.stance[:, :, ::-1], a.stance)


@pytest.mark.parametrize("template,expect_mirror", [("antiphase", True), ("inphase", False)])
def test_mirror_symmetry_depends_on_the_leg_template(template, expect_mirror):
    g = GAIT.with_(leg_template=template)
    res = simulate_three_wave(ROBOT, g, [(0.2, 0.0, "forward"), (-0.2, 0.0, "forward")], steps_per_cycle=STEPS)
    err = np.abs(res.displacement[1] - _mirror(res.displacement[0])).max()
    assert (err < 1e-9) == expect_mirror, err


@pytest.mark.parametrize("delta_deg,duty", [(0.0, 0.5), (113.0, 0.5), (250.0, 0.65)])
def test_sin_profile_turns_exactly_zero_with_antiphase_legs(delta_deg, duty):
    """gm-model.md's symmetry: A3 sin(phi) is a half-cycle mirror, so the two halves cancel."""
    for phase in (0.0, math.pi):
        g = GAIT.with_(turning_profile=TurningProfile.sin(phase), body_leg_phase_rad=math.radians(delta_deg),
                       duty_factor=duty)
        res = simulate_three_wave(ROBOT, g, [(math.radians(a), 0.0, "forward") for a in (5.0, 20.0)],
                                  steps_per_cycle=STEPS)
        np.testing.assert_allclose(res.displacement[:, 2], 0.0, atol=1e-9)


def test_inphase_legs_break_the_symmetry():
    g = GAIT.with_(leg_template="inphase", turning_profile=TurningProfile.sin())
    res = simulate_three_wave(ROBOT, g, [(0.0, 0.0, "forward"), (math.radians(20), 0.0, "forward")],
                              steps_per_cycle=STEPS)
    d = np.degrees(res.displacement[:, 2])
    assert abs(d[0]) > 1.0          # the straight gait itself turns
    assert abs(d[1] - d[0]) > 1.0   # and A3 sin(phi) shifts it


def test_straight_gait_goes_straight_forward_and_backward():
    res = simulate_three_wave(ROBOT, GAIT, [(0.0, k1, d) for k1 in (0.0, 0.4) for d in ("forward", "backward")],
                              steps_per_cycle=384)
    d = res.displacement
    np.testing.assert_allclose(d[:, 2], 0.0, atol=1e-9)
    assert np.all(d[[0, 2], 0] > 0.15 * ROBOT.body_length_m)
    assert np.all(d[[1, 3], 0] < -0.15 * ROBOT.body_length_m)
    # the shipped gait starts its cycle where the straight cycle has no lateral offset
    np.testing.assert_allclose(d[:, 1], 0.0, atol=1e-9)


def test_product_integration_agrees_with_solve_ivp():
    """Same body-velocity signal, two integrators: SE(2) exponentials vs an adaptive ODE solver."""
    n_fine = 2048
    phi_f = (np.arange(n_fine) + 0.5) * 2 * np.pi / n_fine
    w, dw = three_wave_path(GAIT, math.radians(16), "forward", phi_f)
    xi_f = body_velocity(ROBOT, GAIT, shape_bases(ROBOT.n_segments, GAIT.k0, 0.2), w, dw)
    xp = np.concatenate([phi_f[-1:] - 2 * np.pi, phi_f, phi_f[:1] + 2 * np.pi])
    fp = np.concatenate([xi_f[-1:], xi_f, xi_f[:1]])

    def xi_of(phi):
        return np.array([np.interp(phi, xp, fp[:, i]) for i in range(3)])

    def rhs(phi, g):
        vx, vy, om = xi_of(phi)
        c, s = math.cos(g[2]), math.sin(g[2])
        return [c * vx - s * vy, s * vx + c * vy, om]

    sol = solve_ivp(rhs, (0.0, 2 * np.pi), [0.0, 0.0, 0.0], method="RK45", rtol=1e-9, atol=1e-12,
                    max_step=2 * np.pi / 512)
    ref = sol.y[:, -1]
    # product integration with mid-steps on the fine nodes (the signal's own samples)
    prod = integrate_twists(xi_f[None], 2 * np.pi / n_fine)[0, -1]
    scale = math.hypot(ref[0], ref[1])
    assert abs(ref[2]) > math.radians(5)
    np.testing.assert_allclose(prod[:2], ref[:2], atol=1e-5 * scale)
    assert abs(se2.angle_diff(prod[2], ref[2])) < 1e-5 * abs(ref[2])
    # a plain sum of twists (no exponential map) is visibly worse: the check has teeth
    naive = xi_f.sum(axis=0) * 2 * np.pi / n_fine
    assert np.abs(naive[:2] - ref[:2]).max() > 100 * np.abs(prod[:2] - ref[:2]).max()
    # and the library resolution (384 mid-steps of the exact model) is close to it
    lib = simulate_three_wave(ROBOT, GAIT, [(math.radians(16), 0.2, "forward")], steps_per_cycle=384).displacement[0]
    np.testing.assert_allclose(lib[:2], ref[:2], atol=1e-3 * scale)
    assert abs(lib[2] - ref[2]) < 1e-2 * abs(ref[2])  # 0.7 % at 384 steps: contact switches inside steps


def test_no_stance_feet_is_an_error():
    g = Gait(leg_template="inphase", duty_factor=0.05, turning_profile=TurningProfile.constant(1.0))
    with pytest.raises(ValueError, match="no foot in stance"):
        simulate_three_wave(ROBOT, g, [(0.1, 0.0, "forward")], steps_per_cycle=64)
