"""Shared pieces of the bridge tests: free loopback ports, the bridge process, a ROS probe."""

from __future__ import annotations

import socket
import sys
import threading
import time
import uuid
from pathlib import Path

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import BatteryState
from std_msgs.msg import Float32, String

BIN = Path(sys.prefix) / "bin"
REPO = Path(__file__).resolve().parent.parent
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)

#: Short timings so that a whole cycle takes a few seconds.
FAST = {
    "heartbeat_period": 0.2,
    "link_timeout": 1.5,
    "reconnect_period": 0.3,
    "telemetry_rate": 10.0,
    "telemetry_timeout": 2.0,
    "ack_timeout": 1.0,
    "retry_delay": 0.3,
    "land_timeout": 20.0,
    "charge_timeout": 10.0,
    "step_period": 0.0,  # every battery message is published
}


def free_port(kind: int = socket.SOCK_STREAM) -> int:
    """A loopback port that is free now (TCP or UDP)."""
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _param(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    return str(value)


def bridge_args(ns: str, connection: str, **params: object) -> list[str]:
    """The installed console script with its ROS arguments."""
    merged = {**FAST, "connection": connection, **params}
    args = [str(BIN / "mavlink_bridge"), "--ros-args", "-r", f"__ns:={ns}"]
    for key, value in merged.items():
        args += ["-p", f"{key}:={_param(value)}"]
    return args


class Probe:
    """A test-side node: records battery_state, recharge_state, diagnostics; publishes recharge_cmd."""

    def __init__(self, ns: str) -> None:
        self.ns = ns
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(f"probe_{uuid.uuid4().hex[:8]}", context=self.context)
        self.lock = threading.Lock()
        self.battery: list[BatteryState] = []
        self.states: list[str] = []
        self.diagnostics: list[dict[str, str]] = []
        self.node.create_subscription(BatteryState, f"{ns}/battery_state", self._on_battery, 100)
        self.node.create_subscription(String, f"{ns}/recharge_state", self._on_state, LATCHED)
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, 50)
        self.cmd = self.node.create_publisher(Float32, f"{ns}/recharge_cmd", 10)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self) -> None:
        try:
            while self.context.ok():
                self.executor.spin_once(timeout_sec=0.05)
        except Exception:  # noqa: BLE001 - the context was shut down under us
            pass

    def _on_battery(self, msg: BatteryState) -> None:
        with self.lock:
            self.battery.append(msg)

    def _on_state(self, msg: String) -> None:
        with self.lock:
            self.states.append(msg.data)

    def _on_diag(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name == f"{self.ns}/mavlink_bridge":
                values = {kv.key: kv.value for kv in status.values}
                values["_level"] = str(int.from_bytes(status.level, "little") if isinstance(status.level, bytes)
                                       else int(status.level))
                values["_message"] = status.message
                with self.lock:
                    self.diagnostics.append(values)

    def diag(self) -> dict[str, str]:
        with self.lock:
            return dict(self.diagnostics[-1]) if self.diagnostics else {}

    def ever(self, pred) -> bool:
        with self.lock:
            return any(pred(d) for d in self.diagnostics)

    def send(self, add: float) -> None:
        self.cmd.publish(Float32(data=float(add)))

    def command_until(self, add: float, cond, timeout: float = 15.0, every: float = 0.3) -> None:
        """Publish recharge_cmd every `every` s until cond() holds, as the belief node does each step.

        A single message can be lost while discovery is still matching the bridge's subscription;
        repeats are what the bridge must ignore anyway while its cycle runs.
        """
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.send(add)
            until = time.monotonic() + every
            while time.monotonic() < until:
                if cond():
                    return
                threading.Event().wait(0.02)
        raise TimeoutError(f"recharge_cmd {add} had no effect within {timeout:.0f} s")

    def close(self) -> None:
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
        self.thread.join(timeout=5)
