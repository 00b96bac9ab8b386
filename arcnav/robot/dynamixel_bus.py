"""The Dynamixel bus: protocol 2.0 over dynamixel-sdk, in ticks and servo IDs.

:class:`DynamixelBus` wraps the SDK's ``PortHandler`` / ``PacketHandler(2.0)``
and one ``GroupSyncWrite`` (goal position, 116/4) and sync reads (present
position, 132/4; voltage and temperature; hardware error status) for the bus's
servos; it implements :class:`arcnav.robot.bus.ServoBus`. Communication
failures become :class:`HardwareError` naming the port, the servo ID and the
SDK's result text; reads are retried ``retries`` times (each retry logged).
Serial-level exceptions inside the SDK (a USB adapter pulled out, a closed
pty) become :class:`HardwareError` too, never a traceback.

Sync reads keep each status packet's error byte: its alert bit (0x80) says a
servo has latched a hardware error, so :attr:`DynamixelBus.alerts` names the
servos in alert after every read (the robot reads register 70 for the cause).

Safety: every SDK transaction runs inside ``transaction_guard()`` (a context
manager factory; the CLI passes one that holds SIGINT/SIGTERM until the
transaction has ended, so an interrupt never leaves the SDK's port marked
busy; a sync read, an instruction packet and then one status packet per servo,
is one transaction); :meth:`recover` resets the port after an interrupted transaction, and
:meth:`torque_off_all` turns torque off on every servo it can reach, best
effort, retrying for :data:`TORQUE_OFF_BUDGET_S` (3 s) on the robot's clock
with a back-off (the port is closed and opened again after a serial-level
error), and says which servos may still be powered.

The only module (with :mod:`arcnav.robot.emulator`) that knows control-table
addresses.
"""
from __future__ import annotations

import contextlib
import logging
import os
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from contextlib import AbstractContextManager
from typing import Any

from arcnav.errors import InputError
from arcnav.robot.bus import TorqueOffReport
from arcnav.robot.clock import Clock, MonotonicClock
from arcnav.robot.xl430 import HARDWARE_ERROR_BITS

__all__ = ["ADDR_OPERATING_MODE", "ADDR_TORQUE_ENABLE", "ADDR_HARDWARE_ERROR", "ADDR_GOAL_POSITION",
           "ADDR_PRESENT_LOAD", "ADDR_PRESENT_POSITION", "ADDR_PRESENT_VOLTAGE", "ADDR_PRESENT_TEMPERATURE",
           "POSITION_MODE", "HARDWARE_ERROR_BITS", "TORQUE_OFF_BUDGET_S", "TORQUE_OFF_FIRST_PAUSE_S",
           "TORQUE_OFF_MAX_PAUSE_S", "HardwareError", "DynamixelBus", "describe_hardware_error"]

log = logging.getLogger(__name__)

ADDR_OPERATING_MODE = 11
ADDR_TORQUE_ENABLE = 64
ADDR_HARDWARE_ERROR = 70
ADDR_GOAL_POSITION = 116
ADDR_PRESENT_LOAD = 126
ADDR_PRESENT_POSITION = 132
ADDR_PRESENT_VOLTAGE = 144
ADDR_PRESENT_TEMPERATURE = 146
POSITION_MODE = 3
BROADCAST_ID = 0xFE
ALERT_BIT = 0x80
#: How long a torque off keeps retrying the servos it has not confirmed (s, on the robot's clock). A USB
#: adapter that resets, or a bus that stalls, is back within a second or two; longer than this the servos are
#: reported as possibly powered (and the operator told to switch the power off).
TORQUE_OFF_BUDGET_S = 3.0
#: The pause after the first round of a torque off that left servos unconfirmed (s); doubled after each round
#: up to :data:`TORQUE_OFF_MAX_PAUSE_S` (0.05, 0.1, 0.2, 0.4, 0.5, 0.5, ... s).
TORQUE_OFF_FIRST_PAUSE_S = 0.05
TORQUE_OFF_MAX_PAUSE_S = 0.5


def describe_hardware_error(bits: int) -> str:
    """``"overheating, overload"`` for the hardware error status byte (``"none"`` for 0)."""
    names = [n for b, n in HARDWARE_ERROR_BITS.items() if bits & b]
    unknown = bits & ~sum(HARDWARE_ERROR_BITS)
    if unknown:
        names.append(f"0x{unknown:02x}")
    return ", ".join(names) if names else "none"


class HardwareError(InputError):
    """A servo did not answer, answered with an error, or the port failed.

    An :class:`~arcnav.errors.InputError` (the CLI prints one line, exit 2):
    what is wrong is outside the program (wiring, power, IDs). ``servo_id`` is
    the servo concerned (``None`` for the whole bus).
    """

    def __init__(self, port: str, servo_id: int | None, message: str) -> None:
        self.servo_id = servo_id
        where = port if servo_id is None else f"{port}: servo {servo_id}"
        super().__init__(where, message)


def _u2s(v: int, bits: int) -> int:
    return v - (1 << bits) if v >= 1 << (bits - 1) else v


class DynamixelBus:
    """Protocol 2.0 bus to a known set of servo IDs.

    Parameters
    ----------
    port : str
        Serial device (``/dev/ttyUSB0``, or an emulator's pty).
    ids : sequence of int
        The servos on the bus, in the order the sync read/write use.
    baud_rate : int
    retries : int
        Extra attempts of a failed read (sync writes get no reply and are not retried).
    transaction_guard : callable returning a context manager, optional
        Entered around every SDK transaction (see the module doc).

    Use :meth:`open` (opens the port; ``InputError`` naming it when it cannot).
    """

    def __init__(self, port: str, ids: Sequence[int], baud_rate: int = 1000000, retries: int = 2,
                 transaction_guard: Callable[[], AbstractContextManager[Any]] | None = None) -> None:
        import dynamixel_sdk as sdk  # noqa: PLC0415

        self._sdk_mod = sdk
        self.port_name = str(port)
        self.ids = tuple(int(i) for i in ids)
        if len(set(self.ids)) != len(self.ids):
            raise ValueError(f"duplicate servo IDs in {self.ids}")
        self.baud_rate = int(baud_rate)
        self.retries = int(retries)
        self.retry_count = 0
        self.transaction_guard = transaction_guard
        self.alerts: frozenset[int] = frozenset()  # servos whose last status packet had the alert bit
        self._port = sdk.PortHandler(self.port_name)
        self._ph = sdk.PacketHandler(2.0)
        self._open = False
        self._sync_write = sdk.GroupSyncWrite(self._port, self._ph, ADDR_GOAL_POSITION, 4)
        self._sync_torque = sdk.GroupSyncWrite(self._port, self._ph, ADDR_TORQUE_ENABLE, 1)
        self._sync_read = sdk.GroupSyncRead(self._port, self._ph, ADDR_PRESENT_POSITION, 4)
        self._sync_read_status = sdk.GroupSyncRead(self._port, self._ph, ADDR_PRESENT_VOLTAGE, 3)
        self._sync_read_error = sdk.GroupSyncRead(self._port, self._ph, ADDR_HARDWARE_ERROR, 1)
        self._sync_read_torque = sdk.GroupSyncRead(self._port, self._ph, ADDR_TORQUE_ENABLE, 1)
        for i in self.ids:
            for g in (self._sync_read, self._sync_read_status, self._sync_read_error, self._sync_read_torque):
                g.addParam(i)

    @classmethod
    def open(cls, port: str, ids: Sequence[int], baud_rate: int = 1000000, retries: int = 2,
             transaction_guard: Callable[[], AbstractContextManager[Any]] | None = None) -> DynamixelBus:
        """Open ``port`` at ``baud_rate``; raise :class:`InputError` naming the port when it cannot."""
        bus = cls(port, ids, baud_rate=baud_rate, retries=retries, transaction_guard=transaction_guard)
        bus._port.baudrate = bus.baud_rate
        try:
            ok = bus._port.openPort()
        except Exception as exc:  # pyserial raises SerialException (an OSError) with the reason
            errno = getattr(exc, "errno", None)
            reason = os.strerror(errno) if isinstance(errno, int) else (str(exc) or type(exc).__name__)
            raise InputError(port, f"cannot open the serial port ({reason})") from None
        if not ok:
            raise InputError(port, f"cannot open the serial port at {baud_rate} baud")
        bus._open = True
        return bus

    @property
    def is_open(self) -> bool:
        return self._open

    def close(self) -> None:
        """Close the port (idempotent; a port that fails to close is logged and counted closed)."""
        if self._open:
            self._open = False
            try:
                self._port.closePort()
            except Exception as exc:  # noqa: BLE001  (the device may be gone already)
                log.warning("%s: closing the port failed: %s", self.port_name, exc)

    def __enter__(self) -> DynamixelBus:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- helpers ---------------------------------------------------------------------
    def _text(self, result: int, error: int = 0) -> str:
        if result != self._sdk_mod.COMM_SUCCESS:
            comm: str = self._ph.getTxRxResult(result)   # dynamixel_sdk is untyped
            return comm
        packet: str = self._ph.getRxPacketError(error)
        return packet

    def _check_open(self) -> None:
        if not self._open:
            raise HardwareError(self.port_name, None, "the port is closed")

    def _guard(self) -> AbstractContextManager[Any]:
        return self.transaction_guard() if self.transaction_guard is not None else contextlib.nullcontext()

    def _sdk(self, what: str, servo_id: int | None, fn: Callable[..., Any], *args: Any) -> Any:
        """One SDK transaction inside the guard; serial-level exceptions become :class:`HardwareError`."""
        self._check_open()
        with self._guard():
            try:
                return fn(*args)
            except Exception as exc:  # noqa: BLE001  (pyserial raises SerialException / OSError / TypeError)
                self._port.is_using = False
                errno = getattr(exc, "errno", None)
                reason = os.strerror(errno) if isinstance(errno, int) else (str(exc) or type(exc).__name__)
                raise HardwareError(self.port_name, servo_id, f"{what}: serial port error ({reason})") from None

    def recover(self) -> None:
        """Make the port usable after an interrupted transaction: clear the SDK's busy flag, drop stale bytes."""
        if not self._open:
            return
        self._port.is_using = False
        for _ in range(2):  # a late status packet may still be on its way
            with contextlib.suppress(Exception):
                self._port.clearPort()
            time.sleep(0.002)

    def _call(self, what: str, servo_id: int, fn: Callable[..., Any], *args: Any) -> Any:
        """Run an SDK TxRx call with retries; return its value (without result/error)."""
        self._check_open()
        last = ""
        for attempt in range(self.retries + 1):
            out = self._sdk(what, servo_id, fn, self._port, servo_id, *args)
            if isinstance(out, tuple) and len(out) == 3:
                value, result, error = out
            else:
                value, (result, error) = None, out
            # error bit 0x80 (alert) only says a hardware error is latched: read 70 for it
            if result == self._sdk_mod.COMM_SUCCESS and (error & 0x7F) == 0:
                return value
            last = self._text(result, error & 0x7F)
            if result == self._sdk_mod.COMM_SUCCESS:
                break  # the servo answered with an error: retrying will not help
            if attempt < self.retries:
                self.retry_count += 1
                log.warning("%s servo %d: %s (retry %d of %d)", what, servo_id, last, attempt + 1, self.retries)
        raise HardwareError(self.port_name, servo_id, f"{what} failed: {last}")

    # -- discovery and modes ------------------------------------------------------------
    def ping(self, servo_id: int) -> int | None:
        """Model number of ``servo_id``, or ``None`` when it does not answer (no retry)."""
        model, result, _error = self._sdk("ping", int(servo_id), self._ph.ping, self._port, int(servo_id))
        if result != self._sdk_mod.COMM_SUCCESS:
            return None
        return int(model)

    def ping_all(self, names: Mapping[int, str] | None = None) -> dict[int, int]:
        """``{id: model number}`` of every servo; raise :class:`HardwareError` naming the missing ones."""
        models: dict[int, int] = {}
        missing: list[int] = []
        for i in self.ids:
            m = self.ping(i)
            if m is None:
                m = self.ping(i)  # one retry: a servo can miss one packet after power-up
            if m is None:
                missing.append(i)
            else:
                models[i] = m
        if missing:
            label = ", ".join(f"{i} ({names[i]})" if names and i in names else str(i) for i in missing)
            raise HardwareError(self.port_name, None,
                                f"{len(missing)} of {len(self.ids)} servo(s) do not answer: ID {label}")
        return models

    def write1(self, servo_id: int, address: int, value: int, what: str = "write") -> None:
        self._call(what, servo_id, lambda port, i: self._ph.write1ByteTxRx(port, i, address, int(value)))

    def read(self, servo_id: int, address: int, size: int, what: str = "read") -> int:
        fn = {1: self._ph.read1ByteTxRx, 2: self._ph.read2ByteTxRx, 4: self._ph.read4ByteTxRx}[size]
        return int(self._call(what, servo_id, fn, address))

    def set_torque(self, on: bool, ids: Iterable[int] | None = None) -> None:
        """Torque enable (64) on or off (raises at the first servo that fails: see :meth:`torque_off_all`)."""
        for i in (self.ids if ids is None else ids):
            self.write1(i, ADDR_TORQUE_ENABLE, 1 if on else 0, what=f"torque {'on' if on else 'off'}")

    def read_torque_enabled(self, servo_id: int) -> bool:
        """Torque enable (64) of one servo."""
        return bool(self.read(servo_id, ADDR_TORQUE_ENABLE, 1, "read torque enable"))

    def torque_off_all(self, budget_s: float | None = None, clock: Clock | None = None) -> TorqueOffReport:
        """Turn torque off on every servo it can reach, retrying for ``budget_s`` on ``clock``; never raises.

        Each round: recover the port (closed and opened again first when the
        last round hit a serial-level error, as a USB adapter that reset
        leaves it), a broadcast write and a sync write of torque enable = 0 to
        the servos not yet confirmed, then a sync read of torque enable
        (servos reading 0 are confirmed), then a plain write and read of each
        servo still unconfirmed. While servos are unconfirmed, rounds repeat
        after a pause of :data:`TORQUE_OFF_FIRST_PAUSE_S` doubling up to
        :data:`TORQUE_OFF_MAX_PAUSE_S`, as long as ``clock`` (default: wall
        time; the robot passes its own) has not passed ``budget_s`` from the
        start: the first round always runs whole, a later one starts at the
        latest at the deadline and skips its one-by-one writes once the
        deadline has passed, so the whole torque off lasts about ``budget_s``
        plus one transaction on a bus that never answers. Servos not confirmed
        by then are :attr:`~arcnav.robot.bus.TorqueOffReport.may_be_powered`.
        """
        clock = clock or MonotonicClock()
        pending = list(self.ids)
        notes: list[str] = []
        if not self._open:
            return TorqueOffReport((), tuple(pending), 0, ("the port is closed",))
        budget_s = max(0.0, float(TORQUE_OFF_BUDGET_S if budget_s is None else budget_s))
        t_start = clock.now()
        deadline = t_start + budget_s
        pause = TORQUE_OFF_FIRST_PAUSE_S
        attempts = 0
        port_failed = False
        while True:
            attempts += 1
            if port_failed and not self._reopen():
                notes.append("the serial port could not be opened again")
            port_failed = False
            self.recover()
            round_notes: list[str] = []
            try:
                self._sdk("broadcast torque off", None, self._ph.write1ByteTxOnly, self._port, BROADCAST_ID,
                          ADDR_TORQUE_ENABLE, 0)
            except HardwareError as exc:
                port_failed = "serial port error" in exc.message
            try:
                g = self._sync_torque
                g.clearParam()
                for i in pending:
                    g.addParam(int(i), [0])
                self._sdk("sync torque off", None, g.txPacket)
            except HardwareError as exc:
                notes.append(exc.message)
                port_failed = port_failed or "serial port error" in exc.message
            confirmed: set[int] = set()
            try:
                got, _ = self._sync_rx(self._sync_read_torque, "torque enable", [(ADDR_TORQUE_ENABLE, 1, False)],
                                       ids=pending, partial=True)
                confirmed = {i for i, v in got.items() if v[0] == 0}
            except HardwareError as exc:
                notes.append(exc.message)
                port_failed = port_failed or "serial port error" in exc.message
            for i in [i for i in pending if i not in confirmed]:
                if attempts > 1 and clock.now() > deadline:
                    break
                try:
                    self._plain_write1(i, ADDR_TORQUE_ENABLE, 0)
                    if self._plain_read1(i, ADDR_TORQUE_ENABLE) == 0:
                        confirmed.add(i)
                except HardwareError as exc:
                    round_notes.append(exc.message)
                    port_failed = port_failed or "serial port error" in exc.message
            pending = [i for i in pending if i not in confirmed]
            now = clock.now()
            if not pending or now >= deadline:
                notes.extend(round_notes)   # the one-by-one failures of the last round only
                break
            clock.sleep_until(min(now + pause, deadline))
            pause = min(2.0 * pause, TORQUE_OFF_MAX_PAUSE_S)
        off = tuple(i for i in self.ids if i not in pending)
        if pending:
            notes.append(f"not confirmed after {attempts} round(s) in {clock.now() - t_start:.2f} s "
                         f"(budget {budget_s:g} s)")
            log.warning("%s: torque off not confirmed for servo(s) %s", self.port_name, ", ".join(map(str, pending)))
        return TorqueOffReport(off, tuple(pending), attempts, tuple(dict.fromkeys(notes)))

    def _reopen(self) -> bool:
        """Close the serial port and open it again (after a serial-level error); False when it cannot be opened."""
        with contextlib.suppress(Exception):
            self._port.closePort()
        try:
            return bool(self._port.openPort())
        except Exception as exc:  # noqa: BLE001  (the device may not be back yet: the next round tries again)
            log.info("%s: opening the port again failed: %s", self.port_name, exc)
            return False

    def _plain_write1(self, servo_id: int, address: int, value: int) -> None:
        """One write attempt (no retries); raise :class:`HardwareError` unless the servo acknowledged it."""
        result, error = self._sdk("write", servo_id, self._ph.write1ByteTxRx, self._port, servo_id, address, value)
        if result != self._sdk_mod.COMM_SUCCESS or error & 0x7F:
            raise HardwareError(self.port_name, servo_id, f"write failed: {self._text(result, error & 0x7F)}")

    def _plain_read1(self, servo_id: int, address: int) -> int:
        value, result, error = self._sdk("read", servo_id, self._ph.read1ByteTxRx, self._port, servo_id, address)
        if result != self._sdk_mod.COMM_SUCCESS or error & 0x7F:
            raise HardwareError(self.port_name, servo_id, f"read failed: {self._text(result, error & 0x7F)}")
        return int(value)

    def set_position_mode(self) -> None:
        """Torque off, then operating mode (11) = 3 (position control) on every servo."""
        self.set_torque(False)
        for i in self.ids:
            self.write1(i, ADDR_OPERATING_MODE, POSITION_MODE, what="set position mode")

    # -- streaming ----------------------------------------------------------------------
    def write_goal_ticks(self, goals: Mapping[int, int]) -> None:
        """Sync write goal positions (116/4) ``{id: ticks}`` in one packet."""
        self._check_open()
        g = self._sync_write
        g.clearParam()
        for i, t in goals.items():
            v = int(t) & 0xFFFFFFFF
            g.addParam(int(i), [v & 0xFF, (v >> 8) & 0xFF, (v >> 16) & 0xFF, (v >> 24) & 0xFF])
        result = self._sdk("sync write of goal positions", None, g.txPacket)
        if result != self._sdk_mod.COMM_SUCCESS:
            raise HardwareError(self.port_name, None, f"sync write of goal positions failed: {self._ph.getTxRxResult(result)}")

    def _sync_rx(self, group: Any, what: str, fields: Sequence[tuple[int, int, bool]], ids: Sequence[int] | None = None,
                 partial: bool = False) -> tuple[dict[int, tuple[int, ...]], dict[int, int]]:
        """One sync read of ``group`` (its parameters set to ``ids``), keeping each status packet's error byte.

        Returns ``({id: field values}, {id: error byte})``. With ``partial`` the
        servos that answered are returned even if some did not; otherwise a
        missing answer raises :class:`HardwareError` (without naming the servo).

        The whole read (the instruction packet and every status packet) is one
        guarded transaction: the SDK leaves the port busy from the instruction
        until the status packets are read, so a signal raised in between would
        leave it refusing every packet ("Port is in use!") with stale answers on
        the line.
        """
        with self._guard():
            return self._sync_rx_in_guard(group, what, fields, ids, partial)

    def _sync_rx_in_guard(self, group: Any, what: str, fields: Sequence[tuple[int, int, bool]], ids: Sequence[int] | None,
                          partial: bool) -> tuple[dict[int, tuple[int, ...]], dict[int, int]]:
        ids = self.ids if ids is None else tuple(int(i) for i in ids)
        if not ids:
            return {}, {}
        if tuple(group.data_dict) != ids:
            group.clearParam()
            for i in ids:
                group.addParam(i)
        start = group.start_address
        size = group.data_length
        result = self._sdk(f"sync read of {what}", None, group.txPacket)
        if result != self._sdk_mod.COMM_SUCCESS:
            raise HardwareError(self.port_name, None, f"sync read of {what} failed: {self._ph.getTxRxResult(result)}")
        out: dict[int, tuple[int, ...]] = {}
        errors: dict[int, int] = {}
        last = ""
        for i in ids:
            data, result, error = self._sdk(f"sync read of {what}", i, self._ph.readRx, self._port, i, size)
            if result != self._sdk_mod.COMM_SUCCESS:
                last = self._ph.getTxRxResult(result)
                if partial:
                    continue
                raise HardwareError(self.port_name, None, f"sync read of {what} failed: {last}")
            vals = []
            for address, fsize, signed in fields:
                off = address - start
                v = int.from_bytes(bytes(data[off:off + fsize]), "little")
                vals.append(_u2s(v, 8 * fsize) if signed else v)
            out[i] = tuple(vals)
            errors[i] = int(error)
        self._port.is_using = False
        return out, errors

    def _sync(self, group: Any, what: str, fields: Sequence[tuple[int, int, bool]]) -> dict[int, tuple[int, ...]]:
        """Sync read ``group`` (retried); ``{id: (value of each (address, size, signed) field)}``.

        Sets :attr:`alerts` to the servos whose status packets carried the alert bit.
        """
        self._check_open()
        last = ""
        for attempt in range(self.retries + 1):
            try:
                out, errors = self._sync_rx(group, what, fields)
            except HardwareError as exc:
                last = exc.message.rsplit(": ", 1)[-1]
                if "serial port error" in exc.message:
                    raise
                if attempt < self.retries:
                    self.retry_count += 1
                    log.warning("sync read of %s: %s (retry %d of %d)", what, last, attempt + 1, self.retries)
                continue
            self.alerts = frozenset(i for i, e in errors.items() if e & ALERT_BIT)
            return out
        raise self._blame(f"sync read of {what} failed: {last}")

    def _blame(self, message: str) -> HardwareError:
        """The error to raise after a failed group transaction: name the servo that is gone, or the bus.

        Pings servos in bus order: the first that does not answer while a later
        one does is the lost servo; when the first three (or all) do not answer,
        the whole bus is silent.
        """
        missing: list[int] = []
        for i in self.ids:
            if self.ping(i) is None:
                missing.append(i)
                if len(missing) >= min(3, len(self.ids)) and len(missing) == self.ids.index(i) + 1:
                    return HardwareError(self.port_name, None, f"{message}; no servo answers (the bus is silent)")
            elif missing:
                return HardwareError(self.port_name, missing[0], message)
        if missing:
            return HardwareError(self.port_name, None if len(missing) == len(self.ids) else missing[0], message)
        return HardwareError(self.port_name, None, message)

    def read_present_ticks(self) -> dict[int, int]:
        """Sync read present positions (132/4): ``{id: ticks}`` (signed)."""
        got = self._sync(self._sync_read, "present position", [(ADDR_PRESENT_POSITION, 4, True)])
        return {i: v[0] for i, v in got.items()}

    def read_status_all(self) -> dict[int, tuple[int, float, int]]:
        """``{id: (hardware error bits, input voltage V, temperature C)}`` in two sync reads."""
        err = self._sync(self._sync_read_error, "hardware error status", [(ADDR_HARDWARE_ERROR, 1, False)])
        vt = self._sync(self._sync_read_status, "voltage and temperature",
                        [(ADDR_PRESENT_VOLTAGE, 2, False), (ADDR_PRESENT_TEMPERATURE, 1, False)])
        return {i: (err[i][0], vt[i][0] / 10.0, vt[i][1]) for i in self.ids}

    # -- single-servo reads -------------------------------------------------------------
    def read_hardware_error(self, servo_id: int) -> int:
        """Hardware error status (70) bits (see :data:`HARDWARE_ERROR_BITS`)."""
        return self.read(servo_id, ADDR_HARDWARE_ERROR, 1, "read hardware error status")

    def read_voltage_v(self, servo_id: int) -> float:
        """Present input voltage (144, 0.1 V units) in volts."""
        return self.read(servo_id, ADDR_PRESENT_VOLTAGE, 2, "read input voltage") / 10.0

    def read_temperature_c(self, servo_id: int) -> int:
        """Present temperature (146) in degrees Celsius."""
        return self.read(servo_id, ADDR_PRESENT_TEMPERATURE, 1, "read temperature")

    def read_load_permille(self, servo_id: int) -> int:
        """Present load (126, signed, 0.1 % of the stall torque)."""
        return _u2s(self.read(servo_id, ADDR_PRESENT_LOAD, 2, "read present load"), 16)

    def read_present_tick(self, servo_id: int) -> int:
        return _u2s(self.read(servo_id, ADDR_PRESENT_POSITION, 4, "read present position"), 32)
