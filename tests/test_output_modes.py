"""Output files get the mode the user's umask gives (not mkstemp's 0600), and a replaced file keeps its mode.

Oracle: a file opened the ordinary way (``open(path, "w")``) under the same umask.
"""
from __future__ import annotations

import os
import stat
import subprocess
import sys
from pathlib import Path

import pytest

from arcnav.textio import atomic_write_text

ROOT = Path(__file__).resolve().parents[1]


def _mode(p: Path) -> int:
    return stat.S_IMODE(p.stat().st_mode)


@pytest.mark.parametrize("umask", [0o022, 0o002, 0o077])
def test_new_outputs_follow_the_umask(tmp_path, umask):
    old = os.umask(umask)
    try:
        plain = tmp_path / "plain.txt"
        with open(plain, "w") as fh:
            fh.write("x")
        out = tmp_path / "atomic.txt"
        atomic_write_text(out, "x")
    finally:
        os.umask(old)
    assert _mode(out) == _mode(plain) == 0o666 & ~umask


def test_a_replaced_output_keeps_its_mode(tmp_path):
    out = tmp_path / "kept.json"
    out.write_text("{}")
    out.chmod(0o640)
    atomic_write_text(out, '{"a": 1}')
    assert _mode(out) == 0o640 and out.read_text() == '{"a": 1}'


def test_plan_json_and_png_are_readable_by_the_group(tmp_path):
    # the CLI's outputs, as a user at a shell with umask 022 gets them
    env = {**os.environ, "MPLBACKEND": "Agg"}
    cmd = [sys.executable, "-m", "arcnav.cli.main", "plan", str(ROOT / "maps" / "wall_corner.yaml"),
           "--json", str(tmp_path / "plan.json"), "--png", str(tmp_path / "plan.png")]
    r = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300,
                       preexec_fn=lambda: os.umask(0o022))
    assert r.returncode == 0, r.stderr
    for name in ("plan.json", "plan.png"):
        assert _mode(tmp_path / name) == 0o644, name
