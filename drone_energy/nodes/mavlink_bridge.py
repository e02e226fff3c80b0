"""mavlink_bridge: one drone's link between the belief node and its autopilot.

Run one per drone in the drone's namespace:

    ros2 run drone_energy mavlink_bridge --ros-args -r __ns:=/drone_0 -p connection:=tcp:127.0.0.1:5760

Topics and services (relative to the namespace):
    battery_state         sensor_msgs/BatteryState  out: the autopilot's battery (one per step period)
    recharge_cmd          std_msgs/Float32          in: % points to add; > 0 may start a recharge cycle
    recharge_state        std_msgs/String           out (latched): IDLE, RETURNING, LANDING, HELD, CHARGING, RESUMING
    charge_site_decision  std_srvs/SetBool          in HELD: true = charge where it landed, false = abort
    charge_confirm        std_srvs/Trigger          charge_method external: the pad or operator confirms the charge
    /diagnostics          diagnostic_msgs/DiagnosticArray  out: link, autopilot failsafe, cycle, 1 Hz

The MAVLink conversions live in msg_adapters (mavlink, mavlink_vehicle), the
cycle and its rules in drone_energy.autopilot, the connection in
nodes.mavlink_link; this node wires them to ROS.
"""

from __future__ import annotations

import math
import sys
import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import BatteryState
from std_msgs.msg import Float32, String
from std_srvs.srv import SetBool, Trigger

from drone_energy.autopilot import vehicle as v
from drone_energy.autopilot.recharge_cycle import (
    CHARGE_METHODS,
    RESUME_METHODS,
    RETURN_METHODS,
    CycleConfig,
    Event,
    RechargeCycle,
)
from drone_energy.autopilot.site import SiteCheck, parse_pads
from drone_energy.autopilot.streams import StreamRequests
from drone_energy.nodes.mavlink_diagnostics import diagnostic_status
from drone_energy.nodes.mavlink_link import UP, MavlinkLink
from drone_energy.nodes.recipe import Check, Param, at_least, declare_parameters, non_negative, one_of, positive, run_node
from msg_adapters import mavlink as mav
from msg_adapters import mavlink_vehicle as mv
from msg_adapters.mavlink_ros import to_battery_state
from msg_adapters.mavlink_wire import load_signing_key


def between(low: float, high: float) -> Check:
    return lambda v: None if low <= v <= high else f"must lie in [{low:g}, {high:g}]"


byte_id = between(1, 255)

#: Every setting is a declared, read-only ROS parameter (drone_energy.nodes.recipe); this table is the one place.
PARAMETERS: tuple[Param, ...] = (
    Param("connection", "tcp:127.0.0.1:5760", "pymavlink connection: tcp:HOST:PORT, udpin:HOST:PORT, udpout:HOST:PORT, or a "
          "serial device"),
    Param("baud", 115200, "serial baud rate (serial devices only)", positive),
    Param("source_system", 1, "our MAVLink system id (an onboard computer shares the autopilot's)", byte_id),
    Param("source_component", 191, "our MAVLink component id (191: MAV_COMP_ID_ONBOARD_COMPUTER)", byte_id),
    Param("target_system", 0, "the autopilot's system id; 0: the first autopilot HEARTBEAT heard", between(0, 255)),
    Param("vehicle", "arducopter", "mode map of the autopilot: arducopter, arduplane or px4 (pymavlink's maps); "
          "every configured mode is checked against it at start", one_of(*mv.VEHICLES)),
    Param("simulator", False, "the autopilot is a simulator (SITL, the emulator): charge_method reset is meant for it"),
    Param("heartbeat_period", 1.0, "s between our HEARTBEATs", positive),
    Param("link_timeout", 3.0, "s without an autopilot HEARTBEAT before the link counts as lost (TCP and serial "
          "are reopened, UDP keeps listening)", positive),
    Param("reconnect_period", 1.0, "s between attempts to open the connection", positive),
    Param("telemetry_rate", 2.0, "Hz requested for BATTERY_STATUS, SYS_STATUS, GLOBAL_POSITION_INT, "
          "MISSION_CURRENT and HOME_POSITION (SET_MESSAGE_INTERVAL)", positive),
    Param("telemetry_timeout", 5.0, "s without battery telemetry on an up link before the streams are requested again", positive),
    Param("battery_id", 0, "BATTERY_STATUS id to use; -1: any", between(-1, 255)),
    Param("capacity_ah", 0.0, "pack capacity in Ah, for BatteryState.charge and capacity; 0: unknown", non_negative),
    Param("frame_id", "", "BatteryState header.frame_id"),
    Param("step_period", 1.0, "s of wall time per model step (set the belief_node's step_period to the same): "
          "battery_state is published once per period, from the first battery message on, "
          "with the latest known reading of the period (an all-NaN message if none); 0: "
          "publish every battery message", non_negative),
    Param("publish_during_cycle", True, "publish battery_state during a recharge cycle too (false: pause it, for a "
          "consumer that counts steps by messages)"),
    Param("signing_key_file", "", "MAVLink 2 signing key file (64 hex digits or a passphrase); empty: no signing"),
    Param("signing_link_id", 1, "MAVLink 2 signing link id", between(0, 255)),
    Param("min_charge", 1.0, "% points: a smaller recharge_cmd (or less room to full) is ignored and counted",
          between(0.001, 100)),
    Param("cooldown", 60.0, "s after a completed cycle during which recharge_cmd is ignored and counted", non_negative),
    Param("return_method", "rtl", "how to return: rtl (NAV_RETURN_TO_LAUNCH), land (NAV_LAND) or mode (DO_SET_MODE "
          "return_mode)", one_of(*RETURN_METHODS)),
    Param("return_mode", "RTL", "mode for return_method=mode (a name of the vehicle's map, e.g. SMART_RTL; PX4 RTL)"),
    Param("site_radius", 15.0, "m: charging happens only this close to home (home_is_site) or to a charging pad", positive),
    Param("home_is_site", True, "the autopilot's home (HOME_POSITION) is a charging site"),
    Param("charging_pads", [""], "more charging sites, each 'lat,lon' in degrees; [''] (the default): none"),
    Param("decision_timeout", 600.0, "s to wait in HELD for charge_site_decision before the cycle fails", positive),
    Param("charge_method", "external", "external (charge_confirm from a pad or an operator), wait (the autopilot's gauge"
          " rises; an ArduPilot analog monitor only after a battery swap, i.e. a reboot), "
          "or reset (MAV_CMD_BATTERY_RESET: simulators only)", one_of(*CHARGE_METHODS)),
    Param("battery_mask", 1, "BATTERY_RESET param1: bit i resets battery i", non_negative),
    Param("charge_tolerance", 2.0, "% points below the target that count as charged", between(0, 99.999)),
    Param("resume", "none", "after charging: none, or takeoff (ready to arm, resume_mode, arm, NAV_TAKEOFF, "
          "mission item)", one_of(*RESUME_METHODS)),
    Param("resume_mode", "GUIDED", "mode set before arming to resume (PX4: LOITER)"),
    Param("takeoff_altitude", 10.0, "m above home to take off to (NAV_TAKEOFF param7; PX4 reads it above mean sea "
          "level, so vehicle px4 sends home's AMSL altitude from HOME_POSITION plus this)", positive),
    Param("after_takeoff_mode", "", "mode set after takeoff (e.g. AUTO to go on with the mission); empty: none"),
    Param("mission_mode", "", "the mode that flies the mission; empty: AUTO (ArduPilot) or MISSION (PX4)"),
    Param("resume_mission", True, "before after_takeoff_mode = mission_mode, set the mission item the cycle "
          "interrupted (MAV_CMD_DO_SET_MISSION_CURRENT)"),
    Param("ready_timeout", 120.0, "s to wait for the autopilot's pre-arm checks (SYS_STATUS) before arming", positive),
    Param("arm_attempts", 5, "ARM rounds after FAILED / TEMPORARILY_REJECTED, with a doubling backoff from "
          "retry_delay", at_least(1)),
    Param("backoff_max", 30.0, "s, the longest ARM backoff", positive),
    Param("climb_timeout", 60.0, "s from the takeoff ACK to 80 % of takeoff_altitude, before after_takeoff_mode",
          positive),
    Param("ack_timeout", 1.5, "s to wait for a COMMAND_ACK before re-sending", positive),
    Param("max_attempts", 3, "sends of one command in all before the cycle fails", at_least(1)),
    Param("retry_delay", 1.0, "s before re-sending a TEMPORARILY_REJECTED command; the first ARM backoff", positive),
    Param("land_timeout", 300.0, "s from the return ACK until landed and disarmed", positive),
    Param("charge_timeout", 3600.0, "s to wait for the charge (a reading or a confirmation)", positive),
    Param("poll_period", 0.02, "s between link polls", positive),
)


LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
_STREAMS = ("BATTERY_STATUS", "SYS_STATUS", "GLOBAL_POSITION_INT", "MISSION_CURRENT", "HOME_POSITION")


def cycle_config(p: dict[str, Any]) -> CycleConfig:
    """The cycle's configuration from the parameters; every mode checked against the vehicle's map (ValueError)."""
    vehicle = p["vehicle"]
    mv.canonical_mode(vehicle, "RTL")  # an unknown vehicle fails here, in one line
    px4 = vehicle == "px4"
    if px4 and p["charge_method"] == "reset":
        raise ValueError("charge_method reset: PX4 answers MAV_CMD_BATTERY_RESET with UNSUPPORTED (v1.15.2, measured); "
                         "use charge_method wait (its simulated pack refills on disarm) or external")
    p = dict(p, mission_mode=p["mission_mode"] or ("MISSION" if px4 else "AUTO"), takeoff_amsl=px4)
    sites = SiteCheck(radius=p["site_radius"], home_is_site=p["home_is_site"], pads=parse_pads(p["charging_pads"]))
    keys = [k for k in CycleConfig.__dataclass_fields__ if k in p]
    config = CycleConfig(**{k: p[k] for k in keys}, sites=sites)
    modes = {}
    for name, mode in config.modes().items():
        try:
            modes[name] = mv.canonical_mode(vehicle, mode)
        except ValueError as exc:
            raise ValueError(f"{name}: {exc}") from None
    return CycleConfig(**{**{k: getattr(config, k) for k in CycleConfig.__dataclass_fields__}, **modes})


class MavlinkBridge(Node):
    def __init__(self) -> None:
        super().__init__("mavlink_bridge")
        p = declare_parameters(self, PARAMETERS)
        self.p = p
        self.cycle = RechargeCycle(cycle_config(p), on_event=self._on_event)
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
        expected = v.EXPECTED_STREAM_REFUSALS.get(v.PX4 if p["vehicle"] == "px4" else v.ARDUPILOT, {})
        self.streams = StreamRequests(p["ack_timeout"], p["max_attempts"], report=self.get_logger().warn,
                                      expected=expected, note=self.get_logger().info)
        self.battery_status: tuple[float, mav.BatteryReading] | None = None
        self.sys_status: tuple[float, mav.BatteryReading] | None = None
        self.period_reading: mav.BatteryReading | None = None
        self.published = 0
        self.unknown_published = 0
        self.last_telemetry = -math.inf
        self.last_stream_request = -math.inf
        self.reboots_seen = 0
        self.cycle_state = ""
        self.callback_errors = 0
        self.invalid_logged = 0
        self.mismatch = ""
        self.warnings: list[str] = []
        if p["charge_method"] == "reset" and not p["simulator"]:
            self.warnings.append("charge_method reset on a vehicle not marked as a simulator: BATTERY_RESET rewrites "
                                 "the gauge and clears the failsafe latch without adding energy")
        for text in self.warnings:
            self.get_logger().warn(text)

        self.pub_battery = self.create_publisher(BatteryState, "battery_state", 10)
        self.pub_state = self.create_publisher(String, "recharge_state", LATCHED)
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_subscription(Float32, "recharge_cmd", self._on_recharge_cmd, 10)
        self.create_service(SetBool, "charge_site_decision", self._on_decision)
        self.create_service(Trigger, "charge_confirm", self._on_confirm)
        self.create_timer(p["poll_period"], self._poll)
        self.create_timer(1.0, self._publish_diagnostics)
        if p["step_period"] > 0:
            self.create_timer(p["step_period"], self._on_step)
        self._publish_state()
        self.get_logger().info(
            f"bridging {p['connection']} ({p['vehicle']}): return {p['return_method']}, charge {p['charge_method']}, "
            f"resume {p['resume']}, step period {p['step_period']} s, signing {'on' if key else 'off'}"
        )

    def destroy_node(self) -> None:
        self.link.close()
        super().destroy_node()

    # ------------------------------------------------------------------ link

    def _poll(self) -> None:
        now = time.monotonic()
        try:
            msgs, new_state = self.link.poll(now)
            if new_state is not None:
                self._on_link_state(new_state, now)
            for msg in msgs:
                self._handle(msg, now)
            if self.cycle.boot.reboots != self.reboots_seen:
                self.reboots_seen = self.cycle.boot.reboots
                self._request_streams(now)  # a rebooted autopilot forgot the intervals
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
            if self.p["charge_method"] == "wait" and self.p["vehicle"] != "px4":
                # An analog monitor never reads a charge on the pad: say so before the first cycle needs it.
                self.link.send_message(lambda m, ts, tc: m.param_request_read_encode(
                    target_system=ts, target_component=tc, param_id=b"BATT_MONITOR", param_index=-1))
        self._publish_diagnostics()

    def _request_streams(self, now: float) -> None:
        rate = self.p["telemetry_rate"]
        self.streams.request({name: rate for name in _STREAMS})
        self.last_stream_request = now

    def _keep_streams(self, now: float) -> None:
        # An autopilot that rebooted behind a live link forgets the requested intervals.
        timeout = self.p["telemetry_timeout"]
        if self.link.up and now - max(self.last_telemetry, self.last_stream_request) > timeout:
            self._request_streams(now)

    def _send(self, request: v.Request | None) -> None:
        if request is None:
            return
        vehicle = self.p["vehicle"]
        if mv.as_message(request, vehicle):
            self.link.send_message(lambda m, ts, tc: mv.message_for(request, m, ts, tc))
            return
        try:
            command, params = mv.encode(request, vehicle)
        except ValueError as exc:  # configured modes are checked at start; this is a bug, said once per send
            self.get_logger().error(f"{request.label}: {exc}")
            return
        self.link.send_command_long(command, params, confirmation=request.attempt - 1)

    def _handle(self, msg: Any, now: float) -> None:
        kind = msg.get_type()
        ms = mv.boot_ms(msg)
        if math.isfinite(ms):
            self.cycle.on_boot_ms(ms, now)
        if kind == "HEARTBEAT":
            hb = mv.heartbeat(msg)
            if hb is not None:
                self._check_vehicle(hb)
                self.cycle.on_heartbeat(hb, now)
        elif kind == "BATTERY_STATUS":
            want = self.p["battery_id"]
            if want < 0 or getattr(msg, "id", None) == want:
                self.battery_status = (now, mav.from_battery_status(msg, self.p["capacity_ah"]))
                self._on_reading(now, "BATTERY_STATUS")
        elif kind == "SYS_STATUS":
            self.sys_status = (now, mav.from_sys_status(msg))
            self.cycle.on_ready(mv.prearm_ready(msg, health_only=self.p["vehicle"] == "px4"))
            self._on_reading(now, "SYS_STATUS")
        elif kind == "GLOBAL_POSITION_INT":
            where = mv.position(msg)
            if where is not None:
                self.cycle.on_position(where, mv.relative_altitude(msg), mv.home_amsl(msg) if where.known else math.nan)
        elif kind == "HOME_POSITION":
            where = mv.position(msg)
            if where is not None:
                self.cycle.on_home(where, mv.home_amsl(msg) if where.known else math.nan)
        elif kind == "MISSION_CURRENT":
            seq = mv.mission_seq(msg)
            if seq is not None:
                self.cycle.on_mission_current(seq)
        elif kind == "PARAM_VALUE":
            self._on_param(msg)
        elif kind == "STATUSTEXT":
            severity, text = mv.statustext(msg)
            self.cycle.on_statustext(severity, text, now)
            self.get_logger().info(f"autopilot: {text}")
        elif kind == "COMMAND_ACK":
            target = getattr(msg, "target_system", 0)
            if target not in (0, self.p["source_system"]):
                return  # an ACK for another client (a GCS) of the autopilot
            kind_of, reply = mv.ack_kind(getattr(msg, "command", None)), mv.reply_name(getattr(msg, "result", None))
            if kind_of == v.MESSAGE_INTERVAL:
                self.streams.on_ack(reply, now)
            else:
                self.cycle.on_ack(kind_of, reply, now)

    def _on_param(self, msg: Any) -> None:
        name, value = mv.param_value(msg)
        if name == "BATT_MONITOR" and value in mv.ANALOG_MONITORS:
            text = (f"BATT_MONITOR {value:g} is an analog monitor: with charge_method wait the reading rises only "
                    "after a battery swap (an autopilot reboot)")
            if text not in self.warnings:
                self.warnings.append(text)
                self.get_logger().warn(text)

    def _check_vehicle(self, hb: v.Heartbeat) -> None:
        expected = mv.vehicle_of(hb.autopilot)
        configured = "px4" if self.p["vehicle"] == "px4" else "arducopter"
        if expected != configured and not self.mismatch:
            self.mismatch = f"the autopilot is {hb.autopilot}, but vehicle is {self.p['vehicle']}: its mode names are wrong"
            self.get_logger().error(self.mismatch)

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
        self.cycle.on_battery(reading.percent, reading.charge_state or None, now)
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
        started, note, level = self.cycle.request(float(msg.data), now)
        if started:
            self._send(self.cycle.tick(now))
        if note and level == "warn":
            self.invalid_logged += 1
            if self.invalid_logged <= 5 or self.invalid_logged % 100 == 0:  # a stream of bad commands, not a flood
                self.get_logger().warn(f"{note} ({self.invalid_logged} so far)")
        elif note:
            self.get_logger().debug(note)
        self._publish_state()

    def _on_decision(self, request: SetBool.Request, response: SetBool.Response) -> SetBool.Response:
        text = self.cycle.decide(bool(request.data), time.monotonic())
        response.success, response.message = text.startswith("decision taken"), text
        return response

    def _on_confirm(self, _request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        text = self.cycle.confirm_charged(time.monotonic())
        response.success, response.message = text == "charge confirmed", text
        return response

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

    def _publish_diagnostics(self) -> None:
        status = diagnostic_status(self, time.monotonic())
        array = DiagnosticArray(status=[status])
        array.header.stamp = self.get_clock().now().to_msg()
        self.pub_diag.publish(array)


def main(argv: list[str] | None = None) -> int:
    return run_node(MavlinkBridge, "mavlink_bridge", argv, PARAMETERS, __doc__)


if __name__ == "__main__":
    sys.exit(main())
