# A 16 x 12 m room with furniture: tables, a sofa, shelves, chairs, a bin.
format: arcnav.map
version: 1
name: cluttered-room
description: >
  A furnished room; the robot crosses it from the door in the lower-left
  corner to the far right corner, weaving between the furniture (gaps of
  at least 2 m) with arcs to both sides.
bounds: [0.0, 0.0, 16.0, 12.0]
resolution_m: 0.05
obstacles:
  boxes:
    - {centre: [5.0, 3.5], size: [2.4, 1.2], yaw_deg: 0}     # dining table
    - {centre: [3.2, 8.8], size: [2.6, 1.0], yaw_deg: 0}     # sofa
    - {centre: [9.5, 11.6], size: [4.0, 0.8], yaw_deg: 0}    # shelf along the top wall
    - {centre: [10.0, 6.2], size: [1.8, 0.9], yaw_deg: 35}   # desk, at an angle
    - {centre: [15.5, 6.0], size: [1.0, 2.4], yaw_deg: 0}    # cupboard on the right wall
    - {centre: [13.4, 2.0], size: [1.4, 1.4], yaw_deg: 20}   # crate
  circles:
    - {centre: [8.8, 2.0], radius_m: 0.5}                    # armchair
    - {centre: [7.0, 8.4], radius_m: 0.45}                   # round side table
    - {centre: [12.4, 8.6], radius_m: 0.35}                  # bin
  polygons:
    - [[0.0, 5.2], [1.8, 5.2], [1.8, 6.2], [0.0, 6.2]]       # radiator cabinet on the left wall
scenario:
  start: [1.5, 1.5, 30.0]
  goal: [14.2, 10.2, 90.0]
  goal_tolerance: {xy_m: 0.4, theta_deg: 45}
