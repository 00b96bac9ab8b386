"""The arcnav command's error contract: one line on stderr, exit 2, never a traceback."""
from __future__ import annotations

import subprocess
import sys

import pytest

from arcnav.cli.main import run


@pytest.mark.parametrize(
    "argv",
    [["--bogus"], ["no-such-command"], ["plan", "--no-such-flag", "x"], ["map", "info"], ["primitives", "show"]],
)
def test_usage_errors_are_one_line_exit_2(argv, capsys):
    code = run(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1, err
    assert err[0].startswith("arcnav: error:")
    assert "Traceback" not in err[0]


def test_help_exits_zero(capsys):
    assert run(["--help"]) == 0
    assert "Usage" in capsys.readouterr().out


def test_console_script_no_traceback():
    proc = subprocess.run([sys.executable, "-m", "arcnav.cli.main", "--bogus"], capture_output=True, text=True)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1
