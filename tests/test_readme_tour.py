"""The README's five-minute tour, run as written (in a scratch directory holding the repository's maps and
libraries): every ``arcnav`` command of it exits 0 and writes what it says. ``rerun FILE`` (a window) is the
one line not run; the ROS demo line runs where the ROS extra is installed."""
from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def tour_commands() -> list[list[str]]:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    m = re.search(r"## A five-minute tour\n\n```\n(.*?)```", text, re.S)
    assert m, "the README has no five-minute tour block"
    joined = re.sub(r"\\\n\s*", " ", m.group(1))          # continuation lines
    cmds = []
    for line in joined.splitlines():
        line = line.split("  #")[0].strip()
        for part in line.split("&&"):
            words = shlex.split(part)
            if words:
                cmds.append(words)
    return cmds


def test_the_tour_is_what_it_runs():
    cmds = tour_commands()
    assert [c[0] for c in cmds].count("arcnav") >= 6 and all(c[0] in ("arcnav", "rerun") for c in cmds)


def test_the_tour_runs_as_written(tmp_path):
    for d in ("maps", "primitives"):
        (tmp_path / d).symlink_to(ROOT / d)
    env = {**os.environ, "MPLBACKEND": "Agg"}
    env.pop("DISPLAY", None)
    env.pop("WAYLAND_DISPLAY", None)
    for words in tour_commands():
        if words[0] == "rerun":
            assert (tmp_path / words[1]).is_file(), f"{words[1]}: the recording the tour opens is not there"
            continue
        if words[1] == "ros":
            pytest.importorskip("rclpy")
            words = [*words, "--time-scale", "200"]   # the same graph, faster than real time
        r = subprocess.run([sys.executable, "-m", "arcnav.cli.main", *words[1:]], cwd=tmp_path, env=env,
                           capture_output=True, text=True, timeout=900)
        assert r.returncode == 0, f"{shlex.join(words)}: exit {r.returncode}\n{r.stderr[-2000:]}"
    for out in ("plan.png", "plan.rrd", "run.jsonl", "run.rrd", "runs.parquet"):
        assert (tmp_path / out).stat().st_size > 0, out
