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
"""

from __future__ import annotations

import csv
import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np
import torch
from torch import nn
from tqdm import tqdm

from drone_energy.actor_runtime import ACTION_MAPPINGS, Actor, ActorPolicy, Network, obs_size
from drone_energy.evaluate import Evaluation, draw, evaluate
from drone_energy.learn.env import BatchEnv
from drone_energy.model import FULL, ModelParams


@dataclass(frozen=True)
class Preset:
    """Networks and hyper-parameters of one training run."""

    mapping: str = "target"
    actor_hidden: tuple[int, ...] = (128, 64)
    critic_hidden: tuple[int, ...] = (256, 128)
    actor_lr: float = 1e-5
    critic_lr: float = 1e-3
    gamma: float = 0.95
    batch_size: int = 256
    buffer_size: int = 50_000
    tau: float = 0.005
    noise_start: float = 4.0  # exploration sd, % points of the 0..100 output scale
    noise_end: float = 0.4
    eps_start: float = 0.9
    eps_end: float = 0.05
    eps_decay: float = 300.0  # in episodes per env
    episodes: int = 10_000
    num_envs: int = 10
    updates_per_step: int = 1
    n_step: int = 1  # TD target over n steps (1: the textbook DDPG)
    policy_frequency: int = 1  # actor update every k critic updates
    learning_starts: int = 2_000  # transitions before the first update
    reward_scale: float = 10.0  # reward = -cost / reward_scale
    eval_every: int = 500  # episodes
    eval_episodes: int = 1000
    critic_input_scale: float = 1.0
    critic_relative: bool = False  # the critic also sees u - xhat/100 (see CriticNet)
    lr_end: float = 1.0  # both learning rates decay linearly to this fraction over `episodes`
    warm_start_episodes: int = 0  # replay buffer preloaded with episodes of random (s, S) rules
    eval_target: bool = False  # also score the target actor at each evaluation
    threads: int = 1

    def to_dict(self) -> dict:
        d = asdict(self)
        d["actor_hidden"] = list(self.actor_hidden)
        d["critic_hidden"] = list(self.critic_hidden)
        return d


PRESETS = {
    # SPEC.md section 4: the paper's networks and hyper-parameters. Not given by the
    # paper, chosen here: 10 envs in lockstep, one update per step, linear noise decay.
    "paper": Preset(),
    # Tuned for wall-clock on 2 cores: (s, S) output mapping, larger learning rates,
    # more envs in lockstep, bigger batches, critic inputs scaled x10 and also seeing u - xhat/100
    # (see CriticNet), the target actor scored too (steadier), noise decaying over 20,000
    # episodes (a time budget, not the episode count, ends a run: see README "Time to band").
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


def mlp(sizes: list[int]) -> nn.Sequential:
    layers: list[nn.Module] = []
    for i in range(len(sizes) - 1):
        layers.append(nn.Linear(sizes[i], sizes[i + 1]))
        if i < len(sizes) - 2:
            layers.append(nn.ReLU())
    return nn.Sequential(*layers)


class ActorNet(nn.Module):
    def __init__(self, n_obs: int, n_act: int, hidden: tuple[int, ...]) -> None:
        super().__init__()
        self.body = mlp([n_obs, *hidden, n_act])

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return torch.sigmoid(self.body(obs))

    def to_numpy(self) -> Network:
        linears = [m for m in self.body if isinstance(m, nn.Linear)]
        return Network([(m.weight.detach().numpy().T.copy(), m.bias.detach().numpy().copy()) for m in linears])


class CriticNet(nn.Module):
    """Q(obs, u). `input_scale` multiplies the inputs: Q has a step where 100 u_s crosses the
    belief mean, and resolving it to a % point needs first-layer weights of 100 / input_scale.

    `relative`: the critic also sees u - ref, ref = xhat/100 (the belief mean the action mapping
    compares u with), so that step sits at 0 of an input for every state, not on a
    state-dependent line; the actor's gradient still flows through u."""

    def __init__(self, n_obs: int, n_act: int, hidden: tuple[int, ...], input_scale: float = 1.0,
                 relative: bool = False) -> None:
        super().__init__()
        self.body = mlp([n_obs + n_act * (2 if relative else 1), *hidden, 1])
        self.input_scale = input_scale
        self.relative = relative

    def forward(self, obs: torch.Tensor, act: torch.Tensor, ref: torch.Tensor) -> torch.Tensor:
        parts = [obs, act, act - ref] if self.relative else [obs, act]
        return self.body(self.input_scale * torch.cat(parts, dim=1))


class ReplayBuffer:
    """Fixed-size ring buffer of (obs, act, return, next_obs, discount, ref, next_ref) as float32 tensors.

    `discount` multiplies Q(next_obs): gamma^n for an n-step return, 0 at the end of an episode;
    `ref`, `next_ref`: xhat/100 at obs and next_obs (the critic's reference, see CriticNet).
    """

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

    def add(self, obs, act, rew, next_obs, discount: float, ref, next_ref) -> None:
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

    def sample(self, batch: int):
        idx = torch.randint(0, self.n, (batch,), generator=self.generator)
        return (self.obs[idx], self.act[idx], self.rew[idx], self.next_obs[idx], self.discount[idx],
                self.ref[idx], self.next_ref[idx])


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


def eval_draws_for(params: ModelParams, preset: Preset, seed: int):
    """The fixed evaluation draws of a training run (disjoint from the training draws' seeds)."""
    return draw(params, preset.eval_episodes, seed=10_000_019 + seed)


def make_actor(net: Network, obs_mode: str, preset: Preset, params: ModelParams, info: dict | None = None) -> Actor:
    return Actor(net, obs_mode, preset.mapping, params, {"training": info or {}})


def store(rb: ReplayBuffer, past: list, t: int, done: bool, next_obs, next_ref, preset: Preset) -> None:
    """Add the transitions complete after step t: from step t-n+1 (at the end, all the pending ones).

    `past[s]` = (obs, u, reward, ref) of step s; `next_obs`, `next_ref` are those of step t+1.
    """
    n = preset.n_step
    complete = range(max(0, t - n + 1), t + 1) if done else [t - n + 1] if t >= n - 1 else []
    for s in complete:
        ret = sum(preset.gamma**k * past[s + k][2] for k in range(t - s + 1))
        rb.add(past[s][0], past[s][1], ret, past[s][0] if done else next_obs, 0.0 if done else preset.gamma**n,
               past[s][3], past[s][3] if done else next_ref)


def preload(rb: ReplayBuffer, episodes: list, preset: Preset) -> int:
    """Store recorded episodes (`bag_seed.Episodes`) as the loop stores flown ones; returns transitions added."""
    before = rb.n
    for ep in episodes:
        past: list = []
        L = ep.cost.shape[1]
        for t in range(L):
            past.append((ep.obs[:, t], ep.u[:, t], -ep.cost[:, t] / preset.reward_scale, ep.ref[:, t]))
            if t == L - 1 and not ep.complete:
                break  # a truncated mission: no next observation, its pending transitions are dropped
            done = t == L - 1
            store(rb, past, t, done, None if done else ep.obs[:, t + 1], None if done else ep.ref[:, t + 1], preset)
    return rb.n - before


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
    # --- setup: seeds, threads, networks, optimizers -----------------------------
    torch.set_num_threads(preset.threads)
    torch.manual_seed(seed)
    seeds = np.random.SeedSequence(seed)
    noise_rng = np.random.default_rng(seeds.spawn(1)[0])
    draw_seeds = np.random.default_rng(seeds.spawn(2)[1])
    gen = torch.Generator().manual_seed(seed)
    n_obs, n_act = obs_size(obs_mode, params), ACTION_MAPPINGS[preset.mapping]
    env = BatchEnv(params, obs_mode, preset.mapping)

    actor = ActorNet(n_obs, n_act, preset.actor_hidden)
    critic = CriticNet(n_obs, n_act, preset.critic_hidden, preset.critic_input_scale, preset.critic_relative)
    actor_target = ActorNet(n_obs, n_act, preset.actor_hidden)
    critic_target = CriticNet(n_obs, n_act, preset.critic_hidden, preset.critic_input_scale, preset.critic_relative)
    actor_target.load_state_dict(actor.state_dict())
    critic_target.load_state_dict(critic.state_dict())
    actor_opt = torch.optim.Adam(actor.parameters(), lr=preset.actor_lr)
    critic_opt = torch.optim.Adam(critic.parameters(), lr=preset.critic_lr)
    rb = ReplayBuffer(preset.buffer_size, n_obs, n_act, gen)
    seeded = preload(rb, seed_episodes or [], preset)
    if preset.warm_start_episodes:
        from drone_energy.learn.bag_seed import heuristic_episodes

        preload(rb, [heuristic_episodes(params, obs_mode, preset.mapping, preset.warm_start_episodes,
                                        int(draw_seeds.integers(2**62)))], preset)

    # Evaluation draws are fixed for the whole run: every checkpoint sees the same episodes.
    eval_draws = eval_draws_for(params, preset, seed)
    info = {"obs_mode": obs_mode, "seed": seed, "preset": preset.to_dict(), "seeded_transitions": seeded}
    best_eval: Evaluation | None = None
    best_net: Network | None = None
    history: list[EvalPoint] = []
    log_rows: list[dict] = []
    updates = 0
    critic_loss = actor_loss = float("nan")
    start = time.perf_counter()
    T = params.horizon
    rounds = math.ceil(preset.episodes / preset.num_envs)
    next_eval = preset.eval_every
    bar = tqdm(total=rounds * preset.num_envs, unit="ep", desc=f"ddpg {obs_mode}", disable=not progress, leave=False)

    def evaluate_now(episodes_done: int) -> None:
        nonlocal best_eval, best_net
        # The online actor, and (eval_target) the Polyak-averaged target actor, which is often steadier.
        ev = None
        for candidate in (actor, actor_target) if preset.eval_target else (actor,):
            net = candidate.to_numpy()
            e = evaluate(params, ActorPolicy(make_actor(net, obs_mode, preset, params)), draws=eval_draws)
            if ev is None or e.mean < ev.mean:
                ev = e
            if best_eval is None or e.mean < best_eval.mean:
                best_eval, best_net = e, net
        wall = time.perf_counter() - start
        point = EvalPoint(episodes_done, wall, ev.mean, ev.stderr, best_eval.mean, best_net)
        history.append(point)
        log_rows.append({"episodes": episodes_done, "env_steps": episodes_done * T, "updates": updates,
                         "wall_seconds": round(wall, 3), "eval_cost": round(ev.mean, 4), "eval_se": round(ev.stderr, 4),
                         "best_cost": round(best_eval.mean, 4), "critic_loss": critic_loss, "actor_loss": actor_loss,
                         "noise": round(noise_sd * 100, 3), "eps": round(eps, 4)})
        bar.set_postfix(eval=f"{ev.mean:.2f}", best=f"{best_eval.mean:.2f}")
        if on_eval is not None:
            on_eval(point)

    # --- the loop: num_envs episodes in lockstep per round ------------------------
    noise_sd, eps = preset.noise_start / 100, preset.eps_start
    episodes_done = 0
    for rnd in range(rounds):
        frac = rnd / max(1, rounds - 1)
        noise_sd = (preset.noise_start + (preset.noise_end - preset.noise_start) * frac) / 100
        eps = preset.eps_end + (preset.eps_start - preset.eps_end) * math.exp(-rnd / preset.eps_decay)
        for opt, lr in ((actor_opt, preset.actor_lr), (critic_opt, preset.critic_lr)):
            for group in opt.param_groups:
                group["lr"] = lr * (1.0 + (preset.lr_end - 1.0) * frac)
        obs = env.reset(preset.num_envs, int(draw_seeds.integers(2**62)))
        past: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []
        for t in range(T):
            # act: greedy output + Gaussian noise; with probability eps a uniform action
            with torch.no_grad():
                u = actor(torch.as_tensor(obs, dtype=torch.float32)).numpy().astype(float)
            u = u + noise_sd * noise_rng.standard_normal(u.shape)
            explore = noise_rng.random(preset.num_envs) < eps
            u[explore] = noise_rng.random((int(explore.sum()), n_act))
            u = np.clip(u, 0.0, 1.0)
            ref = env.belief.mean / FULL
            next_obs, cost, _ = env.step(u)
            done = next_obs is None
            # n-step returns: the transition from step s = t-n+1 is complete now (at the end, all of them)
            past.append((obs, u, -cost / preset.reward_scale, ref))
            store(rb, past, t, done, next_obs, None if done else env.belief.mean / FULL, preset)
            obs = next_obs

            # learn: minibatch updates of the critic (n-step TD) and the actor (deterministic PG)
            if rb.n < preset.learning_starts:
                continue
            for _ in range(preset.updates_per_step):
                b_obs, b_act, b_rew, b_next, b_disc, b_ref, b_next_ref = rb.sample(preset.batch_size)
                with torch.no_grad():
                    q_next = critic_target(b_next, actor_target(b_next), b_next_ref)
                    y = b_rew + b_disc * q_next
                q = critic(b_obs, b_act, b_ref)
                loss_q = nn.functional.mse_loss(q, y)
                critic_opt.zero_grad()
                loss_q.backward()
                critic_opt.step()
                critic_loss = loss_q.item()
                updates += 1
                if updates % preset.policy_frequency == 0:
                    loss_pi = -critic(b_obs, actor(b_obs), b_ref).mean()
                    actor_opt.zero_grad()
                    loss_pi.backward()
                    actor_opt.step()
                    actor_loss = loss_pi.item()
                    with torch.no_grad():
                        for net, tgt in ((actor, actor_target), (critic, critic_target)):
                            for p_, tp in zip(net.parameters(), tgt.parameters(), strict=True):
                                tp.mul_(1.0 - preset.tau).add_(preset.tau * p_)
        episodes_done += preset.num_envs
        bar.update(preset.num_envs)
        if episodes_done >= next_eval or rnd == rounds - 1:
            next_eval += preset.eval_every
            evaluate_now(episodes_done)
        if time_budget is not None and time.perf_counter() - start > time_budget:
            if not history or history[-1].episodes != episodes_done:
                evaluate_now(episodes_done)
            break
    bar.close()
    seconds = time.perf_counter() - start
    info.update({"episodes": episodes_done, "train_seconds": round(seconds, 3), "updates": updates,
                 "eval_cost": best_eval.mean, "eval_episodes": preset.eval_episodes})
    best_actor = make_actor(best_net, obs_mode, preset, params, info)
    return TrainResult(best_actor, best_eval, history, seconds, episodes_done, log_rows)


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
