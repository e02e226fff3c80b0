"""Planned missions: waypoint files to the distance from home at every model step.

Reads a QGroundControl `.plan` (JSON, `mission.items` with `plannedHomePosition`)
or a `QGC WPL 110` waypoint file (item 0 is home; tab- or space-separated
`seq current frame command p1 p2 p3 p4 lat lon alt autocontinue`). The NAV
commands a distance needs are understood:

* 16 WAYPOINT (p1 = hold seconds), 19 LOITER_TIME (p1 = seconds), 18 LOITER_TURNS
  (flown as a pass through the point), 22 TAKEOFF (lat/lon 0: where it is),
  21 LAND (the mission ends there), 20 RETURN_TO_LAUNCH (flies home at the
  return speed, the mission ends there);
* any command above 80 (DO_*, CONDITION_*, ...) carries no position and is skipped;
* anything else (17 LOITER_UNLIM, complex items such as surveys) is refused with
  a one-line MissionFileError naming the file and the item.

The path is flown straight between points at the vehicle's mission speed; the
distance is horizontal (an equirectangular projection about home, metres).
`distances` samples it at t * step_period for t = 0 .. T (T steps); after the last
item the drone stays where the mission left it.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from drone_energy.errors import ConfigError
from drone_energy.way_home import Vehicle

EARTH_RADIUS = 6_371_000.0  # m (mean radius; the projection error is far below a metre at mission scale)
WAYPOINT, LOITER_UNLIM, LOITER_TURNS, LOITER_TIME, RTL, LAND, TAKEOFF = 16, 17, 18, 19, 20, 21, 22
NAV_LAST = 80  # MAVLink NAV commands are below this; DO_ / CONDITION_ commands carry no position


class MissionFileError(ConfigError):
    """A mission file that cannot be read or has an item we do not fly."""


@dataclass(frozen=True)
class Leg:
    """Fly to (x, y) metres east/north of home at `speed` (None: the mission speed), then hold `hold` s."""

    x: float
    y: float
    hold: float = 0.0
    speed: float | None = None
    ends: bool = False  # LAND / RTL: the mission stops here


@dataclass(frozen=True)
class MissionPlan:
    name: str
    legs: tuple[Leg, ...]

    def timeline(self, vehicle: Vehicle) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Breakpoints (time s, x, y) of the piecewise-linear path, starting at home at t = 0."""
        ts, xs, ys = [0.0], [0.0], [0.0]
        for leg in self.legs:
            dist = math.hypot(leg.x - xs[-1], leg.y - ys[-1])
            ts.append(ts[-1] + dist / (leg.speed or vehicle.mission_speed))
            xs.append(leg.x)
            ys.append(leg.y)
            if leg.hold > 0:
                ts.append(ts[-1] + leg.hold)
                xs.append(leg.x)
                ys.append(leg.y)
            if leg.ends:
                break
        return np.array(ts), np.array(xs), np.array(ys)

    def duration(self, vehicle: Vehicle) -> float:
        return float(self.timeline(vehicle)[0][-1])

    def steps(self, vehicle: Vehicle) -> int:
        """Model steps the mission takes (at least 1)."""
        return max(1, math.ceil(self.duration(vehicle) / vehicle.step_period - 1e-9))

    def distances(self, vehicle: Vehicle, steps: int | None = None) -> np.ndarray:
        """Distance from home (m) at t * step_period, t = 0 .. steps (default: the mission's own steps)."""
        n = self.steps(vehicle) if steps is None else int(steps)
        ts, xs, ys = self.timeline(vehicle)
        when = vehicle.step_period * np.arange(n + 1)
        # np.interp holds the last point beyond the end: the drone stays where the mission left it.
        return np.hypot(np.interp(when, ts, xs), np.interp(when, ts, ys))


def _local(lat: float, lon: float, home: tuple[float, float]) -> tuple[float, float]:
    lat0, lon0 = home
    x = math.radians(lon - lon0) * EARTH_RADIUS * math.cos(math.radians(lat0))
    y = math.radians(lat - lat0) * EARTH_RADIUS
    return x, y


def _legs(items: list[tuple[int, list[float], float, float]], home: tuple[float, float], where: str,
          vehicle: Vehicle | None) -> tuple[Leg, ...]:
    """Items (command, params p1..p4, lat, lon) -> legs, in order."""
    legs: list[Leg] = []
    here = (0.0, 0.0)
    for i, (cmd, params, lat, lon) in enumerate(items):
        def pos(i=i, cmd=cmd, lat=lat, lon=lon) -> tuple[float, float]:
            if not (math.isfinite(lat) and math.isfinite(lon) and -90 <= lat <= 90 and -180 <= lon <= 180):
                raise MissionFileError(f"{where}: item {i} (command {cmd}) has no valid latitude/longitude")
            return _local(lat, lon, home)

        if cmd > NAV_LAST:
            continue
        if cmd in (WAYPOINT, LOITER_TIME, LOITER_TURNS):
            hold = float(params[0]) if cmd in (WAYPOINT, LOITER_TIME) and math.isfinite(params[0]) else 0.0
            here = pos()
            legs.append(Leg(*here, hold=max(0.0, hold)))
        elif cmd in (TAKEOFF, LAND):
            if not (lat == 0 and lon == 0):
                here = pos()
            legs.append(Leg(*here, ends=cmd == LAND))
            if cmd == LAND:
                break
        elif cmd == RTL:
            legs.append(Leg(0.0, 0.0, speed=vehicle.return_speed if vehicle else None, ends=True))
            break
        else:
            raise MissionFileError(f"{where}: item {i} has NAV command {cmd}, which we cannot turn into a path "
                                   "(supported: 16 waypoint, 18/19 loiter turns/time, 20 RTL, 21 land, 22 takeoff)")
    if not legs:
        raise MissionFileError(f"{where}: the mission has no waypoint")
    return tuple(legs)


def _plan_json(text: str, where: str, vehicle: Vehicle | None) -> MissionPlan:
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise MissionFileError(f"{where}: not a QGC WPL 110 file and not valid .plan JSON ({exc})") from None
    mission = doc.get("mission") if isinstance(doc, dict) else None
    if not isinstance(mission, dict) or not isinstance(mission.get("items"), list):
        raise MissionFileError(f"{where}: a .plan file needs a 'mission' object with an 'items' list")
    home = mission.get("plannedHomePosition")
    if not (isinstance(home, list) and len(home) >= 2 and all(isinstance(v, (int, float)) for v in home[:2])):
        raise MissionFileError(f"{where}: mission.plannedHomePosition must be [lat, lon, alt]")
    items = []
    for i, it in enumerate(mission["items"]):
        if not isinstance(it, dict):
            raise MissionFileError(f"{where}: mission item {i} is not an object")
        if it.get("type") != "SimpleItem":
            raise MissionFileError(f"{where}: mission item {i} is a {it.get('type')!r} "
                                   f"({it.get('complexItemType', 'complex item')}); only SimpleItem waypoints "
                                   "are supported (convert surveys to waypoints in QGroundControl)")
        params = it.get("params")
        cmd = it.get("command")
        if not isinstance(cmd, int) or not (isinstance(params, list) and len(params) == 7):
            raise MissionFileError(f"{where}: mission item {i} needs an integer 'command' and 7 'params'")
        vals = [math.nan if v is None else float(v) for v in params]
        items.append((cmd, vals[:4], vals[4], vals[5]))
    return MissionPlan(Path(where).name, _legs(items, (float(home[0]), float(home[1])), where, vehicle))


def _plan_wpl(text: str, where: str, vehicle: Vehicle | None) -> MissionPlan:
    rows = []
    for n, line in enumerate(text.splitlines()[1:], start=2):
        if not line.strip():
            continue
        f = line.split()
        if len(f) != 12:
            raise MissionFileError(f"{where}: line {n} has {len(f)} fields, a QGC WPL 110 item has 12")
        try:
            cmd = int(f[3])
            vals = [float(v) for v in f[4:11]]
        except ValueError:
            raise MissionFileError(f"{where}: line {n} has a field that is not a number") from None
        rows.append((cmd, vals[:4], vals[4], vals[5]))
    if not rows:
        raise MissionFileError(f"{where}: no items (item 0 must be home)")
    _, _, hlat, hlon = rows[0]
    if not (math.isfinite(hlat) and math.isfinite(hlon) and -90 <= hlat <= 90 and -180 <= hlon <= 180):
        raise MissionFileError(f"{where}: item 0 (home) has no valid latitude/longitude")
    return MissionPlan(Path(where).name, _legs(rows[1:], (hlat, hlon), where, vehicle))


def load(path: str | Path, vehicle: Vehicle | None = None) -> MissionPlan:
    """A mission from a `.plan` or `QGC WPL 110` file; one-line MissionFileError otherwise.

    `vehicle` gives the return speed of an RTL item (else it is flown at the mission speed).
    """
    where = str(path)
    try:
        text = Path(path).read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise MissionFileError(f"{where}: cannot read the mission file ({exc.__class__.__name__}: {exc})") from None
    first = text.lstrip().split("\n", 1)[0].strip()
    if first.startswith("QGC WPL"):
        if first.split()[-1] != "110":
            raise MissionFileError(f"{where}: {first!r}: only version 110 of the QGC WPL format is supported")
        return _plan_wpl(text, where, vehicle)
    return _plan_json(text, where, vehicle)


# ---------------------------------------------------------------- the experiment's shapes (local metres)


def out_and_back(reach: float = 600.0, trips: int = 3) -> MissionPlan:
    """Straight out to `reach` m and back, `trips` times."""
    return MissionPlan("out-and-back", tuple(Leg(x, 0.0) for _ in range(trips) for x in (reach, 0.0)))


def square_patrol(near: float = 100.0, far: float = 500.0, laps: int = 4) -> MissionPlan:
    """Laps of a square from (near, near) to (far, far): never at home, never past far * sqrt(2)."""
    corners = ((near, near), (far, near), (far, far), (near, far))
    return MissionPlan("square patrol", tuple(Leg(x, y) for _ in range(laps) for x, y in corners) + (Leg(near, near),))


def far_leg_late(loiter: float = 120.0, reach: float = 700.0, loiter_laps: int = 3) -> MissionPlan:
    """A square of side `loiter` about home flown `loiter_laps` times, then one leg out to `reach` m and back."""
    h = loiter / 2.0
    square = ((h, h), (-h, h), (-h, -h), (h, -h))
    legs = tuple(Leg(x, y) for _ in range(loiter_laps) for x, y in square)
    return MissionPlan("far leg late", legs + (Leg(reach, 0.0), Leg(0.0, 0.0)))
