"""Robot and gait data: shipped robots, dict round trips, file loading with one-line errors."""
from __future__ import annotations

import json
import math

import pytest

from arcnav.errors import InputError
from arcnav.gm import (
    ROBOTS,
    Gait,
    TurningProfile,
    default_gait,
    gait_from_dict,
    gait_to_dict,
    get_robot,
    load_gait_file,
    load_robot_file,
    robot_from_dict,
    robot_to_dict,
)


def test_shipped_robots_match_the_seed():
    rp, mt = get_robot("robophysical"), get_robot("major_tom")
    assert rp.n_segments == 5 and mt.n_segments == 5
    assert rp.body_length_m == pytest.approx(1.2)
    assert mt.body_length_m == pytest.approx(1.8)
    assert mt.mass_kg / rp.mass_kg == pytest.approx(5.0)
    assert rp.body_width_m == rp.segment_width_m


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_robot_and_gait_round_trip(name):
    robot = get_robot(name)
    gait = default_gait(robot)
    assert robot_from_dict(json.loads(json.dumps(robot_to_dict(robot)))) == robot
    back = gait_from_dict(json.loads(json.dumps(gait_to_dict(gait))))
    assert back == gait
    assert back.turning_profile == gait.turning_profile


def test_turning_profiles():
    import numpy as np

    phi = np.linspace(0, 2 * np.pi, 7)
    np.testing.assert_allclose(TurningProfile.sin().value(phi), np.sin(phi))
    np.testing.assert_allclose(TurningProfile.sin(math.pi).value(phi), np.sin(phi + math.pi))
    np.testing.assert_allclose(TurningProfile.offset_sin(0.3).value(phi), 0.3 + np.sin(phi))
    np.testing.assert_allclose(TurningProfile.constant(-2.0).value(phi), -2.0)
    f = TurningProfile.from_callable(lambda p: np.cos(p) ** 2, "cos2")
    np.testing.assert_allclose(f.value(phi), np.cos(phi) ** 2)
    np.testing.assert_allclose(f.derivative(phi), -np.sin(2 * phi), atol=1e-8)
    assert default_gait("robophysical").turning_profile.peak() == pytest.approx(1.0)
    with pytest.raises(ValueError):
        gait_to_dict(Gait(turning_profile=f))


@pytest.mark.parametrize("bad,msg", [
    ({"n_segments": 5, "segment_length_m": 0.2, "segment_width_m": 0.1, "hip_width_m": 0.1}, "leg_length_m"),
    ({"n_segments": 5, "segment_length_m": 0.2, "hip_width_m": 0.1, "leg_length_m": 0.1}, "segment_width_m"),
    ({"n_segments": "five", "segment_length_m": 0.2, "segment_width_m": 0.1, "hip_width_m": 0.1, "leg_length_m": 0.1}, "n_segments"),
    ({"n_segments": 1, "segment_length_m": 0.2, "segment_width_m": 0.1, "hip_width_m": 0.1, "leg_length_m": 0.1}, "at least 2"),
    ({"n_segments": 5, "segment_length_m": -0.2, "segment_width_m": 0.1, "hip_width_m": 0.1, "leg_length_m": 0.1}, "positive"),
    ({"n_segments": 5, "segment_length_m": 0.2, "segment_width_m": 0.1, "hip_width_m": 0.1, "leg_length_m": 0.1,
      "body_length_m": 3.0}, "body_length_m"),
])
def test_bad_robot_fields_raise_input_error(bad, msg):
    with pytest.raises(InputError, match=msg) as exc:
        robot_from_dict(bad, source="r.yaml")
    assert "\n" not in str(exc.value) and str(exc.value).startswith("r.yaml")


@pytest.mark.parametrize("bad,msg", [
    ({"leg_template": "tripod"}, "leg_template"),
    ({"duty_factor": 1.5}, "duty_factor"),
    ({"turning_profile": "zigzag"}, "turning_profile"),
    ({"turning_profile": "callable:foo"}, "callable"),
    ({"k0": "one"}, "k0"),
    ({"period_s": -1}, "period_s"),
    ({"poses_per_cycle": 2.5}, "poses_per_cycle"),
])
def test_bad_gait_fields_raise_input_error(bad, msg):
    with pytest.raises(InputError, match=msg):
        gait_from_dict(bad, source="g.yaml")


def test_robot_file_yaml_and_json(tmp_path):
    y = tmp_path / "bot.yaml"
    y.write_text("robot:\n  name: bot\n  n_segments: 6\n  segment_length_m: 0.2\n  segment_width_m: 0.08\n"
                 "  hip_width_m: 0.1\n  leg_length_m: 0.12\ngait:\n  leg_template: inphase\n  duty_factor: 0.6\n")
    robot, gait = load_robot_file(y)
    assert robot.n_segments == 6 and gait.leg_template == "inphase" and gait.duty_factor == 0.6
    j = tmp_path / "bot.json"
    j.write_text(json.dumps(robot_to_dict(robot)))
    robot2, gait2 = load_robot_file(j)
    assert robot2 == robot and gait2 is None
    g = tmp_path / "gait.json"
    g.write_text(json.dumps({"gait": gait_to_dict(default_gait("robophysical"))}))
    assert load_gait_file(g) == default_gait("robophysical")


@pytest.mark.parametrize("text,msg", [
    ("", "empty"), ("robot: [1, 2", "YAML"), ("- a\n- b\n", "mapping"), ("robot:\n  n_segments: 3\n", "missing"),
])
def test_malformed_robot_files(tmp_path, text, msg):
    p = tmp_path / "r.yaml"
    p.write_text(text)
    with pytest.raises(InputError, match=msg) as exc:
        load_robot_file(p)
    assert str(p) in str(exc.value)
    with pytest.raises(InputError, match="no such file"):
        load_robot_file(tmp_path / "missing.yaml")


def test_unknown_robot_name():
    with pytest.raises(InputError, match="unknown robot"):
        get_robot("wall-e")


def test_series_profiles_evaluate_round_trip_and_reject_bad_terms():
    import numpy as np

    from arcnav.gm.robot import symmetric_series_profile

    phi = np.linspace(0, 2 * np.pi, 13)
    p = TurningProfile.series(0.5, ((1, -0.3, 0.0), (2, 0.2, math.pi / 2)))
    np.testing.assert_allclose(p.value(phi), 0.5 - 0.3 * np.sin(phi) + 0.2 * np.cos(2 * phi), atol=1e-12)
    np.testing.assert_allclose(p.derivative(phi), -0.3 * np.cos(phi) - 0.4 * np.sin(2 * phi), atol=1e-12)
    assert "cos(2 phi)" in p.describe()
    g = default_gait("robophysical").with_(turning_profile=p)
    assert gait_from_dict(json.loads(json.dumps(gait_to_dict(g)))) == g
    s = symmetric_series_profile(2.0, -1.0, 0.5)
    assert s.peak() == pytest.approx(1.0, abs=1e-6)
    np.testing.assert_allclose(s.value(np.pi - phi), s.value(phi), atol=1e-12)   # time-reversal symmetric
    with pytest.raises(ValueError, match="harmonic"):
        TurningProfile.series(0.0, ((0, 1.0, 0.0),))
    with pytest.raises(InputError, match="turning_terms"):
        gait_from_dict({"turning_profile": "series", "turning_terms": [[1, "x", 0]]}, source="g.yaml")
