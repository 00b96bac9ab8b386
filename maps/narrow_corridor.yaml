# A Z-shaped corridor 2.8 m wide (a bit more than twice the robot's 1.2 m
# length): east, a CCW quarter turn north, a CW quarter turn east again.
format: arcnav.map
version: 1
name: narrow-corridor
description: >
  A corridor 2.8 m wide that runs east, turns north for 7 m, and turns east
  again; each quarter turn fits arcs of about 1-2.5 m radius with the body
  clear of both walls, first CCW, then CW.
bounds: [0.0, 0.0, 20.0, 12.0]
resolution_m: 0.05
obstacles:
  polygons:
    # floor strip and the block right of the vertical leg
    - [[0.0, 0.0], [20.0, 0.0], [20.0, 8.0], [10.0, 8.0], [10.0, 1.0], [0.0, 1.0]]
    # the block left of the vertical leg and the ceiling strip
    - [[0.0, 3.8], [7.2, 3.8], [7.2, 10.8], [20.0, 10.8], [20.0, 12.0], [0.0, 12.0]]
scenario:
  start: [1.5, 2.4, 0.0]
  goal: [18.5, 9.4, 0.0]
  goal_tolerance: {xy_m: 0.4, theta_deg: 30}
