# A slalom through three baffles: the gaps alternate top / bottom, so the
# route is a chain of S-bends (CCW, CW, CCW, CW).
format: arcnav.map
version: 1
name: baffles
description: >
  Three 0.3 m thick baffles, 7.5 m apart, leave 4 m gaps alternately at the
  top and the bottom of a 10 m wide hall; every gap needs a turn one way and
  then the other.
bounds: [0.0, 0.0, 30.0, 10.0]
resolution_m: 0.05
obstacles:
  boxes:
    - {centre: [7.5, 3.0], size: [0.3, 6.0], yaw_deg: 0}    # gap at the top (y 6 - 10)
    - {centre: [15.0, 7.0], size: [0.3, 6.0], yaw_deg: 0}   # gap at the bottom (y 0 - 4)
    - {centre: [22.5, 3.0], size: [0.3, 6.0], yaw_deg: 0}   # gap at the top again
scenario:
  start: [2.0, 2.5, 0.0]
  goal: [28.0, 4.0, 0.0]
  goal_tolerance: {xy_m: 0.4, theta_deg: 45}
