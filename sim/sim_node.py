"""sim_node: N drones' true batteries over ROS 2, for missions against belief_nodes.

The true dynamics, costs and random draws are the core's: drone i is episode i
of `evaluate.draw(params, drones, seed)`, stepped by an `evaluate.Plant`. Each
step the sim publishes every drone's noisy BatteryState (the gauge of
msg_adapters.battery: percentage as float32 and a consistent OCV voltage),
stamped start + t * step_period, and applies the charge each drone's
belief_node decided for that step (the `charge` field of its `belief` message,
matched to the step by the `step` field, so a late command is never applied to
the wrong step).

* lockstep: step t+1 is published as soon as every drone's decision for step t
  has arrived; readings are re-sent to silent drones once no decision has
  arrived for `resend_after` s (then after twice as long each time within the
  step, up to 4 x resend_after: 1,000 drones' readings re-sent every 0.5 s
  while their decisions were still coming in flooded a loaded machine),
  and after `step_timeout` s the stragglers are reported and charge nothing
  (after `silent_timeout` s instead when every drone still missing was a
  straggler in the step before too: a drone out of radio range does not stall
  the swarm for step_timeout s every step).
* free: one step every 1/rate s; a decision that has not arrived by then
  counts as a straggler (charge 0).

At the end it prints each drone's discounted cost (and writes `result_file`, with the
mission's timeline: when each step's readings went out and when the step closed, on
CLOCK_MONOTONIC, which the swarm runner compares with the times it injected faults at).
"""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

import numpy as np
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.node import Node
from sensor_msgs.msg import BatteryState
from std_msgs.msg import Empty, Float64MultiArray
from std_srvs.srv import Trigger

from drone_energy.config import load_file
from drone_energy.evaluate import Plant, draw
from drone_energy.nodes.recipe import (
    Param,
    at_least,
    declare_parameters,
    non_negative,
    one_of,
    positive,
    run_node,
    show_readonly,
)
from drone_energy.pads.client import FLY_STEP, STEP_KINDS, PadMission, PadStep
from drone_energy.pads.params import load_pads
from msg_adapters.battery import (
    DEFAULT_CELLS,
    DEFAULT_OCV_CELL_VOLTAGE,
    DEFAULT_OCV_PERCENT,
    OcvCurve,
    fill_battery_state,
    fraction_to_percent,
    gauge_fraction,
    update_battery_state,
)
from msg_adapters.qos import SIM_BATTERY_QOS, START_QOS, TRUTH_QOS
from msg_adapters.runtime import parse_belief, true_level_msg

#: Seconds before an unanswered reset_mission request is asked again (a lost service answer; `_resend_resets`).
RESET_RESEND_S = 2.0

PARAMETERS: tuple[Param, ...] = (
    Param("drones", 3, "number of drones; drone i lives in namespace <namespace_prefix><i>", at_least(1)),
    Param("namespace_prefix", "/drone_", "namespace prefix of the drones"),
    Param("seed", 0, "seed of evaluate.draw; drone i is its episode i", non_negative),
    Param("config", "", "YAML file with a model: section (empty: the embedded defaults)"),
    Param("steps", 0, "mission length in steps (0: the model horizon T)", non_negative),
    Param("mode", "lockstep", "lockstep (advance when every drone has decided) or free (one step every 1/rate s)",
          one_of("lockstep", "free")),
    Param("rate", 10.0, "steps per second in free mode", positive),
    Param("step_period", 1.0, "seconds of header.stamp between steps (the belief_nodes' step_period)", positive),
    Param("start_stamp", -1.0, "stamp (s) of step 0; negative: the system time when the mission starts"),
    Param("step_timeout", 5.0, "lockstep: seconds to wait for a step's decisions before reporting stragglers", positive),
    Param("silent_timeout", 0.0, "lockstep: when every drone still missing gave no decision for the previous step "
          "either, wait only this many seconds (0: step_timeout)", non_negative),
    Param("resend_after", 0.5, "lockstep: re-send a step's reading to the silent drones once no decision has arrived "
          "for this many seconds (0: never); then after twice as long each time, up to 4 x this",
          non_negative),
    Param("wait_for_nodes", 60.0, "seconds to wait for every belief_node (topics matched, reset service up)", positive),
    Param("reset_nodes", True, "call each drone's reset_mission service before step 0 and after the last step (its "
          "watchdog then stops)"),
    Param("extra_subscribers", 0, "subscribers besides the belief_node (a recorder, a monitor) that every drone's "
          "battery_state and true_level must have matched before step 0", non_negative),
    Param("extra_battery_subscribers", -1, "the same for battery_state alone (-1: extra_subscribers)", at_least(-1)),
    Param("start_topic", "", "if set, step 0 also waits for a message (std_msgs/Empty) on this topic: a runner that "
          "starts the sim beside the drones says when they are all heard (the swarm runner's monitor)"),
    Param("result_file", "", "write the mission result as JSON here (empty: print only)"),
    Param("ack_timeout", 3.0, "at the end, seconds to wait until every reliable subscriber (a recorder) has "
          "acknowledged the last true_level and battery_state (exiting drops unacknowledged samples)", non_negative),
    Param("ocv_cells", DEFAULT_CELLS, "cells in series of the simulated pack (voltage field)", at_least(1)),
    Param("ocv_percent", list(DEFAULT_OCV_PERCENT), "open-circuit-voltage curve: charge points (%)"),
    Param("ocv_cell_voltage", list(DEFAULT_OCV_CELL_VOLTAGE), "open-circuit-voltage curve: volts per cell"),
    Param("pads", False, "shared pads: batteries follow each drone's pad_mode (on a pad +r per step, no consumption; "
          "queued: hover or none)"),
)


class SimNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__("sim_node", **kwargs)
        p = declare_parameters(self, PARAMETERS)
        self.params, _ = load_file(p["config"])
        show_readonly(self, "model", self.params.to_dict(), "model parameter (from `config`; read-only)")
        self.n = p["drones"]
        steps = p["steps"] or self.params.horizon
        self.seed = p["seed"]
        draws = draw(self.params, self.n, self.seed, steps=steps)
        # pads: the drones' belief messages say what each does (pad_mode, bought); the pad semantics are the
        # offline simulator's (pads.client.PadPlant)
        self.pads = p["pads"]
        self.plant = PadMission(self.params, load_pads(p["config"]), draws) if self.pads else Plant(self.params, draws)
        self.kinds = np.zeros(self.n, dtype=np.int8)
        self.bought = np.zeros(self.n)
        self.mode = p["mode"]
        self.ocv = OcvCurve(p["ocv_cells"], tuple(p["ocv_percent"]), tuple(p["ocv_cell_voltage"]))
        self.period_ns = int(round(p["step_period"] * 1e9))
        self.start_stamp = p["start_stamp"]
        self.step_timeout = p["step_timeout"]
        self.silent_timeout = p["silent_timeout"]
        self.silent = np.zeros(self.n, dtype=bool)  # no decision for the previous step
        self.resend_after = p["resend_after"]
        self.result_file = p["result_file"]
        self.ack_timeout = p["ack_timeout"]
        prefix = p["namespace_prefix"]
        self.names = [f"{prefix}{i}" for i in range(self.n)]

        self.battery_pubs = [self.create_publisher(BatteryState, f"{ns}/battery_state", SIM_BATTERY_QOS) for ns in self.names]
        self.truth_pubs = [self.create_publisher(Float64MultiArray, f"{ns}/true_level", TRUTH_QOS) for ns in self.names]
        self.belief_subs = [
            self.create_subscription(Float64MultiArray, f"{ns}/belief", lambda m, i=i: self.on_belief(i, m), 50)
            for i, ns in enumerate(self.names)
        ]
        self.reset_clients = [self.create_client(Trigger, f"{ns}/reset_mission") for ns in self.names]
        self.reset_nodes = p["reset_nodes"]
        self.extra_subscribers = p["extra_subscribers"]
        extra_battery = p["extra_battery_subscribers"]
        self.battery_readers = 1 + (self.extra_subscribers if extra_battery < 0 else extra_battery)
        self.pending = list(range(self.n))  # drones not matched yet (_not_ready)
        self.go = not p["start_topic"]
        if p["start_topic"]:
            self.create_subscription(Empty, p["start_topic"], self.on_go, START_QOS)

        self.straggler_steps: list[list[int]] = [[] for _ in range(self.n)]
        # The plant's timeline (CLOCK_MONOTONIC, system-wide: the runner compares it with the times it injected
        # faults at): when each step's readings went out (before the first, after the last) and when it closed.
        self.opened: list[float] = []
        self.published: list[float] = []
        self.closed: list[float] = []
        self.late = np.zeros(self.n, dtype=np.int64)
        self.resent = 0  # readings re-sent to drones silent for resend_after s
        self.resent_steps = 0  # steps that needed a re-send
        self.charges = np.full(self.n, np.nan)
        self.messages: list[BatteryState] = []
        self.readings = np.zeros(self.n)
        self.state = "waiting"
        self.deadline = time.monotonic() + p["wait_for_nodes"]
        self.reset_sent_at = 0.0
        self.reset_resent = 0  # reset_mission requests asked again (their answer had not come in RESET_RESEND_S)
        self.reset_futures: list = []
        self.done = False
        self.exit_code = 0
        self.result: dict | None = None
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.steady = steady
        self.rate = p["rate"]
        self.create_timer(0.02, self.on_tick, clock=steady)
        self.get_logger().info(f"{self.n} drones, seed {self.seed}, {steps} steps, {self.mode}; waiting for belief_nodes")

    # ------------------------------------------------------------ start-up

    def on_go(self, msg: Empty) -> None:
        if not self.go:
            self.go = True
            self.get_logger().info("start message received")

    def _ready(self, i: int) -> bool:
        return (self.battery_pubs[i].get_subscription_count() >= self.battery_readers
                and self.truth_pubs[i].get_subscription_count() >= self.extra_subscribers
                and self.belief_subs[i].get_publisher_count() >= 1
                and (not self.reset_nodes or self.reset_clients[i].service_is_ready()))

    def _not_ready(self) -> list[str]:
        """The drones not matched yet. Only those still pending are checked again (a tick every 20 ms
        over 1,000 drones' four counts cost more than the mission): a drone once matched stays so
        during start-up, and one that does not shows as a straggler."""
        self.pending = [i for i in self.pending if not self._ready(i)]
        return [self.names[i] for i in self.pending]

    def _report_waiting(self) -> None:
        """Every 10 s of start-up: what is still missing (a start-up that hangs says why)."""
        if self.state == "resetting":
            pending = [ns for ns, f in zip(self.names, self.reset_futures, strict=True) if not f.done()]
            self.get_logger().info(f"waiting for reset_mission answers from {len(pending)}: {', '.join(pending[:5])}")
            return
        missing = self._not_ready()
        if not self.go:
            self.get_logger().info(f"waiting for the start message; {len(missing)} drones not matched yet")
        elif missing:
            i = self.names.index(missing[0])
            self.get_logger().info(
                f"waiting for {len(missing)} drones, e.g. {missing[0]}: battery_state subscribers "
                f"{self.battery_pubs[i].get_subscription_count()}/{self.battery_readers}, true_level subscribers "
                f"{self.truth_pubs[i].get_subscription_count()}/{self.extra_subscribers}, belief publishers "
                f"{self.belief_subs[i].get_publisher_count()}/1, reset service "
                f"{'ready' if self.reset_clients[i].service_is_ready() else 'not ready'}")

    def _resend_resets(self, now: float) -> None:
        """Ask again the drones whose reset_mission answer has not come. A service answer can be lost: the
        server's reply writer may not have matched the client's reply reader yet (seen over a discovery server:
        "failed to send response (timeout)" in the drone's log, and the sim waited for good). A second reset
        before step 0 is harmless: the node is at step 0 either way."""
        for i, f in enumerate(self.reset_futures):
            if not f.done():
                self.reset_clients[i].remove_pending_request(f)
                self.reset_futures[i] = self.reset_clients[i].call_async(Trigger.Request())
                self.reset_resent += 1
        self.reset_sent_at = now

    def on_tick(self) -> None:
        now = time.monotonic()
        if self.state in ("waiting", "resetting") and now - getattr(self, "_told", 0.0) > 10.0:
            self._told = now
            self._report_waiting()
        if self.state == "waiting":
            missing = self._not_ready()
            if not missing and self.go:
                if self.reset_nodes:
                    self.reset_futures = [c.call_async(Trigger.Request()) for c in self.reset_clients]
                    self.reset_sent_at = now
                    self.state = "resetting"
                else:
                    self._start()
            elif now > self.deadline:
                self.get_logger().error(f"belief_nodes not found: {', '.join(missing)}")
                self.exit_code = 1
                self.done = True
        elif self.state == "resetting":
            if all(f.done() for f in self.reset_futures):
                failed = [ns for ns, f in zip(self.names, self.reset_futures, strict=True)
                          if f.result() is None or not f.result().success]
                if failed:
                    self.get_logger().error(f"reset_mission failed on {', '.join(failed)}")
                    self.exit_code = 1
                    self.done = True
                else:
                    self._start()
            elif now > self.deadline:
                self.get_logger().error("reset_mission calls timed out")
                self.exit_code = 1
                self.done = True
            elif now - self.reset_sent_at > RESET_RESEND_S:
                self._resend_resets(now)
        elif self.state == "ending":
            if all(f.done() for f in self.end_futures) or now > self.end_deadline:
                self._finish()
        elif self.state == "running" and self.mode == "lockstep":
            waited = now - self.published_at
            missing = np.flatnonzero(np.isnan(self.charges))
            limit = self.step_timeout
            if self.silent_timeout > 0 and missing.size and self.silent[missing].all():
                limit = min(limit, self.silent_timeout)
            if waited > limit:
                self._advance()
            elif self.resend_after > 0 and now - max(self.resent_at, self.decided_at) > self.resend_wait:
                for i in missing:
                    self.battery_pubs[i].publish(self.messages[i])
                self.resent_at = now
                self.resend_wait = min(2 * self.resend_wait, 4 * self.resend_after)
                self.resent += len(missing)
                self.resent_steps += 1
                self.get_logger().info(f"step {self.plant.t}: {len(missing)} decisions missing after {waited:.2f} s; "
                                       f"reading re-sent, e.g. to {self.names[missing[0]]}",
                                       throttle_duration_sec=10.0)

    def _start(self) -> None:
        start = self.start_stamp if self.start_stamp >= 0 else time.time()
        self.start_ns = int(round(start * 1e9))
        self.state = "running"
        self.get_logger().info("mission started")
        self._publish_step()
        if self.mode == "free":  # started here, so that step 0 gets a full period too
            self.create_timer(1.0 / self.rate, self.on_rate, clock=self.steady)

    # ------------------------------------------------------------ steps

    def _publish_step(self) -> None:
        t = self.plant.t
        self.opened.append(time.monotonic())
        y = self.plant.reading()
        fraction = gauge_fraction(y)
        voltage = self.ocv.to_voltage(fraction_to_percent(fraction)).astype(np.float32)
        stamp = self.start_ns + t * self.period_ns
        self.readings = fraction_to_percent(fraction)
        self.charges = np.full(self.n, np.nan)
        self.kinds = np.full(self.n, FLY_STEP, dtype=np.int8)
        self.bought = np.zeros(self.n)
        if not self.messages:  # one message per drone, filled once, updated each step (a resend sends it again)
            for i in range(self.n):
                msg = BatteryState()
                fill_battery_state(msg, stamp, fraction[i], voltage[i], frame_id=self.names[i].strip("/"))
                self.messages.append(msg)
        for msg, f, v in zip(self.messages, fraction.tolist(), voltage.tolist(), strict=True):
            update_battery_state(msg, stamp, f, v)
        for pub, msg in zip(self.battery_pubs, self.messages, strict=True):
            pub.publish(msg)
        # After the loop: publishing 1,000 readings takes a while, and the re-send clock must not run meanwhile.
        self.published_at = self.resent_at = self.decided_at = time.monotonic()
        self.published.append(self.published_at)
        self.resend_wait = self.resend_after

    def on_belief(self, i: int, msg: Float64MultiArray) -> None:
        if self.state != "running":
            return
        try:
            b = parse_belief(msg)
        except ValueError as exc:
            self.get_logger().warning(f"{self.names[i]}/belief: {exc}")
            return
        step = int(b["step"])
        if step < self.plant.t or not math.isnan(self.charges[i]):
            self.late[i] += 1  # a decision for a step already applied: never re-attributed
            return
        if step > self.plant.t:
            self.get_logger().warning(f"{self.names[i]} decided step {step} before the sim published it")
            return
        charge = float(b["charge"])
        self.charges[i] = charge if math.isfinite(charge) and charge >= 0 else 0.0
        self.decided_at = time.monotonic()
        if self.pads:
            kind, bought = b.get("pad_mode", math.nan), b.get("bought", math.nan)
            if not (math.isfinite(kind) and int(kind) == kind and 0 <= kind < len(STEP_KINDS)):
                self.get_logger().warning(f"{self.names[i]}: step {step} has no pad_mode (is it a pad client?): "
                                          "taken as flying")
                kind = FLY_STEP
            self.kinds[i] = int(kind)
            self.bought[i] = bought if math.isfinite(bought) and bought > 0 else 0.0
        if self.mode == "lockstep" and not np.isnan(self.charges).any():
            self._advance()

    def on_rate(self) -> None:
        if self.state == "running":
            self._advance()

    def _advance(self) -> None:
        t = self.plant.t
        self.closed.append(time.monotonic())
        missing = np.isnan(self.charges)
        if missing.any():
            for i in np.flatnonzero(missing):
                self.straggler_steps[i].append(t)
            names = ", ".join(self.names[i] for i in np.flatnonzero(missing))
            self.get_logger().warning(f"step {t}: no decision from {names}; they charge 0 this step")
        self.silent = missing
        a = np.where(missing, 0.0, self.charges)
        level = self.plant.x.copy()
        if self.pads:  # a missing decision flies and charges nothing
            cost, _ = self.plant.apply_step(PadStep(a, np.where(missing, FLY_STEP, self.kinds).astype(np.int8),
                                                    np.where(missing, 0.0, self.bought)))
        else:
            cost, _ = self.plant.apply(a)
        for i, pub in enumerate(self.truth_pubs):
            pub.publish(true_level_msg(t, level[i], self.readings[i], cost[i]))
        if self.plant.done:
            self._end()
        else:
            self._publish_step()

    def _end(self) -> None:
        """The last step is applied: reset the belief_nodes (so their watchdogs do not go on predict-only
        after the last reading), wait for the answers (at most ack_timeout s, on_tick), then finish."""
        self.state = "ending"
        ready = [c for c in self.reset_clients if c.service_is_ready()] if self.reset_nodes else []
        self.end_futures = [c.call_async(Trigger.Request()) for c in ready]
        self.end_deadline = time.monotonic() + self.ack_timeout
        if not self.end_futures:
            self._finish()

    def _unacked_after_waiting(self) -> list[str]:
        """Block until every reliable reader has acknowledged our samples; the topics still unacknowledged."""
        deadline = time.monotonic() + self.ack_timeout
        late = []
        for pub in [*self.truth_pubs, *self.battery_pubs]:
            left = max(0.0, deadline - time.monotonic())
            if not pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9))):
                late.append(pub.topic_name)
        return late

    def _finish(self) -> None:
        late = self._unacked_after_waiting()
        if late:
            self.get_logger().warn(f"{len(late)} topics not acknowledged after {self.ack_timeout} s, e.g. {late[0]}: "
                                   "a subscriber may miss the last messages")
        p = self.plant
        drones = [
            {"drone": ns, "discounted_cost": float(p.discounted[i]), "undiscounted_cost": float(p.undiscounted[i]),
             "failures": int(p.failures[i]), "critical_events": int(p.critical[i]), "recharges": int(p.recharges[i]),
             "stragglers": len(self.straggler_steps[i]), "straggler_steps": self.straggler_steps[i],
             "late_decisions": int(self.late[i])}
            for i, ns in enumerate(self.names)
        ]
        if self.pads:
            for i, row in enumerate(drones):
                row.update(wait_steps=int(p.wait_steps[i]), pad_steps=int(p.pad_steps[i]))
        self.result = {"seed": self.seed, "drones": self.n, "steps": p.steps, "mode": self.mode,
                       "model_hash": self.params.hash(), "mean_discounted_cost": float(p.discounted.mean()),
                       "resent_readings": self.resent, "reset_requests_resent": self.reset_resent,
                       "resent_steps": self.resent_steps,
                       "step_period": self.period_ns / 1e9, "step_opened": self.opened,
                       "step_published": self.published, "step_closed": self.closed, "per_drone": drones}
        lines = [f"mission done: {self.n} drones, {p.steps} steps, seed {self.seed}",
                 f"{'drone':<10} {'disc. cost':>12} {'failures':>9} {'critical':>9} {'recharges':>10} {'stragglers':>11}"]
        for d in drones:
            lines.append(f"{d['drone']:<10} {d['discounted_cost']:>12.6f} {d['failures']:>9} {d['critical_events']:>9} "
                         f"{d['recharges']:>10} {d['stragglers']:>11}")
        print("\n".join(lines), flush=True)
        # the timeline (three numbers per step) only in result_file
        print("sim_node result: " + json.dumps({k: v for k, v in self.result.items() if not k.startswith("step_")}),
              flush=True)
        if self.result_file:
            path = Path(self.result_file)
            tmp = path.with_suffix(path.suffix + ".tmp")
            tmp.write_text(json.dumps(self.result, indent=1))
            tmp.replace(path)
        self.state = "done"
        self.done = True

    def on_interrupt(self) -> None:
        if not self.done:
            print(f"sim_node: interrupted at step {self.plant.t}", file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    # The events executor: one node, but 4 entities per drone in its wait set (recipe.run_node).
    return run_node(SimNode, "sim_node", argv, PARAMETERS, __doc__, events=True)


if __name__ == "__main__":
    sys.exit(main())
