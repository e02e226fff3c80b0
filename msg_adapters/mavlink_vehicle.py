"""MAVLink <-> the core's autopilot types (drone_energy.autopilot.vehicle): no ROS, no I/O.

One place for the MAVLink definitions the bridge and the emulator use, all of
them pymavlink's: the dialect's enums and commands (ardupilotmega, which
includes common), and the mode maps `mavutil.mode_mapping_acm` (ArduCopter),
`mavutil.mode_mapping_apm` (ArduPlane) and `mavutil.px4_map` (PX4). Modes are
names: a configured name is checked against the vehicle's map at start
(`canonical_mode`), a HEARTBEAT's custom_mode is turned back into its name
(`heartbeat`), and a SET_MODE request becomes MAV_CMD_DO_SET_MODE with the
map's numbers (`encode`).

Like msg_adapters.mavlink, the conversions never raise on a value from the
link: a garbled field gives None or an empty name.
"""

from __future__ import annotations

import math
from typing import Any

from drone_energy.autopilot import vehicle as v
from msg_adapters.mavlink import as_int, enum_name
from msg_adapters.mavlink_wire import mavlink2, mavutil

#: The vehicles the bridge knows, and their mode maps (name -> ArduPilot custom mode, or PX4 (main, sub)).
MODE_MAPS: dict[str, dict[str, Any]] = {
    "arducopter": {name: num for num, name in mavutil.mode_mapping_acm.items()},
    "arduplane": {name: num for num, name in mavutil.mode_mapping_apm.items()},
    "px4": {name: (main, sub) for name, (_base, main, sub) in mavutil.px4_map.items()},
}
VEHICLES = tuple(MODE_MAPS)

#: Request kinds (drone_energy.autopilot.vehicle) -> MAV_CMD; an ACK's command maps back to the kind.
COMMANDS = {
    v.RETURN_TO_LAUNCH: mavlink2.MAV_CMD_NAV_RETURN_TO_LAUNCH,
    v.LAND: mavlink2.MAV_CMD_NAV_LAND,
    v.SET_MODE: mavlink2.MAV_CMD_DO_SET_MODE,
    v.BATTERY_RESET: mavlink2.MAV_CMD_BATTERY_RESET,
    v.ARM: mavlink2.MAV_CMD_COMPONENT_ARM_DISARM,
    v.TAKEOFF: mavlink2.MAV_CMD_NAV_TAKEOFF,
    v.SET_MISSION_CURRENT: mavlink2.MAV_CMD_DO_SET_MISSION_CURRENT,
    v.MESSAGE_INTERVAL: mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL,
}
_KIND_OF = {cmd: kind for kind, cmd in COMMANDS.items()}
#: ArduPilot BATT_MONITOR values of the analog monitors (mAh counted since boot: a pad never raises the reading).
ANALOG_MONITORS = (3.0, 4.0)
_AUTOPILOTS = {mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA: v.ARDUPILOT, mavlink2.MAV_AUTOPILOT_PX4: v.PX4}
_NOT_AUTOPILOTS = (mavlink2.MAV_TYPE_GCS, mavlink2.MAV_TYPE_ONBOARD_CONTROLLER)


def vehicle_of(autopilot: str) -> str:
    """The default vehicle (mode map) of an autopilot."""
    return "px4" if autopilot == v.PX4 else "arducopter"


def canonical_mode(vehicle: str, name: str) -> str:
    """The mode's name in the vehicle's map; raises ValueError (one line) for an unknown vehicle or mode.

    Case does not matter; PX4 also takes the "AUTO." prefix of its own mode names (AUTO.RTL = RTL).
    """
    if vehicle not in MODE_MAPS:
        raise ValueError(f"vehicle must be one of {VEHICLES}, got {vehicle!r}")
    key = str(name).strip().upper()
    if vehicle == "px4":
        key = key.removeprefix("AUTO.").removeprefix("AUTO_") if key not in MODE_MAPS["px4"] else key
    if key not in MODE_MAPS[vehicle]:
        raise ValueError(f"unknown {vehicle} mode {name!r} (known: {', '.join(MODE_MAPS[vehicle])})")
    return key


def mode_number(vehicle: str, name: str) -> Any:
    return MODE_MAPS[vehicle][canonical_mode(vehicle, name)]


def reply_name(result: object) -> str:
    """MAV_RESULT as the core's reply name ("ACCEPTED"), or RESULT_<n> for an unknown value."""
    name = enum_name("MAV_RESULT", result)
    return name or f"RESULT_{result}"


def ack_kind(command: object) -> str:
    """The request kind a COMMAND_ACK answers, "" for a command the bridge never sends."""
    return _KIND_OF.get(command, "") if isinstance(command, int) else ""


def command_name(command: int) -> str:
    return enum_name("MAV_CMD", command) or str(command)


def encode(request: v.Request, vehicle: str) -> tuple[int, tuple[float, ...]]:
    """(MAV_CMD, the 7 COMMAND_LONG params) of a request; raises ValueError for a bad mode or kind."""
    kind, a = request.kind, request.args
    if kind not in COMMANDS:
        raise ValueError(f"no MAVLink command for request {kind!r}")
    params: tuple[float, ...] = ()
    if kind == v.SET_MODE:
        number = mode_number(vehicle, a[0])
        main, sub = number if vehicle == "px4" else (number, 0)
        params = (float(mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(main), float(sub))
    elif kind == v.BATTERY_RESET:
        params = (float(a[0]), float(a[1]))
    elif kind == v.ARM:
        params = (1.0,)
    elif kind == v.TAKEOFF:
        # yaw NaN: keep the heading. PX4 reads finite param5/6 as the takeoff's latitude/longitude (0, 0 is the
        # Gulf of Guinea: measured, it then never climbs and disarms 10 s later); NaN is "here". ArduPilot
        # ignores them.
        here = math.nan if vehicle == "px4" else 0.0
        params = (0.0, 0.0, 0.0, math.nan, here, here, float(a[0]))
    elif kind == v.SET_MISSION_CURRENT:
        params = (float(a[0]),)
    elif kind == v.MESSAGE_INTERVAL:
        msg_id = getattr(mavlink2, f"MAVLINK_MSG_ID_{a[0]}")
        params = (float(msg_id), 1e6 / a[1] if a[1] > 0 else -1.0)
    return COMMANDS[kind], tuple(float(p) for p in params) + (0.0,) * (7 - len(params))


def as_message(request: v.Request, vehicle: str) -> bool:
    """Whether the vehicle takes this request as a message (`message_for`) rather than a COMMAND_LONG.

    PX4 sets the current mission item with the MISSION_SET_CURRENT message (its mission protocol;
    it does not implement MAV_CMD_DO_SET_MISSION_CURRENT): no ACK, the next MISSION_CURRENT confirms.
    """
    return request.kind == v.SET_MISSION_CURRENT and vehicle == "px4"


def message_for(request: v.Request, mav: Any, target_system: int, target_component: int) -> Any:
    """The MISSION_SET_CURRENT message of a SET_MISSION_CURRENT request (see as_message)."""
    return mav.mission_set_current_encode(target_system=target_system, target_component=target_component,
                                          seq=int(request.args[0]))


# ---------------------------------------------------------------------- telemetry -> core types


def heartbeat(msg: Any) -> v.Heartbeat | None:
    """An autopilot's HEARTBEAT, or None for a GCS, an onboard computer or a garbled one."""
    vals = [as_int(getattr(msg, f, None)) for f in ("type", "autopilot", "base_mode", "custom_mode", "system_status")]
    if None in vals:
        return None
    vehicle_type, autopilot, base_mode, custom_mode, status = vals
    if autopilot == mavlink2.MAV_AUTOPILOT_INVALID or vehicle_type in _NOT_AUTOPILOTS:
        return None
    kind = _AUTOPILOTS.get(autopilot, enum_name("MAV_AUTOPILOT", autopilot).lower())
    if kind == v.PX4:
        mode = mavutil.interpret_px4_mode(base_mode, custom_mode)
        mode = "" if mode == "UNKNOWN" else mode
    else:
        mode = (mavutil.mode_mapping_bynumber(vehicle_type) or {}).get(custom_mode, "")
    return v.Heartbeat(
        armed=bool(base_mode & mavlink2.MAV_MODE_FLAG_SAFETY_ARMED),
        mode=mode,
        state=enum_name("MAV_STATE", status),
        autopilot=kind,
    )


def position(msg: Any) -> v.Position | None:
    """GLOBAL_POSITION_INT (lat, lon) or HOME_POSITION (latitude, longitude), degE7 -> deg."""
    lat = as_int(getattr(msg, "lat", getattr(msg, "latitude", None)))
    lon = as_int(getattr(msg, "lon", getattr(msg, "longitude", None)))
    if lat is None or lon is None or not (-900_000_000 <= lat <= 900_000_000 and -1_800_000_000 <= lon <= 1_800_000_000):
        return None
    return v.Position(lat / 1e7, lon / 1e7)


def relative_altitude(msg: Any) -> float:
    """GLOBAL_POSITION_INT relative_alt (mm above home) in m, NaN if garbled."""
    mm = as_int(getattr(msg, "relative_alt", None))
    return mm / 1000.0 if mm is not None and -(2**31) <= mm < 2**31 else math.nan


def home_amsl(msg: Any) -> float:
    """The home's altitude above mean sea level in m: HOME_POSITION altitude, or GLOBAL_POSITION_INT
    alt - relative_alt (both mm); NaN when garbled or not given. Meaningful only with a known position
    (lat, lon not 0, 0: before its position fix an autopilot sends zeros)."""
    if msg.get_type() == "HOME_POSITION":
        mm = as_int(getattr(msg, "altitude", None))
    else:
        alt, rel = as_int(getattr(msg, "alt", None)), as_int(getattr(msg, "relative_alt", None))
        mm = alt - rel if alt is not None and rel is not None else None
    return mm / 1000.0 if mm is not None and -500_000 <= mm <= 20_000_000 else math.nan


def boot_ms(msg: Any) -> float:
    """time_boot_ms of a message that has it, NaN otherwise."""
    ms = as_int(getattr(msg, "time_boot_ms", None))
    return float(ms) if ms is not None and ms >= 0 else math.nan


def prearm_ready(msg: Any, health_only: bool = False) -> bool | None:
    """SYS_STATUS: whether the autopilot's pre-arm checks pass; None when it does not report them.

    ArduPilot sets MAV_SYS_STATUS_PREARM_CHECK in `present` and tells the result in `health`.
    PX4 (v1.15.2, measured) never sets it in `present`; its `health` bit means "can arm in the
    current mode" (SYS_STATUS.hpp: health_report.can_arm_mode_flags): `health_only` reads it so.
    """
    bit = mavlink2.MAV_SYS_STATUS_PREARM_CHECK
    present, health = as_int(getattr(msg, "onboard_control_sensors_present", None)), \
        as_int(getattr(msg, "onboard_control_sensors_health", None))
    if present is None or health is None or not (present & bit or health_only):
        return None
    return bool(health & bit)


def statustext(msg: Any) -> tuple[int, str]:
    """(severity, text) of a STATUSTEXT; severity 7 (DEBUG) if garbled."""
    severity = as_int(getattr(msg, "severity", None))
    text = getattr(msg, "text", "")
    if isinstance(text, bytes):
        text = text.decode("utf-8", "replace")
    return (severity if severity is not None and 0 <= severity <= 7 else 7), str(text).rstrip("\x00")


def param_value(msg: Any) -> tuple[str, float]:
    """(name, value) of a PARAM_VALUE; ("", NaN) if garbled."""
    name = getattr(msg, "param_id", "")
    if isinstance(name, bytes):
        name = name.decode("ascii", "replace")
    value = getattr(msg, "param_value", math.nan)
    return str(name).rstrip("\x00"), float(value) if isinstance(value, (int, float)) else math.nan


def mission_seq(msg: Any) -> int | None:
    seq = as_int(getattr(msg, "seq", None))
    return seq if seq is not None and 0 <= seq < 65535 else None
