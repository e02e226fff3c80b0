"""The per-drone decision loop, free of ROS: reading (or none) -> belief -> charge.

The belief node, the bag replay and the swarm runner's offline check all use
this class, so a decision made over ROS and one recomputed offline from the
same readings are the same floating-point operations.

Rules for imperfect input (documented in docs/guide/runtime.md):
* a missed or rejected reading is a predict-only step: the belief variance
  grows by sigma_D^2 and the policy sees it (the (s, S) table then uses its
  inflated-variance columns, which charge earlier);
* after `silence_steps` consecutive predict-only steps the controller enters
  the silence failsafe: it commands a charge to full (land and recharge now),
  since the battery can no longer be tracked; one good reading ends it;
* a step can also be forced into the failsafe (`decide(..., failsafe=True)`:
  the belief node does so for an unhealthy battery);
* from step T (the model horizon) on, `after_horizon` decides, when given (the
  belief node passes the stationary (s, S) of `solver.solve_stationary`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from drone_energy import belief
from drone_energy.model import ModelParams, clip_action, clip_one
from drone_energy.policies import Policy
from drone_energy.silence import failsafe_charge, silence_rule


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
    """One drone's Kalman belief and policy, one call per step.

    The per-step arithmetic is the core's, on plain floats (`belief.step_one`,
    the policy's `act_one` when it has one): the same operations as the
    vectorized evaluator, without numpy's per-call overhead.
    """

    def __init__(self, params: ModelParams, policy: Policy, silence_steps: int = 5, keep: bool = True,
                 after_horizon: Policy | None = None) -> None:
        """`keep`: record every Decision in `decisions` (a long-running node passes False)."""
        if silence_steps < 1:
            raise ValueError(f"silence_steps must be >= 1, got {silence_steps}")
        self.params = params
        self.silence_steps = silence_steps
        self.keep = keep
        self.after_horizon = after_horizon
        self.set_policy(policy)
        self.reset()

    def set_policy(self, policy: Policy) -> None:
        """Decide with `policy` from the next step on (a table reloaded at run time)."""
        self.policy = policy
        self._act_one = getattr(policy, "act_one", None)

    def policy_at(self, t: int) -> Policy:
        """The policy that decides step t (after_horizon from T on, when given)."""
        if self.after_horizon is not None and t >= self.params.horizon:
            return self.after_horizon
        return self.policy

    def reset(self) -> None:
        """Start a new mission: the next call is step 0."""
        self.step = 0
        self._mean: float | None = None
        self._var = 0.0
        self.last_charge = 0.0
        self.missed_in_a_row = 0
        self.decisions: list[Decision] = []

    @property
    def belief(self) -> belief.Belief | None:
        """The belief after the last step (None before the first)."""
        if self._mean is None:
            return None
        return belief.Belief(np.array(self._mean), np.array(self._var))

    def decide(self, reading: float | None, failsafe: bool = False) -> Decision:
        """Take step `self.step` with this reading (None or NaN: missed) and advance; `failsafe` forces it."""
        y = math.nan if reading is None else float(reading)
        accepted = math.isfinite(y)
        if self._mean is None:
            mean, var = belief.initial_one(self.params, y)
        else:
            mean, var = belief.step_one(self.params, self._mean, self._var, self.last_charge, y)
        self.missed_in_a_row, failsafe = silence_rule(self.missed_in_a_row, accepted, self.silence_steps, failsafe)
        charge = self.charge_at(self.step, mean, var, y, failsafe)
        d = Decision(self.step, y, accepted, mean, var, charge, self.missed_in_a_row, failsafe)
        self._mean, self._var = mean, var
        self.last_charge = charge
        self.step += 1
        if self.keep:
            self.decisions.append(d)
        return d

    def charge_at(self, t: int, mean: float, var: float, reading: float, failsafe: bool = False) -> float:
        """The charge step t commands for this belief (no state changes): what `decide` uses, and what the
        replay asks at a recorded belief (`replay`: a decision on a threshold within float tolerance)."""
        if failsafe:
            return clip_one(mean, failsafe_charge(mean))
        if self.after_horizon is None or t < self.params.horizon:
            policy, act_one = self.policy, self._act_one
        else:
            policy = self.after_horizon
            act_one = getattr(policy, "act_one", None)
        if act_one is not None:
            return clip_one(mean, float(act_one(t, mean, var, reading)))
        m = np.array(mean)
        return float(clip_action(m, policy.act(t, m, np.array(var), np.array(reading))))

    def restore(self, step: int, mean: float, var: float, last_charge: float) -> None:
        """Resume from a known belief after step-1 (e.g. a restarted node)."""
        self.step = step
        self._mean, self._var = float(mean), float(var)
        self.last_charge = float(last_charge)
        self.missed_in_a_row = 0


def missions_with_late_steps(
    params: ModelParams,
    policy: Policy,
    d,
    late: list[set[int]],
    channel=None,
    silence_steps: int = 5,
    unheard: list[set[int]] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """What a mission does when some decisions come too late, or some readings never come.

    Drone i's decision for a step in `late[i]` arrived after that step ended, so
    the plant charged nothing; the drone (like a belief_node) still counts its
    decision as made, so its belief goes on from the charge it commanded.
    A step in `unheard[i]` reached the drone without its reading (a radio link
    down): it takes that step predict-only, as its belief_node does.
    `d` are `evaluate.draw` draws, `channel` maps readings as in `simulate`.
    Returns the discounted costs (N,) and the commanded charges (N, steps).
    """
    from drone_energy.evaluate import Plant  # evaluate does not import this module: no cycle

    plant = Plant(params, d)
    n = len(late)
    controllers = [DroneController(params, policy, silence_steps=silence_steps, keep=False) for _ in range(n)]
    commanded = np.zeros((n, plant.steps))
    while not plant.done:
        t = plant.t
        y = plant.reading()
        y = channel(y) if channel is not None else y
        commanded[:, t] = [c.decide(None if unheard and t in unheard[i] else float(v)).charge
                           for i, (c, v) in enumerate(zip(controllers, y, strict=True))]
        plant.apply(np.where([t in late[i] for i in range(n)], 0.0, commanded[:, t]))
    return plant.discounted.copy(), commanded
