"""Accuracy of `drone_energy.fit` on simulated missions with known parameters.

    .venv/bin/python bench/bench_fit.py [--missions 100] [--drones 50] [--steps 50]

Each mission: `drones` drones x `steps` steps under the optimal table of the
true (default) model, fitted by maximum likelihood. Prints, per parameter,
the median absolute relative error, the empirical sd of the estimates, the
median reported standard error (they should agree: the SEs are honest), the
coverage of the +/- 1.96 SE interval, and the share of missions within the
issue's tolerances (Dbar 2 %, sigma_D and sigma_eta 15 %). Then the cost of
the fitted config (its filter and its table) on the true model against the
true optimum, on common random numbers, for the first few missions.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
from tqdm import tqdm

from drone_energy import evaluate, fit
from drone_energy.model import ModelParams
from drone_energy.policies import TablePolicy
from drone_energy.solver import solve_exact

TOL = {"mean_consumption": 0.02, "sd_consumption": 0.15, "sd_observation": 0.15}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--missions", type=int, default=100)
    ap.add_argument("--drones", type=int, default=50)
    ap.add_argument("--steps", type=int, default=50)
    ap.add_argument("--cost-missions", type=int, default=10, help="missions whose fitted policy is evaluated")
    ap.add_argument("--episodes", type=int, default=20000)
    args = ap.parse_args()
    true = ModelParams()
    opt = TablePolicy.from_solution(solve_exact(true))
    want = {f: getattr(true, f) for f, _ in fit.FIELDS}
    est: dict[str, list[float]] = {f: [] for f in want}
    se: dict[str, list[float]] = {f: [] for f in want}
    seconds, gaps = [], []
    test = evaluate.draw(true, args.episodes, seed=10**6)
    best = evaluate.evaluate(true, opt, draws=test)
    for m in tqdm(range(args.missions), desc="missions"):
        _, _, tr = evaluate.simulate(true, opt, evaluate.draw(true, args.drones, seed=m, steps=args.steps), keep=True)
        start = time.perf_counter()
        f = fit.fit(tr.reading, tr.action)
        seconds.append(time.perf_counter() - start)
        for k in want:
            est[k].append(f.estimates[k])
            se[k].append(f.stderr[k])
        if m < args.cost_missions:
            fitted = TablePolicy.from_solution(solve_exact(f.params))
            got = evaluate.evaluate(true, fitted, draws=test, filter_params=f.params)
            gaps.append(evaluate.compare(got, best).diff_mean / best.mean)
    print(f"\n{args.missions} missions of {args.drones} drones x {args.steps} steps; "
          f"fit median {statistics.median(seconds):.2f} s")
    print(f"{'parameter':<18} {'true':>6} {'med |rel err|':>14} {'emp. sd':>8} {'med SE':>8} "
          f"{'95% cover':>10} {'within tol':>11}")
    for (k, sym), v in zip(fit.FIELDS, want.values(), strict=True):
        e, s = np.array(est[k]), np.array(se[k])
        rel = np.abs(e / v - 1)
        cover = np.mean(np.abs(e - v) <= 1.96 * s)
        tol = f"{np.mean(rel <= TOL[k]):.0%} ({TOL[k]:.0%})" if k in TOL else "-"
        print(f"{sym:<18} {v:>6.2f} {np.median(rel):>13.2%} {e.std(ddof=1):>8.4f} {np.median(s):>8.4f} {cover:>10.0%} {tol:>11}")
    g = np.array(gaps)
    print(f"\nfitted config vs true optimum ({best.mean:.3f}), {args.episodes} common episodes, {g.size} missions:")
    print(f"  relative cost gap median {np.median(g):+.3%}, worst {g.max():+.3%} (issue tolerance 0.5 %)")


if __name__ == "__main__":
    main()
