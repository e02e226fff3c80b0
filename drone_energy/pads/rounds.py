"""Lockstep grant rounds (ROS-free core of charger_node with `drones: N`): step t's pads are granted
once, after every drone has reported step t, so a mission over ROS grants exactly what the
simulator (`pads.sim.PadSim`) grants on the same draws.

Every drone sends one round message per step t, tagged with t: `request` (queued: the
belief of step t), `alive` (on a pad) or `none` (flying, no request). When all N drones
have reported step t (or `timeout` seconds after the round opened: a drone that missed a
round is left out of the following ones until it reports again), the round closes:
the allocator's timeouts apply, every free pad in service goes to the queue in
`queue_order` (FIFO by the step of the first request, or priority), every queued drone
hears `grant` (the pad) or `queued`, and the `release`s tagged t are applied - after the
grants, since a drone taking off at step t holds its pad through step t. A `release` for
a round already closed (a grant declined, a one-step charge) is applied at once; a
`request` repeated for a closed round (the drone missed our answer) gets the answer again.
Messages for later steps wait in the inbox until their round opens; duplicates count once.
"""

from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import dataclass, field

from drone_energy.pads.allocator import Event, PadAllocator

ROUND_VERBS = ("request", "alive", "none")
#: Where drones (in their namespaces) reach a charger_node in the root namespace (msg_adapters/pads.py).
REQUEST_TOPIC, GRANT_TOPIC, STATUS_TOPIC = "/pads/request", "/pads/grant", "/pads/status"


@dataclass
class _Report:
    verb: str
    drone: str
    mean: float
    var: float


@dataclass
class LockstepRounds:
    allocator: PadAllocator
    drones: int
    timeout: float = 10.0
    step: int | None = None  # the open round (None: nothing heard yet)
    closed: int = 0  # rounds closed so far
    timed_out: int = 0  # rounds closed by the timeout
    _inbox: dict[int, list[_Report]] = field(default_factory=lambda: defaultdict(list), repr=False)
    _opened: float | None = field(default=None, repr=False)
    _absent: set[str] = field(default_factory=set, repr=False)
    _known: set[str] = field(default_factory=set, repr=False)
    _answers: dict[str, Event] = field(default_factory=dict, repr=False)  # each drone's last grant / queued

    def __post_init__(self) -> None:
        if isinstance(self.drones, bool) or not isinstance(self.drones, int) or self.drones < 1:
            raise ValueError(f"drones must be an integer >= 1, got {self.drones!r}")
        if not (math.isfinite(self.timeout) and self.timeout > 0):
            raise ValueError(f"round timeout must be > 0 seconds, got {self.timeout!r}")

    def report(self, verb: str, drone: str, step: int, mean: float, var: float, now: float) -> list[Event]:
        """One drone's message for step `step`; the events of the rounds it completes."""
        if verb not in (*ROUND_VERBS, "release"):
            raise ValueError(f"unknown verb {verb!r}")
        if step < 0:
            raise ValueError(f"{drone}: step must be >= 0 in lockstep, got {step}")
        if self.step is None:
            self.step, self._opened = step, now
        if step < self.step:  # a round already closed
            last = self._answers.get(drone)
            if verb == "request" and last is not None and last.step == step:
                return [last]  # a repeat: our answer was lost, send it again
            if verb == "release":
                self.allocator.release(drone)
            elif verb == "request":  # a late request (its round timed out): queued, granted next round
                self.allocator.request(drone, mean, var, now, since=step)
            elif verb == "alive":
                self.allocator.alive(drone, mean, var, now)
            return []
        if verb != "release":
            self._absent.discard(drone)
            self._known.add(drone)
        if self._opened is None:
            self._opened = now
        self._inbox[step].append(_Report(verb, drone, mean, var))
        return self._close_complete(now)

    def expire(self, now: float) -> list[Event]:
        """The clock: a round open for more than `timeout` closes without the drones not heard."""
        if self.step is None or self._opened is None or now - self._opened <= self.timeout:
            return self.allocator.tick(now, grant=False)
        heard = self._heard()
        events = self._close(now)
        self.timed_out += 1
        self._absent = self._known - heard  # not waited for again until they report
        return events + self._close_complete(now)

    def _heard(self) -> set[str]:
        return {r.drone for r in self._inbox.get(self.step, []) if r.verb != "release"}

    def _close_complete(self, now: float) -> list[Event]:
        events = []
        while (heard := self._heard()) and len(heard | self._absent) >= self.drones:
            events += self._close(now)
        return events

    def _close(self, now: float) -> list[Event]:
        t = self.step
        reports = self._inbox.pop(t, [])
        a = self.allocator
        for r in reports:
            if r.verb == "request":
                a.request(r.drone, r.mean, r.var, now, since=t)
            elif r.verb == "alive":
                a.alive(r.drone, r.mean, r.var, now)
        queued = set(a.queue)
        events = [Event(e.kind, e.drone, e.pad, e.reason, t) for e in a.tick(now)]
        granted = {e.drone for e in events if e.kind == "grant"}
        events += [Event("queued", d, -1, "", t) for d in sorted(queued - granted) if d in a.queue]
        self._answers.update({e.drone: e for e in events if e.kind in ("grant", "queued")})
        for r in reports:
            if r.verb == "release":
                a.release(r.drone)
        self.step = t + 1
        self._opened = now if self._inbox.get(self.step) else None
        self.closed += 1
        return events
