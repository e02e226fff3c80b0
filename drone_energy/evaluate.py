"""Monte-Carlo evaluation on the true POMDP, with common random numbers.

Every episode draws x_0, D_0..D_{T-1} and eta_0..eta_{T-1} from one seeded
generator in a fixed order, so the same seed gives every policy the same
draws; a paired comparison then reports the difference with its own SE.
The Kalman filter of `belief` runs in the loop; the true level follows
`model.next_level` (floor at 0) and costs come from `model.step_cost`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from drone_energy import belief
from drone_energy.model import ModelParams, charge_cost, clip_action, holding_cost, next_level
from drone_energy.policies import Policy


@dataclass(frozen=True)
class Draws:
    """Random inputs of a batch of episodes: x0 (N,), consumption (N, T), noise (N, T)."""

    x0: np.ndarray
    consumption: np.ndarray
    noise: np.ndarray

    @property
    def episodes(self) -> int:
        return self.x0.shape[0]


def draw(p: ModelParams, episodes: int, seed: int, steps: int | None = None) -> Draws:
    """Draws for `episodes` episodes of `steps` (default T) steps from seed."""
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    T = p.horizon if steps is None else steps
    rng = np.random.default_rng(seed)
    x0 = p.initial_mean + p.initial_sd * rng.standard_normal(episodes)
    consumption = p.mean_consumption + p.sd_consumption * rng.standard_normal((episodes, T))
    noise = p.sd_observation * rng.standard_normal((episodes, T))
    return Draws(x0, consumption, noise)


@dataclass
class Trajectory:
    """Per-step arrays (N, T) of one evaluated batch."""

    level: np.ndarray  # true x_t
    reading: np.ndarray  # y_t
    mean: np.ndarray  # xhat_t
    var: np.ndarray  # sigma_t^2
    action: np.ndarray  # a_t
    cost: np.ndarray  # undiscounted cost_t
    post: np.ndarray  # x_t + a_t - D_t (before the floor)


@dataclass
class Evaluation:
    policy: str
    episodes: int
    mean: float  # mean discounted cost
    stderr: float
    failures: int  # steps with x + a - D < 0
    critical_events: int  # steps with x + a - D < x_safe
    episodes_with_failure: int
    undiscounted_mean: float
    recharges_per_episode: float
    episode_costs: np.ndarray  # (N,) discounted cost of each episode

    def summary(self) -> dict:
        return {
            "policy": self.policy,
            "episodes": self.episodes,
            "mean": self.mean,
            "stderr": self.stderr,
            "failures": self.failures,
            "critical_events": self.critical_events,
            "episodes_with_failure": self.episodes_with_failure,
            "undiscounted_mean": self.undiscounted_mean,
            "recharges_per_episode": self.recharges_per_episode,
        }


def simulate(p: ModelParams, policy: Policy, d: Draws, keep: bool = False) -> tuple[np.ndarray, dict, Trajectory | None]:
    """Run the policy on the draws; returns per-episode discounted costs and counters."""
    N, T = d.consumption.shape
    x = d.x0.copy()
    disc = np.zeros(N)
    undisc = np.zeros(N)
    failures = np.zeros(N, dtype=np.int64)
    critical = np.zeros(N, dtype=np.int64)
    recharges = np.zeros(N, dtype=np.int64)
    traj = Trajectory(*(np.empty((N, T)) for _ in range(7))) if keep else None
    b = None
    a = np.zeros(N)
    weight = 1.0
    for t in range(T):
        y = x + d.noise[:, t]
        b = belief.initial(p, y) if t == 0 else belief.step(p, b, a, y)
        a = clip_action(b.mean, policy.act(t, b.mean, b.var, y))
        z = x + a - d.consumption[:, t]
        cost = charge_cost(p, a) + holding_cost(p, z)
        disc += weight * cost
        undisc += cost
        failures += z < 0
        critical += z < p.x_safe
        recharges += a > 0
        if keep:
            for name, val in (("level", x), ("reading", y), ("mean", b.mean), ("var", b.var),
                              ("action", a), ("cost", cost), ("post", z)):
                getattr(traj, name)[:, t] = val
        x = next_level(x, a, d.consumption[:, t])
        weight *= p.discount
    counters = {
        "failures": failures,
        "critical": critical,
        "recharges": recharges,
        "undiscounted": undisc,
    }
    return disc, counters, traj


def evaluate(p: ModelParams, policy: Policy, episodes: int = 3000, seed: int = 0, draws: Draws | None = None) -> Evaluation:
    """Mean discounted cost and counters of `policy` over `episodes` episodes."""
    d = draws if draws is not None else draw(p, episodes, seed)
    costs, c, _ = simulate(p, policy, d)
    n = costs.size
    return Evaluation(
        policy=getattr(policy, "name", type(policy).__name__),
        episodes=n,
        mean=float(costs.mean()),
        stderr=float(costs.std(ddof=1) / math.sqrt(n)) if n > 1 else float("nan"),
        failures=int(c["failures"].sum()),
        critical_events=int(c["critical"].sum()),
        episodes_with_failure=int((c["failures"] > 0).sum()),
        undiscounted_mean=float(c["undiscounted"].mean()),
        recharges_per_episode=float(c["recharges"].mean()),
        episode_costs=costs,
    )


@dataclass
class Paired:
    """Difference a - b on common random numbers."""

    a: Evaluation
    b: Evaluation
    diff_mean: float
    diff_stderr: float


def compare(a: Evaluation, b: Evaluation) -> Paired:
    """Paired difference of two evaluations made on the same draws."""
    if a.episodes != b.episodes:
        raise ValueError("paired comparison needs evaluations on the same draws")
    diff = a.episode_costs - b.episode_costs
    se = float(diff.std(ddof=1) / math.sqrt(diff.size)) if diff.size > 1 else float("nan")
    return Paired(a, b, float(diff.mean()), se)
