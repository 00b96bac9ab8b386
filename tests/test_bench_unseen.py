"""benchmarks/bench_unseen.py and its manifest: the manifest is complete, a Moving AI grid converts to the ROS map
arcnav reads the same as its own .map reader, a changed or missing file stops the run with one line, and a tiny run
on a generated map plans with both planners and reports them."""
from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path

import numpy as np
import pytest
from shapely import affinity

ROOT = Path(__file__).resolve().parents[1]
import bench_unseen  # noqa: E402
import unseen_maps  # noqa: E402
from planning_fixtures import body_rect, small_library  # noqa: E402

from arcnav.maps import load_map  # noqa: E402
from arcnav.primitives.library import save_library  # noqa: E402

TINY_MAP = """type octile
height 4
width 6
map
@@@@@@
@..T.@
@.G.S@
@@W@@.
"""


def test_the_manifest_is_complete_and_varied():
    entries = unseen_maps.load_manifest(ROOT / "benchmarks" / "unseen_maps.yaml")
    fams = {e.family for e in entries}
    assert {"street", "maze", "room", "ros-real", "generated"} <= fams
    movingai = {e.family for e in entries if e.kind == "movingai"}
    assert len(movingai) >= 3
    assert sum(1 for e in entries if e.family == "ros-real") >= 4
    # not the tests' own maps
    shared = {"Berlin_0_256", "Denver_1_256", "warehouse", "tb3_sandbox"}
    for e in entries:
        assert e.resolution_m > 0 and e.resolution_note and e.licence
        if e.kind != "generated":
            assert "/" in e.repo and len(e.commit) == 40 and e.files
            assert not any(Path(f.path).stem in shared for f in e.files)
    held = sum(e.held_out for e in entries)
    assert 0.2 * len(entries) <= held <= 0.45 * len(entries)


def test_a_manifest_entry_without_a_field_is_refused(tmp_path):
    text = (ROOT / "benchmarks" / "unseen_maps.yaml").read_text()
    bad = tmp_path / "m.yaml"
    bad.write_text(text.replace("    licence: \"Apache-2.0 (navigation2's LICENSE)\"\n", "", 1))
    with pytest.raises(ValueError, match="nav2_depot.*missing licence"):
        unseen_maps.load_manifest(bad)


def test_the_movingai_conversion_matches_arcnavs_own_reader(tmp_path):
    src = tmp_path / "tiny.map"
    src.write_text(TINY_MAP)
    g = unseen_maps.read_movingai_grid(TINY_MAP)
    assert g.shape == (4, 6)
    assert g[1].tolist() == [True, False, False, True, False, True]      # T is blocked, . free
    assert g[2].tolist() == [True, False, False, False, False, True]     # G and S are free
    assert not g[3, 5] and g[3, 2]                                       # W blocked
    ros = load_map(unseen_maps.movingai_to_ros(src, tmp_path / "tiny.yaml", 0.5))
    own = load_map(src, resolution_m=0.5)
    assert ros.resolution_m == own.resolution_m == 0.5
    assert ros.bounds == own.bounds == (0.0, 0.0, 3.0, 2.0)
    np.testing.assert_array_equal(ros.occupied, own.occupied)
    # a crop keeps the window, the top text row still the top of the map
    c = load_map(unseen_maps.movingai_to_ros(src, tmp_path / "crop.yaml", 1.0, crop=(1, 1, 4, 2)))
    assert c.shape == (2, 4) and c.bounds == (0.0, 0.0, 4.0, 2.0)
    np.testing.assert_array_equal(c.occupied[::-1], g[1:3, 1:5])
    with pytest.raises(ValueError, match="outside"):
        unseen_maps.movingai_to_ros(src, tmp_path / "bad.yaml", 1.0, crop=(3, 0, 4, 2))


def _fetched_entry(tmp_path: Path, content: bytes) -> tuple[unseen_maps.MapEntry, Path]:
    entry = unseen_maps.MapEntry(name="tiny", family="maze", kind="movingai", licence="test", resolution_m=0.5,
                                 resolution_note="test", held_out=False, repo="someone/maps", commit="a" * 40,
                                 files=(unseen_maps.MapFile("m/tiny.map", hashlib.sha256(content).hexdigest()),))
    return entry, tmp_path / "maps"


def test_a_changed_or_missing_file_is_one_clear_line(tmp_path, capsys):
    entry, maps_dir = _fetched_entry(tmp_path, TINY_MAP.encode())
    with pytest.raises(unseen_maps.MapFileError, match=r"tiny: .*tiny\.map is missing \(fetch it"):
        unseen_maps.check_files(entry, maps_dir)
    p = maps_dir / "someone_maps" / "m" / "tiny.map"
    p.parent.mkdir(parents=True)
    p.write_text(TINY_MAP.replace("T", "."))
    with pytest.raises(unseen_maps.MapFileError) as err:
        unseen_maps.materialise(entry, maps_dir, tmp_path / "work")
    msg = str(err.value)
    assert "\n" not in msg and "sha256" in msg and "someone/maps@aaaaaaaa" in msg
    p.write_text(TINY_MAP)
    assert load_map(unseen_maps.materialise(entry, maps_dir, tmp_path / "work")).shape == (4, 6)
    # the script stops before planning, with the one line and exit 2
    manifest = tmp_path / "manifest.yaml"
    manifest.write_text("format: arcnav.unseen-maps\nversion: 1\nmaps:\n"
                        "  - {name: tiny, family: maze, kind: movingai, licence: test, resolution_m: 0.5, resolution_note: t,\n"
                        f"     held_out: false, repo: someone/maps, commit: {'b' * 40},\n"
                        f"     files: [{{path: m/tiny.map, sha256: '{'0' * 64}'}}]}}\n")
    assert bench_unseen.main(["--manifest", str(manifest), "--maps-dir", str(maps_dir), "--quiet"]) == 2
    err_text = capsys.readouterr().err.strip()
    assert err_text.count("\n") == 0 and err_text.startswith("bench_unseen: tiny: ") and "sha256" in err_text
    assert bench_unseen.main(["--manifest", str(manifest), "--maps-dir", str(maps_dir), "--fetch-help"]) == 0
    assert f"raw.githubusercontent.com/someone/maps/{'b' * 40}/m/tiny.map" in capsys.readouterr().out


def test_options_are_typed_and_unknown_ones_refused():
    kw = bench_unseen.parse_options(["weight=2", "backward=false", "heading_bins=36", "smooth_time_limit_s=none"])
    assert kw == {"weight": 2.0, "backward": False, "heading_bins": 36, "smooth_time_limit_s": None}
    with pytest.raises(SystemExit, match="KEY=VALUE"):
        bench_unseen.parse_options(["no_such_knob=1"])


def test_a_tiny_run_on_a_generated_map_plans_and_reports(tmp_path, capsys):
    manifest = tmp_path / "manifest.yaml"
    manifest.write_text("format: arcnav.unseen-maps\nversion: 1\nmaps:\n"
                        "  - {name: wood, family: generated, kind: generated, generator: forest, seed: 3, size_m: [14.0, 10.0],\n"
                        "     licence: generated, resolution_m: 0.1, resolution_note: t, held_out: false}\n")
    out_json = tmp_path / "out.json"
    lib = tmp_path / "small.json"   # exact arcs and a bulk body: prepared in a fraction of a second
    save_library(small_library(), lib)
    rc = bench_unseen.main(["--manifest", str(manifest), "--queries", "2", "--time-limit", "0.3", "--libraries", str(lib),
                            "--work-dir", str(tmp_path / "work"), "--json", str(out_json), "--quiet"])
    assert rc == 0
    out = capsys.readouterr().out
    assert "budget 0.3 s" in out and "load " in out and "small.json" in out
    doc = json.loads(out_json.read_text())
    runs = doc["runs"]
    assert {r["planner"] for r in runs} == {"lattice", "ompl-rs"} and {r["library"] for r in runs} == {"small"}
    q = runs[0]
    # the query is valid: both poses free for the body, inside the map, apart, with Nav2's tolerance
    m = load_map(tmp_path / "work" / "wood.yaml")
    x0, y0, x1, y1 = m.bounds
    body = body_rect(small_library())
    for p in (q["start"], q["goal"]):
        assert x0 < p[0] < x1 and y0 < p[1] < y1 and -math.pi <= p[2] < math.pi
        placed = affinity.translate(affinity.rotate(body, p[2], origin=(0, 0), use_radians=True), p[0], p[1])
        assert not placed.intersects(m.obstacles)   # an independent check: the body is free there
    assert q["distance_m"] >= 0.4 * min(40.0, 0.8 * math.hypot(x1 - x0, y1 - y0)) - 1e-9
    (s,) = doc["summaries"]["all"]
    assert s["queries"] == 2 and s["library"] == "small"
