"""``arcnav robot ...``: the Dynamixel servo layer from the command line.

``arcnav robot check --port DEV --servo-map FILE`` pings every servo of the
map and prints each one's model, position, hardware error status, voltage and
temperature as a table; a port that cannot be opened or a servo that does not
answer is one line on stderr and exit 2; a servo outside its limits (error
bits, voltage, temperature, wrong model) is listed and the exit code is 1.

``arcnav robot emulate --servo-map FILE [--fault ID:KIND@T_S ...]`` starts the
protocol 2.0 emulator of every servo of the map on a pseudo-terminal and
prints its path (use it as ``--port``); it runs until Ctrl-C or SIGTERM (or
``--duration-s``). Faults (``overheat``, ``undervoltage``, ``overload``,
``stall``, ``drop``, ``silent=S``; ``T_S`` from the first packet) are injected
as scheduled and printed as they fire; at the end it prints which servos
still have torque on (``torque on: none`` or the IDs).
"""
from __future__ import annotations

import math
import sys
import time

import typer

from arcnav.errors import InputError


def register(app: typer.Typer) -> None:
    """Add the ``robot`` group to ``app``."""
    group = typer.Typer(name="robot", help="Dynamixel servos: check a robot, or emulate one on a pseudo-terminal.",
                        no_args_is_help=True, add_completion=False, pretty_exceptions_enable=False,
                        rich_markup_mode=None)

    @group.command("check")
    def check(
        port: str = typer.Option(..., "--port", metavar="DEV", help="Serial device (e.g. /dev/ttyUSB0, or an emulator's pty)."),
        servo_map: str = typer.Option(..., "--servo-map", metavar="FILE", help="Servo-map YAML (robots/*.servos.yaml)."),
        baud_rate: int | None = typer.Option(None, "--baud-rate", help="Override the servo map's baud rate."),
    ) -> None:
        """Ping every servo of the map and print its status (exit 1 if any is outside its limits)."""
        from rich.console import Console  # noqa: PLC0415
        from rich.table import Table  # noqa: PLC0415

        from arcnav.robot.dynamixel_bus import DynamixelBus, describe_hardware_error  # noqa: PLC0415
        from arcnav.robot.servomap import load_servo_map  # noqa: PLC0415

        smap = load_servo_map(servo_map)
        lim = smap.limits
        names = {s.id: s.name for s in smap.all_servos}
        with DynamixelBus.open(port, smap.ids, baud_rate=baud_rate or smap.baud_rate) as bus:
            models = bus.ping_all(names)
            status = bus.read_status_all()
            ticks = bus.read_present_ticks()
            torque = {i: bus.read_torque_enabled(i) for i in smap.ids}
        table = Table(title=f"{len(smap.ids)} servos on {port}")
        for col in ("joint", "ID", "model", "position deg", "torque", "hardware error", "voltage V", "temp C", "status"):
            table.add_column(col)
        faults = 0
        for s in smap.all_servos:
            bits, volts, temp = status[s.id]
            problems = []
            if models[s.id] != s.model_number:
                problems.append(f"model {models[s.id]} is not {s.model} ({s.model_number})")
            if bits:
                problems.append(describe_hardware_error(bits))
            if not lim.min_voltage_v <= volts <= lim.max_voltage_v:
                problems.append("voltage")
            if temp > lim.max_temperature_c:
                problems.append("temperature")
            if not s.min_ticks <= ticks[s.id] <= s.max_ticks:
                problems.append("outside limits")
            faults += bool(problems)
            table.add_row(s.name, str(s.id), s.model, f"{math.degrees(s.to_rad(ticks[s.id])):+.1f}",
                          "on" if torque[s.id] else "off", f"0x{bits:02x}", f"{volts:.1f}", str(temp),
                          "; ".join(problems) or "ok")
        Console(width=120).print(table)
        if faults:
            print(f"arcnav: error: robot check: {faults} servo(s) with faults", file=sys.stderr, flush=True)
            raise typer.Exit(1)

    @group.command("emulate")
    def emulate(
        servo_map: str = typer.Option(..., "--servo-map", metavar="FILE", help="Servo-map YAML: emulate its servos."),
        speed: float = typer.Option(3000.0, "--speed-ticks-per-s", help="Speed of an emulated servo (ticks/s)."),
        duration_s: float = typer.Option(0.0, "--duration-s", help="Stop after this many seconds (0: until Ctrl-C)."),
        fault: list[str] | None = typer.Option(None, "--fault", metavar="ID:KIND@T_S",
            help="Inject a fault T_S seconds after the first packet: KIND overheat, undervoltage, overload, stall, drop "
                 "or silent=S (the whole bus silent for S s; ID * or any). Repeatable."),
    ) -> None:
        """Emulate the map's servos on a pseudo-terminal; print the device to use as --port."""
        from arcnav.robot.emulator import DynamixelEmulator, FaultSpec  # noqa: PLC0415
        from arcnav.robot.servomap import load_servo_map  # noqa: PLC0415
        from arcnav.signals import SignalGuard  # noqa: PLC0415

        smap = load_servo_map(servo_map)
        if not (speed > 0 and math.isfinite(speed)):
            raise InputError("--speed-ticks-per-s", f"must be a positive number, got {speed}")
        if not (duration_s >= 0 and math.isfinite(duration_s)):
            raise InputError("--duration-s", f"must be zero or positive, got {duration_s}")
        specs = []
        for text in fault or []:
            try:
                specs.append(FaultSpec.parse(text))
            except ValueError as exc:
                raise InputError("--fault", str(exc)) from None
        try:
            emu = DynamixelEmulator.from_servo_map(smap, speed_ticks_per_s=speed, faults=specs)
        except ValueError as exc:
            raise InputError("--fault", f"{exc} (servo map {servo_map})") from None

        def fired(t_s: float, f: FaultSpec) -> None:
            print(f"t={t_s:.3f} s: fault {f}", file=sys.stderr, flush=True)

        emu.on_fault = fired
        with emu, SignalGuard() as guard:
            typer.echo(emu.port_name)
            sys.stdout.flush()
            plan = f"; faults: {', '.join(map(str, specs))}" if specs else ""
            print(f"emulating {len(smap.ids)} servos (IDs {', '.join(map(str, smap.ids))}) on {emu.port_name}{plan};"
                  f" Ctrl-C stops", file=sys.stderr, flush=True)
            t_end = time.monotonic() + duration_s if duration_s > 0 else math.inf
            try:
                while time.monotonic() < t_end:
                    time.sleep(min(0.2, max(0.0, t_end - time.monotonic())))
            except KeyboardInterrupt:
                pass
            with guard.holding():
                on = emu.powered()
                print(f"stopped; torque on: {', '.join(map(str, on)) if on else 'none'}", file=sys.stderr, flush=True)

    app.add_typer(group, name="robot")
