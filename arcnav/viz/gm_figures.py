"""Matplotlib figures of the gait analysis (``arcnav gm analyze``)."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from arcnav.gm.analysis import AnalysisResult

__all__ = ["write_figures"]


def _plt():
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    return plt


def _cells(nodes: np.ndarray, periodic: bool) -> np.ndarray:
    """Cell edges around nodes (for pcolormesh)."""
    mid = 0.5 * (nodes[1:] + nodes[:-1])
    if periodic:
        d = nodes[1] - nodes[0]
        return np.concatenate([[nodes[0] - d / 2], mid, [nodes[-1] + d / 2]])
    return np.concatenate([[nodes[0] - (mid[0] - nodes[0])], mid, [nodes[-1] + (nodes[-1] - mid[-1])]])


def _clim(H: np.ndarray) -> float:
    return float(np.percentile(np.abs(H), 97)) or 1.0


def fig_cylinder(res: AnalysisResult, out: Path) -> Path:
    plt = _plt()
    fig, axes = plt.subplots(1, 3, figsize=(13, 4.2), sharey=True)
    chosen = res.gait.turning_profile
    a = math.radians(20.0)
    for ax, (k1, (conn, H)) in zip(axes, sorted(res.cylinders.items()), strict=True):
        # H lives on cells between phi nodes (periodic) and w3 nodes
        phi_edges = np.concatenate([conn.phi_rad, [conn.phi_rad[0] + 2 * np.pi]])
        vmax = _clim(H)
        m = ax.pcolormesh(np.degrees(phi_edges), np.degrees(conn.w3_rad), H.T, cmap="RdBu_r", vmin=-vmax, vmax=vmax,
                          shading="flat")
        ph = np.linspace(0, 2 * np.pi, 361)
        ax.plot(np.degrees(ph), np.degrees(a * chosen.value(ph) / chosen.peak()), "k-", lw=1.8,
                label="chosen, A3 = 20")
        ax.plot(np.degrees(ph), np.degrees(a * np.sin(ph)), "k--", lw=1.2, label="A3 sin(phi)")
        ax.plot(np.degrees(ph), np.degrees(a * np.sin(ph + np.pi)), "k:", lw=1.2, label="A3 sin(phi + pi)")
        ax.axhline(0, color="0.3", lw=0.6)
        ax.set_title(f"k1 = {k1:g}")
        ax.set_xlabel("phi (deg, body-wave phase)")
        fig.colorbar(m, ax=ax, fraction=0.046, pad=0.02, label="H (rad/rad^2)")
    axes[0].set_ylabel("w3 (deg)")
    axes[0].legend(fontsize=7, loc="lower left")
    fig.suptitle(f"{res.robot.name}: rotational height function on the (phi, w3) cylinder, {res.gait.leg_template} legs "
                 "(colour clipped at the 97th percentile: contact switches make ridges)", fontsize=9)
    fig.tight_layout()
    fig.savefig(out, dpi=80)
    plt.close(fig)
    return out


def fig_plane(res: AnalysisResult, out: Path) -> Path:
    plt = _plt()
    conn, H = res.plane
    fig, ax = plt.subplots(figsize=(5.6, 4.8))
    vmax = _clim(H)
    m = ax.pcolormesh(np.degrees(conn.w1_rad), np.degrees(conn.w2_rad), H.T, cmap="RdBu_r", vmin=-vmax, vmax=vmax,
                      shading="flat")
    ph = np.linspace(0, 2 * np.pi, 361)
    a = res.gait.amplitude_rad
    ax.plot(np.degrees(a * np.cos(ph)), np.degrees(a * np.sin(ph)), "k--", lw=1.2, label="centred circle")
    i, j = np.unravel_index(np.argmax(np.abs(res.offset_disp[-1:, :, 2])), res.offset_disp[-1:, :, 2].shape)
    o = math.radians(res.offsets_deg[-1])
    b = res.offset_dirs_rad[j]
    ax.plot(np.degrees(a * np.cos(ph) + o * math.cos(b)), np.degrees(a * np.sin(ph) + o * math.sin(b)), "k-", lw=1.6,
            label=f"best offset ({res.offsets_deg[-1]:g} deg): "
                  f"{math.degrees(res.offset_disp[-1, j, 2]):+.1f} deg/cycle")
    ax.set_aspect("equal")
    ax.set_xlabel("w1 (deg)")
    ax.set_ylabel("w2 (deg)")
    ax.legend(fontsize=7, loc="lower left")
    fig.colorbar(m, ax=ax, label="H (rad/rad^2)")
    ax.set_title(f"two-wave height function ({res.gait.leg_template} legs)", fontsize=9)
    fig.tight_layout()
    fig.savefig(out, dpi=80)
    plt.close(fig)
    return out


def fig_turning(res: AnalysisResult, out: Path) -> Path:
    plt = _plt()
    templates = sorted({t for t, _ in res.table})
    fig, axes = plt.subplots(1, len(templates), figsize=(6 * len(templates), 4.3), squeeze=False)
    for ax, t in zip(axes[0], templates, strict=True):
        disp = res.table[(t, 0.0)]
        for name, d in zip(res.profile_names, disp, strict=True):
            style = "k-" if name.startswith("chosen") else "-"
            ax.plot(res.a3_deg, np.degrees(d[:, 2]), style, marker=".", lw=2 if name.startswith("chosen") else 1,
                    label=name)
        ax.axhline(0, color="0.3", lw=0.6)
        ax.set_title(f"{t} legs, k1 = 0 (A3 bounds |w3|)", fontsize=9)
        ax.set_xlabel("A3 (deg)")
        ax.set_ylabel("heading change per cycle (deg)")
        ax.grid(True, alpha=0.3)
    axes[0, 0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out, dpi=80)
    plt.close(fig)
    return out


def fig_offset_and_delta(res: AnalysisResult, out: Path) -> Path:
    plt = _plt()
    fig, (a1, a2, a3) = plt.subplots(1, 3, figsize=(15, 4.2))
    for o, d in zip(res.offsets_deg, res.offset_disp, strict=True):
        a1.plot(np.degrees(res.offset_dirs_rad), np.degrees(d[:, 2]), marker=".", label=f"offset {o:g} deg")
    a1.set_xlabel("offset direction in (w1, w2) (deg)")
    a1.set_ylabel("heading change per cycle (deg)")
    a1.set_title("two-wave circle with an offset centre", fontsize=9)
    a1.legend(fontsize=7)
    a1.grid(True, alpha=0.3)
    bl = res.robot.body_length_m
    a2.plot(res.deltas_deg, np.hypot(res.delta_disp[:, 0, 0], res.delta_disp[:, 0, 1]) / bl, "b-",
            label="straight gait distance (BL/cycle)")
    a2b = a2.twinx()
    a2b.plot(res.deltas_deg, np.degrees(res.delta_disp[:, 1, 2]), "r-", label="chosen gait, A3 = 20: dtheta")
    a2.axvline(math.degrees(res.gait.body_leg_phase_rad), color="k", lw=0.8)
    a2.set_xlabel("body-leg phase offset delta (deg)")
    a2.set_ylabel("distance per cycle (BL)", color="b")
    a2b.set_ylabel("heading change per cycle (deg)", color="r")
    a2.set_title("sensitivity to the assumed body-leg phase (line: chosen)", fontsize=9)
    ch = res.choice
    a3.plot(ch.betas_deg, ch.worst_at_bound_deg, "k-", marker="o")
    bad = ~ch.monotone | (ch.worst_r2 < 0.98)
    a3.plot(ch.betas_deg[bad], ch.worst_at_bound_deg[bad], "rx", ms=10, label="not monotone / not near-linear")
    if ch.chosen_beta_deg is not None:
        a3.axvline(ch.chosen_beta_deg, color="g", lw=1, label=f"chosen beta = {ch.chosen_beta_deg:g} deg")
    a3.set_xlabel("beta (deg): f = -(cos b - sin b cos 2 phi)/(cos b + sin b)")
    a3.set_ylabel("worst |dtheta| at A3 = 20 (deg), all k1, both directions")
    a3.legend(fontsize=7)
    a3.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(out, dpi=80)
    plt.close(fig)
    return out


def write_figures(res: AnalysisResult, out_dir: str | Path) -> list[Path]:
    """Write the analysis PNGs into ``out_dir``; returns their paths."""
    d = Path(out_dir)
    d.mkdir(parents=True, exist_ok=True)
    return [fig_cylinder(res, d / "height_cylinder.png"), fig_plane(res, d / "height_plane.png"),
            fig_turning(res, d / "turning_vs_a3.png"), fig_offset_and_delta(res, d / "offset_delta_choice.png")]
