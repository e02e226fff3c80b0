"""Battery series from a PX4 ULog file (pyulog).

Per `battery_status` instance: `remaining` (a fraction; negative or NaN is
unknown, then `voltage_v` through the OCV curve, as the belief_node's
fallback), stamped with the log's `timestamp` (microseconds since boot).
Flying intervals come from `vehicle_status.arming_state` (ARMED = 2): the
time disarmed is on the ground, its end a landing (a charge when the level
rose). Reset events (the fit splits the mission there, `drone_energy.logs.series`):
a battery swap (`connected` going from false to true, or a change of
`serial_number` or `capacity`: a new pack) and a gauge reset (`discharged_mah`
falling by more than `MAH_DROP`: the coulomb counter restarted).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from drone_energy.errors import ConfigError
from drone_energy.logs.series import BatterySeries
from msg_adapters.battery import OcvCurve, decode_percent

#: vehicle_status.arming_state of an armed vehicle (PX4's vehicle_status_s::ARMING_STATE_ARMED).
ARMED = 2
US = 1000  # ns per microsecond
#: A fall of discharged_mah larger than this (mAh; it only grows while flying) is a reset of the counter.
MAH_DROP = 1.0


def _field(data: dict, *names: str) -> np.ndarray | None:
    for n in names:
        if n in data:
            return np.asarray(data[n])
    return None


def armed_intervals(times_us: np.ndarray, states: np.ndarray, end_us: int) -> list[tuple[int, int]]:
    """[start, end) ns intervals where arming_state is ARMED."""
    out: list[tuple[int, int]] = []
    start: int | None = None
    for t, st in zip(times_us.tolist(), states.tolist(), strict=True):
        if st == ARMED and start is None:
            start = int(t)
        elif st != ARMED and start is not None:
            out.append((start * US, int(t) * US))
            start = None
    if start is not None:
        out.append((start * US, (int(end_us) + 1) * US))
    return out


def read(path: str | Path, ocv: OcvCurve | None = None) -> list[BatterySeries]:
    from pyulog import ULog

    ocv = ocv or OcvCurve()
    try:
        log = ULog(str(path), ["battery_status", "vehicle_status"])
    except Exception as exc:  # noqa: BLE001 - pyulog raises several types on a bad file
        raise ConfigError(f"{path}: not a readable ULog file ({type(exc).__name__}: {exc})") from None
    flying = None
    for d in log.data_list:
        if d.name == "vehicle_status" and "arming_state" in d.data:
            flying = armed_intervals(d.data["timestamp"], d.data["arming_state"], log.last_timestamp)
    out = []
    for d in sorted((d for d in log.data_list if d.name == "battery_status"), key=lambda d: d.multi_id):
        t = np.asarray(d.data["timestamp"], dtype=np.int64)
        remaining = _field(d.data, "remaining")
        volt = _field(d.data, "voltage_v", "voltage_filtered_v")
        if remaining is None and volt is None:
            continue
        pct, rejected = [], {}
        for i in range(t.size):
            frac = float(remaining[i]) if remaining is not None else math.nan
            v = float(volt[i]) if volt is not None else math.nan
            value, reason, _ = decode_percent(frac, v, ocv)
            pct.append(math.nan if value is None else value)
            if reason is not None:
                rejected[reason] = rejected.get(reason, 0) + 1
        resets = _resets(d.data, t)
        out.append(BatterySeries(name=f"{Path(path).name}:battery_status[{d.multi_id}]", source="ulog",
                                 stamps=t * US, percents=np.array(pct), flying=flying, resets=resets,
                                 rejected=rejected))
    return out


def _resets(data: dict, t: np.ndarray) -> list[tuple[int, str]]:
    """(time ns, what) of the pack swaps and gauge resets a battery_status instance shows (module doc)."""
    out: dict[int, str] = {}
    connected = _field(data, "connected")
    if connected is not None:
        c = connected.astype(bool)
        out.update({i: "battery swap" for i in range(1, c.size) if c[i] and not c[i - 1]})
    for name in ("serial_number", "capacity"):
        v = _field(data, name)
        if v is not None:
            last = 0  # a new pack: the field differs from its last reported value (0 = not reported)
            for i in range(v.size):
                if v[i] != 0:
                    if last != 0 and v[i] != last:
                        out[i] = "battery swap"
                    last = v[i]
    mah = _field(data, "discharged_mah")
    if mah is not None:
        m = mah.astype(float)
        for i in range(1, m.size):
            if m[i] < m[i - 1] - MAH_DROP and i not in out:
                out[i] = "gauge reset"
    return [(int(t[i]) * US - 1, what) for i, what in sorted(out.items())]  # just before the reading that shows it
