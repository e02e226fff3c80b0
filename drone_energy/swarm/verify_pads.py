"""The offline check of a swarm mission with shared pads (`drone-energy swarm --pads C`). No ROS.

The reference is the core pads simulator (`pads.sim.PadSim`) on the same draws (drone i is
episode i of `evaluate.draw`, as `draw_swarms(p, 1, N, seed)` maps them), the same policy's
pad rule (`pads.policies.TableRequests`), the same allocator order and the ROS gauge's
readings (`gauge_channel`). Every drone's every decision - the charge added, what it does
(`pad_mode`: fly, hover, ground, pad, take-off) and the charge bought at each grant - must
equal the simulator's, and so must its cost (sim_node runs the same `pads.client.PadPlant`).
`replay_match`: the recorded readings and the charger's answers as the decisions show them,
through a fresh `pads.onboard.PadController` (`PadController.replay`, what `drone-energy replay`
does with a bag), give the very decisions the node published. The baseline column is the same
policy with instant charging and no pad limit (`evaluate.simulate`): what sharing the pads costs.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import yaml

from drone_energy.config import load_config
from drone_energy.evaluate import draw, simulate
from drone_energy.figures import mission_record
from drone_energy.model import ModelParams
from drone_energy.pads.client import GROUND_STEP, HOVER_STEP
from drone_energy.pads.onboard import PadController
from drone_energy.pads.params import PadParams, load_pads
from drone_energy.pads.policies import TableRequests
from drone_energy.pads.sim import PadSim, draw_swarms
from drone_energy.swarm.expected import Expected, judge
from drone_energy.swarm.monitor_link import MonitorLink, series
from drone_energy.swarm.options import SwarmOptions
from drone_energy.swarm.report import BaselineResult, DroneResult, PadCheck, Verification
from msg_adapters.battery import gauge_channel


def write_pads_config(opts: SwarmOptions, path: Path) -> Path:
    """The run's config: the user's (or the embedded one) with the pads: section the options set."""
    cfg = load_config(opts.config)
    changes = {"pads": opts.pads}
    if opts.charge_rate is not None:
        changes["charge_rate"] = float(opts.charge_rate)
    if opts.wait_mode is not None:
        changes["wait_mode"] = opts.wait_mode
    cfg["pads"] = PadParams.from_mapping(cfg.get("pads"), where=f"{opts.config or 'config'}: pads").replace(
        **changes).to_dict()
    path.write_text(yaml.safe_dump(cfg, sort_keys=False))
    return path


def queue_waits(kind: np.ndarray, bought: np.ndarray) -> list[int]:
    """The queue steps before each charge of one drone's series: the waiting steps right before a purchase."""
    waiting = (kind == HOVER_STEP) | (kind == GROUND_STEP)
    out = []
    for t in np.flatnonzero(bought > 0):
        k = 0
        while t - k - 1 >= 0 and waiting[t - k - 1]:
            k += 1
        out.append(k)
    return out


def _replays(params, pp, policy, silence_steps, reading, mean, var, charge, kinds, bought) -> bool:
    ctl = PadController(params, pp, policy, silence_steps)
    for t in range(len(reading)):
        d = ctl.replay(None if math.isnan(reading[t]) else float(reading[t]), kinds[t], bought[t])
        if (d.mean, d.var, d.charge, d.kind, d.bought) != (mean[t], var[t], charge[t], kinds[t], bought[t]):
            return False
    return True


def verify_pads(opts: SwarmOptions, params: ModelParams, policy, steps: int, monitor: MonitorLink,
                sim_result: dict, run_dir: Path) -> Verification:
    n = opts.drones
    pp = load_pads(opts.config)
    sim = PadSim(params, pp, draw_swarms(params, 1, n, opts.seed, steps), channel=gauge_channel, keep=True)
    rule = TableRequests(policy, allocator=opts.allocator)
    while not sim.done:
        sim.step(rule)
    traj = {k: v[0] for k, v in sim.trajectory.items()}
    instant, _, _ = simulate(params, policy, draw(params, n, opts.seed, steps=steps), channel=gauge_channel)
    rows = sim_result["per_drone"]
    per_drone: list[DroneResult] = []
    reading, mean, var, charge, level, kinds, bought = (np.full((n, steps), np.nan) for _ in range(7))
    waits: list[int] = []
    for i in range(n):
        with monitor.lock:
            b = dict(monitor.beliefs[i])
            tr = dict(monitor.truth[i])
        charge[i], mean[i], var[i], reading[i], kinds[i], bought[i] = (
            series(b, k, steps) for k in ("charge", "mean", "variance", "reading", "pad_mode", "bought"))
        level[i] = series(tr, "level", steps)
        complete = all(t in b for t in range(steps))
        replayed = complete and _replays(params, pp, policy, opts.silence_steps, reading[i], mean[i], var[i],
                                         charge[i], kinds[i], bought[i])
        same = complete and all(np.array_equal(ros, traj[k][i]) for ros, k in
                                ((charge[i], "charge"), (kinds[i], "kind"), (bought[i], "bought")))
        cost = float(rows[i]["discounted_cost"])
        offline = float(sim.discounted[0, i])
        # The pads simulator has every reading and every decision on time: no fault of a pads run (the
        # charger's kill among them) explains a predict-only step or a straggler.
        reported = {t for t in range(steps) if t in b and math.isnan(reading[i][t])}
        expected, unexpected = judge(Expected(), reported, set(rows[i]["straggler_steps"]))
        row = DroneResult(
            drone=i, cost=cost, offline_cost=offline, decisions_match=bool(same), replay_match=bool(replayed),
            cost_match=math.isclose(cost, offline, rel_tol=1e-12, abs_tol=1e-12), recharges=int(rows[i]["recharges"]),
            stragglers=int(rows[i]["stragglers"]), decisions_received=len(b), failures=int(rows[i]["failures"]),
            missed_steps=sorted(reported), expected_missed=sorted(expected), unexpected=unexpected,
            baseline_cost=float(instant[i]))
        if not complete:
            row.first_missing_step = next(t for t in range(steps) if t not in b)
        elif not same:
            differ = (charge[i] != traj["charge"][i]) | (kinds[i] != traj["kind"][i]) | (bought[i] != traj["bought"][i])
            row.first_mismatch_step = int(np.flatnonzero(differ)[0])
        per_drone.append(row)
        if complete:
            waits += queue_waits(kinds[i], bought[i])
    bad = [r.drone for r in per_drone if not r.ok]
    total = math.fsum(r.cost for r in per_drone)
    offline_total = math.fsum(float(c) for c in sim.discounted[0])
    base_total = math.fsum(float(c) for c in instant)
    res = sim.result("offline")
    pad_steps = sum(int(r.get("pad_steps", 0)) for r in rows)
    pads = PadCheck(
        pads=pp.pads, charge_rate=pp.charge_rate, wait_mode=pp.wait_mode, allocator=opts.allocator,
        grants=int((bought > 0).sum()), offline_grants=int(sim.charges.sum()),
        utilization=pad_steps / (pp.pads * steps), offline_utilization=float(res.utilization[0]),
        wait_steps=sum(int(r.get("wait_steps", 0)) for r in rows), offline_wait_steps=int(sim.wait_steps.sum()),
        mean_wait=float(np.mean(waits)) if waits else math.nan,
        offline_mean_wait=float(res.mean_wait[0]), max_wait=max(waits, default=0),
        offline_max_wait=int(res.max_wait[0]), drones_waited=int(sum(int(r.get("wait_steps", 0)) > 0 for r in rows)),
        ground_steps=int((kinds == GROUND_STEP).sum()), offline_ground_steps=int((traj["kind"] == GROUND_STEP).sum()))
    record = mission_record(params, opts.policy, opts.seed, reading, mean, var, charge, [r.cost for r in per_drone],
                            level=level, steps=steps, mode=opts.mode)
    target = Path(opts.record_dir) if opts.record_dir and Path(opts.record_dir).is_dir() else run_dir
    (target / "mission.json").write_text(json.dumps(record))
    return Verification(not bad, bad, total, offline_total, total / n, offline_total / n,
                        sum(r.stragglers for r in per_drone), per_drone,
                        BaselineResult(f"{policy.name} instant charging", base_total, base_total / n),
                        str(target / "mission.json"), pads=pads)
