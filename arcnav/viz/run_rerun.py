"""Rerun recording of a closed-loop run (``arcnav run --rrd``).

Uses :mod:`arcnav.viz.rerun_common` for the stream, blueprint (application id
``arcnav_run``), map and start/goal, :func:`~arcnav.viz.rerun_log.log_plan_arcs`
to draw plans as their turn-sense arcs, and :mod:`arcnav.viz.palette`.

**Timelines.** ``cycle`` is the run log's ``cycle``: at ``k`` the view shows
the state after cycle ``k`` ran (its pose, its contacts, the plan in force
after any replan it caused; ``log/cycles`` says ``cycle k: ...``). The initial
plan is in force from the start. ``replan`` (sequence 1, 2, ...) holds a
snapshot of everything at the moment of each replan, so stepping through it
shows each replan with the robot, contacts and metrics of that moment.

Entity tree (world metres, y up)::

    world/map/...               static: the planning map (as ``arcnav plan --rrd``)
    world/true_map/obstacles    static, dashed: obstacles only the true world has (simulation)
    world/true_map/discovered   cycle: those an antenna has touched so far (solid)
    world/plan/start, goal, goal_tolerance, labels   static
    world/plan/path, arcs, cycle_starts   cycle + replan: the plan in force (turn-sense arcs)
    world/plan/past             cycle + replan: the plans it replaced (thin, grey)
    world/run/estimate          Arrows2D of the estimate after the cycle
    world/run/true              Arrows2D of the true pose (simulation; thin, over the estimate)
    world/run/observed          Points2D of the cycle's observed pose
    world/run/body              bulk rectangle at the true (else estimated) pose
    world/run/antenna           the cycle's contacts: head to touched point (cleared after)
    world/run/trace/estimate, trace/true   LineStrips2D so far; trace/observed Points2D so far
    world/run/contacts          Points2D: every point an antenna touched so far (on the obstacle)
    world/run/contact_discs     LineStrips2D: the contact discs the replanner avoided (circles)
    world/run/known_contacts    Points2D: touches of obstacles the planning map has (nothing added)
    metrics/a3_deg              the commanded A3
    metrics/deviation_m, estimate_error_m, sigma_xy_m            one plot (m)
    metrics/heading_deviation_deg, heading_error_deg              one plot (deg)
    legend (static TextDocument), log/run (static), log/cycles (cycle)   TextLog

**Where a contact touched.** The run log has each contact's point in the
body frame at contact (``point_body_m``). The touched point in the world is
that point placed at the true pose when the contact stopped the cycle and the
true pose is known (simulation: it lies on the true obstacle's boundary),
else at the pose the executor placed it with (the estimate when the contact
stopped the cycle, else ``pose_at_contact``). The disc the executor added is
``contacts_world`` (its centre) with ``contact_radius_m``.
"""
from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr
import shapely
from numpy.typing import NDArray

from arcnav import se2
from arcnav.goal_tolerance import tolerance_text
from arcnav.maps.model import Map
from arcnav.planning.plan import plan_to_dict
from arcnav.primitives.library import PrimitiveLibrary
from arcnav.viz import palette as pal
from arcnav.viz import rerun_common as rc
from arcnav.viz.plan_geometry import PlanGeometry, circle_ring, geometry_rings, plan_geometry, rectangle_ring
from arcnav.viz.rerun_common import DrawOrder, Plot, Radius
from arcnav.viz.rerun_log import log_plan_arcs

__all__ = ["RUN_PLOTS", "DEFAULT_CONTACT_RADIUS_M", "log_run_recording", "touched_points", "antenna_strips",
           "hidden_obstacles"]

#: The executor's default contact disc radius (``ExecutorOptions.contact_radius_m``).
DEFAULT_CONTACT_RADIUS_M = 0.25
#: A hidden obstacle counts as discovered once a touched point is this close to it (m).
DISCOVERED_TOL_M = 0.1
#: The time-series views of a run recording (one unit each).
RUN_PLOTS = (
    Plot("A3 commanded (deg)", ("/metrics/a3_deg",)),
    Plot("position: estimate from plan, estimate error, sigma (m)",
         ("/metrics/deviation_m", "/metrics/estimate_error_m", "/metrics/sigma_xy_m")),
    Plot("heading: estimate from plan, estimate error (deg)", ("/metrics/heading_deviation_deg", "/metrics/heading_error_deg")),
)
_SERIES = {
    "metrics/a3_deg": ("A3 commanded", pal.SERIES_A3),
    "metrics/deviation_m": ("from plan", pal.SERIES_DEVIATION),
    "metrics/estimate_error_m": ("estimate error", pal.SERIES_EST_ERROR),
    "metrics/sigma_xy_m": ("sigma", pal.SERIES_SIGMA),
    "metrics/heading_deviation_deg": ("from plan", pal.SERIES_HEADING_DEVIATION),
    "metrics/heading_error_deg": ("estimate error", pal.SERIES_EST_ERROR),
}


def _pose(p: Sequence[float] | None) -> NDArray[np.float64] | None:
    return None if p is None else np.asarray(p, dtype=float)


def _contact_poses(rec: Mapping[str, Any]) -> list[tuple[NDArray[np.float64], NDArray[np.float64], bool]]:
    """``(world pose, point_body_m, is_true)`` of each contact of a cycle record (module doc)."""
    out = []
    est = np.asarray(rec["estimate"], dtype=float)
    true = _pose(rec.get("true_pose"))
    for c in rec.get("contacts") or ():
        stopped = (not rec.get("completed", True)) and float(c.get("phase", 0.0)) >= float(rec.get("fraction", 1.0)) - 1e-6
        if stopped and true is not None:
            pose, is_true = true, True
        elif stopped or c.get("pose_at_contact") is None:
            pose, is_true = est, False
        else:
            pose, is_true = np.asarray(c["pose_at_contact"], dtype=float), False
        out.append((pose, np.asarray(c["point_body_m"], dtype=float), is_true))
    return out


def touched_points(rec: Mapping[str, Any]) -> list[tuple[float, float, bool]]:
    """World ``(x, y, is_true)`` of every contact of a run-log cycle record (module doc).

    ``is_true``: placed at the true pose (simulation), else at the executor's pose for it.
    """
    out = []
    for pose, pb, is_true in _contact_poses(rec):
        p = se2.apply(pose, pb)
        out.append((float(p[0]), float(p[1]), is_true))
    return out


def antenna_strips(rec: Mapping[str, Any], head_x_m: float) -> list[NDArray[np.float64]]:
    """World ``(2, 2)`` segments from the head ``(head_x_m, 0)`` (body frame) to each touched point."""
    return [se2.apply(pose, np.array([[head_x_m, 0.0], pb])) for pose, pb, _ in _contact_poses(rec)]


def hidden_obstacles(planning: Map, true_map: Map) -> list[Any]:
    """The obstacles of ``true_map`` that ``planning`` does not have, as shapely polygons.

    The difference of the two obstacle sets, opened by half a planning-map cell
    so that raster-vs-vector slivers along shared edges drop out.
    """
    if true_map.obstacles.is_empty:
        return []
    res = max(planning.resolution_m, true_map.resolution_m)
    diff = shapely.difference(true_map.obstacles, planning.obstacles.buffer(0.5 * res, join_style="mitre"))
    diff = diff.buffer(-0.5 * res, join_style="mitre").buffer(0.5 * res, join_style="mitre")
    parts = [g for g in shapely.get_parts(diff) if not g.is_empty and g.area > (2.0 * res) ** 2]
    return parts


class _RunLogger:
    """The per-cycle entities: as columns on ``cycle`` (:meth:`columns`), or one cycle's rows at the
    stream's current time (:meth:`robot`, :meth:`metrics`: the ``replan`` snapshots)."""

    def __init__(self, rec: rr.RecordingStream, library: PrimitiveLibrary, recs: Sequence[Mapping[str, Any]]) -> None:
        self.rec = rec
        self.recs = recs
        self.arrow_m = rc.ARROW_BODY_FRACTION * library.body_length_m
        self.head_x_m = 0.5 * library.body_length_m
        self.ring = rectangle_ring(library.body_length_m, library.body_width_m)
        n = len(recs)
        nan3 = [np.nan] * 3
        self.cycles = np.array([int(r["cycle"]) for r in recs], dtype=np.int64)
        self.est = np.array([r["estimate"] for r in recs], dtype=float).reshape(n, 3)
        self.true = np.array([r.get("true_pose") or nan3 for r in recs], dtype=float).reshape(n, 3)
        self.obs = np.array([r.get("observed_pose") or nan3 for r in recs], dtype=float).reshape(n, 3)
        self.has_true = np.all(np.isfinite(self.true), axis=1)
        self.has_obs = np.all(np.isfinite(self.obs), axis=1)
        self.any_true = bool(self.has_true.any())
        self.body_pose = np.where(self.has_true[:, None], self.true, self.est)

    def styles(self) -> None:
        rec = self.rec
        rec.log("world/run/estimate", rr.Arrows2D.from_fields(colors=pal.ESTIMATE, radii=Radius.ARROW,
                                                              draw_order=DrawOrder.ESTIMATE), static=True)
        rec.log("world/run/true", rr.Arrows2D.from_fields(colors=pal.TRUTH, radii=Radius.THIN,
                                                          draw_order=DrawOrder.TRUE_POSE), static=True)
        rec.log("world/run/observed", rr.Points2D.from_fields(colors=pal.OBSERVED, radii=Radius.POINT,
                                                              draw_order=DrawOrder.OBSERVED), static=True)
        rec.log("world/run/body", rr.LineStrips2D.from_fields(colors=pal.TRUTH if self.any_true else pal.ESTIMATE,
                                                              radii=Radius.LINE, draw_order=DrawOrder.BODY), static=True)
        rec.log("world/run/antenna", rr.LineStrips2D.from_fields(colors=pal.CONTACT, radii=Radius.THICK,
                                                                 draw_order=DrawOrder.CONTACT - 0.5), static=True)
        rec.log("world/run/trace/estimate", rr.LineStrips2D.from_fields(colors=pal.ESTIMATE, radii=Radius.LINE,
                                                                        draw_order=DrawOrder.TRACE), static=True)
        rec.log("world/run/trace/true", rr.LineStrips2D.from_fields(colors=pal.TRUTH, radii=Radius.THIN,
                                                                    draw_order=DrawOrder.TRACE + 0.5), static=True)
        rec.log("world/run/trace/observed", rr.Points2D.from_fields(colors=pal.OBSERVED, radii=Radius.HAIR,
                                                                    draw_order=DrawOrder.TRACE + 0.7), static=True)
        for ent, (name, col) in _SERIES.items():
            rc.log_series(rec, ent, name, col, step="before" if ent == "metrics/a3_deg" else None)

    # -- one value per cycle -----------------------------------------------------------
    def _series(self) -> dict[str, tuple[NDArray[np.bool_], NDArray[np.float64]]]:
        """Each metric: which records have it, and its values there."""
        recs = self.recs
        dev = [r.get("deviation") for r in recs]
        has_dev = np.array([d is not None for d in dev], dtype=bool)
        sig = [r.get("estimate_sigma") for r in recs]
        has_sig = np.array([s_ is not None for s_ in sig], dtype=bool)
        err = self.est - self.true
        return {
            "metrics/a3_deg": (np.ones(len(recs), dtype=bool), np.array([float(r["command"]["a3_deg"]) for r in recs])),
            "metrics/deviation_m": (has_dev, np.array([float(d["xy_m"]) for d in dev if d is not None])),
            "metrics/heading_deviation_deg": (has_dev, np.degrees([float(d["theta_rad"]) for d in dev if d is not None])),
            "metrics/estimate_error_m": (self.has_true, np.hypot(err[self.has_true, 0], err[self.has_true, 1])),
            "metrics/heading_error_deg": (self.has_true, np.degrees(se2.wrap_angle(err[self.has_true, 2]))),
            "metrics/sigma_xy_m": (has_sig, np.array([float(np.hypot(x[0], x[1])) for x in sig if x is not None])),
        }

    def columns(self) -> None:
        """Everything per cycle on the ``cycle`` timeline, one ``send_columns`` per entity."""
        rec, n, cyc = self.rec, len(self.recs), self.cycles
        if n == 0:
            return

        def idx(mask: NDArray[np.bool_] | None = None) -> list[rr.TimeColumn]:
            return [rr.TimeColumn("cycle", sequence=cyc if mask is None else cyc[mask])]

        o, v = rc.arrow_vectors(self.est, self.arrow_m)
        rec.send_columns("world/run/estimate", indexes=idx(), columns=rr.Arrows2D.columns(origins=o, vectors=v))
        if self.any_true:
            o, v = rc.arrow_vectors(self.true[self.has_true], self.arrow_m)
            rec.send_columns("world/run/true", indexes=idx(self.has_true),
                             columns=rr.Arrows2D.columns(origins=o, vectors=v))
        # one point, or none (no observation: the previous one must not linger)
        rec.send_columns("world/run/observed", indexes=idx(), columns=rr.Points2D.columns(
            positions=self.obs[self.has_obs, :2].reshape(-1, 2)).partition(self.has_obs.astype(int)))
        rects = se2.apply(self.body_pose[:, None, :], self.ring[None, :, :])
        rec.send_columns("world/run/body", indexes=idx(), columns=rr.LineStrips2D.columns(strips=list(rects)))
        ants = [antenna_strips(r, self.head_x_m) for r in self.recs]
        if any(ants):
            rec.send_columns("world/run/antenna", indexes=idx(), columns=rr.LineStrips2D.columns(
                strips=[a for row in ants for a in row]).partition([len(row) for row in ants]))
        rec.send_columns("world/run/trace/estimate", indexes=idx(),
                         columns=rr.LineStrips2D.columns(strips=[self.est[: i + 1, :2] for i in range(n)]))
        if self.any_true:
            rec.send_columns("world/run/trace/true", indexes=idx(), columns=rr.LineStrips2D.columns(
                strips=[self.true[: i + 1][self.has_true[: i + 1], :2] for i in range(n)]))
        if self.has_obs.any():
            seen = np.cumsum(self.has_obs)
            pts = self.obs[self.has_obs, :2]
            rec.send_columns("world/run/trace/observed", indexes=idx(), columns=rr.Points2D.columns(
                positions=np.concatenate([pts[: k] for k in seen]).reshape(-1, 2)).partition(seen))
        for ent, (mask, values) in self._series().items():
            if mask.any():
                rec.send_columns(ent, indexes=idx(mask), columns=rr.Scalars.columns(scalars=values))

    # -- one cycle at the current time (replan snapshots) ------------------------------
    def robot(self, i: int, r: Mapping[str, Any]) -> None:
        """Estimate, truth, observation, body, antennae in contact and traces after record ``i`` (``r``)."""
        rec = self.rec
        ants = antenna_strips(r, self.head_x_m)
        rec.log("world/run/antenna", rr.LineStrips2D(ants) if ants else rr.Clear(recursive=False))
        o, v = rc.arrow_vectors(self.est[i], self.arrow_m)
        rec.log("world/run/estimate", rr.Arrows2D(origins=o, vectors=v))
        if self.has_true[i]:
            o, v = rc.arrow_vectors(self.true[i], self.arrow_m)
            rec.log("world/run/true", rr.Arrows2D(origins=o, vectors=v))
        rec.log("world/run/observed", rr.Points2D([self.obs[i, :2]]) if self.has_obs[i] else rr.Clear(recursive=False))
        rec.log("world/run/body", rr.LineStrips2D([se2.apply(self.body_pose[i], self.ring)]))
        rec.log("world/run/trace/estimate", rr.LineStrips2D([self.est[: i + 1, :2]]))
        if self.has_true[: i + 1].any():
            rec.log("world/run/trace/true", rr.LineStrips2D([self.true[: i + 1][self.has_true[: i + 1], :2]]))
        if self.has_obs[: i + 1].any():
            rec.log("world/run/trace/observed", rr.Points2D(self.obs[: i + 1][self.has_obs[: i + 1], :2]))

    def metrics(self, i: int) -> None:
        for ent, (mask, values) in self._series().items():
            if mask[i]:
                self.rec.log(ent, rr.Scalars(float(values[int(mask[: i].sum())])))


def _plan_entities(rec: rr.RecordingStream, current: PlanGeometry, past: Sequence[PlanGeometry]) -> None:
    log_plan_arcs(rec, "world/plan", current, static=False)
    if past:
        rec.log("world/plan/past", rr.LineStrips2D([g.path[:, :2] for g in past], colors=pal.PLAN_PAST,
                                                   radii=Radius.THIN, draw_order=DrawOrder.PAST_PLAN))
    else:
        rec.log("world/plan/past", rr.Clear(recursive=False))


def _contact_entities(rec: rr.RecordingStream, touched: Sequence[Sequence[float]], discs: Sequence[Sequence[float]],
                      known: Sequence[Sequence[float]], radius_m: float) -> None:
    if touched:
        rec.log("world/run/contacts", rr.Points2D(np.asarray(touched)[:, :2], colors=pal.CONTACT, radii=Radius.CONTACT,
                                                  draw_order=DrawOrder.CONTACT))
    if discs:
        rec.log("world/run/contact_discs", rr.LineStrips2D([circle_ring(c, radius_m) for c in discs],
                                                           colors=pal.CONTACT_DISC, radii=Radius.LINE,
                                                           draw_order=DrawOrder.DISC))
    if known:
        rec.log("world/run/known_contacts", rr.Points2D(np.asarray(known), colors=pal.KNOWN_CONTACT,
                                                        radii=Radius.POINT, draw_order=DrawOrder.CONTACT))


def _discovered(rec: rr.RecordingStream, hidden: Sequence[Any], found: Sequence[int]) -> None:
    if found:
        rings = [r for k in found for r in geometry_rings(hidden[k])]
        rec.log("world/true_map/discovered", rr.LineStrips2D(rings, colors=pal.DISCOVERED, radii=Radius.THICK,
                                                             draw_order=DrawOrder.OBSTACLE + 1))


def _cycle_text(r: Mapping[str, Any], touched: Sequence[tuple[float, float, bool]],
                plan_cycles: int | None) -> tuple[str, rr.TextLogLevel]:
    cmd = r["command"]
    text = f"cycle {r['cycle']}: A3 {cmd['a3_deg']:+.1f} deg {cmd['direction']}"
    if r.get("corrected"):
        text += " (corrected)"
    if not r.get("completed", True):
        text += f", stopped at {100 * float(r.get('fraction', 1.0)):.0f} %"
    level = rr.TextLogLevel.DEBUG
    for c, (x, y, _) in zip(r.get("contacts") or (), touched, strict=False):
        text += f"; antenna contact ({c.get('side', '?')}, {float(c.get('force_n', 0.0)):.2f} N) at ({x:.2f}, {y:.2f})"
        level = rr.TextLogLevel.WARN
    if r.get("known_contacts_world"):
        text += f" ({len(r['known_contacts_world'])} on mapped obstacles)"
    if r.get("replanned"):
        text += f"; replanned ({r.get('replan_reason')})"
        text += f": {plan_cycles} cycles" if plan_cycles is not None else ": no new plan"
        level = rr.TextLogLevel.WARN
    if r.get("backoff"):
        text += "; backing off next"
    if r.get("faults"):
        text += "; faults: " + "; ".join(str(f) for f in r["faults"])
        level = rr.TextLogLevel.ERROR
    if r.get("status") not in (None, "running"):
        text += f"; {r['status']}"
        level = rr.TextLogLevel.INFO if r["status"] in ("reached", "finished") else rr.TextLogLevel.ERROR
    return text, level


def _legend(m: Map, true_map: Map | None, result: Any, n: int, radius_m: float, tol_xy_m: float,
            tol_theta_rad: float) -> str:
    fin = result.final
    world = f" (true world `{Path(true_map.source).name}`)" if true_map is not None else ""
    err = fin.get("true_error") or fin.get("final_error") or {}
    which = "true pose" if fin.get("true_error") else "estimate"
    err_s = f"; final error {float(err['xy_m']):.2f} m ({which})" if err else ""
    tol = tolerance_text(tol_xy_m, tol_theta_rad)
    outcome = str(fin.get("status", "?"))
    if "success" in fin:
        outcome += " (a success)" if fin["success"] else " (not a success)"
    return (
        f"**Run** on `{Path(m.source).name}`{world}: {outcome} in {n} cycles, "
        f"{fin.get('replans', 0)} replans, {fin.get('contacts', 0)} contacts{err_s}\n\n"
        "- plan in force: **orange** CCW, **purple** CW, **green** straight arcs; grey: the plans it replaced\n"
        "- **blue**: the estimate (arrow, trace); **black**: the true pose, body and trace; **cyan**: observations\n"
        "- **magenta**: where an antenna touched (dots; the antenna itself in the cycle it touched), "
        f"the discs the replanner avoided (rings, {radius_m:g} m); "
        "grey dots: touches of mapped obstacles\n"
        "- dashed dark red: obstacles only the true world has; magenta once an antenna found them\n"
        f"- **black** / **red** arrows: start / goal; red circle (and rays): goal tolerance ({tol})\n\n"
        "`cycle` is the run log's cycle (at k: after cycle k ran); `replan`: each replan. "
        f"Opens paused; play runs {rc.PLAYBACK_FPS:g} cycles/s.\n"
    )


def log_run_recording(path: str | Path, m: Map, library: PrimitiveLibrary, result: Any,
                      true_map: Map | None = None, recording_id: str | None = None,
                      contact_radius_m: float | None = None,
                      extra: Callable[[rr.RecordingStream], None] | None = None) -> None:
    """Write the ``.rrd`` of a run (module doc).

    Parameters
    ----------
    path : str or Path
        The ``.rrd`` file to write (parents created).
    m : Map
        The planning map.
    library : PrimitiveLibrary
    result : arcnav.execution.runner.RunResult
    true_map : Map, optional
        The simulated robot's true world when it differs from ``m``.
    recording_id : str, optional
        Default: derived from the run (the same run gives the same id).
    contact_radius_m : float, optional
        The executor's contact disc radius (default :data:`DEFAULT_CONTACT_RADIUS_M`).
    extra : callable(rec), optional
        Logs more into the same recording (the MuJoCo plant's physics body on the ``time``
        timeline, :func:`arcnav.viz.physics_rerun.log_physics_body`).
    """
    radius_m = DEFAULT_CONTACT_RADIUS_M if contact_radius_m is None else float(contact_radius_m)
    state = result.state
    recs = list(result.records)
    n = len(recs)
    rid = recording_id or rc.recording_id("run", m.source, n, state.status, state.replans,
                                          [r["estimate"] for r in recs[-1:]])
    name = f"arcnav run {Path(m.source).name}"
    rec = rc.new_stream("run", rid)
    rc.open_sinks(rec, path, False, rc.blueprint("run", m, f"run on {Path(m.source).name} (world, y up)", RUN_PLOTS))
    try:
        rec.send_recording_name(name)
        rec.set_time("cycle", sequence=0)
        rc.log_map(rec, m, static_summary=False)
        if extra is not None:
            extra(rec)
        hidden = hidden_obstacles(m, true_map) if true_map is not None else []
        if hidden:
            rings = [r for g in hidden for r in geometry_rings(g)]
            rec.log("world/true_map/obstacles",
                    rr.LineStrips2D(rc.dashed_rings(rings, 0.08, 0.06), colors=pal.OBSTACLE_HIDDEN, radii=Radius.LINE,
                                    draw_order=DrawOrder.HIDDEN), static=True)
        q = state.query
        plans = state.plans
        geos = [plan_geometry(plan_to_dict(p), library) for _, _, p in plans]
        rc.log_endpoints(rec, plans[0][2].start, q.goal, q.tol_xy_m, q.tol_theta_rad, library.body_length_m)
        rec.log("log/run", rr.TextLog(f"{result.final['status']}: {result.final['reason']}; {n} cycles, "
                                      f"{state.replans} replans, {result.final['contacts']} contacts",
                                      level=rr.TextLogLevel.INFO))
        rc.log_legend(rec, _legend(m, true_map, result, n, radius_m, q.tol_xy_m, q.tol_theta_rad))
        # The plan in force from the start (until a replan after cycle 0 replaces it).
        _plan_entities(rec, geos[0], [])
        if n == 0:
            return
        # Plans made after cycle k carry cycle k + 1 (the executor's next cycle).
        made_after = {int(c) - 1: j for j, (c, _, _) in enumerate(plans) if j > 0}
        lg = _RunLogger(rec, library, recs)
        lg.styles()
        lg.columns()
        touched_all: list[tuple[float, float, bool]] = []
        discs: list[tuple[float, float]] = []
        known: list[tuple[float, float]] = []
        found: list[int] = []
        disc_set = {tuple(c) for c in state.contacts}
        current, past = 0, []
        replan_k = 0
        for i, r in enumerate(recs):
            k = int(r["cycle"])
            rec.reset_time()
            rec.set_time("cycle", sequence=k)
            touched = touched_points(r)
            touched_all.extend(touched)
            new_discs = [tuple(c) for c in r.get("contacts_world") or () if tuple(c) in disc_set and tuple(c) not in discs]
            discs.extend(new_discs)
            known.extend(tuple(p) for p in r.get("known_contacts_world") or ())
            newly = [h for h, g in enumerate(hidden) if h not in found and any(
                shapely.dwithin(g, shapely.Point(x, y), DISCOVERED_TOL_M) for x, y, _ in touched)]
            found.extend(newly)
            j = made_after.get(k)
            if j is not None:
                past.append(geos[current])
                current = j
            if touched or new_discs or r.get("known_contacts_world"):
                _contact_entities(rec, touched_all, discs, known, radius_m)
            if newly:
                _discovered(rec, hidden, found)
            if j is not None:
                _plan_entities(rec, geos[current], past)
            text, level = _cycle_text(r, touched, geos[j].cycles if j is not None else None)
            rec.log("log/cycles", rr.TextLog(text, level=level))
            if r.get("replanned"):
                # A snapshot of this moment on the `replan` timeline.
                replan_k += 1
                rec.reset_time()
                rec.set_time("replan", sequence=replan_k)
                _plan_entities(rec, geos[current], past)
                lg.robot(i, r)
                lg.metrics(i)
                _contact_entities(rec, touched_all, discs, known, radius_m)
                _discovered(rec, hidden, found)
                rec.log("log/cycles", rr.TextLog(text, level=level))
    finally:
        rc.close_stream(rec)
