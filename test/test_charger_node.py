"""charger_node on real rclpy: request/grant, a drone dying while holding a pad, a pad out of service."""

from __future__ import annotations

import signal
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from ros_probe import exe
from std_srvs.srv import SetBool

from msg_adapters.pads import PAD_QOS, parse_event, request_msg


def test_grants_revokes_on_silence_and_on_a_pad_out_of_service(procs, probe):
    node = procs.start([exe("charger_node"), "--ros-args", "-p", "pads:=1", "-p", "lease_timeout:=1.0",
                        "-p", "request_timeout:=3.0", "-p", "tick_period:=0.05", "-p", "status_period:=0.2"])
    events = probe.collect(DiagnosticStatus, "/pads/grant", PAD_QOS)
    status = probe.collect(DiagnosticArray, "/pads/status", 10)
    pub = probe.node.create_publisher(DiagnosticStatus, "/pads/request", PAD_QOS)
    probe.wait(lambda: pub.get_subscription_count() > 0 and len(status) > 0, timeout=30, what="charger_node up")

    def seen(kind, drone):
        return [e for e in map(parse_event, events) if e.kind == kind and e.drone == drone]

    last_beat = [0.0]

    def beating(*drones, mean=24.0):
        """A condition wrapper: the named drones send `alive` every 0.2 s while we wait."""
        def beat():
            if time.monotonic() - last_beat[0] > 0.2:
                for d in drones:
                    pub.publish(request_msg("alive", d, mean, 2.0))
                last_beat[0] = time.monotonic()
        return beat

    pub.publish(request_msg("request", "d0", 22.0, 2.0))
    probe.wait(lambda: seen("grant", "d0"), what="d0 granted pad 0")
    assert seen("grant", "d0")[0].pad == 0
    pub.publish(request_msg("request", "d1", 30.0, 2.0))
    beat = beating("d1")
    # d0 now goes silent (it died on the pad): after the 1 s lease, its pad goes to d1
    probe.wait(lambda: beat() or seen("grant", "d1"), what="d1 granted after d0's lease expired")
    assert seen("revoke", "d0")[0].reason == "lease expired"

    client = probe.node.create_client(SetBool, "/pads/pad_0/set_in_service")
    assert client.wait_for_service(timeout_sec=20)
    future = client.call_async(SetBool.Request(data=False))
    probe.wait(lambda: beat() or future.done(), what="pad 0 taken out of service")
    assert future.result().success
    probe.wait(lambda: beat() or seen("revoke", "d1"), what="d1 revoked")
    assert seen("revoke", "d1")[0].reason == "out of service"
    probe.wait(lambda: beat() or any(s.name == "pad_0" and s.level == DiagnosticStatus.ERROR
                                     for a in status[-3:] for s in a.status), what="status: pad 0 out of service")
    future = client.call_async(SetBool.Request(data=True))
    probe.wait(lambda: beat() or len(seen("grant", "d1")) == 2, what="d1 granted again once pad 0 is back")

    bad = DiagnosticStatus(name="hello", hardware_id="d9")
    pub.publish(bad)
    probe.wait(lambda: beat() or seen("rejected", "d9"), what="a malformed message rejected")
    assert "unknown verb" in seen("rejected", "d9")[0].reason
    pub.publish(request_msg("release", "d1"))
    probe.wait(lambda: any(s.name == "pad_0" and s.message == "free" for s in status[-1].status),
               what="pad 0 free after the release")
    assert procs.stop(node, signal.SIGINT) == 0


def test_bad_parameters_are_one_line_errors(procs):
    import subprocess

    out = subprocess.run([exe("charger_node"), "--ros-args", "-p", "pads:=0"], capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 2
    assert out.stderr.strip() == "charger_node: error: parameter pads: must be >= 1 (got 0)"
