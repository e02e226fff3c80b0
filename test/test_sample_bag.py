"""The shipped sample mission (bags/): small, readable by rosbags, replays with zero mismatches, fits."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from rosbags.rosbag2 import Reader as RosbagsReader

from drone_energy import bag

SAMPLE = Path(__file__).resolve().parent.parent / "bags" / "sample_4drones_seed1"
CLI = [sys.executable, "-m", "drone_energy.cli"]


def test_sample_is_small_and_complete():
    assert sum(f.stat().st_size for f in SAMPLE.iterdir()) <= 2 * 2**20
    assert not bag.BagReader(SAMPLE).incomplete
    with RosbagsReader(SAMPLE) as r:
        counts = {c.topic: c.msgcount for c in r.connections}
    for i in range(4):
        assert all(counts[f"/drone_{i}/{t}"] == 50 for t in ("belief", "recharge_cmd", "true_level"))
        assert counts[f"/drone_{i}/battery_state"] >= 50


def test_sample_replays_with_zero_mismatches():
    p = subprocess.run([*CLI, "replay", str(SAMPLE), "--json"], capture_output=True, text=True)
    assert p.returncode == 0, p.stdout + p.stderr
    rep = json.loads(p.stdout)
    assert (rep["missions"], rep["steps"], rep["mismatches"], rep["gaps"]) == (4, 200, 0, 0)
    assert all(m["readings_checked"] and m["commands_recorded"] and m["cost_mismatches"] == 0 for m in rep["per_mission"])
