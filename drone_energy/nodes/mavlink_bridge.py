"""mavlink_bridge: one drone's link between the belief node and its autopilot.

Run one per drone in the drone's namespace:

    ros2 run drone_energy mavlink_bridge --ros-args -r __ns:=/drone_0 -p connection:=tcp:127.0.0.1:5760

Topics (relative to the namespace):
    battery_state    sensor_msgs/BatteryState  out: the autopilot's battery (one per step period)
    recharge_cmd     std_msgs/Float32          in: % points to add; > 0 starts a recharge cycle
    recharge_state   std_msgs/String           out (latched): IDLE, RETURNING, LANDING, CHARGING, RESUMING
    /diagnostics     diagnostic_msgs/DiagnosticArray  out: link, telemetry and cycle status, 1 Hz

The conversions live in msg_adapters.mavlink, the cycle in
msg_adapters.recharge_cycle, the connection in nodes.mavlink_link; this node
wires them to ROS.
"""

from __future__ import annotations

import math
import sys
import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import BatteryState
from std_msgs.msg import Float32, String

from drone_energy.nodes import run_node
from drone_energy.nodes.mavlink_link import UP, MavlinkLink
from msg_adapters import mavlink as mav
from msg_adapters.mavlink_ros import to_battery_state
from msg_adapters.mavlink_wire import load_signing_key
from msg_adapters.recharge_cycle import CycleConfig, Event, RechargeCycle
from msg_adapters.stream_requests import StreamRequests

#: name -> (default, description). Every setting is a declared ROS parameter.
PARAMETERS: dict[str, tuple[Any, str]] = {
    "connection": (
        "tcp:127.0.0.1:5760",
        "pymavlink connection: tcp:HOST:PORT, udpin:HOST:PORT, udpout:HOST:PORT, or a serial device",
    ),
    "baud": (115200, "serial baud rate (serial devices only)"),
    "source_system": (1, "our MAVLink system id (an onboard computer shares the autopilot's)"),
    "source_component": (191, "our MAVLink component id (191: MAV_COMP_ID_ONBOARD_COMPUTER)"),
    "target_system": (0, "the autopilot's system id; 0: the first autopilot HEARTBEAT heard"),
    "heartbeat_period": (1.0, "s between our HEARTBEATs"),
    "link_timeout": (3.0, "s without an autopilot HEARTBEAT before the link counts as lost (TCP and serial are reopened, "
                     "UDP keeps listening)"),
    "reconnect_period": (1.0, "s between attempts to open the connection"),
    "telemetry_rate": (2.0, "Hz requested for BATTERY_STATUS and SYS_STATUS (SET_MESSAGE_INTERVAL)"),
    "telemetry_timeout": (5.0, "s without battery telemetry on an up link before the streams are requested again"),
    "battery_id": (0, "BATTERY_STATUS id to use; -1: any"),
    "capacity_ah": (0.0, "pack capacity in Ah, for BatteryState.charge and capacity; 0: unknown"),
    "frame_id": ("", "BatteryState header.frame_id"),
    "step_period": (1.0, "s of wall time per model step (set the belief_node's step_period to the same): battery_state is "
                    "published once per period, from the first battery message on, with the latest known reading of "
                    "the period (an all-NaN message if none); 0: publish every battery message"),
    "publish_during_cycle": (True, "publish battery_state during a recharge cycle too (false: pause it, for a consumer "
                             "that counts steps by messages)"),
    "signing_key_file": ("", "MAVLink 2 signing key file (64 hex digits or a passphrase); empty: no signing"),
    "signing_link_id": (1, "MAVLink 2 signing link id"),
    "return_method": ("rtl", "how to return: rtl (NAV_RETURN_TO_LAUNCH), land (NAV_LAND) or mode (DO_SET_MODE return_mode)"),
    "return_mode": ("RTL", "mode for return_method=mode (ArduCopter name, or PX4 AUTO.RTL / AUTO.LAND)"),
    "charge_method": ("battery_reset", "battery_reset (MAV_CMD_BATTERY_RESET, SITL) or wait (a real pad: wait for the reading)"),
    "battery_mask": (1, "BATTERY_RESET param1: bit i resets battery i"),
    "charge_tolerance": (2.0, "% points below the target that count as charged"),
    "resume": ("none", "after charging: none, or takeoff (resume_mode, arm, NAV_TAKEOFF)"),
    "resume_mode": ("GUIDED", "mode set before arming to resume"),
    "takeoff_altitude": (10.0, "m, NAV_TAKEOFF param7"),
    "after_takeoff_mode": ("", "mode set after takeoff (e.g. AUTO to go on with a mission); empty: none"),
    "ack_timeout": (1.5, "s to wait for a COMMAND_ACK before re-sending"),
    "max_attempts": (3, "sends of one command in all before the cycle fails"),
    "retry_delay": (1.0, "s before re-sending a TEMPORARILY_REJECTED command"),
    "land_timeout": (300.0, "s from the return ACK until HEARTBEAT shows disarmed"),
    "charge_timeout": (3600.0, "s to wait for a charged reading"),
    "poll_period": (0.02, "s between link polls"),
}

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)


class MavlinkBridge(Node):
    def __init__(self) -> None:
        super().__init__("mavlink_bridge")
        p = {name: self._declare(name, default, text) for name, (default, text) in PARAMETERS.items()}
        self.p = p
        cycle_keys = [k for k in CycleConfig.__dataclass_fields__ if k in p]
        self.cycle = RechargeCycle(CycleConfig(**{k: p[k] for k in cycle_keys}), on_event=self._on_event)
        key = load_signing_key(p["signing_key_file"]) if p["signing_key_file"] else None
        self.link = MavlinkLink(
            p["connection"],
            baud=p["baud"],
            source_system=p["source_system"],
            source_component=p["source_component"],
            target_system=p["target_system"],
            heartbeat_period=p["heartbeat_period"],
            link_timeout=p["link_timeout"],
            reconnect_period=p["reconnect_period"],
            signing_key=key,
            signing_link_id=p["signing_link_id"],
            log=lambda text: self.get_logger().info(text),
        )
        self.streams = StreamRequests(p["ack_timeout"], p["max_attempts"], report=self.get_logger().warn)
        self.battery_status: tuple[float, mav.BatteryReading] | None = None
        self.sys_status: tuple[float, mav.BatteryReading] | None = None
        self.period_reading: mav.BatteryReading | None = None
        self.published = 0
        self.unknown_published = 0
        self.requests_ignored_logged = 0
        self.last_telemetry = -math.inf
        self.last_stream_request = -math.inf
        self.cycle_state = ""
        self.callback_errors = 0

        self.pub_battery = self.create_publisher(BatteryState, "battery_state", 10)
        self.pub_state = self.create_publisher(String, "recharge_state", LATCHED)
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_subscription(Float32, "recharge_cmd", self._on_recharge_cmd, 10)
        self.create_timer(p["poll_period"], self._poll)
        self.create_timer(1.0, self._publish_diagnostics)
        if p["step_period"] > 0:
            self.create_timer(p["step_period"], self._on_step)
        self._publish_state()
        self.get_logger().info(
            f"bridging {p['connection']}: return {p['return_method']}, charge {p['charge_method']}, resume {p['resume']}, "
            f"step period {p['step_period']} s, signing {'on' if key else 'off'}"
        )

    def destroy_node(self) -> None:
        self.link.close()
        super().destroy_node()

    def _declare(self, name: str, default: Any, text: str) -> Any:
        return self.declare_parameter(name, default, ParameterDescriptor(description=text)).value

    # ------------------------------------------------------------------ link

    def _poll(self) -> None:
        now = time.monotonic()
        try:
            msgs, new_state = self.link.poll(now)
            if new_state is not None:
                self._on_link_state(new_state, now)
            for msg in msgs:
                self._handle(msg, now)
            self._keep_streams(now)
            self._send(self.streams.tick(now))
            self._send(self.cycle.tick(now))
            self._publish_state()
        except Exception as exc:  # noqa: BLE001 - no input from the link may stop the bridge
            self.callback_errors += 1
            self.get_logger().error(f"poll: {type(exc).__name__}: {exc}")

    def _on_link_state(self, state: str, now: float) -> None:
        self.get_logger().info(f"link {state}")
        self.cycle.on_link(state == UP, now)
        if state == UP:
            self._request_streams(now)
        self._publish_diagnostics()

    def _request_streams(self, now: float) -> None:
        rate = self.p["telemetry_rate"]
        self.streams.request({mav.MSG_ID_BATTERY_STATUS: rate, mav.MSG_ID_SYS_STATUS: rate})
        self.last_stream_request = now

    def _keep_streams(self, now: float) -> None:
        # An autopilot that rebooted behind a live link forgets the requested intervals.
        timeout = self.p["telemetry_timeout"]
        if self.link.up and now - max(self.last_telemetry, self.last_stream_request) > timeout:
            self._request_streams(now)

    def _send(self, command) -> None:
        if command is not None:
            self.link.send_command_long(command.command, command.params, confirmation=command.attempt - 1)

    def _handle(self, msg: Any, now: float) -> None:
        kind = msg.get_type()
        if kind == "HEARTBEAT":
            hb = mav.from_heartbeat(msg)
            if hb is not None:
                self.cycle.on_heartbeat(hb, now)
        elif kind == "BATTERY_STATUS":
            want = self.p["battery_id"]
            if want < 0 or getattr(msg, "id", None) == want:
                self.battery_status = (now, mav.from_battery_status(msg, self.p["capacity_ah"]))
                self._on_reading(now, "BATTERY_STATUS")
        elif kind == "SYS_STATUS":
            self.sys_status = (now, mav.from_sys_status(msg))
            self._on_reading(now, "SYS_STATUS")
        elif kind == "COMMAND_ACK":
            target = getattr(msg, "target_system", 0)
            if target not in (0, self.p["source_system"]):
                return  # an ACK for another client (a GCS) of the autopilot
            command, result = int(getattr(msg, "command", -1)), int(getattr(msg, "result", -1))
            if command == mav.CMD_SET_MESSAGE_INTERVAL:
                self.streams.on_ack(result, now)
            else:
                self.cycle.on_ack(command, result, now)

    def _fresh(self, entry: tuple[float, mav.BatteryReading] | None, now: float) -> mav.BatteryReading | None:
        if entry is None or now - entry[0] > self.p["telemetry_timeout"]:
            return None
        return entry[1]

    def _on_reading(self, now: float, source: str) -> None:
        self.last_telemetry = now
        bs = self._fresh(self.battery_status, now)
        if source == "SYS_STATUS" and bs is not None and self.p["step_period"] <= 0:
            return  # BATTERY_STATUS leads; SYS_STATUS only fills in
        reading = mav.merge(bs, self._fresh(self.sys_status, now))
        if reading is None:
            return
        self.cycle.on_level(reading.percent, now)
        if self.p["step_period"] > 0:
            if reading.present or self.period_reading is None:
                self.period_reading = reading if reading.present else None
        elif self._publishing():
            self._publish_battery(reading)

    def _publishing(self) -> bool:
        return self.p["publish_during_cycle"] or not self.cycle.busy

    def _on_step(self) -> None:
        if self.last_telemetry == -math.inf:
            return  # steps begin with the autopilot's first battery message
        reading, self.period_reading = self.period_reading, None
        if self._publishing():
            self._publish_battery(reading)

    def _publish_battery(self, reading: mav.BatteryReading | None) -> None:
        msg = to_battery_state(reading, self.get_clock().now().to_msg(), self.p["frame_id"])
        self.pub_battery.publish(msg)
        self.published += 1
        if reading is None or not reading.present:
            self.unknown_published += 1

    # ------------------------------------------------------------------ cycle

    def _on_recharge_cmd(self, msg: Float32) -> None:
        now = time.monotonic()
        add = float(msg.data)
        if not math.isfinite(add) or add <= 0:
            return
        if self.cycle.request(add, now):
            self._send(self.cycle.tick(now))
        else:
            self.get_logger().debug(f"recharge_cmd {add:.2f} ignored: cycle in {self.cycle.state}")
        self._publish_state()

    def _on_event(self, event: Event) -> None:
        # One call site per severity: rclpy refuses to change the severity of a call site.
        log = self.get_logger()
        if event.level == "info":
            log.info(event.text)
        elif event.level == "warn":
            log.warn(event.text)
        else:
            log.error(event.text)

    def _publish_state(self) -> None:
        state = self.cycle.state
        if state != self.cycle_state:
            self.cycle_state = state
            self.pub_state.publish(String(data=state))

    # ------------------------------------------------------------------ diagnostics

    def _publish_diagnostics(self) -> None:
        now = time.monotonic()
        link, cycle, c = self.link, self.cycle, self.cycle.counters
        bad_sig, unsigned = link.signing_rejects
        if not link.up:
            level, text = DiagnosticStatus.ERROR, f"link {link.state}: {link.last_error or 'no autopilot heartbeat'}"
        elif cycle.last_outcome.startswith("failed"):
            level, text = DiagnosticStatus.ERROR, f"last recharge cycle {cycle.last_outcome}"
        elif now - self.last_telemetry > self.p["telemetry_timeout"]:
            level, text = DiagnosticStatus.WARN, "link up, no battery telemetry"
        else:
            level, text = DiagnosticStatus.OK, f"link up, cycle {cycle.state}"
        values = {
            "connection": self.p["connection"],
            "link_state": link.state,
            "autopilot": f"{link.target_system}/{link.target_component}",
            "heartbeat_age_s": f"{now - link.last_heartbeat:.2f}",
            "link_losses": link.counters.link_losses,
            "connects": link.counters.connects,
            "connect_failures": link.counters.connect_failures,
            "messages": link.counters.messages,
            "heartbeats": link.counters.heartbeats,
            "foreign": link.counters.foreign,
            "bad_data": link.counters.bad_data,
            "link_errors": link.counters.errors,
            "bad_signature": bad_sig,
            "unsigned_rejected": unsigned,
            "streams_accepted": ",".join(str(i) for i in sorted(self.streams.accepted)),
            "streams_refused": ",".join(f"{i}:{w}" for i, w in sorted(self.streams.refused.items())),
            "battery_published": self.published,
            "battery_unknown_published": self.unknown_published,
            "autopilot_level_pct": f"{cycle.level:.1f}",
            "cycle_state": cycle.state,
            "cycle_target_pct": f"{cycle.target:.1f}",
            "cycles_started": c.started,
            "cycles_completed": c.completed,
            "cycles_failed": c.failed,
            "recharge_cmd_ignored": c.ignored_requests,
            "commands_sent": c.commands_sent,
            "command_resends": c.resends,
            "unexpected_acks": c.unexpected_acks,
            "last_outcome": cycle.last_outcome,
            "callback_errors": self.callback_errors,
        }
        status = DiagnosticStatus(
            level=level,
            name=f"{self.get_namespace().rstrip('/')}/mavlink_bridge",
            message=text,
            hardware_id=self.p["connection"],
            values=[KeyValue(key=k, value=str(v)) for k, v in values.items()],
        )
        array = DiagnosticArray(status=[status])
        array.header.stamp = self.get_clock().now().to_msg()
        self.pub_diag.publish(array)


def main(argv: list[str] | None = None) -> int:
    return run_node(MavlinkBridge, "mavlink_bridge", argv)


if __name__ == "__main__":
    sys.exit(main())
