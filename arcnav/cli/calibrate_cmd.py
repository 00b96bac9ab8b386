"""`arcnav calibrate`, `arcnav calibrate-paper`, `arcnav synth-tracks`.

* ``arcnav calibrate TRACKS.csv --library SIM.json --out CAL.json [--report R.json]
  [--period-s S] [--plot PNG] [--model pchip|tanh|linear] [--physical]``:
  measure overhead-camera marker tracks, fit the monotone odd correction of
  the simulated library to them, write the calibrated library and a report.
* ``arcnav calibrate-paper [--library SIM.json] [--out CAL.json] [--report R.json]
  [--plot PNG] [--saturation-slope-ratio RHO] [--sigma-deg 1.4] [--gamma-bound-deg 4]``:
  the shipped default, fitted to the seed paper's published statements.
* ``arcnav synth-tracks --library LIB.json --out TRACKS.csv [...]``: SYNTHETIC
  tracks of a known library (labelled as such), for tests and for trying the tool.

See docs/calibration.md.
"""
from __future__ import annotations

import datetime as _dt
import hashlib
import json
import logging
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import typer

from arcnav.cli.args import check_outputs, parse_floats
from arcnav.errors import InputError
from arcnav.primitives.control import DIRECTIONS, FORWARD
from arcnav.textio import atomic_output, atomic_write_text

log = logging.getLogger(__name__)

FORMAT = "arcnav.calibration"
VERSION = 1


def _sim_library_path(library: Path | None) -> Path:
    from arcnav.primitives.library import default_library_path  # noqa: PLC0415

    return library if library is not None else default_library_path(calibrated=False)


def _display_path(p: Path) -> str:
    """``p`` relative to the repository root when it is inside it (shipped files stay portable)."""
    root = Path(__file__).resolve().parents[2]
    try:
        return str(Path(p).resolve().relative_to(root))
    except ValueError:
        return str(p)


def _jsonable(obj: Any) -> Any:
    import numpy as np  # noqa: PLC0415
    if isinstance(obj, Mapping):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def _write_json(path: Path, data: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, json.dumps(_jsonable(data), indent=1) + "\n")


def _progress():
    """A transient rich progress bar on stderr (silent when stderr is not a terminal)."""
    import sys  # noqa: PLC0415

    from rich.console import Console  # noqa: PLC0415
    from rich.progress import Progress  # noqa: PLC0415

    return Progress(console=Console(stderr=True), transient=True, disable=not sys.stderr.isatty())


def _marker_model(spec: str, sim):
    """``--markers``: auto | gm | axis | axis:HEAD_X_M,TAIL_X_M."""
    from arcnav.primitives.synthetic_tracks import RigidMarkers, marker_model_for  # noqa: PLC0415

    spec = spec.strip().lower()
    if spec == "auto":
        return marker_model_for(sim)
    if spec == "gm":
        mk = marker_model_for(sim)
        if isinstance(mk, RigidMarkers):
            raise InputError("--markers", "gm needs a library simulated by arcnav.gm (robot and gait sections)")
        return mk
    if spec == "axis":
        return RigidMarkers.for_length(sim.body_length_m)
    if spec.startswith("axis:"):
        vals = parse_floats(spec[5:], "--markers")
        if len(vals) != 2 or not vals[0] > vals[1]:
            raise InputError("--markers", f"axis:HEAD_X_M,TAIL_X_M needs two numbers, head ahead of tail, got {spec!r}")
        return RigidMarkers(vals[0], vals[1])
    raise InputError("--markers", f"expected auto, gm, axis or axis:HEAD_X_M,TAIL_X_M, got {spec!r}")


def register(app: typer.Typer) -> None:
    """Add ``calibrate``, ``calibrate-paper`` and ``synth-tracks`` to ``app``."""

    @app.command("calibrate")
    def calibrate_cmd(
        tracks: Path = typer.Argument(..., help="Marker tracks CSV (trial, a3_deg, k1, t_s, head_x_m, head_y_m, tail_x_m, tail_y_m)."),
        library: Path | None = typer.Option(None, "--library", "-l",
            help="Simulated library to calibrate (default: the shipped gm-sim library)."),
        out: Path = typer.Option(..., "--out", "-o", help="Calibrated library to write."),
        report: Path | None = typer.Option(None, "--report", help="Calibration report JSON to write."),
        period_s: float | None = typer.Option(None, "--period-s", help="Gait period in seconds (default: the library's gait.period_s)."),
        plot: Path | None = typer.Option(None, "--plot", help="Write the Fig. 6-like PNG here."),
        model: str = typer.Option("pchip", "--model", help="Correction model: pchip (isotonic, default), tanh or linear."),
        physical: bool = typer.Option(False, "--physical", help="Also fit the GM model's gait parameters (slow)."),
        markers: str = typer.Option("auto", "--markers", help="Where the camera markers are, to measure the simulation the same way: "
                                    "auto (the library's marker model if its head-tail distance matches the tracks' within 3 %, "
                                    "else the body axis at +-half the measured distance), gm, axis (+-L/2 on the body axis) "
                                    "or axis:HEAD_X_M,TAIL_X_M (body frame)."),
    ) -> None:
        """Calibrate a simulated primitive library to overhead-camera marker tracks."""
        import numpy as np  # noqa: PLC0415

        from arcnav.primitives.calibration import MODELS, calibrate_library, physical_fit  # noqa: PLC0415
        from arcnav.primitives.library import load_library, save_library  # noqa: PLC0415
        from arcnav.primitives.measure import MeasureOptions, aggregate, measure_trials  # noqa: PLC0415
        from arcnav.primitives.tracks import read_tracks  # noqa: PLC0415

        if model not in MODELS:
            raise InputError("--model", f"must be one of {', '.join(MODELS)}, got {model!r}")
        check_outputs((("--out", out), ("--report", report), ("--plot", plot)))
        if period_s is not None and not (math.isfinite(period_s) and period_s > 0):
            raise InputError("--period-s", f"must be a positive number of seconds, got {period_s}")
        lib_path = _sim_library_path(library)
        sim = load_library(lib_path)
        trials = read_tracks(tracks)
        if markers.strip().lower() == "auto":
            from arcnav.primitives.measure import marker_separation_m  # noqa: PLC0415
            from arcnav.primitives.synthetic_tracks import markers_matching  # noqa: PLC0415

            mk, marker_desc = markers_matching(sim, marker_separation_m(trials))
            if marker_desc.startswith("axis"):
                log.warning("%s: %s; measuring the simulation with axis markers (see --markers)", tracks, marker_desc)
        else:
            mk, marker_desc = _marker_model(markers, sim), markers
        T = sim.period_s if period_s is None else float(period_s)
        with _progress() as bar:
            task = bar.add_task("measuring trials", total=len(trials) + 2)
            tm: list[Any] = []
            for tr in trials:
                tm.extend(measure_trials([tr], MeasureOptions(period_s=T)))
                bar.advance(task)
            meas = aggregate(tm)
            est = [float(f.split(":")[1].rstrip("s")) for m in tm for f in m.flags if f.startswith("period_mismatch")]
            if len(est) * 2 >= max(1, sum(m.usable for m in tm)):
                log.warning("%s: %d trial(s) wobble with a period of about %.3g s, not the --period-s %.3g s",
                            tracks, len(est), float(np.median(est)), T)
            if not meas:
                reasons = sorted({f for m in tm for f in m.flags if f.startswith("too_short")})
                raise InputError(tracks, f"no usable trial among {len(tm)} ({'; '.join(reasons[:3]) or 'all rejected'})")
            bar.update(task, description="fitting the correction")
            digest = hashlib.sha256(tracks.read_bytes()).hexdigest()
            prov = {
                "source": "calibrated",
                "created": _dt.datetime.now(_dt.UTC).date().isoformat(),
                "tool": "arcnav 0.1 calibrate",
                "fitted_to": {
                    "tracks": str(tracks), "sha256": digest, "period_s": T,
                    "n_trials_total": len(tm), "n_trials_used": int(sum(m.usable for m in tm)),
                    "settings": [{"a3_deg": m.a3_deg, "k1": m.k1, "direction": m.direction, "n_trials": m.n_trials}
                                 for m in meas],
                    "synthetic": any(str(t.extra.get("source", "")).startswith("synthetic") for t in trials),
                },
                "simulated_library": {"path": _display_path(lib_path), "provenance": dict(sim.provenance)},
                "measurement_method": "paper Sec. IV: bulk = marker midpoint, heading = tail->head, circle fit "
                                      "(Taubin + soft-L1) per trial; simulated library measured the same way "
                                      "(docs/calibration.md)",
            }
            prov["marker_model"] = marker_desc
            res = calibrate_library(sim, meas, prov, model=model, period_s=T, source=str(tracks), markers=mk)
            bar.advance(task)
            fit = res.fit_dict()
            cal = res.library.with_primitives(res.library.primitives, provenance={
                **prov, "correction_model": model, "residual_summary": fit["residual_summary"]})
            physical_out = None
            if physical:
                bar.update(task, description="physical fit (GM grid search)")
                sub = bar.add_task("physical fit", total=1)
                try:
                    physical_out = physical_fit(sim, res.measurements, plain=res, markers=mk,
                                                progress=lambda d, n: bar.update(sub, completed=d, total=n))
                except InputError as exc:   # the core names what is wrong; the CLI names the file or flag
                    where = {"library": str(lib_path), "measurements": str(tracks)}.get(exc.source or "", exc.source)
                    raise InputError(where, f"--physical: {exc.message}") from None
                fit["physical"] = physical_out
            bar.advance(task)
        save_library(cal, out)
        if report is not None:
            _write_json(report, {
                "format": FORMAT, "version": VERSION, "tracks": str(tracks), "library": str(lib_path),
                "calibrated_library": str(out), "period_s": T,
                "measurements": [m.to_dict() for m in meas],
                "trials": [m.to_dict() for m in tm],
                "fit": fit,
            })
        if plot is not None:
            from arcnav.viz.calibration_plot import plot_calibration  # noqa: PLC0415

            with atomic_output(plot, f"--plot {plot}") as tmp:
                plot_calibration(res, sim, tmp, title=f"calibration of {lib_path.name} to {tracks.name}", markers=mk)
        s = fit["residual_summary"]
        n_bad = sum(not m.usable for m in tm)
        msg = (f"wrote {out}: {len(cal)} primitives calibrated to {len(meas)} settings "
               f"({sum(m.n_trials for m in meas)} trials used, {n_bad} flagged unusable); "
               f"rms residual dtheta {math.degrees(s['rms_dtheta_rad'] or 0):.2f} deg/cycle")
        if physical_out is not None:
            msg += f"; physical fit explains better: {physical_out.get('explains_better_than_correction')}"
        typer.echo(msg)

    @app.command("calibrate-paper")
    def calibrate_paper_cmd(
        library: Path | None = typer.Option(None, "--library", "-l",
            help="Simulated library (default: primitives/robophysical.gm-sim.json)."),
        out: Path | None = typer.Option(None, "--out", "-o", help="Calibrated library to write (default: beside the simulated one, "
                                           "NAME.gm-sim.json -> NAME.calibrated.json, i.e. the planner's default)."),
        report: Path | None = typer.Option(None, "--report", help="Report JSON to write."),
        plot: Path | None = typer.Option(None, "--plot", help="Write the Fig. 6-like PNG here."),
        rho: float = typer.Option(0.5, "--saturation-slope-ratio",
            help="Slope of dtheta(A3) at 20 deg relative to its slope below 10 deg (0..1; not given by the paper)."),
        sigma_deg: float = typer.Option(1.4, "--sigma-deg", help="One-cycle heading sigma (deg) at every A3."),
        gamma_bound_deg: float = typer.Option(4.0, "--gamma-bound-deg", help="|gamma| bound (deg)."),
    ) -> None:
        """Build the calibrated default library from the seed paper's published statements."""
        from arcnav.primitives.calibration import paper_default_library  # noqa: PLC0415
        from arcnav.primitives.library import load_library, save_library  # noqa: PLC0415

        if not (0.0 <= rho < 1.0):
            raise InputError("--saturation-slope-ratio", f"must be in [0, 1) (1 contradicts the paper's arc-length decay), got {rho}")
        if not (sigma_deg >= 0 and gamma_bound_deg >= 0):
            raise InputError("--sigma-deg", "sigma and gamma bound must be non-negative")
        check_outputs((("--out", out), ("--report", report), ("--plot", plot)))
        lib_path = _sim_library_path(library)
        sim = load_library(lib_path)
        if out is None:
            stem = lib_path.name[: -len(".gm-sim.json")] if lib_path.name.endswith(".gm-sim.json") else lib_path.stem
            out = lib_path.with_name(f"{stem}.calibrated.json")
        with _progress() as bar:
            bar.add_task("fitting the paper's statements", total=None)
            res = paper_default_library(sim, rho=rho, sigma_dtheta_deg=sigma_deg, gamma_bound_deg=gamma_bound_deg,
                                        sim_source=_display_path(lib_path))
        prov = dict(res.library.provenance)
        prov["simulated_library"] = {**dict(prov["simulated_library"]),
                                     "sha256": hashlib.sha256(lib_path.read_bytes()).hexdigest()}
        save_library(res.library.with_primitives(res.library.primitives, provenance=prov), out)
        if report is not None:
            _write_json(report, {
                "format": FORMAT, "version": VERSION, "tracks": None, "library": str(lib_path),
                "calibrated_library": str(out), "period_s": sim.period_s,
                "measurements": [],
                "statements": res.library.provenance["statements"],
                "fit": {"model": "paper-constraints", "correction": res.correction.to_dict(),
                        "checks": dict(res.checks),
                        "simulated": [m.to_dict() for m in res.sim_at_measured],
                        "calibrated": [m.to_dict() for m in res.cal_at_measured]},
            })
        if plot is not None:
            from arcnav.viz.calibration_plot import plot_calibration  # noqa: PLC0415

            with atomic_output(plot, f"--plot {plot}") as tmp:
                plot_calibration(res, sim, tmp, title=f"paper-statement calibration of {lib_path.name}",
                                 settings=[(0.0, FORWARD)], paper=True)
        chk = res.checks.get("paper", {})
        typer.echo(f"wrote {out}: {len(res.library)} primitives fitted to the paper's statements; "
                   f"dtheta(20 deg) = {chk.get('dtheta_at_20deg_deg') or float('nan'):.2f} deg/cycle, "
                   f"max |gamma| = {chk.get('max_abs_gamma_deg', float('nan')):.2f} deg")

    @app.command("synth-tracks")
    def synth_tracks_cmd(
        library: Path | None = typer.Option(None, "--library", "-l",
            help="Known library to generate from (default: the planner's default library)."),
        out: Path = typer.Option(..., "--out", "-o", help="Tracks CSV to write (labelled synthetic)."),
        a3: str = typer.Option("0,5,10,15,20", "--a3", help="Comma-separated A3 values (deg)."),
        k1: float = typer.Option(0.0, "--k1", help="k1 of the trials."),
        direction: str = typer.Option("forward", "--direction", help="forward or backward."),
        trials: int = typer.Option(5, "--trials", help="Trials per A3."),
        cycles: int = typer.Option(3, "--cycles", help="Gait cycles per trial."),
        seed: int = typer.Option(0, "--seed", help="Random seed."),
        fps: float = typer.Option(30.0, "--fps", help="Camera frames per second."),
        noise_m: float = typer.Option(0.002, "--noise-m", help="Marker noise (m, per coordinate)."),
        wobble_m: float = typer.Option(0.02, "--wobble-m", help="Lateral marker wobble at the gait frequency (m)."),
        spread_deg: float = typer.Option(1.0, "--spread-deg", help="Trial-to-trial sigma of dtheta per cycle (deg)."),
        clean: bool = typer.Option(False, "--clean", help="No dropouts, lost markers or outliers."),
        markers: str = typer.Option("auto", "--markers", help="Marker model: auto (the GM chain's markers for a GM library, "
                                    "else axis), gm, axis or axis:HEAD_X_M,TAIL_X_M; axis markers get --wobble-m."),
    ) -> None:
        """Write SYNTHETIC marker tracks of a known library (for tests and trials of the tool)."""
        import numpy as np  # noqa: PLC0415

        from arcnav.primitives.library import default_library_path, load_library  # noqa: PLC0415
        from arcnav.primitives.synthetic_tracks import (  # noqa: PLC0415
            TrackNoise,
            TrialSpread,
            synthetic_comment,
            synthetic_trials,
        )
        from arcnav.primitives.tracks import write_tracks  # noqa: PLC0415

        if direction not in DIRECTIONS:
            raise InputError("--direction", f"must be forward or backward, got {direction!r}")
        if trials < 1 or cycles < 1 or not (fps > 0 and math.isfinite(fps)):
            raise InputError("--trials", "need --trials >= 1, --cycles >= 1 and --fps > 0")
        check_outputs((("--out", out),))
        lib_path = library if library is not None else default_library_path()
        lib = load_library(lib_path)
        a3s = parse_floats(a3, "--a3")
        sel = lib.select(k1, direction)
        if not sel:
            raise InputError(lib_path, f"has no primitives with k1={k1:g}, {direction}")
        lo, hi = sel[0].a3_deg, sel[-1].a3_deg
        if any(a < lo - 1e-9 or a > hi + 1e-9 for a in a3s):
            raise InputError("--a3", f"values must lie in the library's range [{lo:g}, {hi:g}]")
        noise = TrackNoise(marker_sigma_m=noise_m, fps=fps)
        if clean:
            noise = TrackNoise(marker_sigma_m=noise_m, drop_frame_prob=0, miss_marker_prob=0, lost_stretch_prob=0,
                               outlier_prob=0, fps=fps)
        spread = TrialSpread(dtheta_rad=math.radians(spread_deg), wobble_m=wobble_m, n_cycles=cycles)
        from arcnav.primitives.synthetic_tracks import RigidMarkers  # noqa: PLC0415

        mk = _marker_model(markers, lib)
        if isinstance(mk, RigidMarkers):
            mk = RigidMarkers(mk.head_x_m, mk.tail_x_m, wobble_m, wobble_m, 0.0, math.pi + 0.6)
        tr = synthetic_trials(lib, a3s, np.random.default_rng(seed), k1=k1, direction=direction, n_trials=trials,
                              noise=noise, spread=spread, markers=mk)
        write_tracks(tr, out, comments=synthetic_comment(str(lib_path), seed, noise, spread), extra_columns=["source"])
        typer.echo(f"wrote {out}: {len(tr)} SYNTHETIC trials of {lib_path} ({sum(t.n_frames for t in tr)} frames)")
