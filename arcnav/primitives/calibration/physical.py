"""The physical fit: the GM model's uncertain gait parameters fitted to measurements.

:func:`physical_fit` (``arcnav calibrate --physical``) reports whether the
physics explains the data better than the plain correction.
"""
from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from arcnav.errors import InputError
from arcnav.primitives.calibration.pipeline import CalibrationResult, _measure_at, _residual_rows, _summary
from arcnav.primitives.library import PrimitiveLibrary
from arcnav.primitives.measure import Measurement
from arcnav.primitives.synthetic_tracks import (
    MarkerModel,
    marker_model_for,
)

__all__ = ["physical_fit"]


def physical_fit(sim: PrimitiveLibrary, measurements: Sequence[Measurement], plain: CalibrationResult | None = None,
                 grid: Mapping[str, Sequence[Any]] | None = None, steps_per_cycle: int = 180,
                 refine: bool = True, progress: Callable[[int, int], None] | None = None,
                 markers: MarkerModel | None = None) -> dict[str, Any]:
    """Fit the GM model's uncertain gait parameters to the measurements.

    A coarse grid over ``body_leg_phase_rad``, ``duty_factor`` and
    ``leg_template`` (``grid`` overrides it), each candidate simulated with
    :func:`arcnav.primitives.build.build_library` at the measured A3 values
    only, scored by the weighted sum of squared standard-error residuals of
    dtheta and curvature (both measured like the robot); the best grid point
    is refined locally over the two continuous parameters (Nelder-Mead).

    Returns a dict for the report's ``fit.physical`` with the best parameters,
    their residuals and ``explains_better_than_correction`` (compared with
    ``plain``'s residual score when given). Raises :class:`InputError` if the
    library does not describe a GM robot.
    """
    from scipy.optimize import minimize  # noqa: PLC0415

    from arcnav import gm  # noqa: PLC0415
    from arcnav.primitives.build import build_library  # noqa: PLC0415

    try:
        robot = sim.robot_model
        gait0 = gm.gait_from_dict(dict(sim.gait))
    except (InputError, KeyError, TypeError, ValueError) as exc:
        raise InputError("library", f"the physical fit needs a GM-simulated library (robot and gait sections): {exc}") from None
    meas = [m for m in measurements if m.n_trials > 0]
    if not meas:
        raise InputError("measurements", "the physical fit has no measurements to fit")
    grid = dict(grid or {
        "body_leg_phase_rad": list(np.radians(np.arange(0, 360, 45))),
        "duty_factor": [0.4, 0.5, 0.6],
        "leg_template": ["antiphase", "inphase"],
    })
    keys = sorted({(m.k1, m.direction) for m in meas})
    mk = markers if markers is not None else marker_model_for(sim)
    T = sim.period_s

    def score_of(gait) -> tuple[float, list[dict]]:
        a3s = sorted({m.a3_deg for m in meas})
        rows: list[dict] = []
        total = 0.0
        for k1, d in keys:
            lib = build_library(robot, gait, a3_deg=a3s, k1_values=(k1,), directions=(d,),
                                steps_per_cycle=steps_per_cycle, poses_per_cycle=33)
            ms = [m for m in meas if m.k1 == k1 and m.direction == d]
            got = _measure_at(lib, ms, mk, T)
            r = _residual_rows(ms, got)
            rows += r
            total += float(sum(x["dtheta_z"] ** 2 + x["curvature_z"] ** 2 for x in r))
        return total, rows

    cands = [(b, D, tpl) for b in grid["body_leg_phase_rad"] for D in grid["duty_factor"] for tpl in grid["leg_template"]]
    results = []
    for i, (b, D, tpl) in enumerate(cands):
        g = gait0.with_(body_leg_phase_rad=float(b), duty_factor=float(D), leg_template=str(tpl))
        s, _ = score_of(g)
        results.append((s, float(b), float(D), str(tpl)))
        if progress is not None:
            progress(i + 1, len(cands) + (20 if refine else 0))
    results.sort(key=lambda r: r[0])
    best_s, best_b, best_D, best_t = results[0]
    if refine:
        count = [len(cands)]

        def f(q: NDArray[np.float64]) -> float:
            D = float(np.clip(q[1], 0.05, 0.95))
            count[0] += 1
            if progress is not None:
                progress(min(count[0], len(cands) + 20), len(cands) + 20)
            return score_of(gait0.with_(body_leg_phase_rad=float(q[0]), duty_factor=D, leg_template=best_t))[0]

        opt = minimize(f, np.array([best_b, best_D]), method="Nelder-Mead",
                       options={"maxfev": 20, "xatol": 1e-3, "fatol": 1e-3,
                                "initial_simplex": np.array([[best_b, best_D], [best_b + 0.2, best_D],
                                                             [best_b, best_D + 0.05]])})
        if opt.fun < best_s:
            best_s, best_b, best_D = float(opt.fun), float(opt.x[0]), float(np.clip(opt.x[1], 0.05, 0.95))
    best_gait = gait0.with_(body_leg_phase_rad=best_b, duty_factor=best_D, leg_template=best_t)
    _, rows = score_of(best_gait)
    out: dict[str, Any] = {
        "parameters": {"body_leg_phase_rad": best_b, "duty_factor": best_D, "leg_template": best_t},
        "score": best_s,
        "score_definition": "sum over measured settings of dtheta_z^2 + curvature_z^2 (z in standard errors)",
        "residuals": rows, "residual_summary": _summary(rows),
        "grid": {k: [float(v) if not isinstance(v, str) else v for v in vals] for k, vals in grid.items()},
        "grid_scores": [{"score": s, "body_leg_phase_rad": b, "duty_factor": D, "leg_template": t}
                        for s, b, D, t in results[:10]],
        "steps_per_cycle": steps_per_cycle,
        "simulated_gait": {"body_leg_phase_rad": gait0.body_leg_phase_rad, "duty_factor": gait0.duty_factor,
                           "leg_template": gait0.leg_template},
    }
    if plain is not None:
        ps = float(sum(x["dtheta_z"] ** 2 + x["curvature_z"] ** 2 for x in plain.residuals))
        out["correction_score"] = ps
        out["explains_better_than_correction"] = bool(best_s < ps)
        out["note"] = ("the correction has as many free values as measured settings (pchip) or 2-3 (tanh), "
                       "the physical fit 3 (phase, duty factor, template); compare scores with that in mind")
    return out
