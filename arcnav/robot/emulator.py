"""A Dynamixel protocol 2.0 servo emulator on a pseudo-terminal.

:class:`DynamixelEmulator` opens a pty, serves the master side from a thread
and exposes the slave device (``port_name``) for the real dynamixel-sdk
(``PortHandler(port_name)``). It understands PING (also broadcast), READ,
WRITE, SYNC_READ and SYNC_WRITE; packets are parsed with byte stuffing and a
CRC-16 check (poly 0x8005, init 0). An instruction for an ID it does not
emulate gets no reply; a packet with a bad CRC gets a CRC-error status
(error 0x03) from its ID. Each servo has an XL430 control table (the
addresses in :data:`ADDR`); with torque on its present position moves toward
the goal at ``speed_ticks_per_s``. Present load (to emulate an antenna
contact), hardware error bits, voltage and temperature are settable. The
time base is injectable (``time_source``) so a test can share a fake clock
with the robot.

Like a real XL430, a servo whose hardware error status has a bit of its
Shutdown register (63, default 0x34: overheating, electrical shock, overload)
drops its torque and refuses to turn it on again until rebooted (the emulator
never reboots); every status packet of a servo with a latched error carries
the alert bit (0x80). A broadcast WRITE (ID 0xFE) is applied by every servo
and answered by none.

**Fault injection** (:class:`FaultSpec`, ``ID:KIND@T_S``; ``T_S`` counted from
the first packet the emulator receives): ``overheat`` (85 C and the
overheating bit), ``undervoltage`` (8.5 V and the input-voltage bit, which
does not drop torque), ``overload`` (the overload bit and a saturated load),
``stall`` (the motor stops moving, its load saturates; after
:data:`STALL_OVERLOAD_S` stalled with torque on, the overload bit), ``drop``
(the servo leaves the bus: it answers nothing and ignores every instruction,
keeping whatever torque state it had) and ``silent=S`` (the whole bus answers
and applies nothing for ``S`` seconds; its ID is ignored, ``*`` allowed).
"""
from __future__ import annotations

import contextlib
import logging
import math
import os
import select
import threading
import time
import tty
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from arcnav.robot import xl430
from arcnav.robot.xl430 import (
    ADDR,
    ERROR_INPUT_VOLTAGE,
    ERROR_OVERHEATING,
    ERROR_OVERLOAD,
    MAX_VOLTAGE_V,
    MIN_VOLTAGE_V,
    MODEL_NUMBERS,
    SHUTDOWN_DEFAULT,
    STALL_OVERLOAD_S,
    TEMPERATURE_LIMIT_C,
)

if TYPE_CHECKING:  # annotations only (no import at run time)
    from arcnav.robot.servomap import ServoMap

__all__ = ["ADDR", "INST", "FAULT_KINDS", "FaultSpec", "crc16", "stuff", "unstuff", "build_packet", "EmulatedServo",
           "DynamixelEmulator"]

log = logging.getLogger(__name__)

HEADER = b"\xff\xff\xfd\x00"
BROADCAST_ID = 0xFE
TABLE_SIZE = 147
INST = {"ping": 0x01, "read": 0x02, "write": 0x03, "status": 0x55, "sync_read": 0x82, "sync_write": 0x83}
ERR_INSTRUCTION, ERR_CRC, ERR_DATA_RANGE, ERR_DATA_LENGTH, ERR_DATA_LIMIT, ERR_ACCESS = 0x02, 0x03, 0x04, 0x05, 0x06, 0x07
ERR_ALERT = 0x80
_EEPROM_END = 64       # addresses below are EEPROM: writable only with torque off
# writable RAM (70..75, hardware error status etc., and 120.. present values are read-only)
_RW_RAM = set(range(64, 70)) | set(range(76, 120))
#: The faults a :class:`FaultSpec` injects: the XL430's (:mod:`arcnav.robot.xl430`) and a bus gone silent.
FAULT_KINDS = (*xl430.FAULT_KINDS, "silent")


@dataclass(frozen=True)
class FaultSpec:
    """A fault to inject: ``kind`` on servo ``servo_id`` (``None``: the bus) ``at_s`` after the first packet."""

    servo_id: int | None
    kind: str
    at_s: float
    duration_s: float = 0.0  # silent only

    @classmethod
    def parse(cls, text: str) -> FaultSpec:
        """``ID:KIND@T_S`` (KIND in :data:`FAULT_KINDS`, ``silent=S``); raise ``ValueError`` saying what is wrong."""
        t = str(text).strip()
        try:
            head, at = t.rsplit("@", 1)
            sid_text, kind = head.split(":", 1)
        except ValueError:
            raise ValueError(f"fault {text!r}: want ID:KIND@T_S, e.g. 12:overheat@3.5 or *:silent=0.3@2") from None
        kind = kind.strip()
        duration = 0.0
        if kind.startswith("silent"):
            if not kind.startswith("silent="):
                raise ValueError(f"fault {text!r}: silent needs a duration, silent=S")
            try:
                duration = float(kind[len("silent="):])
            except ValueError:
                raise ValueError(f"fault {text!r}: silent=S needs a number of seconds") from None
            if not (duration > 0 and math.isfinite(duration)):
                raise ValueError(f"fault {text!r}: silent=S needs a positive, finite S")
            kind = "silent"
        if kind not in FAULT_KINDS:
            raise ValueError(f"fault {text!r}: unknown kind {kind!r} (one of {', '.join(FAULT_KINDS[:-1])}, silent=S)")
        try:
            at_s = float(at)
        except ValueError:
            raise ValueError(f"fault {text!r}: T_S must be a number of seconds") from None
        if not (at_s >= 0 and math.isfinite(at_s)):
            raise ValueError(f"fault {text!r}: T_S must be zero or positive")
        sid_text = sid_text.strip()
        sid: int | None = None
        if not (kind == "silent" and sid_text in ("*", "")):
            try:
                sid = int(sid_text)
            except ValueError:
                raise ValueError(f"fault {text!r}: ID must be a servo ID (or * for silent)") from None
            if not 0 <= sid <= 252:
                raise ValueError(f"fault {text!r}: ID must be in 0..252")
            if kind == "silent":
                sid = None
        return cls(sid, kind, at_s, duration)

    def __str__(self) -> str:
        sid = "*" if self.servo_id is None else str(self.servo_id)
        kind = f"silent={self.duration_s:g}" if self.kind == "silent" else self.kind
        return f"{sid}:{kind}@{self.at_s:g}"

_CRC_TABLE: list[int] = []
for _i in range(256):
    _c = _i << 8
    for _ in range(8):
        _c = ((_c << 1) ^ 0x8005) if _c & 0x8000 else (_c << 1)
    _CRC_TABLE.append(_c & 0xFFFF)


def crc16(data: bytes | bytearray | Iterable[int]) -> int:
    """CRC-16 of the Dynamixel protocol 2.0 (poly 0x8005, init 0, no reflection)."""
    crc = 0
    for b in bytes(data):
        crc = ((crc << 8) ^ _CRC_TABLE[((crc >> 8) ^ b) & 0xFF]) & 0xFFFF
    return crc


def stuff(body: bytes) -> bytes:
    """Byte stuffing: after every ``FF FF FD`` inside ``body`` insert ``FD``."""
    out = bytearray()
    for b in body:
        out.append(b)
        if b == 0xFD and len(out) >= 3 and out[-3] == 0xFF and out[-2] == 0xFF:
            out.append(0xFD)
    return bytes(out)


def unstuff(body: bytes) -> bytes:
    """Undo :func:`stuff` (drop the ``FD`` after every ``FF FF FD``)."""
    out = bytearray()
    i = 0
    while i < len(body):
        out.append(body[i])
        if body[i] == 0xFD and len(out) >= 3 and out[-3] == 0xFF and out[-2] == 0xFF \
                and i + 1 < len(body) and body[i + 1] == 0xFD:
            i += 1
        i += 1
    return bytes(out)


def build_packet(servo_id: int, instruction: int, params: bytes = b"") -> bytes:
    """A complete protocol 2.0 packet (header, ID, length, stuffed instruction + params, CRC)."""
    body = stuff(bytes([instruction]) + bytes(params))
    n = len(body) + 2
    pkt = HEADER + bytes([servo_id, n & 0xFF, n >> 8]) + body
    c = crc16(pkt)
    return pkt + bytes([c & 0xFF, c >> 8])


def _status(servo_id: int, error: int, params: bytes = b"") -> bytes:
    return build_packet(servo_id, INST["status"], bytes([error]) + bytes(params))


@dataclass
class EmulatedServo:
    """One emulated servo: its control table and a speed-limited motor."""

    servo_id: int
    model: str = "XL430"
    speed_ticks_per_s: float = 3000.0
    table: bytearray = field(default_factory=lambda: bytearray(TABLE_SIZE))
    position: float = 2048.0
    last_update_s: float | None = None
    stalled: bool = False
    stalled_for_s: float = 0.0
    dropped: bool = False

    def __post_init__(self) -> None:
        self.set("model_number", MODEL_NUMBERS.get(self.model, 1060))
        self.set("firmware_version", 46)
        self.set("id", self.servo_id)
        self.set("baud_rate", 3)
        self.set("operating_mode", 3)
        self.set("temperature_limit", TEMPERATURE_LIMIT_C)
        self.set("shutdown", SHUTDOWN_DEFAULT)
        self.set("max_voltage_limit", round(MAX_VOLTAGE_V * 10))
        self.set("min_voltage_limit", round(MIN_VOLTAGE_V * 10))
        self.set("max_position_limit", 4095)
        self.set("min_position_limit", 0)
        self.set("status_return_level", 2)
        self.set("goal_position", int(self.position))
        self.set("present_position", int(self.position))
        self.set("present_input_voltage", 120)
        self.set("present_temperature", 30)

    def get(self, name: str) -> int:
        addr, size = ADDR[name]
        v = int.from_bytes(self.table[addr:addr + size], "little", signed=(name == "present_load"))
        return v

    def set(self, name: str, value: int) -> None:
        addr, size = ADDR[name]
        signed = name in ("present_load", "present_velocity", "present_position", "goal_position")
        self.table[addr:addr + size] = int(value).to_bytes(size, "little", signed=signed)

    def advance(self, now_s: float) -> None:
        """Move the present position toward the goal for the time since the last call."""
        if self.last_update_s is None:
            self.last_update_s = now_s
            return
        dt = max(0.0, now_s - self.last_update_s)
        self.last_update_s = now_s
        if not self.get("torque_enable"):
            self.set("present_velocity", 0)
            self.set("moving", 0)
            return
        goal = float(int.from_bytes(self.table[116:120], "little", signed=True))
        if self.stalled:  # the motor is stuck: it pushes with all it has and does not move
            self.set("present_load", 1000 if goal >= self.position else -1000)
            self.set("moving", 0)
            self.stalled_for_s += dt
            if self.stalled_for_s >= STALL_OVERLOAD_S:
                self.latch_error(ERROR_OVERLOAD)
            return
        step = self.speed_ticks_per_s * dt
        d = goal - self.position
        self.position = goal if abs(d) <= step else self.position + step * (1 if d > 0 else -1)
        self.set("present_position", int(round(self.position)))
        self.set("moving", int(abs(goal - self.position) > 0.5))

    def write(self, addr: int, data: bytes) -> int:
        """Write ``data`` at ``addr``; return the status error byte (0 = done)."""
        end = addr + len(data)
        if not data or end > TABLE_SIZE:
            return ERR_ACCESS
        torque_on = bool(self.table[64])
        for a in range(addr, end):
            if a < _EEPROM_END:
                if torque_on:
                    return ERR_ACCESS
            elif a not in _RW_RAM:
                return ERR_ACCESS
        if addr <= 116 < end or addr < 120 <= end:
            if not (addr <= 116 and end >= 120):
                return ERR_DATA_LENGTH
            goal = int.from_bytes(data[116 - addr:120 - addr], "little", signed=True)
            lo = int.from_bytes(self.table[52:56], "little", signed=True)
            hi = int.from_bytes(self.table[48:52], "little", signed=True)
            if not lo <= goal <= hi:
                return ERR_DATA_LIMIT
        if addr <= 11 < end and data[11 - addr] not in (0, 1, 3, 4, 16):
            return ERR_DATA_RANGE
        self.table[addr:end] = data
        if addr <= 64 < end and self.shut_down:
            self.table[64] = 0  # torque stays off until a reboot
        return 0

    def read(self, addr: int, length: int) -> tuple[int, bytes]:
        if length <= 0 or addr + length > TABLE_SIZE:
            return ERR_ACCESS, b""
        return 0, bytes(self.table[addr:addr + length])

    def latch_error(self, bits: int) -> None:
        """Set hardware error bits; bits in the Shutdown register drop the torque (as an XL430 does)."""
        self.table[70] |= int(bits) & 0xFF
        if not xl430.torque_allowed(self.table[70], self.table[63]):
            self.table[64] = 0

    @property
    def shut_down(self) -> bool:
        return not xl430.torque_allowed(self.table[70], self.table[63])

    @property
    def error_flag(self) -> int:
        """The alert bit of status packets (set while a hardware error is latched)."""
        return ERR_ALERT if self.table[70] else 0


class DynamixelEmulator:
    """Emulated Dynamixel servos on a pseudo-terminal, served from a thread.

    Parameters
    ----------
    servos : mapping ``{id: model}`` or iterable of IDs (model XL430)
        The servos on the emulated bus.
    speed_ticks_per_s : float
        Speed at which a torqued servo moves toward its goal (ticks/s).
    time_source : callable returning seconds, optional
        Clock of the motor model (default ``time.monotonic``).
    faults : iterable of :class:`FaultSpec`
        Faults to inject, each at its time counted from the first packet.
    faults_wait : bool
        Count the faults' times from :meth:`start_fault_clock` instead (none fires before it is called).

    Use as a context manager, or ``start()`` / ``stop()``; ``port_name`` is
    the device for ``PortHandler`` / ``--port``.
    """

    def __init__(self, servos: Mapping[int, str] | Iterable[int], speed_ticks_per_s: float = 3000.0,
                 time_source: Callable[[], float] | None = None, faults: Iterable[FaultSpec] = (),
                 faults_wait: bool = False) -> None:
        models = dict(servos) if isinstance(servos, Mapping) else {int(i): "XL430" for i in servos}
        self._lock = threading.Lock()
        self._time = time_source or time.monotonic
        self.servos: dict[int, EmulatedServo] = {
            int(i): EmulatedServo(int(i), m, speed_ticks_per_s) for i, m in sorted(models.items())}
        self._master: int | None = None
        self._slave: int | None = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self.port_name = ""
        self.packets = 0
        self.crc_errors = 0
        self.faults: tuple[FaultSpec, ...] = tuple(faults)
        for f in self.faults:
            if f.servo_id is not None and f.servo_id not in self.servos:
                raise ValueError(f"fault {f}: no servo {f.servo_id} on the emulated bus")
        self.fired: list[tuple[float, FaultSpec]] = []   # (time since the first packet, fault), as they fire
        self._pending = list(self.faults)
        self._t_first: float | None = None
        self._faults_wait = bool(faults_wait)
        self._silent_until = -math.inf
        self.on_fault: Callable[[float, FaultSpec], None] | None = None

    # -- lifecycle ---------------------------------------------------------------
    def start(self) -> DynamixelEmulator:
        if self._thread is not None:
            return self
        master, slave = os.openpty()
        tty.setraw(slave)
        tty.setraw(master)
        self._master, self._slave = master, slave
        self.port_name = os.ttyname(slave)
        self._stop.clear()
        self._thread = threading.Thread(target=self._serve, name="dynamixel-emulator", daemon=True)
        self._thread.start()
        log.info("dynamixel emulator on %s (%d servos)", self.port_name, len(self.servos))
        return self

    def stop(self) -> None:
        """Stop the thread and close the pty (idempotent)."""
        if self._thread is not None:
            self._stop.set()
            self._thread.join(timeout=2.0)
            self._thread = None
        for fd in (self._master, self._slave):
            if fd is not None:
                with contextlib.suppress(OSError):
                    os.close(fd)
        self._master = self._slave = None

    def __enter__(self) -> DynamixelEmulator:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    @classmethod
    def from_servo_map(cls, servo_map: ServoMap, speed_ticks_per_s: float = 3000.0,
                       time_source: Callable[[], float] | None = None,
                       faults: Iterable[FaultSpec] = (), faults_wait: bool = False) -> DynamixelEmulator:
        """Every servo of a :class:`~arcnav.robot.servomap.ServoMap`, each resting at its zero."""
        emu = cls({s.id: s.model for s in servo_map.all_servos}, speed_ticks_per_s, time_source, faults,
                  faults_wait)
        for s in servo_map.all_servos:
            emu.set_position(s.id, s.zero_ticks)
        return emu

    # -- test hooks ----------------------------------------------------------------
    def set_position(self, servo_id: int, ticks: int) -> None:
        """Put a servo at ``ticks`` (present and goal), as if moved by hand with torque off."""
        with self._lock:
            s = self._servo(servo_id)
            s.position = float(ticks)
            s.set("present_position", int(ticks))
            s.set("goal_position", int(ticks))

    def _servo(self, servo_id: int) -> EmulatedServo:
        return self.servos[int(servo_id)]

    def set_load(self, servo_id: int, load_permille: int) -> None:
        """Present load (signed, 0.1 % units, -1000..1000), e.g. an antenna pushed by an obstacle."""
        with self._lock:
            self._servo(servo_id).set("present_load", max(-1000, min(1000, int(load_permille))))

    def set_hardware_error(self, servo_id: int, bits: int) -> None:
        """Hardware error status bits (0x01 voltage, 0x04 overheating, 0x20 overload, ...), without shutdown."""
        with self._lock:
            self._servo(servo_id).table[70] = int(bits) & 0xFF

    def inject(self, fault: FaultSpec) -> None:
        """Apply a fault now (what a scheduled :class:`FaultSpec` does when its time comes)."""
        with self._lock:
            self._apply(fault, self._time())

    def _apply(self, f: FaultSpec, now: float) -> None:
        elapsed = 0.0 if self._t_first is None else now - self._t_first
        self.fired.append((elapsed, f))
        log.info("emulator: fault %s fired at %.3f s", f, elapsed)
        if f.kind == "silent":
            self._silent_until = now + f.duration_s
        else:
            assert f.servo_id is not None
            s = self.servos[int(f.servo_id)]
            if f.kind == "overheat":
                s.set("present_temperature", 85)
                s.latch_error(ERROR_OVERHEATING)
            elif f.kind == "undervoltage":
                s.set("present_input_voltage", 85)
                s.latch_error(ERROR_INPUT_VOLTAGE)
            elif f.kind == "overload":
                s.set("present_load", 1000)
                s.latch_error(ERROR_OVERLOAD)
            elif f.kind == "stall":
                s.stalled = True
            elif f.kind == "drop":
                s.dropped = True
        if self.on_fault is not None:
            self.on_fault(elapsed, f)

    def start_fault_clock(self) -> None:
        """Count the scheduled faults' times from now (with ``faults_wait``, nothing fired before).

        A test that wants a fault mid-run calls this once the robot is open: on a loaded machine opening
        the bus (ping, mode, torque on) can take longer than the fault's delay, and the fault would then
        hit the set-up instead of the run."""
        with self._lock:
            self._faults_wait = False
            self._t_first = self._time()

    def _fire_due(self, now: float) -> None:
        if self._faults_wait:
            return
        if self._t_first is None:
            self._t_first = now
        elapsed = now - self._t_first
        due = [f for f in self._pending if f.at_s <= elapsed + 1e-12]
        for f in due:
            self._pending.remove(f)
            self._apply(f, now)

    def set_voltage(self, servo_id: int, volts: float) -> None:
        with self._lock:
            self._servo(servo_id).set("present_input_voltage", int(round(volts * 10)))

    def set_temperature(self, servo_id: int, celsius: int) -> None:
        with self._lock:
            self._servo(servo_id).set("present_temperature", int(celsius))

    def present_ticks(self, servo_id: int) -> int:
        with self._lock:
            return self._servo(servo_id).get("present_position")

    def goal_ticks(self, servo_id: int) -> int:
        with self._lock:
            s = self._servo(servo_id)
            return int.from_bytes(s.table[116:120], "little", signed=True)

    def torque(self, servo_id: int) -> bool:
        """Torque enable of a servo, read inside the emulator (also for a servo that left the bus)."""
        with self._lock:
            return bool(self._servo(servo_id).table[64])

    def powered(self) -> list[int]:
        """The servos whose torque is on."""
        with self._lock:
            return [i for i, s in self.servos.items() if s.table[64]]

    # -- serving -----------------------------------------------------------------
    def _serve(self) -> None:
        buf = bytearray()
        assert self._master is not None
        fd = self._master
        while not self._stop.is_set():
            try:
                r, _, _ = select.select([fd], [], [], 0.05)
            except (OSError, ValueError):
                break
            if not r:
                continue
            try:
                chunk = os.read(fd, 4096)
            except OSError:
                break
            if not chunk:
                break
            buf.extend(chunk)
            for reply in self._consume(buf):
                try:
                    os.write(fd, reply)
                except OSError:
                    return

    def _consume(self, buf: bytearray) -> list[bytes]:
        """Parse every complete packet at the front of ``buf`` (removed); return the replies."""
        replies: list[bytes] = []
        while True:
            i = buf.find(HEADER)
            if i < 0:
                # keep a possible partial header
                del buf[:max(0, len(buf) - 3)]
                return replies
            if i:
                del buf[:i]
            if len(buf) < 7:
                return replies
            n = buf[5] | (buf[6] << 8)
            if n < 3 or n > 1024:
                del buf[:1]
                continue
            total = 7 + n
            if len(buf) < total:
                return replies
            pkt = bytes(buf[:total])
            del buf[:total]
            replies.extend(self.handle_packet(pkt))

    def handle_packet(self, pkt: bytes) -> list[bytes]:
        """The replies (status packets) to one complete instruction packet."""
        self.packets += 1
        sid = pkt[4]
        crc = pkt[-2] | (pkt[-1] << 8)
        if crc16(pkt[:-2]) != crc:
            self.crc_errors += 1
            log.debug("bad CRC for ID %d", sid)
            return [_status(sid, ERR_CRC)] if sid in self.servos and not self.servos[sid].dropped else []
        body = unstuff(pkt[7:-2])
        inst, params = body[0], body[1:]
        with self._lock:
            now = self._time()
            self._fire_due(now)
            for s in self.servos.values():
                s.advance(now)
            if now < self._silent_until:
                return []  # the bus is silent: nothing is received, nothing answered
            return self._dispatch(sid, inst, params)

    def _dispatch(self, sid: int, inst: int, p: bytes) -> list[bytes]:
        live = {i: s for i, s in self.servos.items() if not s.dropped}
        if inst == INST["ping"]:
            targets = list(live) if sid == BROADCAST_ID else ([sid] if sid in live else [])
            out = []
            for t in targets:
                s = self.servos[t]
                out.append(_status(t, s.error_flag, bytes(s.table[0:2] + s.table[6:7])))
            return out
        if inst == INST["sync_write"]:
            if sid != BROADCAST_ID or len(p) < 4:
                return []
            addr, length = p[0] | (p[1] << 8), p[2] | (p[3] << 8)
            rec = 1 + length
            data = p[4:]
            for k in range(0, len(data) - rec + 1, rec):
                t = data[k]
                if t in live:
                    live[t].write(addr, bytes(data[k + 1:k + rec]))
            return []
        if inst == INST["sync_read"]:
            if sid != BROADCAST_ID or len(p) < 4:
                return []
            addr, length = p[0] | (p[1] << 8), p[2] | (p[3] << 8)
            out = []
            for t in p[4:]:
                if t in live:
                    s = live[t]
                    err, data = s.read(addr, length)
                    out.append(_status(t, err | s.error_flag, data))
            return out
        if sid == BROADCAST_ID and inst == INST["write"] and len(p) >= 3:
            for s in live.values():  # a broadcast write is applied by every servo, answered by none
                s.write(p[0] | (p[1] << 8), bytes(p[2:]))
            return []
        if sid not in live:
            return []  # unknown ID, a servo off the bus (or a broadcast READ): no reply
        s = live[sid]
        if inst == INST["read"]:
            if len(p) != 4:
                return [_status(sid, ERR_DATA_LENGTH | s.error_flag)]
            err, data = s.read(p[0] | (p[1] << 8), p[2] | (p[3] << 8))
            return [_status(sid, err | s.error_flag, data)]
        if inst == INST["write"]:
            if len(p) < 3:
                return [_status(sid, ERR_DATA_LENGTH | s.error_flag)]
            err = s.write(p[0] | (p[1] << 8), bytes(p[2:]))
            return [_status(sid, err | s.error_flag)]
        return [_status(sid, ERR_INSTRUCTION | s.error_flag)]
