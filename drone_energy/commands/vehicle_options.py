"""Command-line options for the vehicle of the way home (docs/concepts/way_home.md)."""

from __future__ import annotations

import argparse

from drone_energy.way_home import Vehicle


def add_vehicle_options(parser: argparse.ArgumentParser) -> None:
    d = Vehicle()
    g = parser.add_argument_group("vehicle (the way home)")
    g.add_argument("--step-period", type=float, default=d.step_period, metavar="S",
                   help=f"seconds per model step, the nodes' step_period (default {d.step_period:g})")
    g.add_argument("--mission-speed", type=float, default=d.mission_speed, metavar="M_S",
                   help=f"speed along the mission, m/s (default {d.mission_speed:g})")
    g.add_argument("--return-speed", type=float, default=d.return_speed, metavar="M_S",
                   help=f"speed of the return home, m/s (default {d.return_speed:g})")
    g.add_argument("--descent-time", type=float, default=d.descent_time, metavar="S",
                   help=f"seconds of the final descent and landing (default {d.descent_time:g})")
    g.add_argument("--rate-per-second", type=float, metavar="PCT",
                   help="% of the pack per second in flight (default: mean_consumption / step period)")


def vehicle_of(args: argparse.Namespace) -> Vehicle:
    return Vehicle(step_period=args.step_period, mission_speed=args.mission_speed, return_speed=args.return_speed,
                   descent_time=args.descent_time, rate_per_second=args.rate_per_second)


def vehicle_flags(vehicle: Vehicle) -> str:
    """The options that rebuild `vehicle` (only those that differ from the defaults), for a "made by" line."""
    default = Vehicle()
    out = ""
    for key in ("step_period", "mission_speed", "return_speed", "descent_time", "rate_per_second"):
        value = getattr(vehicle, key)
        if value != getattr(default, key):
            out += f" --{key.replace('_', '-')} {value:g}"
    return out
