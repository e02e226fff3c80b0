"""A recorded 3-drone lockstep mission: read back by rosbags and mcap, replayed, fitted, played back.

One module-scoped mission (sim_node + 3 belief_nodes + recorder_node, separate
processes, real rclpy); every test reads the same bag.
"""

from __future__ import annotations

import json
import math
import signal
import subprocess
import sys

import numpy as np
import pytest
import rclpy
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile
from ros_probe import exe
from rosbags.rosbag2 import Reader as RosbagsReader
from rosbags.typesys import Stores, get_typestore
from std_msgs.msg import Float64MultiArray

from drone_energy import bag, mission
from drone_energy.config import load_file
from drone_energy.evaluate import draw, simulate
from drone_energy.policies import TablePolicy, policy_from_spec
from msg_adapters.battery import gauge_channel
from msg_adapters.runtime import parse_belief

SEED, DRONES, STEPS = 5, 3, 50
CLI = [sys.executable, "-m", "drone_energy.cli"]
TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


def _stop(procs, p) -> int:
    return procs.stop(p, signal.SIGINT)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """(bag path, policy table path, sim result) of one lockstep mission."""
    from conftest import Processes, _wait_until

    tmp = tmp_path_factory.mktemp("mission")
    params, options = load_file(None)
    table = tmp / "dp.json"
    policy_from_spec("dp", params, options).save(table)
    out = tmp / "bag"
    procs = Processes()
    try:
        status = tmp / "recorder.json"
        rec = procs.start([exe("recorder_node"), "--ros-args", "-p", f"output:={out}", "-p", f"expect_drones:={DRONES}",
                           "-p", "flush_period:=0.2", "-p", "poll_period:=0.1", "-p", f"status_file:={status}"])
        nodes = [procs.start([exe("belief_node"), "--ros-args", "-r", f"__ns:=/drone_{i}", "-p", f"policy:={table}"])
                 for i in range(DRONES)]
        # The recorder hears the belief_nodes before the mission; the sim waits for it on its own topics.
        outputs = {f"/drone_{i}/{t}" for i in range(DRONES) for t in ("belief", "recharge_cmd")}
        _wait_until(lambda: status.is_file() and outputs <= set(json.loads(status.read_text())["matched"]),
                    timeout=60, what="recorder matched to every belief_node")
        result = tmp / "result.json"
        sim = procs.start([exe("sim_node"), "--ros-args", "-p", f"drones:={DRONES}", "-p", f"seed:={SEED}",
                           "-p", f"result_file:={result}", "-p", "step_timeout:=30.0", "-p", "extra_subscribers:=1"])
        sim_out, _ = sim.communicate(timeout=180)
        assert sim.returncode == 0, sim_out
        want = {f"/drone_{i}/{t}": STEPS for i in range(DRONES) for t in ("belief", "recharge_cmd", "true_level")}

        def complete() -> bool:
            try:
                got = bag.BagReader(out).count()
            except bag.BagError:
                return False
            return all(got.get(t, 0) >= n for t, n in want.items())

        _wait_until(complete, timeout=30, what="every step's messages flushed to the bag")
        for n in nodes:
            assert _stop(procs, n) == 0
        assert _stop(procs, rec) == 0
    finally:
        procs.stop_all()
    return out, table, json.loads(result.read_text())


def test_every_message_read_back_by_rosbags_and_mcap(recorded):
    out, table, result = recorded
    params, _ = load_file(None)
    _, _, tr = simulate(params, TablePolicy.load(table, expect=params), draw(params, DRONES, SEED),
                        channel=gauge_channel, keep=True)
    # rosbags: every belief, command and true level, with the values the core computes offline
    with RosbagsReader(out) as r:
        got: dict[str, list] = {}
        for c, _, raw in r.messages():
            got.setdefault(c.topic, []).append(TYPESTORE.deserialize_cdr(raw, c.msgtype))
    for i in range(DRONES):
        beliefs = [parse_belief(m) for m in got[f"/drone_{i}/belief"]]
        assert [b["step"] for b in beliefs] == list(range(STEPS))
        assert [b["charge"] for b in beliefs] == tr.action[i].tolist()
        assert [b["mean"] for b in beliefs] == tr.mean[i].tolist()
        assert [b["reading"] for b in beliefs] == tr.reading[i].tolist()
        assert [m.data for m in got[f"/drone_{i}/recharge_cmd"]] == np.float32(tr.action[i]).tolist()
        truth = [dict(zip(("step", "level", "reading", "cost"), m.data, strict=True)) for m in got[f"/drone_{i}/true_level"]]
        assert [t["level"] for t in truth] == tr.level[i].tolist()
        assert [t["cost"] for t in truth] == tr.cost[i].tolist()
        stamps = {m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in got[f"/drone_{i}/battery_state"]}
        assert len(stamps) == STEPS  # every step's reading (re-sends repeat a stamp)
        pcts = sorted({float(np.float32(m.percentage)) * 100.0 for m in got[f"/drone_{i}/battery_state"]})
        assert set(tr.reading[i].tolist()) <= set(pcts)
    assert "/diagnostics" in got
    # the mcap reader + mcap_ros2 decoder sees the same messages
    decoded: dict[str, list] = {}
    for f in bag.bag_files(out):
        with open(f, "rb") as fh:
            for _, ch, _, m in make_reader(fh, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
                decoded.setdefault(ch.topic, []).append(m)
    assert {t: len(v) for t, v in decoded.items()} == {t: len(v) for t, v in got.items()}
    for i in range(DRONES):
        assert [parse_belief(m)["charge"] for m in decoded[f"/drone_{i}/belief"]] == tr.action[i].tolist()


def test_replay_reports_zero_mismatches_and_the_costs(recorded):
    out, table, result = recorded
    p = subprocess.run([*CLI, "replay", str(out), "--policy", str(table), "--json"], capture_output=True, text=True)
    assert p.returncode == 0, p.stdout + p.stderr
    rep = json.loads(p.stdout)
    assert rep["missions"] == DRONES and rep["steps"] == DRONES * STEPS and rep["mismatches"] == 0 and rep["gaps"] == 0
    for m, d in zip(rep["per_mission"], result["per_drone"], strict=True):
        assert m["namespace"] == d["drone"] and m["commands_recorded"] and m["readings_checked"]
        assert m["cost"] == pytest.approx(d["discounted_cost"], rel=1e-12)
        assert m["cost_steps"] > 40 and m["cost_mismatches"] == 0


def test_replay_with_another_policy_fails(recorded):
    out, _, _ = recorded
    p = subprocess.run([*CLI, "replay", str(out), "--policy", "static:30,60"], capture_output=True, text=True)
    assert p.returncode == 1
    assert "mismatches" in p.stdout and " 0 mismatches" not in p.stdout


def test_fit_writes_a_config_that_solve_runs(recorded, tmp_path):
    out, _, _ = recorded
    cfg = tmp_path / "fitted.yaml"
    p = subprocess.run([*CLI, "fit", str(out), "--out", str(cfg), "--json"], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    f = json.loads(p.stdout)
    assert f["missions"] == DRONES and f["readings"] == DRONES * STEPS
    assert abs(f["estimates"]["mean_consumption"] - 3.0) < 4 * f["stderr"]["mean_consumption"]
    s = subprocess.run([*CLI, "solve", "--config", str(cfg), "--json"], capture_output=True, text=True)
    assert s.returncode == 0, s.stderr
    assert math.isfinite(json.loads(s.stdout)["value"])


def test_publish_drives_a_belief_node_from_the_bag(recorded, procs, wait_until):
    """Play drone 0's readings into a fresh belief_node: it decides what the recorded one decided."""
    out, table, _ = recorded
    recorded_charges = [b["charge"] for b in mission.missions(mission.load([out])["/drone_0"])[0].beliefs]
    node = procs.start([exe("belief_node"), "--ros-args", "-r", "__ns:=/drone_0", "-p", f"policy:={table}",
                        "-p", "miss_after:=0.0", "-p", "battery_qos:=default", "-p", "qos_depth:=1000"])
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    try:
        probe = rclpy.create_node("probe", context=ctx)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(probe)
        got: list[float] = []
        probe.create_subscription(Float64MultiArray, "/drone_0/belief", lambda m: got.append(parse_belief(m)["charge"]),
                                  QoSProfile(depth=100))
        wait_until(lambda: (ex.spin_once(timeout_sec=0.05), probe.count_publishers("/drone_0/belief") > 0)[1],
                   timeout=30, what="belief_node up")
        player = procs.start([*CLI, "replay", str(out), "--publish", "--rate", "5", "--topics", "/drone_0/battery_state",
                              "--wait-subscribers", "30"])
        wait_until(lambda: (ex.spin_once(timeout_sec=0.05), len(got) >= STEPS)[1], timeout=60, what="50 decisions")
        assert player.wait(timeout=60) == 0, player.stdout.read()
        assert got[:STEPS] == recorded_charges
        probe.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)
    assert procs.stop(node) == 0
