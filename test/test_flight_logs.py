"""Flight logs: a PX4 ULog written by pyulog, an ArduPilot SITL dataflash log, and `calibrate` on them."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
import yaml
from logdata import DATA, write_ulog
from pyulog import ULog
from ros_probe import exe

from drone_energy.logs.charges import fit_flights
from drone_energy.nodes.belief_node import PARAMETERS
from msg_adapters import logs
from msg_adapters.logs import dataflash

CLI = [sys.executable, "-m", "drone_energy.cli"]
ULG = DATA / "px4_simulated.ulg"
SITL = DATA / "sitl_copter_cut.bin"
WANT = {"mean_consumption": 3.0, "sd_consumption": 1.0, "sd_observation": 2.0, "initial_mean": 50.0}


def test_ulog_flight_gives_its_landings_and_the_parameters():
    assert ULG.stat().st_size < 2 * 2**20
    raw = ULog(str(ULG))  # an ordinary ULog, as pyulog reads it
    assert {d.name for d in raw.data_list} == {"battery_status", "vehicle_status"}
    truth = np.load(DATA / "px4_simulated_truth.npz")
    (f,) = logs.load([ULG], logs.ReadOptions(step_seconds=10.0))
    assert f.steps == truth["levels"].size == 300 and f.summary()["readings"] == 300
    # every battery swap found at the step the table charged (disarmed minute on the ground: no steps)
    assert sorted(f.kinds) == np.flatnonzero(truth["charges"] > 0).tolist()
    assert set(f.kinds.values()) == {"battery swap"}  # each on the ground, between two armed intervals
    fit, found, _ = fit_flights([f])
    assert fit.fixed == ("initial_sd",)  # one flight: one start level, its spread is not identified
    for k, v in WANT.items():
        assert abs(fit.estimates[k] - v) < 4 * fit.stderr[k], k
    assert abs(fit.estimates["mean_consumption"] / 3.0 - 1) < 0.08


def test_ulog_writer_is_deterministic(tmp_path):
    """test/logdata.py regenerates the committed file byte for byte."""
    write_ulog(tmp_path / "again.ulg")
    assert (tmp_path / "again.ulg").read_bytes() == ULG.read_bytes()


def test_calibrate_writes_the_report_and_a_params_file_the_belief_node_runs(tmp_path, procs, wait_until):
    out = tmp_path / "cal"
    p = subprocess.run([*CLI, "calibrate", str(ULG), "--step-seconds", "10", "--out", str(out), "--max-risk", "0.05",
                        "--json"], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    s = json.loads(p.stdout)
    for name in ("report.md", "model.yaml", "table.json", "belief_node.yaml", "fit_check.png", "consumption.png",
                 "noise.png", "table.png"):
        assert (out / name).stat().st_size > 100, name
    report = (out / "report.md").read_text()
    for section in ("## Fitted model", "## Does the model fit?", "## The table", "## What the table would have done",
                    "max_risk = 0.05", "![consumption](consumption.png)"):
        assert section in report
    assert s["max_risk"] == 0.05 and "max_risk=0.05" in s["method"]
    table = json.loads((out / "table.json").read_text())
    assert table["constraint"]["max_risk"] == 0.05
    (w,) = s["what_if"]
    assert w["ours"]["critical"] <= w["recorded"]["critical"]  # the chance-constrained table is the safer
    node = yaml.safe_load((out / "belief_node.yaml").read_text())["/**"]["ros__parameters"]
    assert set(node) <= {prm.name for prm in PARAMETERS} and node["step_period"] == 10.0
    # the params file as the node takes it: it starts with the fitted model and the table
    log = tmp_path / "node.log"
    with open(log, "w") as fh:
        proc = procs.start([exe("belief_node"), "--ros-args", "-r", "__ns:=/drone_cal", "--params-file",
                            str(out / "belief_node.yaml")], stdout=fh)
        wait_until(lambda: "waiting for battery_state" in log.read_text() or proc.poll() is not None, timeout=60,
                   what="the belief_node started from the params file")
        assert proc.poll() is None, log.read_text()
        assert "step_period 10.0 s" in log.read_text()
        assert procs.stop(proc) == 0
    p = subprocess.run([*CLI, "calibrate", str(ULG), "--out", str(out)], capture_output=True, text=True)
    assert p.returncode == 2 and "not an empty directory" in p.stderr


@pytest.mark.skipif(not SITL.is_file(), reason="no SITL dataflash log committed")
def test_sitl_dataflash_log_is_read_and_its_gauge_flagged(tmp_path):
    assert SITL.stat().st_size < 2 * 2**20
    kept = dataflash.cut(SITL, tmp_path / "again.bin")  # the cut log is itself a dataflash log DFReader reads
    assert (tmp_path / "again.bin").read_bytes() == SITL.read_bytes() and kept["BAT"] > 100
    flights = logs.load([SITL], logs.ReadOptions(step_seconds=10.0))
    assert flights and sum(len(f.kinds) for f in flights) >= 1  # the battery resets between flights
    p = subprocess.run([*CLI, "fit", str(SITL), "--step-seconds", "10", "--json"], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    good = json.loads(p.stdout)["goodness_of_fit"]
    # SITL's gauge counts coulombs and logs whole percents: the fit must say it is not the Gaussian gauge
    assert not good["ok"] and any("whole percents" in w or "coulomb" in w for w in good["warnings"])

