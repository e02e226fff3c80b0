"""The emulator's PX4 personality: what a real PX4 v1.15.2 SITL (SIH quadrotor) did, measured here.

Each point is a measurement (docs/guide/mavlink.md, "ArduPilot SITL and PX4 SITL"), not PX4's
documentation; everything else is the ArduCopter behaviour of sim/emulated_copter.py:

* HEARTBEAT autopilot MAV_AUTOPILOT_PX4, custom_mode = main << 16 | sub << 24 and the base_mode flags
  of pymavlink's `px4_map`; on the ground after boot it sits in AUTO.LOITER;
* MAV_CMD_NAV_TAKEOFF's param7 is an altitude above mean sea level (NaN: MIS_TAKEOFF_ALT, 2.5 m above
  home); one at or below the vehicle is ACCEPTED, then "Already higher than takeoff altitude", and
  10 s later (COM_DISARM_PRFLT) "Disarmed by auto preflight disarming"; finite param5/6 are the
  takeoff's latitude/longitude (0, 0: ACCEPTED, TAKEOFF, no climb, the same disarm); NaN is here;
  a takeoff ends in LOITER;
* an armed vehicle that does not take off within 10 s disarms by itself (the same preflight disarm);
* SET_MESSAGE_INTERVAL for MISSION_CURRENT: FAILED; PX4 streams MISSION_CURRENT at 1 Hz unasked;
* MAV_CMD_BATTERY_RESET and MAV_CMD_DO_SET_MISSION_CURRENT: UNSUPPORTED (the mission item is set
  with the MISSION_SET_CURRENT message); AUTO.MISSION without a mission: TEMPORARILY_REJECTED;
  ARM before the pre-arm checks pass: TEMPORARILY_REJECTED;
* BATTERY_STATUS / SYS_STATUS current_battery -100 (its -1 A "not measured", in cA);
* SYS_STATUS: MAV_SYS_STATUS_PREARM_CHECK only in `health` (set when it can arm), never in `present`;
* the simulated pack refills on every disarm (78 % to 98 % in 2.6 s: a time constant of about 1.1 s);
* after an RTL has landed it shows AUTO.MISSION, disarmed;
* MISSION_ITEM_INT uploads take *_INT frames only: another frame gives "IGN MISSION_ITEM: Invalid
  item" and MISSION_ACK MAV_MISSION_UNSUPPORTED (sim/autopilot_emulator.py runs the protocol).
"""

from __future__ import annotations

import math
from typing import Any

from drone_energy.model import FULL
from msg_adapters.mavlink_wire import mavlink2, mavutil
from sim.emulated_copter import _PREARM, Copter

R = mavlink2
MODES = {name: (main << 16) | (sub << 24) for name, (_base, main, sub) in mavutil.px4_map.items()}
_FLAGS = {name: base for name, (base, _main, _sub) in mavutil.px4_map.items()}
MIS_TAKEOFF_ALT = 2.5  # m above home, PX4's default takeoff altitude
REFILL_TAU = 1.1  # s, time constant of the gauge's rise on disarm (78 % -> 98 % in 2.6 s)
CURRENT_NOT_MEASURED = -100  # cA: PX4 sends its -1 A "no current sensor" times 100
#: The frames PX4 takes in MISSION_ITEM_INT (the *_INT ones, and MISSION for items without a position).
INT_FRAMES = (R.MAV_FRAME_MISSION, R.MAV_FRAME_GLOBAL_INT, R.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
              R.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT)


class Px4(Copter):
    MODES = MODES
    AUTOPILOT = R.MAV_AUTOPILOT_PX4
    MISSION_MODE = "MISSION"
    BOOT_MODE = "LOITER"
    RETURN_MODES = ("RTL",)
    HOLD_EXEMPT = ("MISSION",)
    MISSION_FRAMES = INT_FRAMES

    def __init__(self, *args: Any, **kw: Any) -> None:
        super().__init__(*args, **kw)
        self.preflight_disarm_at = math.inf
        self._stream_mission_current()

    def _stream_mission_current(self) -> None:
        self.intervals[R.MAVLINK_MSG_ID_MISSION_CURRENT] = 1.0  # unasked, 1 Hz

    def mode_flags(self) -> int:
        return _FLAGS.get(self.mode, 0)

    # ------------------------------------------------------------------ commands

    def execute(self, cmd: int, p: list[float], now: float) -> int:
        if cmd in (R.MAV_CMD_BATTERY_RESET, R.MAV_CMD_DO_SET_MISSION_CURRENT):
            return R.MAV_RESULT_UNSUPPORTED
        if cmd == R.MAV_CMD_SET_MESSAGE_INTERVAL and math.isfinite(p[0]) and int(p[0]) == R.MAVLINK_MSG_ID_MISSION_CURRENT:
            return R.MAV_RESULT_FAILED
        if cmd == R.MAV_CMD_DO_SET_MODE:
            main, sub = (int(x) if math.isfinite(x) else -1 for x in (p[1], p[2]))
            name = self.mode_of((main << 16) | (sub << 24))
            if not name:
                return R.MAV_RESULT_FAILED
            return R.MAV_RESULT_ACCEPTED if self.set_mode(name, now) else R.MAV_RESULT_TEMPORARILY_REJECTED
        if cmd == R.MAV_CMD_NAV_TAKEOFF:
            return self._takeoff(p[4], p[5], p[6], now)
        if cmd == R.MAV_CMD_COMPONENT_ARM_DISARM and p[0] == 1.0 and not self.armed:
            if not self.ready(now):
                self.text(R.MAV_SEVERITY_CRITICAL, "Arming denied: Resolve system health failures first")
                return R.MAV_RESULT_TEMPORARILY_REJECTED
            self.armed = True
            self.preflight_disarm_at = now + self.cfg.preflight_disarm
            self.event("armed")
            return R.MAV_RESULT_ACCEPTED
        return super().execute(cmd, p, now)

    def set_mode(self, name: str, now: float) -> bool:
        if name == "MISSION" and not self.mission_items:
            self.text(R.MAV_SEVERITY_CRITICAL, "Mode: no valid mission")  # and the ACK is TEMPORARILY_REJECTED
            return False
        return super().set_mode(name, now)

    def _takeoff(self, lat: float, lon: float, amsl: float, now: float) -> int:
        if not self.armed or self.airborne:
            return R.MAV_RESULT_TEMPORARILY_REJECTED
        target = amsl - self.cfg.home_alt if math.isfinite(amsl) else MIS_TAKEOFF_ALT
        self.mode = "TAKEOFF"
        self.event(f"mode TAKEOFF (param7 {amsl:.2f} m AMSL = {target:.2f} m above home)")
        if math.isfinite(lat) and math.isfinite(lon) and (abs(lat - self.position[0]) > 0.01
                                                         or abs(lon - self.position[1]) > 0.01):
            # measured with param5/6 = 0, 0: ACCEPTED, TAKEOFF armed, no climb, the preflight disarm 10 s later
            self.event(f"takeoff position {lat:.4f}, {lon:.4f} is not here: no climb")
            self.preflight_disarm_at = now + self.cfg.preflight_disarm
            return R.MAV_RESULT_ACCEPTED
        if target <= self.altitude(now):
            self.text(R.MAV_SEVERITY_INFO, "Already higher than takeoff altitude")
            self.mode = "LOITER"
            self.preflight_disarm_at = now + self.cfg.preflight_disarm
            return R.MAV_RESULT_ACCEPTED  # the preflight disarm follows
        self.airborne, self.takeoff_alt = True, target
        self.preflight_disarm_at = math.inf
        self.phase, self.phase_end = "taking_off", now + self.cfg.takeoff_duration
        self.next_step = now + self.cfg.step_period
        return R.MAV_RESULT_ACCEPTED

    def disarm(self, why: str) -> None:
        seq, returned = self.mission_seq, self.mode in self.RETURN_MODES
        super().disarm(why)
        self.mission_seq = seq  # PX4 keeps its current mission item over a landing
        self.preflight_disarm_at = math.inf
        if returned:
            self.mode = "MISSION"  # measured: after an RTL has landed PX4 shows AUTO.MISSION, disarmed

    def reboot(self, level: float | None = None) -> None:
        super().reboot(level)
        self._stream_mission_current()

    # ------------------------------------------------------------------ time

    def advance(self, now: float) -> None:
        dt = now - self.last_advance
        taking_off = self.phase == "taking_off"
        super().advance(now)
        if taking_off and self.phase == "flying" and self.mode == "TAKEOFF":
            self.mode = "LOITER"  # PX4's takeoff ends in Hold
            self.event("mode LOITER (takeoff done)")
        if self.armed and not self.airborne and now >= self.preflight_disarm_at:
            self.text(R.MAV_SEVERITY_INFO, "Disarmed by auto preflight disarming")
            self.disarm("preflight disarm")
        if not self.armed and self.level < FULL:
            # the simulated pack is full again on disarm; PX4's gauge follows with its filter
            self.level = FULL - (FULL - self.level) * math.exp(-dt / REFILL_TAU)

    # ------------------------------------------------------------------ telemetry

    def current_ca(self) -> int:
        return CURRENT_NOT_MEASURED

    def sys_status(self, booting: bool, now: float) -> Any:
        msg = super().sys_status(booting, now)
        msg.onboard_control_sensors_present &= ~_PREARM
        msg.onboard_control_sensors_enabled &= ~_PREARM
        if booting:
            msg.current_battery = CURRENT_NOT_MEASURED
        return msg

    def battery_status(self, booting: bool = False) -> Any:
        msg = super().battery_status(booting)
        msg.current_battery = CURRENT_NOT_MEASURED
        return msg
