"""The servo layer and the robots the executor drives.

* :mod:`arcnav.robot.joints` -- gait -> joint angle targets over a cycle (pure);
* :mod:`arcnav.robot.servomap` -- servo-map files, radians <-> Dynamixel ticks;
* :mod:`arcnav.robot.dynamixel_bus` -- protocol 2.0 bus over dynamixel-sdk;
* :mod:`arcnav.robot.emulator` -- a protocol 2.0 servo emulator on a pseudo-terminal;
* :mod:`arcnav.robot.hardware` -- :class:`~arcnav.robot.hardware.DynamixelRobot`;
* :mod:`arcnav.robot.simulated` -- the simulated robot.

Submodules are imported on demand (the package import stays light: no serial
port or SDK import until a Dynamixel robot is used).
"""
