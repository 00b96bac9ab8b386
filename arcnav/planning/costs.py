"""The cost of a plan, in gait cycles: one :class:`CostModel` for the search and the smoothing pass.

A plan's cost is the sum of a per-cycle term and a per-junction term:

* **cycle**: 1 (``backward_cost`` for a backward cycle), plus ``turn_cost x
  |A3| / max|A3|`` (a small preference for straight cycles), plus the *arc
  excess* ``arc_excess_cost x max(0, chord / straight chord - 1)``: no turning
  cycle costs less per metre than a straight one, whatever the library's arc
  lengths (in the robophysical library a 12 deg cycle travels 4 % farther
  than a straight one, so a cycle-count cost alone prefers weaving); the
  factor above 1 also covers the weighted search's ``w h``, which rewards
  longer steps;
* **junction** (between consecutive cycles): ``direction_change_cost`` per
  forward/backward switch, and ``steer_change_cost x |A3 - A3_prev| / max|A3|``
  for changing the steering (as Nav2's smac planners charge a change of
  curvature; without it alternating +-A3 cycles that travel slightly farther
  than straight ones, or merely tie with them, make zig-zag plans).

``max|A3|`` is the largest |A3| of the search's successors. The chord of a
continuous A3 is interpolated between the chords of the goal-connection
tables' grid (:class:`~arcnav.planning.analytic.FineTable`). The search adds
these terms up in its hot loop from :attr:`CostModel.successor_costs`,
:attr:`CostModel.steer_per_deg` and ``direction_change_cost``; the smoothing
pass from :meth:`CostModel.cycle` and :meth:`CostModel.junction`; both are
built here once, so the two cannot drift apart.
"""
from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from arcnav.arrays import readonly
from arcnav.primitives.control import BACKWARD, DIRECTIONS, Control, Direction
from arcnav.primitives.library import Primitive

__all__ = ["CostModel"]


@dataclass(frozen=True)
class CostModel:
    """The cost weights, the successors' cycle costs and the chord tables (module doc)."""

    backward_cost: float
    direction_change_cost: float
    turn_cost: float
    steer_change_cost: float
    arc_excess_cost: float
    a3_max_deg: float
    straight_chord_m: Mapping[Direction, float]  # chord of the straightest successor, per direction
    chord_tables: Mapping[Direction, tuple[NDArray[np.float64], NDArray[np.float64]]]  # (a3_deg, chord_m)
    successor_costs: NDArray[np.float64]  # (n,) cycle cost of each successor primitive

    @classmethod
    def build(cls, opts: Any, successors: Sequence[Primitive],
              tables: Mapping[Direction, Any]) -> CostModel:
        """From :class:`~arcnav.planning.problem.PlannerOptions` ``opts``, the search's successor
        primitives and the fine tables (``{direction: FineTable}``) of the allowed directions."""
        straight: dict[Direction, float] = {}
        for d in DIRECTIONS:
            sel = [p for p in successors if p.direction == d]
            if sel:
                p0 = min(sel, key=lambda p: abs(p.a3_deg))
                straight[d] = float(math.hypot(p0.displacement[0], p0.displacement[1]))
        chords = {Direction(d): (readonly(t.a3_deg), readonly(np.hypot(t.disp[:, 0], t.disp[:, 1])))
                  for d, t in tables.items()}
        a3max = float(max(1e-9, max(abs(p.a3_deg) for p in successors)))
        model = cls(float(opts.backward_cost), float(opts.direction_change_cost), float(opts.turn_cost),
                    float(opts.steer_change_cost), float(opts.arc_excess_cost), a3max,
                    MappingProxyType(straight), MappingProxyType(chords), np.zeros(0))
        a3 = np.array([p.a3_deg for p in successors], dtype=float)
        disp = np.array([p.displacement for p in successors]).reshape(-1, 3)
        bwd = np.array([p.direction == BACKWARD for p in successors], dtype=bool)
        costs = model.base(bwd) + model.turn(a3)
        for d in straight:
            mask = bwd if d == BACKWARD else ~bwd
            costs[mask] += model.arc_excess(np.hypot(disp[mask, 0], disp[mask, 1]), d)
        object.__setattr__(model, "successor_costs", readonly(costs))
        return model

    @property
    def steer_per_deg(self) -> float:
        """Junction cost per degree of A3 change (cycles / deg)."""
        return self.steer_change_cost / self.a3_max_deg

    def base(self, backward: Any) -> NDArray[np.float64]:
        """1 per forward cycle, ``backward_cost`` per backward one; ``backward (...)`` bool."""
        out: NDArray[np.float64] = np.where(backward, self.backward_cost, 1.0)
        return out

    def turn(self, a3_deg: Any) -> NDArray[np.float64]:
        """The turning term ``turn_cost x |A3| / max|A3|`` (|A3| clipped to max|A3|)."""
        out: NDArray[np.float64] = self.turn_cost * np.minimum(np.abs(a3_deg), self.a3_max_deg) / self.a3_max_deg
        return out

    def arc_excess(self, chord_m: Any, direction: Direction) -> NDArray[np.float64]:
        """The arc-excess term (module doc) of cycles of ``direction`` with chords ``chord_m (...)``."""
        ref = self.straight_chord_m.get(direction)
        c: NDArray[np.float64] = np.asarray(chord_m, dtype=float)
        if not ref or self.arc_excess_cost <= 0:
            return 0.0 * c
        return self.arc_excess_cost * np.maximum(0.0, c / ref - 1.0)

    def chord_m(self, a3_deg: Any, direction: Direction) -> NDArray[np.float64]:
        """Chord (m) of cycles of a continuous ``a3_deg (...)`` (the chord table, linear)."""
        a, c = self.chord_tables[direction]
        out: NDArray[np.float64] = np.interp(np.asarray(a3_deg, dtype=float), a, c)
        return out

    def cycle(self, a3_deg: Any, direction: Direction, chord_m: Any = None) -> NDArray[np.float64]:
        """Per-cycle costs of cycles of one direction at ``a3_deg (...)`` (chords from the table unless given)."""
        a3 = np.asarray(a3_deg, dtype=float)
        chord = self.chord_m(a3, direction) if chord_m is None else chord_m
        return self.base(direction == BACKWARD) + self.turn(a3) + self.arc_excess(chord, direction)

    def junction(self, a3_prev: Any, backward_prev: Any, a3_next: Any, backward_next: Any) -> NDArray[np.float64]:
        """Junction costs between cycles (broadcasting): steering change plus direction switch."""
        out: NDArray[np.float64] = self.steer_per_deg * np.abs(np.asarray(a3_next) - np.asarray(a3_prev)) + \
            self.direction_change_cost * (np.asarray(backward_prev) != np.asarray(backward_next))
        return out

    def terms(self, controls: Sequence[Control]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Per-cycle terms ``(N,)`` and per-junction terms ``(N - 1,)`` of ``controls``."""
        a3 = np.array([c[0] for c in controls], dtype=float)
        bwd = np.array([c[2] == BACKWARD for c in controls], dtype=bool)
        c = self.base(bwd) + self.turn(a3)
        for d in self.chord_tables:
            sel = np.array([x[2] == d for x in controls], dtype=bool)
            if sel.any():
                c[sel] += self.arc_excess(self.chord_m(a3[sel], d), d)
        pair = self.direction_change_cost * (bwd[1:] != bwd[:-1]) + self.steer_per_deg * np.abs(np.diff(a3))
        return c, pair

    def plan_cost(self, controls: Sequence[Control]) -> float:
        """The cost (cycles) of a control sequence."""
        if not controls:
            return 0.0
        c, pair = self.terms(controls)
        return float(c.sum()) + float(pair.sum())
