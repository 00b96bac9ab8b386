"""`arcnav synth-tracks | calibrate | calibrate-paper` end to end, and their error contract."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from arcnav.cli.main import run
from arcnav.primitives.analytic import analytic_library
from arcnav.primitives.library import load_library, save_library

REQUIRED_MEASUREMENT_FIELDS = {"a3_deg", "k1", "n_trials", "radius_m", "radius_std_m", "dtheta_rad", "dtheta_std_rad",
                               "gamma_rad", "gamma_std_rad", "arc_length_m"}


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("cal")
    a3 = tuple(np.arange(-20.0, 20.5, 5.0))
    sim = analytic_library(a3_deg=a3, dtheta_rad=lambda a: math.radians(0.6 * a), backward=False)
    truth = analytic_library(a3_deg=a3, dtheta_rad=lambda a: math.radians(20 * math.tanh(a / 12) / math.tanh(20 / 12)),
                             backward=False)
    save_library(sim, d / "sim.json")
    save_library(truth, d / "truth.json")
    return d


def _one_error_line(capsys):
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith("arcnav: error:") and "Traceback" not in err[0]
    return err[0]


def test_synth_calibrate_round_trip_with_report_and_plot(files, capsys):
    d = files
    assert run(["synth-tracks", "--library", str(d / "truth.json"), "--out", str(d / "tracks.csv"),
                "--a3", "0,10,20", "--trials", "3", "--seed", "2", "--spread-deg", "0.3"]) == 0
    text = (d / "tracks.csv").read_text()
    assert text.startswith("# SYNTHETIC") and ",source" in text.splitlines()[4]
    assert run(["calibrate", str(d / "tracks.csv"), "--library", str(d / "sim.json"), "--out", str(d / "cal.json"),
                "--report", str(d / "report.json"), "--plot", str(d / "cal.png")]) == 0
    assert "wrote" in capsys.readouterr().out
    rep = json.loads((d / "report.json").read_text())
    assert rep["format"] == "arcnav.calibration" and rep["version"] == 1
    assert len(rep["measurements"]) == 3 and len(rep["trials"]) == 9
    for m in rep["measurements"]:
        assert set(m) >= REQUIRED_MEASUREMENT_FIELDS
        assert m["n_trials"] == 3
    straight = [m for m in rep["measurements"] if m["a3_deg"] == 0.0][0]
    assert straight["radius_m"] is None
    assert "residuals" in rep["fit"] and "correction" in rep["fit"]
    cal = load_library(d / "cal.json")
    assert cal.provenance["source"] == "calibrated"
    assert cal.provenance["fitted_to"]["synthetic"] is True
    assert cal.provenance["fitted_to"]["n_trials_used"] == 9
    p = cal.by_id("f+20.0_k0.0")
    assert math.degrees(p.dtheta_rad) == pytest.approx(20.0, abs=1.0)
    assert (d / "cal.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_calibrate_paper_command(files, capsys):
    d = files
    assert run(["calibrate-paper", "--library", str(d / "sim.json"), "--out", str(d / "paper.json"),
                "--report", str(d / "paper_report.json"), "--plot", str(d / "paper.png")]) == 0
    assert (d / "paper.png").read_bytes()[:4] == b"\x89PNG"
    lib = load_library(d / "paper.json")
    assert lib.provenance["source"] == "calibrated" and lib.provenance["statements"]
    assert math.degrees(lib.by_id("f+20.0_k0.0").dtheta_rad) == pytest.approx(20.0, abs=1e-6)
    rep = json.loads((d / "paper_report.json").read_text())
    assert rep["measurements"] == [] and rep["fit"]["model"] == "paper-constraints"


@pytest.mark.parametrize("csv_text, fragment", [
    ("trial,a3_deg,k1,t_s,head_x_m\n1,0,0,0,0\n", "missing column"),
    ("trial,a3_deg,k1,t_s,head_x_m,head_y_m,tail_x_m,tail_y_m\n1,0,0,0,0,0,0\n", "line 2: expected 8 fields"),
    ("trial,a3_deg,k1,t_s,head_x_m,head_y_m,tail_x_m,tail_y_m\n1,0,0,0,0,0,0,zz\n", "line 2: column 'tail_y_m'"),
])
def test_malformed_tracks_exit_2_with_one_line(files, tmp_path, capsys, csv_text, fragment):
    bad = tmp_path / "bad.csv"
    bad.write_text(csv_text)
    code = run(["calibrate", str(bad), "--library", str(files / "sim.json"), "--out", str(tmp_path / "o.json")])
    assert code == 2
    line = _one_error_line(capsys)
    assert "bad.csv" in line and fragment in line
    assert not (tmp_path / "o.json").exists()


def test_only_unusable_trials_exit_2(files, tmp_path, capsys):
    short = tmp_path / "short.csv"
    rows = ["trial,a3_deg,k1,t_s,head_x_m,head_y_m,tail_x_m,tail_y_m"]
    rows += [f"t,10,0,{0.1 * i:.1f},{0.6 + 0.01 * i},0,{-0.6 + 0.01 * i},0" for i in range(30)]  # 3 s of a 10 s cycle
    short.write_text("\n".join(rows) + "\n")
    assert run(["calibrate", str(short), "--library", str(files / "sim.json"), "--out", str(tmp_path / "o.json")]) == 2
    assert "no usable trial" in _one_error_line(capsys)


@pytest.mark.parametrize("extra, fragment", [
    (["--model", "spline"], "--model"),
    (["--period-s", "-1"], "--period-s"),
    (["--markers", "axis:0.1"], "--markers"),
    (["--markers", "gm"], "--markers"),        # the analytic library has no GM chain
    (["--markers", "feet"], "--markers"),
])
def test_bad_flags_exit_2(files, tmp_path, capsys, extra, fragment):
    assert run(["synth-tracks", "--library", str(files / "truth.json"), "--out", str(tmp_path / "t.csv"),
                "--a3", "10", "--trials", "1"]) == 0
    capsys.readouterr()
    code = run(["calibrate", str(tmp_path / "t.csv"), "--library", str(files / "sim.json"),
                "--out", str(tmp_path / "o.json"), *extra])
    assert code == 2 and fragment in _one_error_line(capsys)


def test_marker_model_option_changes_the_like_with_like_measurement(files, tmp_path, capsys):
    d = files
    assert run(["synth-tracks", "--library", str(d / "truth.json"), "--out", str(tmp_path / "t.csv"),
                "--a3", "10,20", "--trials", "2", "--clean"]) == 0
    for spec in ("axis", "axis:0.4,-0.4"):
        assert run(["calibrate", str(tmp_path / "t.csv"), "--library", str(d / "sim.json"), "--out",
                    str(tmp_path / "o.json"), "--markers", spec]) == 0
        assert load_library(tmp_path / "o.json").provenance["marker_model"] == spec


def test_calibrate_paper_default_output_sits_beside_the_simulation(files, tmp_path):
    (tmp_path / "bot.gm-sim.json").write_bytes((files / "sim.json").read_bytes())
    assert run(["calibrate-paper", "--library", str(tmp_path / "bot.gm-sim.json")]) == 0
    lib = load_library(tmp_path / "bot.calibrated.json")
    assert len(lib.provenance["simulated_library"]["sha256"]) == 64
    assert run(["calibrate-paper", "--library", str(files / "sim.json"), "--saturation-slope-ratio", "1.5"]) == 2


def test_missing_files_exit_2(files, tmp_path, capsys):
    assert run(["calibrate", str(tmp_path / "none.csv"), "--library", str(files / "sim.json"),
                "--out", str(tmp_path / "o.json")]) == 2
    assert "no such file" in _one_error_line(capsys)
    assert run(["synth-tracks", "--library", str(files / "truth.json"), "--out", str(tmp_path / "t.csv"),
                "--a3", "35"]) == 2
    assert "--a3" in _one_error_line(capsys)
