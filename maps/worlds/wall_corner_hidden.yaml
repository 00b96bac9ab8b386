# The TRUE world of the closed-loop demo (`arcnav run maps/wall_corner.yaml --world
# maps/worlds/wall_corner_hidden.yaml`): the wall-corner map plus a crate that the planning
# map does not have, standing on the planned route's final straight leg. The robot's
# antennae feel it, the executor adds the contacts to its map, backs off and replans around it.
format: arcnav.map
version: 1
name: wall-corner-hidden
description: >
  maps/wall_corner.yaml plus a 0.6 x 0.6 m crate at (9.3, 9.2), unknown to the planner,
  on the route the lattice planner takes with the default library.
bounds: [0.0, 0.0, 14.0, 12.0]
resolution_m: 0.05
obstacles:
  boxes:
    - {centre: [6.0, 3.5], size: [0.3, 7.0], yaw_deg: 0}
    - {centre: [12.5, 1.5], size: [1.0, 1.0], yaw_deg: 0}
    # the hidden crate
    - {centre: [9.3, 9.2], size: [0.6, 0.6], yaw_deg: 0}
scenario:
  start: [2.0, 3.0, 0.0]
  goal: [11.0, 9.0, 0.0]
  goal_tolerance: {xy_m: 0.4, theta_deg: 30}
