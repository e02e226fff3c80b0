"""The autopilot's own failsafe, as the bridge sees it: the layer below the bridge's recharge.

The layers, from the top: the belief node's policy decides a charge long
before the battery is low; the autopilot's low-battery failsafe (ArduPilot
BATT_LOW_* -> BATT_FS_LOW_ACT, PX4 BAT_LOW_THR) warns or returns; its
critical and emergency failsafes (ArduPilot BATT_CRT_* -> BATT_FS_CRT_ACT, PX4
BAT_CRIT_THR / BAT_EMERGEN_THR -> COM_LOW_BAT_ACT) land or return. A lower
layer always wins: while the autopilot reports a failsafe, the bridge sends
nothing that moves the vehicle or rewrites its gauge, and only observes and
reports.

Active = BATTERY_STATUS charge_state CRITICAL / EMERGENCY / FAILED / UNHEALTHY,
or HEARTBEAT system_status CRITICAL / EMERGENCY / FLIGHT_TERMINATION (ArduPilot
and PX4 report CRITICAL while any failsafe, the low battery one included, is
latched). charge_state LOW alone is a warning. STATUSTEXT of severity WARNING
or worse is kept for the report.
"""

from __future__ import annotations

import math

from drone_energy.autopilot.vehicle import CRITICAL_CHARGE_STATES, FAILSAFE_STATES

OK, WARN, ERROR = "ok", "warn", "error"
_WARNING_SEVERITY = 4  # MAV_SEVERITY_WARNING; lower numbers are worse


class FailsafeWatch:
    def __init__(self) -> None:
        self.charge_state = "UNDEFINED"
        self.system_state = ""
        self.mode = ""
        self.last_text = ""  # the latest STATUSTEXT of severity WARNING or worse
        self.last_text_at = -math.inf
        self.activations = 0
        self._was_active = False

    def on_charge_state(self, state: str) -> None:
        self.charge_state = state
        self._note()

    def on_heartbeat(self, state: str, mode: str) -> None:
        self.system_state, self.mode = state, mode
        self._note()

    def on_statustext(self, severity: int, text: str, now: float) -> None:
        if severity <= _WARNING_SEVERITY:
            self.last_text, self.last_text_at = text, now

    def reset(self) -> None:
        """A reboot clears the autopilot's latches; the next messages tell again."""
        self.charge_state, self.system_state = "UNDEFINED", ""
        self._was_active = False

    @property
    def active(self) -> bool:
        return self.charge_state in CRITICAL_CHARGE_STATES or self.system_state in FAILSAFE_STATES

    @property
    def level(self) -> str:
        if self.active:
            return ERROR
        return WARN if self.charge_state == "LOW" else OK

    def describe(self) -> str:
        parts = []
        if self.charge_state not in ("UNDEFINED", "OK", ""):
            parts.append(f"battery {self.charge_state}")
        if self.system_state in FAILSAFE_STATES:
            parts.append(f"system {self.system_state}")
        if parts and self.mode:
            parts.append(f"mode {self.mode}")
        return ", ".join(parts)

    def _note(self) -> None:
        if self.active and not self._was_active:
            self.activations += 1
        self._was_active = self.active
