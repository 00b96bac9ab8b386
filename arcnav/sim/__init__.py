"""Physics plants: the robot in MuJoCo, standing where the Dynamixel bus stands.

* :mod:`arcnav.sim.physics` -- the physics files (``robots/<robot>.physics.yaml``), every value's source;
* :mod:`arcnav.sim.world` -- a map's obstacles, edge walls and rough ground as static geometry;
* :mod:`arcnav.sim.mjcf` -- the MJCF generated from the GM morphology, the physics file and the wiring;
* :mod:`arcnav.sim.plant` -- the MuJoCo model: stepping, the body frame, contacts;
* :mod:`arcnav.sim.servos` -- :class:`MujocoBus`, the :class:`arcnav.robot.bus.ServoBus` of the plant;
* :mod:`arcnav.sim.tracker` -- the overhead tracker stand-in and the physics clock;
* :mod:`arcnav.sim.robot` -- :func:`open_mujoco_robot`: ``DynamixelRobot`` on the plant;
* :mod:`arcnav.sim.experiment` -- the seed paper's protocol on the plant -> a tracks CSV.

Importing this package imports ``mujoco``.
"""
from arcnav.sim.physics import PhysicsSpec, load_physics, physics_path_for
from arcnav.sim.plant import Plant
from arcnav.sim.robot import MujocoRobot, build_plant, open_mujoco_robot
from arcnav.sim.servos import MujocoBus
from arcnav.sim.tracker import PlantClock, PlantTracker

__all__ = ["PhysicsSpec", "load_physics", "physics_path_for", "Plant", "MujocoBus", "PlantClock", "PlantTracker",
           "MujocoRobot", "open_mujoco_robot", "build_plant"]
