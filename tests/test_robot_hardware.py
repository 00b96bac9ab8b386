"""DynamixelRobot against the emulator over a pty (real SDK), on a manual clock; the UDP tracker feed."""
from __future__ import annotations

import dataclasses
import math
import socket
import time
from pathlib import Path

import numpy as np
import pytest

from arcnav import se2
from arcnav.errors import InputError
from arcnav.execution.robot_interface import CycleCommand, Robot
from arcnav.gm import body_shape
from arcnav.gm.robot import gait_from_dict, robot_from_dict
from arcnav.primitives.library import default_library_path, load_library
from arcnav.robot.clock import ManualClock
from arcnav.robot.dynamixel_bus import DynamixelBus, HardwareError
from arcnav.robot.emulator import DynamixelEmulator
from arcnav.robot.hardware import DynamixelRobot, cycle_pose
from arcnav.robot.joints import joint_targets
from arcnav.robot.servomap import FaultActions, load_servo_map
from arcnav.robot.udp_tracker import UdpTracker

REPO = Path(__file__).resolve().parents[1]
SMAP = dataclasses.replace(load_servo_map(REPO / "robots" / "robophysical.servos.yaml"), control_rate_hz=25.0)
LIB = load_library(default_library_path())
TICK_RAD = 2 * math.pi / 4096
N = int(round(LIB.period_s * 25.0))


class TriggerClock(ManualClock):
    """A manual clock that calls ``action`` once when time reaches ``at_s``."""

    def __init__(self, at_s=math.inf, action=None):
        super().__init__()
        self.at_s, self.action = at_s, action

    def sleep_until(self, t_s):
        super().sleep_until(t_s)
        if self.action is not None and self.now() >= self.at_s - 1e-9:
            self.action()
            self.action = None


@pytest.fixture
def rig(request):
    speed = getattr(request, "param", 3000.0)
    clock = TriggerClock()
    emu = DynamixelEmulator.from_servo_map(SMAP, speed_ticks_per_s=speed, time_source=clock.now).start()
    # retries=6: the emulator is a thread of this process, and on a loaded machine (CI with other jobs) it can
    # miss the SDK's packet timeout now and then; these tests are about the gait, contacts and faults, not that
    bus = DynamixelBus.open(emu.port_name, SMAP.ids, retries=6)
    writes = []
    real = bus.write_goal_ticks

    def recording(goals):
        writes.append(dict(goals))
        real(goals)

    bus.write_goal_ticks = recording
    yield emu, bus, clock, writes
    bus.close()
    emu.stop()


def _expected_ticks(a3, k1, direction, phases):
    """Independent ticks of the gait: joint_targets + each servo's own conversion."""
    robot, gait = robot_from_dict(LIB.robot), gait_from_dict(LIB.gait)
    by_name = joint_targets(robot, gait, a3, k1, direction, phases, SMAP.step_lift_rad).by_name()
    return [{s.id: s.to_ticks(by_name[s.name][k])[0] for s in SMAP.gait_servos} for k in range(len(phases))]


def test_cycles_follow_the_gait(rig):
    emu, bus, clock, writes = rig
    robot = DynamixelRobot(bus, SMAP, LIB, contact_source=None, clock=clock)
    assert isinstance(robot, Robot)
    robot.prepare()
    writes.clear()
    a3 = 12.0
    obs0 = robot.execute(CycleCommand(0, a3, 0.0, "forward"))
    n0 = len(writes)
    obs1 = robot.execute(CycleCommand(1, a3, 0.0, "forward"))
    assert n0 == N and len(writes) == 2 * N
    assert clock.now() == pytest.approx(2 * LIB.period_s)
    # the second cycle (same command, no blend) is exactly the gait, tick i at phase (i + 1) / n
    want = _expected_ticks(a3, 0.0, "forward", np.arange(1, N + 1) / N)
    got = [{i: w[i] for i in want[0]} for w in writes[N:]]
    assert got == want
    assert writes[-1][SMAP.antenna.servo.id] == SMAP.antenna.servo.zero_ticks
    for obs in (obs0, obs1):
        assert obs.completed and obs.fraction == 1.0 and obs.pose is None and obs.faults == ()
    # fast servos reach each goal within the control period; the sync write is not acknowledged, so
    # the emulator may apply it up to one period late: the error is at most one tick's goal change
    rep = robot.reports[-1]
    ids = list(writes[0])
    seq = np.array([[w[i] for i in ids] for w in writes[N:]])
    max_step = np.abs(np.diff(seq, axis=0)).max()
    assert rep.reads == N and rep.tracking_error_rad <= (max_step + 1) * TICK_RAD
    assert max_step * TICK_RAD < math.radians(3.0)
    # dead reckoning: two cycles of the library's displacement
    d, _ = LIB.interpolate(a3, 0.0, "forward")
    np.testing.assert_allclose(robot.estimated_pose, se2.compose(d, d), atol=1e-9)
    robot.close()
    assert not any(emu.torque(i) for i in SMAP.ids)
    robot.close()


WARN_ALL = dataclasses.replace(SMAP, fault_actions=FaultActions(False, False, False, False))


@pytest.mark.parametrize("rig", [30.0], indirect=True)
def test_tracking_error_of_slow_servos_warns_when_configured(rig):
    emu, bus, clock, writes = rig
    robot = DynamixelRobot(bus, WARN_ALL, LIB, contact_source=None, clock=clock, read_every=5)
    robot.prepare()
    writes.clear()
    obs = robot.execute(CycleCommand(0, 20.0, 0.0, "forward"))
    rep = robot.reports[-1]
    assert rep.reads == N // 5 and obs.completed
    # a servo moves at most 30 ticks/s * period from its zero: the error is at least the rest
    end = writes[-1]
    bound = max(abs(end[s.id] - s.zero_ticks) for s in SMAP.gait_servos) - 30.0 * LIB.period_s
    assert bound > 0
    assert rep.tracking_error_rad >= bound * TICK_RAD
    assert rep.worst_joint
    assert bound * TICK_RAD > math.radians(SMAP.limits.max_tracking_error_deg)   # so it is a fault
    (f,) = [f for f in rep.faults if f.kind == "tracking_error"]
    # a warning reports the cycle's worst joint (by the lag-tolerant error), at the end of the cycle
    assert not f.stop and rep.lag_worst_joint in f.message and f.joint == rep.lag_worst_joint
    assert f"{math.degrees(rep.lag_tracking_error_rad):.1f} deg" in f.message
    assert math.radians(SMAP.limits.max_tracking_error_deg) < rep.lag_tracking_error_rad <= rep.tracking_error_rad


@pytest.mark.parametrize("rig", [50.0], indirect=True)
def test_tracking_error_stops_the_cycle_at_once(rig):
    emu, bus, clock, writes = rig
    robot = DynamixelRobot(bus, SMAP, LIB, contact_source=None, clock=clock, read_every=5)
    robot.prepare()
    writes.clear()
    obs = robot.execute(CycleCommand(0, 20.0, 0.0, "forward"))
    rep = robot.reports[-1]
    (f,) = obs.faults
    assert f.kind == "tracking_error" and f.stop and f.joint == rep.lag_worst_joint
    assert not obs.completed and 0 < obs.fraction < 1
    # it stopped at the first read past the limit: nothing was written after it
    assert len(writes) == rep.ticks == 5 * rep.reads
    assert rep.tracking_error_rad > math.radians(SMAP.limits.max_tracking_error_deg)


def test_changed_command_is_blended_not_jumped(rig):
    emu, bus, clock, writes = rig
    robot = DynamixelRobot(bus, SMAP, LIB, contact_source=None, clock=clock, blend_fraction=0.5)
    hi_a3 = LIB.a3_range_deg(0.0, "forward")[1]
    robot.execute(CycleCommand(0, 0.0, 0.0, "forward"))
    _, steady = robot.cycle_targets(CycleCommand(1, 0.0, 0.0, "forward"))
    max_step = np.abs(np.diff(steady, axis=0)).max()
    last = steady[-1]
    _, blended = robot.cycle_targets(CycleCommand(1, hi_a3, 0.0, "forward"))
    robot.blend_fraction = 0.0
    _, jumped = robot.cycle_targets(CycleCommand(1, hi_a3, 0.0, "forward"))
    step_blend = max(np.abs(blended[0] - last).max(), np.abs(np.diff(blended, axis=0)).max())
    step_jump = np.abs(jumped[0] - last).max()
    # a blend (1 - s) old + s new moves per tick at most the gaits' own step plus |ds| |new - old|,
    # with |ds| <= 1.5 / (blend ticks) for the smoothstep
    new_step = np.abs(np.diff(np.vstack([last, jumped]), axis=0))[1:].max()
    bound = max(max_step, new_step) + 1.5 / (0.5 * N) * np.abs(jumped - steady).max()
    assert step_blend <= bound
    # the blend starts on the old gait (the jump starts on the new one, step_jump from it)
    change = np.abs(jumped - steady).max()
    assert np.abs(blended[0] - steady[0]).max() < 0.05 * change
    assert step_jump > 0.5 * np.abs(jumped[0] - steady[0]).max()
    # after the blend window the targets are the new gait's
    np.testing.assert_allclose(blended[N // 2:], jumped[N // 2:], atol=1e-12)


def _names(kind):
    return np.array([s.name.startswith(kind) for s in SMAP.gait_servos])


def test_a3_through_zero_changes_only_the_turning_wave(rig):
    """The mirror gait runs half a cycle later: +A3 -> -A3 keeps the body wave and every leg where they were."""
    emu, bus, clock, writes = rig
    robot = DynamixelRobot(bus, SMAP, LIB, contact_source=None, clock=clock)
    robot.execute(CycleCommand(0, 1.0, 0.0, "forward"))
    _, plus = robot.cycle_targets(CycleCommand(1, 1.0, 0.0, "forward"))
    _, minus = robot.cycle_targets(CycleCommand(1, -1.0, 0.0, "forward"))
    legs = _names("shoulder") | _names("step")
    np.testing.assert_allclose(minus[:, legs], plus[:, legs], atol=1e-12)
    yaw = _names("yaw")
    assert np.abs(minus[:, yaw] - plus[:, yaw]).max() < math.radians(3.0)   # 2 deg of turning wave
    # the GM model's own mirror gait (phase 0 half a body wave away) would swap every leg's stance and swing
    robot.model = dataclasses.replace(robot.model, continuous_mirror=False)
    _, gm_minus = robot.cycle_targets(CycleCommand(1, -1.0, 0.0, "forward"))
    assert np.abs(gm_minus[N // 2:, legs] - plus[N // 2:, legs]).max() > math.radians(20.0)


def test_the_mirror_cycle_is_the_gm_mirror_gait_half_a_cycle_later(rig):
    emu, bus, clock, writes = rig
    robot = DynamixelRobot(bus, SMAP, LIB, contact_source=None, clock=clock)
    robot.execute(CycleCommand(0, -12.0, 0.2, "forward"))
    phases, got = robot.cycle_targets(CycleCommand(1, -12.0, 0.2, "forward"))
    by = joint_targets(robot_from_dict(LIB.robot), gait_from_dict(LIB.gait), -12.0, 0.2, "forward", phases + 0.5,
                       SMAP.step_lift_rad).by_name()
    np.testing.assert_allclose(got, np.stack([by[s.name] for s in SMAP.gait_servos], axis=-1), atol=1e-12)


def test_a_cycle_from_rest_starts_with_the_joints_at_rest(rig):
    """From standing (and on a change of walking direction) the gait's phase ramps up from zero speed."""
    emu, bus, clock, writes = rig
    robot = DynamixelRobot(bus, SMAP, LIB, contact_source=None, clock=clock, blend_fraction=0.5)
    robot.prepare()
    cmd = CycleCommand(0, 16.0, 0.0, "forward")
    _, first = robot.cycle_targets(cmd)
    robot._prev_control = cmd.control
    _, steady = robot.cycle_targets(CycleCommand(1, 16.0, 0.0, "forward"))
    held = np.array([s.to_rad(s.zero_ticks) for s in SMAP.gait_servos])
    # the first target is the held shape, the first steps are far smaller than the gait's, and from the
    # end of the ramp on the cycle is the steady gait in phase
    assert np.abs(first[0] - held).max() < math.radians(1.0)
    gait_step = np.abs(np.diff(steady, axis=0)).max()
    assert np.abs(first[1] - first[0]).max() < 0.3 * gait_step
    np.testing.assert_allclose(first[N // 2:], steady[N // 2:], atol=1e-12)
    assert np.all(first[:, _names("step")] >= -1e-12)   # no foot pushed below the ground
    # forward -> backward: the wave stops and starts the other way, from the shape the robot is in
    robot._prev_control = cmd.control
    _, back = robot.cycle_targets(CycleCommand(1, 0.0, 0.0, "backward"))
    np.testing.assert_allclose(back[0], steady[-1], atol=np.abs(np.diff(steady, axis=0)).max())
    assert np.abs(back[1] - back[0]).max() < 0.3 * gait_step


def test_first_cycle_starts_from_the_present_shape(rig):
    emu, bus, clock, writes = rig
    robot = DynamixelRobot(bus, SMAP, LIB, contact_source=None, clock=clock)
    robot.prepare()
    _, first = robot.cycle_targets(CycleCommand(0, 20.0, 0.0, "forward"))
    held = np.array([s.to_rad(s.zero_ticks) for s in SMAP.gait_servos])
    assert np.abs(first[0] - held).max() < math.radians(1.0)


def test_antenna_stop_force_stops_the_cycle(rig):
    emu, bus, clock, writes = rig
    aid = SMAP.antenna.servo.id
    clock.at_s, clock.action = 1.0, lambda: emu.set_load(aid, 400)   # 400 / 1000 * 1.4 N m / 0.15 m = 3.7 N
    robot = DynamixelRobot(bus, SMAP, LIB, clock=clock)
    robot.prepare()
    writes.clear()
    cmd = CycleCommand(3, 15.0, 0.0, "forward")
    obs = robot.execute(cmd)
    assert not obs.completed
    assert obs.fraction == pytest.approx(1.0 / LIB.period_s)
    assert len(writes) == round(obs.fraction * N)
    (c,) = obs.contacts
    assert c.phase == pytest.approx(obs.fraction)
    assert c.force_n == pytest.approx(0.4 * 1.4 / 0.15)
    # the side is that of the contact point off the body axis: the antenna tip ahead of the head at that phase
    shape = body_shape(robot_from_dict(LIB.robot), gait_from_dict(LIB.gait), 15.0, 0.0, "forward",
                       np.array([2 * math.pi * obs.fraction]))
    h = float(shape.seg_headings[0, 0])
    tip = shape.seg_centers[0, 0] + (0.5 * shape.segment_length_m + SMAP.antenna.length_m) * np.array([math.cos(h), math.sin(h)])
    assert c.side == ("left" if tip[1] > 0 else "right") and abs(tip[1]) > 0.01
    # the contact point is ahead of the body, antenna length (and side offset) from the head's front
    assert c.point_body_m[0] > LIB.body_length_m / 2
    np.testing.assert_allclose(c.pose_at_contact, cycle_pose(LIB, cmd, obs.fraction), atol=1e-12)
    np.testing.assert_allclose(robot.estimated_pose, cycle_pose(LIB, cmd, obs.fraction), atol=1e-12)
    goals = {i: emu.goal_ticks(i) for i in SMAP.ids}
    robot.stop()
    assert {i: emu.goal_ticks(i) for i in SMAP.ids} == goals   # holds
    # the next cycle starts from the held shape, without a jump
    emu.set_load(aid, 0)
    _, nxt = robot.cycle_targets(CycleCommand(4, -15.0, 0.0, "forward"))
    held = np.array([s.to_rad(goals[s.id]) for s in SMAP.gait_servos])
    assert np.abs(nxt[0] - held).max() < math.radians(2.0)


def test_a_backward_cycle_pressed_against_an_obstacle_runs_on_and_reports_the_contact(rig):
    # the back-off after a stop starts with the antenna still pressed: stopping it too would hold the robot against
    # the obstacle for ever (the physics plant did, 50 cycles at fraction 0)
    emu, bus, clock, writes = rig
    aid = SMAP.antenna.servo.id
    emu.set_load(aid, 400)                                           # 3.7 N from the start: above the stop force
    robot = DynamixelRobot(bus, SMAP, LIB, clock=clock)
    robot.prepare()
    writes.clear()
    obs = robot.execute(CycleCommand(0, 0.0, 0.0, "backward"))
    assert obs.completed and obs.fraction == 1.0 and len(writes) == N
    (c,) = obs.contacts
    assert c.phase == 0.0 and c.force_n == pytest.approx(0.4 * 1.4 / 0.15)
    # the same load on a forward cycle stops it at once
    obs = robot.execute(CycleCommand(1, 0.0, 0.0, "forward"))
    assert not obs.completed and obs.fraction == 0.0


def test_light_contact_is_reported_without_stopping(rig):
    emu, bus, clock, writes = rig
    aid = SMAP.antenna.servo.id
    clock.at_s, clock.action = 2.0, lambda: emu.set_load(aid, -100)   # 0.93 N: above contact, below stop
    robot = DynamixelRobot(bus, SMAP, LIB, clock=clock)
    obs = robot.execute(CycleCommand(0, 0.0, 0.0, "forward"))
    assert obs.completed and len(obs.contacts) == 1
    assert obs.contacts[0].side == "right"
    assert obs.contacts[0].phase == pytest.approx(0.5)


def test_faults_are_reported(rig):
    emu, bus, clock, writes = rig
    emu.set_hardware_error(22, 0x20)
    emu.set_voltage(1, 9.0)
    emu.set_temperature(30, 80)
    robot = DynamixelRobot(bus, WARN_ALL, LIB, contact_source=None, clock=clock)
    obs = robot.execute(CycleCommand(0, 0.0, 0.0, "forward"))
    text = " | ".join(map(str, obs.faults))
    assert obs.completed and not any(f.stop for f in obs.faults)
    assert "servo 22 (shoulder_R0): hardware error 0x20 (overload)" in text
    assert "servo 1 (yaw_1): input voltage 9.0 V" in text
    assert "servo 30 (shoulder_R4): temperature 80 C above 70 C" in text
    # an overload is in the XL430's shutdown mask: servo 22 never took torque, so it did not follow either
    assert {(f.kind, f.servo_id) for f in obs.faults} == {("hardware_error", 22), ("voltage", 1), ("temperature", 30),
                                                           ("tracking_error", 22)}, text
    assert not emu.torque(22) and emu.torque(21)


def test_a_hardware_error_stops_the_cycle_at_the_next_read(rig):
    emu, bus, clock, writes = rig
    clock.at_s, clock.action = 1.0, lambda: emu.set_hardware_error(22, 0x20)
    robot = DynamixelRobot(bus, SMAP, LIB, contact_source=None, clock=clock)
    robot.prepare()
    writes.clear()
    obs = robot.execute(CycleCommand(0, 0.0, 0.0, "forward"))
    (f,) = obs.faults
    assert (f.kind, f.servo_id, f.stop) == ("hardware_error", 22, True)
    assert not obs.completed
    # the alert bit of the next status packet (one tick after 1.0 s) stopped it
    assert obs.fraction == pytest.approx(1.0 / LIB.period_s, abs=1.5 / N)
    assert len(writes) == round(obs.fraction * N)


def test_command_outside_the_library_moves_nothing(rig):
    emu, bus, clock, writes = rig
    robot = DynamixelRobot(bus, SMAP, LIB, contact_source=None, clock=clock)
    with pytest.raises(InputError, match="outside"):
        robot.execute(CycleCommand(0, 500.0, 0.0, "forward"))
    assert writes == []


def _send(port, text):
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.sendto(text.encode(), ("127.0.0.1", port))


def _wait_for(tracker, n):
    t_end = time.monotonic() + 2.0
    while tracker.accepted + tracker.rejected < n and time.monotonic() < t_end:
        tracker.poll()
        time.sleep(0.005)


def test_udp_tracker_newest_fix_and_age():
    clock = ManualClock()
    tr = UdpTracker(0, sigma=(0.01, 0.02, 0.03), max_age_s=0.5, clock=clock)
    try:
        assert tr.latest() is None
        _send(tr.port, "2.0,1.0,2.0,0.5\n1.0,9,9,9\nnot,a,fix\n")
        _wait_for(tr, 3)
        assert tr.accepted == 2 and tr.rejected == 1
        t, pose, sigma = tr.latest()
        assert (t, sigma) == (2.0, (0.01, 0.02, 0.03)) and pose == pytest.approx((1.0, 2.0, 0.5))
        _send(tr.port, "3.0,1.5,2.5,4.0")
        _wait_for(tr, 4)
        assert tr.latest()[1][2] == pytest.approx(4.0 - 2 * math.pi)   # wrapped to [-pi, pi)
        clock.advance(0.6)
        assert tr.latest() is None
    finally:
        tr.close()


def test_robot_with_tracker_and_open_close(rig):
    emu, _, clock, _ = rig
    robot = DynamixelRobot.open(emu.port_name, SMAP, LIB, pose_source=UdpTracker(0, clock=clock), close_pose_source=True,
                                contact_source=None, clock=clock)
    try:
        assert all(emu.torque(i) for i in SMAP.ids)
        tr = robot.pose_source
        clock.at_s = 3.9     # a fix arrives near the cycle's end (the newest one counts)
        clock.action = lambda: (_send(tr.port, "1.0,9,9,9\n3.9,0.3,0.1,0.2\n"), _wait_for(tr, 2))
        obs = robot.execute(CycleCommand(0, 0.0, 0.0, "forward"))
        assert obs.pose == pytest.approx((0.3, 0.1, 0.2)) and obs.pose_sigma == tr.sigma
        assert robot.estimated_pose == pytest.approx((0.3, 0.1, 0.2))
    finally:
        robot.close()
    assert not robot.bus.is_open
    assert not any(emu.torque(i) for i in SMAP.ids)


def test_open_names_a_missing_servo():
    ids = [s.id for s in SMAP.all_servos if s.name != "antenna"]
    with DynamixelEmulator(ids) as emu:
        with pytest.raises(HardwareError) as exc:
            DynamixelRobot.open(emu.port_name, SMAP, LIB, contact_source=None, clock=ManualClock())
        assert "ID 50 (antenna)" in str(exc.value)
    with pytest.raises(InputError, match="cannot open the serial port"):
        DynamixelRobot.open("/nonexistent/ttyUSB0", SMAP, LIB, clock=ManualClock())


def test_open_default_contact_source_follows_the_map():
    no_antenna = dataclasses.replace(SMAP, antenna=None)
    clock = ManualClock()
    with DynamixelEmulator.from_servo_map(no_antenna, time_source=clock.now) as emu:
        robot = DynamixelRobot.open(emu.port_name, no_antenna, LIB, clock=clock)
        try:
            assert robot.antenna is None
            assert robot.execute(CycleCommand(0, 5.0, 0.2, "forward")).completed
        finally:
            robot.close()
        with pytest.raises(InputError, match="needs an 'antenna' joint"):
            DynamixelRobot.open(emu.port_name, no_antenna, LIB, contact_source="antenna", clock=ManualClock())



class _LateBus:
    """The rig's bus, but every gait servo reports the goal it was sent ``lag`` writes ago (or a stuck one)."""

    def __init__(self, bus, lag, stuck_id=None):
        self._bus, self.lag, self.stuck_id, self.sent = bus, lag, stuck_id, []

    def __getattr__(self, name):
        return getattr(self._bus, name)

    def write_goal_ticks(self, goals):
        self.sent.append(dict(goals))
        self._bus.write_goal_ticks(goals)

    def read_present_ticks(self):
        real = self._bus.read_present_ticks()
        if not self.sent:
            return real
        late = self.sent[max(0, len(self.sent) - 1 - self.lag)]
        out = {i: late.get(i, t) for i, t in real.items()}
        if self.stuck_id is not None:
            out[self.stuck_id] = self.sent[0][self.stuck_id]
        return out


def test_a_servo_following_late_is_not_stalled_one_stuck_is(rig):
    """The tracking fault is judged against the goals of the last ``tracking_lag_s``: servos that follow their
    goals 0.08 s late are far behind the latest goal on a fast gait, but following; a stuck one is a fault."""
    from robot_rig import short_library  # noqa: PLC0415

    emu, bus, clock, writes = rig
    lib = short_library(1.0)                      # 25 ticks per cycle at 25 Hz: the joints move fast
    assert SMAP.limits.tracking_lag_s >= 0.1
    late = _LateBus(bus, lag=2)                   # 2 ticks = 0.08 s late
    robot = DynamixelRobot(late, SMAP, lib, contact_source=None, clock=clock)
    robot.prepare()
    robot.execute(CycleCommand(0, 20.0, 0.0, "forward"))
    obs = robot.execute(CycleCommand(1, 20.0, 0.0, "forward"))
    rep = robot.reports[-1]
    assert rep.tracking_error_rad > math.radians(SMAP.limits.max_tracking_error_deg)   # far behind the latest goal
    assert rep.lag_tracking_error_rad < math.radians(1.0) and obs.completed and not obs.faults


def test_without_a_lag_allowance_a_late_servo_is_a_fault(rig):
    from robot_rig import short_library  # noqa: PLC0415

    emu, bus, clock, writes = rig
    lib = short_library(1.0)
    strict = dataclasses.replace(SMAP, limits=dataclasses.replace(SMAP.limits, tracking_lag_s=0.0))
    robot = DynamixelRobot(_LateBus(bus, lag=2), strict, lib, contact_source=None, clock=clock)
    robot.prepare()
    robot.execute(CycleCommand(0, 20.0, 0.0, "forward"))
    obs = robot.execute(CycleCommand(1, 20.0, 0.0, "forward"))
    assert any(f.kind == "tracking_error" and f.stop for f in obs.faults) and not obs.completed


def test_a_stuck_servo_is_a_fault_with_the_lag_allowance(rig):
    """A stuck servo is far from every recent goal."""
    from robot_rig import short_library  # noqa: PLC0415

    emu, bus, clock, writes = rig
    lib = short_library(1.0)
    yaw = next(sv for sv in SMAP.gait_servos if sv.name == "yaw_2")
    robot = DynamixelRobot(_LateBus(bus, lag=2, stuck_id=yaw.id), SMAP, lib, contact_source=None, clock=clock)
    robot.prepare()
    faults = []
    for c in range(3):
        obs = robot.execute(CycleCommand(c, 20.0, 0.0, "forward"))
        faults += list(obs.faults)
        if not obs.completed:
            break
    assert any(f.kind == "tracking_error" and f.stop and f.joint == "yaw_2" for f in faults)
