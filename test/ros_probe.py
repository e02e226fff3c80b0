"""An in-process rclpy node for tests: publish, collect, spin while waiting.

Real rclpy on the session's ROS_DOMAIN_ID (see conftest.py). `probe.wait(cond)`
spins the node until cond() is truthy or the timeout passes.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile

from msg_adapters.qos import BELIEF_QOS

LIB = Path(sys.prefix) / "lib" / "drone_energy"  # what `ros2 run drone_energy <exe>` runs


def exe(name: str) -> str:
    return str(LIB / name)


def spin_until(executor, wait_until: Callable[..., object], cond: Callable[[], object], timeout: float = 20.0,
               what: str = "condition"):
    """conftest's wait_until(cond), spinning `executor` once (up to 10 ms) between checks."""

    def spun():
        executor.spin_once(timeout_sec=0.01)
        return cond()

    return cond() or wait_until(spun, timeout=timeout, interval=0.0, what=what)


class RosProbe:
    def __init__(self, wait_until: Callable[..., object], name: str = "probe") -> None:
        self._wait_until = wait_until
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.inbox: dict[str, list] = {}

    def collect(self, msg_type, topic: str, qos: QoSProfile | int = 100) -> list:
        box = self.inbox.setdefault(topic, [])
        self.node.create_subscription(msg_type, topic, box.append, qos)
        return box

    def spin(self, seconds: float = 0.01) -> None:
        self.executor.spin_once(timeout_sec=seconds)

    def wait(self, cond: Callable[[], object], timeout: float = 20.0, what: str = "condition"):
        """conftest's wait_until, spinning the node between checks."""
        return spin_until(self.executor, self._wait_until, cond, timeout, what)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


#: A test's reader of a belief_node's `belief`: transient local like the writer (msg_adapters/qos.py), so the
#: first beliefs reach it even when it matches the writer after they were published.
BELIEF_READER_QOS = QoSProfile(depth=100, durability=BELIEF_QOS.durability)
