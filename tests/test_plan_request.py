"""One request path: ``Planner.plan(map, PlanRequest)``, seeded per request (no process-wide seed).

Oracles: a request planned again after other requests (other seeds, other planners) gives the same plan;
two threads planning at once give the plans they give one after the other; and the source itself: no
front end outside the planning package calls ``plan_query`` or seeds OMPL.
"""
from __future__ import annotations

import math
import threading
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from planning_fixtures import independent_check, open_map, small_library
from source_scan import matching_lines, package_files

from arcnav.errors import InputError
from arcnav.planning.options import PlannerOptions
from arcnav.planning.service import Planner, PlanRequest
from arcnav.primitives.control import FORWARD

PKG = Path(__file__).resolve().parents[1] / "arcnav"


@pytest.fixture(scope="module")
def svc():
    return Planner(small_library(), PlannerOptions(time_limit_s=5.0), "small")


@pytest.fixture(scope="module")
def world():
    return open_map(10.0, 8.0)


def _steps(plan):
    return [(s.primitive, s.a3_deg, s.direction, tuple(np.round(s.end_pose, 9))) for s in plan.steps]


def _req(seed, planner="ompl-rrt"):
    return PlanRequest.of((1.5, 4.0, 0.0), (7.5, 5.0, 0.0), 0.3, math.pi, planner=planner, seed=seed)


def test_a_seeded_sampling_request_gives_the_same_plan_whatever_ran_before(svc, world):
    a = svc.plan(world, _req(3))
    svc.plan(world, _req(4))
    svc.plan(world, _req(3, "ompl-kpiece"))
    b = svc.plan(world, _req(3))
    assert _steps(a) == _steps(b)
    independent_check(a, svc.library, world)


def test_seed_zero_is_reproducible_too(svc, world):
    # OMPL ignores a seed of 0 (it keeps drawing from the clock); the adapter maps it to a fixed one
    assert _steps(svc.plan(world, _req(0))) == _steps(svc.plan(world, _req(0)))


def test_seeds_give_different_sampling_runs(svc, world):
    plans = {tuple(_steps(svc.plan(world, _req(s)))) for s in range(1, 6)}
    assert len(plans) > 1   # the seed reaches the sampler


def test_concurrent_requests_plan_as_they_do_one_after_the_other(svc, world):
    seeds = [11, 12, 13, 14]
    want = {s: _steps(svc.plan(world, _req(s))) for s in seeds}
    got: dict[int, list] = {}

    def work(s: int) -> None:
        got[s] = _steps(svc.plan(world, _req(s)))

    threads = [threading.Thread(target=work, args=(s,)) for s in seeds]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert got == want


def test_a_request_carries_its_options_and_checks_its_poses(svc, world):
    lat = svc.plan(world, PlanRequest.of((1.5, 4.0, 0.0), (7.5, 5.0, 0.0), 0.3, math.pi))
    fwd = svc.plan(world, PlanRequest.of((1.5, 4.0, 0.0), (7.5, 5.0, 0.0), 0.3, math.pi,
                                         options=replace(svc.options, backward=False)))
    assert all(s.direction == FORWARD for s in fwd.steps) and lat.cycles > 0
    with pytest.raises(InputError, match="start"):
        svc.plan(world, PlanRequest.of((-5.0, 4.0, 0.0), (7.5, 5.0, 0.0)))
    for bad in (-1, True, 2**63, 1.5):
        with pytest.raises(InputError, match="seed"):
            PlanRequest.of((1.5, 4.0, 0.0), (7.5, 5.0, 0.0), seed=bad)


def test_no_front_end_plans_around_the_request_path_or_seeds_ompl():
    planning = {f"arcnav/planning/{p.name}" for p in (PKG / "planning").glob("*.py")}
    assert matching_lines(r"\bplan_query\(", package_files(), planning, skip_definitions=True) == []
    assert matching_lines(r"\bset_seed\(", package_files(), {"arcnav/planning/ompl_adapter.py"},
                          skip_definitions=True) == []
