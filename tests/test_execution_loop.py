"""The closed loop end to end on the simulated robot: model error, noise-free replay, hidden obstacles, failure, the log."""
from __future__ import annotations

import io
import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import shapely
from planning_fixtures import open_map, small_library, wall_map
from shapely.geometry import Polygon

from arcnav import se2
from arcnav.execution.robot_interface import CycleCommand, Observation
from arcnav.execution.runner import run
from arcnav.execution.step import ExecEnv, ExecutorOptions, map_with_contacts, start, step
from arcnav.maps import load_map
from arcnav.planning.planner import plan_query
from arcnav.planning.problem import PlannerOptions, Query
from arcnav.primitives.library import load_library
from arcnav.robot.simulated import SimulatedRobot

REPO = Path(__file__).resolve().parents[1]


def plan_on(m, lib, s, g, tol=(0.3, math.radians(30)), time_limit_s=5.0):
    env = ExecEnv(m, lib, PlannerOptions(time_limit_s=time_limit_s), map_name="test-map")
    plan = plan_query(env.context(()), Query(s, g, *tol))
    return env, plan


def sim(m, lib, s, seed=0, **kw):
    return SimulatedRobot(m, lib, np.random.default_rng(seed), s, **kw)


@pytest.fixture(scope="module")
def lib():
    return small_library()


@pytest.fixture(scope="module")
def turning(lib):
    """A plan with a 90 deg CCW turn on an open map."""
    m = open_map(12.0, 10.0)
    s, g = (1.5, 2.0, 0.0), (8.0, 8.0, math.pi / 2)
    env, plan = plan_on(m, lib, s, g)
    return m, env, plan, s, g


def test_noise_free_sim_without_correction_reproduces_the_plan(lib, turning):
    m, env, plan, s, _ = turning
    bot = sim(m, lib, s, noise=0.0, tracker_sigma=(0.0, 0.0, 0.0))
    opts = ExecutorOptions(correction=False)
    res = run(bot, start(plan, opts), env, opts)
    assert res.status == "reached" and res.state.replans == 0
    cmds = [(r["command"]["a3_deg"], r["command"]["direction"]) for r in res.records]
    assert cmds == [(st.a3_deg, st.direction) for st in plan.steps]
    true = np.array([r["true_pose"] for r in res.records])
    ends = np.array([st.end_pose for st in plan.steps])
    assert np.allclose(true[:, :2], ends[:, :2], atol=1e-9)
    assert np.allclose(se2.angle_diff(true[:, 2], ends[:, 2]), 0.0, atol=1e-9)


def test_noise_free_closed_loop_with_correction_keeps_the_plan(lib, turning):
    # nothing to correct: the planned A3 is a candidate and its predicted end pose is the plan's, exactly
    m, env, plan, s, _ = turning
    bot = sim(m, lib, s, noise=0.0, tracker_sigma=(0.0, 0.0, 0.0))
    res = run(bot, start(plan), env, ExecutorOptions())
    assert res.status == "reached" and res.state.replans == 0
    assert res.state.counters["corrections"] == 0
    assert [r["command"]["a3_deg"] for r in res.records] == [st.a3_deg for st in plan.steps][: len(res.records)]
    assert res.final["true_reached"]


def test_closed_loop_reaches_the_goal_where_open_loop_misses_it(lib, turning):
    m, env, plan, s, g = turning
    errs = {}
    for mode in ("open", "closed"):
        bot = sim(m, lib, s, seed=1, noise=1.0, turn_scale=1.3)
        opts = ExecutorOptions(open_loop=(mode == "open"))
        res = run(bot, start(plan, opts), env, opts)
        errs[mode] = res.final["true_error"]["xy_m"]
        if mode == "closed":
            assert res.status == "reached" and res.final["true_reached"]
            assert bot.collisions == 0
            assert res.state.counters["corrections"] > 0
        else:
            assert res.status == "finished" and not res.final["true_reached"]
    assert errs["open"] > plan.goal_tol_xy_m
    assert errs["closed"] < errs["open"]
    assert errs["closed"] <= plan.goal_tol_xy_m + 0.05  # the estimate is within the tolerance; tracker noise 1 cm


def test_dead_reckoning_without_tracker_follows_the_plan_blindly(lib, turning):
    m, env, plan, s, _ = turning
    bot = sim(m, lib, s, noise=0.0, turn_scale=1.3, tracker=False)
    res = run(bot, start(plan), env, ExecutorOptions())
    assert res.state.counters["dead_reckoned"] == len(res.records) and res.state.counters["observed"] == 0
    # the estimate believes the plan; the truth is off
    assert res.final["final_error"]["xy_m"] <= plan.goal_tol_xy_m
    assert res.final["true_error"]["xy_m"] > plan.goal_tol_xy_m


def _world_with(m, extra):
    from arcnav.maps import raster  # noqa: PLC0415

    geom = raster.as_multipolygon(shapely.union_all([m.obstacles] + list(extra)))
    occ = np.array(m.occupied) | raster.rasterize(shapely.union_all(extra), m.origin_xy_m, m.resolution_m, m.shape)
    return type(m)(m.source + "+hidden", m.format, m.resolution_m, m.origin_xy_m, occ, m.unknown, geom)


def _body_never_overlaps(bot, world, lib):
    """Independent re-check: the leg-widened bulk rectangle at every sampled true pose, against the world (shapely)."""
    poses = np.concatenate(bot.true_poses)
    rect = np.asarray(bot.body.exterior.coords)
    free = shapely.box(*world.bounds)
    for p in poses:
        poly = Polygon(se2.apply(p, rect))
        assert not poly.intersects(world.obstacles), p
        assert free.contains(poly), p
    return len(poses)


def test_hidden_obstacle_contact_replan_and_goal_without_collision(lib):
    m = open_map(14.0, 8.0)
    s, g = (1.5, 4.0, 0.0), (12.0, 4.0, 0.0)
    env, plan = plan_on(m, lib, s, g)
    # a box on the straight route that the planning map does not have
    hidden = shapely.box(6.0, 3.0, 6.4, 5.0)
    world = _world_with(m, [hidden])
    bot = sim(world, lib, s, seed=0, noise=1.0)
    buf = io.StringIO()
    res = run(bot, start(plan), env, ExecutorOptions(), log_file=buf)
    assert res.status == "reached", res.final["reason"]
    assert res.final["contacts"] >= 1 and res.state.replans >= 1
    reasons = [r["replan_reason"] for r in res.records if r["replanned"]]
    assert "contact" in reasons
    # every touched point lies on the hidden box (within the tracker's noise), and every contact disc
    # (centre one radius beyond its touched point) reaches it
    from arcnav.viz.run_rerun import touched_points  # noqa: PLC0415

    touched = [(x, y) for r in res.records for x, y, _ in touched_points(r)]
    assert touched
    for p in touched:
        assert hidden.distance(shapely.Point(p)) < 0.05
    for p in res.state.contacts:
        assert hidden.distance(shapely.Point(p)) < ExecutorOptions().contact_radius_m + 0.05
    assert bot.collisions == 0
    assert _body_never_overlaps(bot, world, lib) > 8 * len(res.records) - 1
    assert res.final["true_reached"]


def test_unreachable_goal_after_contacts_fails_with_a_reason(lib):
    m = wall_map(gap_lo_m=4.0, gap_hi_m=7.0)  # the only way through is the gap
    s, g = (2.0, 2.0, 0.0), (12.0, 2.0, 0.0)
    env, plan = plan_on(m, lib, s, g, time_limit_s=1.0)
    closed = shapely.box(7.0, 0.0, 7.3, 8.0)  # the true wall has no gap
    world = _world_with(m, [closed])
    bot = sim(world, lib, s, noise=0.5)
    opts = ExecutorOptions(max_replans=4, max_cycles=150, max_retries=1)
    res = run(bot, start(plan, opts), env, opts)
    assert res.status == "failed"
    assert res.final["reason"] and ("replan" in res.final["reason"] or "cycles" in res.final["reason"])
    assert res.final["contacts"] >= 1
    assert bot.collisions == 0


def test_map_with_contacts_adds_discs_to_raster_and_geometry():
    m = open_map(4.0, 4.0)
    out = map_with_contacts(m, [(2.0, 2.0)], 0.3)
    assert out.obstacles.contains(shapely.Point(2.0, 2.0).buffer(0.29))
    assert out.is_occupied(np.array([2.0, 2.0])) and out.is_occupied(np.array([2.25, 2.0]))
    assert not out.is_occupied(np.array([2.45, 2.0]))
    assert not m.occupied.any()  # the original map is a value: unchanged


class FailingRobot(SimulatedRobot):
    """Raises on cycle 3 (a hardware fault, a bug): the log must keep cycles 0-2 and the final line."""

    def __init__(self, *a, exc=None, **kw):
        super().__init__(*a, **kw)
        self.exc = RuntimeError("servo bus lost") if exc is None else exc

    def execute(self, command: CycleCommand) -> Observation:
        if command.cycle == 3:
            raise self.exc
        return super().execute(command)


@pytest.mark.parametrize("exc,status", [(RuntimeError("servo bus lost"), "error"), (KeyboardInterrupt(), "interrupted")])
def test_run_log_survives_an_exception_mid_run(tmp_path, lib, turning, exc, status):
    m, env, plan, s, _ = turning
    bot = FailingRobot(m, lib, np.random.default_rng(0), s, exc=exc)
    path = tmp_path / "run.jsonl"
    with open(path, "w", encoding="utf-8") as fh, pytest.raises(type(exc)):
        run(bot, start(plan), env, ExecutorOptions(), log_file=fh)
    assert bot.closed and bot.stopped
    lines = [json.loads(x) for x in path.read_text().splitlines()]
    assert lines[0]["type"] == "header" and lines[0]["format"] == "arcnav.run" and lines[0]["version"] == 1
    assert [x["cycle"] for x in lines[1:-1]] == [0, 1, 2]
    assert lines[-1]["type"] == "final" and lines[-1]["status"] == status and lines[-1]["cycles"] == 3


def test_run_log_has_one_line_per_cycle(lib, turning):
    m, env, plan, s, g = turning
    buf = io.StringIO()
    bot = sim(m, lib, s, seed=3)
    res = run(bot, start(plan), env, ExecutorOptions(), log_file=buf)
    lines = [json.loads(x) for x in buf.getvalue().splitlines()]
    head, cycles, final = lines[0], lines[1:-1], lines[-1]
    assert head["start"] == pytest.approx(list(s)) and head["goal"] == pytest.approx(list(g))
    assert head["plan"]["format"] == "arcnav.plan"
    assert len(cycles) == bot.cycles == final["cycles"] == len(res.records)
    assert [c["cycle"] for c in cycles] == list(range(len(cycles)))
    for c in cycles:
        assert c["true_pose"] is not None and c["observed_pose"] is not None
        # the observation is the truth plus the 1 cm / 1 deg tracker noise
        assert math.hypot(c["true_pose"][0] - c["observed_pose"][0], c["true_pose"][1] - c["observed_pose"][1]) < 0.06
    assert final["status"] == "reached" and final["collisions"] == 0


def test_shipped_hidden_obstacle_demo():
    """The README demo: wall_corner planned, run in a world with a box the plan does not know."""
    m = load_map(REPO / "maps" / "wall_corner.yaml")
    world = load_map(REPO / "maps" / "worlds" / "wall_corner_hidden.yaml")
    lib = load_library(REPO / "primitives" / "robophysical.calibrated.json")
    sc = m.scenario
    env = ExecEnv(m, lib, PlannerOptions(), map_name="maps/wall_corner.yaml")
    plan = plan_query(env.context(()), Query(sc.start, sc.goal, sc.goal_tol_xy_m, sc.goal_tol_theta_rad))
    bot = SimulatedRobot(world, lib, np.random.default_rng(0), sc.start)
    res = run(bot, start(plan), env, ExecutorOptions())
    assert res.status == "reached", res.final["reason"]
    assert res.final["contacts"] >= 1
    assert any(r["replan_reason"] == "contact" for r in res.records)
    assert bot.collisions == 0 and res.final["true_reached"]
    n = _body_never_overlaps(bot, world, lib)
    # and with python-fcl: the bulk rectangle at every sampled true pose
    from arcnav.collision.fcl_world import FclWorld  # noqa: PLC0415

    poses = np.concatenate(bot.true_poses)
    assert len(poses) == n
    assert not FclWorld(world).collides_many(bot.body, poses).any()


def test_contact_on_a_known_obstacle_adds_nothing_a_new_one_adds_a_disc_beyond_it(lib, turning):
    from arcnav.execution.robot_interface import Contact  # noqa: PLC0415
    from arcnav.execution.step import step  # noqa: PLC0415

    m, env, plan, s, _ = turning
    state, cmd = step(start(plan), None, env)

    def after_contact(pose):
        c = Contact(point_body_m=(0.75, 0.0), force_n=1.0, phase=0.5, pose_at_contact=pose)
        obs = Observation(cycle=0, completed=False, fraction=0.5, pose=pose, pose_sigma=(1e-4, 1e-4, 1e-4), contacts=(c,))
        return step(state, obs, env)[0]

    # the touched point (0.78 - 0.75 = 0.03 m from the map's left edge) is on a known obstacle
    known = after_contact((0.78, 2.0, math.pi))
    assert known.contacts == () and known.counters["known_contacts"] == 1
    assert known.last.get("replan") != "contact"
    # in the open: a disc whose near edge is the touched point (centre one radius further along the antenna)
    new = after_contact((1.7, 2.0, 0.0))
    assert new.counters["known_contacts"] == 0 and len(new.contacts) == 1
    r = ExecutorOptions().contact_radius_m
    assert new.contacts[0] == pytest.approx((1.7 + 0.75 + r, 2.0), abs=1e-4)  # the estimate is ~ the observed pose


def test_known_obstacle_contacts_that_stop_two_cycles_running_become_news(lib, turning):
    from arcnav.execution.robot_interface import Contact  # noqa: PLC0415
    from arcnav.execution.step import step  # noqa: PLC0415

    m, env, plan, s, _ = turning
    state, _ = step(start(plan), None, env)
    pose = (0.78, 2.0, math.pi)  # the antenna touches the map's left edge, 3 cm away
    obs = Observation(cycle=0, completed=False, fraction=0.5, pose=pose, pose_sigma=(1e-4, 1e-4, 1e-4),
                      contacts=(Contact(point_body_m=(0.75, 0.0), force_n=1.0, phase=0.5, pose_at_contact=pose),))
    once, _ = step(state, obs, env)
    assert once.contacts == () and once.known_streak == 1
    twice, _ = step(once, replace(obs, cycle=1), env)
    assert len(twice.contacts) == 1 and twice.known_streak == 0
    assert twice.counters["known_contacts"] == 1  # the second one was counted as news


def test_the_same_contact_felt_while_backing_off_does_not_restart_the_back_off(lib, turning):
    # a robot that cannot back away (its back-off cycles stop at once, still touching: the servo layer once stopped
    # backward cycles on the antenna too) must not be backed off for ever: each such cycle used to restart the back-off
    from arcnav.execution.robot_interface import Contact  # noqa: PLC0415

    m, env, plan, s, _ = turning
    opts = ExecutorOptions()
    state, cmd = step(start(plan, opts), None, env, opts)
    pose = (1.7, 2.0, 0.0)

    def stuck(cycle):
        c = Contact(point_body_m=(0.75, 0.0), force_n=3.0, phase=0.0, pose_at_contact=pose)
        return Observation(cycle=cycle, completed=False, fraction=0.0, pose=pose, pose_sigma=(1e-4, 1e-4, 1e-4),
                           contacts=(c,))

    dirs = []
    for k in range(12):
        state, cmd = step(state, stuck(k), env, opts)
        if cmd is None:
            break
        dirs.append(str(cmd.direction))
    # the back-off ends, the replan finds nothing from where the robot is pinned, its retries back off too, and the
    # run ends with the planner's reason (it used to back off for ever: still running after 12 cycles)
    assert state.status == "failed" and "no gait cycle from the start pose" in state.reason, (dirs, state.reason)
    assert len(dirs) <= opts.backoff_cycles * (1 + opts.max_retries) + 2
    assert len(state.contacts) == 1


def _documented_fields() -> dict[str, set[str]]:
    """First-column field names of the three tables of docs/run-format.md."""
    import re  # noqa: PLC0415

    text = (REPO / "docs" / "run-format.md").read_text(encoding="utf-8")
    out: dict[str, set[str]] = {}
    for kind, head in (("header", "## Line 1"), ("cycle", "## One line per"), ("final", "## The last line")):
        sec = text.split(head, 1)[1].split("\n## ", 1)[0]
        names: set[str] = set()
        for line in sec.splitlines():
            if line.startswith("| `"):
                names.update(re.findall(r"`([a-z_]+)`", line.split("|")[1]))
        out[kind] = names
    return out


def test_run_log_fields_are_the_documented_ones(lib, turning):
    m, env, plan, s, _ = turning
    world = _world_with(m, [shapely.box(4.0, 3.0, 4.4, 3.6)])  # something to touch, for contact fields
    buf = io.StringIO()
    run(sim(world, lib, s, seed=2), start(plan), env, ExecutorOptions(), log_file=buf)
    lines = [json.loads(x) for x in buf.getvalue().splitlines()]
    doc = _documented_fields()
    cli_only = {"robot", "world", "sim"}           # written by `arcnav run`
    conditional = {"faults", "fault_details", "new_plan", "collisions"}
    for rec in lines:
        names = doc[rec["type"]] | {"type"}
        assert set(rec) <= names, set(rec) - names            # nothing undocumented
        assert names - cli_only - conditional <= set(rec) | {"type"}, names - set(rec)  # everything documented


def _at_end(plan, pose, sigma_xy):
    from arcnav.execution.estimator import Estimate

    st = start(plan)
    return replace(st, index=len(plan.steps), estimate=Estimate.at(pose, (sigma_xy, sigma_xy, math.radians(1.0))))


def test_plan_ending_inside_but_not_surely_plans_to_the_shrunk_tolerance(lib, turning):
    m, env, plan, _, g = turning
    tol = plan.goal_tol_xy_m
    edge = (g[0] + 0.8 * tol, g[1], g[2])  # inside the tolerance, 0.06 m from its edge
    opts = ExecutorOptions(goal_margin_sigma=2.0)
    # sure: near the goal with a small sigma -> reached at once
    st, cmd = step(_at_end(plan, (g[0] + 0.1 * tol, g[1], g[2]), 0.005), None, env, opts)
    assert st.status == "reached" and cmd is None
    # not sure: a short plan to the tolerance shrunk by 2 sigma
    sig = 0.03
    st, cmd = step(_at_end(plan, edge, sig), None, env, opts)
    assert st.status == "running" and cmd is not None, (st.reason, dict(st.last))
    assert st.last["replan"] == "goal not sure" and st.plans[-1][1] == "goal not sure"
    new = st.plans[-1][2]
    assert new.goal_tol_xy_m == pytest.approx(tol - 2.0 * math.hypot(sig, sig))
    assert math.hypot(new.steps[-1].end_pose[0] - g[0], new.steps[-1].end_pose[1] - g[1]) <= new.goal_tol_xy_m
    assert st.counters["goal_replans"] == 1
    # the number of such replans is bounded, then "within the plain tolerance" is reached
    st, cmd = step(replace(_at_end(plan, edge, sig), counters={"goal_replans": 2}), None, env, opts)
    assert st.status == "reached" and cmd is None
    st, cmd = step(_at_end(plan, edge, sig), None, env, ExecutorOptions(goal_replans=0))
    assert st.status == "reached" and cmd is None


def test_a_pose_the_planner_cannot_start_from_is_escaped_by_exactly_free_cycles():
    # beside the map's edge, closer than the planner's conservative check allows but free by the exact check, with
    # no backward gaits to back off with: the replan finds no first cycle, so the executor runs a few cycles that
    # are free exactly to where the planner can start (escape_cycles) and plans again from there (it used to stop
    # there, "failed")
    from arcnav.execution.step import escape_cycles, start_room_m  # noqa: PLC0415

    lib = small_library(backward=False)
    m = open_map(12.0, 10.0)
    env, plan = plan_on(m, lib, (1.5, 3.0, 0.0), (9.0, 3.0, 0.0))
    ctx = env.context(())
    succ = ctx.successors
    ctrls = [succ.control(i) for i in range(len(succ.displacements))]
    pose, esc = None, None
    for y in np.arange(0.10, 0.60, 0.005):
        p = np.array([4.0, float(y), math.radians(-3.0)])
        if start_room_m(ctx, p) < 0.0:
            pose, esc = p, escape_cycles(ctx, p)
            if esc:
                break
    assert pose is not None and esc, "no pose blocked for the conservative check and escapable exactly"
    # the oracle: each escape cycle free by the exact check from where the last ended, and the planner can start at the end
    p = pose
    for c in esc:
        assert not ctx.exact.collides(ctx.cycles.footprint(c), p)
        p = se2.compose(p, succ.displacements[ctrls.index(c)])
    assert start_room_m(ctx, p) >= 0.0
    opts = ExecutorOptions()
    state, _ = step(start(plan, opts), None, env, opts)
    sig = (1e-4, 1e-4, 1e-4)
    pos = tuple(pose)
    for k in range(len(esc) + 1):
        state, cmd = step(state, Observation(cycle=k, completed=True, fraction=1.0, pose=pos, pose_sigma=sig), env, opts)
        assert state.status == "running" and cmd is not None, state.reason
        if k < len(esc):
            assert state.plan.planner == "escape" and (cmd.a3_deg, cmd.direction) == (esc[k].a3_deg, esc[k].direction)
        pos = tuple(se2.compose(pos, succ.displacements[ctrls.index(cmd.control)])) if cmd.control in ctrls else pos
    # the escape ran out where the planner can start: the replan found a plan to the goal
    assert state.counters.get("escapes") == 1 and state.plan.planner != "escape"


def test_contact_discs_on_mapped_obstacles_are_forgotten_when_they_shut_the_way(lib):
    # two contact discs against the ends of a 1 m door's wall (where a wall brushed twice running leaves them) shut
    # the door: the replan after them fails, so the executor forgets the discs that lie on the map's own obstacles
    # and plans again through the door (it used to stop: "replanning (contact) failed")
    from arcnav.execution.step import ReplanReason  # noqa: PLC0415

    m = wall_map(gap_lo_m=5.55, gap_hi_m=6.65)
    env, plan = plan_on(m, lib, (4.0, 6.1, 0.0), (10.5, 6.1, 0.0))
    opts = ExecutorOptions()
    discs = ((7.15, 5.78), (7.15, 6.37))
    blocked = env.context(discs, opts.contact_radius_m, backward=False)
    with pytest.raises(Exception, match="unreachable|exhausted|no gait cycle|time limit"):
        plan_query(blocked, Query((4.0, 6.1, 0.0), (10.5, 6.1, 0.0), 0.3, math.radians(30)))
    state, _ = step(start(plan, opts), None, env, opts)
    state = replace(state, contacts=discs, pending_replan=ReplanReason.CONTACT)
    pose = (4.0, 6.1, 0.0)
    state, cmd = step(state, Observation(cycle=0, completed=True, fraction=1.0, pose=pose, pose_sigma=(1e-4,) * 3),
                      env, opts)
    assert state.status == "running" and cmd is not None, state.reason
    assert state.contacts == () and state.counters.get("forgotten_contacts") == 2
    assert state.last.get("forgot") and "failed" in str(state.last.get("replan_failed"))
