"""Monte-Carlo evaluation on the true POMDP, with common random numbers.

Every episode draws x_0, D_0..D_{T-1} and eta_0..eta_{T-1} from one seeded
generator in a fixed order, so the same seed gives every policy the same
draws; a paired comparison then reports the difference with its own SE.
The Kalman filter of `belief` runs in the loop; the true level follows
`model.next_level` (floor at 0) and costs come from `model.step_cost`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from drone_energy import belief
from drone_energy.model import ModelParams, clip_action, next_level, step_cost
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


class Plant:
    """The true batteries of a batch of drones (or episodes) on given draws.

    One step: `reading()` gives y_t = x_t + eta_t, then `apply(a)` charges,
    consumes D_t, pays `model.step_cost` and advances. `simulate` drives it
    offline; the ROS sim_node drives the very same object from the charges it
    receives, so both add up the same floating-point costs.
    """

    def __init__(self, p: ModelParams, d: Draws) -> None:
        self.p = p
        self.d = d
        N = d.episodes
        self.t = 0
        self.x = d.x0.copy()
        self.weight = 1.0
        self.discounted = np.zeros(N)
        self.undiscounted = np.zeros(N)
        self.failures = np.zeros(N, dtype=np.int64)
        self.critical = np.zeros(N, dtype=np.int64)
        self.recharges = np.zeros(N, dtype=np.int64)

    @property
    def steps(self) -> int:
        return self.d.consumption.shape[1]

    @property
    def done(self) -> bool:
        return self.t >= self.steps

    def reading(self) -> np.ndarray:
        """The gauge readings y_t = x_t + eta_t of the current step."""
        return self.x + self.d.noise[:, self.t]

    def apply(self, a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Charge a_t, consume D_t; returns (cost_t, x_t + a_t - D_t) and advances to t+1."""
        if self.done:
            raise RuntimeError(f"the mission has only {self.steps} steps")
        a = np.asarray(a, dtype=float)
        consumption = self.d.consumption[:, self.t]
        z = self.x + a - consumption
        cost = step_cost(self.p, self.x, a, consumption)
        self.discounted += self.weight * cost
        self.undiscounted += cost
        self.failures += z < 0
        self.critical += z < self.p.x_safe
        self.recharges += a > 0
        self.x = next_level(self.x, a, consumption)
        self.weight *= self.p.discount
        self.t += 1
        return cost, z


def simulate(
    p: ModelParams,
    policy: Policy,
    d: Draws,
    keep: bool = False,
    channel: Callable[[np.ndarray], np.ndarray] | None = None,
    filter_params: ModelParams | None = None,
) -> tuple[np.ndarray, dict, Trajectory | None]:
    """Run the policy on the draws; returns per-episode discounted costs and counters.

    `channel` maps the gauge readings y_t to what the controller sees (e.g. the
    float32 percentage of a sensor_msgs/BatteryState, NaN for a lost reading);
    by default the controller sees y_t itself. `filter_params` (default p) are
    the parameters the drone's Kalman filter believes, e.g. ones fitted from
    data, while p drives the true dynamics and the cost.
    """
    fp = p if filter_params is None else filter_params
    N, T = d.consumption.shape
    plant = Plant(p, d)
    traj = Trajectory(*(np.empty((N, T)) for _ in range(7))) if keep else None
    b = None
    a = np.zeros(N)
    for t in range(T):
        x = plant.x
        y = plant.reading()
        if channel is not None:
            y = np.asarray(channel(y), dtype=float)
        b = belief.initial(fp, y) if t == 0 else belief.step(fp, b, a, y)
        a = clip_action(b.mean, policy.act(t, b.mean, b.var, y))
        cost, z = plant.apply(a)
        if keep:
            for name, val in (("level", x), ("reading", y), ("mean", b.mean), ("var", b.var),
                              ("action", a), ("cost", cost), ("post", z)):
                getattr(traj, name)[:, t] = val
    counters = {
        "failures": plant.failures,
        "critical": plant.critical,
        "recharges": plant.recharges,
        "undiscounted": plant.undiscounted,
    }
    return plant.discounted, counters, traj


def evaluate(
    p: ModelParams,
    policy: Policy,
    episodes: int = 3000,
    seed: int = 0,
    draws: Draws | None = None,
    filter_params: ModelParams | None = None,
) -> Evaluation:
    """Mean discounted cost and counters of `policy` over `episodes` episodes."""
    d = draws if draws is not None else draw(p, episodes, seed)
    costs, c, _ = simulate(p, policy, d, filter_params=filter_params)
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
