"""Servo-map files: the shipped map, every validation error as one line naming the file, ticks <-> radians."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from arcnav.errors import InputError
from arcnav.primitives.library import default_library_path, load_library
from arcnav.robot.joints import joint_names
from arcnav.robot.servomap import Servo, load_servo_map

REPO = Path(__file__).resolve().parents[1]
SHIPPED = REPO / "robots" / "robophysical.servos.yaml"


def _doc() -> dict:
    return yaml.safe_load(SHIPPED.read_text())


def test_shipped_map_drives_the_shipped_library():
    smap = load_servo_map(SHIPPED)
    lib = load_library(default_library_path())
    smap.check_robot(lib.robot["n_segments"])
    assert [s.name for s in smap.gait_servos] == list(joint_names(5))
    assert len(smap.gait_servos) == 28 and smap.antenna is not None
    assert len(set(smap.ids)) == len(smap.ids) == 29
    assert {s.model for s in smap.servos if s.name.startswith(("yaw", "pitch"))} == {"2XL430"}
    assert {s.model for s in smap.servos if s.name.startswith(("shoulder", "step"))} == {"XL430"}
    assert smap.control_rate_hz > 0 and smap.baud_rate == 1000000


def _write(tmp_path, doc) -> Path:
    p = tmp_path / "bad.servos.yaml"
    p.write_text(yaml.safe_dump(doc))
    return p


def _joint(doc, name):
    return next(j for j in doc["joints"] if j["name"] == name)


def _dup_id(d):
    _joint(d, "yaw_2")["id"] = _joint(d, "yaw_1")["id"]


def _drop(name):
    def f(d):
        d["joints"] = [j for j in d["joints"] if j["name"] != name]
    return f


def _set(name, key, value):
    def f(d):
        _joint(d, name)[key] = value
    return f


CASES = [
    (_dup_id, "duplicate servo ID 1"),
    (_drop("shoulder_R3"), "missing joint(s) for a 5-segment robot: shoulder_R3"),
    (_drop("pitch_2"), "missing joint(s) for a 5-segment robot: pitch_2"),
    (_set("yaw_3", "min_ticks", 3500), "min_ticks (3500) must be below max_ticks"),
    (_set("yaw_3", "zero_ticks", 100), "zero_ticks (100) must lie within"),
    (_set("yaw_3", "max_ticks", 5000), "max_ticks must be in [0, 4095]"),
    (_set("yaw_3", "sign", 2), "sign must be 1 or -1"),
    (_set("yaw_3", "model", "MX28"), "model must be one of"),
    (_set("yaw_3", "id", 300), "id must be in [0, 252]"),
    (_set("yaw_3", "torque", 1), "unknown key(s) torque"),
    (_set("step_L0", "length_m", 0.1), "unknown key(s) length_m"),
    (_set("yaw_3", "name", "yaw_9"), "yaw_9 do not exist on a 5-segment robot"),
    (_set("yaw_3", "name", "tail"), "bad joint name 'tail'"),
    (_set("antenna", "stop_force_n", 0.1), "stop_force_n (0.1) must be at least contact_force_n"),
    (lambda d: d.update(speed=3), "unknown key(s) speed"),
    (lambda d: d.update(version=2), "unsupported servo-map version 2"),
    (lambda d: d.update(format="other"), "'format' must be 'arcnav.servomap'"),
    (lambda d: d["port"].update(protocol=1.0), "must be 2.0"),
    (lambda d: d["port"].update(baud_rate=12345), "'port.baud_rate' must be one of"),
    (lambda d: d.update(control_rate_hz=0), "'control_rate_hz' must be positive"),
    (lambda d: d.pop("joints"), "'joints' must be a non-empty list"),
]


@pytest.mark.parametrize("edit,message", CASES, ids=[c[1][:40] for c in CASES])
def test_bad_maps_are_one_line_errors_naming_the_file(tmp_path, edit, message):
    doc = _doc()
    edit(doc)
    path = _write(tmp_path, doc)
    with pytest.raises(InputError) as exc:
        load_servo_map(path)
    text = str(exc.value)
    assert "\n" not in text
    assert text.startswith(str(path) + ": ")
    assert message in text, text


def test_unreadable_files(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        load_servo_map(tmp_path / "missing.yaml")
    p = tmp_path / "x.yaml"
    p.write_text("joints: [\n")
    with pytest.raises(InputError, match="not valid YAML"):
        load_servo_map(p)
    p.write_text("- 1\n- 2\n")
    with pytest.raises(InputError, match="must be a mapping"):
        load_servo_map(p)


def test_wrong_robot_is_an_error():
    smap = load_servo_map(SHIPPED)
    with pytest.raises(InputError, match="servo map is for 5 segments, the library's robot has 7"):
        smap.check_robot(7)


def test_ticks_round_trip_and_clamping():
    s = Servo("yaw_1", 1, "XL430", -1, 2000, 1000, 3000)
    rng = np.random.default_rng(0)
    for a in rng.uniform(-1.5, 1.5, 50):
        t, clamped = s.to_ticks(a)
        assert not clamped
        assert abs(s.to_rad(t) - a) <= math.pi / 4096 + 1e-12   # half a tick
    assert s.to_ticks(0.0) == (2000, False)
    assert s.to_ticks(math.pi / 4) == (2000 - 512, False)       # sign -1: a positive angle lowers the ticks
    assert s.to_ticks(math.pi) == (1000, True)
    assert s.to_ticks(-math.pi) == (3000, True)
    smap = load_servo_map(SHIPPED)
    servos = smap.gait_servos
    angles = np.zeros((3, len(servos)))
    angles[1, 0] = 10.0   # far beyond yaw_1's limits
    angles[2, :] = -10.0
    ticks, n_clamped = smap.ticks_array(angles, servos)
    assert n_clamped == 1 + len(servos)
    assert ticks[0].tolist() == [s.zero_ticks for s in servos]
    assert ticks[1, 0] == servos[0].max_ticks
    one = smap.to_ticks({"yaw_1": 0.1, "shoulder_R0": 0.1})
    assert one[1] == 0
    assert one[0][smap.by_name("shoulder_R0").id] == 2048 - round(0.1 * 4096 / (2 * math.pi))
    back = smap.to_rad(one[0])
    assert abs(back["yaw_1"] - 0.1) < 1e-3 and abs(back["shoulder_R0"] - 0.1) < 1e-3
