"""The calibration figure (like the seed paper's Fig. 6): simulation, measurements, calibrated curve.

Four panels against A3: heading change per cycle, curvature 1/r, arc length
per cycle and gamma. Curves are the simulated and calibrated libraries
*measured like the robot* (noise-free marker tracks through the same circle
fit), so they are comparable with the measured points (mean +- 1 standard
deviation over trials). For the paper-statement default, the statements are
drawn instead of points (20 +- 1.4 deg at A3 = 20 deg, the +-4 deg gamma band,
the 10 deg knee).
"""
from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from arcnav.primitives.calibration import CalibrationResult, measure_library
from arcnav.primitives.library import PrimitiveLibrary
from arcnav.primitives.synthetic_tracks import marker_model_for

__all__ = ["plot_calibration"]


def _curves(lib: PrimitiveLibrary, k1: float, direction: str, markers) -> dict[str, np.ndarray]:
    sel = lib.select(k1, direction)
    got = measure_library(lib, markers, primitives=sel)
    a3 = np.array([p.a3_deg for p in sel])
    ms = [got[p.id] for p in sel]
    return {"a3": a3,
            "dtheta": np.degrees([m.dtheta_rad for m in ms]),
            "curv": np.array([m.curvature_per_m for m in ms]),
            "arc": np.array([m.arc_length_m for m in ms]),
            "gamma": np.degrees([m.gamma_rad for m in ms])}


def plot_calibration(result: CalibrationResult, sim: PrimitiveLibrary, path: str | Path, title: str = "",
                     settings: Sequence[tuple[float, str]] | None = None, paper: bool = False,
                     markers=None) -> Path:
    """Write the calibration figure to ``path`` (PNG) and return it (``markers``: as the calibration used)."""
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    cal = result.library
    mk = markers if markers is not None else marker_model_for(sim)
    if settings is None:
        settings = sorted({(m.k1, m.direction) for m in result.measurements}) or [(0.0, "forward")]
    fig, axes = plt.subplots(2, 2, figsize=(11, 8), constrained_layout=True)
    ax_d, ax_k, ax_s, ax_g = axes.ravel()
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, (k1, d) in enumerate(settings):
        c = colors[i % len(colors)]
        tag = f"k1={k1:g} {d}"
        if not sim.select(k1, d):
            continue
        s = _curves(sim, k1, d, mk)
        q = _curves(cal, k1, d, mk)
        for ax, key in ((ax_d, "dtheta"), (ax_k, "curv"), (ax_s, "arc"), (ax_g, "gamma")):
            ax.plot(s["a3"], s[key], "--", color=c, alpha=0.8, label=f"simulation {tag}")
            ax.plot(q["a3"], q[key], "-", color=c, lw=2, label=f"calibrated {tag}")
        ms = [m for m in result.measurements if m.k1 == k1 and m.direction == d]
        if ms:
            a = np.array([m.a3_deg for m in ms])
            kw = dict(fmt="o", color=c, capsize=3, label=f"measured {tag} (mean +- 1 sd)")
            ax_d.errorbar(a, np.degrees([m.dtheta_rad for m in ms]), yerr=np.degrees([m.dtheta_std_rad for m in ms]), **kw)
            ax_k.errorbar(a, [m.curvature_per_m for m in ms], yerr=[m.curvature_std_per_m for m in ms], **kw)
            ax_s.errorbar(a, [m.arc_length_m for m in ms], yerr=[m.arc_length_std_m for m in ms], **kw)
            ax_g.errorbar(a, np.degrees([m.gamma_rad for m in ms]), yerr=np.degrees([m.gamma_std_rad for m in ms]), **kw)
    if paper:
        ax_d.errorbar([20.0], [20.0], yerr=[1.4], fmt="s", color="k", capsize=4,
                      label="paper: 20 +- 1.4 deg/cycle at A3 = 20 deg")
        ax_g.axhspan(-4.0, 4.0, color="0.85", zorder=0, label="paper: |gamma| < 4 deg")
        for ax in (ax_d, ax_s):
            ax.axvline(10.0, color="0.5", ls=":", lw=1, label="paper: knee at 10 deg")
    ax_d.set_ylabel("heading change per cycle (deg)")
    ax_k.set_ylabel("curvature 1/r (1/m)")
    ax_s.set_ylabel("arc length per cycle (m)")
    ax_g.set_ylabel("gamma (deg)")
    for ax, lab in zip(axes.ravel(), "ABCD", strict=True):
        ax.set_xlabel("A3 (deg)")
        ax.grid(alpha=0.3)
        ax.set_title(lab, loc="left", fontweight="bold")
    ax_d.legend(fontsize=7)
    ax_g.legend(fontsize=7)
    fig.suptitle(title or "calibration: simulation vs measurements vs calibrated library")
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out

