"""belief_group's fault-injection and restart flags, on the real process (drone_energy.nodes.belief_group).

`--wait-subscribers K` and `--crash-after STEP` are each used alone by the swarm runner; given together,
both must take effect (the hosted class mixes in both behaviours, neither replaces the other).
"""

from __future__ import annotations

import signal
import sys

from ros_probe import BELIEF_READER_QOS
from sensor_msgs.msg import BatteryState
from std_msgs.msg import Float64MultiArray

from drone_energy.nodes.belief_group import CrashingBeliefNode, WaitingBeliefNode, node_class, parse
from drone_energy.nodes.belief_node import BeliefNode
from msg_adapters.battery import fill_battery_state
from msg_adapters.qos import SIM_BATTERY_QOS
from msg_adapters.runtime import parse_belief


def test_node_class_mixes_in_every_requested_behaviour():
    assert node_class(0, None) is BeliefNode
    both = node_class(2, 0)
    assert issubclass(both, WaitingBeliefNode) and issubclass(both, CrashingBeliefNode)
    assert both.wait_subscribers == 2 and both.crash_after == 0
    args = parse(["belief_group", "--wait-subscribers", "3", "--crash-after", "4"])
    assert (args.wait_subscribers, args.crash_after) == (3, 4)


def test_wait_subscribers_and_crash_after_together_both_take_effect(procs, probe):
    prefix = "/grp_"
    p = procs.start([sys.executable, "-m", "drone_energy.nodes.belief_group", "--first", "0", "--count", "1",
                     "--prefix", prefix, "--wait-subscribers", "2", "--crash-after", "0",
                     "--ros-args", "-p", "policy:=static:20,80"])
    node = probe.node
    first = probe.collect(Float64MultiArray, f"{prefix}0/belief", BELIEF_READER_QOS)
    battery = node.create_publisher(BatteryState, f"{prefix}0/battery_state", SIM_BATTERY_QOS)
    probe.wait(lambda: battery.get_subscription_count() >= 1, timeout=60.0, what="the node's battery_state subscriber")
    probe.wait(lambda: node.count_publishers(f"{prefix}0/belief") >= 1, timeout=60.0, what="the node's belief publisher")
    msg = BatteryState()
    fill_battery_state(msg, 1_000_000_000, 0.15, 14.0, frame_id="grp_0")

    # One subscriber of the two it waits for: every reading is dropped (no decision, so no crash). Absence can
    # only be shown over a window: 10 readings over about 2 s, while the node is matched with this probe.
    for _ in range(10):
        battery.publish(msg)
        probe.spin(0.2)
    assert first == [] and p.poll() is None, "decided before its second subscriber matched"

    second: list = []
    node.create_subscription(Float64MultiArray, f"{prefix}0/belief", second.append, 100)

    def decided():
        battery.publish(msg)  # best effort: the node keeps dropping until it has matched the second subscriber
        probe.spin(0.2)
        return second

    probe.wait(decided, timeout=60.0, what="a decision once two subscribers matched")
    assert parse_belief(second[0])["step"] == 0
    # ... and it SIGKILLed itself right after publishing the decision for step 0.
    probe.wait(lambda: p.poll() is not None, timeout=30.0, what="the process to kill itself after step 0")
    assert p.returncode == -signal.SIGKILL
