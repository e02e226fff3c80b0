"""Missions from battery readings: one extraction for every log format (no ROS, no pymavlink).

A reader (rosbag, dataflash, ulog) turns a recording into `BatterySeries`:
one vehicle's battery readings in percent (NaN where the message said
"unknown" or was rejected), their stamps, and what the log tells about
charges: recorded recharge commands, flying intervals (armed, not charging)
and battery resets or swaps. `flights` cuts a series into `Flight`s on the
decision-step grid (`step_seconds`):

* steps come from the stamps exactly as the belief_node takes them
  (`drone_energy.step_clock.StepClock.step_of`: step = round((stamp - start) / period),
  the first reading of a step is used, a later one is out of order, a step
  with no reading is a missed reading); a jump beyond `max_gap` steps
  starts a new flight, where the node would reject the reading;
* charges: recorded commands (`<ns>/recharge_cmd`, % points to add) with
  their recorded amounts. A planner that sends one command per step, as the
  belief_node does (0 for "fly on", also for steps without a reading), is
  matched by order: the k-th command is step k (and commands beyond the last
  reading, at most a tenth more, are steps without one). Otherwise a command counts at the step of
  the last reading received before it (a planner that answers readings). Without
  commands, a charge is detected: a rise of the level by more than
  `min_jump` % points between consecutive readings, the end of a flying
  interval (a landing: the time on the ground is no mission step) and a
  battery reset or swap; its amount is unknown to the fit (NaN in
  `Flight.charges()`: the fit's filter restarts from a flat prior there) and
  estimated for the replay (`Flight.estimated`) as the rise plus the typical
  consumption of the steps in between.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from drone_energy.step_clock import StepClock

SEC = 1_000_000_000

#: Default threshold (% points) for a rise of the level to count as a charge.
MIN_JUMP = 5.0


@dataclass
class BatterySeries:
    """One vehicle's battery as recorded (times in ns; readings in arrival order)."""

    name: str  # the battery's namespace or log file (and instance)
    source: str  # rosbag, dataflash or ulog
    stamps: np.ndarray  # (n,) int64: each reading's stamp (header stamp, log timestamp)
    percents: np.ndarray  # (n,) percent; NaN: unknown or rejected
    arrival: np.ndarray | None = None  # (n,) int64 receive times (bag log time); None: the stamps
    commands: list[tuple[int, float]] | None = None  # (receive time, % to add); None: no command topic
    flying: list[tuple[int, int]] | None = None  # [start, end) intervals; None: flying throughout
    resets: list[tuple[int, str]] = field(default_factory=list)  # (time, what): battery resets or swaps
    rejected: dict[str, int] = field(default_factory=dict)  # reject reason -> count

    def __post_init__(self) -> None:
        self.stamps = np.asarray(self.stamps, dtype=np.int64)
        self.percents = np.asarray(self.percents, dtype=float)
        if self.arrival is None:
            self.arrival = self.stamps
        self.arrival = np.asarray(self.arrival, dtype=np.int64)
        if not self.stamps.shape == self.percents.shape == self.arrival.shape:
            raise ValueError(f"{self.name}: stamps, percents and arrival times need the same length")


@dataclass
class Flight:
    """One mission of one vehicle on the decision-step grid."""

    name: str
    index: int
    source: str
    step_seconds: float
    start_ns: int
    readings_: np.ndarray  # (steps,) percent, NaN: missed or rejected
    estimated: np.ndarray  # (steps,) % added at each step: recorded, or estimated where detected
    known: np.ndarray  # (steps,) bool: the amount was recorded (a command), not estimated
    kinds: dict[int, str] = field(default_factory=dict)  # step -> how its charge was found
    commanded: bool = False  # the charges come from recorded commands (nothing to detect)
    times_ns: np.ndarray | None = None  # (steps,) receive time of each step's reading (-1: missed)
    events_ns: dict[int, int] = field(default_factory=dict)  # step -> time of the log's own event there

    @property
    def steps(self) -> int:
        return int(self.readings_.size)

    def readings(self) -> np.ndarray:
        return self.readings_.copy()

    def charges(self) -> np.ndarray:
        """The charges as the fit takes them: recorded amounts, NaN where only detected."""
        a = self.estimated.copy()
        for k in self.kinds:
            if not self.known[k]:
                a[k] = math.nan
        return a

    def discontinuities(self) -> list[dict]:
        """Every step where the level is not carried on (charges, resets, swaps, unexplained jumps).

        `time_s`: the log's event time when it has one, else the receive time of the first
        reading after the step (where the new level shows); seconds on the log's clock.
        `before` / `after`: the last reading at or before the step and the first after it.
        """
        out = []
        y = self.readings_
        for k, kind in sorted(self.kinds.items()):
            before = [i for i in range(k, -1, -1) if math.isfinite(y[i])][:1]
            after = [i for i in range(k + 1, y.size) if math.isfinite(y[i])][:1]
            t = self.events_ns.get(k)
            if t is None and after and self.times_ns is not None and self.times_ns[after[0]] >= 0:
                t = int(self.times_ns[after[0]])
            out.append({"step": k, "kind": kind, "time_s": None if t is None else t / SEC,
                        "before": float(y[before[0]]) if before else None,
                        "after": float(y[after[0]]) if after else None})
        return out

    def summary(self) -> dict:
        seen = np.isfinite(self.readings_)
        return {"name": self.name, "index": self.index, "source": self.source, "steps": self.steps,
                "readings": int(seen.sum()), "missed": int((~seen).sum()),
                "charges": {str(k): v for k, v in sorted(self.kinds.items())},
                "discontinuities": self.discontinuities(), "start_s": self.start_ns / SEC}


@dataclass
class _Segment:
    """Readings of one flying interval on its own step clock."""

    start: int
    y: list[float]
    arrival_of_step: list[int]  # receive time of the reading that made each step (-1: missed)
    new_flight: bool = False  # starts a new mission (the first, or after a gap the node would reject)


def _segments(s: BatterySeries, period_ns: int, max_gap: int) -> list[_Segment]:
    """Readings to steps, the node's way, per flying interval (a new clock after a too-long gap)."""
    order = np.argsort(s.arrival, kind="stable")
    intervals = s.flying if s.flying is not None else [(-(2**62), 2**62)]
    out: list[_Segment] = []
    for lo, hi in intervals:
        seg: _Segment | None = None
        clock: StepClock | None = None
        for i in order:
            t = int(s.arrival[i])
            if not lo <= t < hi:
                continue
            if seg is None:
                seg = _Segment(int(s.stamps[i]), [], [], new_flight=not out)
                clock = StepClock(period_ns, seg.start, max_gap)
            assert clock is not None
            step, why = clock.step_of(int(s.stamps[i]), len(seg.y))
            if why == "out_of_range":  # the node would reject it; a log goes on in a new flight
                out.append(seg)
                seg = _Segment(int(s.stamps[i]), [], [], new_flight=True)
                clock = StepClock(period_ns, seg.start, max_gap)
                step = 0
            if step is None:
                continue  # out of order: its step was already taken
            missing = step - len(seg.y)
            seg.y.extend([math.nan] * missing)
            seg.arrival_of_step.extend([-1] * missing)
            seg.y.append(float(s.percents[i]))
            seg.arrival_of_step.append(t)
        if seg is not None:
            out.append(seg)
    return [g for g in out if g.y]


def _step_at(arrival_of_step: list[int], t: int) -> int:
    """The step of the last reading received at or before t (-1: before the first)."""
    best = -1
    for k, a in enumerate(arrival_of_step):
        if 0 <= a <= t:
            best = k
    return best


def typical_consumption(y: np.ndarray, min_jump: float = MIN_JUMP) -> float:
    """Median drop per step between consecutive readings that are no charge (0 if none)."""
    idx = np.flatnonzero(np.isfinite(y))
    if idx.size < 2:
        return 0.0
    gap = np.diff(idx)
    drop = -np.diff(y[idx])
    ok = drop >= -min_jump
    return float(np.median(drop[ok] / gap[ok])) if ok.any() else 0.0


def flights(s: BatterySeries, step_seconds: float, min_jump: float = MIN_JUMP, max_gap: int = 1000,
            min_steps: int = 3) -> list[Flight]:
    """The series' missions on the step grid, with their charges (module doc)."""
    if not step_seconds > 0:
        raise ValueError(f"step_seconds must be > 0 (got {step_seconds})")
    period = int(round(step_seconds * SEC))
    segs = _segments(s, period, max_gap)
    # The flying intervals of one log are one mission (landings are charges);
    # a too-long gap starts a new one.
    groups: list[list[_Segment]] = []
    for g in segs:
        if g.new_flight or not groups:
            groups.append([g])
        else:
            groups[-1].append(g)
    out: list[Flight] = []
    for group in groups:
        f = _flight(s, group, step_seconds, min_jump, len(out))
        if f.steps >= min_steps:
            out.append(f)
    return out


def _flight(s: BatterySeries, group: list[_Segment], step_seconds: float, min_jump: float, index: int) -> Flight:
    y = np.array([v for g in group for v in g.y], dtype=float)
    arrival = [t for g in group for t in g.arrival_of_step]
    n = y.size
    est = np.zeros(n)
    known = np.zeros(n, dtype=bool)
    kinds: dict[int, str] = {}
    dbar = typical_consumption(y, min_jump)

    if s.commands is not None and len(group) == 1 and n <= len(s.commands) <= n + max(5, n // 10):
        # one command per step: by order (the belief_node decides missed steps too, also after
        # the last reading); a planner that answers every reading of a faster gauge is matched by time
        extra = len(s.commands) - n
        y = np.append(y, np.full(extra, math.nan))
        est, known, n = np.zeros(n + extra), np.zeros(n + extra, dtype=bool), n + extra
        for k, (_, amount) in enumerate(s.commands):
            if math.isfinite(amount) and amount > 0:
                est[k], known[k], kinds[k] = float(amount), True, "command"
    elif s.commands is not None:
        for t, amount in s.commands:
            k = _step_at(arrival, t)
            if k >= 0 and math.isfinite(amount) and amount > 0:
                est[k], known[k], kinds[k] = float(amount), True, "command"
            elif k >= 0 and known[k]:
                est[k], known[k] = 0.0, False  # a later command of the same step said "no charge"
                kinds.pop(k, None)
    else:
        idx = np.flatnonzero(np.isfinite(y))
        for i, j in zip(idx[:-1], idx[1:], strict=True):
            if y[j] - y[i] > min_jump:
                kinds[int(j - 1)] = "level jump"
        ends = np.cumsum([len(g.y) for g in group])[:-1] - 1
        for k in ends:
            if kinds.get(int(k), "level jump") == "level jump":
                kinds[int(k)] = "landing"  # what the log says beats what the levels suggest
        for k in [k for k, what in kinds.items() if what == "landing" and not rise_after(y, k, dbar) > min_jump]:
            del kinds[k]  # landed and took off again without charging
    events: dict[int, int] = {}
    for t, what in s.resets:  # a reset or swap splits the mission there, with or without commands
        k = _step_at(arrival, t)
        if k >= 0 and k not in events:  # the first event of a step names it (a command before its effect)
            kinds[k], events[k] = what, t
            known[k] = False  # a charge commanded there no longer says the level after: a new pack or gauge does
    if s.commands is None or any(not known[k] for k in kinds):
        unknown = {k: v for k, v in kinds.items() if not known[k]}
        est = np.where(known, est, estimate_amounts(y, unknown, dbar))
    times = np.array(arrival + [-1] * (n - len(arrival)), dtype=np.int64)
    return Flight(s.name, index, s.source, step_seconds, group[0].start, y, est, known, kinds,
                  commanded=s.commands is not None, times_ns=times, events_ns=events)


def rise_after(y: np.ndarray, k: int, dbar: float) -> float:
    """Level rise from the last reading at or before step k to the first after it, plus the consumption between."""
    before = [i for i in range(k, -1, -1) if math.isfinite(y[i])][:1]
    after = [i for i in range(k + 1, y.size) if math.isfinite(y[i])][:1]
    if not before or not after:
        return math.nan
    i, j = before[0], after[0]
    return float(y[j] - y[i] + dbar * (j - i))


def estimate_amounts(y: np.ndarray, kinds: dict[int, str], dbar: float) -> np.ndarray:
    """Each detected charge's amount: the rise it makes plus the consumption of the steps between (>= 0)."""
    est = np.zeros(y.size)
    for k in kinds:
        a = rise_after(y, k, dbar)
        est[k] = max(a, 0.0) if math.isfinite(a) else 0.0
    return est
