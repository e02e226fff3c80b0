"""The bridge's recharge cycle: a small explicit state machine, no ROS and no I/O.

    IDLE --request(add > 0)--> RETURNING  (RTL | LAND | DO_SET_MODE, waits for its ACK)
         --> LANDING    (waits until HEARTBEAT shows disarmed; land_timeout)
         --> CHARGING   (BATTERY_RESET to the target %, then waits for a reading
                         >= target - tolerance; or, on a real pad, only waits for it;
                         charge_timeout)
         --> CHARGED    (the charge is confirmed by the autopilot's reading)
         --> RESUMING   (optional: DO_SET_MODE resume_mode, ARM, NAV_TAKEOFF,
                         optional DO_SET_MODE after_takeoff_mode)
         --> IDLE       (cycle completed)
    any step --(DENIED / FAILED / UNSUPPORTED / CANCELLED ACK, no ACK after
                max_attempts, a wait past its timeout)--> IDLE (cycle failed, reported)

Rules:
* one command in flight at a time; it is re-sent only after `ack_timeout`
  without an ACK, at most `max_attempts` sends in all (COMMAND_LONG
  confirmation = attempt - 1). TEMPORARILY_REJECTED is retried after
  `retry_delay` within the same bound; IN_PROGRESS restarts the ACK timer.
* a request while a cycle runs is ignored and counted: a cycle is never
  restarted by further recharge commands.
* while the link is down nothing is sent and wait timeouts are frozen; on
  recovery a command still in flight is re-sent (counting as an attempt),
  unless HEARTBEAT already shows its effect (mode set, armed), which counts as
  its ACK, since the ACK may have been lost with the link.
* the target is min(100, level at request + add), from the autopilot's own
  reading; with no reading yet, 100.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from msg_adapters import mavlink as mav

IDLE = "IDLE"
RETURNING = "RETURNING"
LANDING = "LANDING"
CHARGING = "CHARGING"
CHARGED = "CHARGED"
RESUMING = "RESUMING"

RETURN_METHODS = ("rtl", "land", "mode")
CHARGE_METHODS = ("battery_reset", "wait")
RESUME_METHODS = ("none", "takeoff")

_FINAL_FAILURES = (mav.RESULT_DENIED, mav.RESULT_UNSUPPORTED, mav.RESULT_FAILED, mav.RESULT_CANCELLED)


@dataclass(frozen=True)
class CycleConfig:
    return_method: str = "rtl"  # rtl | land | mode
    return_mode: str = "RTL"  # the mode for return_method = mode
    charge_method: str = "battery_reset"  # battery_reset (SITL) | wait (a real pad)
    battery_mask: int = 1  # BATTERY_RESET param1: bit i = battery i
    charge_tolerance: float = 2.0  # % points below the target that count as charged
    resume: str = "none"  # none | takeoff
    resume_mode: str = "GUIDED"  # mode set before arming
    takeoff_altitude: float = 10.0  # m
    after_takeoff_mode: str = ""  # e.g. AUTO to go on with the mission; empty: stay
    ack_timeout: float = 1.5  # s without COMMAND_ACK before a re-send
    max_attempts: int = 3  # sends of one command in all
    retry_delay: float = 1.0  # s after TEMPORARILY_REJECTED
    land_timeout: float = 300.0  # s from the return ACK to disarmed
    charge_timeout: float = 3600.0  # s from landed (or the reset ACK) to a charged reading

    def __post_init__(self) -> None:
        if self.return_method not in RETURN_METHODS:
            raise ValueError(f"return_method must be one of {RETURN_METHODS}, got {self.return_method!r}")
        if self.charge_method not in CHARGE_METHODS:
            raise ValueError(f"charge_method must be one of {CHARGE_METHODS}, got {self.charge_method!r}")
        if self.resume not in RESUME_METHODS:
            raise ValueError(f"resume must be one of {RESUME_METHODS}, got {self.resume!r}")
        for name in ("ack_timeout", "retry_delay", "land_timeout", "charge_timeout"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number of seconds, got {value!r}")
        if self.max_attempts < 1:
            raise ValueError(f"max_attempts must be >= 1, got {self.max_attempts}")
        if not 0 <= self.charge_tolerance < 100:
            raise ValueError(f"charge_tolerance must lie in [0, 100), got {self.charge_tolerance}")
        if not 0 <= self.battery_mask < 2**24:
            raise ValueError(f"battery_mask must be a bit mask >= 0, got {self.battery_mask}")


@dataclass(frozen=True)
class Command:
    """A COMMAND_LONG to send now."""

    command: int
    params: tuple[float, float, float, float, float, float, float]
    attempt: int  # 1 = first send; confirmation = attempt - 1
    label: str


@dataclass
class _Step:
    phase: str
    label: str
    build: Callable[[], tuple[int, tuple[float, ...]]] | None = None  # a command step
    done: Callable[[], bool] | None = None  # a wait step's condition (or a command's visible effect)
    timeout: float = 0.0  # wait steps


@dataclass
class _InFlight:
    command: int
    params: tuple[float, ...]
    attempt: int
    sent_at: float
    resend_at: float  # when to send again if no ACK came


@dataclass
class Counters:
    started: int = 0
    completed: int = 0
    failed: int = 0
    ignored_requests: int = 0
    commands_sent: int = 0
    resends: int = 0
    unexpected_acks: int = 0


@dataclass
class Event:
    time: float
    level: str  # info | warn | error
    text: str


class RechargeCycle:
    """The recharge state machine of one drone; feed it events, call tick() to get commands."""

    def __init__(self, config: CycleConfig, on_event: Callable[[Event], None] | None = None) -> None:
        self.config = config
        self.on_event = on_event
        self.counters = Counters()
        self.events: list[Event] = []
        self.last_outcome = ""
        self.autopilot = mav.MAV_AUTOPILOT_ARDUPILOTMEGA
        self.heartbeat: mav.Heartbeat | None = None
        self.level = math.nan  # the autopilot's latest reading, %
        self.target = math.nan
        self.link_up = True
        self._paused_at: float | None = None
        self._steps: list[_Step] = []
        self._index = 0
        self._deadline = math.inf
        self._in_flight: _InFlight | None = None
        self._next_send_at = -math.inf

    # ------------------------------------------------------------------ state

    @property
    def state(self) -> str:
        if self._index >= len(self._steps):
            return IDLE
        return self._steps[self._index].phase

    @property
    def busy(self) -> bool:
        return self.state != IDLE

    @property
    def in_flight(self) -> Command | None:
        f = self._in_flight
        if f is None:
            return None
        return Command(f.command, _seven(f.params), f.attempt, self._steps[self._index].label)

    # ------------------------------------------------------------------ inputs

    def request(self, add: float, now: float) -> bool:
        """A recharge command of `add` % points; True if it started a cycle."""
        if not (isinstance(add, (int, float)) and math.isfinite(add)) or add <= 0:
            return False
        if self.busy:
            self.counters.ignored_requests += 1
            return False
        level = self.level
        self.target = min(100.0, level + add) if math.isfinite(level) else 100.0
        self.counters.started += 1
        self._steps = self._plan()
        self._index = 0
        self._in_flight = None
        self._next_send_at = -math.inf
        self._event(now, "info", f"cycle {self.counters.started} started: add {add:.2f} %, target {self.target:.1f} %")
        self._enter(now)
        return True

    def on_heartbeat(self, hb: mav.Heartbeat, now: float) -> None:
        self.heartbeat = hb
        self.autopilot = hb.autopilot

    def on_level(self, percent: float, now: float) -> None:
        if math.isfinite(percent):
            self.level = percent

    def on_link(self, up: bool, now: float) -> None:
        if up == self.link_up:
            return
        self.link_up = up
        if not up:
            self._paused_at = now
            return
        outage = now - (self._paused_at if self._paused_at is not None else now)
        self._paused_at = None
        self._deadline += outage
        if self._in_flight is not None:
            self._in_flight.resend_at = now  # the ACK may have been lost with the link

    def on_ack(self, command: int, result: int, now: float) -> None:
        f = self._in_flight
        if f is None or command != f.command:
            self.counters.unexpected_acks += 1
            return
        name = mav.command_name(command)
        if result == mav.RESULT_ACCEPTED:
            self._in_flight = None
            self._event(now, "info", f"{name} accepted")
            self._advance(now)
        elif result == mav.RESULT_IN_PROGRESS:
            f.resend_at = now + self.config.ack_timeout
        elif result == mav.RESULT_TEMPORARILY_REJECTED:
            f.resend_at = now + self.config.retry_delay
            self._event(now, "warn", f"{name} temporarily rejected (attempt {f.attempt})")
        elif result in _FINAL_FAILURES:
            self._fail(now, f"{name} {mav.result_name(result)}")
        else:
            self._fail(now, f"{name} answered with unknown result {result}")

    # ------------------------------------------------------------------ time

    def tick(self, now: float) -> Command | None:
        """Advance timers; the command to send now, if any."""
        if not self.busy or not self.link_up:
            return None
        step = self._steps[self._index]
        if step.build is None:
            if step.done is not None and step.done():
                self._event(now, "info", f"{step.label}")
                self._advance(now)
                return self.tick(now)
            if now > self._deadline:
                self._fail(now, f"timed out after {step.timeout:.0f} s waiting: {step.label}")
            return None
        f = self._in_flight
        if f is None:
            if now < self._next_send_at:
                return None
            try:
                command, params = step.build()
            except ValueError as exc:
                self._fail(now, f"{step.label}: {exc}")
                return None
            self._in_flight = _InFlight(command, params, 1, now, now + self.config.ack_timeout)
            self.counters.commands_sent += 1
            return Command(command, _seven(params), 1, step.label)
        if now < f.resend_at:
            return None
        if step.done is not None and step.done():
            self._in_flight = None
            self._event(now, "info", f"{mav.command_name(f.command)}: effect seen in HEARTBEAT, taken as accepted")
            self._advance(now)
            return self.tick(now)
        if f.attempt >= self.config.max_attempts:
            self._fail(now, f"{mav.command_name(f.command)}: no ACK after {f.attempt} attempts")
            return None
        f.attempt += 1
        f.sent_at = now
        f.resend_at = now + self.config.ack_timeout
        self.counters.commands_sent += 1
        self.counters.resends += 1
        self._event(now, "warn", f"{mav.command_name(f.command)}: re-sent (attempt {f.attempt})")
        return Command(f.command, _seven(f.params), f.attempt, step.label)

    # ------------------------------------------------------------------ plan

    def _plan(self) -> list[_Step]:
        c = self.config
        steps: list[_Step] = []
        if c.return_method == "rtl":
            steps.append(_Step(RETURNING, "return to launch", lambda: (mav.CMD_NAV_RETURN_TO_LAUNCH, ())))
        elif c.return_method == "land":
            steps.append(_Step(RETURNING, "land", lambda: (mav.CMD_NAV_LAND, ())))
        else:
            steps.append(self._mode_step(RETURNING, c.return_mode))
        steps.append(_Step(LANDING, "landed and disarmed", done=self._disarmed, timeout=c.land_timeout))
        if c.charge_method == "battery_reset":
            steps.append(
                _Step(
                    CHARGING,
                    "battery reset",
                    lambda: (mav.CMD_BATTERY_RESET, (float(c.battery_mask), round(self.target, 2))),
                )
            )
        steps.append(_Step(CHARGING, "charged reading", done=self._charged, timeout=c.charge_timeout))
        if c.resume == "takeoff":
            steps.append(self._mode_step(RESUMING, c.resume_mode))
            steps.append(_Step(RESUMING, "arm", lambda: (mav.CMD_COMPONENT_ARM_DISARM, (1.0,)), done=self._armed))
            steps.append(
                _Step(RESUMING, "takeoff", lambda: (mav.CMD_NAV_TAKEOFF, (0.0, 0.0, 0.0, math.nan, 0.0, 0.0, c.takeoff_altitude)))
            )
            if c.after_takeoff_mode:
                steps.append(self._mode_step(RESUMING, c.after_takeoff_mode))
        return steps

    def _mode_step(self, phase: str, name: str) -> _Step:
        return _Step(
            phase,
            f"set mode {name}",
            lambda: (mav.CMD_DO_SET_MODE, mav.mode_params(self.autopilot, name)),
            done=lambda: self.heartbeat is not None and mav.mode_matches(self.autopilot, self.heartbeat.custom_mode, name),
        )

    def _disarmed(self) -> bool:
        return self.heartbeat is not None and not self.heartbeat.armed

    def _armed(self) -> bool:
        return self.heartbeat is not None and self.heartbeat.armed

    def _charged(self) -> bool:
        return math.isfinite(self.level) and self.level >= self.target - self.config.charge_tolerance

    # ------------------------------------------------------------------ moves

    def _enter(self, now: float) -> None:
        if self._index < len(self._steps):
            step = self._steps[self._index]
            self._deadline = now + step.timeout if step.build is None else math.inf
            self._next_send_at = -math.inf

    def _advance(self, now: float) -> None:
        step = self._steps[self._index]
        self._index += 1
        if step.phase == CHARGING and self.state != CHARGING:
            self._event(now, "info", f"{CHARGED}: reading {self.level:.1f} % (target {self.target:.1f} %)")
        if self._index >= len(self._steps):
            self.counters.completed += 1
            self.last_outcome = "completed"
            self._event(now, "info", f"cycle {self.counters.started} completed")
            self._steps = []
            self._index = 0
            return
        self._enter(now)

    def _fail(self, now: float, why: str) -> None:
        self.counters.failed += 1
        self.last_outcome = f"failed in {self.state}: {why}"
        self._event(now, "error", f"cycle {self.counters.started} {self.last_outcome}")
        self._steps = []
        self._index = 0
        self._in_flight = None
        self._deadline = math.inf

    def _event(self, now: float, level: str, text: str) -> None:
        event = Event(now, level, text)
        self.events.append(event)
        del self.events[:-200]  # a bounded log; the counters keep the totals
        if self.on_event is not None:
            try:
                self.on_event(event)
            except Exception:  # noqa: BLE001 - a failing logger must not break the cycle
                pass


def _seven(params: tuple[float, ...]) -> tuple[float, float, float, float, float, float, float]:
    p = tuple(float(v) for v in params[:7]) + (0.0,) * (7 - min(7, len(params)))
    return p  # type: ignore[return-value]
