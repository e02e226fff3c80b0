"""`drone-energy fit BAG...`: estimate the model's noise parameters from recorded missions."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import yaml

from drone_energy.commands.common import add_config_option, load
from drone_energy.errors import ConfigError
from drone_energy.fit import FIELDS, fit


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("fit", help="fit Dbar, sigma_D, sigma_eta, xbar0, sigma_x0 to recorded missions")
    p.add_argument("bags", nargs="+", metavar="BAG", help="bag directories (or .mcap files)")
    add_config_option(p)
    p.add_argument("--out", metavar="FILE", help="write a config YAML with the fitted model (for solve --config)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from drone_energy import mission

    base, options = load(args)
    logs = mission.load(args.bags)
    found = [m for log in logs.values() for m in mission.missions(log)]
    used = [m for m in found if not m.gaps()]
    if not used:
        raise ConfigError(f"no complete mission with belief messages in {', '.join(args.bags)}")
    readings, charges = mission.arrays(used)
    f = fit(readings, charges, base=base)
    out = {"bags": args.bags, "missions": len(used), "skipped_missions_with_gaps": len(found) - len(used),
           **f.summary(), "out": args.out}
    if args.out:
        write_config(Path(args.out), f.params, options, f, args.bags)
    if args.json:
        print(json.dumps(out))
        return 0
    print(f"{len(used)} missions ({f.readings} readings, {f.steps} steps max) from {len(args.bags)} bag(s); "
          f"log-likelihood {f.log_likelihood:.2f}{'' if f.converged else ' (optimizer did not converge: ' + f.message + ')'}")
    print(f"{'parameter':<10} {'config key':<18} {'estimate':>10} {'std err':>9}")
    for key, sym in FIELDS:
        print(f"{sym:<10} {key:<18} {f.estimates[key]:>10.4f} {f.stderr[key]:>9.4f}")
    if args.out:
        print(f"config written to {args.out} (drone-energy solve --config {args.out})")
    return 0


def write_config(path: Path, params, solver: dict, f, bags: list[str]) -> None:
    """A config with the fitted model: section (solver: kept), estimates and SEs as comments."""
    lines = [f"# drone-energy fit {' '.join(bags)}: maximum likelihood from {f.drones} missions, {f.readings} readings",
             "# estimate +/- standard error:"]
    lines += [f"#   {key} ({sym}) = {f.estimates[key]:.6g} +/- {f.stderr[key]:.3g}" for key, sym in FIELDS]
    data = {"model": params.to_dict()}
    if solver:
        data["solver"] = solver
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text("\n".join(lines) + "\n" + yaml.safe_dump(data, sort_keys=False))
    except OSError as exc:
        raise ConfigError(f"{path}: cannot write ({exc.strerror or exc})") from None
