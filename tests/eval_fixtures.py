"""What the eval tests share: a tiny map (a 7 x 4 m room with a wall to walk round), the CLI, reading a run log."""
from __future__ import annotations

import json
from pathlib import Path

TINY_MAP = """\
format: arcnav.map
version: 1
name: tiny
bounds: [0.0, 0.0, 7.0, 4.0]
resolution_m: 0.05
obstacles:
  boxes:
    - {centre: [3.5, 1.1], size: [0.4, 2.2], yaw_deg: 0}
scenario:
  start: [1.2, 2.0, 0.0]
  goal: [5.8, 2.0, 0.0]
  goal_tolerance: {xy_m: 0.4, theta_deg: 180}
"""


def write_tiny_map(d: Path, name: str = "tiny.yaml", text: str = TINY_MAP) -> Path:
    p = d / name
    p.write_text(text)
    return p


def cli(args: list[str], capsys) -> tuple[int, str, str]:
    """Run the arcnav CLI in process; (exit code, stdout, stderr)."""
    from arcnav.cli.main import run

    code = run([str(a) for a in args])
    out = capsys.readouterr()
    return code, out.out, out.err


def final_line(log: Path) -> dict:
    lines = [json.loads(x) for x in log.read_text().splitlines()]
    assert lines[-1]["type"] == "final"
    return lines[-1]
