"""The robot registry (arcnav.robot.registry): one spec per robot kind, and no string dispatch outside it."""
from __future__ import annotations

import pytest
from source_scan import matching_lines, package_files

from arcnav.errors import InputError
from arcnav.robot.registry import RobotOptions, robot_names, robot_spec, robot_specs, simulated_robot_names


def test_every_robot_kind_has_one_spec_and_the_default_comes_first():
    names = robot_names()
    assert names[0] == "sim" and set(names) == {"sim", "mujoco", "dynamixel"} and len(set(names)) == len(names)
    assert set(simulated_robot_names()) == {"sim", "mujoco"}
    with pytest.raises(InputError, match="unknown robot 'wheelie'.*sim, dynamixel, mujoco"):
        robot_spec("wheelie")


def test_a_robot_refuses_the_options_of_another_naming_the_flags():
    robot_spec("sim").check(RobotOptions(noise=2.0, turn_scale=1.1))
    robot_spec("mujoco").check(RobotOptions(terrain="carpet", servo_map="x.yaml"))
    with pytest.raises(InputError, match="--terrain is for --robot mujoco"):
        robot_spec("sim").check(RobotOptions(terrain="carpet"))
    with pytest.raises(InputError, match="--port is for --robot dynamixel"):
        robot_spec("mujoco").check(RobotOptions(port="/dev/ttyUSB0"))
    with pytest.raises(InputError, match="--servo-map is for --robot dynamixel or mujoco"):
        robot_spec("sim").check(RobotOptions(servo_map="x.yaml"))


def test_the_log_header_of_each_robot():
    o = RobotOptions(seed=3, noise=0.5)
    assert robot_spec("sim").header(None, "m.yaml", o) == {
        "robot": "sim", "world": "m.yaml",
        "sim": {"seed": 3, "noise": 0.5, "turn_scale": 1.0, "drift_m_per_cycle": 0.0, "tracker": True}}
    assert robot_spec("dynamixel").header(None, "m.yaml", RobotOptions()) == {"robot": "dynamixel", "world": None,
                                                                                 "sim": None}
    h = robot_spec("mujoco").header("w.yaml", "m.yaml", RobotOptions(terrain="carpet"))
    assert h["world"] == "w.yaml" and h["sim"]["plant"] == "mujoco" and h["sim"]["terrain"] == "carpet"


def test_a_dynamixel_robot_without_its_port_is_bad_input():
    with pytest.raises(InputError, match="--port DEV and --servo-map FILE"):
        robot_spec("dynamixel").open(None, None, (0.0, 0.0, 0.0), RobotOptions())


def test_no_robot_kind_is_chosen_by_string_outside_the_registry():
    """The CLI, eval and the ROS nodes pick robots through the registry (the ROS executor's ``topic`` robot,
    gait commands to a driver node, is its own)."""
    kind = r"""["'](sim|mujoco|dynamixel)["']"""
    hits = matching_lines(rf"[=!]=\s*{kind}|{kind}\s*(not\s+)?in\b", package_files(), {"arcnav/robot/registry.py"},
                          code_only=False)
    assert hits == []
    assert all(s.summary for s in robot_specs())
