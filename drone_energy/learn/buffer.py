"""The DDPG replay buffer: n-step transitions as float32 tensors, sampled as named tuples.

The shape follows Stable-Baselines3 (`ReplayBuffer.add` / `sample` returning a
`ReplayBufferSamples` named tuple), with two fields SB3 has not: `refs` and
`next_refs`, the belief mean xhat/100 at obs and next_obs (the critic's
reference, see `ddpg.CriticNet`), and a per-transition `discounts` that folds the
episode end and the n-step gamma^n into one factor.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import torch


class ReplayBufferSamples(NamedTuple):
    """One minibatch, each (batch, ...) float32."""

    observations: torch.Tensor
    actions: torch.Tensor  # the network outputs u in [0, 1]^k that were applied
    returns: torch.Tensor  # sum_k gamma^k r_{s+k} over the n steps (or fewer at the episode end)
    next_observations: torch.Tensor  # the observation n steps later (the own one at the end)
    discounts: torch.Tensor  # multiplies Q(next_observations): gamma^n, 0 at the end of an episode
    refs: torch.Tensor  # xhat/100 at observations
    next_refs: torch.Tensor  # xhat/100 at next_observations


class ReplayBuffer:
    """Fixed-size ring buffer of transitions; `sample` draws with `generator` (seeded)."""

    def __init__(self, size: int, n_obs: int, n_act: int, generator: torch.Generator) -> None:
        self.size, self.n, self.i = size, 0, 0
        self.obs = torch.zeros(size, n_obs)
        self.act = torch.zeros(size, n_act)
        self.rew = torch.zeros(size, 1)
        self.next_obs = torch.zeros(size, n_obs)
        self.discount = torch.zeros(size, 1)
        self.ref = torch.zeros(size, 1)
        self.next_ref = torch.zeros(size, 1)
        self.generator = generator

    def add(self, obs: np.ndarray, act: np.ndarray, rew: np.ndarray, next_obs: np.ndarray, discount: float,
            ref: np.ndarray, next_ref: np.ndarray) -> None:
        """Add a batch of k transitions (leading axis k), overwriting the oldest when full."""
        k = obs.shape[0]
        idx = (self.i + torch.arange(k)) % self.size
        self.obs[idx] = torch.as_tensor(obs, dtype=torch.float32)
        self.act[idx] = torch.as_tensor(act, dtype=torch.float32)
        self.rew[idx, 0] = torch.as_tensor(rew, dtype=torch.float32)
        self.next_obs[idx] = torch.as_tensor(next_obs, dtype=torch.float32)
        self.discount[idx, 0] = float(discount)
        self.ref[idx, 0] = torch.as_tensor(ref, dtype=torch.float32)
        self.next_ref[idx, 0] = torch.as_tensor(next_ref, dtype=torch.float32)
        self.i = (self.i + k) % self.size
        self.n = min(self.n + k, self.size)

    def sample(self, batch: int) -> ReplayBufferSamples:
        idx = torch.randint(0, self.n, (batch,), generator=self.generator)
        return ReplayBufferSamples(self.obs[idx], self.act[idx], self.rew[idx], self.next_obs[idx],
                                   self.discount[idx], self.ref[idx], self.next_ref[idx])


#: One step's record while its n-step transition is pending: (obs, u, reward, ref), each (N, ...).
Step = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]


def store(rb: ReplayBuffer, past: list[Step], t: int, done: bool, next_obs: np.ndarray | None,
          next_ref: np.ndarray | None, n_step: int, gamma: float) -> None:
    """Add the transitions complete after step t: from step t-n+1 (at the end, all the pending ones).

    `past[s]` = (obs, u, reward, ref) of step s; `next_obs`, `next_ref` are those of step t+1
    (None when `done`).
    """
    n = n_step
    complete = range(max(0, t - n + 1), t + 1) if done else [t - n + 1] if t >= n - 1 else []
    for s in complete:
        ret = sum(gamma**k * past[s + k][2] for k in range(t - s + 1))
        rb.add(past[s][0], past[s][1], ret, past[s][0] if done else next_obs, 0.0 if done else gamma**n,
               past[s][3], past[s][3] if done else next_ref)


def preload(rb: ReplayBuffer, episodes: list, n_step: int, gamma: float, reward_scale: float) -> int:
    """Store recorded episodes (`bag_seed.Episodes`) as the loop stores flown ones; returns transitions added."""
    before = rb.n
    for ep in episodes:
        past: list[Step] = []
        L = ep.cost.shape[1]
        for t in range(L):
            past.append((ep.obs[:, t], ep.u[:, t], -ep.cost[:, t] / reward_scale, ep.ref[:, t]))
            if t == L - 1 and not ep.complete:
                break  # a truncated mission: no next observation, its pending transitions are dropped
            done = t == L - 1
            store(rb, past, t, done, None if done else ep.obs[:, t + 1], None if done else ep.ref[:, t + 1],
                  n_step, gamma)
    return rb.n - before
