"""``arcnav robot check|emulate``: the table, one-line errors, exit codes."""
from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import yaml

from arcnav.cli.main import run
from arcnav.robot.emulator import DynamixelEmulator
from arcnav.robot.servomap import load_servo_map

REPO = Path(__file__).resolve().parents[1]
MAP = REPO / "robots" / "robophysical.servos.yaml"
SMAP = load_servo_map(MAP)


def _one_error_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith("arcnav: error:") and "Traceback" not in err[0]
    return err[0]


def test_check_prints_every_servo(capsys):
    with DynamixelEmulator.from_servo_map(SMAP) as emu:
        code = run(["robot", "check", "--port", emu.port_name, "--servo-map", str(MAP)])
    out = capsys.readouterr().out
    assert code == 0, out
    for s in SMAP.all_servos:
        assert s.name in out
    assert len(re.findall(r"\bok\b", out)) == len(SMAP.all_servos)


def test_check_faults_exit_1(capsys):
    with DynamixelEmulator.from_servo_map(SMAP) as emu:
        emu.set_temperature(3, 90)
        code = run(["robot", "check", "--port", emu.port_name, "--servo-map", str(MAP)])
    captured = capsys.readouterr()
    assert code == 1
    assert "temperature" in captured.out
    assert "1 servo(s) with faults" in captured.err


def test_check_missing_servo_and_port_are_one_line_exit_2(capsys, tmp_path):
    ids = {s.id: s.model for s in SMAP.all_servos if s.name != "step_R2"}
    with DynamixelEmulator(ids) as emu:
        code = run(["robot", "check", "--port", emu.port_name, "--servo-map", str(MAP)])
    assert code == 2
    line = _one_error_line(capsys)
    assert f"ID {SMAP.by_name('step_R2').id} (step_R2)" in line
    missing = str(tmp_path / "ttyUSB7")
    assert run(["robot", "check", "--port", missing, "--servo-map", str(MAP)]) == 2
    assert f"{missing}: cannot open the serial port" in _one_error_line(capsys)


def test_bad_servo_map_is_one_line_exit_2(capsys, tmp_path):
    doc = yaml.safe_load(MAP.read_text())
    doc["joints"][1]["id"] = doc["joints"][0]["id"]
    bad = tmp_path / "dup.servos.yaml"
    bad.write_text(yaml.safe_dump(doc))
    assert run(["robot", "emulate", "--servo-map", str(bad)]) == 2
    assert f"{bad}: duplicate servo ID" in _one_error_line(capsys)


def test_emulate_prints_a_usable_port():
    proc = subprocess.Popen([sys.executable, "-m", "arcnav.cli.main", "robot", "emulate", "--servo-map", str(MAP),
                             "--duration-s", "20"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            cwd=REPO)
    try:
        port = proc.stdout.readline().strip()
        assert port.startswith("/dev/")
        check = subprocess.run([sys.executable, "-m", "arcnav.cli.main", "robot", "check", "--port", port,
                                "--servo-map", str(MAP)], capture_output=True, text=True, cwd=REPO, timeout=60)
        assert check.returncode == 0, check.stderr
        assert "antenna" in check.stdout
    finally:
        proc.terminate()
        proc.wait(timeout=10)


def test_check_shows_torque(capsys):
    with DynamixelEmulator.from_servo_map(SMAP) as emu:
        from arcnav.robot.dynamixel_bus import DynamixelBus  # noqa: PLC0415

        with DynamixelBus.open(emu.port_name, SMAP.ids) as bus:
            bus.set_torque(True, ids=[3])
        code = run(["robot", "check", "--port", emu.port_name, "--servo-map", str(MAP)])
    out = capsys.readouterr().out
    assert code == 0
    cells = {}
    for ln in out.splitlines():
        parts = [c.strip() for c in re.split(r"[│|]", ln) if c.strip()]
        if parts and parts[0].startswith("yaw_"):
            cells[parts[0]] = parts
    assert cells["yaw_3"][4] == "on" and cells["yaw_2"][4] == "off"


def test_emulate_with_faults_prints_them_and_the_torque_state(capsys):
    code = run(["robot", "emulate", "--servo-map", str(MAP), "--duration-s", "0.3", "--fault", "3:overheat@0",
                "--fault", "*:silent=0.1@0"])
    err = capsys.readouterr().err
    assert code == 0
    assert "faults: 3:overheat@0, *:silent=0.1@0" in err
    assert "stopped; torque on: none" in err


def test_emulate_bad_fault_spec_is_one_line_exit_2(capsys):
    assert run(["robot", "emulate", "--servo-map", str(MAP), "--fault", "3:smoke@1"]) == 2
    assert "--fault" in _one_error_line(capsys)
    assert run(["robot", "emulate", "--servo-map", str(MAP), "--fault", "99:drop@1"]) == 2
    assert "no servo 99" in _one_error_line(capsys)
