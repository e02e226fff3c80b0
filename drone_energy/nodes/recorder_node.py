"""recorder_node: record the swarm's topics into a rosbag2-compatible MCAP bag.

A thin rclpy shell around `drone_energy.bag.BagWriter`: it polls the ROS graph
for topics matching its patterns (topics that appear later are picked up at
the next poll), subscribes to each with raw (serialized) callbacks and a QoS
compatible with every publisher's, and hands the CDR bytes to the writer.
A timer flushes the open chunk every `flush_period` seconds, so a kill -9
loses at most that much. SIGINT and SIGTERM finish the bag (summary, footer,
metadata.yaml) and exit 0. A bad output path or a full disk is a one-line
error at start (exit 2); a write failure later is logged and exits 1, with
everything flushed before it still readable.
"""

from __future__ import annotations

import fnmatch
import importlib
import json
import os
import sys
import time
from collections import Counter
from datetime import UTC, datetime
from pathlib import Path

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from drone_energy import bag
from drone_energy.nodes.recipe import Param, at_least, declare_parameters, non_negative, one_of, positive, run_node
from msg_adapters.qos import SIM_TOPIC_QOS

DEFAULT_TOPICS = [
    "/drone_*/battery_state",
    "/drone_*/recharge_cmd",
    "/drone_*/belief",
    "/drone_*/true_level",
    "/diagnostics",
]

#: The runtime's per-drone topics (docs/guide/runtime.md) and their types, for `expect_drones`.
RUNTIME_TOPICS = {
    "battery_state": "sensor_msgs/msg/BatteryState",
    "recharge_cmd": "std_msgs/msg/Float32",
    "belief": "std_msgs/msg/Float64MultiArray",
    "true_level": "std_msgs/msg/Float64MultiArray",
}

#: Every setting is a declared, read-only ROS parameter (drone_energy.nodes.recipe).
PARAMETERS: tuple[Param, ...] = (
    Param("output", "", "bag directory to create (default: mission_<UTC time> in the working directory)"),
    Param("topics", DEFAULT_TOPICS, "topic name patterns to record (shell globs: * matches within and across names)"),
    Param("exclude", [""], "topic name patterns never recorded"),
    Param("poll_period", 0.5, "seconds between looks at the ROS graph for new matching topics", positive),
    Param("flush_period", 0.5, "seconds between chunk flushes (fsync): the most a kill -9 can lose", positive),
    Param("chunk_size", 262144, "bytes of messages per MCAP chunk before it is written", at_least(1)),
    Param("compression", "zstd", "chunk compression: zstd, lz4 or none", one_of("zstd", "lz4", "none")),
    Param("max_bag_size", 0, "bytes per .mcap file before a new one is started (0: no split)", non_negative),
    Param("max_bag_duration", 0.0, "seconds per .mcap file before a new one is started (0: no split)", non_negative),
    Param("min_free_mb", 16, "MiB that must be free on the output file system at start", non_negative),
    Param("queue_depth", 1000, "subscription queue depth (keep-last) per topic", at_least(1)),
    Param("expect_drones", 0, "subscribe at start, before any publisher exists, to the runtime topics of drones "
          "0..N-1 (and /diagnostics) that match `topics`, so that no first message is missed", non_negative),
    Param("namespace_prefix", "/drone_", "namespace prefix of the drones, for expect_drones"),
    Param("status_file", "", "JSON file rewritten whenever a subscription gets matched: {output, matched, waiting} "
          "(empty: none); wait on it before starting a mission"),
)


def message_class(msgtype: str) -> type:
    pkg, kind, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


def _duration(d: object) -> tuple[int, int]:
    ns = int(getattr(d, "nanoseconds", 0))
    return divmod(ns, bag.SEC) if ns else (0, 0)


def offered_qos(profile: QoSProfile) -> bag.Qos:
    """A publisher's QoS in rosbag2's metadata form."""
    def name(policy: object) -> str:
        return getattr(policy, "name", str(policy)).lower()

    return bag.Qos(
        reliability=name(profile.reliability),
        durability=name(profile.durability),
        history=name(profile.history),
        depth=int(profile.depth),
        deadline=_duration(profile.deadline),
        lifespan=_duration(profile.lifespan),
        liveliness=name(profile.liveliness),
        liveliness_lease_duration=_duration(profile.liveliness_lease_duration),
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions),
    )


def subscription_qos(offered: list[QoSProfile], depth: int) -> QoSProfile:
    """Compatible with every publisher: best effort if any is, transient local only if all are."""
    best_effort = any(p.reliability == ReliabilityPolicy.BEST_EFFORT for p in offered)
    latched = bool(offered) and all(p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in offered)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.BEST_EFFORT if best_effort else ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


def expected_qos(topic: str, depth: int) -> QoSProfile:
    """Before any publisher is seen: the QoS the runtime offers on this topic (msg_adapters.qos).

    Guessing right matters: the sim's topics keep history, and only a transient-local reader
    gets the samples sent before it matched (a mission's first message). A wrong guess is
    repaired when the publishers appear (`poll`).
    """
    offered = SIM_TOPIC_QOS.get(topic.rsplit("/", 1)[-1])
    return subscription_qos([offered] if offered else [], depth)


def compatible(sub: QoSProfile, offered: QoSProfile) -> bool:
    """DDS request/offer rules for the two policies we vary."""
    return not ((sub.reliability == ReliabilityPolicy.RELIABLE and offered.reliability == ReliabilityPolicy.BEST_EFFORT)
                or (sub.durability == DurabilityPolicy.TRANSIENT_LOCAL and offered.durability == DurabilityPolicy.VOLATILE))


def qos_name(qos: QoSProfile) -> str:
    return f"{qos.reliability.name.lower()}, {qos.durability.name.lower()}"


def matches(topic: str, include: list[str], exclude: list[str]) -> bool:
    return any(fnmatch.fnmatchcase(topic, p) for p in include if p) and not any(
        fnmatch.fnmatchcase(topic, p) for p in exclude if p
    )


class RecorderNode(Node):
    def __init__(self, **kwargs: object) -> None:
        super().__init__("recorder", **kwargs)
        p = declare_parameters(self, PARAMETERS)
        output = p["output"] or f"mission_{datetime.now(UTC):%Y_%m_%d-%H_%M_%S}"
        self.include = list(p["topics"])
        self.exclude = list(p["exclude"])
        self.depth = p["queue_depth"]
        self.writer = bag.BagWriter(
            output,
            chunk_size=p["chunk_size"],
            compression=p["compression"],
            flush_period=p["flush_period"],
            split_size=p["max_bag_size"] or None,
            split_duration=p["max_bag_duration"] or None,
            min_free=p["min_free_mb"] * 2**20,
            custom_data={"recorder": "drone_energy recorder_node", "patterns": ",".join(self.include)},
        )
        self.failed: str | None = None
        self.subs: dict[str, object] = {}
        self.expected: dict[str, str] = {}  # topic -> type, subscribed reliable before a publisher was seen
        self.types: dict[str, str] = {}  # topic -> type of every subscription
        self.qos: dict[str, QoSProfile] = {}  # topic -> QoS of its subscription
        self.matched: set[str] = set()  # subscriptions with at least one matched publisher
        self.received: Counter[str] = Counter()  # messages per topic
        self.status_file = Path(p["status_file"]) if p["status_file"] else None
        prefix = p["namespace_prefix"]
        names = [f"{prefix}{i}/{t}" for i in range(p["expect_drones"]) for t in RUNTIME_TOPICS]
        for topic in names + (["/diagnostics"] if names else []):
            msgtype = RUNTIME_TOPICS.get(topic.rsplit("/", 1)[-1], "diagnostic_msgs/msg/DiagnosticArray")
            if matches(topic, self.include, self.exclude):
                self.expected[topic] = msgtype
                self._subscribe(topic, msgtype, expected_qos(topic, self.depth))
        self.create_timer(p["poll_period"], self.poll)
        self.create_timer(p["flush_period"], self.flush)
        self.get_logger().info(f"recording {', '.join(self.include)} into {self.writer.path}")
        self.poll()

    def _subscribe(self, topic: str, msgtype: str, qos: QoSProfile) -> None:
        self.types[topic] = msgtype
        self.qos[topic] = qos
        self.subs[topic] = self.create_subscription(
            message_class(msgtype), topic, lambda data, info, t=topic: self.on_message(t, data, info), qos, raw=True
        )

    def _declare(self, topic: str, msgtype: str) -> None:
        """Declare the topic to the writer with its publishers' offered QoS (as rosbag2 records it)."""
        infos = self.get_publishers_info_by_topic(topic)
        self.writer.add_topic(topic, msgtype, [offered_qos(i.qos_profile) for i in infos] or [bag.Qos()])

    def poll(self) -> None:
        """Subscribe to matching topics that have a publisher and are not recorded yet."""
        for topic, msgtype in list(self.expected.items()):
            infos = self.get_publishers_info_by_topic(topic)
            if not infos:
                continue
            del self.expected[topic]
            offered = [i.qos_profile for i in infos]
            current, best = self.qos[topic], subscription_qos(offered, self.depth)
            if not all(compatible(current, p) for p in offered):
                # Incompatible with some publisher (e.g. best effort): it got nothing from those. With a mix of
                # publishers, what the compatible ones send during the switch may be lost.
                self.destroy_subscription(self.subs[topic])
                self._subscribe(topic, msgtype, best)
                self.get_logger().info(f"{topic}: re-subscribed for the offered QoS ({qos_name(best)})")
            elif best.durability != current.durability and not self.received[topic]:
                # Volatile, but every publisher keeps history: a transient-local reader gets what was sent
                # before it matched. Nothing arrived yet, so nothing can be recorded twice (callbacks run on
                # this thread: the old subscription delivers nothing after it is destroyed).
                self.destroy_subscription(self.subs[topic])
                self._subscribe(topic, msgtype, best)
                self.get_logger().info(f"{topic}: re-subscribed transient local")
        for topic, types in self.get_topic_names_and_types():
            if topic in self.subs or not types or not matches(topic, self.include, self.exclude):
                continue
            infos = self.get_publishers_info_by_topic(topic)
            if not infos:
                continue  # only subscribers so far: wait for a publisher to learn its QoS
            msgtype = types[0]
            try:
                self._declare(topic, msgtype)
                self._subscribe(topic, msgtype, subscription_qos([i.qos_profile for i in infos], self.depth))
            except (ImportError, AttributeError, ValueError, bag.BagError) as exc:
                self.get_logger().warn(f"{topic}: cannot record {msgtype} ({exc})")
                self.subs[topic] = None
                continue
            self.get_logger().info(f"recording {topic} ({msgtype})")
        self._update_status()

    def _update_status(self) -> None:
        """Note newly matched subscriptions; rewrite the status file when the set changed."""
        new = [t for t, sub in self.subs.items() if sub is not None and t not in self.matched
               and sub.get_publisher_count() > 0]
        if not new:
            return
        self.matched.update(new)
        for t in new:
            self.get_logger().info(f"{t}: matched")
        if self.status_file:
            status = {"output": str(self.writer.path), "matched": sorted(self.matched),
                      "waiting": sorted(set(self.subs) - self.matched)}
            tmp = self.status_file.with_name(self.status_file.name + ".tmp")
            tmp.write_text(json.dumps(status))
            os.replace(tmp, self.status_file)

    def on_message(self, topic: str, data: bytes, info: dict | None) -> None:
        if self.failed:
            return
        now = time.time_ns()
        sent = (info or {}).get("source_timestamp") or now
        try:
            if topic not in self.writer.topics:  # an expected topic's first message
                self._declare(topic, self.types[topic])
            self.writer.write(topic, data, now, int(sent))
            self.received[topic] += 1
        except bag.BagError as exc:
            self.fail(str(exc))

    def flush(self) -> None:
        if self.failed:
            return
        try:
            self.writer.flush()
        except bag.BagError as exc:
            self.fail(str(exc))

    def fail(self, why: str) -> None:
        self.failed = why
        self.get_logger().error(f"recording stopped: {why}")
        raise SystemExit(1)

    def finish(self) -> None:
        """On every exit (run_node): finish the bag; after a failure, best effort only."""
        if self.failed:
            try:  # what was flushed before the failure is readable either way
                self.writer.close()
            except bag.BagError:
                pass
            return
        try:
            self.writer.close()
        except bag.BagError as exc:
            print(f"recorder_node: error: {exc}", file=sys.stderr)
            raise SystemExit(1) from None
        w = self.writer
        # The context may already be shut down (SIGINT): print, not the ROS logger.
        print(f"recorder_node: bag {w.path}: {w.message_count} messages in {len(w.files)} file(s)", file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    return run_node(RecorderNode, "recorder_node", argv, PARAMETERS, __doc__)


if __name__ == "__main__":
    sys.exit(main())
