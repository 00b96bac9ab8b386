"""The clearance cost's defaults: one place for what ``PlannerOptions``, ``--clearance`` and the ROS nodes use.

The lattice search charges a cycle whose conservative clearance ``m`` (its disc cover on the distance
field, beyond the grown footprint: about 0.07 m less than the exact clearance of its swept body) is
below :data:`CLEARANCE_M` an extra ``CLEARANCE_COST x (1 - m / CLEARANCE_M)^2`` cycles (Nav2's inflation
model; :func:`arcnav.planning.lattice.clearance_weights`). Where there is room plans keep away from
walls; a door the body must pass costs what it costs, and is passed.

The values are measured, not guessed (``python benchmarks/bench_unseen.py --held-out exclude --queries 3
--option clearance_cost=C --option clearance_m=M``, 33 queries on the tuning maps, both libraries,
2026-12-25): with 1.0 / 0.1 the median exact clearance of plans on queries whose corridor leaves 0.15 m
beside the body was 0.126 m (GM-built library) and 0.110 m (default); with 2.0 / 0.2 it was 0.168 m and
0.170 m, for about 1.5 x the median planning time (docs/planner.md, "The search core, the motion-model
heuristic and clearance", has the table).

Pure and cheap (no imports): the CLI's ``--help`` reads it.
"""
from __future__ import annotations

__all__ = ["CLEARANCE_COST", "CLEARANCE_M"]

#: Extra cycles charged for a cycle that touches (conservative clearance 0); less as it keeps away.
CLEARANCE_COST = 2.0
#: The conservative clearance (m) below which a cycle pays the cost (0 turns the cost off).
CLEARANCE_M = 0.2
