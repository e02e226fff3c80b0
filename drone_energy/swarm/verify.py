"""The offline verification of a swarm mission: decisions against the core, costs against the evaluator.

The reference is the vectorized evaluator `evaluate.simulate` on the same seed's draws, with the
predict-only and uncharged steps the fault schedule explains (swarm/expected.py): every decision and
every drone's cost must equal the mission's, and the steps a drone took predict-only must be the
expected ones. Every drone's recorded readings are also replayed through a fresh
`onboard.DroneController` (the node's class: its decisions are a function of its readings). Writes
the mission record (mission.json) that `drone-energy figures` plots. No ROS.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from drone_energy.evaluate import draw, simulate
from drone_energy.figures import mission_record
from drone_energy.model import ModelParams
from drone_energy.onboard import DroneController
from drone_energy.policies import Policy, policy_from_spec
from drone_energy.swarm.expected import Schedule, Timeline, expect, judge
from drone_energy.swarm.monitor_link import MonitorLink, series
from drone_energy.swarm.options import SwarmOptions
from drone_energy.swarm.report import BaselineResult, DroneResult, Verification
from msg_adapters.battery import gauge_channel


def verify(opts: SwarmOptions, params: ModelParams, policy: Policy, steps: int, monitor: MonitorLink,
           sim_result: dict, run_dir: Path, schedule: Schedule | None = None) -> Verification:
    """Check what the monitor saw against the core; `sim_result` is the sim_node's result file, `schedule`
    the runner's record of the faults it injected (none: an empty one)."""
    if opts.pads:  # the reference is the pads simulator (swarm/verify_pads.py)
        from drone_energy.swarm.verify_pads import verify_pads

        return verify_pads(opts, params, policy, steps, monitor, sim_result, run_dir)
    n = opts.drones
    d = draw(params, n, opts.seed, steps=steps)
    sim_rows = sim_result["per_drone"]
    expected = expect(opts.mode, n, schedule or Schedule(), Timeline.of(sim_result))
    # What the drones reported (a belief whose reading is NaN: a step taken predict-only) and what the plant
    # recorded (a decision after its step closed: charged 0) are judged against the schedule; the offline
    # mission then takes predict-only exactly the steps the schedule requires or allows, and charges nothing
    # where the plant charged nothing.
    late = [set(r["straggler_steps"]) for r in sim_rows]
    with monitor.lock:
        reported = [{t for t, b in monitor.beliefs[i].items() if t < steps and math.isnan(b["reading"])}
                    for i in range(n)]
    judged = [judge(expected[i], reported[i], late[i]) for i in range(n)]
    predict_only = np.zeros((n, steps), dtype=bool)
    unapplied = np.zeros((n, steps), dtype=bool)
    for i in range(n):
        predict_only[i, sorted(judged[i][0])] = True
        unapplied[i, sorted(late[i])] = True
    # The vectorized evaluator, not the node's DroneController: the decisions are recomputed by other code.
    costs, _, traj = simulate(params, policy, d, keep=True, channel=gauge_channel, predict_only=predict_only,
                              unapplied=unapplied, silence_steps=opts.silence_steps)
    offline_actions = traj.action
    base = None
    if opts.baseline:
        base, _, _ = simulate(params, policy_from_spec(opts.baseline, params), d, channel=gauge_channel)
    others = [simulate(params, policy_from_spec(spec, params), d, channel=gauge_channel)[0]
              for spec in (opts.other_baselines if opts.baseline else [])]
    per_drone: list[DroneResult] = []
    reading, mean, var, charge, level = (np.full((n, steps), np.nan) for _ in range(5))
    for i in range(n):
        with monitor.lock:
            b = dict(monitor.beliefs[i])
            tr = dict(monitor.truth[i])
        charge[i], mean[i], var[i] = (series(b, k, steps) for k in ("charge", "mean", "variance"))
        reading[i] = series(b, "reading", steps)
        level[i] = series(tr, "level", steps)
        complete = all(t in b for t in range(steps))
        # Replay: the recorded readings through a fresh DroneController must give the same decisions.
        ctl = DroneController(params, policy, silence_steps=opts.silence_steps)
        replay = np.array([ctl.decide(None if math.isnan(r) else r).charge for r in reading[i]]) if complete else None
        replay_ok = complete and np.array_equal(replay, charge[i])
        offline_ok = complete and np.array_equal(charge[i], offline_actions[i])
        ros_cost = float(sim_rows[i]["discounted_cost"])
        row = DroneResult(
            drone=i, cost=ros_cost, offline_cost=float(costs[i]), decisions_match=bool(offline_ok),
            replay_match=bool(replay_ok), cost_match=math.isclose(ros_cost, float(costs[i]), rel_tol=1e-12, abs_tol=1e-12),
            recharges=int(sim_rows[i]["recharges"]), stragglers=int(sim_rows[i]["stragglers"]),
            decisions_received=len(b), failures=int(sim_rows[i]["failures"]), missed_steps=sorted(reported[i]),
            expected_missed=sorted(judged[i][0]), unexpected=judged[i][1],
            baseline_cost=float(base[i]) if base is not None else None,
            other_baseline_costs=[float(c[i]) for c in others] or None)
        if not complete:
            row.first_missing_step = next(t for t in range(steps) if t not in b)
        elif not offline_ok:
            row.first_mismatch_step = int(np.flatnonzero(charge[i] != offline_actions[i])[0])
        per_drone.append(row)
    bad = [r.drone for r in per_drone if not r.ok]
    # fsum: the totals of equal per-drone costs are equal, whatever the summation order.
    total = math.fsum(r.cost for r in per_drone)
    offline_total = math.fsum(float(c) for c in costs)
    baseline = None
    if base is not None:
        base_total = math.fsum(float(c) for c in base)
        baseline = BaselineResult(opts.baseline, base_total, base_total / n)
    record = mission_record(params, opts.policy, opts.seed, reading, mean, var, charge,
                            [r.cost for r in per_drone], level=level, steps=steps, mode=opts.mode)
    target = Path(opts.record_dir) if opts.record_dir and Path(opts.record_dir).is_dir() else run_dir
    (target / "mission.json").write_text(json.dumps(record))
    other_results = []
    for spec, c in zip(opts.other_baselines if opts.baseline else [], others, strict=True):
        t = math.fsum(float(v) for v in c)
        other_results.append(BaselineResult(spec, t, t / n))
    return Verification(not bad, bad, total, offline_total, total / n, offline_total / n,
                        sum(r.stragglers for r in per_drone), per_drone, baseline, str(target / "mission.json"),
                        other_results)
