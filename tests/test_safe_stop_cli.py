"""Safe stop from the outside: ``arcnav run`` as a process, against the emulator, with faults, signals and IO errors.

Each case checks the contract: the exit code (0 / 1 / 2 / 130 / 143), one line on stderr, every servo's
torque off afterwards (read back inside the emulator), and a log of whole lines ending in a final line
that says what happened.
"""
from __future__ import annotations

import json
import multiprocessing as mp
import os
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from robot_rig import OPEN_MAP, SERVO_MAP_FILE, servo_map, short_library

from arcnav.cli.main import run as cli
from arcnav.primitives.library import library_to_dict, save_library
from arcnav.robot.emulator import DynamixelEmulator, FaultSpec
from arcnav.textio import atomic_write_text

REPO = Path(__file__).resolve().parents[1]
FAST = 30000.0   # servo speed for the ten-fold time-compressed library (see test_robot_safety)


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("safe")
    save_library(short_library(0.4), d / "short.json")
    (d / "open.yaml").write_text(OPEN_MAP)
    # the emulator's motors move only when it handles a packet: on a loaded machine a late thread sees a write and
    # the next read together and reports a tracking error the time-compressed gait did not have; these tests are
    # about the other faults and signals, so tracking errors only warn here
    text = SERVO_MAP_FILE.read_text()
    assert "  tracking_error: stop" in text
    (d / "servos.yaml").write_text(text.replace("  tracking_error: stop", "  tracking_error: warn"))
    return d


def _env():
    env = dict(os.environ)
    env.pop("COLUMNS", None)
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    return env


def _arcnav(args, **kw):
    return subprocess.Popen([sys.executable, "-m", "arcnav.cli.main", *args], cwd=REPO, env=_env(),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


def _errors(stderr: str) -> list[str]:
    assert "Traceback" not in stderr, stderr
    return [x for x in stderr.splitlines() if x.startswith("arcnav:")]


def _log(path: Path) -> list[dict]:
    text = path.read_text()
    assert text == "" or text.endswith("\n"), "a torn last line"
    return [json.loads(x) for x in text.splitlines()]


def _wait_for_cycles(log: Path, n: int, proc, timeout_s: float = 60.0) -> None:
    t_end = time.monotonic() + timeout_s
    while time.monotonic() < t_end:
        if proc.poll() is not None:
            raise AssertionError(f"arcnav ended early: {proc.returncode}\n{proc.stderr.read()}")
        if log.exists() and sum('"type": "cycle"' in x for x in log.read_text().splitlines()) >= n:
            return
        time.sleep(0.02)
    raise AssertionError("no cycles logged")


def _run_args(files, emu, log):
    return ["run", str(files / "open.yaml"), "--library", str(files / "short.json"), "--robot", "dynamixel",
            "--port", emu.port_name, "--servo-map", str(files / "servos.yaml"), "--log", str(log)]


def test_a_fault_on_the_robot_ends_the_run_with_exit_1(files, tmp_path):
    smap = servo_map()
    with DynamixelEmulator.from_servo_map(smap, speed_ticks_per_s=FAST, faults=[FaultSpec.parse("12:overheat@1.5")]) as emu:
        log = tmp_path / "run.jsonl"
        p = _arcnav(_run_args(files, emu, log))
        out, err = p.communicate(timeout=180)
        assert p.returncode == 1, err
        (line,) = _errors(err)
        assert line.startswith("arcnav: run: goal not reached: hardware fault: servo 12 (pitch_2)") and "overheating" in line
        assert emu.powered() == []
    lines = _log(log)
    assert lines[0]["type"] == "header" and lines[-1]["type"] == "final"
    fin = lines[-1]
    assert fin["status"] == "failed" and fin["faults"] and fin["shutdown"]["may_be_powered"] == []
    assert any(f.startswith("servo 12 (pitch_2): hardware error 0x04 (overheating)") for f in fin["faults"])


@pytest.mark.parametrize("signum, twice", [(signal.SIGTERM, False), (signal.SIGINT, True)])
def test_a_signal_mid_run_stops_the_robot_and_ends_the_log(files, tmp_path, signum, twice):
    smap = servo_map()
    with DynamixelEmulator.from_servo_map(smap, speed_ticks_per_s=FAST) as emu:
        log = tmp_path / "run.jsonl"
        p = _arcnav(_run_args(files, emu, log))
        _wait_for_cycles(log, 2, p)
        p.send_signal(signum)
        if twice:
            time.sleep(0.002)
            p.send_signal(signum)
        out, err = p.communicate(timeout=60)
        assert p.returncode == 128 + signum, err
        (line,) = _errors(err)
        name = signal.Signals(signum).name
        assert line.startswith(f"arcnav: run: interrupted ({name}); robot stopped, torque off on all {len(smap.ids)} servos")
        assert emu.powered() == []
    fin = _log(log)[-1]
    assert fin["type"] == "final" and fin["status"] == "interrupted" and name in fin["reason"]


def test_sigterm_while_planning_leaves_a_log_and_no_powered_servo(files, tmp_path):
    smap = servo_map()
    with DynamixelEmulator.from_servo_map(smap, speed_ticks_per_s=FAST) as emu:
        log = tmp_path / "run.jsonl"
        p = _arcnav(_run_args(files, emu, log))
        t_end = time.monotonic() + 30
        while not log.exists() and time.monotonic() < t_end:   # the log is opened before the first plan
            time.sleep(0.01)
        time.sleep(0.3)
        p.send_signal(signal.SIGTERM)
        out, err = p.communicate(timeout=60)
        assert p.returncode == 143, err
        assert len(_errors(err)) == 1
        assert emu.powered() == []
    lines = _log(log)
    assert lines[-1]["type"] == "final" and lines[-1]["status"] == "interrupted"


def test_a_full_disk_mid_run_keeps_whole_lines_and_exits_2(files, tmp_path):
    log = tmp_path / "run.jsonl"
    args = ["run", str(files / "open.yaml"), "--library", str(files / "short.json"), "--log", str(log)]
    # the header (it holds the whole plan) and a few cycle lines fit; the limit cuts one in the middle
    ref = tmp_path / "ref.jsonl"
    assert cli(args[:-1] + [str(ref), "--max-cycles", "3"]) == 1
    ref_lines = ref.read_text().splitlines(keepends=True)
    limit = len(ref_lines[0].encode()) + int(2.5 * len(ref_lines[1].encode()))

    def small_disk():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    p = _arcnav(args, preexec_fn=small_disk)
    out, err = p.communicate(timeout=180)
    assert p.returncode == 2, err
    (line,) = _errors(err)
    assert line.startswith(f"arcnav: error: --log {log}: cannot be written") and "last whole line" in line
    lines = _log(log)          # every line parses: no torn last line
    assert lines and lines[0]["type"] == "header"
    assert log.stat().st_size <= limit


def test_unwritable_outputs_are_found_before_the_run(files, tmp_path):
    log = tmp_path / "run.jsonl"
    for flag, path in (("--json", "/proc/arcnav-plan.json"), ("--rrd", str(tmp_path / "missing" / "r.rrd")),
                       ("--json", str(tmp_path))):
        t0 = time.monotonic()
        code = cli(["run", str(files / "open.yaml"), "--library", str(files / "short.json"), "--log", str(log),
                    flag, path])
        assert code == 2
        assert time.monotonic() - t0 < 5.0       # before planning and running
        assert not log.exists()


def test_a_failed_first_plan_replaces_the_previous_log(tmp_path, capsys):
    old = tmp_path / "run.jsonl"
    old.write_text('{"type": "final", "status": "reached"}\n')
    walled = OPEN_MAP.replace("scenario:", "obstacles:\n  boxes:\n    - {centre: [7.0, 4.0], size: [0.3, 8.0]}\nscenario:")
    (tmp_path / "walled.yaml").write_text(walled)
    code = cli(["run", str(tmp_path / "walled.yaml"), "--log", str(old), "--time-limit", "2"])
    assert code == 1
    lines = _log(old)
    assert [x["type"] for x in lines] == ["header", "final"]
    assert lines[0]["plan"] is None and lines[1]["status"] == "failed" and lines[1]["reason"].startswith("no plan: ")


def test_bad_input_still_leaves_a_log_saying_so(tmp_path, capsys):
    log = tmp_path / "run.jsonl"
    code = cli(["run", str(tmp_path / "nope.yaml"), "--log", str(log)])
    assert code == 2
    lines = _log(log)
    assert [x["type"] for x in lines] == ["header", "final"]
    assert lines[1]["status"] == "error" and "bad input" in lines[1]["reason"] and "nope.yaml" in lines[1]["reason"]


@pytest.mark.parametrize("flag, value", [
    ("--noise", "nan"), ("--noise", "inf"), ("--noise", "-1"), ("--seed", "-1"), ("--seed", str(2**64)),
    ("--turn-scale", "nan"), ("--turn-scale", "0"), ("--drift", "inf"), ("--time-limit", "0"),
    ("--time-limit", "nan"), ("--max-cycles", "0"), ("--resolution", "-0.1"), ("--tracker-port", "70000"),
])
def test_bad_flags_are_one_line_and_exit_2(files, flag, value, capsys):
    code = cli(["run", str(files / "open.yaml"), flag, value])
    assert code == 2
    (line,) = [x for x in capsys.readouterr().err.splitlines() if x.startswith("arcnav:")]
    assert flag in line


@pytest.mark.parametrize("flag, value", [("--weight", "0.5"), ("--risk", "nan"), ("--a3-step", "0"),
                                         ("--time-limit", "inf"), ("--seed", "-3")])
def test_bad_plan_flags_are_one_line_and_exit_2(files, flag, value, capsys):
    code = cli(["plan", str(files / "open.yaml"), flag, value])
    assert code == 2
    (line,) = [x for x in capsys.readouterr().err.splitlines() if x.startswith("arcnav:")]
    assert flag in line


def _bad_library(tmp_path, change):
    d = library_to_dict(short_library(4.0))
    change(d)
    p = tmp_path / "bad.json"
    p.write_text(json.dumps(d))
    return p


def _dup(d):
    d["primitives"].append(dict(d["primitives"][0], id="extra"))


@pytest.mark.parametrize("change, text", [
    (lambda d: d["gait"].__setitem__("period_s", 1e-9), "period_s"),
    (lambda d: d["gait"].__setitem__("period_s", 1e7), "period_s"),
    (lambda d: d["gait"].__setitem__("period_s", 1e300), "period_s"),
    (_dup, "each (a3_deg, k1, direction) must appear once"),
    (lambda d: d["primitives"][3].__setitem__("a3_rad", 0.5), "contradicts a3_deg"),
    (lambda d: d["robot"].__setitem__("body_length_m", 2.0), "n_segments x segment_length_m"),
    (lambda d: d["robot"].__setitem__("n_segments", 7), "n_segments x segment_length_m"),
    (lambda d: d["robot"].__setitem__("body_width_m", 0.3), "contradicts 'robot.segment_width_m'"),
])
def test_bad_library_values_are_refused_naming_the_file(files, tmp_path, capsys, change, text):
    bad = _bad_library(tmp_path, change)
    code = cli(["plan", str(files / "open.yaml"), "--library", str(bad)])
    assert code == 2
    (line,) = [x for x in capsys.readouterr().err.splitlines() if x.startswith("arcnav:")]
    assert str(bad) in line and text in line


def test_the_simulators_success_is_the_true_poses(capsys):
    code = cli(["run", str(REPO / "maps" / "wall_corner.yaml"), "--turn-scale", "2.0", "--no-tracker"])
    err = capsys.readouterr().err
    assert code == 1, err
    (line,) = [x for x in err.splitlines() if x.startswith("arcnav:")]
    assert "true pose" in line or "collided" in line


def _writer(path: str, k: int, rounds: int) -> None:
    for r in range(rounds):
        doc = {"writer": k, "round": r, "payload": ["x" * 64] * (2000 + 37 * k)}
        atomic_write_text(path, json.dumps(doc) + "\n")


def test_concurrent_writers_never_show_a_reader_an_empty_or_torn_file(tmp_path):
    path = tmp_path / "plan.json"
    atomic_write_text(path, json.dumps({"writer": -1}) + "\n")
    ctx = mp.get_context("fork")
    procs = [ctx.Process(target=_writer, args=(str(path), k, 60)) for k in range(4)]
    for p in procs:
        p.start()
    reads = bad = 0
    while any(p.is_alive() for p in procs):
        text = path.read_text()
        reads += 1
        try:
            json.loads(text)
        except ValueError:
            bad += 1
    for p in procs:
        p.join()
    assert reads > 50 and bad == 0
    assert not [q for q in tmp_path.iterdir() if q.name != "plan.json"]   # no temporary file left behind

