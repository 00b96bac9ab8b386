"""A Ctrl-C at any moment of a fresh ``arcnav eval`` sweep stops it (issue 24: 2 of 12 were lost in the first
seconds): during the imports, the reading of the spec, the LocalCluster's start and the first tasks. The
benchmark ``benchmarks/bench_eval_signals.py`` draws 50 random moments; this test takes a few fixed ones."""
from __future__ import annotations

import tempfile
from pathlib import Path

import pytest
from bench_eval_signals import SPEC, trial


@pytest.fixture(scope="module")
def sweep_dir():
    with tempfile.TemporaryDirectory() as d:
        (Path(d) / "sweep.yaml").write_text(SPEC)
        yield Path(d)


@pytest.mark.parametrize("delay_s", [0.3, 1.2, 2.5, 4.0, 6.0])
def test_a_sigint_early_in_a_two_worker_sweep_stops_it(sweep_dir, delay_s):
    ok, code, last, traceback = trial(sweep_dir, delay_s)
    assert ok and not traceback, (code, last)
    assert last.startswith("arcnav: ") and "interrupted" in last
