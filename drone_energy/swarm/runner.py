"""One swarm run, start to report (`run_swarm`): the orchestration of swarm/'s parts. No ROS import:
ROS lives in the children, the monitor among them."""

from __future__ import annotations

import json
import os
import tempfile
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

from drone_energy import bag
from drone_energy.config import load_file
from drone_energy.domain import claim_domain
from drone_energy.errors import ConfigError
from drone_energy.pads.onboard import pad_requests
from drone_energy.pads.rounds import GRANT_TOPIC, REQUEST_TOPIC
from drone_energy.policies import TablePolicy, policy_from_spec
from drone_energy.solver import solve_exact
from drone_energy.supervisor import Child, Supervisor, Terminated, start_discovery_server
from drone_energy.swarm.children import (
    child_env,
    process_stats,
    restart,
    start_belief,
    start_charger,
    start_recorder,
    start_sim,
    stop_order,
)
from drone_energy.swarm.expected import Schedule, Window
from drone_energy.swarm.faults import FaultInjector
from drone_energy.swarm.monitor_link import MonitorLink
from drone_energy.swarm.multihost import MultiHost, require_hosts
from drone_energy.swarm.options import (
    FREE_MAX_LEAD_STEPS,
    FREE_MISS_AFTER,
    PREFIX,
    RECORDED,
    SwarmOptions,
    groups,
    participants,
    use_server,
    validate,
)
from drone_energy.swarm.report import SwarmSummary
from drone_energy.swarm.transport import transport_env
from drone_energy.swarm.verify import verify
from drone_energy.swarm.verify_pads import write_pads_config

#: Seconds between CPU/memory samples of the children while the run waits, at least; and per child (a sample
#: reads its /proc smaps_rollup, maps and fds, a few ms each: 1,000 drones' 23 children sampled every 0.5 s
#: cost 30 s of CPU). Peaks are of these samples, and the CPU of a child that exits on its own is its last
#: sample (so up to one period of CPU short).
SAMPLE_EVERY = 0.5
SAMPLE_EVERY_PER_CHILD = 0.1


def _sample_period(sup: Supervisor) -> float:
    return max(SAMPLE_EVERY, SAMPLE_EVERY_PER_CHILD * len(sup.children))


def run_swarm(opts: SwarmOptions) -> SwarmSummary:
    """Run one mission; always tears down every child process."""
    validate(opts)
    if opts.hosts > 1:
        require_hosts(opts)
    say = opts.progress or (lambda msg: None)
    t0 = time.monotonic()
    run_dir = Path(opts.run_dir) if opts.run_dir else Path(tempfile.mkdtemp(prefix="drone_energy_swarm_"))
    run_dir.mkdir(parents=True, exist_ok=True)
    if opts.pads:  # every node (and the check) reads the pads from one config file
        opts = replace(opts, config=str(write_pads_config(opts, run_dir / "config.yaml")))
    params, solver_options = load_file(opts.config)
    steps = opts.steps or params.horizon
    node_policy = opts.policy
    if opts.policy == "dp":  # solved once, so every node loads the very same table
        table = run_dir / "policy_dp.json"
        TablePolicy.from_solution(solve_exact(params, **solver_options), name="dp").save(table)
        node_policy = str(table)
    elif opts.policy.partition(":")[0] in ("risk", "budget"):  # the safety solves too (docs/guide/safety.md)
        table = run_dir / f"policy_{opts.policy.replace(':', '_')}.json"
        policy_from_spec(opts.policy, params, solver_options).save(table)
        node_policy = str(table)
    policy = policy_from_spec(node_policy, params, solver_options)
    if opts.pads:
        pad_requests(policy)  # a policy without (s, S) thresholds: a one-line error before anything starts
    server = use_server(opts)
    domain, domain_claim = claim_domain()
    multi = MultiHost(opts, domain, say, run_dir) if opts.hosts > 1 else None
    sup = Supervisor(run_dir / "logs", place=multi.place if multi else None)
    monitor: MonitorLink | None = None
    s = SwarmSummary(
        drones=opts.drones, seed=opts.seed, steps=steps, policy=opts.policy, mode=opts.mode, group=opts.group,
        belief_processes=len(groups(opts.drones, opts.group)), participants=participants(opts),
        discovery="server" if server else "localhost", domain_id=domain, run_dir=str(run_dir), bag=opts.record_dir,
        model_hash=params.hash())
    sim_result: dict | None = None
    schedule = Schedule()
    try:
        address = None
        if multi:
            multi.create()
        if server:
            _, address = start_discovery_server(sup, **({"host": multi.ground_address} if multi else {}))
            s.discovery_server = address
        # Every child gets its environment explicitly; this process's own stays as it is.
        # Shared memory sized for a swarm's bursts (swarm/transport.py), unless the user (or multi-host, UDP
        # between the hosts) chose a transport: for the sim, the monitor and the recorder, which send or take
        # every drone's messages. A belief process keeps Fast DDS's default (each 8 MiB segment added about
        # 12 MiB PSS per process: a run of 50 one-drone processes took 3237 MiB instead of 2580).
        transport = transport_env({**os.environ, **(multi.env if multi else {})}, run_dir)
        env = child_env(os.environ, domain, address)
        # The recorder and the monitor find their topics in the graph, the sim waits for every drone's
        # endpoints (matched counts): super clients in discovery-server mode.
        graph_env = {**child_env(os.environ, domain, address, super_client=True), **transport}
        if multi:
            env.update(multi.env)
            graph_env.update(multi.env)
        # max_risk 0: the nodes warn at the eps their table records (none for the paper's dp), as offline.
        common = {"config": opts.config or "''", "policy": node_policy, "silence_steps": opts.silence_steps,
                  "max_risk": 0.0}
        if opts.pads:
            common.update(pad_client=True, pad_timeout=opts.pad_timeout, pad_rounds=True)
        if opts.mode == "lockstep":
            # Stamps start at START_STAMP (long past) and only number the steps, at whatever pace the sim
            # keeps (it waits for a restarted drone, or races ahead): the wall-clock watchdog and the
            # stamp clock's lead check (a stamp "behind" the node clock after such a wait) stay off.
            common["miss_after"] = 0.0
            common["max_lead_steps"] = 0.0
        else:
            # Free mode runs on the wall clock: a step's stamp is its time (the sim's step_period is 1/rate too),
            # so the nodes' watchdog and stamp lead check are on, at belief_node's documented defaults.
            common.update(step_period=1.0 / opts.rate, miss_after=FREE_MISS_AFTER, max_lead_steps=FREE_MAX_LEAD_STEPS)
        s.timing = {k: float(common[k]) for k in ("miss_after", "max_lead_steps")}
        s.timing["step_period"] = float(common.get("step_period", 1.0))
        launched = time.monotonic()
        crash = {f.drone: f.step for f in opts.faults if f.target == "drone"}
        belief_children = []
        for first, count in groups(opts.drones, opts.group):
            steps_ = [crash[i] for i in range(first, first + count) if i in crash]
            belief_children.append(start_belief(sup, first, count, common, env, opts.group,
                                                min(steps_) if steps_ else None))
        drone_child = {i: c for c, (first, count) in zip(belief_children, groups(opts.drones, opts.group), strict=True)
                       for i in range(first, first + count)}
        recorder = start_recorder(sup, opts.record_dir, graph_env) if opts.record_dir else None
        charger = start_charger(sup, opts, env) if opts.pads else None
        # Graph counts only for the recorder's (and the charger's) endpoints: without them, the monitor's own
        # matched counts (its belief readers) and the sim's (battery_state, true_level) are the whole wait,
        # O(drones); polling the graph for every drone's topics was the part of start-up that grew fastest
        # (docs/guide/swarm.md "Scaling").
        want = {"belief": (1, 2), "battery_state": (0, 2), "recharge_cmd": (1, 1), "true_level": (0, 2)} \
            if recorder else {}
        if charger:  # every drone's pad client and the charger see each other
            want.update({REQUEST_TOPIC: (opts.drones, 1), GRANT_TOPIC: (1, opts.drones)})
        monitor = MonitorLink(sup, opts.drones, recorder is not None, want, graph_env)
        # The sim starts beside the drones, so that its start-up (4 endpoints per drone) overlaps theirs, and holds
        # step 0 until the monitor publishes the runner's go (START_TOPIC), after the graph wait.
        sim_started = time.monotonic()
        sim = start_sim(sup, opts, steps, run_dir, graph_env)
        say(f"{opts.drones} drones in {len(belief_children)} belief process(es), discovery "
            f"{'server ' + address if server else 'localhost'}, domain {domain}; waiting for the ROS graph")
        _wait_for_graph(sup, monitor, opts.timeout, belief_children + [monitor.child, sim]
                        + ([recorder] if recorder else []) + ([charger] if charger else []), say)
        s.graph_seconds = time.monotonic() - launched
        monitor.drop_announcers()
        injector = FaultInjector(opts.faults, drone_child, recorder, say, charger)
        monitor.on_decision = injector.on_decision if multi is None else _both(injector.on_decision, multi.on_decision)
        monitor.start_mission()
        say(f"graph complete after {s.graph_seconds:.1f} s; the sim may start")
        while sim.alive():
            if time.monotonic() > t0 + opts.timeout:
                raise TimeoutError(f"mission not finished after {opts.timeout:.0f} s")
            sup.sample(every=_sample_period(sup))
            if multi:
                multi.poll()
            for f in injector.crashed():
                if f.restart:
                    s.restarts.append(restart(sup, monitor, f.drone, f.step, common, env, sim))
                    say(f"drone {f.drone} restarted from its belief at step {s.restarts[-1].restored_step - 1}")
            time.sleep(0.05)
        injector.crashed()  # a victim that died on the last step
        if multi:
            s.errors.extend(multi.finish())
        schedule = _schedule(injector, drone_child, multi)
        for c in injector.killed:
            c.killed = True
        if monitor.first_reading_at is not None:
            s.sim_ready_seconds = monitor.first_reading_at - sim_started
            s.mission_seconds = time.monotonic() - monitor.first_reading_at
        sim_result = _sim_result(sim, run_dir, s.errors)
        if sim_result:
            # Every drone's last decision and true level arrive with the sim's last step; wait for them.
            lost = {i for i, c in drone_child.items() if c in injector.killed} - {r.drone for r in s.restarts}
            alive = [i for i in range(opts.drones) if i not in lost]
            try:
                sup.wait_until(lambda: all(len(monitor.truth[i]) >= steps for i in range(opts.drones))
                               and all(monitor.decided(i, steps - 1) for i in alive), 10.0, "the last messages")
            except TimeoutError:
                pass  # the check below names what is missing
        if recorder is not None and recorder.alive() and sim_result:
            s.bag_wait_seconds = _wait_for_bag(sup, Path(opts.record_dir), opts.drones, steps, recorder)
        s.fault_killed = [c.name for c in injector.killed]
        for c in sup.children:
            if c is not sim and not c.alive() and c not in injector.killed and c.popen.returncode != 0:
                s.errors.append(f"{c.name} exited with code {c.popen.returncode} during the mission: {c.log_tail(5)}")
    except KeyboardInterrupt:
        s.interrupted = "interrupted (Ctrl-C)"
    except Terminated as exc:
        s.interrupted = f"terminated ({exc})"
    except (TimeoutError, RuntimeError, OSError, ConfigError) as exc:  # every failure ends in the same teardown
        s.errors.append(str(exc))
    finally:
        try:
            sup.sample()
            if monitor is not None:
                monitor.close()
            stop = sup.stop_all(order=stop_order(sup))
        finally:  # a second signal during the stop (`timeout` relays its own to the group) still removes the hosts
            if multi:
                s.hosts = multi.close()
            domain_claim.close()
    s.teardown_seconds, s.teardown_sigkilled, s.shm_files_removed = stop.seconds, stop.killed, len(stop.shm_removed)
    s.processes = process_stats(sup)
    if opts.record_dir and Path(opts.record_dir).is_dir():
        s.bag_recovered, s.bag_messages = _finish_bag(Path(opts.record_dir), opts.drones, s.errors)
    if s.interrupted:
        s.errors.append(s.interrupted)
    if monitor is not None and sim_result is not None:
        s.check = verify(opts, params, policy, steps, monitor, sim_result, run_dir, schedule)
        if not s.check.decisions_match:
            s.errors.append(f"drones that fail the offline check (decisions, costs, or their predict-only and "
                            f"straggler steps against the fault schedule): {s.check.mismatched_drones[:20]}")
        # A straggler or predict-only step the fault schedule does not explain fails the run (exit 1).
        for r in s.check.per_drone[:1000]:
            s.errors.extend(f"drone {r.drone}: {u}" for u in r.unexpected)
        del s.errors[40:]
    if monitor is not None and monitor.bad:
        s.errors.extend(monitor.bad[:5])
    s.wall_seconds = time.monotonic() - t0
    (run_dir / "summary.json").write_text(json.dumps(s.to_dict(), indent=1))
    return s


def _schedule(injector: FaultInjector, drone_child: dict[int, Child], multi: MultiHost | None) -> Schedule:
    """The runner's own record of the faults it injected, for the offline check (swarm/expected.py)."""
    out = Schedule()
    for f in injector.fired:
        if f.target != "drone" or f.restart:  # a restarted drone is expected to miss nothing
            continue
        out.killed[f.drone] = f.step
        for i, c in drone_child.items():  # the rest of its belief group went down with it
            if c is drone_child[f.drone] and i != f.drone:
                out.killed_with[i] = f.step
    if multi is not None:
        for e in multi.report.link_events:
            drones = frozenset(i for i, h in enumerate(multi.drone_host) if h == e.host)
            up = e.up_at if e.up_at is not None else float("inf")
            out.windows.append(Window(drones, multi.t0 + e.down_at, multi.t0 + up, e.loss))
    return out


def _both(first, second):
    def call(drone: int, step: int) -> None:
        first(drone, step)
        second(drone, step)
    return call


def _wait_for_graph(sup: Supervisor, monitor: MonitorLink, timeout: float, watch: list[Child], say) -> None:
    """Until the ROS graph shows every endpoint (publisher and subscriber counts), never a fixed sleep."""
    told = [time.monotonic()]

    def graph_complete() -> bool:
        sup.sample(every=_sample_period(sup))
        count, missing = monitor.missing_endpoints()
        if count and time.monotonic() - told[0] > 10:
            told[0] = time.monotonic()
            say(f"graph: {count} endpoints missing, e.g. {', '.join(missing[:3])}")
        return not count

    try:
        sup.wait_until(graph_complete, timeout, "the ROS graph (every node's publishers and subscribers)",
                       interval=0.1, watch=watch)
    except TimeoutError as exc:
        count, missing = monitor.missing_endpoints()
        raise TimeoutError(f"{exc}; still missing {count}: {', '.join(missing[:8])}") from None


def _sim_result(sim: Child, run_dir: Path, errors: list[str]) -> dict | None:
    if sim.popen.returncode != 0:
        errors.append(f"sim_node exited with code {sim.popen.returncode}: {sim.log_tail(5)}")
    result_file = run_dir / "sim_result.json"
    if result_file.is_file():
        return json.loads(result_file.read_text())
    errors.append("sim_node wrote no result")
    return None


def bag_counts(path: Path, drones: int) -> dict[str, list[int]]:
    """Messages per drone and topic in the bag (what is flushed so far, for a live bag)."""
    counts = bag.BagReader(path).count()
    return {t: [counts.get(f"{PREFIX}{i}/{t}", 0) for i in range(drones)] for t in RECORDED}


def _wait_for_bag(sup: Supervisor, path: Path, drones: int, steps: int, recorder: Child) -> float | None:
    """Wait until the recorder has flushed every drone's whole mission (it flushes every flush_period)."""
    start = time.monotonic()

    def complete() -> bool:
        try:
            c = bag_counts(path, drones)
        except (bag.BagError, OSError):
            return False
        return all(min(c[t]) >= steps for t in RECORDED)

    try:
        sup.wait_until(complete, 10.0, "the recorder to flush the whole mission", interval=0.25, watch=[recorder])
    except (TimeoutError, RuntimeError):
        return None
    return time.monotonic() - start


def _finish_bag(path: Path, drones: int, errors: list[str]) -> tuple[list[str] | None, dict[str, Any] | None]:
    """After teardown: a bag the recorder could not finish (SIGKILL) is recovered up to its last flushed chunk.

    Returns (the files recovered, or None if none needed it; the messages per topic)."""
    recovered = None
    try:
        if bag.BagReader(path).incomplete:
            recovered = [str(p) for p in bag.recover(path)]
        return recovered, {t: sum(v) for t, v in bag_counts(path, drones).items()}
    except (bag.BagError, OSError) as exc:
        errors.append(f"bag {path}: {exc}")
        return recovered, None
