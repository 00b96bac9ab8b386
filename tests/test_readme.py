"""The README and the documentation pages: short, no section twice, no run of lines twice (a bad merge once
repeated 480 lines, older figures and all), every page in the site's navigation, no link to a missing file."""
from __future__ import annotations

import re
from collections import Counter
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
PAGES = sorted((ROOT / "docs").glob("*.md"))


def test_the_readme_is_short():
    assert len(README.read_text(encoding="utf-8").splitlines()) <= 150


@pytest.mark.parametrize("path", [README, *PAGES], ids=lambda p: p.name)
def test_every_heading_is_there_once(path):
    heads = [ln for ln in path.read_text(encoding="utf-8").splitlines() if ln.startswith("#") and " " in ln]
    twice = [h for h, n in Counter(heads).items() if n > 1]
    assert not twice, twice


def test_no_run_of_lines_is_repeated_anywhere():
    # across the README and every page: a section moved to the docs must not stay behind too
    lines = []
    for path in [README, *PAGES]:
        lines += [ln for ln in path.read_text(encoding="utf-8").splitlines() if ln.strip() and not ln.startswith("```")]
    windows = Counter(tuple(lines[i:i + 4]) for i in range(len(lines) - 3))
    repeated = [w for w, n in windows.items() if n > 1 and sum(len(x) for x in w) > 200]
    assert not repeated, repeated[:2]


def _nav_files(node):
    if isinstance(node, str):
        yield node
    elif isinstance(node, dict):
        for v in node.values():
            yield from _nav_files(v)
    elif isinstance(node, list):
        for v in node:
            yield from _nav_files(v)


def test_every_page_is_in_the_navigation_and_every_link_resolves():
    conf = yaml.safe_load((ROOT / "mkdocs.yml").read_text(encoding="utf-8").replace("!!python", "#"))
    nav = set(_nav_files(conf["nav"]))
    assert {p.name for p in PAGES} == nav
    for path in [README, *PAGES]:
        base = path.parent
        for target in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", path.read_text(encoding="utf-8")):
            if "://" in target:
                continue
            assert (base / target).exists(), f"{path.name}: link to {target}"
