"""A ULog that a real PX4 v1.15.2 SITL wrote (issue 23): `fit` recovers the drain rate that was set.

test/data/px4_sitl_drain300.ulg is the log of `scripts/sitl_check_px4.py --failsafe --sim-bat-drain 300`
(SIH quadrotor; SIM_BAT_DRAIN 300 s for 100 %, SIM_BAT_MIN_PCT 0, BAT1_V_LOAD_DROP 0, PX4's battery
failsafe RTL at BAT_CRIT_THR 0.20), cut by pyulog to battery_status and vehicle_status (the full log is
73 MB): from boot (3 s into the run) to the landing (313 s), battery_status at 5 Hz. The simulated pack loses
100 % / 300 s = 1/3 % a second while armed, so a 6 s step consumes 2 % points.
"""

from __future__ import annotations

import json
import subprocess
import sys

from logdata import DATA
from pyulog import ULog

from drone_energy.logs.charges import fit_flights
from msg_adapters import logs

ULG = DATA / "px4_sitl_drain300.ulg"
SIM_BAT_DRAIN = 300.0  # s for 100 %
STEP = 6.0  # s per decision step


def test_the_log_is_px4s_own():
    assert ULG.stat().st_size < 2 * 2**20
    raw = ULog(str(ULG))
    assert {d.name for d in raw.data_list} == {"battery_status", "vehicle_status"}
    assert raw.msg_info_dict["ver_sw"] == "4817c0618a1286846116e90c6eb8919efaa013cf"  # v1.15.2
    (bat,) = [d for d in raw.data_list if d.name == "battery_status"]
    seconds = (bat.data["timestamp"][-1] - bat.data["timestamp"][0]) / 1e6
    assert 4.5 < bat.data["timestamp"].size / seconds < 5.5  # about 5 Hz


def test_fit_recovers_sim_bat_drain():
    (flight,) = logs.load([ULG], logs.ReadOptions(step_seconds=STEP))
    fit, _found, _ = fit_flights([flight])
    want = 100.0 * STEP / SIM_BAT_DRAIN  # % points per step
    # measured 1.972 (-1.4 %); the bar is 15 %, this is the measured error with room for a refit
    assert abs(fit.estimates["mean_consumption"] / want - 1) < 0.05, fit.estimates
    drain = 100.0 * STEP / fit.estimates["mean_consumption"]
    assert abs(drain / SIM_BAT_DRAIN - 1) < 0.05, drain


def test_replay_runs_the_table_on_it():
    p = subprocess.run([sys.executable, "-m", "drone_energy.cli", "replay", str(ULG), "--step-seconds", str(STEP),
                        "--json"], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    (mission,) = json.loads(p.stdout)["what_if"]
    assert mission["steps"] >= 40 and mission["ours"]["failures"] == 0
