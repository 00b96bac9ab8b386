# Physics of the 5-segment robophysical model for the MuJoCo plant (arcnav.physics v1).
#
# The morphology (5 segments of 0.24 x 0.10 m, hips at +-0.06 m, 0.144 m legs, 2.0 kg) comes from
# the GM robot `robophysical` (arcnav/gm/robot.py); this file adds what physics needs. Every value
# has an entry in `sources` at the end: "datasheet ...", "seed paper ...", "study ..." (the
# feasibility study ../shared/docs/mujoco-plant.md) or "assumed ..." (nobody here measured it:
# treat as a parameter; `arcnav sim info` lists them).
format: arcnav.physics
version: 1
robot: robophysical
servo_map: robophysical.servos.yaml      # the plant's true wiring (IDs, signs, zeros, limits)
description: robophysical model (seed paper), servos XL430 / 2XL430, plastic feet

body:
  segment_height_m: 0.04                 # box height of a segment
  leg_mass_fraction: 0.25                # share of the total mass in the 10 legs
  shin_length_m: 0.06                    # vertical shin below the horizontal thigh
  foot_radius_m: 0.01                    # sphere foot
  leg_radius_m: 0.006                    # thigh / shin capsules (they touch obstacles, never the floor)
  antenna_radius_m: 0.002                # antenna rod
  antenna_mass_kg: 0.005
  antenna_spring_nm_per_rad: 1.0         # the spring-loaded joint half-way along the antenna
  antenna_spring_damping_nm_s_per_rad: 0.002

joints:                                  # servo position loop as seen at the joint
  yaw:      {kp_nm_per_rad: 150.0, kv_nm_s_per_rad: 7.5, armature_kg_m2: 0.01, frictionloss_nm: 0.01}
  pitch:    {kp_nm_per_rad: 150.0, kv_nm_s_per_rad: 7.5, armature_kg_m2: 0.01, frictionloss_nm: 0.01}
  shoulder: {kp_nm_per_rad: 40.0, kv_nm_s_per_rad: 2.0, armature_kg_m2: 0.002, frictionloss_nm: 0.005}
  step:     {kp_nm_per_rad: 40.0, kv_nm_s_per_rad: 2.0, armature_kg_m2: 0.002, frictionloss_nm: 0.005}
  antenna:  {kp_nm_per_rad: 3.0, kv_nm_s_per_rad: 0.01, armature_kg_m2: 0.0001, frictionloss_nm: 0.0}

servos:                                  # by the servo map's model names
  XL430:  {stall_torque_nm: 1.5, no_load_speed_rad_s: 6.39, stall_current_a: 1.4, rated_voltage_v: 12.0}
  2XL430: {stall_torque_nm: 1.5, no_load_speed_rad_s: 6.39, stall_current_a: 1.4, rated_voltage_v: 12.0}

electrical:
  supply_voltage_v: 12.0
  supply_resistance_ohm: 0.05            # battery + harness, shared by all servos
  idle_current_a: 0.052                  # per servo

thermal:                                 # first-order motor temperature, heated by I^2 R
  ambient_c: 25.0
  thermal_resistance_k_per_w: 10.0
  time_constant_s: 300.0
  shutdown_temperature_c: 72.0           # the servos' own temperature limit: overheating error, torque off

overload:
  time_s: 2.0                            # output saturated this long without a break: overload error, torque off

contact:
  cone: elliptic                         # pyramidal is anisotropic in the world frame (the study's pitfall 1)
  condim: 3
  solref: [0.02, 1.0]
  solimp: [0.9, 0.95, 0.001, 0.5, 2.0]
  impratio: 1.0
  robot_friction: 0.05                   # MuJoCo uses the larger of two geoms' friction: the ground decides
  obstacle_friction: 0.5

simulation:
  timestep_s: 0.002
  integrator: implicitfast
  solver: Newton
  iterations: 50
  monitor_rate_hz: 100                   # body-obstacle contacts and markers are checked at this rate
  settle_s: 0.5                          # the robot stands this long before a run or trial starts

obstacles:
  height_m: 0.3
  wall_thickness_m: 0.2                  # the walls that close the map's edge

tracker:
  marker_noise_m: 0.002                  # per marker and axis (sd), every frame
  camera_fps: 30

terrains:
  default: carpet
  presets:
    carpet:   {friction: 0.5, solref: [0.02, 1.0], description: "the seed paper's lab carpet"}
    linoleum: {friction: 0.3, solref: [0.02, 1.0], description: "smooth hard floor"}
    dirt:     {friction: 0.7, solref: [0.04, 1.0], solimp: [0.8, 0.95, 0.005, 0.5, 2.0], description: "packed soil, a little soft"}
    leaves:   {friction: 0.45, solref: [0.05, 1.0], solimp: [0.7, 0.9, 0.01, 0.5, 2.0], description: "leaf litter, soft and slippery"}
    rugose:
      friction: 0.7
      solref: [0.03, 1.0]
      description: rough outdoor ground (the paper's rugose tests), a seeded random height field
      heightfield: {rms_height_m: 0.008, correlation_length_m: 0.10, cell_m: 0.02}

sources:
  body.segment_height_m: assumed (the study's 0.04 m box)
  body.leg_mass_fraction: assumed (the study's 25 %)
  body.shin_length_m: assumed (the study's 0.06 m shin; with the 1 cm foot it puts the body 7 cm up)
  body.foot_radius_m: assumed (the study's 1 cm sphere)
  body.leg_radius_m: assumed
  body.antenna_radius_m: assumed
  body.antenna_mass_kg: assumed
  body.antenna_spring_nm_per_rad: assumed (a 2 N stop force bends the tip 3 mm)
  body.antenna_spring_damping_nm_s_per_rad: assumed
  joints: assumed (the study's gains kp 150 / 40 / 40 N m/rad, kv = 0.05 kp, armature 0.01 / 0.002; a Dynamixel's position P gain near its maximum register value gives about 140 N m/rad at the joint; the antenna's low gain makes it compliant)
  servos.XL430.stall_torque_nm: datasheet (ROBOTIS XL430-W250-T, 1.5 N m at 12 V)
  servos.XL430.no_load_speed_rad_s: datasheet (XL430-W250-T, 61 rpm at 12 V)
  servos.XL430.stall_current_a: datasheet (XL430-W250-T, 1.4 A at 12 V)
  servos.XL430.rated_voltage_v: datasheet (XL430-W250-T, recommended 11.1-12 V)
  servos.2XL430.stall_torque_nm: datasheet (ROBOTIS 2XL430-W250-T, 1.5 N m at 12 V per axis)
  servos.2XL430.no_load_speed_rad_s: datasheet (2XL430-W250-T, 61 rpm at 12 V)
  servos.2XL430.stall_current_a: datasheet (2XL430-W250-T, 1.4 A at 12 V per axis)
  servos.2XL430.rated_voltage_v: datasheet (2XL430-W250-T)
  electrical.supply_voltage_v: assumed (a 12 V supply, inside the servo map's 10-12.8 V limits)
  electrical.supply_resistance_ohm: assumed
  electrical.idle_current_a: datasheet (XL430-W250-T standby current 52 mA)
  thermal.ambient_c: assumed
  thermal.thermal_resistance_k_per_w: assumed (no thermal data is published for the XL430)
  thermal.time_constant_s: assumed
  thermal.shutdown_temperature_c: datasheet (XL430 control table 31, Temperature Limit, default 72 C)
  overload.time_s: assumed (the e-manual says only 'persistent load that exceeds the maximum output')
  contact.cone: study (elliptic, heading-invariant friction)
  contact.condim: study
  contact.solref: study (0.02 s; 0.005 chatters)
  contact.solimp: assumed (MuJoCo's defaults)
  contact.impratio: assumed (MuJoCo's default)
  contact.robot_friction: assumed (below every terrain, so the terrain's friction applies)
  contact.obstacle_friction: assumed
  simulation.timestep_s: study (2 ms is within 0.15 deg per cycle of 1 ms)
  simulation.integrator: study
  simulation.solver: assumed (MuJoCo's default)
  simulation.iterations: assumed
  simulation.monitor_rate_hz: assumed
  simulation.settle_s: assumed
  obstacles: assumed (walls taller than the robot; the map edge closed by walls as the planner treats it)
  tracker.marker_noise_m: assumed (an overhead camera tracking two markers)
  tracker.camera_fps: assumed (the seed paper's overhead camera rate is not given; 30 fps)
  terrains: assumed (the seed paper names carpet and outdoor grounds but gives no friction or softness; these are typical values, not measurements. Carpet 0.5 because at 0.6 and above the 2 kg model's 1.5 N m yaw servos saturate at A3 = 20 deg, lagging 9-18 deg behind their goals, while the paper's robot walked its carpet arcs)
