"""Screening of recharge commands before they may start a cycle.

A `recharge_cmd` is the belief node's charge in % points: 0 means "keep
flying" (sent every step, not counted). Everything else is checked in this
order, and every refusal is counted:

* NaN, inf or negative: invalid, logged (a warning) and counted;
* a failsafe of the autopilot is active: refused (the autopilot decides);
* the pilot (or a ground station) overrode the last cycle and still has the vehicle in the
  air: refused until it is back in the mission mode or on the ground;
* a cycle runs: ignored (one cycle at a time);
* within `cooldown` s after a completed cycle: ignored;
* below `min_charge` % points, or less than `min_charge` room left to full:
  ignored (not worth a landing);
* more than the room to full (100 - level): clipped to the room, with a warning.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

FULL = 100.0


@dataclass
class RequestCounters:
    invalid: int = 0
    failsafe: int = 0
    pilot: int = 0
    busy: int = 0
    cooldown: int = 0
    below_minimum: int = 0
    clipped: int = 0

    @property
    def ignored(self) -> int:
        """Finite positive commands that did not start a cycle."""
        return self.failsafe + self.pilot + self.busy + self.cooldown + self.below_minimum


@dataclass(frozen=True)
class Screened:
    add: float | None  # the charge to start a cycle with; None: refused
    note: str = ""  # why (refused or clipped)
    level: str = ""  # "warn" to log as a warning, "debug" otherwise, "" nothing to say


def screen(
    add: object,
    level: float,
    *,
    busy: bool,
    failsafe: str,
    since_completed: float,
    min_charge: float,
    cooldown: float,
    counters: RequestCounters,
    pilot: str = "",
) -> Screened:
    """Whether `add` % points may start a cycle now; `level` is the autopilot's reading (NaN: unknown)."""
    if not isinstance(add, (int, float)) or isinstance(add, bool) or not math.isfinite(add) or add < 0:
        counters.invalid += 1
        return Screened(None, f"recharge_cmd {add!r} is not a finite charge >= 0: ignored", "warn")
    if add == 0:
        return Screened(None)
    if failsafe:
        counters.failsafe += 1
        return Screened(None, f"recharge_cmd {add:.2f} refused: autopilot failsafe active ({failsafe})", "debug")
    if pilot:
        counters.pilot += 1
        return Screened(None, f"recharge_cmd {add:.2f} refused: {pilot}", "debug")
    if busy:
        counters.busy += 1
        return Screened(None, f"recharge_cmd {add:.2f} ignored: a cycle runs", "debug")
    if since_completed < cooldown:
        counters.cooldown += 1
        return Screened(None, f"recharge_cmd {add:.2f} ignored: {since_completed:.1f} s after a cycle "
                              f"(cool-down {cooldown:.0f} s)", "debug")
    room = FULL - level if math.isfinite(level) else FULL
    if add < min_charge or room < min_charge:
        counters.below_minimum += 1
        return Screened(None, f"recharge_cmd {add:.4g} ignored: below the minimum charge {min_charge:.1f} % "
                              f"(room to full {room:.1f} %)", "debug")
    if add > room:
        counters.clipped += 1
        return Screened(room, f"recharge_cmd {add:.4g} clipped to the room to full, {room:.1f} %", "warn")
    return Screened(float(add))
