"""Import rules of the package: no module imports a private name from another arcnav package.

A name is private when it (or a module on its dotted path) starts with ``_``
(dunders aside). Within one package (``arcnav.planning.*`` importing from
``arcnav.planning.*``) private names are shared freely; across packages only
the public API is. The top-level modules (``arcnav.se2``, ``arcnav.textio``,
...) count as packages of their own. Oracle: the parsed source (``ast``) of
every module, so a relative or a lazy (function-level) import counts too.
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1] / "arcnav"


def _package(module: str) -> str:
    """``arcnav.planning.lattice`` -> ``arcnav.planning``; ``arcnav.se2`` -> ``arcnav.se2``."""
    parts = module.split(".")
    return ".".join(parts[:2])


def _private(name: str) -> bool:
    return any(p.startswith("_") and not (p.startswith("__") and p.endswith("__")) for p in name.split("."))


def _module_of(path: Path, root: Path) -> str:
    rel = path.relative_to(root.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def cross_package_private_imports(root: Path = ROOT) -> list[str]:
    """``"importer: module.name"`` for every private name one arcnav package imports from another."""
    bad = []
    for path in sorted(root.rglob("*.py")):
        me = _module_of(path, root)
        is_pkg = path.name == "__init__.py"
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        for node in ast.walk(tree):
            targets: list[tuple[str, str]] = []  # (module, name imported from it or "")
            if isinstance(node, ast.ImportFrom):
                if node.level:  # relative: resolve against this module's package
                    base = me.split(".") if is_pkg else me.split(".")[:-1]
                    base = base[: len(base) - (node.level - 1)]
                    mod = ".".join(base + ([node.module] if node.module else []))
                else:
                    mod = node.module or ""
                targets = [(mod, a.name) for a in node.names]
            elif isinstance(node, ast.Import):
                targets = [(a.name, "") for a in node.names]
            for mod, name in targets:
                if not mod.startswith("arcnav") or _package(mod) == _package(me):
                    continue
                full = f"{mod}.{name}" if name else mod
                if _private(full.removeprefix("arcnav.")):
                    bad.append(f"{me}: {full}")
    return bad


def test_no_cross_package_private_imports():
    assert cross_package_private_imports() == []


def test_the_check_finds_a_private_import(tmp_path):
    # the oracle itself: a tree with one private import across packages, one within a package, one public
    pkg = tmp_path / "arcnav"
    for sub in ("a", "b"):
        (pkg / sub).mkdir(parents=True)
        (pkg / sub / "__init__.py").write_text("")
    (pkg / "__init__.py").write_text("")
    (pkg / "a" / "x.py").write_text("def _helper():\n    pass\n\ndef public():\n    pass\n")
    (pkg / "a" / "y.py").write_text("from arcnav.a.x import _helper\nfrom .x import public\n")
    (pkg / "b" / "z.py").write_text("from arcnav.a.x import public\n\ndef f():\n    from arcnav.a.x import _helper\n")
    (pkg / "b" / "w.py").write_text("from ..a import x\nfrom arcnav.a._hidden import thing\n")
    assert cross_package_private_imports(pkg) == ["arcnav.b.w: arcnav.a._hidden.thing", "arcnav.b.z: arcnav.a.x._helper"]


@pytest.mark.parametrize("name,private", [("planning.plan._x", True), ("maps._fields.load", True),
                                          ("se2.wrap_angle", False), ("__future__", False)])
def test_private_names(name, private):
    assert _private(name) is private
