"""`drone-energy swarm --hosts`: one swarm over simulated hosts (network namespaces), radio faults, clean-up.

Real processes on real rclpy over UDP on veth links; needs root and iproute2 (skipped otherwise, with the
reason). The runner is a child process, so a test can SIGTERM it.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from drone_energy import bag
from drone_energy.supervisor import pid_alive
from drone_energy.swarm import hosts

REASON = hosts.unavailable()
pytestmark = pytest.mark.skipif(REASON is not None, reason=REASON or "")

CLI = [sys.executable, "-m", "drone_energy.cli", "swarm"]


def _swarm(*args: str, timeout: float = 240) -> tuple[int, dict]:
    proc = subprocess.run([*CLI, *args, "--json"], capture_output=True, text=True, timeout=timeout)
    lines = proc.stdout.strip().splitlines()
    assert lines, proc.stderr[-2000:]
    return proc.returncode, json.loads(lines[-1])


def _children(run: Path) -> dict[int, str]:
    lines = (run / "logs" / "children.tsv").read_text().split("\n")
    return {int(p): name for p, name in (line.split("\t") for line in lines if line)}


def test_three_hosts_with_a_link_down_match_offline(tmp_path):
    """Host 1's link goes down for 10 s: its drones miss those steps (predict-only, then the silence failsafe),
    the sim charges them nothing, the drones on host 2 never notice; afterwards host 1's drones carry on."""
    # 300 steps: the link goes down some steps after step 3 (the fault acts on the monitor's report, and a
    # 6-drone lockstep mission runs tens of steps per second: 50 steps later on a loaded machine), and the
    # drones must fly on after it.
    record, run, steps = tmp_path / "bag", tmp_path / "run", 300
    code, s = _swarm("--drones", "6", "--hosts", "3", "--steps", str(steps), "--seed", "3", "--record-dir",
                     str(record), "--run-dir", str(run), "--link-down", "1:3:10")
    assert code == 0, s["errors"]
    assert s["decisions_match"] and s["ok"] and s["total_cost"] == s["offline_total_cost"]
    h = s["hosts"]
    assert h["hosts"] == 3 and h["drone_host"] == [1, 2, 1, 2, 1, 2] and h["transports"].startswith("UDPv4 only")
    assert s["discovery_server"].startswith(h["ground_address"] + ":")
    [event] = h["link_events"]
    assert event["host"] == 1 and event["up_at"] - event["down_at"] >= 10.0
    sim = json.loads((run / "sim_result.json").read_text())["per_drone"]
    for r in s["per_drone"]:
        assert r["cost_match"] and r["replay_match"] and r["decisions_received"] == steps
        if h["drone_host"][r["drone"]] == 2:
            assert "missed_steps" not in r and r["stragglers"] == 0  # the other host is unaffected
        else:
            missed = r["missed_steps"]
            # A run of consecutive silent steps, long enough for the silence failsafe (5 by default) ...
            assert len(missed) >= 5 and missed == list(range(missed[0], missed[0] + len(missed)))
            # ... that the sim waited for in vain (a step a drone heard nothing of, it decided only after
            # the sim had moved on), and the drone decided the steps after it on time again.
            assert set(missed) <= set(sim[r["drone"]]["straggler_steps"]) and missed[-1] < steps - 2
            # ... and exactly the steps the runner's record of the cut expects (the reported ones only at its edges)
            assert missed == r["expected_missed"] and "unexpected" not in r
    for i in (0, 2, 4):
        assert sim[i]["straggler_steps"][-1] < steps - 2
        log = (run / "logs" / f"belief_{i}.log").read_text()
        assert "failsafe ON" in log and "failsafe OFF" in log  # the silence failsafe, and its end on a reading
    # Every packet between the hosts went over the veths: a link down stopped it (the missed steps above),
    # and the drone hosts' links carried the readings and decisions.
    assert all(c["tx_bytes"] > 10_000 and c["rx_bytes"] > 10_000 for c in h["link_bytes"])
    # The recorder on the ground host has every drone's whole mission, the late decisions among them.
    counts = bag.BagReader(record).count()
    assert all(counts[f"/drone_{i}/belief"] >= steps and counts[f"/drone_{i}/true_level"] == steps for i in range(6))
    assert all(c["returncode"] == 0 for c in s["processes"]["children"]) and s["teardown_sigkilled"] == []
    assert not any(pid_alive(p) for p in _children(run))
    assert set(h["namespaces_removed"]) and not set(h["namespaces_removed"]) & set(hosts.run_namespaces())


def test_packet_loss_on_a_host_matches_offline(tmp_path):
    """40 % of host 1's packets dropped for 5 s: lost readings are predict-only steps, late decisions charge 0."""
    code, s = _swarm("--drones", "4", "--hosts", "3", "--steps", "300", "--seed", "4", "--no-record",
                     "--run-dir", str(tmp_path / "run"), "--link-loss", "1:2:5:40")
    assert code == 0, s["errors"]
    assert s["decisions_match"] and s["ok"] and s["total_cost"] == s["offline_total_cost"]
    assert s["hosts"]["link_events"][0]["loss"] == 0.4
    assert all(r["stragglers"] == 0 for r in s["per_drone"] if s["hosts"]["drone_host"][r["drone"]] == 2)
    # lost readings only inside the loss window, as the runner recorded it; none on host 2
    assert all(r.get("missed_steps", []) == r.get("expected_missed", []) for r in s["per_drone"])
    assert not any("missed_steps" in r for r in s["per_drone"] if s["hosts"]["drone_host"][r["drone"]] == 2)


def _log_time(log: str, text: str) -> float:
    """The ROS log stamp (s) of the first line with `text`."""
    line = next(line for line in log.splitlines() if text in line)
    return float(line.split("]")[1].strip(" ["))


def test_free_mode_watchdog_takes_the_cut_off_steps_predict_only(tmp_path):
    """Free mode on the wall clock (5 steps/s; the belief nodes' watchdog and stamp lead check on), host 1's link
    down for 3 s: no reading reaches its drones, and no later reading either until the link is back, so their
    watchdog must take the cut-off steps predict-only on its own clock. Which steps those are comes from the
    runner's record of the cut and the sim's timeline (swarm/expected.py), not from the nodes; the only
    tolerance is at the cut's two edges (a reading sent within 0.1 s of it may or may not have crossed)."""
    steps, run = 120, tmp_path / "run"
    code, s = _swarm("--drones", "4", "--hosts", "3", "--mode", "free", "--rate", "5", "--steps", str(steps),
                     "--seed", "6", "--no-record", "--run-dir", str(run), "--link-down", "1:10:3")
    assert code == 0, s["errors"]
    assert s["timing"] == {"miss_after": 1.5, "max_lead_steps": 3.0, "step_period": 0.2}
    assert s["decisions_match"] and s["ok"] and s["total_cost"] == s["offline_total_cost"]
    h = s["hosts"]
    for r in s["per_drone"]:
        assert r["cost_match"] and r["replay_match"] and r["decisions_received"] == steps
        missed = r.get("missed_steps", [])
        assert missed == r.get("expected_missed", [])
        if h["drone_host"][r["drone"]] == 2:
            assert len(missed) <= steps // 10  # the free-mode allowance only: host 2 kept its link
            continue
        # 3 s at 0.2 s per step, less at most a step at each edge: one run of consecutive predict-only steps
        assert len(missed) >= 13 and missed == list(range(missed[0], missed[0] + len(missed)))
        log = (run / "logs" / f"belief_{r['drone']}.log").read_text()
        # The watchdog, not a later reading, took them: the silence failsafe (5 predict-only steps in a row) came
        # on during the cut, seconds before the first reading after it ended it.
        assert _log_time(log, "failsafe OFF") - _log_time(log, "failsafe ON") > 1.0


def test_sigterm_removes_the_hosts(tmp_path):
    run = tmp_path / "run"
    proc = subprocess.Popen([*CLI, "--drones", "2", "--hosts", "3", "--steps", "5000", "--no-record", "--run-dir",
                             str(run), "--json"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        # The mission has started once the sim runs; then the namespaces and every child are up.
        while not (run / "logs" / "sim_node.log").exists():
            assert proc.poll() is None and time.monotonic() < deadline, proc.stderr.read() if proc.poll() else ""
            time.sleep(0.05)
        ours = [n for n in hosts.run_namespaces() if n.startswith(f"{hosts.NS_PREFIX}{proc.pid}-")]
        assert len(ours) == 4, ours  # air + 3 hosts
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=90)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert out.strip(), err[-3000:]
    s = json.loads(out.strip().splitlines()[-1])
    assert (s.get("interrupted") or "").startswith("terminated"), (s["errors"], err[-3000:])
    assert sorted(s["hosts"]["namespaces_removed"]) == sorted(ours)
    assert not set(ours) & set(hosts.run_namespaces())
    assert not any(pid_alive(p) for p in _children(run))


def test_a_mission_that_ends_during_an_outage_says_so(tmp_path):
    code, s = _swarm("--drones", "2", "--hosts", "2", "--steps", "8", "--no-record", "--run-dir", str(tmp_path / "run"),
                     "--link-down", "1:0:600", "--step-timeout", "0.5", "--silent-timeout", "0.2")
    assert code == 1 and any("still down when the mission ended" in e for e in s["errors"]), s["errors"]
    assert s["hosts"]["link_events"][0]["up_at"] is not None


@pytest.mark.flaky_ros(reason="a concurrent suite on this machine may remove these stale namespaces first (not our race)")
def test_a_sigkilled_runner_leaves_namespaces_the_next_run_removes(tmp_path):
    """kill -9 of the runner: its children die with it (parent-death signal through `ip netns exec`), its
    namespaces stay, and the next `--hosts` run removes them (stale: their runner is gone)."""
    run = tmp_path / "run"
    proc = subprocess.Popen([*CLI, "--drones", "2", "--hosts", "3", "--steps", "5000", "--no-record", "--run-dir",
                             str(run), "--json"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 60
        while not (run / "logs" / "sim_node.log").exists():
            assert proc.poll() is None and time.monotonic() < deadline
            time.sleep(0.05)
        ours = [n for n in hosts.run_namespaces() if n.startswith(f"{hosts.NS_PREFIX}{proc.pid}-")]
    finally:
        proc.kill()
        proc.wait()
    assert len(ours) == 4 and set(ours) <= set(hosts.run_namespaces())
    children = _children(run)
    deadline = time.monotonic() + 30
    while any(pid_alive(p) for p in children):
        assert time.monotonic() < deadline, [children[p] for p in children if pid_alive(p)]
        time.sleep(0.05)
    code, s = _swarm("--drones", "2", "--hosts", "3", "--steps", "5", "--no-record", "--run-dir", str(tmp_path / "next"))
    assert code == 0, s["errors"]
    assert set(ours) <= set(s["hosts"]["stale_removed"]) and not set(ours) & set(hosts.run_namespaces())


def test_hosts_refuses_localhost_discovery_and_too_few_processes():
    proc = subprocess.run([*CLI, "--drones", "2", "--hosts", "4", "--no-record"], capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode != 0 and "3 drone hosts but only 2 belief process(es)" in proc.stderr
    proc = subprocess.run([*CLI, "--drones", "4", "--hosts", "3", "--discovery", "localhost", "--no-record"],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode != 0 and "discovery server" in proc.stderr
    proc = subprocess.run([*CLI, "--drones", "4", "--hosts", "3", "--pads", "2", "--link-down", "1:3:3", "--no-record"],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode != 0 and "does not replay the steps a drone missed" in proc.stderr
    proc = subprocess.run([*CLI, "--drones", "4", "--hosts", "3", "--link-down", "0:3:3", "--no-record"],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode != 0 and "host 0 is not a drone host" in proc.stderr
