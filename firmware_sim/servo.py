"""One simulated servo: its control-table memory, write rules, and motor/thermal model.

The register image is a bytearray in the model's byte order, so reads are slices. Writes go
through `check_write` (access, EEPROM lock, range, limit, split-register rules) and `apply_write`
(side effects: torque on, ID and baud changes, goal clamping). Register values the physics needs
are cached as numbers after every write (`_cache`), so a physics step never decodes bytes. Physics
state (shaft, profile, torque, temperature) is published into the image by `publish()`.

Frames (X series, docs/firmware_sim.md "Position frames"): the shaft `q` lives in the hand's frame
(continuous ticks, the frame of the hand config's calibration). The servo reports Present Position
= q − `origin`, where `origin` = the turn count's base (a whole number of turns, set so that Present
Position lies within one turn at power-on, Reboot, a switch to Position Control Mode, torque on in
that mode and Clear Multi-Turn) minus Homing Offset(20); Goal Position is in the same frame.
"""
from __future__ import annotations

import math
import struct

from firmware_sim.publish import Publisher
from firmware_sim.tables import ControlTable, Drive

# write results (each protocol maps them to its own error byte)
W_OK = 0
W_ACCESS = 1      # read-only or undefined address, EEPROM while torque on / locked
W_RANGE = 2       # value outside the register's range
W_LENGTH = 3      # write splits a register or leaves the table
W_LIMIT = 4       # value exceeds the limit register that bounds it
W_FAIL = 5        # could not be carried out (torque on while a shutdown error is latched)

# hardware error bits: Dynamixel Hardware Error Status; Feetech status bits share 1, 4, 0x20
HW_VOLTAGE = 0x01
HW_OVERHEAT = 0x04
HW_ENCODER = 0x08
HW_SHOCK = 0x10
HW_OVERLOAD = 0x20

TWO_PI = 2.0 * math.pi

DXL_PUBLISHED = ["realtime_tick", "moving", "moving_status", "present_pwm", "present_current", "present_load",
                 "present_velocity", "present_position", "velocity_trajectory", "position_trajectory",
                 "present_input_voltage", "present_temperature", "hardware_error_status",
                 "registered_instruction"]
FEE_PUBLISHED = ["present_position", "present_velocity", "present_load", "present_voltage",
                 "present_temperature", "async_write_flag", "status", "moving", "present_current"]
DXL_PUBLISHED_ORDER = ("registered_instruction", "hardware_error_status", "realtime_tick", "moving",
                       "moving_status", "present_pwm", "present_current", "present_velocity",
                       "present_position", "velocity_trajectory", "position_trajectory",
                       "present_input_voltage", "present_temperature")
_X_RUN1 = struct.Struct("<BB")                  # 69 registered instruction, 70 hardware error status
_X_RUN2 = struct.Struct("<HBBhhiiiiHB")         # 120 realtime tick .. 146 present temperature
_PUBLISHERS: dict[str, Publisher] = {}
# bumped whenever a read-only register of any servo in this process may have changed (a publish
# that changed something, a configuration write, a reset): replies to reads of read-only ranges
# are cached against it
STATE_VERSION = [0]
# registers whose values `_cache` turns into numbers; writes to others (LED, gains) skip it
_CACHED = frozenset({
    "id", "baud_rate", "return_delay_time", "status_return_level", "torque_enable", "operating_mode",
    "goal_position", "min_position_limit", "max_position_limit", "temperature_limit", "velocity_limit",
    "profile_velocity", "profile_acceleration", "goal_velocity", "goal_current", "goal_pwm",
    "moving_threshold", "shutdown", "acceleration", "unloading_condition", "overload_torque",
    "protection_time", "current_limit", "pwm_limit", "torque_limit", "max_torque_limit", "homing_offset"})
JOINT_MODE_HOMING = 1024     # Position Control Mode ignores a Homing Offset beyond this (e-manual, Homing Offset(20))
CLEAR_FIRMWARE = 42          # the Clear instruction: X series with firmware v42 or above (e-manual, Protocol 2.0)


def _publisher(table: ControlTable) -> Publisher:
    pub = _PUBLISHERS.get(table.model)
    if pub is None:
        names = DXL_PUBLISHED if table.protocol == "dynamixel" else FEE_PUBLISHED
        pub = _PUBLISHERS[table.model] = Publisher(table, names)
    return pub


class Servo:
    """A servo's registers and physical state."""

    def __init__(self, table: ControlTable, servo_id: int, baud: int) -> None:
        self.table = table
        self.dxl = table.protocol == "dynamixel"
        self.mem = bytearray(table.defaults)
        self.phys = p = table.physics
        self._bo = table.byteorder
        self._fields = {r.name: (r.addr, r.addr + r.size, r.sign == "twos",
                                 (1 << int(r.sign[9:])) if r.sign.startswith("magnitude") else 0)
                        for r in table.registers.values()}
        self.publisher = _publisher(table)
        # the X-series layout (69-70, 120-146) gets a hand-unrolled publish
        self._x_layout = self.dxl and [(a, st.format) for a, st, _ in self.publisher.runs] == [
            (69, "<BB"), (120, "<HBBhhiiiiHB")]
        self.ticks_per_rev = int(p["ticks_per_rev"])
        self.ticks_per_rad = self.ticks_per_rev / TWO_PI
        self.stall_nm = p["stall_torque_nm"]
        self.unit_v = p["velocity_unit_rpm"] * self.ticks_per_rev / 60.0          # ticks/s per unit
        self.unit_a = p["acceleration_unit_rpm2"] * self.ticks_per_rev / 3600.0   # ticks/s^2 per unit
        self.hw_error = 0
        self._last_sig: tuple[float, ...] | None = None
        self.pending: tuple[int, bytes] | None = None
        self.boot_until = -1.0
        self.overload_s = 0.0
        self.temp_c = p["ambient_c"]
        self.torque_nm = 0.0           # tendon load on the shaft (N·m, positive resists reeling in)
        self.q = float(p["position_center"])   # shaft position, ticks
        self.vel = 0.0                 # present velocity, ticks/s
        self.traj_x = self.q           # profile position, ticks
        self.traj_v = 0.0              # profile velocity, ticks/s
        self.stuck = False             # fault: the shaft does not move
        self.limited = False           # the shaft was held back by its torque limit this step
        self.tick_ms = 0.0
        # X-series frames: Present Position = q - origin (module docstring); Feetech: origin 0
        self.frames = self.dxl and "homing_offset" in table.registers and "extended_position" in table.operating_modes
        self.turn_base = 0             # ticks: whole turns counted since power-on
        self.homing = 0                # the Homing Offset in effect (0 when the mode ignores it)
        self.origin = 0.0              # shaft ticks where Present Position reads 0
        self.supports_clear = self.dxl and table.firmware_version >= CLEAR_FIRMWARE
        self.mode: int | None = None
        self._inv_unit_v = 1.0 / self.unit_v
        self._current_scale = p["stall_current_ma"] / p["current_unit_ma"]
        self._volts = round(p["nominal_voltage_v"] / p["voltage_unit_v"])
        self.status_cache: tuple[int, bytes, int, bytes] | None = None   # last status packet sent
        self._goal_reg = g = table.registers["goal_position"]
        self.id_addr = table.registers["id"].addr
        self._bo = table.byteorder
        self._g_addr, self._g_size, self._g_twos = g.addr, g.size, g.sign == "twos"
        self._g_bit = (1 << int(g.sign[9:])) if g.sign.startswith("magnitude") else 0
        self._g_min = g.min if g.min is not None else -(1 << 31)
        self._g_max = g.max if g.max is not None else (1 << 32)
        self._torque_reg = table.registers["torque_enable"]
        self._set("id", servo_id)
        self._set_baud(baud)
        self._cache()

    # --- register helpers -------------------------------------------------------------------
    def get(self, name: str) -> int:
        """A register's value by name (decoded, signed)."""
        addr, end, signed, bit = self._fields[name]
        value = int.from_bytes(self.mem[addr:end], self._bo, signed=signed)
        if bit and value & bit:
            value = -(value & ~bit)
        return value

    def has(self, name: str) -> bool:
        return name in self.table.registers

    def _opt(self, name: str, default: int) -> int:
        return self.get(name) if name in self.table.registers else default

    def _set(self, name: str, value: int) -> None:
        reg = self.table.registers[name]
        self.mem[reg.addr:reg.addr + reg.size] = self.table.encode(name, int(value))

    def _set_baud(self, baud: int) -> None:
        for index, rate in self.table.baud_rates.items():
            if rate == baud:
                self._set("baud_rate", index)
                return
        raise ValueError(f"baud {baud} is not a rate of {self.table.model}; "
                         f"expected one of {sorted(self.table.baud_rates.values())}")

    def _cache(self) -> None:
        """Refresh the numbers derived from registers (called after every non-goal write)."""
        p = self.phys
        self._last_sig = None          # the image may have changed under publish(): rewrite it all
        STATE_VERSION[0] += 1
        self.id = self.get("id")
        self.baud = self.table.baud_rates.get(self.get("baud_rate"), 0)
        self.return_delay_s = self.get("return_delay_time") * 2e-6
        self.status_return_level = self.get("status_return_level")
        self.torque_on = self.get("torque_enable") != 0
        before = self.mode
        self.mode = self._opt("operating_mode", self.table.operating_modes["position"])
        # a mode number the table does not name drives like position mode, without the limit clamp
        self.drive = self.table.drives.get(self.mode)
        self._limited_mode = self.drive is Drive.POSITION     # goal within the position limits
        if self.frames:
            if before is not None and before != self.mode and self.drive is Drive.POSITION:
                self._rebase()             # a switch to Position Control Mode: back within one turn
            self._set_origin()
        self.goal = self.get("goal_position")
        self.pos_min = self.get("min_position_limit")
        self.pos_max = self.get("max_position_limit")
        self.temp_limit = self.get("temperature_limit")
        rpm = p["max_rpm"]
        if self.dxl and self.has("velocity_limit"):
            rpm = min(rpm, self.get("velocity_limit") * p["velocity_unit_rpm"])
        self.vmax = rpm * self.ticks_per_rev / 60.0
        if self.dxl:
            pv = self.get("profile_velocity")
            pa = self.get("profile_acceleration")
            self.prof_v = min(self.vmax, pv * self.unit_v) if pv > 0 else self.vmax
            self.prof_a = pa * self.unit_a if pa > 0 else math.inf
            self.goal_velocity = self._opt("goal_velocity", 0) * self.unit_v
            self.goal_effort = (self._opt("goal_current", 0) if self.drive is Drive.CURRENT
                                else self._opt("goal_pwm", 0))
            self.moving_threshold = self._opt("moving_threshold", 10)
            self.shutdown_mask = self._opt("shutdown", 0x34)
            self.overload_frac = p.get("overload_fraction", 0.9)
            self.overload_hold = p.get("overload_time_s", 1.0)
        else:
            pv = abs(self._opt("goal_velocity", 0))
            acc = self._opt("acceleration", 0)
            self.prof_v = min(self.vmax, pv * self.unit_v) if pv > 0 else self.vmax
            self.prof_a = acc * 100.0 if acc > 0 else math.inf      # STS: 100 steps/s^2 per unit
            self.goal_velocity = self._opt("goal_velocity", 0) * self.unit_v
            self.goal_effort = 0
            self.moving_threshold = 1
            self.shutdown_mask = self._opt("unloading_condition", 0xFF)
            self.overload_frac = self._opt("overload_torque", 80) / 100.0
            self.overload_hold = self._opt("protection_time", 200) * 0.01
        self.tlimit = self._torque_limit()
        self.backdrive_nm = p.get("backdrive_fraction", 0.25) * self.stall_nm

    # --- frames (X series) ------------------------------------------------------------------
    def _rebase(self) -> None:
        """The turn count starts again: Present Position (before the offset) within one turn."""
        if not self.frames:
            return
        q = round(self.q)
        self.turn_base = q - q % self.ticks_per_rev
        self._set_origin()

    def _set_origin(self) -> None:
        offset = self.get("homing_offset") if self.frames else 0
        if self.drive is Drive.POSITION and abs(offset) > JOINT_MODE_HOMING:
            offset = 0                     # ignored in Position Control Mode
        self.homing = offset
        self.origin = float(self.turn_base - offset) if self.frames else 0.0

    def power_on(self) -> None:
        """Power on with the shaft where it is: Present Position within one turn."""
        self._rebase()
        self.publish()

    def clear_multi_turn(self) -> None:
        """Clear (0x10, option 0x01): Present Position back within one turn; the shaft stays."""
        self._rebase()
        self._last_sig = None
        self.publish()

    def present_ticks(self) -> int:
        """What Present Position reports now."""
        return round(self.q - self.origin)

    def refresh_params(self) -> None:
        """Re-read every cached register (after a raw poke)."""
        self._cache()

    @property
    def alarm_bits(self) -> int:
        return self.hw_error

    def snapshot(self) -> dict[str, float | int | bool | str]:
        """Every register by name plus the physics state (for `Emulator.servo`)."""
        self.publish()
        out: dict[str, float | int | bool | str] = {name: self.get(name) for name in self.table.registers}
        out.update(model=self.table.model, shaft_ticks=self.q, velocity_tps=self.vel, load_nm=self.torque_nm,
                   load_fraction=self.torque_nm / self.stall_nm, temperature_c=self.temp_c,
                   hardware_error=self.hw_error, stuck=self.stuck, torque_limited=self.limited,
                   pending_reg_write=self.pending is not None)
        return out

    # --- writes -----------------------------------------------------------------------------
    def check_write(self, addr: int, data: bytes) -> int:
        """Whether a write of `data` at `addr` would be accepted (W_OK) or which error it raises."""
        table = self.table
        plan = table.write_plan(addr, len(data))
        if plan is None:
            return W_LENGTH if addr < table.size else W_ACCESS
        regs, split = plan
        if split:
            return W_LENGTH
        for reg in regs:
            if not reg.writable:
                return W_ACCESS
            if reg.eeprom and (self.torque_on or (not self.dxl and self._locked())):
                return W_ACCESS
            off = reg.addr - addr
            sign = reg.sign
            value = int.from_bytes(data[off:off + reg.size], table.byteorder, signed=sign == "twos")
            if sign[0] == "m":
                bit = 1 << int(sign[9:])
                value = -(value & ~bit) if value & bit else value
            if not reg.in_range(value):
                return W_RANGE
            if reg.limit is not None and abs(value) > self._written_or_current(reg.limit, addr, data):
                return W_LIMIT
            if reg is self._goal_reg and self._refuses_goal(value):
                return W_LIMIT
        return W_OK

    def _refuses_goal(self, value: int) -> bool:
        """Dynamixel Position Control Mode takes a goal only within Min..Max Position Limit (Data
        Limit Error otherwise); Feetech clamps it instead (``_clamp_goal``)."""
        return (self.dxl and self._limited_mode and self.pos_min <= self.pos_max
                and not self.pos_min <= value <= self.pos_max)

    def _locked(self) -> bool:
        return "lock" in self.table.registers and self.get("lock") != 0

    def _written_or_current(self, name: str, addr: int, data: bytes) -> int:
        reg = self.table.registers[name]
        if addr <= reg.addr and reg.addr + reg.size <= addr + len(data):
            off = reg.addr - addr
            return self.table.decode(name, data[off:off + reg.size])
        return self.get(name)

    def apply_write(self, addr: int, data: bytes) -> int:
        """Store an already-checked write and run its side effects. Returns W_OK or W_FAIL."""
        end = addr + len(data)
        goal = self._goal_reg
        if addr == goal.addr and end == goal.addr + goal.size:
            # the hot path: a goal position
            self.mem[addr:end] = data
            self.goal = self.table.decode("goal_position", data)
            self._clamp_goal()
            return W_OK
        result = W_OK
        tq = self._torque_reg
        if addr <= tq.addr < end and self.dxl and data[tq.addr - addr] and self.hw_error & self.shutdown_mask:
            # Dynamixel refuses torque while a shutdown error is latched (cleared by reboot);
            # Feetech re-enables and clears the alarm in _on_torque_on
            i = tq.addr - addr
            data = data[:i] + b"\x00" + data[i + 1:]
            result = W_FAIL
        was_on = self.torque_on
        origin = self.origin
        self.mem[addr:end] = data
        plan = self.table.write_plan(addr, end - addr)        # a checked write: its range is in the table
        regs = plan[0] if plan is not None else ()
        if any(r.name in _CACHED for r in regs):
            self._cache()
        if self.torque_on and not was_on:
            self._on_torque_on()
        if addr <= goal.addr < end:
            self._clamp_goal()
        if self.origin != origin:
            self.publish()                 # Present Position moved with the frame
        return result

    def try_write(self, addr: int, data: bytes) -> int:
        """check_write + apply_write in one call, with a fast path for a plain goal position."""
        if addr == self._g_addr and len(data) == self._g_size:
            if self._g_twos:
                value = int.from_bytes(data, self._bo, signed=True)
            else:
                value = int.from_bytes(data, self._bo)
                if self._g_bit and value & self._g_bit:
                    value = -(value & ~self._g_bit)
            if not self._g_min <= value <= self._g_max:
                return W_RANGE
            if self._limited_mode and not self.pos_min <= value <= self.pos_max and self.pos_min <= self.pos_max:
                if self.dxl:
                    return W_LIMIT
                self.mem[addr:addr + self._g_size] = data
                self.goal = value
                self._clamp_goal()
                return W_OK
            self.mem[addr:addr + self._g_size] = data
            self.goal = value
            return W_OK
        result = self.check_write(addr, data)
        return result if result != W_OK else self.apply_write(addr, data)

    def write_goal4(self, value: int, packet: bytes, at: int, addr: int) -> int:
        """Sync-write fast path: a 4-byte two's-complement goal already unpacked from `packet`."""
        if addr != self._g_addr or self._g_size != 4 or not self._g_twos:
            return self.try_write(addr, packet[at:at + 4])
        if not self._g_min <= value <= self._g_max:
            return W_RANGE
        if self._limited_mode and not self.pos_min <= value <= self.pos_max and self.pos_min <= self.pos_max:
            return W_LIMIT                  # X series only (4-byte goals): refused, as a unicast write is
        self.mem[addr:addr + 4] = packet[at:at + 4]
        self.goal = value
        return W_OK

    def _on_torque_on(self) -> None:
        """Torque on: the profile starts where the shaft is and goal := present (no jump). In
        Position Control Mode the turn count starts again (Present Position within one turn)."""
        if self.drive is Drive.POSITION:
            self._rebase()
        self.traj_x = self.q
        self.traj_v = 0.0
        present = self.present_ticks()
        self._set("goal_position", present)
        self.goal = present
        if not self.dxl and self.hw_error:
            # Feetech: re-enabling torque clears the latched alarm once its cause has gone
            self.hw_error &= HW_OVERHEAT if self.temp_c > self.temp_limit else 0
            self.overload_s = 0.0

    def _clamp_goal(self) -> None:
        """Feetech position mode: the goal is clamped to the min/max position limit registers (a
        Dynamixel refuses it instead: ``_refuses_goal``)."""
        if self.drive is not Drive.POSITION or self.dxl:
            return
        lo, hi, g = self.pos_min, self.pos_max, self.goal
        if lo <= hi and not lo <= g <= hi:
            self.goal = min(max(g, lo), hi)
            self._set("goal_position", self.goal)

    # --- whole-device operations ------------------------------------------------------------
    def reboot(self, now: float) -> None:
        """REBOOT: RAM back to defaults, latched errors cleared, torque off, a brief boot silence."""
        keep = bytes(self.mem)
        self.mem[:] = self.table.defaults
        for reg in self.table.registers.values():
            if reg.eeprom:
                self.mem[reg.addr:reg.addr + reg.size] = keep[reg.addr:reg.addr + reg.size]
        self.hw_error = 0
        self.overload_s = 0.0
        self.pending = None
        self.traj_x = self.q
        self.traj_v = 0.0
        self.boot_until = now + self.phys.get("boot_time_s", 0.05)
        self._cache()
        self._rebase()                     # the turn count does not survive a reboot
        self._last_sig = None
        self.publish()

    def power_cycle(self, now: float, off_s: float = 0.0) -> None:
        """Power lost for ``off_s`` then back: as a reboot (RAM to defaults, torque off, errors
        cleared, turn count lost) with no replies until it has booted."""
        self.reboot(now)
        self.boot_until += off_s

    def factory_reset(self, option: int) -> None:
        """FACTORY_RESET: 0xFF all (ID becomes 1), 0x01 all but ID, 0x02 all but ID and baud."""
        keep_id = self.get("id")
        keep_baud = self.get("baud_rate")
        self.mem[:] = self.table.defaults
        if option in (0x01, 0x02):
            self._set("id", keep_id)
        if option == 0x02:
            self._set("baud_rate", keep_baud)
        self.hw_error = 0
        self.pending = None
        self._cache()
        self._rebase()                     # the servo restarts after a factory reset
        self._last_sig = None
        self.publish()

    # --- motion -----------------------------------------------------------------------------
    def _torque_limit(self) -> float:
        frac = 1.0
        p = self.phys
        if self.dxl:
            stall_ma = p["stall_current_ma"]
            unit = p["current_unit_ma"]
            if self.has("current_limit"):
                frac = min(frac, self.get("current_limit") * unit / stall_ma)
            if self.drive in (Drive.CURRENT, Drive.CURRENT_POSITION) and self.has("goal_current"):
                frac = min(frac, abs(self.get("goal_current")) * unit / stall_ma)
            if self.has("pwm_limit"):
                frac = min(frac, self.get("pwm_limit") / 885.0)
        else:
            if self.has("torque_limit"):
                frac = min(frac, self.get("torque_limit") / 1000.0)
            if self.has("max_torque_limit"):
                frac = min(frac, self.get("max_torque_limit") / 1000.0)
        return max(frac, 0.0) * self.stall_nm

    def torque_limit_nm(self) -> float:
        """Torque the shaft can hold now: the motor's limit, or the gearbox's back-drive torque."""
        return self.tlimit if self.torque_on else self.backdrive_nm

    def motion_step(self, dt: float) -> None:
        """Advance the profile and move the shaft toward it (before any torque limiting)."""
        self.limited = False
        if not self.torque_on or dt <= 0.0:
            self.traj_x = self.q
            self.traj_v = 0.0
            return
        vmax = self.prof_v
        acc = self.prof_a
        drive = self.drive
        if drive is Drive.VELOCITY:
            target_v = max(-vmax, min(vmax, self.goal_velocity))
            dv = target_v - self.traj_v
            step = acc * dt
            self.traj_v = target_v if abs(dv) <= step else self.traj_v + math.copysign(step, dv)
            self.traj_x += self.traj_v * dt
        elif self.dxl and drive in (Drive.CURRENT, Drive.PWM):
            # current / PWM mode: push in the commanded direction; the torque limit stops the shaft
            cmd = self.goal_effort
            self.traj_v = math.copysign(self.vmax, cmd) if cmd else 0.0
            self.traj_x = self.q + self.traj_v * dt
        else:
            goal = self.goal + self.origin          # the goal in the shaft's frame
            x = self.traj_x
            err = goal - x
            if err == 0.0 and self.traj_v == 0.0:
                pass
            elif acc == math.inf:
                step = vmax * dt
                if abs(err) <= step:
                    self.traj_x = goal
                    self.traj_v = 0.0
                else:
                    self.traj_v = math.copysign(vmax, err)
                    self.traj_x = x + self.traj_v * dt
            else:
                # trapezoid: accelerate to vmax, brake so as to stop at the goal
                v = self.traj_v
                target = math.copysign(min(vmax, math.sqrt(2.0 * acc * abs(err))), err) if err else 0.0
                dv = target - v
                step = acc * dt
                v = target if abs(dv) <= step else v + math.copysign(step, dv)
                nx = x + v * dt
                if (goal - nx) * err <= 0.0 or (abs(goal - nx) < 0.5 and abs(v) <= step):
                    nx = goal
                    v = 0.0
                self.traj_x = nx
                self.traj_v = v
        if self.stuck:
            return
        # the shaft follows the profile, never faster than the motor's top speed
        top = self.vmax * dt
        d = self.traj_x - self.q
        self.q += d if abs(d) <= top else math.copysign(top, d)

    def thermal_step(self, dt: float, now: float) -> None:
        """Winding temperature, overload/overheat detection and shutdown."""
        p = self.phys
        frac = abs(self.torque_nm) / self.stall_nm
        target = p["ambient_c"] + p["thermal_rise_at_stall_c"] * frac * frac
        x = dt / p["thermal_time_constant_s"]
        self.temp_c += (target - self.temp_c) * (x if x < 1e-3 else 1.0 - math.exp(-x))
        errors = HW_OVERHEAT if self.temp_c > self.temp_limit else 0
        if self.torque_on and frac >= self.overload_frac:
            self.overload_s += dt
            if self.overload_s >= self.overload_hold - 1e-9:
                errors |= HW_OVERLOAD
        else:
            self.overload_s = 0.0
        new = errors & self.shutdown_mask & ~self.hw_error
        if new:
            self.hw_error |= new
            if self.torque_on:
                self._set("torque_enable", 0)
                self.torque_on = False
        self.tick_ms = (now * 1000.0) % 32768

    def publish(self) -> None:
        """Write the physics state into the present-value registers (skipped when unchanged)."""
        frac = self.torque_nm / self.stall_nm
        origin = self.origin
        q = round(self.q - origin)
        current = round(frac * self._current_scale)
        temp = round(self.temp_c)
        tick = int(self.tick_ms)
        if self.dxl:
            vel = round(self.vel * self._inv_unit_v)
            traj_x = round(self.traj_x - origin)
            sig: tuple[float, ...] = (q, traj_x, vel, round(self.traj_v), current, temp, self.hw_error, self.goal,
                                      self.torque_on, self.pending is not None, self.prof_v, self.prof_a)
            if sig == self._last_sig:
                self.publisher.pack_one(self.mem, "realtime_tick", tick)
                return
            self._last_sig = sig
            STATE_VERSION[0] += 1
            goal = self.goal + origin               # in the shaft's frame
            thr = self.moving_threshold
            profiling = self.torque_on and (abs(self.traj_x - goal) > 0.5 or self.traj_v != 0.0)
            status = (0x01 if abs(goal - self.q) <= thr else 0) | (0x02 if profiling else 0)
            status |= (0x20 if self.prof_v < self.vmax else 0) | (0x10 if self.prof_a != math.inf else 0)
            values = (1 if self.pending else 0, self.hw_error,
                      tick, 1 if profiling or abs(vel) > thr else 0, status,
                      round(max(-1.0, min(1.0, frac)) * 885), current, vel, q,
                      round(self.traj_v * self._inv_unit_v), traj_x, self._volts, temp)
            if self._x_layout:
                try:
                    _X_RUN1.pack_into(self.mem, 69, values[0], values[1])
                    _X_RUN2.pack_into(self.mem, 120, *values[2:])
                    return
                except struct.error:
                    pass
            named = dict(zip(DXL_PUBLISHED_ORDER, values, strict=False))
            named["present_load"] = round(max(-1.0, min(1.0, frac)) * 1000)   # XC430: 0.1 % of stall, no current
            self.publisher.pack(self.mem, named)
        else:
            vel = round(self.vel)
            sig = (q, vel, current, temp, self.hw_error, self.goal, self.torque_on, self.pending is not None,
                   round(self.traj_x))
            if sig == self._last_sig:
                return
            self._last_sig = sig
            STATE_VERSION[0] += 1
            moving = self.torque_on and (abs(self.traj_x - self.goal) > 0.5 or abs(self.vel) > 1.0)
            self.publisher.pack(self.mem, {
                "present_position": q, "present_velocity": vel, "present_load": round(frac * 1000),
                "present_voltage": self._volts, "present_temperature": temp,
                "async_write_flag": 1 if self.pending else 0, "status": self.hw_error,
                "moving": 1 if moving else 0, "present_current": current})
