"""Where charging may happen: within a radius of home or of a configured pad."""

from __future__ import annotations

import math
from dataclasses import dataclass

from drone_energy.autopilot.vehicle import Position

EARTH_RADIUS_M = 6_371_008.8  # mean Earth radius (IUGG)


def distance_m(a: Position, b: Position) -> float:
    """Great-circle (haversine) distance in m."""
    p1, p2 = math.radians(a.lat), math.radians(b.lat)
    dp, dl = p2 - p1, math.radians(b.lon - a.lon)
    h = math.sin(dp / 2) ** 2 + math.cos(p1) * math.cos(p2) * math.sin(dl / 2) ** 2
    return 2 * EARTH_RADIUS_M * math.asin(min(1.0, math.sqrt(h)))


def parse_pads(texts: list[str]) -> tuple[Position, ...]:
    """'lat,lon' strings (deg) as positions; raises ValueError with the bad entry."""
    pads = []
    for text in texts:
        if not text.strip():
            continue
        try:
            lat, lon = (float(v) for v in text.split(","))
        except ValueError:
            raise ValueError(f"charging pad {text!r} is not 'lat,lon' in degrees") from None
        if not (-90 <= lat <= 90 and -180 <= lon <= 180):
            raise ValueError(f"charging pad {text!r} is outside -90..90, -180..180")
        pads.append(Position(lat, lon))
    return tuple(pads)


@dataclass(frozen=True)
class SiteCheck:
    radius: float = 15.0  # m
    home_is_site: bool = True
    pads: tuple[Position, ...] = ()

    def __post_init__(self) -> None:
        if not (math.isfinite(self.radius) and self.radius > 0):
            raise ValueError(f"site_radius must be a positive number of m, got {self.radius!r}")
        if not self.home_is_site and not self.pads:
            raise ValueError("no charging site: set home_is_site or give charging_pads")

    def check(self, where: Position | None, home: Position | None) -> tuple[bool, str]:
        """(at a charging site, what the check saw)."""
        if where is None or not where.known:
            return False, "position unknown"
        sites = [("home", home)] if self.home_is_site and home is not None and home.known else []
        sites += [(f"pad {i}", p) for i, p in enumerate(self.pads)]
        if not sites:
            return False, "home position unknown and no pad configured"
        name, d = min(((n, distance_m(where, p)) for n, p in sites), key=lambda x: x[1])
        if d <= self.radius:
            return True, f"{d:.1f} m from {name}"
        return False, f"{d:.0f} m from {name} (radius {self.radius:.0f} m)"
