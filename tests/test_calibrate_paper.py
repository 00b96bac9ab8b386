"""The shipped default: fitted to the paper's published statements, and the planner's default."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from arcnav.errors import InputError
from arcnav.primitives.analytic import analytic_library
from arcnav.primitives.calibration import (
    PAPER_STATEMENTS,
    library_checks,
    measure_library,
    paper_default_library,
    paper_target_dtheta,
)
from arcnav.primitives.library import default_library_path, load_library

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "primitives" / "robophysical.calibrated.json"


def _sim():
    # a simulation that underestimates heading (0.6 deg per deg) with a slowly shrinking step
    return analytic_library(a3_deg=tuple(np.arange(-20.0, 20.5, 1.0)), dtheta_rad=lambda a: math.radians(0.6 * a),
                            gamma_rad=lambda a: math.radians(a / 4.0), step_m=lambda a: 0.3 - 0.0001 * a * a)


def test_target_curve_encodes_the_statements():
    a = np.arange(0.0, 20.5, 0.5)
    d = np.degrees(paper_target_dtheta(a, rho=0.5))
    assert d[-1] == pytest.approx(20.0)                     # 20 deg/cycle at A3 = 20
    lin = a <= 10
    np.testing.assert_allclose(d[lin], d[lin][-1] / 10.0 * a[lin], atol=1e-12)  # linear to 10
    slope = np.diff(d) / 0.5
    assert np.all(np.diff(slope[a[1:] > 10.0]) < 0)          # saturating after 10
    assert slope[-1] == pytest.approx(0.5 * slope[0], rel=0.05)   # rho = slope(20) / slope(<10)
    np.testing.assert_allclose(paper_target_dtheta(-a), -paper_target_dtheta(a))
    for rho, d10 in ((0.0, 40 / 3), (1.0, 10.0)):
        assert math.degrees(paper_target_dtheta(10.0, rho)) == pytest.approx(d10)


def test_paper_default_meets_the_statements_when_measured_like_the_robot():
    sim = _sim()
    res = paper_default_library(sim, rho=0.5)
    cal = res.library
    assert cal.provenance["source"] == "calibrated"
    assert [s["id"] for s in cal.provenance["statements"]] == [s["id"] for s in PAPER_STATEMENTS]
    assert cal.provenance["not_determined"]
    sel = [p for p in cal.select(0.0, "forward") if p.a3_deg >= 0]
    got = measure_library(cal, primitives=sel)
    a3 = np.array([p.a3_deg for p in sel])
    dth = np.degrees([got[p.id].dtheta_rad for p in sel])
    arc = np.array([got[p.id].arc_length_m for p in sel])
    gam = np.degrees([got[p.id].gamma_rad for p in sel])
    assert dth[a3 == 20][0] == pytest.approx(20.0, abs=1e-6)
    np.testing.assert_allclose(dth[a3 <= 10], (20 / 17.5) * a3[a3 <= 10], atol=1e-6)
    s0 = arc[a3 == 0][0]
    assert s0 == pytest.approx(0.3, rel=1e-6)                  # straight step from the simulation
    np.testing.assert_allclose(arc[a3 <= 10], s0, rtol=1e-5)   # constant to 10 deg
    assert np.all(np.diff(arc[a3 >= 10]) < 0)                  # then decaying
    assert arc[-1] == pytest.approx(s0 * 17.5 / 20.0, rel=1e-5)  # s(20) = s0 / c
    assert np.max(np.abs(gam)) <= 4.0 + 1e-6 and np.max(np.abs(gam)) > 3.9  # sim gamma 5 deg clamped
    for p in cal:
        assert p.sigma.dtheta_rad == pytest.approx(math.radians(1.4))
    for key, c in library_checks(cal).items():
        assert c["monotone_dtheta"] and c["monotone_curvature"] and c["mirror_max_error"] < 1e-9, key


def test_paper_default_rejects_a_simulation_that_does_not_turn_monotonically():
    sim = analytic_library(a3_deg=tuple(np.arange(-20.0, 20.5, 5.0)),
                           dtheta_rad=lambda a: math.radians(10.0 * math.sin(math.radians(9.0 * a))))
    with pytest.raises(InputError, match="not positive and strictly increasing"):
        paper_default_library(sim)
    with pytest.raises(InputError, match="must be in"):
        paper_default_library(_sim(), rho=1.0)


def test_shipped_default_is_calibrated_to_the_paper_and_is_the_planner_default():
    assert default_library_path() == SHIPPED
    lib = load_library(SHIPPED)
    prov = lib.provenance
    assert prov["source"] == "calibrated" and "statements" in prov["fitted_to"]
    assert {s["id"] for s in prov["statements"]} >= {"S1", "S2", "S3", "S4", "S5"}
    sel = [p for p in lib.select(0.0, "forward") if p.a3_deg in (0.0, 10.0, 20.0)]
    got = measure_library(lib, primitives=sel)
    d = {p.a3_deg: got[p.id] for p in sel}
    rho = prov["parameters"]["saturation_slope_ratio_rho"]
    assert math.degrees(d[20.0].dtheta_rad) == pytest.approx(20.0, abs=0.01)
    assert d[10.0].dtheta_rad == pytest.approx(paper_target_dtheta(10.0, rho), abs=math.radians(0.01))
    assert abs(math.degrees(d[20.0].gamma_rad)) <= 4.0 + 1e-3
    assert d[10.0].arc_length_m == pytest.approx(d[0.0].arc_length_m, rel=0.01)
    assert d[20.0].arc_length_m < d[10.0].arc_length_m
    for key, c in library_checks(lib).items():
        assert c["monotone_dtheta"] and c["monotone_curvature"], key
