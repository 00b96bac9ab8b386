"""Physics files, the generated MJCF and its conventions, checked against the GM chain (an independent oracle)."""
from __future__ import annotations

import math
import textwrap

import mujoco
import numpy as np
import pytest
from sim_helpers import DT_S, REPO, gm_library

from arcnav.cli.main import run as cli
from arcnav.errors import InputError
from arcnav.gm.chain import kinematics
from arcnav.gm.robot import ROBOTS, default_gait, robot_from_dict
from arcnav.gm.shape import shape_bases, three_wave_path
from arcnav.robot.joints import joint_targets
from arcnav.sim.physics import load_physics, physics_path_for
from arcnav.sim.robot import build_plant

PHYS = REPO / "robots" / "robophysical.physics.yaml"


@pytest.mark.parametrize("robot", ["robophysical", "major_tom"])
def test_shipped_physics_files_load_and_state_their_sources(robot):
    spec = load_physics(physics_path_for(robot))
    assert spec.robot == robot
    assert spec.contact.cone == "elliptic"
    assert {"carpet", "linoleum", "dirt", "leaves", "rugose"} <= set(spec.terrains)
    assert spec.terrains["rugose"].heightfield is not None
    assumed = spec.assumed()
    assert assumed and all(v.lower().startswith("assumed") for v in assumed.values())
    assert spec.source_of("terrains.presets.carpet.friction").startswith("assumed")


@pytest.mark.parametrize("robot", ["robophysical", "major_tom"])
def test_both_robots_compile_with_their_masses(robot):
    from arcnav.primitives.library import load_library

    lib = load_library(REPO / "primitives" / f"{robot}.gm-sim.json")
    plant, bus = build_plant(lib, load_physics(physics_path_for(robot)), timestep_s=DT_S)
    assert math.isclose(float(np.sum(plant.model.body_mass)), ROBOTS[robot].mass_kg, rel_tol=1e-9)
    assert plant.model.nu == len(bus.ids) == 29     # 4 yaw, 4 pitch, 10 shoulder, 10 step, 1 antenna
    assert plant.model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC


def _write(tmp_path, text: str, name: str = "bad.physics.yaml"):
    p = tmp_path / name
    p.write_text(textwrap.dedent(text), encoding="utf-8")
    return p


def _shipped_text() -> str:
    return PHYS.read_text(encoding="utf-8")


@pytest.mark.parametrize("edit, message", [
    (lambda s: s.replace("format: arcnav.physics", "format: nope"), "'format' must be"),
    (lambda s: s.replace("  shin_length_m: 0.06 ", "  shin_length_m: -0.06 "), "'body.shin_length_m' must be positive"),
    (lambda s: s.replace("  cone: elliptic", "  cone: round"), "'contact.cone' must be elliptic or pyramidal"),
    (lambda s: s.replace("  body.shin_length_m: assumed", "  body.shin_X: assumed"), "'body.shin_length_m' has no entry"),
    (lambda s: s.replace("overload:\n  time_s: 2.0", "overload:\n  time_s: 2.0\n  extra: 1"), "unknown key(s) extra"),
    (lambda s: s.replace("default: carpet", "default: mud"), "'terrains.default' 'mud' is not a preset"),
    (lambda s: s + "\n  : [\n", "not valid YAML"),
])
def test_malformed_physics_files_name_the_file_and_the_problem(tmp_path, edit, message):
    p = _write(tmp_path, "")
    p.write_text(edit(_shipped_text()), encoding="utf-8")
    with pytest.raises(InputError) as e:
        load_physics(p)
    assert str(p) in str(e.value) and message in str(e.value)


def test_cli_bad_input_is_exit_2_and_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.physics.yaml"
    bad.write_text(_shipped_text().replace("  timestep_s: 0.002", "  timestep_s: zero"), encoding="utf-8")
    out = tmp_path / "t.csv"
    cases = [
        (["sim", "experiment", "--physics", str(bad), "--out", str(out)], str(bad)),
        (["sim", "experiment", "--terrain", "mud", "--out", str(out)], "unknown terrain 'mud'"),
        (["sim", "experiment", "--a3", "5,x", "--out", str(out)], "--a3"),
        (["sim", "info", "--robot", "ghost"], "robot 'ghost' has no physics file"),
    ]
    robot_file = tmp_path / "myrobot.yaml"
    robot_file.write_text("name: myrobot\nn_segments: 5\nsegment_length_m: 0.2\nsegment_width_m: 0.1\n"
                          "hip_width_m: 0.1\nleg_length_m: 0.1\n", encoding="utf-8")
    cases.append((["sim", "experiment", "--robot", str(robot_file), "--out", str(out)], f"{robot_file}: has no physics file"))
    for argv, needle in cases:
        assert cli(argv) == 2, argv
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and needle in err[0], (argv, err)
        assert not out.exists()


def test_joint_conventions_and_feet_match_the_gm_chain():
    """Set the plant's joints to a GM shape; its segments and feet (body frame) are the GM chain's."""
    lib = gm_library()
    robot = robot_from_dict(lib.robot)
    gait = default_gait(robot)
    plant, bus = build_plant(lib, load_physics(PHYS), timestep_s=DT_S)
    phase = 0.37
    t = joint_targets(robot, gait, 12.0, 0.2, "forward", np.array([phase])).by_name()
    angles = {k: float(v[0]) for k, v in t.items() if not k.startswith("step_")}  # feet on the ground plane
    plant.reset((0.4, -0.2, 0.7), angles, settle_s=0.0)
    w, _ = three_wave_path(gait, math.radians(12.0), "forward", np.array([2 * math.pi * phase]))
    kin = kinematics(robot, gait, shape_bases(robot.n_segments, gait.k0, 0.2), w)
    pose = np.array(plant.body_pose())
    assert np.allclose(pose, [0.4, -0.2, 0.7], atol=1e-9)
    seg = plant.segment_frames()
    from arcnav import se2

    seg_b = se2.relative(pose, seg)
    assert np.allclose(seg_b[:, :2], kin.seg_centers[0], atol=1e-9)
    assert np.allclose(seg_b[:, 2], kin.seg_headings[0], atol=1e-9)
    feet = np.array([plant.data.geom_xpos[g, :2] for g in plant.foot_geoms])  # geom order: L0, R0, L1, ...
    feet_b = se2.apply(se2.inverse(pose), feet).reshape(robot.n_segments, 2, 2)
    assert np.allclose(feet_b, kin.feet[0], atol=1e-9)


def test_a_positive_step_angle_lifts_the_foot_and_yaw_turns_ccw():
    lib = gm_library()
    plant, _ = build_plant(lib, load_physics(PHYS), timestep_s=DT_S)
    plant.reset((0, 0, 0), {"step_L2": 0.4, "step_R2": 0.4, "yaw_1": 0.3}, settle_s=0.0)
    z = {n: plant.data.geom_xpos[mujoco.mj_name2id(plant.model, mujoco.mjtObj.mjOBJ_GEOM, n), 2]
         for n in ("foot_L2", "foot_R2", "foot_L1")}
    assert z["foot_L2"] > z["foot_L1"] + 0.04 and z["foot_R2"] > z["foot_L1"] + 0.04
    seg = plant.segment_frames()
    assert math.isclose(seg[1, 2] - seg[0, 2], 0.3, abs_tol=1e-9)   # segment 2 is CCW of segment 1
