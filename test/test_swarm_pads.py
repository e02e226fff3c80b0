"""`drone-energy swarm --pads`: belief nodes as pad clients, charger_node, sim_node in pads mode, on real rclpy;
the offline check is the core pads simulator on the same draws."""

from __future__ import annotations

import json
import subprocess
import sys

from test_swarm import _swarm


def test_queued_pads_mission_matches_the_pads_simulator(tmp_path):
    # 4 drones, 2 pads, slow charging (5 %/step): drones queue for the pads; grouped 2 per process (belief_group)
    bag, run = tmp_path / "bag", tmp_path / "run"
    code, s = _swarm("--drones", "4", "--group", "2", "--pads", "2", "--charge-rate", "5", "--allocator", "priority",
                     "--steps", "30", "--policy", "static:40,90", "--record-dir", str(bag), "--run-dir", str(run))
    assert code == 0, s["errors"]
    assert s["decisions_match"] and s["total_cost"] == s["offline_total_cost"]
    assert all(r["cost"] == r["offline_cost"] and r["replay_match"] and r["stragglers"] == 0 for r in s["per_drone"])
    pads = s["pads"]
    assert pads["drones_waited"] >= 1 and pads["wait_steps"] == pads["offline_wait_steps"] > 0  # queueing happened
    assert pads["grants"] == pads["offline_grants"] > 0 and pads["max_wait"] == pads["offline_max_wait"]
    assert pads["utilization"] == pads["offline_utilization"]
    assert s["total_cost"] > s["baseline"]["total_cost"]  # sharing two slow pads costs more than instant charging
    assert {c["name"]: c["returncode"] for c in s["processes"]["children"]}["charger_node"] == 0
    # the bag replays through the pad client with the run's config (its pads: section): every decision, every cost
    replay = subprocess.run([sys.executable, "-m", "drone_energy.cli", "replay", str(bag), "--policy", "static:40,90",
                             "--config", str(run / "config.yaml"), "--json"], capture_output=True, text=True, timeout=120)
    r = json.loads(replay.stdout)
    assert replay.returncode == 0 and r["mismatches"] == 0 and r["steps"] == 4 * 30
    assert all(m["cost_mismatches"] == 0 and m["cost_steps"] == 29 for m in r["per_mission"])


def test_a_dead_charger_lands_the_queued_drones(tmp_path):
    # the charger dies after step 8: drones that ask for a pad later get no answer within 1 s and land
    code, s = _swarm("--drones", "4", "--pads", "2", "--charge-rate", "5", "--steps", "30", "--policy", "static:40,90",
                     "--no-record", "--kill-charger-at", "8", "--pad-timeout", "1", "--run-dir", str(tmp_path / "run"))
    assert code == 1 and s["fault_killed"] == ["charger_node"]
    assert all(r["decisions_received"] == 30 for r in s["per_drone"])  # the mission went on
    assert all(r["replay_match"] for r in s["per_drone"])  # the landings are the client's documented fallback
    # killed when drone 0's decision for step 8 arrives: step 8's round may be cut short, earlier ones are not
    # no fault of a pads run explains a predict-only step or a straggler: the drones fail on their decisions only
    assert not any("unexpected" in r for r in s["per_drone"]), s["errors"]
    assert s["mismatched_drones"] and all((s["per_drone"][i]["first_mismatch_step"] or -1) >= 8
                                          for i in s["mismatched_drones"]), s["per_drone"]
    pads = s["pads"]
    assert pads["ground_steps"] > 0 == pads["offline_ground_steps"]  # landed (they wait in the air otherwise)
    assert sum(r["failures"] for r in s["per_drone"]) == 0  # a landed drone cannot fall


def test_a_drone_that_dies_on_its_pad_loses_it_after_the_lease(tmp_path):
    # drone 0 charges on a pad from step 4 (offline, past the end) and dies after step 5. Its lease (2 s) expires
    # while the sim waits for it (step timeout 1 s per step); the pad goes to a queued drone, earlier than offline.
    run = tmp_path / "run"
    code, s = _swarm("--drones", "4", "--pads", "2", "--charge-rate", "5", "--steps", "12", "--policy", "static:40,90",
                     "--no-record", "--kill-drone", "0@5", "--step-timeout", "1", "--run-dir", str(run))
    assert code == 1 and s["fault_killed"] == ["belief_0"]
    drones = s["per_drone"]
    assert drones[0]["first_missing_step"] == 6
    early = [i for i in (1, 2, 3) if not drones[i]["decisions_match"]]  # the others are the offline mission's
    assert len(early) == 1 and drones[early[0]]["first_mismatch_step"] > 5
    assert "revoke /drone_0 (pad 1): lease expired" in (run / "logs" / "charger_node.log").read_text()


def test_bad_pad_options_are_one_line_errors(capsys):
    from drone_energy.cli import main

    assert main(["swarm", "--drones", "2", "--charge-rate", "5", "--no-record"]) == 2
    assert "need --pads" in capsys.readouterr().err
    assert main(["swarm", "--drones", "2", "--pads", "1", "--mode", "free", "--no-record"]) == 2
    assert "lockstep" in capsys.readouterr().err
    assert main(["swarm", "--drones", "2", "--pads", "1", "--policy", "failsafe:30", "--no-record"]) == 2
    assert "thresholds" in capsys.readouterr().err
