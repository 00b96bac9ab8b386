# Servo map of the 5-segment robophysical model (arcnav.servomap v1).
#
# AN EXAMPLE TO EDIT FOR A REAL ROBOT: the IDs, signs, zero offsets and limits
# below are chosen, not measured. For your robot set every servo's ID, the sign
# that makes a positive joint angle turn the joint the documented way (yaw: CCW
# seen from above; shoulder: foot forward; step: foot up), and zero_ticks so that
# 0 rad is the straight body / leg perpendicular / foot down; then run
# `arcnav robot check --port /dev/ttyUSB0 --servo-map THIS_FILE`.
# ticks = zero_ticks + sign * angle_rad * 4096 / (2 pi), clamped to [min_ticks, max_ticks].
format: arcnav.servomap
version: 1
robot: robophysical
n_segments: 5
description: 5 segments, 4 yaw + 4 pitch (2XL430), 10 shoulder + 10 step (XL430), 1 antenna (XL430)
port:
  baud_rate: 1000000
  protocol: 2.0
control_rate_hz: 50        # joint targets per second (200 ticks per 4 s cycle)
read_every: 1              # read present positions every tick
step_lift_deg: 25          # stepping angle at mid-swing (sin^2 profile, 0 in stance)
limits:
  min_voltage_v: 10.0
  max_voltage_v: 12.8
  max_temperature_c: 70
  max_tracking_error_deg: 15   # a servo further than this from its goal (stalled, blocked) is a fault
  tracking_lag_s: 0.2          # ... from every goal of the last 0.2 s (a loaded servo follows a fast goal late;
                               #     assumed: the plant's yaw servos lag <= 0.16 s when a turn reverses)
fault_actions:               # per limit: stop the run (default) or only warn; a lost servo always stops
  hardware_error: stop
  voltage: stop
  temperature: stop
  tracking_error: stop
joints:
  # body yaw (horizontal) joints, head to tail: one axis of a 2XL430 per joint, +-90 deg
  - {name: yaw_1, id: 1, model: 2XL430, sign: 1, zero_ticks: 2048, min_ticks: 1024, max_ticks: 3072}
  - {name: yaw_2, id: 2, model: 2XL430, sign: 1, zero_ticks: 2048, min_ticks: 1024, max_ticks: 3072}
  - {name: yaw_3, id: 3, model: 2XL430, sign: 1, zero_ticks: 2048, min_ticks: 1024, max_ticks: 3072}
  - {name: yaw_4, id: 4, model: 2XL430, sign: 1, zero_ticks: 2048, min_ticks: 1024, max_ticks: 3072}
  # body pitch (vertical) joints: the other axis of the same 2XL430, +-45 deg (held at 0: planar gait)
  - {name: pitch_1, id: 11, model: 2XL430, sign: 1, zero_ticks: 2048, min_ticks: 1536, max_ticks: 2560}
  - {name: pitch_2, id: 12, model: 2XL430, sign: 1, zero_ticks: 2048, min_ticks: 1536, max_ticks: 2560}
  - {name: pitch_3, id: 13, model: 2XL430, sign: 1, zero_ticks: 2048, min_ticks: 1536, max_ticks: 2560}
  - {name: pitch_4, id: 14, model: 2XL430, sign: 1, zero_ticks: 2048, min_ticks: 1536, max_ticks: 2560}
  # leg rotation (shoulder), legs 0..4 from the head; right servos mounted mirrored (sign -1), +-60 deg
  - {name: shoulder_L0, id: 21, model: XL430, sign: 1, zero_ticks: 2048, min_ticks: 1365, max_ticks: 2731}
  - {name: shoulder_R0, id: 22, model: XL430, sign: -1, zero_ticks: 2048, min_ticks: 1365, max_ticks: 2731}
  - {name: shoulder_L1, id: 23, model: XL430, sign: 1, zero_ticks: 2048, min_ticks: 1365, max_ticks: 2731}
  - {name: shoulder_R1, id: 24, model: XL430, sign: -1, zero_ticks: 2048, min_ticks: 1365, max_ticks: 2731}
  - {name: shoulder_L2, id: 25, model: XL430, sign: 1, zero_ticks: 2048, min_ticks: 1365, max_ticks: 2731}
  - {name: shoulder_R2, id: 26, model: XL430, sign: -1, zero_ticks: 2048, min_ticks: 1365, max_ticks: 2731}
  - {name: shoulder_L3, id: 27, model: XL430, sign: 1, zero_ticks: 2048, min_ticks: 1365, max_ticks: 2731}
  - {name: shoulder_R3, id: 28, model: XL430, sign: -1, zero_ticks: 2048, min_ticks: 1365, max_ticks: 2731}
  - {name: shoulder_L4, id: 29, model: XL430, sign: 1, zero_ticks: 2048, min_ticks: 1365, max_ticks: 2731}
  - {name: shoulder_R4, id: 30, model: XL430, sign: -1, zero_ticks: 2048, min_ticks: 1365, max_ticks: 2731}
  # leg stepping (lift through a rigid linkage): 0 = foot down, + lifts; -10..+60 deg
  - {name: step_L0, id: 31, model: XL430, sign: 1, zero_ticks: 2048, min_ticks: 1934, max_ticks: 2731}
  - {name: step_R0, id: 32, model: XL430, sign: -1, zero_ticks: 2048, min_ticks: 1365, max_ticks: 2162}
  - {name: step_L1, id: 33, model: XL430, sign: 1, zero_ticks: 2048, min_ticks: 1934, max_ticks: 2731}
  - {name: step_R1, id: 34, model: XL430, sign: -1, zero_ticks: 2048, min_ticks: 1365, max_ticks: 2162}
  - {name: step_L2, id: 35, model: XL430, sign: 1, zero_ticks: 2048, min_ticks: 1934, max_ticks: 2731}
  - {name: step_R2, id: 36, model: XL430, sign: -1, zero_ticks: 2048, min_ticks: 1365, max_ticks: 2162}
  - {name: step_L3, id: 37, model: XL430, sign: 1, zero_ticks: 2048, min_ticks: 1934, max_ticks: 2731}
  - {name: step_R3, id: 38, model: XL430, sign: -1, zero_ticks: 2048, min_ticks: 1365, max_ticks: 2162}
  - {name: step_L4, id: 39, model: XL430, sign: 1, zero_ticks: 2048, min_ticks: 1934, max_ticks: 2731}
  - {name: step_R4, id: 40, model: XL430, sign: -1, zero_ticks: 2048, min_ticks: 1365, max_ticks: 2162}
  # force-sensing antenna on the head (optional): held straight ahead, its present load is the contact force
  - {name: antenna, id: 50, model: XL430, sign: 1, zero_ticks: 2048, min_ticks: 1536, max_ticks: 2560, length_m: 0.15, side_offset_m: 0.02, stall_torque_nm: 1.4, contact_force_n: 0.5, stop_force_n: 2.0}
