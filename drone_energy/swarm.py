"""Launch-free swarm runner: a sim_node, N belief_nodes and a recorder_node as OS processes.

One run (`run_swarm`):
1. claim a free ROS_DOMAIN_ID (drone_energy.domain), localhost discovery, or a
   Fast DDS discovery server for more than `SERVER_ABOVE` participants;
2. solve the policy once (for `dp`) into the run directory, so every node
   loads the very same table;
3. start the belief processes (one per drone, or `group` drones per process
   on a shared executor), the recorder, and this process's own monitor node;
   wait until the ROS graph shows every endpoint (publisher and subscriber
   counts), never a fixed sleep; then start the sim_node, which runs the
   lockstep mission and writes its per-drone costs;
4. tear everything down through the Supervisor (staggered SIGINT, SIGKILL,
   /dev/shm clean-up) on success, failure, timeout, Ctrl-C or SIGTERM;
5. check: replay every drone's recorded readings through
   `onboard.DroneController` (the decisions must be identical), and run the
   offline evaluator `evaluate.simulate` on the same seed's draws (every
   decision and every drone's cost must equal the mission's).

The monitor node subscribes to every drone's `belief`, `true_level` and
`battery_state`; before the sim starts it also announces (publishes nothing
on) the sim's topics, so the recorder is subscribed to them before step 0.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import resource
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from drone_energy.config import load_file
from drone_energy.domain import claim_domain
from drone_energy.errors import ConfigError
from drone_energy.evaluate import draw, simulate
from drone_energy.model import ModelParams
from drone_energy.onboard import DroneController, missions_with_late_steps
from drone_energy.policies import TablePolicy, policy_from_spec
from drone_energy.solver import solve_exact
from drone_energy.supervisor import Child, Supervisor, start_discovery_server

PREFIX = "/drone_"
#: Stamp (s) of step 0 in lockstep: fixed, so a restarted node knows which step a reading is for.
START_STAMP = 1000.0
#: Fast DDS localhost discovery finds about 32 participants; above this many, use a discovery server.
SERVER_ABOVE = 30
RECORDED = ("battery_state", "recharge_cmd", "belief", "true_level")


@dataclass
class Fault:
    """Fault injection: SIGKILL drone `drone`'s process once it has decided step `step`."""

    drone: int
    step: int
    restart: bool = False  # start it again from its last published belief
    target: str = "drone"  # or "recorder" (SIGKILL the recorder at that step)


@dataclass
class SwarmOptions:
    drones: int = 10
    policy: str = "dp"
    seed: int = 0
    steps: int = 0  # 0: the model horizon
    mode: str = "lockstep"  # or "free"
    rate: float = 10.0  # free mode: steps per second
    group: int = 1  # drones per belief process
    discovery: str = "auto"  # auto, localhost or server
    record_dir: str | None = None  # bag directory (None: no recorder)
    config: str | None = None
    timeout: float = 900.0  # seconds for start-up plus mission
    step_timeout: float = 60.0  # lockstep: seconds before the sim gives up on a drone for a step
    silence_steps: int = 5
    run_dir: str | None = None  # logs, table, results (default: a temporary directory)
    baseline: str | None = None  # a policy evaluated offline on the same draws, for comparison
    faults: list[Fault] = field(default_factory=list)
    progress: Callable[[str], None] | None = None


# ------------------------------------------------------------------ monitor


class Monitor:
    """This process's rclpy participant: the graph checks and every drone's messages."""

    def __init__(self, n: int, announce: bool) -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import QoSProfile, qos_profile_sensor_data
        from rclpy.signals import SignalHandlerOptions
        from sensor_msgs.msg import BatteryState
        from std_msgs.msg import Float64MultiArray

        from msg_adapters.qos import SIM_BATTERY_QOS, TRUTH_QOS
        from msg_adapters.runtime import parse_belief, parse_true_level

        self._rclpy = rclpy
        self._parse_belief, self._parse_truth = parse_belief, parse_true_level
        self.n = n
        self.ctx = Context()
        # No rclpy signal handlers: SIGINT must stay a KeyboardInterrupt for the runner's teardown.
        rclpy.init(context=self.ctx, signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node("swarm_runner", context=self.ctx)
        self.lock = threading.Lock()
        self.beliefs: list[dict[int, dict[str, float]]] = [{} for _ in range(n)]
        self.truth: list[dict[int, dict[str, float]]] = [{} for _ in range(n)]
        self.stamps: list[list[tuple[int, float]]] = [[] for _ in range(n)]  # (stamp ns, arrival)
        self.first_reading_at: float | None = None
        self.bad: list[str] = []
        #: Called as on_decision(drone, step) from the executor thread (fault injection acts at once).
        self.on_decision: Callable[[int, int], None] | None = None
        deep = QoSProfile(depth=1000)
        self.announcers = []
        self.belief_subs = []
        for i in range(n):
            ns = f"{PREFIX}{i}"
            self.belief_subs.append(
                self.node.create_subscription(Float64MultiArray, f"{ns}/belief", partial(self._on_belief, i), deep))
            # transient local: the sim's first true_level reaches us even if we match its writer late
            self.node.create_subscription(Float64MultiArray, f"{ns}/true_level", partial(self._on_truth, i),
                                          QoSProfile(depth=1000, durability=TRUTH_QOS.durability))
            self.node.create_subscription(BatteryState, f"{ns}/battery_state", partial(self._on_battery, i),
                                          qos_profile_sensor_data)
            if announce:
                # the sim's own QoS, so the recorder subscribes exactly as it would to the sim
                self.announcers.append(self.node.create_publisher(BatteryState, f"{ns}/battery_state", SIM_BATTERY_QOS))
                self.announcers.append(self.node.create_publisher(Float64MultiArray, f"{ns}/true_level", TRUTH_QOS))
        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self._spin, name="swarm-monitor", daemon=True)
        self.thread.start()

    def _spin(self) -> None:
        from rclpy.executors import ExternalShutdownException

        with contextlib.suppress(ExternalShutdownException, self._rclpy.exceptions.InvalidHandle):
            while self.ctx.ok():
                self.executor.spin_once(timeout_sec=0.1)

    def _on_belief(self, i: int, msg) -> None:
        try:
            b = self._parse_belief(msg)
        except ValueError as exc:
            self.bad.append(f"drone {i} belief: {exc}")
            return
        with self.lock:
            self.beliefs[i].setdefault(int(b["step"]), b)  # the sim applies the first decision of a step
        if self.on_decision is not None:
            self.on_decision(i, int(b["step"]))

    def _on_truth(self, i: int, msg) -> None:
        try:
            t = self._parse_truth(msg)
        except ValueError as exc:
            self.bad.append(f"drone {i} true_level: {exc}")
            return
        with self.lock:
            self.truth[i][int(t["step"])] = t

    def _on_battery(self, i: int, msg) -> None:
        stamp = int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)
        now = time.monotonic()
        with self.lock:
            self.stamps[i].append((stamp, now))
            if self.first_reading_at is None:
                self.first_reading_at = now

    def missing_endpoints(self, want: dict[str, tuple[int, int]]) -> list[str]:
        """Drones whose topics lack publishers or subscribers: want[topic] = (min publishers, min subscribers)."""
        out = []
        for i in range(self.n):
            ns = f"{PREFIX}{i}"
            for topic, (pubs, subs) in want.items():
                if self.node.count_publishers(f"{ns}/{topic}") < pubs or self.node.count_subscribers(f"{ns}/{topic}") < subs:
                    out.append(f"{ns}/{topic}")
            # The graph lists a publisher before our reader has matched it; a belief sent in between is lost to us.
            if self.belief_subs[i].get_publisher_count() < 1 and f"{ns}/belief" not in out:
                out.append(f"{ns}/belief (not matched by the monitor)")
        return out

    def drop_announcers(self) -> None:
        for pub in self.announcers:
            self.node.destroy_publisher(pub)
        self.announcers = []

    def last_belief(self, i: int) -> dict[str, float] | None:
        with self.lock:
            return self.beliefs[i][max(self.beliefs[i])] if self.beliefs[i] else None

    def decided(self, i: int, step: int) -> bool:
        with self.lock:
            return step in self.beliefs[i]

    def close(self) -> None:
        with contextlib.suppress(Exception):
            self.executor.shutdown(timeout_sec=2)
        with contextlib.suppress(Exception):
            self.node.destroy_node()
        with contextlib.suppress(Exception):
            self._rclpy.shutdown(context=self.ctx)
        self.thread.join(timeout=5)


# ------------------------------------------------------------------ runner


@dataclass
class SwarmResult:
    summary: dict[str, Any]
    ok: bool


def _ros_args(params: dict[str, object]) -> list[str]:
    out = ["--ros-args"]
    for k, v in params.items():
        out += ["-p", f"{k}:={v}"]
    return out


def _env(domain: int, discovery_server: str | None, super_client: bool = False) -> dict[str, str]:
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(domain)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.pop("ROS_LOCALHOST_ONLY", None)
    env["AMENT_PREFIX_PATH"] = os.pathsep.join(p for p in (sys.prefix, os.environ.get("AMENT_PREFIX_PATH", "")) if p)
    env["PYTHONUNBUFFERED"] = "1"
    if discovery_server:
        env["ROS_DISCOVERY_SERVER"] = discovery_server
        if super_client:
            env["ROS_SUPER_CLIENT"] = "TRUE"  # graph tools see every endpoint, not only matched ones
    else:
        env.pop("ROS_DISCOVERY_SERVER", None)
        env.pop("ROS_SUPER_CLIENT", None)
    return env


@contextlib.contextmanager
def _environ(env: dict[str, str]):
    """os.environ = env for the monitor's rclpy init (rmw reads the environment there)."""
    saved = dict(os.environ)
    os.environ.clear()
    os.environ.update(env)
    try:
        yield
    finally:
        os.environ.clear()
        os.environ.update(saved)


def groups(n: int, size: int) -> list[tuple[int, int]]:
    """(first drone, count) of each belief process."""
    return [(first, min(size, n - first)) for first in range(0, n, size)]


def participants(opts: SwarmOptions) -> int:
    """DDS participants of a run: belief processes, sim, recorder, monitor."""
    return len(groups(opts.drones, opts.group)) + 2 + (1 if opts.record_dir else 0)


def use_server(opts: SwarmOptions) -> bool:
    if opts.discovery not in ("auto", "localhost", "server"):
        raise ConfigError(f"discovery must be auto, localhost or server (got {opts.discovery!r})")
    return opts.discovery == "server" or (opts.discovery == "auto" and participants(opts) > SERVER_ABOVE)


def _validate(opts: SwarmOptions) -> None:
    if opts.drones < 1:
        raise ConfigError(f"--drones must be >= 1 (got {opts.drones})")
    if opts.group < 1:
        raise ConfigError(f"--group must be >= 1 (got {opts.group})")
    if opts.mode not in ("lockstep", "free"):
        raise ConfigError(f"--mode must be lockstep or free (got {opts.mode!r})")
    if opts.mode == "free" and not opts.rate > 0:
        raise ConfigError(f"--rate must be > 0 (got {opts.rate})")
    if opts.record_dir and Path(opts.record_dir).exists() and (
            not Path(opts.record_dir).is_dir() or any(Path(opts.record_dir).iterdir())):
        raise ConfigError(f"--record-dir {opts.record_dir}: exists and is not an empty directory (bags are never overwritten)")
    for f in opts.faults:
        if f.target == "drone" and not 0 <= f.drone < opts.drones:
            raise ConfigError(f"fault: drone {f.drone} out of range 0..{opts.drones - 1}")
        if f.restart and (opts.group != 1 or opts.mode != "lockstep"):
            raise ConfigError("a restart needs one process per drone (--group 1) and lockstep mode")


def run_swarm(opts: SwarmOptions) -> SwarmResult:
    """Run one mission; always tears down every child process."""
    _validate(opts)
    say = opts.progress or (lambda msg: None)
    t0 = time.monotonic()
    params, solver_options = load_file(opts.config)
    steps = opts.steps or params.horizon
    run_dir = Path(opts.run_dir) if opts.run_dir else Path(
        __import__("tempfile").mkdtemp(prefix="drone_energy_swarm_"))
    run_dir.mkdir(parents=True, exist_ok=True)
    node_policy = opts.policy
    if opts.policy == "dp":
        table = run_dir / "policy_dp.json"
        TablePolicy.from_solution(solve_exact(params, **solver_options), name="dp").save(table)
        node_policy = str(table)
    policy = policy_from_spec(node_policy, params, solver_options)
    server = use_server(opts)
    domain, domain_lock = claim_domain()
    sup = Supervisor(run_dir / "logs")
    monitor: Monitor | None = None
    summary: dict[str, Any] = {
        "drones": opts.drones, "seed": opts.seed, "steps": steps, "policy": opts.policy, "mode": opts.mode,
        "group": opts.group, "belief_processes": len(groups(opts.drones, opts.group)),
        "participants": participants(opts), "discovery": "server" if server else "localhost", "domain_id": domain,
        "run_dir": str(run_dir), "bag": opts.record_dir, "model_hash": params.hash(),
    }
    errors: list[str] = []
    sim_result: dict | None = None
    interrupted: str | None = None
    try:
        address = None
        if server:
            _, address = start_discovery_server(sup)
            summary["discovery_server"] = address
        child_env = _env(domain, address)
        common = {"config": opts.config or "''", "policy": node_policy, "silence_steps": opts.silence_steps}
        if opts.mode == "lockstep":
            # Stamps start at START_STAMP (long past): the wall-clock watchdog must stay off.
            common["miss_after"] = 0.0
        launched = time.monotonic()
        belief_children = []
        crash = {f.drone: f.step for f in opts.faults if f.target == "drone"}
        for first, count in groups(opts.drones, opts.group):
            steps_ = [crash[i] for i in range(first, first + count) if i in crash]
            belief_children.append(_start_belief(sup, first, count, common, child_env, opts.group,
                                                 min(steps_) if steps_ else None))
        drone_child = {i: c for c, (first, count) in zip(belief_children, groups(opts.drones, opts.group), strict=True)
                       for i in range(first, first + count)}
        recorder = None
        if opts.record_dir:
            # The recorder finds its topics in the graph: a super client in discovery-server mode.
            recorder = _start_recorder(sup, opts.record_dir, _env(domain, address, super_client=True))
        with _environ(_env(domain, address, super_client=True)):
            monitor = Monitor(opts.drones, announce=recorder is not None)
        rec = 1 if recorder else 0
        want = {"belief": (1, 1 + rec), "battery_state": (0, 2 + rec)}
        if recorder:
            want.update({"recharge_cmd": (1, 1), "true_level": (0, 2)})
        say(f"{opts.drones} drones in {len(belief_children)} belief process(es), discovery "
            f"{'server ' + address if server else 'localhost'}, domain {domain}; waiting for the ROS graph")
        watch = belief_children + ([recorder] if recorder else [])
        last: list[str] = []
        told = [time.monotonic()]

        def graph_complete() -> bool:
            sup.sample()
            last[:] = monitor.missing_endpoints(want)
            if last and time.monotonic() - told[0] > 10:
                told[0] = time.monotonic()
                say(f"graph: {len(last)} endpoints missing, e.g. {', '.join(last[:3])}")
            return not last

        try:
            sup.wait_until(graph_complete, opts.timeout, "the ROS graph (every node's publishers and subscribers)",
                           interval=0.1, watch=watch)
        except TimeoutError as exc:
            raise TimeoutError(f"{exc}; still missing {len(last)}: {', '.join(last[:8])}") from None
        summary["graph_seconds"] = time.monotonic() - launched
        monitor.drop_announcers()
        sim_started = time.monotonic()
        # The sim waits for every drone's endpoints (its matched counts): a super client in server mode too.
        sim = _start_sim(sup, opts, steps, run_dir, _env(domain, address, super_client=True))
        say(f"graph complete after {summary['graph_seconds']:.1f} s; sim_node started")
        deadline = t0 + opts.timeout
        injector = _FaultInjector(opts.faults, drone_child, recorder, say)
        monitor.on_decision = injector.on_decision
        restarts: list[dict] = []
        while sim.alive():
            if time.monotonic() > deadline:
                raise TimeoutError(f"mission not finished after {opts.timeout:.0f} s")
            sup.sample()
            for f in injector.crashed():
                if not f.restart:
                    continue
                restarts.append(_restart(sup, monitor, f.drone, f.step, common, child_env, sim))
                say(f"drone {f.drone} restarted from its belief at step {restarts[-1]['restored_step'] - 1}")
            time.sleep(0.05)
        injector.crashed()  # a victim that died on the last step
        for c in injector.killed:
            c.killed = True
        if monitor.first_reading_at is not None:
            summary["sim_ready_seconds"] = monitor.first_reading_at - sim_started
            summary["mission_seconds"] = time.monotonic() - monitor.first_reading_at
        if sim.popen.returncode != 0:
            errors.append(f"sim_node exited with code {sim.popen.returncode}: {sim.log_tail(5)}")
        result_file = run_dir / "sim_result.json"
        if result_file.is_file():
            sim_result = json.loads(result_file.read_text())
        else:
            errors.append("sim_node wrote no result")
        if sim_result:
            # Every drone's last decision and true level arrive with the sim's last step; wait for them.
            lost = {i for i, c in drone_child.items() if c in injector.killed} - {r["drone"] for r in restarts}
            alive = [i for i in range(opts.drones) if i not in lost]
            with contextlib.suppress(TimeoutError):
                sup.wait_until(lambda: all(len(monitor.truth[i]) >= steps for i in range(opts.drones))
                               and all(monitor.decided(i, steps - 1) for i in alive), 10.0, "the last messages")
        summary["restarts"] = restarts
        if recorder is not None and recorder.alive() and sim_result:
            summary["bag_wait_seconds"] = _wait_for_bag(sup, Path(opts.record_dir), opts.drones, steps, recorder)
        summary["fault_killed"] = [c.name for c in injector.killed]
        for c in sup.children:
            if c is not sim and not c.alive() and c not in injector.killed and c.popen.returncode != 0:
                errors.append(f"{c.name} exited with code {c.popen.returncode} during the mission: {c.log_tail(5)}")
    except KeyboardInterrupt:
        interrupted = "interrupted (Ctrl-C)"
    except BaseException as exc:  # noqa: BLE001 - every failure ends in the same teardown and report
        from drone_energy.supervisor import Terminated

        if isinstance(exc, Terminated):
            interrupted = f"terminated ({exc})"
        elif isinstance(exc, (TimeoutError, RuntimeError, OSError, ConfigError)):
            errors.append(str(exc))
        else:
            raise
    finally:
        sup.sample()
        if monitor is not None:
            monitor.close()
        stop = sup.stop_all(order=_stop_order(sup))
        domain_lock.close()
    summary["teardown_seconds"] = stop.seconds
    summary["teardown_sigkilled"] = stop.killed
    summary["shm_files_removed"] = len(stop.shm_removed)
    summary["processes"] = _process_stats(sup)
    if opts.record_dir and Path(opts.record_dir).is_dir():
        summary.update(_finish_bag(Path(opts.record_dir), opts.drones, errors))
    if interrupted:
        errors.append(interrupted)
        summary["interrupted"] = interrupted
    if monitor is not None and sim_result is not None:
        summary.update(_check(opts, params, policy, steps, monitor, sim_result, run_dir, errors))
    if monitor is not None and monitor.bad:
        errors.extend(monitor.bad[:5])
    summary["wall_seconds"] = time.monotonic() - t0
    summary.setdefault("decisions_match", False)
    summary.setdefault("total_cost", None)
    summary.setdefault("offline_total_cost", None)
    summary["errors"] = errors
    summary["ok"] = not errors
    (run_dir / "summary.json").write_text(json.dumps(summary, indent=1))
    return SwarmResult(summary, not errors)


def bag_counts(path: Path, drones: int) -> dict[str, list[int]]:
    """Messages per drone and topic in the bag (what is flushed so far, for a live bag)."""
    from drone_energy import bag

    counts = bag.BagReader(path).count()
    return {t: [counts.get(f"{PREFIX}{i}/{t}", 0) for i in range(drones)] for t in RECORDED}


def _wait_for_bag(sup: Supervisor, path: Path, drones: int, steps: int, recorder: Child) -> float | None:
    """Wait until the recorder has flushed every drone's whole mission (it flushes every flush_period)."""
    from drone_energy import bag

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


def _finish_bag(path: Path, drones: int, errors: list[str]) -> dict[str, Any]:
    """After teardown: a bag the recorder could not finish (SIGKILL) is recovered up to its last flushed chunk."""
    from drone_energy import bag

    out: dict[str, Any] = {}
    try:
        if bag.BagReader(path).incomplete:
            out["bag_recovered"] = [str(p) for p in bag.recover(path)]
        counts = bag_counts(path, drones)
        out["bag_messages"] = {t: sum(v) for t, v in counts.items()}
    except (bag.BagError, OSError) as exc:
        errors.append(f"bag {path}: {exc}")
    return out


class _FaultInjector:
    """Fault injection. A drone's process kills itself after publishing the fault's step (belief_group
    --crash-after); the recorder is SIGKILLed the moment drone 0's decision for the step arrives."""

    def __init__(self, faults: list[Fault], drone_child: dict[int, Child], recorder: Child | None,
                 say: Callable[[str], None]) -> None:
        self.drone_faults = [f for f in faults if f.target == "drone"]
        self.recorder_faults = [f for f in faults if f.target == "recorder"]
        self.drone_child = drone_child
        self.recorder = recorder
        self.say = say
        self.lock = threading.Lock()
        self.killed: list[Child] = []

    def on_decision(self, drone: int, step: int) -> None:
        with self.lock:
            for f in list(self.recorder_faults):
                if drone == 0 and step >= f.step and self.recorder is not None:
                    self.recorder_faults.remove(f)
                    with contextlib.suppress(ProcessLookupError):
                        os.kill(self.recorder.pid, 9)
                    self.killed.append(self.recorder)
                    self.say(f"fault: recorder SIGKILLed after drone 0 decided step {step}")

    def crashed(self) -> list[Fault]:
        """Drone faults whose process has died since the last call."""
        out = []
        with self.lock:
            for f in list(self.drone_faults):
                child = self.drone_child[f.drone]
                if not child.alive():
                    self.drone_faults.remove(f)
                    self.killed.append(child)
                    self.say(f"fault: {child.name} died (SIGKILL after publishing step {f.step})")
                    out.append(f)
        return out


def _start_belief(sup: Supervisor, first: int, count: int, common: dict, env: dict, group: int,
                  crash_after: int | None = None) -> Child:
    args = _ros_args(common)
    if crash_after is not None:
        # Fault injection: the process kills itself right after publishing that step's decision.
        argv = [sys.executable, "-m", "drone_energy.nodes.belief_group", "--first", str(first), "--count", str(count),
                "--prefix", PREFIX, "--crash-after", str(crash_after), *args]
        name = f"belief_{first}" if group == 1 else f"belief_group_{first}-{first + count - 1}"
        return sup.start(name, argv, env=env)
    if group == 1:
        argv = [sys.executable, "-m", "drone_energy.nodes.belief_node", *args, "-r", f"__ns:={PREFIX}{first}"]
        return sup.start(f"belief_{first}", argv, env=env)
    argv = [sys.executable, "-m", "drone_energy.nodes.belief_group", "--first", str(first), "--count", str(count),
            "--prefix", PREFIX, *args]
    return sup.start(f"belief_group_{first}-{first + count - 1}", argv, env=env)


def _start_recorder(sup: Supervisor, out: str, env: dict) -> Child:
    path = Path(out)
    if path.exists():
        path.rmdir()  # the recorder creates the bag directory itself
    path.parent.mkdir(parents=True, exist_ok=True)
    topics = "[" + ",".join(f"'{PREFIX}*/{t}'" for t in RECORDED) + ",'/diagnostics']"
    argv = [sys.executable, "-m", "drone_energy.nodes.recorder_node", "--ros-args", "-p", f"output:={path}",
            "-p", f"topics:={topics}", "-p", "poll_period:=0.2"]
    return sup.start("recorder", argv, env=env)


def _start_sim(sup: Supervisor, opts: SwarmOptions, steps: int, run_dir: Path, env: dict) -> Child:
    p = {"drones": opts.drones, "seed": opts.seed, "steps": steps, "mode": opts.mode, "config": opts.config or "''",
         "result_file": str(run_dir / "sim_result.json"), "step_timeout": opts.step_timeout,
         "wait_for_nodes": opts.timeout, "namespace_prefix": PREFIX,
         # Step 0 waits until the monitor (and the recorder) have matched the sim's publishers.
         "extra_subscribers": 1 + (1 if opts.record_dir else 0)}
    if opts.mode == "lockstep":
        p["start_stamp"] = START_STAMP
    else:
        p["rate"] = opts.rate
    return sup.start("sim_node", [sys.executable, "-m", "sim.sim_node", *_ros_args(p)], env=env)


def _restart(sup: Supervisor, monitor: Monitor, drone: int, crashed_at: int, common: dict, env: dict,
             sim: Child) -> dict:
    """Start drone `drone` again from its last published belief (the documented recovery source).

    The sim re-sends the reading of the step it waits for to a silent drone; the
    restarted node continues from the belief after the step before it.
    """
    with contextlib.suppress(TimeoutError):  # the dead node's last message may still be on its way
        sup.wait_until(lambda: monitor.decided(drone, crashed_at), 10.0, f"drone {drone}'s decision for step {crashed_at}")
    last = monitor.last_belief(drone)
    if last is None:
        raise RuntimeError(f"drone {drone} published no belief before it died: nothing to restore")
    step = int(last["step"]) + 1
    restore = f"{step},{last['mean']!r},{last['variance']!r},{last['charge']!r}"
    args = _ros_args({**common, "mission_start": START_STAMP})
    # It must not decide before the sim and the monitor (and recorder) hear it, or its decisions go unchecked.
    readers = 2 + (1 if sup_has(sup, "recorder") else 0)
    argv = [sys.executable, "-m", "drone_energy.nodes.belief_group", "--first", str(drone), "--count", "1",
            "--prefix", PREFIX, "--restore", restore, "--wait-subscribers", str(readers), *args]
    started = time.monotonic()
    child = sup.start(f"belief_{drone}_restarted", argv, env=env)
    sup.wait_until(lambda: monitor.decided(drone, step) or not sim.alive(), 60.0,
                   f"the restarted drone {drone} to decide step {step}", watch=[child])
    return {"drone": drone, "restored_step": step, "recovered": monitor.decided(drone, step),
            "seconds": time.monotonic() - started}


def sup_has(sup: Supervisor, name: str) -> bool:
    return any(c.name == name and c.alive() for c in sup.children)


def _stop_order(sup: Supervisor) -> list[Child]:
    """Sim first, then the belief processes, the recorder (it finishes the bag), the discovery server last."""
    rank = {"sim_node": 0, "recorder": 2, "discovery_server": 3}
    return sorted(sup.children, key=lambda c: rank.get(c.name, 1))


def _process_stats(sup: Supervisor) -> dict[str, Any]:
    rows = []
    for c in sup.children:
        rows.append({"name": c.name, "pid": c.pid, "returncode": c.popen.returncode, "sigkilled": c.killed,
                     "cpu_seconds": c.stats.cpu_seconds if c.stats else None,
                     "peak_rss_mib": c.peak_rss_mib, "peak_pss_mib": c.peak_pss_mib})
    own = resource.getrusage(resource.RUSAGE_SELF)
    belief = [r for r in rows if r["name"].startswith("belief")]
    return {
        "children": rows,
        "runner": {"cpu_seconds": own.ru_utime + own.ru_stime, "peak_rss_mib": own.ru_maxrss / 1024},
        "belief_cpu_seconds": sum(r["cpu_seconds"] or 0 for r in belief),
        "belief_peak_rss_mib": sum(r["peak_rss_mib"] for r in belief),
        "belief_peak_pss_mib": sum(r["peak_pss_mib"] for r in belief),
        "total_cpu_seconds": sum(r["cpu_seconds"] or 0 for r in rows),
        "total_peak_rss_mib": sum(r["peak_rss_mib"] for r in rows),
        "total_peak_pss_mib": sum(r["peak_pss_mib"] for r in rows),
    }


# ------------------------------------------------------------------ checks


def _gauge_channel():
    from msg_adapters.battery import gauge_channel

    return gauge_channel


def _series(d: dict[int, dict[str, float]], key: str, steps: int) -> np.ndarray:
    return np.array([d[t][key] if t in d else np.nan for t in range(steps)], dtype=float)


def _check(opts: SwarmOptions, params: ModelParams, policy, steps: int, monitor: Monitor, sim_result: dict,
           run_dir: Path, errors: list[str]) -> dict[str, Any]:
    """Decisions against the core (replay and offline evaluator), costs against the offline evaluator."""
    n = opts.drones
    d = draw(params, n, opts.seed, steps=steps)
    sim_rows = sim_result["per_drone"]
    if opts.mode == "free":
        # A decision after its step's deadline was not applied (the sim charged 0): the offline
        # mission must do the same at those steps to be the same mission.
        late = [set(r["straggler_steps"]) for r in sim_rows]
        costs, offline_actions = missions_with_late_steps(params, policy, d, late, channel=_gauge_channel(),
                                                          silence_steps=opts.silence_steps)
    else:
        costs, _, traj = simulate(params, policy, d, keep=True, channel=_gauge_channel())
        offline_actions = traj.action
    base = None
    if opts.baseline:
        base_policy = policy_from_spec(opts.baseline, params)
        base, _, _ = simulate(params, base_policy, d, channel=_gauge_channel())
    per_drone = []
    reading = np.full((n, steps), np.nan)
    mean = np.full((n, steps), np.nan)
    var = np.full((n, steps), np.nan)
    charge = np.full((n, steps), np.nan)
    level = np.full((n, steps), np.nan)
    for i in range(n):
        with monitor.lock:
            b = dict(monitor.beliefs[i])
            tr = dict(monitor.truth[i])
        charge[i], mean[i], var[i] = (_series(b, k, steps) for k in ("charge", "mean", "variance"))
        reading[i] = _series(b, "reading", steps)
        level[i] = _series(tr, "level", steps)
        complete = all(t in b for t in range(steps))
        # Replay: the recorded readings through a fresh DroneController must give the same decisions.
        ctl = DroneController(params, policy, silence_steps=opts.silence_steps)
        replay = np.array([ctl.decide(None if math.isnan(r) else r).charge for r in reading[i]]) if complete else None
        replay_ok = complete and np.array_equal(replay, charge[i])
        offline_ok = complete and np.array_equal(charge[i], offline_actions[i])
        ros_cost = float(sim_rows[i]["discounted_cost"])
        cost_ok = math.isclose(ros_cost, float(costs[i]), rel_tol=1e-12, abs_tol=1e-12)
        row = {"drone": i, "cost": ros_cost, "offline_cost": float(costs[i]), "decisions_match": bool(offline_ok),
               "replay_match": bool(replay_ok), "cost_match": cost_ok, "recharges": int(sim_rows[i]["recharges"]),
               "stragglers": int(sim_rows[i]["stragglers"]), "decisions_received": len(b),
               "failures": int(sim_rows[i]["failures"])}
        if base is not None:
            row["baseline_cost"] = float(base[i])
        if not complete:
            row["first_missing_step"] = next(t for t in range(steps) if t not in b)
        elif not offline_ok:
            row["first_mismatch_step"] = int(np.flatnonzero(charge[i] != offline_actions[i])[0])
        per_drone.append(row)
    bad = [r["drone"] for r in per_drone if not (r["decisions_match"] and r["replay_match"] and r["cost_match"])]
    if bad:
        errors.append(f"drones whose decisions or costs differ from the offline policy: {bad[:20]}")
    # fsum: the totals of equal per-drone costs are equal, whatever the summation order.
    total = math.fsum(r["cost"] for r in per_drone)
    offline_total = math.fsum(float(c) for c in costs)
    out: dict[str, Any] = {
        "decisions_match": not bad, "mismatched_drones": bad, "total_cost": total, "offline_total_cost": offline_total,
        "mean_cost": total / n, "offline_mean_cost": offline_total / n,
        "stragglers": int(sum(r["stragglers"] for r in per_drone)), "per_drone": per_drone,
    }
    if base is not None:
        out["baseline"] = {"policy": opts.baseline, "total_cost": math.fsum(float(c) for c in base),
                           "mean_cost": math.fsum(float(c) for c in base) / n}
    from drone_energy.figures import mission_record

    record = mission_record(params, opts.policy, opts.seed, reading, mean, var, charge,
                            [r["cost"] for r in per_drone], level=level, steps=steps, mode=opts.mode)
    target = Path(opts.record_dir) if opts.record_dir and Path(opts.record_dir).is_dir() else run_dir
    (target / "mission.json").write_text(json.dumps(record))
    out["mission_record"] = str(target / "mission.json")
    return out


def format_table(s: dict[str, Any]) -> str:
    """The per-drone and total table printed by `drone-energy swarm`."""
    lines = []
    base = s.get("baseline")
    head = f"{'drone':>5} {'cost (ROS)':>12} {'offline':>12} {'match':>6} {'recharges':>9} {'stragglers':>10}"
    if base:
        head += f" {base['policy'] + ' (offline)':>20}"
    lines.append(head)
    for r in s.get("per_drone", []):
        ok = "yes" if r["decisions_match"] and r["replay_match"] and r["cost_match"] else "NO"
        line = (f"{r['drone']:>5} {r['cost']:>12.4f} {r['offline_cost']:>12.4f} {ok:>6} {r['recharges']:>9} "
                f"{r['stragglers']:>10}")
        if base:
            line += f" {r['baseline_cost']:>20.4f}"
        lines.append(line)
    if s.get("total_cost") is not None:
        total = f"{'total':>5} {s['total_cost']:>12.4f} {s['offline_total_cost']:>12.4f} " \
                f"{'yes' if s['decisions_match'] else 'NO':>6}"
        if base:
            total += " " * 28 + f"{base['total_cost']:>20.4f}"
        lines.append(total)
        lines.append(f"{'mean':>5} {s['mean_cost']:>12.4f} {s['offline_mean_cost']:>12.4f}"
                     + (" " * 35 + f"{base['mean_cost']:>20.4f}" if base else ""))
    t = [f"wall {s['wall_seconds']:.1f} s"]
    for key, label in (("graph_seconds", "graph"), ("sim_ready_seconds", "sim ready"), ("mission_seconds", "mission"),
                       ("teardown_seconds", "teardown")):
        if s.get(key) is not None:
            t.append(f"{label} {s[key]:.1f} s")
    lines.append(f"{s['drones']} drones, {s['belief_processes']} belief process(es), {s['discovery']} discovery, "
                 f"domain {s['domain_id']}: " + ", ".join(t))
    p = s.get("processes")
    if p:
        lines.append(f"CPU {p['total_cpu_seconds']:.1f} s in children (belief {p['belief_cpu_seconds']:.1f} s), "
                     f"peak RSS {p['total_peak_rss_mib']:.0f} MiB, PSS {p['total_peak_pss_mib']:.0f} MiB")
    if s.get("bag"):
        lines.append(f"bag: {s['bag']}")
    for e in s.get("errors", []):
        lines.append(f"FAILED: {e}")
    return "\n".join(lines)
