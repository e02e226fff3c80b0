"""The pad client of every drone and the pads' plant: one state machine for the simulator and the drones.

`PadClients` is the pad-side state of any number of drones (arrays of one shape:
(B, N) in `pads.sim.PadSim`, (1,) in a belief_node's `pads.onboard.PadController`),
stepped as the model of drone_energy/pads/__init__.py says:

1. `observe(y)`: the belief update, whose time update uses the law of the previous
   step's consumption (Dbar flying, the hover law queued in the air, none on the
   ground or on a pad) - `belief.predict_consuming` then `belief.correct`;
2. `ask(requests)`: flying drones that ask for a pad join the queue (WAIT);
3. (the allocator grants pads to queued drones, outside this class)
4. `grant(granted, target)`: a granted drone charges a = clip(target - mean) in
   ceil(a / r) steps (`PadParams.charge_steps`); one whose target is already met declines;
5. `advance()`: the step's `PadStep` (charge added, what each drone does), then the next step.

`PadPlant.apply(step, D)` is what a `PadStep` does to the true batteries and the cost;
the simulator and sim_node's pads mode both call it, so the offline check and the
ROS mission add up the same floating-point numbers.

Step kinds (`PadStep.kind`, the `pad_mode` field of the belief message):
FLY_STEP flies (D), HOVER_STEP queued in the air (hover_factor D), GROUND_STEP
queued on the ground (or landed by the charger-unreachable fallback: nothing),
PAD_STEP charging on a pad (nothing), TAKEOFF_STEP the last pad step (tops up, flies: D).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from drone_energy import belief
from drone_energy.model import ModelParams, charge_cost, clip_action, holding_cost, next_level
from drone_energy.pads.params import PadParams

FLY, WAIT, PAD = 0, 1, 2
FLY_STEP, HOVER_STEP, GROUND_STEP, PAD_STEP, TAKEOFF_STEP = 0, 1, 2, 3, 4
STEP_KINDS = ("fly", "hover", "ground", "pad", "takeoff")


@dataclass(frozen=True)
class PadStep:
    """What drones do in one step: the charge added, the kind of step, the amount bought (K + c a paid)."""

    charge: np.ndarray
    kind: np.ndarray  # *_STEP
    bought: np.ndarray  # 0: nothing bought this step

    @property
    def flying(self) -> np.ndarray:
        return (self.kind == FLY_STEP) | (self.kind == TAKEOFF_STEP)

    @property
    def waiting(self) -> np.ndarray:
        return (self.kind == HOVER_STEP) | (self.kind == GROUND_STEP)

    @property
    def on_pad(self) -> np.ndarray:
        return (self.kind == PAD_STEP) | (self.kind == TAKEOFF_STEP)

    @property
    def airborne(self) -> np.ndarray:
        return self.flying | (self.kind == HOVER_STEP)


def consumption_law(p: ModelParams, pp: PadParams, kind: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean and variance of a step's consumption by kind: what the filter's time update assumes."""
    flying = (kind == FLY_STEP) | (kind == TAKEOFF_STEP)
    hover = kind == HOVER_STEP
    hover_mean, hover_var = pp.hover_factor * p.mean_consumption, pp.hover_factor**2 * p.sd_consumption**2
    return (np.where(flying, p.mean_consumption, np.where(hover, hover_mean, 0.0)),
            np.where(flying, p.sd_consumption**2, np.where(hover, hover_var, 0.0)))


class PadClients:
    """The pad-side state (mode, queue time, charge in progress) and belief of drones of one array shape."""

    def __init__(self, p: ModelParams, pp: PadParams, shape: tuple[int, ...]) -> None:
        self.p, self.pp = p, pp
        self.t = 0
        self.b: belief.Belief | None = None
        self.mode = np.full(shape, FLY, dtype=np.int8)
        self.wait_since = np.zeros(shape, dtype=np.int64)
        self.steps_left = np.zeros(shape, dtype=np.int64)
        self.remaining = np.zeros(shape)
        self.landed = np.zeros(shape, dtype=bool)  # queued and landed (the charger-unreachable fallback)
        # what the filter assumes about the previous step: charge added, consumption law
        self.prev_action = np.zeros(shape)
        self.prev_cmean = np.zeros(shape)
        self.prev_cvar = np.zeros(shape)

    @property
    def mean(self) -> np.ndarray:
        return self.b.mean

    @property
    def var(self) -> np.ndarray:
        return self.b.var

    def observe(self, y: np.ndarray) -> None:
        """The belief update with readings y (NaN: predict-only)."""
        if self.b is None:
            self.b = belief.initial(self.p, y)
        else:
            pr = belief.predict_consuming(self.b, self.prev_action, self.prev_cmean, self.prev_cvar)
            self.b = belief.correct(pr.mean, pr.var, y, self.p.sd_observation)

    def ask(self, requests: np.ndarray) -> np.ndarray:
        """Flying drones with a request join the queue now; the newly queued."""
        new = (self.mode == FLY) & np.asarray(requests, dtype=bool)
        self.mode = np.where(new, WAIT, self.mode).astype(np.int8)
        self.wait_since = np.where(new, self.t, self.wait_since)
        return new

    def grant(self, granted: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Queued drones granted a pad charge up to `target`; (amount bought, charging) per drone.

        A granted drone whose target is already met (e.g. it waited on the ground and a reading
        raised its mean) leaves the queue without charging: amount 0, back to FLY (its pad stays
        unused this step)."""
        granted = np.asarray(granted, dtype=bool) & (self.mode == WAIT)
        amount = np.where(granted, clip_action(self.mean, np.asarray(target) - self.mean), 0.0)
        charging = granted & (amount > 0)
        self.mode = np.where(charging, PAD, np.where(granted, FLY, self.mode)).astype(np.int8)
        self.landed &= ~granted
        self.remaining = np.where(charging, amount, self.remaining)
        self.steps_left = np.where(charging, self.pp.charge_steps(amount), self.steps_left)
        return np.where(charging, amount, 0.0), charging

    def advance(self, bought: np.ndarray | float = 0.0) -> PadStep:
        """This step's `PadStep` (with `bought`, what `grant` returned); the state moves to step t+1."""
        pp = self.pp
        on_pad = self.mode == PAD
        last = on_pad & (self.steps_left == 1)  # tops up and takes off: flies this step
        waiting = self.mode == WAIT
        hover = waiting & (pp.wait_mode == "air") & ~self.landed
        kind = np.select([last, on_pad, hover, waiting], [TAKEOFF_STEP, PAD_STEP, HOVER_STEP, GROUND_STEP],
                         FLY_STEP).astype(np.int8)
        a_step = np.where(on_pad, np.where(last, self.remaining, pp.charge_rate), 0.0)
        self.prev_action = a_step
        self.prev_cmean, self.prev_cvar = consumption_law(self.p, pp, kind)
        self.remaining = np.where(on_pad, self.remaining - a_step, 0.0)
        self.steps_left = np.where(on_pad, self.steps_left - 1, 0)
        self.mode = np.where(last, FLY, self.mode).astype(np.int8)
        self.t += 1
        return PadStep(a_step, kind, np.broadcast_to(np.asarray(bought, dtype=float), a_step.shape))

    def take(self, index: np.ndarray) -> PadClients:
        """A copy of the drones `index` (first axis) as they stand now."""
        c = PadClients(self.p, self.pp, ())
        c.t = self.t
        c.b = belief.Belief(self.b.mean[index], self.b.var[index]) if self.b is not None else None
        for name in ("mode", "wait_since", "steps_left", "remaining", "landed", "prev_action", "prev_cmean",
                     "prev_cvar"):
            setattr(c, name, getattr(self, name)[index].copy())
        return c


class PadPlant:
    """The true batteries and costs of drones sharing pads (arrays of one shape), stepped by `apply`."""

    def __init__(self, p: ModelParams, pp: PadParams, x0: np.ndarray) -> None:
        self.p, self.pp = p, pp
        self.x = np.array(x0, dtype=float)
        self.weight = 1.0
        self.discounted = np.zeros(self.x.shape)
        self.undiscounted = np.zeros(self.x.shape)
        self.failures = np.zeros(self.x.shape, dtype=np.int64)
        self.critical = np.zeros(self.x.shape, dtype=np.int64)

    def apply(self, s: PadStep, D: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Charge, consume (D flying, hover_factor D hovering, nothing on the ground), pay; (cost, x + a - d).

        Cost: K + c a when a charge is bought, h(x + a - d), and w for every step out of service
        (queued, or on a pad before the take-off step: without w a pad would be a free place to sit).
        Critical events and failures count airborne steps only: a landed drone cannot fall."""
        p, pp = self.p, self.pp
        d = np.where(s.flying, D, np.where(s.kind == HOVER_STEP, pp.hover_factor * D, 0.0))
        z = self.x + s.charge - d
        out = s.waiting | (s.kind == PAD_STEP)
        cost = np.where(s.bought > 0, charge_cost(p, s.bought), 0.0) + holding_cost(p, z) + pp.wait_cost * out
        self.discounted += self.weight * cost
        self.undiscounted += cost
        airborne = s.airborne
        self.failures += airborne & (z < 0)
        self.critical += airborne & (z < p.x_safe)
        self.x = next_level(self.x, s.charge, d)
        self.weight *= p.discount
        return cost, z


class PadMission:
    """A pads mission on `evaluate.draw` draws with `evaluate.Plant`'s interface (t, steps, done, x,
    reading, the cost counters): sim_node runs it with `pads: true`, applying each step the drones' `PadStep`."""

    def __init__(self, p: ModelParams, pp: PadParams, d) -> None:
        self.d = d
        self.plant = PadPlant(p, pp, d.x0)
        self.t, self.steps = 0, d.consumption.shape[1]
        n = d.x0.shape[0]
        self.recharges = np.zeros(n, dtype=np.int64)  # charges bought
        self.wait_steps = np.zeros(n, dtype=np.int64)
        self.pad_steps = np.zeros(n, dtype=np.int64)

    done = property(lambda self: self.t >= self.steps)

    def __getattr__(self, name: str):
        if name in ("x", "discounted", "undiscounted", "failures", "critical"):
            return getattr(self.plant, name)
        raise AttributeError(name)

    def reading(self) -> np.ndarray:
        return self.plant.x + self.d.noise[:, self.t]

    def apply_step(self, s: PadStep) -> tuple[np.ndarray, np.ndarray]:
        if self.done:
            raise RuntimeError(f"the mission has only {self.steps} steps")
        cost, z = self.plant.apply(s, self.d.consumption[:, self.t])
        self.recharges += s.bought > 0
        self.wait_steps += s.waiting
        self.pad_steps += s.on_pad
        self.t += 1
        return cost, z
