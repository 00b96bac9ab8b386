"""``arcnav serve`` driven as a hostile client would: malformed, huge and deep lines, bad bytes, clients that
hang up, stall or come twenty at once, and signals while an answer is under way (issue 24).

The oracle of every answer is a strict JSON parser (no NaN, no Infinity) and the protocol's own rules: one
answer per non-blank line, ``id`` echoed when it is a JSON scalar, ``status`` one of four words.
"""
from __future__ import annotations

import io
import json
import math
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from planning_fixtures import open_map, small_library

from arcnav.cli.serve_cmd import serve_lines
from arcnav.planning.options import PlannerOptions
from arcnav.planning.serve_protocol import OVERLONG, ServeLimits, answer_line, read_line
from arcnav.planning.service import Planner, handle_request

REPO = Path(__file__).resolve().parents[1]
MAP = REPO / "maps" / "wall_corner.yaml"
STATUSES = {"solved", "no_plan", "error", "ok"}


def strict(line: str) -> dict:
    """Parse as a strict JSON parser would (NaN and Infinity are errors)."""
    def no_constants(name):
        raise ValueError(f"{name} is not JSON")
    assert line.endswith("\n") and line.count("\n") == 1
    return json.loads(line, parse_constant=no_constants)


@pytest.fixture(scope="module")
def service():
    lib = small_library()
    m = open_map(6.0, 4.0)
    planner = Planner(lib, PlannerOptions(time_limit_s=0.5))
    maps = {"open": (m, "open")}
    planner.context(m, key=("map", "open"))
    return lambda req: handle_request(planner, req, maps, "open")


GOOD = b'{"id": 7, "start": [1.5, 2.0, 0.0], "goal": [4.0, 2.0, 0.0], "goal_tolerance": {"xy_m": 0.4, "any_heading": true}}\n'


def test_a_good_request_is_solved(service):
    r = strict(answer_line(GOOD, service))
    assert (r["id"], r["status"]) == (7, "solved")


@pytest.mark.parametrize("line, text", [
    (b'{"start":[2,3,0],"goal":[4,3,0],"risk_k":1e6}', "risk_k"),
    (b"[" * 200_000, "nested deeper"),
    (b'{"id": 1, "start": [[[[[[[[[[[[[[[[[[[[1]]]]]]]]]]]]]]]]]]]]}', "nested deeper"),
    (b'{"id": ' + b"9" * 5000 + b"}", "digits"),
    (b'{"start":[2,3,0],"goal":[4,3,0],"risk_k":1e308}', "risk_k"),
    (b'{"start":[2,3,0],"goal":[4,3,0],"risk_k":1e999}', "out of range"),
    (b'{"id": NaN, "op": "ping"}', "NaN"),
    (b'{"id": 1, "start": [Infinity, 0, 0], "goal": [1, 1, 0]}', "Infinity"),
    (b'{"id": 1, "op": "ping", "x": "\xff\xfe"}', "not UTF-8"),
    (b'{"id": {"a": 1}, "op": "ping"}', "id"),
    (b'{"id": "' + b"x" * 300 + b'", "op": "ping"}', "id"),
    (b'"just a string"', "JSON object"),
    (b"{", "not JSON"),
    (OVERLONG, "longer than"),
    (b'{"start":[2,3,0],"goal":[4,3,0],"time_limit_s":-1}', "time_limit_s"),
    (b'{"start":[2,3,0],"goal":[4,3,0],"goal_tolerance":{"xy_m":1e308}}', "at most"),
    (b'{"start":[2,3,0],"goal":[4,3,0],"seed":' + b"9" * 25 + b"}", "seed"),
    (b'{"start":[1.5,2,0],"goal":[4,2,0],"planner":"nonesuch"}', "nonesuch"),
])
def test_a_hostile_line_gets_an_error_answer(service, line, text):
    r = strict(answer_line(line, service))
    assert r["status"] == "error", r
    assert text in r["error"]
    assert r["id"] in (None, 1)


def test_the_handler_failing_is_an_answer_not_a_dead_service():
    def broken(req):
        raise RuntimeError("a bug")

    def hungry(req):
        raise MemoryError

    r = strict(answer_line(b'{"id": "a", "op": "ping"}', broken))
    assert r == {**r, "id": "a", "status": "error"} and "RuntimeError: a bug" in r["error"]
    r = strict(answer_line(b'{"id": 2}', hungry))
    assert r["id"] == 2 and "out of memory" in r["error"]
    r = strict(answer_line(b'{"id": 3}', lambda req: {"id": 3, "status": "solved", "wall_s": math.nan}))
    assert r["status"] == "error" and r["id"] == 3 and "not JSON" in r["error"]


def test_read_line_drops_an_overlong_line_and_keeps_the_next():
    stream = io.BytesIO(b"a" * 5000 + b"\n" + b"short\n" + b"tail")
    assert read_line(stream, 100) is OVERLONG
    assert read_line(stream, 100) == b"short\n"
    assert read_line(stream, 100) == b"tail"
    assert read_line(stream, 100) is None


def test_serve_lines_answers_every_line_and_writes_inside_the_critical_block(service):
    inside = []
    depth = [0]

    class Block:
        def __enter__(self):
            depth[0] += 1

        def __exit__(self, *exc):
            depth[0] -= 1

    def write(text):
        inside.append(depth[0])
        out.append(text)

    out: list[str] = []
    stream = io.BytesIO(b"\n".join([b"not json", b"", b'{"id": 1, "op": "ping"}', b"\xff", b"[" * 10_000]) + b"\n")
    n = serve_lines(stream, write, service, critical=Block, limits=ServeLimits(max_line_bytes=4096))
    assert n == 4 and inside == [1, 1, 1, 1]
    assert [strict(x)["status"] for x in out] == ["error", "ok", "error", "error"]


_json_scalars = st.one_of(st.none(), st.booleans(), st.integers(), st.floats(allow_nan=True, allow_infinity=True),
                          st.text(max_size=20))
_json = st.recursive(_json_scalars, lambda inner: st.one_of(st.lists(inner, max_size=4),
                                                            st.dictionaries(st.text(max_size=8), inner, max_size=4)),
                     max_leaves=20)
_pose = st.one_of(st.tuples(st.floats(0.0, 6.0), st.floats(0.0, 4.0), st.floats(-3.2, 3.2)).map(list), _json)
_keys = ["id", "op", "start", "goal", "goal_tolerance", "planner", "map", "seed", "time_limit_s", "weight",
         "risk_k", "backward", "k1", "clearance_m", "nonesuch"]
_requests = st.fixed_dictionaries({"start": _pose, "goal": _pose},
                                  optional={k: (st.just(0.3) | _json) if k == "time_limit_s" else _json
                                            for k in _keys if k not in ("start", "goal")})


@settings(max_examples=150, deadline=None)
@given(req=st.one_of(_requests, _json), raw=st.binary(max_size=64), mode=st.integers(0, 2))
def test_fuzz_every_line_gets_one_strict_json_answer(service, req, raw, mode):
    if mode == 0:
        line = raw
    else:
        text = json.dumps(req)   # Python writes NaN and Infinity: the service must refuse them
        line = (text if mode == 1 else text[: len(text) // 2]).encode()
    if isinstance(req, dict) and "time_limit_s" in req and not (isinstance(req["time_limit_s"], float)
                                                                 and req["time_limit_s"] <= 1.0):
        req["time_limit_s"] = 0.3   # keep each plan short (the bounds are what the test is about)
        line = json.dumps(req).encode() if mode == 1 else line
    out = answer_line(line + b"\n", service)
    if not line.strip():
        assert out is None
        return
    r = strict(out)
    assert r["status"] in STATUSES and r["format"] == "arcnav.serve"
    if r["status"] == "error":
        assert isinstance(r["error"], str) and "\n" not in r["error"]


# -- the service as a process --------------------------------------------------------------------------


def _serve(args):
    env = dict(os.environ)
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    return subprocess.Popen([sys.executable, "-m", "arcnav.cli.main", "serve", *args], cwd=REPO, env=env,
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def _plan_line(i, **kw) -> bytes:
    return (json.dumps({"id": i, "start": [2.0, 3.0, 0.0], "goal": [11.0, 9.0, 0.0],
                        "goal_tolerance": {"xy_m": 0.4, "theta_rad": 3.2}, **kw}) + "\n").encode()


def test_stdin_the_repros_of_issue_24_are_answered_and_the_service_goes_on(lib_file):
    proc = _serve([str(MAP), "--library", str(lib_file), "--max-line-bytes", "100000"])
    hostile = [b'{"start":[2,3,0],"goal":[4,3,0],"risk_k":1e6}\n', b"[" * 200_000 + b"\n",
               b'{"id":' + b"1" * 5000 + b"}\n", b'{"start":[2,3,0],"goal":[4,3,0],"risk_k":1e308}\n',
               b'{"id":1,"op":"ping","s":"\xc3\x28"}\n', b'{"id": NaN, "op": "ping"}\n']
    good = [json.dumps({"id": f"g{i}", "op": "ping"}).encode() + b"\n" for i in range(len(hostile))]
    data = b"".join(h + g for h, g in zip(hostile, good, strict=True)) + _plan_line(99)
    out, err = proc.communicate(data, timeout=300)
    assert proc.returncode == 0, err.decode()
    resp = [strict(x + "\n") for x in out.decode().splitlines()]
    assert resp[0]["status"] == "ready"
    assert [r["status"] for r in resp[1:]] == ["error", "ok"] * len(hostile) + ["solved"]
    assert [r["id"] for r in resp[2:-1:2]] == [f"g{i}" for i in range(len(hostile))]
    assert b"Traceback" not in err


def _connect(path: Path, timeout: float = 60.0) -> tuple[socket.socket, io.BufferedRWPair]:
    c = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    c.settimeout(timeout)
    c.connect(str(path))
    f = c.makefile("rwb")
    assert json.loads(f.readline())["status"] == "ready"
    return c, f


@pytest.fixture()
def socket_service(lib_file, tmp_path):
    path = tmp_path / "plan.sock"
    proc = _serve([str(MAP), "--library", str(lib_file), "--socket", str(path), "--idle-timeout", "2",
                   "--max-clients", "24"])
    line = proc.stdout.readline()
    assert line, proc.stderr.read().decode()
    assert json.loads(line)["status"] == "ready"
    yield proc, path
    if proc.poll() is None:
        proc.kill()
        proc.communicate(timeout=30)


@pytest.mark.skipif(not hasattr(socket, "AF_UNIX"), reason="no Unix-domain sockets")
def test_socket_clients_that_hang_up_stall_or_send_garbage_do_not_end_the_service(socket_service):
    proc, path = socket_service
    for _ in range(3):   # connect and hang up at once, before and after the ready line
        c = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        c.connect(str(path))
        c.close()
    c, f = _connect(path)
    f.write(b"\xff\xfe garbage\n" + _plan_line(1))
    f.flush()
    f.close()
    c.close()   # gone before its answers
    stalled, _ = _connect(path)   # connects and sends nothing: blocks nobody
    c, f = _connect(path)
    f.write(b'{"id": "after", "op": "ping"}\n')
    f.flush()
    assert json.loads(f.readline())["id"] == "after"
    f.write(b'\xc3\x28\n')
    f.flush()
    assert "not UTF-8" in json.loads(f.readline())["error"]
    time.sleep(2.5)   # the stalled client passes the 2 s idle timeout: it is told and closed
    stalled.settimeout(5)
    tail = stalled.makefile("rb").read()
    assert b"idle for 2 s" in tail
    assert proc.poll() is None
    stalled.close()
    c.close()


@pytest.mark.skipif(not hasattr(socket, "AF_UNIX"), reason="no Unix-domain sockets")
def test_twenty_clients_at_once_are_all_served(socket_service):
    proc, path = socket_service
    results: dict[int, list] = {}

    def client(k):
        c, f = _connect(path)
        got = []
        for j in range(3):
            f.write(json.dumps({"id": f"{k}-{j}", "op": "ping"}).encode() + b"\n" + _plan_line(f"{k}-p{j}"))
            f.flush()
            got.append(json.loads(f.readline()))
            got.append(json.loads(f.readline()))
        c.close()
        results[k] = got

    threads = [threading.Thread(target=client, args=(k,)) for k in range(20)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(240)
    assert sorted(results) == list(range(20))
    for k, got in results.items():
        assert [r["id"] for r in got] == [x for j in range(3) for x in (f"{k}-{j}", f"{k}-p{j}")]
        assert [r["status"] for r in got] == ["ok", "solved"] * 3
    plans = {json.dumps(r["plan"]["steps"]) for got in results.values() for r in got if r["status"] == "solved"}
    assert len(plans) == 1   # the same request gives the same plan whatever runs beside it


@pytest.mark.skipif(not hasattr(socket, "AF_UNIX"), reason="no Unix-domain sockets")
def test_one_client_beyond_the_limit_is_told_busy(lib_file, tmp_path):
    path = tmp_path / "p.sock"
    proc = _serve([str(MAP), "--library", str(lib_file), "--socket", str(path), "--max-clients", "2"])
    try:
        assert json.loads(proc.stdout.readline())["status"] == "ready"
        held = [_connect(path) for _ in range(2)]
        c = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        c.settimeout(30)
        c.connect(str(path))
        r = json.loads(c.makefile("rb").readline())
        assert r["status"] == "error" and "busy" in r["error"]
        c.close()
        held[0][1].close()   # (the socket's fd stays open while its file object does)
        held[0][0].close()
        time.sleep(0.3)
        c2, f2 = _connect(path)   # a place is free again
        c2.close()
        for s, _ in held[1:]:
            s.close()
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.communicate(timeout=60)
    assert proc.returncode == 143


@pytest.mark.parametrize("sig, code", [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_a_signal_during_a_plan_ends_stdin_serve_after_its_answer(lib_file, sig, code):
    proc = _serve([str(MAP), "--library", str(lib_file)])
    assert json.loads(proc.stdout.readline())["status"] == "ready"
    # RRT* refines its plan until its time limit: the planner is busy for 3 s
    proc.stdin.write(_plan_line("slow", planner="ompl-rrtstar", time_limit_s=3.0))
    proc.stdin.flush()
    time.sleep(1.0)
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == code, err.decode()
    lines = out.decode().splitlines()
    assert len(lines) == 1 and json.loads(lines[0])["id"] == "slow"
    assert json.loads(lines[0])["status"] in ("solved", "no_plan")


@pytest.mark.skipif(not hasattr(socket, "AF_UNIX"), reason="no Unix-domain sockets")
def test_a_signal_during_a_plan_ends_socket_serve_after_its_answer(socket_service):
    proc, path = socket_service
    c, f = _connect(path)
    idle, _ = _connect(path)
    f.write(_plan_line("slow", planner="ompl-rrtstar", time_limit_s=3.0))
    f.flush()
    time.sleep(1.0)
    proc.send_signal(signal.SIGTERM)
    r = json.loads(f.readline())
    assert r["id"] == "slow" and r["status"] in ("solved", "no_plan")
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 143, err.decode()
    assert b"Traceback" not in err
    c.close()
    idle.close()
