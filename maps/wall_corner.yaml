# The paper's S-shaped run (Fig. "wall_following" A): the robot walks toward a
# wall, steers CCW to pass its end, then CW to straighten out beyond it.
format: arcnav.map
version: 1
name: wall-corner
description: >
  A 7 m wall stands in the way of the straight line from start to goal; the
  route turns CCW around the wall's end and then CW (an S), as the
  robophysical model did in open loop by flipping the sign of A3.
bounds: [0.0, 0.0, 14.0, 12.0]
resolution_m: 0.05
obstacles:
  boxes:
    # the wall: 0.3 m thick, from the floor's lower edge up to y = 7
    - {centre: [6.0, 3.5], size: [0.3, 7.0], yaw_deg: 0}
    # a pillar in the far corner, to keep the exit honest
    - {centre: [12.5, 1.5], size: [1.0, 1.0], yaw_deg: 0}
scenario:
  start: [2.0, 3.0, 0.0]
  goal: [11.0, 9.0, 0.0]
  goal_tolerance: {xy_m: 0.4, theta_deg: 30}
