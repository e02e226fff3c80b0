"""Benchmark of the safety solvers (issue 11): constrained vs unconstrained solve, budget search.

    .venv/bin/python bench/bench_safety.py [--repeats 5]

Medians over repeats, all in one run, so the ratios compare like with like on
this shared machine. Targets: a constrained solve at most 2x the
unconstrained one, a budget search at most 20 solves. Not a test.
"""

from __future__ import annotations

import argparse
import time

from bench_core import median_time  # bench/ is the script's directory, first on sys.path

from drone_energy.model import ModelParams
from drone_energy.policies import TablePolicy
from drone_energy.safety import propagate, solve_budget
from drone_energy.solver import solve_exact


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    p = ModelParams()
    print(f"median of {args.repeats} runs; default model (hash {p.hash()}), dx 0.05\n")
    print(f"{'what':<52} {'median s':>9} {'vs unconstrained':>17}")
    for columns in (0, 6):
        base = median_time(lambda c=columns: solve_exact(p, miss_levels=c), args.repeats)
        print(f"{f'unconstrained, {columns} inflated-variance columns':<52} {base:>9.4f}")
        for eps in (0.01, 1e-4):
            t = median_time(lambda c=columns, e=eps: solve_exact(p, miss_levels=c, max_risk=e), args.repeats)
            print(f"{f'--max-risk {eps:g}, {columns} columns':<52} {t:>9.4f} {t / base:>16.2f}x")
        t = median_time(lambda c=columns: solve_exact(p, miss_levels=c, risk_price=10.0), args.repeats)
        print(f"{f'risk price lambda=10, {columns} columns':<52} {t:>9.4f} {t / base:>16.2f}x")
    table = TablePolicy.from_solution(solve_exact(p, miss_levels=0, max_risk=0.01))
    t = median_time(lambda: propagate(p, table), args.repeats)
    print(f"{'exact risk of a table (safety.propagate)':<52} {t:>9.4f}")
    print()
    for k in (1.0, 0.1, 0.01):
        start = time.perf_counter()
        r = solve_budget(p, k, policy_of=TablePolicy.from_solution)
        wall = time.perf_counter() - start
        print(f"--risk-budget {k:g}: {r.solves} solves (target <= 20), {wall:.2f} s, lambda {r.feasible.price:.4g}, "
              f"E critical {r.feasible.critical:.5g}, duality gap {r.summary()['duality_gap']:.2g}")


if __name__ == "__main__":
    main()
