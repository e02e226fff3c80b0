"""Recordings as missions for `fit`, `replay` and `calibrate`: shared options and loading.

A bag with this package's `<ns>/belief` topics gives its complete missions
from the readings the belief_nodes used (`drone_energy.mission`); any other
recording (a bag of BatteryState topics only, a dataflash or ULog file) or
`--from-readings` goes through `drone_energy.logs` (readings on the step
grid, charges from commands or detected).
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field
from pathlib import Path

from drone_energy.errors import ConfigError
from drone_energy.logs import MIN_JUMP, Flight, flights
from drone_energy.mission import Mission
from msg_adapters.battery import DEFAULT_CELLS, OcvCurve
from msg_adapters.logs import ReadOptions, kind_of, read_series


def add_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("recordings without belief topics (or with --from-readings)")
    g.add_argument("--step-seconds", type=float, default=1.0, metavar="S",
                   help="seconds per decision step, the belief_node's step_period (default 1.0)")
    g.add_argument("--battery-topic", metavar="GLOB", help="bags: the BatteryState topics to use (default: every one)")
    g.add_argument("--recharge-topic", default="recharge_cmd", metavar="NAME",
                   help="bags: the recharge command topic, relative to the battery's namespace (default recharge_cmd)")
    g.add_argument("--min-jump", type=float, default=MIN_JUMP, metavar="PCT",
                   help=f"a rise of the level by more than this between readings is a charge (default {MIN_JUMP:g})")
    g.add_argument("--ocv-cells", type=int, default=DEFAULT_CELLS,
                   help=f"cells in series for the voltage fallback (default {DEFAULT_CELLS})")
    g.add_argument("--from-readings", action="store_true",
                   help="bags with belief topics: take the BatteryState readings instead")


def read_options(args: argparse.Namespace) -> ReadOptions:
    if not args.step_seconds > 0:
        raise ConfigError(f"--step-seconds must be > 0 (got {args.step_seconds})")
    if not args.min_jump > 0:
        raise ConfigError(f"--min-jump must be > 0 (got {args.min_jump})")
    if args.ocv_cells < 1:
        raise ConfigError(f"--ocv-cells must be >= 1 (got {args.ocv_cells})")
    return ReadOptions(args.step_seconds, args.battery_topic, args.recharge_topic, args.min_jump,
                       OcvCurve(cells=args.ocv_cells))


@dataclass
class Recordings:
    paths: list[str]
    beliefs: list[Mission] = field(default_factory=list)  # complete missions from belief topics
    skipped: int = 0  # belief missions with gaps (not used)
    flights: list[Flight] = field(default_factory=list)  # missions from readings
    unparsed: int = 0

    @property
    def missions(self) -> list:
        return [*self.beliefs, *self.flights]


def load(args: argparse.Namespace) -> Recordings:
    """Every mission of the recordings given (module doc); a one-line error when there is none."""
    from drone_energy import mission

    opts = read_options(args)
    rec = Recordings(list(args.recordings))
    for path in args.recordings:
        if not Path(path).exists():
            raise ConfigError(f"{path}: no such recording")
        if kind_of(path) == "rosbag" and not args.from_readings:
            logs = mission.load([path])
            found = [m for log in logs.values() for m in mission.missions(log)]
            if found:
                rec.beliefs += [m for m in found if not m.gaps()]
                rec.skipped += sum(1 for m in found if m.gaps())
                rec.unparsed += sum(len(log.bad) for log in logs.values())
                continue
        for s in read_series(path, opts):
            rec.flights += flights(s, opts.step_seconds, opts.min_jump)
    if not rec.missions:
        raise ConfigError(f"no mission in {', '.join(map(str, args.recordings))}: no battery readings "
                          "(check --battery-topic) and no complete mission with belief messages")
    return rec
