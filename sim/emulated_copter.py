"""The vehicle behind the autopilot emulator: an ArduCopter as a companion computer sees it.

Not a flight simulator: flights are timers. What it follows of ArduCopter 4.6
(measured in SITL, shared field notes):

* modes by name from pymavlink's `mode_mapping_acm`; RTL (and SMART_RTL)
  flies home in `rtl_duration` s, then lands; LAND lands where it is; a
  landing ends disarmed; TAKEOFF needs GUIDED, armed and on the ground;
* a mission of `mission_items` items: AUTO in the air flies item after item
  (`item_duration` s each, MISSION_CURRENT, "Mission: n" STATUSTEXT); a
  disarm resets the mission (MISSION_CURRENT 0, AUTO starts at item 1 again)
  unless MAV_CMD_DO_SET_MISSION_CURRENT sets the item first;
* pre-arm checks fail for `arm_delay` s after boot (ARM FAILED, SYS_STATUS
  without the MAV_SYS_STATUS_PREARM_CHECK health bit), and while a battery
  failsafe is latched;
* a battery failsafe on remaining mAh (BATT_LOW_MAH / BATT_CRT_MAH as
  `low_mah` / `crt_mah`): latched, charge_state LOW / CRITICAL,
  system_status CRITICAL, STATUSTEXT, and in the air the action
  (`low_action` RTL, `crt_action` LAND); commands during it are still
  ACCEPTED (the autopilot does not protect itself); BATTERY_RESET clears
  the latch, and a reset to a level below a threshold latches it again
  without the action;
* `monitor = "analog"` (BATT_MONITOR 3/4): the gauge counts mAh used since
  boot or BATTERY_RESET, so a charging pad never raises the reading; only a
  new boot (a battery swap) reads full again;
* a pilot's mode in the air (LOITER, ALT_HOLD, ...; `Emulator.pilot_mode`, the RC mode switch)
  stops a return or landing where the vehicle is;
* `reboot()`: a new boot (time_boot_ms from 0), disarmed where it is, mode
  STABILIZE, streams and latches forgotten, the first battery messages unknown.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from drone_energy.model import FULL, next_level
from msg_adapters.battery import OcvCurve
from msg_adapters.mavlink_wire import mavlink2, mavutil

MODE = {name: num for num, name in mavutil.mode_mapping_acm.items()}
MODE_NAMES = dict(mavutil.mode_mapping_acm)
ARM_FORCE_MAGIC = 21196  # COMPONENT_ARM_DISARM param2 that forces a disarm in flight
_RANK = {"": 0, "LOW": 1, "CRITICAL": 2}
_PREARM = mavlink2.MAV_SYS_STATUS_PREARM_CHECK
_STREAMABLE = (
    mavlink2.MAVLINK_MSG_ID_BATTERY_STATUS,
    mavlink2.MAVLINK_MSG_ID_SYS_STATUS,
    mavlink2.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
    mavlink2.MAVLINK_MSG_ID_HOME_POSITION,
    mavlink2.MAVLINK_MSG_ID_MISSION_CURRENT,
)
R = mavlink2  # enums and MAV_RESULT values


class Copter:
    """State and behaviour; `send(msg)` goes to every open link. Callers hold the emulator's lock.

    Modes are names; the class attributes say how this autopilot numbers them and which name plays
    which part (sim/emulated_px4.py overrides them for PX4).
    """

    MODES: dict[str, int] = MODE  # name -> HEARTBEAT custom_mode
    AUTOPILOT = R.MAV_AUTOPILOT_ARDUPILOTMEGA
    MISSION_MODE = "AUTO"  # flies the mission
    BOOT_MODE = "STABILIZE"  # after boot, on the ground
    RETURN_MODES = ("RTL", "SMART_RTL")
    HOLD_EXEMPT = ("AUTO", "GUIDED")  # modes that do not stop a return where it is
    MISSION_FRAMES: tuple[int, ...] | None = None  # the frames MISSION_ITEM_INT may use; None: any

    def __init__(self, cfg: Any, mav: Any, send: Callable[[Any], None], event: Callable[[str], None]) -> None:
        self.cfg, self.mav, self.send, self.event = cfg, mav, send, event
        p = cfg.params
        self.rng = np.random.default_rng(cfg.seed)
        self.noise = np.random.default_rng([cfg.seed, 1])
        self.ocv = OcvCurve(cells=cfg.cells)
        level = cfg.initial_level
        if level is None:
            level = float(np.clip(self.rng.normal(p.initial_mean, p.initial_sd), 0.0, FULL))
        self.level = float(level)  # the pack's true level, %
        self.consumed_mah = (FULL - self.level) / FULL * cfg.capacity_mah  # what an analog monitor counts
        self.armed = self.airborne = cfg.start_flying
        self.mode = self.MISSION_MODE if cfg.start_flying else self.BOOT_MODE
        self.phase = "flying" if cfg.start_flying else "landed"  # flying|returning|landing|landed|taking_off
        self.phase_end = math.inf
        self.home = (float(cfg.home[0]), float(cfg.home[1]))
        self.position = self._away() if cfg.start_flying else self.home
        self.mission_items = cfg.mission_items  # items after home; a MISSION_COUNT upload replaces them
        self.mission_seq = 1 if cfg.start_flying and cfg.mission_items else 0
        self.upload: list[Any] | None = None  # the items of an upload under way
        self._upload_count = 0
        self.item_end = time.monotonic() + cfg.item_duration
        self.failsafe = ""
        self.takeoff_alt = 10.0  # m
        self.boot_t0 = time.monotonic()
        self.boots = 1
        self.battery_messages = 0
        self.intervals: dict[int, float] = {}  # message id -> s
        if cfg.stream_rate > 0:
            self.intervals = {R.MAVLINK_MSG_ID_BATTERY_STATUS: 1 / cfg.stream_rate,
                              R.MAVLINK_MSG_ID_SYS_STATUS: 1 / cfg.stream_rate}
        self.next_send: dict[int, float] = {}
        self.next_step = time.monotonic() + cfg.step_period if self.airborne else math.inf
        self.next_heartbeat = 0.0
        self.steps = 0
        self.last_advance = time.monotonic()
        self.battery_resets: list[tuple[float, float]] = []
        self.mission_sets: list[tuple[float, int]] = []

    # ------------------------------------------------------------------ derived

    @property
    def mode_name(self) -> str:
        return self.mode

    def mode_of(self, custom_mode: int) -> str:
        """The name of a HEARTBEAT / SET_MODE custom_mode ("" if unknown)."""
        return next((name for name, num in self.MODES.items() if num == custom_mode), "")

    @property
    def gauge(self) -> float:
        """The autopilot's reading without noise, %."""
        if self.cfg.monitor == "analog":
            return float(np.clip(FULL - self.consumed_mah / self.cfg.capacity_mah * FULL, 0.0, FULL))
        return self.level

    def altitude(self, now: float) -> float:
        """m above home: a takeoff climbs linearly to its altitude in takeoff_duration."""
        if not self.airborne:
            return 0.0
        if self.phase == "taking_off":
            left = max(0.0, self.phase_end - now) / max(self.cfg.takeoff_duration, 1e-9)
            return self.takeoff_alt * (1.0 - left)
        return self.takeoff_alt

    def ready(self, now: float) -> bool:
        return now - self.boot_t0 >= self.cfg.arm_delay and not self.failsafe

    def _away(self) -> tuple[float, float]:
        lat, lon = self.home
        return lat, lon + self.cfg.away_m / (111_320.0 * math.cos(math.radians(lat)))

    # ------------------------------------------------------------------ commands

    def execute(self, cmd: int, p: list[float], now: float) -> int:
        if cmd == R.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            self.set_mode("RTL", now)
            return R.MAV_RESULT_ACCEPTED
        if cmd == R.MAV_CMD_NAV_LAND:
            self.set_mode("LAND", now)
            return R.MAV_RESULT_ACCEPTED
        if cmd == R.MAV_CMD_DO_SET_MODE:
            if not math.isfinite(p[1]) or int(p[1]) not in MODE_NAMES:
                return R.MAV_RESULT_FAILED  # as ArduPilot for an unknown mode
            return R.MAV_RESULT_ACCEPTED if self.set_mode(MODE_NAMES[int(p[1])], now) else R.MAV_RESULT_FAILED
        if cmd == R.MAV_CMD_COMPONENT_ARM_DISARM:
            return self._arm_disarm(p, now)
        if cmd == R.MAV_CMD_NAV_TAKEOFF:
            if not self.armed or self.airborne or self.mode != "GUIDED":
                return R.MAV_RESULT_FAILED
            self.airborne = True
            self.takeoff_alt = float(p[6]) if math.isfinite(p[6]) and p[6] > 0 else 10.0
            self.phase, self.phase_end = "taking_off", now + self.cfg.takeoff_duration
            self.next_step = now + self.cfg.step_period
            self.event("taking off")
            return R.MAV_RESULT_ACCEPTED
        if cmd == R.MAV_CMD_DO_SET_MISSION_CURRENT:
            return self.set_mission_current(int(p[0]) if math.isfinite(p[0]) else -1, now)
        if cmd == R.MAV_CMD_BATTERY_RESET:
            if not math.isfinite(p[1]) or not 0 <= p[1] <= 100:
                return R.MAV_RESULT_DENIED
            self.level = float(p[1])
            self.consumed_mah = (FULL - self.level) / FULL * self.cfg.capacity_mah
            self.battery_resets.append((now, float(p[1])))
            self.failsafe = ""
            self._check_failsafe(act=False)  # below a threshold: latched again, without the action
            return R.MAV_RESULT_ACCEPTED
        if cmd == R.MAV_CMD_SET_MESSAGE_INTERVAL:
            if not math.isfinite(p[0]) or not math.isfinite(p[1]):
                return R.MAV_RESULT_DENIED
            msg_id, interval = int(p[0]), p[1]
            if msg_id not in _STREAMABLE:
                return R.MAV_RESULT_UNSUPPORTED
            if interval < 0:
                self.intervals.pop(msg_id, None)
            else:
                self.intervals[msg_id] = max(interval, 10_000.0) / 1e6 if interval > 0 else 1.0
            return R.MAV_RESULT_ACCEPTED
        return R.MAV_RESULT_UNSUPPORTED

    def set_mission_current(self, seq: int, now: float) -> int:
        """DO_SET_MISSION_CURRENT, or the MISSION_SET_CURRENT message (whose result no ACK carries)."""
        if not 1 <= seq <= self.mission_items:
            return R.MAV_RESULT_DENIED
        self.mission_seq = seq
        self.item_end = now + self.cfg.item_duration
        self.mission_sets.append((now, seq))
        return R.MAV_RESULT_ACCEPTED

    def on_mission_upload(self, msg: Any) -> None:
        """The mission protocol's upload side: MISSION_COUNT, then MISSION_ITEM_INT answering each request."""
        kind, to = msg.get_type(), dict(target_system=msg.get_srcSystem(), target_component=msg.get_srcComponent())
        if kind == "MISSION_COUNT":
            self.upload = []
        elif self.upload is None or int(msg.seq) != len(self.upload):
            return  # not asked for: ignored, as the autopilots do
        elif self.MISSION_FRAMES is not None and int(msg.frame) not in self.MISSION_FRAMES:
            self.text(R.MAV_SEVERITY_WARNING, "IGN MISSION_ITEM: Invalid item")
            self.upload = None
            self.send(self.mav.mission_ack_encode(**to, type=R.MAV_MISSION_UNSUPPORTED, mission_type=0))
            return
        else:
            self.upload.append(msg)
        total = int(msg.count) if kind == "MISSION_COUNT" else self._upload_count
        self._upload_count = total
        if len(self.upload) < total:
            self.send(self.mav.mission_request_int_encode(**to, seq=len(self.upload), mission_type=0))
            return
        self.mission_items, self.upload = max(0, total - 1), None  # item 0 is home
        self.mission_seq = min(self.mission_seq, self.mission_items)
        self.event(f"mission uploaded: {self.mission_items} items")
        self.send(self.mav.mission_ack_encode(**to, type=R.MAV_MISSION_ACCEPTED, mission_type=0))

    def _arm_disarm(self, p: list[float], now: float) -> int:
        if p[0] == 1.0:
            if self.armed:
                return R.MAV_RESULT_ACCEPTED
            if not self.ready(now):
                why = "Battery failsafe" if self.failsafe else "EKF3 waiting for GPS config data"
                self.text(R.MAV_SEVERITY_CRITICAL, f"PreArm: {why}")
                return R.MAV_RESULT_FAILED
            self.armed = True
            return R.MAV_RESULT_ACCEPTED
        if self.airborne and p[1] != ARM_FORCE_MAGIC:
            return R.MAV_RESULT_FAILED
        self.disarm("disarmed by command")
        return R.MAV_RESULT_ACCEPTED

    def set_mode(self, name: str, now: float) -> bool:
        """Enter a mode (by name); False (and the mode unchanged) when ArduCopter would refuse it."""
        if name == "AUTO" and self.armed and self.phase == "taking_off" and self.altitude(now) < 1.0:
            self.text(R.MAV_SEVERITY_WARNING, "Auto: Missing Takeoff Cmd")  # as ArduCopter, still on the ground
            self.text(R.MAV_SEVERITY_WARNING, "Mode change to AUTO failed: init failed")
            return False
        self.mode = name
        if name in self.RETURN_MODES and self.airborne:
            self.phase, self.phase_end = "returning", now + self.cfg.rtl_duration
        elif name == "LAND" and self.airborne:
            self.phase, self.phase_end = "landing", now + self.cfg.land_duration
        elif self.airborne and self.phase in ("returning", "landing") and name not in self.HOLD_EXEMPT:
            self.phase, self.phase_end = "flying", math.inf  # a pilot's mode (LOITER, ALT_HOLD...): holds there
        elif name == self.MISSION_MODE and self.airborne and self.mission_items:
            self.phase, self.phase_end = "flying", math.inf
            self.position = self._away()
            if self.mission_seq == 0:  # a reset mission starts over
                self.mission_seq = 1
            self.item_end = now + self.cfg.item_duration
            self.text(R.MAV_SEVERITY_INFO, f"Mission: {self.mission_seq} {'Takeoff' if self.mission_seq == 1 else 'WP'}")
        self.event(f"mode {name}")
        return True

    def disarm(self, why: str) -> None:
        self.armed = self.airborne = False
        self.phase, self.phase_end = "landed", math.inf
        self.next_step = math.inf
        self.mission_seq = 0  # ArduCopter resets the mission on disarm
        self.event(why)

    def reboot(self, level: float | None = None) -> None:
        """A new boot where the vehicle is; `level` (%) is a swapped-in pack."""
        if level is not None:
            self.level = float(np.clip(level, 0.0, FULL))
        self.disarm("rebooted")
        self.mode = self.BOOT_MODE
        self.boot_t0 = time.monotonic()
        self.boots += 1
        self.consumed_mah = 0.0 if self.cfg.monitor == "analog" else self.consumed_mah
        self.failsafe = ""
        self.intervals.clear()
        self.next_send.clear()
        self.battery_messages = 0

    # ------------------------------------------------------------------ time

    def advance(self, now: float) -> None:
        p = self.cfg.params
        dt, self.last_advance = now - self.last_advance, now
        if self.cfg.pad_rate > 0 and not self.airborne and not self.armed:
            self.level = min(FULL, float(next_level(self.level, self.cfg.pad_rate * dt, 0.0)))
        while self.airborne and now >= self.next_step:
            before = self.level
            self.level = float(next_level(self.level, 0.0, self.rng.normal(p.mean_consumption, p.sd_consumption)))
            self.consumed_mah += max(0.0, before - self.level) / FULL * self.cfg.capacity_mah
            self.steps += 1
            self.next_step += self.cfg.step_period
        self._check_failsafe(act=True)
        if now >= self.phase_end:
            if self.phase == "returning":
                self.position = self.home
                self.phase, self.phase_end = "landing", now + self.cfg.land_duration
            elif self.phase == "landing":
                self.disarm("landed and disarmed")
            elif self.phase == "taking_off":
                self.phase, self.phase_end = "flying", math.inf
        if self.mode == self.MISSION_MODE and self.phase == "flying" and self.airborne and now >= self.item_end:
            self.item_end = now + self.cfg.item_duration
            if self.mission_seq < self.mission_items:
                self.mission_seq += 1
                self.text(R.MAV_SEVERITY_INFO, f"Mission: {self.mission_seq} WP")

    def _check_failsafe(self, act: bool) -> None:
        c = self.cfg
        remaining = self.gauge / FULL * c.capacity_mah
        new = ""
        if c.crt_mah > 0 and remaining <= c.crt_mah:
            new = "CRITICAL"
        elif c.low_mah > 0 and remaining <= c.low_mah:
            new = "LOW"
        if _RANK[new] <= _RANK[self.failsafe]:
            return
        self.failsafe = new
        action = c.crt_action if new == "CRITICAL" else c.low_action
        self.text(R.MAV_SEVERITY_CRITICAL, f"Battery 1 is {new.lower()} {self.gauge:.0f}% used "
                                           f"{c.capacity_mah - remaining:.0f} mAh")
        if act and self.airborne and self.armed and action:
            self.text(R.MAV_SEVERITY_WARNING, f"Battery failsafe: {action}")
            self.set_mode(action, time.monotonic())

    # ------------------------------------------------------------------ telemetry

    def telemetry(self, now: float) -> None:
        if now >= self.next_heartbeat:
            self.next_heartbeat = now + self.cfg.heartbeat_period
            self.send(self.heartbeat())
        for msg_id, interval in list(self.intervals.items()):
            if now < self.next_send.get(msg_id, 0.0):
                continue
            self.next_send[msg_id] = now + interval
            self.send(self.stream(msg_id, now))

    def heartbeat(self) -> Any:
        base = R.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (R.MAV_MODE_FLAG_SAFETY_ARMED if self.armed else 0)
        status = R.MAV_STATE_CRITICAL if self.failsafe else (R.MAV_STATE_ACTIVE if self.armed else R.MAV_STATE_STANDBY)
        return self.mav.heartbeat_encode(type=R.MAV_TYPE_QUADROTOR, autopilot=self.AUTOPILOT,
                                         base_mode=base | self.mode_flags(), custom_mode=self.MODES.get(self.mode, 0),
                                         system_status=status, mavlink_version=3)

    def mode_flags(self) -> int:
        """HEARTBEAT base_mode flags of the mode (ArduPilot: none beyond CUSTOM_MODE_ENABLED)."""
        return 0

    def stream(self, msg_id: int, now: float) -> Any:
        m = self.mav
        boot_ms = int((now - self.boot_t0) * 1000) & 0xFFFFFFFF
        if msg_id == R.MAVLINK_MSG_ID_GLOBAL_POSITION_INT:
            lat, lon = self.position
            alt_mm = round(self.altitude(now) * 1000)
            return m.global_position_int_encode(time_boot_ms=boot_ms, lat=round(lat * 1e7), lon=round(lon * 1e7),
                                                alt=round(self.cfg.home_alt * 1000) + alt_mm, relative_alt=alt_mm,
                                                vx=0, vy=0, vz=0, hdg=0)
        if msg_id == R.MAVLINK_MSG_ID_HOME_POSITION:
            lat, lon = self.home
            return m.home_position_encode(latitude=round(lat * 1e7), longitude=round(lon * 1e7),
                                          altitude=round(self.cfg.home_alt * 1000),
                                          x=0, y=0, z=0, q=[1, 0, 0, 0], approach_x=0, approach_y=0, approach_z=0,
                                          time_usec=boot_ms * 1000)
        if msg_id == R.MAVLINK_MSG_ID_MISSION_CURRENT:
            return m.mission_current_encode(seq=self.mission_seq, total=self.mission_items + 1 if self.mission_items
                                            else 0, mission_state=0, mission_mode=0)
        booting = self.battery_messages < self.cfg.boot_unknown
        self.battery_messages += 1
        if msg_id == R.MAVLINK_MSG_ID_SYS_STATUS:
            return self.sys_status(booting, now)
        return self.battery_status(booting)

    def sys_status(self, booting: bool, now: float) -> Any:
        if booting:
            volts_mv, current, remaining = 0, -1, -1
        else:
            y = self.reading()
            volts_mv, current, remaining = int(round(self.cell_mv(y) * self.cfg.cells)), self.current_ca(), round(y)
        health = _PREARM if self.ready(now) else 0
        return self.mav.sys_status_encode(
            onboard_control_sensors_present=_PREARM, onboard_control_sensors_enabled=_PREARM,
            onboard_control_sensors_health=health, load=250, voltage_battery=volts_mv, current_battery=current,
            battery_remaining=remaining, drop_rate_comm=0, errors_comm=0, errors_count1=0, errors_count2=0,
            errors_count3=0, errors_count4=0)

    def battery_status(self, booting: bool = False) -> Any:
        c = self.cfg
        fields = dict(id=0, battery_function=R.MAV_BATTERY_FUNCTION_ALL, type=R.MAV_BATTERY_TYPE_LIPO,
                      voltages_ext=[0, 0, 0, 0], mode=0, fault_bitmask=0)
        if booting:
            return self.mav.battery_status_encode(
                **fields, temperature=32767, voltages=[65535] * 10, current_battery=-1, current_consumed=-1,
                energy_consumed=-1, battery_remaining=-1, time_remaining=0,
                charge_state=R.MAV_BATTERY_CHARGE_STATE_UNDEFINED)
        y = self.reading()
        cell = int(round(self.cell_mv(y)))
        consumed = (FULL - y) / FULL * c.capacity_mah  # mAh
        time_left = int((c.capacity_mah - consumed) / 1000.0 / c.flying_current * 3600) if self.airborne else 0
        state = {"": R.MAV_BATTERY_CHARGE_STATE_OK, "LOW": R.MAV_BATTERY_CHARGE_STATE_LOW,
                 "CRITICAL": R.MAV_BATTERY_CHARGE_STATE_CRITICAL}[self.failsafe]
        return self.mav.battery_status_encode(
            **fields, temperature=3000, voltages=[cell] * c.cells + [65535] * (10 - c.cells),
            current_battery=self.current_ca(), current_consumed=int(consumed),
            energy_consumed=int(consumed * 3.6 * c.cells * 3.7 / 100), battery_remaining=round(y),
            time_remaining=time_left, charge_state=state)

    def param(self, name: str) -> Any:
        """PARAM_VALUE for the parameters the bridge reads: BATT_MONITOR (4 analog, 7 SMBus), BATT_CAPACITY."""
        name = name.decode() if isinstance(name, bytes) else str(name)
        values = {"BATT_MONITOR": 4.0 if self.cfg.monitor == "analog" else 7.0, "BATT_CAPACITY": self.cfg.capacity_mah}
        value = values.get(name.rstrip("\x00"), math.nan)
        return self.mav.param_value_encode(param_id=name.encode()[:16], param_value=value,
                                           param_type=R.MAV_PARAM_TYPE_REAL32, param_count=len(values),
                                           param_index=65535)

    def text(self, severity: int, text: str) -> None:
        self.event(f"STATUSTEXT {text}")
        self.send(self.mav.statustext_encode(severity=severity, text=text.encode()[:50], id=0, chunk_seq=0))

    def reading(self) -> float:
        """A gauge reading: the gauge plus N(0, sd_observation), within 0..100."""
        y = self.gauge + self.noise.normal(0.0, self.cfg.params.sd_observation)
        return float(np.clip(y, 0.0, FULL))

    def cell_mv(self, percent: float) -> float:
        # The open-circuit curve the belief node's voltage fallback reads back.
        return float(self.ocv.to_voltage(percent)) / self.ocv.cells * 1000.0

    def current_ca(self) -> int:
        return int(self.cfg.flying_current * 100) if self.airborne else 0
