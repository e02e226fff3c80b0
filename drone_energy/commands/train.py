"""`drone-energy train`: DDPG actor -> artifact directory, training log (CSV), learning curve (PNG)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from drone_energy.actor_runtime import OBS_MODES
from drone_energy.commands.common import add_config_option, load
from drone_energy.errors import ConfigError

LOG = "training_log.csv"
CURVE = "learning_curve.png"


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("train", help="train a DDPG actor (artifact for --policy actor:DIR)")
    p.add_argument("--obs", required=True, choices=OBS_MODES, help="observation mode")
    p.add_argument("--preset", default="fast", help="paper or fast (default fast)")
    p.add_argument("--episodes", type=int, help="training episodes (default: the preset's)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--time-budget", type=float, metavar="S", help="stop after S seconds of training")
    p.add_argument("--risk-budget", type=float, metavar="K",
                   help="primal-dual training under E[critical events per mission] <= K (docs/guide/safety.md)")
    p.add_argument("--threads", type=int, help="torch threads (default: the preset's, 1)")
    p.add_argument("--out", metavar="DIR", help="artifact directory (default runs/OBS-PRESET)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--seed-from-bag", nargs="+", metavar="BAG",
                   help="preload the replay buffer with the drone missions recorded in these bags")
    add_config_option(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    # torch is imported here, not at CLI start, so that other commands stay light.
    from drone_energy.learn.ddpg import PRESETS, preset_with, train, write_log
    from drone_energy.learn.export import export_actor

    params, options = load(args)
    if args.preset not in PRESETS:
        raise ConfigError(f"--preset {args.preset!r}: expected one of {', '.join(PRESETS)}")
    if args.episodes is not None and args.episodes < 1:
        raise ConfigError(f"--episodes must be >= 1 (got {args.episodes})")
    if args.threads is not None and args.threads < 1:
        raise ConfigError(f"--threads must be >= 1 (got {args.threads})")
    if args.risk_budget is not None and not args.risk_budget >= 0:
        raise ConfigError(f"--risk-budget must be >= 0 (got {args.risk_budget})")
    preset = preset_with(args.preset, episodes=args.episodes, threads=args.threads, risk_budget=args.risk_budget)
    out = Path(args.out or f"runs/{args.obs}-{args.preset}")
    seed_episodes, extra = None, {"preset_name": args.preset}
    if args.seed_from_bag:
        from drone_energy.learn.bag_seed import describe, seeding_from_bags

        seeding = seeding_from_bags(args.seed_from_bag, params, args.obs, preset.mapping)
        print(describe(seeding), file=sys.stderr)
        seed_episodes = seeding.episodes
        extra["training_seed_bags"] = {"bags": list(args.seed_from_bag), "missions": seeding.used,
                                       "skipped": seeding.skipped}
    result = train(params, args.obs, preset, seed=args.seed, time_budget=args.time_budget,
                   progress=not args.no_progress, seed_episodes=seed_episodes)
    export_actor(result.actor, out, extra=extra)
    write_log(out / LOG, result.log_rows)
    optimum = _optimum_on_eval_draws(params, options, preset, args.seed)
    plot_curve(out / CURVE, result.log_rows, optimum, f"DDPG {args.obs} ({args.preset}), seed {args.seed}")
    summary = {"out": str(out), "obs": args.obs, "preset": args.preset, "episodes": result.episodes,
               "train_seconds": round(result.train_seconds, 2), "eval_cost": round(result.best.mean, 4),
               "eval_se": round(result.best.stderr, 4), "dp_on_eval_draws": round(optimum, 4),
               "gap_percent": round(100 * (result.best.mean - optimum) / optimum, 3),
               "seeded_transitions": result.actor.manifest["training"]["seeded_transitions"]}
    print(json.dumps(summary))
    return 0


def _optimum_on_eval_draws(params, options, preset, seed: int) -> float:
    """The exact DP's cost on the evaluation draws the trainer used (a line on the curve)."""
    from drone_energy.evaluate import evaluate
    from drone_energy.learn.ddpg import eval_draws_for
    from drone_energy.policies import TablePolicy
    from drone_energy.solver import solve_exact

    table = TablePolicy.from_solution(solve_exact(params, **options))
    return evaluate(params, table, draws=eval_draws_for(params, preset, seed)).mean


def plot_curve(path: Path, rows: list[dict], optimum: float, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ep = [r["episodes"] for r in rows]
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(ep, [r["eval_cost"] for r in rows], "o-", ms=3, label="greedy actor (eval draws)")
    ax.plot(ep, [r["best_cost"] for r in rows], "-", label="best so far")
    ax.axhline(optimum, color="k", ls="--", lw=1, label=f"exact DP on the same draws ({optimum:.2f})")
    ax.axhspan(optimum, optimum * 1.01, color="g", alpha=0.15, label="within 1% of the optimum")
    costs = [r["eval_cost"] for r in rows]
    ax.set_ylim(optimum * 0.98, min(max(costs), optimum * 1.6) + 1)
    ax.set_xlabel("training episodes")
    ax.set_ylabel("mean discounted cost")
    ax.set_title(title)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
