"""What ``arcnav plan`` and ``arcnav run`` share: the query flags, the library flag, the spinner."""
from __future__ import annotations

import math
import os
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from arcnav.cli.args import parse_floats
from arcnav.errors import InputError
from arcnav.goal_tolerance import DEFAULT_TOL_THETA_RAD, DEFAULT_TOL_XY_M, default_tolerance_text, tolerance_from_text

__all__ = ["pose_flag", "tolerance_flag", "GOAL_TOL_HELP", "resolve_query", "library_flag", "check_planner", "check_k1", "spinner"]


def pose_flag(text: str, flag: str) -> tuple[float, float, float]:
    """``X,Y,DEG`` -> ``(x, y, theta_rad)`` (a heading that looks like radians is warned about: :mod:`arcnav.fields`)."""
    from arcnav.fields import angle_rad  # noqa: PLC0415

    x, y, deg = parse_floats(text, flag, 3, "X,Y,DEG")
    return x, y, angle_rad(deg, flag, "the heading", "deg")


#: The ``--goal-tol`` help of ``plan`` and ``run``: the default, and how to ask for any heading.
GOAL_TOL_HELP = (f"Goal tolerance: position (m), heading (deg) [{default_tolerance_text()} (XY_M,any); "
                 f"a map scenario's own when its goal is used]")


def tolerance_flag(text: str, flag: str) -> tuple[float, float]:
    """``XY_M,DEG`` or ``XY_M,any`` -> ``(tol_xy_m, tol_theta_rad)`` (:func:`arcnav.goal_tolerance.tolerance_from_text`)."""
    return tolerance_from_text(text, flag)


def check_planner(planner: str) -> None:
    """``--planner``: a known name, and one the installed OMPL can run (the core says the same about values)."""
    from arcnav.planning.planner import PLANNERS, available_planners  # noqa: PLC0415

    if planner not in PLANNERS:
        raise InputError("--planner", f"unknown planner {planner!r} (choose from {', '.join(PLANNERS)})")
    if planner not in available_planners():
        raise InputError("--planner", f"{planner}: the installed OMPL wheel does not bind it (no constructor)")


def check_k1(lib: Any, lib_name: str, k1: float) -> None:
    """``--k1``: one of the library's ``k1`` values."""
    if not any(math.isclose(v, k1, abs_tol=1e-9) for v in lib.k1_values()):
        have = ", ".join(f"{v:g}" for v in lib.k1_values())
        raise InputError("--k1", f"{lib_name} has no primitives with k1={k1:g} (it has {have})")


def resolve_query(m: Any, map_path: str, start: str | None, goal: str | None, goal_tol: str | None) -> Any:
    """The planning :class:`~arcnav.planning.problem.Query` of the flags, the map's scenario filling in.

    ``--start`` / ``--goal`` default to the scenario's; ``--goal-tol`` to the
    scenario's when the goal is the scenario's, else the default tolerance
    (0.25 m and 0.25 rad, :mod:`arcnav.goal_tolerance`: a goal pose means a pose).
    Checks both poses against the map (:func:`arcnav.maps.validate_scenario`);
    raises :class:`InputError` naming the map or the flag.
    """
    from arcnav.maps import validate_scenario  # noqa: PLC0415
    from arcnav.planning.problem import Query  # noqa: PLC0415

    sc = m.scenario
    if (start is None or goal is None) and sc is None:
        raise InputError(map_path, "has no scenario: give --start X,Y,DEG and --goal X,Y,DEG")
    s = pose_flag(start, "--start") if start is not None else tuple(sc.start)
    g = pose_flag(goal, "--goal") if goal is not None else tuple(sc.goal)
    if goal_tol is not None:
        tol_xy, tol_th = tolerance_flag(goal_tol, "--goal-tol")
    elif sc is not None and goal is None:
        tol_xy, tol_th = sc.goal_tol_xy_m, sc.goal_tol_theta_rad
    else:
        tol_xy, tol_th = DEFAULT_TOL_XY_M, DEFAULT_TOL_THETA_RAD
    validate_scenario(m, s, g, source=map_path)
    return Query(s, g, tol_xy, min(tol_th, math.pi))


def display_available() -> bool:
    """Whether a GUI window (the Rerun viewer) can open here: always on macOS and Windows, else when DISPLAY or
    WAYLAND_DISPLAY is set."""
    if sys.platform == "darwin" or sys.platform.startswith("win"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


@contextmanager
def spinner(text: str, delay_s: float = 1.0) -> Iterator[None]:
    """A rich spinner on stderr that appears only when the work takes longer than ``delay_s``.

    rich is imported only then (in the spinner's thread): a quick command never pays for it.
    """
    import threading  # noqa: PLC0415

    if not sys.stderr.isatty():
        yield
        return
    stop = threading.Event()

    def run() -> None:
        if stop.wait(delay_s):
            return
        from rich.console import Console  # noqa: PLC0415

        st = Console(stderr=True).status(text)
        st.start()
        stop.wait()
        st.stop()

    th = threading.Thread(target=run, daemon=True)
    th.start()
    try:
        yield
    finally:
        stop.set()
        th.join()


def library_flag(path: Path | None) -> tuple[Any, str]:
    """The ``--library`` file (default: the shipped one) loaded, and its name."""
    from arcnav.primitives.library import default_library_path, load_library  # noqa: PLC0415

    p = path if path is not None else default_library_path()
    if path is None and not Path(p).exists():
        raise InputError(p, "the default primitive library is missing: give --library FILE")
    return load_library(p), str(p)
