"""Protocol 2.0: CRC and stuffing against the e-manual packets and the SDK; the real SDK talking to the emulator."""
from __future__ import annotations

from pathlib import Path

import dynamixel_sdk as sdk
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from arcnav.errors import InputError
from arcnav.robot.dynamixel_bus import DynamixelBus, HardwareError
from arcnav.robot.emulator import DynamixelEmulator, build_packet, crc16, stuff, unstuff
from arcnav.robot.servomap import load_servo_map

REPO = Path(__file__).resolve().parents[1]
SMAP = load_servo_map(REPO / "robots" / "robophysical.servos.yaml")

# Instruction and status packets printed in the Robotis e-manual (Protocol 2.0), CRC included.
EMANUAL = [
    "FF FF FD 00 01 03 00 01 19 4E",                                     # ping ID 1
    "FF FF FD 00 01 07 00 55 00 06 04 26 65 5D",                         # ping status (model 1030, fw 38)
    "FF FF FD 00 01 07 00 02 84 00 04 00 1D 15",                         # read present position
    "FF FF FD 00 01 08 00 55 00 A6 00 00 00 8C C0",                      # its status (166)
    "FF FF FD 00 01 09 00 03 74 00 00 02 00 00 CA 89",                   # write goal position 512
    "FF FF FD 00 01 04 00 55 00 A1 0C",                                  # write status
    "FF FF FD 00 FE 09 00 82 84 00 04 00 01 02 CE FA",                   # sync read IDs 1, 2
    "FF FF FD 00 FE 11 00 83 74 00 04 00 01 96 00 00 00 02 AA 00 00 00 82 87",  # sync write 150, 170
]


@pytest.mark.parametrize("hexpkt", EMANUAL)
def test_crc_of_emanual_packets(hexpkt):
    pkt = bytes.fromhex(hexpkt)
    assert crc16(pkt[:-2]) == pkt[-2] | (pkt[-1] << 8)
    # and the builder reproduces the whole packet from ID, instruction and parameters
    assert build_packet(pkt[4], pkt[7], pkt[8:-2]) == pkt


@given(st.binary(max_size=64))
def test_crc_matches_the_sdk_table(data):
    ph = sdk.PacketHandler(2.0)
    assert crc16(data) == ph.updateCRC(0, list(data), len(data))


@given(st.binary(max_size=40))
def test_stuffing_round_trip(data):
    s = stuff(data)
    assert unstuff(s) == data
    assert b"\xff\xff\xfd" not in s.replace(b"\xff\xff\xfd\xfd", b"")


def test_stuffing_example():
    assert stuff(bytes.fromhex("01 FF FF FD 02")) == bytes.fromhex("01 FF FF FD FD 02")


class FakeTime:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


@pytest.fixture
def rig():
    clock = FakeTime()
    emu = DynamixelEmulator.from_servo_map(SMAP, speed_ticks_per_s=1000.0, time_source=clock).start()
    bus = DynamixelBus.open(emu.port_name, SMAP.ids, baud_rate=SMAP.baud_rate)
    yield emu, bus, clock
    bus.close()
    emu.stop()


def test_ping_and_sync_round_trip_all_servos(rig):
    emu, bus, clock = rig
    models = bus.ping_all({s.id: s.name for s in SMAP.all_servos})
    assert models == {s.id: s.model_number for s in SMAP.all_servos}
    bus.set_position_mode()
    assert all(not emu.torque(i) for i in SMAP.ids)
    assert bus.read_present_ticks() == {s.id: s.zero_ticks for s in SMAP.all_servos}
    rng = np.random.default_rng(0)
    goals = {s.id: int(rng.integers(s.min_ticks, s.max_ticks + 1)) for s in SMAP.all_servos}
    bus.write_goal_ticks(goals)
    assert bus.ping(1) == 1090       # a round trip: the (unacknowledged) sync write has been handled
    assert {i: emu.goal_ticks(i) for i in SMAP.ids} == goals
    clock.t += 5.0                     # torque off: nothing moves
    assert bus.read_present_ticks() == {s.id: s.zero_ticks for s in SMAP.all_servos}
    bus.set_torque(True)
    clock.t += 0.1                     # 100 ticks at 1000 ticks/s
    present = bus.read_present_ticks()
    for s in SMAP.all_servos:
        moved = present[s.id] - s.zero_ticks
        want = goals[s.id] - s.zero_ticks
        assert abs(moved) == min(abs(want), 100)
        assert moved * want >= 0
    clock.t += 5.0
    assert bus.read_present_ticks() == goals
    # a status packet can be late on a loaded machine (the pty emulator is a thread of this process): the bus
    # retries then, as it should on a real bus; what must hold is that every value above came back right and
    # that retries stayed rare (the helper runs of 2026-12-25 saw 3 on a machine with both cores busy)
    assert bus.retry_count <= 6


def test_status_reads(rig):
    emu, bus, _ = rig
    a = SMAP.antenna.servo.id
    emu.set_load(a, -321)
    assert bus.read_load_permille(a) == -321
    emu.set_load(a, 250)
    assert bus.read_load_permille(a) == 250
    emu.set_hardware_error(3, 0x24)
    emu.set_voltage(4, 9.6)
    emu.set_temperature(21, 75)
    st_all = bus.read_status_all()
    assert st_all[3][0] == 0x24 and st_all[1] == (0, 12.0, 30)
    assert st_all[4][1] == pytest.approx(9.6) and st_all[21][2] == 75
    assert bus.read_hardware_error(3) == 0x24
    assert bus.read_voltage_v(4) == pytest.approx(9.6)
    assert bus.read_temperature_c(21) == 75


def test_missing_servo_is_named(rig):
    emu, bus, _ = rig
    assert bus.ping(99) is None
    bus2 = DynamixelBus.open(emu.port_name, (1, 99, 2), retries=1)
    try:
        with pytest.raises(HardwareError) as exc:
            bus2.ping_all({99: "yaw_9"})
        assert "do not answer: ID 99 (yaw_9)" in str(exc.value) and "\n" not in str(exc.value)
        with pytest.raises(HardwareError) as exc:
            bus2.read_present_ticks()
        assert exc.value.servo_id == 99
        assert "There is no status packet" in str(exc.value)
        assert bus2.retry_count == 1
    finally:
        bus2.close()


def test_servo_error_status_becomes_hardware_error(rig):
    emu, bus, _ = rig
    sid = 1
    bus.set_torque(True, ids=[sid])
    with pytest.raises(HardwareError) as exc:   # EEPROM (operating mode) with torque on: access error
        bus.write1(sid, 11, 3, what="set position mode")
    assert exc.value.servo_id == sid
    assert "Writing or Reading is not available" in str(exc.value)
    with pytest.raises(HardwareError, match="out of range"):
        bus.write1(2, 11, 7)                    # not an operating mode


def test_bad_crc_gets_a_crc_error_status(rig):
    emu, _, _ = rig
    port = sdk.PortHandler(emu.port_name)
    port.openPort()
    ph = sdk.PacketHandler(2.0)
    try:
        pkt = bytearray(build_packet(1, 0x01))
        pkt[-1] ^= 0xFF
        port.clearPort()
        port.writePort(list(pkt))
        port.setPacketTimeout(11)
        rx, result = ph.rxPacket(port, False)
        assert result == sdk.COMM_SUCCESS
        assert rx[4] == 1 and rx[8] == 0x03
        assert "CRC" in ph.getRxPacketError(rx[8])
        assert emu.crc_errors == 1
    finally:
        port.closePort()


def test_port_that_cannot_be_opened(tmp_path):
    missing = str(tmp_path / "ttyUSB9")
    with pytest.raises(InputError) as exc:
        DynamixelBus.open(missing, [1])
    assert str(exc.value).startswith(missing + ": cannot open the serial port")
    assert "\n" not in str(exc.value)


def test_emulator_stops_cleanly():
    emu = DynamixelEmulator([1, 2]).start()
    name = emu.port_name
    bus = DynamixelBus.open(name, [1, 2])
    assert bus.ping(1) == 1060
    bus.close()
    emu.stop()
    emu.stop()
    assert emu._thread is None


def test_byte_stuffing_round_trip_through_the_sdk(rig):
    """Data containing the header FF FF FD is stuffed by the SDK, unstuffed by the emulator, and back."""
    emu, bus, _ = rig
    port, ph = bus._port, bus._ph
    data = [0xFF, 0xFF, 0xFD, 0x01]
    result, error = ph.writeTxRx(port, 1, 80, 4, data)      # position gains: plain RAM
    assert (result, error) == (sdk.COMM_SUCCESS, 0)
    assert bytes(emu.servos[1].table[80:84]) == bytes(data)
    got, result, error = ph.readTxRx(port, 1, 80, 4)
    assert (result, error) == (sdk.COMM_SUCCESS, 0)
    assert list(got) == data


def test_control_table_rules(rig):
    emu, bus, _ = rig
    port, ph = bus._port, bus._ph
    result, error = ph.write4ByteTxRx(port, 2, 116, 5000)    # beyond the max position limit (48)
    assert result == sdk.COMM_SUCCESS and error == 0x06
    assert "exceeds the limit" in ph.getRxPacketError(error)
    result, error = ph.write2ByteTxRx(port, 2, 132, 10)      # present position is read-only
    assert error == 0x07
    _, result, error = ph.readTxRx(port, 2, 140, 10)         # past the end of the table
    assert error == 0x07
    emu.set_hardware_error(2, 0x04)                          # a latched hardware error raises the alert bit
    _, result, error = ph.read1ByteTxRx(port, 2, 64)
    assert result == sdk.COMM_SUCCESS and error & 0x80
    assert bus.read(2, 64, 1) == 0                           # the bus reads through the alert bit
    ids, result = ph.broadcastPing(port)
    assert result == sdk.COMM_SUCCESS
    assert sorted(ids) == sorted(SMAP.ids)
