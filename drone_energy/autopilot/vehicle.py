"""What the bridge knows about its autopilot, in plain types (no MAVLink numbers).

Names, not numbers: a mode is its name in pymavlink's mode maps ("RTL",
"SMART_RTL"; PX4 "MISSION", "RTL"), a system state is MAV_STATE without its
prefix ("ACTIVE", "CRITICAL"), a battery charge state is
MAV_BATTERY_CHARGE_STATE without its prefix ("OK", "LOW", "CRITICAL").
msg_adapters.mavlink makes them from the dialect's enums.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

ARDUPILOT = "ardupilot"
PX4 = "px4"

#: Replies to a command (MAV_RESULT without its prefix).
ACCEPTED = "ACCEPTED"
TEMPORARILY_REJECTED = "TEMPORARILY_REJECTED"
DENIED = "DENIED"
UNSUPPORTED = "UNSUPPORTED"
FAILED = "FAILED"
IN_PROGRESS = "IN_PROGRESS"
CANCELLED = "CANCELLED"
FINAL_FAILURES = (DENIED, UNSUPPORTED, FAILED, CANCELLED)

#: What the state machines ask the autopilot to do (msg_adapters.mavlink encodes each as a COMMAND_LONG).
RETURN_TO_LAUNCH = "RETURN_TO_LAUNCH"  # args ()
LAND = "LAND"  # args ()
SET_MODE = "SET_MODE"  # args (mode name,)
BATTERY_RESET = "BATTERY_RESET"  # args (battery mask, percent)
ARM = "ARM"  # args ()
TAKEOFF = "TAKEOFF"  # args (altitude m,)
SET_MISSION_CURRENT = "SET_MISSION_CURRENT"  # args (mission item seq,)
MESSAGE_INTERVAL = "MESSAGE_INTERVAL"  # args (message name, Hz; 0 stops it)

#: Modes an autopilot enters by itself while it carries out a command of ours, by (autopilot, phase):
#: not a pilot's override. ArduCopter's SMART_RTL falls back to RTL or LAND; PX4's RTL ends in LAND,
#: its TAKEOFF mode ends in LOITER (Hold).
OWN_MODES = {
    (ARDUPILOT, "return"): ("LAND", "RTL"),
    (PX4, "return"): ("LAND",),
    (PX4, "takeoff"): ("TAKEOFF", "LOITER"),
}

#: Stream refusals an autopilot is known to give, by autopilot: message name -> why (measured: docs/guide/mavlink.md).
EXPECTED_STREAM_REFUSALS = {
    PX4: {"MISSION_CURRENT": "PX4 v1.15 streams MISSION_CURRENT at 1 Hz by itself"},
}

#: Autopilot system states in which a failsafe (or worse) is active.
FAILSAFE_STATES = ("CRITICAL", "EMERGENCY", "FLIGHT_TERMINATION")
#: Battery charge states that are the autopilot's critical failsafe or worse.
CRITICAL_CHARGE_STATES = ("CRITICAL", "EMERGENCY", "FAILED", "UNHEALTHY")


@dataclass(frozen=True)
class Heartbeat:
    """An autopilot's HEARTBEAT."""

    armed: bool
    mode: str  # the mode's name, "" if the autopilot's map does not know it
    state: str  # MAV_STATE name: BOOT, STANDBY, ACTIVE, CRITICAL, EMERGENCY, ...
    autopilot: str  # ARDUPILOT, PX4 or another lower-case name


@dataclass(frozen=True)
class Request:
    """One command for the autopilot, to send now."""

    kind: str  # RETURN_TO_LAUNCH, SET_MODE, ... (above)
    args: tuple = ()
    attempt: int = 1  # 1 = first send; COMMAND_LONG confirmation = attempt - 1
    label: str = ""


@dataclass(frozen=True)
class Position:
    lat: float  # deg
    lon: float  # deg

    @property
    def known(self) -> bool:
        return math.isfinite(self.lat) and math.isfinite(self.lon) and not (self.lat == 0.0 and self.lon == 0.0)


class BootWatch:
    """Detects autopilot reboots from time_boot_ms going back (a new boot), never from a HEARTBEAT alone."""

    def __init__(self, slack_ms: float = 1000.0) -> None:
        self.slack_ms = slack_ms
        self.last_ms = -math.inf
        self.last_sample_at = -math.inf  # monotonic time of the latest sample
        self.reboots = 0
        self.reboot_at = -math.inf

    def on_boot_ms(self, ms: float, now: float) -> bool:
        """A time_boot_ms sample; True if it shows a new boot."""
        if not math.isfinite(ms) or ms < 0:
            return False
        # Back by more than the slack (samples of one boot may arrive a little out of order), or back
        # at all and below the wall time since the last sample: that boot began after the sample,
        # which catches a reboot early in a boot, when the clock cannot go back by the slack.
        elapsed_ms = (now - self.last_sample_at) * 1000.0
        rebooted = ms < self.last_ms and (ms + self.slack_ms < self.last_ms or ms < elapsed_ms)
        self.last_ms = ms
        self.last_sample_at = now
        if rebooted:
            self.reboots += 1
            self.reboot_at = now
        return rebooted
