"""The built primitive libraries: what must hold for the planner, checked on the shipped files."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from arcnav import se2
from arcnav.gm import body_shape, gait_from_dict, robot_from_dict
from arcnav.gm.analysis import linear_r2, two_wave_offset_turning
from arcnav.gm.integrate import marker_pose_in_body, simulate_three_wave
from arcnav.primitives.build import build_library, primitive_id
from arcnav.primitives.library import load_library

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = {name: ROOT / "primitives" / f"{name}.gm-sim.json" for name in ("robophysical", "major_tom")}


@pytest.fixture(scope="module", params=sorted(SHIPPED))
def lib(request):
    return load_library(SHIPPED[request.param])


def test_shipped_library_layout(lib):
    assert lib.provenance["source"] == "gm-sim"
    assert lib.provenance["tool"] == "arcnav 0.1"
    assert len(lib) == 3 * 41 * 2
    assert lib.k1_values() == (0.0, 0.2, 0.4)
    assert lib.a3_range_deg(0.2, "backward") == (-20.0, 20.0)
    M = lib.gait["poses_per_cycle"]
    assert M == 33 and lib.provenance["steps_per_cycle"] >= 360
    rob = lib.robot
    assert rob["body_length_m"] == pytest.approx(rob["n_segments"] * rob["segment_length_m"])
    for p in lib:
        assert p.id == primitive_id(p.direction, p.a3_deg, p.k1)
        assert p.poses.shape == (M, 3)
        np.testing.assert_allclose(p.poses[0], 0.0)
        np.testing.assert_allclose(p.poses[-1], p.displacement, atol=1e-9)
    assert lib.by_id("f+12.0_k0.2").a3_deg == 12.0
    assert lib.by_id("b-3.0_k0.0").direction == "backward"


def test_a3_zero_goes_straight(lib):
    for k1 in lib.k1_values():
        f, b = lib.by_id(primitive_id("forward", 0.0, k1)), lib.by_id(primitive_id("backward", 0.0, k1))
        assert abs(f.dtheta_rad) < 1e-9 and abs(b.dtheta_rad) < 1e-9
        assert f.dx_m > 0.15 * lib.body_length_m and b.dx_m < -0.15 * lib.body_length_m
        assert f.radius_m is None and b.radius_m is None


def test_plus_and_minus_a3_are_exact_mirrors(lib):
    for p in lib:
        if p.a3_deg <= 0:
            continue
        q = lib.by_id(primitive_id(p.direction, -p.a3_deg, p.k1))
        assert q.dx_m == pytest.approx(p.dx_m, abs=1e-9)
        assert q.dy_m == pytest.approx(-p.dy_m, abs=1e-9)
        assert q.dtheta_rad == pytest.approx(-p.dtheta_rad, abs=1e-9)


def test_turning_is_monotone_near_linear_and_large_enough(lib):
    for k1 in lib.k1_values():
        for d in lib.directions():
            sel = [p for p in lib.select(k1, d) if p.a3_deg >= 0]
            a3 = np.array([p.a3_deg for p in sel])
            dth = np.degrees([p.dtheta_rad for p in sel])
            assert np.all(np.diff(np.abs(dth)) > 0), (k1, d, dth)
            small = a3 <= 10
            assert linear_r2(a3[small], dth[small]) >= 0.98
            assert abs(dth[-1]) >= 8.0, (k1, d, dth[-1])   # the robust profile: 9.1..9.3 deg (docs/gm-analysis.md sec. 4)
        # positive A3 turns CCW going forward (the seed's sign)
        assert lib.by_id(primitive_id("forward", 20.0, k1)).dtheta_rad > 0


def test_three_wave_beats_the_best_two_wave_offset():
    """The seed's comparison, in its own (equal-load) model: the two-wave offset turns under 10 deg per cycle and
    the three-wave gait much more. (Under static loads the two-wave offset reaches about 10.6 deg: sec. 3.)"""
    lib = load_library(SHIPPED["robophysical"])
    robot, gait = robot_from_dict(lib.robot), gait_from_dict(lib.gait).with_(normal_load="equal")
    _, _, disp = two_wave_offset_turning(robot, gait, (20.0,), n_directions=16, steps_per_cycle=128)
    best_two = float(np.degrees(np.abs(disp[..., 2]).max()))
    three = math.degrees(abs(simulate_three_wave(robot, gait, [(math.radians(20.0), 0.0, "forward")],
                                                 steps_per_cycle=384).displacement[0, 2]))
    assert best_two < 10.0
    assert three > 1.5 * best_two, (three, best_two)


def test_shipped_file_is_what_the_code_builds():
    lib = load_library(SHIPPED["robophysical"])
    robot, gait = robot_from_dict(lib.robot), gait_from_dict(lib.gait)
    fresh = build_library(robot, gait, a3_deg=[-7.0, 0.0, 13.0], k1_values=(0.2,),
                          steps_per_cycle=lib.provenance["steps_per_cycle"], poses_per_cycle=33)
    for p in fresh:
        q = lib.by_id(p.id)
        np.testing.assert_allclose(p.displacement, q.displacement, atol=1e-9)
        np.testing.assert_allclose(p.poses, q.poses, atol=2e-6)  # the file rounds poses to 1e-6


def test_body_shape_frame_is_the_pose_frame():
    """Markers from body_shape, carried by the primitive's poses, give the stored marker displacement."""
    lib = load_library(SHIPPED["robophysical"])
    robot, gait = robot_from_dict(lib.robot), gait_from_dict(lib.gait)
    for pid in ("f+15.0_k0.0", "b-9.0_k0.4"):
        p = lib.by_id(pid)
        phases = np.linspace(0, 2 * np.pi, len(p.poses))
        bs = body_shape(robot, gait, p.a3_deg, p.k1, p.direction, phases)
        np.testing.assert_allclose(bs.seg_centers.mean(axis=1), 0.0, atol=1e-12)
        np.testing.assert_allclose(bs.seg_centers[0], bs.seg_centers[-1], atol=1e-12)  # periodic shape
        m = marker_pose_in_body(bs.markers)                          # (M, 3) in each instant's body frame
        world = se2.compose(p.poses, m)                              # marker pose in the start body frame
        rel = se2.relative(world[0], world[-1])
        mk = p.extra["marker"]
        np.testing.assert_allclose(rel, [mk["dx_m"], mk["dy_m"], mk["dtheta_rad"]], atol=1e-6)
        # the segment-centre cloud moves with the poses: its start-frame mean is the pose position
        cloud = se2.apply(p.poses[:, None, :], bs.seg_centers)
        np.testing.assert_allclose(cloud.mean(axis=1), p.poses[:, :2], atol=1e-9)
