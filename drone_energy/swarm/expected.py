"""What a swarm mission must look like, from the runner's own record of the faults it injected. No ROS.

The offline check (swarm/verify.py) must not learn which steps a drone missed from the drone: a node
that wrongly drops readings would then still "match". Here the expected steps come from
`Schedule` (which drones the runner killed, when it cut or spoiled which host's link, on
CLOCK_MONOTONIC) and the sim's timeline (when each step's readings went out and when the step
closed: the plant's facts, not the node's):

* lockstep, no fault: no step predict-only, no straggler;
* a drone killed after step k (no restart): the sim gets nothing from it after k (stragglers
  k+1.., required);
* a host's link down from D to U: a step whose readings (first send and every re-send, all between
  its opening and its closing) went out inside (D + EDGE, U - NEIGH_HOLD - EDGE) reached none of
  that host's drones: predict-only and late, required (a packet sent later may wait in the sender's
  kernel for the link and be read after it; in free mode only within the watchdog's miss_after). A
  step whose readings went out within EDGE of D, or later in the cut (a re-send after U, or a packet
  the kernel held, may get through), may go either way: allowed; so may
  a late decision up to REPAIR s after U (the reliable repair of what the outage lost). Every other
  step must be heard and on time;
* a lossy link: which packets the kernel drops is not reproducible (hosts.set_loss), so the
  schedule gives the window only: predict-only and late steps are allowed inside it, none outside;
* free mode: the sim does not wait, so a late decision on a loaded machine is the mode, not a
  fault: up to FREE_SHARE of a drone's steps may be late anywhere (outside fault windows), and
  predict-only (the node's watchdog) only at such a step or one the sim itself published late
  (more than half a period behind its clock).

`judge` compares a drone's reported predict-only steps and the sim's stragglers with that and
says which predict-only steps the offline evaluator models: the required ones plus the reported
ones the schedule allows (at an outage's edges, inside a lossy window, at a disturbed free-mode
step), never one it does not.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from drone_energy.swarm.options import FREE_MISS_AFTER

#: Seconds of slack at each edge of an outage: a reading sent this close to the link going down (or up) may
#: or may not have crossed it (the send loop, the veth and the bridge take milliseconds, a loaded machine more).
EDGE = 0.1
#: Most seconds a packet sent into the cut can still be delivered after the link returns: the sender's kernel
#: queues packets to a neighbour whose address it is resolving again (ARP), for as long as resolution takes
#: before it gives up (mcast_solicit 3 x retrans_time 1 s, the defaults in the run's namespaces); measured: a
#: lockstep step read by host 1's drones though its last re-send was 1 s before the link came back.
NEIGH_HOLD = 3.0
#: Seconds after a link returns in which a decision may still come late: a reliable writer's sample lost in the
#: outage is repaired only at its next heartbeat (Fast DDS: every 3 s), and the reader delivers the samples after
#: it, in order, only then (measured: a host-1 drone's decisions 2 steps of 1 s after the link came back).
REPAIR = 3.5
#: Free mode: the largest share of a drone's steps (outside fault windows) that may be late or predict-only.
#: The sim's clock does not wait. Measured on the shared 2-core machine (load average 5-11), 100-step missions:
#: no late step at 5 or 10 steps/s (3 and 10 drones); at 20 steps/s one drone of 10 had 6 late steps, 3 of them
#: predict-only (its watchdog, 75 ms after the stamp). Past a tenth of the steps the node is at fault, not the load.
FREE_SHARE = 0.1


@dataclass(frozen=True)
class Window:
    """A stretch of time (CLOCK_MONOTONIC s) in which the link of `drones` was down (loss 0) or lossy."""

    drones: frozenset[int]
    down: float  # the link was cut by then (the cutting command had returned) ...
    up: float  # ... and back by then
    loss: float = 0.0
    down_from: float | None = None  # ... but not before this (the command began); None: at `down`
    up_from: float | None = None  # ... and not back before this; None: at `up`


@dataclass
class Schedule:
    """The runner's own record of what it injected."""

    #: drone -> the last step it could publish before its process was killed (no restart)
    killed: dict[int, int] = field(default_factory=dict)
    #: drones that went down with a killed process without being its fault's drone (a belief group): the
    #: process may have died before publishing their step k
    killed_with: dict[int, int] = field(default_factory=dict)
    windows: list[Window] = field(default_factory=list)


@dataclass
class Timeline:
    """The sim's record: per step, when its readings went out (first and last send) and when it closed."""

    opened: list[float]
    published: list[float]
    closed: list[float]
    period: float  # seconds per step (free mode's clock)

    @classmethod
    def of(cls, sim_result: dict) -> Timeline:
        return cls(list(sim_result["step_opened"]), list(sim_result["step_published"]),
                   list(sim_result["step_closed"]), float(sim_result["step_period"]))


@dataclass
class Expected:
    """One drone's expected mission: required <= actual <= allowed, for predict-only and for late steps."""

    missed_required: set[int] = field(default_factory=set)
    missed_allowed: set[int] = field(default_factory=set)
    late_required: set[int] = field(default_factory=set)
    late_allowed: set[int] = field(default_factory=set)
    #: free mode: steps outside the fault windows that may be late, and may be predict-only if disturbed
    free_limit: int = 0
    disturbed: set[int] = field(default_factory=set)


def expect(mode: str, drones: int, schedule: Schedule, timeline: Timeline) -> list[Expected]:
    """Every drone's expected mission under `schedule`, on the sim's `timeline`."""
    steps = len(timeline.closed)
    out = [Expected() for _ in range(drones)]
    # A reading held in the kernel's queue reaches the drone after the cut; in free mode it is of use only before
    # the node's watchdog has taken its step (miss_after periods after its stamp), later it is rejected as old.
    hold = NEIGH_HOLD if mode == "lockstep" else min(NEIGH_HOLD, FREE_MISS_AFTER * timeline.period)
    for i, k in schedule.killed.items():
        out[i].late_required |= set(range(k + 1, steps))
        out[i].late_allowed |= set(range(k + 1, steps))
    for i, k in schedule.killed_with.items():
        out[i].late_required |= set(range(k + 1, steps))
        out[i].late_allowed |= set(range(k, steps))
    for w in schedule.windows:
        # may: the link could have been cut [down_from, up]; must: it surely was (down, up_from)
        first = w.down if w.down_from is None else w.down_from
        last = w.up if w.up_from is None else w.up_from
        for t in range(steps):
            o, pub, c = timeline.opened[t], timeline.published[t], timeline.closed[t]
            # Free mode sends a step's readings once; lockstep re-sends them until the step closes.
            last_send = pub if mode == "free" else c
            may_miss = pub > first - EDGE and o < w.up + EDGE
            may_be_late = c > first - EDGE and o < w.up + REPAIR
            must_miss = not w.loss and o > w.down + EDGE and last_send < last - hold - EDGE
            for i in w.drones:
                e = out[i]
                if may_miss:
                    e.missed_allowed.add(t)
                if may_be_late:
                    e.late_allowed.add(t)
                if must_miss:
                    e.missed_required.add(t)
                    if mode == "lockstep":  # decided after the outage, the step long closed
                        e.late_required.add(t)
    if mode == "free":
        # A step the sim published more than half a period behind its own clock (its timer starts at step 0).
        late_sent = {t for t in range(steps)
                     if timeline.opened[t] - timeline.opened[0] - t * timeline.period > timeline.period / 2}
        for e in out:
            e.free_limit = int(FREE_SHARE * steps)
            e.disturbed = late_sent
    return out


def judge(e: Expected, missed: set[int], late: set[int]) -> tuple[set[int], list[str]]:
    """(the predict-only steps offline models, what does not fit the schedule) for a drone that reported
    `missed` predict-only steps and that the sim recorded `late` (stragglers)."""
    problems = []
    free_late = late - e.late_allowed
    if len(free_late) > e.free_limit:
        problems.append(f"stragglers no fault explains: steps {_few(free_late)}"
                        + (f" ({len(free_late)} > the free-mode allowance {e.free_limit})" if e.free_limit else ""))
    if e.late_required - late:
        problems.append(f"no straggler at steps the fault schedule cut off: {_few(e.late_required - late)}")
    allowed = e.missed_allowed | (e.disturbed | late if e.free_limit else set())
    model = e.missed_required | (missed & allowed)
    if e.free_limit and len(missed - e.missed_allowed) > e.free_limit:
        problems.append(f"{len(missed - e.missed_allowed)} predict-only steps outside the fault windows "
                        f"(> the free-mode allowance {e.free_limit})")
        model = e.missed_required | (missed & e.missed_allowed)
    if missed - model:
        problems.append(f"predict-only steps no fault explains: {_few(missed - model)}")
    if e.missed_required - missed:
        problems.append(f"steps no reading could reach, reported as heard: {_few(e.missed_required - missed)}")
    return model, problems


def _few(steps: set[int]) -> str:
    s = sorted(steps)
    return ", ".join(map(str, s[:10])) + (f" ... ({len(s)})" if len(s) > 10 else "")
