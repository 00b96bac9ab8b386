"""The visual language of arcnav's views: one colour per meaning, shared by every renderer.

Colours are RGBA tuples of ints in 0..255 (Rerun takes them as they are;
:func:`hex_color` gives the ``#rrggbb`` form matplotlib takes). They are
chosen to stay apart on the light-grey free space and the dark occupied cells
of the map image, and from each other:

* **turn sense** of a gait cycle: CCW orange, CW purple, straight green
  (:func:`turn_color`); a plan's path is drawn *as* these arcs, so nothing of
  another colour lies over them;
* **where the robot is**: the executor's estimate blue, the true pose
  (simulation) black, the tracker's observation cyan; the plan in force is the
  turn-sense arcs, superseded plans light grey;
* **the world**: obstacles of the planning map dark red; obstacles only the
  true world has (simulation) dashed dark red until an antenna touches them,
  then solid magenta ("discovered"); the antenna contact points magenta, the
  contact discs the replanner avoided magenta rings; touches of obstacles the
  map already had grey;
* **start and goal**: black and red arrows; the goal tolerance red (a circle
  of the position tolerance, two rays at the heading tolerance).

Pure constants and small functions: nothing here imports rerun or matplotlib.
"""
from __future__ import annotations

__all__ = [
    "RGBA",
    "TURN_CCW", "TURN_CW", "TURN_STRAIGHT", "turn_color", "turn_sense",
    "PATH", "PLAN_PAST", "FOOTPRINT", "BODY_PLAN", "CYCLE_TICK",
    "ESTIMATE", "TRUTH", "OBSERVED",
    "OBSTACLE", "OBSTACLE_HIDDEN", "DISCOVERED", "BOUNDS", "TREE",
    "CONTACT", "CONTACT_DISC", "KNOWN_CONTACT",
    "START", "GOAL", "GOAL_TOLERANCE", "LABEL",
    "SERIES_A3", "SERIES_A3_PLAN", "SERIES_HEADING", "SERIES_DEVIATION", "SERIES_EST_ERROR", "SERIES_SIGMA",
    "SERIES_HEADING_DEVIATION",
    "FREE_U8", "OCCUPIED_U8", "UNKNOWN_U8",
    "hex_color",
]

RGBA = tuple[int, int, int, int]

#: A3 within this of 0 counts as straight (deg).
STRAIGHT_A3_DEG = 1e-9

# -- turn sense (the arcs a plan is made of) ---------------------------------
TURN_CCW: RGBA = (235, 135, 0, 255)
TURN_CW: RGBA = (125, 60, 205, 255)
TURN_STRAIGHT: RGBA = (0, 150, 105, 255)

# -- plans --------------------------------------------------------------------
#: The thin line under the arcs (seen only where an arc is missing).
PATH: RGBA = (60, 60, 60, 255)
#: The dashes laid over a cycle walked backward (the robot is blind walking backward).
BACKWARD: RGBA = (255, 255, 255, 235)
#: Plans the executor replaced.
PLAN_PAST: RGBA = (150, 150, 150, 170)
#: The body footprint a plan sweeps in a cycle.
FOOTPRINT: RGBA = (0, 95, 210, 190)
#: The bulk rectangle moving along a plan on the ``time`` timeline.
BODY_PLAN: RGBA = (0, 45, 130, 255)
#: Dots at the poses where cycles meet.
CYCLE_TICK: RGBA = (30, 30, 30, 255)

# -- where the robot is (runs) --------------------------------------------------
ESTIMATE: RGBA = (0, 95, 210, 255)
TRUTH: RGBA = (20, 20, 20, 255)
OBSERVED: RGBA = (0, 185, 225, 255)

# -- the world ------------------------------------------------------------------
OBSTACLE: RGBA = (160, 25, 25, 255)
OBSTACLE_HIDDEN: RGBA = (160, 25, 25, 230)
DISCOVERED: RGBA = (215, 0, 125, 255)
BOUNDS: RGBA = (90, 90, 90, 255)
TREE: RGBA = (120, 120, 120, 90)
CONTACT: RGBA = (215, 0, 125, 255)
CONTACT_DISC: RGBA = (215, 0, 125, 200)
KNOWN_CONTACT: RGBA = (110, 110, 110, 255)

# -- start, goal, labels ----------------------------------------------------------
#: Black, not green: green is the straight arcs (the start is where the true pose began).
START: RGBA = (25, 25, 25, 255)
GOAL: RGBA = (205, 20, 20, 255)
GOAL_TOLERANCE: RGBA = (205, 20, 20, 220)
#: Text of labels drawn in the map (dark on the light free space).
LABEL: RGBA = (25, 25, 25, 255)

# -- time series (each series has the colour of what it measures in the map) --------
SERIES_A3: RGBA = ESTIMATE
SERIES_A3_PLAN: RGBA = (150, 150, 150, 255)
SERIES_HEADING: RGBA = (0, 95, 210, 255)
SERIES_DEVIATION: RGBA = ESTIMATE
SERIES_HEADING_DEVIATION: RGBA = ESTIMATE
SERIES_EST_ERROR: RGBA = (235, 135, 0, 255)
SERIES_SIGMA: RGBA = (0, 185, 225, 255)

# -- the occupancy image (grey levels) -------------------------------------------
FREE_U8, OCCUPIED_U8, UNKNOWN_U8 = 235, 40, 150


def turn_sense(a3_deg: float, direction: str = "forward", turn_rad: float | None = None) -> str:
    """The sense the heading turns in a cycle: ``"ccw"``, ``"cw"`` or ``"straight"`` (A3 = 0).

    ``turn_rad`` (the cycle's heading change, e.g. :attr:`PlanGeometry.turn_rad`) decides when given:
    a robot may turn CW for A3 > 0 (the MuJoCo plant does), so nothing may assume the sign. Without
    it, the GM model's convention: A3 > 0 turns counter-clockwise walking forward and clockwise
    walking backward (the flipped w1 mirrors the turn).
    """
    if abs(a3_deg) <= STRAIGHT_A3_DEG:
        return "straight"
    if turn_rad is not None:
        return "ccw" if turn_rad > 0 else ("cw" if turn_rad < 0 else "straight")
    ccw = (a3_deg > 0) == (direction != "backward")
    return "ccw" if ccw else "cw"


def turn_color(a3_deg: float, direction: str = "forward", turn_rad: float | None = None) -> RGBA:
    """The colour of a cycle's arc by the sense its heading turns (:func:`turn_sense`)."""
    return {"ccw": TURN_CCW, "cw": TURN_CW, "straight": TURN_STRAIGHT}[turn_sense(a3_deg, direction, turn_rad)]


def hex_color(rgba: RGBA) -> str:
    """``"#rrggbb"`` of an RGBA colour (alpha dropped), for matplotlib."""
    r, g, b = rgba[:3]
    return f"#{r:02x}{g:02x}{b:02x}"
