"""The per-drone decision loop, free of ROS: reading (or none) -> belief -> charge.

The belief node, the bag replay and the swarm runner's offline check all use
this class, so a decision made over ROS and one recomputed offline from the
same readings are the same floating-point operations.

Rules for imperfect input (documented in the README):
* a missed or rejected reading is a predict-only step: the belief variance
  grows by sigma_D^2 and the policy sees it (the (s, S) table then uses its
  inflated-variance columns, which charge earlier);
* after `silence_steps` consecutive predict-only steps the controller enters
  the silence failsafe: it commands a charge to full (land and recharge now),
  since the battery can no longer be tracked; one good reading ends it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from drone_energy import belief
from drone_energy.model import ModelParams, clip_action
from drone_energy.policies import Policy


@dataclass(frozen=True)
class Decision:
    step: int
    reading: float  # NaN for a predict-only step
    accepted: bool
    mean: float
    var: float
    charge: float  # % points to add; 0.0 keeps flying
    missed_in_a_row: int
    failsafe: bool


class DroneController:
    """One drone's Kalman belief and policy, one call per step."""

    def __init__(self, params: ModelParams, policy: Policy, silence_steps: int = 5) -> None:
        if silence_steps < 1:
            raise ValueError(f"silence_steps must be >= 1, got {silence_steps}")
        self.params = params
        self.policy = policy
        self.silence_steps = silence_steps
        self.reset()

    def reset(self) -> None:
        """Start a new mission: the next call is step 0."""
        self.step = 0
        self.belief: belief.Belief | None = None
        self.last_charge = 0.0
        self.missed_in_a_row = 0
        self.decisions: list[Decision] = []

    def decide(self, reading: float | None) -> Decision:
        """Take step `self.step` with this reading (None or NaN: missed) and advance."""
        y = float("nan") if reading is None else float(reading)
        accepted = math.isfinite(y)
        arr = np.array(y)
        if self.belief is None:
            b = belief.initial(self.params, arr)
        else:
            b = belief.step(self.params, self.belief, np.array(self.last_charge), arr)
        self.missed_in_a_row = 0 if accepted else self.missed_in_a_row + 1
        failsafe = self.missed_in_a_row >= self.silence_steps
        if failsafe:
            charge = float(clip_action(b.mean, 100.0 - b.mean))
        else:
            charge = float(clip_action(b.mean, self.policy.act(self.step, b.mean, b.var, arr)))
        d = Decision(self.step, y, accepted, float(b.mean), float(b.var), charge, self.missed_in_a_row, failsafe)
        self.belief = b
        self.last_charge = charge
        self.step += 1
        self.decisions.append(d)
        return d

    def restore(self, step: int, mean: float, var: float, last_charge: float) -> None:
        """Resume from a known belief after step-1 (e.g. a restarted node)."""
        self.step = step
        self.belief = belief.Belief(np.array(mean, dtype=float), np.array(var, dtype=float))
        self.last_charge = float(last_charge)
        self.missed_in_a_row = 0
