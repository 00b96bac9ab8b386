"""The planner's knobs, :class:`PlannerOptions`: each declared once (:mod:`arcnav.settings`).

Cheap to import (no numpy): the CLI builds its flags from these declarations at start-up.
:mod:`arcnav.planning.problem` re-exports everything here.
"""
from __future__ import annotations

from dataclasses import dataclass

from arcnav.clearance import CLEARANCE_COST, CLEARANCE_M
from arcnav.settings import check_knobs, knob, knob_of

__all__ = ["PlannerOptions", "SEARCH_ONLY_FIELDS", "SEARCH_CORES"]


@dataclass(frozen=True)
class PlannerOptions:
    """Knobs of the planners (defaults are the shipped configuration).

    Each field is declared once, with its help, unit, range and its names in the front ends
    (:mod:`arcnav.settings`): ``arcnav plan/serve/run`` flags, the ROS parameters, ``arcnav serve``
    request keys and ``arcnav eval`` spec keys are derived from these declarations.
    """

    k1: float = knob(0.0, "The k1 of the primitives to use.", cli="--k1", metavar="K1", ros="k1", serve="k1")
    a3_step_deg: float = knob(4.0, "A3 spacing of the search's successors: 0, every step, and the extremes.",
                              unit="deg", lo=0.0, lo_open=True, hi=90.0, cli="--a3-step", metavar="DEG",
                              ros="a3_step_deg")
    backward: bool = knob(True, "Allow backward gait cycles (--no-backward: forward only, Dubins heuristic).",
                          cli="--backward/--no-backward", ros="backward", serve="backward")
    backward_cost: float = knob(1.5, "Cycles charged per backward cycle.", unit="cycles", lo=0.0)
    direction_change_cost: float = knob(3.0, "Cycles charged per forward/backward switch.", unit="cycles", lo=0.0)
    turn_cost: float = knob(0.05, "Extra cycles at the largest |A3|, linear in |A3|.", unit="cycles", lo=0.0)
    steer_change_cost: float = knob(0.1, "Extra cycles per change of A3 by the largest |A3| between cycles.",
                                    unit="cycles", lo=0.0)
    arc_excess_cost: float = knob(1.5, "x (chord / straight chord - 1) for cycles that travel farther than straight.",
                                  lo=0.0)
    smooth: bool = knob(True, "Lattice: post-search smoothing (arcnav.planning.smooth).")
    # smoothing work budget (evaluations, arcnav.planning.smooth): max(smooth_evaluations, per expansion x the
    # search's expansions); per expansion 0.12 when expansions were Python's (about 20 % of the search time on
    # 2 cores), 0.02 since the compiled core made them some 30 x cheaper than an evaluation
    smooth_evaluations: int = knob(48, "Smoothing work budget: at least this many evaluations.", lo=0)
    smooth_evaluations_per_expansion: float = knob(0.02, "Smoothing work budget per search expansion.", lo=0.0)
    smooth_time_limit_s: float | None = knob(None, "Smoothing safety stop (None: half the time limit), reported "
                                                   "when it fires.", kind=float, unit="s", lo=0.0, lo_open=True)
    weight: float = knob(1.5, "Weighted A* weight: f = g + weight h (1 = optimal within the lattice).", lo=1.0,
                         hi=100.0, cli="--weight", metavar="W", ros="weight", serve="weight", spec="weight")
    cell_m: float | None = knob(None, "Closed-set cell (None: half the longest step).", kind=float, unit="m", lo=0.0,
                                lo_open=True)
    heading_bins: int = knob(72, "Heading bins of the closed set.", lo=8, hi=3600)
    risk_k: float = knob(0.0, "Clearance margin of K sigma of one cycle's deviation (library sigma).", lo=0.0,
                         hi=100.0, cli="--risk", metavar="K", ros="risk", serve="risk_k", spec="risk")
    time_limit_s: float = knob(5.0, "Planning time limit per (re)plan.", unit="s", lo=0.0, lo_open=True, hi=1e6,
                               cli="--time-limit", metavar="S", ros="time_limit_s", serve="time_limit_s",
                               spec="time_limit_s")
    max_expansions: int = knob(5_000_000, "Search expansions at most.", lo=1)
    approach_cycles: int = knob(2, "Final approach: up to this many cycles of one continuous A3.", lo=0, hi=16)
    fine_expansion_budget: int | None = knob(10000, "Fine-lattice expansions before a retry on a coarse lattice "
                                                    "(None: fine only).", lo=0, optional=True)
    # the search's conservative checker (arcnav.collision.search): how finely the distance field is sampled
    # and the footprints are covered by discs. Each adds its own conservatism to every check (sqrt 2 x the
    # field's cell, up to sqrt 2 x the disc spacing); at 0.1 m / 0.08 m a 0.85 m door was shut to the 0.64 m
    # wide swept body, at 0.05 m / 0.025 m it is open (benchmarks/bench_indoor.py)
    field_resolution_m: float = knob(0.025, "Cell of the search checker's distance field.", unit="m", lo=0.0,
                                     lo_open=True, hi=1.0)
    disc_spacing_m: float = knob(0.05, "Spacing of the discs that cover the footprints.", unit="m", lo=0.0,
                                 lo_open=True, hi=1.0)
    pocket_search: bool = knob(True, "Lattice, past the fine budget: search backward from the goal too (GoalFlood).")
    # the search's loop: "compiled" (arcnav.planning._core, C++) or "python" (the reference; the same plans, slower)
    search_core: str = knob("compiled", "The search loop: compiled (C++) or python (the reference; the same plans).",
                            choices=("compiled", "python"))
    # the motion-model heuristic (arcnav.planning.motion_table): max(corridor, the library's obstacle-free cost-to-go)
    motion_heuristic: bool = knob(True, "Motion-model heuristic: max(corridor, the library's obstacle-free cost-to-go).")
    # clearance cost (Nav2's inflation, arcnav.planning.lattice.clearance_weights): clearance_cost (1 - m / clearance_m)^2
    # cycles for a cycle whose conservative clearance m (beyond the grown footprint) is below clearance_m
    clearance_cost: float = knob(CLEARANCE_COST, "Extra cycles charged for a cycle that touches (Nav2's inflation).",
                                 unit="cycles", lo=0.0, hi=1000.0)
    clearance_m: float = knob(CLEARANCE_M, "Keep this clearance from obstacles where there is room: a cost on "
                                           "cycles nearer (Nav2's inflation); 0 turns it off.", unit="m", lo=0.0,
                              hi=5.0, cli="--clearance", metavar="M", ros="clearance_m", serve="clearance_m",
                              spec="clearance")

    def __post_init__(self) -> None:
        check_knobs(self)


#: Options that only steer the search (limits, budgets, discretisation of its closed set), not any prepared part.
SEARCH_ONLY_FIELDS = ("time_limit_s", "weight", "max_expansions", "fine_expansion_budget", "pocket_search",
                      "smooth_evaluations", "smooth_evaluations_per_expansion", "smooth_time_limit_s", "cell_m",
                      "heading_bins", "approach_cycles", "search_core", "motion_heuristic", "clearance_cost",
                      "clearance_m")

#: The search loops (:attr:`PlannerOptions.search_core`).
SEARCH_CORES: tuple[str, ...] = knob_of(PlannerOptions, "search_core").choices
