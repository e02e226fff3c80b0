"""The bridge's recharge cycle: a small explicit state machine, no ROS, no MAVLink, no I/O.

    IDLE --request (screened: autopilot.requests)--> RETURNING (RTL | LAND | SET_MODE, waits for its ACK)
         --> LANDING   (until HEARTBEAT shows disarmed AND a time_boot_ms sample of the same boot
                        came after it: a reboot is never a landing; land_timeout)
         --> HELD      (only when not at a charging site, or after a reboot while flying: waits
                        for an operator decision, charge here or abort; decision_timeout)
         --> CHARGING  (reset: BATTERY_RESET to the target, then the reading; wait: the reading
                        rises (an autopilot reboot there is a battery swap); external: a pad or
                        an operator confirms; charge_timeout)
         --> RESUMING  (resume=takeoff: ready to arm (SYS_STATUS pre-arm), resume_mode, ARM with
                        backoff, TAKEOFF, climbed to 80 %, the interrupted mission item, after_takeoff_mode)
         --> IDLE      (completed; a cool-down follows)
    any step --(DENIED / FAILED / UNSUPPORTED / CANCELLED ACK, no ACK after max_attempts,
                a wait past its timeout, an operator abort)--> IDLE (failed, reported)
    RETURNING / LANDING --(the autopilot's failsafe becomes active)--> IDLE (yielded: observing)
    RETURNING / LANDING / RESUMING, armed --(a mode the bridge did not command: the pilot's switch or
                a ground station)--> IDLE (overridden: observing)

Rules:
* one command in flight at a time; re-sent only after `ack_timeout` without an
  ACK, at most `max_attempts` sends in all. TEMPORARILY_REJECTED is retried
  after `retry_delay` within the same bound; IN_PROGRESS restarts the ACK timer.
  ARM is retried after FAILED / TEMPORARILY_REJECTED with a doubling backoff
  (retry_delay, 2x, 4x ... at most backoff_max) for `arm_attempts` rounds.
* while the autopilot reports a failsafe (autopilot.failsafe) nothing is sent:
  a cycle still flying yields at once; on the ground its commands wait.
* while the link is down nothing is sent and wait timeouts are frozen; on
  recovery a command in flight is re-sent unless HEARTBEAT (or MISSION_CURRENT)
  already shows its effect, which counts as its ACK.
* in the air, a HEARTBEAT after the ACK of the bridge's last mode-changing command that shows
  another mode is the pilot's (or a ground station's) doing, unless the autopilot makes it itself
  carrying that command out (vehicle.OWN_MODES) or with a failsafe, or it is the mode from before
  the command and the new one has not shown yet (a HEARTBEAT sent before the change); the cycle
  then stops at once and never fights it, and requests are refused until the vehicle is back in
  the mission mode or on the ground.
* the target is level + add (screened to at most 100) from the autopilot's own
  reading; with no reading yet, 100.

About 500 lines, on purpose: one state machine whose plan, inputs and moves
are read together; the parts that stand alone (command screening, failsafe,
charging sites, reboot detection) are their own modules beside it.

Size (over 450 lines): one state machine, read top to bottom; its pure helpers (screening,
failsafe, sites, boot watch) are already their own modules beside it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

from drone_energy.autopilot import vehicle as v
from drone_energy.autopilot.failsafe import FailsafeWatch
from drone_energy.autopilot.requests import RequestCounters, screen
from drone_energy.autopilot.site import SiteCheck

IDLE = "IDLE"
RETURNING = "RETURNING"
LANDING = "LANDING"
HELD = "HELD"
CHARGING = "CHARGING"
CHARGED = "CHARGED"
RESUMING = "RESUMING"
STATES = (IDLE, RETURNING, LANDING, HELD, CHARGING, RESUMING)

RETURN_METHODS = ("rtl", "land", "mode")
CHARGE_METHODS = ("external", "wait", "reset")
RESUME_METHODS = ("none", "takeoff")


@dataclass(frozen=True)
class CycleConfig:
    return_method: str = "rtl"  # rtl | land | mode
    return_mode: str = "RTL"  # the mode for return_method = mode
    charge_method: str = "external"  # external (pad/operator confirms) | wait (the gauge rises) | reset (simulators)
    battery_mask: int = 1  # BATTERY_RESET param1: bit i = battery i
    charge_tolerance: float = 2.0  # % points below the target that count as charged
    resume: str = "none"  # none | takeoff
    resume_mode: str = "GUIDED"  # mode set before arming
    takeoff_altitude: float = 10.0  # m above home
    takeoff_amsl: bool = False  # NAV_TAKEOFF's altitude is above mean sea level (PX4): home AMSL + takeoff_altitude
    after_takeoff_mode: str = ""  # e.g. AUTO to go on with the mission; empty: stay
    mission_mode: str = "AUTO"  # the mode that flies the mission (PX4: MISSION)
    resume_mission: bool = True  # set the interrupted mission item before after_takeoff_mode = mission_mode
    min_charge: float = 1.0  # % points: smaller commands are ignored and counted
    cooldown: float = 60.0  # s after a completed cycle during which commands are ignored
    ack_timeout: float = 1.5  # s without COMMAND_ACK before a re-send
    max_attempts: int = 3  # sends of one command in all
    retry_delay: float = 1.0  # s after TEMPORARILY_REJECTED; first ARM backoff
    arm_attempts: int = 5  # ARM rounds (FAILED / TEMPORARILY_REJECTED answers) before the cycle fails
    backoff_max: float = 30.0  # s, the longest ARM backoff
    land_timeout: float = 300.0  # s from the return ACK to landed
    decision_timeout: float = 600.0  # s to wait for an operator decision in HELD
    charge_timeout: float = 3600.0  # s from landed to charged
    ready_timeout: float = 120.0  # s to wait for the autopilot's pre-arm checks to pass
    climb_timeout: float = 60.0  # s from the takeoff ACK to 80 % of takeoff_altitude (before after_takeoff_mode)
    sites: SiteCheck = field(default_factory=SiteCheck)

    def __post_init__(self) -> None:
        for name, allowed in (("return_method", RETURN_METHODS), ("charge_method", CHARGE_METHODS),
                              ("resume", RESUME_METHODS)):
            if getattr(self, name) not in allowed:
                raise ValueError(f"{name} must be one of {allowed}, got {getattr(self, name)!r}")
        for name in ("ack_timeout", "retry_delay", "backoff_max", "land_timeout", "decision_timeout",
                     "charge_timeout", "ready_timeout", "climb_timeout"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number of seconds, got {value!r}")
        if not (math.isfinite(self.cooldown) and self.cooldown >= 0):
            raise ValueError(f"cooldown must be >= 0 s, got {self.cooldown!r}")
        if not (math.isfinite(self.min_charge) and 0 < self.min_charge <= 100):
            raise ValueError(f"min_charge must lie in (0, 100] % points, got {self.min_charge!r}")
        if self.max_attempts < 1 or self.arm_attempts < 1:
            raise ValueError(f"max_attempts and arm_attempts must be >= 1, got {self.max_attempts}, {self.arm_attempts}")
        if not 0 <= self.charge_tolerance < 100:
            raise ValueError(f"charge_tolerance must lie in [0, 100), got {self.charge_tolerance}")
        if not 0 <= self.battery_mask < 2**24:
            raise ValueError(f"battery_mask must be a bit mask >= 0, got {self.battery_mask}")

    def modes(self) -> dict[str, str]:
        """Every mode name this configuration may send, by parameter (for validation at start)."""
        out = {"resume_mode": self.resume_mode, "after_takeoff_mode": self.after_takeoff_mode,
               "mission_mode": self.mission_mode}
        if self.return_method == "mode":
            out["return_mode"] = self.return_mode
        return {k: m for k, m in out.items() if m}


@dataclass
class _Step:
    phase: str
    label: str
    build: Callable[[], tuple[str, tuple]] | None = None  # a command step: (kind, args)
    done: Callable[[], bool] | None = None  # a wait step's condition (or a command's visible effect)
    failed: Callable[[], str] | None = None  # a wait step's failure: the reason, or ""
    skip: Callable[[], bool] | None = None  # evaluated on entry
    timeout: float = 0.0  # wait steps
    rounds: int = 1  # ARM: FAILED / TEMPORARILY_REJECTED start a new round after a backoff


@dataclass
class _InFlight:
    kind: str
    args: tuple
    attempt: int
    resend_at: float
    last_reply: str = ""  # TEMPORARILY_REJECTED: said in the failure when the attempts run out


@dataclass
class Counters:
    started: int = 0
    completed: int = 0
    failed: int = 0
    yielded: int = 0
    overridden: int = 0  # cycles stopped by a mode change the bridge did not command
    held: int = 0
    reboots_in_cycle: int = 0
    commands_sent: int = 0
    resends: int = 0
    unexpected_acks: int = 0
    requests: RequestCounters = field(default_factory=RequestCounters)


@dataclass
class Event:
    time: float
    level: str  # info | warn | error
    text: str


class RechargeCycle:
    """The recharge state machine of one drone: feed it what the autopilot says, call tick() for commands."""

    def __init__(self, config: CycleConfig, on_event: Callable[[Event], None] | None = None) -> None:
        self.config = config
        self.on_event = on_event
        self.counters = Counters()
        self.events: list[Event] = []
        self.last_outcome = ""
        self.failsafe = FailsafeWatch()
        self.boot = v.BootWatch()
        self.heartbeat: v.Heartbeat | None = None
        self.level = math.nan  # the autopilot's latest reading, %
        self.target = math.nan
        self.position: v.Position | None = None
        self.altitude = math.nan  # m above home (GLOBAL_POSITION_INT relative_alt)
        self.home: v.Position | None = None
        self.home_amsl = math.nan  # m above mean sea level: HOME_POSITION, else GLOBAL_POSITION_INT alt - relative_alt
        self._home_amsl_told = False  # HOME_POSITION gave it (the position's difference then only fills in)
        self.mission_seq: int | None = None  # MISSION_CURRENT
        self.resume_seq: int | None = None  # the mission item when the cycle began
        self.ready: bool | None = None  # SYS_STATUS pre-arm check; None: not reported
        self.ready_reported = False
        self.link_up = True
        self.site_text = ""
        self.hold_reason = ""
        self.completed_at = -math.inf
        self._disarm_seen_at = math.inf
        self._decision = ""  # "charge" | "abort"
        self._confirmed = False
        self._paused_at: float | None = None
        self._steps: list[_Step] = []
        self._index = 0
        self._deadline = math.inf
        self._rounds_left = 0
        self._in_flight: _InFlight | None = None
        self._next_send_at = -math.inf
        self._our_mode = ""  # the mode the cycle's last accepted command leads to ("" none)
        self._our_mode_seen = False  # HEARTBEAT has shown it (a later change is someone else's)
        self._mode_before = ""  # the mode when our command was accepted: until ours shows, it may be a stale HEARTBEAT
        self._own_phase = ""  # "return" | "takeoff": which of the autopilot's own modes to allow
        self.overridden_by = ""  # the mode of the last override, until the vehicle is back on its mission or landed

    # ------------------------------------------------------------------ state

    @property
    def state(self) -> str:
        return self._steps[self._index].phase if self._index < len(self._steps) else IDLE

    @property
    def busy(self) -> bool:
        return self.state != IDLE

    @property
    def in_flight(self) -> v.Request | None:
        f = self._in_flight
        return None if f is None else v.Request(f.kind, f.args, f.attempt, self._steps[self._index].label)

    # ------------------------------------------------------------------ inputs

    def request(self, add: object, now: float) -> tuple[bool, str, str]:
        """A recharge command of `add` % points: (started a cycle, note, log level of the note)."""
        s = screen(add, self.level, busy=self.busy, failsafe=self.failsafe.describe() if self.failsafe.active else "",
                   since_completed=now - self.completed_at, min_charge=self.config.min_charge,
                   cooldown=self.config.cooldown, counters=self.counters.requests, pilot=self._pilot_has_it())
        if s.add is None:
            return False, s.note, s.level
        self.target = min(100.0, self.level + s.add) if math.isfinite(self.level) else 100.0
        self.counters.started += 1
        on_mission = self.heartbeat is not None and self.heartbeat.mode == self.config.mission_mode
        self.resume_seq = self.mission_seq if on_mission else None
        self.hold_reason, self._decision, self._confirmed = "", "", False
        self._steps, self._index, self._in_flight = self._plan(), 0, None
        mission = f", mission item {self.resume_seq}" if self.resume_seq is not None else ""
        self._event(now, "info", f"cycle {self.counters.started} started: add {s.add:.2f} %, "
                                 f"target {self.target:.1f} %{mission}")
        self._enter(now)
        return True, s.note, s.level

    def on_heartbeat(self, hb: v.Heartbeat, now: float) -> None:
        if not hb.armed and (self.heartbeat is None or self.heartbeat.armed):
            self._disarm_seen_at = now
        if hb.armed:
            self._disarm_seen_at = math.inf
        self.heartbeat = hb
        self.failsafe.on_heartbeat(hb.state, hb.mode)
        self._watch_mode(hb, now)

    def on_battery(self, percent: float, charge_state: str | None, now: float) -> None:
        if math.isfinite(percent):
            self.level = percent
        if charge_state is not None:
            self.failsafe.on_charge_state(charge_state)

    def on_position(self, where: v.Position, altitude: float = math.nan, home_amsl: float = math.nan) -> None:
        self.position = where
        if math.isfinite(altitude):
            self.altitude = altitude
        if math.isfinite(home_amsl) and not self._home_amsl_told:
            self.home_amsl = home_amsl

    def on_home(self, home: v.Position, amsl: float = math.nan) -> None:
        self.home = home
        if math.isfinite(amsl):
            self.home_amsl, self._home_amsl_told = amsl, True

    def on_mission_current(self, seq: int) -> None:
        self.mission_seq = seq

    def on_ready(self, ready: bool | None) -> None:
        self.ready, self.ready_reported = ready, True

    def on_statustext(self, severity: int, text: str, now: float) -> None:
        self.failsafe.on_statustext(severity, text, now)

    def on_boot_ms(self, ms: float, now: float) -> None:
        if self.boot.on_boot_ms(ms, now):
            self._rebooted(now)

    def on_link(self, up: bool, now: float) -> None:
        if up == self.link_up:
            return
        self.link_up = up
        if not up:
            self._paused_at = now
            return
        self._deadline += now - (self._paused_at if self._paused_at is not None else now)
        self._paused_at = None
        if self._in_flight is not None:
            self._in_flight.resend_at = now  # the ACK may have been lost with the link

    def on_ack(self, kind: str, reply: str, now: float) -> None:
        f = self._in_flight
        if f is None or kind != f.kind:
            self.counters.unexpected_acks += 1
            return
        if reply == v.ACCEPTED:
            self._in_flight = None
            self._event(now, "info", f"{kind} accepted")
            self._took_effect(f.kind, f.args)
            self._advance(now)
        elif reply == v.IN_PROGRESS:
            f.resend_at = now + self.config.ack_timeout
        elif reply in (v.FAILED, v.TEMPORARILY_REJECTED) and self._rounds_left > 1:
            self._rounds_left -= 1
            rnd = self._steps[self._index].rounds - self._rounds_left
            delay = min(self.config.backoff_max, self.config.retry_delay * 2 ** (rnd - 1))
            self._in_flight, self._next_send_at = None, now + delay
            self._event(now, "warn", f"{kind} {reply} (round {rnd}): again in {delay:.1f} s")
        elif reply == v.TEMPORARILY_REJECTED:
            f.resend_at, f.last_reply = now + self.config.retry_delay, reply
            self._event(now, "warn", f"{kind} temporarily rejected (attempt {f.attempt})")
        elif reply in v.FINAL_FAILURES:
            self._fail(now, f"{kind} {reply}")
        else:
            self._fail(now, f"{kind} answered with unknown result {reply}")

    def decide(self, charge_here: bool, now: float) -> str:
        """The operator's decision in HELD: charge where the vehicle is, or abort the cycle."""
        if self.state != HELD:
            return f"no decision pending (cycle {self.state})"
        self._decision = "charge" if charge_here else "abort"
        self._event(now, "info", f"operator decision: {'charge here' if charge_here else 'abort'}")
        return f"decision taken: {'charge here' if charge_here else 'abort'}"

    def confirm_charged(self, now: float) -> str:
        """A pad or an operator confirms the charge (charge_method external)."""
        if self.state != CHARGING or self.config.charge_method != "external":
            return f"no charge confirmation pending (cycle {self.state}, charge_method {self.config.charge_method})"
        self._confirmed = True
        self._event(now, "info", f"charge confirmed externally (autopilot reads {self.level:.1f} %)")
        return "charge confirmed"

    # ------------------------------------------------------------------ time

    def tick(self, now: float) -> v.Request | None:
        """Advance timers; the command to send now, if any."""
        if not self.busy or not self.link_up:
            return None
        step = self._steps[self._index]
        if self.failsafe.active:
            if step.phase in (RETURNING, LANDING):
                self._yield(now)
                return None
            if step.build is not None:
                return None  # on the ground: wait until the autopilot clears it
        if step.build is None:
            why = step.failed() if step.failed is not None else ""
            if why:
                self._fail(now, why)
            elif step.done is not None and step.done():
                self._event(now, "info", step.label)
                self._advance(now)
                return self.tick(now)
            elif now > self._deadline:
                self._fail(now, f"timed out after {step.timeout:.0f} s waiting: {step.label}")
            return None
        f = self._in_flight
        if f is None:
            if now < self._next_send_at:
                return None
            try:
                kind, args = step.build()
            except ValueError as exc:
                self._fail(now, f"{step.label}: {exc}")
                return None
            self._in_flight = _InFlight(kind, args, 1, now + self.config.ack_timeout)
            self.counters.commands_sent += 1
            return v.Request(kind, args, 1, step.label)
        if now < f.resend_at:
            return None
        if step.done is not None and step.done():
            self._in_flight = None
            self._took_effect(f.kind, f.args)
            self._event(now, "info", f"{f.kind}: effect seen, taken as accepted")
            self._advance(now)
            return self.tick(now)
        if f.attempt >= self.config.max_attempts:
            self._fail(now, f"{f.kind}: {f.last_reply or 'no ACK'} after {f.attempt} attempts")
            return None
        f.attempt += 1
        f.resend_at = now + self.config.ack_timeout
        self.counters.commands_sent += 1
        self.counters.resends += 1
        self._event(now, "warn", f"{f.kind}: re-sent (attempt {f.attempt})")
        return v.Request(f.kind, f.args, f.attempt, step.label)

    # ------------------------------------------------------------------ plan

    def _plan(self) -> list[_Step]:
        c = self.config
        steps: list[_Step] = []
        if c.return_method == "rtl":
            steps.append(_Step(RETURNING, "return to launch", lambda: (v.RETURN_TO_LAUNCH, ())))
        elif c.return_method == "land":
            steps.append(_Step(RETURNING, "land", lambda: (v.LAND, ())))
        else:
            steps.append(self._mode_step(RETURNING, c.return_mode))
        steps.append(_Step(LANDING, "landed and disarmed", done=self._landed, timeout=c.land_timeout))
        steps.append(_Step(HELD, "operator decision: charge here", done=lambda: self._decision == "charge",
                           failed=lambda: "aborted by the operator" if self._decision == "abort" else "",
                           skip=self._at_site, timeout=c.decision_timeout))
        if c.charge_method == "reset":
            steps.append(_Step(CHARGING, "battery reset",
                               lambda: (v.BATTERY_RESET, (c.battery_mask, round(self.target, 2)))))
        if c.charge_method == "external":
            steps.append(_Step(CHARGING, "charge confirmed", done=lambda: self._confirmed, timeout=c.charge_timeout))
        else:
            steps.append(_Step(CHARGING, "charged reading", done=self._charged, timeout=c.charge_timeout))
        if c.resume == "takeoff":
            steps.append(_Step(RESUMING, "ready to arm", done=self._ready, timeout=c.ready_timeout))
            steps.append(self._mode_step(RESUMING, c.resume_mode))
            steps.append(_Step(RESUMING, "arm", lambda: (v.ARM, ()), done=self._armed, rounds=c.arm_attempts))
            steps.append(_Step(RESUMING, "takeoff", lambda: (v.TAKEOFF, (self._takeoff_param(),))))
            if c.after_takeoff_mode:
                # ArduCopter refuses AUTO while still on the ground ("Auto: Missing Takeoff Cmd"): climb first.
                steps.append(_Step(RESUMING, "climbed", done=lambda: self.altitude >= 0.8 * c.takeoff_altitude,
                                   timeout=c.climb_timeout))
                if c.resume_mission and c.after_takeoff_mode == c.mission_mode:
                    steps.append(_Step(RESUMING, "mission item", lambda: (v.SET_MISSION_CURRENT, (self.resume_seq,)),
                                       done=lambda: self.mission_seq == self.resume_seq,
                                       skip=lambda: self.resume_seq is None))
                steps.append(self._mode_step(RESUMING, c.after_takeoff_mode))
        return steps

    def _takeoff_param(self) -> float:
        """NAV_TAKEOFF's altitude as the autopilot reads it: above home (ArduPilot) or above mean sea level (PX4)."""
        c = self.config
        if not c.takeoff_amsl:
            return c.takeoff_altitude
        if not math.isfinite(self.home_amsl):
            # PX4 would take a relative value as AMSL, below the ground ("Already higher than takeoff altitude")
            raise ValueError("home altitude above mean sea level unknown (no HOME_POSITION or GLOBAL_POSITION_INT "
                             "with a fix): the autopilot reads the takeoff altitude as AMSL")
        return round(self.home_amsl + c.takeoff_altitude, 2)

    def _mode_step(self, phase: str, name: str) -> _Step:
        return _Step(phase, f"set mode {name}", lambda: (v.SET_MODE, (name,)),
                     done=lambda: self.heartbeat is not None and self.heartbeat.mode == name)

    def _landed(self) -> bool:
        # A disarmed HEARTBEAT alone may be the first one of a rebooted autopilot: the landing counts
        # once a time_boot_ms sample of the same boot (no reboot seen) arrived after it.
        return (self.heartbeat is not None and not self.heartbeat.armed
                and self.boot.last_sample_at > self._disarm_seen_at)

    def _at_site(self) -> bool:
        if self.hold_reason:
            return False
        ok, self.site_text = self.config.sites.check(self.position, self.home)
        return ok

    def _armed(self) -> bool:
        return self.heartbeat is not None and self.heartbeat.armed

    def _ready(self) -> bool:
        return self.ready is True or (self.ready_reported and self.ready is None)

    def _charged(self) -> bool:
        return math.isfinite(self.level) and self.level >= self.target - self.config.charge_tolerance

    # ------------------------------------------------------------------ moves

    def _enter(self, now: float) -> None:
        while self._index < len(self._steps):
            step = self._steps[self._index]
            if step.skip is None or not step.skip():
                break
            if step.phase == HELD:
                self._event(now, "info", f"landed at a charging site: {self.site_text}")
            self._index += 1
        if self._index >= len(self._steps):
            self._complete(now)
            return
        step = self._steps[self._index]
        if step.phase == HELD:
            self.counters.held += 1
            why = self.hold_reason or f"landed away from any charging site: {self.site_text}"
            self._event(now, "warn", f"{why}; waiting for an operator decision (charge here or abort)")
        self._deadline = now + step.timeout if step.build is None else math.inf
        self._next_send_at, self._rounds_left = -math.inf, step.rounds

    def _advance(self, now: float) -> None:
        step = self._steps[self._index]
        self._index += 1
        if step.phase == CHARGING and self.state != CHARGING:
            self._event(now, "info", f"{CHARGED}: reading {self.level:.1f} % (target {self.target:.1f} %)")
        self._enter(now)

    def _complete(self, now: float) -> None:
        self.counters.completed += 1
        self.completed_at = now
        self.last_outcome = "completed"
        self._event(now, "info", f"cycle {self.counters.started} completed")
        self._clear()

    def _rebooted(self, now: float) -> None:
        self.failsafe.reset()
        self.ready, self.ready_reported, self.mission_seq = None, False, None
        state = self.state
        self._event(now, "warn", f"autopilot rebooted (time_boot_ms went back) during {state}")
        if state == IDLE:
            return
        self.counters.reboots_in_cycle += 1
        self._in_flight = None
        if state in (RETURNING, LANDING):
            self.hold_reason = f"autopilot rebooted during {state}: not taken for a landing"
            self._index = next(i for i, s in enumerate(self._steps) if s.phase == HELD)
            self._enter(now)
        elif state == CHARGING:
            self.level = math.nan  # a battery swap: the new boot's reading decides
        elif state == RESUMING:
            self._index = next(i for i, s in enumerate(self._steps) if s.phase == RESUMING)
            self._enter(now)

    def _took_effect(self, kind: str, args: tuple) -> None:
        """What mode the accepted command leads to, and which modes the autopilot may add by itself."""
        mode = {v.RETURN_TO_LAUNCH: "RTL", v.LAND: "LAND", v.SET_MODE: args[0] if args else ""}.get(kind)
        if mode is not None:
            self._our_mode, self._our_mode_seen = mode, False
            self._mode_before = self.heartbeat.mode if self.heartbeat is not None else ""
            self._own_phase = "return" if self.state == RETURNING else ""
        elif kind == v.TAKEOFF:
            self._own_phase = "takeoff"

    def _watch_mode(self, hb: v.Heartbeat, now: float) -> None:
        """A cycle in the air stops when someone else changes the mode (the failsafe's changes are tick's)."""
        if not self._our_mode or self.state not in (RETURNING, LANDING, RESUMING) or self.failsafe.active:
            return
        if self._in_flight is not None and self._in_flight.kind == v.SET_MODE:
            return  # our own change is on its way
        if hb.mode == self._our_mode:
            self._our_mode_seen = True
            return
        own = v.OWN_MODES.get((hb.autopilot, self._own_phase), ())
        stale = not self._our_mode_seen and hb.mode == self._mode_before
        if stale or not hb.armed or not hb.mode or hb.mode in own:
            return
        self.counters.overridden += 1
        self.overridden_by = hb.mode
        self.last_outcome = (f"overridden in {self.state}: mode {hb.mode}, not commanded by the bridge "
                             f"(it had set {self._our_mode}): the pilot or a ground station has the vehicle")
        self._event(now, "error", f"cycle {self.counters.started} {self.last_outcome}; observing only")
        self._clear()

    def _pilot_has_it(self) -> str:
        """Why requests are refused after an override ("" once the mission mode is back or the vehicle landed)."""
        hb = self.heartbeat
        if self.overridden_by and (hb is None or not hb.armed or hb.mode == self.config.mission_mode):
            self.overridden_by = ""
        return f"the pilot or a ground station has the vehicle (override to {self.overridden_by})" \
            if self.overridden_by else ""

    def _yield(self, now: float) -> None:
        self.counters.yielded += 1
        self.last_outcome = f"yielded in {self.state} to the autopilot's failsafe ({self.failsafe.describe()})"
        self._event(now, "error", f"cycle {self.counters.started} {self.last_outcome}: observing only")
        self._clear()

    def _fail(self, now: float, why: str) -> None:
        self.counters.failed += 1
        self.last_outcome = f"failed in {self.state}: {why}"
        self._event(now, "error", f"cycle {self.counters.started} {self.last_outcome}")
        self._clear()

    def _clear(self) -> None:
        self._steps, self._index, self._in_flight, self._deadline = [], 0, None, math.inf
        self._our_mode, self._our_mode_seen, self._own_phase, self._mode_before = "", False, "", ""

    def _event(self, now: float, level: str, text: str) -> None:
        event = Event(now, level, text)
        self.events.append(event)
        del self.events[:-200]  # a bounded log; the counters keep the totals
        if self.on_event is not None:
            try:
                self.on_event(event)
            except Exception:  # noqa: BLE001 - a failing logger must not break the cycle
                pass
