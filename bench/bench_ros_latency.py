"""Benchmark of the ROS 2 runtime: reading-to-command latency and per-reading compute.

    .venv/bin/python bench/bench_ros_latency.py [--readings 2000] [--rate 0] [--repeats 5]

1. Latency through ROS on loopback: this process publishes a
   sensor_msgs/BatteryState to a belief_node running as its own process
   (lib/drone_energy/belief_node, policy dp) and times until the
   std_msgs/Float32 recharge_cmd of that step comes back; back to back
   (--rate 0) or paced at --rate Hz. For the node's battery_qos `default`
   (reliable) and `sensor_data` (best effort; lost readings are counted and
   left out). p50, p99 and max over --readings readings after 100 warm-up
   ones.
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
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from drone_energy.domain import claim_domain

EXE = Path(sys.prefix) / "lib" / "drone_energy" / "belief_node"
SEC = 1_000_000_000


def percentiles(ns: list[int]) -> tuple[float, float, float]:
    a = np.asarray(ns, dtype=float) / 1e3
    return float(np.percentile(a, 50)), float(np.percentile(a, 99)), float(a.max())


def latency(qos: str, readings: int, rate: float, warmup: int = 100) -> dict:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, qos_profile_sensor_data
    from sensor_msgs.msg import BatteryState
    from std_msgs.msg import Float32

    from msg_adapters.battery import fill_battery_state

    node_proc = subprocess.Popen(
        [str(EXE), "--ros-args", "-r", "__ns:=/bench", "-p", f"battery_qos:={qos}", "-p", "miss_after:=0.0",
         "-p", "qos_depth:=10"],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("latency_probe", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    pub_qos = qos_profile_sensor_data if qos == "sensor_data" else QoSProfile(depth=10)
    pub = node.create_publisher(BatteryState, "/bench/battery_state", pub_qos)
    got: list[int] = []
    node.create_subscription(Float32, "/bench/recharge_cmd", lambda m: got.append(time.perf_counter_ns()), 100)
    try:
        deadline = time.monotonic() + 60
        while not (pub.get_subscription_count() and node.count_publishers("/bench/recharge_cmd")):
            ex.spin_once(timeout_sec=0.05)
            if time.monotonic() > deadline or node_proc.poll() is not None:
                raise RuntimeError("belief_node did not come up")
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
                if lost > max(50, total // 10):  # a wedged link: say so instead of waiting 0.5 s per reading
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
        node_proc.send_signal(signal.SIGINT)
        try:
            node_proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            os.killpg(node_proc.pid, signal.SIGKILL)
            node_proc.wait()


def compute(policy: str, readings: int, repeats: int) -> dict:
    import rclpy
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import BatteryState
    from std_msgs.msg import Float32

    from drone_energy.nodes.belief_node import BeliefNode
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
            belief_msg(d)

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
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    sys.stdout.reconfigure(line_buffering=True)
    # Killed (SIGTERM, e.g. by `timeout`): unwind through the finally blocks, which stop the belief_node child.
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
    domain, _lock = claim_domain()
    os.environ["ROS_DOMAIN_ID"] = str(domain)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)

    pace = f"paced at {args.rate:g} Hz" if args.rate > 0 else "back to back"
    print(f"reading-to-command latency, BatteryState -> belief_node (separate process, dp) -> recharge_cmd, "
          f"{args.readings} readings {pace}, ROS_DOMAIN_ID {domain}")
    print(f"{'battery_qos':<12} {'n':>6} {'lost':>5} {'p50 us':>8} {'p99 us':>8} {'max us':>8}  p99 < 2 ms")
    for qos in ("default", "sensor_data"):
        r = latency(qos, args.readings, args.rate)
        print(f"{r['qos']:<12} {r['n']:>6} {r['lost']:>5} {r['p50_us']:>8.0f} {r['p99_us']:>8.0f} {r['max_us']:>8.0f}"
              f"  {'yes' if r['p99_us'] < 2000 else 'NO'}")

    print(f"\nper-reading compute of the belief_node callback (in-process, median of {args.repeats} runs of "
          f"{args.readings} readings; the paper claims < 1 ms per decision, the goal is < 20 us)")
    print(f"{'policy':<16} {'process us':>11} {'p99 us':>8} {'+messages us':>13} {'p99 us':>8}")
    for policy in ("dp", "static:30,80"):
        r = compute(policy, args.readings, args.repeats)
        (m1, q1), (m2, q2) = r["process"], r["process+messages"]
        print(f"{policy:<16} {m1:>11.1f} {q1:>8.1f} {m2:>13.1f} {q2:>8.1f}")


if __name__ == "__main__":
    main()
