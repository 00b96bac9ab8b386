"""Reference figures of a physics plant, to check the GM model's predictions against.

Until arcnav has its own physics plant, the reference is the feasibility study of a MuJoCo model of
the robophysical robot reported in ``../shared/docs/mujoco-plant.md`` (free chain of 5 box segments,
2.0 kg, 25 % legs, position-servoed joints, stepping hinge 40 N m/rad at a 0.144 m leg, elliptic
friction cone, driven by arcnav's own joint targets of the library gait: period 4 s, delta 113 deg,
antiphase legs, duty 0.5, shoulder 30 deg, 25 deg step lift; k1 = 0, forward, mean of 4 cycles).
These are that document's numbers, copied as data (not computed here and not fitted to anything).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from arcnav.gm.robot import TurningProfile

__all__ = ["PlantCase", "PLANT_SOURCE", "PLANT_FRICTIONS", "plant_cases", "plant_profiles"]

PLANT_SOURCE = "../shared/docs/mujoco-plant.md (MuJoCo feasibility study; table 'What it does')"
PLANT_FRICTIONS = (0.3, 0.6, 1.0)


@dataclass(frozen=True)
class PlantCase:
    """One measured gait: profile name, A3 (deg), and per friction (0.3, 0.6, 1.0) dx (BL) and dtheta (deg).

    ``None`` where the study gives no figure. ``gm_loads_dtheta_deg``: the study's GM force balance fed
    with the plant's own per-phase loads (mu 0.6), where reported.
    """

    profile: str
    a3_deg: float
    dx_bl: tuple[float | None, float | None, float | None]
    dtheta_deg: tuple[float | None, float | None, float | None]
    gm_loads_dtheta_deg: float | None = None


def plant_profiles() -> dict[str, TurningProfile]:
    """The turning profiles the study ran (peak |f| = 1, so ``A3`` bounds ``|w3|``)."""
    b = math.radians(20.0)
    c, s = math.cos(b), math.sin(b)
    return {
        "-0.733 + 0.267 cos 2phi (first shipped)": TurningProfile.harmonic_wave(2, math.pi / 2, offset=-c / (c + s),
                                                                               sin_amplitude=s / (c + s)),
        "A3 sin(phi)": TurningProfile.sin(),
        "constant": TurningProfile.constant(1.0),
        "(2 + cos 2phi)/3": TurningProfile.harmonic_wave(2, math.pi / 2, offset=2.0 / 3.0, sin_amplitude=1.0 / 3.0),
    }


def plant_cases() -> tuple[PlantCase, ...]:
    """The study's measurements (``../shared/docs/mujoco-plant.md``)."""
    shipped = "-0.733 + 0.267 cos 2phi (first shipped)"
    return (
        PlantCase(shipped, 0.0, (0.201, 0.198, 0.192), (-0.02, 0.00, 0.07)),
        PlantCase(shipped, 5.0, (0.200, 0.198, 0.191), (-2.56, -3.60, -4.00)),
        PlantCase(shipped, 10.0, (0.201, 0.194, 0.184), (-2.51, -3.87, -4.76)),
        PlantCase(shipped, 20.0, (0.202, 0.195, 0.181), (-2.49, -4.87, -6.41)),
        PlantCase("A3 sin(phi)", 20.0, (0.095, 0.084, 0.073), (0.00, 0.00, 0.00)),
        PlantCase("constant", 20.0, (None, None, None), (None, 9.43, None), gm_loads_dtheta_deg=9.34),
        PlantCase("(2 + cos 2phi)/3", 20.0, (None, None, None), (None, 4.0, None), gm_loads_dtheta_deg=8.4),
    )
