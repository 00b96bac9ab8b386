"""A seeded ROS run does the same whatever the machine's load (the project's reproducibility rule).

The demo graph (map, planner, simulated driver, executor; ``maps/wall_corner.yaml``, seed 0,
a hidden-obstacle-free world whose wall the antennae touch several times) runs twice: once
quietly, once with the process loaded -- a thread hogging the interpreter and every pose,
antenna and driver-report message handed to the executor late, by a fixed latency pattern
that also delivers them out of order. What the executor observes per cycle (command,
fraction, observed pose, contacts) and where the simulated robot truly ends must be the same.
(Before the executor waited for the messages the driver's report names, the loaded run lost
cycle 12's contact to the 0.1 s contact grace window, and even two quiet runs could differ:
whether a 30 Hz pose tick fell between two contacts decided if the second counted.)
"""
from __future__ import annotations

import itertools
import os
import threading
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("rclpy")  # skipped only where the ROS extra is truly missing

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"   # before any context exists

from rclpy.parameter import Parameter  # noqa: E402

from arcnav.ros.demo import run_demo  # noqa: E402
from arcnav.ros.executor_node import ExecutorNode  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
DOMAIN = 1 + (os.getpid() + 83) % 100   # one domain per test process (not the other ROS tests')
# covers the contacts (the hidden crate: with the rebuilt libraries the wall_corner route no longer grazes the
# wall's end, the crate is met from cycle 37 on) and the backing off after them
CYCLES = 48


def _demo(loaded: bool, monkeypatch: pytest.MonkeyPatch) -> tuple[list[dict[str, Any]], Any]:
    stop = threading.Event()
    timers: list[threading.Timer] = []
    if loaded:
        # delivery latencies (s) in a fixed cycle: longer than the old contact grace (0.1 s), and varied,
        # so a later message often overtakes an earlier one
        for name, pattern in (("_on_pose", (0.0, 0.3, 0.05, 0.2)), ("_on_wrench", (0.25, 0.0, 0.15, 0.3, 0.05)),
                              ("_on_report", (0.0, 0.12, 0.02))):
            orig = getattr(ExecutorNode, name)
            delays = itertools.cycle(pattern)

            def late(self: Any, *args: Any, _orig: Any = orig, _delays: Any = delays) -> None:
                def deliver() -> None:
                    if not stop.is_set():
                        _orig(self, *args)
                t = threading.Timer(next(_delays), deliver)
                t.daemon = True
                timers.append(t)
                t.start()

            monkeypatch.setattr(ExecutorNode, name, late)

    def hog() -> None:
        x = 0
        while not stop.is_set():
            x = (x * 31 + 7) % 1000003

    def on_ready(g: Any) -> None:
        g.executor.set_parameters([Parameter("max_cycles", value=CYCLES)])
        if loaded:
            threading.Thread(target=hog, daemon=True).start()

    holder: dict[str, Any] = {}

    def keep(g: Any) -> None:
        holder["g"] = g
        on_ready(g)

    try:
        res = run_demo(str(REPO / "maps" / "wall_corner.yaml"), str(REPO / "maps" / "worlds" / "wall_corner_hidden.yaml"),
                       time_scale=200.0, seed=0, timeout_s=240.0,
                       domain_id=DOMAIN, on_ready=keep,
                       # the planner's wall-time safety stops (5 s search, half of it for smoothing) are the
                       # one thing left that load may change; the budgets that shape a plan count work
                       # (no clearance cost: the plan must graze the wall for the antennae to touch it, the
                       # contacts whose timing this test is about)
                       overrides={"time_limit_s": 120.0, "clearance_m": 0.0})
    finally:
        stop.set()
        for t in timers:
            t.cancel()
        monkeypatch.undo()
    run = holder["g"].executor.results[-1]
    seen = [{"cycle": r["cycle"], "command": r["command"], "fraction": r["fraction"], "observed_pose": r["observed_pose"],
             "contacts": r["contacts"], "replan_reason": r["replan_reason"], "faults": r.get("faults")}
            for r in run.records]
    return seen, res


def test_the_demo_observes_the_same_cycles_under_load(monkeypatch):
    quiet, res_q = _demo(False, monkeypatch)
    loaded, res_l = _demo(True, monkeypatch)
    assert len(quiet) == CYCLES and sum(len(c["contacts"]) for c in quiet) >= 2, (res_q.final, quiet[-1])
    for a, b in zip(quiet, loaded, strict=False):
        assert a == b, f"cycle {a['cycle']} differs under load:\n quiet  {a}\n loaded {b}"
    assert len(loaded) == len(quiet), (res_q.final, res_l.final)
    assert res_l.true_pose == res_q.true_pose
    assert (res_l.final["status"], res_l.final["reason"]) == (res_q.final["status"], res_q.final["reason"])
