"""DDPG (Lillicrap et al.) for the drone battery problem, in the style of CleanRL's
ddpg_continuous_action.py: one file, read top to bottom.

Differences from the single-env textbook loop, both for a 2-core CPU:
* `num_envs` episodes run in lockstep (`env.BatchEnv`, numpy), so one actor
  forward pass decides for all of them;
* each lockstep step is followed by `updates_per_step` minibatch updates.

The actor ends in a sigmoid; its output u in [0, 1]^k is turned into a charge
by `actor_runtime.charge_from_output` (mapping `target` or `threshold`), which
can say exactly 0. Exploration: Gaussian noise on u (sd in % points / 100,
decreasing linearly over training), and with probability eps a uniformly
random u (eps = eps_end + (eps_start - eps_end) exp(-n / eps_decay), n = episodes
started per env). Every `eval_every` episodes the greedy actor is scored by the
numpy runtime on fixed evaluation draws (common random numbers); the best one
is kept.

Layout, top to bottom: the `Preset` (one doc under each field), the explicit
`TrainState` and the per-round `Schedule`, then the steps (`setup`, `explore`,
`update`, `run_round`, `evaluate_checkpoint`) and `train`, which only calls them
in order. The networks are in `learn/nets.py`, the replay buffer in
`learn/buffer.py`.

Size (just over 450 lines): the algorithm readable top to bottom, as CleanRL's; buffer and
networks are already learn/buffer.py and learn/nets.py.
"""

from __future__ import annotations

import csv
import math
import time
from collections.abc import Callable, Iterable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np
import torch
from torch import nn
from tqdm import tqdm

from drone_energy.actor_runtime import ACTION_MAPPINGS, Actor, ActorPolicy, Network, obs_size
from drone_energy.evaluate import Draws, Evaluation, draw, evaluate
from drone_energy.learn.buffer import ReplayBuffer, Step, preload, store
from drone_energy.learn.env import BatchEnv
from drone_energy.learn.nets import ActorNet, CriticNet
from drone_energy.model import FULL, ModelParams
from drone_energy.risk import step_risk


@dataclass(frozen=True)
class Preset:
    """Networks and hyper-parameters of one training run (CleanRL's Args: one doc under each field)."""

    mapping: str = "target"
    """action mapping from the actor's output u to a charge: target, threshold or sS (actor_runtime)"""
    actor_hidden: tuple[int, ...] = (128, 64)
    """hidden layer widths of the actor (ReLU between layers, sigmoid at the end)"""
    critic_hidden: tuple[int, ...] = (256, 128)
    """hidden layer widths of the critic Q(obs, u)"""
    actor_lr: float = 1e-5
    """Adam learning rate of the actor at the start (see lr_end)"""
    critic_lr: float = 1e-3
    """Adam learning rate of the critic at the start (see lr_end)"""
    gamma: float = 0.95
    """discount of the TD target (the model's alpha in the paper preset)"""
    batch_size: int = 256
    """transitions per minibatch update"""
    buffer_size: int = 50_000
    """replay buffer capacity in transitions (the oldest are overwritten)"""
    tau: float = 0.005
    """Polyak rate of the target networks: target <- (1 - tau) target + tau online"""
    noise_start: float = 4.0
    """sd of the Gaussian exploration noise on u at the start, in % points of the 0..100 output scale"""
    noise_end: float = 0.4
    """that sd at the end; it decreases linearly over the rounds"""
    eps_start: float = 0.9
    """probability of a uniformly random u instead of the noisy greedy one, at the start"""
    eps_end: float = 0.05
    """that probability's floor: eps = eps_end + (eps_start - eps_end) exp(-n / eps_decay)"""
    eps_decay: float = 300.0
    """time constant of the eps decay, in episodes per env (rounds)"""
    episodes: int = 10_000
    """training episodes in all (rounded up to whole rounds of num_envs)"""
    num_envs: int = 10
    """episodes run in lockstep: one actor forward pass decides for all of them"""
    updates_per_step: int = 1
    """minibatch updates after each lockstep step"""
    n_step: int = 1
    """TD target over n steps (1: the textbook DDPG)"""
    policy_frequency: int = 1
    """actor (and target) update every k critic updates (TD3's delayed policy update)"""
    learning_starts: int = 2_000
    """transitions in the buffer before the first update"""
    reward_scale: float = 10.0
    """reward = -cost / reward_scale"""
    eval_every: int = 500
    """greedy evaluation every this many episodes (and after the last round)"""
    eval_episodes: int = 1000
    """episodes of each evaluation, on fixed draws (common random numbers)"""
    critic_input_scale: float = 1.0
    """factor on every critic input (see CriticNet)"""
    critic_relative: bool = False
    """the critic also sees u - xhat/100 (see CriticNet)"""
    lr_end: float = 1.0
    """both learning rates decay linearly to this fraction of their start over the rounds"""
    warm_start_episodes: int = 0
    """replay buffer preloaded with this many episodes of random (s, S) rules (bag_seed.heuristic_episodes)"""
    eval_target: bool = False
    """also score the target actor at each evaluation (often steadier than the online one)"""
    threads: int = 1
    """torch intra-op threads"""
    risk_budget: float | None = None
    """primal-dual training under E[critical events per mission] <= risk_budget (docs/guide/safety.md): each
    step's cost carries lambda * alpha^-t * P(critical | belief, charge) (`risk.step_risk`; alpha^-t since
    the count is undiscounted), and at every evaluation a multiplicative dual step
    lambda <- lambda * exp(dual_lr * clip(log((count + 1/eval_episodes) / budget), -1, 1)) on the online
    greedy actor's measured count (multiplicative: an untrained actor's huge count must not throw lambda
    orders of magnitude past where it settles); the best checkpoint is the cheapest one within the budget"""
    dual_lr: float = 0.3
    """step of log(lambda) per evaluation, at most (the log-ratio of count to budget is clipped to [-1, 1])"""
    dual_init: float = 1.0
    """lambda at the start (> 0: the step is multiplicative)"""

    def to_dict(self) -> dict:
        d = asdict(self)
        d["actor_hidden"] = list(self.actor_hidden)
        d["critic_hidden"] = list(self.critic_hidden)
        return d


PRESETS = {
    # docs/guide/learning.md: the paper's networks and hyper-parameters. Not given by the
    # paper, chosen here: 10 envs in lockstep, one update per step, linear noise decay.
    "paper": Preset(),
    # Tuned for wall-clock on 2 cores: (s, S) output mapping, larger learning rates,
    # more envs in lockstep, bigger batches, critic inputs scaled x10 and also seeing u - xhat/100
    # (see CriticNet), the target actor scored too (steadier), noise decaying over 20,000
    # episodes (a time budget, not the episode count, ends a run: see results/ddpg_benchmarks.md).
    "fast": Preset(
        mapping="threshold",
        actor_hidden=(64, 64),
        critic_hidden=(128, 128),
        actor_lr=3e-3,
        critic_lr=3e-3,
        batch_size=512,
        buffer_size=200_000,
        tau=0.01,
        noise_start=5.0,
        noise_end=1.0,
        eps_start=0.2,
        eps_end=0.02,
        eps_decay=10.0,
        episodes=20_000,
        num_envs=64,
        updates_per_step=2,
        policy_frequency=2,
        learning_starts=5_000,
        eval_every=256,
        eval_episodes=4000,
        critic_relative=True,
        eval_target=True,
        critic_input_scale=10.0,
    ),
}


@dataclass
class EvalPoint:
    episodes: int
    wall_seconds: float
    cost: float
    stderr: float
    best_cost: float
    network: Network  # the greedy actor at this point


@dataclass
class TrainResult:
    actor: Actor  # the best checkpoint
    best: Evaluation
    history: list[EvalPoint] = field(default_factory=list)
    train_seconds: float = 0.0
    episodes: int = 0
    log_rows: list[dict] = field(default_factory=list)


def eval_draws_for(params: ModelParams, preset: Preset, seed: int) -> Draws:
    """The fixed evaluation draws of a training run (disjoint from the training draws' seeds)."""
    return draw(params, preset.eval_episodes, seed=10_000_019 + seed)


def make_actor(net: Network, obs_mode: str, preset: Preset, params: ModelParams, info: dict | None = None) -> Actor:
    return Actor(net, obs_mode, preset.mapping, params, {"training": info or {}})


# ------------------------------------------------------------------ explicit state


@dataclass
class Networks:
    """The online and target networks and their optimizers."""

    actor: ActorNet
    critic: CriticNet
    actor_target: ActorNet
    critic_target: CriticNet
    actor_opt: torch.optim.Optimizer
    critic_opt: torch.optim.Optimizer


@dataclass
class TrainState:
    """Everything a run changes as it goes; each step below takes it and updates it explicitly."""

    nets: Networks
    rb: ReplayBuffer
    env: BatchEnv
    noise_rng: np.random.Generator  # exploration noise and eps-greedy draws
    draw_seeds: np.random.Generator  # one seed per round's training draws (and the warm start)
    eval_draws: Draws  # fixed for the whole run: every checkpoint sees the same episodes
    start: float  # perf_counter at the start of the loop
    seeded_transitions: int  # preloaded from seed_episodes (the warm start not counted)
    updates: int = 0  # critic updates so far
    critic_loss: float = math.nan  # of the last update
    actor_loss: float = math.nan
    episodes_done: int = 0
    best_eval: Evaluation | None = None
    best_net: Network | None = None  # the greedy actor of best_eval
    history: list[EvalPoint] = field(default_factory=list)
    log_rows: list[dict] = field(default_factory=list)
    risk_price: float = 0.0  # the Lagrange multiplier lambda of the risk budget (primal-dual)


@dataclass(frozen=True)
class Schedule:
    """Exploration and learning rates of one round (linear in the round, eps exponential)."""

    noise_sd: float  # on the 0..1 output scale
    eps: float
    lr_factor: float  # of both start learning rates

    @classmethod
    def at(cls, preset: Preset, rnd: int, rounds: int) -> Schedule:
        frac = rnd / max(1, rounds - 1)
        return cls((preset.noise_start + (preset.noise_end - preset.noise_start) * frac) / 100,
                   preset.eps_end + (preset.eps_start - preset.eps_end) * math.exp(-rnd / preset.eps_decay),
                   1.0 + (preset.lr_end - 1.0) * frac)


def setup(params: ModelParams, obs_mode: str, preset: Preset, seed: int, seed_episodes: list | None) -> TrainState:
    """Seeds, networks, optimizers, the replay buffer (preloaded), the evaluation draws.

    The order of the random calls is part of the seed's meaning: keep it.
    """
    torch.set_num_threads(preset.threads)
    torch.manual_seed(seed)
    noise_seed, _, draw_seed = np.random.SeedSequence(seed).spawn(3)
    noise_rng, draw_seeds = np.random.default_rng(noise_seed), np.random.default_rng(draw_seed)
    n_obs, n_act = obs_size(obs_mode, params), ACTION_MAPPINGS[preset.mapping]
    env = BatchEnv(params, obs_mode, preset.mapping)

    def critic_net() -> CriticNet:
        return CriticNet(n_obs, n_act, preset.critic_hidden, preset.critic_input_scale, preset.critic_relative)

    actor, critic = ActorNet(n_obs, n_act, preset.actor_hidden), critic_net()
    actor_target, critic_target = ActorNet(n_obs, n_act, preset.actor_hidden), critic_net()
    actor_target.load_state_dict(actor.state_dict())
    critic_target.load_state_dict(critic.state_dict())
    nets = Networks(actor, critic, actor_target, critic_target,
                    torch.optim.Adam(actor.parameters(), lr=preset.actor_lr),
                    torch.optim.Adam(critic.parameters(), lr=preset.critic_lr))
    rb = ReplayBuffer(preset.buffer_size, n_obs, n_act, torch.Generator().manual_seed(seed))
    seeded = preload(rb, seed_episodes or [], preset.n_step, preset.gamma, preset.reward_scale)
    if preset.warm_start_episodes:
        from drone_energy.learn.bag_seed import heuristic_episodes

        warm = heuristic_episodes(params, obs_mode, preset.mapping, preset.warm_start_episodes,
                                  int(draw_seeds.integers(2**62)))
        preload(rb, [warm], preset.n_step, preset.gamma, preset.reward_scale)
    return TrainState(nets, rb, env, noise_rng, draw_seeds, eval_draws_for(params, preset, seed), time.perf_counter(),
                      seeded, risk_price=preset.dual_init if preset.risk_budget is not None else 0.0)


# ------------------------------------------------------------------ the steps


def explore(state: TrainState, obs: np.ndarray, sched: Schedule) -> np.ndarray:
    """Greedy output + Gaussian noise; with probability eps a uniform action; clipped to [0, 1]."""
    with torch.no_grad():
        u = state.nets.actor(torch.as_tensor(obs, dtype=torch.float32)).numpy().astype(float)
    u = u + sched.noise_sd * state.noise_rng.standard_normal(u.shape)
    random = state.noise_rng.random(u.shape[0]) < sched.eps
    u[random] = state.noise_rng.random((int(random.sum()), u.shape[1]))
    return np.clip(u, 0.0, 1.0)


def polyak_update(params: Iterable[torch.Tensor], target_params: Iterable[torch.Tensor], tau: float) -> None:
    """target <- (1 - tau) target + tau online, in place (SB3's polyak_update)."""
    with torch.no_grad():
        for p_, tp in zip(params, target_params, strict=True):
            tp.mul_(1.0 - tau).add_(tau * p_)


def update(state: TrainState, preset: Preset) -> None:
    """One minibatch: the critic on the n-step TD target, every policy_frequency-th time the actor
    (deterministic policy gradient) and the Polyak-averaged targets."""
    nets = state.nets
    b = state.rb.sample(preset.batch_size)
    with torch.no_grad():
        q_next = nets.critic_target(b.next_observations, nets.actor_target(b.next_observations), b.next_refs)
        y = b.returns + b.discounts * q_next
    loss_q = nn.functional.mse_loss(nets.critic(b.observations, b.actions, b.refs), y)
    nets.critic_opt.zero_grad()
    loss_q.backward()
    nets.critic_opt.step()
    state.critic_loss = loss_q.item()
    state.updates += 1
    if state.updates % preset.policy_frequency:
        return
    loss_pi = -nets.critic(b.observations, nets.actor(b.observations), b.refs).mean()
    nets.actor_opt.zero_grad()
    loss_pi.backward()
    nets.actor_opt.step()
    state.actor_loss = loss_pi.item()
    polyak_update(nets.actor.parameters(), nets.actor_target.parameters(), preset.tau)
    polyak_update(nets.critic.parameters(), nets.critic_target.parameters(), preset.tau)


def run_round(state: TrainState, preset: Preset, sched: Schedule) -> None:
    """num_envs new episodes in lockstep, T steps: act, step, store, learn."""
    for opt, lr in ((state.nets.actor_opt, preset.actor_lr), (state.nets.critic_opt, preset.critic_lr)):
        for group in opt.param_groups:
            group["lr"] = lr * sched.lr_factor
    env = state.env
    obs = env.reset(preset.num_envs, int(state.draw_seeds.integers(2**62)))
    past: list[Step] = []
    for t in range(env.p.horizon):
        u = explore(state, obs, sched)
        ref = env.belief.mean / FULL
        mean, var = env.belief.mean.copy(), env.belief.var.copy()
        next_obs, cost, charge = env.step(u)
        if state.risk_price:
            cost = cost + state.risk_price * env.p.discount ** (-t) * step_risk(env.p, mean, var, charge)[0]
        done = next_obs is None
        # n-step returns: the transition from step s = t-n+1 is complete now (at the end, all of them)
        past.append((obs, u, -cost / preset.reward_scale, ref))
        store(state.rb, past, t, done, next_obs, None if done else env.belief.mean / FULL, preset.n_step, preset.gamma)
        obs = next_obs
        if state.rb.n >= preset.learning_starts:
            for _ in range(preset.updates_per_step):
                update(state, preset)
    state.episodes_done += preset.num_envs


def evaluate_checkpoint(state: TrainState, params: ModelParams, obs_mode: str, preset: Preset,
                        sched: Schedule) -> EvalPoint:
    """Score the greedy online actor (and with eval_target the target actor) on the fixed draws;
    keep the best network seen; log a row."""
    ev: Evaluation | None = None
    candidates = (state.nets.actor, state.nets.actor_target) if preset.eval_target else (state.nets.actor,)
    online_count = math.nan
    for candidate in candidates:
        net = candidate.to_numpy()
        e = evaluate(params, ActorPolicy(make_actor(net, obs_mode, preset, params)), draws=state.eval_draws)
        if candidate is state.nets.actor:
            online_count = e.risk()["critical_per_mission"]
        if ev is None or _rank(e, preset) < _rank(ev, preset):
            ev = e
        if state.best_eval is None or _rank(e, preset) < _rank(state.best_eval, preset):
            state.best_eval, state.best_net = e, net
    if preset.risk_budget is not None:  # the dual step, on what the policy being trained measures
        ratio = (online_count + 1.0 / preset.eval_episodes) / max(preset.risk_budget, 1e-12)
        state.risk_price *= math.exp(preset.dual_lr * min(1.0, max(-1.0, math.log(ratio))))
    wall = time.perf_counter() - state.start
    point = EvalPoint(state.episodes_done, wall, ev.mean, ev.stderr, state.best_eval.mean, state.best_net)
    state.history.append(point)
    state.log_rows.append({
        "episodes": state.episodes_done, "env_steps": state.episodes_done * params.horizon, "updates": state.updates,
        "wall_seconds": round(wall, 3), "eval_cost": round(ev.mean, 4), "eval_se": round(ev.stderr, 4),
        "best_cost": round(state.best_eval.mean, 4), "critic_loss": state.critic_loss, "actor_loss": state.actor_loss,
        "noise": round(sched.noise_sd * 100, 3), "eps": round(sched.eps, 4),
        "critical_per_mission": round(ev.risk()["critical_per_mission"], 5),
        "online_critical_per_mission": round(online_count, 5), "risk_price": round(state.risk_price, 4)})
    return point


def _rank(e: Evaluation, preset: Preset) -> tuple:
    """Order of checkpoints: the cost; under a risk budget, those within it first (by cost), then by risk."""
    if preset.risk_budget is None:
        return (e.mean,)
    count = e.risk()["critical_per_mission"]
    return (0, e.mean) if count <= preset.risk_budget else (1, count)


# ------------------------------------------------------------------ the loop


def _report(point: EvalPoint, bar: tqdm, on_eval: Callable[[EvalPoint], None] | None) -> None:
    bar.set_postfix(eval=f"{point.cost:.2f}", best=f"{point.best_cost:.2f}")
    if on_eval is not None:
        on_eval(point)


def train(
    params: ModelParams,
    obs_mode: str,
    preset: Preset,
    seed: int = 0,
    time_budget: float | None = None,
    on_eval: Callable[[EvalPoint], None] | None = None,
    progress: bool = True,
    seed_episodes: list | None = None,
) -> TrainResult:
    """Train one actor; returns the best checkpoint by evaluation cost.

    `seed_episodes` (`bag_seed.Episodes`, e.g. from recorded missions) are stored in the replay
    buffer before the first step; they count towards `learning_starts`.
    """
    state = setup(params, obs_mode, preset, seed, seed_episodes)
    rounds = math.ceil(preset.episodes / preset.num_envs)
    bar = tqdm(total=rounds * preset.num_envs, unit="ep", desc=f"ddpg {obs_mode}", disable=not progress, leave=False)
    next_eval = preset.eval_every
    for rnd in range(rounds):
        sched = Schedule.at(preset, rnd, rounds)
        run_round(state, preset, sched)
        bar.update(preset.num_envs)
        if state.episodes_done >= next_eval or rnd == rounds - 1:
            next_eval += preset.eval_every
            _report(evaluate_checkpoint(state, params, obs_mode, preset, sched), bar, on_eval)
        if time_budget is not None and time.perf_counter() - state.start > time_budget:
            if not state.history or state.history[-1].episodes != state.episodes_done:
                _report(evaluate_checkpoint(state, params, obs_mode, preset, sched), bar, on_eval)
            break
    bar.close()
    seconds = time.perf_counter() - state.start
    info = {"obs_mode": obs_mode, "seed": seed, "preset": preset.to_dict(),
            "seeded_transitions": state.seeded_transitions, "episodes": state.episodes_done,
            "train_seconds": round(seconds, 3), "updates": state.updates, "eval_cost": state.best_eval.mean,
            "eval_episodes": preset.eval_episodes}
    best_actor = make_actor(state.best_net, obs_mode, preset, params, info)
    return TrainResult(best_actor, state.best_eval, state.history, seconds, state.episodes_done, state.log_rows)


def preset_with(name: str, **overrides) -> Preset:
    """A named preset with some fields replaced (None values are ignored)."""
    if name not in PRESETS:
        raise ValueError(f"preset {name!r}: expected one of {', '.join(PRESETS)}")
    return replace(PRESETS[name], **{k: v for k, v in overrides.items() if v is not None})


def write_log(path: Path, rows: list[dict]) -> None:
    if not rows:
        return
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
