"""Record plans and closed-loop runs of a fixed query set to JSON, and compare two recordings.

Usage (from the repository root)::

    python benchmarks/record_plans.py record OUT.json [--real 10] [--runs/--no-runs]
    python benchmarks/record_plans.py compare A.json B.json

A refactor check: record on the old commit, record on the new one, compare.
Every budget that shapes a plan counts work (expansions, smoothing
evaluations), so a seeded plan is the same whatever the machine's load and
two recordings of the same behaviour are identical to the bit; anything
that differs is a change of behaviour (``compare`` prints the first
difference of each entry and exits 1).

What it records:

* plans (``arcnav.plan`` documents without their timings) of the default
  lattice planner on every shipped ``maps/*.yaml`` scenario, with the default
  options and with ``--no-backward``, ``--risk 1``, ``--a3-step 2`` and
  ``--weight 1``; and on ``--real`` .scen queries each of Berlin_0_256 and
  Denver_1_256 at 0.5 m/cell (8-40 m, where the robot fits at the start, as
  :mod:`arcnav.planning.bench` selects them), and 3 long ones (60-80 m)
  each, where the coarse lattice and the backward goal flood run;
* closed-loop runs (``arcnav run --log``, the run log without timings): the
  documented hidden-crate demo (docs/closed-loop.md), its open-loop replay, every shipped map with
  ``--turn-scale 1.2`` (seeds 0 and 1), and one dead-reckoning run.

Nothing here is timed, and the planning time limit (a safety stop) is
:data:`TIME_LIMIT_S`, far above what any query needs, so the recording does
not depend on the machine's load.
"""
from __future__ import annotations

import argparse
import json
import math
import re
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
REAL = ROOT.parent / "shared" / "maps-real"
# a time limit no query comes near even on a loaded machine: it is a safety stop, and a recording
# must not depend on the load (the hardest queries here take ~15 000 expansions, 3-6 s)
TIME_LIMIT_S = 120.0
VARIANTS: dict[str, dict[str, Any]] = {
    "default": {},
    "no-backward": {"backward": False},
    "risk-1": {"risk_k": 1.0},
    "a3-step-2": {"a3_step_deg": 2.0},
    "weight-1": {"weight": 1.0},
}


_TIMES = re.compile(r"((?:planned|replanned) in )[0-9.]+ s")  # wall-clock times in the CLI's text


def _untimed(d: Any) -> Any:
    """``d`` without the fields that are wall-clock measurements, and with the checkout's path as ``<repo>``."""
    if isinstance(d, dict):
        return {k: _untimed(v) for k, v in d.items() if not (k.endswith("time_s") or k == "step_time_s")}
    if isinstance(d, list):
        return [_untimed(v) for v in d]
    if isinstance(d, str):
        return _TIMES.sub(r"\1<s> s", d.replace(str(ROOT), "<repo>"))
    return d


def _queries(n_real: int) -> list[tuple[str, float | None, list[Any]]]:
    from arcnav.errors import InputError
    from arcnav.maps import load_map, validate_scenario
    from arcnav.planning.bench import select_queries
    from arcnav.planning.problem import PlannerOptions, PlanningContext, Query
    from arcnav.primitives.library import default_library_path, load_library

    def query(s: Any) -> Any:
        return Query(s.start, s.goal, s.goal_tol_xy_m, min(s.goal_tol_theta_rad, math.pi))

    out: list[tuple[str, float | None, list[Any]]] = []
    for p in sorted((ROOT / "maps").glob("*.yaml")):
        out.append((str(p.relative_to(ROOT)), None, [query(s) for s in load_map(str(p)).scenarios]))
    lib = load_library(default_library_path())
    for name in ("Berlin_0_256.map", "Denver_1_256.map"):
        p = REAL / name
        if n_real <= 0 or not p.exists():
            continue
        m = load_map(str(p), resolution_m=0.5)
        ctx = PlanningContext(m, lib, PlannerOptions())

        def usable(s: Any, m: Any = m, ctx: Any = ctx) -> bool:
            try:
                validate_scenario(m, s.start, s.goal)
                ctx.validate_query(query(s))
            except InputError:
                return False
            return bool(ctx.fits_at(s.start))

        pool = [s for s in m.scenarios if usable(s)]
        qs = [query(s) for s in select_queries(pool, 0.5, n_real, 8.0, 40.0)]
        # long queries past dead ends: the pocket search and the coarse lattice run on some of these
        qs += [query(s) for s in select_queries(pool, 0.5, 3, 60.0, 80.0)]
        out.append((f"../shared/maps-real/{name}", 0.5, qs))
    return out


def record_plans(n_real: int) -> dict[str, Any]:
    from arcnav.errors import NoSolutionError
    from arcnav.maps import load_map
    from arcnav.planning.plan import plan_to_dict
    from arcnav.planning.planner import plan_query
    from arcnav.planning.problem import PlannerOptions, PlanningContext
    from arcnav.primitives.library import default_library_path, load_library

    lib_path = default_library_path()
    lib = load_library(lib_path)
    out: dict[str, Any] = {}
    fp: dict = {}
    for path, res, qs in _queries(n_real):
        m = load_map(str(ROOT / path), resolution_m=res)
        variants = VARIANTS if res is None else {"default": {}}
        for vname, kw in variants.items():
            opts = PlannerOptions(**{"time_limit_s": TIME_LIMIT_S, **kw})
            ctx = PlanningContext(m, lib, opts, "robophysical.calibrated.json", footprint_cache=fp)
            for i, q in enumerate(qs):
                key = f"{Path(path).stem}/{vname}/{i}"
                try:
                    d = _untimed(plan_to_dict(plan_query(ctx, q, map_name=Path(path).name)))
                except NoSolutionError as exc:
                    d = {"status": "no plan", "reason": exc.reason}
                out[key] = d
                print(f"{key}: {d.get('cycles', d.get('reason'))}", file=sys.stderr, flush=True)
    return out


RUNS: dict[str, list[str]] = {
    "demo": ["maps/wall_corner.yaml", "--world", "maps/worlds/wall_corner_hidden.yaml"],
    "demo-open-loop": ["maps/wall_corner.yaml", "--world", "maps/worlds/wall_corner_hidden.yaml", "--open-loop"],
    "baffles-dead-reckoning": ["maps/baffles.yaml", "--turn-scale", "1.2", "--no-tracker"],
}
for _m in ("wall_corner", "narrow_corridor", "baffles", "cluttered_room", "forest"):
    for _seed in (0, 1):
        RUNS[f"{_m}-turn-1.2-seed-{_seed}"] = [f"maps/{_m}.yaml", "--turn-scale", "1.2", "--seed", str(_seed)]


def record_runs() -> dict[str, Any]:
    out: dict[str, Any] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, args in RUNS.items():
            log = Path(tmp) / f"{name}.jsonl"
            proc = subprocess.run([sys.executable, "-m", "arcnav.cli.main", "run", *args, "--log", str(log),
                                   "--time-limit", str(TIME_LIMIT_S)],
                                  cwd=ROOT, capture_output=True, text=True, check=False)
            recs = [_untimed(json.loads(line)) for line in log.read_text().splitlines()] if log.exists() else []
            out[name] = {"exit": proc.returncode, "stdout": proc.stdout, "log": recs}
            print(f"run {name}: exit {proc.returncode}, {len(recs)} log lines", file=sys.stderr, flush=True)
    return out


def _first_difference(a: Any, b: Any, where: str = "") -> str | None:
    if type(a) is not type(b) and not (isinstance(a, (int, float)) and isinstance(b, (int, float))):
        return f"{where}: {type(a).__name__} vs {type(b).__name__}"
    if isinstance(a, dict):
        for k in sorted(set(a) | set(b)):
            if k not in a or k not in b:
                return f"{where}.{k}: only in {'B' if k not in a else 'A'}"
            d = _first_difference(a[k], b[k], f"{where}.{k}")
            if d:
                return d
        return None
    if isinstance(a, list):
        if len(a) != len(b):
            return f"{where}: length {len(a)} vs {len(b)}"
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            d = _first_difference(x, y, f"{where}[{i}]")
            if d:
                return d
        return None
    if a != b:
        return f"{where}: {a!r} vs {b!r}"
    return None


def compare(a_path: str, b_path: str) -> int:
    a, b = (_untimed(json.loads(Path(p).read_text())) for p in (a_path, b_path))
    n_diff = n_same = 0
    for section in ("plans", "runs"):
        if section not in a or section not in b:
            print(f"({section}: not in both recordings, not compared)")
            continue
        A, B = a[section], b[section]
        for key in sorted(set(A) | set(B)):
            d = _first_difference(A.get(key), B.get(key), key)
            if d:
                n_diff += 1
                print(f"DIFFERENT {section} {d}")
            else:
                n_same += 1
    print(f"{n_same} identical, {n_diff} different")
    return 1 if n_diff else 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("record")
    r.add_argument("out")
    r.add_argument("--real", type=int, default=10, help=".scen queries (8-40 m) per Moving AI map")
    r.add_argument("--runs", action=argparse.BooleanOptionalAction, default=True)
    c = sub.add_parser("compare")
    c.add_argument("a")
    c.add_argument("b")
    args = ap.parse_args(argv)
    if args.cmd == "compare":
        return compare(args.a, args.b)
    rec = {"plans": record_plans(args.real)}
    if args.runs:
        rec["runs"] = record_runs()
    Path(args.out).write_text(json.dumps(rec, indent=0, sort_keys=True) + "\n")
    print(f"wrote {args.out}: {len(rec['plans'])} plans, {len(rec.get('runs', {}))} runs", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
