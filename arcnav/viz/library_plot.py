"""Matplotlib figure of a primitive library (like the seed paper's Fig. 6).

Four panels against A3: heading change per cycle, curvature ``1/r``, gamma, and
arc length per cycle; one line per ``(k1, direction)``.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from arcnav.primitives.library import PrimitiveLibrary

__all__ = ["plot_library"]


def plot_library(lib: PrimitiveLibrary, out: str | Path, title: str = "") -> Path:
    """Write the four-panel PNG of ``lib`` to ``out``; returns the path."""
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    fig, axes = plt.subplots(2, 2, figsize=(9, 6.5), sharex=True)
    bl = lib.body_length_m
    styles = {"forward": "-", "backward": "--"}
    for k1 in lib.k1_values():
        for d in lib.directions():
            sel = lib.select(k1, d)
            a3 = np.array([p.a3_deg for p in sel])
            dth = np.degrees([p.dtheta_rad for p in sel])
            curv = np.array([p.curvature_per_m for p in sel])
            gam = np.degrees([p.gamma_rad for p in sel])
            arc = np.array([p.arc_length_m for p in sel]) / bl
            lab = f"k1={k1:g} {d}"
            axes[0, 0].plot(a3, dth, styles[d], marker=".", ms=3, label=lab)
            axes[0, 1].plot(a3, curv * bl, styles[d], marker=".", ms=3, label=lab)
            axes[1, 0].plot(a3, gam, styles[d], marker=".", ms=3, label=lab)
            axes[1, 1].plot(a3, arc, styles[d], marker=".", ms=3, label=lab)
    axes[0, 0].set_ylabel("heading change per cycle (deg)")
    axes[0, 1].set_ylabel("signed curvature (1/BL)")
    axes[1, 0].set_ylabel("gamma (deg)")
    axes[1, 1].set_ylabel("arc length per cycle (BL)")
    for ax in axes[1]:
        ax.set_xlabel("A3 (deg)")
    for ax in axes.flat:
        ax.grid(True, alpha=0.3)
        ax.axvline(0, color="k", lw=0.5)
    axes[0, 0].legend(fontsize=7)
    prov = lib.provenance
    fig.suptitle(f"{title or lib.robot_name}  [{prov.get('source')}, "
                 f"{lib.gait.get('turning_formula', lib.gait.get('turning_profile'))}, {lib.gait.get('leg_template')}]",
                 fontsize=9)
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=90)
    plt.close(fig)
    return out
