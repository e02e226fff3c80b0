"""Benchmark of the ROS 2 runtime: reading-to-command latency and per-reading compute.

    .venv/bin/python bench/bench_ros_latency.py [--readings 2000] [--rate 0] [--rounds 3] [--fifo 50] [--repeats 5]

1. Latency through ROS on loopback: this process publishes a
   sensor_msgs/BatteryState to a belief_node running as its own process
   (lib/drone_energy/belief_node, policy dp) and times until the
   std_msgs/Float32 recharge_cmd of that step comes back; back to back
   (--rate 0) or paced at --rate Hz. For the node's battery_qos `default`
   (reliable) and `sensor_data` (best effort; lost readings are counted and
   left out). p50, p99 and max over --readings readings after 100 warm-up
   ones; each round under default scheduling and, where permitted, with the
   node and the probe SCHED_FIFO (`chrt -f 50`, how a latency-critical node is
   run on a shared onboard computer), interleaved; then the median per row.
2. Per-reading compute of the node's callback, in-process with no peers:
   `process` (adapter, validation, step clock, Kalman update, policy) and
   `process` + building the two output messages, for the dp table and a
   static policy; the median over --repeats runs of the mean per reading, and
   the p99 of single readings.

Not a test: nothing here fails. The machine is shared: run it with nice and
read medians.
"""

from __future__ import annotations

import argparse
import math
import os
import signal
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from drone_energy.domain import claim_domain
from drone_energy.supervisor import Child, Supervisor

EXE = Path(sys.prefix) / "lib" / "drone_energy" / "belief_node"
SEC = 1_000_000_000


def load() -> str:
    return " ".join(f"{v:.2f}" for v in os.getloadavg())


def sched_name(priority: int) -> str:
    return f"fifo:{priority}" if priority else "default"


def percentiles(ns: list[int]) -> tuple[float, float, float]:
    a = np.asarray(ns, dtype=float) / 1e3
    return float(np.percentile(a, 50)), float(np.percentile(a, 99)), float(a.max())


def set_fifo(priority: int) -> None:
    """This thread SCHED_FIFO at `priority`, or back to SCHED_OTHER for 0. Threads started later inherit it."""
    if priority:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    else:
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))


def fifo_allowed() -> bool:
    try:
        set_fifo(1)
    except PermissionError:
        return False
    set_fifo(0)
    return True


def latency(qos: str, readings: int, rate: float, fifo: int = 0, warmup: int = 100) -> dict:
    """One belief_node, one probe; with fifo > 0 both run SCHED_FIFO at that priority (DDS threads included)."""
    set_fifo(fifo)  # before this round's rclpy context: its DDS threads inherit the policy
    try:
        return _latency(qos, readings, rate, fifo, warmup)
    finally:
        set_fifo(0)


def handshake(node, ex, pub, got: list[int], ns: str, belief_node: Child, timeout: float = 60.0) -> None:
    """Publish until the node answers, then reset its mission, so that the measured readings are steps 0, 1, ...

    This is also the wait for the node to come up: the probe can count a match before the node's
    reader has matched the probe's writer (discovery is asymmetric), and a best-effort reading sent
    in that gap is dropped for good.
    """
    from sensor_msgs.msg import BatteryState
    from std_srvs.srv import Trigger

    from msg_adapters.battery import fill_battery_state

    reset = node.create_client(Trigger, f"{ns}/reset_mission")
    msg = BatteryState()
    deadline = time.monotonic() + timeout
    k = 0
    while not got:
        if time.monotonic() > deadline or not belief_node.alive():
            raise RuntimeError(f"belief_node answered none of {k} readings in {timeout:.0f} s:\n{belief_node.log_tail()}")
        fill_battery_state(msg, time.time_ns() + k * SEC, 0.6, math.nan)
        pub.publish(msg)
        k += 1
        ex.spin_once(timeout_sec=0.2)
    while not reset.service_is_ready():
        ex.spin_once(timeout_sec=0.05)
    future = reset.call_async(Trigger.Request())
    ex.spin_until_future_complete(future, timeout_sec=10)
    if not (future.done() and future.result().success):
        raise RuntimeError("reset_mission failed")
    node.destroy_client(reset)
    end = time.monotonic() + 0.2  # commands still on their way from the handshake
    while time.monotonic() < end:
        ex.spin_once(timeout_sec=0.05)
    got.clear()


def _latency(qos: str, readings: int, rate: float, fifo: int, warmup: int) -> dict:


    # A namespace of its own: a belief_node left over from a killed run (same domain id, later reused)
    # must not answer in this one's place.
    ns = f"/bench_{os.getpid()}_{time.monotonic_ns()}"
    chrt = ["chrt", "-f", str(fifo)] if fifo else []
    argv = [*chrt, str(EXE), "--ros-args", "-r", f"__ns:={ns}", "-p", f"battery_qos:={qos}", "-p", "miss_after:=0.0",
            "-p", "qos_depth:=10"]
    with tempfile.TemporaryDirectory(prefix="bench_latency_") as logs, Supervisor(logs) as sup:
        # The supervisor's child dies with this process, even when it is SIGKILLed.
        belief_node = sup.start("belief_node", argv)
        return _measure(qos, readings, rate, warmup, ns, belief_node)


def _measure(qos: str, readings: int, rate: float, warmup: int, ns: str, belief_node: Child) -> dict:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, qos_profile_sensor_data
    from sensor_msgs.msg import BatteryState
    from std_msgs.msg import Float32

    from msg_adapters.battery import fill_battery_state

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("latency_probe", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    pub_qos = qos_profile_sensor_data if qos == "sensor_data" else QoSProfile(depth=10)
    pub = node.create_publisher(BatteryState, f"{ns}/battery_state", pub_qos)
    got: list[int] = []
    node.create_subscription(Float32, f"{ns}/recharge_cmd", lambda m: got.append(time.perf_counter_ns()), 100)
    try:
        handshake(node, ex, pub, got, ns, belief_node)
        base = time.time_ns()
        total = warmup + readings
        samples: list[int] = []
        lost = 0
        msg = BatteryState()
        period = 1.0 / rate if rate > 0 else 0.0
        next_at = time.perf_counter()
        for i in tqdm(range(total), desc=f"latency {qos}", leave=False):
            if period:
                while time.perf_counter() < next_at:
                    pass
                next_at += period
            fill_battery_state(msg, base + i * SEC, 0.6 - 0.01 * (i % 40), math.nan)
            want = i + 1  # a lost reading's step is taken predict-only with the next one
            t0 = time.perf_counter_ns()
            pub.publish(msg)
            limit = time.monotonic() + 0.5
            while len(got) < want and time.monotonic() < limit:
                ex.spin_once(timeout_sec=0.05)  # wakes when the command arrives: no busy wait
            if len(got) < want:
                lost += 1
                if lost > total // 10 or lost == i + 1 == 20:  # a wedged link: say so, don't wait 0.5 s per reading
                    raise RuntimeError(f"{qos}: {lost} of {i + 1} readings got no command within 0.5 s")
                continue
            if i >= warmup:
                samples.append(got[-1] - t0)
        p50, p99, worst = percentiles(samples)
        return {"qos": qos, "n": len(samples), "lost": lost, "p50_us": p50, "p99_us": p99, "max_us": worst}
    finally:
        ex.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=ctx)


def compute(policy: str, readings: int, repeats: int) -> dict:
    import rclpy
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import BatteryState
    from std_msgs.msg import Float32

    from drone_energy.nodes.belief_node import BeliefNode
    from drone_energy.risk import step_risk_one
    from msg_adapters.battery import fill_battery_state
    from msg_adapters.runtime import belief_msg

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = BeliefNode(context=ctx, parameter_overrides=[Parameter("policy", value=policy),
                                                        Parameter("miss_after", value=0.0)])
    msgs = []
    for i in range(readings):
        m = BatteryState()
        fill_battery_state(m, (i + 1) * SEC, 0.6 - 0.01 * (i % 50), math.nan)
        msgs.append(m)

    def build(m) -> None:
        for d in node.process(m, 0):
            Float32(data=d.charge)
            belief_msg(d, *step_risk_one(node.controller.params, d.mean, d.var, d.charge))

    out = {"policy": policy}
    try:
        for label, fn in (("process", lambda m: node.process(m, 0)), ("process+messages", build)):
            means, singles = [], []
            for _ in range(repeats):
                node.controller.reset()
                node.steps.reset()
                start = time.perf_counter_ns()
                for m in msgs:
                    t = time.perf_counter_ns()
                    fn(m)
                    singles.append(time.perf_counter_ns() - t)
                means.append((time.perf_counter_ns() - start) / len(msgs) / 1e3)
            out[label] = (statistics.median(means), percentiles(singles)[1])
    finally:
        node.destroy_node()
        rclpy.shutdown(context=ctx)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--readings", type=int, default=2000)
    ap.add_argument("--rate", type=float, default=0.0, help="readings per second (0: back to back)")
    ap.add_argument("--repeats", type=int, default=5, help="runs of the in-process compute measurement")
    ap.add_argument("--rounds", type=int, default=3, help="latency rounds (each: every scheduling x QoS)")
    ap.add_argument("--fifo", type=int, default=50, metavar="PRIO",
                    help="also measure with the node and the probe SCHED_FIFO at PRIO, as `chrt -f PRIO` "
                         "would run them (0: default scheduling only)")
    args = ap.parse_args()
    sys.stdout.reconfigure(line_buffering=True)
    # Killed (SIGTERM, e.g. by `timeout`): unwind through the finally blocks, which stop the belief_node child.
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
    domain, _lock = claim_domain()
    os.environ["ROS_DOMAIN_ID"] = str(domain)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)

    pace = f"paced at {args.rate:g} Hz" if args.rate > 0 else "back to back"
    fifo = args.fifo if args.fifo and fifo_allowed() else 0
    if args.fifo and not fifo:
        print("SCHED_FIFO not permitted here (no CAP_SYS_NICE): default scheduling only")
    schedules = [0, fifo] if fifo else [0]
    print(f"reading-to-command latency, BatteryState -> belief_node (separate process, dp) -> recharge_cmd, "
          f"{args.readings} readings {pace}, {args.rounds} rounds, ROS_DOMAIN_ID {domain}, load average {load()}")
    print(f"{'scheduling':<12} {'battery_qos':<12} {'n':>6} {'lost':>5} {'p50 us':>8} {'p99 us':>8} {'max us':>8}  p99 < 2 ms")
    rows: dict[tuple[int, str], list[dict]] = {}
    for _ in range(args.rounds):
        for prio in schedules:  # interleaved, so that both see the same machine
            for qos in ("default", "sensor_data"):
                try:
                    r = latency(qos, args.readings, args.rate, prio)
                except RuntimeError as exc:
                    print(f"{sched_name(prio):<12} {qos:<12} failed: {exc}")
                    continue
                rows.setdefault((prio, qos), []).append(r)
                print(f"{sched_name(prio):<12} {qos:<12} {r['n']:>6} {r['lost']:>5} {r['p50_us']:>8.0f} "
                      f"{r['p99_us']:>8.0f} {r['max_us']:>8.0f}  {'yes' if r['p99_us'] < 2000 else 'NO'}")
    print(f"\nmedian over rounds (load average now {load()}):")
    print(f"{'scheduling':<12} {'battery_qos':<12} {'rounds':>6} {'p50 us':>8} {'p99 us':>8}  p99 < 2 ms")
    for (prio, qos), rs in rows.items():
        p50 = statistics.median(r["p50_us"] for r in rs)
        p99 = statistics.median(r["p99_us"] for r in rs)
        print(f"{sched_name(prio):<12} {qos:<12} {len(rs):>6} {p50:>8.0f} {p99:>8.0f}  {'yes' if p99 < 2000 else 'NO'}")
    for qos in ("default", "sensor_data"):
        if fifo and (0, qos) in rows and (fifo, qos) in rows:
            ratio = statistics.median(r["p99_us"] for r in rows[(0, qos)]) / statistics.median(
                r["p99_us"] for r in rows[(fifo, qos)])
            print(f"p99 default scheduling / SCHED_FIFO, {qos}: {ratio:.2f}x")

    print(f"\nper-reading compute of the belief_node callback (in-process, median of {args.repeats} runs of "
          f"{args.readings} readings; the paper claims < 1 ms per decision, the goal is < 20 us)")
    print(f"{'policy':<16} {'process us':>11} {'p99 us':>8} {'+messages us':>13} {'p99 us':>8}")
    for policy in ("dp", "static:30,80"):
        r = compute(policy, args.readings, args.repeats)
        (m1, q1), (m2, q2) = r["process"], r["process+messages"]
        print(f"{policy:<16} {m1:>11.1f} {q1:>8.1f} {m2:>13.1f} {q2:>8.1f}")


if __name__ == "__main__":
    main()
