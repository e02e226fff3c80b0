"""The swarm's scaling mechanisms at a small size (docs/guide/swarm.md "Scaling"); the full-size numbers are
bench/bench_swarm_scale.py's.

* `belief_group --lean`: each hosted node has its drone's topics and reset_mission service, and no parameter
  services, type-description service or /rosout; it still decides (on the events executor).
* the swarm transport profile: written into the run directory unless the user chose a transport.
"""

from __future__ import annotations

import sys
import xml.etree.ElementTree as ET

from ros_probe import BELIEF_READER_QOS
from sensor_msgs.msg import BatteryState
from std_msgs.msg import Float64MultiArray

from drone_energy.swarm.transport import PORT_QUEUE_MESSAGES, SEGMENT_BYTES, transport_env
from msg_adapters.battery import fill_battery_state
from msg_adapters.qos import SIM_BATTERY_QOS
from msg_adapters.runtime import parse_belief


def test_lean_group_nodes_have_only_their_drones_endpoints_and_decide(procs, probe):
    prefix = "/lean_"
    p = procs.start([sys.executable, "-m", "drone_energy.nodes.belief_group", "--first", "3", "--count", "2",
                     "--prefix", prefix, "--lean", "--ros-args", "-p", "policy:=static:20,80"])
    node = probe.node
    fqns = {f"{prefix}3/belief_node", f"{prefix}4/belief_node"}

    def graph():
        return {f"{ns.rstrip('/')}/{name}" for name, ns in node.get_node_names_and_namespaces()} & fqns

    probe.wait(lambda: graph() == fqns, timeout=60.0, what="both lean nodes in the graph")

    def endpoints(i: int) -> tuple[set[str], set[str]]:
        ns = f"{prefix}{i}"
        return ({name for name, _ in node.get_service_names_and_types_by_node("belief_node", ns)},
                {name for name, _ in node.get_publisher_names_and_types_by_node("belief_node", ns)})

    for i in (3, 4):
        # The node is listed before its endpoints are discovered: wait for the last ones it creates (its own
        # topics and reset service come after anything rclpy's Node would add).
        probe.wait(lambda i=i: f"{prefix}{i}/reset_mission" in endpoints(i)[0]
                   and {f"{prefix}{i}/belief", f"{prefix}{i}/recharge_cmd"} <= endpoints(i)[1],
                   timeout=60.0, what=f"drone {i}'s endpoints")
        services, pubs = endpoints(i)
        assert services == {f"{prefix}{i}/reset_mission"}, services
        assert "/rosout" not in pubs, pubs
    beliefs = probe.collect(Float64MultiArray, f"{prefix}4/belief", BELIEF_READER_QOS)
    battery = node.create_publisher(BatteryState, f"{prefix}4/battery_state", SIM_BATTERY_QOS)
    probe.wait(lambda: battery.get_subscription_count() >= 1, timeout=60.0, what="drone 4's battery_state subscriber")
    msg = BatteryState()
    fill_battery_state(msg, 1_000_000_000, 0.15, 14.0, frame_id="lean_4")

    def decided():
        battery.publish(msg)  # best effort: the first sample after matching may be lost
        probe.spin(0.2)
        return beliefs

    probe.wait(decided, timeout=60.0, what="a decision of a lean node")
    b = parse_belief(beliefs[0])
    assert b["step"] == 0 and abs(b["reading"] - 15.0) < 1e-3  # the reading it decided on
    assert p.poll() is None


def test_transport_profile_written_unless_the_user_chose_one(tmp_path):
    env = transport_env({}, tmp_path)
    path = env["FASTRTPS_DEFAULT_PROFILES_FILE"]
    root = ET.parse(path).getroot()
    text = ET.tostring(root, encoding="unicode")
    assert str(SEGMENT_BYTES) in text and str(PORT_QUEUE_MESSAGES) in text and "UDPv4" in text
    for key in ("FASTDDS_BUILTIN_TRANSPORTS", "FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE"):
        assert transport_env({key: "UDPv4"}, tmp_path) == {}
