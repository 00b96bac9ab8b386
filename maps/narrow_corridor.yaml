# A corridor 2.6 m wide (about twice the robot's 1.2 m length) with a dog-leg:
# CCW into the slanted section, CW out of it.
format: arcnav.map
version: 1
name: narrow-corridor
description: >
  A corridor 2.6 m wide (2.3 m across its slanted section) that steps up
  3 m over a 6 m slanted section (27 deg), so the robot must turn CCW then CW with arcs of about 1.5-3 m
  radius while keeping clear of both walls.
bounds: [0.0, 0.0, 24.0, 10.0]
resolution_m: 0.05
obstacles:
  polygons:
    # lower wall
    - [[0.0, 0.0], [24.0, 0.0], [24.0, 5.0], [15.0, 5.0], [9.0, 2.0], [0.0, 2.0]]
    # upper wall
    - [[0.0, 4.6], [9.0, 4.6], [15.0, 7.6], [24.0, 7.6], [24.0, 10.0], [0.0, 10.0]]
scenario:
  start: [1.5, 3.3, 0.0]
  goal: [22.5, 6.3, 0.0]
  goal_tolerance: {xy_m: 0.4, theta_deg: 30}
