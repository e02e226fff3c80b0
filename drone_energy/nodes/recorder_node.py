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
import sys
import time
from datetime import UTC, datetime

import rclpy
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from drone_energy import bag

DEFAULT_TOPICS = [
    "/drone_*/battery_state",
    "/drone_*/recharge_cmd",
    "/drone_*/belief",
    "/drone_*/ground_truth",
    "/diagnostics",
]

#: name -> (default, description); every setting is a declared ROS parameter.
PARAMETERS: dict[str, tuple[object, str]] = {
    "output": ("", "bag directory to create (default: mission_<UTC time> in the working directory)"),
    "topics": (DEFAULT_TOPICS, "topic name patterns to record (shell globs: * matches within and across names)"),
    "exclude": ([""], "topic name patterns never recorded"),
    "poll_period": (0.5, "seconds between looks at the ROS graph for new matching topics"),
    "flush_period": (0.5, "seconds between chunk flushes (fsync): the most a kill -9 can lose"),
    "chunk_size": (262144, "bytes of messages per MCAP chunk before it is written"),
    "compression": ("zstd", "chunk compression: zstd, lz4 or none"),
    "max_bag_size": (0, "bytes per .mcap file before a new one is started (0: no split)"),
    "max_bag_duration": (0.0, "seconds per .mcap file before a new one is started (0: no split)"),
    "min_free_mb": (16, "MiB that must be free on the output file system at start"),
    "queue_depth": (1000, "subscription queue depth (keep-last) per topic"),
}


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


def matches(topic: str, include: list[str], exclude: list[str]) -> bool:
    return any(fnmatch.fnmatchcase(topic, p) for p in include if p) and not any(
        fnmatch.fnmatchcase(topic, p) for p in exclude if p
    )


class RecorderNode(Node):
    def __init__(self, **kwargs: object) -> None:
        super().__init__("recorder", **kwargs)
        for key, (default, text) in PARAMETERS.items():
            self.declare_parameter(key, default, ParameterDescriptor(description=text))
        get = self.get_parameter
        output = get("output").value or f"mission_{datetime.now(UTC):%Y_%m_%d-%H_%M_%S}"
        self.include = [str(p) for p in get("topics").value]
        self.exclude = [str(p) for p in get("exclude").value]
        self.depth = int(get("queue_depth").value)
        size = int(get("max_bag_size").value)
        duration = float(get("max_bag_duration").value)
        self.writer = bag.BagWriter(
            output,
            chunk_size=int(get("chunk_size").value),
            compression=str(get("compression").value),
            flush_period=float(get("flush_period").value),
            split_size=size or None,
            split_duration=duration or None,
            min_free=int(get("min_free_mb").value) * 2**20,
            custom_data={"recorder": "drone_energy recorder_node", "patterns": ",".join(self.include)},
        )
        self.failed: str | None = None
        self.subs: dict[str, object] = {}
        self.create_timer(float(get("poll_period").value), self.poll)
        self.create_timer(float(get("flush_period").value), self.flush)
        self.get_logger().info(f"recording {', '.join(self.include)} into {self.writer.path}")
        self.poll()

    def poll(self) -> None:
        """Subscribe to matching topics that have a publisher and are not recorded yet."""
        for topic, types in self.get_topic_names_and_types():
            if topic in self.subs or not types or not matches(topic, self.include, self.exclude):
                continue
            infos = self.get_publishers_info_by_topic(topic)
            if not infos:
                continue  # only subscribers so far: wait for a publisher to learn its QoS
            msgtype = types[0]
            try:
                cls = message_class(msgtype)
                self.writer.add_topic(topic, msgtype, [offered_qos(i.qos_profile) for i in infos])
            except (ImportError, AttributeError, ValueError, bag.BagError) as exc:
                self.get_logger().warn(f"{topic}: cannot record {msgtype} ({exc})")
                self.subs[topic] = None
                continue
            qos = subscription_qos([i.qos_profile for i in infos], self.depth)
            self.subs[topic] = self.create_subscription(
                cls, topic, lambda data, info, t=topic: self.on_message(t, data, info), qos, raw=True
            )
            self.get_logger().info(f"recording {topic} ({msgtype})")

    def on_message(self, topic: str, data: bytes, info: dict | None) -> None:
        if self.failed:
            return
        now = time.time_ns()
        sent = (info or {}).get("source_timestamp") or now
        try:
            self.writer.write(topic, data, now, int(sent))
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
        try:
            self.writer.close()
        except bag.BagError as exc:
            print(f"recorder_node: error: {exc}", file=sys.stderr)
            raise SystemExit(1) from None
        w = self.writer
        # The context may already be shut down (SIGINT): print, not the ROS logger.
        print(f"recorder_node: bag {w.path}: {w.message_count} messages in {len(w.files)} file(s)", file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    rclpy.init(args=argv if argv is not None else sys.argv)
    node = None
    code = 0
    try:
        node = RecorderNode()
        rclpy.spin(node)
    except bag.BagError as exc:
        print(f"recorder_node: error: {exc}", file=sys.stderr)
        code = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except SystemExit as exc:
        code = int(exc.code or 0)
    finally:
        if node is not None and node.failed:
            try:  # best effort: what was flushed before the failure is readable either way
                node.writer.close()
            except bag.BagError:
                pass
        elif node is not None:
            try:
                node.finish()
            except SystemExit as exc:
                code = int(exc.code or 1)
        if node is not None:
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return code


if __name__ == "__main__":
    sys.exit(main())

