"""`drone-energy calibrate LOGS... --out DIR`: fit, solve, report, and the belief_node's params file.

One command from a user's own flight logs (bags, dataflash .bin, ULog .ulg)
to a drone running our controller:

1. fit the model to the recorded missions (`fit`, charges detected where no
   command was recorded), with intervals and the goodness-of-fit checks;
2. solve the (s, S) table for the fitted model (`--max-risk EPS`: under the
   per-step chance constraint, `solve --max-risk`) over `--horizon` steps
   (default: the longest recorded mission, at least the config's horizon);
3. replay the recorded flights with that table (what it would have done);
4. write into DIR: `model.yaml` (the fitted config), `table.json` (the
   policy), `belief_node.yaml` (the ROS params file: `ros2 run drone_energy
   belief_node --ros-args --params-file DIR/belief_node.yaml`), the plots
   and `report.md`.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import yaml

from drone_energy.commands import recordings
from drone_energy.commands.common import add_config_option, load
from drone_energy.commands.fit import describe_charges, fit_recordings, write_config
from drone_energy.errors import ConfigError
from drone_energy.fit import FIELDS


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("calibrate", help="fit the model to flight logs, solve its table, write a report and params file")
    p.add_argument("recordings", nargs="+", metavar="LOG", help="bags, ArduPilot dataflash .bin, PX4 .ulg")
    p.add_argument("--out", required=True, metavar="DIR", help="directory for the report, model, table and params file")
    add_config_option(p)
    p.add_argument("--max-risk", type=float, metavar="EPS",
                   help="solve under the per-step chance constraint P(critical | belief) <= EPS (solve --max-risk)")
    p.add_argument("--horizon", type=int, metavar="T",
                   help="mission length in steps for the table (default: the longest recorded mission, "
                        "at least the config's horizon)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    recordings.add_options(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from drone_energy import calibration
    from drone_energy.fit import innovations
    from drone_energy.policies import TablePolicy
    from drone_energy.replay import what_if
    from drone_energy.risk import check_eps
    from drone_energy.solver import solve_exact

    out = Path(args.out)
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise ConfigError(f"{out}: exists and is not an empty directory (choose a new --out)")
    if args.max_risk is not None:
        check_eps(args.max_risk, "--max-risk")
    base, options = load(args)
    say = (lambda m: None) if args.json else (lambda m: print(m, file=sys.stderr, flush=True))
    say(f"reading and fitting {len(args.recordings)} recording(s) ...")
    result = fit_recordings(args, base)
    if args.horizon is not None and args.horizon < 1:
        raise ConfigError(f"--horizon must be >= 1 (got {args.horizon})")
    horizon = args.horizon or max(base.horizon, *(m.steps for m in result.recordings.missions))
    result.fit.params = result.fit.params.replace(horizon=horizon)
    f, good = result.fit, result.goodness
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"{out}: cannot create ({exc.strerror or exc})") from None
    model = out / "model.yaml"
    write_config(model, f.params, options, f, args.recordings, good.warnings)
    say(f"solving the table for the fitted model{f' under max_risk {args.max_risk:g}' if args.max_risk is not None else ''} ...")
    sol = solve_exact(f.params, max_risk=args.max_risk, **options)
    table = TablePolicy.from_solution(sol)
    table.save(out / "table.json")
    params_file = out / "belief_node.yaml"
    node = {"config": str(model.resolve()), "policy": str((out / "table.json").resolve()),
            "step_period": float(args.step_seconds), "ocv_cells": int(args.ocv_cells)}
    params_file.write_text("# drone-energy calibrate: ros2 run drone_energy belief_node --ros-args --params-file "
                           f"{params_file}\n" + yaml.safe_dump({"/**": {"ros__parameters": node}}, sort_keys=False))
    say("replaying the recorded flights with the table, plotting ...")
    from drone_energy.logs.charges import redetect

    flights = [redetect(x, f.params) for x in result.flights]
    what = [what_if(x, f.params, table) for x in flights]
    plots = {
        "fit_check": calibration.goodness_plot(good, out / "fit_check.png",
                                               innovations(f.params, result.readings, result.charges)),
        "table": calibration.table_plot(sol, out / "table.png", f"(s, S) table for the fitted model ({sol.method})"),
    }
    if flights:
        plots["consumption"] = calibration.consumption_plot(flights, f.params, out / "consumption.png")
        plots["noise"] = calibration.noise_plot(flights, f.params, out / "noise.png")
    report = out / "report.md"
    report.write_text(_report(args, result, sol, what, plots, params_file))
    summary = {"out": str(out), "report": str(report), "model": str(model), "table": str(out / "table.json"),
               "params_file": str(params_file), "fit": f.summary(), "goodness_of_fit": good.summary(),
               "value": sol.value, "method": sol.method, "max_risk": args.max_risk,
               "what_if": [w.summary() for w in what], "plots": {k: str(v) for k, v in plots.items()}}
    if args.json:
        print(json.dumps(summary))
    else:
        print(f"wrote {report} (+ {', '.join(p.name for p in plots.values())}), {model}, {out / 'table.json'}")
        print(f"run it: ros2 run drone_energy belief_node --ros-args --params-file {params_file}")
        for w in good.warnings:
            print(f"WARNING: {w}")
    return 0


#: Kinds that are not a charge: the level was set, not refilled (the fit splits the mission there).
NOT_CHARGES = ("level drop", "battery reset", "battery swap", "gauge reset")


def discontinuity_lines(flights, limit: int = 50) -> list[str]:
    """The report's list of where each mission was split: charges, resets, swaps, jumps, with their times."""
    rows = [(x, d) for x in flights for d in x.discontinuities()]
    if not rows:
        return []
    lines = ["## Where the recordings were split", "",
             "At each of these steps the level was not carried on: a charge, a landing, a battery reset or swap "
             "logged by the autopilot, or a jump the model cannot explain (found by the fitted filter's two-sided "
             "robust test on the innovations: `level jump` up, `level drop` down). The fit restarts its filter "
             "there, so none of them is taken for consumption. Time: the log's event, else the first reading "
             "after the jump, in seconds on the log's clock.", "",
             "| recording | mission | step | time (s) | kind | reading before | after |", "|---|---|---|---|---|---|---|"]
    def num(v) -> str:
        return "" if v is None else f"{v:.1f}"

    for x, d in rows[:limit]:
        lines.append(f"| {x.name} | {x.index} | {d['step']} | {num(d['time_s'])} | {d['kind']} | "
                     f"{num(d['before'])} | {num(d['after'])} |")
    if len(rows) > limit:
        lines.append(f"| ... {len(rows) - limit} more | | | | | | |")
    resets = sum(d["kind"] in NOT_CHARGES for _, d in rows)
    lines += ["", f"{len(rows)} in all, {resets} of them resets, swaps or drops (not charges).", ""]
    return lines


def _report(args, result, sol, what, plots: dict, params_file: Path) -> str:
    f, good, rec = result.fit, result.goodness, result.recordings
    lines = [f"# Calibration: {', '.join(map(str, args.recordings))}", "",
             f"{len(rec.missions)} missions, {f.readings} readings, steps of {args.step_seconds:g} s "
             f"({len(rec.beliefs)} from belief topics, {len(result.flights)} from readings; "
             f"{result.rounds} fit(s) refining the detected charges).", ""]
    if result.flights:
        lines += ["| recording | mission | steps | readings | charges |", "|---|---|---|---|---|"]
        for x in result.flights[:30]:
            lines.append(f"| {x.name} | {x.index} | {x.steps} | {x.summary()['readings']} | {describe_charges(x)} |")
        if len(result.flights) > 30:
            lines.append(f"| ... {len(result.flights) - 30} more | | | | |")
        lines.append("")
    lines += discontinuity_lines(result.flights)
    lines += ["## Fitted model", "", "| parameter | config key | estimate | std. error | 95 % interval |",
              "|---|---|---|---|---|"]
    for key, sym in FIELDS:
        lo, hi = f.interval(key)
        fixed = (" (fixed: not identified by these data)" if key in f.fixed
                 else " (at its bound 0)" if key in f.at_bound else "")
        lines.append(f"| {sym} | `{key}` | {f.estimates[key]:.4g}{fixed} | {f.stderr[key]:.3g} | [{lo:.4g}, {hi:.4g}] |")
    opt = "converged" if f.converged else "did NOT converge: " + f.message
    lines += ["", f"Log-likelihood {f.log_likelihood:.2f}; optimizer {opt}.",
              "", "## Does the model fit?", "",
              f"Standardized innovations ({good.n}; independent N(0, 1) if the model holds):", "",
              "| statistic | value | expected | z | flagged |", "|---|---|---|---|---|"]
    for s in good.stats.values():
        lines.append(f"| {s.name} | {s.value:+.3f} | {s.expected:+.1f} | {s.z:+.1f} | {'**yes**' if s.flagged else 'no'} |")
    lines.append("")
    lines += [f"**Warning:** {w}" + "\n" for w in good.warnings] or ["No departure from the Gaussian model found.", ""]
    lines += [f"![fit check]({plots['fit_check'].name})", ""]
    if "consumption" in plots:
        lines += ["## Consumption and gauge noise", "", f"![consumption]({plots['consumption'].name})", "",
                  f"![gauge noise]({plots['noise'].name})", ""]
    lines += ["## The table", "", f"{sol.method}: expected discounted cost E V_0 = {sol.value:.4f}"
              + (f", under the per-step chance constraint max_risk = {args.max_risk:g}." if args.max_risk is not None
                 else " (no risk constraint; `--max-risk EPS` adds one)."),
              f"Horizon T = {f.params.horizon} steps of {args.step_seconds:g} s (`--horizon`).", "",
              f"![table]({plots['table'].name})", ""]
    if what:
        rc = sum(w.recorded.cost for w in what)
        oc = sum(w.ours.cost for w in what)
        lines += ["## What the table would have done on these flights", "",
                  "Levels smoothed under the fitted model, the recorded consumption and reading errors held fixed "
                  "(`drone-energy replay --config model.yaml --policy table.json`).", "",
                  "| mission | steps | recorded charges | critical | cost | table's charges | critical | cost |",
                  "|---|---|---|---|---|---|---|---|"]
        for w in what[:30]:
            lines.append(f"| {w.name} #{w.index} | {w.steps} | {len(w.recorded.charges)} | {w.recorded.critical} | "
                         f"{w.recorded.cost:.2f} | {len(w.ours.charges)} | {w.ours.critical} | {w.ours.cost:.2f} |")
        lines += ["", f"Total discounted cost: recorded {rc:.2f}, the table {oc:.2f}.", ""]
    lines += ["## Files", "", "* `model.yaml`: the fitted config (`drone-energy solve --config model.yaml`)",
              "* `table.json`: the solved policy", f"* `{params_file.name}`: the belief_node's parameters:", "",
              "```bash", f"ros2 run drone_energy belief_node --ros-args -r __ns:=/drone_0 --params-file {params_file}",
              "```", ""]
    return "\n".join(lines)
