"""`drone-energy swarm`: real processes (sim_node, belief_nodes, recorder_node) on real rclpy.

Every run claims its own ROS_DOMAIN_ID (DRONE_ENERGY_DOMAIN_RANGE) and the
runner is a child process, so the tests can interrupt and kill it.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
from pathlib import Path

from drone_energy import bag
from drone_energy.supervisor import pid_alive

CLI = [sys.executable, "-m", "drone_energy.cli", "swarm"]


_pid_alive = pid_alive


def _children(run: Path) -> dict[int, str]:
    lines = (run / "logs" / "children.tsv").read_text().split("\n")
    return {int(p): name for p, name in (line.split("\t") for line in lines if line)}


def _swarm(*args: str, timeout: float = 240) -> tuple[int, dict]:
    proc = subprocess.run([*CLI, *args, "--json"], capture_output=True, text=True, timeout=timeout)
    lines = proc.stdout.strip().splitlines()
    assert lines, proc.stderr[-2000:]
    return proc.returncode, json.loads(lines[-1])


def test_mission_matches_offline_and_is_recorded(tmp_path):
    record, run = tmp_path / "bag", tmp_path / "run"
    code, s = _swarm("--drones", "3", "--steps", "20", "--seed", "5", "--record-dir", str(record), "--run-dir", str(run),
                     "--baseline", "failsafe:30")
    assert code == 0, s["errors"]
    assert s["drones"] == 3 and s["decisions_match"] and s["ok"]
    assert s["total_cost"] == s["offline_total_cost"]
    assert all(r["cost"] == r["offline_cost"] and r["replay_match"] and r["stragglers"] == 0 for r in s["per_drone"])
    assert s["baseline"]["total_cost"] > s["total_cost"]  # the failsafe pays more on the same draws
    assert s["teardown_sigkilled"] == []
    # every child, the monitor among them, ended cleanly
    assert {c["name"]: c["returncode"] for c in s["processes"]["children"]} == {
        "belief_0": 0, "belief_1": 0, "belief_2": 0, "recorder": 0, "swarm_monitor": 0, "sim_node": 0}
    assert not any(_pid_alive(p) for p in _children(run))
    reader = bag.BagReader(record)
    assert reader.incomplete == []
    counts = reader.count()
    for i in range(3):
        assert counts[f"/drone_{i}/belief"] == 20 and counts[f"/drone_{i}/true_level"] == 20
        assert counts[f"/drone_{i}/battery_state"] >= 20  # the sim may re-send a reading to a slow drone
    mission = json.loads((record / "mission.json").read_text())
    assert [d["cost"] for d in mission["drones"]] == [r["cost"] for r in s["per_drone"]]


def test_free_running_mission_matches_offline_with_its_late_steps(tmp_path):
    """Free mode: a step every 0.2 s; a decision after its step's deadline is charged 0 offline too."""
    code, s = _swarm("--drones", "3", "--steps", "10", "--seed", "2", "--mode", "free", "--rate", "5", "--no-record",
                     "--run-dir", str(tmp_path / "run"))
    assert code == 0, s["errors"]
    assert s["decisions_match"] and s["ok"] and s["total_cost"] == s["offline_total_cost"]
    assert all(r["cost_match"] and r["replay_match"] and r["decisions_received"] == 10 for r in s["per_drone"])


def test_grouped_nodes_through_a_discovery_server(tmp_path):
    run = tmp_path / "run"
    code, s = _swarm("--drones", "4", "--group", "2", "--steps", "15", "--discovery", "server", "--no-record",
                     "--run-dir", str(run))
    assert code == 0, s["errors"]
    assert s["belief_processes"] == 2 and s["discovery"] == "server" and s["decisions_match"]
    assert s["total_cost"] == s["offline_total_cost"]
    names = set(_children(run).values())
    assert {"discovery_server", "belief_group_0-1", "belief_group_2-3", "sim_node"} <= names
    assert not any(_pid_alive(p) for p in _children(run))


def _start_long_mission(tmp_path, wait_until):
    record, run = tmp_path / "bag", tmp_path / "run"
    proc = subprocess.Popen([*CLI, "--drones", "2", "--steps", "5000", "--record-dir", str(record), "--run-dir", str(run)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True)
    sim_log = run / "logs" / "sim_node.log"
    try:
        wait_until(lambda: sim_log.is_file() and "mission started" in sim_log.read_text(), timeout=120,
                   what="mission start")
        wait_until(lambda: (record / "metadata.yaml").is_file() and sum(bag.BagReader(record).count().values()) > 20,
                   timeout=30, what="the recorder flushing messages")
    except BaseException:
        proc.kill()  # a 5000-step mission must not outlive a failed start (its children follow: parent-death signal)
        proc.wait()
        raise
    return proc, record, run


def test_interrupted_runner_leaves_no_child_and_a_finished_bag(tmp_path, wait_until):
    proc, record, run = _start_long_mission(tmp_path, wait_until)
    try:
        proc.send_signal(signal.SIGINT)  # what Ctrl-C in a terminal does
        out, _ = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 130, out[-2000:]
    assert "interrupted" in out
    assert not any(_pid_alive(p) for p in _children(run))
    reader = bag.BagReader(record)
    assert reader.incomplete == []  # the recorder finished the bag on SIGINT
    assert reader.count()["/drone_0/belief"] > 0
    assert json.loads((run / "summary.json").read_text())["interrupted"]


def test_sigkilled_runner_takes_its_children_along(tmp_path, wait_until):
    proc, record, run = _start_long_mission(tmp_path, wait_until)
    try:
        pids = _children(run)
    finally:
        proc.kill()  # no teardown code runs: the kernel's parent-death signal must do it
        proc.wait(timeout=10)
    wait_until(lambda: not any(_pid_alive(p) for p in pids), timeout=30, what="every child gone")
    assert bag.BagReader(record).incomplete == []  # the recorder finished the bag on SIGTERM


def test_killed_belief_node_is_reported_and_the_mission_goes_on(tmp_path):
    code, s = _swarm("--drones", "3", "--steps", "12", "--no-record", "--kill-drone", "1@4", "--step-timeout", "0.5",
                     "--run-dir", str(tmp_path / "run"))
    assert code == 1 and not s["ok"]
    assert s["fault_killed"] == ["belief_1"]
    lost = s["per_drone"][1]
    assert not lost["decisions_match"] and lost["first_missing_step"] == 5  # it died right after publishing step 4
    assert lost["stragglers"] == 12 - 5  # the sim reported every step it missed
    others = [s["per_drone"][i] for i in (0, 2)]
    assert all(r["decisions_match"] and r["cost"] == r["offline_cost"] for r in others)
    assert s["mismatched_drones"] == [1]


def test_restarted_belief_node_recovers_from_its_last_belief(tmp_path):
    code, s = _swarm("--drones", "3", "--steps", "25", "--no-record", "--restart-drone", "2@5",
                     "--run-dir", str(tmp_path / "run"))
    assert code == 0, s["errors"]
    (r,) = s["restarts"]
    assert r["drone"] == 2 and r["recovered"] and r["restored_step"] == 6  # it died right after publishing step 5
    assert s["decisions_match"] and s["total_cost"] == s["offline_total_cost"] and s["stragglers"] == 0


def test_sigkilled_recorder_leaves_a_readable_bag(tmp_path):
    record = tmp_path / "bag"
    # Killed well after the recorder's first flush (every 0.5 s): on the events executor 150 lockstep steps of
    # 2 drones could take less than that, and the bag was empty.
    code, s = _swarm("--drones", "2", "--steps", "1000", "--record-dir", str(record), "--kill-recorder-at", "600",
                     "--run-dir", str(tmp_path / "run"))
    assert code == 0, s["errors"]
    assert s["fault_killed"] == ["recorder"] and s["decisions_match"]
    assert s["bag_recovered"]  # the file the recorder never finished, rewritten up to its last flushed chunk
    reader = bag.BagReader(record)
    assert reader.incomplete == []
    beliefs = [m for _, m in reader.messages(["/drone_0/belief"])]
    assert 0 < len(beliefs) < 1000
    assert [int(m.data[0]) for m in beliefs] == list(range(len(beliefs)))  # a clean prefix of the mission


def test_bad_options_are_one_line_errors(tmp_path, capsys):
    from drone_energy.cli import main

    (tmp_path / "bag").mkdir()
    (tmp_path / "bag" / "x").write_text("keep me")
    assert main(["swarm", "--drones", "2", "--record-dir", str(tmp_path / "bag")]) == 2
    assert "never overwritten" in capsys.readouterr().err
    assert (tmp_path / "bag" / "x").read_text() == "keep me"
    assert main(["swarm", "--drones", "0", "--no-record"]) == 2
    assert main(["swarm", "--drones", "2", "--group", "2", "--restart-drone", "0@3", "--no-record"]) == 2
