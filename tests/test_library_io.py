"""The primitive-library file: round trips, validation, interpolation, analytic arcs."""
from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from arcnav import se2
from arcnav.errors import InputError
from arcnav.primitives.analytic import analytic_library, arc_poses, primitive_id
from arcnav.primitives.library import arc_parameters, library_to_dict, load_library, save_library


@pytest.fixture()
def lib():
    return analytic_library(gamma_rad=lambda a: np.radians(a) / 20.0)


def test_round_trip_keeps_every_field(tmp_path, lib):
    path = tmp_path / "lib.json"
    save_library(lib, path)
    back = load_library(path)
    assert len(back) == len(lib)
    for a, b in zip(lib, back, strict=True):
        assert a.id == b.id and a.direction == b.direction
        np.testing.assert_allclose(a.displacement, b.displacement, atol=0)
        np.testing.assert_allclose(a.poses, b.poses, atol=1e-6)
        assert (a.radius_m is None) == (b.radius_m is None)
    assert back.extra == lib.extra
    assert dict(back.provenance) == dict(lib.provenance)


def test_arc_parameters_against_an_analytic_arc():
    r, dth = 1.7, math.radians(25)
    poses = arc_poses(r * dth, 1.0 / r, 0.0, 9)
    dx, dy, th = poses[-1]
    np.testing.assert_allclose([dx, dy], [r * math.sin(dth), r * (1 - math.cos(dth))], atol=1e-12)
    radius, gamma, arc = arc_parameters(dx, dy, th)
    assert radius == pytest.approx(r, rel=1e-12)
    assert gamma == pytest.approx(0.0, abs=1e-12)
    assert arc == pytest.approx(r * dth, rel=1e-12)
    assert arc_parameters(0.3, 0.0, 0.0) == (None, 0.0, 0.3)


def test_analytic_arc_is_constant_curvature():
    p = analytic_library().by_id("f+15.0_k0.0")
    # every intermediate pose lies on the circle of the arc's radius about (0, r)
    r = p.radius_m
    d = np.hypot(p.poses[:, 0], p.poses[:, 1] - r)
    np.testing.assert_allclose(d, r, rtol=1e-9)


def test_mirror_symmetry_of_analytic_library(lib):
    for pos in lib.select(0.0, "forward"):
        neg = lib.by_id(primitive_id("forward", -pos.a3_deg, 0.0))
        assert neg.dx_m == pytest.approx(pos.dx_m)
        assert neg.dy_m == pytest.approx(-pos.dy_m)
        assert neg.dtheta_rad == pytest.approx(-pos.dtheta_rad)


def test_interpolation_is_linear_between_neighbours(lib):
    d, nearest = lib.interpolate(7.25, 0.0, "forward")
    lo, hi = lib.by_id("f+7.0_k0.0"), lib.by_id("f+8.0_k0.0")
    np.testing.assert_allclose(d, 0.75 * lo.displacement + 0.25 * hi.displacement)
    assert nearest.id == "f+7.0_k0.0"
    d0, _ = lib.interpolate(8.0, 0.0, "forward")
    np.testing.assert_allclose(d0, hi.displacement)
    with pytest.raises(ValueError):
        lib.interpolate(25.0, 0.0, "forward")


def test_library_is_frozen(lib):
    p = lib.primitives[0]
    with pytest.raises(ValueError):
        p.poses[0, 0] = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.dx_m = 1.0  # type: ignore[misc]
    with pytest.raises(TypeError):
        lib.robot["name"] = "x"  # type: ignore[index]


def _mutations():
    def drop(key):
        def f(d):
            del d[key]
        return f

    def setp(i, key, value):
        def f(d):
            d["primitives"][i][key] = value
        return f

    def setsec(sec, key, value):
        def f(d):
            d[sec][key] = value
        return f

    return [
        ("format", lambda d: d.update(format="something.else"), "format"),
        ("version", lambda d: d.update(version=99), "version"),
        ("no-robot", drop("robot"), "robot"),
        ("robot-not-object", lambda d: d.update(robot=[1, 2]), "robot"),
        ("no-primitives", lambda d: d.update(primitives=[]), "primitives"),
        ("segments-float", setsec("robot", "n_segments", 2.5), "n_segments"),
        ("negative-length", setsec("robot", "body_length_m", -1.0), "body_length_m"),
        ("period-string", setsec("gait", "period_s", "ten"), "period_s"),
        ("zero-period", setsec("gait", "period_s", 0), "period_s"),
        ("provenance", lambda d: d.update(provenance={"source": "guess"}), "provenance"),
        ("direction", setp(3, "direction", "sideways"), "direction"),
        ("dx-missing", lambda d: d["primitives"][0].pop("dx_m"), "dx_m"),
        ("dx-string", setp(0, "dx_m", "0.3"), "dx_m"),
        ("radius-negative", setp(5, "radius_m", -2.0), "radius_m"),
        ("poses-shape", setp(1, "poses", [[0, 0], [1, 1]]), "poses"),
        ("poses-start", setp(1, "poses", [[0.1, 0, 0], [0.3, 0, 0]]), "poses"),
        ("poses-end", setp(1, "poses", [[0, 0, 0], [9.0, 0, 0]]), "poses"),
        ("sigma-partial", setp(2, "sigma", {"dx_m": 0.1}), "sigma"),
        ("sigma-negative", setp(2, "sigma", {"dx_m": -0.1, "dy_m": 0, "dtheta_rad": 0}), "sigma"),
        ("duplicate-id", lambda d: d["primitives"][1].update(id=d["primitives"][0]["id"]), "unique"),
        ("nan", setp(0, "dtheta_rad", float("nan")), "dtheta_rad"),
    ]


@pytest.mark.parametrize("name,mutate,word", _mutations(), ids=[m[0] for m in _mutations()])
def test_malformed_library_names_file_and_problem(tmp_path, lib, name, mutate, word):
    d = library_to_dict(lib)
    mutate(d)
    path = tmp_path / f"{name}.json"
    path.write_text(json.dumps(d))
    with pytest.raises(InputError) as exc:
        load_library(path)
    msg = exc.value.one_line()
    assert str(path) in msg and word in msg and "\n" not in msg


@pytest.mark.parametrize("content,word", [("", "empty"), ("{not json", "JSON"), ("[1, 2]", "object")])
def test_unreadable_library(tmp_path, content, word):
    path = tmp_path / "bad.json"
    path.write_text(content)
    with pytest.raises(InputError, match=word):
        load_library(path)


def test_missing_library_file(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        load_library(tmp_path / "nope.json")


def test_poses_chain_to_displacement(lib):
    for p in lib:
        err = se2.relative(p.displacement, p.poses[-1])
        assert np.abs(err).max() < 1e-9
