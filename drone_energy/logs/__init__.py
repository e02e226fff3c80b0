"""Recordings of real flights as missions: readers per format, one extraction (`series`).

`load(paths, ...)` picks the reader from each path: a directory or `.mcap`
file is a rosbag2 bag (`logs.rosbag`). Every reader returns
`series.BatterySeries`, cut into `series.Flight`s on the step grid.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from drone_energy.errors import ConfigError
from drone_energy.logs.series import MIN_JUMP, BatterySeries, Flight, flights
from msg_adapters.battery import OcvCurve

__all__ = ["MIN_JUMP", "BatterySeries", "Flight", "ReadOptions", "flights", "kind_of", "load", "read_series"]


@dataclass(frozen=True)
class ReadOptions:
    """How a recording becomes missions (the `fit`/`replay`/`calibrate` options)."""

    step_seconds: float = 1.0  # seconds per decision step (the belief_node's step_period)
    battery_topic: str | None = None  # bags: glob of the BatteryState topics (default: every one)
    recharge_topic: str = "recharge_cmd"  # bags: the command topic, relative to the battery's namespace
    min_jump: float = MIN_JUMP  # % points: a larger rise between readings is a charge
    ocv: OcvCurve = OcvCurve()  # the voltage fallback's curve


def kind_of(path: str | Path) -> str:
    """The reader for a path: rosbag (a directory or .mcap file)."""
    p = Path(path)
    if p.is_dir() or p.suffix.lower() == ".mcap":
        return "rosbag"
    raise ConfigError(f"{p}: unknown recording (a rosbag2 bag directory or .mcap file)")


def read_series(path: str | Path, opts: ReadOptions) -> list[BatterySeries]:
    from drone_energy.logs import rosbag

    if not Path(path).exists():
        raise ConfigError(f"{path}: no such recording")
    kind_of(path)
    return rosbag.read(path, opts.battery_topic, opts.recharge_topic, opts.ocv)


def load(paths: list[str] | list[Path], opts: ReadOptions) -> list[Flight]:
    """Every flight of every recording, in the order given."""
    out: list[Flight] = []
    for path in paths:
        for s in read_series(path, opts):
            out.extend(flights(s, opts.step_seconds, opts.min_jump))
    return out
