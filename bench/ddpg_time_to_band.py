"""Wall time for DDPG to reach within 1% of the exact optimum, and actor decision time.

For each observation mode and seed: train with a wall-clock budget; each time
the trainer's best checkpoint changes, score it on 100,000 episodes (common
random numbers, paired with the exact DP on the same draws); the first
checkpoint whose gap is under 1% gives the time to band (training wall time
at that checkpoint, periodic in-training evaluation included, the 100k-episode
judging excluded). Then the numpy actor's decision time per call (one drone)
and per batch of 50 drones. (Stable-Baselines3 DDPG/TD3 for the same wall time:
bench/peer_sb3.py.) The 1-minute load average is printed beside every run.

    nice -n 10 .venv/bin/python bench/ddpg_time_to_band.py [--modes mean_time,mean] [--seeds 0,1,2,3,4]
        [--budget 60] [--episodes 100000] [--preset fast] [--out results/bench_ddpg.json]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import timeit
from pathlib import Path

import numpy as np

from drone_energy.actor_runtime import ActorPolicy, load_actor
from drone_energy.config import share_dir
from drone_energy.evaluate import compare, draw, evaluate
from drone_energy.learn.ddpg import make_actor, preset_with, train
from drone_energy.model import ModelParams
from drone_energy.policies import TablePolicy
from drone_energy.solver import solve_exact

BAND = 0.01


def judge(p, net, obs_mode, preset, draws, dp_eval):
    ev = evaluate(p, ActorPolicy(make_actor(net, obs_mode, preset, p)), draws=draws)
    pair = compare(ev, dp_eval)
    return ev, pair.diff_mean / dp_eval.mean, pair.diff_stderr / dp_eval.mean


def time_to_band(p, obs_mode, preset, seed, budget, draws, dp_eval) -> dict:
    points = []
    result = train(p, obs_mode, preset, seed=seed, time_budget=budget, on_eval=points.append, progress=False)
    reached, last_net, final_gap = None, None, None
    for pt in points:
        if pt.network is last_net:
            continue  # best checkpoint unchanged since the last point
        last_net = pt.network
        _, gap, gap_se = judge(p, pt.network, obs_mode, preset, draws, dp_eval)
        final_gap = (gap, gap_se)
        if gap < BAND:
            reached = {"seconds": pt.wall_seconds, "episodes": pt.episodes, "gap_percent": 100 * gap}
            break
    if reached is None and result.actor.net is not last_net:
        _, gap, gap_se = judge(p, result.actor.net, obs_mode, preset, draws, dp_eval)
        final_gap = (gap, gap_se)
    return {"obs": obs_mode, "seed": seed, "budget_s": budget, "trained_s": round(result.train_seconds, 1),
            "episodes": result.episodes, "reached": reached,
            "gap_percent_at_stop": round(100 * final_gap[0], 3), "gap_se_percent": round(100 * final_gap[1], 3)}


def decision_times(p: ModelParams, directory: Path) -> dict:
    """Median microseconds: act_one (one drone's floats, the onboard path), act on 0-d arrays, act on 50."""
    policy = ActorPolicy(load_actor(directory, expect=p))
    m50, v50 = np.linspace(10, 60, 50), np.full(50, 1.56)
    m0, v0 = np.array(30.0), np.array(1.56)
    calls = {
        "per_call_us": lambda: policy.act_one(7, 30.0, 1.56, 30.0),
        "per_call_0d_array_us": lambda: policy.act(7, m0, v0, m0),
        "per_batch50_us": lambda: policy.act(7, m50, v50, m50),
    }
    out = {}
    for name, call in calls.items():
        runs = timeit.repeat(call, number=2000, repeat=9)
        out[name] = round(statistics.median(runs) / 2000 * 1e6, 2)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--modes", default="mean_time,mean")
    ap.add_argument("--seeds", default="0,1,2,3,4")
    ap.add_argument("--budget", type=float, default=60.0, help="training wall-clock budget per run, s")
    ap.add_argument("--episodes", type=int, default=100_000, help="judging episodes")
    ap.add_argument("--preset", default="fast")
    ap.add_argument("--out", default="results/bench_ddpg.json")
    ap.add_argument("--decision-only", action="store_true", help="only the actor decision times")
    args = ap.parse_args()
    p = ModelParams()
    shipped = share_dir() / "config" / "policies" / "ddpg-mean_time"
    if args.decision_only:
        print(json.dumps(decision_times(p, shipped)))
        return 0
    draws = draw(p, args.episodes, seed=777)
    dp_eval = evaluate(p, TablePolicy.from_solution(solve_exact(p), "exact DP"), draws=draws)
    print(f"exact DP on {args.episodes} episodes: {dp_eval.mean:.3f} +/- {dp_eval.stderr:.3f}; band: < {100 * BAND:g}% gap")
    preset = preset_with(args.preset)
    runs = []
    for mode in args.modes.split(","):
        for seed in (int(s) for s in args.seeds.split(",")):
            load = os.getloadavg()[0]
            r = time_to_band(p, mode, preset, seed, args.budget, draws, dp_eval)
            r["load_before"], r["load_after"] = round(load, 2), round(os.getloadavg()[0], 2)
            runs.append(r)
            got = f"{r['reached']['seconds']:.1f} s ({r['reached']['episodes']} ep)" if r["reached"] else "not reached"
            print(f"  {mode:<10} seed {seed}: band {got}; gap at stop {r['gap_percent_at_stop']:.2f}% "
                  f"({r['episodes']} ep in {r['trained_s']} s); load {r['load_before']} -> {r['load_after']}", flush=True)
    summary = {}
    for mode in args.modes.split(","):
        rs = [r for r in runs if r["obs"] == mode]
        times = [r["reached"]["seconds"] if r["reached"] else float("inf") for r in rs]
        summary[mode] = {"median_seconds_to_band": statistics.median(times), "reached": int(sum(np.isfinite(times))),
                         "seconds_to_band": [t if np.isfinite(t) else None for t in times],
                         "runs": len(rs), "paper_seconds": 1238.5 if mode == "mean" else None}
        med = summary[mode]["median_seconds_to_band"]
        print(f"{mode:<10} median time to band {med:.1f} s ({summary[mode]['reached']}/{len(rs)} runs reached it)"
              + (f"; paper's DDPG belief means 1238.5 s, ratio {1238.5 / med:.0f}x" if np.isfinite(med) else ""))
    decision = decision_times(p, shipped) if shipped.is_dir() else {}
    if decision:
        print(f"numpy actor decision time: {decision['per_call_us']:.1f} us per call (act_one; "
              f"{decision['per_call_0d_array_us']:.1f} us through act on 0-d arrays), "
              f"{decision['per_batch50_us']:.1f} us per batch of 50 ({decision['per_batch50_us'] / 50:.2f} us per drone)")
    for v in summary.values():  # strict JSON: no Infinity
        if not np.isfinite(v["median_seconds_to_band"]):
            v["median_seconds_to_band"] = None
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps({"runs": runs, "summary": summary, "decision": decision, "budget_s": args.budget,
                                          "judging_episodes": args.episodes, "dp_cost": dp_eval.mean}, indent=1))
    print(f"written {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
