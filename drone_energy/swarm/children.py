"""The run's child processes: their environment (given to each explicitly), command lines, the
restart of a crashed drone, the stop order and the CPU/memory table. No ROS import."""

from __future__ import annotations

import contextlib
import os
import resource
import sys
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from drone_energy.supervisor import Child, Supervisor
from drone_energy.swarm.monitor_link import MonitorLink
from drone_energy.swarm.options import PREFIX, RECORDED, START_STAMP, START_TOPIC, SwarmOptions


def ros_args(params: Mapping[str, object]) -> list[str]:
    out = ["--ros-args"]
    for k, v in params.items():
        out += ["-p", f"{k}:={v}"]
    return out


def child_env(base: Mapping[str, str], domain: int, discovery_server: str | None,
              super_client: bool = False) -> dict[str, str]:
    """The environment of one child: `base` (the runner's, unchanged) with the run's ROS settings."""
    env = dict(base)
    env["ROS_DOMAIN_ID"] = str(domain)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.pop("ROS_LOCALHOST_ONLY", None)
    env["AMENT_PREFIX_PATH"] = os.pathsep.join(p for p in (sys.prefix, base.get("AMENT_PREFIX_PATH", "")) if p)
    env["PYTHONUNBUFFERED"] = "1"
    if discovery_server:
        env["ROS_DISCOVERY_SERVER"] = discovery_server
        if super_client:
            env["ROS_SUPER_CLIENT"] = "TRUE"  # graph tools see every endpoint, not only matched ones
    else:
        env.pop("ROS_DISCOVERY_SERVER", None)
        env.pop("ROS_SUPER_CLIENT", None)
    return env


def start_belief(sup: Supervisor, first: int, count: int, common: dict, env: dict, group: int,
                 crash_after: int | None = None) -> Child:
    args = ros_args(common)
    if crash_after is not None:
        # Fault injection: the process kills itself right after publishing that step's decision.
        argv = [sys.executable, "-m", "drone_energy.nodes.belief_group", "--first", str(first), "--count", str(count),
                "--prefix", PREFIX, "--crash-after", str(crash_after), *args]
        name = f"belief_{first}" if group == 1 else f"belief_group_{first}-{first + count - 1}"
        return sup.start(name, argv, env=env)
    if group == 1:
        argv = [sys.executable, "-m", "drone_energy.nodes.belief_node", *args, "-r", f"__ns:={PREFIX}{first}"]
        return sup.start(f"belief_{first}", argv, env=env)
    # --lean: a group's nodes have only their drone's topics and reset service (belief_group's doc)
    argv = [sys.executable, "-m", "drone_energy.nodes.belief_group", "--first", str(first), "--count", str(count),
            "--prefix", PREFIX, "--lean", *args]
    return sup.start(f"belief_group_{first}-{first + count - 1}", argv, env=env)


def start_recorder(sup: Supervisor, out: str, env: dict) -> Child:
    path = Path(out)
    if path.exists():
        path.rmdir()  # the recorder creates the bag directory itself
    path.parent.mkdir(parents=True, exist_ok=True)
    topics = "[" + ",".join(f"'{PREFIX}*/{t}'" for t in RECORDED) + ",'/diagnostics']"
    argv = [sys.executable, "-m", "drone_energy.nodes.recorder_node", "--ros-args", "-p", f"output:={path}",
            "-p", f"topics:={topics}", "-p", "poll_period:=0.2"]
    return sup.start("recorder", argv, env=env)


def start_sim(sup: Supervisor, opts: SwarmOptions, steps: int, run_dir: Path, env: dict) -> Child:
    p = {"drones": opts.drones, "seed": opts.seed, "steps": steps, "mode": opts.mode, "config": opts.config or "''",
         "result_file": str(run_dir / "sim_result.json"), "step_timeout": opts.step_timeout,
         "silent_timeout": opts.silent_timeout,
         "wait_for_nodes": opts.timeout, "namespace_prefix": PREFIX,
         # Step 0 waits until the monitor (and the recorder) have matched the sim's publishers; of battery_state
         # the monitor reads drone 0's only.
         "extra_subscribers": 1 + (1 if opts.record_dir else 0), "extra_battery_subscribers": 1 if opts.record_dir else 0}
    if opts.pads:
        p["pads"] = True
    p["start_topic"] = START_TOPIC  # started beside the drones; step 0 waits for the runner's go
    if opts.mode == "lockstep":
        p["start_stamp"] = START_STAMP
    else:  # stamps on the wall clock, one period apart (the belief nodes' step_period, runner.py)
        p["rate"] = opts.rate
        p["step_period"] = 1.0 / opts.rate
    return sup.start("sim_node", [sys.executable, "-m", "sim.sim_node", *ros_args(p)], env=env)


def start_charger(sup: Supervisor, opts: SwarmOptions, env: dict) -> Child:
    """charger_node in lockstep rounds of the swarm's drones (docs/guide/pads.md)."""
    # Pad clients beat every 0.5 s between steps: a lease of 2-5 s spots a dead holder. A round gives up on a
    # silent drone before the sim does (step_timeout), so the live drones' answers still make the step.
    lease = min(max(2.0, opts.step_timeout), 5.0)
    p = {"pads": opts.pads, "allocator": opts.allocator, "drones": opts.drones, "config": opts.config or "''",
         "lease_timeout": lease, "request_timeout": lease, "round_timeout": opts.step_timeout / 2, "tick_period": 0.05}
    return sup.start("charger_node", [sys.executable, "-m", "drone_energy.nodes.charger_node", *ros_args(p)], env=env)


@dataclass
class Restart:
    drone: int
    restored_step: int  # the first step the restarted node decides
    recovered: bool  # it decided that step
    seconds: float


def restart(sup: Supervisor, monitor: MonitorLink, drone: int, crashed_at: int, common: dict, env: dict,
            sim: Child) -> Restart:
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
    args = ros_args({**common, "mission_start": START_STAMP})
    # It must not decide before the sim and the monitor (and recorder) hear it, or its decisions go unchecked.
    readers = 2 + (1 if running(sup, "recorder") else 0)
    argv = [sys.executable, "-m", "drone_energy.nodes.belief_group", "--first", str(drone), "--count", "1",
            "--prefix", PREFIX, "--restore", restore, "--wait-subscribers", str(readers), *args]
    started = time.monotonic()
    child = sup.start(f"belief_{drone}_restarted", argv, env=env)
    sup.wait_until(lambda: monitor.decided(drone, step) or not sim.alive(), 60.0,
                   f"the restarted drone {drone} to decide step {step}", watch=[child])
    return Restart(drone, step, monitor.decided(drone, step), time.monotonic() - started)


def running(sup: Supervisor, name: str) -> bool:
    return any(c.name == name and c.alive() for c in sup.children)


def stop_order(sup: Supervisor) -> list[Child]:
    """Monitor and sim first, then the belief processes, the recorder (it finishes the bag), the discovery
    server last."""
    rank = {"swarm_monitor": 0, "sim_node": 0, "recorder": 2, "discovery_server": 3}
    return sorted(sup.children, key=lambda c: rank.get(c.name, 1))


@dataclass
class ChildUsage:
    name: str
    pid: int
    returncode: int | None
    sigkilled: bool
    cpu_seconds: float | None  # None: never sampled alive
    peak_rss_mib: float
    peak_pss_mib: float


@dataclass
class RunnerUsage:
    cpu_seconds: float
    peak_rss_mib: float


@dataclass
class Usage:
    """CPU seconds and peak memory of every child (the monitor among them) and of this runner."""

    children: list[ChildUsage]
    runner: RunnerUsage
    belief_cpu_seconds: float
    belief_peak_rss_mib: float
    belief_peak_pss_mib: float
    total_cpu_seconds: float
    total_peak_rss_mib: float
    total_peak_pss_mib: float


def process_stats(sup: Supervisor) -> Usage:
    rows = [ChildUsage(c.name, c.pid, c.popen.returncode, c.killed, c.stats.cpu_seconds if c.stats else None,
                       c.peak_rss_mib, c.peak_pss_mib) for c in sup.children]
    own = resource.getrusage(resource.RUSAGE_SELF)
    belief = [r for r in rows if r.name.startswith("belief")]
    return Usage(
        children=rows,
        runner=RunnerUsage(own.ru_utime + own.ru_stime, own.ru_maxrss / 1024),
        belief_cpu_seconds=sum(r.cpu_seconds or 0 for r in belief),
        belief_peak_rss_mib=sum(r.peak_rss_mib for r in belief),
        belief_peak_pss_mib=sum(r.peak_pss_mib for r in belief),
        total_cpu_seconds=sum(r.cpu_seconds or 0 for r in rows),
        total_peak_rss_mib=sum(r.peak_rss_mib for r in rows),
        total_peak_pss_mib=sum(r.peak_pss_mib for r in rows),
    )
