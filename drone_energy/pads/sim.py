"""Vectorized swarm simulator for shared charging pads (the model of drone_energy/pads/__init__.py).

B independent swarms of N drones run side by side (arrays of shape (B, N)).
Random inputs come from `evaluate.draw` (drone i of swarm b is episode b N + i),
so the same seed gives every policy the same x_0, D and eta: policies pair.
Costs, the true dynamics and the filter are the core's (`model.holding_cost`,
`model.charge_cost`, `model.next_level`, `belief.correct`/`predict_consuming`);
this module only adds who is where (flying, queued, on a pad) and the pads.

A step is split in two so that a centralized controller can look in between:
`observe()` (readings, belief update) and `act(requests, policy)` (queue, pad
grants, charging, consumption, cost).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from drone_energy import risk
from drone_energy.evaluate import draw
from drone_energy.model import ModelParams
from drone_energy.pads.client import FLY, PAD, WAIT, PadClients, PadPlant  # noqa: F401 (FLY: re-exported)
from drone_energy.pads.params import PadParams

ALLOCATORS = ("fifo", "priority")
#: Waits of this many steps or more share the last column of the hazard counts.
HAZARD_COLUMNS = 40


@dataclass(frozen=True)
class SwarmDraws:
    """x0 (B, N), consumption (B, N, T), noise (B, N, T)."""

    x0: np.ndarray
    consumption: np.ndarray
    noise: np.ndarray

    @property
    def swarms(self) -> int:
        return self.x0.shape[0]

    @property
    def drones(self) -> int:
        return self.x0.shape[1]

    @property
    def steps(self) -> int:
        return self.consumption.shape[2]

    def rows(self, start: int, stop: int) -> SwarmDraws:
        """Swarms start..stop-1 (the same numbers: a paired sub-comparison)."""
        return SwarmDraws(self.x0[start:stop], self.consumption[start:stop], self.noise[start:stop])


def draw_swarms(p: ModelParams, swarms: int, drones: int, seed: int, steps: int | None = None) -> SwarmDraws:
    """Draws of `swarms` swarms of `drones` drones: `evaluate.draw` of swarms*drones episodes, reshaped."""
    if swarms < 1 or drones < 1:
        raise ValueError(f"need swarms >= 1 and drones >= 1, got {swarms}, {drones}")
    d = draw(p, swarms * drones, seed, steps)
    T = d.consumption.shape[1]
    return SwarmDraws(d.x0.reshape(swarms, drones), d.consumption.reshape(swarms, drones, T),
                      d.noise.reshape(swarms, drones, T))


class PadPolicy(Protocol):
    name: str
    allocator: str  # "fifo": first come first served; "priority": highest risk of falling below x_safe first

    def request(self, sim: PadSim) -> np.ndarray:
        """(B, N) bool: which drones ask for a pad now (only flying drones' entries count)."""
        ...

    def target(self, sim: PadSim) -> np.ndarray:
        """(B, N): the level to charge up to, for drones granted a pad now."""
        ...


def queue_order(p: ModelParams, allocator: str, mean: np.ndarray, var: np.ndarray, since: np.ndarray,
                waiting: np.ndarray | None = None) -> np.ndarray:
    """The order in which queued drones get pads, along the last axis (non-waiting drones last).

    "priority": highest P(x - D < x_safe) over the next flying step first (`risk.step_risk`,
    issue 11; it saturates at 1 for the very low, who are then ordered by belief mean);
    "fifo": earliest request first, ties by belief mean. Then the lower index (lexsort is
    stable). The simulator and the ROS charger_node both order their queue with this.
    """
    mean = np.asarray(mean, dtype=float)
    if allocator == "priority":
        key = -risk.step_risk(p, mean, np.asarray(var, dtype=float), 0.0)[0]
    elif allocator == "fifo":
        key = np.asarray(since, dtype=float)
    else:
        raise ValueError(f"allocator must be one of {', '.join(ALLOCATORS)}, got {allocator!r}")
    tie = mean
    if waiting is not None:
        key, tie = np.where(waiting, key, np.inf), np.where(waiting, mean, np.inf)
    return np.lexsort((tie, np.broadcast_to(key, tie.shape)), axis=-1)


@dataclass
class PadResult:
    """Outcome of one policy on B swarms; every per-swarm array is (B,)."""

    policy: str
    drones: int
    pads: int
    cost: np.ndarray  # discounted swarm cost / N
    undiscounted: np.ndarray  # undiscounted swarm cost / N
    critical: np.ndarray  # airborne steps with x + a - D < x_safe, per drone
    failures: np.ndarray  # airborne steps with x + a - D < 0, per drone
    utilization: np.ndarray  # busy pad-steps / (C T)
    charges: np.ndarray  # charges per drone
    wait_steps: np.ndarray  # queue steps per drone
    mean_wait: np.ndarray  # queue steps per charge (NaN: no charge)
    max_wait: np.ndarray  # longest wait of the swarm
    drone_cost: np.ndarray = field(repr=False)  # (B, N) discounted cost of each drone

    @property
    def swarms(self) -> int:
        return self.cost.size

    def summary(self) -> dict:
        def ms(a: np.ndarray) -> tuple[float, float]:
            a = a[np.isfinite(a)]
            if a.size == 0:
                return math.nan, math.nan
            return float(a.mean()), float(a.std(ddof=1) / math.sqrt(a.size)) if a.size > 1 else math.nan

        out = {"policy": self.policy, "drones": self.drones, "pads": self.pads, "swarms": self.swarms}
        for key in ("cost", "undiscounted", "critical", "failures", "utilization", "charges", "wait_steps",
                    "mean_wait"):
            out[key], out[f"{key}_se"] = ms(getattr(self, key))
        out["max_wait"] = int(self.max_wait.max()) if self.max_wait.size else 0
        return out


@dataclass
class PairedPads:
    """a - b per swarm on the same draws: cost per drone and critical events per drone."""

    cost: float
    cost_se: float
    critical: float
    critical_se: float


def compare_pads(a: PadResult, b: PadResult) -> PairedPads:
    """Paired difference of two runs on the same draws (SEs over swarms)."""
    if a.swarms != b.swarms or a.drones != b.drones:
        raise ValueError("a paired comparison needs runs on the same draws")

    def pair(u: np.ndarray, v: np.ndarray) -> tuple[float, float]:
        d = u - v
        return float(d.mean()), float(d.std(ddof=1) / math.sqrt(d.size)) if d.size > 1 else math.nan

    return PairedPads(*pair(a.cost, b.cost), *pair(a.critical, b.critical))


class PadSim:
    """The state of B swarms of N drones sharing C pads each, stepped by `observe` then `act`.

    The drones' side is `client.PadClients` (belief, queue, charges: the code a belief_node runs),
    the true batteries `client.PadPlant` (what sim_node runs); this class adds the pads and the
    allocator's grants. `channel` maps the readings to what the drones see (the swarm check passes
    the ROS gauge's), `keep` records every step's charge, kind and amount bought (`trajectory`).
    """

    def __init__(self, p: ModelParams, pp: PadParams, d: SwarmDraws,
                 channel: Callable[[np.ndarray], np.ndarray] | None = None, keep: bool = False) -> None:
        self.p, self.pp, self.d = p, pp, d
        self.channel = channel
        B, N = d.x0.shape
        self.observed = False
        self.c = PadClients(p, pp, (B, N))
        self.plant = PadPlant(p, pp, d.x0)
        self.charges = np.zeros((B, N), dtype=np.int64)
        self.wait_steps = np.zeros((B, N), dtype=np.int64)
        self.waited_total = np.zeros((B, N), dtype=np.int64)  # queue steps of the charges granted so far
        self.max_wait = np.zeros(B, dtype=np.int64)
        self.pad_busy = np.zeros(B, dtype=np.int64)
        # grants among drones waiting j steps at step t, for the mean-field wait law
        self.hazard_den = np.zeros((d.steps, HAZARD_COLUMNS), dtype=np.int64)
        self.hazard_num = np.zeros((d.steps, HAZARD_COLUMNS), dtype=np.int64)
        self.trajectory: dict[str, np.ndarray] | None = None
        if keep:
            T = d.steps
            self.trajectory = {"charge": np.zeros((B, N, T)), "kind": np.zeros((B, N, T), dtype=np.int8),
                               "bought": np.zeros((B, N, T)), "mean": np.zeros((B, N, T)),
                               "var": np.zeros((B, N, T)), "cost": np.zeros((B, N, T))}

    # ----------------------------------------------------------------- views

    @property
    def shape(self) -> tuple[int, int]:
        return self.c.mode.shape

    @property
    def done(self) -> bool:
        return self.t >= self.d.steps

    @property
    def mean(self) -> np.ndarray:
        return self.c.mean

    @property
    def var(self) -> np.ndarray:
        return self.c.var

    # ----------------------------------------------------------------- a step

    def observe(self) -> None:
        """Readings y_t = x_t + eta_t of every drone (on a pad too) and the belief update."""
        if self.done or self.observed:
            raise RuntimeError("observe() once per step, before act()")
        y = self.x + self.d.noise[:, :, self.t]
        if self.channel is not None:
            y = np.asarray(self.channel(y), dtype=float)
        self.c.observe(y)
        self.observed = True

    def act(self, requests: np.ndarray, policy: PadPolicy) -> None:
        """Queue the requesting flying drones, grant free pads, charge, consume, pay; advance to t+1."""
        if not self.observed:
            raise RuntimeError("act() needs observe() first")
        t = self.t
        self.c.ask(requests)
        bought = self._grant(policy)
        mean, var = self.c.mean, self.c.var
        s = self.c.advance(bought)
        cost, _ = self.plant.apply(s, self.d.consumption[:, :, t])
        self.pad_busy += s.on_pad.sum(axis=1)
        self.wait_steps += s.waiting
        if self.trajectory is not None:
            for key, v in (("charge", s.charge), ("kind", s.kind), ("bought", s.bought), ("mean", mean),
                           ("var", var), ("cost", cost)):
                self.trajectory[key][:, :, t] = v
        self.observed = False

    def _grant(self, policy: PadPolicy) -> np.ndarray:
        """Give free pads to queued drones in the allocator's order; returns the amounts bought now."""
        B, N = self.shape
        waiting = self.mode == WAIT
        if not waiting.any():
            return np.zeros((B, N))
        free = self.pp.pads - (self.mode == PAD).sum(axis=1)
        order = queue_order(self.p, policy.allocator, self.mean, self.var, self.wait_since, waiting)
        rank = np.empty_like(order)
        np.put_along_axis(rank, order, np.arange(N)[None, :].repeat(B, axis=0), axis=1)
        granted = waiting & (rank < free[:, None])
        waited = self.t - self.wait_since
        col = np.minimum(waited, HAZARD_COLUMNS - 1)
        np.add.at(self.hazard_den[self.t], col[waiting], 1)
        np.add.at(self.hazard_num[self.t], col[granted], 1)
        if not granted.any():
            return np.zeros((B, N))
        amount, charging = self.c.grant(granted, policy.target(self))
        self.charges += charging
        self.waited_total += np.where(charging, waited, 0)
        self.max_wait = np.maximum(self.max_wait, np.where(charging, waited, 0).max(axis=1))
        return amount

    def fork(self, index: np.ndarray, x: np.ndarray, d: SwarmDraws) -> PadSim:
        """A new simulator whose swarm k is this one's swarm index[k] as it stands now (beliefs, modes,
        queue, pads), with true levels `x` and future draws `d`; its costs and counters start at 0.

        For look-ahead: the controller knows the beliefs, not the levels, so `x` is sampled from them."""
        sim = PadSim(self.p, self.pp, d, self.channel)
        sim.observed = self.observed
        sim.c = self.c.take(index)
        sim.plant = PadPlant(self.p, self.pp, x)
        sim.plant.weight = self.plant.weight
        return sim

    def step(self, policy: PadPolicy) -> None:
        self.observe()
        self.act(policy.request(self), policy)

    # ----------------------------------------------------------------- results

    def result(self, name: str) -> PadResult:
        N = self.shape[1]
        charges = self.charges.sum(axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            mean_wait = np.where(charges > 0, self.waited_total.sum(axis=1) / np.maximum(charges, 1), np.nan)
        return PadResult(
            policy=name, drones=N, pads=self.pp.pads,
            cost=self.discounted.sum(axis=1) / N,
            undiscounted=self.undiscounted.sum(axis=1) / N,
            critical=self.critical.sum(axis=1) / N,
            failures=self.failures.sum(axis=1) / N,
            utilization=self.pad_busy / (self.pp.pads * max(self.t, 1)),
            charges=charges / N,
            wait_steps=self.wait_steps.sum(axis=1) / N,
            mean_wait=mean_wait,
            max_wait=self.max_wait.copy(),
            drone_cost=self.discounted.copy(),
        )


def _forward(owner: str, name: str) -> property:
    """PadSim.<name> is its clients' (or plant's) <name>: the look-ahead policies read them there."""
    return property(lambda self: getattr(getattr(self, owner), name),
                    lambda self, v: setattr(getattr(self, owner), name, v))


for _name in ("t", "b", "mode", "wait_since", "steps_left", "remaining", "prev_action", "prev_cmean", "prev_cvar"):
    setattr(PadSim, _name, _forward("c", _name))
for _name in ("x", "weight", "discounted", "undiscounted", "failures", "critical"):
    setattr(PadSim, _name, _forward("plant", _name))


def run_pads(p: ModelParams, pp: PadParams, policy: PadPolicy, d: SwarmDraws) -> tuple[PadResult, PadSim]:
    """Run `policy` on the draws to the end; returns the result and the final state (wait counts)."""
    sim = PadSim(p, pp, d)
    while not sim.done:
        sim.step(policy)
    return sim.result(getattr(policy, "name", type(policy).__name__)), sim
