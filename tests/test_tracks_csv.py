"""Tracks CSV: reading, writing, and one clear error per malformed input."""
from __future__ import annotations

import math

import numpy as np
import pytest

from arcnav.errors import InputError
from arcnav.primitives.analytic import analytic_library
from arcnav.primitives.synthetic_tracks import TrackNoise, TrialSpread, synthetic_trials
from arcnav.primitives.tracks import REQUIRED_COLUMNS, parse_tracks, read_tracks, write_tracks

HEADER = ",".join(REQUIRED_COLUMNS)


def test_parse_groups_trials_and_reads_missing_markers_as_nan():
    text = "\n".join([
        "# a comment line", HEADER,
        "t1,10,0,0.0,1.0,0.0,0.0,0.0",
        "t1,10,0,0.1,,,0.1,0.0",          # head not seen
        "t2,-5,0.2,0.0,1,2,3,4",
        "t1,10,0,0.2,1.2,0.1,nan,NaN",    # tail not seen
        "",
    ])
    trials = parse_tracks(text, "x.csv")
    assert [t.trial_id for t in trials] == ["t1", "t2"]
    t1 = trials[0]
    assert t1.a3_deg == 10 and t1.k1 == 0 and t1.direction == "forward"
    np.testing.assert_allclose(t1.t_s, [0.0, 0.1, 0.2])
    assert np.isnan(t1.head_xy_m[1]).all() and np.isnan(t1.tail_xy_m[2]).all()
    assert t1.both_seen.tolist() == [True, False, False]
    assert trials[1].k1 == 0.2 and trials[1].a3_deg == -5
    assert not t1.t_s.flags.writeable


def test_trial_ids_reused_across_settings_are_separate_runs():
    text = HEADER + "\n1,0,0,0,1,0,0,0\n1,0,0,0.1,1,0,0,0\n1,10,0,0,1,0,0,0\n1,10,0,0.1,1,0,0,0\n2,10,0,5,1,0,0,0\n"
    trials = parse_tracks(text)
    assert [(t.trial_id, t.a3_deg, t.n_frames) for t in trials] == [
        ("1@a3=0,k1=0,forward", 0.0, 2), ("1@a3=10,k1=0,forward", 10.0, 2), ("2", 10.0, 1)]


@pytest.mark.parametrize("sep", [";", "\t"])
def test_semicolon_and_tab_separated_files_are_read(sep):
    text = sep.join(REQUIRED_COLUMNS) + "\r\n" + sep.join(["t", "5", "0", "0.0", "1", "0", "", ""]) + "\r\n"
    (t,) = parse_tracks(text)
    assert t.a3_deg == 5 and np.isnan(t.tail_xy_m).all() and t.head_xy_m.tolist() == [[1.0, 0.0]]


def test_extra_columns_and_direction_are_kept():
    text = "source,direction," + HEADER + "\nsynthetic,backward,a,3,0,0,1,1,0,0\n"
    (t,) = parse_tracks(text)
    assert t.direction == "backward" and t.extra["source"] == "synthetic"


@pytest.mark.parametrize("text, fragment", [
    ("", "no header"),
    ("trial,a3_deg,k1,t_s,head_x_m,head_y_m,tail_x_m\n", "missing column(s) tail_y_m"),
    (HEADER + ",trial\n", "duplicate column"),
    (HEADER + "\n", "no data rows"),
    (HEADER + "\nt,1,0,0,1,1,1\n", "line 2: expected 8 fields, got 7"),
    (HEADER + "\nt,1,0,0,1,1,1,1\nt,1,0,0.1,1,x,1,1\n", "line 3: column 'head_y_m' is not a number"),
    (HEADER + "\nt,1,0,,1,1,1,1\n", "line 2: column 't_s' is empty"),
    (HEADER + "\n,1,0,0,1,1,1,1\n", "line 2: column 'trial' is empty"),
    (HEADER + "\nt,abc,0,0,1,1,1,1\n", "line 2: column 'a3_deg' is not a number"),
    (HEADER + "\nt,1,0,0,inf,1,1,1\n", "must be finite"),
    (HEADER + "\nt,1,0,0.5,1,1,1,1\nt,1,0,0.5,1,1,1,1\n", "line 3: t_s must increase"),
    (HEADER + ",direction\nt,1,0,0,1,1,1,1,sideways\n", "'direction' must be forward or backward"),
])
def test_malformed_input_is_one_line_naming_file_and_line(text, fragment):
    with pytest.raises(InputError) as ei:
        parse_tracks(text, "bad.csv")
    msg = ei.value.one_line()
    assert msg.startswith("bad.csv: ") and fragment in msg and "\n" not in msg


def test_read_tracks_file_errors(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        read_tracks(tmp_path / "nope.csv")
    (tmp_path / "empty.csv").write_text("  \n")
    with pytest.raises(InputError, match="file is empty"):
        read_tracks(tmp_path / "empty.csv")
    with pytest.raises(InputError, match="is a directory"):
        read_tracks(tmp_path)


def test_write_read_round_trip_of_synthetic_tracks(tmp_path):
    lib = analytic_library(a3_deg=(0.0, 10.0))
    trials = synthetic_trials(lib, [0.0, 10.0], np.random.default_rng(3), n_trials=2,
                              noise=TrackNoise(), spread=TrialSpread())
    path = tmp_path / "tracks.csv"
    write_tracks(trials, path, comments=["synthetic test tracks"], extra_columns=["source"])
    text = path.read_text()
    assert text.startswith("# synthetic test tracks\n")
    assert text.splitlines()[1].startswith(HEADER + ",direction,source")
    back = read_tracks(path)
    assert [t.trial_id for t in back] == [t.trial_id for t in trials]
    for a, b in zip(trials, back, strict=True):
        assert b.extra["source"].startswith("synthetic:")
        np.testing.assert_allclose(b.t_s, a.t_s, atol=1e-4)
        np.testing.assert_array_equal(np.isnan(b.head_xy_m), np.isnan(a.head_xy_m))
        ok = ~np.isnan(a.head_xy_m)
        np.testing.assert_allclose(b.head_xy_m[ok], a.head_xy_m[ok], atol=1e-6)
        assert math.isclose(b.a3_deg, a.a3_deg)
