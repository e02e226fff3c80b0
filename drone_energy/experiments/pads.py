"""`drone-energy experiment pads [--quick]`: shared charging pads, policies (a)-(d) on the same draws.

For C pads and every N in --drones and r in --rates: the queue-blind table (a),
the pad-aware table with free pads (b0: knows charging takes time, not the
queue), the mean-field table (b, FIFO pads; fixed point on training draws),
the queue-blind table with the priority allocator (c), the mean-field table
solved and run with the priority allocator (b+c), and for N <= --rollout-drones
the centralized rollout over b+c (d) on the first --rollout-swarms swarms.
Every row reports cost per drone, critical events per drone, failures, pad
utilization and waits, with the paired difference to (a) on the same swarms;
(d) is also paired with b and b+c. Writes results/pads.md, .csv, .png.
"""

from __future__ import annotations

import argparse
import csv
import time
from pathlib import Path

from drone_energy.commands.common import add_config_option, load
from drone_energy.errors import ConfigError
from drone_energy.model import ModelParams
from drone_energy.pads.meanfield import MeanFieldPolicy, solve_mean_field, solve_queue_aware
from drone_energy.pads.params import PadParams, load_pads
from drone_energy.pads.policies import TableRequests
from drone_energy.pads.rollout import RolloutPolicy
from drone_energy.pads.sim import PadResult, compare_pads, draw_swarms, run_pads
from drone_energy.policies import TablePolicy
from drone_energy.solver import solve_exact

LABELS = {"a": "(a) queue-blind table, FIFO", "b0": "(b0) pad-aware table, free pads assumed, FIFO",
          "b": "(b) mean-field table, FIFO", "c": "(c) queue-blind table, priority pads",
          "bc": "(b+c) mean-field table, priority pads", "d": "(d) centralized rollout over b+c"}
QUICK = {"drones": "2,4", "rates": "5", "swarms": 60, "train_swarms": 60, "iterations": 3, "rollout_swarms": 12,
         "rollout_samples": 4}


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("pads", help="shared charging pads: queue-blind, mean-field, priority, rollout (results/pads.md)")
    add_config_option(p)
    p.add_argument("--quick", action="store_true", help="CI run: N = 2, 4, r = 5, few swarms")
    p.add_argument("--pads", type=int, help="C, pads shared by the swarm (default: the config's pads.pads)")
    p.add_argument("--drones", default="2,4,6,8", help="swarm sizes N (default 2,4,6,8)")
    p.add_argument("--rates", default="5,10,20", help="charge rates r, %% per step (default 5,10,20)")
    p.add_argument("--swarms", type=int, default=1000, help="test swarms per setting (default 1000)")
    p.add_argument("--train-swarms", type=int, default=1000, help="swarms per mean-field iteration (default 1000)")
    p.add_argument("--iterations", type=int, default=15, help="mean-field iterations at most (default 15)")
    p.add_argument("--rollout-drones", type=int, default=4, help="run the rollout for N up to this (default 4)")
    p.add_argument("--rollout-swarms", type=int, default=200, help="test swarms for the rollout (default 200)")
    p.add_argument("--rollout-samples", type=int, default=16, help="futures per rollout variant (default 16)")
    p.add_argument("--seed", type=int, default=2024, help="seed of the test draws")
    p.add_argument("--train-seed", type=int, default=99, help="seed of the mean-field training draws")
    p.add_argument("--out", default="results", help="output directory (default results/)")
    p.set_defaults(func=run)


def _ints(text: str, what: str) -> list[int]:
    try:
        out = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise ConfigError(f"--{what}: expected integers separated by commas, got {text!r}") from None
    if not out or min(out) < 1:
        raise ConfigError(f"--{what}: every value must be >= 1")
    return out


def _floats(text: str, what: str) -> list[float]:
    try:
        out = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise ConfigError(f"--{what}: expected numbers separated by commas, got {text!r}") from None
    if not out or min(out) <= 0:
        raise ConfigError(f"--{what}: every value must be > 0")
    return out


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    if args.quick:
        for key, value in QUICK.items():
            setattr(args, key, value)
    params, options = load(args)
    base = load_pads(args.config)
    if args.pads is not None:
        base = base.replace(pads=args.pads)
    drones, rates = _ints(args.drones, "drones"), _floats(args.rates, "rates")
    if min(args.swarms, args.train_swarms, args.rollout_swarms, args.rollout_samples, args.iterations) < 1:
        raise ConfigError("--swarms, --train-swarms, --rollout-swarms, --rollout-samples, --iterations must be >= 1")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    table = TablePolicy.from_solution(solve_exact(params, **options), name="dp")
    rows: list[dict] = []
    fixed_points: list[dict] = []
    bar = tqdm([(n, r) for r in rates for n in drones], desc="pads", unit="setting")
    for n, r in bar:
        bar.set_postfix_str(f"N={n} C={base.pads} r={r:g}")
        pp = base.replace(charge_rate=r)
        new_rows, fp = _setting(params, pp, n, table, args)
        rows += new_rows
        fixed_points += fp
    with open(out / "pads.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    _plot(out / "pads.png", rows)
    (out / "pads.md").write_text(_markdown(args, params, base, rows, fixed_points))
    print((out / "pads.md").read_text())
    return 0


def _setting(p: ModelParams, pp: PadParams, n: int, table: TablePolicy, args) -> tuple[list[dict], list[dict]]:
    """Every policy on the same test draws of one (N, C, r)."""
    draws = draw_swarms(p, args.swarms, n, args.seed)
    train = draw_swarms(p, args.train_swarms, n, args.train_seed)
    timing: dict[str, float] = {}
    fixed_points = []
    policies = {"a": TableRequests(table, "fifo", LABELS["a"]), "c": TableRequests(table, "priority", LABELS["c"]),
                "b0": MeanFieldPolicy(solve_queue_aware(p, pp), "fifo", LABELS["b0"])}
    for key, allocator in (("b", "fifo"), ("bc", "priority")):
        mf = solve_mean_field(p, pp, train, allocator=allocator, max_iterations=args.iterations)
        mf.policy.name = LABELS[key]
        policies[key] = mf.policy
        timing[key] = mf.seconds
        last = mf.history[-1]
        fixed_points.append({"drones": n, "pads": pp.pads, "rate": pp.charge_rate, "policy": key,
                             "iterations": mf.iterations, "converged": mf.converged, "residual": last["residual"],
                             "noise": last["noise"], "model_value": last["model_value"], "train_cost": last["cost"],
                             "seconds": mf.seconds, "first_cost": mf.history[0]["cost"]})
    results: dict[str, PadResult] = {}
    for key in ("a", "b0", "b", "c", "bc"):
        results[key], _ = run_pads(p, pp, policies[key], draws)
    rows = [_row(p, pp, n, key, results[key], results["a"], timing.get(key)) for key in results]
    for row in rows:
        if row["policy"] in ("b", "bc"):  # the fixed point against its own first iterate (free pads assumed)
            pair = compare_pads(results[row["policy"]], results["b0"])
            row["vs_b0"], row["vs_b0_se"] = round(pair.cost, 3), round(pair.cost_se, 3)
    if n <= args.rollout_drones:
        sub = draws.rows(0, min(args.rollout_swarms, draws.swarms))
        ro = RolloutPolicy(policies["bc"], samples=args.rollout_samples, seed=args.seed, name=LABELS["d"])
        start = time.perf_counter()
        d_res, _ = run_pads(p, pp, ro, sub)
        seconds = time.perf_counter() - start
        on_sub = {key: run_pads(p, pp, policies[key], sub)[0] for key in ("a", "b", "bc")}
        row = _row(p, pp, n, "d", d_res, on_sub["a"], seconds)
        for key in ("b", "bc"):
            pair = compare_pads(on_sub[key], d_res)
            row[f"{key}_minus_d"], row[f"{key}_minus_d_se"] = round(pair.cost, 3), round(pair.cost_se, 3)
        row["changed_decisions"] = ro.decisions_changed
        rows.append(row)
    return rows, fixed_points


def _row(p: ModelParams, pp: PadParams, n: int, key: str, res: PadResult, blind: PadResult, seconds: float | None) -> dict:
    s = res.summary()
    pair = compare_pads(res, blind)
    load_factor = n * p.mean_consumption / (pp.pads * pp.charge_rate)
    return {
        "drones": n, "pads": pp.pads, "rate": pp.charge_rate, "load": round(load_factor, 3), "wait_mode": pp.wait_mode,
        "policy": key, "label": LABELS[key], "swarms": s["swarms"],
        "cost": round(s["cost"], 3), "cost_se": round(s["cost_se"], 3),
        "vs_a": round(pair.cost, 3), "vs_a_se": round(pair.cost_se, 3),
        "critical": round(s["critical"], 3), "critical_vs_a": round(pair.critical, 3),
        "critical_vs_a_se": round(pair.critical_se, 3),
        "failures": round(s["failures"], 4), "utilization": round(s["utilization"], 3),
        "mean_wait": round(s["mean_wait"], 3), "max_wait": s["max_wait"], "charges": round(s["charges"], 2),
        "seconds": "" if seconds is None else round(seconds, 1),
        "vs_b0": "", "vs_b0_se": "",
        "b_minus_d": "", "b_minus_d_se": "", "bc_minus_d": "", "bc_minus_d_se": "", "changed_decisions": "",
    }


def _plot(path: Path, rows: list[dict]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rates = sorted({r["rate"] for r in rows})
    fig, axes = plt.subplots(2, len(rates), figsize=(5 * len(rates), 8), squeeze=False)
    styles = {"a": "k-o", "b0": "c:^", "b": "b-s", "c": "y--v", "bc": "g-D", "d": "r*"}
    for col, rate in enumerate(rates):
        for key, style in styles.items():
            sel = sorted((r for r in rows if r["rate"] == rate and r["policy"] == key), key=lambda r: r["drones"])
            if not sel:
                continue
            n = [r["drones"] for r in sel]
            axes[0, col].errorbar(n, [r["cost"] for r in sel], yerr=[r["cost_se"] for r in sel], fmt=style,
                                  capsize=3, ms=7 if key == "d" else 5, label=LABELS[key])
            axes[1, col].plot(n, [r["critical"] for r in sel], style, ms=7 if key == "d" else 5, label=LABELS[key])
        pads = rows[0]["pads"]
        axes[0, col].set_title(f"C = {pads} pads, r = {rate:g} %/step", fontsize=10)
        costs = [r["cost"] for r in rows if r["rate"] == rate]
        if max(costs) > 3 * min(costs):
            axes[0, col].set_yscale("log")
        axes[0, col].set_ylabel("discounted cost per drone")
        axes[1, col].set_ylabel("critical events per drone (airborne)")
        for ax in axes[:, col]:
            ax.set_xlabel("drones N")
            ax.grid(alpha=0.3)
    axes[1, 0].legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _markdown(args, params: ModelParams, base: PadParams, rows: list[dict], fixed_points: list[dict]) -> str:
    cols = [("N", "drones"), ("r", "rate"), ("load N Dbar/(C r)", "load"), ("policy", "label"), ("swarms", "swarms"),
            ("cost/drone (SE)", "cost_txt"), ("vs (a), paired (SE)", "vs_a_txt"), ("critical/drone", "critical"),
            ("critical vs (a) (SE)", "crit_txt"), ("failures/drone", "failures"), ("pad use", "utilization"),
            ("mean wait", "mean_wait"), ("max wait", "max_wait"), ("charges/drone", "charges")]
    for r in rows:
        r["cost_txt"] = f"{r['cost']} ({r['cost_se']})"
        r["vs_a_txt"] = f"{r['vs_a']:+} ({r['vs_a_se']})"
        r["crit_txt"] = f"{r['critical_vs_a']:+} ({r['critical_vs_a_se']})"
    lines = ["| " + " | ".join(h for h, _ in cols) + " |", "|" + "---|" * len(cols)]
    lines += ["| " + " | ".join(str(r[k]) for _, k in cols) + " |" for r in rows]
    fp_lines = ["| N | r | policy | iterations | converged | residual | noise | model value | train cost (last) | "
                "train cost (first) | seconds |", "|" + "---|" * 11]
    fp_lines += [f"| {f['drones']} | {f['rate']:g} | {f['policy']} | {f['iterations']} | {'yes' if f['converged'] else 'no'} "
                 f"| {f['residual']:.3f} | {f['noise']:.3f} | {f['model_value']:.2f} | {f['train_cost']:.2f} "
                 f"| {f['first_cost']:.2f} | {f['seconds']:.1f} |" for f in fixed_points]
    cmd = "drone-energy experiment pads" + (" --quick" if args.quick else
                                            f" --drones {args.drones} --rates {args.rates}")
    quick = ("\n**This is a `--quick` run** (CI): few swarms and mean-field iterations; the committed "
             "results/pads.md is the full run.\n" if args.quick else "")
    return f"""# Shared charging pads: queue-blind, mean-field, priority and centralized policies

Made by `{cmd}` (model hash `{params.hash()}`; C = {base.pads} pads, waiting `{base.wait_mode}`
(hover factor {base.hover_factor:g}), w = {base.wait_cost:g} per step out of service; test draws seed
{args.seed}, {args.swarms} swarms per setting; mean-field training draws seed {args.train_seed},
{args.train_swarms} swarms per iteration, at most {args.iterations} iterations). The model is
docs/guide/pads.md. Cost: discounted swarm cost / N, mean over swarms (SE over swarms);
"vs (a)": the paired difference to the queue-blind table on the same swarms (negative = better).
Critical events and failures: airborne steps per drone over the {params.horizon}-step mission. Load:
the share of pad capacity that the swarm's mean consumption needs (above 1 no policy keeps up).
The rollout (d) runs on the first {args.rollout_swarms} swarms with {args.rollout_samples} futures per
variant; its "vs (a)" is paired on those swarms.
{quick}
{chr(10).join(lines)}

![cost and critical events against N](pads.png)

## Mean-field fixed points

{chr(10).join(fp_lines)}

"residual": mean |change| of the wait law the swarm shows against the one the table was solved
for, weighted by queued drones; "noise": the same between two halves of the training swarms
(the floor the residual cannot go below). "model value": E V_0 of the last table under its wait
law; "train cost": what the swarm measured with it.

## What we find

{_findings(rows, fixed_points)}
"""


def _findings(rows: list[dict], fixed_points: list[dict]) -> str:
    out = []
    by = {(r["drones"], r["rate"], r["policy"]): r for r in rows}
    settings = sorted({(r["drones"], r["rate"]) for r in rows}, key=lambda s: (s[1], s[0]))
    sig = [s for s in settings if by.get((*s, "b")) and by[(*s, "b")]["vs_a"] < -2 * by[(*s, "b")]["vs_a_se"]]
    worse = [s for s in settings if by.get((*s, "b")) and by[(*s, "b")]["vs_a"] > 2 * by[(*s, "b")]["vs_a_se"]]
    if settings:
        best_gain = min(settings, key=lambda s: by[(*s, "b")]["vs_a"])
        g = by[(*best_gain, "b")]
        out.append(
            f"* **Mean-field (b) against queue-blind (a)**: better by more than 2 paired SEs in {len(sig)} of "
            f"{len(settings)} settings, worse in {len(worse)}"
            + (f" ({', '.join(f'N={n}, r={r:g}' for n, r in worse)})" if worse else "")
            + f"; the largest gain {g['vs_a']:+} ({g['vs_a_se']}) per drone at N = {best_gain[0]}, r = {best_gain[1]:g} "
            f"(load {g['load']}), where (a) costs {by[(*best_gain, 'a')]['cost']} and has "
            f"{by[(*best_gain, 'a')]['critical']} critical events per drone against {g['critical']}.")
        queued = [s for s in settings if by[(*s, "a")]["mean_wait"] > 0]
        better = [s for s in queued if by[(*s, "b")]["vs_b0"] < -2 * by[(*s, "b")]["vs_b0_se"]]
        poorer = [s for s in queued if by[(*s, "b")]["vs_b0"] > 2 * by[(*s, "b")]["vs_b0_se"]]
        b0_gain = [by[(*s, "b0")]["vs_a"] for s in settings]
        crit = [by[(*s, "b0")]["critical"] - by[(*s, "b")]["critical"] for s in queued]
        poorer_text = ", ".join(f"N={n}, r={r:g}: {by[(n, r, 'b')]['vs_b0']:+}" for n, r in poorer)
        out.append(
            "* **Knowing that charging takes time vs knowing the queue**: the pad-aware table that assumes free "
            f"pads (b0) alone changes (a)'s cost by {min(b0_gain):+} to {max(b0_gain):+} per drone (it charges whole "
            f"pad steps and, with slow pads, more often). Where drones queue ({len(queued)} settings), the mean-field "
            f"fixed point (b) beats (b0) by more than 2 paired SEs in {len(better)} "
            f"({', '.join(f'N={n}, r={r:g}' for n, r in better) or 'none'}) and is *worse* in {len(poorer)} "
            f"({poorer_text or 'none'})"
            + (f"; (b) has fewer critical events than (b0) in {sum(c > 0 for c in crit)} of those {len(crit)} "
               f"settings ((b0) minus (b): {min(crit):+.2f} to {max(crit):+.2f} per drone): it asks earlier where the "
               "queue is long" if crit else "")
            + ". A mean-field equilibrium is each drone's best answer to the others, not the swarm's best: "
            "drones that expect a wait ask earlier and more often, which lengthens the wait they expect.")
        c = [by[(*s, "c")] for s in settings]
        out.append(
            f"* **Priority pads (c)** change the queue-blind cost by {min(r['vs_a'] for r in c):+} to "
            f"{max(r['vs_a'] for r in c):+} per drone: reordering who charges first matters little when every drone "
            "asks at the same low level; the gains come from *when* drones ask (b).")
    ds = [s for s in settings if (*s, "d") in by]
    for s in ds:
        d = by[(*s, "d")]
        out.append(
            f"* **Centralized rollout (d) at N = {s[0]}, r = {s[1]:g}** (load {d['load']}, {d['swarms']} swarms): "
            f"(b) minus (d) = {d['b_minus_d']:+} ({d['b_minus_d_se']}) per drone, (b+c) minus (d) = "
            f"{d['bc_minus_d']:+} ({d['bc_minus_d_se']}) (positive: the centralized controller does better); it "
            f"overrode {d['changed_decisions']} of its base's request decisions.")
    nonconv = [f for f in fixed_points if not f["converged"]]
    if fixed_points:
        out.append(
            f"* **Fixed points**: {len(fixed_points) - len(nonconv)} of {len(fixed_points)} mean-field solves converged "
            "(residual within twice the estimate's noise or under 0.01)"
            + (f"; the others stopped at the iteration cap with residual "
               f"{min(f['residual'] for f in nonconv):.3f} to {max(f['residual'] for f in nonconv):.3f} (their table is "
               "the last iterate, whose model value and measured cost are both in the table above)" if nonconv else "")
            + ". In congested settings the drones all start at the same level and reach the pads together: the wait "
            "law the table anticipates feeds back into when they ask.")
    return "\n".join(out)
