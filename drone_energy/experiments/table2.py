"""`drone-energy experiment table2 [--quick]`: the paper's Table 2 beside ours.

The paper's six rows (discretization D = 2, 1, 0.5; DDPG on histories, belief
states, belief means) plus ours (exact fine DP, DDPG on mean and t/T, the
autopilot failsafe), each with its training or solve time and its test cost on
the same episodes (common random numbers), with the paired gap to the exact
optimum. DDPG rows are trained here, with each preset asked for. Writes
results/table2.md, .csv and .png. `--quick` (CI): 640 training episodes per DDPG row, the
`fast` preset only; its DDPG rows are far from converged and say so.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

from drone_energy.commands.common import add_config_option, load
from drone_energy.errors import ConfigError
from drone_energy.evaluate import Evaluation, compare, draw, evaluate
from drone_energy.experiments.paper_comparison import solved_baselines
from drone_energy.policies import FailsafePolicy

#: The paper's Table 2, its DDPG rows.
PAPER_DDPG = {
    "history": {"time": 3421.7, "cost": 236.8, "se": 2.7, "critical": 19},
    "belief": {"time": 1954.8, "cost": 235.9, "se": 2.8, "critical": 19},
    "mean": {"time": 1238.5, "cost": 235.4, "se": 2.7, "critical": 18},
}
DDPG_NAMES = {"history": "DDPG histories", "belief": "DDPG belief states", "mean": "DDPG belief means",
              "mean_time": "DDPG belief mean + t/T (ours)"}
FAILSAFE_PCT = 30.0
#: (markdown header, row key) of the table in table2.md.
COLUMNS = [("approach", "approach"), ("preset", "preset"), ("paper time (s)", "paper_time_s"), ("paper cost", "paper_cost"),
           ("paper SE", "paper_se"), ("paper critical", "paper_critical"), ("our time (s)", "time_s"),
           ("test cost", "test_cost"), ("SE", "se"), ("gap to exact (paired SE)", "gap"), ("gap %", "gap_percent"),
           ("failures", "failures"), ("critical events", "critical_events"), ("ep. with failure", "episodes_with_failure"),
           ("undiscounted cost", "undiscounted_cost"), ("note", "note")]
QUICK_EPISODES = 640  # training episodes per DDPG row in --quick: seeded, so the same on any load


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("table2", help="the paper's Table 2 (discretization, DDPG) beside ours (results/table2.md)")
    add_config_option(p)
    p.add_argument("--quick", action="store_true", help=f"CI run: fast preset only, {QUICK_EPISODES} episodes per DDPG row")
    p.add_argument("--episodes", type=int, default=3000, help="test episodes (default 3000)")
    p.add_argument("--seed", type=int, default=2024, help="seed of the test draws")
    p.add_argument("--train-seed", type=int, default=0)
    p.add_argument("--presets", default="fast,paper", help="DDPG presets to train (default fast,paper)")
    p.add_argument("--budget", type=float, help="training wall-clock budget per DDPG row, s (default: none)")
    p.add_argument("--out", default="results", help="output directory (default results/)")
    p.set_defaults(func=run)


def _row(name, paper, seconds, ev: Evaluation, exact: Evaluation, preset="", note="") -> dict:
    pair = compare(ev, exact)
    return {
        "approach": name, "preset": preset,
        "paper_time_s": paper["time"] if paper else "", "paper_cost": paper["cost"] if paper else "",
        "paper_se": paper["se"] if paper else "", "paper_critical": paper["critical"] if paper else "",
        "time_s": "" if seconds is None else round(seconds, 3),
        "test_cost": round(ev.mean, 3), "se": round(ev.stderr, 3),
        "gap_to_exact": round(pair.diff_mean, 3), "gap_se": round(pair.diff_stderr, 3),
        "gap_percent": round(100 * pair.diff_mean / exact.mean, 2),
        "failures": ev.failures, "critical_events": ev.critical_events,
        "episodes_with_failure": ev.episodes_with_failure, "undiscounted_cost": round(ev.undiscounted_mean, 2),
        "note": note,
    }


def run(args: argparse.Namespace) -> int:
    from drone_energy.actor_runtime import ActorPolicy
    from drone_energy.learn.ddpg import PRESETS, preset_with, train

    params, options = load(args)
    presets = ["fast"] if args.quick else [s.strip() for s in args.presets.split(",") if s.strip()]
    for name in presets:
        if name not in PRESETS:
            raise ConfigError(f"--presets: unknown preset {name!r} (known: {', '.join(PRESETS)})")
    budget = None if args.quick else args.budget
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    draws = draw(params, args.episodes, args.seed)
    exact, exact_eval, baselines = solved_baselines(params, options, draws)
    table = [_row(name, paper, sol.solve_seconds, ev, exact_eval) for name, sol, ev, paper in baselines]
    curves = {}
    for preset_name in presets:
        preset = preset_with(preset_name, episodes=QUICK_EPISODES if args.quick else None)
        for mode in ("history", "belief", "mean", "mean_time"):
            print(f"table2: training DDPG {mode} ({preset_name})", flush=True)
            r = train(params, mode, preset, seed=args.train_seed, time_budget=budget)
            ev = evaluate(params, ActorPolicy(r.actor), draws=draws)
            note = f"{r.episodes} episodes" + (f", stopped at the {budget:g} s budget" if r.episodes < preset.episodes else "")
            table.append(_row(DDPG_NAMES[mode], PAPER_DDPG.get(mode), r.train_seconds, ev, exact_eval, preset_name, note))
            curves[(mode, preset_name)] = [(pt.wall_seconds, pt.best_cost) for pt in r.history]
    table.append(_row(f"Exact DP dx={exact.info['dx']:g} (ours)", None, exact.solve_seconds, exact_eval, exact_eval))
    fs = evaluate(params, FailsafePolicy(FAILSAFE_PCT), draws=draws)
    table.append(_row(f"Autopilot failsafe {FAILSAFE_PCT:g}% (ours)", None, None, fs, exact_eval,
                      note="charge to full when the raw reading < 30%"))

    with open(out / "table2.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(table[0]))
        w.writeheader()
        w.writerows(table)
    _plot(out / "table2.png", table, curves, exact_eval.mean)
    (out / "table2.md").write_text(_markdown(args, params, presets, budget, table, exact, exact_eval))
    print((out / "table2.md").read_text())
    return 0


def _plot(path: Path, table: list[dict], curves: dict, optimum: float) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 4.8))
    names = [f"{r['approach']}" + (f" [{r['preset']}]" if r["preset"] else "") for r in table]
    gaps = [max(r["gap_percent"], 0.01) for r in table]
    colors = ["tab:gray" if r["approach"].startswith("Exact") else "tab:green" if g < 1 else "tab:red"
              for r, g in zip(table, gaps, strict=True)]
    ax1.barh(range(len(table)), gaps, color=colors)
    ax1.set_yticks(range(len(table)), names, fontsize=7)
    ax1.invert_yaxis()
    ax1.set_xscale("log")
    ax1.axvline(1.0, color="k", ls="--", lw=1, label="1% band")
    ax1.set_xlabel("gap to the exact optimum, % (paired, same draws; floor 0.01)")
    ax1.legend(fontsize=8)
    for (mode, preset), pts in curves.items():
        if pts:
            ax2.plot([p[0] for p in pts], [100 * (p[1] / optimum - 1) for p in pts], label=f"{mode} [{preset}]")
    ax2.axhline(1.0, color="k", ls="--", lw=1)
    ax2.set_xscale("symlog", linthresh=1.0)
    ax2.set_yscale("symlog", linthresh=1.0)
    ax2.set_xlabel("training wall time, s")
    ax2.set_ylabel("best eval cost vs optimum, % (eval draws)")
    ax2.set_title("DDPG learning curves", fontsize=9)
    ax2.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _markdown(args, params, presets, budget, table, exact, exact_eval) -> str:
    for r in table:
        r["gap"] = f"{r['gap_to_exact']} ({r['gap_se']})"
    lines = ["| " + " | ".join(h for h, _ in COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    lines += ["| " + " | ".join(str(r[k]) for _, k in COLUMNS) + " |" for r in table]
    cmd = "drone-energy experiment table2" + (" --quick" if args.quick else
                                               f" --presets {','.join(presets)}" + (f" --budget {budget:g}" if budget else ""))
    ddpg = [r for r in table if r["approach"].startswith("DDPG")]

    def find(mode, preset):
        return next((r for r in ddpg if r["approach"] == DDPG_NAMES[mode] and r["preset"] == preset), None)

    accounts = []
    for preset in presets:
        m, mt, b, h = (find(k, preset) for k in ("mean", "mean_time", "belief", "history"))
        inside = [r["approach"] for r in (h, b, m, mt) if r and r["gap_percent"] < 1.0]
        outside = [f"{r['approach']} ({r['gap_percent']}%)" for r in (h, b, m, mt) if r and r["gap_percent"] >= 1.0]
        accounts.append(
            f"* **DDPG, `{preset}` preset.** Inside the 1% band: {', '.join(inside) or 'none'}; outside: "
            f"{', '.join(outside) or 'none'}. Training took {', '.join(str(r['time_s']) + ' s' for r in (h, b, m, mt) if r)} "
            f"(histories, belief states, belief means, mean + t/T) against the paper's 3,422 / 1,955 / 1,239 s.")
    quick_note = ("\n**This is a `--quick` run** (CI): each DDPG row had only "
                  f"{QUICK_EPISODES} training episodes, so its gap says little about what DDPG reaches; "
                  "the committed results/table2.md is the full run.\n" if args.quick else "")
    dmin = min((r for r in table if r["approach"].startswith("Discretization")), key=lambda r: r["gap_percent"])
    fs = table[-1]
    return f"""# Table 2 of the paper beside ours

Made by `{cmd}` (model hash `{params.hash()}`, the defaults of docs/concepts/model.md;
test draws seed {args.seed}, training seed {args.train_seed}). Test cost: mean discounted cost
over {args.episodes} episodes of the true POMDP (Kalman filter in the loop), every row on
the same draws; "gap to exact" is the paired difference to the exact fine DP on those
draws (`evaluate.compare`), "gap %" relative to its cost. Paper columns are the
paper's Table 2. "our time" is the training time (DDPG, periodic evaluation included) or the
solve time (DP), on this 2-core machine shared with other jobs.
{quick_note}
{chr(10).join(lines)}

![gaps and learning curves](table2.png)

## How our numbers differ from the paper's

* **Costs: about {exact_eval.mean:.0f}, not about 235.** The exact optimum of the stated model is
  E V_0 = {exact.value:.2f} (Monte-Carlo here {exact_eval.mean:.2f} +/- {exact_eval.stderr:.2f}); no
  policy can do better in expectation, so the paper's 235-246 are not discounted costs of
  this model. Our optimal policy's *undiscounted* 50-step cost is {exact_eval.undiscounted_mean:.1f},
  the paper's order of magnitude (see results/paper_comparison.md).
* **Ranking.** In the paper every approach lands within 5% of every other; here too the
  discretization rows are all close to the optimum (best: {dmin['approach']}, {dmin['gap_percent']}%),
  because (s, S) rules on a 2 % grid already lose little. The autopilot failsafe costs
  {fs['test_cost']} ({fs['gap_percent']}% above the optimum): it never flies near x_safe, which
  this h rewards.
{chr(10).join(accounts)}
* **Observation modes.** The belief mean alone (the paper's third variant) cannot see t, and
  the optimal (s_t, S_t) moves only at t = 0 and in the last steps here, so it loses little;
  the history variant must learn the Kalman filter itself from 2T+2 inputs and is the
  slowest to learn. The gaps above are what each run reached, not what each mode can reach.
* **Time.** Our solve times are well under a second (the paper: 89-1,847 s for the
  discretizations); DDPG times are wall-clock seconds of our batched trainer.
* **Critical events.** Our policies fly just under x_safe on purpose (h jumps *up* at x_safe),
  so critical events number in the thousands per 3000 episodes against the paper's 18-28;
  the failsafe has {fs['critical_events']}.
"""
