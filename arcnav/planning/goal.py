"""The goal region: a goal pose and its tolerance, and the margin the planners aim inside it.

:class:`GoalRegion` is the one goal test of arcnav: ``contains(pose)`` is the
pose within ``tol_xy_m`` of the goal position and, unless the heading is free
(``tol_theta_rad >= pi``), within ``tol_theta_rad`` of the goal heading.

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
from arcnav.se2 import PoseLike

__all__ = ["SEARCH_MARGIN", "CHECK_SLACK", "GoalRegion"]

SEARCH_MARGIN = 0.98  # planners aim at this fraction of the goal tolerance (module doc)
CHECK_SLACK = 1e-9    # rounding allowance of a finished plan's goal check (m, rad)


@dataclass(frozen=True)
class GoalRegion:
    """Goal ``[x, y, theta]`` (m, rad) and tolerances; ``tol_theta_rad >= pi`` means any heading."""

    goal: tuple[float, float, float]
    tol_xy_m: float
    tol_theta_rad: float = math.pi

    @property
    def any_heading(self) -> bool:
        return self.tol_theta_rad >= math.pi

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
