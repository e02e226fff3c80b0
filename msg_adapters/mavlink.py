"""MAVLink telemetry and commands as plain numbers: no ROS, no I/O.

The functions take any object with the MAVLink field names as attributes (a
pymavlink message, for instance) and never raise on a value from the link:
every unknown marker of the protocol, and every value out of its range,
becomes NaN.

Units follow sensor_msgs/BatteryState: V, A (negative when discharging, as in
BatteryState; MAVLink sends discharge as positive cA), Ah, fraction 0..1, deg C.

Unknown markers (MAVLink common.xml):
* BATTERY_STATUS: temperature INT16_MAX; voltages[i] UINT16_MAX (voltages_ext
  0); current_battery -1; current_consumed -1; energy_consumed -1;
  battery_remaining -1; time_remaining 0.
* SYS_STATUS: voltage_battery UINT16_MAX; current_battery -1;
  battery_remaining -1.
* A booting autopilot sends 0 V (and -1 %): a total voltage of 0 is unknown,
  and a remaining of 0 % that comes with 0 V is unknown too (a gauge that
  reads no voltage has not measured anything).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

NAN = float("nan")
UINT16_MAX = 65535
INT16_MAX = 32767

# MAV_BATTERY_CHARGE_STATE
CHARGE_STATE_UNDEFINED = 0
CHARGE_STATE_OK = 1
CHARGE_STATE_LOW = 2
CHARGE_STATE_CRITICAL = 3
CHARGE_STATE_EMERGENCY = 4
CHARGE_STATE_FAILED = 5
CHARGE_STATE_UNHEALTHY = 6
CHARGE_STATE_CHARGING = 7

# MAV_BATTERY_TYPE -> sensor_msgs/BatteryState POWER_SUPPLY_TECHNOLOGY_*
_TECHNOLOGY = {0: 0, 1: 3, 2: 4, 3: 2, 4: 1}  # unknown, LIPO, LIFE, LION, NIMH

# BatteryState constants, repeated here so that this module needs no ROS.
STATUS_UNKNOWN, STATUS_CHARGING, STATUS_DISCHARGING, STATUS_NOT_CHARGING, STATUS_FULL = 0, 1, 2, 3, 4
HEALTH_UNKNOWN, HEALTH_GOOD, HEALTH_DEAD, HEALTH_UNSPEC_FAILURE = 0, 1, 3, 5

# HEARTBEAT
MAV_MODE_FLAG_SAFETY_ARMED = 128
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
MAV_TYPE_GCS = 6
MAV_TYPE_ONBOARD_CONTROLLER = 18
MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_AUTOPILOT_INVALID = 8
MAV_AUTOPILOT_PX4 = 12

# COMMAND_ACK results (MAV_RESULT)
RESULT_ACCEPTED = 0
RESULT_TEMPORARILY_REJECTED = 1
RESULT_DENIED = 2
RESULT_UNSUPPORTED = 3
RESULT_FAILED = 4
RESULT_IN_PROGRESS = 5
RESULT_CANCELLED = 6
RESULT_NAMES = {
    0: "ACCEPTED",
    1: "TEMPORARILY_REJECTED",
    2: "DENIED",
    3: "UNSUPPORTED",
    4: "FAILED",
    5: "IN_PROGRESS",
    6: "CANCELLED",
}

# Commands the bridge and the emulator use (MAV_CMD)
CMD_NAV_RETURN_TO_LAUNCH = 20
CMD_NAV_LAND = 21
CMD_NAV_TAKEOFF = 22
CMD_DO_SET_MODE = 176
CMD_COMPONENT_ARM_DISARM = 400
CMD_SET_MESSAGE_INTERVAL = 511
CMD_BATTERY_RESET = 42651  # ardupilotmega dialect: param1 battery mask, param2 percent
COMMAND_NAMES = {
    20: "NAV_RETURN_TO_LAUNCH",
    21: "NAV_LAND",
    22: "NAV_TAKEOFF",
    176: "DO_SET_MODE",
    400: "COMPONENT_ARM_DISARM",
    511: "SET_MESSAGE_INTERVAL",
    42651: "BATTERY_RESET",
}

MSG_ID_SYS_STATUS = 1
MSG_ID_BATTERY_STATUS = 147

# ArduCopter custom modes (ArduCopter/mode.h); pymavlink's mode_mapping_acm holds the same.
ARDUCOPTER_MODES = {
    "STABILIZE": 0,
    "ACRO": 1,
    "ALT_HOLD": 2,
    "AUTO": 3,
    "GUIDED": 4,
    "LOITER": 5,
    "RTL": 6,
    "CIRCLE": 7,
    "LAND": 9,
    "BRAKE": 17,
}
# PX4 (main mode, sub mode) of px4_custom_mode.h; HEARTBEAT custom_mode = main << 16 | sub << 24.
PX4_MODES = {
    "MANUAL": (1, 0),
    "ALTCTL": (2, 0),
    "POSCTL": (3, 0),
    "AUTO.MISSION": (4, 4),
    "AUTO.LOITER": (4, 3),
    "AUTO.RTL": (4, 5),
    "AUTO.LAND": (4, 6),
    "AUTO.TAKEOFF": (4, 2),
    "OFFBOARD": (6, 0),
}


def command_name(command: int) -> str:
    return COMMAND_NAMES.get(command, str(command))


def result_name(result: int) -> str:
    return RESULT_NAMES.get(result, f"RESULT_{result}")


@dataclass(frozen=True)
class BatteryReading:
    """One battery message in SI units; NaN (or empty) where the autopilot does not know."""

    voltage: float = NAN  # V, total pack voltage
    current: float = NAN  # A, negative when discharging (BatteryState sign)
    charge: float = NAN  # Ah remaining (needs a known capacity)
    capacity: float = NAN  # Ah
    percentage: float = NAN  # 0..1
    temperature: float = NAN  # deg C
    consumed: float = NAN  # Ah consumed since boot or reset
    energy_consumed: float = NAN  # J
    time_remaining: float = NAN  # s
    cell_voltage: tuple[float, ...] = field(default_factory=tuple)
    status: int = STATUS_UNKNOWN
    health: int = HEALTH_UNKNOWN
    technology: int = 0
    battery_id: int = 0
    source: str = ""  # "BATTERY_STATUS" or "SYS_STATUS"

    @property
    def present(self) -> bool:
        """Whether anything about the battery is known."""
        return math.isfinite(self.voltage) or math.isfinite(self.percentage)

    @property
    def percent(self) -> float:
        """The remaining charge in % (0..100), NaN if unknown."""
        return self.percentage * 100.0


def _int(value: Any) -> int | None:
    """An integer field, or None when it is missing or not an integer at all."""
    if isinstance(value, bool):
        return int(value)
    if isinstance(value, int):
        return value
    if isinstance(value, float) and math.isfinite(value) and value == int(value):
        return int(value)
    return None


def _scaled(value: Any, scale: float, unknown: tuple[int, ...], lo: float, hi: float) -> float:
    """value * scale, NaN for a marker of unknown or a value outside [lo, hi] (raw units)."""
    v = _int(value)
    if v is None or v in unknown or not lo <= v <= hi:
        return NAN
    return v * scale


def _remaining(value: Any) -> float:
    """battery_remaining (int8 %, -1 unknown) as a fraction."""
    return _scaled(value, 0.01, (-1,), 0, 100)


def _current(value: Any) -> float:
    """current_battery (int16 cA, -1 unknown, discharge positive) as A, discharge negative."""
    a = _scaled(value, 0.01, (-1,), -INT16_MAX - 1, INT16_MAX)
    return -a if math.isfinite(a) else NAN


def _cells(voltages: Any, voltages_ext: Any) -> tuple[float | None, tuple[float, ...]]:
    """(total pack voltage in V or None, individual cell voltages in V).

    Cells 1..10 are `voltages` (UINT16_MAX: no such cell), 11..14
    `voltages_ext` (0: no such cell). An autopilot without cell monitoring
    puts the pack voltage in cell 0 and UINT16_MAX elsewhere; a pack above
    65534 mV sends 65534 in cell 0 and the rest in cell 1. With a single
    value we cannot tell a 1S pack from a pack total, so one value counts as
    the total and no cell voltages are reported.
    """
    raw = [_int(v) for v in _as_list(voltages)] + [_ext(v) for v in _as_list(voltages_ext)]
    cells = [v for v in raw if v is not None and 0 <= v < UINT16_MAX]
    if not cells:
        return None, ()
    if raw and raw[0] == UINT16_MAX - 1 and len(cells) == 2 and raw[1] == cells[1]:
        return (cells[0] + cells[1]) / 1000.0, ()
    if len(cells) == 1:
        return cells[0] / 1000.0, ()
    volts = tuple(v / 1000.0 for v in cells)
    return math.fsum(volts), volts


def _ext(value: Any) -> int | None:
    v = _int(value)
    return None if v is None or v == 0 else v


def _as_list(value: Any) -> list[Any]:
    if value is None or isinstance(value, (str, bytes)):
        return []
    try:
        return list(value)
    except TypeError:
        return []


def _status(charge_state: int | None, current: float) -> int:
    if charge_state == CHARGE_STATE_CHARGING:
        return STATUS_CHARGING
    if math.isfinite(current):
        return STATUS_DISCHARGING if current < 0 else STATUS_NOT_CHARGING
    return STATUS_UNKNOWN


def _health(charge_state: int | None) -> int:
    if charge_state in (CHARGE_STATE_OK, CHARGE_STATE_LOW, CHARGE_STATE_CRITICAL, CHARGE_STATE_CHARGING):
        return HEALTH_GOOD
    if charge_state == CHARGE_STATE_EMERGENCY:
        return HEALTH_DEAD
    if charge_state in (CHARGE_STATE_FAILED, CHARGE_STATE_UNHEALTHY):
        return HEALTH_UNSPEC_FAILURE
    return HEALTH_UNKNOWN


def _booting(voltage: float, voltage_raw_zero: bool, percentage: float) -> tuple[float, float]:
    """A 0 V pack is unknown, and so is the 0 % that comes with it."""
    if voltage_raw_zero:
        return NAN, (NAN if percentage == 0.0 else percentage)
    return voltage, percentage


def from_battery_status(msg: Any, capacity_ah: float = NAN) -> BatteryReading:
    """BATTERY_STATUS (147) as a reading. `capacity_ah` (if known) gives charge = capacity - consumed."""
    total, cells = _cells(getattr(msg, "voltages", None), getattr(msg, "voltages_ext", None))
    percentage = _remaining(getattr(msg, "battery_remaining", None))
    voltage, percentage = _booting(NAN if total is None else total, total == 0.0, percentage)
    if not math.isfinite(voltage):
        cells = ()
    current = _current(getattr(msg, "current_battery", None))
    consumed = _scaled(getattr(msg, "current_consumed", None), 0.001, (-1,), 0, 2**31 - 1)
    capacity = float(capacity_ah) if _finite_positive(capacity_ah) else NAN
    charge = max(0.0, capacity - consumed) if math.isfinite(capacity) and math.isfinite(consumed) else NAN
    charge_state = _int(getattr(msg, "charge_state", None))
    battery_type = _int(getattr(msg, "type", None))
    battery_id = _int(getattr(msg, "id", None))
    return BatteryReading(
        voltage=voltage,
        current=current,
        charge=charge,
        capacity=capacity,
        percentage=percentage,
        temperature=_scaled(getattr(msg, "temperature", None), 0.01, (INT16_MAX,), -27315, INT16_MAX - 1),
        consumed=consumed,
        energy_consumed=_scaled(getattr(msg, "energy_consumed", None), 100.0, (-1,), 0, 2**31 - 1),
        time_remaining=_scaled(getattr(msg, "time_remaining", None), 1.0, (0,), 1, 2**31 - 1),
        cell_voltage=cells,
        status=_status(charge_state, current),
        health=_health(charge_state),
        technology=_TECHNOLOGY.get(battery_type, 0) if battery_type is not None else 0,
        battery_id=battery_id if battery_id is not None and 0 <= battery_id < 256 else 0,
        source="BATTERY_STATUS",
    )


def from_sys_status(msg: Any) -> BatteryReading:
    """SYS_STATUS's battery fields as a reading."""
    raw_v = _int(getattr(msg, "voltage_battery", None))
    voltage = _scaled(raw_v, 0.001, (UINT16_MAX,), 0, UINT16_MAX - 1)
    percentage = _remaining(getattr(msg, "battery_remaining", None))
    voltage, percentage = _booting(voltage, raw_v == 0, percentage)
    current = _current(getattr(msg, "current_battery", None))
    return BatteryReading(
        voltage=voltage,
        current=current,
        percentage=percentage,
        status=_status(None, current),
        source="SYS_STATUS",
    )


def merge(primary: BatteryReading | None, fallback: BatteryReading | None) -> BatteryReading | None:
    """The primary reading, with its unknown voltage, current and percentage taken from the fallback."""
    if primary is None:
        return fallback
    if fallback is None:
        return primary
    changes = {}
    for name in ("voltage", "current", "percentage"):
        if not math.isfinite(getattr(primary, name)) and math.isfinite(getattr(fallback, name)):
            changes[name] = getattr(fallback, name)
    if "current" in changes and primary.status == STATUS_UNKNOWN:
        changes["status"] = fallback.status
    return replace(primary, **changes) if changes else primary


def _finite_positive(value: Any) -> bool:
    return isinstance(value, (int, float)) and math.isfinite(value) and value > 0


@dataclass(frozen=True)
class Heartbeat:
    """What the bridge needs from an autopilot's HEARTBEAT."""

    armed: bool
    custom_mode: int
    base_mode: int
    system_status: int
    autopilot: int
    vehicle_type: int


def from_heartbeat(msg: Any) -> Heartbeat | None:
    """An autopilot's HEARTBEAT, or None for a GCS, an onboard computer or a garbled one."""
    vehicle_type = _int(getattr(msg, "type", None))
    autopilot = _int(getattr(msg, "autopilot", None))
    base_mode = _int(getattr(msg, "base_mode", None))
    custom_mode = _int(getattr(msg, "custom_mode", None))
    status = _int(getattr(msg, "system_status", None))
    if None in (vehicle_type, autopilot, base_mode, custom_mode, status):
        return None
    if autopilot == MAV_AUTOPILOT_INVALID or vehicle_type in (MAV_TYPE_GCS, MAV_TYPE_ONBOARD_CONTROLLER):
        return None
    return Heartbeat(
        armed=bool(base_mode & MAV_MODE_FLAG_SAFETY_ARMED),
        custom_mode=custom_mode,
        base_mode=base_mode,
        system_status=status,
        autopilot=autopilot,
        vehicle_type=vehicle_type,
    )


def mode_params(autopilot: int, name: str) -> tuple[float, float, float]:
    """(param1, param2, param3) of MAV_CMD_DO_SET_MODE for a named mode of this autopilot.

    ArduPilot: param2 is the custom mode number (ArduCopter names). PX4:
    param2 main mode, param3 sub mode. A number is also accepted as a name
    (an ArduPilot custom mode). Raises ValueError for an unknown name.
    """
    key = name.strip().upper()
    if autopilot == MAV_AUTOPILOT_PX4:
        if key not in PX4_MODES:
            raise ValueError(f"unknown PX4 mode {name!r} (known: {', '.join(PX4_MODES)})")
        main, sub = PX4_MODES[key]
        return float(MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(main), float(sub)
    if key.isdigit():
        return float(MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(int(key)), 0.0
    if key not in ARDUCOPTER_MODES:
        raise ValueError(f"unknown ArduCopter mode {name!r} (known: {', '.join(ARDUCOPTER_MODES)})")
    return float(MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(ARDUCOPTER_MODES[key]), 0.0


def mode_matches(autopilot: int, custom_mode: int, name: str) -> bool:
    """Whether a HEARTBEAT's custom_mode is the named mode."""
    try:
        _, main, sub = mode_params(autopilot, name)
    except ValueError:
        return False
    if autopilot == MAV_AUTOPILOT_PX4:
        return (custom_mode >> 16) & 0xFF == int(main) and (custom_mode >> 24) & 0xFF == int(sub)
    return custom_mode == int(main)
