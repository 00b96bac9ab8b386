"""Rerun recording of a closed-loop run (``arcnav run --rrd``).

Reuses :mod:`arcnav.viz.rerun_log` for the map (the same ``world`` flip and
occupancy image) and :func:`~arcnav.viz.plan_geometry.plan_geometry` for plans.

Entity tree (world metres, y up)::

    world/map/...               static: the planning map (as ``arcnav plan --rrd``)
    world/true_map/obstacles    static LineStrips2D: the simulated robot's true world (when it differs)
    world/plan/path, arcs       static: the initial plan
    world/replan/path           timelines replan (sequence: 1, 2, ...) and cycle: each replanned plan
    world/run/estimate          timeline cycle: Arrows2D of the estimate after each cycle
    world/run/true              timeline cycle: Arrows2D of the true pose (simulation)
    world/run/observed          timeline cycle: Points2D of the observed pose
    world/run/body              timeline cycle: bulk rectangle at the true (else estimated) pose
    world/run/trace             timeline cycle: LineStrips2D estimate and true trace so far
    world/run/contacts          timeline cycle: Points2D of every contact so far (world)
    metrics/deviation_m, metrics/a3_deg   timeline cycle: Scalars
    log/run (static), log/cycles (cycle)  TextLog
"""
from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from arcnav import se2
from arcnav.maps.model import Map
from arcnav.planning.plan import plan_to_dict
from arcnav.primitives.library import PrimitiveLibrary
from arcnav.viz import rerun_log as rl
from arcnav.viz.plan_geometry import geometry_rings, plan_geometry, rectangle_ring

__all__ = ["log_run_recording"]

_C_EST = (30, 90, 220, 255)
_C_TRUE = (20, 20, 20, 255)
_C_OBS = (40, 170, 60, 255)
_C_CONTACT = (240, 20, 160, 255)
_C_REPLAN = (235, 140, 20, 255)
_C_TRUE_MAP = (120, 0, 0, 255)


def _blueprint(m: Map) -> rrb.Blueprint:
    return rrb.Blueprint(
        rrb.Horizontal(
            rl._spatial_view(m, "run (world, y up)"),
            rrb.Vertical(
                rrb.TimeSeriesView(origin="/metrics", name="deviation / A3 per cycle"),
                rrb.TextLogView(origin="/log", name="log"),
                row_shares=[2, 1],
            ),
            column_shares=[3, 1],
        ),
        collapse_panels=False,
    )


def _arrow(poses: np.ndarray, length_m: float) -> tuple[np.ndarray, np.ndarray]:
    return poses[:, :2], length_m * np.c_[np.cos(poses[:, 2]), np.sin(poses[:, 2])]


def _pose_or_nan(p: Sequence[float] | None) -> list[float]:
    return [float("nan")] * 3 if p is None else [float(v) for v in p]


def log_run_recording(path: str | Path, m: Map, library: PrimitiveLibrary, result: Any,
                      true_map: Map | None = None, recording_id: str | None = None,
                      extra: Callable[[rr.RecordingStream], None] | None = None) -> None:
    """Write the ``.rrd`` of a run (:class:`arcnav.execution.runner.RunResult`); see the module doc.

    ``extra(rec)`` logs more into the same recording (the MuJoCo plant's physics body,
    :func:`arcnav.viz.physics_rerun.log_physics_body`).
    """
    state = result.state
    recs = list(result.records)
    rid = recording_id or rl._recording_id("run", m.source, len(recs), state.status, state.replans,
                                           [r["estimate"] for r in recs[-1:]])
    name = f"arcnav run {Path(m.source).name}"
    rec = rl._new_stream(rid, name)
    rl._open_sinks(rec, path, False, _blueprint(m))
    try:
        rec.send_recording_name(name)
        rl._log_map(rec, m)
        if extra is not None:
            extra(rec)
        if true_map is not None:
            rings = geometry_rings(true_map.obstacles)
            if rings:
                rec.log("world/true_map/obstacles",
                        rr.LineStrips2D(rings, colors=_C_TRUE_MAP, radii=rl._THIN, draw_order=rl._DRAW_OBST),
                        static=True)
        plans = state.plans
        first = plan_geometry(plan_to_dict(plans[0][2]), library)
        rec.log("world/plan/path", rr.LineStrips2D([first.path[:, :2]], colors=rl._C_PATH, radii=rl._LINE,
                                                   draw_order=rl._DRAW_PATH), static=True)
        if first.n_steps:
            rec.log("world/plan/arcs", rr.LineStrips2D(list(first.arcs), colors=[rl._arc_color(t) for t in first.turn_rad],
                                                       radii=rl._THICK, draw_order=rl._DRAW_ARCS), static=True)
        arrow_m = 0.6 * library.body_length_m
        o, v = _arrow(np.asarray([plans[0][2].start, plans[0][2].goal]), arrow_m)
        rec.log("world/plan/endpoints", rr.Arrows2D(origins=o, vectors=v, colors=[rl._C_START, rl._C_GOAL],
                                                    labels=["start", "goal"], radii=rl._THICK), static=True)
        for k, (cycle, why, plan) in enumerate(plans[1:], start=1):
            geo = plan_geometry(plan_to_dict(plan), library)
            rec.set_time("replan", sequence=k)
            rec.set_time("cycle", sequence=int(cycle))
            rec.log("world/replan/path", rr.LineStrips2D([geo.path[:, :2]], colors=_C_REPLAN, radii=rl._LINE,
                                                         labels=[f"replan {k} ({why})"], draw_order=rl._DRAW_PATH))
            rec.log("log/cycles", rr.TextLog(f"cycle {cycle}: replan {k} ({why}): {plan.cycles} cycles",
                                             level=rr.TextLogLevel.WARN))
        rec.reset_time()
        n = len(recs)
        rec.log("log/run", rr.TextLog(f"{result.final['status']}: {result.final['reason']}; {n} cycles, "
                                      f"{state.replans} replans, {result.final['contacts']} contacts",
                                      level=rr.TextLogLevel.INFO), static=True)
        if n == 0:
            return
        cyc = np.array([r["cycle"] for r in recs]) + 1  # the pose after cycle k is at k + 1
        idx = [rr.TimeColumn("cycle", sequence=cyc)]
        est = np.array([r["estimate"] for r in recs], dtype=float)
        tru = np.array([_pose_or_nan(r["true_pose"]) for r in recs], dtype=float)
        obs = np.array([_pose_or_nan(r["observed_pose"]) for r in recs], dtype=float)
        for ent, poses, col in (("world/run/estimate", est, _C_EST), ("world/run/true", tru, _C_TRUE)):
            ok = np.all(np.isfinite(poses), axis=1)
            if not ok.any():
                continue
            rec.log(ent, rr.Arrows2D.from_fields(colors=col, radii=rl._THICK, draw_order=rl._DRAW_POSE), static=True)
            o, v = _arrow(poses[ok], arrow_m)
            rec.send_columns(ent, indexes=[rr.TimeColumn("cycle", sequence=cyc[ok])],
                             columns=rr.Arrows2D.columns(origins=o, vectors=v))
        ok = np.all(np.isfinite(obs), axis=1)
        if ok.any():
            rec.log("world/run/observed", rr.Points2D.from_fields(colors=_C_OBS, radii=rl._THICK), static=True)
            rec.send_columns("world/run/observed", indexes=[rr.TimeColumn("cycle", sequence=cyc[ok])],
                             columns=rr.Points2D.columns(positions=obs[ok, :2]))
        body_pose = np.where(np.all(np.isfinite(tru), axis=1)[:, None], tru, est)
        ring = rectangle_ring(library.body_length_m, library.body_width_m)
        rects = se2.apply(body_pose[:, None, :], ring[None, :, :])
        rec.log("world/run/body", rr.LineStrips2D.from_fields(colors=_C_TRUE, radii=rl._LINE,
                                                              draw_order=rl._DRAW_FOOT), static=True)
        rec.send_columns("world/run/body", indexes=idx, columns=rr.LineStrips2D.columns(strips=rects))
        contacts: list[list[float]] = []
        for i, r in enumerate(recs):
            rec.set_time("cycle", sequence=int(cyc[i]))
            strips = [est[: i + 1, :2]]
            if np.all(np.isfinite(tru[: i + 1])):
                strips.append(tru[: i + 1, :2])
            rec.log("world/run/trace", rr.LineStrips2D(strips, colors=[_C_EST, _C_TRUE][: len(strips)], radii=rl._THIN))
            if r["contacts_world"]:
                contacts.extend(r["contacts_world"])
                rec.log("world/run/contacts", rr.Points2D(np.array(contacts), colors=_C_CONTACT,
                                                          radii=rr.Radius.ui_points(5.0)))
            dev = r["deviation"]
            if dev is not None:
                rec.log("metrics/deviation_m", rr.Scalars(float(dev["xy_m"])))
            rec.log("metrics/a3_deg", rr.Scalars(float(r["command"]["a3_deg"])))
            text = f"cycle {r['cycle']}: a3 {r['command']['a3_deg']:+.2f} {r['command']['direction']}"
            if r["contacts"]:
                text += f", {len(r['contacts'])} contact(s)"
            if r["replanned"]:
                text += f", replanned ({r['replan_reason']})"
            rec.log("log/cycles", rr.TextLog(text, level=rr.TextLogLevel.DEBUG))
    finally:
        rl._close(rec)
