"""Recorded missions: a bag's per-drone topics as step sequences.

Reads a bag (`drone_energy.bag.BagReader`, messages decoded by mcap_ros2 from
the stored schemas, no ROS needed) and groups the runtime's topics by drone
namespace (docs/guide/runtime.md):

* `<ns>/belief` (Float64MultiArray `step|mean|variance|charge|accepted|reading|...`):
  one per step; a step that goes back (a reset_mission) starts a new mission;
* `<ns>/recharge_cmd` (Float32): one per step, in the same order as `belief`;
* `<ns>/true_level` (Float64MultiArray `step|level|reading|cost`): ground truth;
* `<ns>/battery_state` (BatteryState): the raw readings.

`Mission.readings()` / `charges()` are what `drone_energy.fit` and the replay
take: the reading each step used (NaN when predict-only) and the charge decided.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from drone_energy.bag import BagReader
from drone_energy.layouts import parse_belief, parse_true_level

TOPIC = re.compile(r"^(?P<ns>/.+)/(?P<name>battery_state|recharge_cmd|belief|true_level)$")


@dataclass
class DroneLog:
    """Every recorded message of one drone namespace, in log-time order."""

    namespace: str
    battery: list[tuple[int, Any]] = field(default_factory=list)  # (log time, decoded BatteryState)
    beliefs: list[tuple[int, dict[str, float]]] = field(default_factory=list)
    commands: list[tuple[int, float]] = field(default_factory=list)
    truth: list[tuple[int, dict[str, float]]] = field(default_factory=list)
    bad: list[str] = field(default_factory=list)  # messages that did not parse


@dataclass
class Mission:
    """One mission of one drone: its belief messages (step 0, 1, ...), commands and ground truth."""

    namespace: str
    index: int
    beliefs: list[dict[str, float]]
    commands: list[float]  # recharge_cmd values of these steps (float32), when recorded
    truth: list[dict[str, float]]  # true_level messages of this mission, when recorded
    start_time: int  # log time (ns) of the first belief
    end_time: int

    @property
    def steps(self) -> int:
        return len(self.beliefs)

    def readings(self) -> np.ndarray:
        """The reading each step used (NaN where predict-only)."""
        return np.array([b["reading"] if b["accepted"] else math.nan for b in self.beliefs], dtype=float)

    def charges(self) -> np.ndarray:
        """The charge decided at each step (float64, as the belief topic carries it)."""
        return np.array([b["charge"] for b in self.beliefs], dtype=float)

    def gaps(self) -> list[int]:
        """Steps missing from the recording (belief messages lost or not recorded)."""
        want = 0
        missing: list[int] = []
        for b in self.beliefs:
            s = int(b["step"])
            missing.extend(range(want, s))
            want = s + 1
        return missing


def load(paths: Iterable[str | Path]) -> dict[str, DroneLog]:
    """Per-namespace logs of the runtime's topics in one or more bags."""
    logs: dict[str, DroneLog] = {}
    for path in paths:
        reader = BagReader(path)
        wanted = [t for t in reader.topics if TOPIC.match(t)]
        for rec, msg in reader.messages(wanted):
            m = TOPIC.match(rec.topic)
            assert m is not None
            log = logs.setdefault(m["ns"], DroneLog(m["ns"]))
            name = m["name"]
            try:
                if name == "battery_state":
                    log.battery.append((rec.log_time, msg))
                elif name == "recharge_cmd":
                    log.commands.append((rec.log_time, float(msg.data)))
                elif name == "belief":
                    log.beliefs.append((rec.log_time, parse_belief(msg)))
                else:
                    log.truth.append((rec.log_time, parse_true_level(msg)))
            except (ValueError, AttributeError, IndexError) as exc:
                log.bad.append(f"{rec.topic} at {rec.log_time}: {exc}")
    for log in logs.values():
        for seq in (log.battery, log.beliefs, log.commands, log.truth):
            seq.sort(key=lambda x: x[0])
    return dict(sorted(logs.items(), key=lambda kv: natural(kv[0])))


def natural(name: str) -> list:
    """Sort key: names with their numbers compared as numbers (/drone_2 before /drone_10)."""
    return [int(x) if x.isdigit() else x for x in re.split(r"(\d+)", name)]


def _split(seq: list[tuple[int, dict[str, float]]]) -> list[list[tuple[int, dict[str, float]]]]:
    """Cut a step sequence where the step does not increase (a new mission)."""
    out: list[list] = []
    last = None
    for item in seq:
        step = int(item[1]["step"])
        if last is None or step <= last:
            out.append([])
        out[-1].append(item)
        last = step
    return out


def missions(log: DroneLog) -> list[Mission]:
    """The drone's missions, with commands matched by order and ground truth by time overlap."""
    groups = _split(log.beliefs)
    # recharge_cmd and belief are published together, one each per step: the k-th of each match.
    cmds = [c for _, c in log.commands] if len(log.commands) == len(log.beliefs) else None
    truth_groups = _split(log.truth)
    out: list[Mission] = []
    k = 0
    for i, g in enumerate(groups):
        start, end = g[0][0], g[-1][0]
        commands = cmds[k:k + len(g)] if cmds is not None else []
        k += len(g)
        best, overlap = [], -1
        for tg in truth_groups:
            ov = min(end, tg[-1][0]) - max(start, tg[0][0])
            if ov > overlap:
                best, overlap = tg, ov
        out.append(Mission(log.namespace, i, [b for _, b in g], commands, [t for _, t in best], start, end))
    return out


def arrays(all_missions: list[Mission]) -> tuple[np.ndarray, np.ndarray]:
    """(readings, charges) as (missions, max steps) arrays, padded with NaN readings and 0 charges."""
    if not all_missions:
        return np.empty((0, 0)), np.empty((0, 0))
    n = max(m.steps for m in all_missions)
    y = np.full((len(all_missions), n), math.nan)
    a = np.zeros((len(all_missions), n))
    for i, m in enumerate(all_missions):
        y[i, : m.steps] = m.readings()
        a[i, : m.steps] = m.charges()
    return y, a
