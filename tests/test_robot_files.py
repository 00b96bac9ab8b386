"""Robot files (robots/<name>.robot.yaml, arcnav.robot v1) and the library's typed robot."""
from __future__ import annotations

import pytest

from arcnav.errors import InputError
from arcnav.gm.robot import ROBOTS, ROBOTS_DIR, default_gait, get_robot, read_robot_file, shipped_robot_files
from arcnav.primitives.library import default_library_path, load_library
from arcnav.sim.physics import load_physics, physics_path_for


def test_each_shipped_robot_is_a_robot_file_beside_its_physics_and_servo_files():
    files = shipped_robot_files()
    assert set(files) == {"robophysical", "major_tom"} == set(ROBOTS)
    for name, rf in files.items():
        assert rf.source == ROBOTS_DIR / f"{name}.robot.yaml"
        assert rf.robot == ROBOTS[name] == get_robot(name)
        assert rf.physics_path is not None and rf.physics_path.exists() and rf.physics_path == physics_path_for(name)
        assert rf.servo_map_path is not None and rf.servo_map_path.exists()
        assert rf.physics_path.parent == rf.source.parent == rf.servo_map_path.parent
        assert load_physics(rf.physics_path).robot == name
        assert default_gait(name).period_s == rf.default_gait["period_s"]
    # the paper's lengths: about 1.2 m and 1.8 m, five segments each
    assert ROBOTS["robophysical"].body_length_m == pytest.approx(1.2)
    assert ROBOTS["major_tom"].body_length_m == pytest.approx(1.8) and ROBOTS["major_tom"].mass_kg == 10.0


@pytest.mark.parametrize("edit,words", [
    (lambda t: t.replace("format: arcnav.robot", "format: arcnav.robots"), "not an arcnav.robot v1 file"),
    (lambda t: t + "colour: red\n", "unknown key(s) colour"),
    (lambda t: t.replace("segment_length_m: 0.24", "segment_length_m: -0.24"), "segment_length_m"),
    (lambda t: t.replace("n_segments: 5", "n_segments: five"), "'n_segments' must be a number"),
    (lambda t: t.replace("period_s: 4.0", "period_s: 0"), "'default_gait.period_s' must be positive"),
])
def test_a_bad_robot_file_is_one_line_naming_it(tmp_path, edit, words):
    text = (ROBOTS_DIR / "robophysical.robot.yaml").read_text()
    p = tmp_path / "mine.robot.yaml"
    p.write_text(edit(text))
    with pytest.raises(InputError) as exc:
        read_robot_file(p)
    msg = exc.value.one_line()
    assert str(p) in msg and words in msg and "\n" not in msg


def test_the_library_holds_its_robot_typed_and_parsed_once():
    lib = load_library(default_library_path("robophysical", calibrated=False))
    assert lib.has_morphology and lib.robot_name == "robophysical"
    assert lib.robot_model is lib.robot_model            # parsed once
    assert lib.robot_model == get_robot("robophysical")  # the robot file's robot, through the library file


def test_a_bulk_only_robot_has_no_morphology():
    from planning_fixtures import small_library

    lib = small_library()
    bulk = {k: lib.robot[k] for k in ("name", "n_segments", "segment_length_m", "body_length_m", "body_width_m")}
    from arcnav.primitives.library import PrimitiveLibrary

    b = PrimitiveLibrary(robot=bulk, gait=dict(lib.gait), provenance=dict(lib.provenance), primitives=lib.primitives)
    assert not b.has_morphology
    with pytest.raises(InputError, match="hip_width_m"):
        b.robot_model   # noqa: B018
