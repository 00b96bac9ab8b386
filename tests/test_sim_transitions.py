"""Transition cycles measured on the MuJoCo plant (arcnav.sim.transitions, ``arcnav sim transitions``)."""
from __future__ import annotations

import math

import numpy as np
from sim_helpers import DT_S, GM_LIB, gm_library

from arcnav.cli.main import run as cli
from arcnav.primitives.control import FORWARD, Control
from arcnav.primitives.library import load_library
from arcnav.primitives.transitions import transition_model
from arcnav.sim.physics import load_physics, physics_path_for
from arcnav.sim.transitions import TransitionProtocol, measure_transitions, run_pair


def _k1_zero(lib):
    return lib.with_primitives([p for p in lib.primitives if p.k1 == 0.0])


def test_the_cycle_after_a_change_is_measured_against_the_steady_one_and_repeats_with_the_seed():
    lib = _k1_zero(gm_library())
    spec = load_physics(physics_path_for("robophysical"))
    proto = TransitionProtocol(a3_deg=(0.0, 20.0), backoff=False, trials=1, settle_cycles=1, seed=3)
    model, trials = measure_transitions(lib, spec, proto, timestep_s=DT_S)
    assert len(trials) == 2 and all(t.excess is not None for t in trials)
    for t in trials:
        # T = S (+) excess, each in its own start frame
        s, e = np.asarray(t.steady), np.asarray(t.excess)
        c, sn = math.cos(s[2]), math.sin(s[2])
        got = np.array([s[0] + c * e[0] - sn * e[1], s[1] + sn * e[0] + c * e[1], s[2] + e[2]])
        np.testing.assert_allclose(got[:2], np.asarray(t.transition)[:2], atol=1e-9)
        assert abs(math.remainder(got[2] - t.transition[2], 2 * math.pi)) < 1e-9
    (tab,) = model.tables
    assert tab.from_direction == tab.to_direction == FORWARD
    np.testing.assert_allclose(tab.delta[[0, 1], [0, 1]], 0.0)   # nothing changed: no excess
    # one trial per entry: the table holds that trial's excess (mean of one), sd 0
    up = next(t for t in trials if t.control[0] == 20.0)
    down = next(t for t in trials if t.control[0] == 0.0)
    np.testing.assert_allclose(tab.delta[0, 1], up.excess, atol=1e-12)
    np.testing.assert_allclose(tab.delta[1, 0], down.excess, atol=1e-12)
    assert up.steady[2] > 0 and abs(down.steady[2]) < 0.5 * up.steady[2]
    again = run_pair(lib, spec, proto, Control(0.0, 0.0, FORWARD), Control(20.0, 0.0, FORWARD), timestep_s=DT_S)
    assert again[0].excess == up.excess


def test_cli_writes_the_library_with_its_transition_model_and_rejects_bad_input(tmp_path, capsys):
    from arcnav.primitives.library import save_library  # noqa: PLC0415

    src = tmp_path / "lib.json"
    save_library(_k1_zero(load_library(GM_LIB)), src)
    out = tmp_path / "with.json"
    assert cli(["sim", "transitions", "--library", str(src), "--out", str(out), "--a3", "0,10", "--no-backoff",
                "--trials", "1", "--timestep-s", str(DT_S)]) == 0, capsys.readouterr().err
    m = transition_model(load_library(out))
    assert m is not None and len(m.tables) == 1 and m.provenance["tool"] == "arcnav sim transitions"
    capsys.readouterr()
    assert cli(["sim", "transitions", "--library", str(src), "--out", str(tmp_path / "x.json"), "--a3", "10"]) == 2
    err = capsys.readouterr().err.strip()
    assert "--a3" in err and len(err.splitlines()) == 1
    assert not (tmp_path / "x.json").exists()
