"""Recorder throughput (no drops at N drones x R Hz) and replay speed.

    .venv/bin/python bench/bench_recorder.py [--drones 50] [--hz 10] [--seconds 20] [--repeats 3]

Throughput: this process publishes, for every drone, the runtime's four
per-drone topics (battery_state, recharge_cmd, belief, true_level; reliable)
at `hz`, i.e. drones x 4 x hz messages/s, from one rclpy node; a
recorder_node process (defaults: flush every 0.5 s, zstd chunks) records
them. Per run it prints the published and recorded counts (drops =
published - recorded), the achieved rate, the recorder's CPU (share of one
core) and the bag's size; medians over repeats.

Replay: a bag of `drones` x 50 steps written offline (the core's evaluator
and DroneController decisions, published in the nodes' message layouts) is
replayed by `drone-energy replay`'s engine (mission.load + replay.replay,
policy solved beforehand): median seconds, steps/s and messages/s.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from drone_energy import bag, mission, replay
from drone_energy.domain import claim_domain
from drone_energy.evaluate import draw, simulate
from drone_energy.model import ModelParams
from drone_energy.onboard import Decision, DroneController
from drone_energy.policies import TablePolicy
from drone_energy.solver import solve_exact
from drone_energy.supervisor import Supervisor, proc_stats
from msg_adapters.battery import OcvCurve, fill_battery_state, gauge_channel, gauge_fraction
from msg_adapters.logs.rosbag import decoded_percents
from msg_adapters.runtime import belief_msg, true_level_msg

LIB = Path(sys.prefix) / "lib" / "drone_energy"
TOPICS = ("battery_state", "recharge_cmd", "belief", "true_level")


def throughput_run(drones: int, hz: float, seconds: float, work: Path, env: dict) -> dict:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile
    from sensor_msgs.msg import BatteryState
    from std_msgs.msg import Float32, Float64MultiArray

    out, status = work / "bag", work / "status.json"
    os.environ.update(env)
    with Supervisor(log_dir=work / "logs") as sup:
        rec = sup.start("recorder", [str(LIB / "recorder_node"), "--ros-args", "-p", f"output:={out}",
                                     "-p", f"expect_drones:={drones}", "-p", f"status_file:={status}"], env=env)
        ctx = rclpy.Context()
        rclpy.init(context=ctx)
        try:
            node = rclpy.create_node("bench_publisher", context=ctx)
            qos = QoSProfile(depth=100)
            types = {"battery_state": BatteryState, "recharge_cmd": Float32, "belief": Float64MultiArray,
                     "true_level": Float64MultiArray}
            pubs = {(i, t): node.create_publisher(types[t], f"/drone_{i}/{t}", qos) for i in range(drones) for t in TOPICS}
            names = {f"/drone_{i}/{t}" for i in range(drones) for t in TOPICS}
            sup.wait_until(lambda: status.is_file() and names <= set(json.loads(status.read_text())["matched"]),
                           timeout=120, what="recorder matched", watch=[rec])
            ex = SingleThreadedExecutor(context=ctx)
            ex.add_node(node)
            sent = 0
            cpu0 = proc_stats(rec.pid).cpu_seconds
            start = time.monotonic()
            period = 1.0 / hz
            step = 0
            while time.monotonic() - start < seconds:
                now = time.time_ns()
                for i in range(drones):
                    b = BatteryState()
                    fill_battery_state(b, now, 0.5, 15.0, frame_id=f"drone_{i}")
                    pubs[(i, "battery_state")].publish(b)
                    pubs[(i, "recharge_cmd")].publish(Float32(data=0.0))
                    d = Decision(step, 50.0, True, 50.0, 1.0, 0.0, 0, False)
                    pubs[(i, "belief")].publish(belief_msg(d))
                    pubs[(i, "true_level")].publish(true_level_msg(step, 50.0, 50.0, 1.0))
                    sent += 4
                step += 1
                due = start + step * period
                while time.monotonic() < due:
                    ex.spin_once(timeout_sec=max(0.0, due - time.monotonic()))
            elapsed = time.monotonic() - start

            def recorded() -> int:
                try:
                    return sum(bag.BagReader(out).count().values())
                except bag.BagError:
                    return 0

            try:
                sup.wait_until(lambda: recorded() >= sent, timeout=30, what="every message flushed", watch=[rec])
            except TimeoutError:
                pass
            cpu = proc_stats(rec.pid).cpu_seconds - cpu0
            node.destroy_node()
        finally:
            rclpy.shutdown(context=ctx)
        sup.stop(rec)
    counts = bag.BagReader(out).count()
    got = sum(v for k, v in counts.items() if k != "/diagnostics")
    size = sum(f.stat().st_size for f in out.iterdir())
    return {"sent": sent, "recorded": got, "drops": sent - got, "rate": sent / elapsed, "cpu_share": cpu / elapsed,
            "mib": size / 2**20, "exit": rec.popen.returncode}


def simulated_bag(path: Path, params: ModelParams, policy: TablePolicy, drones: int, seed: int = 0) -> int:
    """A bag as the nodes would record it for `drones` x T steps; returns the message count."""
    d = draw(params, drones, seed)
    _, _, tr = simulate(params, policy, d, channel=gauge_channel, keep=True)
    ocv = OcvCurve()
    t0 = 1_700_000_000 * bag.SEC
    with bag.BagWriter(path, flush_period=math.inf) as w:
        for i in range(drones):
            for t, typ in (("battery_state", "sensor_msgs/msg/BatteryState"), ("recharge_cmd", "std_msgs/msg/Float32"),
                           ("belief", "std_msgs/msg/Float64MultiArray"), ("true_level", "std_msgs/msg/Float64MultiArray")):
                w.add_topic(f"/drone_{i}/{t}", typ)
        from sensor_msgs.msg import BatteryState

        for i in range(drones):
            ctl = DroneController(params, policy)
            for t in range(params.horizon):
                now = t0 + t * bag.SEC + i
                frac = float(gauge_fraction(tr.level[i, t] + d.noise[i, t]))
                msg = BatteryState()
                fill_battery_state(msg, now, frac, float(ocv.to_voltage(frac * 100.0)))
                w.write_message(f"/drone_{i}/battery_state", msg, now)
                dec = ctl.decide(tr.reading[i, t])
                w.write_message(f"/drone_{i}/recharge_cmd", {"data": dec.charge}, now + 1000)
                w.write_message(f"/drone_{i}/belief", belief_msg(dec), now + 2000)
                w.write_message(f"/drone_{i}/true_level", true_level_msg(t, tr.level[i, t], tr.reading[i, t],
                                                                         tr.cost[i, t]), now + 3000)
        return w.message_count


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--drones", type=int, default=50)
    ap.add_argument("--hz", type=float, default=10.0)
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--skip-throughput", action="store_true")
    args = ap.parse_args()
    work = Path(tempfile.mkdtemp(prefix="bench_recorder_"))
    if not args.skip_throughput:
        domain, _lock = claim_domain()
        env = {**os.environ, "ROS_DOMAIN_ID": str(domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
               "AMENT_PREFIX_PATH": sys.prefix}
        runs = [throughput_run(args.drones, args.hz, args.seconds, work / f"run{k}", env) for k in range(args.repeats)]
        want = args.drones * len(TOPICS) * args.hz
        print(f"recorder: {args.drones} drones x {len(TOPICS)} topics x {args.hz:g} Hz = {want:.0f} msg/s wanted, "
              f"{args.seconds:g} s per run, {args.repeats} runs")
        print(f"{'run':>4} {'sent':>8} {'recorded':>9} {'drops':>6} {'msg/s':>8} {'recorder CPU':>13} {'MiB':>6}")
        for k, r in enumerate(runs):
            print(f"{k:>4} {r['sent']:>8} {r['recorded']:>9} {r['drops']:>6} {r['rate']:>8.0f} "
                  f"{r['cpu_share']:>12.0%} {r['mib']:>6.2f}")
        print(f"median: {statistics.median(r['rate'] for r in runs):.0f} msg/s achieved "
              f"({statistics.median(r['rate'] for r in runs) / want:.2f} x wanted), drops total "
              f"{sum(r['drops'] for r in runs)}, recorder CPU {statistics.median(r['cpu_share'] for r in runs):.0%} of a core")
    params = ModelParams()
    policy = TablePolicy.from_solution(solve_exact(params))
    path = work / "replay_bag"
    n = simulated_bag(path, params, policy, args.drones)
    times, steps = [], 0
    for _ in range(args.repeats):
        start = time.perf_counter()
        results = replay.replay(mission.load([path]), params, policy, percents_of=decoded_percents)
        times.append(time.perf_counter() - start)
        steps = sum(r.steps for r in results)
        assert sum(r.mismatches for r in results) == 0
    med = statistics.median(times)
    print(f"replay: {args.drones} drones x {params.horizon} steps ({n} messages): median {med:.2f} s, "
          f"{steps / med:.0f} steps/s, {n / med:.0f} msg/s, 0 mismatches")
    print(f"machine load average now: {os.getloadavg()[0]:.1f} (2 cores, shared)")
    print(f"(bag decode share: {np.median([_load_time(path) for _ in range(args.repeats)]) / med:.0%} of the replay)")


def _load_time(path: Path) -> float:
    start = time.perf_counter()
    mission.load([path])
    return time.perf_counter() - start


if __name__ == "__main__":
    main()
