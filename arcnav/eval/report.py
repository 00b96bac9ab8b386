"""The report of a result table: per-group success with a Wilson interval, error and time quantiles, figures.

:func:`summarise` groups the rows (by default by every task setting that varies in the table: map,
planner, mode, robot, library, error model, terrain, ...) and gives per group the number of tasks,
successes and the success rate with its 95 % Wilson score interval (``scipy.stats.binomtest``), the
median and 95th percentile of the final position error, the median cycles and replans, and the
median and 95th percentile of the planning time (for ``plan`` tables: of every run, solved or not,
as OMPL's benchmark tools count it; plus cycles, length and expansions of the solved ones). Rows
whose task could not run (``status = "error"``: a worker that died every time, a file a worker
could not read) are counted apart, never as failures of the robot or the planner.

:func:`draw_figures` writes matplotlib PNGs: ``success.png`` (success by terrain / error model for
runs, by map for plans, with the Wilson intervals as whiskers), ``final_error_cdf.png`` (the
distribution of final errors per group, the goal tolerance marked) and ``planning_time.png``
(planning time per planner, log scale). :func:`ompl_log` writes an OMPL benchmark log of a plan
table (``ompl.tools`` reads it), through :mod:`arcnav.planning.bench`.
"""
from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["GROUPS", "wilson", "summarise", "format_summary", "draw_figures", "varying", "ompl_log"]

GROUPS = {
    "run": ("map_name", "robot", "library_name", "planner", "mode", "turn_scale", "drift_m", "noise", "terrain", "friction",
            "tracker", "clearance_m"),
    "plan": ("map_name", "planner", "library_name", "weight", "risk_k", "clearance_m", "time_limit_s"),
}
_CONDITION = ("robot", "turn_scale", "drift_m", "noise", "terrain", "friction", "tracker")


def wilson(k: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """The Wilson score interval of ``k`` successes in ``n`` trials (``(nan, nan)`` for ``n = 0``)."""
    if n <= 0:
        return float("nan"), float("nan")
    from scipy.stats import binomtest  # noqa: PLC0415

    ci = binomtest(int(k), int(n)).proportion_ci(confidence_level=confidence, method="wilson")
    return float(ci.low), float(ci.high)


def varying(rows: Sequence[Mapping[str, Any]], cols: Sequence[str]) -> list[str]:
    """The columns of ``cols`` that take more than one value in ``rows``."""
    return [c for c in cols if len({repr(r.get(c)) for r in rows}) > 1]


def _q(v: list[float], q: float) -> float:
    return float(np.percentile(v, q)) if v else float("nan")


def _nums(rows: Sequence[Mapping[str, Any]], col: str) -> list[float]:
    return [float(r[col]) for r in rows if r.get(col) is not None and math.isfinite(float(r[col]))]


def distinct_map_names(rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """``rows`` with ``map_name`` made unique per map file: maps that share a file name (``map.yaml``, the usual
    ROS name) are named by as many of their trailing directories as tell them apart (``depot/map``, ``office/map``)."""
    files: dict[str, set[str]] = {}
    for r in rows:
        files.setdefault(str(r.get("map_name")), set()).add(str(r.get("map")))
    rename: dict[str, str] = {}
    for name, displays in files.items():
        if len(displays) < 2:
            continue
        parts = {d: Path(d).with_name(name).parts for d in displays}
        for k in range(2, max(len(p) for p in parts.values()) + 1):
            labels = {d: "/".join(p[-k:]) for d, p in parts.items()}
            if len(set(labels.values())) == len(labels):
                break
        rename.update({d: labels[d] for d in displays})
    return [dict(r, map_name=rename.get(str(r.get("map")), r.get("map_name"))) if rename else dict(r) for r in rows]


def summarise(rows: Sequence[Mapping[str, Any]], by: Sequence[str] | None = None) -> list[dict[str, Any]]:
    """Per-group figures (module doc); ``by`` defaults to the varying task settings (the map always). Maps that
    share a file name are told apart (:func:`distinct_map_names`)."""
    if not rows:
        return []
    rows = distinct_map_names(rows)
    kind = str(rows[0].get("kind") or "run")
    if by is None:
        by = varying(rows, GROUPS.get(kind, GROUPS["run"]))
        if "map_name" not in by:
            by = ["map_name", *by]
    groups: dict[tuple[Any, ...], list[Mapping[str, Any]]] = {}
    for r in rows:
        groups.setdefault(tuple(r.get(c) for c in by), []).append(r)

    def order(k: tuple[Any, ...]) -> tuple[Any, ...]:
        return tuple((v is None, str(v) if not isinstance(v, (int, float)) else "", v if isinstance(v, (int, float)) else 0)
                     for v in k)

    out = []
    for k in sorted(groups, key=order):
        g = groups[k]
        ok_rows = [r for r in g if r.get("status") != "error"]
        n, s = len(ok_rows), sum(1 for r in ok_rows if r.get("success"))
        lo, hi = wilson(s, n)
        d: dict[str, Any] = dict(zip(by, k, strict=True))
        d.update(kind=kind, tasks=len(g), errors=len(g) - n, n=n, successes=s, success=s / n if n else float("nan"),
                 ci_low=lo, ci_high=hi,
                 planning_time_median_s=_q(_nums(ok_rows, "planning_time_s"), 50),
                 planning_time_p95_s=_q(_nums(ok_rows, "planning_time_s"), 95))
        if kind == "plan":
            solved = [r for r in ok_rows if r.get("success")]
            d.update(cycles_median=_q(_nums(solved, "cycles"), 50), length_median_m=_q(_nums(solved, "length_m"), 50),
                     expansions_median=_q(_nums(solved, "expansions"), 50),
                     clearance_median_m=_q(_nums(solved, "min_clearance_m"), 50),
                     plan_cost_median=_q(_nums(solved, "plan_cost"), 50))
        else:
            d.update(final_error_median_m=_q(_nums(ok_rows, "final_error_m"), 50),
                     final_error_p95_m=_q(_nums(ok_rows, "final_error_m"), 95),
                     cycles_median=_q(_nums(ok_rows, "cycles"), 50), replans_median=_q(_nums(ok_rows, "replans"), 50),
                     replans_total=int(sum(_nums(ok_rows, "replans"))),
                     collisions_runs=sum(1 for r in ok_rows if (r.get("collisions") or 0) > 0),
                     step_time_median_s=_q(_nums(ok_rows, "step_time_median_s"), 50))
        out.append(d)
    return out


def _fmt(v: Any, nd: int = 3) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return "-" if not math.isfinite(v) else f"{v:.{nd}f}" if abs(v) < 1e5 else f"{v:.3g}"
    return str(v)


def _columns(kind: str) -> list[tuple[str, str, int]]:
    common = [("success", "success", 0), ("95% CI", "ci", 0)]
    if kind == "plan":
        return common + [("t median s", "planning_time_median_s", 3), ("t p95 s", "planning_time_p95_s", 3),
                         ("cycles", "cycles_median", 1), ("length m", "length_median_m", 2),
                         ("expansions", "expansions_median", 0), ("clearance m", "clearance_median_m", 3)]
    return common + [("err median m", "final_error_median_m", 3), ("err p95 m", "final_error_p95_m", 3),
                     ("cycles", "cycles_median", 1), ("replans", "replans_median", 1),
                     ("plan t median s", "planning_time_median_s", 3)]


def format_summary(summary: Sequence[Mapping[str, Any]], markdown: bool = False) -> str:
    """The summary as an aligned text table (or a Markdown table)."""
    if not summary:
        return "(no rows)"
    kind = str(summary[0].get("kind", "run"))
    stats = {"kind", "tasks", "errors", "n", "successes", "success", "ci_low", "ci_high"} | {c for _, c, _ in _columns("plan")} \
        | {c for _, c, _ in _columns("run")} | {"replans_total", "collisions_runs", "step_time_median_s", "plan_cost_median"}
    keys = [k for k in summary[0] if k not in stats]
    head = keys + [h for h, _, _ in _columns(kind)] + (["errors"] if any(s["errors"] for s in summary) else [])
    body = []
    for s in summary:
        cells = [_fmt(s[k]) for k in keys]
        for _, c, nd in _columns(kind):
            if c == "success":
                cells.append(f"{s['successes']}/{s['n']} ({100 * s['success']:.0f} %)" if s["n"] else "-")
            elif c == "ci":
                cells.append(f"{100 * s['ci_low']:.0f}-{100 * s['ci_high']:.0f} %" if s["n"] else "-")
            else:
                cells.append(_fmt(s.get(c), nd))
        if "errors" in head:
            cells.append(str(s["errors"]))
        body.append(cells)
    if markdown:
        lines = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
        lines += ["| " + " | ".join(c) + " |" for c in body]
        return "\n".join(lines)
    w = [max(len(h), *(len(c[i]) for c in body)) for i, h in enumerate(head)]
    lines = ["  ".join(h.ljust(w[i]) for i, h in enumerate(head)), "  ".join("-" * x for x in w)]
    lines += ["  ".join(c.ljust(w[i]) if i < len(keys) else c.rjust(w[i]) for i, c in enumerate(cells)) for cells in body]
    return "\n".join(lines)


def _label(r: Mapping[str, Any], cols: Sequence[str]) -> str:
    names = {"turn_scale": "turn x", "drift_m": "drift m", "noise": "noise x", "terrain": "", "friction": "mu",
             "tracker": "tracker", "robot": "", "mode": "", "map_name": "", "planner": "", "library_name": "",
             "weight": "w", "risk_k": "risk K", "clearance_m": "clearance m"}
    parts = []
    for c in cols:
        v = r.get(c)
        if v is None:
            continue
        n = names.get(c, c)
        parts.append(f"{n} {_fmt(v, 2).rstrip('0').rstrip('.') if isinstance(v, float) else v}".strip())
    return ", ".join(parts) or "all"


def draw_figures(rows: Sequence[Mapping[str, Any]], out_dir: str | Path, title: str = "") -> list[Path]:
    """Write the report's PNGs into ``out_dir`` (module doc); returns their paths."""
    rows = distinct_map_names(rows)
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    from arcnav.textio import atomic_output  # noqa: PLC0415

    rows = [r for r in rows if r.get("status") != "error"]
    if not rows:
        return []
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    kind = str(rows[0].get("kind") or "run")
    paths: list[Path] = []

    def save(fig: Any, name: str) -> None:
        p = out / name
        fig.tight_layout()
        with atomic_output(p, str(p)) as tmp:
            fig.savefig(tmp, dpi=110)
        plt.close(fig)
        paths.append(p)

    # 1. success with Wilson intervals
    if kind == "run":
        xcols = varying(rows, _CONDITION) or []
        hcols = varying(rows, ("mode", "planner", "library_name")) or []
        xlab = "condition: " + (", ".join(xcols) if xcols else "all runs")
    else:
        xcols, hcols = ["map_name"], varying(rows, ("planner", "library_name", "weight", "risk_k", "clearance_m")) or ["planner"]
        xlab = "map"
    xs = sorted({_label(r, xcols) for r in rows})
    hs = sorted({_label(r, hcols) for r in rows})
    fig, ax = plt.subplots(figsize=(max(6.0, 1.2 * len(xs) * max(1, len(hs)) + 2), 4.2))
    width = 0.8 / max(1, len(hs))
    labelled: set[str] = set()
    for j, h in enumerate(hs):
        for i, x in enumerate(xs):
            g = [r for r in rows if _label(r, xcols) == x and _label(r, hcols) == h]
            if not g:
                continue
            k = sum(1 for r in g if r.get("success"))
            lo, hi = wilson(k, len(g))
            p = k / len(g)
            xpos = i - 0.4 + width * (j + 0.5)
            ax.bar(xpos, p, width * 0.9, color=f"C{j % 10}", label=None if h in labelled else h)
            labelled.add(h)
            ax.errorbar(xpos, p, yerr=[[p - lo], [hi - p]], color="black", capsize=3, lw=1)
            ax.text(xpos, min(1.02, hi + 0.02), f"{k}/{len(g)}", ha="center", va="bottom", fontsize=7)
    ax.set_xticks(range(len(xs)), xs, rotation=20 if len(xs) > 3 else 0, ha="right" if len(xs) > 3 else "center")
    ax.set_ylim(0, 1.3)   # room above the bars for the legend: it never hides a bar
    ax.set_yticks(np.linspace(0, 1, 6))
    ax.set_ylabel("success (95 % Wilson interval)")
    ax.set_xlabel(xlab)
    ax.set_title(title or ("closed-loop success" if kind == "run" else "planner success"))
    if len(hs) > 1 or hs != ["all"]:
        ax.legend(fontsize=8, loc="upper left", ncol=min(4, len(hs)), frameon=False)
    ax.grid(axis="y", alpha=0.3)
    save(fig, "success.png")

    # 2. final-error CDFs (runs)
    if kind == "run":
        gcols = varying(rows, ("mode", *_CONDITION, "planner", "library_name"))
        fig, ax = plt.subplots(figsize=(6.8, 4.2))
        for j, lab in enumerate(sorted({_label(r, gcols) for r in rows})):
            v = np.maximum(np.sort(_nums([r for r in rows if _label(r, gcols) == lab], "final_error_m")), 1e-3)
            if v.size:
                ax.step(v, np.arange(1, v.size + 1) / v.size, where="post", color=f"C{j % 10}", label=f"{lab} (n={v.size})")
        tols = sorted({float(r["tol_xy_m"]) for r in rows if r.get("tol_xy_m") is not None})
        for t in tols:
            ax.axvline(t, color="grey", ls="--", lw=1)
        if tols:
            ax.text(tols[0], 0.02, " goal tolerance", color="grey", fontsize=8)
        ax.set_xscale("log")
        ax.set_xlabel("final position error of the true pose (m)")
        ax.set_ylabel("fraction of runs")
        ax.set_ylim(0, 1.02)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="best")
        ax.set_title(title or "final error")
        save(fig, "final_error_cdf.png")

    # 3. planning time per planner
    planners = sorted({str(r.get("planner")) for r in rows})
    fig, ax = plt.subplots(figsize=(6.8, 4.2))
    for j, pl in enumerate(planners):
        v = np.sort(_nums([r for r in rows if r.get("planner") == pl], "planning_time_s"))
        if not v.size:
            continue
        solved = sum(1 for r in rows if r.get("planner") == pl and r.get("success"))
        ax.step(v, np.arange(1, v.size + 1) / v.size, where="post", color=f"C{j % 10}",
                label=f"{pl} (median {np.median(v):.3g} s; {solved}/{v.size} {'solved' if kind == 'plan' else 'succeeded'})")
    ax.set_xscale("log")
    ax.set_xlabel("planning time (s)" + (", initial plan of each run" if kind == "run" else ", every query, solved or not"))
    ax.set_ylabel("fraction of tasks")
    ax.set_ylim(0, 1.02)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, loc="lower right")
    ax.set_title(title or "planning time per planner")
    save(fig, "planning_time.png")
    return paths


def ompl_log(rows: Sequence[Mapping[str, Any]], path: str | Path) -> list[Path]:
    """OMPL benchmark logs (one per map) of a plan table, through :func:`arcnav.planning.bench.write_ompl_log`."""
    from arcnav.maps.model import Scenario  # noqa: PLC0415
    from arcnav.planning import bench  # noqa: PLC0415
    from arcnav.planning.problem import PlannerOptions  # noqa: PLC0415

    plans = [r for r in distinct_map_names(rows) if r.get("kind") == "plan" and r.get("status") != "error"]
    if not plans:
        return []
    planners = list(dict.fromkeys(str(r["planner"]) for r in plans))
    sets = []
    for mp in dict.fromkeys(str(r["map"]) for r in plans):
        mr = [r for r in plans if r["map"] == mp]
        qnames = list(dict.fromkeys(str(r["query"]) for r in mr))
        qs = [Scenario((r["start_x_m"], r["start_y_m"], r["start_theta_rad"]), (r["goal_x_m"], r["goal_y_m"], r["goal_theta_rad"]),
                       r["tol_xy_m"], r["tol_theta_rad"], name=q) for q in qnames
              for r in [next(x for x in mr if x["query"] == q)]]
        ms = bench.MapSetResult(str(mr[0]["map_name"]), mp, qs)
        for r in mr:
            ms.runs.append(bench.Run(str(r["planner"]), qnames.index(str(r["query"])), bool(r.get("success")),
                                     float(r.get("planning_time_s") or r.get("wall_s") or 0.0), r.get("cycles"), r.get("length_m"),
                                     r.get("min_clearance_m"), r.get("direction_changes"), r.get("expansions"),
                                     str(r.get("reason") or ""), bool(r.get("verify_failed"))))
        sets.append(ms)
    t = float(plans[0].get("time_limit_s") or 5.0)
    res = bench.BenchResult(planners, sets, PlannerOptions(time_limit_s=t), str(plans[0].get("library")), t,
                            str(min(str(r.get("finished_at") or "") for r in plans)), selection="arcnav eval table",
                            seed=int(plans[0].get("seed") or 0))
    return bench.write_ompl_log(res, path)
