"""Planning: whole gait cycles from start to goal, verified before they are returned.

Modules (each imports only from the rows above it):

* :mod:`.goal` -- :class:`~.goal.GoalRegion`, the one goal test, and the
  margin the planners aim inside it.
* :mod:`.plan` -- the frozen :class:`~.plan.Plan` / :class:`~.plan.PlanStep`, the
  ``arcnav.plan`` v1 dict (:func:`~.plan.plan_to_dict`) and the RLE summary.
* :mod:`.heuristics` -- corridor grid + Dijkstra 2-D distance, Reeds-Shepp/Dubins.
* :mod:`.analytic` -- goal connection: continuous-A3 shots, curve tracking.
* :mod:`.costs` -- :class:`~.costs.CostModel`, the cost of cycles and junctions
  (the search's and the smoothing pass's).
* :mod:`.problem` -- :class:`~.problem.Query`, :class:`~.problem.PlannerOptions`,
  :class:`~.problem.PlanningContext` (its named parts: successors, costs, the
  cycle checker of :mod:`arcnav.collision.search`, corridor grid, tables).
* :mod:`.ompl_adapter` -- the only module that imports OMPL.
* :mod:`.smooth` -- the smoothing pass over the search's controls.
* :mod:`.lattice` -- the default weighted A* over gait cycles.
* :mod:`.verify` -- the independent re-check every result passes.
* :mod:`.planner` -- :func:`~.planner.plan_query`: run a named planner, verify.
* :mod:`.bench` -- benchmark runner and OMPL-format logs.
"""
