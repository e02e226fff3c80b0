"""MAVLink battery telemetry as plain numbers (BatteryReading): no ROS, no I/O.

The functions take any object with the MAVLink field names as attributes (a
pymavlink message, for instance) and never raise on a value from the link:
every unknown marker of the protocol, and every value out of its range,
becomes NaN.

Units follow sensor_msgs/BatteryState: V, A (negative when discharging, as in
BatteryState; MAVLink sends discharge as positive cA), Ah, fraction 0..1, deg C.

Unknown markers (MAVLink common.xml):
* BATTERY_STATUS: temperature INT16_MAX; voltages[i] UINT16_MAX (voltages_ext
  0); current_battery -1 (PX4 sends -100, its -1 A in cA; a negative current
  counts only with charge_state CHARGING, see _current); current_consumed -1; energy_consumed -1;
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

from msg_adapters.mavlink_wire import mavlink2

NAN = float("nan")
UINT16_MAX = 65535
INT16_MAX = 32767

# MAV_BATTERY_TYPE -> sensor_msgs/BatteryState POWER_SUPPLY_TECHNOLOGY_* (unknown, LIPO, LIFE, LION, NIMH)
_TECHNOLOGY = {
    mavlink2.MAV_BATTERY_TYPE_UNKNOWN: 0,
    mavlink2.MAV_BATTERY_TYPE_LIPO: 3,
    mavlink2.MAV_BATTERY_TYPE_LIFE: 4,
    mavlink2.MAV_BATTERY_TYPE_LION: 2,
    mavlink2.MAV_BATTERY_TYPE_NIMH: 1,
}

# BatteryState constants, repeated here so that this module needs no ROS.
STATUS_UNKNOWN, STATUS_CHARGING, STATUS_DISCHARGING, STATUS_NOT_CHARGING, STATUS_FULL = 0, 1, 2, 3, 4
HEALTH_UNKNOWN, HEALTH_GOOD, HEALTH_DEAD, HEALTH_UNSPEC_FAILURE = 0, 1, 3, 5


def enum_name(enum: str, value: object) -> str:
    """A dialect enum value's name without the enum's prefix ("CRITICAL"), or "" if unknown."""
    entry = mavlink2.enums[enum].get(value) if isinstance(value, int) else None
    if entry is None or entry.name.endswith("_ENUM_END"):
        return ""
    return entry.name.removeprefix(enum + "_")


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
    charge_state: str = ""  # MAV_BATTERY_CHARGE_STATE name (BATTERY_STATUS only; "" from SYS_STATUS)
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


def as_int(value: Any) -> int | None:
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
    v = as_int(value)
    if v is None or v in unknown or not lo <= v <= hi:
        return NAN
    return v * scale


def _remaining(value: Any) -> float:
    """battery_remaining (int8 %, -1 unknown) as a fraction."""
    return _scaled(value, 0.01, (-1,), 0, 100)


#: current_battery values that mean "not measured": MAVLink's -1, and PX4's -100 (its -1 A, sent as A * 100).
CURRENT_UNKNOWN = (-1, -100)


def _current(value: Any, charging: bool = False) -> float:
    """current_battery (int16 cA, discharge positive) as A in the BatteryState sign (discharge negative).

    The rule (docs/guide/mavlink.md, "Current"): -1 and -100 are unknown (NaN). A negative value
    (a charge current) counts only when the autopilot also says the battery charges (BATTERY_STATUS
    charge_state CHARGING); otherwise it is unknown: an autopilot that gets the sign or the scale
    wrong can make a discharge unknown, never a charge.
    """
    a = _scaled(value, 0.01, CURRENT_UNKNOWN, -INT16_MAX - 1, INT16_MAX)
    if not math.isfinite(a) or (a < 0 and not charging):
        return NAN
    return -a


def _cells(voltages: Any, voltages_ext: Any) -> tuple[float | None, tuple[float, ...]]:
    """(total pack voltage in V or None, individual cell voltages in V).

    Cells 1..10 are `voltages` (UINT16_MAX: no such cell), 11..14
    `voltages_ext` (0: no such cell). An autopilot without cell monitoring
    puts the pack voltage in cell 0 and UINT16_MAX elsewhere; a pack above
    65534 mV sends 65534 in cell 0 and the rest in cell 1. With a single
    value we cannot tell a 1S pack from a pack total, so one value counts as
    the total and no cell voltages are reported.
    """
    raw = [as_int(v) for v in _as_list(voltages)] + [_ext(v) for v in _as_list(voltages_ext)]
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
    v = as_int(value)
    return None if v is None or v == 0 else v


def _as_list(value: Any) -> list[Any]:
    if value is None or isinstance(value, (str, bytes)):
        return []
    try:
        return list(value)
    except TypeError:
        return []


def _status(charge_state: str, current: float) -> int:
    if charge_state == "CHARGING":
        return STATUS_CHARGING
    if math.isfinite(current):
        return STATUS_DISCHARGING if current < 0 else STATUS_NOT_CHARGING
    return STATUS_UNKNOWN


def _health(charge_state: str) -> int:
    """BatteryState health from the autopilot's charge state: its critical failsafe reads DEAD."""
    if charge_state in ("OK", "LOW", "CHARGING"):
        return HEALTH_GOOD
    if charge_state in ("CRITICAL", "EMERGENCY"):
        return HEALTH_DEAD
    if charge_state in ("FAILED", "UNHEALTHY"):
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
    charge_state = enum_name("MAV_BATTERY_CHARGE_STATE", as_int(getattr(msg, "charge_state", None))) or "UNDEFINED"
    current = _current(getattr(msg, "current_battery", None), charging=charge_state == "CHARGING")
    consumed = _scaled(getattr(msg, "current_consumed", None), 0.001, (-1,), 0, 2**31 - 1)
    capacity = float(capacity_ah) if _finite_positive(capacity_ah) else NAN
    charge = max(0.0, capacity - consumed) if math.isfinite(capacity) and math.isfinite(consumed) else NAN
    battery_type = as_int(getattr(msg, "type", None))
    battery_id = as_int(getattr(msg, "id", None))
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
        charge_state=charge_state,
        technology=_TECHNOLOGY.get(battery_type, 0) if battery_type is not None else 0,
        battery_id=battery_id if battery_id is not None and 0 <= battery_id < 256 else 0,
        source="BATTERY_STATUS",
    )


def from_sys_status(msg: Any) -> BatteryReading:
    """SYS_STATUS's battery fields as a reading."""
    raw_v = as_int(getattr(msg, "voltage_battery", None))
    voltage = _scaled(raw_v, 0.001, (UINT16_MAX,), 0, UINT16_MAX - 1)
    percentage = _remaining(getattr(msg, "battery_remaining", None))
    voltage, percentage = _booting(voltage, raw_v == 0, percentage)
    current = _current(getattr(msg, "current_battery", None))
    return BatteryReading(
        voltage=voltage,
        current=current,
        percentage=percentage,
        status=_status("", current),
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
