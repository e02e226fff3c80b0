"""Our DDPG beside Stable-Baselines3 DDPG and TD3, for the same wall-clock training budget.

Optional dependency (`pip install -e .[peers]`, not in CI). Each learner trains on the
same problem for `--budget` seconds of wall time, one torch thread each:

* ours: `learn.ddpg.train` with the `fast` preset (BatchEnv, 64 episodes in lockstep);
* SB3 DDPG and TD3 (default hyper-parameters except those below) on our gymnasium env
  `drone_energy/DroneBattery-v0` (`mean_time` observation, the `threshold` action mapping
  of our fast preset), one env, reward scaled by 1/10 like ours, gamma = alpha = 0.95,
  actor and critic 64-64, Gaussian action noise sd 0.05 (5 % points, our noise_start).

Every learner keeps its best checkpoint the same way: every `--eval-every` episodes its
greedy policy is scored by our evaluator on the same 4,000 fixed evaluation draws, the
best one is kept (evaluation time counts in the budget for all). The kept policies are
then judged on 100,000 episodes paired with the exact DP on the same draws (common random
numbers), and the gaps printed side by side, per seed, with medians.

    nice -n 10 .venv/bin/python bench/peer_sb3.py [--seeds 0,1,2] [--budget 60] [--out results/peer_sb3.json]
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from drone_energy.actor_runtime import ActorPolicy, charge_from_output, observe
from drone_energy.evaluate import compare, draw, evaluate
from drone_energy.learn.ddpg import eval_draws_for, preset_with, train
from drone_energy.model import ModelParams
from drone_energy.policies import TablePolicy
from drone_energy.solver import solve_exact

OBS, MAPPING = "mean_time", "threshold"


class SB3Policy:
    """An SB3 model as our `Policy` (vectorized: one predict call for the whole batch)."""

    def __init__(self, model, p: ModelParams, name: str) -> None:
        self.model, self.p, self.name = model, p, name

    def act(self, t, mean, var, reading=None):
        obs = observe(OBS, self.p, t, mean, var).astype(np.float32)
        u, _ = self.model.predict(obs, deterministic=True)
        return charge_from_output(MAPPING, np.asarray(mean, dtype=float), u)


def train_sb3(p: ModelParams, algo: str, seed: int, budget: float, eval_every: int) -> dict:
    import gymnasium as gym
    import stable_baselines3 as sb3
    import torch
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.noise import NormalActionNoise

    from drone_energy.learn.env import DroneBatteryEnv

    torch.set_num_threads(1)
    eval_draws = eval_draws_for(p, preset_with("fast"), seed)
    env = gym.wrappers.TransformReward(DroneBatteryEnv(OBS, MAPPING, p), lambda r: r / 10.0)
    k = env.action_space.shape[0]
    model = getattr(sb3, algo)("MlpPolicy", env, action_noise=NormalActionNoise(np.zeros(k), 0.05 * np.ones(k)),
                               seed=seed, verbose=0, gamma=p.discount, device="cpu",
                               policy_kwargs={"net_arch": [64, 64]})
    state = {"best": None, "best_cost": float("inf"), "evals": 0}

    class Budget(BaseCallback):
        def _on_training_start(self) -> None:
            self.start = time.perf_counter()

        def _on_step(self) -> bool:
            if self.num_timesteps % (eval_every * p.horizon) == 0:
                ev = evaluate(p, SB3Policy(self.model, p, algo), draws=eval_draws)
                state["evals"] += 1
                if ev.mean < state["best_cost"]:
                    state["best"], state["best_cost"] = copy.deepcopy(self.model.policy.state_dict()), ev.mean
            return time.perf_counter() - self.start < budget

    start = time.perf_counter()
    model.learn(total_timesteps=10**9, callback=Budget())
    seconds = time.perf_counter() - start
    final = evaluate(p, SB3Policy(model, p, algo), draws=eval_draws)
    if final.mean < state["best_cost"] or state["best"] is None:
        state["best_cost"] = final.mean
    else:
        model.policy.load_state_dict(state["best"])
    return {"model": model, "seconds": seconds, "episodes": model.num_timesteps // p.horizon}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--budget", type=float, default=60.0, help="training wall-clock budget per learner and seed, s")
    ap.add_argument("--episodes", type=int, default=100_000, help="judging episodes")
    ap.add_argument("--eval-every", type=int, default=50, help="SB3: episodes between evaluations")
    ap.add_argument("--algos", default="ours,DDPG,TD3")
    ap.add_argument("--out", default="results/peer_sb3.json")
    args = ap.parse_args()
    try:
        import stable_baselines3
    except ImportError:
        print("stable-baselines3 is not installed: pip install -e .[peers]", file=sys.stderr)
        return 2
    p = ModelParams()
    draws = draw(p, args.episodes, seed=777)
    dp = evaluate(p, TablePolicy.from_solution(solve_exact(p), "exact DP"), draws=draws)
    print(f"stable-baselines3 {stable_baselines3.__version__}; load average {os.getloadavg()[0]:.2f}; exact DP on "
          f"{args.episodes} episodes: {dp.mean:.3f} +/- {dp.stderr:.3f}; budget {args.budget:g} s per run", flush=True)
    algos = [a.strip() for a in args.algos.split(",")]
    runs = []
    for seed in (int(s) for s in args.seeds.split(",")):
        for algo in algos:
            load = os.getloadavg()[0]
            if algo == "ours":
                r = train(p, OBS, preset_with("fast"), seed=seed, time_budget=args.budget, progress=False)
                policy, seconds, episodes = ActorPolicy(r.actor), r.train_seconds, r.episodes
            else:
                s = train_sb3(p, algo, seed, args.budget, args.eval_every)
                policy, seconds, episodes = SB3Policy(s["model"], p, algo), s["seconds"], s["episodes"]
            pair = compare(evaluate(p, policy, draws=draws), dp)
            runs.append({"algo": algo, "seed": seed, "seconds": round(seconds, 1), "episodes": episodes,
                         "gap_percent": round(100 * pair.diff_mean / dp.mean, 3),
                         "gap_se_percent": round(100 * pair.diff_stderr / dp.mean, 3), "load_before": round(load, 2)})
            r_ = runs[-1]
            print(f"  seed {seed} {algo:<5} {r_['seconds']:6.1f} s {episodes:6d} episodes: gap {r_['gap_percent']:7.2f}% "
                  f"(+/- {r_['gap_se_percent']:.2f}), load {load:.2f}", flush=True)
    print(f"{'learner':<6} | median gap % | every seed")
    summary = {}
    for algo in algos:
        gaps = [r["gap_percent"] for r in runs if r["algo"] == algo]
        summary[algo] = {"median_gap_percent": statistics.median(gaps), "gaps_percent": gaps}
        print(f"{algo:<6} | {statistics.median(gaps):12.2f} | {', '.join(f'{g:.2f}' for g in gaps)}")
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps({"runs": runs, "summary": summary, "budget_s": args.budget,
                                          "dp_cost": dp.mean, "judging_episodes": args.episodes}, indent=1))
    print(f"written {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
