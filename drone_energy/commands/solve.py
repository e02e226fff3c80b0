"""`drone-energy solve`: the exact (s_t, S_t) table by dynamic programming.

`--max-risk EPS` solves under the per-step chance constraint, `--risk-budget K`
under a mission budget of expected critical events (docs/guide/safety.md).
`--mission FILE` (a QGroundControl .plan or QGC WPL 110 file) solves the
planned-mission DP with the way home (docs/concepts/way_home.md).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys

from drone_energy import safety
from drone_energy.commands.common import add_config_option, load
from drone_energy.commands.vehicle_options import add_vehicle_options, vehicle_of
from drone_energy.errors import ConfigError
from drone_energy.policies import TablePolicy
from drone_energy.risk import check_eps
from drone_energy.solver import solve_exact, solve_stationary


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("solve", help="solve the exact (s_t, S_t) table")
    add_config_option(p)
    p.add_argument("--dx", type=float, help="grid step on the belief mean (default 0.05)")
    p.add_argument("--stationary", action="store_true", help="infinite-horizon discounted (s, S) instead")
    safe = p.add_mutually_exclusive_group()
    safe.add_argument("--max-risk", type=float, metavar="EPS",
                      help="per-step chance constraint: P(x + a - D < x_safe | belief) <= EPS at every step")
    safe.add_argument("--risk-budget", type=float, metavar="K",
                      help="mission budget: expected critical events per mission <= K (Lagrangian search)")
    p.add_argument("--out", metavar="FILE", help="save the table as JSON (a policy file)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--mission", metavar="FILE",
                   help="a planned mission (.plan or QGC WPL 110): the DP with the energy to get home per step")
    p.add_argument("--steps", type=int, metavar="N", help="with --mission: steps to plan (default: the mission's)")
    p.add_argument("--episodes", type=int, default=2000,
                   help="with --mission: Monte-Carlo missions for the table's risk (default 2000, seed 0)")
    add_vehicle_options(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    params, options = load(args)
    if args.dx is not None:
        if not args.dx > 0:
            raise ConfigError(f"--dx must be > 0 (got {args.dx})")
        options["dx"] = args.dx
    if args.stationary and (args.max_risk is not None or args.risk_budget is not None):
        raise ConfigError("--stationary cannot be combined with --max-risk or --risk-budget (finite horizon only)")
    if args.mission:
        return _run_mission(args, params, options)
    if args.steps is not None:
        raise ConfigError("--steps needs --mission")
    budget = None
    if args.stationary:
        options.pop("miss_levels", None)
        sol = solve_stationary(params, **options)
    elif args.risk_budget is not None:
        progress = None if args.json else (lambda line: print(line, file=sys.stderr))
        budget = safety.solve_budget(params, args.risk_budget, options, policy_of=TablePolicy.from_solution,
                                     progress=progress)
        sol = budget.feasible.solution
    else:
        if args.max_risk is not None:
            check_eps(args.max_risk, "--max-risk")
        sol = solve_exact(params, max_risk=args.max_risk, **options)
    table = TablePolicy.from_solution(sol)
    grid = {k: options[k] for k in ("dx", "x_min", "x_max") if k in options}
    exact = safety.propagate(params, table, **grid)
    # The budget's value is the primal cost J of its table (sol.value is the Lagrangian J + lambda C).
    value = budget.feasible.cost if budget is not None else sol.value
    if args.out:
        table.value = value
        table.save(args.out)
    if args.json:
        out = {
            "value": value,
            "method": sol.method,
            "thresholds": sol.thresholds(),
            "sigma2": [float(v) for v in sol.sigma2],
            "solve_seconds": sol.solve_seconds,
            "structure_ok": bool(sol.structure_ok.all()),
            "model_hash": params.hash(),
            "max_risk": args.max_risk,
            "expected_critical_events": exact.expected_critical_events,
            "exact_risk": exact.summary(),
            "constraint": table.constraint,
            "out": args.out,
        }
        if budget is not None:
            out["risk_budget"] = budget.summary()
        print(json.dumps(out))
        return 0
    print(f"{sol.method}: E V_0 = {value:.4f}  ({sol.solve_seconds:.3f} s, (s,S) structure at every t: "
          f"{'yes' if sol.structure_ok.all() else 'NO'})")
    print(f"exact risk: {exact.expected_critical_events:.5g} expected critical events per mission, "
          f"{exact.expected_failures:.3g} failures; worst step t={int(exact.critical.argmax())} "
          f"P(critical) = {exact.critical.max():.4g}")
    if budget is not None:
        _print_budget(budget)
    floors = sol.info.get("z_min")
    print(f"{'t':>3} {'s_t':>8} {'S_t':>8} {'sigma_t^2':>10}" + (f" {'z_min,t':>8}" if floors is not None else ""))
    for row, v in zip(sol.thresholds(), sol.sigma2, strict=True):
        s = "never" if row["s"] is None else f"{row['s']:.3f}"
        extra = f" {floors[row['t'], 0]:>8.3f}" if floors is not None else ""
        print(f"{row['t']:>3} {s:>8} {row['S']:>8.3f} {v:>10.4f}{extra}")
    if args.out:
        print(f"table saved to {args.out}")
    return 0


def _print_budget(b: safety.BudgetResult) -> None:
    s = b.summary()
    print(f"risk budget {b.budget:g}: lambda = {s['lambda']:.6g}, exact E critical events {s['expected_critical_events']:.6g}, "
          f"cost {s['value']:.4f}, dual bound {s['dual_bound']:.4f}, duality gap {s['duality_gap']:.2g} ({b.solves} solves)")
    if not b.exact:
        m = s["mixture"]
        print(f"no deterministic policy found spends the budget exactly: bracket lambda "
              f"{b.feasible.price:.6g} ({b.feasible.critical:.5g} events, cost {b.feasible.cost:.4f}) and "
              f"{b.infeasible.price:.6g} ({b.infeasible.critical:.5g} events, cost {b.infeasible.cost:.4f}); "
              f"their mixture (the second with probability {m['weight_infeasible']:.4f}, drawn at mission start) "
              f"costs {m['value']:.4f} at exactly {b.budget:g} events; the table saved is the first")


def _run_mission(args: argparse.Namespace, params, options: dict) -> int:
    """The planned-mission DP: distances per step from the file, R(d_t) and the floor per step."""
    from drone_energy import mission_plan, way_home_eval
    from drone_energy.way_home import WayHome
    from drone_energy.way_home_rules import WayHomeTable

    for flag, bad in (("--stationary", args.stationary), ("--risk-budget", args.risk_budget is not None),
                      ("--out", bool(args.out))):
        if bad:
            raise ConfigError(f"{flag} cannot be combined with --mission (a mission table is not a policy file "
                              "the nodes load yet: use --json)" if flag == "--out" else
                              f"{flag} cannot be combined with --mission")
    if args.max_risk is not None:
        check_eps(args.max_risk, "--max-risk")
    if args.steps is not None and args.steps < 1:
        raise ConfigError(f"--steps must be >= 1 (got {args.steps})")
    if args.episodes < 1:
        raise ConfigError(f"--episodes must be >= 1 (got {args.episodes})")
    vehicle = vehicle_of(args)
    plan = mission_plan.load(args.mission, vehicle)
    steps = args.steps if args.steps is not None else plan.steps(vehicle)
    params = params.replace(horizon=steps)
    wh = WayHome.from_distances(params, plan.distances(vehicle, steps), vehicle)
    options = {**options, "miss_levels": options.get("miss_levels", 6)}
    rule = WayHomeTable.solve(params, wh, args.max_risk, **options)
    sol_value, table = rule.table.value, rule.table
    ev, _ = way_home_eval.evaluate(params, wh, rule, way_home_eval.draw(params, wh, args.episodes, 0))
    risk = ev.risk()
    floors = table.constraint["z_min"] if table.constraint else None
    charge_floors = rule.info.get("z_min_charge")
    rows = [{"t": t, "s": None if not math.isfinite(table.s[t, 0]) else float(table.s[t, 0]), "S": float(table.S[t, 0])}
            for t in range(steps)]
    if args.json:
        print(json.dumps({
            "value": sol_value, "method": table.method, "mission": str(args.mission), "steps": steps,
            "duration_s": plan.duration(vehicle), "vehicle": dataclasses.asdict(vehicle),
            "thresholds": rows, "distance_m": [float(v) for v in wh.distance[:-1]],
            "end_distance_m": float(wh.distance[-1]),
            "return_energy": [float(v) for v in wh.ret_mean[:-1]],
            "return_variance": [float(v) for v in wh.ret_var[:-1]],
            "z_min": floors, "max_risk": args.max_risk, "model_hash": params.hash(),
            "z_min_charge": None if charge_floors is None else [float(v) for v in charge_floors[:, 0]],
            "monte_carlo": {"episodes": args.episodes, "seed": 0, "cost": ev.mean, "cost_se": ev.stderr,
                            "p_mission_critical": risk["p_mission_critical"],
                            "p_mission_failure": risk["p_mission_failure"],
                            "worst_step_risk": risk["worst_step_risk"]},
        }))
        return 0
    print(f"{table.method} on {args.mission}: {steps} steps of {vehicle.step_period:g} s "
          f"({plan.duration(vehicle):.0f} s of flight), E V_0 = {sol_value:.4f}")
    print(f"Monte Carlo ({args.episodes} missions, seed 0, docs/concepts/way_home.md): cost {ev.mean:.3f} "
          f"(SE {ev.stderr:.3f}), P(a critical event in the mission, return legs included) = "
          f"{risk['p_mission_critical']:.4g}, worst step {risk['worst_step_risk']:.4g}")
    print(f"{'t':>3} {'dist m':>7} {'R(d) %':>7} {'s_t':>8} {'S_t':>8}" + (f" {'z_min,t':>8}" if floors else ""))
    for row in rows:
        t = row["t"]
        s = "never" if row["s"] is None else f"{row['s']:.3f}"
        extra = f" {floors[t]:>8.3f}" if floors else ""
        print(f"{t:>3} {wh.distance[t]:>7.0f} {wh.ret_mean[t]:>7.2f} {s:>8} {row['S']:>8.3f}{extra}")
    return 0
