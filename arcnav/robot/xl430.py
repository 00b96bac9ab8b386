"""The XL430 servo (ROBOTIS XL430-W250 / 2XL430), as arcnav models it: one place for the facts every model of it uses.

The bus emulator (:mod:`arcnav.robot.emulator`), the physics plant's servos (:mod:`arcnav.sim.servos`) and the
real bus (:mod:`arcnav.robot.dynamixel_bus`) read the same control table, the same hardware error bits and the
same shutdown rule from here:

* **hardware errors** (control table 70): input voltage (0x01), overheating (0x04), motor encoder (0x08),
  electrical shock (0x10), overload (0x20). An error is *latched*: it stays until a reboot.
* **shutdown** (control table 63, factory value 0x34: overheating, electrical shock, overload): a latched
  error whose bit is in the shutdown register drops the torque, and the torque cannot be switched back on
  until a reboot (:func:`torque_allowed`). An input voltage error is reported but does not shut down.
* **voltage limits** (control table 32/34, 0.1 V units): 6.0 .. 14.0 V; outside them the servo latches 0x01
  (:func:`voltage_error`).
* **injectable faults** (:data:`FAULT_KINDS`): what the emulator and the plant can be told to do to a servo.

Pure and cheap: no imports beyond the standard library (numpy arrays work where ints do).
"""
from __future__ import annotations

from typing import Any

__all__ = ["ADDR", "ERROR_INPUT_VOLTAGE", "ERROR_OVERHEATING", "ERROR_MOTOR_ENCODER", "ERROR_ELECTRICAL_SHOCK",
           "ERROR_OVERLOAD", "HARDWARE_ERROR_BITS", "SHUTDOWN_DEFAULT", "MIN_VOLTAGE_V", "MAX_VOLTAGE_V",
           "TEMPERATURE_LIMIT_C", "STALL_OVERLOAD_S", "FAULT_KINDS", "MODEL_NUMBERS", "torque_allowed",
           "voltage_error"]

#: XL430 / 2XL430 control table (address, size in bytes) of what arcnav uses.
ADDR = {
    "model_number": (0, 2), "firmware_version": (6, 1), "id": (7, 1), "baud_rate": (8, 1),
    "operating_mode": (11, 1), "temperature_limit": (31, 1), "max_voltage_limit": (32, 2),
    "min_voltage_limit": (34, 2), "max_position_limit": (48, 4), "min_position_limit": (52, 4),
    "shutdown": (63, 1), "torque_enable": (64, 1), "led": (65, 1), "status_return_level": (68, 1),
    "hardware_error_status": (70, 1), "goal_position": (116, 4), "moving": (122, 1), "present_load": (126, 2),
    "present_velocity": (128, 4), "present_position": (132, 4), "present_input_voltage": (144, 2),
    "present_temperature": (146, 1),
}
MODEL_NUMBERS = {"XL430": 1060, "2XL430": 1090}

ERROR_INPUT_VOLTAGE = 0x01
ERROR_OVERHEATING = 0x04
ERROR_MOTOR_ENCODER = 0x08
ERROR_ELECTRICAL_SHOCK = 0x10
ERROR_OVERLOAD = 0x20
#: The hardware error bits by name (as messages say them).
HARDWARE_ERROR_BITS = {ERROR_INPUT_VOLTAGE: "input voltage", ERROR_OVERHEATING: "overheating",
                       ERROR_MOTOR_ENCODER: "motor encoder", ERROR_ELECTRICAL_SHOCK: "electrical shock",
                       ERROR_OVERLOAD: "overload"}
#: The factory Shutdown register: overheating, electrical shock and overload drop the torque.
SHUTDOWN_DEFAULT = ERROR_OVERHEATING | ERROR_ELECTRICAL_SHOCK | ERROR_OVERLOAD   # 0x34

MIN_VOLTAGE_V = 6.0          # control table 34 default (60 x 0.1 V)
MAX_VOLTAGE_V = 14.0         # control table 32 default (140 x 0.1 V)
TEMPERATURE_LIMIT_C = 72     # control table 31 default
#: A stalled motor with torque on latches an overload after this long (the emulator's rule; the plant
#: takes its own from the physics file, the saturation time of the servo model).
STALL_OVERLOAD_S = 2.0

#: Faults the emulator and the plant can inject into a servo (the emulator also has bus-wide ``silent``).
FAULT_KINDS = ("overheat", "undervoltage", "overload", "stall", "drop")


def torque_allowed(errors: Any, shutdown: Any = SHUTDOWN_DEFAULT) -> Any:
    """Whether torque may be on with these latched ``errors``: no error bit in the ``shutdown`` register.

    Works on ints and on numpy integer arrays (element-wise).
    """
    return (errors & shutdown) == 0


def voltage_error(voltage_v: float, lo_v: float = MIN_VOLTAGE_V, hi_v: float = MAX_VOLTAGE_V) -> int:
    """The error bit an input voltage latches: :data:`ERROR_INPUT_VOLTAGE` outside ``[lo_v, hi_v]``, else 0."""
    return 0 if lo_v <= voltage_v <= hi_v else ERROR_INPUT_VOLTAGE
