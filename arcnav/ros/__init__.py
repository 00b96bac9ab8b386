"""ROS 2 nodes: arcnav in a robot's ROS graph (the optional extra ``pip install -e '.[ros]'``).

The only package of arcnav that imports ``rclpy`` and the ROS message packages; nothing
else imports it, and this module itself imports neither (``arcnav --help`` and the core
work without the extra). Modules:

* :mod:`.convert` -- messages <-> arcnav values (OccupancyGrid -> :class:`~arcnav.maps.model.Map`
  by the ROS map rules, poses and frames per REP-105, Path / MarkerArray / Odometry of a plan and
  an estimate, antenna WrenchStamped -> contacts, the gait-command JSON);
* :mod:`.params` -- the ROS parameters (declared with descriptions and ranges) that mirror the
  flags of ``arcnav plan`` / ``arcnav run``;
* :mod:`.planner_node` -- ``arcnav ros planner``;
* :mod:`.executor_node` and :mod:`.robots` -- ``arcnav ros executor``: the closed loop of
  ``arcnav run`` on a worker thread, fed from topics;
* :mod:`.sim_node` -- ``arcnav ros sim``: the simulated robot as a driver node (gait commands
  in; completion, pose and antenna wrenches out);
* :mod:`.map_node` -- ``arcnav ros map``: publishes any map file arcnav reads as an OccupancyGrid
  (transient local, as map_server does);
* :mod:`.session` -- one ROS context per process, signals, spinning;
* :mod:`.demo` -- ``arcnav ros demo``: the whole simulated graph in one process.
"""
from __future__ import annotations

from arcnav.errors import InputError

__all__ = ["ROS_EXTRA_HINT", "require_ros"]

ROS_EXTRA_HINT = "pip install -e '.[ros]'"


def require_ros() -> None:
    """Raise :class:`InputError` (one line, exit 2 in the CLI) when rclpy or a message package is missing."""
    try:
        import diagnostic_msgs.msg  # noqa: F401, PLC0415
        import geometry_msgs.msg  # noqa: F401, PLC0415
        import nav_msgs.msg  # noqa: F401, PLC0415
        import rclpy  # noqa: F401, PLC0415
        import std_msgs.msg  # noqa: F401, PLC0415
        import visualization_msgs.msg  # noqa: F401, PLC0415
    except ImportError as exc:
        raise InputError("arcnav ros", f"ROS 2 is not installed ({exc}): {ROS_EXTRA_HINT}") from None
