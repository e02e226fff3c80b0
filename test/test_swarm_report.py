"""The swarm runner's typed summary: its JSON layout (what --json, summary.json and scaling read) and table."""

from __future__ import annotations

import json

from drone_energy.swarm import SwarmSummary, format_table
from drone_energy.swarm.children import ChildUsage, Restart, RunnerUsage, Usage
from drone_energy.swarm.report import BaselineResult, DroneResult, Verification


def _summary(**kw) -> SwarmSummary:
    return SwarmSummary(drones=2, seed=1, steps=5, policy="dp", mode="lockstep", group=1, belief_processes=2,
                        participants=4, discovery="localhost", domain_id=7, run_dir="/tmp/r", bag=None,
                        model_hash="h", **kw)


def test_an_unchecked_run_reports_no_costs_and_omits_what_it_never_reached():
    s = _summary(errors=["sim_node wrote no result"])
    d = s.to_dict()
    assert d["decisions_match"] is False and d["total_cost"] is None and d["offline_total_cost"] is None
    assert d["ok"] is False and not s.ok
    assert not {"interrupted", "graph_seconds", "bag_recovered", "per_drone"} & set(d)
    assert d["bag"] is None  # always there, even without a recorder
    assert "FAILED: sim_node wrote no result" in format_table(s)


def test_a_checked_run_flattens_the_check_into_the_json():
    rows = [DroneResult(i, 10.0 + i, 10.0 + i, True, True, True, 1, 0, 5, 0, baseline_cost=20.0) for i in range(2)]
    rows[1].first_mismatch_step = None
    check = Verification(True, [], 21.0, 21.0, 10.5, 10.5, 0, rows, BaselineResult("failsafe:30", 40.0, 20.0), "m.json")
    usage = Usage([ChildUsage("belief_0", 11, 0, False, 1.5, 80.0, 40.0)], RunnerUsage(2.0, 90.0),
                  1.5, 80.0, 40.0, 1.5, 80.0, 40.0)
    s = _summary(check=check, restarts=[Restart(1, 6, True, 0.5)], graph_seconds=1.5, wall_seconds=3.0,
                 processes=usage)
    d = json.loads(json.dumps(s.to_dict()))
    assert d["ok"] and d["decisions_match"] and d["total_cost"] == 21.0 and d["mismatched_drones"] == []
    assert d["per_drone"][0] == {"drone": 0, "cost": 10.0, "offline_cost": 10.0, "decisions_match": True,
                                 "replay_match": True, "cost_match": True, "recharges": 1, "stragglers": 0,
                                 "decisions_received": 5, "failures": 0, "baseline_cost": 20.0}
    assert d["baseline"] == {"policy": "failsafe:30", "total_cost": 40.0, "mean_cost": 20.0}
    assert d["restarts"] == [{"drone": 1, "restored_step": 6, "recovered": True, "seconds": 0.5}]
    assert list(d)[-3:] == ["wall_seconds", "errors", "ok"]
    # what experiments/scaling.py and bench/bench_swarm_modes.py read
    assert d["processes"]["runner"]["cpu_seconds"] == 2.0 and d["processes"]["children"][0]["name"] == "belief_0"
    assert d["processes"]["total_peak_pss_mib"] == 40.0
    table = format_table(s)
    assert "failsafe:30 (offline)" in table and "graph 1.5 s" in table and "total" in table
    assert "CPU 1.5 s in children" in table
    assert "2 of 2 drones match; predict-only steps 0 (expected 0), stragglers 0" in table


def test_more_baselines_get_their_own_columns_and_totals():
    rows = [DroneResult(i, 10.0, 10.0, True, True, True, 1, 0, 5, 0, baseline_cost=12.0,
                        other_baseline_costs=[20.0]) for i in range(2)]
    check = Verification(True, [], 20.0, 20.0, 10.0, 10.0, 0, rows, BaselineResult("dp", 24.0, 12.0), "m.json",
                         [BaselineResult("failsafe:30", 40.0, 20.0)])
    s = _summary(check=check, wall_seconds=1.0)
    d = json.loads(json.dumps(s.to_dict()))
    assert d["other_baselines"] == [{"policy": "failsafe:30", "total_cost": 40.0, "mean_cost": 20.0}]
    assert d["per_drone"][0]["other_baseline_costs"] == [20.0]
    table = format_table(s)
    assert "dp (offline)" in table and "failsafe:30 (offline)" in table
    assert table.splitlines()[1].split()[-2:] == ["12.0000", "20.0000"]


def test_a_multi_host_run_reports_its_hosts_link_faults_and_missed_steps():
    from drone_energy.swarm.multihost import HostsReport, LinkEvent

    rows = [DroneResult(i, 10.0, 10.0, True, True, True, 1, 3 * (1 - i), 20, 0,
                        missed_steps=[4, 5, 6, 9] if i == 0 else [], expected_missed=[4, 5, 6, 9] if i == 0 else [])
            for i in range(2)]
    check = Verification(True, [], 20.0, 20.0, 10.0, 10.0, 3, rows, None, "m.json")
    hosts = HostsReport(3, "10.213.7.0/24", "10.213.7.1", [1, 2], "UDPv4", [LinkEvent(1, 3, 3.0, 0.0, 1.0, 4.2)])
    s = _summary(check=check, hosts=hosts, wall_seconds=1.0)
    d = json.loads(json.dumps(s.to_dict()))
    assert d["hosts"]["drone_host"] == [1, 2] and d["hosts"]["link_events"][0]["up_at"] == 4.2
    assert d["per_drone"][0]["missed_steps"] == [4, 5, 6, 9] and "missed_steps" not in d["per_drone"][1]
    s.timing = {"miss_after": 1.5, "max_lead_steps": 3.0, "step_period": 0.2}
    table = format_table(s)
    assert "onboard timing: watchdog after 1.5 periods, lead check 3 periods (period 0.2 s)" in table
    assert "2 of 2 drones match; predict-only steps 4 (expected 4), stragglers 3" in table
    s.check.per_drone[0].expected_missed = [4, 5, 6]  # step 9 not explained by the fault schedule
    assert "1 of 2 drones match; predict-only steps 4 (expected 3)" in format_table(s)
    assert "3 hosts on 10.213.7.0/24 (ground 10.213.7.1, UDPv4); host 1's link down for 3.2 s from step 3" in table
    assert "drone 0: 4-6, 9" in table
    assert "hosts" not in _summary().to_dict()
