"""Rules about the source itself (one home per concept): the lines of the package that match a pattern."""
from __future__ import annotations

import re
from collections.abc import Iterable
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def matching_lines(pattern: str, files: Iterable[Path], allowed: set[str] = frozenset(), code_only: bool = True,
                   skip_definitions: bool = False) -> list[str]:
    """``path:line: text`` of every line of ``files`` (paths relative to the repository) matching ``pattern``.

    ``allowed``: paths (relative to the repository) left out; ``code_only``: comments are not searched;
    ``skip_definitions``: ``def``/``import`` lines are not matches.
    """
    out = []
    for p in sorted(files):
        rel = p.relative_to(ROOT).as_posix()
        if rel in allowed:
            continue
        for i, line in enumerate(p.read_text().splitlines(), 1):
            code = line.split("#")[0] if code_only else line
            if skip_definitions and code.lstrip().startswith(("def ", "from ", "import ")):
                continue
            if re.search(pattern, code):
                out.append(f"{rel}:{i}: {line.strip()}")
    return out


def package_files() -> list[Path]:
    return sorted((ROOT / "arcnav").rglob("*.py"))
