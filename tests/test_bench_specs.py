"""The shipped benchmark specs (benchmarks/specs/) are valid `arcnav eval` sweeps, and the spec a benchmark script
writes from them (every path absolute, elsewhere) has the same tasks, so `bench_*.py --no-run` finds the rows of an
`arcnav eval benchmarks/specs/NAME.yaml` by their keys."""
from __future__ import annotations

from pathlib import Path

from arcnav.eval.spec import expand_each, load_spec

ROOT = Path(__file__).resolve().parents[1]
from evalspec import load_template, write_spec  # noqa: E402


def test_the_executor_spec_is_the_benchmark_and_its_copy_elsewhere_has_the_same_keys(tmp_path):
    shipped = ROOT / "benchmarks" / "specs" / "executor.yaml"
    (tasks,) = expand_each(load_spec(shipped), version="test")
    maps = sorted(p.stem for p in (ROOT / "maps").glob("*.yaml"))
    assert sorted({t.map.name for t in tasks}) == maps
    assert len(tasks) == len(maps) * 2 * 20 and {t.mode for t in tasks} == {"open", "closed"}
    assert {(t.turn_scale, t.noise, t.planner, t.robot) for t in tasks} == {(1.2, 1.0, "lattice", "sim")}
    copy = write_spec(load_template("executor"), tmp_path / "elsewhere" / "executor.yaml")
    (again,) = expand_each(load_spec(copy), version="test")
    assert [t.key for t in again] == [t.key for t in tasks]


def test_the_planner_spec_has_its_three_entries():
    shipped = ROOT / "benchmarks" / "specs" / "planner.yaml"
    sw = load_spec(shipped)
    assert sw.kind == "plan" and len(sw.products) == 3
    every, weight1, risk = sw.products
    assert "lattice" in every["planners"] and len(every["planners"]) > 1
    assert weight1["weight"] == [1.0] and weight1["time_limit_s"] == 60.0 and weight1["queries"] == risk["queries"]
    assert risk["risk"] == [0.0, 1.0, 2.0, 3.0]
    assert [Path(e.pattern).name for e in sw.products[0]["maps"]] == ["Berlin_0_256.map", "Denver_1_256.map"]
