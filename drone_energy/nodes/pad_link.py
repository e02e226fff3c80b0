"""belief_node's pad client over ROS (`pad_client: true`): the charger protocol around
`pads.onboard.PadController` (the logic, ROS-free); messages in msg_adapters/pads.py.

Two ways to meet charger_node: `rounds` (lockstep, `pad_rounds: true`, a charger with
`drones: N`) waits for each step's round answer, as below; real time (`pad_rounds: false`,
a charger with `drones: 0`) never waits: a queued drone sends its request every step and
a grant applies from the next step; the charger counts as unreachable when its
`/pads/status` (1 Hz) has been silent for `pad_timeout` s, and a queued drone then lands.

Lockstep, per step: the controller's `begin` says what to tell charger_node (`request`, `alive`,
`none`, tagged with the step); a queued drone's decision waits for the round's answer
(`grant` or `queued`), re-sending its request every `RESEND` s (an answer lost before
the subscriptions matched is sent again by the charger), and after `pad_timeout` s
without one takes the documented fallback: it lands on its waiting spot
(`finish(land=True)`). From then on the charger counts as unreachable: a queued drone
still sends its request every step but lands at once, until an answer from the charger
arrives again (a grant that comes too late is given back, and the next step waits for
the answer again). A drone flying or on a pad decides at once; its `none` / `alive` is kept
until the charger's subscription has matched (a message published before the match is lost,
and the round would wait for it until the charger's `round_timeout`). A `release` follows
a take-off or a declined grant; a grant that comes after the fallback is given back;
a `revoke` (lease expired, pad out of service) puts the drone back in the queue.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

from drone_energy.onboard import Decision
from drone_energy.pads.client import FLY, GROUND_STEP, HOVER_STEP, PAD, WAIT
from drone_energy.pads.onboard import PadController
from msg_adapters.pads import GRANT_TOPIC, PAD_QOS, REQUEST_TOPIC, STATUS_TOPIC, parse_event, request_msg

#: Seconds between repeats of an unanswered request (the first one may precede the match), and between the
#: heartbeats (`alive`, tagged with the last step decided) of a drone on a pad or in the queue between steps:
#: a lockstep step may last long (the sim waits for a slow or dead drone), leases and requests must not expire.
RESEND = 0.5


class PadLink:
    def __init__(self, node, controller: PadController, timeout: float, publish: Callable[[Decision], None],
                 clock, rounds: bool = True) -> None:
        self.node, self.ctl, self.timeout, self.publish, self.rounds = node, controller, timeout, publish, rounds
        ns = node.get_namespace()
        self.drone = ns if ns != "/" else node.get_fully_qualified_name()
        self.pub = node.create_publisher(DiagnosticStatus, REQUEST_TOPIC, PAD_QOS)
        node.create_subscription(DiagnosticStatus, GRANT_TOPIC, self.on_event, PAD_QOS)
        node.create_subscription(DiagnosticArray, STATUS_TOPIC, self.on_status, 10)
        self.status_at = time.monotonic()  # the charger's last status (a grace period from start-up)
        node.create_timer(0.05, self.on_timer, clock=clock)
        self.pending_since: float | None = None  # monotonic time the open step began waiting
        self.sent_at = 0.0
        self.unreachable = False  # no answer within pad_timeout: land at once until the charger answers again
        self.granted_step = -1  # lockstep: the round whose grant we used (a repeated answer of it is no new grant)
        self.unsent: list[DiagnosticStatus] = []  # lockstep: round messages waiting for the charger's match
        self.counts = {"grants": 0, "queued_steps": 0, "fallbacks": 0, "revokes": 0, "returned_grants": 0}

    @property
    def busy(self) -> bool:
        """A step waits for the charger's answer."""
        return self.ctl.open

    def _send(self, verb: str, step: int) -> None:
        c = self.ctl.c
        mean, var = (float(c.mean[0]), float(c.var[0])) if c.b is not None else (math.nan, math.nan)
        self.pub.publish(request_msg(verb, self.drone, mean, var, step))
        self.sent_at = time.monotonic()

    def _send_round(self, verb: str, step: int) -> None:
        # A drone flying never repeats its `none` (nor its `alive` within the step): published before the
        # charger's subscription matched (the runner's graph wait sees both endpoints, not this match), it is
        # lost, the round waits for it until round_timeout and every queued drone lands after pad_timeout
        # (test_a_dead_charger_lands_the_queued_drones: all landed from step 4). Kept and sent once matched.
        if self.rounds and (self.unsent or self.pub.get_subscription_count() == 0):
            if not self.unsent:
                self.node.get_logger().info(f"step {step}: charger_node not matched yet: its {verb} waits for it")
            c = self.ctl.c
            self.unsent.append(request_msg(verb, self.drone, float(c.mean[0]), float(c.var[0]), step))
            self._flush()
        else:
            self._send(verb, step)

    def _flush(self) -> None:
        """Send the round messages kept for the charger's match, in order, once it has matched."""
        if self.unsent and self.pub.get_subscription_count() > 0:
            for msg in self.unsent:
                self.pub.publish(msg)
            self.unsent.clear()
            self.sent_at = time.monotonic()

    def step(self, reading: float | None, failsafe: bool = False) -> Decision | None:
        """Take the next step; the decision, or None when it waits for the charger (published later)."""
        step = self.ctl.step
        verb = self.ctl.begin(reading, failsafe)
        if verb != "request":
            self._send_round(verb, step)
            return self._finish(False)
        if not self.rounds:  # real time: a grant that came since the last step, else queued (or landed)
            self._send(verb, step)
            if self.ctl.take_grant():
                return self._finish(True)
            silent = time.monotonic() - self.status_at > self.timeout
            if silent and not self.ctl.c.landed[0]:
                self.node.get_logger().warning(f"step {step}: no pads/status from charger_node for pad_timeout "
                                               f"{self.timeout:g} s: landing on the waiting spot (still asking)")
            return self._fallback() if silent else self._finish(False)
        if self.unreachable:
            self._send(verb, step)
            return self._fallback()
        self.pending_since = time.monotonic()
        if self.pub.get_subscription_count() > 0:
            self._send(verb, step)
        else:
            self.sent_at = 0.0  # sent by on_timer once the charger is matched
        return None

    def _finish(self, granted: bool, land: bool = False) -> Decision:
        d = self.ctl.finish(granted, land)
        self.pending_since = None
        if granted:
            self.counts["grants"] += 1
        elif d.kind in (HOVER_STEP, GROUND_STEP):
            self.counts["queued_steps"] += 1
        if d.release:
            self._send("release", d.step)
        return d

    def on_event(self, msg: DiagnosticStatus) -> None:
        try:
            e = parse_event(msg)
        except ValueError as exc:
            self.node.get_logger().warning(f"pads/grant: {exc}")
            return
        if e.drone != self.drone:
            return
        if e.kind in ("grant", "queued") and self.unreachable:
            self.unreachable = False
            self.node.get_logger().info("charger_node answers again: waiting for its grants")
        if e.kind == "grant" and not self.rounds:
            if self.ctl.hold_grant():
                return  # used by the next step
            self.counts["returned_grants"] += 1
            self.pub.publish(request_msg("release", self.drone, step=max(e.step, 0)))
        elif e.kind in ("grant", "queued") and self.busy and e.step == self.ctl.step:
            if e.kind == "grant":
                self.granted_step = e.step
            self.publish(self._finish(e.kind == "grant"))
        elif e.kind == "grant" and e.step == self.granted_step:
            pass  # the charger answered a repeat of our request again: the pad is already ours (or released)
        elif e.kind == "grant" and not (self.busy and e.step == self.ctl.step) and self.ctl.mode != PAD:
            # a grant for a step we already decided without it (the fallback): give the pad back
            self.counts["returned_grants"] += 1
            self.pub.publish(request_msg("release", self.drone, step=max(e.step, 0)))
        elif e.kind == "revoke":
            if self.ctl.revoke():
                self.counts["revokes"] += 1
                self.node.get_logger().warning(f"pad {e.pad} revoked ({e.reason}): queued again")
        elif e.kind == "rejected":
            self.node.get_logger().error(f"charger_node rejected our message: {e.reason}")

    def on_status(self, msg) -> None:
        self.status_at = time.monotonic()

    def on_timer(self) -> None:
        self._flush()
        now = time.monotonic()
        if self.pending_since is None or not self.busy:
            if self.ctl.mode != FLY and self.ctl.step > 0 and now - self.sent_at > RESEND:
                # real time, queued: `request` again (it refreshes, or re-queues a request the charger lost
                # or dropped); in rounds a repeated request asks for the round's answer again: `alive` there
                queued = self.ctl.mode == WAIT and not self.rounds
                self._send("request" if queued else "alive", self.ctl.step - 1)
            return
        if now - self.pending_since > self.timeout:
            self.unreachable = True
            self.node.get_logger().warning(
                f"step {self.ctl.step}: no answer from charger_node within pad_timeout {self.timeout:g} s: "
                "landing on the waiting spot (still asking for a pad)")
            self.publish(self._fallback())
        elif now - self.sent_at > RESEND and self.pub.get_subscription_count() > 0:
            self._send("request", self.ctl.step)

    def _fallback(self) -> Decision:
        self.counts["fallbacks"] += 1
        return self._finish(False, land=True)

    def reset(self) -> None:
        """A new mission: give back a pad we hold or our place in the queue."""
        if self.ctl.mode != FLY:
            self.pub.publish(request_msg("release", self.drone, step=max(self.ctl.step - 1, 0)))
        self.pending_since = None
        self.unreachable = False
        self.granted_step = -1
        self.unsent.clear()  # the old mission's rounds
