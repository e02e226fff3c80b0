"""Battery series from an ArduPilot dataflash log (.bin), through pymavlink's DFReader.

Per battery instance (`BAT.Inst`; logs before 4.0 have `BAT`/`BAT2` or `CURR`):
the percent is `RemPct` when logged (ArduPilot's own remaining estimate),
else 100 (1 - CurrTot / BATT_CAPACITY) from the consumed mAh, else the
voltage through the OCV curve (the belief_node's fallback; 0 V is unknown).
Stamps are `TimeUS` (since boot). Flying intervals come from `ARM.ArmState`
(or the ARMED / DISARMED events `EV.Id` 10 / 11): the time disarmed is on the
ground. Reset events (the fit splits the mission there,
`drone_energy.logs.series`): a received MAV_CMD_BATTERY_RESET (`MAVC.Cmd`
42651, what our bridge and SITL scripts send for a "charge", and what a ground
station sends to correct the gauge or after a pack swap; up or down), a text
message (`MSG`) matching `RESET_TEXT` (a battery reset, swap or change), and
a fall of the battery's consumed charge `CurrTot` by more than `MAH_DROP` (its
coulomb counter was reset: it only grows while flying).

`cut` keeps the battery-relevant messages of a log (the FMT/FMTU/UNIT/MULT
definitions and BAT, BCL, CURR, POWR, MODE, EV, ARM, MAVC, CMD, MSG, ERR,
PARM) byte for byte, so a flight log of tens of MB becomes a small
DFReader-readable .bin to share or commit.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

from drone_energy.errors import ConfigError
from drone_energy.logs.series import BatterySeries
from msg_adapters.battery import OcvCurve, decode_percent

#: MAV_CMD_BATTERY_RESET
BATTERY_RESET = 42651
#: ArduPilot's LogEvent ids (AP_Logger/LogStructure.h)
EV_ARMED, EV_DISARMED = 10, 11
US = 1000  # ns per microsecond
#: A text message that says a battery was reset, swapped or changed.
RESET_TEXT = re.compile(r"\bbatt(ery)?\b.*\b(reset|swap(ped)?|changed|replaced)\b", re.IGNORECASE)
#: A fall of CurrTot larger than this (mAh) is a reset of the coulomb counter.
MAH_DROP = 1.0
DEFINITIONS = ("FMT", "FMTU", "UNIT", "MULT")
KEEP = ("BAT", "BCL", "CURR", "POWR", "MODE", "EV", "ARM", "MAVC", "CMD", "MSG", "ERR", "PARM")


def _open(path: str | Path):
    from pymavlink import DFReader

    try:
        return DFReader.DFReader_binary(str(path), zero_time_base=True)
    except Exception as exc:  # noqa: BLE001 - DFReader raises many types on a bad file
        raise ConfigError(f"{path}: not a readable dataflash log ({type(exc).__name__}: {exc})") from None


def read(path: str | Path, ocv: OcvCurve | None = None) -> list[BatterySeries]:
    ocv = ocv or OcvCurve()
    r = _open(path)
    capacity = math.nan
    rows: dict[str, list[tuple[int, float, str | None]]] = {}
    arm: list[tuple[int, bool]] = []
    events: list[tuple[int, bool]] = []
    resets: list[tuple[int, str]] = []
    consumed: dict[str, float] = {}  # battery -> last CurrTot
    own: dict[str, list[tuple[int, str]]] = {}  # battery -> its coulomb counter's resets
    while True:
        m = r.recv_match(type=["BAT", "BAT2", "CURR", "ARM", "EV", "MAVC", "MSG", "PARM"])
        if m is None:
            break
        kind = m.get_type()
        t = int(getattr(m, "TimeUS", 0)) * US
        if kind == "PARM":
            if m.Name == "BATT_CAPACITY":
                capacity = float(m.Value)
        elif kind == "ARM":
            arm.append((t, bool(m.ArmState)))
        elif kind == "EV":
            if m.Id in (EV_ARMED, EV_DISARMED):
                events.append((t, m.Id == EV_ARMED))
        elif kind == "MAVC":
            if int(m.Cmd) == BATTERY_RESET:
                resets.append((t, "battery reset"))
        elif kind == "MSG":
            if RESET_TEXT.search(str(m.Message)):
                resets.append((t, "battery reset"))
        else:
            name = f"{kind}[{int(getattr(m, 'Inst', 0))}]" if kind == "BAT" else kind
            used = getattr(m, "CurrTot", None)
            if used is not None:
                last = consumed.get(name)
                if last is not None and float(used) < last - MAH_DROP:
                    own.setdefault(name, []).append((t - 1, "gauge reset"))  # just before the reading that shows it
                consumed[name] = float(used)
            rows.setdefault(name, []).append((t, *_percent(m, capacity, ocv)))
    flying = _intervals(arm or events, r)
    out = []
    for name, rs in sorted(rows.items()):
        rejected: dict[str, int] = {}
        for _, _, why in rs:
            if why is not None:
                rejected[why] = rejected.get(why, 0) + 1
        out.append(BatterySeries(name=f"{Path(path).name}:{name}", source="dataflash",
                                 stamps=np.array([x[0] for x in rs], dtype=np.int64),
                                 percents=np.array([x[1] for x in rs]), flying=flying,
                                 resets=sorted(resets + own.get(name, [])),
                                 rejected=rejected))
    return out


def _percent(m, capacity: float, ocv: OcvCurve) -> tuple[float, str | None]:
    rem = getattr(m, "RemPct", None)
    if rem is not None:
        fraction = float(rem) / 100.0
    elif math.isfinite(capacity) and capacity > 0 and getattr(m, "CurrTot", None) is not None:
        fraction = 1.0 - float(m.CurrTot) / capacity
    else:
        fraction = math.nan  # the voltage decides
    value, why, _ = decode_percent(fraction, float(getattr(m, "Volt", math.nan)), ocv)
    return (math.nan if value is None else value), why


def _intervals(changes: list[tuple[int, bool]], r) -> list[tuple[int, int]] | None:
    if not changes:
        return None
    out: list[tuple[int, int]] = []
    start: int | None = None
    for t, armed in sorted(changes):
        if armed and start is None:
            start = t
        elif not armed and start is not None:
            out.append((start, t))
            start = None
    if start is not None:
        out.append((start, 2**62))
    return out


def cut(src: str | Path, dst: str | Path, keep: tuple[str, ...] = KEEP) -> dict[str, int]:
    """Write the definitions and the `keep` messages of a log, byte for byte and in order; counts per type."""
    r = _open(src)
    wanted = [(name, r.name_to_id[name]) for name in (*DEFINITIONS, *keep) if name in r.name_to_id]
    spans = sorted((ofs, r.formats[mid].len, name) for name, mid in wanted for ofs in r.offsets[mid])
    data = r.data_map
    counts: dict[str, int] = {}
    with open(dst, "wb") as f:
        for ofs, length, name in spans:
            f.write(data[ofs:ofs + length])
            counts[name] = counts.get(name, 0) + 1
    return counts
