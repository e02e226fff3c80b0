"""`drone-energy evaluate`: Monte-Carlo cost of a policy on the true POMDP."""

from __future__ import annotations

import argparse
import json

from drone_energy.commands.common import add_config_option, load
from drone_energy.errors import ConfigError
from drone_energy.evaluate import compare, draw, evaluate
from drone_energy.policies import policy_from_spec


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("evaluate", help="Monte-Carlo evaluation of a policy")
    p.add_argument("--policy", required=True, metavar="P",
                   help="dp, a table file, static:LOW,HIGH, failsafe:PCT, risk:EPS, budget:K or actor:DIR")
    add_config_option(p)
    p.add_argument("--episodes", type=int, default=3000)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--against", metavar="P", help="also evaluate P on the same draws and report the paired difference")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    params, options = load(args)
    if args.episodes < 1:
        raise ConfigError(f"--episodes must be >= 1 (got {args.episodes})")
    solver_options = {k: v for k, v in options.items()}
    policy = policy_from_spec(args.policy, params, solver_options)
    draws = draw(params, args.episodes, args.seed)
    result = evaluate(params, policy, draws=draws)
    out = result.summary()
    if args.against:
        other = evaluate(params, policy_from_spec(args.against, params, solver_options), draws=draws)
        pair = compare(result, other)
        out["against"] = other.summary()
        out["difference"] = {"mean": pair.diff_mean, "stderr": pair.diff_stderr, "risk": pair.risk}
    if args.json:
        print(json.dumps(out))
        return 0
    rows = [out] + ([out["against"]] if args.against else [])
    print(f"{args.episodes} episodes, seed {args.seed}")
    print(f"{'policy':<28} {'mean cost':>10} {'SE':>7} {'failures':>9} {'critical':>9} {'ep. w/ fail':>11}")
    for r in rows:
        print(f"{r['policy']:<28} {r['mean']:>10.3f} {r['stderr']:>7.3f} {r['failures']:>9} "
              f"{r['critical_events']:>9} {r['episodes_with_failure']:>11}")
    print(f"\n{'risk (+/- SE)':<28} {'crit./mission':>16} {'crit./step':>18} {'P(mission crit.)':>17} "
          f"{'P(fail)/step':>18} {'P(mission fail)':>16} {'worst step':>20}")
    for r in rows:
        k = r["risk"]
        print(f"{r['policy']:<28} {_pm(k, 'critical_per_mission', 4):>16} {_pm(k, 'critical_per_step', 5):>18} "
              f"{_pm(k, 'p_mission_critical', 3):>17} {_pm(k, 'p_step_failure', 5):>18} "
              f"{_pm(k, 'p_mission_failure', 3):>16} {'t=' + str(k['worst_step']) + ' ' + _pm(k, 'worst_step_risk', 4):>20}")
    if args.against:
        d = out["difference"]
        print(f"paired difference ({rows[0]['policy']} - {rows[1]['policy']}): cost {d['mean']:.3f} +/- {d['stderr']:.3f}; "
              f"critical events per mission {_pm(d['risk'], 'critical_per_mission', 4)}; "
              f"P(mission critical) {_pm(d['risk'], 'p_mission_critical', 3)}; "
              f"P(mission failure) {_pm(d['risk'], 'p_mission_failure', 3)}")
    return 0


def _pm(d: dict, key: str, digits: int) -> str:
    """'value+/-SE' of a risk figure."""
    return f"{d[key]:.{digits}f}+/-{d[key + '_se']:.{digits}f}"
