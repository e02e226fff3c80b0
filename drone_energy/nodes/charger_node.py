"""charger_node: the pad allocator of a swarm sharing C charging pads (issue 17).

A thin rclpy shell around `drone_energy.pads.allocator.PadAllocator`: drones send
`request` / `alive` / `release` on `pads/request`, the node answers `grant`,
`revoke` (lease expired: the drone is taken for dead; or its pad went out of
service), `dropped` (a queued drone went silent) or `rejected` (a malformed
message) on `pads/grant`, and publishes every pad's state and the queue on
`pads/status` (messages: msg_adapters/pads.py). `pads/pad_<k>/set_in_service`
(std_srvs/SetBool) takes pad k out of service (data: false) or back. Pads go to
the highest risk of falling below x_safe first (`allocator: priority`) or first
come first served (`fifo`), the order of the simulator's policies.

With `drones: N` (> 0) the node grants in lockstep rounds (`pads.rounds`): the
messages carry the step, and step t's pads are granted once every one of the N
drones has reported step t (or `round_timeout` s after the round opened), so a
swarm mission grants exactly what the offline simulator grants on the same draws.
`drones: 0` grants whenever a pad is free (real time).
"""

from __future__ import annotations

import sys

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.node import Node
from std_srvs.srv import SetBool

from drone_energy.config import load_file
from drone_energy.nodes.recipe import Param, at_least, declare_parameters, one_of, positive, run_node
from drone_energy.pads.allocator import Event, PadAllocator
from drone_energy.pads.rounds import LockstepRounds
from msg_adapters.pads import PAD_QOS, event_msg, pad_service, parse_request, status_msg

PARAMETERS: tuple[Param, ...] = (
    Param("pads", 2, "C, pads this node allocates", at_least(1)),
    Param("allocator", "priority", "priority (highest risk first) or fifo", one_of("priority", "fifo")),
    Param("lease_timeout", 5.0, "seconds a pad holder may stay silent before its pad is reclaimed", positive),
    Param("request_timeout", 5.0, "seconds a queued drone may stay silent before its request is dropped", positive),
    Param("tick_period", 0.1, "seconds between checks of the timeouts (and grants of freed pads)", positive),
    Param("status_period", 1.0, "seconds between pads/status messages", positive),
    Param("config", "", "YAML config whose model: section sets x_safe and the consumption law (default: embedded)"),
    Param("drones", 0, "lockstep: grant in rounds, once all this many drones have reported the step (0: grant "
          "whenever a pad is free)", at_least(0)),
    Param("round_timeout", 10.0, "lockstep: seconds a round waits for missing drones (then they are not waited for "
          "until they report again)", positive),
)


class ChargerNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__("charger_node", **kwargs)
        v = declare_parameters(self, PARAMETERS)
        params, _ = load_file(v["config"] or None)
        self.allocator = PadAllocator(params, v["pads"], v["allocator"], v["lease_timeout"], v["request_timeout"])
        self.rounds = LockstepRounds(self.allocator, v["drones"], v["round_timeout"]) if v["drones"] else None
        self.grants = self.create_publisher(DiagnosticStatus, "pads/grant", PAD_QOS)
        self.status = self.create_publisher(DiagnosticArray, "pads/status", 10)
        self.create_subscription(DiagnosticStatus, "pads/request", self.on_request, PAD_QOS)
        self.pad_services = [self.create_service(SetBool, pad_service(k),
                                             lambda req, resp, k=k: self.on_service(k, req, resp))
                         for k in range(v["pads"])]
        self.create_timer(v["tick_period"], self.on_tick)
        self.create_timer(v["status_period"], self.publish_status)
        self.get_logger().info(f"{v['pads']} pads, {v['allocator']} allocation, lease {v['lease_timeout']:g} s"
                               + (f", lockstep rounds of {v['drones']} drones" if v["drones"] else ""))

    def now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def emit(self, events) -> None:
        for e in events:
            self.grants.publish(event_msg(e.kind, e.drone, e.pad, e.reason, e.step))
            if e.kind not in ("grant", "queued"):
                self.get_logger().warning(f"{e.kind} {e.drone} (pad {e.pad}): {e.reason}")

    def on_request(self, msg) -> None:
        now = self.now()
        try:
            m = parse_request(msg)
            if self.rounds is not None:
                if m.step < 0:
                    raise ValueError(f"{m.verb} from {m.drone} has no step (this charger grants in lockstep rounds)")
                self.emit(self.rounds.report(m.verb, m.drone, m.step, m.mean, m.var, now))
                return
            if m.verb == "none":
                pass
            elif m.verb == "request":
                self.allocator.request(m.drone, m.mean, m.var, now)
            elif m.verb == "alive":
                if not self.allocator.alive(m.drone, m.mean, m.var, now):
                    self.emit_one(m.drone, "dropped", "not waiting and holding no pad: request again")
                    return
            else:
                self.allocator.release(m.drone)
        except ValueError as exc:
            self.grants.publish(event_msg("rejected", msg.hardware_id, -1, str(exc)))
            self.get_logger().warning(f"rejected a message: {exc}")
            return
        self.emit(self.allocator.tick(now))

    def emit_one(self, drone: str, kind: str, reason: str) -> None:
        self.emit([Event(kind, drone, -1, reason)])

    def on_service(self, pad: int, request, response):
        # lockstep: a pad back in service is granted at the next round, like any freed pad
        events = self.allocator.set_in_service(pad, request.data, self.now(), grant=self.rounds is None)
        self.emit(events)
        response.success = True
        response.message = f"pad {pad} {'in' if request.data else 'out of'} service"
        self.publish_status()
        return response

    def on_tick(self) -> None:
        now = self.now()
        self.emit(self.rounds.expire(now) if self.rounds is not None else self.allocator.tick(now))

    def publish_status(self) -> None:
        a = self.allocator
        pads = [(a.holder(k), a.in_service(k)) for k in range(a.pads)]
        self.status.publish(status_msg(self.get_clock().now().to_msg(), pads, a.queue))


def main(argv: list[str] | None = None) -> int:
    return run_node(ChargerNode, "charger_node", argv, PARAMETERS, __doc__)


if __name__ == "__main__":
    sys.exit(main())
