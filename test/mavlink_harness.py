"""Shared pieces of the bridge tests: free loopback ports, the bridge process, a ROS probe."""

from __future__ import annotations

import re
import socket
import sys
import threading
import time
import uuid
from pathlib import Path

import pytest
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
    "charge_method": "reset",  # the emulator is a simulator: BATTERY_RESET charges it
    "simulator": True,
    "cooldown": 0.0,
}


#: Short emulator timings; a test module may set EMULATOR_DEFAULTS to change them.
SHORT = dict(rtl_duration=0.6, land_duration=0.4, takeoff_duration=0.3, heartbeat_period=0.2)


@pytest.fixture(name="probe")
def probe_fixture(request):
    """A Probe in a namespace named after the test (a valid ROS name: no "__")."""
    tail = request.node.name.split("[")[0].removeprefix("test_")[-24:]
    p = Probe("/drone_" + re.sub("_+", "_", tail).strip("_"))
    yield p
    p.close()


@pytest.fixture(name="emulators")
def emulators_fixture(request):
    """make(**config) starts an emulator in this process; all are stopped after the test."""
    from sim.autopilot_emulator import Emulator, EmulatorConfig

    defaults = getattr(request.module, "EMULATOR_DEFAULTS", SHORT)
    started: list = []

    def make(**kw):
        emu = Emulator(EmulatorConfig(**{**defaults, **kw})).start()
        started.append(emu)
        return emu

    yield make
    for emu in started:
        emu.stop()


def start_bridge(procs, probe, wait_until, connection: str, **params):
    """The bridge process on `connection`, once its telemetry flows and it listens to recharge_cmd."""
    proc = procs.start(bridge_args(probe.ns, connection, **params))
    wait_until(lambda: any(m.present for m in probe.battery), timeout=20, what="telemetry")
    wait_until(lambda: probe.cmd.get_subscription_count() > 0, what="bridge subscribed")
    return proc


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

    def call(self, srv_type, name: str, request, timeout: float = 10.0):
        """Call one of the bridge's services (relative to the namespace) and return the response."""
        client = self.node.create_client(srv_type, f"{self.ns}/{name}")
        try:
            if not client.wait_for_service(timeout_sec=timeout):
                raise TimeoutError(f"service {name} not available within {timeout:.0f} s")
            future = client.call_async(request)
            done = threading.Event()
            future.add_done_callback(lambda _f: done.set())
            if not done.wait(timeout):
                raise TimeoutError(f"service {name} did not answer within {timeout:.0f} s")
            return future.result()
        finally:
            self.node.destroy_client(client)

    def close(self) -> None:
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
        self.thread.join(timeout=5)
