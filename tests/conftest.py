"""Test-wide settings.

Hypothesis: no per-example deadline (CI machines are shared and the first example pays for
imports); a fixed database-free profile so runs are reproducible.
"""
from __future__ import annotations

import os

import pytest
from hypothesis import HealthCheck, settings

settings.register_profile(
    "arcnav",
    deadline=None,
    database=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "arcnav"))
os.environ.setdefault("MPLBACKEND", "Agg")
# the preparation cache (arcnav/cache.py): one per test session, never the user's own
if "ARCNAV_CACHE_DIR" not in os.environ:
    import tempfile

    os.environ["ARCNAV_CACHE_DIR"] = tempfile.mkdtemp(prefix="arcnav-test-cache-")


@pytest.fixture(scope="session")
def lib_file(tmp_path_factory):
    """The small test library (planning_fixtures.small_library) as a library file, for the CLI tests."""
    from planning_fixtures import small_library

    from arcnav.primitives.library import save_library

    p = tmp_path_factory.mktemp("lib") / "small.json"
    save_library(small_library(), p)
    return p
