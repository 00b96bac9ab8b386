"""Calibrate a simulated primitive library to measured (or published) arcs.

One concept a module: :mod:`.odd_maps` (the monotone odd maps),
:mod:`.correction` (measuring the simulation like the robot, fitting and
applying the correction), :mod:`.pipeline` (:func:`calibrate_library`, the
checks and the report), :mod:`.paper` (the shipped default from the paper's
statements), :mod:`.physical` (the GM parameter fit).

The simulated library is first measured *like the robot is measured*: each
primitive is repeated for three cycles, its head and tail markers are tracked
(noise-free, with the library's own marker model, see
:func:`arcnav.primitives.synthetic_tracks.marker_model_for`) and the same
:func:`arcnav.primitives.measure.measure_trial` gives its circle radius,
heading change, gamma and arc length. The correction then maps these
simulated curves onto the measured ones:

* heading change ``dtheta_cal = g(dtheta_sim)`` and marker curvature
  ``kappa_cal = h(kappa_sim)`` with ``g`` and ``h`` **odd** and **monotone
  non-decreasing** (:class:`MonotoneOddMap`; default a weighted isotonic
  regression through the measured means, interpolated by a monotone PCHIP and
  mirrored; or a parametric ``c1 x + c2 s tanh(x / s)``, or a plain scale);
* ``gamma_cal = gamma_sim + dgamma(x)`` with ``dgamma`` odd, piecewise
  linear through the measured offsets, ``x`` the forward-sense simulated
  heading change (negated for backward cycles);
* each primitive is rebuilt from (arc length, dtheta, gamma): the arc length
  scales by ``[g(x)/x] / [h(k)/k]`` (so ``r dtheta`` stays consistent with
  both corrections; a cycle that does not turn in the simulation takes the
  measured straight step when there is one), the displacement is the arc's
  (:func:`~arcnav.primitives.synthetic_tracks.arc_displacement`), and the
  poses are warped to it keeping the simulated wobble
  (:func:`~arcnav.primitives.synthetic_tracks.warp_poses`);
* ``sigma``: the measured trial-to-trial standard deviations of dtheta, arc
  length and gamma, interpolated over ``|dtheta_sim|`` and propagated through
  the arc displacement's Jacobian to ``(dx, dy)``.

The maps are fitted between marker measurements and applied to body-frame
primitives; :func:`refine_transfer` closes that gap by a short fixed-point
iteration, so the calibrated library, measured like the robot, reproduces
the fitted marker values.

Every A3 of the library is corrected, not only the measured ones: ``g``,
``h``, ``dgamma`` are functions of the *simulated* value, so the simulation's
shape interpolates between measured amplitudes and carries the correction to
``k1`` values and directions without measurements (per ``(k1, direction)``
maps where that setting was measured, else maps pooled over all
measurements). Since ``g``/``h`` are odd and monotone, a mirror-symmetric,
monotone simulation stays mirror-symmetric and monotone.

:func:`paper_default_library` builds the shipped default from the seed
paper's published statements (a constraint fit, no invented data points);
:func:`physical_fit` fits the GM model's uncertain parameters instead.
"""
from __future__ import annotations

from arcnav.primitives.calibration.correction import (
    Correction,
    SettingCorrection,
    apply_correction,
    corrected_primitive,
    fit_correction,
    measure_library,
    refine_transfer,
)
from arcnav.primitives.calibration.odd_maps import MODELS, MonotoneOddMap, OddPiecewise, fit_monotone_odd
from arcnav.primitives.calibration.paper import (
    PAPER_NOT_DETERMINED,
    PAPER_STATEMENTS,
    TOOL,
    paper_default_library,
    paper_target_curvature,
    paper_target_dtheta,
)
from arcnav.primitives.calibration.physical import physical_fit
from arcnav.primitives.calibration.pipeline import CalibrationResult, calibrate_library, correction_items, library_checks

__all__ = [
    "MODELS", "MonotoneOddMap", "fit_monotone_odd", "OddPiecewise", "SettingCorrection", "Correction",
    "measure_library", "fit_correction", "corrected_primitive", "refine_transfer", "apply_correction",
    "library_checks", "correction_items", "CalibrationResult", "calibrate_library", "TOOL",
    "PAPER_STATEMENTS", "PAPER_NOT_DETERMINED", "paper_target_dtheta", "paper_target_curvature",
    "paper_default_library", "physical_fit",
]
