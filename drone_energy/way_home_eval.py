"""Monte-Carlo evaluation on a planned mission with the way home (docs/concepts/way_home.md).

The true plant of the paper plus the legs: at step t the drone is d_t from home.
A command a > 0 (charge the pack to mean + a at the pad, `way_home_rules`) flies
home (energy H_t), adds e_t = a_t + R(d_t) at the pad, flies back (B_t), then the
step consumes D_t:

    level_t = x_t + 1{a_t > 0} (e_t - H_t - B_t) - D_t,   x_{t+1} = max(0, level_t)
    margin_t = level_t - H_{t+1}        (what would be left on landing at home)
    cost_t = K 1{a_t > 0} + c e_t + h(margin_t)

(with R = 0 this is the paper's plant, `evaluate.Plant`).

H_t ~ N(R(d_t), var_R(d_t)) is the flight home from where step t starts and B_t
the way back (independent), both floored at 0. One H_t serves twice: it is the
leg home of a charge at step t and the return step t-1's margin asks about, so
the mission's last margin is the real flight home at its end (H_T).

Counting (every policy alike): a *critical event* is a step with margin_t <
x_safe -- it includes the legs flown, since a charge's leg home lands with
exactly the margin of the step before (same draw) and the flight home at the
end is the last margin -- plus, at t = 0, a leg home landing below x_safe; a
*failure* is the same with 0. The headline risk is P(any critical event in the
mission). The belief every rule sees is the same Kalman filter, which knows the
legs (their mean and variance enter its time update): the rules differ only in
their decisions. Draws: `evaluate.draw` (x0, D, eta) with the same seed, plus H
and B from a second stream of that seed, so all rules and all missions of one
seed share x0, D and eta.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from drone_energy import belief
from drone_energy.evaluate import Draws, Evaluation, evaluation_of
from drone_energy.evaluate import draw as draw_base
from drone_energy.model import ModelParams, charge_cost, clip_action, holding_cost
from drone_energy.policies import Policy
from drone_energy.way_home import WayHome

#: Second stream of a seed: the legs (np.random.SeedSequence entropy [seed, this]).
LEG_STREAM = 25


@dataclass(frozen=True)
class WayHomeDraws:
    base: Draws
    home: np.ndarray  # (N, T + 1) H_t
    back: np.ndarray  # (N, T) B_t

    @property
    def episodes(self) -> int:
        return self.base.episodes


def draw(p: ModelParams, way_home: WayHome, episodes: int, seed: int) -> WayHomeDraws:
    T = way_home.steps
    base = draw_base(p, episodes, seed, steps=T)
    rng = np.random.default_rng([seed, LEG_STREAM])
    sd = np.sqrt(way_home.ret_var)
    home = np.maximum(0.0, way_home.ret_mean + sd * rng.standard_normal((episodes, T + 1)))
    back = np.maximum(0.0, way_home.ret_mean[:T] + sd[:T] * rng.standard_normal((episodes, T)))
    return WayHomeDraws(base, home, back)


def simulate(p: ModelParams, way_home: WayHome, policy: Policy, d: WayHomeDraws) -> tuple[np.ndarray, dict]:
    """Per-episode discounted costs and the counters of `evaluate.simulate` (same keys), plus charge distances."""
    x = d.base.x0.copy()
    N, T = d.base.consumption.shape
    if T != way_home.steps:
        raise ValueError(f"draws of {T} steps for a mission of {way_home.steps}")
    discounted = np.zeros(N)
    undiscounted = np.zeros(N)
    failures = np.zeros(N, dtype=np.int64)
    critical = np.zeros(N, dtype=np.int64)
    recharges = np.zeros(N, dtype=np.int64)
    step_critical = np.zeros(T, dtype=np.int64)
    charge_distance = np.zeros(N)  # sum of d_t over charges (mean distance of a charge = this / recharges)
    weight = 1.0
    b = None
    charged = np.zeros(N, dtype=bool)
    added = np.zeros(N)
    for t in range(T):
        y = x + d.base.noise[:, t]
        if t == 0:
            b = belief.initial(p, y)
        else:
            legs_mean = np.where(charged, way_home.legs(t - 1), 0.0)
            legs_var = np.where(charged, way_home.legs_var(t - 1), 0.0)
            pr = belief.predict_consuming(b, added, p.mean_consumption + legs_mean, p.sd_consumption**2 + legs_var)
            b = belief.correct(pr.mean, pr.var, y, p.sd_observation)
        raw = np.asarray(policy.act(t, b.mean, b.var, y), dtype=float)
        a = clip_action(b.mean, raw)
        charged = a > 0
        added = np.where(charged, a + way_home.at(t), 0.0)  # at the pad: up to mean + a
        level = x + added - np.where(charged, d.home[:, t] + d.back[:, t], 0.0) - d.base.consumption[:, t]
        margin = level - d.home[:, t + 1]
        cost = charge_cost(p, added) + holding_cost(p, margin)
        crit = margin < p.x_safe
        fail = margin < 0
        if t == 0:  # the leg home of a charge at t = 0 has no margin before it
            crit = crit | (charged & (x - d.home[:, 0] < p.x_safe))
            fail = fail | (charged & (x - d.home[:, 0] < 0))
        discounted += weight * cost
        undiscounted += cost
        critical += crit
        failures += fail
        step_critical[t] = np.count_nonzero(crit)
        recharges += charged
        charge_distance += np.where(charged, way_home.distance[t], 0.0)
        x = np.maximum(0.0, level)
        weight *= p.discount
    counters = {"failures": failures, "critical": critical, "recharges": recharges, "undiscounted": undiscounted,
                "step_critical": step_critical, "charge_distance": charge_distance}
    return discounted, counters


def evaluate(p: ModelParams, way_home: WayHome, policy: Policy, draws: WayHomeDraws) -> tuple[Evaluation, float]:
    """`evaluate.Evaluation` of a rule on the mission, and the mean distance from home of its charges (m)."""
    costs, c = simulate(p, way_home, policy, draws)
    ev = evaluation_of(getattr(policy, "name", type(policy).__name__), costs, c)
    n = int(c["recharges"].sum())
    return ev, float(c["charge_distance"].sum() / n) if n else float("nan")
