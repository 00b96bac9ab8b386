"""``arcnav serve`` as a client sees it: a ready line, one response line per request in order, bad requests
answered (the service goes on), exit codes, the Unix-socket mode, and a stop by SIGTERM."""
from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from arcnav.cli.main import run

REPO = Path(__file__).resolve().parents[1]
MAP = REPO / "maps" / "wall_corner.yaml"


def _serve(args, **kw):
    env = dict(os.environ)
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    return subprocess.Popen([sys.executable, "-m", "arcnav.cli.main", "serve", *args], cwd=REPO, env=env,
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


def _plan_req(i, **kw):
    return json.dumps({"id": i, "start": [2.0, 3.0, 0.0], "goal": [11.0, 9.0, 0.0],
                       "goal_tolerance": {"xy_m": 0.4, "theta_rad": 3.2}, **kw})


def test_stdin_requests_get_one_line_each_in_order(lib_file):
    proc = _serve([str(MAP), "--library", str(lib_file)])
    lines = [_plan_req(1), "not json", "", json.dumps({"id": 3, "op": "ping"}), _plan_req(4, goal=[-3, 0, 0]),
             _plan_req(5, time_limit_s=2.0)]
    out, err = proc.communicate("\n".join(lines) + "\n", timeout=300)
    assert proc.returncode == 0, err
    resp = [json.loads(s) for s in out.splitlines()]
    assert resp[0]["status"] == "ready" and resp[0]["maps"] == ["wall_corner"]
    assert [r["id"] for r in resp[1:]] == [1, None, 3, 4, 5]
    assert [r["status"] for r in resp[1:]] == ["solved", "error", "ok", "error", "solved"]
    assert resp[1]["plan"]["steps"] == resp[5]["plan"]["steps"]        # deterministic, whatever the load
    assert "outside the map" in resp[4]["error"]
    assert "Traceback" not in err


def test_bad_start_up_input_is_one_line_and_exit_2(tmp_path, lib_file, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("image: nowhere.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n")
    assert run(["serve", str(bad), "--library", str(lib_file)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "bad.yaml" in err[0]
    assert run(["serve", str(MAP), "--time-limit", "-1"]) == 2
    assert "--time-limit" in capsys.readouterr().err
    f = tmp_path / "plain"
    f.write_text("x")
    assert run(["serve", str(MAP), "--library", str(lib_file), "--socket", str(f)]) == 2
    assert "not a socket" in capsys.readouterr().err
    assert f.read_text() == "x"


def _wait_ready(proc):
    line = proc.stdout.readline()
    assert line, proc.stderr.read()
    assert json.loads(line)["status"] == "ready"


def test_sigterm_ends_the_service_with_143(lib_file):
    proc = _serve([str(MAP), "--library", str(lib_file)])
    _wait_ready(proc)
    proc.stdin.write(json.dumps({"id": 1, "op": "ping"}) + "\n")
    proc.stdin.flush()
    assert json.loads(proc.stdout.readline())["status"] == "ok"
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143
    assert "SIGTERM" in err and "Traceback" not in err


@pytest.mark.skipif(not hasattr(socket, "AF_UNIX"), reason="no Unix-domain sockets")
def test_the_socket_mode_serves_clients_one_after_another(lib_file, tmp_path):
    path = tmp_path / "plan.sock"
    proc = _serve([str(MAP), "--library", str(lib_file), "--socket", str(path)])
    try:
        _wait_ready(proc)
        for round_ in range(2):
            with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as c:
                c.connect(str(path))
                f = c.makefile("rw", encoding="utf-8", newline="\n")
                assert json.loads(f.readline())["status"] == "ready"
                f.write(_plan_req(round_) + "\n")
                f.flush()
                r = json.loads(f.readline())
                assert (r["id"], r["status"]) == (round_, "solved")
                assert r["plan"]["steps"]
    finally:
        proc.send_signal(signal.SIGINT)
        proc.communicate(timeout=60)
    assert proc.returncode == 130
    deadline = time.monotonic() + 5
    while path.exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not path.exists()
