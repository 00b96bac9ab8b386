# Ground Control Robotics' Major Tom, the paper's second robot (5 links, 1.8 m, 10 kg).
# Format: arcnav.robot v1 (docs/robot.md). Widths, legs, leg mass and foot stiffness are assumed: the
# robophysical model scaled by 1.5 in length, with the same relative foot sink W / (k l), so
# k = 1929 * 5 / 1.5 = 6430 N/m (docs/gm-analysis.md). It has no servo map of its own yet: its physics
# file uses the robophysical wiring (issue 26 asks for Major Tom's).
format: arcnav.robot
version: 1
robot:
  name: major_tom
  description: "Ground Control Robotics' Major Tom (5 links, 1.8 m, 10 kg); widths, legs, leg mass and foot stiffness assumed"
  n_segments: 5
  segment_length_m: 0.36
  segment_width_m: 0.15
  hip_width_m: 0.18
  leg_length_m: 0.216
  mass_kg: 10.0
  leg_mass_fraction: 0.25
  foot_stiffness_n_per_m: 6430.0
default_gait:                 # laid over the derived default gait (arcnav.gm.robot.default_gait)
  period_s: 4.0
physics: major_tom.physics.yaml
servo_map: robophysical.servos.yaml
