"""MJCF of the robot and its world, generated from the GM morphology, the physics file and the wiring.

The model (a free chain, the head its root), in the GM model's conventions
(``../shared/docs/gm-model.md``; names = the servo map's joint names):

* ``seg1`` .. ``segN``: boxes ``segment_length_m x segment_width_m x
  segment_height_m``, segment 1 the head with the free joint ``root``;
  segment ``j+1`` hangs behind segment ``j``, joined at their common end by
  the hinge ``yaw_j`` (axis +z: + turns segment ``j+1`` CCW relative to ``j``,
  the GM's ``alpha_j``) and, when the wiring has pitch servos, ``pitch_j``
  (axis +y of segment ``j+1``).
* per segment ``i`` (legs numbered ``0..N-1`` from the head) and side ``L`` / ``R``:
  the hip at ``+/- hip_width_m / 2`` on the segment's centre line, the
  ``shoulder_Si`` hinge (axis -z on the left, +z on the right: + swings the
  foot forward on both sides, the GM's ``b``), then ``step_Si`` about the
  leg's own horizontal normal (+ lifts the foot), a horizontal
  ``leg_length_m`` thigh, a vertical ``shin_length_m`` shin and a sphere
  foot, so that a stance foot is where the GM puts it and the body is
  ``shin + foot radius`` above the ground.
* the antenna (when the wiring has one): the servo hinge ``antenna`` at the
  head's front edge, a rod, the passive spring hinge ``antenna_spring``
  half-way, and a tip ball of radius ``side_offset_m`` whose centre is
  ``length_m`` from the pivot (the servo map's antenna model).
* marker sites ``marker_head`` / ``marker_tail`` where the GM robot puts them.

Collision bits: the ground has ``contype 1``, obstacles ``contype 2``; segment
boxes and feet collide with both (``conaffinity 3``), thighs, shins and the
antenna with obstacles only (``conaffinity 2``); the robot never collides
with itself. Position actuators (one per servo, named like its joint) have
the physics file's gains and ``forcerange`` = the servo model's stall torque
(the plant scales it with the supply voltage and zeroes it at torque off).
"""
from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from arcnav.gm.robot import Robot
from arcnav.robot.joints import SIDES
from arcnav.robot.servomap import ServoMap
from arcnav.sim.physics import PhysicsSpec, Terrain
from arcnav.sim.world import HeightFieldData, StaticShape

__all__ = ["ModelSpec", "build_mjcf", "joint_kind", "stance_height_m", "CONTYPE_GROUND", "CONTYPE_OBSTACLE"]

CONTYPE_GROUND = 1
CONTYPE_OBSTACLE = 2
_THIGH, _SHIN, _FOOT = 0.6, 0.25, 0.15   # a leg's mass split (of the leg mass)


def joint_kind(name: str) -> str:
    """``yaw``, ``pitch``, ``shoulder``, ``step`` or ``antenna`` of a servo-map joint name."""
    return "antenna" if name == "antenna" else name.split("_", 1)[0]


def _f(*v: float) -> str:
    return " ".join(f"{float(x):.9g}" for x in v)


@dataclass(frozen=True)
class ModelSpec:
    """Everything :func:`build_mjcf` turns into a model."""

    robot: Robot
    physics: PhysicsSpec
    wiring: ServoMap
    terrain: Terrain
    obstacles: tuple[StaticShape, ...] = ()
    heightfield: HeightFieldData | None = None
    timestep_s: float | None = None

    @property
    def antenna(self):
        return self.wiring.antenna


def _geom(parent: ET.Element, **attrs: str) -> ET.Element:
    return ET.SubElement(parent, "geom", {k: v for k, v in attrs.items() if v is not None})


def build_mjcf(ms: ModelSpec) -> str:
    """The MJCF XML text of the robot, its ground and the obstacles (module doc)."""
    r, ph, w = ms.robot, ms.physics, ms.wiring
    b, c, sim = ph.body, ph.contact, ph.simulation
    dt = sim.timestep_s if ms.timestep_s is None else float(ms.timestep_s)
    n = r.n_segments
    Ls, Ws, H = r.segment_length_m, r.segment_width_m, b.segment_height_m
    leg_total = b.leg_mass_fraction * r.mass_kg
    m_leg = leg_total / (2 * n)
    m_seg = (r.mass_kg - leg_total) / n
    has_ant = w.antenna is not None
    ant_m = b.antenna_mass_kg if has_ant else 0.0
    if has_ant and ant_m >= m_seg:
        raise ValueError("the antenna must weigh less than a segment")
    z0 = b.shin_length_m + b.foot_radius_m          # segment centre height over flat ground

    root = ET.Element("mujoco", {"model": f"arcnav-{r.name}"})
    ET.SubElement(root, "compiler", {"angle": "radian", "autolimits": "true"})
    ET.SubElement(root, "option", {"timestep": _f(dt), "integrator": sim.integrator, "solver": sim.solver,
                                   "iterations": str(sim.iterations), "cone": c.cone, "impratio": _f(c.impratio)})
    vis = ET.SubElement(root, "visual")
    ET.SubElement(vis, "global", {"offwidth": "1280", "offheight": "720"})
    asset = ET.SubElement(root, "asset")
    ET.SubElement(asset, "texture", {"name": "grid", "type": "2d", "builtin": "checker", "width": "256", "height": "256",
                                     "rgb1": ".55 .5 .45", "rgb2": ".5 .45 .4"})
    ET.SubElement(asset, "material", {"name": "ground", "texture": "grid", "texrepeat": "20 20", "texuniform": "true"})
    ET.SubElement(asset, "material", {"name": "body", "rgba": ".25 .35 .6 1"})
    ET.SubElement(asset, "material", {"name": "leg", "rgba": ".2 .2 .2 1"})
    ET.SubElement(asset, "material", {"name": "antenna", "rgba": ".85 .2 .6 1"})
    ET.SubElement(asset, "material", {"name": "obstacle", "rgba": ".6 .3 .2 1"})
    world = ET.SubElement(root, "worldbody")
    ET.SubElement(world, "light", {"pos": "0 0 6", "dir": "0 0 -1", "directional": "true"})
    ter = ms.terrain
    ground = {"friction": _f(ter.friction, 0.005, 0.0001), "solref": _f(*ter.solref), "solimp": _f(*ter.solimp),
              "condim": str(c.condim), "contype": str(CONTYPE_GROUND), "conaffinity": "0", "material": "ground"}
    if ms.heightfield is not None:
        hf = ms.heightfield
        z = np.asarray(hf.heights_m)
        zmin, zmax = float(z.min()), float(z.max())
        rows, cols = z.shape
        hx, hy = hf.half_size
        ET.SubElement(asset, "hfield", {"name": "ground", "nrow": str(rows), "ncol": str(cols),
                                        "size": _f(hx, hy, max(zmax - zmin, 1e-6), 0.05)})
        _geom(world, name="ground", type="hfield", hfield="ground", pos=_f(hf.centre[0], hf.centre[1], zmin), **ground)
    else:
        _geom(world, name="ground", type="plane", size="0 0 0.05", **ground)
    for k, s in enumerate(ms.obstacles):
        common = {"contype": str(CONTYPE_OBSTACLE), "conaffinity": "0", "condim": str(c.condim),
                  "friction": _f(c.obstacle_friction, 0.005, 0.0001), "solref": _f(*c.solref), "solimp": _f(*c.solimp),
                  "material": "obstacle"}
        if s.kind == "box":
            _geom(world, name=f"obstacle_{k}", type="box", pos=_f(s.centre[0], s.centre[1], s.size[2]),
                  size=_f(*s.size), euler=_f(0, 0, s.yaw_rad), **common)
        elif s.kind == "cylinder":
            _geom(world, name=f"obstacle_{k}", type="cylinder", pos=_f(s.centre[0], s.centre[1], s.size[1]),
                  size=_f(*s.size), **common)
        else:
            v = np.asarray(s.vertices, dtype=float) - np.asarray(s.centre)
            hz = 0.5 * s.height_m
            pts = [(x, y, zz) for zz in (-hz, hz) for x, y in v]
            ET.SubElement(asset, "mesh", {"name": f"obstacle_{k}", "vertex": " ".join(_f(*p) for p in pts)})
            _geom(world, name=f"obstacle_{k}", type="mesh", mesh=f"obstacle_{k}", pos=_f(s.centre[0], s.centre[1], hz),
                  **common)

    gains = ph.joints
    robot_geom = {"friction": _f(c.robot_friction, 0.005, 0.0001), "condim": str(c.condim), "contype": "0",
                  "solref": _f(*c.solref), "solimp": _f(*c.solimp)}
    has_pitch = w.has_pitch

    def joint(body: ET.Element, name: str, pos: Sequence[float], axis: Sequence[float], **extra: str) -> None:
        g = gains[joint_kind(name)]
        ET.SubElement(body, "joint", {"name": name, "type": "hinge", "pos": _f(*pos), "axis": _f(*axis),
                                      "armature": _f(g.armature_kg_m2), "frictionloss": _f(g.frictionloss_nm),
                                      "damping": "0", **extra})

    parent = world
    for i in range(1, n + 1):
        pos = (0.0, 0.0, z0) if i == 1 else (-Ls, 0.0, 0.0)
        seg = ET.SubElement(parent, "body", {"name": f"seg{i}", "pos": _f(*pos)})
        if i == 1:
            ET.SubElement(seg, "freejoint", {"name": "root"})
        else:
            joint(seg, f"yaw_{i - 1}", (0.5 * Ls, 0, 0), (0, 0, 1))
            if has_pitch:
                joint(seg, f"pitch_{i - 1}", (0.5 * Ls, 0, 0), (0, 1, 0))
        mass = m_seg - (ant_m if i == 1 else 0.0)
        _geom(seg, name=f"seg{i}_box", type="box", size=_f(0.5 * Ls, 0.5 * Ws, 0.5 * H), mass=_f(mass),
              conaffinity=str(CONTYPE_GROUND | CONTYPE_OBSTACLE), material="body", **robot_geom)
        if i == 1:
            ET.SubElement(seg, "site", {"name": "marker_head", "pos": _f(r.head_marker_offset_m, 0, 0.5 * H),
                                        "size": "0.012", "rgba": "1 1 0 1"})
        if i == n:
            ET.SubElement(seg, "site", {"name": "marker_tail", "pos": _f(-r.tail_marker_offset_m, 0, 0.5 * H),
                                        "size": "0.012", "rgba": "0 1 1 1"})
        leg = i - 1
        for side in SIDES:
            sgn = 1.0 if side == "L" else -1.0
            hip = ET.SubElement(seg, "body", {"name": f"leg_{side}{leg}", "pos": _f(0, sgn * 0.5 * r.hip_width_m, 0)})
            joint(hip, f"shoulder_{side}{leg}", (0, 0, 0), (0, 0, -sgn))
            joint(hip, f"step_{side}{leg}", (0, 0, 0), (sgn, 0, 0))
            ll = r.leg_length_m
            _geom(hip, name=f"thigh_{side}{leg}", type="capsule", fromto=_f(0, 0, 0, 0, sgn * ll, 0), size=_f(b.leg_radius_m),
                  mass=_f(_THIGH * m_leg), conaffinity=str(CONTYPE_OBSTACLE), material="leg", **robot_geom)
            _geom(hip, name=f"shin_{side}{leg}", type="capsule", fromto=_f(0, sgn * ll, 0, 0, sgn * ll, -b.shin_length_m),
                  size=_f(b.leg_radius_m), mass=_f(_SHIN * m_leg), conaffinity=str(CONTYPE_OBSTACLE), material="leg",
                  **robot_geom)
            _geom(hip, name=f"foot_{side}{leg}", type="sphere", pos=_f(0, sgn * ll, -b.shin_length_m), size=_f(b.foot_radius_m),
                  mass=_f(_FOOT * m_leg), conaffinity=str(CONTYPE_GROUND | CONTYPE_OBSTACLE), material="leg", **robot_geom)
        if i == 1 and has_ant:
            a = w.antenna
            assert a is not None
            half = 0.5 * a.length_m
            ab = ET.SubElement(seg, "body", {"name": "antenna", "pos": _f(0.5 * Ls, 0, 0)})
            joint(ab, "antenna", (0, 0, 0), (0, 0, 1))
            _geom(ab, name="antenna_rod", type="capsule", fromto=_f(0, 0, 0, half, 0, 0), size=_f(b.antenna_radius_m),
                  mass=_f(0.6 * ant_m), conaffinity=str(CONTYPE_OBSTACLE), material="antenna", **robot_geom)
            tip = ET.SubElement(ab, "body", {"name": "antenna_tip", "pos": _f(half, 0, 0)})
            ET.SubElement(tip, "joint", {"name": "antenna_spring", "type": "hinge", "pos": "0 0 0", "axis": "0 0 1",
                                         "stiffness": _f(b.antenna_spring_nm_per_rad),
                                         "damping": _f(b.antenna_spring_damping_nm_s_per_rad), "armature": "1e-6"})
            rt = max(a.side_offset_m, b.antenna_radius_m)
            _geom(tip, name="antenna_rod2", type="capsule", fromto=_f(0, 0, 0, max(half - rt, 1e-3), 0, 0),
                  size=_f(b.antenna_radius_m), mass=_f(0.2 * ant_m), conaffinity=str(CONTYPE_OBSTACLE), material="antenna",
                  **robot_geom)
            _geom(tip, name="antenna_tip", type="sphere", pos=_f(half, 0, 0), size=_f(rt), mass=_f(0.2 * ant_m),
                  conaffinity=str(CONTYPE_OBSTACLE), material="antenna", **robot_geom)
        parent = seg

    act = ET.SubElement(root, "actuator")
    for sv in w.all_servos:
        g = gains[joint_kind(sv.name)]
        model = ph.servos.get(sv.model)
        if model is None:
            raise KeyError(sv.model)
        ET.SubElement(act, "position", {"name": sv.name, "joint": sv.name, "kp": _f(g.kp_nm_per_rad),
                                        "kv": _f(g.kv_nm_s_per_rad), "forcelimited": "true",
                                        "forcerange": _f(-model.stall_torque_nm, model.stall_torque_nm)})
    ET.indent(root, space="  ")
    return ET.tostring(root, encoding="unicode")


def stance_height_m(physics: PhysicsSpec) -> float:
    """Height of a segment's centre above flat ground when the feet stand on it (m)."""
    return physics.body.shin_length_m + physics.body.foot_radius_m
