"""benchmarks/bench_closed_loop_unseen.py without the fetched maps: drawn queries become a spec that arcnav eval
reads, one closed-loop task per query, library and seed, with the query's own start, goal and tolerance; table rows
are matched back to their map, query and library; the summary counts successes, failures (by kind) and errors."""
from __future__ import annotations

import math
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
import bench_closed_loop_unseen as bclu  # noqa: E402
from bench_unseen import library_paths  # noqa: E402
from evalspec import write_spec  # noqa: E402
from unseen_maps import MapEntry  # noqa: E402

from arcnav.cache import DiskCache  # noqa: E402
from arcnav.eval.spec import expand, load_spec  # noqa: E402
from arcnav.eval.task import file_digest  # noqa: E402
from arcnav.primitives.library import load_library  # noqa: E402

WALL = ROOT / "maps" / "wall_corner.yaml"


def _queries() -> list[bclu.DrawnQuery]:
    path = str(WALL.resolve())
    sha = file_digest(path)
    return [bclu.DrawnQuery("wall", "test", False, 0, path, sha, (2.0, 3.0, 0.3), (11.0, 9.0, -0.7)),
            bclu.DrawnQuery("wall", "test", False, 1, path, sha, (2.0, 9.0, -math.pi / 2), (10.0, 3.0, 2.0)),
            bclu.DrawnQuery("wall_held", "test", True, 0, path, sha, (3.0, 10.0, 0.0), (10.0, 10.0, 3.0))]


@pytest.fixture(scope="module")
def spec_tasks(tmp_path_factory):
    lib_files = library_paths("gm,default")
    doc = bclu.build_spec(_queries(), lib_files, seeds=3)
    spec = write_spec(doc, tmp_path_factory.mktemp("spec") / "closed_loop_unseen.yaml")
    return lib_files, doc, spec, expand(load_spec(spec))


def test_drawn_queries_become_a_spec_arcnav_eval_reads_one_task_per_query_library_and_seed(spec_tasks):
    lib_files, doc, _, tasks = spec_tasks
    qs = _queries()
    assert doc["libraries"] == [str(lib_files["gm"].resolve()), "default"]
    assert [m["path"] for m in doc["maps"]] == [q.path for q in qs]   # one path, several entries
    assert len(tasks) == len(qs) * 2 * 3 and len({t.key for t in tasks}) == len(tasks)
    for t in tasks:
        assert (t.kind, t.robot, t.mode, t.planner, t.tracker) == ("run", "sim", "closed", "lattice", True)
        assert (t.turn_scale, t.noise, t.max_cycles, t.time_limit_s) == (1.2, 1.0, 400, 5.0)
        assert t.tol_xy_m == bclu.TOL_XY_M and t.tol_theta_rad == pytest.approx(bclu.TOL_THETA_RAD, abs=1e-12)
        assert t.seed in (0, 1, 2) and t.spec == bclu.SPEC_NAME
    gm_sha = file_digest(lib_files["gm"])
    for q in qs:   # every query, with each library and seed, at its own start and goal (radians again)
        mine = [t for t in tasks if t.start[:2] == q.start[:2] and t.goal[:2] == q.goal[:2]]
        assert len(mine) == 6
        assert {t.library.display for t in mine if t.library.sha256 != gm_sha} == {"default"}
        for t in mine:
            assert t.start[2] == pytest.approx(q.start[2], abs=1e-12) and t.goal[2] == pytest.approx(q.goal[2], abs=1e-12)


def _rows(tasks, outcomes):
    rows = []
    for t in tasks:
        r = {**t.params(), "status": "reached", "success": True, "reason": "goal reached", "collisions": 0,
             "cycles": 50, "plan_cycles": 48, "replans": 1, "final_error_m": 0.1, "finished_at": "2026-12-25T00:00:00+00:00",
             "log_path": f"x.logs/{t.key}.jsonl"}
        r.update(outcomes.get((t.start[0], t.start[1], t.library.display == "default", t.seed), {}))
        rows.append(r)
    return rows


OUTCOMES = {
    (2.0, 3.0, True, 1): {"status": "reached", "success": False, "collisions": 2, "reason": "goal reached"},
    (2.0, 9.0, True, 2): {"status": "finished", "success": False, "reason": "plan finished", "final_error_m": 0.4},
    (2.0, 9.0, True, 0): {"status": "failed", "success": False, "reason": "no plan: search exhausted", "cycles": 0,
                          "plan_cycles": None},
    (2.0, 9.0, False, 0): {"status": "stopped", "success": False, "cycles": 400, "replans": 7,
                           "reason": "replanning failed: " + "x" * 300},
    (3.0, 10.0, False, 2): {"status": "error", "success": False, "reason": "its worker died while running it, 4 times"},
}


def test_rows_are_matched_to_their_query_and_library_and_the_summary_counts_right(spec_tasks):
    lib_files, doc, _, tasks = spec_tasks
    rows = _rows(tasks, OUTCOMES)
    other = {**rows[0], "map_sha256": "0" * 64}               # another map's row: left out
    labelled = bclu.label_rows([*rows, other], _queries(), bclu.library_digests(lib_files))
    assert len(labelled) == len(rows)
    assert {(r["bench_map"], r["bench_query"]) for r in labelled} == {("wall", 0), ("wall", 1), ("wall_held", 0)}
    by = {lib: [r for r in labelled if r["bench_library"] == lib] for lib in ("gm", "default")}
    s_def, s_gm = bclu.summarise(by["default"]), bclu.summarise(by["gm"])
    assert (s_def["runs"], s_def["successes"], s_def["errors"], s_def["collisions"]) == (9, 6, 0, 1)
    # a run with no first plan is the planner's failure: left out of the closed loop's own figure
    assert (s_def["planned_runs"], s_def["planned_successes"]) == (8, 6)
    assert s_def["planned_success_pct"] == pytest.approx(75.0)
    assert (s_gm["runs"], s_gm["successes"], s_gm["errors"]) == (8, 7, 1)        # the error row is not a run
    assert s_gm["success_pct"] == pytest.approx(87.5) and s_gm["cycles_median"] == 50.0 and s_gm["replans"] == 7 + 7
    kinds = {(f["map"], f["query"], f["library"], f["seed"]): f["kind"] for f in s_def["failures"] + s_gm["failures"]}
    assert kinds == {("wall", 0, "default", 1): "collision", ("wall", 1, "default", 2): "true pose outside the tolerance",
                     ("wall", 1, "default", 0): "no plan: search exhausted",
                     ("wall", 1, "gm", 0): "replanning failed: " + "x" * 61}   # an error is not a failure of the run
    assert s_gm["error_reasons"] == {"its worker died while running it, 4 times": 1}
    assert all(len(f["reason"]) <= bclu.REASON_CHARS for f in s_gm["failures"])
    lines, summ = bclu.report(labelled, lib_files, doc, ("load 1", "load 2"), Path("/tmp/t/closed_loop_unseen.parquet"))
    text = "\n".join(lines)
    assert summ["all"]["default"]["successes"] == 6 and summ["held_out"]["gm"]["runs"] == 2
    assert summ["per_map"]["wall"]["gm"]["runs"] == 6 and summ["tuning_maps"]["default"]["runs"] == 6
    assert text.count("goal >= 98 % (of those): NOT met") == 2 and "failures (4):" in text and "could not run (1 tasks" in text
    assert "wall q1 gm       seed 0: 'replanning failed: xxx" in text and "/tmp/t/x.logs/" in text
    assert "wall q0 default  seed 1: collision: 'goal reached'" in text
    all_ok = bclu.summarise([{**r, "success": True, "status": "reached"} for r in by["gm"]])
    assert all_ok["success_pct"] == 100.0 and all_ok["failures"] == []


def test_rows_of_an_older_code_version_are_found_by_their_settings(spec_tasks):
    lib_files, doc, _, tasks = spec_tasks
    rows = [{**r, "key": "old" + r["key"]} for r in _rows(tasks, {})]
    newer = {**rows[0], "success": False, "status": "stopped", "finished_at": "2026-12-26T00:00:00+00:00"}
    wrong = [{**rows[1], "mode": "open"}, {**rows[2], "turn_scale": 1.0}, {**rows[3], "seed": 7}]
    got = bclu.select_rows([*rows, newer, *wrong], doc, seeds=3)
    assert len(got) == len(tasks)                      # one per task, the last finished; other settings left out
    assert newer in got and rows[0] not in got


def test_queries_are_drawn_as_bench_unseen_draws_them():
    libs = {n: load_library(p) for n, p in library_paths("default").items()}   # one library: the test stays fast
    entry = MapEntry("wall_corner", "test", "generated", "", 0.05, "", False, generator="none")
    fp: dict[str, dict] = {}
    disk = DiskCache.default(enabled=True)     # the test session's own cache (conftest)
    a = bclu.draw_map_queries(entry, WALL, libs, 2, seed=0, fp_caches=fp, disk_cache=disk)
    b = bclu.draw_map_queries(entry, WALL, libs, 1, seed=0, fp_caches=fp, disk_cache=disk)
    assert len(a) == 2 and b[0] == a[0]                # the first N queries of a larger draw
    assert a[0].sha256 == file_digest(WALL) and a[0].path == str(WALL.resolve())
    for q in a:
        assert math.hypot(q.goal[0] - q.start[0], q.goal[1] - q.start[1]) >= 0.4 * min(40.0, 0.8 * math.hypot(14, 12))
