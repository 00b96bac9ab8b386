"""Maps: the :class:`Map` model and the readers of every supported map format.

>>> from arcnav.maps import load_map  # doctest: +SKIP
>>> m = load_map("maps/wall_corner.yaml")  # doctest: +SKIP
"""
from arcnav.maps.load import FORMATS, load_map, load_scenarios, validate_pose, validate_scenario
from arcnav.maps.model import Map, Scenario

__all__ = ["Map", "Scenario", "FORMATS", "load_map", "load_scenarios", "validate_pose", "validate_scenario"]
