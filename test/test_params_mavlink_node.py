"""mavlink_bridge's link and telemetry parameters change what docs/guide/mavlink.md says, on a real bridge node.

The MavlinkBridge is built in-process (rclpy's default context, its parameters as ROS arguments) and
spun here. Its autopilot is a raw pymavlink peer on a loopback TCP port (`Autopilot`): it records every
message the bridge sends (source ids, signing link id, COMMAND_LONG targets and parameters, the
heartbeat times), sends its own HEARTBEAT while `beating`, and ACKs every command. Telemetry goes the
other way through the bridge's own message handler with pymavlink messages, and what the bridge
publishes is read on a real subscription. The recharge-cycle parameters are test_params_mavlink_cycle.py's.
"""

from __future__ import annotations

import math
import os
import pty
import socket
import statistics
import termios
import threading
import time

import pytest
import rclpy
from mavlink_harness import free_port
from rclpy.executors import SingleThreadedExecutor
from ros_probe import spin_until
from sensor_msgs.msg import BatteryState

from drone_energy.nodes.mavlink_bridge import MavlinkBridge
from drone_energy.nodes.mavlink_link import MavlinkLink
from msg_adapters.mavlink_wire import load_signing_key, mavlink2

AP_SYSTEM = 3  # the peer's system id: not the bridge's default target (0: the first heard)


class Autopilot:
    """A minimal MAVLink autopilot on a TCP port: records what arrives, beats, ACKs commands."""

    def __init__(self, port: int) -> None:
        self.server = socket.socket()
        self.server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.server.bind(("127.0.0.1", port))
        self.server.listen()
        self.server.settimeout(0.1)
        self.mav = mavlink2.MAVLink(None, srcSystem=AP_SYSTEM, srcComponent=1)
        self.mav.robust_parsing = True
        self.received: list[tuple[float, object]] = []
        self.beating = True
        self.stop = threading.Event()
        self.lock = threading.Lock()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        conn = None
        next_beat = 0.0
        while not self.stop.is_set():
            if conn is None:
                try:
                    conn, _ = self.server.accept()
                    conn.settimeout(0.02)
                except OSError:
                    continue
            now = time.monotonic()
            try:
                if self.beating and now >= next_beat:
                    next_beat = now + 0.1
                    conn.sendall(self.mav.heartbeat_encode(
                        mavlink2.MAV_TYPE_QUADROTOR, mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0,
                        mavlink2.MAV_STATE_ACTIVE).pack(self.mav))
                try:
                    data = conn.recv(4096)
                except TimeoutError:
                    continue
                if not data:
                    conn = None
                    continue
                for msg in self.mav.parse_buffer(data) or []:
                    with self.lock:
                        self.received.append((time.monotonic(), msg))
                    if msg.get_type() == "COMMAND_LONG":
                        conn.sendall(self.mav.command_ack_encode(msg.command, mavlink2.MAV_RESULT_ACCEPTED, 0, 0,
                                                                 msg.get_srcSystem(), msg.get_srcComponent())
                                     .pack(self.mav))
            except OSError:
                conn = None

    def of(self, kind: str) -> list[tuple[float, object]]:
        with self.lock:
            return [(t, m) for t, m in self.received if m.get_type() == kind]

    def close(self) -> None:
        self.stop.set()
        self.thread.join(timeout=5)
        self.server.close()


class Bridge:
    """A MavlinkBridge in this process and a subscription to its battery_state, spun by `wait`."""

    def __init__(self, wait_until, params: dict[str, object]) -> None:
        args = ["--ros-args"]
        for k, val in params.items():
            text = str(val).lower() if isinstance(val, bool) else (str(val) or "''")  # '': an empty string
            args += ["-p", f"{k}:={text}"]
        rclpy.init(args=args)
        self.node = MavlinkBridge()
        self.helper = rclpy.create_node("bridge_test_reader")
        self.battery: list[BatteryState] = []
        self.helper.create_subscription(BatteryState, "/battery_state", self.battery.append, 100)
        self.executor = SingleThreadedExecutor()
        for n in (self.node, self.helper):
            self.executor.add_node(n)
        self._wait_until = wait_until

    def wait(self, cond, what: str, timeout: float = 20.0):
        return spin_until(self.executor, self._wait_until, cond, timeout, what)

    def close(self) -> None:
        self.executor.shutdown()
        for n in (self.node, self.helper):
            n.destroy_node()
        rclpy.shutdown()


@pytest.fixture
def bridge(wait_until):
    """bridge(**params) -> (Bridge, Autopilot): the node connected to a fresh peer on a free port."""
    made: list = []

    def make(peer: bool = True, key: bytes | None = None, **params) -> tuple[Bridge, Autopilot | None]:
        port = free_port()
        ap = Autopilot(port) if peer else None
        if key is not None:  # the peer checks our signatures (and so sees the link id)
            ap.mav.signing.secret_key = key
        b = Bridge(wait_until, {"connection": f"tcp:127.0.0.1:{port}", "charge_method": "reset", "simulator": True,
                                **params})
        made.append((b, ap))
        return b, ap

    yield make
    for b, ap in made:
        b.close()
        if ap is not None:
            ap.close()


def up(b: Bridge) -> None:
    b.wait(lambda: b.node.link.up, "the link UP")


# ------------------------------------------------------------------ the link


@pytest.mark.parametrize(("system", "component"), [(1, 191), (7, 42)])
def test_source_system_and_source_component_are_our_ids(bridge, system, component):
    b, ap = bridge(source_system=system, source_component=component)
    b.wait(lambda: ap.of("HEARTBEAT"), "our HEARTBEAT at the autopilot")
    _, hb = ap.of("HEARTBEAT")[0]
    assert (hb.get_srcSystem(), hb.get_srcComponent()) == (system, component)


@pytest.mark.parametrize("period", [0.2, 0.6])
def test_heartbeat_period_is_our_heartbeats_spacing(bridge, period):
    b, ap = bridge(heartbeat_period=period)
    b.wait(lambda: len(ap.of("HEARTBEAT")) >= 6, "six of our HEARTBEATs", timeout=30)
    times = [t for t, _ in ap.of("HEARTBEAT")]
    spacing = statistics.median(b - a for a, b in zip(times, times[1:], strict=False))
    assert abs(spacing - period) < 0.1, spacing  # polled every 20 ms: the spacing is the period within a poll or two


@pytest.mark.parametrize("target", [0, AP_SYSTEM, 9])
def test_target_system_is_who_we_command(bridge, target):
    b, ap = bridge(target_system=target)
    if target == 9:  # an autopilot of another system is not ours: the link never comes up, nothing is commanded
        b.wait(lambda: len(ap.of("HEARTBEAT")) >= 3, "our HEARTBEATs")
        assert not b.node.link.up and not ap.of("COMMAND_LONG") and b.node.link.counters.foreign > 0
        return
    b.wait(lambda: ap.of("COMMAND_LONG"), "a command (the stream requests)")
    assert {m.target_system for _, m in ap.of("COMMAND_LONG")} == {AP_SYSTEM}  # 0: the first autopilot heard


@pytest.mark.parametrize("timeout", [0.5, 1.5])
def test_link_timeout_is_the_silence_before_the_link_is_lost(bridge, timeout):
    b, ap = bridge(link_timeout=timeout)
    up(b)
    ap.beating = False
    last = time.monotonic()
    b.wait(lambda: not b.node.link.up, "the link lost", timeout=10)
    assert timeout - 0.15 <= time.monotonic() - last <= timeout + 0.6  # the last beat was <= 0.1 s before


@pytest.mark.parametrize("period", [0.2, 1.0])
def test_reconnect_period_is_the_wait_between_attempts(bridge, period):
    b, _ = bridge(peer=False, reconnect_period=period)  # nothing listens: every attempt fails
    start = time.monotonic()
    b.wait(lambda: time.monotonic() - start > 2.0, "2 s of attempts")
    failures = b.node.link.counters.connect_failures
    assert (failures >= 6) if period == 0.2 else (1 <= failures <= 3), failures


@pytest.mark.parametrize("link_id", [1, 17])
def test_signing_link_id_is_in_every_signed_message(bridge, tmp_path, link_id):
    key = tmp_path / "key"
    key.write_text("ab" * 32)
    b, ap = bridge(key=load_signing_key(str(key)), signing_key_file=str(key), signing_link_id=link_id)
    b.wait(lambda: ap.of("HEARTBEAT"), "our signed HEARTBEAT")
    _, hb = ap.of("HEARTBEAT")[0]
    assert hb._signed and hb._link_id == link_id


def test_without_a_key_nothing_is_signed(bridge):
    b, ap = bridge()
    b.wait(lambda: ap.of("HEARTBEAT"), "our HEARTBEAT")
    assert not ap.of("HEARTBEAT")[0][1]._signed


@pytest.mark.parametrize("period", [0.02, 0.1])
def test_poll_period_is_the_link_poll_timers_period(bridge, period):
    b, _ = bridge(peer=False, poll_period=period)
    assert int(round(period * 1e9)) in {t.timer_period_ns for t in b.node.timers}


@pytest.mark.parametrize("rate", [2.0, 8.0])
def test_telemetry_rate_is_the_requested_message_interval(bridge, rate):
    b, ap = bridge(telemetry_rate=rate)
    b.wait(lambda: len(ap.of("COMMAND_LONG")) >= 5, "the five stream requests")
    requests = [m for _, m in ap.of("COMMAND_LONG") if m.command == mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL]
    assert len(requests) >= 5 and {m.param2 for m in requests} == {1e6 / rate}  # microseconds


@pytest.mark.parametrize("timeout", [0.6, 30.0])
def test_telemetry_timeout_re_requests_silent_streams(bridge, timeout):
    b, ap = bridge(telemetry_timeout=timeout)  # the peer never sends battery telemetry

    def batches() -> int:
        return sum(1 for _, m in ap.of("COMMAND_LONG") if m.command == mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL
                   and m.param1 == mavlink2.MAVLINK_MSG_ID_BATTERY_STATUS)

    b.wait(lambda: batches() >= 1, "the first stream request")
    start = time.monotonic()
    b.wait(lambda: time.monotonic() - start > 2.0, "2 s of silence")
    assert (batches() >= 3) if timeout < 1 else batches() == 1


def test_baud_is_the_serial_ports_speed():
    # The bridge hands `baud` to pymavlink's serial connection; on a pseudo-terminal the speed is settable
    # and readable, so the value the link opens the port with is seen there.
    controller, device = pty.openpty()
    try:
        for baud, speed in ((57600, termios.B57600), (115200, termios.B115200)):
            link = MavlinkLink(os.ttyname(device), baud=baud)
            link._open()
            assert link._connected is not None, link._connect_error
            try:
                assert termios.tcgetattr(link._connected.fd)[4] == speed
            finally:
                link._connected.close()
    finally:
        os.close(controller)
        os.close(device)


# ------------------------------------------------------------------ telemetry out


def battery_status(battery_id: int, remaining: int = 55) -> object:
    mav = mavlink2.MAVLink(None, srcSystem=AP_SYSTEM, srcComponent=1)
    cells = [3800] * 4 + [65535] * 6
    return mav.battery_status_encode(battery_id, 0, 0, 3000, cells, -1500, 1200, -1, remaining)


def feed(b: Bridge, msg) -> None:
    """A message from the autopilot, as the link's poll hands it to the node."""
    b.node._handle(msg, time.monotonic())


@pytest.mark.parametrize(("battery_id", "used"), [(0, 0), (2, 2), (-1, 2)])
def test_battery_id_chooses_the_battery(bridge, battery_id, used):
    b, _ = bridge(peer=False, battery_id=battery_id, step_period=0.0)
    feed(b, battery_status(0, remaining=40))
    feed(b, battery_status(2, remaining=70))  # last: with -1 (any), the last one counts
    b.wait(lambda: len(b.battery) >= (1 if battery_id >= 0 else 2), "battery_state")
    assert b.battery[-1].percentage == pytest.approx({0: 0.4, 2: 0.7}[used])
    assert b.battery[-1].location.endswith(f"id {used}")


@pytest.mark.parametrize("capacity", [0.0, 5.0])
def test_capacity_ah_gives_charge_and_capacity(bridge, capacity):
    b, _ = bridge(peer=False, capacity_ah=capacity, step_period=0.0)
    feed(b, battery_status(0))
    b.wait(lambda: b.battery, "battery_state")
    m = b.battery[-1]
    if capacity:
        assert m.capacity == pytest.approx(capacity) and m.charge == pytest.approx(capacity - 1.2)  # 1200 mAh used
    else:
        assert math.isnan(m.capacity) and math.isnan(m.charge)


@pytest.mark.parametrize("frame", ["", "pack_a"])
def test_frame_id_is_the_headers_frame_id(bridge, frame):
    b, _ = bridge(peer=False, frame_id=frame, step_period=0.0)
    feed(b, battery_status(0))
    b.wait(lambda: b.battery, "battery_state")
    assert b.battery[-1].header.frame_id == frame


@pytest.mark.parametrize("period", [0.0, 0.5])
def test_step_period_publishes_once_per_period_with_the_latest_reading(bridge, period):
    b, _ = bridge(peer=False, step_period=period)
    for remaining in (40, 41, 42):
        feed(b, battery_status(0, remaining))
    if period == 0:  # every message, at once
        b.wait(lambda: len(b.battery) >= 3, "three battery_state")
        assert [round(m.percentage * 100) for m in b.battery] == [40, 41, 42]
        return
    assert int(round(period * 1e9)) in {t.timer_period_ns for t in b.node.timers}
    b.wait(lambda: b.battery, "the period's battery_state", timeout=5)
    assert [round(m.percentage * 100) for m in b.battery] == [42]  # one, the latest


@pytest.mark.parametrize("during", [True, False])
def test_publish_during_cycle_pauses_battery_state_in_a_cycle(bridge, during):
    b, _ = bridge(peer=False, publish_during_cycle=during, step_period=0.0)
    feed(b, battery_status(0, 30))
    b.wait(lambda: b.battery, "battery_state before the cycle")
    started, note, _ = b.node.cycle.request(50.0, time.monotonic())
    assert started and b.node.cycle.busy, note
    feed(b, battery_status(0, 31))
    if during:
        b.wait(lambda: len(b.battery) >= 2, "battery_state during the cycle")
    else:
        deadline = time.monotonic() + 0.5  # published at once when at all: half a second of spinning is ample
        b.wait(lambda: time.monotonic() > deadline, "half a second")
        assert len(b.battery) == 1


@pytest.mark.parametrize("simulator", [True, False])
def test_simulator_says_whether_charge_method_reset_is_meant(bridge, simulator):
    b, _ = bridge(peer=False, simulator=simulator, charge_method="reset")
    warned = any("not marked as a simulator" in w for w in b.node.warnings)
    assert warned == (not simulator)
