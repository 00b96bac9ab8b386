"""Swept footprints: known shapes, containment of the bulk rectangle and of the GM body."""
from __future__ import annotations

import math

import numpy as np
import pytest
import shapely

from arcnav import se2
from arcnav.collision import footprint as F
from arcnav.primitives.analytic import analytic_library, arc_poses
from arcnav.primitives.library import Primitive, PrimitiveLibrary

TOL = 1e-7


def _gm():
    import arcnav.gm as gm

    return gm


def gm_library(a3_deg=(-20.0, 0.0, 20.0), k1=0.0):
    """A library with the GM robot's morphology (poses: exact arcs of the analytic library)."""
    gm = _gm()
    robot = gm.get_robot("robophysical")
    gait = gm.default_gait(robot)
    base = analytic_library(body_length_m=robot.body_length_m, body_width_m=robot.body_width_m,
                            a3_deg=list(a3_deg), k1_values=(k1,))
    rd = dict(gm.robot_to_dict(robot), body_length_m=robot.body_length_m, body_width_m=robot.body_width_m)
    return PrimitiveLibrary(robot=rd, gait=gm.gait_to_dict(gait), provenance=base.provenance, primitives=base.primitives)


def _rects(lib, poses):
    hl, hw = 0.5 * lib.body_length_m, 0.5 * lib.body_width_m
    corners = np.array([[hl, hw], [-hl, hw], [-hl, -hw], [hl, -hw]])
    return shapely.polygons(se2.apply(np.asarray(poses)[:, None, :], corners[None]))


def test_straight_footprint_is_the_known_rounded_rectangle():
    L, W, s, m = 1.2, 0.3, 0.3, 0.02
    lib = analytic_library(body_length_m=L, body_width_m=W, a3_deg=[0.0], step_m=s, backward=False)
    fp = F.footprint_from_library(lib, lib.primitives[0], margin_m=m)
    # Oracle: the rectangle [-L/2, L/2 + s] x [-W/2, W/2] grown by m.
    exact = shapely.box(-L / 2, -W / 2, L / 2 + s, W / 2).buffer(m, quad_segs=64)
    x0, y0, x1, y1 = fp.bounds
    assert x0 == pytest.approx(-L / 2 - m, abs=6e-3) and x1 == pytest.approx(L / 2 + s + m, abs=6e-3)
    assert y0 == pytest.approx(-W / 2 - m, abs=6e-3) and y1 == pytest.approx(W / 2 + m, abs=6e-3)
    assert fp.covers(exact.buffer(-1e-3))
    assert fp.area == pytest.approx(exact.area, rel=0.02)


@pytest.mark.parametrize("a3", [-20.0, -7.0, 0.0, 13.0, 20.0])
@pytest.mark.parametrize("direction", ["forward", "backward"])
def test_analytic_footprint_contains_body_along_the_exact_arc(a3, direction):
    lib = analytic_library(a3_deg=[a3], gamma_rad=lambda a: math.radians(a) / 10.0)
    prim = lib.select(0.0, direction)[0]
    fp = F.footprint_from_library(lib, prim, margin_m=0.01)
    # Oracle: the same arc sampled 40x finer than the library (independent of the sweep's densify).
    s = prim.arc_length_m * (1.0 if direction == "forward" else -1.0)
    kappa = prim.dtheta_rad / s
    fine = arc_poses(s, kappa, math.radians(a3) / 10.0, n_poses=1281)
    np.testing.assert_allclose(fine[-1], prim.poses[-1], atol=1e-9)
    assert np.all(shapely.covers(fp.buffer(TOL), _rects(lib, fine)))
    # and it is a single hole-free polygon
    assert fp.geom_type == "Polygon" and len(fp.interiors) == 0


def test_footprint_contains_bulk_rectangle_at_every_library_pose():
    lib = analytic_library(a3_deg=np.arange(-20.0, 21.0, 5.0))
    fps = F.cycle_footprints(lib, margin_m=0.0)
    assert set(fps) == {p.id for p in lib.primitives}
    for prim in lib.primitives:
        assert np.all(shapely.covers(fps[prim.id].buffer(TOL), _rects(lib, prim.poses))), prim.id


def test_leg_span_widens_the_bulk_model():
    lib = analytic_library(a3_deg=[0.0], backward=False)
    wide = PrimitiveLibrary(robot=dict(lib.robot, leg_span_m=0.6), gait=lib.gait, provenance=lib.provenance,
                            primitives=lib.primitives)
    a = F.footprint_from_library(lib, lib.primitives[0], margin_m=0.0)
    b = F.footprint_from_library(wide, wide.primitives[0], margin_m=0.0)
    assert a.bounds[3] == pytest.approx(0.15, abs=1e-6)
    assert b.bounds[3] == pytest.approx(0.30, abs=1e-6)
    assert b.covers(a)


def test_sweep_has_no_gaps_between_sparse_poses():
    # A library with only 3 poses over a large turn: the sweep must still cover the continuous arc.
    base = analytic_library(a3_deg=[20.0], step_m=0.6, dtheta_rad=lambda a: math.radians(4 * a), backward=False, n_poses=3)
    prim = base.primitives[0]
    fp = F.footprint_from_library(base, prim, margin_m=0.0)
    fine = arc_poses(prim.arc_length_m, prim.dtheta_rad / prim.arc_length_m, 0.0, n_poses=2001)
    assert np.all(shapely.covers(fp.buffer(TOL), _rects(base, fine)))


def test_interpolate_poses_hits_samples_and_geodesic_midpoint():
    poses = arc_poses(0.5, 1.0, 0.0, n_poses=3)
    out = F.interpolate_poses(poses, [0.0, 1.0, 2.0, 0.5])
    np.testing.assert_allclose(out[:3], poses, atol=1e-12)
    np.testing.assert_allclose(out[3], arc_poses(0.5, 1.0, 0.0, n_poses=5)[1], atol=1e-12)


def test_fill_holes_and_errors():
    ring = shapely.box(0, 0, 3, 3).difference(shapely.box(1, 1, 2, 2))
    assert F.fill_holes(ring).equals(shapely.box(0, 0, 3, 3))
    lib = analytic_library(a3_deg=[0.0])
    with pytest.raises(ValueError):
        F.footprint_from_library(lib, lib.primitives[0], margin_m=-0.1)
    with pytest.raises(ValueError):
        F.resolve_body_model(lib, "nonsense")
    with pytest.raises(ValueError):
        F.resolve_body_model(lib, "gm")  # the analytic robot has no GM morphology
    assert F.resolve_body_model(lib) == "bulk"


def test_instantaneous_body_bulk_model_is_the_grown_rectangle():
    lib = analytic_library(a3_deg=[0.0])
    body = F.instantaneous_body(lib, margin_m=0.0)
    assert body.equals(F.bulk_rectangle(lib))


# -- the GM body ----------------------------------------------------------------

def _gm_points(lib, prim, u):
    """World (start-frame) vertices of every segment rectangle and leg end at fractional sample u."""
    poses = F.interpolate_poses(prim.poses, u)
    rects, legs, radius = F.gm_body_parts(lib, prim, 2 * np.pi * u / (prim.poses.shape[0] - 1))
    return np.concatenate([F._place(poses, rects).reshape(-1, 2), F._place(poses, legs).reshape(-1, 2)]), radius


@pytest.mark.parametrize("pid", ["f-20.0_k0.0", "f+0.0_k0.0", "b+20.0_k0.0"])
def test_gm_footprint_covers_the_body_at_fine_phases(pid):
    lib = gm_library()
    assert F.resolve_body_model(lib) == "gm"
    prim = lib.by_id(pid)
    fp = F.footprint_from_library(lib, prim, margin_m=0.0)
    u = np.linspace(0.0, prim.poses.shape[0] - 1.0, 1601)
    pts, radius = _gm_points(lib, prim, u)
    assert np.all(shapely.covers(fp.buffer(TOL), shapely.points(pts)))
    assert np.all(shapely.covers(fp.buffer(TOL), _rects(lib, prim.poses)))
    # The GM body (legs) reaches outside the bulk rectangle sweep: the footprint is larger.
    bulk_only = F.footprint_from_library(
        PrimitiveLibrary(robot={k: lib.robot[k] for k in ("name", "n_segments", "segment_length_m", "body_length_m", "body_width_m")},
                         gait=dict(lib.gait, leg_template="none"), provenance=lib.provenance, primitives=lib.primitives),
        prim, margin_m=0.0)
    assert fp.area > bulk_only.area * 1.2


def test_gm_instantaneous_body_covers_every_phase():
    lib = gm_library()
    prim = lib.by_id("f+20.0_k0.0")
    body = F.instantaneous_body(lib, prim, margin_m=0.01)
    phases = np.linspace(0.0, 2 * np.pi, 500)
    rects, legs, _ = F.gm_body_parts(lib, prim, phases)
    pts = np.concatenate([rects.reshape(-1, 2), legs.reshape(-1, 2)])
    assert np.all(shapely.covers(body, shapely.points(pts)))
    assert body.covers(F.bulk_rectangle(lib))


def test_invalid_gm_robot_falls_back_to_bulk_with_leg_span():
    lib = gm_library(a3_deg=(0.0,))
    robot = dict(lib.robot)
    robot["leg_length_m"] = -1.0  # not a valid GM robot any more
    robot["leg_span_m"] = 0.5
    unk = PrimitiveLibrary(robot=robot, gait=lib.gait, provenance=lib.provenance, primitives=lib.primitives)
    assert F.resolve_body_model(unk) == "bulk"
    fp = F.footprint_from_library(unk, unk.primitives[0], margin_m=0.0)
    reach = 0.25
    assert fp.bounds[3] == pytest.approx(reach, abs=1e-6)


def test_primitive_by_id_string():
    lib = analytic_library(a3_deg=[5.0])
    p: Primitive = lib.primitives[0]
    assert F.footprint_from_library(lib, p.id).equals(F.footprint_from_library(lib, p))


def test_shipped_library_footprints_cover_the_body():
    from arcnav.primitives.library import default_library_path, load_library

    path = default_library_path()
    assert path.exists(), f"no shipped library at {path}"
    lib = load_library(path)
    model = F.resolve_body_model(lib)
    picks = [lib.primitives[0], lib.primitives[len(lib) // 2], lib.primitives[-1]]
    for prim in picks:
        fp = F.footprint_from_library(lib, prim, margin_m=0.0)
        u = np.linspace(0.0, prim.poses.shape[0] - 1.0, 801)
        assert np.all(shapely.covers(fp.buffer(TOL), _rects(lib, F.interpolate_poses(prim.poses, u)))), prim.id
        if model == "gm":
            pts, _ = _gm_points(lib, prim, u)
            assert np.all(shapely.covers(fp.buffer(TOL), shapely.points(pts))), prim.id


def test_library_wide_instantaneous_body_covers_every_primitive():
    lib = gm_library(a3_deg=(-20.0, -12.0, -4.0, 0.0, 6.0, 14.0, 20.0))
    body = F.instantaneous_body(lib, None, margin_m=0.0, n_phases=32, max_exact=2)  # built from a subset
    phases = np.linspace(0.0, 2 * np.pi, 32, endpoint=False)
    for prim in lib.primitives:
        rects, legs, radius = F.gm_body_parts(lib, prim, phases)
        pts = F._outline_samples(rects, legs, radius)
        assert np.all(shapely.covers(body.buffer(TOL), shapely.points(pts))), prim.id
