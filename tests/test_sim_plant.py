"""The plant walks as physics says: straight, mirrors, the half-cycle symmetry, heading invariance, wiring, seeds."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
from sim_helpers import DT_S, deg, gm_library, library_with_profile, walk

from arcnav.execution.robot_interface import CycleCommand
from arcnav.robot.servomap import load_servo_map
from arcnav.sim import open_mujoco_robot
from arcnav.sim.physics import load_physics, physics_path_for
from arcnav.sim.robot import gait_shape


def _bot(lib=None, a3=0.0, **kw):
    """The robot standing in the phase-0 shape of the A3 cycle it will walk (no start transient)."""
    lib = lib or gm_library()
    kw.setdefault("timestep_s", DT_S)
    kw.setdefault("start_pose", (0.0, 0.0, 0.0))
    kw.setdefault("start_shape", gait_shape(lib, CycleCommand(0, a3, 0.0, "forward"), math.radians(25.0)))
    return open_mujoco_robot(lib, tracker=False, contact_source=None, **kw)


def _primitive(lib, a3):
    return next(p for p in lib.primitives if abs(p.a3_deg - a3) < 1e-9 and p.k1 == 0 and p.direction == "forward")


def test_straight_gait_goes_straight_and_forward_as_the_gm_says():
    _, rel = walk(_bot(), 0.0, 3)
    steady = rel[1:]                                      # the first cycle blends in from standing
    assert np.all(np.abs(np.degrees(steady[:, 2])) < 0.5), np.degrees(steady[:, 2])
    gm = _primitive(gm_library(), 0.0).dx_m
    assert np.all(np.abs(steady[:, 0] / gm - 1.0) < 0.25), steady[:, 0] / gm


def _gm_mirror_bot(a3):
    """The robot running the GM model's own mirror gait for A3 < 0 (phase 0 half a body wave away)."""
    from arcnav.robot.joints import GaitModel  # noqa: PLC0415

    lib = gm_library()
    model = GaitModel.from_library(lib, lift_rad=math.radians(25.0), continuous_mirror=False)
    by = model.targets(a3, 0.0, "forward", np.array([0.0])).by_name()
    return _bot(a3=a3, start_shape={k: float(v[0]) for k, v in by.items()}, continuous_mirror=False)


def test_plus_and_minus_a3_are_mirrors():
    _, a = walk(_bot(a3=15.0), 15.0, 3)
    _, b = walk(_gm_mirror_bot(-15.0), -15.0, 3)
    assert abs(deg(a[-1, 2])) > 1.0                                   # it turns ...
    assert np.allclose(a[1:, 2], -b[1:, 2], atol=np.radians(0.05))     # ... and the mirror turns the other way
    assert np.allclose(a[1:, 1], -b[1:, 1], atol=2e-3)
    assert np.allclose(a[1:, 0], b[1:, 0], atol=2e-3)


def test_the_robots_mirror_gait_half_a_cycle_later_turns_as_the_mirror():
    """DynamixelRobot runs A3 < 0 half a cycle later (arcnav.robot.joints): the same periodic gait, so the same
    heading change per cycle (the mean over the measured cycles; single cycles are cut at another phase)."""
    _, a = walk(_bot(a3=15.0), 15.0, 4)
    _, b = walk(_bot(a3=-15.0), -15.0, 4)
    assert abs(deg(a[1:, 2].mean() + b[1:, 2].mean())) < 0.15, (np.degrees(a[1:, 2]), np.degrees(b[1:, 2]))


def test_a3_sin_phi_does_not_turn():
    lib = library_with_profile("sin")
    _, rel = walk(_bot(lib, a3=20.0), 20.0, 4)
    turn = np.degrees(rel[1:, 2])   # a settling cycle, then 3 measured ones (the experiment protocol)
    # the heading change per cycle (their mean) is nil; single cycles jitter by up to ~0.2 deg at the
    # tests' coarse 4 ms step (contact chatter: within 0.07 deg at the physics file's 2 ms)
    assert abs(turn.mean()) < 0.1, turn
    assert np.all(np.abs(turn) < 0.3), turn


HEADINGS = (0.0, 0.39, 0.785)


def test_straight_gait_is_straight_at_every_world_heading():
    turns = [deg(walk(_bot(start_pose=(0.0, 0.0, h)), 0.0, 2)[1][1, 2]) for h in HEADINGS]
    assert max(abs(t) for t in turns) < 0.5, turns
    assert max(turns) - min(turns) < 0.05, turns       # the elliptic cone is isotropic


def test_the_pyramidal_cone_would_fail_that_test():
    """The study's pitfall 1, so the heading test above is one that can fail."""
    spec = load_physics(physics_path_for("robophysical"))
    pyr = dataclasses.replace(spec, contact=dataclasses.replace(spec.contact, cone="pyramidal"))
    turns = [deg(walk(_bot(physics=pyr, start_pose=(0.0, 0.0, h)), 0.0, 2)[1][1, 2]) for h in HEADINGS]
    assert max(turns) - min(turns) > 2.0, turns


def test_a_flipped_sign_in_the_servo_map_makes_the_walk_wrong():
    good = load_servo_map(physics_path_for("robophysical").parent / "robophysical.servos.yaml")
    servos = tuple(dataclasses.replace(s, sign=-s.sign) if s.name == "shoulder_L2" else s for s in good.servos)
    wrong = dataclasses.replace(good, servos=servos)
    _, ok = walk(_bot(), 0.0, 2)
    _, bad = walk(_bot(servo_map=wrong), 0.0, 2)       # the robot's software has the wrong sign; the wiring is right
    off = np.abs(bad[1] - ok[1])
    assert off[0] > 0.02 or deg(off[2]) > 1.0, off   # one leg rowing backwards: measurably not the same walk


def test_a_seed_makes_a_walk_repeatable():
    a, _ = walk(_bot(seed=4, terrain="rugose", a3=8.0), 8.0, 2)
    b, _ = walk(_bot(seed=4, terrain="rugose", a3=8.0), 8.0, 2)
    c, _ = walk(_bot(seed=5, terrain="rugose", a3=8.0), 8.0, 2)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)                   # another seed, another rough ground
