"""`drone-energy fit RECORDING...`: estimate the model's noise parameters from recorded missions."""

from __future__ import annotations

import argparse
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from drone_energy import gof
from drone_energy.commands import recordings
from drone_energy.commands.common import add_config_option, load
from drone_energy.errors import ConfigError
from drone_energy.fit import FIELDS, Fit, innovations
from drone_energy.gof import Goodness
from drone_energy.logs import Flight
from drone_energy.mission import arrays
from drone_energy.model import ModelParams


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("fit", help="fit Dbar, sigma_D, sigma_eta, xbar0, sigma_x0 to recorded missions")
    p.add_argument("recordings", nargs="+", metavar="RECORDING",
                   help="bag directories (or .mcap/.db3 files), ArduPilot dataflash .bin, PX4 .ulg")
    add_config_option(p)
    p.add_argument("--out", metavar="FILE", help="write a config YAML with the fitted model (for solve --config)")
    p.add_argument("--qq", metavar="PNG", help="write the goodness-of-fit plot (QQ plot, autocorrelation)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    recordings.add_options(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    base, options = load(args)
    result = fit_recordings(args, base)
    f, good, rec = result.fit, result.goodness, result.recordings
    out = {"recordings": args.recordings, "missions": len(rec.missions), "belief_missions": len(rec.beliefs),
           "flights": [x.summary() for x in result.flights], "skipped_missions_with_gaps": rec.skipped,
           "fits": result.rounds, **f.summary(), "goodness_of_fit": good.summary(), "out": args.out}
    if args.out:
        write_config(Path(args.out), f.params, options, f, args.recordings, good.warnings)
    if args.qq:
        from drone_energy.calibration import goodness_plot

        goodness_plot(good, Path(args.qq), innovations(f.params, result.readings, result.charges))
    if args.json:
        print(json.dumps(out))
        return 0
    print(f"{len(rec.missions)} missions ({f.readings} readings, {f.steps} steps max) from "
          f"{len(args.recordings)} recording(s); log-likelihood {f.log_likelihood:.2f}"
          f"{'' if f.converged else ' (optimizer did not converge: ' + f.message + ')'}")
    for x in result.flights[:10]:
        print(f"  {x.name} #{x.index}: {x.steps} steps of {x.step_seconds:g} s, {x.summary()['readings']} readings, "
              f"{len(x.kinds)} charges ({describe_charges(x)})")
        for d in x.discontinuities():
            if d["kind"] not in ("command", "landing", "level jump"):  # resets, swaps, drops: not consumption
                at = "" if d["time_s"] is None else f" at {d['time_s']:.1f} s"
                levels = " -> ".join("?" if v is None else f"{v:.1f}" for v in (d["before"], d["after"]))
                print(f"    step {d['step']}{at}: {d['kind']} ({levels} %): split there")
    if len(result.flights) > 10:
        charges = sum(len(x.kinds) for x in result.flights)
        print(f"  ... {len(result.flights) - 10} more flights ({len(result.flights)} in all, {charges} charges)")
    print(f"{'parameter':<10} {'config key':<18} {'estimate':>10} {'std err':>9} {'95% interval':>20}")
    for key, sym in FIELDS:
        lo, hi = f.interval(key)
        note = " (fixed: not identified)" if key in f.fixed else " (at its bound 0)" if key in f.at_bound else ""
        print(f"{sym:<10} {key:<18} {f.estimates[key]:>10.4f} {f.stderr[key]:>9.4f} {f'[{lo:.3f}, {hi:.3f}]':>20}{note}")
    print_goodness(good)
    if args.out:
        print(f"config written to {args.out} (drone-energy solve --config {args.out})")
    return 0


@dataclass
class FitResult:
    fit: Fit
    goodness: Goodness
    recordings: recordings.Recordings
    flights: list[Flight]  # the missions from readings, with their charges as finally detected
    readings: np.ndarray
    charges: np.ndarray
    rounds: int  # fits done (charge detection refined with each fit)


def fit_recordings(args: argparse.Namespace, base: ModelParams) -> FitResult:
    """Load the recordings, fit (refining detected charges), check the fit."""
    from drone_energy.logs.charges import fit_flights

    rec = recordings.load(args)
    f, missions, rounds = fit_flights(rec.missions, base=base)
    flights = [m for m in missions if isinstance(m, Flight)]
    y, a = arrays(missions)
    good = gof.check(innovations(f.params, y, a), f.params.sd_observation, f.params.sd_consumption, y)
    return FitResult(f, good, rec, flights, y, a, rounds)


def describe_charges(x: Flight) -> str:
    kinds: dict[str, int] = {}
    for v in x.kinds.values():
        kinds[v] = kinds.get(v, 0) + 1
    return ", ".join(f"{n} {k}" for k, n in kinds.items()) or "none"


def print_goodness(good: Goodness) -> None:
    print(f"goodness of fit on {good.n} standardized innovations (N(0,1), independent, if the model holds):")
    for s in good.stats.values():
        print(f"  {s.name:<16} {s.value:>+8.3f}   expected {s.expected:+.1f}, z = {s.z:+6.1f}{'  <-' if s.flagged else ''}")
    for w in good.warnings:
        print(f"WARNING: {w}")
    if good.ok:
        print("  no departure from the Gaussian model found")


def write_config(path: Path, params, solver: dict, f, sources: list[str], warnings: list[str] = ()) -> None:
    """A config with the fitted model: section (solver: kept), estimates and SEs as comments."""
    lines = [f"# drone-energy fit {' '.join(map(str, sources))}: maximum likelihood from {f.drones} missions, "
             f"{f.readings} readings", "# estimate +/- standard error:"]
    lines += [f"#   {key} ({sym}) = {f.estimates[key]:.6g} +/- {f.stderr[key]:.3g}" for key, sym in FIELDS]
    lines += [f"# WARNING: {w}" for w in warnings]
    data = {"model": params.to_dict()}
    if solver:
        data["solver"] = solver
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text("\n".join(lines) + "\n" + yaml.safe_dump(data, sort_keys=False))
    except OSError as exc:
        raise ConfigError(f"{path}: cannot write ({exc.strerror or exc})") from None
