"""Rerun recording of the physics body (the MuJoCo plant) on the ``time`` timeline.

:func:`log_physics_body` adds a :class:`~arcnav.sim.record.BodyFrames` to an
open recording (``arcnav run --robot mujoco --rrd`` puts it beside the run's
own entities); :func:`log_body_recording` writes a recording of its own
(``arcnav sim experiment --rrd``: the trials one after another).

Entity tree (world metres, y up through the ``world`` flip of
:mod:`arcnav.viz.rerun_log`), every row on the ``time`` timeline (s)::

    world/physics/segments       LineStrips2D: each segment's rectangle
    world/physics/legs           LineStrips2D: hip -> foot, every leg
    world/physics/feet           Points2D: feet, green in ground contact (radius grows with the load), grey in swing
    world/physics/antenna        LineStrips2D: pivot -> spring joint -> tip
    world/physics/contact_forces Arrows2D: obstacle contact forces on the robot (0.05 m per N),
                                 red on the body or a leg, magenta on the antenna
    world/physics/body_frame     Arrows2D: the GM body frame (true pose)
    world/physics/markers        Points2D: head and tail markers
    metrics/physics/stance_feet  Scalars: feet in ground contact
"""
from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from arcnav.sim.record import BodyFrames

__all__ = ["log_physics_body", "log_body_recording"]

_C_SEG = (0, 40, 120, 255)
_C_LEG = (60, 60, 60, 255)
_C_STANCE = (40, 170, 60, 255)
_C_SWING = (150, 150, 150, 255)
_C_ANT = (220, 40, 160, 255)
_C_HIT = (230, 20, 20, 255)
_C_MARK = (230, 200, 0, 255)
_N_PER_M = 0.05
_THIN, _LINE = rr.Radius.ui_points(0.75), rr.Radius.ui_points(1.5)


def _rects(seg: np.ndarray, length_m: float, width_m: float) -> list[np.ndarray]:
    """Rectangles ``(5, 2)`` of segment frames ``(N, 3)``."""
    hl, hw = 0.5 * length_m, 0.5 * width_m
    corners = np.array([[-hl, -hw], [hl, -hw], [hl, hw], [-hl, hw], [-hl, -hw]])
    c, s = np.cos(seg[:, 2])[:, None], np.sin(seg[:, 2])[:, None]
    x = seg[:, 0:1] + c * corners[None, :, 0] - s * corners[None, :, 1]
    y = seg[:, 1:2] + s * corners[None, :, 0] + c * corners[None, :, 1]
    return list(np.stack([x, y], axis=-1))


def log_physics_body(rec: rr.RecordingStream, frames: BodyFrames, segment_length_m: float, segment_width_m: float,
                     prefix: str = "world/physics", contact_threshold_n: float = 0.05) -> None:
    """Log every sample of ``frames`` on the ``time`` timeline under ``prefix`` (module doc)."""
    k = len(frames)
    if k == 0:
        return
    t = rr.TimeColumn("time", duration=frames.t_s)
    n = frames.segments.shape[1]
    strips = [r for i in range(k) for r in _rects(frames.segments[i], segment_length_m, segment_width_m)]
    rec.log(f"{prefix}/segments", rr.LineStrips2D.from_fields(colors=_C_SEG, radii=_LINE), static=True)
    rec.send_columns(f"{prefix}/segments", indexes=[t], columns=rr.LineStrips2D.columns(strips=strips).partition([n] * k))
    legs = [np.stack([frames.hips[i, j, :2], frames.feet[i, j, :2]]) for i in range(k) for j in range(frames.hips.shape[1])]
    rec.log(f"{prefix}/legs", rr.LineStrips2D.from_fields(colors=_C_LEG, radii=_THIN), static=True)
    rec.send_columns(f"{prefix}/legs", indexes=[t],
                     columns=rr.LineStrips2D.columns(strips=legs).partition([frames.hips.shape[1]] * k))
    nf = frames.feet.shape[1]
    stance = frames.foot_force_n > contact_threshold_n
    colors = np.where(stance[..., None], np.array(_C_STANCE), np.array(_C_SWING)).reshape(-1, 4).astype(np.uint8)
    radii = (0.012 + 0.004 * np.sqrt(np.clip(frames.foot_force_n, 0.0, None))).reshape(-1)
    rec.send_columns(f"{prefix}/feet", indexes=[t], columns=rr.Points2D.columns(
        positions=frames.feet[..., :2].reshape(-1, 2), colors=colors, radii=radii).partition([nf] * k))
    if np.all(np.isfinite(frames.antenna)):
        rec.log(f"{prefix}/antenna", rr.LineStrips2D.from_fields(colors=_C_ANT, radii=_LINE), static=True)
        rec.send_columns(f"{prefix}/antenna", indexes=[t],
                         columns=rr.LineStrips2D.columns(strips=[a[:, :2] for a in frames.antenna]))
    counts = [len(c) for c in frames.contacts]
    if sum(counts):
        allc = np.concatenate([c for c in frames.contacts if len(c)])
        col = np.where(allc[:, 6:7] > 0.5, np.array(_C_HIT), np.array(_C_ANT)).astype(np.uint8)
        rec.send_columns(f"{prefix}/contact_forces", indexes=[t], columns=rr.Arrows2D.columns(
            origins=allc[:, :2], vectors=_N_PER_M * allc[:, 3:5], colors=col).partition(counts))
    b = frames.body
    rec.log(f"{prefix}/body_frame", rr.Arrows2D.from_fields(colors=(20, 20, 20, 255), radii=_THIN), static=True)
    rec.send_columns(f"{prefix}/body_frame", indexes=[t], columns=rr.Arrows2D.columns(
        origins=b[:, :2], vectors=0.3 * np.c_[np.cos(b[:, 2]), np.sin(b[:, 2])]))
    rec.log(f"{prefix}/markers", rr.Points2D.from_fields(colors=_C_MARK, radii=rr.Radius.ui_points(4.0)), static=True)
    rec.send_columns(f"{prefix}/markers", indexes=[t],
                     columns=rr.Points2D.columns(positions=frames.markers.reshape(-1, 2)).partition([2] * k))
    rec.send_columns("metrics/physics/stance_feet", indexes=[t],
                     columns=rr.Scalars.columns(scalars=stance.sum(axis=1).astype(float)))


def log_body_recording(path: str | Path, frames: Sequence[BodyFrames], segment_length_m: float, segment_width_m: float,
                       name: str = "arcnav sim", notes: Sequence[str] = ()) -> Path:
    """Write a recording of physics bodies (e.g. an experiment's trials) to ``path``."""
    from arcnav.viz.rerun_common import WORLD_FLIP_SCALE  # noqa: PLC0415

    p = Path(path)
    rec = rr.RecordingStream("arcnav_sim", recording_id=f"{name}-{len(frames)}", send_properties=False)
    rec.set_log_time_enabled(False)
    rec.set_log_tick_enabled(False)
    bp = rrb.Blueprint(rrb.Horizontal(
        rrb.Spatial2DView(origin="/", contents="/world/**", name="physics body (world, y up)"),
        rrb.Vertical(rrb.TimeSeriesView(origin="/metrics", name="stance feet"), rrb.TextLogView(origin="/log", name="log")),
        column_shares=[3, 1]), collapse_panels=False)
    p.parent.mkdir(parents=True, exist_ok=True)
    rec.save(str(p), default_blueprint=bp)
    try:
        rec.send_recording_name(name)
        rec.log("world", rr.Transform3D(scale=WORLD_FLIP_SCALE), static=True)
        if notes:
            rec.log("log/notes", rr.TextLog("\n".join(notes), level=rr.TextLogLevel.INFO), static=True)
        for f in frames:
            log_physics_body(rec, f, segment_length_m, segment_width_m)
    finally:
        rec.flush()
        rec.disconnect()
    return p
