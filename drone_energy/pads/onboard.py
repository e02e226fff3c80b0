"""One drone's belief, policy and pad client, free of ROS: what a belief_node runs with `pad_client: true`.

A step comes in two halves around the charger's answer:

* `begin(reading)`: the belief update (`client.PadClients.observe`, the law of the previous
  step's consumption), then the policy: a flying drone whose belief mean is below s_t asks
  for a pad (`policies.TableRequests`, the simulator's rule). Returns what to tell the
  charger for this step: `request` (queued: the grant round's answer is needed), `alive`
  (on a pad) or `none` (flying, no request).
* `finish(granted)`: with the charger's answer (False also for `alive` / `none`), the step's
  `PadDecision`: the charge added this step (r per step on a pad, the rest on take-off),
  what the drone does (`kind`: fly, hover, ground, pad, takeoff) and the amount bought.
  `release` says the drone leaves its pad at the end of this step (take-off, or a grant
  declined because its target is already met): the node then sends `release`.

In real time (a charger granting whenever a pad is free, no rounds) a queued drone does not
wait for an answer: `finish(take_grant())` uses a grant that arrived before the step
(`hold_grant`), else the drone stays queued this step.

`finish(False, land=True)` is the fallback when the charger does not answer (none heard
within the node's `pad_timeout`, or nobody subscribed to requests): the queued drone lands
on its waiting spot (consumes nothing, as wait_mode ground) and keeps asking every step;
it stays landed until a pad is granted. The silence failsafe (silence_steps predict-only
steps) asks for a pad with target 100 %. `revoke()`: the charger took the pad back (lease
expired, pad out of service): the drone queues again, the charge in progress is lost
(it was bought, and paid, when it started).

Offline, `pads.sim.PadSim` runs the same `PadClients` code on arrays of drones, with the
allocator's grants; the swarm check compares the two step by step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from drone_energy.errors import ConfigError
from drone_energy.model import FULL, ModelParams
from drone_energy.onboard import Decision, silence_rule
from drone_energy.pads.client import FLY, FLY_STEP, GROUND_STEP, HOVER_STEP, PAD, TAKEOFF_STEP, WAIT, PadClients
from drone_energy.pads.params import PadParams
from drone_energy.pads.policies import TableRequests


@dataclass(frozen=True)
class PadDecision(Decision):
    kind: int  # client.*_STEP
    bought: float  # amount whose K + c a is paid this step (0: none)
    release: bool  # leaves its pad at the end of this step


def pad_requests(policy) -> TableRequests:
    """The pad rule of a threshold policy (a table or static:LOW,HIGH); others are refused."""
    if not callable(getattr(policy, "thresholds", None)):
        raise ConfigError(f"policy {getattr(policy, 'name', policy)!r} has no (s, S) thresholds: the pad client "
                          "needs a table (dp, risk:, a table file) or static:LOW,HIGH")
    return TableRequests(policy)


class PadController:
    """See the module doc; `step` is the step the next `begin` takes."""

    def __init__(self, params: ModelParams, pads: PadParams, policy, silence_steps: int = 5) -> None:
        if silence_steps < 1:
            raise ValueError(f"silence_steps must be >= 1, got {silence_steps}")
        self.params, self.pads = params, pads
        self.silence_steps = silence_steps
        self.set_policy(policy)
        self.reset()

    def set_policy(self, policy) -> None:
        self.rule = pad_requests(policy)
        self.policy = policy

    def policy_at(self, t: int):
        return self.policy

    def reset(self) -> None:
        self.c = PadClients(self.params, self.pads, (1,))
        self.missed_in_a_row = 0
        self._open: tuple[float, bool, bool] | None = None  # (reading, accepted, failsafe) of a begun step
        self._grant_ready = False  # real time: a grant that came between steps, used by the next one

    @property
    def step(self) -> int:
        return self.c.t

    @property
    def mode(self) -> int:
        return int(self.c.mode[0])

    @property
    def open(self) -> bool:
        return self._open is not None

    def begin(self, reading: float | None, failsafe: bool = False) -> str:
        if self._open is not None:
            raise RuntimeError(f"step {self.step} is waiting for finish()")
        y = math.nan if reading is None else float(reading)
        accepted = math.isfinite(y)
        self.c.observe(np.array([y]))
        self.missed_in_a_row, failsafe = silence_rule(self.missed_in_a_row, accepted, self.silence_steps, failsafe)
        want = bool(failsafe or self.rule.request(self.c)[0])
        self.c.ask(np.array([want]))
        self._open = (y, accepted, failsafe)
        return {WAIT: "request", PAD: "alive", FLY: "none"}[self.mode]

    def finish(self, granted: bool = False, land: bool = False) -> PadDecision:
        if self._open is None:
            raise RuntimeError("finish() needs begin() first")
        y, accepted, failsafe = self._open
        mean, var = float(self.c.mean[0]), float(self.c.var[0])
        bought, declined = np.zeros(1), False
        if granted and self.mode == WAIT:
            target = np.full(1, FULL) if failsafe else self.rule.target(self.c)
            bought, charging = self.c.grant(np.array([True]), target)
            declined = not bool(charging[0])
        elif land and self.mode == WAIT:
            self.c.landed[0] = True
        s = self.c.advance(bought)
        self._open = None
        kind = int(s.kind[0])
        return PadDecision(self.c.t - 1, y, accepted, mean, var, float(s.charge[0]), self.missed_in_a_row, failsafe,
                           kind, float(s.bought[0]), declined or kind == TAKEOFF_STEP)

    def hold_grant(self) -> bool:
        """Real time (a charger granting whenever a pad is free): a grant that arrived between steps is
        used by the next step (`take_grant`); False if we are not queued (give the pad back)."""
        if self.mode != WAIT or self._open is not None:
            return False
        self._grant_ready = True
        return True

    @property
    def grant_ready(self) -> bool:
        return self._grant_ready

    def take_grant(self) -> bool:
        ready, self._grant_ready = self._grant_ready, False
        return ready

    def replay(self, reading: float | None, kind: float, bought: float) -> PadDecision:
        """One recorded step again (`drone-energy replay`, the swarm check): the reading the node used and
        what the charger told it, as its recorded decision shows - a grant where a charge was bought or
        where a queued drone left the queue (a declined grant), the fallback where it waited on the ground
        though queued drones hover, a revoke where a drone on a pad is recorded queued or buying anew."""
        if self.mode == PAD and (kind in (HOVER_STEP, GROUND_STEP) or bought > 0):
            self.revoke()
        self.begin(reading)
        queued = self.mode == WAIT
        granted = bought > 0 or (queued and kind in (FLY_STEP, TAKEOFF_STEP))
        land = queued and not granted and kind == GROUND_STEP and self.pads.wait_mode == "air"
        return self.finish(granted, land)

    def revoke(self) -> bool:
        """The charger took our pad back: queue again (True if we were on a pad)."""
        self._grant_ready = False
        if self.mode != PAD:
            return False
        self.c.mode[0], self.c.steps_left[0], self.c.remaining[0] = WAIT, 0, 0.0
        return True
