"""Hostile conditions from issue 24: a bus that stalls during the torque off, a FIFO in the cache
directory, a MemoryError under a memory cap, and the Parquet table's lock after a close."""
from __future__ import annotations

import contextlib
import errno
import logging
import os
import threading
import time

import numpy as np
from robot_rig import LIB, servo_map

from arcnav.cache import DiskCache, content_key, pack_arrays, unpack_arrays
from arcnav.cli.main import EXIT_OUT_OF_MEMORY, run
from arcnav.robot.clock import ManualClock, MonotonicClock
from arcnav.robot.dynamixel_bus import TORQUE_OFF_BUDGET_S
from arcnav.robot.emulator import DynamixelEmulator, FaultSpec
from arcnav.robot.hardware import DynamixelRobot

SMAP = servo_map(25.0)


# -- the torque off outlasts a bus stall (within its budget, on the robot's clock) -----------------------
def _open_robot(faults=(), clock=None):
    """A robot on the emulator, both on one clock (manual by default); the faults' times count from
    :meth:`DynamixelEmulator.start_fault_clock`."""
    clock = clock or ManualClock()
    now = clock.now if isinstance(clock, ManualClock) else time.monotonic
    emu = DynamixelEmulator.from_servo_map(SMAP, time_source=now, faults=[FaultSpec.parse(f) for f in faults],
                                           faults_wait=True).start()
    try:
        robot = DynamixelRobot.open(emu.port_name, SMAP, LIB, contact_source=None, clock=clock)
    except BaseException:
        emu.stop()
        raise
    assert len(emu.powered()) == len(SMAP.ids)
    return clock, emu, robot


def test_a_bus_silent_for_1_5_s_from_the_start_of_the_torque_off_ends_with_every_servo_off():
    clock, emu, robot = _open_robot(["*:silent=1.5@0"])
    try:
        emu.start_fault_clock()       # the silence begins with the torque off's first packet
        t0 = clock.now()
        rep = robot.close()
    finally:
        emu.stop()
    assert [f.kind for _, f in emu.fired] == ["silent"]
    assert rep.ok and rep.may_be_powered == () and rep.confirmed_off == len(SMAP.ids)
    assert emu.powered() == []
    # it waited the silence out on the robot's clock, and no longer than it had to (the back-off: 0.05 .. 0.5 s)
    assert 1.5 <= clock.now() - t0 <= 1.5 + 0.5


def test_a_bus_silent_for_longer_than_the_budget_reports_every_servo_as_may_be_powered():
    # on the wall clock: the 3 s budget is real time, the SDK's timeouts count against it
    clock, emu, robot = _open_robot(["*:silent=30@0"], clock=MonotonicClock())
    try:
        emu.start_fault_clock()
        t0 = time.monotonic()
        rep = robot.close()
        took = time.monotonic() - t0
    finally:
        emu.stop()
    assert rep.confirmed_off == 0
    assert rep.may_be_powered == tuple(f"{s.id} ({s.name})" for s in SMAP.all_servos)
    assert len(emu.powered()) == len(SMAP.ids)
    # retried for the whole budget, and not much longer (one transaction past the deadline; slack for a loaded CI)
    assert TORQUE_OFF_BUDGET_S <= took <= TORQUE_OFF_BUDGET_S + 1.5, took
    assert any("budget 3 s" in n for n in rep.notes), rep.notes


def test_the_budget_is_three_seconds_of_the_robots_clock():
    assert TORQUE_OFF_BUDGET_S == 3.0 and DynamixelRobot.torque_off_budget_s == 3.0


def test_a_usb_adapter_reset_is_outlasted_by_reopening_the_port():
    # the adapter resets: every transaction on the old descriptor fails at once (EIO), and the device
    # can be opened again only after 1.2 s; the old rounds were over within 0.35 s
    clock, emu, robot = _open_robot()
    port = robot.bus._port
    real_write, real_open = port.writePort, port.openPort
    state = {"dead": True, "reopened": 0}

    def write(packet):
        if state["dead"]:
            raise OSError(errno.EIO, "Input/output error")
        return real_write(packet)

    def reopen():
        if clock.now() < 1.2:
            raise OSError(errno.ENOENT, "No such file or directory")
        state["dead"] = False
        state["reopened"] += 1
        return real_open()

    port.writePort, port.openPort = write, reopen
    try:
        rep = robot.close()
    finally:
        emu.stop()
    assert rep.ok, rep
    assert emu.powered() == [] and state["reopened"] == 1
    assert 1.2 <= clock.now() <= 1.2 + 0.5


# -- a FIFO (or any non-regular file) in the cache directory ----------------------------------------------
def _arrays(v):
    return pack_arrays({"a": np.asarray(v, dtype=float)})


def _decode(b):
    return unpack_arrays(b, ["a"])["a"]


def _within(seconds, fn, fifos=()):
    """``fn()`` in a thread; fail (after unblocking any reader of ``fifos``) if it has not returned in time."""
    out: dict[str, object] = {}

    def target():
        try:
            out["value"] = fn()
        except BaseException as exc:  # noqa: BLE001  (re-raised in the test's thread)
            out["error"] = exc

    t = threading.Thread(target=target, daemon=True)
    t.start()
    t.join(seconds)
    hung = t.is_alive()
    if hung:   # let the stuck open() return: a writer opening the FIFO releases its reader
        for f in fifos:
            with contextlib.suppress(OSError):
                os.close(os.open(f, os.O_WRONLY | os.O_NONBLOCK))
        t.join(5.0)
    assert not hung, f"{fn} hung on a FIFO in the cache directory"
    if "error" in out:
        raise out["error"]  # type: ignore[misc]
    return out["value"]


def test_a_fifo_at_an_entry_is_a_miss_with_a_warning_and_is_replaced(tmp_path, caplog):
    c = DiskCache(tmp_path)
    key = content_key("t", 1, {"k": 1})
    path = c.path_of("t", key)
    path.parent.mkdir(parents=True)
    os.mkfifo(path)
    with caplog.at_level(logging.WARNING, logger="arcnav.cache"):
        v = _within(10.0, lambda: c.get_or_build("t", 1, {"k": 1}, lambda: np.arange(3.0), _arrays, _decode), [path])
    np.testing.assert_array_equal(v, np.arange(3.0))
    assert (c.hits, c.misses, c.rejected) == (0, 1, 1)
    assert any("not a regular file" in r.getMessage() and "FIFO" in r.getMessage() for r in caplog.records)
    # the write replaced the FIFO with the entry (renamed over it, never opened): the next look is a hit
    assert path.is_file()
    again = DiskCache(tmp_path)
    np.testing.assert_array_equal(again.get_or_build("t", 1, {"k": 1}, lambda: 1 / 0, _arrays, _decode), np.arange(3.0))
    assert again.hits == 1


def test_a_fifo_as_a_claim_or_a_directory_as_an_entry_does_not_hang_the_shared_build(tmp_path):
    c = DiskCache(tmp_path)
    items = [({"k": i}, lambda i=i: np.full(2, float(i))) for i in range(3)]
    paths = [c.path_of("t", content_key("t", 1, m)) for m, _ in items]
    for p in paths:
        p.parent.mkdir(parents=True, exist_ok=True)
    os.mkfifo(paths[0].with_suffix(".claim"))    # a FIFO where another process's claim would be
    os.mkfifo(paths[1])                          # a FIFO where the entry would be
    paths[2].mkdir()                             # a directory where the entry would be
    fifos = [paths[0].with_suffix(".claim"), paths[1]]
    got = _within(10.0, lambda: c.get_or_build_shared("t", 1, items, _arrays, _decode, stale_s=60.0), fifos)
    for i, v in enumerate(got):
        np.testing.assert_array_equal(v, np.full(2, float(i)))
    assert paths[0].is_file() and paths[1].is_file()


def test_reading_never_opens_a_fifo_blocking(tmp_path):
    fifo = tmp_path / "x.bin"
    os.mkfifo(fifo)
    c = DiskCache(tmp_path)
    assert _within(5.0, lambda: c._read(fifo, b"\0" * 32), [fifo]) is None


# -- a MemoryError is one line and exit 3, never a traceback ---------------------------------------------
_UNDER_A_CAP = """
import resource, sys
import numpy as np
import arcnav.maps
from arcnav.cli.main import run

def load_map(*args, **kwargs):          # a map whose preparation needs more than the cap allows
    return np.ones((1 << 20, 1 << 20))  # 8 TiB
arcnav.maps.load_map = load_map
cap = 1 << 30
resource.setrlimit(resource.RLIMIT_AS, (cap, cap))
sys.exit(run(["map", "info", sys.argv[1]]))
"""


def test_a_memory_error_under_a_memory_cap_is_one_line_and_exit_3():
    import subprocess  # noqa: PLC0415
    import sys  # noqa: PLC0415

    from robot_rig import REPO  # noqa: PLC0415

    map_file = str(REPO / "maps" / "wall_corner.yaml")
    p = subprocess.run([sys.executable, "-c", _UNDER_A_CAP, map_file], capture_output=True, text=True, timeout=120)
    assert p.returncode == EXIT_OUT_OF_MEMORY == 3, p.stderr[-2000:]
    assert "Traceback" not in p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1, lines
    assert lines[0].startswith(f"arcnav: out of memory while running arcnav map info {map_file} (")
    assert "Unable to allocate 8.00 TiB" in lines[0] and "address-space limit 1024 MiB" in lines[0]


def test_a_memory_error_in_any_command_is_one_line(monkeypatch, capsys):
    import arcnav.maps  # noqa: PLC0415

    def no_memory(*args, **kwargs):
        raise MemoryError

    monkeypatch.setattr(arcnav.maps, "load_map", no_memory)
    assert run(["map", "info", "some map.yaml"]) == EXIT_OUT_OF_MEMORY
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("arcnav: out of memory while running arcnav map info 'some map.yaml'")


# -- the result table's lock after a close ----------------------------------------------------------------
_TRY_LOCK = """
import sys
from arcnav.errors import InputError
from arcnav.eval.table import ResultTable
try:
    tab = ResultTable.open(sys.argv[1])
except InputError as exc:
    print("refused", exc)
else:
    tab.close()
    print("locked")
"""


def _in_another_process(path):
    """Can another sweep (another process) open the table now? ``("locked" | "refused", message)``."""
    import subprocess  # noqa: PLC0415
    import sys  # noqa: PLC0415

    p = subprocess.run([sys.executable, "-c", _TRY_LOCK, str(path)], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr[-2000:]
    status, _, message = p.stdout.strip().partition(" ")
    return status, message


def test_a_sweep_that_opened_the_lock_just_before_a_close_never_shares_the_table(tmp_path, monkeypatch):
    # B opens the lock file, then A closes the table (unlinking the file and letting go), then B takes the
    # lock: B's descriptor names the unlinked file. Before the fix B held that and C, another process,
    # created a new lock file and locked it too: two sweeps writing one table.
    import fcntl  # noqa: PLC0415

    from arcnav.eval.table import ResultTable  # noqa: PLC0415

    p = tmp_path / "t.parquet"
    a = ResultTable.open(p)
    a.append({"key": "k0", "status": "reached"})
    real_flock = fcntl.flock
    raced = []

    def flock_after_a_close(fd, op):
        if not raced:
            raced.append(os.fstat(fd).st_ino)
            a.close()             # between B's open of the lock file and its flock
        return real_flock(fd, op)

    monkeypatch.setattr(fcntl, "flock", flock_after_a_close)
    b = ResultTable.open(p)
    monkeypatch.setattr(fcntl, "flock", real_flock)
    try:
        assert raced and b.rows.keys() == {"k0"}
        status, message = _in_another_process(p)
        assert status == "refused", "two sweeps hold the lock of one table"
        assert "another arcnav eval is writing this table" in message
        lock = p.with_name(p.name + ".lock")
        assert os.fstat(b._lock_fd).st_ino == os.stat(lock).st_ino   # B holds the file at the lock's path
    finally:
        b.close()
    assert _in_another_process(p)[0] == "locked"   # and once B has closed, the next sweep gets it
