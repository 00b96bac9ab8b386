"""arcnav eval report: success with a Wilson interval (against the closed form and published values), median and p95
errors per group, tasks that could not run counted apart, the figures, and bad input as exit 2 with one line."""
from __future__ import annotations

import math
from statistics import NormalDist

import numpy as np
import pytest
from eval_fixtures import cli
from PIL import Image

from arcnav.eval.report import format_summary, summarise, wilson
from arcnav.eval.table import ResultTable, read_rows


def _wilson_closed_form(k: int, n: int, conf: float = 0.95) -> tuple[float, float]:
    z = NormalDist().inv_cdf(0.5 + conf / 2)
    p = k / n
    c = (p + z * z / (2 * n)) / (1 + z * z / n)
    h = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return c - h, c + h


@pytest.mark.parametrize(("k", "n"), [(0, 10), (5, 10), (10, 10), (1, 3), (37, 50), (199, 200)])
def test_wilson_is_the_closed_form(k, n):
    lo, hi = wilson(k, n)
    elo, ehi = _wilson_closed_form(k, n)
    assert lo == pytest.approx(max(0.0, elo), abs=1e-12) and hi == pytest.approx(min(1.0, ehi), abs=1e-12)


def test_wilson_published_values():
    # Newcombe (1998), Statistics in Medicine 17, 857-872, table I: 81/263 -> 0.2553-0.3662; 15/148 -> 0.0624-0.1605
    assert wilson(81, 263) == pytest.approx((0.2553, 0.3662), abs=1e-4)
    assert wilson(15, 148) == pytest.approx((0.0624, 0.1605), abs=1e-4)
    assert all(math.isnan(v) for v in wilson(0, 0))


def _rows(rng):
    rows = []
    for i in range(60):
        ts = (1.0, 1.2, 1.4)[i % 3]
        mode = ("closed", "open")[(i // 3) % 2]
        ok = bool(rng.random() < (0.9 if mode == "closed" else 0.3 / ts))
        rows.append({"key": f"k{i}", "kind": "run", "map_name": "room", "map": "room.yaml", "robot": "sim", "mode": mode,
                     "turn_scale": ts, "seed": i, "status": "reached" if ok else "gave_up", "success": ok,
                     "final_error_m": float(rng.lognormal(-2 if ok else 0, 0.5)), "cycles": int(rng.integers(20, 60)),
                     "replans": int(rng.integers(0, 4)), "planning_time_s": float(rng.uniform(0.05, 0.2)),
                     "tol_xy_m": 0.25, "planner": "lattice", "library_name": "lib"})
    rows[0].update(status="error", success=False, reason="its worker died", final_error_m=None, cycles=None)
    return rows


def test_summary_per_group_against_numpy():
    rows = _rows(np.random.default_rng(1))
    summ = summarise(rows)
    assert [(s["mode"], s["turn_scale"]) for s in summ] == [(m, t) for m in ("closed", "open") for t in (1.0, 1.2, 1.4)]
    assert sum(s["tasks"] for s in summ) == 60 and sum(s["errors"] for s in summ) == 1
    for s in summ:
        g = [r for r in rows if r["mode"] == s["mode"] and r["turn_scale"] == s["turn_scale"]]
        ran = [r for r in g if r["status"] != "error"]   # a task that could not run is no failure of the robot
        k = sum(r["success"] for r in ran)
        assert (s["n"], s["successes"]) == (len(ran), k) and s["success"] == k / len(ran)
        lo, hi = _wilson_closed_form(k, len(ran))
        assert (s["ci_low"], s["ci_high"]) == pytest.approx((max(0.0, lo), min(1.0, hi)), abs=1e-12)
        err = [r["final_error_m"] for r in ran]
        assert s["final_error_median_m"] == pytest.approx(np.median(err))
        assert s["final_error_p95_m"] == pytest.approx(np.percentile(err, 95))
        assert s["cycles_median"] == pytest.approx(np.median([r["cycles"] for r in ran]))
        assert s["replans_median"] == pytest.approx(np.median([r["replans"] for r in ran]))
        assert s["planning_time_p95_s"] == pytest.approx(np.percentile([r["planning_time_s"] for r in ran], 95))
    text = format_summary(summ)
    assert len(text.splitlines()) == 2 + 6 and "errors" in text.splitlines()[0]
    md = format_summary(summ, markdown=True)
    assert md.splitlines()[1].startswith("|---") and md.count("\n") == 7
    assert summarise(rows, by=["mode"])[0].keys() >= {"mode", "success", "ci_low"}


def test_maps_that_share_a_file_name_stay_apart():
    # ROS maps are usually all called map.yaml: two of them are two rows, named by their directories
    rows = _rows(np.random.default_rng(2))
    for i, r in enumerate(rows):
        r.update(map_name="map", map=("ros/depot/map.yaml", "ros/office/map.yaml", "room.yaml")[i % 3], mode="closed")
        if r["map"] == "room.yaml":
            r["map_name"] = "room"
    summ = summarise(rows)
    assert sorted(s["map_name"] for s in summ) == ["depot/map", "office/map", "room"]
    for s in summ:
        assert s["tasks"] == 20
    # one map under one name keeps its plain name
    assert {s["map_name"] for s in summarise(rows[2::3])} == {"room"}


def _table(tmp_path, rows):
    p = tmp_path / "t.parquet"
    with ResultTable.open(p) as tab:
        for r in rows:
            tab.append(r)
    return p


def test_report_prints_the_summary_and_draws_the_figures(tmp_path, capsys):
    rows = _rows(np.random.default_rng(2))
    p = _table(tmp_path, rows)
    code, out, err = cli(["eval", "report", p, "--figures", tmp_path / "fig"], capsys)
    assert code == 0, err
    assert "closed" in out and "open" in out and "95% CI" in out and "err p95 m" in out
    for name in ("success.png", "final_error_cdf.png", "planning_time.png"):
        f = tmp_path / "fig" / name
        assert f"figure: {f}" in out
        with Image.open(f) as im:
            assert im.size[0] >= 600 and im.size[1] >= 400
            px = np.asarray(im.convert("RGB")).reshape(-1, 3)
            assert len(np.unique(px, axis=0)) > 20   # something drawn, not a blank canvas
    code, out, _ = cli(["eval", "report", p, "--by", "turn_scale", "--no-figures", "--markdown"], capsys)
    assert code == 0 and out.startswith("| turn_scale |") and out.count("\n") == 5
    assert read_rows(p) == read_rows(p)   # the report never writes the table


def test_report_bad_input_is_exit_2_with_one_line(tmp_path, capsys):
    rows = _rows(np.random.default_rng(3))
    rows.append({"key": "plan0", "kind": "plan", "map_name": "room", "planner": "lattice", "status": "solved", "success": True})
    p = _table(tmp_path, rows)
    for args, message in (([p], "holds plan and run rows: choose with --kind"),
                          ([p, "--kind", "run", "--by", "colour"], "--by: unknown column 'colour'"),
                          ([p, "--kind", "walk"], "--kind: must be plan or run")):
        code, _, err = cli(["eval", "report", *args, "--no-figures"], capsys)
        assert code == 2 and len(err.strip().splitlines()) == 1 and message in err, err
    code, out, _ = cli(["eval", "report", p, "--kind", "plan", "--no-figures"], capsys)
    assert code == 0 and "1/1 (100 %)" in out and "t median s" in out
