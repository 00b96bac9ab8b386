"""Soak ``arcnav serve --socket``: many concurrent clients, hostile lines mixed in, for a long run.

Two phases against one service process, the same clients in both:

1. **quiet**: ``--quiet-requests`` good requests, no hostile ones (the baseline latency);
2. **soak**: ``--requests`` requests of which ``--hostile`` are hostile: the issue-24 repros (a risk of 1e6, 200 000
   ``[``, a 5000-digit integer, ``risk_k`` 1e308, invalid UTF-8, ``NaN``), random bytes, deep nesting, an overlong
   line now and then, and a client that hangs up half-way through a line (it connects again).

Good requests are pings and, a ``--plan-fraction`` of them, short plan queries on the map. The oracle of a good
answer: its ``id``, its status (``ok`` / ``solved``) and, for a plan, the very steps the warm-up answer had (the
service is deterministic whatever runs beside it). Reported: lost good answers, p50/p99 latency of good requests
in each phase and their ratio, the service's RSS after the warm-up, after the quiet phase and at the end (growth),
the library, the time limit and the load.

    python benchmarks/bench_serve_soak.py --requests 100000 --clients 20 --hostile 0.1
    python benchmarks/bench_serve_soak.py --library primitives/robust.gm.json --requests 20000
"""
from __future__ import annotations

import argparse
import json
import os
import random
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

HOSTILE = [
    b'{"start":[2,3,0],"goal":[4,3,0],"risk_k":1e6}',
    b"[" * 200_000,
    b'{"id":' + b"7" * 5000 + b"}",
    b'{"start":[2,3,0],"goal":[4,3,0],"risk_k":1e308}',
    b'{"id":1,"op":"ping","s":"\xc3\x28"}',
    b'{"id": NaN, "op": "ping"}',
    b'{"id": 1, "start": [Infinity, 0, 0], "goal": [1, 1, 0]}',
    b'{"id": {"nested": [1, 2]}, "op": "ping"}',
    b'{"op": "explode"}',
    b'{"start": "here", "goal": null}',
    b"{" * 40 + b"}" * 40,
]


def rss_kib(pid: int) -> int:
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    return -1


def hostile_line(rng: random.Random) -> bytes:
    r = rng.random()
    if r < 0.01:
        return b"x" * (2 << 20)   # an overlong line (the service's limit is 1 MiB)
    if r < 0.3:
        return bytes(rng.randrange(256) for _ in range(rng.randrange(1, 200))).replace(b"\n", b" ")
    return rng.choice(HOSTILE)


class Client:
    def __init__(self, path: Path, timeout_s: float) -> None:
        self.path, self.timeout_s = path, timeout_s
        self.connect()

    def connect(self) -> None:
        self.sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        self.sock.settimeout(self.timeout_s)
        self.sock.connect(str(self.path))
        self.f = self.sock.makefile("rb")
        ready = json.loads(self.f.readline())
        if ready.get("status") != "ready":
            raise RuntimeError(f"not ready: {ready}")

    def ask(self, line: bytes) -> dict:
        self.sock.sendall(line + b"\n")
        return json.loads(self.f.readline())

    def hang_up_mid_line(self) -> None:
        self.sock.sendall(b'{"id": "half", "start": [2.0, 3.')
        self.f.close()
        self.sock.close()
        self.connect()

    def close(self) -> None:
        self.f.close()
        self.sock.close()


def run_phase(path: Path, clients: int, requests: int, hostile: float, plan_fraction: float, queries: list[dict],
              expect: dict[int, str], seed: int, timeout_s: float) -> dict:
    lat: list[float] = []
    lost: list[str] = []
    counts = {"good": 0, "hostile": 0, "hangups": 0}
    lock = threading.Lock()
    per = [requests // clients + (1 if k < requests % clients else 0) for k in range(clients)]

    def work(k: int) -> None:
        rng = random.Random(seed * 1000 + k)
        c = Client(path, timeout_s)
        mine: list[float] = []
        bad: list[str] = []
        n_h = n_g = n_u = 0
        for j in range(per[k]):
            if rng.random() < hostile:
                if rng.random() < 0.05:
                    c.hang_up_mid_line()
                    n_u += 1
                    continue
                r = c.ask(hostile_line(rng))
                n_h += 1
                if r.get("status") != "error":
                    bad.append(f"hostile line answered {r.get('status')}")
                continue
            rid = f"{k}-{j}"
            if rng.random() < plan_fraction:
                qi = rng.randrange(len(queries))
                line = json.dumps({**queries[qi], "id": rid}).encode()
                t = time.perf_counter()
                r = c.ask(line)
                dt = time.perf_counter() - t
                ok = r.get("id") == rid and r.get("status") == "solved" and \
                    json.dumps(r["plan"]["steps"]) == expect[qi]
            else:
                t = time.perf_counter()
                r = c.ask(json.dumps({"id": rid, "op": "ping"}).encode())
                dt = time.perf_counter() - t
                ok = r.get("id") == rid and r.get("status") == "ok"
            n_g += 1
            mine.append(dt)
            if not ok:
                bad.append(f"{rid}: {str(r)[:120]}")
        c.close()
        with lock:
            lat.extend(mine)
            lost.extend(bad)
            counts["good"] += n_g
            counts["hostile"] += n_h
            counts["hangups"] += n_u

    threads = [threading.Thread(target=work, args=(k,)) for k in range(clients)]
    t0 = time.perf_counter()
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    wall = time.perf_counter() - t0
    lat.sort()
    return {"wall_s": wall, "lost": lost, **counts,
            "p50_ms": 1e3 * statistics.median(lat) if lat else float("nan"),
            "p99_ms": 1e3 * lat[min(len(lat) - 1, int(0.99 * len(lat)))] if lat else float("nan")}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--map", default=str(REPO / "maps" / "wall_corner.yaml"))
    ap.add_argument("--library", default=None, help="default: the shipped calibrated library")
    ap.add_argument("--requests", type=int, default=100_000)
    ap.add_argument("--quiet-requests", type=int, default=None, help="default: a tenth of --requests")
    ap.add_argument("--clients", type=int, default=20)
    ap.add_argument("--hostile", type=float, default=0.10)
    ap.add_argument("--plan-fraction", type=float, default=0.05, help="share of good requests that are plans")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--timeout", type=float, default=120.0, help="a client's wait for one answer (s)")
    args = ap.parse_args(argv)
    quiet_n = args.quiet_requests if args.quiet_requests is not None else max(args.clients, args.requests // 10)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "soak.sock"
        cmd = [sys.executable, "-m", "arcnav.cli.main", "serve", args.map, "--socket", str(path),
               "--max-clients", str(max(64, 2 * args.clients)), "--idle-timeout", "600"]
        if args.library:
            cmd += ["--library", args.library]
        proc = subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        try:
            ready = json.loads(proc.stdout.readline() or b"{}")
            if ready.get("status") != "ready":
                print("the service did not start:", proc.stderr.read().decode()[-2000:])
                return 1
            # the plan queries: short ones the service solves (their answers are the oracle of the soak's)
            rng = random.Random(args.seed)
            warm = Client(path, args.timeout)
            queries: list[dict] = []
            expect: dict[int, str] = {}
            tries = 0
            while len(queries) < 12 and tries < 400:
                tries += 1
                x, y = rng.uniform(1.0, 10.0), rng.uniform(1.0, 10.0)
                q = {"start": [x, y, 0.0], "goal": [x + 1.5, y + 0.5, 0.0],
                     "goal_tolerance": {"xy_m": 0.4, "any_heading": True}}
                r = warm.ask(json.dumps(q).encode())
                if r.get("status") == "solved":
                    expect[len(queries)] = json.dumps(r["plan"]["steps"])
                    queries.append(q)
            warm.close()
            if not queries:
                print("no short query of the map is solved: choose another --map")
                return 1
            rss0 = rss_kib(proc.pid)
            quiet = run_phase(path, args.clients, quiet_n, 0.0, args.plan_fraction, queries, expect, args.seed,
                              args.timeout)
            rss1 = rss_kib(proc.pid)
            soak = run_phase(path, args.clients, args.requests, args.hostile, args.plan_fraction, queries, expect,
                             args.seed + 1, args.timeout)
            rss2 = rss_kib(proc.pid)
            alive = proc.poll() is None
        finally:
            proc.terminate()
            try:
                _, err = proc.communicate(timeout=120)
            except subprocess.TimeoutExpired:
                proc.kill()
                _, err = proc.communicate()
    lib = args.library or "the shipped default (primitives/robophysical.calibrated.json)"
    print(f"arcnav serve soak on {Path(args.map).name}, library {lib}, the service's default time limit; "
          f"{args.clients} clients, {len(queries)} plan queries; load average {os.getloadavg()[0]:.2f} on "
          f"{os.cpu_count()} cores")
    for name, ph in (("quiet", quiet), ("soak", soak)):
        print(f"  {name:5s}: {ph['good']:6d} good, {ph['hostile']:5d} hostile, {ph['hangups']:4d} hang-ups in "
              f"{ph['wall_s']:7.1f} s; good p50 {ph['p50_ms']:7.2f} ms, p99 {ph['p99_ms']:8.2f} ms; "
              f"lost good answers {len(ph['lost'])}")
        for x in ph["lost"][:5]:
            print("     ", x)
    ratio = soak["p99_ms"] / quiet["p99_ms"] if quiet["p99_ms"] > 0 else float("nan")
    growth_mb = (rss2 - rss0) / 1024.0
    print(f"  p99 soak / quiet: {ratio:.2f} (goal <= 2)")
    print(f"  RSS after warm-up {rss0 / 1024:.1f} MB, after quiet {rss1 / 1024:.1f} MB, at the end {rss2 / 1024:.1f} MB: "
          f"growth {growth_mb:+.1f} MB (goal < 20 MB), "
          f"{1024 * (rss2 - rss1) / max(1, args.requests):+.2f} B per soak request")
    print(f"  the service {'was still up' if alive else 'HAD DIED'} at the end; "
          f"{'a traceback' if b'Traceback' in err else 'no traceback'} on its stderr")
    ok = alive and not quiet["lost"] and not soak["lost"] and ratio <= 2.0 and growth_mb < 20.0
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
