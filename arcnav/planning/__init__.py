"""Planning: whole gait cycles from start to goal, verified before they are returned.

Modules (each imports only from the rows above it):

* :mod:`.plan` -- the frozen :class:`~.plan.Plan` / :class:`~.plan.PlanStep`, the
  ``arcnav.plan`` v1 dict (:func:`~.plan.plan_to_dict`) and the RLE summary.
* :mod:`.collision_seam` -- the only place the planner meets collision checking
  (footprints from :mod:`arcnav.collision`, the fast conservative disc check, FCL).
* :mod:`.heuristics` -- corridor grid + Dijkstra 2-D distance, Reeds-Shepp/Dubins.
* :mod:`.problem` -- :class:`~.problem.Query`, :class:`~.problem.PlannerOptions`,
  :class:`~.problem.PlanningContext` (successors, risk margin, per-map structures).
* :mod:`.analytic` -- goal connection: continuous-A3 shots, curve tracking.
* :mod:`.ompl_adapter` -- the only module that imports OMPL.
* :mod:`.lattice` -- the default weighted A* over gait cycles.
* :mod:`.verify` -- the independent re-check every result passes.
* :mod:`.planner` -- :func:`~.planner.plan_query`: run a named planner, verify.
* :mod:`.bench` -- benchmark runner and OMPL-format logs.
"""
