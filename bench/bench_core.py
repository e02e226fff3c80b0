"""Benchmark of the core: exact solve, Approach 4, Monte-Carlo evaluator.

    .venv/bin/python bench/bench_core.py [--repeats 5] [--out results]

Prints medians over repeats (the machine is shared: medians, not means) and
the ratio against the paper's reported times, and writes the same table to
OUT/bench_core.md (with the command and the load). Not a test: nothing here fails.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from pathlib import Path

from drone_energy.evaluate import draw, simulate
from drone_energy.model import ModelParams
from drone_energy.policies import TablePolicy
from drone_energy.solver import solve_discretized, solve_exact

PAPER_SECONDS = {2.0: 89.2, 1.0: 412.5, 0.5: 1847.3}


def median_time(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--episodes", type=int, default=100_000)
    ap.add_argument("--out", type=Path, default=Path("results"), help="where bench_core.md goes")
    args = ap.parse_args()
    p = ModelParams()
    load = [os.getloadavg()[0]]
    rows: list[tuple[str, float, str]] = []  # (what, median s, against the paper)
    for dx in (0.1, 0.05, 0.02):
        t = median_time(lambda dx=dx: solve_exact(p, dx=dx, miss_levels=0), args.repeats)
        rows.append((f"exact DP dx={dx:g} (nominal table only)", t, ""))
    t = median_time(lambda: solve_exact(p, dx=0.05), args.repeats)
    rows.append(("exact DP dx=0.05 + 6 inflated-variance columns", t, ""))
    for cell in (2.0, 1.0, 0.5):
        t = median_time(lambda cell=cell: solve_discretized(p, cell), args.repeats)
        rows.append((f"Approach 4 D={cell:g}", t, f"paper {PAPER_SECONDS[cell]:,} s: {PAPER_SECONDS[cell] / t:,.0f}x faster"))
    pol = TablePolicy.from_solution(solve_exact(p))
    t_draw = median_time(lambda: draw(p, args.episodes, 0), args.repeats)
    d = draw(p, args.episodes, 0)
    t_sim = median_time(lambda: simulate(p, pol, d), args.repeats)
    rows.append((f"evaluator: draws, {args.episodes:,} episodes x {p.horizon}", t_draw, ""))
    rows.append((f"evaluator: simulate {args.episodes:,} episodes (table)", t_sim, ""))
    rows.append(("evaluator: total", t_draw + t_sim,
                 f"{args.episodes * p.horizon / (t_draw + t_sim) / 1e6:.1f} M episode-steps/s"))
    load.append(os.getloadavg()[0])
    print(f"median of {args.repeats} runs; default model (hash {p.hash()})\n")
    print(f"{'what':<48} {'median s':>10}   vs paper")
    for what, t, note in rows:
        print(f"{what:<48} {t:>10.4f}   {note}")
    table = ["| what | median s | against the paper |", "|---|---|---|"] + [f"| {w} | {t:.4f} | {n} |" for w, t, n in rows]
    (args.out / "bench_core.md").write_text(f"""# Core benchmark: solver and evaluator times

Made by `bench/bench_core.py --repeats {args.repeats} --episodes {args.episodes}`: medians of {args.repeats}
runs, default model (hash `{p.hash()}`), on this 2-core machine shared with other jobs (1-minute load
average {min(load):.1f}-{max(load):.1f}). The paper's times are its Table 2's.

{chr(10).join(table)}
""")
    print(f"wrote {args.out / 'bench_core.md'}")


if __name__ == "__main__":
    main()
