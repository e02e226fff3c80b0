"""The pad allocator of a real swarm (ROS-free core of `charger_node`): requests, grants, leases, timeouts.

Drones talk to it with three messages, each carrying the drone's id and, for the
first two, its belief (mean, var):

* `request`: put me in the queue (again: refresh my request); from a pad holder, the
  same as `alive`.
* `alive`: I still hold my pad / I am still waiting (a heartbeat).
* `release`: I am done (took off) or no longer want a pad.

`tick(now)` applies the clock: a holder silent for more than `lease_timeout`
seconds is taken for dead and its pad is freed (a `revoke` event, reason
`lease expired`); a queued drone silent for more than `request_timeout` is
dropped (`dropped`). A pad taken out of service (`set_in_service(k, False)`)
revokes its holder (reason `out of service`), who goes back into the queue with
its original request time and latest belief (first in line under FIFO). Then every free pad in service is granted
to the queue in the order of `pads.sim.queue_order` (the same rule the simulator's
policies (a)-(c) use): `grant` events naming the pad.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

import numpy as np

from drone_energy.model import ModelParams
from drone_energy.pads.sim import ALLOCATORS, queue_order


@dataclass(frozen=True)
class Event:
    kind: str  # "grant", "revoke", "dropped", "queued" (lockstep: not granted this round)
    drone: str
    pad: int = -1
    reason: str = ""
    step: int = -1  # lockstep: the round (step) the event answers


@dataclass
class _Queued:
    since: float
    mean: float
    var: float
    seen: float


@dataclass
class _Pad:
    holder: str | None = None
    seen: float = 0.0
    in_service: bool = True
    request: _Queued | None = None  # the holder's request, with its latest belief


@dataclass
class PadAllocator:
    params: ModelParams
    pads: int
    allocator: str = "priority"
    lease_timeout: float = 5.0
    request_timeout: float = 5.0
    _pads: list[_Pad] = field(init=False, repr=False)
    _queue: dict[str, _Queued] = field(init=False, repr=False, default_factory=dict)

    def __post_init__(self) -> None:
        if isinstance(self.pads, bool) or not isinstance(self.pads, int) or self.pads < 1:
            raise ValueError(f"pads must be an integer >= 1, got {self.pads!r}")
        if self.allocator not in ALLOCATORS:
            raise ValueError(f"allocator must be one of {', '.join(ALLOCATORS)}, got {self.allocator!r}")
        for name in ("lease_timeout", "request_timeout"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be > 0 seconds, got {v!r}")
        self._pads = [_Pad() for _ in range(self.pads)]

    # ------------------------------------------------------------------ views

    def holder(self, pad: int) -> str | None:
        return self._pads[pad].holder

    def pad_of(self, drone: str) -> int | None:
        return next((k for k, p in enumerate(self._pads) if p.holder == drone), None)

    def in_service(self, pad: int) -> bool:
        return self._pads[pad].in_service

    @property
    def queue(self) -> list[str]:
        """Queued drones in the order they would be granted now."""
        # Natural order of the ids (drone_2 before drone_10): the last tie-break is the drone index, as
        # in the simulator, whatever order the requests arrived in.
        names = sorted(self._queue, key=_natural)
        if not names:
            return []
        q = [self._queue[n] for n in names]
        order = queue_order(self.params, self.allocator, np.array([e.mean for e in q]), np.array([e.var for e in q]),
                            np.array([e.since for e in q]))
        return [names[i] for i in order]

    # ------------------------------------------------------------------ messages

    def request(self, drone: str, mean: float, var: float, now: float, since: float | None = None) -> None:
        """Queue `drone` (first request: at `since`, default now) or refresh its belief."""
        _check_belief(drone, mean, var)
        k = self.pad_of(drone)
        if k is not None:
            self._heard(k, mean, var, now)
            return
        old = self._queue.get(drone)
        self._queue[drone] = _Queued(old.since if old else (now if since is None else since), float(mean), float(var),
                                     now)

    def alive(self, drone: str, mean: float, var: float, now: float) -> bool:
        """A heartbeat; False when the drone neither holds a pad nor waits (it should request)."""
        _check_belief(drone, mean, var)
        k = self.pad_of(drone)
        if k is not None:
            self._heard(k, mean, var, now)
            return True
        q = self._queue.get(drone)
        if q is None:
            return False
        q.mean, q.var, q.seen = float(mean), float(var), now
        return True

    def _heard(self, pad: int, mean: float, var: float, now: float) -> None:
        p = self._pads[pad]
        p.seen = now
        if p.request is not None:
            p.request.mean, p.request.var = float(mean), float(var)

    def release(self, drone: str) -> int | None:
        """Free the drone's pad (or drop its request); the pad it held, if any."""
        self._queue.pop(drone, None)
        k = self.pad_of(drone)
        if k is not None:
            self._pads[k].holder, self._pads[k].request = None, None
        return k

    def set_in_service(self, pad: int, in_service: bool, now: float, grant: bool = True) -> list[Event]:
        """Take pad `pad` out of service (its holder is revoked and queued again) or back; `grant`: as `tick`."""
        if not 0 <= pad < self.pads:
            raise ValueError(f"no pad {pad} (pads 0..{self.pads - 1})")
        p = self._pads[pad]
        p.in_service = bool(in_service)
        events = []
        if not in_service and p.holder is not None:
            drone, p.holder = p.holder, None
            # back in the queue with its original request time and latest belief
            req = p.request
            req.seen = now
            self._queue[drone] = req
            events.append(Event("revoke", drone, pad, "out of service"))
        return events + self.tick(now, grant)

    # ------------------------------------------------------------------ the clock

    def tick(self, now: float, grant: bool = True) -> list[Event]:
        """Apply the timeouts, then (`grant`) give every free pad in service to the queue in order."""
        events = []
        for k, p in enumerate(self._pads):
            if p.holder is not None and now - p.seen > self.lease_timeout:
                events.append(Event("revoke", p.holder, k, "lease expired"))
                p.holder = None
        for drone in [d for d, q in self._queue.items() if now - q.seen > self.request_timeout]:
            del self._queue[drone]
            events.append(Event("dropped", drone, -1, "request expired"))
        if not grant:
            return events
        free = [k for k, p in enumerate(self._pads) if p.holder is None and p.in_service]
        for k, drone in zip(free, self.queue, strict=False):
            p = self._pads[k]
            p.holder, p.seen, p.request = drone, now, self._queue.pop(drone)
            events.append(Event("grant", drone, k))
        return events


def _natural(name: str) -> list[tuple[int, int, str]]:
    return [(1, int(part), "") if part.isdigit() else (0, 0, part) for part in re.split(r"(\d+)", name)]


def _check_belief(drone: str, mean: float, var: float) -> None:
    if not drone:
        raise ValueError("a request needs the drone's id")
    if not (math.isfinite(mean) and math.isfinite(var) and var >= 0):
        raise ValueError(f"{drone}: belief must be finite with var >= 0, got mean={mean!r}, var={var!r}")
