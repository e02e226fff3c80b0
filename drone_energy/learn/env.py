"""Training environments on the core: a vectorized batch, and a gymnasium Env.

Both step `evaluate.Plant` (the evaluator's own true batteries and cost on
`evaluate.draw` draws) through the `belief` filter, exactly as
`evaluate.simulate` does, and build observations and charges with
`actor_runtime.observe` / `charge_from_output`, so what an agent learns on is
what the evaluator scores and what the drone runs. The reward is minus the
step cost; an episode ends (terminated) after T steps: the finite-horizon
problem has no cost beyond T.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from drone_energy import belief
from drone_energy.actor_runtime import ACTION_MAPPINGS, History, charge_from_output, obs_bounds, obs_size, observe
from drone_energy.evaluate import Draws, Plant, draw
from drone_energy.model import ModelParams

ENV_ID = "drone_energy/DroneBattery-v0"


class Observer:
    """What the actor sees, for a batch of episodes in lockstep: the belief filter fed reading by
    reading in `evaluate.simulate`'s order (and, for `history`, the padded history).

    The training env and the bag seeding (learn/bag_seed.py) both build observations with it.
    """

    def __init__(self, p: ModelParams, obs_mode: str, episodes: int) -> None:
        obs_size(obs_mode, p)  # validates the mode
        self.p = p
        self.obs_mode = obs_mode
        self.history = History(p, episodes) if obs_mode == "history" else None
        self.belief: belief.Belief | None = None

    def see(self, t: int, reading: np.ndarray, last_charge: np.ndarray) -> np.ndarray:
        """Reading y_t (NaN: missed), then belief update after a_{t-1}; returns the observation at t."""
        self.belief = belief.initial(self.p, reading) if t == 0 else belief.step(self.p, self.belief, last_charge, reading)
        if self.history is not None:
            self.history.record_reading(t, reading)
        return observe(self.obs_mode, self.p, t, self.belief.mean, self.belief.var, self.history)

    def acted(self, t: int, charge: np.ndarray) -> None:
        if self.history is not None:
            self.history.record_action(t, charge)


class BatchEnv:
    """N episodes in lockstep; actions are network outputs u (N, k) in [0, 1]."""

    def __init__(self, p: ModelParams, obs_mode: str, mapping: str = "target") -> None:
        obs_size(obs_mode, p)  # validates the mode
        if mapping not in ACTION_MAPPINGS:
            raise ValueError(f"action mapping {mapping!r}: expected one of {', '.join(ACTION_MAPPINGS)}")
        self.p = p
        self.obs_mode = obs_mode
        self.mapping = mapping
        self.action_size = ACTION_MAPPINGS[mapping]
        self.plant: Plant | None = None
        self.observer: Observer | None = None

    def reset(self, episodes: int, seed: int, draws: Draws | None = None) -> np.ndarray:
        """New episodes on `draw(p, episodes, seed)` (or on the given draws)."""
        d = draws if draws is not None else draw(self.p, episodes, seed)
        self.plant = Plant(self.p, d)
        self.observer = Observer(self.p, self.obs_mode, d.episodes)
        return self.observer.see(0, self.plant.reading(), np.zeros(d.episodes))

    @property
    def belief(self) -> belief.Belief:
        return self.observer.belief

    @property
    def t(self) -> int:
        return self.plant.t

    def step(self, u: np.ndarray) -> tuple[np.ndarray | None, np.ndarray, np.ndarray]:
        """Apply outputs u; returns (next observation or None at the end, cost, charge)."""
        t = self.plant.t
        a = charge_from_output(self.mapping, self.belief.mean, u)
        cost, _ = self.plant.apply(a)
        self.observer.acted(t, a)
        return (None if self.plant.done else self.observer.see(self.plant.t, self.plant.reading(), a)), cost, a


class DroneBatteryEnv(gym.Env):
    """One drone, one mission of T steps; observation mode and action mapping are arguments.

    Action: Box([0, 1]^k), the actor's output before the mapping (see
    `drone_energy.actor_runtime`); reward: minus the step cost.
    """

    metadata = {"render_modes": []}

    def __init__(self, obs_mode: str = "mean_time", mapping: str = "target", params: ModelParams | None = None) -> None:
        self.p = params or ModelParams()
        self.batch = BatchEnv(self.p, obs_mode, mapping)
        low, high = obs_bounds(obs_mode, self.p)
        self.observation_space = gym.spaces.Box(low.astype(np.float32), high.astype(np.float32), dtype=np.float32)
        k = self.batch.action_size
        self.action_space = gym.spaces.Box(np.zeros(k, np.float32), np.ones(k, np.float32), dtype=np.float32)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        obs = self.batch.reset(1, int(self.np_random.integers(2**62)))
        return obs[0].astype(np.float32), {"t": 0}

    def step(self, action):
        u = np.clip(np.asarray(action, dtype=float).reshape(1, -1), 0.0, 1.0)
        obs, cost, a = self.batch.step(u)
        done = obs is None
        if done:
            obs = np.zeros((1, self.observation_space.shape[0]))
            low, high = self.observation_space.low, self.observation_space.high
            obs = np.clip(obs, low, high)
        info = {"t": self.batch.t, "charge": float(a[0]), "cost": float(cost[0])}
        return obs[0].astype(np.float32), -float(cost[0]), done, False, info


def register() -> None:
    """Register ENV_ID with gymnasium (idempotent)."""
    if ENV_ID not in gym.registry:
        gym.register(id=ENV_ID, entry_point="drone_energy.learn.env:DroneBatteryEnv")
