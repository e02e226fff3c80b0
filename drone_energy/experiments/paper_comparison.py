"""`drone-energy experiment paper-comparison`: the paper's discretization rows beside ours.

Writes results/paper_comparison.md, .csv and .png. Every policy is evaluated on
the same 3000 episodes (common random numbers), and each row also reports the
paired gap to the exact fine DP.
"""

from __future__ import annotations

import argparse
import csv
import math
from pathlib import Path

import numpy as np

from drone_energy.commands.common import add_config_option, load
from drone_energy.evaluate import Evaluation, compare, draw, evaluate
from drone_energy.policies import FailsafePolicy, TablePolicy
from drone_energy.solver import Solution, solve_discretized, solve_exact

#: The paper's Table 2, its discretization rows.
PAPER_ROWS = {
    2.0: {"time": 89.2, "cost": 245.8, "se": 3.2, "critical": 28},
    1.0: {"time": 412.5, "cost": 238.4, "se": 2.9, "critical": 22},
    0.5: {"time": 1847.3, "cost": 235.1, "se": 2.8, "critical": 18},
}
PAPER_THRESHOLDS = {0: (28, 85), 25: (35, 78), 45: (42, 72)}
SHOW_STEPS = (0, 25, 45)


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("paper-comparison", help="discretization baseline vs exact DP vs the paper (results/paper_comparison.md)")
    add_config_option(p)
    p.add_argument("--episodes", type=int, default=3000)
    p.add_argument("--seed", type=int, default=2024)
    p.add_argument("--out", default="results", help="output directory (default results/)")
    p.set_defaults(func=run)


def _thr(sol: Solution | TablePolicy, t: int) -> str:
    if t >= sol.s.shape[0]:
        return "-"
    s = sol.s[t, 0]
    return f"({'never' if not math.isfinite(s) else f'{s:.2f}'}, {sol.S[t, 0]:.2f})"


def paper_threshold_policy(params) -> TablePolicy:
    """The paper's reported (s_t, S_t) at t = 0, 25, 45, interpolated linearly in t (held beyond)."""
    t = np.arange(params.horizon)
    known = sorted(PAPER_THRESHOLDS)
    s = np.interp(t, known, [PAPER_THRESHOLDS[k][0] for k in known])
    S = np.interp(t, known, [PAPER_THRESHOLDS[k][1] for k in known])
    return TablePolicy(s[:, None], S[:, None], np.zeros((params.horizon, 1)), params, name="paper thresholds")


def solved_baselines(params, options, draws) -> tuple[Solution, Evaluation, list]:
    """The exact DP and the paper's discretizations, evaluated on `draws` (shared with table2).

    Returns (exact, its evaluation, [(name, solution, evaluation, paper row), ...]).
    """
    exact = solve_exact(params, **options)
    exact_eval = evaluate(params, TablePolicy.from_solution(exact, "exact DP"), draws=draws)
    rows = []
    for cell in (2.0, 1.0, 0.5):
        sol = solve_discretized(params, cell)
        ev = evaluate(params, TablePolicy.from_solution(sol, f"discretized D={cell:g}"), draws=draws)
        rows.append((f"Discretization D={cell:g}", sol, ev, PAPER_ROWS.get(cell)))
    return exact, exact_eval, rows


def run(args: argparse.Namespace) -> int:
    params, options = load(args)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    draws = draw(params, args.episodes, args.seed)
    exact, exact_eval, rows = solved_baselines(params, options, draws)
    rows.append((f"Exact DP dx={options.get('dx', 0.05):g} (ours)", exact, exact_eval, None))
    paper_policy = paper_threshold_policy(params)
    rows.append(("Paper's (s_t,S_t) in the stated model", paper_policy, evaluate(params, paper_policy, draws=draws), None))
    fs = evaluate(params, FailsafePolicy(30.0), draws=draws)

    fields = ["approach", "paper_time_s", "paper_cost", "paper_se", "paper_critical", "solve_time_s", "model_value",
              "test_cost", "se", "gap_to_exact", "gap_se", "failures", "critical_events", "episodes_with_failure",
              "undiscounted_cost"] + [f"sS_t{t}" for t in SHOW_STEPS]
    table = []
    for name, sol, ev, paper in rows:
        pair = compare(ev, exact_eval)
        table.append({
            "approach": name,
            "paper_time_s": paper["time"] if paper else "",
            "paper_cost": paper["cost"] if paper else "",
            "paper_se": paper["se"] if paper else "",
            "paper_critical": paper["critical"] if paper else "",
            "solve_time_s": round(sol.solve_seconds, 4) if isinstance(sol, Solution) else "",
            "model_value": round(sol.value, 3) if isinstance(sol, Solution) else "",
            "test_cost": round(ev.mean, 3),
            "se": round(ev.stderr, 3),
            "gap_to_exact": round(pair.diff_mean, 3),
            "gap_se": round(pair.diff_stderr, 3),
            "failures": ev.failures,
            "critical_events": ev.critical_events,
            "episodes_with_failure": ev.episodes_with_failure,
            "undiscounted_cost": round(ev.undiscounted_mean, 2),
            **{f"sS_t{t}": _thr(sol, t) for t in SHOW_STEPS},
        })
    with open(out / "paper_comparison.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields)
        w.writeheader()
        w.writerows(table)
    _plot(exact, rows, out / "paper_comparison.png")
    (out / "paper_comparison.md").write_text(_markdown(args, params, table, exact, exact_eval, fs))
    print((out / "paper_comparison.md").read_text())
    return 0


def _plot(exact: Solution, rows, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.arange(exact.s.shape[0])
    fig, ax = plt.subplots(figsize=(8, 4.5))
    ax.plot(t, exact.s[:, 0], "b-", label="s_t exact DP")
    ax.plot(t, exact.S[:, 0], "b--", label="S_t exact DP")
    for name, sol, _, _ in rows[:3]:
        ax.step(t, sol.s[:, 0], where="mid", alpha=0.5, label=f"s_t {name}")
    pt = list(PAPER_THRESHOLDS)
    ax.plot(pt, [PAPER_THRESHOLDS[k][0] for k in pt], "rv", ms=9, label="s_t paper")
    ax.plot(pt, [PAPER_THRESHOLDS[k][1] for k in pt], "r^", ms=9, label="S_t paper")
    ax.axhline(exact.params.x_safe, color="gray", lw=0.8, ls=":", label="x_safe")
    ax.set_xlabel("step t")
    ax.set_ylabel("belief mean (%)")
    ax.set_title("(s_t, S_t): exact DP, discretization baseline, and the paper's reported values")
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _markdown(args, params, table, exact, exact_eval, fs) -> str:
    head = ("| approach | paper time (s) | paper cost | paper SE | paper critical | our solve time (s) | model value "
            "| test cost | SE | gap to exact (paired SE) | failures | critical events | ep. with failure "
            "| undiscounted cost | (s,S) t=0 | t=25 | t=45 |")
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for r in table:
        lines.append(
            f"| {r['approach']} | {r['paper_time_s']} | {r['paper_cost']} | {r['paper_se']} | {r['paper_critical']} "
            f"| {r['solve_time_s']} | {r['model_value']} | {r['test_cost']} | {r['se']} "
            f"| {r['gap_to_exact']} ({r['gap_se']}) | {r['failures']} | {r['critical_events']} "
            f"| {r['episodes_with_failure']} | {r['undiscounted_cost']} | {r['sS_t0']} | {r['sS_t25']} | {r['sS_t45']} |")
    pt = ", ".join(f"t={k}: {v}" for k, v in PAPER_THRESHOLDS.items())
    crit_per_ep = exact_eval.critical_events / exact_eval.episodes
    return f"""# The paper's discretization rows beside ours

Made by `drone-energy experiment paper-comparison --episodes {args.episodes} --seed {args.seed}`
(model hash `{params.hash()}`, the defaults of docs/concepts/model.md). Test cost: mean
discounted cost over {args.episodes} episodes of the true POMDP (Kalman filter in the
loop, floor at 0), every row on the same draws; "gap to exact" is the paired
difference to the exact fine DP on those draws. Paper rows are the paper's Table 2.

{chr(10).join(lines)}

Autopilot-style failsafe (charge to full when the reading drops below 30 %), same draws:
{fs.mean:.2f} +/- {fs.stderr:.2f}, {fs.critical_events} critical events, {fs.failures} failures.

Paper's thresholds: {pt}. Ours (exact DP): t=0 {_thr(exact, 0)}, t=25 {_thr(exact, 25)}, t=45 {_thr(exact, 45)}.

![thresholds](paper_comparison.png)

## What we find

* **The optimum of the stated model is E V_0 = {exact.value:.2f}, not about 235.** The
  exact DP value and its own Monte-Carlo evaluation agree ({exact_eval.mean:.2f} +/-
  {exact_eval.stderr:.2f}), and the finest discretization converges to the same number.
  The paper's 235-246 cannot be the discounted cost of any sensible policy for these
  parameters. The *undiscounted* 50-step cost of the optimal policy is
  {exact_eval.undiscounted_mean:.1f}, the same order as the paper's figures, so the paper
  may have reported undiscounted sums; we cannot confirm it from the text.
* **The thresholds are about (23, 36), not (28, 85) -> (42, 72).** The paper's own
  thresholds (interpolated between t = 0, 25, 45) cost {table[-1]['test_cost']} in the stated
  model, {table[-1]['gap_to_exact']} above the optimum on the same draws. With these costs,
  charging to 85 pays beta_h = 0.1 per % per step to carry charge that is not needed
  for many steps, while K = 5 per landing is cheap. The optimal S_t is nearly flat
  over the mission and drops only in the last steps; s_t does not rise towards the end.
* **h rewards flying just below x_safe.** h jumps *up* from 0 to beta_h * x_safe = 2 at
  x_safe, so a level slightly under 20 % costs less than one slightly over it. The optimal
  policy therefore sits near the safe level on purpose: about {crit_per_ep:.1f} critical
  events per episode ({exact_eval.critical_events} in {exact_eval.episodes} episodes), against the paper's
  18-28 in 3000 episodes. Failures (level below 0) are {exact_eval.failures}. A user who wants
  few critical events must raise beta_c or add a jump below x_safe; the code keeps the
  paper's h as written.
* **Solve time.** The discretization at D = 0.5 takes well under a second here
  against the paper's 1,847 s; the exact fine DP (dx = {exact.info['dx']:g}) takes
  {exact.solve_seconds:.2f} s including the inflated-variance columns.
"""
