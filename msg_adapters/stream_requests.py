"""SET_MESSAGE_INTERVAL requests, one at a time, each waiting for its COMMAND_ACK.

All requests share the command id 511, so their ACKs cannot be told apart:
they go out one after the other. Each is sent at most `max_attempts` times
(`ack_timeout` apart); a final refusal is reported and the next one goes on.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from msg_adapters import mavlink as mav
from msg_adapters.recharge_cycle import Command


class StreamRequests:
    def __init__(self, ack_timeout: float, max_attempts: int, report: Callable[[str], None] | None = None) -> None:
        self.ack_timeout = ack_timeout
        self.max_attempts = max_attempts
        self.report = report or (lambda _text: None)
        self.pending: list[tuple[int, float]] = []  # (message id, interval us)
        self.accepted: set[int] = set()
        self.refused: dict[int, str] = {}
        self._attempt = 0
        self._resend_at = -math.inf

    def request(self, rates: dict[int, float]) -> None:
        """(Re)start requests: message id -> rate in Hz (0: stop the stream)."""
        self.pending = [(msg_id, 1e6 / hz if hz > 0 else -1.0) for msg_id, hz in rates.items()]
        self._attempt = 0
        self._resend_at = -math.inf

    def tick(self, now: float) -> Command | None:
        if not self.pending or now < self._resend_at:
            return None
        msg_id, interval = self.pending[0]
        if self._attempt >= self.max_attempts:
            self._finish(f"no ACK after {self._attempt} attempts", accepted=False)
            return self.tick(now)
        self._attempt += 1
        self._resend_at = now + self.ack_timeout
        params = (float(msg_id), interval, 0.0, 0.0, 0.0, 0.0, 0.0)
        return Command(mav.CMD_SET_MESSAGE_INTERVAL, params, self._attempt, f"interval {msg_id}")

    def on_ack(self, result: int, now: float) -> None:
        if not self.pending:
            return
        if result == mav.RESULT_ACCEPTED:
            self._finish("", accepted=True)
            self._resend_at = now
        elif result in (mav.RESULT_IN_PROGRESS, mav.RESULT_TEMPORARILY_REJECTED):
            self._resend_at = now + self.ack_timeout
        else:
            self._finish(mav.result_name(result), accepted=False)
            self._resend_at = now

    def _finish(self, why: str, accepted: bool) -> None:
        msg_id, _ = self.pending.pop(0)
        self._attempt = 0
        if accepted:
            self.accepted.add(msg_id)
            self.refused.pop(msg_id, None)
        else:
            self.refused[msg_id] = why
            self.report(f"SET_MESSAGE_INTERVAL for message {msg_id} refused: {why}")
