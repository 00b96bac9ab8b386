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
                label="library profile, A3 = 20")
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
            key = name.startswith(("library", "robust"))
            style = "k-" if name.startswith("robust") else "-"
            ax.plot(res.a3_deg, np.degrees(d[:, 2]), style, marker=".", lw=2 if key else 1,
                    label=name)
        ax.axhline(0, color="0.3", lw=0.6)
        ax.set_title(f"{t} legs, k1 = 0, {res.gait.normal_load} loads (A3 bounds |w3|)", fontsize=9)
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
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.2))
    for o, d in zip(res.offsets_deg, res.offset_disp, strict=True):
        a1.plot(np.degrees(res.offset_dirs_rad), np.degrees(d[:, 2]), marker=".", label=f"offset {o:g} deg")
    a1.set_xlabel("offset direction in (w1, w2) (deg)")
    a1.set_ylabel("heading change per cycle (deg)")
    a1.set_title(f"two-wave circle with an offset centre ({res.gait.normal_load} loads)", fontsize=9)
    a1.legend(fontsize=7)
    a1.grid(True, alpha=0.3)
    bl = res.robot.body_length_m
    a2b = a2.twinx()
    for (name, dd), col in zip(res.delta_disp.items(), ("b", "r", "g", "m"), strict=False):
        a2.plot(res.deltas_deg, np.hypot(dd[:, 0, 0], dd[:, 0, 1]) / bl, col + "--", lw=1,
                label=f"{name}: straight distance (BL)")
        a2b.plot(res.deltas_deg, np.degrees(dd[:, 1, 2]), col + "-", label=f"{name}: dtheta at A3 = 20")
    a2.axvline(math.degrees(res.gait.body_leg_phase_rad), color="k", lw=0.8)
    a2.set_xlabel("body-leg phase offset delta (deg)")
    a2.set_ylabel("distance per cycle (BL), dashed")
    a2b.set_ylabel("heading change per cycle (deg), solid")
    a2.set_title("sensitivity to the assumed body-leg phase (robust profile; line: the gait's delta)", fontsize=9)
    h1, l1 = a2.get_legend_handles_labels()
    h2, l2 = a2b.get_legend_handles_labels()
    a2.legend(h1 + h2, l1 + l2, fontsize=6, loc="lower left")
    fig.tight_layout()
    fig.savefig(out, dpi=80)
    plt.close(fig)
    return out


_MODEL_STYLE = {"equal": ("C0", "-"), "static": ("C3", "-"), "static, rigid feet": ("C3", ":"), "table": ("C2", "--")}


def fig_load_models(res: AnalysisResult, out: Path) -> Path:
    """Heading change against A3 per profile family (panels) under each load model (lines), k1 = 0 and 0.4."""
    plt = _plt()
    names = list(res.load_profile_names)
    n = len(names)
    cols = 4
    rows = (n + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(4.0 * cols, 3.0 * rows), squeeze=False, sharex=True)
    for i, name in enumerate(names):
        ax = axes[i // cols, i % cols]
        for v in res.load_models:
            col, ls = _MODEL_STYLE.get(v.name, ("k", "-"))
            for k1, mk in ((0.0, "."), (0.4, "x")):
                d = res.load_table.get((v.name, k1))
                if d is None:
                    continue
                ax.plot(res.a3_deg, np.degrees(d[i, :, 2]), color=col, ls=ls, marker=mk, ms=4, lw=1.2,
                        label=f"{v.name}, k1 = {k1:g}")
        ax.axhline(0, color="0.3", lw=0.6)
        vals = [np.abs(d[i, :, 2]).max() for d in res.load_table.values()]
        if max(vals) < 1e-8:
            ax.set_ylim(-1.0, 1.0)
            ax.text(0.5, 0.6, "0 under every load model\n(the half-cycle mirror)", transform=ax.transAxes,
                    ha="center", fontsize=7)
        ax.set_title(name if len(name) < 48 else name[:46] + "..", fontsize=8)
        ax.grid(True, alpha=0.3)
        if i % cols == 0:
            ax.set_ylabel("dtheta per cycle (deg)")
        if i // cols == rows - 1:
            ax.set_xlabel("A3 (deg, bounds |w3|)")
    for j in range(n, rows * cols):
        axes[j // cols, j % cols].axis("off")
    axes[0, 0].legend(fontsize=6)
    fig.suptitle(f"{res.robot.name}: heading change per cycle by turning profile under each normal-load model "
                 f"(forward; {res.gait.leg_template} legs)", fontsize=10)
    fig.tight_layout()
    fig.savefig(out, dpi=80)
    plt.close(fig)
    return out


def fig_robust_choice(res: AnalysisResult, out: Path) -> Path:
    """The robust search over f = c + a sin(phi) + b cos(2 phi), and the chosen profile's curves."""
    plt = _plt()
    sr = res.search
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(13, 4.8))
    U = sr.members
    u = np.where(U[:, 2:3] < 0, -U, U)
    theta = np.degrees(np.arccos(np.clip(u[:, 2] / np.linalg.norm(u, axis=1), -1, 1)))
    psi = np.degrees(np.arctan2(u[:, 1], u[:, 0])) % 360.0
    bad = ~sr.robust
    a1.scatter(psi[bad & sr.pruned], theta[bad & sr.pruned], s=10, c="0.8", marker="x", label="pruned: small-A3 signs differ")
    a1.scatter(psi[bad & ~sr.pruned], theta[bad & ~sr.pruned], s=12, c="0.55", marker="o",
               label="evaluated: not robust")
    m = a1.scatter(psi[sr.robust], theta[sr.robust], s=28, c=sr.worst_deg[sr.robust], cmap="viridis", marker="o",
                   edgecolors="k", linewidths=0.3, label="robust (colour: worst |dtheta| at 20)")
    if sr.chosen is not None:
        a1.scatter([psi[sr.chosen]], [theta[sr.chosen]], s=180, marker="*", c="r", edgecolors="k", label="chosen")
    fig.colorbar(m, ax=a1, label="worst-case |dtheta| at A3 = 20 (deg)")
    a1.set_xlabel("psi (deg): direction of (c, a) = offset, sin(phi) coefficients")
    a1.set_ylabel("theta (deg) from the cos(2 phi) axis")
    a1.set_title("f = c + a sin(phi) + b cos(2 phi): robust = same sign, |dtheta| increasing, every load model and k1",
                 fontsize=8)
    a1.legend(fontsize=6, loc="upper right")
    a1.invert_yaxis()
    chk = res.check
    if chk is not None:
        for (name, k1, d), v in chk.dtheta_deg.items():
            if d != "forward":
                continue
            col, ls = _MODEL_STYLE.get(name, ("k", "-"))
            a2.plot(chk.a3_deg, v, color=col, ls=ls, marker={0.0: ".", 0.2: "^", 0.4: "x"}.get(k1, "."), ms=4,
                    lw=1.2, label=f"{name}, k1 = {k1:g}")
        a2.set_title("robust choice: " + sr.chosen_profile.describe(), fontsize=8)
    a2.axhline(0, color="0.3", lw=0.6)
    a2.set_xlabel("A3 (deg)")
    a2.set_ylabel("heading change per cycle (deg), forward")
    a2.grid(True, alpha=0.3)
    a2.legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(out, dpi=80)
    plt.close(fig)
    return out


def fig_loads_cycle(res: AnalysisResult, out: Path) -> Path:
    """Static normal loads of every foot over a cycle (robust profile), straight and at A3 = 20."""
    plt = _plt()
    amps = sorted(res.loads_cycle)
    fig, axes = plt.subplots(1, len(amps), figsize=(6.5 * len(amps), 4.2), squeeze=False, sharey=True)
    n = res.robot.n_segments
    for ax, amp in zip(axes[0], amps, strict=True):
        ph, sl = res.loads_cycle[amp]
        deg = np.degrees(ph)
        for f in range(2 * n):
            seg, side = divmod(f, 2)
            ax.plot(deg, sl.loads_n[:, f], color=f"C{seg}", ls="-" if side == 0 else "--", lw=1.1,
                    label=f"{'LR'[side]}{seg}")
        for mask, col, lab in ((sl.tipping, "r", "stance polygon cannot hold the body"),):
            if mask.any():
                ax.fill_between(deg, 0, sl.loads_n.max() * 1.05, where=mask, color=col, alpha=0.08, label=lab)
        equal = sl.weight_n / n
        ax.axhline(equal, color="k", lw=0.8, ls=":", label="equal share (W/5)")
        ax.set_title(f"A3 = {amp:g} deg: {sl.lifted.sum(1).mean():.2f} stance feet lifted, "
                     f"{sl.caught.sum(1).mean():.2f} swing feet loaded (mean per instant)", fontsize=8)
        ax.set_xlabel("phase from the cycle start (deg)")
        ax.grid(True, alpha=0.3)
    axes[0, 0].set_ylabel("normal load (N)")
    axes[0, -1].legend(fontsize=6, ncol=2)
    stiff = res.robot.foot_stiffness
    fig.suptitle(f"{res.robot.name}: static normal loads (compliant foundation, foot stiffness "
                 f"{'rigid' if stiff is None else f'{stiff:g} N/m'}, weight {sl.weight_n:.1f} N); solid left, dashed right",
                 fontsize=9)
    fig.tight_layout()
    fig.savefig(out, dpi=80)
    plt.close(fig)
    return out


def fig_physics(res: AnalysisResult, out: Path) -> Path:
    """GM prediction under each load model against the physics reference's heading change and speed."""
    plt = _plt()
    rows = res.plant
    fig, (a1, a2, a3) = plt.subplots(1, 3, figsize=(17, 4.4), gridspec_kw={"width_ratios": [3, 1, 1.6]})
    short = {"-0.733 + 0.267 cos 2phi (first shipped)": "first shipped"}
    labels = [f"{short.get(r['profile'], r['profile'])}\nA3 = {r['a3_deg']:g}" for r in rows]
    x = np.arange(len(rows))
    models = [v.name for v in res.load_models if v.name != "table"]
    w = 0.8 / (len(models) + 1)
    for j, mname in enumerate(models):
        col, ls = _MODEL_STYLE.get(mname, ("k", "-"))
        a1.bar(x + j * w, [r["gm"][mname]["dtheta_deg"] for r in rows], w, color=col,
               alpha=0.45 if ls != "-" else 0.9, hatch="//" if ls != "-" else None, label=f"GM, {mname} loads")
    for r_i, r in enumerate(rows):
        vals = [v for v in r["plant_dtheta_deg"].values() if v is not None]
        if vals:
            a1.plot([x[r_i] + len(models) * w] * len(vals), vals, "ko", ms=4)
            a1.plot([x[r_i] + len(models) * w] * 2, [min(vals), max(vals)], "k-", lw=1)
        if r["gm_with_plant_loads_dtheta_deg"] is not None:
            a1.plot([x[r_i] + len(models) * w], [r["gm_with_plant_loads_dtheta_deg"]], "gD", ms=6)
    a1.plot([], [], "ko-", ms=4, label="MuJoCo plant, mu 0.3 / 0.6 / 1.0")
    a1.plot([], [], "gD", label="GM with the plant's own loads (study)")
    a1.axhline(0, color="0.3", lw=0.6)
    a1.set_xticks(x + w * len(models) / 2)
    a1.set_xticklabels(labels, fontsize=7)
    a1.set_ylabel("heading change per cycle (deg)")
    a1.set_title("against the physics reference (../shared/docs/mujoco-plant.md), k1 = 0, forward", fontsize=9)
    a1.legend(fontsize=7)
    a1.grid(True, axis="y", alpha=0.3)
    st = [r for r in rows if r["a3_deg"] == 0.0]
    if st:
        r = st[0]
        for j, mname in enumerate(models):
            col, ls = _MODEL_STYLE.get(mname, ("k", "-"))
            a2.bar(j, r["gm"][mname]["dx_bl"], 0.6, color=col, alpha=0.45 if ls != "-" else 0.9, label=mname)
        vals = [v for v in r["plant_dx_bl"].values() if v is not None]
        a2.plot([len(models)] * len(vals), vals, "ko", ms=4)
        a2.set_xticks(range(len(models) + 1))
        a2.set_xticklabels([*models, "plant"], fontsize=7, rotation=20)
        a2.set_ylabel("straight gait: dx per cycle (BL)")
        a2.set_title("forward speed", fontsize=9)
        a2.grid(True, axis="y", alpha=0.3)
    sw = res.stiffness_sweep
    ks = sw["stiffness_n_per_m"]
    finite = [k for k in ks if k is not None]
    xs = [k if k is not None else 3.0 * max(finite) for k in ks]
    i20 = sw["a3_deg"].index(20.0) if 20.0 in sw["a3_deg"] else -1
    plant20 = {r["profile"]: r["plant_dtheta_deg"].get("mu 0.6") for r in rows if r["a3_deg"] == 20.0}
    for j, (name, vals) in enumerate(sw["dtheta_deg"].items()):
        if name == "A3 sin(phi)":
            continue
        col = f"C{j}"
        a3.plot(xs, [v[i20] for v in vals], color=col, marker="o", ms=3, label=short.get(name, name))
        if plant20.get(name) is not None:
            a3.axhline(plant20[name], color=col, ls=":", lw=1)
    if sw["robot_stiffness_n_per_m"] is not None:
        a3.axvline(sw["robot_stiffness_n_per_m"], color="k", lw=0.8)
    a3.set_xscale("log")
    a3.set_xlabel("foot stiffness (N/m; rightmost: rigid)")
    a3.set_ylabel("dtheta at A3 = 20 (deg), static loads")
    a3.set_title("static loads vs foot stiffness (dotted: plant, mu 0.6; line: robot)", fontsize=8)
    a3.axhline(0, color="0.3", lw=0.6)
    a3.legend(fontsize=6)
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
            fig_turning(res, d / "turning_vs_a3.png"), fig_offset_and_delta(res, d / "offset_delta.png"),
            fig_load_models(res, d / "load_models.png"), fig_robust_choice(res, d / "robust_choice.png"),
            fig_loads_cycle(res, d / "loads_cycle.png"), fig_physics(res, d / "physics.png")]
