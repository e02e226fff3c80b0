"""Benchmark of the core: exact solve, Approach 4, Monte-Carlo evaluator.

    .venv/bin/python bench/bench_core.py [--repeats 5]

Prints medians over repeats (the machine is shared: medians, not means) and
the ratio against the paper's reported times. Not a test: nothing here fails.
"""

from __future__ import annotations

import argparse
import statistics
import time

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
    args = ap.parse_args()
    p = ModelParams()
    print(f"median of {args.repeats} runs; default model (hash {p.hash()})\n")
    print(f"{'what':<48} {'median s':>10} {'vs paper':>14}")
    for dx in (0.1, 0.05, 0.02):
        t = median_time(lambda dx=dx: solve_exact(p, dx=dx, miss_levels=0), args.repeats)
        print(f"{f'exact DP dx={dx:g} (nominal table only)':<48} {t:>10.4f}")
    t = median_time(lambda: solve_exact(p, dx=0.05), args.repeats)
    print(f"{'exact DP dx=0.05 + 6 inflated-variance columns':<48} {t:>10.4f}")
    for cell in (2.0, 1.0, 0.5):
        t = median_time(lambda cell=cell: solve_discretized(p, cell), args.repeats)
        ratio = PAPER_SECONDS[cell] / t
        print(f"{f'Approach 4 D={cell:g}':<48} {t:>10.4f} {f'{ratio:,.0f}x faster':>14}")
    pol = TablePolicy.from_solution(solve_exact(p))
    t_draw = median_time(lambda: draw(p, args.episodes, 0), args.repeats)
    d = draw(p, args.episodes, 0)
    t_sim = median_time(lambda: simulate(p, pol, d), args.repeats)
    print(f"{f'evaluator: draws, {args.episodes:,} episodes x {p.horizon}':<48} {t_draw:>10.4f}")
    print(f"{f'evaluator: simulate {args.episodes:,} episodes (table)':<48} {t_sim:>10.4f}")
    print(f"{'evaluator: total':<48} {t_draw + t_sim:>10.4f}")
    print(f"\nthroughput: {args.episodes * p.horizon / (t_draw + t_sim) / 1e6:.1f} M episode-steps/s")


if __name__ == "__main__":
    main()
