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
                   help="dp, a table file, static:LOW,HIGH, failsafe:PCT or actor:DIR")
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
        out["difference"] = {"mean": pair.diff_mean, "stderr": pair.diff_stderr}
    if args.json:
        print(json.dumps(out))
        return 0
    rows = [out] + ([out["against"]] if args.against else [])
    print(f"{args.episodes} episodes, seed {args.seed}")
    print(f"{'policy':<28} {'mean cost':>10} {'SE':>7} {'failures':>9} {'critical':>9} {'ep. w/ fail':>11}")
    for r in rows:
        print(f"{r['policy']:<28} {r['mean']:>10.3f} {r['stderr']:>7.3f} {r['failures']:>9} "
              f"{r['critical_events']:>9} {r['episodes_with_failure']:>11}")
    if args.against:
        d = out["difference"]
        print(f"paired difference ({rows[0]['policy']} - {rows[1]['policy']}): {d['mean']:.3f} +/- {d['stderr']:.3f}")
    return 0
