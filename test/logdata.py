"""Recordings of simulated flights with known parameters, written by other tools than ours.

* `write_rosbags_bag`: a rosbag2 bag (MCAP or sqlite3) written by the `rosbags` library
  with only `/drone_<i>/battery_state` (and, optionally,
  `/drone_<i>/recharge_cmd`), from the core's seeded draws under the optimal
  table (`evaluate.simulate`). Some readings are not sent, some say
  "unknown" (percentage NaN, voltage 0) and some give only the voltage
  (percentage -0.01, as MAVROS does), so the extraction's conventions are
  exercised; the simulation's channel decodes the very same fields
  (`msg_adapters.battery.decode_percent`), so the controller in the
  simulation saw exactly what the extraction reads back.

* `write_ulog`: one PX4 vehicle's long flight as a ULog file, written by
  pyulog's own writer (`ULog.write_ulog`; the log object is built from
  pyulog's message classes, as its parser builds them): `battery_status` at
  1 Hz (`remaining` = level + Gaussian noise per message, a fraction) and
  `vehicle_status.arming_state`. When the optimal table charges, the vehicle
  lands, disarms for a minute on the ground, swaps its battery (`connected`
  false, then true with the level raised by the charge) and takes off again.

    .venv/bin/python test/logdata.py     # regenerate test/data/ (the committed recordings)
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from drone_energy import evaluate
from drone_energy.model import ModelParams
from drone_energy.policies import TablePolicy
from drone_energy.solver import solve_exact
from msg_adapters.battery import OcvCurve, decode_percent, gauge_fraction

DATA = Path(__file__).resolve().parent / "data"
T0 = 1_750_000_000 * 1_000_000_000
TRUE = ModelParams(mean_consumption=3.0, sd_consumption=1.0, sd_observation=2.0, initial_mean=50.0, initial_sd=4.0)
SENT, NOT_SENT, UNKNOWN, VOLTAGE_ONLY = 0, 1, 2, 3


@dataclass
class Simulated:
    params: ModelParams
    kinds: np.ndarray  # (drones, steps) how each step's reading was sent
    percentage: np.ndarray  # the BatteryState fields sent (float32 values)
    voltage: np.ndarray
    trajectory: evaluate.Trajectory  # reading = what the controller saw (NaN: missed)


def simulate(drones: int, steps: int, seed: int, params: ModelParams = TRUE, lost: float = 0.05) -> Simulated:
    """A mission under the optimal table; the gauge's messages and what the controller decoded from them."""
    rng = np.random.default_rng(seed + 10**6)
    u = rng.random((drones, steps))
    kinds = np.where(u < lost, NOT_SENT, np.where(u < 2 * lost, UNKNOWN, np.where(u < 3 * lost, VOLTAGE_ONLY, SENT)))
    kinds[:, 0] = np.where(kinds[:, 0] == NOT_SENT, UNKNOWN, kinds[:, 0])  # step 0's stamp starts the step clock
    ocv = OcvCurve()
    pct = np.full((drones, steps), np.nan)
    volt = np.zeros((drones, steps))
    t = [0]

    def channel(y: np.ndarray) -> np.ndarray:
        k = kinds[:, t[0]]
        frac = gauge_fraction(y)
        v = np.float32(ocv.to_voltage(frac * 100.0)).astype(float)
        p = np.where(k == SENT, frac, np.where(k == VOLTAGE_ONLY, float(np.float32(-0.01)), np.nan))
        vv = np.where(k == VOLTAGE_ONLY, v, np.where(k == SENT, v, 0.0))
        pct[:, t[0]], volt[:, t[0]] = p, vv
        seen = []
        for kind, pi, vi in zip(k, p, vv, strict=True):
            value = decode_percent(float(pi), float(vi), ocv)[0] if kind != NOT_SENT else None
            seen.append(math.nan if value is None else value)
        t[0] += 1
        return np.array(seen)

    opt = TablePolicy.from_solution(solve_exact(params))
    _, _, tr = evaluate.simulate(params, opt, evaluate.draw(params, drones, seed=seed, steps=steps), keep=True,
                                 channel=channel)
    return Simulated(params, kinds, pct, volt, tr)


def write_rosbags_bag(path: Path, sim: Simulated, commands: bool = True, step_seconds: float = 10.0,
                      storage: str = "mcap", swaps: dict[int, tuple[int, float]] | None = None) -> Path:
    """Write the simulated mission as a rosbag2 bag (storage mcap or sqlite3) with the rosbags library (not our writer).

    `swaps`: drone -> (step, % points): from that step on the drone flies another pack (serial_number
    "pack-1" instead of "pack-0") whose readings differ by that much (a swap in a stop that is no step).
    """
    swaps = swaps or {}
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_JAZZY)
    T = ts.types
    battery, f32 = "sensor_msgs/msg/BatteryState", "std_msgs/msg/Float32"
    drones, steps = sim.kinds.shape
    period = int(round(step_seconds * 1e9))
    empty = np.array([], dtype=np.float32)
    plugin = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}[storage]
    with Writer(path, version=9, storage_plugin=plugin) as w:
        conns = {}
        for i in range(drones):
            conns[i, "b"] = w.add_connection(f"/drone_{i}/battery_state", battery, typestore=ts)
            if commands:
                conns[i, "c"] = w.add_connection(f"/drone_{i}/recharge_cmd", f32, typestore=ts)
        for k in range(steps):
            for i in range(drones):
                stamp = T0 + k * period
                if sim.kinds[i, k] != NOT_SENT:
                    sec, nsec = divmod(stamp, 1_000_000_000)
                    swapped = i in swaps and k >= swaps[i][0]
                    pct, volt = float(sim.percentage[i, k]), float(sim.voltage[i, k])
                    if swapped and pct >= 0:  # NaN stays unknown
                        pct = float(np.float32(min(max(pct + swaps[i][1] / 100, 0.0), 1.0)))
                    elif swapped and pct < 0:  # voltage only: the other pack's voltage is not simulated: unknown
                        pct, volt = math.nan, 0.0
                    msg = T[battery](
                        header=T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec),
                                                        frame_id=f"drone_{i}"),
                        voltage=volt, temperature=math.nan, current=math.nan, charge=math.nan,
                        capacity=math.nan, design_capacity=math.nan, percentage=pct,
                        power_supply_status=2, power_supply_health=1, power_supply_technology=3, present=True,
                        cell_voltage=empty, cell_temperature=empty, location="",
                        serial_number=f"pack-{int(swapped)}" if i in swaps else "")
                    w.write(conns[i, "b"], stamp + 2_000_000, ts.serialize_cdr(msg, battery))
                if commands:
                    cmd = T[f32](data=float(np.float32(sim.trajectory.action[i, k])))
                    w.write(conns[i, "c"], stamp + 5_000_000, ts.serialize_cdr(cmd, f32))
    return path


@dataclass
class Flown:
    levels: np.ndarray  # true level at each step
    charges: np.ndarray  # the charge decided at each step
    step_seconds: float


def write_ulog(path: Path, steps: int = 300, seed: int = 7, params: ModelParams = TRUE, step_seconds: float = 10.0,
               ground_seconds: float = 60.0) -> Flown:
    """A long PX4 flight with battery swaps (module doc), the table solved for its length; returns the truth."""
    import struct

    from pyulog import ULog

    from drone_energy.onboard import DroneController
    from drone_energy.policies import TablePolicy

    rng = np.random.default_rng(seed)
    params = params.replace(horizon=steps)
    d = evaluate.draw(params, 1, seed=seed, steps=steps)
    ctl = DroneController(params, TablePolicy.from_solution(solve_exact(params)), keep=False)
    x = float(d.x0[0])
    levels, charges = np.empty(steps), np.empty(steps)
    t_us = 5_000_000  # boot to first reading: 5 s
    bat: list[tuple] = []  # (timestamp us, voltage, remaining, connected): the battery_status field order
    status: list[tuple] = [(1_000_000, 1)]  # (timestamp us, arming_state): standby at boot, armed at 5 s
    status.append((t_us - 1000, 2))
    ocv = OcvCurve()
    per_step = int(step_seconds)
    half = per_step // 2
    seg_start, s_in_seg = t_us, 0  # the node's clock: step k of a segment takes stamps within start + (k +/- 1/2) P
    for t in range(steps):
        levels[t] = x
        y_first = x + float(d.noise[0, t])  # the step's first reading: the one the node uses
        offsets = range(0, half) if s_in_seg == 0 else range(-half, per_step - half)
        for j, off in enumerate(offsets):  # 1 Hz; the later readings of a step have their own noise
            y = y_first if j == 0 else x + params.sd_observation * float(rng.standard_normal())
            frac = float(np.float32(np.clip(y, 0, 100) / 100))
            bat.append((seg_start + (s_in_seg * per_step + off) * 1_000_000, float(ocv.to_voltage(y)), frac, 1))
        s_in_seg += 1
        a = ctl.decide(float(np.float32(np.clip(y_first, 0, 100) / 100)) * 100.0).charge
        charges[t] = a
        if a > 0 and t < steps - 1:  # land, disarm, swap, take off: the ground time is no step
            t_us = seg_start + (s_in_seg * per_step - half) * 1_000_000
            status.append((t_us, 1))
            for k in range(int(ground_seconds)):
                swapped = k >= ground_seconds / 2
                level = x + a if swapped else x
                connected = 0 if ground_seconds / 2 - 3 <= k < ground_seconds / 2 else 1
                bat.append((t_us + k * 1_000_000, 0.0 if not connected else float(ocv.to_voltage(level)),
                            -1.0 if not connected else float(np.float32(level / 100)), connected))
            t_us += int(ground_seconds) * 1_000_000
            status.append((t_us - 1000, 2))
            seg_start, s_in_seg = t_us, 0
        x = float(max(0.0, x + a - d.consumption[0, t]))
    t_us = seg_start + (s_in_seg * per_step) * 1_000_000

    log = ULog(None)
    log._start_timestamp = 0
    log._last_timestamp = t_us
    formats = {
        "battery_status": b"battery_status:uint64_t timestamp;float voltage_v;float remaining;uint8_t connected;",
        "vehicle_status": b"vehicle_status:uint64_t timestamp;uint8_t arming_state;",
    }
    log._message_formats = {name: ULog.MessageFormat(fmt, None) for name, fmt in formats.items()}
    for msg_id, (name, rows, pack) in enumerate((("battery_status", bat, "<QffB"), ("vehicle_status", status, "<QB"))):
        add = ULog._MessageAddLogged(struct.pack("<BH", 0, msg_id) + name.encode(), None, log._message_formats)
        add.buffer = bytearray(b"".join(struct.pack(pack, *r) for r in sorted(rows)))
        log._data_list.append(ULog.Data(add))
    log._msg_info_dict = {"sys_name": "PX4 (simulated by drone_energy test/logdata.py)"}
    log._msg_info_dict_types = {"sys_name": f"char[{len(log._msg_info_dict['sys_name'])}]"}
    log.write_ulog(str(path))
    return Flown(levels, charges, step_seconds)


def main() -> None:
    import shutil

    DATA.mkdir(exist_ok=True)
    sim = simulate(40, 50, seed=2026)
    for name, cmds in (("rosbags_cmd", True), ("rosbags_battery_only", False)):
        shutil.rmtree(DATA / name, ignore_errors=True)
        write_rosbags_bag(DATA / name, sim, commands=cmds)
        size = sum(f.stat().st_size for f in (DATA / name).iterdir())
        print(f"{DATA / name}: {size / 1024:.0f} KiB", file=sys.stderr)
    ulg = DATA / "px4_simulated.ulg"
    flown = write_ulog(ulg)
    np.savez(DATA / "px4_simulated_truth.npz", levels=flown.levels, charges=flown.charges)
    print(f"{ulg}: {ulg.stat().st_size / 1024:.0f} KiB, {int((flown.charges > 0).sum())} swaps", file=sys.stderr)


if __name__ == "__main__":
    main()
