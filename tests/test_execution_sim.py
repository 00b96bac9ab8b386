"""The simulated robot: exact library motion without noise, model error, antenna contacts, body collisions, tracker."""
from __future__ import annotations

import math

import numpy as np
import pytest
import shapely

from arcnav import se2
from arcnav.execution.robot_interface import CycleCommand, Robot
from arcnav.maps.model import Map
from arcnav.primitives.analytic import analytic_library
from arcnav.robot.simulated import SimulatedRobot, true_track


def vector_map(obstacles, bounds=(0.0, 0.0, 10.0, 6.0), res=0.05) -> Map:
    from arcnav.maps import raster  # noqa: PLC0415

    xmin, ymin, xmax, ymax = bounds
    shape = (int(round((ymax - ymin) / res)), int(round((xmax - xmin) / res)))
    geom = raster.as_multipolygon(shapely.union_all(obstacles)) if obstacles else shapely.MultiPolygon()
    occ = raster.rasterize(geom, (xmin, ymin), res, shape)
    return Map("test-world", "arcnav", res, (xmin, ymin), occ, np.zeros_like(occ), geom)


@pytest.fixture(scope="module")
def lib():
    return analytic_library(body_length_m=1.0, body_width_m=0.2, step_m=0.3, n_poses=33)


def cmd(k, a3=0.0, d="forward"):
    return CycleCommand(cycle=k, a3_deg=a3, k1=0.0, direction=d)


def test_is_a_robot(lib):
    assert isinstance(SimulatedRobot(vector_map([]), lib, np.random.default_rng(0)), Robot)


def test_noise_free_motion_is_the_library_displacement(lib):
    start = (2.0, 3.0, 0.3)
    bot = SimulatedRobot(vector_map([]), lib, np.random.default_rng(0), start, noise=0.0, tracker_sigma=(0, 0, 0))
    pose = np.array(start)
    for k, a3 in enumerate([10.0, -4.5, 0.0, 20.0]):
        obs = bot.execute(cmd(k, a3))
        d, _ = lib.interpolate(a3, 0.0, "forward")
        pose = se2.compose(pose, d)
        assert obs.completed and obs.fraction == 1.0 and not obs.contacts
        assert np.allclose(obs.true_pose, pose, atol=1e-9)
        assert np.allclose(obs.pose, pose, atol=1e-9)
    assert bot.collisions == 0


def test_turn_scale_multiplies_the_heading_change(lib):
    track = np.array(lib.by_id("f+10.0_k0.0").poses)
    t = true_track(track, turn_scale=1.4)
    assert math.isclose(t[-1, 2], 1.4 * track[-1, 2], rel_tol=1e-9)
    # the distance travelled along the track is unchanged (each sub-step keeps its length)
    seg = lambda p: np.hypot(*np.diff(p[:, :2], axis=0).T).sum()  # noqa: E731
    assert math.isclose(seg(t), seg(track), rel_tol=1e-9)
    drift = true_track(track, drift_m=0.05)
    assert np.allclose(drift[-1, :2] - track[-1, :2], [0.0, 0.05])


def test_noise_statistics_follow_the_library_sigma():
    from arcnav.primitives.library import Sigma  # noqa: PLC0415

    lib = analytic_library(step_m=0.3, sigma=Sigma(0.01, 0.02, 0.03), n_poses=9)
    ends = []
    bot = SimulatedRobot(vector_map([], bounds=(-5, -5, 5, 5)), lib, np.random.default_rng(0), (0.0, 0.0, 0.0),
                         noise=2.0)
    for k in range(800):
        bot.pose = np.zeros(3)  # every cycle from the origin
        ends.append(bot.execute(cmd(k)).true_pose)
    err = np.array(ends) - np.array(lib.interpolate(0.0, 0.0, "forward")[0])
    assert np.allclose(err.std(axis=0), [0.02, 0.04, 0.06], rtol=0.1)


def test_antenna_contact_stops_the_cycle_where_the_tip_reaches_the_wall(lib):
    # wall at x = 5: the antenna (0.3 m ahead of the 1 m body) touches when the centre is at 5 - 0.5 - 0.3 = 4.2
    wall = shapely.box(5.0, 0.0, 5.3, 6.0)
    bot = SimulatedRobot(vector_map([wall]), lib, np.random.default_rng(0), (3.5, 3.0, 0.0), noise=0.0,
                         tracker_sigma=(0, 0, 0), antenna_length_m=0.3, antenna_angles_rad=(0.0,))
    obs = [bot.execute(cmd(k)) for k in range(3)]
    # cycle 0: 3.5 -> 3.8, free; cycle 1: 3.8 -> 4.1, free; cycle 2 touches at 4.2 and stops once the
    # antenna is 2 cm (stop_depth_m) into the wall, at 4.22
    assert obs[0].completed and obs[1].completed
    o = obs[2]
    assert not o.completed and len(o.contacts) == 1
    step = 0.3 / 32  # sampling of the track
    assert 4.22 < o.true_pose[0] <= 4.22 + step + 1e-9
    assert math.isclose(o.fraction, (o.true_pose[0] - 4.1) / 0.3, abs_tol=1e-9)
    c = o.contacts[0]
    assert math.isclose(c.point_body_m[0], 5.0 - o.true_pose[0], abs_tol=1e-9)  # the wall face, body frame
    assert abs(c.point_body_m[1]) < 1e-9 and c.side == "centre"
    assert c.force_n == pytest.approx(20.0 * (0.8 - c.point_body_m[0]))
    assert bot.collisions == 0


def test_two_antennae_feel_an_obstacle_ahead_of_a_front_corner(lib):
    # a post ahead of the left front corner (y + 0.1 of the axis): the straight antenna misses it, the left one does not
    post = shapely.box(5.0, 3.08, 5.1, 3.14)
    one = SimulatedRobot(vector_map([post]), lib, np.random.default_rng(0), (3.5, 3.0, 0.0), noise=0.0,
                         antenna_angles_rad=(0.0,))
    two = SimulatedRobot(vector_map([post]), lib, np.random.default_rng(0), (3.5, 3.0, 0.0), noise=0.0)
    hit_one = [o for o in (one.execute(cmd(k)) for k in range(5)) if o.contacts]
    hit_two = [o for o in (two.execute(cmd(k)) for k in range(5)) if o.contacts]
    assert not hit_one and one.collisions > 0
    assert hit_two and two.collisions == 0
    c = hit_two[0].contacts[0]
    assert c.side == "left" and post.distance(shapely.Point(se2.apply(hit_two[0].true_pose, c.point_body_m))) < 1e-9


def test_contact_present_at_the_start_does_not_stop_a_cycle_backing_away(lib):
    wall = shapely.box(5.0, 0.0, 5.3, 6.0)
    bot = SimulatedRobot(vector_map([wall]), lib, np.random.default_rng(0), (4.25, 3.0, 0.0), noise=0.0)
    back = bot.execute(cmd(0, 0.0, "backward"))
    assert back.completed and not back.contacts
    assert back.true_pose[0] == pytest.approx(3.95)


def test_body_collision_is_counted_not_prevented(lib):
    post = shapely.box(4.0, 3.02, 4.1, 3.08)  # small: under the body (y 3.0 - 3.2), beside the antenna's line (y 3.1)
    bot = SimulatedRobot(vector_map([post]), lib, np.random.default_rng(0), (3.0, 3.1, 0.0), noise=0.0,
                         antenna_angles_rad=(0.0,))
    for k in range(6):
        bot.execute(cmd(k))
    assert bot.collisions > 0
    # independent check of the recorded poses: the body rectangle overlaps the post there
    for p in bot.collision_poses:
        rect = shapely.affinity.affine_transform(bot.body, [math.cos(p[2]), -math.sin(p[2]), math.sin(p[2]),
                                                            math.cos(p[2]), p[0], p[1]])
        assert rect.intersects(post)


def test_no_tracker_reports_no_pose(lib):
    bot = SimulatedRobot(vector_map([]), lib, np.random.default_rng(0), (2.0, 3.0, 0.0), tracker=False)
    o = bot.execute(cmd(0))
    assert o.pose is None and o.pose_sigma is None and o.true_pose is not None
