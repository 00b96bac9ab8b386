"""The frozen values cross process boundaries (process pools, Dask): pickle round trips give equal values, still frozen.

Oracle: the value itself (field by field, arrays elementwise) and a second independent load of the same file.
"""
from __future__ import annotations

import math
import pickle
import subprocess
import sys
from pathlib import Path
from types import MappingProxyType

import numpy as np
import pytest

from arcnav.maps import load_map
from arcnav.planning.planner import plan_query
from arcnav.planning.problem import PlannerOptions, PlanningContext, Query
from arcnav.primitives.library import default_library_path, load_library
from arcnav.primitives.tracks import Trial

ROOT = Path(__file__).resolve().parents[1]


def _same(a, b):
    if isinstance(a, np.ndarray):
        np.testing.assert_array_equal(a, b)
        assert not b.flags.writeable
        return
    assert type(a) is type(b) or (isinstance(a, MappingProxyType) and isinstance(b, MappingProxyType)), (type(a), type(b))
    if hasattr(a, "__dataclass_fields__"):
        for name in a.__dataclass_fields__:
            _same(getattr(a, name), getattr(b, name))
    elif isinstance(a, (dict, MappingProxyType)):
        assert a.keys() == b.keys()
        for k in a:
            _same(a[k], b[k])
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b)
        for x, y in zip(a, b, strict=True):
            _same(x, y)
    elif isinstance(a, float) and math.isnan(a):
        assert math.isnan(b)
    else:
        assert a == b


def test_library_primitive_and_plan_round_trip():
    lib = load_library(default_library_path())
    back = pickle.loads(pickle.dumps(lib))
    _same(lib, back)
    _same(load_library(default_library_path()), back)
    assert isinstance(back.robot, MappingProxyType)
    with pytest.raises(TypeError):
        back.robot["name"] = "x"   # still frozen
    m = load_map(str(ROOT / "maps" / "wall_corner.yaml"))
    s = m.scenarios[0]
    plan = plan_query(PlanningContext(m, lib, PlannerOptions()), Query(s.start, s.goal, s.goal_tol_xy_m, s.goal_tol_theta_rad))
    pb = pickle.loads(pickle.dumps(plan))
    _same(plan, pb)
    assert isinstance(pb.stats, MappingProxyType)


def test_trial_round_trip():
    t = Trial("t1", 10.0, 0.0, "forward", np.arange(3.0), np.zeros((3, 2)), np.ones((3, 2)), 7, {"source": "plant"})
    _same(t, pickle.loads(pickle.dumps(t)))


def test_sim_experiment_in_two_worker_processes(tmp_path):
    # `arcnav sim experiment --jobs 2` crashed with "cannot pickle 'mappingproxy'"; the tracks must be those of --jobs 1
    pytest.importorskip("mujoco")
    outs = {}
    for jobs in (1, 2):
        out = tmp_path / f"tracks{jobs}.csv"
        r = subprocess.run([sys.executable, "-m", "arcnav.cli.main", "sim", "experiment", "--a3", "0,10", "--k1", "0",
                            "--direction", "forward", "--trials", "1", "--cycles", "1", "--jobs", str(jobs),
                            "--out", str(out)], capture_output=True, text=True, timeout=600)
        assert r.returncode == 0, r.stderr[-2000:]
        outs[jobs] = [x for x in out.read_text().splitlines() if not x.startswith("#")]
    assert outs[1] == outs[2] and len(outs[1]) > 2
