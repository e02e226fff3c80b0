"""Plot the DDPG benchmarks: results/bench_ddpg.json and results/peer_sb3.json -> results/ddpg_benchmarks.png.

    .venv/bin/python bench/plot_ddpg_benchmarks.py [--results results]

Left: seconds of training until the 1 % band (100,000 common-random-number episodes
against the exact DP) per seed, for `mean_time` and `mean`; a seed that never got
there is drawn at the budget as an x. Right: the gap to the exact DP after the same
wall-clock budget, ours against Stable-Baselines3 DDPG and TD3, per seed (log scale).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--results", default="results", type=Path)
    args = ap.parse_args()
    band = json.loads((args.results / "bench_ddpg.json").read_text())
    peers = json.loads((args.results / "peer_sb3.json").read_text())

    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4.2))
    budget = band["budget_s"]
    handles: list = []
    for k, obs in enumerate(("mean_time", "mean")):
        runs = [r for r in band["runs"] if r["obs"] == obs]
        for r in runs:
            x = r["seed"] + (k - 0.5) * 0.25
            if r["reached"]:
                left.bar(x, r["reached"]["seconds"], width=0.25, color=f"C{k}")
            else:
                left.plot(x, budget, "x", color=f"C{k}", markersize=10, mew=2)
        handles.append(Patch(color=f"C{k}", label=f"{obs}: {sum(bool(r['reached']) for r in runs)}/{len(runs)} seeds"))
    handles.append(left.axhline(budget, color="k", ls="--", lw=1, label=f"goal: {budget:g} s"))
    left.set(xlabel="seed", ylabel="training seconds until the 1 % band", title="time to the 1 % band (x: never)")
    left.legend(handles=handles, fontsize=8)
    left.set_xticks(sorted({r["seed"] for r in band["runs"]}))

    algos = ("ours", "DDPG", "TD3")
    seeds = sorted({r["seed"] for r in peers["runs"]})
    for k, algo in enumerate(algos):
        gaps = {r["seed"]: r["gap_percent"] for r in peers["runs"] if r["algo"] == algo}
        label = algo if algo == "ours" else f"SB3 {algo}"
        right.bar([s + (k - 1) * 0.27 for s in seeds], [gaps.get(s, float("nan")) for s in seeds], width=0.27,
                  color=f"C{k + 2}", label=label)
    right.axhline(1.0, color="k", ls="--", lw=1, label="1 % band")
    right.set_yscale("log")
    right.set(xlabel="seed", ylabel="gap to the exact DP (%)", title=f"same wall-clock budget ({budget:g} s)")
    right.set_xticks(seeds)
    right.legend(fontsize=8)
    fig.tight_layout()
    out = args.results / "ddpg_benchmarks.png"
    fig.savefig(out, dpi=120)
    print(f"written {out}")


if __name__ == "__main__":
    main()
