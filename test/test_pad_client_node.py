"""belief_node as a real-time pad client (`pad_client`, charger_node with drones: 0) on real rclpy: a grant
applies from the next step, a pad out of service sends the drone back to the queue, and with no charger at
all a queued drone lands once pad_timeout has passed without a pads/status."""

from __future__ import annotations

import signal
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.qos import QoSProfile
from ros_probe import BELIEF_READER_QOS, exe
from sensor_msgs.msg import BatteryState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool

from drone_energy.pads.client import FLY_STEP, GROUND_STEP, HOVER_STEP, PAD_STEP
from msg_adapters.battery import fill_battery_state
from msg_adapters.pads import PAD_QOS, parse_event
from msg_adapters.runtime import parse_belief

START = 1000.0


class Drone:
    """A belief_node pad client in /drone_0 fed one reading per step by the test (stamps number the steps)."""

    def __init__(self, procs, probe, *params: str) -> None:
        args = [exe("belief_node"), "--ros-args", "-r", "__ns:=/drone_0", "-p", "battery_qos:=default",
                "-p", "pad_client:=true", "-p", "policy:=static:40,90", "-p", "miss_after:=0.0",
                "-p", "max_lead_steps:=0.0", "-p", f"mission_start:={START}", "-p", "diagnostics_period:=0.1"]
        for p in params:
            args += ["-p", p]
        self.probe = probe
        self.node = procs.start(args)
        self.pub = probe.node.create_publisher(BatteryState, "/drone_0/battery_state", QoSProfile(depth=100))
        self.beliefs = probe.collect(Float64MultiArray, "/drone_0/belief", BELIEF_READER_QOS)
        self.diags = probe.collect(DiagnosticArray, "/diagnostics")
        probe.wait(lambda: self.pub.get_subscription_count() > 0, 30, "belief_node up")
        self.k = 0

    def diagnostic(self, key: str, since: int = 0) -> str | None:
        """The latest value of `key` in the node's /diagnostics (in messages number `since` on)."""
        for array in reversed(self.diags[since:]):
            for st in array.status:
                values = {v.key: v.value for v in st.values}
                if key in values:
                    return values[key]
        return None

    def step(self, percent: float = 30.0) -> dict:
        msg = BatteryState()
        fill_battery_state(msg, int((START + self.k) * 1e9), percent / 100.0, float("nan"))
        self.pub.publish(msg)
        k = self.k
        self.probe.wait(lambda: any(parse_belief(m)["step"] == k for m in self.beliefs), 20, f"decision {k}")
        self.k += 1
        return next(b for b in map(parse_belief, self.beliefs) if b["step"] == k)


def test_a_grant_applies_next_step_and_a_pad_out_of_service_requeues(procs, probe):
    charger = procs.start([exe("charger_node"), "--ros-args", "-p", "pads:=1", "-p", "status_period:=0.2",
                           "-p", "tick_period:=0.05"])
    events = probe.collect(DiagnosticStatus, "/pads/grant", PAD_QOS)
    status = probe.collect(DiagnosticArray, "/pads/status", 10)
    probe.wait(lambda: status, 30, "charger_node up")
    drone = Drone(procs, probe)

    def seen(kind):
        return [e for e in map(parse_event, events) if e.kind == kind and e.drone == "/drone_0"]

    probe.wait(lambda: probe.node.count_subscribers("/pads/request") and probe.node.count_publishers("/pads/request"),
               30, "the pad client and the charger in the graph")
    first = drone.step()
    assert first["pad_mode"] == HOVER_STEP and first["charge"] == 0.0  # asked: queued for this step
    probe.wait(lambda: seen("grant") and drone.diagnostic("pad_granted") == "True", 20, "the grant, at the drone")
    on = drone.step()
    assert on["pad_mode"] == PAD_STEP and on["charge"] == 10.0 and on["bought"] > 10.0  # r = 10 %/step (config)
    assert drone.step()["pad_mode"] == PAD_STEP
    client = probe.node.create_client(SetBool, "/pads/pad_0/set_in_service")
    assert client.wait_for_service(timeout_sec=20)
    seen_before = len(drone.diags)  # the drone's /diagnostics from here on show the revoke
    future = client.call_async(SetBool.Request(data=False))
    probe.wait(lambda: future.done() and seen("revoke"), 20, "the revoke")
    assert seen("revoke")[0].reason == "out of service"
    probe.wait(lambda: any(s.name == "pad_0" and s.level == DiagnosticStatus.ERROR for s in status[-1].status), 20,
               "pad 0 out of service in the status")
    probe.wait(lambda: drone.diagnostic("pad_mode", seen_before) == "queued", 20, "the drone back in the queue")
    assert drone.step()["pad_mode"] == HOVER_STEP  # back in the queue, the charge in progress lost
    seen_before = len(drone.diags)
    future = client.call_async(SetBool.Request(data=True))
    probe.wait(lambda: future.done() and len(seen("grant")) == 2
               and drone.diagnostic("pad_granted", seen_before) == "True", 20, "granted again once pad 0 is back")
    again = drone.step()
    assert again["pad_mode"] == PAD_STEP and again["bought"] > 0  # a new charge, bought again
    assert procs.stop(drone.node, signal.SIGINT) == 0 and procs.stop(charger, signal.SIGINT) == 0


def test_without_a_charger_a_queued_drone_lands_after_pad_timeout(procs, probe):
    drone = Drone(procs, probe, "pad_timeout:=1.0")
    started = time.monotonic()
    assert drone.step()["pad_mode"] in (HOVER_STEP, GROUND_STEP)  # hovers within the start-up grace of 1 s
    probe.wait(lambda: time.monotonic() - started > 1.5, 5, "pad_timeout without a pads/status")
    landed = drone.step()
    assert landed["pad_mode"] == GROUND_STEP and landed["charge"] == 0.0  # landed on the waiting spot
    assert drone.step()["pad_mode"] == GROUND_STEP  # and stays there, still asking
    assert procs.stop(drone.node, signal.SIGINT) == 0


def test_a_round_message_sent_before_the_charger_matched_still_arrives(procs, probe):
    # lockstep: a flying drone's `none` is never repeated; one published before the charger's subscription matched
    # was lost, the charger's round waited for it (round_timeout) and every queued drone landed after pad_timeout
    # (test_a_dead_charger_lands_the_queued_drones failed so: all queued drones landed from step 4)
    drone = Drone(procs, probe, "pad_rounds:=true")
    assert drone.step(80.0)["pad_mode"] == FLY_STEP  # decided at once, nobody to tell yet
    requests = probe.collect(DiagnosticStatus, "/pads/request", PAD_QOS)  # the charger comes up now
    probe.wait(lambda: any(m.name == "none" and {v.key: v.value for v in m.values}.get("step") == "0"
                           for m in requests), 10, "step 0's `none` once the charger matched")
    assert procs.stop(drone.node, signal.SIGINT) == 0
