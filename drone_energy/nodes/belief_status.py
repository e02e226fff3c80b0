"""belief_node's health verdict and its throttled log lines (no ROS here: plain numbers in, text out).

`verdict` turns the node's counters into the /diagnostics level and message,
by priority: the worst thing happening is what the message names, and the
level is never OK while readings arrive and are not used (docs/guide/runtime.md).
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field

#: Seconds between two log lines of one kind (the first of each kind is logged at once).
LOG_EVERY = 10.0


class Throttle:
    """One log line per kind at once, then at most one per LOG_EVERY s, with how many were held back."""

    def __init__(self, clock: Callable[[], float]) -> None:
        self.clock = clock
        self.last: dict[str, float] = {}
        self.held: Counter[str] = Counter()

    def __call__(self, kind: str, log: Callable[[str], None], text: str) -> None:
        now = self.clock()
        if kind in self.last and now - self.last[kind] < LOG_EVERY:
            self.held[kind] += 1
            return
        more = self.held.pop(kind, 0)
        self.last[kind] = now
        log(text + (f" ({more} more since the last such line)" if more else ""))


@dataclass
class Window:
    """Counters since the last /diagnostics message."""

    received: int = 0
    accepted: int = 0
    rejected: Counter[str] = field(default_factory=Counter)


def top(c: Counter[str]) -> str:
    return ", ".join(f"{k} x{n}" for k, n in c.most_common(3))


def verdict(*, no_clock: bool, decided: bool, step: int, accepted: bool, failsafe: bool, missed_in_a_row: int,
            unhealthy: bool, last_reason: str | None, window: Window, idle_at: int | None, silent_for: float,
            silent_limit: float, mean: float, x_safe: float, risk: float, max_risk: float) -> tuple[str, str]:
    """(level, message) of the node's status; see the module doc."""
    if no_clock:
        return "ERROR", "use_sim_time is true and no /clock has arrived: not stepping (readings refused as no_clock)"
    if window.received and not window.accepted and window.rejected:
        unused = f"readings not used: {top(window.rejected)}"
    else:
        unused = ""
    if not decided:
        return "WARN", unused or "waiting for battery readings"
    if idle_at is not None:
        return "WARN", f"mission complete at step {idle_at} (the horizon): idle until reset_mission"
    if failsafe:
        why = "unhealthy battery (power_supply_health)" if unhealthy else \
            f"silence failsafe: {missed_in_a_row} steps without a usable reading"
        return "ERROR", why + (f"; {unused}" if unused else f" (last: {last_reason or 'no reading'})")
    if unused:
        return "WARN", unused
    if silent_for > silent_limit:
        return "WARN", f"no battery reading for {silent_for:.1f} s"
    if not accepted:
        return "WARN", f"step {step} predict-only ({last_reason or 'no reading'})"
    if max_risk > 0 and math.isfinite(risk) and risk > max_risk:
        return "WARN", f"step {step}: risk P(level < x_safe) = {risk:.3g} above max_risk {max_risk:g}"
    if mean < x_safe:
        return "WARN", f"belief mean {mean:.1f} % below x_safe {x_safe:g} %"
    return "OK", f"step {step}: belief {mean:.1f} %"
