"""The closed loop's knobs, :class:`ExecutorOptions`: each declared once (:mod:`arcnav.settings`).

Cheap to import (no numpy): the CLI and the ROS executor node build their flags and parameters from
these declarations. :mod:`arcnav.execution.step` re-exports it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from arcnav.settings import check_knobs, knob

__all__ = ["ExecutorOptions"]


@dataclass(frozen=True)
class ExecutorOptions:
    """Knobs of the closed loop (SI units, radians).

    ``correction`` -- pick the best continuous A3 each cycle (else the planned one);
    ``replan_xy_m``, ``replan_theta_rad`` -- deviation from the plan that triggers a replan;
    ``max_replans`` -- replans allowed in a run; ``max_retries`` -- back-off-and-retry
    after replans that found nothing; ``contact_radius_m`` -- the disc added per contact;
    ``backoff_cycles`` -- straight backward cycles after a contact; ``max_cycles`` --
    give up after this many cycles; ``open_loop`` -- replay the plan, ignore observations;
    ``known_contact_tol_m`` -- contacts this close to the planning map's obstacles are
    expected; ``replan_backward`` -- allow backward cycles in plans made after contacts;
    ``goal_margin_sigma`` -- the goal counts as reached this many sigma inside the tolerance;
    ``goal_replans`` -- when the plan runs out inside the tolerance but not that surely, plan
    this many times more to the tolerance shrunk by the margin before calling it reached;
    ``correction_step_deg`` -- A3 grid of the correction;
    ``use_transitions`` -- predict the first cycle after a change of command with the library's
    transition model when it has one (:mod:`arcnav.primitives.transitions`), in the estimate and
    the correction; False: every cycle is the library's steady one.

    The contact disc is the executor's prior on the size of an obstacle it has touched but
    cannot see: the antennae feel only ahead of the head, so when the replanned route passes
    beside the obstacle, the part of it the disc does not cover is met blind. 0.25 m (a 0.5 m
    obstacle) rather than 0.2: over random hidden crates 0.3-0.8 m across on the five shipped
    maps (``benchmarks/bench_hidden.py``, two placements x 45 runs) it gave 45/45 and 41/45
    runs without body contact, against 38/45 and 40/45 with 0.2 m; 0.3 m blocked a narrow
    corridor's only way on (44/45, 41/45). With issue 13's planner merged: 37/45 and 32/45,
    against 32/45 and 34/45 with 0.2 m (docs/closed-loop.md).

    Process noise per cycle is the library's sigma times
    ``process_noise_scale``, but at least ``min_process_sigma`` (an allowance
    for model error the library's spread does not show: without it a filter
    fed a systematically wrong model trusts its prediction too much and says
    "reached" a few centimetres early).

    ``tracker_sigma`` is used for observations that carry a pose but no
    sigma; ``initial_sigma`` is the start pose's standard deviation.
    """

    correction: bool = knob(True, "Correct A3 every cycle (else run the planned one).",
                            cli="--correction/--no-correction", ros="correction", )
    replan_xy_m: float = knob(0.25, "Deviation from the plan that triggers a replan.", unit="m", lo=0.0,
                              lo_open=True, hi=100.0, ros="replan_xy_m")
    replan_theta_rad: float = knob(math.radians(25.0), "Heading deviation that triggers a replan.", unit="rad",
                                   person="deg", lo=0.0, lo_open=True, hi=math.pi, ros="replan_deg")
    max_replans: int = knob(20, "Replans allowed in a run.", lo=0, ros="max_replans")
    contact_radius_m: float = knob(0.25, "Radius of the obstacle disc added per antenna contact.", unit="m", lo=0.0,
                                   lo_open=True, hi=10.0, ros="contact_radius_m")
    backoff_cycles: int = knob(2, "Straight backward cycles after a contact.", lo=0, hi=100, ros="backoff_cycles")
    max_cycles: int = knob(400, "Give up after this many cycles.", lo=1, cli="--max-cycles", metavar="N",
                           ros="max_cycles", spec="max_cycles")
    open_loop: bool = knob(False, "Replay the plan's controls, ignoring every observation.", cli="--open-loop")
    process_noise_scale: float = knob(1.0, "Process noise per cycle: this x the library's sigma.", lo=0.0)
    min_process_sigma: tuple[float, float, float] = (0.01, 0.01, math.radians(2.0))
    tracker_sigma: tuple[float, float, float] = (0.01, 0.01, math.radians(1.0))
    initial_sigma: tuple[float, float, float] = (0.01, 0.01, math.radians(1.0))
    correction_step_deg: float = knob(0.5, "A3 grid of the correction.", unit="deg", lo=0.0, lo_open=True, hi=20.0)
    goal_margin_sigma: float = knob(2.0, "The goal counts as reached this many sigma inside the tolerance.", lo=0.0,
                                    hi=100.0, ros="goal_margin_sigma")
    goal_replans: int = knob(2, "Plans to the shrunk tolerance before a not-sure arrival counts as reached.", lo=0)
    max_retries: int = knob(3, "Back-off-and-retry after replans that found nothing.", lo=0)
    known_contact_tol_m: float = knob(0.05, "Contacts this close to the planning map's obstacles are expected.",
                                      unit="m", lo=0.0)
    replan_backward: bool = knob(False, "Allow backward cycles in plans made after contacts.")
    use_transitions: bool = knob(True, "Predict the first cycle after a change with the library's transition model.")

    def __post_init__(self) -> None:
        check_knobs(self)

    def as_dict(self) -> dict[str, Any]:
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in self.__dict__.items()}
