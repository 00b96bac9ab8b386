"""Closed loop against physics: the five shipped scenarios on the MuJoCo plant, four ways.

Usage (from the repository root)::

    python benchmarks/bench_physics.py [--seeds 10] [--jobs 2] [--cal-library FILE]
        [--configs cal-closed,gm-closed,default-closed,cal-open] [--sweep-terrains linoleum,rugose]
        [--sweep-seeds 3] [--maps maps/*.yaml] [--tracking-faults warn|stop] [--out RESULTS.jsonl]
        [--max-expansions 300000] [--time-limit 120]

The plant (``arcnav.sim``: ``DynamixelRobot`` on the MuJoCo model, the planning map as the true
world, the overhead-tracker stand-in) runs each scenario's plan with

* ``cal-closed``: the library calibrated from the plant's own experiments (``--cal-library``;
  when missing it is made: ``arcnav sim experiment --k1 0 --trials 5`` on the default terrain
  and ``arcnav calibrate`` of the shipped GM library to those tracks);
* ``gm-closed``: the uncalibrated GM library (``primitives/robophysical.gm-sim.json``);
* ``default-closed``: the shipped default library (``primitives/robophysical.calibrated.json``);
* ``cal-open``: the calibrated library's plan replayed open loop;
* ``const-closed`` / ``const-open``: the same with the gait ``benchmarks/gaits/constant_turning.yaml``
  (the shipped gait with a constant turning wave, which turns about 3 x more on the plant): its GM
  library, the plant's experiments and their calibration are made into ``benchmarks/out/`` when
  missing (or give ``--lib const=PATH``);
* ``KEY-closed`` / ``KEY-open`` for a library given as ``--lib KEY=PATH``;

for ``--seeds`` seeds (tracker noise) on the physics file's default terrain, and ``--sweep-config``
(default ``cal-closed``) for ``--sweep-seeds`` seeds on each ``--sweep-terrains`` terrain (with the
carpet-calibrated library: the robot taken to another ground). One plan per scenario and library, shared
by the seeds. The planning budget (first plan and every replan) counts work, ``--max-expansions``
(default 300 000 search expansions), so a result does not depend on the machine's load; ``--time-limit``
(default 120 s) is only a safety stop (a seconds budget of 15 s once failed the forest's first plan
for one library and not for another with the same primitives, under load). A run succeeds when
the true pose is within the goal tolerance and no segment or leg touched an obstacle (antenna
contacts allowed). Runs stop at ``max(60, 2.5 x the plan's cycles)`` cycles.

Tracking-error faults: the shipped servo map stops the robot at a 15 deg tracking error held for
its 0.2 s lag allowance; by default (``--tracking-faults stop``) that stops the run, as on the robot.
``warn`` lets such runs go on and the table counts the runs in which a stop would have happened
(``trk``); every other fault still stops. (With the constant turning wave and before the half-cycle
blend and the mirror gait, the yaw servos lagged up to ~36 deg when a cycle blended from one turn
to the opposite one, and most closed-loop runs ended there.)

Prints, per scenario and configuration: success, median final true error, median cycles, replans,
runs with a body contact, runs with a tracking fault, runs stopped by another fault, median wall
time and real-time factor; then totals. Runs on ``--jobs`` worker processes (fork).
"""
from __future__ import annotations

import argparse
import dataclasses
import glob
import json
import math
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

from arcnav.eval.pool import process_map

ROOT = Path(__file__).resolve().parents[1]
_JOBS: list[dict] = []          # filled before the worker processes fork (they inherit it)


def _make_calibrated(path: Path, sim: Path, gait: Path | None = None) -> None:
    """Plant experiments of ``sim``'s gait (built from ``gait`` first when given) and their calibration."""
    exe = [sys.executable, "-c", "from arcnav.cli.main import main; main()"]
    if gait is not None and not sim.exists():
        cmd = exe + ["primitives", "build", "--gait", str(gait), "--k1", "0", "--out", str(sim)]
        print("building:", " ".join(cmd[3:]), flush=True)
        subprocess.run(cmd, check=True)
    tracks = path.with_suffix(".tracks.csv")
    cmd = exe + ["sim", "experiment", "--library", str(sim), "--k1", "0", "--trials", "5", "--out", str(tracks),
                 "--plot", str(path.with_suffix(".png"))]
    print("plant experiments:", " ".join(cmd[3:]), flush=True)
    subprocess.run(cmd, check=True)
    subprocess.run(exe + ["calibrate", str(tracks), "--library", str(sim), "--out", str(path)], check=True)


def _run_one(k: int) -> dict:
    from arcnav.execution.runner import run
    from arcnav.execution.step import ExecutorOptions, start
    from arcnav.sim import open_mujoco_robot

    job = _JOBS[k]
    t0 = time.perf_counter()
    bot = open_mujoco_robot(job["lib"], world=job["map"], start_pose=job["start"], seed=job["seed"],
                            terrain=job["terrain"], servo_map=job["servo_map"])
    opts = ExecutorOptions(open_loop=job["open"], max_cycles=job["max_cycles"])
    res = run(bot, start(job["plan"], opts), job["env"], opts)
    wall = time.perf_counter() - t0
    fin = res.final
    faults = [f for r in res.records for f in r.get("fault_details", r.get("faults", [])) if isinstance(f, dict)]
    tracking = sum(1 for r in bot.reports for f in r.faults if f.kind == "tracking_error")
    stopped = fin["status"] == "failed" and "fault" in str(fin["reason"])
    return {"map": job["map_name"], "config": job["config"], "terrain": job["terrain"] or "default", "seed": job["seed"],
            "success": bool(fin.get("success")), "true_reached": fin.get("true_reached"),
            "true_error_m": (fin.get("true_error") or {}).get("xy_m"), "cycles": fin["cycles"], "replans": fin["replans"],
            "contacts": fin["contacts"], "body_contact_samples": bot.collisions,
            "body_contact_events": bot.plant.body_contact_events, "tracking_fault_cycles": tracking,
            "fault_stop": stopped, "status": fin["status"], "reason": fin["reason"], "wall_s": wall,
            "sim_s": bot.plant.time_s, "physics_s": bot.plant.physics_wall_s, "n_faults": len(faults)}


def _fmt_rows(rows: list[dict], key) -> str:
    n = len(rows)
    ok = sum(r["success"] for r in rows)
    err = [r["true_error_m"] for r in rows if r["true_error_m"] is not None]
    med = lambda v: statistics.median(v) if v else float("nan")  # noqa: E731
    rtf = [r["sim_s"] / r["wall_s"] for r in rows if r["wall_s"] > 0]
    return (f"| {key} | {ok}/{n} | {med(err):.2f} | {med([r['cycles'] for r in rows]):.0f} | "
            f"{sum(r['replans'] for r in rows)} | {sum(r['body_contact_samples'] > 0 for r in rows)} | "
            f"{sum(r['tracking_fault_cycles'] > 0 for r in rows)} | {sum(r['fault_stop'] for r in rows)} | "
            f"{med([r['wall_s'] for r in rows]):.0f} | {med(rtf):.1f} |")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--sweep-seeds", type=int, default=3)
    ap.add_argument("--sweep-terrains", default="linoleum,rugose")
    ap.add_argument("--configs", default="cal-closed,gm-closed,default-closed,cal-open")
    ap.add_argument("--sweep-config", default="cal-closed", help="the configuration run on the sweep terrains")
    ap.add_argument("--maps", nargs="*", default=sorted(glob.glob(str(ROOT / "maps" / "*.yaml"))))
    ap.add_argument("--cal-library", type=Path, default=ROOT / "benchmarks" / "out" / "robophysical.plant-calibrated.json")
    ap.add_argument("--lib", action="append", default=[], metavar="KEY=PATH",
                    help="another library, used by configs KEY-closed / KEY-open (e.g. a gait chosen on the plant)")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--time-limit", type=float, default=120.0, help="planning safety time limit, first plan and replans (s)")
    ap.add_argument("--max-expansions", type=int, default=300_000, help="planning budget (search expansions)")
    ap.add_argument("--tracking-faults", choices=("warn", "stop"), default="stop")
    ap.add_argument("--out", type=Path, default=None, help="also write every run as a JSON line here")
    ap.add_argument("--table", type=Path, default=None, help="only print the table of the runs in this JSON-lines file")
    args = ap.parse_args(argv)
    if args.table is not None:
        rows = [json.loads(x) for x in args.table.read_text(encoding="utf-8").splitlines() if x.strip()]
        _print_table(rows, sorted({r["map"] for r in rows}), sorted({r["config"] for r in rows}),
                     sorted({r["terrain"] for r in rows} - {"default"}), None)
        return 0

    from arcnav.execution.step import ExecEnv
    from arcnav.maps import load_map
    from arcnav.planning.planner import plan_query
    from arcnav.planning.problem import PlannerOptions, Query
    from arcnav.primitives.library import load_library
    from arcnav.robot.servomap import load_servo_map
    from arcnav.sim.physics import load_physics, physics_path_for

    spec = load_physics(physics_path_for("robophysical"))
    out_dir = ROOT / "benchmarks" / "out"
    if not args.cal_library.exists():
        args.cal_library.parent.mkdir(parents=True, exist_ok=True)
        _make_calibrated(args.cal_library, ROOT / "primitives" / "robophysical.gm-sim.json")
    libs = {"cal": args.cal_library, "gm": ROOT / "primitives" / "robophysical.gm-sim.json",
            "default": ROOT / "primitives" / "robophysical.calibrated.json"}
    for item in args.lib:
        key, _, path = item.partition("=")
        if not key or not path or "-" in key:
            ap.error(f"--lib wants KEY=PATH with a KEY without '-', got {item!r}")
        libs[key] = Path(path)
    if "const" not in libs:   # the constant turning wave's plant-calibrated library (made when missing)
        libs["const"] = out_dir / "robophysical.constant.plant-calibrated.json"
    if any(c.startswith("const-") for c in args.configs.split(",")) and not libs["const"].exists():
        out_dir.mkdir(parents=True, exist_ok=True)
        _make_calibrated(libs["const"], out_dir / "robophysical.constant.gm-sim.json",
                         ROOT / "benchmarks" / "gaits" / "constant_turning.yaml")
    sm = load_servo_map(spec.servo_map_path)
    if args.tracking_faults == "warn":
        sm = dataclasses.replace(sm, fault_actions=dataclasses.replace(sm.fault_actions, tracking_error=False))
    configs = [c.strip() for c in args.configs.split(",") if c.strip()]
    sweep = [t.strip() for t in args.sweep_terrains.split(",") if t.strip()]
    print(f"plant: {spec.source}, default terrain {spec.default_terrain}, dt {spec.simulation.timestep_s * 1e3:g} ms; "
          f"planning budget {args.max_expansions} expansions (safety stop {args.time_limit:g} s); "
          f"tracking faults: {args.tracking_faults}; {args.seeds} seeds; sweep {sweep} x {args.sweep_seeds} seeds; "
          f"jobs {args.jobs}; load average {os.getloadavg()[0]:.1f}", flush=True)
    plans: dict[tuple[str, str], tuple] = {}
    loaded = {}
    for mp in args.maps:
        m = load_map(mp)
        sc = m.scenario
        q = Query(sc.start, sc.goal, sc.goal_tol_xy_m, min(sc.goal_tol_theta_rad, math.pi))
        for key in sorted({c.split("-")[0] for c in configs} | ({args.sweep_config.split("-")[0]} if sweep else set())):
            lib = loaded.setdefault(key, load_library(libs[key]))
            popts = PlannerOptions(time_limit_s=args.time_limit, max_expansions=args.max_expansions)
            env = ExecEnv(m, lib, popts, map_name=mp, library_name=str(libs[key]))
            t0 = time.perf_counter()
            try:
                plan = plan_query(env.context(()), q)
            except Exception as exc:  # noqa: BLE001  (a library the planner cannot use on this map: reported)
                print(f"{Path(mp).stem} {key}: no plan ({type(exc).__name__}: {exc})", flush=True)
                plan = None
            else:
                print(f"{Path(mp).stem} {key}: plan of {plan.cycles} cycles in {time.perf_counter() - t0:.1f} s", flush=True)
            plans[(mp, key)] = (m, lib, env, plan, sc.start)
    for mp in args.maps:
        for cfg in configs:
            key, mode = cfg.split("-")
            for seed in range(args.seeds):
                _add_job(plans[(mp, key)], mp, cfg, mode == "open", seed, None, sm)
        for ter in sweep:
            for seed in range(args.sweep_seeds):
                key, mode = args.sweep_config.split("-")
                _add_job(plans[(mp, key)], mp, args.sweep_config, mode == "open", seed, ter, sm)
    jobs = [k for k, j in enumerate(_JOBS) if j["plan"] is not None]
    print(f"{len(jobs)} runs ({len(_JOBS) - len(jobs)} without a plan)", flush=True)
    results: list[dict] = [{"map": j["map_name"], "config": j["config"], "terrain": j["terrain"] or "default",
                            "seed": j["seed"], "success": False, "true_reached": None, "true_error_m": None, "cycles": 0,
                            "replans": 0, "contacts": 0, "body_contact_samples": 0, "body_contact_events": 0,
                            "tracking_fault_cycles": 0, "fault_stop": False, "status": "no plan", "reason": "no plan",
                            "wall_s": 0.0, "sim_s": 0.0, "physics_s": 0.0, "n_faults": 0}
                           for j in _JOBS if j["plan"] is None]
    out = open(args.out, "a", encoding="utf-8") if args.out else None  # noqa: SIM115
    t_all = time.perf_counter()

    def done(r: dict) -> None:
        results.append(r)
        print(f"[{len(results)}/{len(_JOBS)}] {r['map']} {r['config']} {r['terrain']} seed {r['seed']}: "
              f"{'OK' if r['success'] else 'fail'} ({r['status']}: {r['reason'][:70]}) err {r['true_error_m']} "
              f"cycles {r['cycles']} replans {r['replans']} body {r['body_contact_samples']} trk {r['tracking_fault_cycles']} "
              f"wall {r['wall_s']:.0f} s rtf {r['sim_s'] / max(r['wall_s'], 1e-9):.1f}", flush=True)
        if out is not None:
            out.write(json.dumps(r) + "\n")
            out.flush()

    process_map(_run_one, jobs, args.jobs, on_result=done, start_method="fork")
    if out is not None:
        out.close()
    print(f"\nall runs: {time.perf_counter() - t_all:.0f} s wall; load average now {os.getloadavg()[0]:.1f}\n")
    _print_table(results, [Path(mp).stem for mp in args.maps], configs, sweep, args.sweep_config)
    return 0


def _print_table(results: list[dict], maps: list[str], configs: list[str], sweep: list[str], sweep_config: str | None) -> None:
    head = ("| scenario / config | success | median true error m | median cycles | replans | runs with body contact | "
            "runs with tracking fault | fault stops | median wall s | real-time factor |")
    print(head)
    print("|" + "---|" * 10)
    for ter in ["default"] + sweep:
        for cfg in configs if (ter == "default" or sweep_config is None) else [sweep_config]:
            for mp in maps:
                rows = [r for r in results if r["map"] == mp and r["config"] == cfg and r["terrain"] == ter]
                if rows:
                    print(_fmt_rows(rows, f"{mp} / {cfg}{'' if ter == 'default' else ' / ' + ter}"))
            rows = [r for r in results if r["config"] == cfg and r["terrain"] == ter]
            if rows:
                print(_fmt_rows(rows, f"**all / {cfg}{'' if ter == 'default' else ' / ' + ter}**"))
    ph = [r["physics_s"] / r["wall_s"] for r in results if r["wall_s"] > 0]
    if ph:
        print(f"\nphysics share of the wall time (median over runs, planning included): {statistics.median(ph):.0%}")


def _add_job(plan_entry: tuple, mp: str, cfg: str, open_loop: bool, seed: int, terrain: str | None, sm) -> None:
    m, lib, env, plan, s = plan_entry
    cycles = plan.cycles if plan is not None else 0
    _JOBS.append({"map": m, "map_name": Path(mp).stem, "lib": lib, "env": env, "plan": plan, "start": s, "config": cfg,
                  "open": open_loop, "seed": seed, "terrain": terrain, "servo_map": sm,
                  "max_cycles": max(60, int(math.ceil(2.5 * cycles)))})


if __name__ == "__main__":
    sys.exit(main())
