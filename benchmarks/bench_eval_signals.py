"""Ctrl-C at a random moment of a fresh ``arcnav eval`` sweep on its own 2-worker LocalCluster: is any lost?

Each trial starts the sweep (12 closed-loop tasks on wall_corner), sends SIGINT after a delay drawn uniformly
from ``[0, --max-delay]`` s (the start-up: imports, reading the maps, the cluster starting, the first tasks)
and checks that the sweep stopped: exit 130 (or death by SIGINT, which a shell also reports as 130: CPython
ends that way when a Ctrl-C interrupted a ``exec`` of a string, as dataclasses do while modules import, even
after the program handled it) with the "interrupted" line. A sweep that finishes (exit 0) or ends otherwise
counts as a lost signal; a traceback is counted apart (a SIGINT in the interpreter's own start-up, before any
arcnav code runs, can only end that way). Prints each trial and the counts, with the machine's load.

    python benchmarks/bench_eval_signals.py --trials 50 --max-delay 4 --seed 1
"""
from __future__ import annotations

import argparse
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SPEC = f"kind: run\nmaps: [{REPO / 'maps' / 'wall_corner.yaml'}]\nseeds: 0-11\n"


def trial(d: Path, delay_s: float, workers: int = 2) -> tuple[bool, int, str, bool]:
    """One sweep interrupted after ``delay_s``: (stopped as asked, exit code, the last stderr line, a traceback)."""
    out = d / f"t{time.monotonic_ns()}.parquet"
    cmd = [sys.executable, "-m", "arcnav.cli.main", "eval", str(d / "sweep.yaml"), "--workers", str(workers),
           "--no-figures", "--no-logs", "--out", str(out)]
    p = subprocess.Popen(cmd, cwd=d, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    time.sleep(delay_s)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=300)
    lines = [x for x in err.splitlines() if x.strip()]
    tb = "Traceback" in err
    ok = p.returncode in (130, -signal.SIGINT) and ("interrupted" in err or tb or delay_s < 0.2)
    return ok, p.returncode, lines[-1] if lines else "", tb


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=50)
    ap.add_argument("--max-delay", type=float, default=4.0, metavar="S")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args(argv)
    rng = random.Random(args.seed)
    lost = tracebacks = 0
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        (d / "sweep.yaml").write_text(SPEC)
        for i in range(args.trials):
            delay = rng.uniform(0.0, args.max_delay)
            ok, code, last, tb = trial(d, delay)
            lost += not ok
            tracebacks += tb
            print(f"trial {i + 1:3d}: SIGINT at {delay:5.2f} s -> exit {code} {'stopped' if ok else 'LOST'}"
                  f"{' (traceback)' if tb else ''}  {last[:100]}", flush=True)
    print(f"lost {lost} of {args.trials} SIGINTs, {tracebacks} stopped with a traceback "
          f"(delays uniform in [0, {args.max_delay:g}] s, seed {args.seed}); "
          f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    return 1 if lost else 0


if __name__ == "__main__":
    raise SystemExit(main())
