"""`drone-energy solve`: the exact (s_t, S_t) table by dynamic programming."""

from __future__ import annotations

import argparse
import json

from drone_energy.commands.common import add_config_option, load
from drone_energy.errors import ConfigError
from drone_energy.policies import TablePolicy
from drone_energy.solver import solve_exact, solve_stationary


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("solve", help="solve the exact (s_t, S_t) table")
    add_config_option(p)
    p.add_argument("--dx", type=float, help="grid step on the belief mean (default 0.05)")
    p.add_argument("--stationary", action="store_true", help="infinite-horizon discounted (s, S) instead")
    p.add_argument("--out", metavar="FILE", help="save the table as JSON (a policy file)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    params, options = load(args)
    if args.dx is not None:
        if not args.dx > 0:
            raise ConfigError(f"--dx must be > 0 (got {args.dx})")
        options["dx"] = args.dx
    if args.stationary:
        options.pop("miss_levels", None)
        sol = solve_stationary(params, **options)
    else:
        sol = solve_exact(params, **options)
    if args.out:
        TablePolicy.from_solution(sol).save(args.out)
    if args.json:
        print(json.dumps({
            "value": sol.value,
            "method": sol.method,
            "thresholds": sol.thresholds(),
            "sigma2": [float(v) for v in sol.sigma2],
            "solve_seconds": sol.solve_seconds,
            "structure_ok": bool(sol.structure_ok.all()),
            "model_hash": params.hash(),
            "out": args.out,
        }))
        return 0
    print(f"{sol.method}: E V_0 = {sol.value:.4f}  ({sol.solve_seconds:.3f} s, (s,S) structure at every t: "
          f"{'yes' if sol.structure_ok.all() else 'NO'})")
    print(f"{'t':>3} {'s_t':>8} {'S_t':>8} {'sigma_t^2':>10}")
    for row, v in zip(sol.thresholds(), sol.sigma2, strict=True):
        s = "never" if row["s"] is None else f"{row['s']:.3f}"
        print(f"{row['t']:>3} {s:>8} {row['S']:>8.3f} {v:>10.4f}")
    if args.out:
        print(f"table saved to {args.out}")
    return 0
