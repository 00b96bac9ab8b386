"""Marker tracks from a primitive library: noise-free (to measure a library
the way the camera measures the robot) and synthetic (to test calibration).

Everything here is labelled synthetic: :func:`synthetic_trials` puts
``source = "synthetic:<library name>"`` in every trial's ``extra`` (written as
a ``source`` column) and :func:`synthetic_comment` gives the ``#`` header the
CSV writer puts on top.

Geometry
--------
* A primitive's ``poses`` ``(M, 3)`` are body poses at phases
  ``linspace(0, 2 pi, M)`` of one cycle; between samples the pose is
  interpolated geodesically in SE(2). Cycle ``k`` of a run starts at
  ``D^k`` (``D`` = the cycle displacement).
* Markers: a :class:`MarkerModel` gives the head and tail markers in the body
  frame at each phase. The default is the issue's: head at ``+L/2``, tail at
  ``-L/2`` on the body axis (``L`` = ``robot.body_length_m``), each with a
  lateral wobble at the gait frequency. When ``arcnav.gm.body_shape`` exists
  and the library names a GM robot, :func:`marker_model_for` uses the GM
  chain's own marker positions instead (see docs/calibration.md).
* :func:`warp_poses` changes a cycle's end pose while keeping its wobble:
  ``P(u) = exp(u xi_sim) W(u)`` with ``W`` the wobble about the constant-twist
  arc; the warped track is ``exp(u xi_new) W(u)``.
* :func:`arc_displacement` is the inverse of
  :func:`arcnav.primitives.library.arc_parameters`.
"""
from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from arcnav import se2
from arcnav.primitives.control import BACKWARD, FORWARD
from arcnav.primitives.library import Primitive, PrimitiveLibrary
from arcnav.primitives.tracks import Trial

__all__ = [
    "MarkerModel", "RigidMarkers", "TrackNoise", "TrialSpread", "marker_model_for", "markers_matching",
    "model_separation_m", "pose_at",
    "arc_displacement", "warp_poses", "primitive_at", "primitive_track", "primitive_trial",
    "synthetic_trials", "synthetic_comment",
]


class MarkerModel(Protocol):
    """Head/tail marker positions in the body frame over a cycle."""

    def markers_body(self, primitive: Primitive, phase_rad: NDArray[np.float64]) -> NDArray[np.float64]:
        """``(K, 2, 2)``: ``[:, 0]`` head, ``[:, 1]`` tail, body frame (m), at gait phases ``(K,)``."""
        ...


@dataclass(frozen=True)
class RigidMarkers:
    """Markers on the body axis with a lateral wobble at the gait frequency.

    head = ``(head_x_m, head_wobble_m sin(phase + head_phase_rad))``,
    tail = ``(tail_x_m, tail_wobble_m sin(phase + tail_phase_rad))`` in the body
    frame. Wobble amplitudes are mirrored (negated) for ``a3_deg < 0`` so a CW
    run is the exact mirror of the CCW one.
    """

    head_x_m: float
    tail_x_m: float
    head_wobble_m: float = 0.0
    tail_wobble_m: float = 0.0
    head_phase_rad: float = 0.0
    tail_phase_rad: float = math.pi

    @classmethod
    def for_length(cls, body_length_m: float, wobble_m: float = 0.0, tail_phase_rad: float = math.pi) -> RigidMarkers:
        return cls(0.5 * body_length_m, -0.5 * body_length_m, wobble_m, wobble_m, 0.0, tail_phase_rad)

    def markers_body(self, primitive: Primitive, phase_rad: NDArray[np.float64]) -> NDArray[np.float64]:
        ph = np.asarray(phase_rad, dtype=float)
        m = -1.0 if primitive.a3_deg < 0 else 1.0
        out = np.empty(ph.shape + (2, 2))
        out[..., 0, 0] = self.head_x_m
        out[..., 0, 1] = m * self.head_wobble_m * np.sin(ph + self.head_phase_rad)
        out[..., 1, 0] = self.tail_x_m
        out[..., 1, 1] = m * self.tail_wobble_m * np.sin(ph + self.tail_phase_rad)
        return out


@dataclass(frozen=True)
class _GMMarkers:
    """Markers from ``arcnav.gm.body_shape`` (the simulated chain's head and tail modules)."""

    body_shape: Callable
    robot: object
    gait: object

    def markers_body(self, primitive: Primitive, phase_rad: NDArray[np.float64]) -> NDArray[np.float64]:
        shape = self.body_shape(self.robot, self.gait, primitive.a3_deg, primitive.k1, primitive.direction,
                                np.asarray(phase_rad, dtype=float))
        mk = shape["markers"] if isinstance(shape, dict) else shape.markers
        return np.asarray(mk, dtype=float).reshape(-1, 2, 2)


def marker_model_for(library: PrimitiveLibrary, prefer_gm: bool = True) -> MarkerModel:
    """The marker model to measure ``library`` with (like with like).

    The GM chain's markers when ``prefer_gm`` and ``arcnav.gm`` offers
    ``body_shape`` plus a way to rebuild the library's robot and gait
    (``robot_from_dict`` and ``gait_from_dict``) and the library names a GM
    robot; otherwise rigid markers at ``+-body_length_m / 2`` without wobble.
    """
    if prefer_gm and library.gait.get("leg_template", "none") not in ("none", "analytic-arc"):
        try:
            from arcnav import gm  # noqa: PLC0415

            body_shape = gm.body_shape
            robot = library.robot_model
            gait = gm.gait_from_dict(dict(library.gait))
            return _GMMarkers(body_shape, robot, gait)
        except (ImportError, AttributeError, KeyError, TypeError, ValueError):
            pass
    return RigidMarkers.for_length(library.body_length_m)


def model_separation_m(markers: MarkerModel, primitive: Primitive, n: int = 64) -> float:
    """Median head-to-tail distance (m) of ``markers`` over one cycle of ``primitive``."""
    mk = markers.markers_body(primitive, np.linspace(0.0, 2.0 * np.pi, n, endpoint=False))
    return float(np.median(np.hypot(*(mk[:, 0] - mk[:, 1]).T)))


def markers_matching(library: PrimitiveLibrary, separation_m: float, tolerance: float = 0.03
                     ) -> tuple[MarkerModel, str]:
    """The marker model for tracks whose markers are ``separation_m`` apart (``auto``).

    The library's own model (:func:`marker_model_for`) when its head-to-tail
    distance (straight gait) is within ``tolerance`` of the measured one;
    otherwise markers on the body axis at ``+-separation_m / 2``. Returns the
    model and a description for the provenance.
    """
    own = marker_model_for(library)
    if not math.isfinite(separation_m) or separation_m <= 0:
        return own, type(own).__name__.strip("_")
    sel = [p for p in library.primitives if p.direction == FORWARD] or list(library.primitives)
    ref = min(sel, key=lambda p: abs(p.a3_deg))
    sep = model_separation_m(own, ref)
    if abs(separation_m / sep - 1.0) <= tolerance:
        return own, f"{type(own).__name__.strip('_')} (measured marker separation {separation_m:.3f} m, model {sep:.3f} m)"
    h = 0.5 * separation_m
    return RigidMarkers(h, -h), (f"axis:{h:.4f},{-h:.4f} (measured marker separation {separation_m:.3f} m does not "
                                 f"match the library's marker model, {sep:.3f} m)")


def pose_at(poses: NDArray[np.float64], u: NDArray[np.float64]) -> NDArray[np.float64]:
    """Pose at cycle fractions ``u`` in [0, 1] ``(K,)`` of a cycle sampled at ``linspace(0, 1, M)``."""
    P = np.asarray(poses, dtype=float)
    M = len(P)
    x = np.clip(np.asarray(u, dtype=float), 0.0, 1.0) * (M - 1)
    j = np.minimum(np.floor(x).astype(int), M - 2)
    f = x - j
    step = se2.log(se2.relative(P[j], P[j + 1]))
    return se2.compose(P[j], se2.exp(f[:, None] * step))


def arc_displacement(arc_length_m: float, dtheta_rad: float, gamma_rad: float, direction: str) -> NDArray[np.float64]:
    """``[dx, dy, dtheta]`` of one cycle on a circular arc (inverse of ``arc_parameters``).

    The chord is ``s |sin(dtheta/2)| / (|dtheta|/2)`` long and points at
    ``gamma + dtheta / 2`` from the start heading (reversed for backward).
    """
    s = abs(arc_length_m)
    half = 0.5 * abs(dtheta_rad)
    chord = s * (math.sin(half) / half if half > 1e-12 else 1.0)
    a = gamma_rad + 0.5 * dtheta_rad
    sgn = -1.0 if direction == BACKWARD else 1.0
    return np.array([sgn * chord * math.cos(a), sgn * chord * math.sin(a), float(se2.wrap_angle(dtheta_rad))])


def warp_poses(poses: NDArray[np.float64], end_pose: NDArray[np.float64]) -> NDArray[np.float64]:
    """Poses ``(M, 3)`` of a cycle moved to end at ``end_pose``, keeping the wobble.

    ``W(u) = exp(u xi_old)^-1 P(u)``, ``P_new(u) = exp(u xi_new) W(u)`` with
    ``xi = log(end)``: first pose identity, last pose ``end_pose``.
    """
    P = np.asarray(poses, dtype=float)
    u = np.linspace(0.0, 1.0, len(P))[:, None]
    xi_old = se2.log(P[-1])
    xi_new = se2.log(np.asarray(end_pose, dtype=float))
    W = se2.compose(se2.inverse(se2.exp(u * xi_old)), P)
    out = se2.compose(se2.exp(u * xi_new), W)
    out[0] = 0.0
    out[-1] = end_pose
    return out


def primitive_at(library: PrimitiveLibrary, a3_deg: float, k1: float, direction: str) -> Primitive:
    """The library entry at ``a3_deg`` or, between entries, the interpolated cycle.

    Between entries the displacement is the library's linear interpolation and
    the poses are the nearest entry's, warped to it.
    """
    for p in library.select(k1, direction):
        if math.isclose(p.a3_deg, a3_deg, abs_tol=1e-9):
            return p
    d, near = library.interpolate(a3_deg, k1, direction)
    return Primitive.from_displacement(f"{near.id}@{a3_deg:+.3f}", a3_deg, k1, direction,
                                       warp_poses(near.poses, d), sigma=near.sigma)


def primitive_track(primitive: Primitive, t_s: NDArray[np.float64], period_s: float, markers: MarkerModel,
                    start_pose: NDArray[np.float64] | None = None, poses: NDArray[np.float64] | None = None,
                    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Noise-free world body poses and marker positions of repeated cycles.

    Parameters
    ----------
    t_s : (K,) times from the start of the run (s); cycle ``k`` covers ``[k T, (k+1) T)``.
    poses : (M, 3), optional
        Cycle poses to repeat instead of ``primitive.poses`` (a perturbed trial).

    Returns
    -------
    body : (K, 3) world body poses; head, tail : (K, 2) world marker positions (m).
    """
    P = primitive.poses if poses is None else np.asarray(poses, dtype=float)
    T0 = np.zeros(3) if start_pose is None else np.asarray(start_pose, dtype=float)
    t = np.asarray(t_s, dtype=float)
    cyc = t / period_s
    k = np.floor(cyc + 1e-12).astype(int)
    u = np.clip(cyc - k, 0.0, 1.0)
    starts = se2.chain(T0, np.repeat(P[-1][None, :], int(k.max()) + 1 if len(k) else 1, axis=0))
    body = se2.compose(starts[k], pose_at(P, u))
    uu, inv = np.unique(np.round(u, 12), return_inverse=True)  # cycles repeat: one marker shape per phase
    mk = markers.markers_body(primitive, 2.0 * np.pi * uu)[inv.reshape(-1)]
    head = se2.apply(body, mk[:, 0])
    tail = se2.apply(body, mk[:, 1])
    return body, head, tail


def primitive_trial(primitive: Primitive, period_s: float, markers: MarkerModel, n_cycles: int = 3,
                    frames_per_cycle: int = 60, trial_id: str | None = None) -> Trial:
    """A noise-free :class:`Trial` of ``n_cycles`` cycles of ``primitive`` from the origin."""
    t = np.linspace(0.0, n_cycles * period_s, n_cycles * frames_per_cycle + 1)
    _, head, tail = primitive_track(primitive, t, period_s, markers)
    return Trial(trial_id or primitive.id, primitive.a3_deg, primitive.k1, primitive.direction, t, head, tail,
                 extra={"source": "noise-free"})


@dataclass(frozen=True)
class TrackNoise:
    """Camera imperfections of synthetic tracks.

    marker_sigma_m : Gaussian noise per marker coordinate (m).
    drop_frame_prob : a frame (row) missing entirely.
    miss_marker_prob : one marker missing in a frame (empty cells).
    lost_stretch_prob, lost_stretch_cycles : per trial, the chance that one marker is lost
        for a contiguous stretch of that many cycles.
    outlier_prob, outlier_m : a marker mis-tracked by about ``outlier_m`` in a random direction.
    fps : frames per second; time_jitter_s : Gaussian jitter of frame times (s).
    """

    marker_sigma_m: float = 0.002
    drop_frame_prob: float = 0.03
    miss_marker_prob: float = 0.02
    lost_stretch_prob: float = 0.3
    lost_stretch_cycles: float = 0.3
    outlier_prob: float = 0.005
    outlier_m: float = 0.15
    fps: float = 30.0
    time_jitter_s: float = 0.0

    @classmethod
    def none(cls, fps: float = 30.0) -> TrackNoise:
        return cls(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, fps, 0.0)


@dataclass(frozen=True)
class TrialSpread:
    """Trial-to-trial spread of one cycle (each trial repeats its own perturbed cycle).

    dtheta_rad : std of the heading change per cycle; arc_length_rel : relative std of the
    arc length; gamma_rad : std of gamma; wobble_m : lateral marker wobble amplitude (m);
    n_cycles : cycles per trial.
    """

    dtheta_rad: float = math.radians(1.0)
    arc_length_rel: float = 0.03
    gamma_rad: float = math.radians(0.3)
    wobble_m: float = 0.02
    n_cycles: int = 3


def synthetic_comment(library_name: str, seed: int | None, noise: TrackNoise, spread: TrialSpread) -> list[str]:
    """The ``#`` header lines that label a synthetic tracks file."""
    return [
        f"SYNTHETIC marker tracks generated by arcnav from the primitive library {library_name!r} (seed {seed});",
        "not measurements of a robot.",
        f"noise: {noise}",
        f"spread: {spread}",
    ]


def synthetic_trials(
    library: PrimitiveLibrary,
    a3_deg: Sequence[float],
    rng: np.random.Generator,
    k1: float = 0.0,
    direction: str = FORWARD,
    n_trials: int = 5,
    noise: TrackNoise = TrackNoise(),
    spread: TrialSpread = TrialSpread(),
    markers: MarkerModel | None = None,
    period_s: float | None = None,
) -> tuple[Trial, ...]:
    """Synthetic overhead-camera trials of ``library`` (labelled ``source = synthetic:<name>``).

    Each trial: a random start pose in a 4 m square; its own cycle (the
    library's cycle at that A3 with heading change, arc length and gamma
    perturbed by ``spread``, poses warped to keep the wobble), repeated
    ``spread.n_cycles`` times; markers from ``markers`` (default: rigid at
    ``+-L/2`` with ``spread.wobble_m`` lateral wobble); then ``noise``.
    Deterministic given ``rng``.
    """
    T = library.period_s if period_s is None else float(period_s)
    mk = markers if markers is not None else RigidMarkers.for_length(library.body_length_m, spread.wobble_m,
                                                                      tail_phase_rad=math.pi + 0.6)
    label = f"synthetic:{library.robot_name or 'library'}"
    out: list[Trial] = []
    for a in a3_deg:
        base = primitive_at(library, float(a), k1, direction)
        for i in range(n_trials):
            dth = base.dtheta_rad + spread.dtheta_rad * rng.standard_normal()
            s = base.arc_length_m * (1.0 + spread.arc_length_rel * rng.standard_normal())
            g = base.gamma_rad + spread.gamma_rad * rng.standard_normal()
            end = arc_displacement(s, dth, g, direction)
            poses = warp_poses(base.poses, end)
            n_f = int(round(spread.n_cycles * T * noise.fps))
            t = np.arange(n_f + 1) / noise.fps
            if noise.time_jitter_s > 0:
                t = np.sort(t + noise.time_jitter_s * rng.standard_normal(len(t)))
                t[0] = 0.0
            start = np.array([rng.uniform(-2, 2), rng.uniform(-2, 2), rng.uniform(-np.pi, np.pi)])
            _, head, tail = primitive_track(base, t, T, mk, start_pose=start, poses=poses)
            head = head + noise.marker_sigma_m * rng.standard_normal(head.shape)
            tail = tail + noise.marker_sigma_m * rng.standard_normal(tail.shape)
            for arr in (head, tail):
                out_m = rng.random(len(t)) < noise.outlier_prob
                ang = rng.uniform(0, 2 * np.pi, out_m.sum())
                arr[out_m] += noise.outlier_m * np.column_stack([np.cos(ang), np.sin(ang)])
                arr[rng.random(len(t)) < noise.miss_marker_prob] = np.nan
            if rng.random() < noise.lost_stretch_prob:
                n_lost = int(noise.lost_stretch_cycles * T * noise.fps)
                j0 = int(rng.integers(0, max(1, len(t) - n_lost)))
                (head if rng.random() < 0.5 else tail)[j0:j0 + n_lost] = np.nan
            keep = rng.random(len(t)) >= noise.drop_frame_prob
            keep[0] = keep[-1] = True
            out.append(Trial(f"a{float(a):+g}_k{k1:g}_{direction[0]}_{i + 1}", float(a), k1, direction,
                             t[keep], head[keep], tail[keep], extra={"source": label}))
    return tuple(out)
