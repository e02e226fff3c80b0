"""Policy (d): a centralized reference for small swarms, a one-step rollout over the joint belief.

At every step, after the readings, a controller that sees every drone's belief
considers the base policy's requests and the N variants in which one flying
drone's request is flipped (ask now / do not ask now). For each variant it
simulates the rest of the mission under the base policy, M times, from true
levels drawn from the beliefs and fresh consumption and gauge noise (its own
seeded generator; the same M futures for every variant, so the comparison is
paired), and keeps the variant of lowest mean cost to go among those that beat
the base's own requests by more than `margin` paired SEs (else the base's). Pads are granted by
the base policy's allocator.

Rollout never does worse than its base in expectation when the cost to go is
exact (Bertsekas); with M samples it is close to that. It is not the optimum of
the joint problem, so "how far a decentralized policy is from the best" reads as
a lower bound on that distance.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from drone_energy.pads.sim import FLY, PadPolicy, PadSim, SwarmDraws


@dataclass
class RolloutPolicy:
    base: PadPolicy
    samples: int = 16
    seed: int = 0
    name: str = "rollout"
    margin: float = 2.0  # SEs by which a variant must beat the base's requests
    decisions_changed: int = field(default=0, init=False)  # variants chosen over the base's own requests

    @property
    def allocator(self) -> str:
        return self.base.allocator

    def target(self, sim: PadSim) -> np.ndarray:
        return self.base.target(sim)

    def request(self, sim: PadSim) -> np.ndarray:
        B, N = sim.shape
        M = self.samples
        flying = sim.mode == FLY
        base = np.asarray(self.base.request(sim), dtype=bool) & flying
        if not flying.any():
            return base
        # variants: 0 = the base, 1 + i = drone i's request flipped (only meaningful if it flies)
        V = N + 1
        variants = np.repeat(base[:, None, :], V, axis=1)  # (B, V, N)
        idx = np.arange(N)
        variants[:, 1 + idx, idx] ^= flying
        rng = np.random.default_rng([self.seed, sim.t])
        p, T = sim.p, sim.d.steps
        x = sim.mean[:, None, :] + np.sqrt(sim.var)[:, None, :] * rng.standard_normal((B, M, N))
        x = np.maximum(x, 0.0)
        cons = p.mean_consumption + p.sd_consumption * rng.standard_normal((B, M, N, T))
        noise = p.sd_observation * rng.standard_normal((B, M, N, T))
        # swarm order (b, v, m): the M futures are shared by every variant of swarm b
        def spread(a: np.ndarray) -> np.ndarray:
            return np.broadcast_to(a[:, None], (B, V) + a.shape[1:]).reshape((B * V * M,) + a.shape[2:])

        fut = SwarmDraws(spread(x), spread(cons), spread(noise))
        origin = np.repeat(np.arange(B), V * M)
        branch = sim.fork(origin, fut.x0, fut)
        branch.act(np.repeat(variants.reshape(B * V, N), M, axis=0), self.base)
        while not branch.done:
            branch.step(self.base)
        cost = branch.discounted.sum(axis=1).reshape(B, V, M)
        # paired over the M futures: a variant must beat the base by `margin` SEs of the difference,
        # or picking the least of N + 1 noisy estimates would flip decisions on noise alone
        diff = cost - cost[:, :1]
        mean = diff.mean(axis=2)
        se = diff.std(axis=2, ddof=1) / np.sqrt(M) if M > 1 else np.zeros_like(mean)
        mean = np.where(mean + self.margin * se < 0, mean, np.inf)
        mean[:, 0] = 0.0
        mean[:, 1:][~flying] = np.inf  # a flip of a drone that does not fly changes nothing
        best = np.argmin(mean, axis=1)
        self.decisions_changed += int((best > 0).sum())
        return variants[np.arange(B), best]
