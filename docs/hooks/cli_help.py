"""MkDocs hook: the command-line reference (docs/cli.md) is the `--help` of every command, generated at build time.

A page holding the marker ``<!-- arcnav-cli-help -->`` gets, in its place, one section per command and sub-command
with the text ``arcnav ... --help`` prints (run in a subprocess, 100 columns), so the reference cannot drift from
the code.
"""
from __future__ import annotations

import os
import re
import subprocess
import sys

MARKER = "<!-- arcnav-cli-help -->"


def _help(args: list[str]) -> str:
    env = {**os.environ, "COLUMNS": "100", "TERM": "dumb", "NO_COLOR": "1"}
    r = subprocess.run([sys.executable, "-m", "arcnav.cli.main", *args, "--help"], capture_output=True, text=True,
                       env=env, timeout=120, check=False)
    if r.returncode != 0:
        raise RuntimeError(f"arcnav {' '.join(args)} --help failed ({r.returncode}): {r.stderr.strip()[-500:]}")
    return r.stdout.rstrip()


def _commands(text: str) -> list[str]:
    """The command names listed under ``Commands:`` in a --help text."""
    m = re.search(r"^Commands:\n(.*)", text, re.S | re.M)
    if not m:
        return []
    names = []
    for ln in m.group(1).splitlines():
        hit = re.match(r"^  (\S+)", ln)
        if hit:
            names.append(hit.group(1))
    return names


def _section(args: list[str], out: list[str]) -> None:
    text = _help(args)
    out.append(f"{'#' * min(2 + len(args) - 1, 4)} `arcnav {' '.join(args)}`\n\n```text\n{text}\n```\n")
    for sub in _commands(text):
        _section([*args, sub], out)


def on_page_markdown(markdown: str, page, config, files) -> str:  # noqa: ANN001  (mkdocs' hook signature)
    if MARKER not in markdown:
        return markdown
    out: list[str] = []
    for cmd in _commands(_help([])):
        _section([cmd], out)
    return markdown.replace(MARKER, "\n".join(out))
