"""Battery series from a rosbag2 MCAP bag written by any tool (our recorder, rosbags, ros2 bag).

Every topic of type sensor_msgs/msg/BatteryState (or those matching
`battery_topic`, a shell glob) is one vehicle; its namespace is the topic's
parent (`/drone_3/battery_state` -> `/drone_3`, `/mavros/battery` ->
`/mavros`). Readings are decoded as the belief_node decodes them
(`msg_adapters.battery.read_battery_state`: `percentage`, NaN or negative
meaning unknown (MAVROS sends -0.01), then the voltage through the
open-circuit-voltage curve; the stamp is header.stamp, the receive time when
it is zero). The vehicle's recharge commands are `<ns>/<recharge_topic>`
(std_msgs Float32 or Float64, % points to add) when recorded. A battery whose
`power_supply_status` says CHARGING is on the ground: those periods are not
flying (a charge at their end). A change of `serial_number` or
`design_capacity`, or of `capacity` by more than 10 % (`CAPACITY_CHANGE`),
between two messages is a battery swap (a new
pack): a reset event, the fit splits the mission there
(`drone_energy.logs.series`).
"""

from __future__ import annotations

import fnmatch
from pathlib import Path

from drone_energy.bag import BagReader
from drone_energy.logs.series import BatterySeries
from drone_energy.mission import natural
from msg_adapters.battery import OcvCurve, read_battery_state

BATTERY_TYPE = "sensor_msgs/msg/BatteryState"
COMMAND_TYPES = ("std_msgs/msg/Float32", "std_msgs/msg/Float64")
#: sensor_msgs/BatteryState.POWER_SUPPLY_STATUS_CHARGING
CHARGING = 1
#: A relative change of BatteryState.capacity beyond this between two messages is a new pack.
CAPACITY_CHANGE = 0.1


def _namespace(topic: str) -> str:
    return topic.rsplit("/", 1)[0] or "/"


def battery_topics(topics: dict[str, str], pattern: str | None = None) -> list[str]:
    """The BatteryState topics of a bag (those matching `pattern` if given)."""
    found = [t for t, ty in topics.items() if ty == BATTERY_TYPE and (pattern is None or fnmatch.fnmatchcase(t, pattern))]
    return sorted(found, key=natural)  # /drone_2 before /drone_10


def read(path: str | Path, battery_topic: str | None = None, recharge_topic: str = "recharge_cmd",
         ocv: OcvCurve | None = None) -> list[BatterySeries]:
    """One BatterySeries per battery topic of the bag."""
    ocv = ocv or OcvCurve()
    reader = BagReader(path)
    topics = reader.topics
    batteries = battery_topics(topics, battery_topic)
    cmd_of: dict[str, str] = {}
    for b in batteries:
        c = recharge_topic if recharge_topic.startswith("/") else f"{_namespace(b).rstrip('/')}/{recharge_topic}"
        if topics.get(c) in COMMAND_TYPES:
            cmd_of[b] = c
    rows: dict[str, dict] = {b: {"stamps": [], "pct": [], "arr": [], "status": [], "rej": {}, "pack": [], "resets": []}
                             for b in batteries}
    cmds: dict[str, list[tuple[int, float]]] = {c: [] for c in cmd_of.values()}
    for rec, msg in reader.messages([*batteries, *cmds]):
        if rec.topic in cmds:
            cmds[rec.topic].append((rec.log_time, float(msg.data)))
            continue
        r = read_battery_state(msg, ocv, rec.log_time)
        row = rows[rec.topic]
        row["stamps"].append(r.stamp_ns)
        row["pct"].append(float("nan") if r.percent is None else r.percent)
        row["arr"].append(rec.log_time)
        row["status"].append(int(msg.power_supply_status))
        pack = _pack(msg)
        if row["pack"] and _new_pack(row["pack"][-1], pack):
            row["resets"].append((rec.log_time - 1, "battery swap"))  # just before the new pack's first reading
        row["pack"].append(pack)
        if r.reason is not None:
            row["rej"][r.reason] = row["rej"].get(r.reason, 0) + 1
    out = []
    for b in batteries:
        row = rows[b]
        if not row["stamps"]:
            continue
        out.append(BatterySeries(
            name=_namespace(b), source=f"rosbag {Path(path).name}:{b}", stamps=row["stamps"], percents=row["pct"],
            arrival=row["arr"], commands=cmds[cmd_of[b]] if b in cmd_of else None,
            flying=_not_charging(row["arr"], row["status"]), resets=row["resets"], rejected=row["rej"]))
    return out


def _pack(msg) -> tuple[str, float, float]:
    """What identifies the pack: serial number, capacity, design capacity (NaN / empty: not reported)."""
    return (str(msg.serial_number), float(msg.capacity), float(msg.design_capacity))


def _new_pack(old: tuple[str, float, float], new: tuple[str, float, float]) -> bool:
    """A reported identity changed (a field reported in both messages and different)."""
    if old[0] and new[0] and old[0] != new[0]:
        return True
    # design capacity: any change (NaN and 0 mean unknown); the measured capacity a smart battery
    # re-learns drifts slowly, so only a change beyond CAPACITY_CHANGE is a new pack
    if old[2] > 0 and new[2] > 0 and old[2] != new[2]:
        return True
    return old[1] > 0 and new[1] > 0 and abs(new[1] - old[1]) > CAPACITY_CHANGE * old[1]


def _not_charging(times: list[int], status: list[int]) -> list[tuple[int, int]] | None:
    """Intervals between CHARGING periods (None when the battery never says CHARGING)."""
    if CHARGING not in status:
        return None
    out: list[tuple[int, int]] = []
    start: int | None = None
    for t, st in zip(times, status, strict=True):
        if st != CHARGING and start is None:
            start = t
        elif st == CHARGING and start is not None:
            out.append((start, t))
            start = None
    if start is not None:
        out.append((start, times[-1] + 1))
    return out


def decoded_percents(log, ocv: OcvCurve | None = None) -> set[float]:
    """Percent values the belief_node decodes from a drone's recorded BatteryState messages (`mission.DroneLog`)."""
    ocv = ocv or OcvCurve()
    out: set[float] = set()
    for t, msg in log.battery:
        r = read_battery_state(msg, ocv, t)
        if r.percent is not None:
            out.add(r.percent)
    return out
