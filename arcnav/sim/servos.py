"""The plant's servo bus: the physics standing where the Dynamixel bus stands.

:class:`MujocoBus` implements :class:`arcnav.robot.bus.ServoBus` on a
:class:`~arcnav.sim.plant.Plant`. Everything goes through the plant's *true
wiring* (a servo map: IDs, signs, zero offsets, tick limits), exactly as ticks
go through a real robot's mounting, so a robot driven with a wrong servo map
walks wrong:

* **goal position** (ticks): clamped to the servo's own position limits (its
  EEPROM ``min/max_ticks``), turned into the joint angle by the true mounting
  (``angle = sign (ticks - zero) 2 pi / 4096``) and given to the joint's
  position actuator (the physics file's gains);
* **present position** (ticks): the joint angle back through the mounting,
  rounded to the 12-bit encoder;
* **present load** (0.1 % of the rated stall torque, signed in the servo's
  frame): the motor's torque, i.e. the actuator's output (its PWM share,
  limited to +/- the stall torque scaled by the input voltage) minus the
  back-EMF ``stall / no-load speed x joint speed`` (applied as joint damping
  while torque is on);
* **input voltage**: the supply minus the drop over a shared supply
  resistance at the total current (idle current + stall current x |torque| /
  stall torque per servo); **temperature**: a first-order model heated by
  ``I^2 R`` (``R`` = rated voltage / stall current), ``time_constant_s`` and
  ``thermal_resistance_k_per_w`` from the physics file;
* **hardware errors, latched, torque dropped** as the XL430's default
  shutdown does: overheating (0x04) at the file's ``shutdown_temperature_c``,
  overload (0x20) when the output stays saturated for ``overload.time_s``; an
  input voltage outside the servo's limits sets 0x01 without shutdown. A
  servo with a latched error keeps its torque off (``set_torque(True)`` does
  not enable it) until :meth:`reboot`.

Torque off removes the actuator's force and the back-EMF damping (a limp
joint with only its gear friction). There are no bus delays: a read returns
the state at the current simulation time.

:meth:`inject` makes faults happen (tests, demonstrations): ``overheat``,
``overload``, ``undervoltage``, ``stall`` (the joint jams), ``drop`` (the
servo stops answering).
"""
from __future__ import annotations

import math
from collections.abc import Iterable, Mapping

import numpy as np

from arcnav.robot.bus import TorqueOffReport
from arcnav.robot.dynamixel_bus import HardwareError
from arcnav.robot.servomap import MODELS, TICKS_PER_TURN, ServoMap
from arcnav.robot.xl430 import (
    ERROR_INPUT_VOLTAGE,
    ERROR_OVERHEATING,
    ERROR_OVERLOAD,
    FAULT_KINDS,
    SHUTDOWN_DEFAULT,
    torque_allowed,
    voltage_error,
)
from arcnav.sim.mjcf import joint_kind
from arcnav.sim.plant import Plant

__all__ = ["MujocoBus", "ERROR_INPUT_VOLTAGE", "ERROR_OVERHEATING", "ERROR_OVERLOAD", "FAULT_KINDS"]

_SHUTDOWN = SHUTDOWN_DEFAULT   # the XL430's default Shutdown register (0x34: arcnav.robot.xl430)
_K = TICKS_PER_TURN / (2.0 * math.pi)


class MujocoBus:
    """A :class:`~arcnav.robot.bus.ServoBus` whose servos are the plant's actuated joints (module doc).

    Parameters
    ----------
    plant : Plant
    wiring : ServoMap, optional
        The true wiring (default: the plant's).
    port_name : str
        Shown in errors, like a serial port's name.
    """

    def __init__(self, plant: Plant, wiring: ServoMap | None = None, port_name: str | None = None) -> None:
        self.plant = plant
        self.wiring = wiring or plant.wiring
        self.port_name = port_name or f"mujoco:{plant.robot.name}"
        servos = self.wiring.all_servos
        self.ids = tuple(s.id for s in servos)
        self._servo = {s.id: s for s in servos}
        self._col = {s.id: k for k, s in enumerate(servos)}
        ph = plant.physics
        missing = sorted({s.model for s in servos} - set(ph.servos))
        if missing:
            raise HardwareError(self.port_name, None, f"the physics file {ph.source} has no servo model {', '.join(missing)}")
        self._model = [ph.servos[s.model] for s in servos]
        self._act = np.array([plant.actuator[s.name] for s in servos])
        self._qadr = np.array([plant.qpos_adr[s.name] for s in servos])
        self._dadr = np.array([plant.dof_adr[s.name] for s in servos])
        self._sign = np.array([s.sign for s in servos], dtype=float)
        self._zero = np.array([s.zero_ticks for s in servos], dtype=float)
        self._lo = np.array([s.min_ticks for s in servos])
        self._hi = np.array([s.max_ticks for s in servos])
        self._stall = np.array([mm.stall_torque_nm for mm in self._model])
        self._kb = np.array([mm.back_emf_nm_s_per_rad for mm in self._model])
        self._i_stall = np.array([mm.stall_current_a for mm in self._model])
        self._v_rated = np.array([mm.rated_voltage_v for mm in self._model])
        self._r_wind = self._v_rated / self._i_stall
        self._friction0 = np.array(plant.model.dof_frictionloss[self._dadr])
        self._open = True
        self._supply_v = ph.electrical.supply_voltage_v
        m, d = plant.model, plant.data
        # cached views into MuJoCo's arrays (the hot path reads and writes them every control tick)
        self._ctrl, self._qpos, self._qvel, self._force = d.ctrl, d.qpos, d.qvel, d.actuator_force
        self._frange, self._damping, self._frictionloss = m.actuator_forcerange, m.dof_damping, m.dof_frictionloss
        self._update_every_s = 0.1           # the electrical / thermal / overload model runs at 10 Hz
        self._last_keys: list[int] | None = None
        self._last_cols = np.zeros(0, dtype=np.int64)
        self._pending_s = 0.0
        self._applied_v = math.nan
        self.reset_state()
        plant.add_monitor(self._monitor)

    # -- state ---------------------------------------------------------------------------------
    def reset_state(self) -> None:
        """Power-up state: torque off, no errors, ambient temperature, goals at the present positions."""
        n = len(self.ids)
        self._torque = np.zeros(n, dtype=bool)
        self._errors = np.zeros(n, dtype=np.int64)
        self._temp = np.full(n, self.plant.physics.thermal.ambient_c)
        self._sat_s = np.zeros(n)
        self._dropped = np.zeros(n, dtype=bool)
        self._jammed = np.zeros(n, dtype=bool)
        self._voltage = self._supply_v
        self._goal = self._present_ticks_array()
        self._frictionloss[self._dadr] = self._friction0
        self._pending_s = 0.0
        self._apply()

    def hold_present(self, plant: Plant | None = None) -> None:
        """Torque on, goals = the joints' present angles (the robot standing as placed; for ``Plant.reset``)."""
        self.reset_state()
        self._torque[:] = True
        self._goal = self._present_ticks_array()
        self._ctrl[self._act] = self._qpos[self._qadr]   # hold the exact placed shape (no tick rounding)
        self._apply()

    def _present_ticks_array(self) -> np.ndarray:
        q = self._qpos[self._qadr]
        return np.rint(self._zero + self._sign * q * _K).astype(np.int64)

    def _on(self) -> np.ndarray:
        return self._torque & torque_allowed(self._errors, _SHUTDOWN)

    def _apply(self) -> None:
        """Push torque state and voltage into the model (force range, back-EMF damping)."""
        on = self._on()
        lim = np.where(on, self._stall * np.clip(self._voltage / self._v_rated, 0.0, 1.2), 0.0)
        self._frange[self._act, 0] = -lim
        self._frange[self._act, 1] = lim
        self._damping[self._dadr] = np.where(on, self._kb, 0.0)
        self._applied_v = self._voltage
        self._lim = lim

    def _motor_torque(self) -> np.ndarray:
        return np.where(self._on(), self._force[self._act] - self._kb * self._qvel[self._dadr], 0.0)

    def _monitor(self, plant: Plant, dt_s: float) -> None:
        self._pending_s += dt_s
        if self._pending_s >= self._update_every_s - 1e-12:
            dt, self._pending_s = self._pending_s, 0.0
            self._update(dt)

    def _update(self, dt_s: float) -> None:
        """Voltage, temperature, overload timing and latched errors over the last ``dt_s``."""
        ph = self.plant.physics
        on = self._on()
        tau = self._motor_torque()
        i_motor = np.where(on, self._i_stall * np.minimum(np.abs(tau) / self._stall, 1.5), 0.0)
        i_total = float(i_motor.sum()) + ph.electrical.idle_current_a * len(self.ids)
        self._voltage = self._supply_v - ph.electrical.supply_resistance_ohm * i_total
        th = ph.thermal
        a = min(1.0, dt_s / th.time_constant_s)
        self._temp += a * (th.ambient_c + th.thermal_resistance_k_per_w * (i_motor * i_motor * self._r_wind) - self._temp)
        sat = on & (self._lim > 0) & (np.abs(self._force[self._act]) >= 0.999 * self._lim)
        self._sat_s = np.where(sat, self._sat_s + dt_s, 0.0)
        before = self._errors.copy()
        if self._temp.max() >= th.shutdown_temperature_c:
            self._errors |= np.where(self._temp >= th.shutdown_temperature_c, ERROR_OVERHEATING, 0)
        if self._sat_s.max() >= ph.overload_time_s:
            self._errors |= np.where(self._sat_s >= ph.overload_time_s, ERROR_OVERLOAD, 0)
        self._errors |= voltage_error(self._voltage)
        if (self._errors != before).any() or abs(self._voltage - self._applied_v) > 0.05:
            self._apply()   # the force limit follows the voltage; a new shutdown error drops the torque

    # -- ServoBus ------------------------------------------------------------------------------
    @property
    def is_open(self) -> bool:
        return self._open

    @property
    def alerts(self) -> frozenset[int]:
        """Servos with a latched hardware error (their status packets would carry the alert bit)."""
        if not self._errors.any():
            return frozenset()
        return frozenset(i for k, i in enumerate(self.ids) if self._errors[k] and not self._dropped[k])

    def close(self) -> None:
        self._open = False

    def _check(self, ids: Iterable[int] | None = None) -> None:
        if not self._open:
            raise HardwareError(self.port_name, None, "the port is closed")
        for i in (ids if ids is not None else ()):
            if i not in self._col:
                raise HardwareError(self.port_name, int(i), "no such servo on the bus")
            if self._dropped[self._col[i]]:
                raise HardwareError(self.port_name, int(i), "[TxRxResult] There is no status packet!")

    def _check_all(self, what: str) -> None:
        self._check()
        if self._dropped.any():
            k = int(np.flatnonzero(self._dropped)[0])
            raise HardwareError(self.port_name, self.ids[k], f"sync read of {what} failed: [TxRxResult] There is no status packet!")

    def ping_all(self, names: Mapping[int, str] | None = None) -> dict[int, int]:
        self._check()
        missing = [i for k, i in enumerate(self.ids) if self._dropped[k]]
        if missing:
            label = ", ".join(f"{i} ({names[i]})" if names and i in names else str(i) for i in missing)
            raise HardwareError(self.port_name, None, f"{len(missing)} of {len(self.ids)} servo(s) do not answer: ID {label}")
        return {i: MODELS[self._servo[i].model] for i in self.ids}

    def set_position_mode(self) -> None:
        self.set_torque(False)

    def set_torque(self, on: bool, ids: Iterable[int] | None = None) -> None:
        sel = list(self.ids if ids is None else ids)
        self._check(sel)
        for i in sel:
            k = self._col[i]
            if on and not self._torque[k]:
                self._goal[k] = self._present_ticks_array()[k]   # enabling torque holds the present position
                self._ctrl[self._act[k]] = self._to_rad(k, self._goal[k])
            self._torque[k] = bool(on) and bool(torque_allowed(self._errors[k], _SHUTDOWN))
        self._apply()

    def torque_off_all(self, budget_s: float | None = None, clock: object = None) -> TorqueOffReport:
        """Torque off at once (the plant's servos answer every packet): ``budget_s`` and ``clock`` are not needed."""
        if not self._open:
            return TorqueOffReport(confirmed_off=(), may_be_powered=self.ids, attempts=0, notes=("the port is closed",))
        self._torque[:] = False
        self._apply()
        gone = tuple(i for k, i in enumerate(self.ids) if self._dropped[k])
        ok = tuple(i for k, i in enumerate(self.ids) if not self._dropped[k])
        # a servo that left the bus cannot confirm; in the plant its torque is off all the same
        return TorqueOffReport(confirmed_off=ok, may_be_powered=gone, attempts=1,
                               notes=tuple(f"servo {i} does not answer" for i in gone))

    def recover(self) -> None:
        """Nothing to recover: the plant's bus has no port state."""

    def reboot(self, servo_id: int) -> None:
        """The REBOOT instruction: clears the servo's latched errors; torque comes back off."""
        self._check([servo_id])
        k = self._col[servo_id]
        self._errors[k] = 0
        self._sat_s[k] = 0.0
        self._torque[k] = False
        self._apply()

    def _to_rad(self, k: int, ticks: float) -> float:
        return float(self._sign[k] * (float(ticks) - self._zero[k]) / _K)

    def write_goal_ticks(self, goals: Mapping[int, int]) -> None:
        self._check()
        keys = list(goals)
        if keys != self._last_keys:      # the robot writes the same servos in the same order every tick
            self._last_keys = keys
            self._last_cols = np.fromiter((self._col[i] for i in keys), dtype=np.int64, count=len(keys))
        cols = self._last_cols
        t = np.clip(np.fromiter(goals.values(), dtype=np.int64, count=len(keys)), self._lo[cols], self._hi[cols])
        if self._dropped.any():
            live = ~self._dropped[cols]
            cols, t = cols[live], t[live]
        self._goal[cols] = t
        self._ctrl[self._act[cols]] = self._sign[cols] * (t - self._zero[cols]) / _K

    def read_present_ticks(self) -> dict[int, int]:
        self._check_all("present position")
        return dict(zip(self.ids, self._present_ticks_array().tolist(), strict=True))

    def read_present_tick(self, servo_id: int) -> int:
        self._check([servo_id])
        return int(self._present_ticks_array()[self._col[servo_id]])

    def read_status_all(self) -> dict[int, tuple[int, float, int]]:
        self._check_all("hardware error status")
        v = round(self._voltage, 1)
        return {i: (int(self._errors[k]), v, int(round(self._temp[k]))) for k, i in enumerate(self.ids)}

    def read_hardware_error(self, servo_id: int) -> int:
        self._check([servo_id])
        return int(self._errors[self._col[servo_id]])

    def read_load_permille(self, servo_id: int) -> int:
        self._check([servo_id])
        k = self._col[servo_id]
        if not self._torque[k] or not torque_allowed(self._errors[k], _SHUTDOWN):
            return 0
        tau = float(self._force[self._act[k]]) - float(self._kb[k]) * float(self._qvel[self._dadr[k]])
        return int(min(1000, max(-1000, round(self._sign[k] * tau / self._stall[k] * 1000.0))))

    def read_torque_enabled(self, servo_id: int) -> bool:
        self._check([servo_id])
        k = self._col[servo_id]
        return bool(self._torque[k] and torque_allowed(self._errors[k], _SHUTDOWN))

    # -- extras (not in ServoBus) ----------------------------------------------------------
    def goal_ticks(self) -> dict[int, int]:
        return dict(zip(self.ids, self._goal.tolist(), strict=True))

    def temperatures_c(self) -> dict[int, float]:
        return dict(zip(self.ids, self._temp.tolist(), strict=True))

    @property
    def voltage_v(self) -> float:
        return float(self._voltage)

    def inject(self, servo_id: int, kind: str) -> None:
        """Make a fault happen now (module doc): one of :data:`FAULT_KINDS`."""
        if kind not in FAULT_KINDS:
            raise ValueError(f"unknown fault {kind!r} (one of {', '.join(FAULT_KINDS)})")
        k = self._col[servo_id]
        th = self.plant.physics.thermal
        if kind == "overheat":
            self._temp[k] = th.shutdown_temperature_c + 1.0
            self._errors[k] |= ERROR_OVERHEATING
        elif kind == "overload":
            self._errors[k] |= ERROR_OVERLOAD
        elif kind == "undervoltage":
            self._supply_v = 8.5
        elif kind == "stall":
            self._jammed[k] = True
            self._frictionloss[self._dadr[k]] = 1e3   # the joint jams: nothing moves it
        elif kind == "drop":
            self._dropped[k] = True
        self._apply()

    def kinds(self) -> dict[int, str]:
        """``{id: joint kind}`` (yaw, pitch, shoulder, step, antenna)."""
        return {i: joint_kind(self._servo[i].name) for i in self.ids}
