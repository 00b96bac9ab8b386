# Physics of Major Tom (Ground Control Robotics) for the MuJoCo plant (arcnav.physics v1).
#
# The morphology (5 segments of 0.36 x 0.15 m, hips at +-0.09 m, 0.216 m legs, 10 kg) comes from
# the GM robot `major_tom` (arcnav/gm/robot.py; the seed gives 5 links, 1.8 m, 10 kg); this file
# adds what physics needs. Nothing about Major Tom's actuators is published: the servo map's model
# names (XL430 / 2XL430) stand for larger actuators here, with assumed values. Every value
# has an entry in `sources` at the end: "datasheet ...", "seed paper ...", "study ..." (the
# feasibility study ../shared/docs/mujoco-plant.md) or "assumed ..." (nobody here measured it:
# treat as a parameter; `arcnav sim info` lists them).
format: arcnav.physics
version: 1
robot: major_tom
servo_map: robophysical.servos.yaml      # the same 5-segment wiring (IDs, signs, zeros, limits) as the robophysical model
description: Major Tom (5 links, 1.8 m, 10 kg), actuators assumed (PH54-class), rubber feet assumed

body:
  segment_height_m: 0.06                 # box height of a segment
  leg_mass_fraction: 0.25                # share of the total mass in the 10 legs
  shin_length_m: 0.09                    # vertical shin below the horizontal thigh
  foot_radius_m: 0.015                   # sphere foot
  leg_radius_m: 0.009                    # thigh / shin capsules (they touch obstacles, never the floor)
  antenna_radius_m: 0.002                # antenna rod
  antenna_mass_kg: 0.01
  antenna_spring_nm_per_rad: 1.5         # the spring-loaded joint half-way along the antenna
  antenna_spring_damping_nm_s_per_rad: 0.002

joints:                                  # servo position loop as seen at the joint
  yaw:      {kp_nm_per_rad: 1100.0, kv_nm_s_per_rad: 55.0, armature_kg_m2: 0.07, frictionloss_nm: 0.05}
  pitch:    {kp_nm_per_rad: 1100.0, kv_nm_s_per_rad: 55.0, armature_kg_m2: 0.07, frictionloss_nm: 0.05}
  shoulder: {kp_nm_per_rad: 300.0, kv_nm_s_per_rad: 15.0, armature_kg_m2: 0.015, frictionloss_nm: 0.03}
  step:     {kp_nm_per_rad: 300.0, kv_nm_s_per_rad: 15.0, armature_kg_m2: 0.015, frictionloss_nm: 0.03}
  antenna:  {kp_nm_per_rad: 3.0, kv_nm_s_per_rad: 0.01, armature_kg_m2: 0.0001, frictionloss_nm: 0.0}

servos:                                  # by the servo map's model names (standing for Major Tom's actuators)
  XL430:  {stall_torque_nm: 40.0, no_load_speed_rad_s: 3.0, stall_current_a: 9.0, rated_voltage_v: 12.0}
  2XL430: {stall_torque_nm: 40.0, no_load_speed_rad_s: 3.0, stall_current_a: 9.0, rated_voltage_v: 12.0}

electrical:
  supply_voltage_v: 12.0
  supply_resistance_ohm: 0.01            # battery + harness, shared by all servos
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
    carpet:   {friction: 0.6, solref: [0.02, 1.0], description: "the seed paper's lab carpet"}
    linoleum: {friction: 0.3, solref: [0.02, 1.0], description: "smooth hard floor"}
    dirt:     {friction: 0.7, solref: [0.04, 1.0], solimp: [0.8, 0.95, 0.005, 0.5, 2.0], description: "packed soil, a little soft"}
    leaves:   {friction: 0.45, solref: [0.05, 1.0], solimp: [0.7, 0.9, 0.01, 0.5, 2.0], description: "leaf litter, soft and slippery"}
    rugose:
      friction: 0.7
      solref: [0.03, 1.0]
      description: rough outdoor ground (the paper's rugose tests), a seeded random height field
      heightfield: {rms_height_m: 0.008, correlation_length_m: 0.10, cell_m: 0.02}

sources:
  body.segment_height_m: assumed (the robophysical value x 1.5)
  body.leg_mass_fraction: assumed (as the robophysical model)
  body.shin_length_m: assumed (the robophysical value x 1.5)
  body.foot_radius_m: assumed (the robophysical value x 1.5)
  body.leg_radius_m: assumed
  body.antenna_radius_m: assumed
  body.antenna_mass_kg: assumed
  body.antenna_spring_nm_per_rad: assumed
  body.antenna_spring_damping_nm_s_per_rad: assumed
  joints: assumed (the robophysical values scaled by the torque a 5 times heavier, 1.5 times longer robot needs, about 7.5; the antenna as on the robophysical model)
  servos: assumed (Major Tom's actuators are not published; a Dynamixel-P PH54-200-class actuator, 40 N m stall and 3 rad/s no-load, about what the scaled gait needs on carpet; an XM540-class 10.6 N m servo lags over 15 deg)
  electrical.supply_voltage_v: assumed (a 12 V supply, inside the servo map's 10-12.8 V limits)
  electrical.supply_resistance_ohm: assumed
  electrical.idle_current_a: assumed (an XL430's 52 mA standby current)
  thermal.ambient_c: assumed
  thermal.thermal_resistance_k_per_w: assumed (no thermal data is published for the XL430)
  thermal.time_constant_s: assumed
  thermal.shutdown_temperature_c: assumed (the Dynamixel X series' default Temperature Limit, 72 C)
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
  terrains: assumed (rubber feet, carpet 0.6; the seed paper names carpet and outdoor grounds but gives no friction or softness; these are typical values, not measurements)
