"""arcnav eval's sweep spec: parsing, expansion to tasks (products, listed sets, what a task does not depend on),
keys (file contents and arcnav's version, not where the files lie), and every bad spec is exit 2 with one line."""
from __future__ import annotations

import math
import os
from dataclasses import replace
from pathlib import Path

import pytest
from eval_fixtures import TINY_MAP, cli, write_tiny_map

from arcnav.errors import InputError
from arcnav.eval.spec import _Where as Where
from arcnav.eval.spec import expand, load_spec, parse_seeds, sweep_from_dict

ROOT = Path(__file__).resolve().parents[1]
BERLIN = ROOT.parent / "shared" / "maps-real" / "Berlin_0_256.map"


def test_seeds_forms():
    w = Where("spec.yaml", "seeds")
    assert parse_seeds("0-4", w) == [0, 1, 2, 3, 4]
    assert parse_seeds(7, w) == [7]
    assert parse_seeds(["1-2", 5, "2"], w) == [1, 2, 5]
    assert parse_seeds("1,3-4", w) == [1, 3, 4]
    for bad in ("4-2", "x", "-1", True, [], "1-"):
        with pytest.raises(InputError, match="spec.yaml: seeds"):
            parse_seeds(bad, w)


def _spec(tmp_path: Path, text: str) -> Path:
    write_tiny_map(tmp_path)
    p = tmp_path / "sweep.yaml"
    p.write_text(text)
    return p


def test_a_run_spec_is_the_product_of_its_lists(tmp_path):
    p = _spec(tmp_path, "kind: run\nmaps: [tiny.yaml]\nseeds: 0-2\nmodes: [closed, open]\nturn_scale: [1.0, 1.2]\n")
    tasks = expand(load_spec(p), version="test")
    assert len(tasks) == 3 * 2 * 2 and len({t.key for t in tasks}) == 12
    t = tasks[0]
    assert t.map.path == str((tmp_path / "tiny.yaml").resolve()) and t.scenario_default
    assert t.robot == "sim" and t.terrain is None and t.noise == 1.0 and t.max_cycles == 400
    assert t.start == (1.2, 2.0, 0.0) and t.tol_xy_m == 0.4 and math.isclose(t.tol_theta_rad, math.pi)
    assert "--open-loop" in next(x for x in tasks if x.mode == "open").params()["command"]


def test_listed_sets_and_flags_lay_over_the_spec(tmp_path):
    p = _spec(tmp_path, "kind: run\nmaps: [tiny.yaml]\nseeds: 0-9\ntasks:\n  - {seeds: 3, turn_scale: 1.1}\n"
                        "  - {seeds: [4, 5], mode: open}\n")
    tasks = expand(load_spec(p), version="test")
    assert [(t.seed, t.turn_scale, t.mode) for t in tasks] == [(3, 1.1, "closed"), (4, 1.0, "open"), (5, 1.0, "open")]
    tasks = expand(load_spec(p, {"seeds": "7"}), version="test")
    assert {t.seed for t in tasks} == {7} and len(tasks) == 2


def test_what_a_task_does_not_depend_on_is_not_a_second_task(tmp_path):
    # a lattice plan does not depend on the seed; an OMPL plan does
    p = _spec(tmp_path, "kind: plan\nmaps: [tiny.yaml]\nseeds: 0-3\nplanners: [lattice, ompl-rrtconnect]\n")
    tasks = expand(load_spec(p), version="test")
    assert sorted((t.planner, t.seed) for t in tasks) == [("lattice", None)] + [("ompl-rrtconnect", s) for s in range(4)]
    assert all(t.robot is None and t.mode is None for t in tasks)


def test_moving_ai_queries_are_the_usable_scen_queries_spread_by_length(tmp_path):
    if not BERLIN.exists():
        pytest.skip("../shared/maps-real is not beside the repository")
    sw = sweep_from_dict({"kind": "plan", "maps": [{"path": str(BERLIN), "resolution_m": 0.5, "queries": 5}]},
                         "s.yaml", tmp_path)
    tasks = expand(sw, version="test")
    assert len(tasks) == 5 and all(not t.scenario_default for t in tasks)
    assert all(t.resolution_m == 0.5 and t.query.startswith("b") for t in tasks)
    cmd = tasks[0].params()["command"]
    assert "--resolution 0.5" in cmd and "--start" in cmd and "--goal-tol" in cmd


def test_keys_hash_contents_and_version_not_places(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir()
    b.mkdir()
    write_tiny_map(a)
    write_tiny_map(b)
    ka = expand(sweep_from_dict({"maps": ["tiny.yaml"]}, "s", a), version="v1")[0]
    kb = expand(sweep_from_dict({"maps": ["tiny.yaml"]}, "s", b), version="v1")[0]
    assert ka.key == kb.key and ka.map.path != kb.map.path
    assert replace(ka, code_version="v2").key != ka.key
    assert replace(ka, seed=1).key != ka.key
    write_tiny_map(b, text=TINY_MAP.replace("[3.5, 1.1]", "[3.6, 1.1]"))
    kc = expand(sweep_from_dict({"maps": ["tiny.yaml"]}, "s", b), version="v1")[0]
    assert kc.key != ka.key
    old = os.getcwd()
    try:   # the display name follows the working directory, the key does not
        os.chdir(a)
        kd = expand(sweep_from_dict({"maps": ["tiny.yaml"]}, "s", a), version="v1")[0]
    finally:
        os.chdir(old)
    assert kd.key == ka.key and kd.map.display == "tiny.yaml"


BAD = [
    ("kind: run\nmaps: [tiny.yaml\n", "not valid YAML"),
    ("- just\n- a list\n", "must be a mapping"),
    ("kind: walk\nmaps: [tiny.yaml]\n", "kind: must be plan or run"),
    ("maps: [tiny.yaml]\nseed: 3-1\n", "seed: seeds must be"),
    ("maps: [tiny.yaml]\nspeed: 2\n", "unknown key 'speed'"),
    ("maps: [nowhere.yaml]\n", "nowhere.yaml: no such file"),
    ("maps: ['none*.yaml']\n", "matches no file"),
    ("maps: [tiny.yaml]\nrobots: [tank]\n", "unknown 'tank'"),
    ("maps: [tiny.yaml]\nplanners: [astar]\n", "unknown 'astar'"),
    ("maps: [tiny.yaml]\nturn_scale: [0]\n", "turn_scale: must be positive"),
    ("kind: plan\nmaps: [tiny.yaml]\nturn_scale: [1.2]\n", "turn_scale is for kind run"),
    ("kind: run\nmaps: [tiny.yaml]\nweight: [2]\n", "weight is for kind plan"),
    ("maps: [tiny.yaml]\nterrains: [carpet]\n", "terrains is for the mujoco robot"),
    ("maps: [tiny.yaml]\nrobots: [mujoco]\nterrains: [lava]\n", "unknown terrain 'lava'"),
    ("format: arcnav.map\nmaps: [tiny.yaml]\n", "format: must be 'arcnav.eval'"),
    ("maps: [{path: tiny.yaml, start: [1, 2]}]\n", "expected [x_m, y_m, heading_deg]"),
    ("maps: [tiny.yaml]\nlibraries: [nolib.json]\n", "no such library file"),
    ("maps: [tiny.yaml]\ntasks: {seeds: 1}\n", "tasks: expected a list"),
]


@pytest.mark.parametrize(("text", "message"), BAD)
def test_a_corrupt_spec_is_exit_2_with_one_line(tmp_path, capsys, text, message):
    p = _spec(tmp_path, text)
    code, out, err = cli(["eval", p, "--out", tmp_path / "t.parquet", "--dry-run"], capsys)
    assert code == 2, (out, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("arcnav: error: ") and message in lines[0], err
    assert "Traceback" not in err
    assert not (tmp_path / "t.parquet").exists()


def test_bad_flags_are_exit_2_with_one_line(tmp_path, capsys):
    write_tiny_map(tmp_path)
    m = str(tmp_path / "tiny.yaml")
    for args, message in ((["--maps", m], "give --out"),
                          (["--kind", "run"], "--maps"),
                          (["--maps", m, "--out", tmp_path / "t.parquet", "--seeds", "a-b"], "--seeds"),
                          (["--maps", m, "--out", tmp_path / "t.parquet", "--workers", "2", "--scheduler", "x"], "give one of"),
                          (["--maps", m, "--out", tmp_path / "nodir" / "t.parquet"], "does not exist"),
                          (["--maps", m, "--out", tmp_path / "t.parquet", "--kind", "plan", "--robot", "sim"],
                           "robots is for kind run")):
        code, _, err = cli(["eval", *args], capsys)
        assert code == 2 and len(err.strip().splitlines()) == 1 and message in err, (args, err)


def test_dry_run_lists_the_tasks(tmp_path, capsys):
    p = _spec(tmp_path, "kind: run\nmaps: [tiny.yaml]\nseeds: 0-1\n")
    code, out, err = cli(["eval", p, "--out", tmp_path / "t.parquet", "--dry-run"], capsys)
    assert code == 0, err
    assert out.startswith("2 tasks (run), 0 already in") and out.count("arcnav run ") == 2


@pytest.mark.parametrize("tol, expect", [
    (None, (0.25, 0.25)),                                   # a goal pose means a pose
    ("[0.3, 30]", (0.3, math.radians(30))),
    ("[0.3, any]", (0.3, math.pi)),
    ("[0.3, 180]", (0.3, math.pi)),
    ("{xy_m: 0.3, any_heading: true}", (0.3, math.pi)),
    ("{xy_m: 0.3, theta_rad: 0.1}", (0.3, 0.1)),
])
def test_a_custom_query_tolerance_defaults_to_a_pose(tmp_path, tol, expect):
    extra = "" if tol is None else f", goal_tol: {tol}"
    p = _spec(tmp_path, f"kind: plan\nmaps:\n  - {{path: tiny.yaml, start: [1.2, 2.0, 0], goal: [5.8, 2.0, 90]{extra}}}\n")
    (t,) = expand(load_spec(p), version="test")
    assert (t.tol_xy_m, t.tol_theta_rad) == pytest.approx(expect)
    cmd = t.params()["command"]
    assert ("--goal-tol 0.3,any" in cmd) == (expect[1] == math.pi)


@pytest.mark.parametrize("tol, needle", [
    ("[0.3, sideways]", "goal_tol"), ("[0.3]", "goal_tol"), ("{xy_m: 0.3, any_heading: 2}", "any_heading"),
    ("{xy_m: 0.3, theta_deg: 20}", "unknown key"), ("[0.3, -4]", "positive"),
])
def test_a_bad_custom_query_tolerance_names_the_spec_and_key(tmp_path, tol, needle):
    p = _spec(tmp_path, f"kind: plan\nmaps:\n  - {{path: tiny.yaml, start: [1.2, 2.0, 0], goal: [5.8, 2.0, 90], "
                        f"goal_tol: {tol}}}\n")
    with pytest.raises(InputError, match=needle) as ei:
        expand(load_spec(p), version="test")
    assert ei.value.source == str(p) and "goal_tol" in ei.value.message
