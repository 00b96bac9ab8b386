"""Height functions: Stokes on the cylinder (area under the curve vs the line integral) and the plane."""
from __future__ import annotations

import math

import numpy as np
import pytest

from arcnav.gm import default_gait, get_robot
from arcnav.gm.height import area_turning, cylinder_connection, cylinder_height, line_integral, plane_connection, plane_height
from arcnav.gm.integrate import simulate_three_wave
from arcnav.gm.robot import TurningProfile

ROBOT = get_robot("robophysical")
GAIT = default_gait(ROBOT)


@pytest.fixture(scope="module", params=["equal", "static"])
def cyl(request):
    # switch-aware phi nodes: every contact switch sits at the centre of its own thin cell
    g = GAIT.with_(normal_load=request.param)
    conn = cylinder_connection(ROBOT, g, 0.2, n_phi=240, w3_max_rad=math.radians(21), n_w=61, switch_aware=True)
    return conn, cylinder_height(conn), g


@pytest.mark.parametrize("profile", [TurningProfile.constant(1.0), GAIT.turning_profile,
                                     TurningProfile.harmonic_wave(2, 0.3, offset=0.4, sin_amplitude=0.6)])
@pytest.mark.parametrize("a3_deg", [8.0, 20.0])
def test_area_under_the_curve_equals_the_line_integral(cyl, profile, a3_deg):
    conn, H, g = cyl
    a = math.radians(a3_deg) / profile.peak()
    area = area_turning(H, conn, lambda p: a * profile.value(p))
    line = line_integral(ROBOT, g, 0.2, lambda p: a * profile.value(p), lambda p: a * profile.derivative(p), n=480)
    assert abs(line) > math.radians(0.5)
    # static loads: swing feet take load gradually at phases that move with w3, off the switch-aware nodes
    assert area == pytest.approx(line, rel=0.01 if g.normal_load == "equal" else 0.025)


def test_sin_profile_encloses_no_area(cyl):
    conn, H, _ = cyl
    a = math.radians(20)
    assert abs(area_turning(H, conn, lambda p: a * np.sin(p))) < 1e-3 * math.radians(1)


def test_height_function_symmetry():
    """Mirror + half cycle: H(phi + pi, -w3) = H(phi, w3) (antiphase legs)."""
    conn = cylinder_connection(ROBOT, GAIT, 0.2, n_phi=60, w3_max_rad=math.radians(21), n_w=9)
    H = cylinder_height(conn)
    n = len(conn.phi_rad)
    np.testing.assert_allclose(np.roll(H, -n // 2, axis=0)[:, ::-1], H, atol=1e-6 * np.abs(H).max())


def test_constant_profile_height_prediction_matches_the_exact_cycle(cyl):
    """w3 constant: the shape velocity is the e_phi column itself, rotation adds up exactly (SO(2) is abelian)."""
    conn, H, g0 = cyl
    g = g0.with_(turning_profile=TurningProfile.constant(1.0), start_phase_rad=0.0)
    exact = simulate_three_wave(ROBOT, g, [(math.radians(15), 0.2, "forward")], steps_per_cycle=480).displacement[0, 2]
    area = area_turning(H, conn, lambda p: np.full_like(p, math.radians(15)))
    assert area == pytest.approx(exact, rel=0.02)


def test_plane_height_is_antisymmetric_under_the_mirror():
    conn = plane_connection(ROBOT, GAIT, math.radians(40), n=20)
    H = plane_height(conn)
    # (w1, w2) -> (-w1, -w2) is the mirror image with legs shifted half a cycle: rotation flips sign
    np.testing.assert_allclose(H[::-1, ::-1], -H, atol=1e-6 * np.abs(H).max())
    assert np.abs(H).max() > 0


def test_tangent_linearisation_predicts_small_turning_and_the_column_one_does_not():
    """Coulomb is not linear in the shape velocity: adding a small w3 rate on top of the body wave is not
    xi(e_w3). The tangent linearisation about the body-wave motion predicts the exact cycle at small A3."""
    prof = GAIT.turning_profile
    a = math.radians(3.0)
    f, df = (lambda p: a * prof.value(p)), (lambda p: a * prof.derivative(p))
    exact = simulate_three_wave(ROBOT, GAIT.with_(start_phase_rad=0.0), [(a, 0.0, "forward")],
                                steps_per_cycle=768).displacement[0, 2]
    tangent = line_integral(ROBOT, GAIT, 0.0, f, df, n=480, tangent=True)
    column = line_integral(ROBOT, GAIT, 0.0, f, df, n=480)
    assert exact > math.radians(2.0)
    assert tangent == pytest.approx(exact, rel=0.1)
    assert abs(column - exact) > 0.5 * abs(exact)
