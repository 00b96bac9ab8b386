"""The goal region: a goal pose and its tolerance, and the margin the planners aim inside it.

:class:`GoalRegion` is the one goal test of arcnav: ``contains(pose)`` is the
pose within ``tol_xy_m`` of the goal position and, unless the heading is free
(``tol_theta_rad >= pi``, :attr:`GoalRegion.any_heading`), within
``tol_theta_rad`` of the goal heading.

The default tolerance (:data:`DEFAULT_TOL_XY_M`, :data:`DEFAULT_TOL_THETA_RAD`:
0.25 m and 0.25 rad, Nav2's goal checker) and the parsers of its text and
mapping forms that every front end uses live in the numpy-free
:mod:`arcnav.goal_tolerance` (the map readers and the CLI's ``--help``
import them) and are re-exported here.

Two named margins, each for one reason:

* :data:`SEARCH_MARGIN` -- every planner (the search's goal test, the
  continuous-A3 goal shots, the curve tracking, the smoothing pass, the OMPL
  goal) aims at the region shrunk to 98 % of the tolerance
  (:meth:`GoalRegion.aimed`). A plan is chained again after the search --
  step by step with scalar arithmetic (:func:`~arcnav.planning.plan.make_steps`),
  by the executor's estimate, on the robot -- in another order of
  floating-point operations and with the pose tracks of a different
  interpolation path, so a plan that lands just on the tolerance's edge may be
  judged outside it afterwards; 2 % of the tolerance (8 mm at 0.4 m) is far
  above those differences and small next to what a gait cycle can place.
* :data:`CHECK_SLACK` -- checks of a finished plan (verification, the
  executor's "reached") accept 1e-9 m / rad beyond the tolerance, for
  rounding only.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from arcnav import se2
from arcnav.goal_tolerance import (
    ANY_HEADING_RAD,
    DEFAULT_TOL_THETA_RAD,
    DEFAULT_TOL_XY_M,
    any_heading,
    tolerance_from_degrees,
    tolerance_from_mapping,
    tolerance_from_text,
    tolerance_text,
    tolerance_to_mapping,
)
from arcnav.se2 import PoseLike

__all__ = ["SEARCH_MARGIN", "CHECK_SLACK", "GoalRegion", "DEFAULT_TOL_XY_M", "DEFAULT_TOL_THETA_RAD",
           "ANY_HEADING_RAD", "tolerance_from_degrees", "tolerance_from_text", "tolerance_from_mapping",
           "tolerance_to_mapping", "tolerance_text"]

SEARCH_MARGIN = 0.98  # planners aim at this fraction of the goal tolerance (module doc)
CHECK_SLACK = 1e-9    # rounding allowance of a finished plan's goal check (m, rad)


@dataclass(frozen=True)
class GoalRegion:
    """Goal ``[x, y, theta]`` (m, rad) and tolerances (default 0.25 m, 0.25 rad); ``tol_theta_rad >= pi``: any heading."""

    goal: tuple[float, float, float]
    tol_xy_m: float = DEFAULT_TOL_XY_M
    tol_theta_rad: float = DEFAULT_TOL_THETA_RAD

    @property
    def any_heading(self) -> bool:
        """Whether every heading is accepted (the one test: :func:`arcnav.goal_tolerance.any_heading`)."""
        return any_heading(self.tol_theta_rad)

    def contains(self, pose: PoseLike, slack: float = 0.0) -> bool:
        """Whether ``pose`` is within the tolerance (plus ``slack``)."""
        if math.hypot(float(pose[0]) - self.goal[0], float(pose[1]) - self.goal[1]) > self.tol_xy_m + slack:
            return False
        return self.any_heading or abs(float(se2.angle_diff(pose[2], self.goal[2]))) <= self.tol_theta_rad + slack

    def contains_many(self, poses: NDArray[np.float64]) -> NDArray[np.bool_]:
        """:meth:`contains` of poses ``(..., 3)`` -> ``(...)`` bool."""
        P = np.asarray(poses, dtype=float)
        ok: NDArray[np.bool_] = np.hypot(P[..., 0] - self.goal[0], P[..., 1] - self.goal[1]) <= self.tol_xy_m
        if not self.any_heading:
            ok &= np.abs(se2.angle_diff(P[..., 2], self.goal[2])) <= self.tol_theta_rad
        return ok

    def aimed(self) -> GoalRegion:
        """The region the planners aim at: the tolerance times :data:`SEARCH_MARGIN` (a free heading stays free).

        Computed once per region (the search asks for it at every node near the goal).
        """
        hit = self.__dict__.get("_aimed")
        if hit is None:
            hit = GoalRegion(self.goal, self.tol_xy_m * SEARCH_MARGIN,
                             self.tol_theta_rad if self.any_heading else self.tol_theta_rad * SEARCH_MARGIN)
            object.__setattr__(self, "_aimed", hit)
        return hit

    def shrunk(self, xy_m: float = 0.0, theta_rad: float = 0.0, floor: float = 1e-9) -> GoalRegion:
        """The tolerances less ``xy_m`` / ``theta_rad`` (never below ``floor``; a free heading stays free)."""
        return replace(self, tol_xy_m=max(floor, self.tol_xy_m - xy_m),
                       tol_theta_rad=self.tol_theta_rad if self.any_heading else max(floor, self.tol_theta_rad - theta_rad))

    def distance_m(self, pose: PoseLike) -> float:
        """Distance (m) from ``pose``'s position to the goal position."""
        return math.hypot(float(pose[0]) - self.goal[0], float(pose[1]) - self.goal[1])

    def as_tuple(self) -> tuple[Any, float, float]:
        return self.goal, self.tol_xy_m, self.tol_theta_rad

    def tolerance_text(self) -> str:
        """``0.25 m, 14.3 deg`` or ``0.25 m, any heading`` (:func:`arcnav.goal_tolerance.tolerance_text`)."""
        return tolerance_text(self.tol_xy_m, self.tol_theta_rad)

    def error(self, pose: PoseLike) -> tuple[float, float]:
        """``(m, rad)``: how far ``pose`` is from the goal position, and from the goal heading (absolute)."""
        return self.distance_m(pose), abs(float(se2.angle_diff(pose[2], self.goal[2])))
