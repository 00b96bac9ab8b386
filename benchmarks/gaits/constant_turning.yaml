# The shipped gait with a constant turning wave w3 = A3 (the study's 'constant offset' profile).
# On the MuJoCo plant it turns about 3 x more per cycle than the shipped profile, and the other way
# than the GM model says (benchmarks/bench_physics.py builds its library, runs the plant's experiments
# and calibrates). Every other field is the shipped library's gait.
gait:
  amplitude_rad: 0.5235987755982988
  backward_start_phase_rad: 1.007259155978453
  body_leg_phase_rad: 1.9722220547535925
  duty_factor: 0.5
  k0: 1.0
  leg_template: antiphase
  leg_wave_number: null
  normal_load: equal
  period_s: 4.0
  poses_per_cycle: 33
  shoulder_amplitude_rad: 0.5235987755982988
  solver_eps_rel: 1.0e-06
  start_phase_rad: 2.1343334981480027
  steps_per_cycle: 384
  turning_harmonic: 1
  turning_offset: 1.0
  turning_phase_rad: 0.0
  turning_profile: constant
  turning_sin_amplitude: 0.0
