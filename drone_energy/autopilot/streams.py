"""SET_MESSAGE_INTERVAL requests, one at a time, each waiting for its COMMAND_ACK.

All requests share one command (MAV_CMD_SET_MESSAGE_INTERVAL), so their ACKs
cannot be told apart: they go out one after the other. Each is sent at most
`max_attempts` times (`ack_timeout` apart); a final refusal is reported and
the next one goes on. A refusal the autopilot is known to give (`expected`: PX4 refuses
MISSION_CURRENT, which it streams at 1 Hz by itself) goes to `note` with the reason, not `report`.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from drone_energy.autopilot.vehicle import (
    ACCEPTED,
    IN_PROGRESS,
    MESSAGE_INTERVAL,
    TEMPORARILY_REJECTED,
    Request,
)


class StreamRequests:
    def __init__(self, ack_timeout: float, max_attempts: int, report: Callable[[str], None] | None = None,
                 expected: dict[str, str] | None = None, note: Callable[[str], None] | None = None) -> None:
        self.ack_timeout = ack_timeout
        self.max_attempts = max_attempts
        self.report = report or (lambda _text: None)
        self.expected = expected or {}  # message name -> why its refusal is expected
        self.note = note or (lambda _text: None)
        self.pending: list[tuple[str, float]] = []  # (message name, Hz)
        self.accepted: set[str] = set()
        self.refused: dict[str, str] = {}
        self._attempt = 0
        self._resend_at = -math.inf

    def request(self, rates: dict[str, float]) -> None:
        """(Re)start requests: message name -> rate in Hz (0: stop the stream)."""
        self.pending = list(rates.items())
        self._attempt = 0
        self._resend_at = -math.inf

    def tick(self, now: float) -> Request | None:
        if not self.pending or now < self._resend_at:
            return None
        name, hz = self.pending[0]
        if self._attempt >= self.max_attempts:
            self._finish(f"no ACK after {self._attempt} attempts", accepted=False)
            return self.tick(now)
        self._attempt += 1
        self._resend_at = now + self.ack_timeout
        return Request(MESSAGE_INTERVAL, (name, hz), self._attempt, f"interval {name}")

    def on_ack(self, reply: str, now: float) -> None:
        if not self.pending:
            return
        if reply == ACCEPTED:
            self._finish("", accepted=True)
            self._resend_at = now
        elif reply in (IN_PROGRESS, TEMPORARILY_REJECTED):
            self._resend_at = now + self.ack_timeout
        else:
            self._finish(reply, accepted=False)
            self._resend_at = now

    def _finish(self, why: str, accepted: bool) -> None:
        name, _ = self.pending.pop(0)
        self._attempt = 0
        if accepted:
            self.accepted.add(name)
            self.refused.pop(name, None)
        else:
            self.refused[name] = why
            if name in self.expected:
                self.note(f"SET_MESSAGE_INTERVAL for {name} refused ({why}), as expected: {self.expected[name]}")
            else:
                self.report(f"SET_MESSAGE_INTERVAL for {name} refused: {why}")
