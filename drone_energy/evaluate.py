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
from dataclasses import dataclass, field

import numpy as np

from drone_energy import belief
from drone_energy.model import ModelParams, clip_action, next_level, step_cost
from drone_energy.policies import Policy
from drone_energy.silence import failsafe_charge, silence_rule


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
    episode_critical: np.ndarray | None = None  # (N,) critical events of each episode
    episode_failures: np.ndarray | None = None  # (N,) failures of each episode
    step_critical: np.ndarray | None = None  # (T,) episodes with a critical event at step t

    def risk(self) -> dict:
        """Critical events per step and per mission, P(mission has one), P(failure), the worst step.

        Every figure comes with its standard error (`*_se`); the worst step's
        empirical risk is max_t of the fraction of episodes critical at step t.
        """
        if self.episode_critical is None or self.step_critical is None:
            return {}
        n = self.episodes
        steps = self.step_critical.size
        crit = self.episode_critical.astype(float)
        fails = self.episode_failures.astype(float)
        rate = self.step_critical / n
        worst = int(np.argmax(rate))
        return {
            "critical_per_mission": float(crit.mean()),
            "critical_per_mission_se": _se(crit),
            "critical_per_step": float(crit.mean() / steps),
            "critical_per_step_se": _se(crit) / steps,
            "p_mission_critical": float((crit > 0).mean()),
            "p_mission_critical_se": _se(crit > 0),
            "p_step_failure": float(fails.mean() / steps),
            "p_step_failure_se": _se(fails) / steps,
            "p_mission_failure": float((fails > 0).mean()),
            "p_mission_failure_se": _se(fails > 0),
            "worst_step": worst,
            "worst_step_risk": float(rate[worst]),
            "worst_step_risk_se": math.sqrt(rate[worst] * (1 - rate[worst]) / n) if n > 1 else math.nan,
        }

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
            "risk": self.risk(),
        }


def _se(x: np.ndarray) -> float:
    """Standard error of the mean of a sample (NaN for one value)."""
    x = np.asarray(x, dtype=float)
    return float(x.std(ddof=1) / math.sqrt(x.size)) if x.size > 1 else math.nan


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
        self.step_critical = np.zeros(self.steps, dtype=np.int64)  # episodes critical at step t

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
        critical = z < self.p.x_safe
        self.critical += critical
        self.step_critical[self.t] = np.count_nonzero(critical)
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
    predict_only: np.ndarray | None = None,
    unapplied: np.ndarray | None = None,
    silence_steps: int | None = None,
) -> tuple[np.ndarray, dict, Trajectory | None]:
    """Run the policy on the draws; returns per-episode discounted costs and counters.

    `channel` maps the gauge readings y_t to what the controller sees (e.g. the
    float32 percentage of a sensor_msgs/BatteryState, NaN for a lost reading);
    by default the controller sees y_t itself. `filter_params` (default p) are
    the parameters the drone's Kalman filter believes, e.g. ones fitted from
    data, while p drives the true dynamics and the cost.

    Faults of a mission (swarm/verify.py), as (N, T) bool masks: `predict_only`
    steps get no reading (the controller steps predict-only); at `unapplied`
    steps the plant charges nothing (the decision came too late) while the
    controller's belief goes on from the charge it commanded. `silence_steps`
    turns on the silence failsafe (`silence.silence_rule`, as onboard); None: off.
    """
    fp = p if filter_params is None else filter_params
    N, T = d.consumption.shape
    for name, mask in (("predict_only", predict_only), ("unapplied", unapplied)):
        if mask is not None and np.shape(mask) != (N, T):
            raise ValueError(f"{name} must have the draws' shape {(N, T)}, got {np.shape(mask)}")
    plant = Plant(p, d)
    traj = Trajectory(*(np.empty((N, T)) for _ in range(7))) if keep else None
    b = None
    a = np.zeros(N)
    missed = np.zeros(N, dtype=np.int64)
    for t in range(T):
        x = plant.x
        y = plant.reading()
        if channel is not None:
            y = np.asarray(channel(y), dtype=float)
        if predict_only is not None:
            y = np.where(predict_only[:, t], np.nan, y)
        b = belief.initial(fp, y) if t == 0 else belief.step(fp, b, a, y)
        act = policy.act(t, b.mean, b.var, y)
        if silence_steps is not None:
            missed, failsafe = silence_rule(missed, np.isfinite(y), silence_steps)
            act = np.where(failsafe, failsafe_charge(b.mean), act)
        a = clip_action(b.mean, act)
        cost, z = plant.apply(a if unapplied is None else np.where(unapplied[:, t], 0.0, a))
        if keep:
            for name, val in (("level", x), ("reading", y), ("mean", b.mean), ("var", b.var),
                              ("action", a), ("cost", cost), ("post", z)):
                getattr(traj, name)[:, t] = val
    counters = {
        "failures": plant.failures,
        "critical": plant.critical,
        "recharges": plant.recharges,
        "undiscounted": plant.undiscounted,
        "step_critical": plant.step_critical,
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
    return evaluation_of(getattr(policy, "name", type(policy).__name__), costs, c)


def evaluation_of(name: str, costs: np.ndarray, c: dict) -> Evaluation:
    """An Evaluation from per-episode discounted costs and the counters of `simulate` (same keys)."""
    n = costs.size
    return Evaluation(
        policy=name,
        episodes=n,
        mean=float(costs.mean()),
        stderr=float(costs.std(ddof=1) / math.sqrt(n)) if n > 1 else float("nan"),
        failures=int(c["failures"].sum()),
        critical_events=int(c["critical"].sum()),
        episodes_with_failure=int((c["failures"] > 0).sum()),
        undiscounted_mean=float(c["undiscounted"].mean()),
        recharges_per_episode=float(c["recharges"].mean()),
        episode_costs=costs,
        episode_critical=c["critical"],
        episode_failures=c["failures"],
        step_critical=c["step_critical"],
    )


@dataclass
class Paired:
    """Difference a - b on common random numbers."""

    a: Evaluation
    b: Evaluation
    diff_mean: float
    diff_stderr: float
    risk: dict = field(default_factory=dict)  # paired differences of the risk figures, with SE


def compare(a: Evaluation, b: Evaluation) -> Paired:
    """Paired difference of two evaluations made on the same draws."""
    if a.episodes != b.episodes:
        raise ValueError("paired comparison needs evaluations on the same draws")
    diff = a.episode_costs - b.episode_costs
    se = float(diff.std(ddof=1) / math.sqrt(diff.size)) if diff.size > 1 else float("nan")
    risk: dict = {}
    if a.episode_critical is not None and b.episode_critical is not None:
        for name, fa, fb in (
            ("critical_per_mission", a.episode_critical, b.episode_critical),
            ("p_mission_critical", a.episode_critical > 0, b.episode_critical > 0),
            ("p_mission_failure", a.episode_failures > 0, b.episode_failures > 0),
        ):
            d = fa.astype(float) - fb.astype(float)
            risk[name] = float(d.mean())
            risk[f"{name}_se"] = _se(d)
    return Paired(a, b, float(diff.mean()), se, risk)
