"""Plot and tabulate the DDPG benchmarks: results/bench_ddpg.json and results/peer_sb3.json ->
results/ddpg_benchmarks.png and the two tables of results/ddpg_benchmarks.md.

    .venv/bin/python bench/plot_ddpg_benchmarks.py [--results results]

The tables go between their markers in ddpg_benchmarks.md (BAND_MARKERS, PEER_MARKERS); the prose
around them is the file's own. Nothing is trained: the JSON files are the runs of
bench/ddpg_time_to_band.py and bench/peer_sb3.py.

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

from drone_energy.experiments.scaling import replace_marked  # noqa: E402

BAND_MARKERS = ("<!-- ddpg-band:begin (bench/plot_ddpg_benchmarks.py) -->", "<!-- ddpg-band:end -->")
PEER_MARKERS = ("<!-- ddpg-peers:begin (bench/plot_ddpg_benchmarks.py) -->", "<!-- ddpg-peers:end -->")


def band_table(band: dict) -> str:
    """Time to the 1 % band, one row per (observation, seed) run of bench/ddpg_time_to_band.py."""
    rows = ["| obs | seed | time to band | episodes then | gap then (SE) | whole run | load (before -> after) |",
            "|---|---|---|---|---|---|---|"]
    for r in band["runs"]:
        hit = r["reached"]
        then = (f"**{hit['seconds']:.1f} s** | {hit['episodes']:,} | {hit['gap_percent']:.2f}% ({r['gap_se_percent']:.2f})"
                if hit else f"not reached | | {r['gap_percent_at_stop']:.2f}% at the end ({r['gap_se_percent']:.2f})")
        rows.append(f"| {r['obs']} | {r['seed']} | {then} | {r['episodes']:,} ep in {r['trained_s']:.1f} s "
                    f"| {r['load_before']:.2f} -> {r['load_after']:.2f} |")
    return "\n".join(rows)


def peer_table(peers: dict) -> str:
    """Gap to the exact DP after the same budget: ours, SB3 DDPG, SB3 TD3 per seed (bench/peer_sb3.py)."""
    algos = ("ours", "DDPG", "TD3")
    by = {(r["algo"], r["seed"]): r for r in peers["runs"]}
    rows = ["| seed | ours (fast) | SB3 DDPG | SB3 TD3 | load |", "|---|---|---|---|---|"]
    for seed in sorted({r["seed"] for r in peers["runs"]}):
        cells = [f"{by[a, seed]['gap_percent']:.2f}% ({by[a, seed]['episodes']:,} ep)" for a in algos]
        cells[0] = f"**{cells[0].split(' ', 1)[0]}** {cells[0].split(' ', 1)[1]}"
        rows.append(f"| {seed} | " + " | ".join(cells) + " | "
                    + " / ".join(f"{by[a, seed]['load_before']:.1f}" for a in algos) + " |")
    med = [f"{peers['summary'][a]['median_gap_percent']:.2f}%" for a in algos]
    rows.append(f"| **median** | **{med[0]}** | {med[1]} | {med[2]} | |")
    return "\n".join(rows)


def write_tables(results: Path, band: dict, peers: dict) -> Path:
    md = results / "ddpg_benchmarks.md"
    text = md.read_text()
    for markers, table in ((BAND_MARKERS, band_table(band)), (PEER_MARKERS, peer_table(peers))):
        # replace_marked joins the text after the end marker to it: keep the paragraph break
        text = replace_marked(text, markers, table).replace(f"{markers[1]}\n", f"{markers[1]}\n\n", 1)
    md.write_text(text)
    return md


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
    print(f"written {out} and the tables of {write_tables(args.results, band, peers)}")


if __name__ == "__main__":
    main()
