"""The plant's servo bus: the ServoBus contract, ticks through the wiring, loads, torque, latched faults, antennae."""
from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from sim_helpers import DT_S, gm_library

from arcnav import se2
from arcnav.execution.robot_interface import CycleCommand
from arcnav.maps.arcnav_yaml import read_arcnav_map
from arcnav.robot.bus import ServoBus
from arcnav.sim import open_mujoco_robot
from arcnav.sim.physics import load_physics, physics_path_for
from arcnav.sim.robot import build_plant
from arcnav.sim.servos import ERROR_OVERHEATING


@pytest.fixture()
def plant_bus():
    plant, bus = build_plant(gm_library(), load_physics(physics_path_for("robophysical")), timestep_s=DT_S)
    plant.reset((0.0, 0.0, 0.0), None, hold=bus.hold_present)
    return plant, bus


def test_it_is_a_servo_bus(plant_bus):
    _, bus = plant_bus
    assert isinstance(bus, ServoBus)
    models = bus.ping_all()
    assert set(models) == set(bus.ids) and set(models.values()) <= {1060, 1090}


def test_goal_ticks_go_through_the_wiring_and_its_limits(plant_bus):
    plant, bus = plant_bus
    sm = bus.wiring
    yaw2, sh_r1 = sm.by_name("yaw_2"), sm.by_name("shoulder_R1")
    goals = bus.read_present_ticks()
    goals[yaw2.id] = yaw2.to_ticks(0.2)[0]
    goals[sh_r1.id] = sh_r1.to_ticks(-0.3)[0]       # a right shoulder: sign -1 in the wiring
    bus.write_goal_ticks(goals)
    plant.advance_to(plant.time_s + 1.0)
    assert plant.joint_angle("yaw_2") == pytest.approx(0.2, abs=math.radians(1.0))
    assert plant.joint_angle("shoulder_R1") == pytest.approx(-0.3, abs=math.radians(1.0))
    assert abs(sm.by_name("yaw_2").to_rad(bus.read_present_tick(yaw2.id)) - plant.joint_angle("yaw_2")) < 2 * math.pi / 4096
    bus.write_goal_ticks({yaw2.id: 0})                 # far below its min_ticks: the servo stops at its limit
    plant.advance_to(plant.time_s + 2.0)
    assert abs(bus.read_present_tick(yaw2.id) - yaw2.min_ticks) < 60


def test_force_is_limited_to_the_stall_torque_and_torque_off_is_limp(plant_bus):
    plant, bus = plant_bus
    sm = bus.wiring
    stall = {s.id: plant.physics.servos[s.model].stall_torque_nm for s in sm.all_servos}
    goals = bus.read_present_ticks()
    s = sm.by_name("yaw_2")
    goals[s.id] = s.to_ticks(1.2)[0]                     # a big step: the servo saturates
    bus.write_goal_ticks(goals)
    peak = 0.0
    for _ in range(20):
        plant.advance_to(plant.time_s + 0.02)
        peak = max(peak, abs(plant.data.actuator_force[plant.actuator["yaw_2"]]))
        assert abs(bus.read_load_permille(s.id)) <= 1000
    assert peak <= stall[s.id] * 1.2 + 1e-9 and peak > 0.5 * stall[s.id]
    rep = bus.torque_off_all()
    assert rep.ok and set(rep.confirmed_off) == set(bus.ids)
    assert not any(bus.read_torque_enabled(i) for i in bus.ids)
    plant.advance_to(plant.time_s + 0.05)
    assert bus.read_load_permille(s.id) == 0
    assert np.all(plant.model.actuator_forcerange[:, 1] == 0.0)


def test_a_latched_fault_drops_torque_until_reboot_and_stops_the_robot():
    bot = open_mujoco_robot(gm_library(), timestep_s=DT_S, tracker=False, contact_source=None)
    bus = bot.plant_bus
    sid = bot.servo_map.by_name("yaw_3").id
    bot.execute(CycleCommand(0, 0.0, 0.0, "forward"))
    bus.inject(sid, "overheat")
    assert sid in bus.alerts and bus.read_hardware_error(sid) & ERROR_OVERHEATING
    assert not bus.read_torque_enabled(sid)
    bus.set_torque(True, [sid])
    assert not bus.read_torque_enabled(sid)              # a latched error keeps the torque off
    obs = bot.execute(CycleCommand(1, 0.0, 0.0, "forward"))
    assert not obs.completed and any(f.kind == "hardware_error" and f.servo_id == sid and f.stop for f in obs.faults)
    bus.reboot(sid)
    assert bus.read_hardware_error(sid) == 0 and sid not in bus.alerts


def _post_world(y_m: float):
    return read_arcnav_map("post.yaml", doc={
        "format": "arcnav.map", "version": 1, "bounds": [-2.0, -2.0, 4.0, 2.0], "resolution_m": 0.05,
        "obstacles": {"boxes": [{"centre": [0.85, y_m], "size": [0.1, 0.1], "yaw_deg": 0}]}})


@pytest.mark.parametrize("y_m, side", [(0.12, "left"), (-0.12, "right")])
def test_an_antenna_touching_a_post_stops_the_forward_cycle_on_the_right_side(y_m, side):
    bot = open_mujoco_robot(gm_library(), world=_post_world(y_m), timestep_s=DT_S, tracker=False)
    obs = bot.execute(CycleCommand(0, 0.0, 0.0, "forward"))
    assert not obs.completed and 0.0 < obs.fraction < 1.0
    ant = bot.servo_map.antenna
    assert obs.contacts and all(c.force_n >= ant.contact_force_n for c in obs.contacts)
    # the touch that stopped the cycle is on the post's side; a lighter touch before it may come while the
    # head's swing has the antenna tip across the body axis, so every touched point is checked in the world:
    # near this post (the mirrored one is 0.24 m away)
    assert obs.contacts[-1].side == side
    post = shapely.box(0.8, y_m - 0.05, 0.9, y_m + 0.05)
    for c in obs.contacts:
        assert post.distance(shapely.Point(se2.apply(c.pose_at_contact, c.point_body_m))) < 0.1, c
    assert bot.plant.antenna_contact_samples > 0 and bot.collisions == 0   # the antenna touched, the body did not
