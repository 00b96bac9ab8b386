"""Every ``arcnav`` command line in the documentation pages parses against the real command line.

The README's tour is run as written (tests/test_readme_tour.py); the pages' commands are many and some
run for minutes or need a robot, so here each one is parsed by the CLI itself (click's own parser, the
command's real options and types) without running it: a flag renamed or removed in the code, a
sub-command that moved, a value of the wrong type fails here, naming the page and the line. Synopsis
lines (with ``[OPTIONAL]`` parts) are skipped: they describe, they are not typed.
"""
from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest
import typer
from typer._click import exceptions as click_exc

from arcnav.cli.main import build_app

DOCS = Path(__file__).resolve().parents[1] / "docs"


def _command_lines(synopses: bool = False) -> list[tuple[str, str]]:
    out = []
    for page in sorted(DOCS.glob("*.md")):
        text = page.read_text()
        for block in re.findall(r"```(?:bash|sh|console|shell)?\n(.*?)```", text, re.S):
            for line in block.replace("\\\n", " ").splitlines():
                line = line.strip().removeprefix("$ ")
                for part in line.split("&&"):
                    part = part.strip()
                    if not part.startswith("arcnav "):
                        continue
                    part = re.sub(r"\s+#.*$", "", part)   # a trailing comment
                    is_synopsis = "[" in part and "--ros-args" not in part
                    if is_synopsis == synopses:
                        out.append((page.name, part))
    return out


LINES = _command_lines()
SYNOPSES = _command_lines(synopses=True)


def test_the_pages_have_commands_to_check():
    assert len(LINES) >= 25
    assert {p for p, _ in LINES} >= {"getting-started.md", "planner.md", "ros2.md", "sweeps.md", "physics-plant.md"}


@pytest.mark.parametrize("page,line", LINES, ids=[f"{p}:{i}" for i, (p, _) in enumerate(LINES)])
def test_a_documented_command_parses(page, line):
    args = shlex.split(line)[1:]
    cmd = typer.main.get_command(build_app())
    ctx = cmd.make_context("arcnav", list(args), resilient_parsing=False)
    try:
        while hasattr(cmd, "resolve_command"):
            rest = [*getattr(ctx, "_protected_args", getattr(ctx, "protected_args", [])), *ctx.args]
            name, cmd, rest = cmd.resolve_command(ctx, rest)
            ctx = cmd.make_context(name, rest, parent=ctx)
    except click_exc.UsageError as exc:
        pytest.fail(f"docs/{page}: `{line}` does not parse: {exc.format_message()}")


@pytest.mark.parametrize("page,line", SYNOPSES, ids=[f"{p}:syn{i}" for i, (p, _) in enumerate(SYNOPSES)])
def test_a_synopsis_names_only_flags_its_command_has(page, line):
    words = line.split()[1:]
    cmd = typer.main.get_command(build_app())
    path = ["arcnav"]
    while hasattr(cmd, "commands") and words and words[0] in cmd.commands:
        cmd = cmd.commands[words[0]]
        path.append(words.pop(0))
    flags = {o for p in cmd.params for o in [*p.opts, *p.secondary_opts]}
    named = set(re.findall(r"(?<![\w-])--[a-z0-9][a-z0-9-]*", line))
    missing = sorted(named - flags - {"--ros-args"})
    assert not missing, f"docs/{page}: `{' '.join(path)}` has no {', '.join(missing)} (synopsis: {line})"
