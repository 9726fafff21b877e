"""Control-channel commands the `Emulator` API sends to the server process."""
from __future__ import annotations

from typing import Any

from firmware_sim.yamlfile import SimConfigError

_PHYSICAL = {"present_position", "hardware_error_status", "present_temperature"}


def _servo(server: Any, servo_id: int) -> Any:
    for s in server.bus.servos:
        if s.id == servo_id:
            return s
    raise KeyError(f"no servo with id {servo_id} (ids: {sorted(s.id for s in server.bus.servos)})")


def set_register(server: Any, servo_id: int, name: str, value: float) -> None:
    """Poke a register (no access checks) or a physical quantity, for tests."""
    s = _servo(server, servo_id)
    if name == "present_position":
        s.q = float(value) + s.origin      # the shaft where Present Position reads `value`
        s.traj_x = s.q
    elif name == "hardware_error_status" or name == "status":
        s.hw_error = int(value)
    elif name == "present_temperature":
        s.temp_c = float(value)
    elif name in s.table.registers:
        reg = s.table.registers[name]
        data = s.table.encode(name, int(value))
        if reg.writable:
            s.apply_write(reg.addr, data)      # the firmware's side effects, without its checks
        else:
            s.mem[reg.addr:reg.addr + reg.size] = data
            s.refresh_params()
        server.bus.reindex()
    else:
        raise KeyError(f"servo {servo_id} ({s.table.model}) has no register {name!r}")
    if server.bus.hand is not None:
        server.bus.hand.poked(server.bus.servos, server.bus.now)
    s.publish()


def dispatch(server: Any, msg: tuple) -> tuple[str, Any]:
    cmd, *args = msg
    bus = server.bus
    if cmd not in ("ping", "stop", "ids"):
        server.drain_input()          # what the SDK sent before this call comes first
    try:
        if cmd == "ping":
            return "ok", server.path
        if cmd == "joint_angles":
            if bus.hand is None:
                raise RuntimeError("joint_angles() needs a simulated hand: start the emulator with hand=...")
            bus.refresh(force=True)
            return "ok", bus.hand.joint_angles_deg()
        if cmd == "tendons":
            if bus.hand is None:
                raise RuntimeError("tendons() needs a simulated hand")
            bus.refresh(force=True)
            return "ok", bus.hand.tendon_state()
        if cmd == "servo":
            bus.refresh(force=True)
            return "ok", _servo(server, int(args[0])).snapshot()
        if cmd == "ids":
            return "ok", [s.id for s in bus.servos]
        if cmd == "set_register":
            bus.refresh(force=True)
            set_register(server, int(args[0]), str(args[1]), args[2])
            return "ok", None
        if cmd == "inject":
            bus.faults.add(str(args[0]))
            return "ok", None
        if cmd == "clear_faults":
            bus.faults.clear()
            return "ok", None
        if cmd == "step_mode":
            if args:
                bus.refresh(force=True)
                bus.clock.set_step_mode(bool(args[0]))
            return "ok", bus.clock.step_mode
        if cmd == "advance":
            t = bus.clock.advance(float(args[0]))
            bus.advance_to(t, force=True)
            if server.trace is not None:
                server.trace.flush()            # a test may read the file while the run goes on
            return "ok", t
        if cmd == "now":
            return "ok", bus.clock.now()
        if cmd == "stats":
            return "ok", dict(server.stats)
        if cmd == "events":
            return "ok", list(bus.events)
        if cmd == "stop":
            server.running = False
            return "ok", None
        return "err", f"unknown command {cmd!r}"
    except (KeyError, ValueError, RuntimeError, SimConfigError) as exc:
        return "err", f"{type(exc).__name__}: {exc.args[0] if exc.args else exc}"
