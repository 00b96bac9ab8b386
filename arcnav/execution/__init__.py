"""Closed-loop execution of plans: a pure per-cycle step plus the runner that owns clock and robot.

* :mod:`.robot_interface` -- the :class:`~.robot_interface.Robot` protocol the
  executor drives, and the values it exchanges with a robot (commands,
  observations, contacts, faults);
* :mod:`.estimator` -- the SE(2) Kalman estimate over whole cycles;
* :mod:`.step` -- the pure ``step(state, observation, env) -> (state, command)``;
* :mod:`.runner` -- owns the robot and the clock, writes the run log;
* :mod:`.signals` -- the signal guard of a run on hardware.
"""
