"""Print one drone's decisions as they happen: its `belief` messages (and, where a
mavlink_bridge runs, its `recharge_state`), then exit after --steps steps.

    .venv/bin/python docs/examples/watch_belief.py /drone_0 --steps 20 --timeout 120

A stand-in for `ros2 topic echo`, which the PyPI ROS wheels do not ship. Exit code 0 once
--steps belief messages have arrived, 1 on timeout.
"""

from __future__ import annotations

import argparse
import sys
import time

import rclpy
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64MultiArray, String

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("namespace", help="the drone's namespace, e.g. /drone_0")
    ap.add_argument("--steps", type=int, default=20, help="belief messages to wait for (default 20)")
    ap.add_argument("--timeout", type=float, default=120.0, help="seconds before giving up (default 120)")
    args = ap.parse_args()
    ns = args.namespace.rstrip("/")
    rclpy.init()
    node = rclpy.create_node("watch_belief")
    seen: list[dict[str, float]] = []

    def on_belief(msg: Float64MultiArray) -> None:
        # The field names travel in the message: layout.dim[0].label is "step|mean|variance|...".
        b = dict(zip(msg.layout.dim[0].label.split("|"), msg.data, strict=False))
        seen.append(b)
        failsafe = "  FAILSAFE" if b["failsafe"] else ""
        used = f"reading {b['reading']:6.2f}" if b["accepted"] else "predict-only  "
        print(f"step {int(b['step']):3d}  {used}  belief {b['mean']:6.2f} (var {b['variance']:5.2f})  "
              f"charge {b['charge']:6.2f}{failsafe}", flush=True)

    node.create_subscription(Float64MultiArray, f"{ns}/belief", on_belief, 50)
    node.create_subscription(String, f"{ns}/recharge_state", lambda m: print(f"recharge_state {m.data}", flush=True),
                             LATCHED)
    deadline = time.monotonic() + args.timeout
    try:
        while len(seen) < args.steps and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.1)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    if len(seen) < args.steps:
        print(f"watch_belief: only {len(seen)} of {args.steps} steps in {args.timeout:.0f} s", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
