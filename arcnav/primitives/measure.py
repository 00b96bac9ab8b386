"""Arc parameters of tracked trials, the paper's way (Sec. IV), made robust.

Per trial (:func:`measure_trial`):

* **Bulk pose.** Position = midpoint of the head and tail markers, heading =
  direction of the tail-to-head vector; only frames where both markers were
  seen are used. Marker outliers are removed first by a Hampel filter on each
  marker's track (a point further than ``outlier_mad`` robust scales from the
  running median of its neighbours).
* **Radius r.** A circle fitted to the bulk trajectory
  (:func:`arcnav.primitives.circlefit.fit_circle`: Taubin + soft-L1 geometric
  least squares). With at least ``wobble_min_cycles`` cycles of data the
  geometric fit also estimates a radial wobble at ``harmonics`` harmonics of
  the gait frequency: the bulk point undulates sideways once per cycle, and
  on a short arc (3 cycles of 20 deg) that wobble otherwise biases r by
  several percent.
* **Heading change per cycle.** The paper's (final - initial heading) /
  cycles. Raw end frames are noisy and the heading wobbles within a cycle, so
  the heading track is fitted robustly (soft-L1) by ``theta0 + omega t`` plus
  ``harmonics`` harmonics of the gait frequency; ``omega * period`` is then
  exactly the end-to-end difference of the fitted track over whole cycles
  (the periodic part cancels), and it uses every frame, so dropped frames and
  a marker lost at an end do not matter. The raw endpoint version is kept as
  ``dtheta_endpoint_rad`` for comparison (``dtheta_method = "endpoint"`` uses
  it instead: exact for a noise-free track of whole cycles, which is how a
  simulated library is measured).
* **gamma** = mean over frames of (arc tangent - heading): the tangent of the
  fitted circle at the bulk position, oriented along the travel (reversed for
  a backward trial), minus the marker heading, i.e. the library's convention
  ``gamma = atan2(dy, dx) - dtheta / 2``. The mean is the constant of a
  robust (soft-L1) fit of a constant plus the gait harmonics, so that frames
  missing from part of a cycle do not bias it with the heading wobble. It is an offset, not accumulated, so
  it is *not* divided by the number of cycles (the paper's sentence dividing
  both theta and gamma by 3 can only apply to theta).
* **Arc length per cycle** = r |dtheta| (the paper's "theta times radius");
  for a straight trial the distance along the fitted line per cycle.
* **Straight.** When the fitted track turns by less than ``min_turn_rad`` in
  total, or the circle spans less than that angle, or the circle runs the
  other way round than the heading turns, the trial is straight:
  ``radius_m = None``, curvature 0, flagged ``straight``.
* **Idle ends.** A robot standing still before it starts or after it stops
  (the markers moving less than 30 % of the trial's median motion over the
  next quarter cycle) is trimmed off and flagged ``trimmed_idle:<s>``.
* **Unusable** (flagged and excluded from the per-A3 statistics): fewer than
  ``min_points`` good frames, or less than ``min_cycles`` gait cycles of
  them, or a robot that neither turned nor moved (``not_moving``: less than
  ``min_travel_m_per_cycle`` per cycle).
* **Period check** (a warning flag, ``period_mismatch:<s>``): when the heading
  wobbles clearly at a period that is neither ``period_s`` nor half of it,
  the given gait period is probably wrong (``--period-s``).

Per setting (:func:`aggregate`): mean and sample standard deviation over the
usable trials of each ``(a3_deg, k1, direction)``. The radius is the mean of
the trials' radii when every trial has one (the paper's statistic); when some
are straight it is ``1 / |mean signed curvature|`` (straight trials count as
zero curvature), and ``None`` when all are straight.
"""
from __future__ import annotations

import logging
import math
from collections import defaultdict
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares

from arcnav import se2
from arcnav.primitives.circlefit import fit_circle, robust_scale
from arcnav.primitives.control import BACKWARD
from arcnav.primitives.tracks import Trial

__all__ = ["MeasureOptions", "TrialMeasurement", "Measurement", "measure_trial", "measure_trials",
           "aggregate", "hampel_mask", "marker_separation_m", "wobble_period"]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class MeasureOptions:
    """Settings of the trial measurement (see the module docstring)."""

    period_s: float
    harmonics: int = 3
    min_cycles: float = 1.0
    min_points: int = 20
    min_turn_rad: float = math.radians(3.0)
    outlier_mad: float = 6.0
    hampel_half_window: int = 4
    wobble_min_cycles: float = 2.0
    dtheta_method: str = "fit"
    min_travel_m_per_cycle: float = 0.005
    trim_idle: bool = True

    def __post_init__(self) -> None:
        if not (self.period_s > 0 and math.isfinite(self.period_s)):
            raise ValueError(f"period_s must be positive, got {self.period_s}")
        if self.dtheta_method not in ("fit", "endpoint"):
            raise ValueError(f"dtheta_method must be 'fit' or 'endpoint', got {self.dtheta_method!r}")


@dataclass(frozen=True)
class TrialMeasurement:
    """What one trial measured (per gait cycle; radians, metres)."""

    trial_id: str
    a3_deg: float
    k1: float
    direction: str
    usable: bool
    straight: bool
    flags: tuple[str, ...]
    n_frames: int
    n_used: int
    n_cycles: float
    dtheta_rad: float = math.nan
    dtheta_endpoint_rad: float = math.nan
    radius_m: float | None = None
    curvature_per_m: float = math.nan
    gamma_rad: float = math.nan
    arc_length_m: float = math.nan
    center_xy_m: tuple[float, float] | None = None
    fit_rms_m: float = math.nan

    def to_dict(self) -> dict:
        d = asdict(self)
        d["flags"] = list(self.flags)
        for k, v in list(d.items()):
            if isinstance(v, float) and not math.isfinite(v):
                d[k] = None
        if d["center_xy_m"] is not None:
            d["center_xy_m"] = list(d["center_xy_m"])
        return d


@dataclass(frozen=True)
class Measurement:
    """Mean and sample standard deviation over the usable trials of one setting."""

    a3_deg: float
    k1: float
    direction: str
    n_trials: int
    radius_m: float | None
    radius_std_m: float | None
    curvature_per_m: float
    curvature_std_per_m: float
    dtheta_rad: float
    dtheta_std_rad: float
    gamma_rad: float
    gamma_std_rad: float
    arc_length_m: float
    arc_length_std_m: float
    n_straight: int = 0
    radius_from: str = "mean_radius"
    trial_ids: tuple[str, ...] = field(default_factory=tuple)

    @property
    def key(self) -> tuple[float, float, str]:
        return (self.a3_deg, self.k1, self.direction)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["trial_ids"] = list(self.trial_ids)
        return d


def _robust_fit(first_cols: list[NDArray[np.float64]], tc: NDArray[np.float64], y: NDArray[np.float64],
                period_s: float, harmonics: int, scale_floor: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Robust (soft-L1) linear fit of ``y`` on ``first_cols`` plus ``harmonics`` of the gait period at
    ``tc``, started from the least-squares fit; returns ``(coefficients, design matrix)``."""
    w = 2.0 * math.pi / period_s
    cols = list(first_cols)
    for h in range(1, harmonics + 1):
        cols += [np.cos(h * w * tc), np.sin(h * w * tc)]
    A = np.column_stack(cols)
    coef0, *_ = np.linalg.lstsq(A, y, rcond=None)
    fs = max(2.0 * robust_scale(y - A @ coef0), scale_floor)

    def residual(c: NDArray[np.float64]) -> NDArray[np.float64]:
        return A @ c - y

    def jacobian(c: NDArray[np.float64]) -> NDArray[np.float64]:
        return A

    sol = least_squares(residual, coef0, jac=jacobian, loss="soft_l1", f_scale=fs)
    return sol.x, A


def hampel_mask(t_s: NDArray[np.float64], xy: NDArray[np.float64], half_window: int, n_mad: float) -> NDArray[np.bool_]:
    """``(N,)`` True where a point of a 2-D track is an outlier.

    The running median of the ``half_window`` valid neighbours on each side
    (the point itself excluded; reflected inwards at the ends), each moved to
    the point's time with the window's median velocity, predicts each point;
    a point whose distance
    to it exceeds ``n_mad`` robust scales of all such distances (and 1 mm) is
    an outlier. NaN points are never outliers (they are already missing).
    """
    ok = np.all(np.isfinite(xy), axis=1)
    out = np.zeros(len(xy), dtype=bool)
    idx = np.flatnonzero(ok)
    if len(idx) < 2 * half_window + 1:
        return out
    p = xy[idx]
    n = len(p)
    offs = np.concatenate([np.arange(-half_window, 0), np.arange(1, half_window + 1)])
    nb_idx = np.arange(n)[:, None] + offs[None, :]
    # Near the ends, reflect the window inwards so every point has 2*half_window neighbours.
    nb_idx = np.where(nb_idx < 0, -nb_idx + half_window, nb_idx)
    nb_idx = np.where(nb_idx >= n, 2 * (n - 1) - nb_idx - half_window, nb_idx)
    nb_idx = np.clip(nb_idx, 0, n - 1)
    tv = np.asarray(t_s, dtype=float)[idx]
    # Robust local velocity (median of the window's steps) moves each neighbour to the point's time,
    # so the prediction is unbiased at the ends and for a fast track.
    steps = np.diff(p, axis=0) / np.maximum(np.diff(tv), 1e-9)[:, None]
    st_idx = np.clip(nb_idx, 0, n - 2)
    vel = np.median(steps[st_idx], axis=1)
    shifted = p[nb_idx] + (tv[:, None] - tv[nb_idx])[:, :, None] * vel[:, None, :]
    med = np.median(shifted, axis=1)
    dev = np.hypot(*(p - med).T)
    scale = 1.4826 * float(np.median(dev))
    bad = dev > max(n_mad * scale, 1e-3)
    out[idx[bad]] = True
    return out


def _fit_heading(t: NDArray[np.float64], psi: NDArray[np.float64], period_s: float,
                 harmonics: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Robust fit of ``theta0 + omega t + sum_h (a_h cos + b_h sin)(h 2 pi t / T)``; returns (coef, design)."""
    tc = t - t[0]
    return _robust_fit([np.ones_like(tc), tc], tc, psi, period_s, harmonics, 1e-5)


def wobble_period(t: NDArray[np.float64], detrended: NDArray[np.float64], period_s: float,
                  min_fraction: float = 0.5, min_amplitude_rad: float = math.radians(0.3)) -> float | None:
    """Period (s) of the dominant oscillation of a detrended heading track, or ``None``.

    Lomb-Scargle over periods from ``period_s / 4`` to ``4 period_s``; ``None``
    unless the best sinusoid explains at least ``min_fraction`` of the
    variance with an amplitude of at least ``min_amplitude_rad`` (no clear
    wobble: nothing to compare the gait period with).
    """
    from scipy.signal import lombscargle  # noqa: PLC0415

    y = detrended - np.mean(detrended)
    if len(y) < 16 or float(np.var(y)) <= 0:
        return None
    span = float(t[-1] - t[0])
    f = np.linspace(max(0.25 / period_s, 1.5 / max(span, 1e-9)), 4.0 / period_s, 400)
    w = 2.0 * np.pi * f
    pw = lombscargle(t - t[0], y, w)
    j = int(np.argmax(pw))
    # variance explained by the best sinusoid at that frequency
    A = np.column_stack([np.cos(w[j] * (t - t[0])), np.sin(w[j] * (t - t[0]))])
    c, *_ = np.linalg.lstsq(A, y, rcond=None)
    frac = 1.0 - float(np.var(y - A @ c)) / float(np.var(y))
    if frac < min_fraction or float(np.hypot(*c)) < min_amplitude_rad:
        return None
    return float(1.0 / f[j])


def _fit_offset(t: NDArray[np.float64], g: NDArray[np.float64], period_s: float, harmonics: int) -> float:
    """Robust mean of ``g(t)`` net of its gait-frequency harmonics (soft-L1)."""
    tc = t - t[0]
    coef, _ = _robust_fit([np.ones_like(tc)], tc, g, period_s, harmonics, 1e-6)
    return float(coef[0])


def _line_direction(p: NDArray[np.float64], t: NDArray[np.float64], d0: NDArray[np.float64], period_s: float,
                    harmonics: int) -> NDArray[np.float64]:
    """Travel direction of a straight track, net of the lateral wobble at the gait harmonics.

    A plain line fit of a sideways-undulating track over whole cycles is tilted
    (position along the line correlates with the wobble); regressing the
    lateral offset on ``[1, along, harmonics(t)]`` (soft-L1) removes that.
    """
    n = np.array([-d0[1], d0[0]])
    c = p.mean(axis=0)
    along = (p - c) @ d0
    lat = (p - c) @ n
    tc = t - t[0]
    coef, _ = _robust_fit([np.ones_like(tc), along], tc, lat, period_s, harmonics, 1e-6)
    d = d0 + coef[1] * n
    return d / np.hypot(*d)


def _active_span(t: NDArray[np.float64], head: NDArray[np.float64], tail: NDArray[np.float64],
                 ok: NDArray[np.bool_], period_s: float, fraction: float = 0.3) -> tuple[NDArray[np.bool_], float]:
    """Frames outside idle stretches at the start and end of a run (robot standing before or after).

    A frame is idle when the markers move less than ``fraction`` of the
    trial's median marker motion over the following quarter cycle (the
    preceding one at the very end). Returns the mask of frames to keep and the
    idle time trimmed (s); nothing is trimmed below a quarter cycle in total.
    """
    idx = np.flatnonzero(ok)
    tt, h, tl = t[idx], head[idx], tail[idx]
    win = 0.25 * period_s
    if tt[-1] - tt[0] < 1.5 * period_s:
        return np.ones_like(ok), 0.0
    j = np.minimum(np.searchsorted(tt, tt + win), len(tt) - 1)
    move = np.maximum(np.hypot(*(h[j] - h).T), np.hypot(*(tl[j] - tl).T))
    full = tt[j] - tt >= 0.5 * win  # a real window ahead
    if full.sum() < 4:
        return np.ones_like(ok), 0.0
    thresh = fraction * float(np.median(move[full]))
    active = full & (move >= thresh)
    if not active.any():
        return np.ones_like(ok), 0.0
    first = int(np.argmax(active))
    last = len(active) - 1 - int(np.argmax(active[::-1]))
    # Refine: the run starts at the last frame still at the idle position (median of the idle frames)
    # and ends at the first frame back at the final one.
    eps = 0.1 * thresh

    def off(k: NDArray[np.int_], ref: slice) -> NDArray[np.float64]:
        hr, tr_ = np.median(h[ref], axis=0), np.median(tl[ref], axis=0)
        return np.maximum(np.hypot(*(h[k] - hr).T), np.hypot(*(tl[k] - tr_).T))

    k0 = np.arange(first, min(int(j[first]) + 1, len(tt)))
    moved = off(k0, slice(0, first + 1)) > eps
    start = int(k0[np.argmax(moved)] - 1) if moved.any() else first
    end_ref = int(j[last])
    k1 = np.arange(last, end_ref + 1)
    moved = off(k1, slice(end_ref, len(tt))) > eps
    end = int(k1[len(moved) - 1 - np.argmax(moved[::-1])] + 1) if moved.any() else end_ref
    t0, t1 = tt[max(start, 0)], tt[min(end, len(tt) - 1)]
    idle = float((t0 - tt[0]) + (tt[-1] - t1))
    if idle < win:  # not worth trimming (frame timing, a slow start)
        return np.ones_like(ok), 0.0
    keep = (t >= t0 - 1e-9) & (t <= t1 + 1e-9)
    return keep, idle


def _unusable(trial: Trial, flags: list[str], n_used: int, n_cycles: float) -> TrialMeasurement:
    return TrialMeasurement(trial.trial_id, trial.a3_deg, trial.k1, trial.direction, False, False,
                            tuple(flags), trial.n_frames, n_used, n_cycles)


def measure_trial(trial: Trial, options: MeasureOptions) -> TrialMeasurement:
    """Measure one trial (see the module docstring). Never raises for bad data: it flags it."""
    T = options.period_s
    flags: list[str] = []
    head = np.array(trial.head_xy_m, dtype=float)
    tail = np.array(trial.tail_xy_m, dtype=float)
    t = np.asarray(trial.t_s, dtype=float)
    n_seen = int(trial.both_seen.sum())
    if n_seen < trial.n_frames:
        flags.append(f"markers_missing:{trial.n_frames - n_seen}")
    hw, nm = options.hampel_half_window, options.outlier_mad
    bad_h = hampel_mask(t, head, hw, nm)
    bad_t = hampel_mask(t, tail, hw, nm)
    head[bad_h] = np.nan
    tail[bad_t] = np.nan
    ok = np.all(np.isfinite(head), axis=1) & np.all(np.isfinite(tail), axis=1)
    # Marker separation: a frame whose separation is far off the trial's median is a mis-tracked marker.
    sep = np.hypot(*(head - tail).T)
    if ok.sum() >= 5:
        med = float(np.median(sep[ok]))
        sc = robust_scale(sep[ok])
        bad_sep = ok & (np.abs(sep - med) > max(nm * sc, 0.05 * med))
        ok &= ~bad_sep
    else:
        bad_sep = np.zeros_like(ok)
    n_out = int(bad_h.sum() + bad_t.sum() + bad_sep.sum())
    if n_out:
        flags.append(f"outliers_rejected:{n_out}")
    if options.trim_idle and ok.sum() >= options.min_points:
        keep, idle_s = _active_span(t, head, tail, ok, T)
        if idle_s > 0:
            flags.append(f"trimmed_idle:{idle_s:.2f}s")
            ok &= keep
    n_used = int(ok.sum())
    if n_used < options.min_points:
        flags.append(f"too_short:{n_used}_good_frames")
        return _unusable(trial, flags, n_used, 0.0)
    tt = t[ok]
    n_cycles = float((tt[-1] - tt[0]) / T)
    if n_cycles < options.min_cycles:
        flags.append(f"too_short:{n_cycles:.2f}_cycles")
        return _unusable(trial, flags, n_used, n_cycles)
    if abs(n_cycles - round(n_cycles)) > 0.15:
        flags.append(f"not_whole_cycles:{n_cycles:.2f}")
    # Largest gap in the good frames (a marker lost for a stretch).
    gap = float(np.max(np.diff(tt))) if len(tt) > 1 else 0.0
    typical = float(np.median(np.diff(tt))) if len(tt) > 1 else 0.0
    if typical > 0 and gap > 10 * typical:
        flags.append(f"gap:{gap:.2f}s")
    bulk = 0.5 * (head[ok] + tail[ok])
    v = head[ok] - tail[ok]
    psi = np.unwrap(np.arctan2(v[:, 1], v[:, 0]))
    coef, _ = _fit_heading(tt, psi, T, options.harmonics)
    dtheta = float(coef[1] * T)
    total_turn = dtheta * n_cycles
    est = wobble_period(tt, psi - coef[0] - coef[1] * (tt - tt[0]), T)
    if est is not None and not any(abs(est * h / T - 1.0) < 0.15 for h in (1, 2)):
        flags.append(f"period_mismatch:{est:.3g}s")
    # Raw endpoint version over the whole cycles the good frames cover.
    n_whole = int(math.floor(n_cycles + 0.15))
    t_end = tt[0] + n_whole * T
    if n_whole >= 1 and t_end <= tt[-1] + 1e-9:
        dth_end = float((np.interp(t_end, tt, psi) - psi[0]) / n_whole)
    else:
        dth_end = float((psi[-1] - psi[0]) / n_cycles)
    if options.dtheta_method == "endpoint":
        dtheta = dth_end
        total_turn = dtheta * n_cycles
    travel = float(np.max(np.hypot(*(bulk - bulk[0]).T)))
    if abs(total_turn) < options.min_turn_rad and travel < options.min_travel_m_per_cycle * n_cycles:
        flags.append(f"not_moving:{travel:.3f}m")
        return _unusable(trial, flags, n_used, n_cycles)
    circ = fit_circle(bulk, min_arc_rad=options.min_turn_rad, t_s=tt, period_s=T,
                      wobble_harmonics=options.harmonics if n_cycles >= options.wobble_min_cycles else 0)
    straight = circ.straight or abs(total_turn) < options.min_turn_rad
    if not straight and circ.orientation != (1 if dtheta > 0 else -1):
        flags.append("orientation_mismatch")
        straight = True
    back = trial.direction == BACKWARD
    if straight:
        flags.append("straight")
        d = _line_direction(bulk, tt, np.array(circ.line.direction), T, options.harmonics)
        tangent = np.arctan2(d[1], d[0]) * np.ones(len(bulk))
        if back:  # the line is oriented along the travel; the reference is the reversed tangent
            tangent = tangent + math.pi
        radius, curv = None, 0.0
        arc = float(circ.line.extent_m / n_cycles)
        center = None
    else:
        c = np.array(circ.center_xy_m)
        rad = bulk - c
        orient = 1.0 if dtheta > 0 else -1.0
        tangent = np.arctan2(orient * rad[:, 0], -orient * rad[:, 1])  # rot90(rad) * orient
        if back:
            tangent = tangent + math.pi
        radius = float(circ.radius_m)
        curv = math.copysign(1.0 / radius, dtheta)
        arc = radius * abs(dtheta)
        center = circ.center_xy_m
    g = se2.wrap_angle(tangent - psi)
    g_med = float(np.median(g))
    g = se2.wrap_angle(g - g_med) + g_med
    gamma = _fit_offset(tt, g, T, options.harmonics)
    return TrialMeasurement(
        trial.trial_id, trial.a3_deg, trial.k1, trial.direction, True, bool(straight), tuple(flags),
        trial.n_frames, n_used, n_cycles, dtheta_rad=dtheta, dtheta_endpoint_rad=dth_end,
        radius_m=radius, curvature_per_m=float(curv), gamma_rad=gamma, arc_length_m=float(arc),
        center_xy_m=center, fit_rms_m=float(circ.rms_m if not straight else circ.line.rms_m),
    )


def marker_separation_m(trials: Iterable[Trial]) -> float:
    """Median head-to-tail marker distance (m) over every frame where both markers were seen."""
    d = [np.hypot(*(tr.head_xy_m[tr.both_seen] - tr.tail_xy_m[tr.both_seen]).T) for tr in trials]
    d = [x for x in d if len(x)]
    return float(np.median(np.concatenate(d))) if d else math.nan


def measure_trials(trials: Iterable[Trial], options: MeasureOptions) -> tuple[TrialMeasurement, ...]:
    """:func:`measure_trial` on each trial."""
    out = []
    for tr in trials:
        m = measure_trial(tr, options)
        if not m.usable:
            log.info("trial %r (A3=%g) not used: %s", tr.trial_id, tr.a3_deg, ", ".join(m.flags))
        out.append(m)
    return tuple(out)


def _mean_std(x: Sequence[float]) -> tuple[float, float]:
    a = np.asarray(x, dtype=float)
    return float(a.mean()), float(a.std(ddof=1)) if len(a) > 1 else 0.0


def aggregate(measurements: Iterable[TrialMeasurement]) -> tuple[Measurement, ...]:
    """Per ``(a3_deg, k1, direction)`` statistics of the usable trials, sorted by key."""
    groups: dict[tuple[float, float, str], list[TrialMeasurement]] = defaultdict(list)
    for m in measurements:
        if m.usable:
            groups[(round(m.a3_deg, 6), round(m.k1, 6), m.direction)].append(m)
    out = []
    for key in sorted(groups, key=lambda k: (k[2], k[1], k[0])):
        ms = groups[key]
        dth, dth_s = _mean_std([m.dtheta_rad for m in ms])
        gam, gam_s = _mean_std([m.gamma_rad for m in ms])
        arc, arc_s = _mean_std([m.arc_length_m for m in ms])
        kap, kap_s = _mean_std([m.curvature_per_m for m in ms])
        n_straight = sum(m.straight for m in ms)
        if n_straight == 0:
            r, r_s = _mean_std([m.radius_m for m in ms])  # type: ignore[misc]
            src = "mean_radius"
        elif n_straight == len(ms) or kap == 0.0:
            r, r_s, src = None, None, "straight"
        else:
            r = 1.0 / abs(kap)
            r_s = kap_s / kap**2
            src = "mean_curvature"
        out.append(Measurement(key[0], key[1], key[2], len(ms), r, r_s, kap, kap_s, dth, dth_s, gam, gam_s,
                               arc, arc_s, n_straight, src, tuple(m.trial_id for m in ms)))
    return tuple(out)
