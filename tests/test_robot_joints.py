"""Joint targets against the GM model: the body shape the simulation integrates, mirror, backward, straight."""
from __future__ import annotations

import math

import numpy as np
import pytest

from arcnav.gm.body import body_shape
from arcnav.gm.chain import kinematics
from arcnav.gm.robot import Gait, default_gait, get_robot
from arcnav.gm.shape import shape_bases, three_wave_path
from arcnav.primitives.library import default_library_path, load_library
from arcnav.robot.joints import GaitModel, joint_names, joint_targets

ROBOT = get_robot("robophysical")
GAIT = default_gait(ROBOT)
PH = np.arange(64) / 64.0


@pytest.mark.parametrize("a3_deg,k1,direction", [(20.0, 0.0, "forward"), (-35.0, 0.4, "forward"),
                                                 (12.5, 0.2, "backward"), (0.0, 0.0, "backward")])
def test_yaw_and_legs_are_the_gm_body(a3_deg, k1, direction):
    jt = joint_targets(ROBOT, GAIT, a3_deg, k1, direction, PH, lift_rad=0.3)
    # oracle 1: the segment headings of the GM body (its chain) differ by the yaw angles
    body = body_shape(ROBOT, GAIT, a3_deg, k1, direction, 2 * np.pi * PH)
    np.testing.assert_allclose(jt.yaw_rad, np.diff(body.seg_headings, axis=1), atol=1e-12)
    np.testing.assert_array_equal(jt.stance, body.stance)
    # oracle 2: the shoulder angles the GM kinematics puts the feet at
    w, _ = three_wave_path(GAIT, math.radians(a3_deg), direction, 2 * np.pi * PH)
    kin = kinematics(ROBOT, GAIT, shape_bases(ROBOT.n_segments, GAIT.k0, k1), w)
    np.testing.assert_allclose(jt.shoulder_rad, kin.shoulder_rad, atol=1e-12)
    # stepping: down in stance, up (0 < lift <= 0.3) in swing
    assert np.all(jt.step_rad[jt.stance] == 0.0)
    assert np.all((jt.step_rad[~jt.stance] >= 0) & (jt.step_rad[~jt.stance] <= 0.3 + 1e-12))
    assert jt.step_rad.max() > 0.29
    assert np.all(jt.pitch_rad == 0.0)


def test_mirror_gait():
    a = joint_targets(ROBOT, GAIT, 30.0, 0.2, "forward", PH)
    b = joint_targets(ROBOT, GAIT, -30.0, 0.2, "forward", PH)
    np.testing.assert_allclose(b.yaw_rad, -a.yaw_rad, atol=1e-12)
    # antiphase legs: the mirror gait's left leg does what the right leg did
    np.testing.assert_allclose(b.shoulder_rad[..., 0], a.shoulder_rad[..., 1], atol=1e-9)
    np.testing.assert_allclose(b.shoulder_rad[..., 1], a.shoulder_rad[..., 0], atol=1e-9)


def _joint_phase(yaw):
    """Phase of each joint's fundamental over the cycle (FFT), rad."""
    return np.angle(np.fft.rfft(yaw, axis=0)[1])


def test_backward_reverses_the_travelling_wave():
    fwd = joint_targets(ROBOT, GAIT, 0.0, 0.0, "forward", PH).yaw_rad
    bwd = joint_targets(ROBOT, GAIT, 0.0, 0.0, "backward", PH).yaw_rad
    lag_f = np.angle(np.exp(1j * np.diff(_joint_phase(fwd))))
    lag_b = np.angle(np.exp(1j * np.diff(_joint_phase(bwd))))
    expected = 2 * np.pi * GAIT.k0 / ROBOT.n_segments   # the body wave's phase step per joint
    np.testing.assert_allclose(np.abs(lag_f), expected, atol=1e-9)
    np.testing.assert_allclose(lag_b, -lag_f, atol=1e-9)


def test_zero_a3_is_the_straight_gait():
    straight = [joint_targets(ROBOT, GAIT, 0.0, k1, "forward", PH).yaw_rad for k1 in (0.0, 0.2, 0.4)]
    for y in straight[1:]:
        np.testing.assert_allclose(y, straight[0], atol=1e-12)
    # no turning wave: each joint's yaw averages to zero over the cycle
    np.testing.assert_allclose(straight[0].mean(axis=0), 0.0, atol=1e-12)
    turning = joint_targets(ROBOT, GAIT, 30.0, 0.0, "forward", PH).yaw_rad
    assert np.all(np.abs(turning.mean(axis=0)) > math.radians(5))


def test_periodic_and_vectorised():
    jt0 = joint_targets(ROBOT, GAIT, 17.0, 0.2, "forward", np.array([0.0, 0.3]))
    jt1 = joint_targets(ROBOT, GAIT, 17.0, 0.2, "forward", np.array([1.0, 1.3]))
    np.testing.assert_allclose(jt1.yaw_rad, jt0.yaw_rad, atol=1e-12)
    np.testing.assert_allclose(jt1.shoulder_rad, jt0.shoulder_rad, atol=1e-9)
    single = joint_targets(ROBOT, GAIT, 17.0, 0.2, "forward", 0.3)
    np.testing.assert_allclose(single.yaw_rad[0], jt0.yaw_rad[1])


def test_by_name_covers_the_joint_names_and_library_model():
    lib = load_library(default_library_path())
    model = GaitModel.from_library(lib, lift_rad=0.2)
    assert model.robot.n_segments == lib.robot["n_segments"]
    assert model.gait.period_s == lib.period_s
    names = model.targets(10.0, 0.0, "forward", PH).by_name()
    assert set(names) == set(joint_names(model.robot.n_segments))
    assert len(joint_names(5)) == 4 + 4 + 10 + 10
    assert len(joint_names(5, pitch=False)) == 24
    # a library built with another gait: the model follows the library, not the defaults
    assert isinstance(model.gait, Gait)
    assert model.gait.turning_profile.kind == lib.gait["turning_profile"]
