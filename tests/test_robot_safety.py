"""Safe stop, against the protocol 2.0 emulator with injected faults (the real dynamixel-sdk over a pty).

A fault the robot reports stops the run at once (status failed, the reason naming the servo), torque
off reaches every servo that can still be reached (read back inside the emulator) and says which may
still be powered, SIGINT / SIGTERM lead to the same shutdown even when they land inside a bus
transaction, and the run log always ends in a final line that says what happened.
"""
from __future__ import annotations

import io
import json
import os
import signal
import threading
import time

import numpy as np
import pytest
from robot_rig import LIB, exec_env, servo_map, short_library, straight_plan

from arcnav.execution.robot_interface import Fault
from arcnav.execution.runner import run
from arcnav.execution.step import ExecutorOptions, start
from arcnav.robot.clock import ManualClock, MonotonicClock
from arcnav.robot.dynamixel_bus import DynamixelBus
from arcnav.robot.emulator import DynamixelEmulator, FaultSpec
from arcnav.robot.hardware import DynamixelRobot
from arcnav.robot.servomap import FaultActions
from arcnav.signals import Interrupted, SignalGuard

SMAP = servo_map(25.0)           # 100 ticks per 4 s cycle (manual clock: instantaneous)
# the short-period library compresses time ten-fold for real-clock tests; its servos must be as much faster
FAST = 30000.0
# On the real clock the emulator's motors move only when it handles a packet, so on a loaded machine a late
# emulator thread sees a write and the next read together and reports a tracking error the gait did not have.
# The real-clock tests are about other faults and signals: tracking errors only warn there.
TRACK_WARNS = FaultActions(tracking_error=False)
ENV = exec_env(LIB)
PLAN = straight_plan(LIB)


def _lines(buf: io.StringIO) -> list[dict]:
    return [json.loads(x) for x in buf.getvalue().splitlines()]


def _run_with_faults(faults, smap=SMAP, lib=LIB, env=ENV, plan=PLAN, clock=None, guard=None, emulator_speed=3000.0,
                     retries=6):
    clock = clock or ManualClock()
    now = clock.now if isinstance(clock, ManualClock) else time.monotonic
    emu = DynamixelEmulator.from_servo_map(smap, speed_ticks_per_s=emulator_speed, time_source=now,
                                           faults=[FaultSpec.parse(f) for f in faults], faults_wait=True).start()
    buf = io.StringIO()
    try:
        # retries=6: the emulator is a thread of this process, and on a loaded machine it can miss the
        # SDK's packet timeout now and then (a real bus at 1 Mbaud answers in microseconds)
        robot = DynamixelRobot.open(emu.port_name, smap, lib, contact_source=None, clock=clock,
                                    transaction_guard=None if guard is None else guard.critical,
                                    start_pose=plan.start, retries=retries)
        emu.start_fault_clock()   # the faults' times count from the run's start, not from opening the bus
        res = run(robot, start(plan), env, ExecutorOptions(), log_file=buf,
                  hold_signals=None if guard is None else guard.holding)
        return emu, res, _lines(buf)
    finally:
        emu.stop()


@pytest.mark.parametrize("fault, kind, sid, text", [
    ("12:overheat@5.0", "hardware_error", 12, "overheating"),
    ("30:undervoltage@5.0", "hardware_error", 30, "input voltage"),
    ("3:overload@5.0", "hardware_error", 3, "overload"),
    ("2:stall@5.0", "tracking_error", 2, "tracking error"),
    ("27:drop@5.0", "servo_lost", 27, "does not answer"),
])
def test_a_fault_stops_the_run_and_every_reachable_servo_is_released(fault, kind, sid, text):
    emu, res, lines = _run_with_faults([fault])
    fin = res.final
    assert fin["status"] == "failed" and not fin["success"]
    assert fin["reason"].startswith("hardware fault: ") and f"servo {sid} " in fin["reason"] and text in fin["reason"]
    # stopped at once: during the second cycle (the fault came 1 s into it), not at the plan's end
    assert fin["cycles"] == 2 and not res.records[-1]["completed"]
    assert res.records[-1]["fraction"] < 0.5
    assert lines[-1]["type"] == "final" and lines[-1] == json.loads(json.dumps(fin))
    assert any(f.startswith(f"servo {sid} ") for f in fin["faults"])
    assert any(d["kind"] == kind and d["servo_id"] == sid and d["action"] == "stop" for d in fin["fault_details"])
    if kind == "servo_lost":   # it left the bus powered: the only one that may still be
        assert emu.powered() == [sid]
        assert fin["shutdown"]["may_be_powered"] == [f"{sid} ({SMAP.by_id(sid).name})"]
        assert "may still be powered" in fin["reason"]
    else:
        assert emu.powered() == []
        assert fin["shutdown"] == {"torque_off_confirmed": len(SMAP.ids), "may_be_powered": [], "notes": []}


def test_warn_only_faults_do_not_stop_the_run():
    warn = servo_map(25.0, fault_actions=FaultActions(hardware_error=False, voltage=False, temperature=True,
                                                      tracking_error=True))
    emu, res, lines = _run_with_faults(["30:undervoltage@5.0"], smap=warn)
    fin = res.final
    assert fin["status"] == "reached", fin["reason"]
    kinds = {(d["kind"], d["action"]) for d in fin["fault_details"]}
    assert kinds == {("hardware_error", "warn"), ("voltage", "warn")}
    assert emu.powered() == []
    # the cycle lines carry the faults as they happen
    assert any(r.get("faults") for r in res.records)


def test_voltage_outside_the_map_limits_stops_without_a_hardware_error():
    clock = ManualClock()
    emu = DynamixelEmulator.from_servo_map(SMAP, time_source=clock.now).start()
    try:
        robot = DynamixelRobot.open(emu.port_name, SMAP, LIB, contact_source=None, clock=clock, start_pose=PLAN.start)
        emu.set_voltage(21, 9.6)   # the servo's own limit is 6 V: no error bit, but below the map's 10 V
        res = run(robot, start(PLAN), ENV, ExecutorOptions())
    finally:
        emu.stop()
    assert res.final["status"] == "failed"
    assert "servo 21 (shoulder_L0): input voltage 9.6 V outside [10, 12.8] V" in res.final["reason"]
    assert res.final["cycles"] == 1 and res.records[0]["fraction"] <= 0.3   # the once-a-second status read
    assert emu.powered() == []


def test_a_silent_bus_during_torque_off_is_retried_after_the_pause():
    # the whole bus goes silent for 0.3 s mid-cycle: the robot stops (bus fault); the torque off starts
    # inside the silence and must still reach every servo (the study: all 29 stayed powered)
    lib = short_library(0.4)
    env = exec_env(lib)
    plan = straight_plan(lib)
    emu, res, lines = _run_with_faults(["*:silent=0.3@0.5"], smap=servo_map(25.0, fault_actions=TRACK_WARNS),
                                       lib=lib, env=env, plan=plan,
                                       clock=MonotonicClock(), emulator_speed=FAST, retries=2)
    fin = res.final   # (the shipped 2 read retries: 6 would outlast the 0.3 s silence and the robot walk on)
    assert fin["status"] == "failed" and any(d["kind"] in ("bus", "servo_lost") for d in fin["fault_details"])
    assert emu.powered() == []
    assert fin["shutdown"]["may_be_powered"] == []
    assert lines[-1]["type"] == "final"


def test_torque_off_reports_the_servos_it_cannot_reach():
    clock = ManualClock()
    emu = DynamixelEmulator.from_servo_map(SMAP, time_source=clock.now).start()
    try:
        robot = DynamixelRobot.open(emu.port_name, SMAP, LIB, contact_source=None, clock=clock)
        emu.inject(FaultSpec(11, "drop", 0.0))
        emu.inject(FaultSpec(40, "drop", 0.0))
        rep = robot.close()
    finally:
        emu.stop()
    assert rep.may_be_powered == ("11 (pitch_1)", "40 (step_R4)")
    assert rep.confirmed_off == len(SMAP.ids) - 2
    assert emu.powered() == [11, 40]
    assert robot.close() is rep   # idempotent


def test_a_bus_lost_while_preparing_is_a_one_line_hardware_error():
    clock = ManualClock()
    emu = DynamixelEmulator.from_servo_map(SMAP, time_source=clock.now).start()
    name = emu.port_name
    real_ping = DynamixelBus.ping_all

    def ping_then_unplug(self, names=None):
        out = real_ping(self, names)
        emu.stop()               # the adapter is pulled out: the pty closes under the SDK
        return out

    try:
        DynamixelBus.ping_all = ping_then_unplug
        with pytest.raises(Exception) as exc:
            DynamixelRobot.open(name, SMAP, LIB, contact_source=None, clock=clock)
    finally:
        DynamixelBus.ping_all = real_ping
        emu.stop()
    from arcnav.robot.dynamixel_bus import HardwareError  # noqa: PLC0415

    assert isinstance(exc.value, HardwareError), repr(exc.value)
    assert "\n" not in str(exc.value) and name in str(exc.value)


def _real_clock_rig(rate_hz: float):
    """A short straight run on the emulator in real time: (library, env, plan, servo map, started emulator)."""
    lib = short_library(0.4)
    smap = servo_map(rate_hz, fault_actions=TRACK_WARNS)
    emu = DynamixelEmulator.from_servo_map(smap, speed_ticks_per_s=FAST, time_source=time.monotonic).start()
    return lib, exec_env(lib), straight_plan(lib), smap, emu


class _SignalInsideTransaction:
    """A transaction guard that sends ``signum`` to this process from inside the n-th bus transaction."""

    def __init__(self, guard: SignalGuard, n: int, signum: int = signal.SIGINT, then=None):
        self.guard, self.n, self.signum, self.then, self.count = guard, n, signum, then, 0
        self.delivered_inside = False
        self.armed = False   # counts transactions once the robot is ready

    def __call__(self):
        return self._ctx()

    def _ctx(self):
        import contextlib  # noqa: PLC0415

        @contextlib.contextmanager
        def cm():
            with self.guard.critical():
                self.count += self.armed
                if self.armed and self.count == self.n:
                    os.kill(os.getpid(), self.signum)
                    if self.then is not None:
                        time.sleep(self.then)
                        os.kill(os.getpid(), self.signum)
                    self.delivered_inside = bool(self.guard.received)
                yield
        return cm()


@pytest.mark.parametrize("n, signum, second", [(40, signal.SIGINT, None), (57, signal.SIGTERM, None),
                                               (83, signal.SIGINT, 0.002), (121, signal.SIGINT, None)])
def test_a_signal_inside_a_bus_transaction_still_stops_safely(n, signum, second):
    lib, env, plan, smap, emu = _real_clock_rig(25.0)
    buf = io.StringIO()
    with SignalGuard() as guard:
        tg = _SignalInsideTransaction(guard, n, signum, second)
        try:
            robot = DynamixelRobot.open(emu.port_name, smap, lib, contact_source=None, clock=MonotonicClock(),
                                        transaction_guard=tg, start_pose=plan.start)
            tg.armed = True
            with pytest.raises(Interrupted) as exc:
                run(robot, start(plan), env, ExecutorOptions(), log_file=buf, hold_signals=guard.holding)
        finally:
            emu.stop()
    assert tg.delivered_inside                    # the handler ran inside the transaction, and waited
    assert exc.value.exit_code == 128 + signum
    assert emu.powered() == []                    # no "Port is in use!": torque off reached every servo
    fin = _lines(buf)[-1]
    assert fin["type"] == "final" and fin["status"] == "interrupted"
    assert fin["reason"] == (f"interrupted ({signal.Signals(signum).name}); robot stopped, "
                             f"torque off on all {len(smap.ids)} servos")
    if second:
        assert guard.received == [signum, signum]   # the second one was held, not lost, not raised


def test_without_the_guard_an_interrupted_transaction_is_recovered_by_the_torque_off():
    # a KeyboardInterrupt raised inside the SDK leaves its port marked busy; the torque off recovers it
    smap = servo_map(25.0)
    clock = ManualClock()
    emu = DynamixelEmulator.from_servo_map(smap, time_source=clock.now).start()
    try:
        robot = DynamixelRobot.open(emu.port_name, smap, LIB, contact_source=None, clock=clock)
        robot.bus._port.is_using = True             # as a Ctrl-C between the SDK's tx and rx leaves it
        assert robot.bus._ph.ping(robot.bus._port, 1)[1] != 0   # every packet refused ("Port is in use!")
        rep = robot.close()
    finally:
        emu.stop()
    assert rep.ok and emu.powered() == []


def test_random_signals_during_a_run_always_end_in_a_safe_stop():
    lib = short_library(0.4)
    env = exec_env(lib)
    plan = straight_plan(lib)
    smap = servo_map(50.0, fault_actions=TRACK_WARNS)
    rng = np.random.default_rng(7)
    for trial in range(6):
        emu = DynamixelEmulator.from_servo_map(smap, speed_ticks_per_s=FAST, time_source=time.monotonic).start()
        buf = io.StringIO()
        signum = signal.SIGINT if trial % 2 == 0 else signal.SIGTERM
        with SignalGuard() as guard:
            try:
                robot = DynamixelRobot.open(emu.port_name, smap, lib, contact_source=None, clock=MonotonicClock(),
                                            transaction_guard=guard.critical, start_pose=plan.start)
                delay = float(rng.uniform(0.05, 0.9))
                timer = threading.Timer(delay, os.kill, (os.getpid(), signum))
                timer.start()
                try:
                    try:
                        res = run(robot, start(plan), env, ExecutorOptions(), log_file=buf, hold_signals=guard.holding,
                                  check_signals=guard.recheck)
                    except Interrupted:
                        pass
                    else:   # (seen in CI before check_signals: a raise swallowed by library code)
                        pytest.fail(f"trial {trial}: no Interrupted from a signal {delay:.2f} s in; the run ended "
                                    f"{res.final.get('status')!r}: {res.final.get('reason')!r} after "
                                    f"{res.final.get('cycles')} cycles; signals received {guard.received}")
                finally:
                    timer.cancel()
            finally:
                emu.stop()
        assert emu.powered() == [], (trial, delay)
        fin = _lines(buf)[-1]
        assert fin["status"] == "interrupted" and "torque off on all" in fin["reason"], fin["reason"]


class _SwallowsASignal:
    """The emulated robot, but cycle ``k`` runs code that swallows whatever it raises (a library's bare
    ``except:``): a Ctrl-C arrives there, so the guard's Interrupted goes nowhere."""

    def __init__(self, robot, k: int):
        self.robot, self.k, self.n = robot, k, 0

    def execute(self, cmd):
        self.n += 1
        if self.n == self.k:
            try:
                os.kill(os.getpid(), signal.SIGINT)
                time.sleep(0.05)
            except BaseException:  # noqa: BLE001, S110  (the third-party code under test)
                pass
        return self.robot.execute(cmd)

    def __getattr__(self, name):
        return getattr(self.robot, name)


LAST = 12   # the cycles this plan takes without a signal (the control case checks it)


@pytest.mark.parametrize("recheck, k", [(True, 3), (True, LAST), (False, 3)])
def test_a_signal_swallowed_on_its_way_still_ends_the_run_at_the_next_cycle(recheck, k):
    # the CI failure of test_random_signals_...: the run reached its goal after a SIGINT whose Interrupted was
    # raised inside a module import and never arrived; the runner asks the guard again before every cycle
    lib, env, plan, smap, emu = _real_clock_rig(50.0)
    buf = io.StringIO()
    with SignalGuard() as guard:
        try:
            robot = _SwallowsASignal(DynamixelRobot.open(emu.port_name, smap, lib, contact_source=None,
                                                         clock=MonotonicClock(), transaction_guard=guard.critical,
                                                         start_pose=plan.start), k=k)
            kw = {"hold_signals": guard.holding, "check_signals": guard.recheck if recheck else None}
            if recheck:
                with pytest.raises(Interrupted) as exc:
                    run(robot, start(plan), env, ExecutorOptions(), log_file=buf, **kw)
                assert exc.value.exit_code == 130
            else:   # the control: without the second look the stop is lost, as it was in CI
                run(robot, start(plan), env, ExecutorOptions(), log_file=buf, **kw)
        finally:
            emu.stop()
    assert guard.received == [signal.SIGINT]
    assert emu.powered() == []
    fin = _lines(buf)[-1]
    if recheck:
        assert fin["status"] == "interrupted" and fin["cycles"] == k, fin   # the cycle it arrived in, no more
        assert "torque off on all" in fin["reason"]
    else:
        assert fin["status"] == "reached" and fin["cycles"] == LAST


def test_a_signal_inside_a_sync_read_waits_for_every_status_packet():
    # the SDK marks the port busy from a sync read's instruction packet until its status packets are read:
    # a signal raised in between left it refusing every packet ("Port is in use!")
    smap = servo_map(25.0)
    emu = DynamixelEmulator.from_servo_map(smap, time_source=time.monotonic).start()
    try:
        with SignalGuard() as guard:
            bus = DynamixelBus.open(emu.port_name, smap.ids, baud_rate=smap.baud_rate, transaction_guard=guard.critical)
            try:
                want = bus.read_present_ticks()
                tx = bus._sync_read.txPacket

                def tx_then_signal():
                    out = tx()
                    os.kill(os.getpid(), signal.SIGINT)   # held: the read is not over
                    return out

                bus._sync_read.txPacket = tx_then_signal
                with pytest.raises(Interrupted):
                    bus.read_present_ticks()
                bus._sync_read.txPacket = tx
                assert not bus._port.is_using
                assert bus.read_present_ticks() == want   # no stale status packets on the line either
            finally:
                bus.close()
    finally:
        emu.stop()


def test_a_loop_that_cannot_keep_its_rate_warns_once_and_keeps_the_period():
    lib = short_library(0.5)
    smap = servo_map(1000.0, fault_actions=TRACK_WARNS)      # 1 ms ticks: a sync write + read of 29 servos over a pty takes longer
    emu = DynamixelEmulator.from_servo_map(smap, speed_ticks_per_s=FAST, time_source=time.monotonic).start()
    try:
        robot = DynamixelRobot.open(emu.port_name, smap, lib, contact_source=None, clock=MonotonicClock())
        from arcnav.execution.robot_interface import CycleCommand  # noqa: PLC0415

        obs = [robot.execute(CycleCommand(k, 0.0, 0.0, "forward")) for k in range(3)]
        robot.close()
    finally:
        emu.stop()
    rate = [f for o in obs for f in o.faults if f.kind == "rate"]
    assert len(rate) == 1 and not rate[0].stop and "cannot keep 1000 Hz" in rate[0].message
    assert all(o.completed for o in obs), [f.message for o in obs for f in o.faults if f.stop]
    for rep in robot.reports:
        assert rep.skipped_ticks > 0
        # the cycle kept its period (without skipping, the 4 s cycle took 16 s); slack for a loaded machine
        assert 0.98 * lib.period_s <= rep.duration_s <= 2.0 * lib.period_s, rep


def test_fault_values_are_one_line_and_kinds_are_checked():
    f = Fault("temperature", "servo 3 (yaw_3): temperature 85 C above 70 C", servo_id=3, joint="yaw_3")
    assert str(f) == f.message and f.as_dict()["action"] == "stop"
    with pytest.raises(ValueError):
        Fault("smoke", "x")


@pytest.mark.parametrize("text, want", [
    ("12:overheat@3.5", FaultSpec(12, "overheat", 3.5)),
    ("*:silent=0.3@2", FaultSpec(None, "silent", 2.0, 0.3)),
    ("0:silent=1@0", FaultSpec(None, "silent", 0.0, 1.0)),
    ("40:drop@0", FaultSpec(40, "drop", 0.0)),
])
def test_fault_specs_parse(text, want):
    assert FaultSpec.parse(text) == want
    assert FaultSpec.parse(str(want)) == want


@pytest.mark.parametrize("text", ["12:overheat", "x:overheat@1", "12:smoke@1", "12:overheat@-1", "*:overheat@1",
                                  "1:silent@1", "1:silent=-2@1", "12:overheat@nan", "300:drop@1"])
def test_bad_fault_specs_say_what_is_wrong(text):
    with pytest.raises(ValueError, match="fault"):
        FaultSpec.parse(text)


def test_emulated_shutdown_drops_torque_and_refuses_it_until_reboot():
    smap = servo_map(25.0)
    with DynamixelEmulator.from_servo_map(smap) as emu:
        bus = DynamixelBus.open(emu.port_name, smap.ids)
        try:
            bus.set_torque(True)
            sid = 3
            emu.inject(FaultSpec(sid, "overheat", 0.0))
            assert not emu.torque(sid) and emu.torque(2)
            # the write is acknowledged with the alert bit, and the torque stays off
            result, error = bus._ph.write1ByteTxRx(bus._port, sid, 64, 1)
            assert result == 0 and error & 0x80 and not emu.torque(sid)
            assert bus.read_hardware_error(sid) == 0x04
            bus.read_present_ticks()
            assert bus.alerts == frozenset({sid})
            # a broadcast write reaches every servo and is answered by none
            bus._ph.write1ByteTxOnly(bus._port, 0xFE, 64, 0)
            time.sleep(0.05)
            assert emu.powered() == []
        finally:
            bus.close()


_CYTHON_SWALLOW = r'''
import abc, io, json, os, signal, sys, time
from robot_rig import exec_env, servo_map, short_library, straight_plan
from arcnav.execution.runner import run
from arcnav.execution.step import ExecutorOptions, start
from arcnav.robot.clock import MonotonicClock
from arcnav.robot.emulator import DynamixelEmulator
from arcnav.robot.hardware import DynamixelRobot
from arcnav.robot.servomap import FaultActions
from arcnav.signals import Interrupted, SignalGuard
assert "scipy.ndimage" not in sys.modules
lib = short_library(0.4); env = exec_env(lib); plan = straight_plan(lib)
smap = servo_map(50.0, fault_actions=FaultActions(tracking_error=False))
emu = DynamixelEmulator.from_servo_map(smap, speed_ticks_per_s=30000.0, time_source=time.monotonic).start()
register, fired = abc.ABCMeta.register, []
def reg(cls, sub):   # the run's first collections.abc registration: a SIGINT arrives there
    if not fired:
        fired.append(repr(sub)); os.kill(os.getpid(), signal.SIGINT)
    return register(cls, sub)
buf = io.StringIO()
with SignalGuard() as guard:
    robot = DynamixelRobot.open(emu.port_name, smap, lib, contact_source=None, clock=MonotonicClock(),
                                transaction_guard=guard.critical, start_pose=plan.start)
    abc.ABCMeta.register = reg
    try:
        run(robot, start(plan), env, ExecutorOptions(), log_file=buf, hold_signals=guard.holding,
            check_signals=guard.recheck if sys.argv[2] == "1" else None)
        out = "ran to the end"
    except Interrupted:
        out = "interrupted"
emu.stop()
print(json.dumps({"fired": fired, "out": out, "final": json.loads(buf.getvalue().splitlines()[-1])}))
'''


@pytest.mark.parametrize("recheck", [True, False])
def test_a_ctrl_c_inside_a_cython_module_import_still_stops_the_run(recheck):
    # the real path of CI's lost Ctrl-C, in a fresh interpreter: the executor's first `from scipy import ndimage`
    # imports a Cython module whose init registers its memoryview type with collections.abc.Sequence inside a
    # bare `except: pass` (Cython's MemoryView.pyx); a SIGINT raised there vanishes
    import subprocess  # noqa: PLC0415
    import sys  # noqa: PLC0415
    from pathlib import Path  # noqa: PLC0415

    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(Path(__file__).parent), os.environ.get("PYTHONPATH", "")])}
    p = subprocess.run([sys.executable, "-c", _CYTHON_SWALLOW, str(Path(__file__).parent), "1" if recheck else "0"],
                       capture_output=True, text=True, timeout=120, env=env)
    assert p.returncode == 0, p.stderr[-2000:]
    got = json.loads(p.stdout.splitlines()[-1])
    if not got["fired"] or "memoryview" not in got["fired"][0]:
        pytest.skip(f"the run no longer imports a Cython module first ({got['fired']}): nothing to test")
    if recheck:
        assert got["out"] == "interrupted" and got["final"]["status"] == "interrupted", got
    else:   # the control: the stop is lost, as in CI
        assert got["out"] == "ran to the end" and got["final"]["status"] == "reached", got
