"""Recordings of real flights as battery series: one reader per format, one extraction.

The readers turn a log's messages into plain numbers (`drone_energy.logs.series.BatterySeries`),
decoding them as the belief_node does (`msg_adapters.battery`); the core's
`drone_energy.logs.series.flights` cuts them into missions.
`load(paths, ...)` picks the reader from each path: a directory or `.mcap`
file is a rosbag2 bag (`logs.rosbag`), `.bin` an ArduPilot dataflash log
(`logs.dataflash`, pymavlink), `.ulg` a PX4 ULog (`logs.ulog`, pyulog). Every reader returns
`BatterySeries`, cut into `Flight`s on the step grid.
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
    """The reader for a path: rosbag (a directory or .mcap file), dataflash (.bin) or ulog (.ulg)."""
    p = Path(path)
    if p.is_dir() or p.suffix.lower() in (".mcap", ".db3"):
        return "rosbag"
    if p.suffix.lower() in (".bin", ".ulg"):
        return "dataflash" if p.suffix.lower() == ".bin" else "ulog"
    raise ConfigError(f"{p}: unknown recording (a rosbag2 bag directory, .mcap or .db3 file, a dataflash .bin, a ULog .ulg)")


def read_series(path: str | Path, opts: ReadOptions) -> list[BatterySeries]:
    """The battery series of one recording, by the reader its kind takes."""
    if not Path(path).exists():
        raise ConfigError(f"{path}: no such recording")
    kind = kind_of(path)
    if kind == "dataflash":
        from msg_adapters.logs import dataflash

        return dataflash.read(path, opts.ocv)
    if kind == "ulog":
        from msg_adapters.logs import ulog

        return ulog.read(path, opts.ocv)
    from msg_adapters.logs import rosbag

    return rosbag.read(path, opts.battery_topic, opts.recharge_topic, opts.ocv)


def load(paths: list[str] | list[Path], opts: ReadOptions) -> list[Flight]:
    """Every flight of every recording, in the order given."""
    out: list[Flight] = []
    for path in paths:
        for s in read_series(path, opts):
            out.extend(flights(s, opts.step_seconds, opts.min_jump))
    return out
