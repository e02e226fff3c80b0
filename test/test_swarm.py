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
    # no fault injected: no step may be predict-only (the JSON leaves out empty lists), nothing unexplained
    assert not any({"missed_steps", "expected_missed", "unexpected"} & set(r) for r in s["per_drone"])
    assert s["timing"] == {"miss_after": 0.0, "max_lead_steps": 0.0, "step_period": 1.0}  # lockstep: stamps number steps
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


def test_free_running_mission_with_the_watchdog_on_matches_offline(tmp_path):
    """Free mode: a step every 0.2 s on the wall clock (stamps 0.2 s apart), the belief nodes' watchdog
    (miss_after 1.5 periods) and stamp lead check (3 periods) on. The tolerance: a decision that came after
    its step closed (the sim's clock does not wait on a loaded machine) is charged 0, and the node's watchdog
    may take a step predict-only only where the sim's record shows that step disturbed (its decision late, or
    its reading sent half a period late), at most 10 % of a drone's steps (swarm/expected.py FREE_SHARE);
    given those steps every decision and every cost must equal the vectorized evaluator's exactly."""
    steps = 40
    code, s = _swarm("--drones", "3", "--steps", str(steps), "--seed", "2", "--mode", "free", "--rate", "5",
                     "--no-record", "--run-dir", str(tmp_path / "run"))
    assert code == 0, s["errors"]
    assert s["timing"] == {"miss_after": 1.5, "max_lead_steps": 3.0, "step_period": 0.2}
    assert s["decisions_match"] and s["ok"] and s["total_cost"] == s["offline_total_cost"]
    sim = json.loads((tmp_path / "run" / "sim_result.json").read_text())
    assert sim["step_period"] == 0.2 and len(sim["step_closed"]) == steps
    for r, row in zip(s["per_drone"], sim["per_drone"], strict=True):
        assert r["cost_match"] and r["replay_match"] and r["decisions_received"] == steps
        missed = set(r.get("missed_steps", []))
        assert missed == set(r.get("expected_missed", [])) and len(missed) <= steps // 10
        assert r["stragglers"] == len(row["straggler_steps"]) <= steps // 10


def test_an_unexplained_straggler_fails_the_run(tmp_path):
    """Lockstep with a step timeout far below a decision's round trip: the sim gives up on drones that did
    nothing wrong. No fault explains those stragglers, so the run fails (exit 1) and says so."""
    code, s = _swarm("--drones", "3", "--steps", "60", "--no-record", "--step-timeout", "0.0005",
                     "--run-dir", str(tmp_path / "run"))
    assert code == 1 and not s["ok"]
    assert s["stragglers"] > 0 and any("stragglers no fault explains" in e for e in s["errors"]), s["errors"]
    # the decisions and costs still equal the offline mission's with those steps uncharged: only the stragglers
    # fail (a drone that also lost a reading on this busy a machine took that step predict-only: it fails anyway)
    assert all(r["decisions_match"] and r["cost_match"] for r in s["per_drone"] if "missed_steps" not in r)
    assert not s["decisions_match"]  # the run's verdict: every drone ok


def test_grouped_nodes_through_a_discovery_server(tmp_path):
    run = tmp_path / "run"
    code, s = _swarm("--drones", "4", "--group", "2", "--steps", "15", "--discovery", "server", "--no-record",
                     "--run-dir", str(run))
    assert code == 0, s["errors"]
    assert s["belief_processes"] == 2 and s["discovery"] == "server" and s["decisions_match"]
    assert not any("missed_steps" in r or r["stragglers"] for r in s["per_drone"])  # no fault, no missed step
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
    assert lost["stragglers"] == 12 - 5  # the sim reported every step it missed, as the fault schedule expects
    assert "unexpected" not in lost and not any("no fault explains" in e for e in s["errors"])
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
    assert not any("missed_steps" in r for r in s["per_drone"])  # restored from its belief, it missed no step


def test_sigkilled_recorder_leaves_a_readable_bag(tmp_path):
    record = tmp_path / "bag"
    # Killed well after the recorder's first flush (every 0.5 s): on the events executor 150 lockstep steps of
    # 2 drones could take less than that, and the bag was empty.
    code, s = _swarm("--drones", "2", "--steps", "1000", "--record-dir", str(record), "--kill-recorder-at", "600",
                     "--run-dir", str(tmp_path / "run"))
    assert code == 0, s["errors"]
    assert s["fault_killed"] == ["recorder"] and s["decisions_match"]
    assert not any("missed_steps" in r or r["stragglers"] for r in s["per_drone"])  # the drones never noticed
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
