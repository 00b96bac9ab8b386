"""Build the compiled planner core (``arcnav.planning._core`` from ``csrc/core.cpp``); everything else is in pyproject.toml.

The extension is compiled without floating-point contraction (``-ffp-contract=off``) so that its arithmetic
is the Python reference search's, operation for operation (``tests/test_planning_core.py`` checks the plans
are identical). The SHA-256 of the source is compiled in, so that a stale build is detected at import
(``arcnav.planning.core``).
"""
import hashlib
from pathlib import Path

from pybind11.setup_helpers import Pybind11Extension
from setuptools import setup

_SRC = Path(__file__).resolve().parent / "csrc" / "core.cpp"
_HASH = hashlib.sha256(_SRC.read_bytes()).hexdigest()

setup(
    ext_modules=[
        Pybind11Extension(
            "arcnav.planning._core",
            ["csrc/core.cpp"],
            cxx_std=17,
            define_macros=[("ARCNAV_CORE_SOURCE_HASH", f'"{_HASH}"')],
            extra_compile_args=["-O3", "-ffp-contract=off", "-fno-fast-math"],
        )
    ]
)
