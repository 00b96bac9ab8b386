"""The README is one document: no section twice (a bad merge once repeated 480 lines, older figures and all)."""
from __future__ import annotations

from collections import Counter
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def test_every_heading_is_there_once():
    heads = [ln for ln in README.read_text(encoding="utf-8").splitlines() if ln.startswith("#") and " " in ln]
    twice = [h for h, n in Counter(heads).items() if n > 1]
    assert not twice, twice


def test_no_run_of_lines_is_repeated():
    lines = [ln for ln in README.read_text(encoding="utf-8").splitlines() if ln.strip() and not ln.startswith("```")]
    windows = Counter(tuple(lines[i:i + 4]) for i in range(len(lines) - 3))
    repeated = [w for w, n in windows.items() if n > 1 and sum(len(x) for x in w) > 200]
    assert not repeated, repeated[:2]
