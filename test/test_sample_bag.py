"""The shipped sample mission (bags/): small, readable by rosbags, replays with zero mismatches, fits.

The bag is the committed one, recorded on another machine: replaying it here is the cross-machine case a
user meets (record on the drone, replay on a laptop), so it is not regenerated at test time. The replay
compares recomputed floats within `replay.RTOL`/`ATOL` (docs/guide/recording.md "Replay tolerance"); the
tests below check both sides of that tolerance on the recorded data and on a decision at a threshold.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag2 import Reader as RosbagsReader

from drone_energy import bag, mission, replay
from drone_energy.config import load_file
from drone_energy.mission import Mission
from drone_energy.onboard import DroneController
from drone_energy.policies import StaticPolicy, policy_from_spec
from msg_adapters.logs.rosbag import decoded_percents

SAMPLE = Path(__file__).resolve().parent.parent / "bags" / "sample_4drones_seed1"
CLI = [sys.executable, "-m", "drone_energy.cli"]
FLOATS = ("mean", "variance", "charge")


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
    assert (rep["missions"], rep["steps"], rep["mismatches"], rep["gaps"], rep["boundary_steps"]) == (4, 200, 0, 0, 0)
    assert all(m["readings_checked"] and m["commands_recorded"] and m["cost_mismatches"] == 0 for m in rep["per_mission"])
    assert rep["tolerance"] == {"rtol": replay.RTOL, "atol": replay.ATOL}
    # 0 on the machine that recorded it, about 1e-11 on another CPU (the table's S_t in its last bits).
    assert 0 <= rep["max_difference"] < 1e3 * replay.ATOL and rep["max_relative_difference"] < 1e3 * replay.RTOL


@pytest.fixture(scope="module")
def dp_policy():
    params, options = load_file(None)
    return params, policy_from_spec("dp", params, options)


def _replay_perturbed(dp_policy, rel: float) -> list[replay.MissionResult]:
    """The sample replayed with every recorded mean, variance and charge scaled by 1 +/- rel (signs alternate)."""
    params, policy = dp_policy
    logs = mission.load([SAMPLE])
    for log in logs.values():
        for k, (_, b) in enumerate(log.beliefs):
            for name in FLOATS:
                b[name] *= 1 + (rel if k % 2 else -rel)
    return replay.replay(logs, params, policy, percents_of=decoded_percents)


def test_replay_passes_noise_below_the_tolerance(dp_policy):
    """Cross-machine noise (1e-12 relative, what another CPU gives) is no mismatch, and it is reported."""
    results = _replay_perturbed(dp_policy, 1e-12)
    assert [(r.steps, r.mismatches, r.gaps, r.boundary_steps) for r in results] == [(50, 0, 0, 0)] * 4
    worst = max(r.max_relative_difference for r in results)
    assert 0.5e-12 < worst < 1e-10  # the perturbation is seen, and nothing beyond it
    assert all(r.max_difference_at for r in results)


def test_replay_fails_a_difference_above_the_tolerance(dp_policy):
    """1e-7 relative (100x the tolerance, about a float32 rounding): every step mismatches, each once."""
    results = _replay_perturbed(dp_policy, 1e-7)
    assert [(r.decision_mismatches, r.boundary_steps) for r in results] == [(50, 0)] * 4
    assert min(r.max_relative_difference for r in results) > 10 * replay.RTOL


def test_replay_compares_discrete_fields_exactly(dp_policy):
    """A recorded missed_in_a_row or failsafe flag off by one is a mismatch: no tolerance on discrete parts."""
    params, policy = dp_policy
    logs = mission.load([SAMPLE])
    beliefs = [b for _, b in logs["/drone_0"].beliefs]
    beliefs[7]["missed_in_a_row"] += 1
    beliefs[20]["failsafe"] = 1.0 - beliefs[20]["failsafe"]
    results = replay.replay(logs, params, policy)
    # counted once each: after a mismatch the replay goes on from the recorded belief
    assert [r.decision_mismatches for r in results] == [2, 0, 0, 0]


def _recorded(params, policy, readings: np.ndarray) -> Mission:
    """A mission as a belief_node records it (the `belief` fields, float32 commands), made offline."""
    ctl = DroneController(params, policy)
    beliefs = []
    for t, y in enumerate(readings):
        d = ctl.decide(None if math.isnan(y) else float(y))
        beliefs.append({"step": float(t), "mean": d.mean, "variance": d.var, "charge": d.charge,
                        "accepted": float(d.accepted), "reading": d.reading, "missed_in_a_row": float(d.missed_in_a_row),
                        "failsafe": float(d.failsafe), "pad_mode": math.nan, "bought": math.nan})
    return Mission("/threshold", 0, beliefs, [float(np.float32(b["charge"])) for b in beliefs], [], 0, 0)


@pytest.mark.parametrize("shift, boundary, mismatches", [(1e-12, 1, 0), (1e-6, 0, 1)])
def test_a_decision_flipped_at_the_threshold(dp_policy, shift, boundary, mismatches):
    """The recorded mean sits exactly on the threshold s (no charge); the replay's threshold is s (1 + shift),
    as a table solved on another CPU can be: it charges. Within tolerance of the threshold that is a boundary
    step, not a mismatch; 1e-6 away (far beyond the tolerance) it is a mismatch. Either way once only."""
    params = dp_policy[0]
    readings = mission.missions(mission.load([SAMPLE])["/drone_0"])[0].readings()
    free = _recorded(params, StaticPolicy(0.0, 0.0), readings).beliefs  # no charges: the belief on its own
    means = [b["mean"] for b in free]
    k = next(t for t in range(1, len(means)) if means[t] < 40 and means[t] < min(means[:t]))
    low = means[k]  # every earlier mean lies above: steps 0..k-1 do not charge, step k is on the threshold
    rec = _recorded(params, StaticPolicy(low, 90.0), readings)
    assert rec.beliefs[k]["charge"] == 0.0 and rec.beliefs[k]["mean"] == low
    res = replay.replay_mission(rec, params, StaticPolicy(low * (1 + shift), 90.0))
    assert (res.boundary_steps, res.decision_mismatches, res.command_mismatches) == (boundary, mismatches, 0)
    assert f"step {k}:" in res.examples[0]
