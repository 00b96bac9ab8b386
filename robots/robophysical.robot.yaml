# The robophysical model of the seed paper: its morphology, its gait period and its other files.
# Format: arcnav.robot v1 (docs/robot.md). Lengths in metres, masses in kg; read by arcnav.gm.robot.
# The seed gives N = 5 and the total length (about 1.2 m); widths, hip width and leg length are assumed
# (hip width 0.5 Ls, leg length 0.6 Ls as in ../shared/docs/gm-model.md's prototype). Markers: at the
# centres of the head and the last segment. Loads (the `static` model only): 25 % of the mass in the legs
# and a foot stiffness of kp / l^2 = 40 N m/rad / (0.144 m)^2 = 1929 N/m, a leg held up by a
# position-servoed stepping joint (the MuJoCo study of ../shared/docs/mujoco-plant.md). All assumed
# (docs/gm-analysis.md).
format: arcnav.robot
version: 1
robot:
  name: robophysical
  description: "5-segment robophysical model of the seed paper (about 1.2 m, 2 kg); widths, legs, leg mass and foot stiffness assumed"
  n_segments: 5
  segment_length_m: 0.24
  segment_width_m: 0.10
  hip_width_m: 0.12
  leg_length_m: 0.144
  mass_kg: 2.0
  leg_mass_fraction: 0.25
  foot_stiffness_n_per_m: 1929.0
default_gait:                 # laid over the derived default gait (arcnav.gm.robot.default_gait)
  period_s: 4.0
physics: robophysical.physics.yaml     # beside this file
servo_map: robophysical.servos.yaml
