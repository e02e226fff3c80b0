"""belief_node: one drone's Kalman belief and recharge policy over ROS 2.

A thin shell: BatteryState -> msg_adapters.battery (percent or reject) ->
onboard.DroneController (belief + policy) -> recharge_cmd, belief,
/diagnostics. Topics, parameters and the step rules are in README
"ROS 2 runtime".
"""

from __future__ import annotations

import sys

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import QoSProfile, qos_profile_sensor_data
from sensor_msgs.msg import BatteryState
from std_msgs.msg import Float32, Float64MultiArray
from std_srvs.srv import Trigger

from drone_energy.config import load_file
from drone_energy.nodes.recipe import (
    Param,
    at_least,
    declare_parameters,
    either,
    equal_to,
    non_negative,
    one_of,
    positive,
    run_node,
    show_readonly,
)
from drone_energy.onboard import Decision, DroneController
from drone_energy.policies import policy_from_spec
from msg_adapters.battery import (
    DEFAULT_CELLS,
    DEFAULT_OCV_CELL_VOLTAGE,
    DEFAULT_OCV_PERCENT,
    REJECT_REASONS,
    OcvCurve,
    StepClock,
    read_battery_state,
)
from msg_adapters.runtime import belief_msg, diagnostic_status

#: Every parameter, typed by its default; config/belief_node.yaml mirrors it. `dynamic` ones accept `ros2 param set`.
PARAMETERS: tuple[Param, ...] = (
    Param("config", "", "YAML file with model: and solver: sections (empty: the embedded defaults)"),
    Param("policy", "dp", "policy spec: dp (solved at start-up), a table JSON file, static:LOW,HIGH, failsafe:PCT, "
          "actor:DIR; a new value is loaded at run time and used from the next step", dynamic=True),
    Param("step_period", 1.0, "seconds of header.stamp per model step; step = round((stamp - start) / step_period)",
          positive),
    Param("mission_start", -1.0, "stamp (s) of step 0; negative: the stamp of the first reading after start or reset"),
    Param("miss_after", 1.5, "a step with no reading by start + (step + miss_after) * step_period is taken predict-only "
          "(0: only when a later reading arrives)", either(equal_to(0.0), at_least(0.5), message="must be 0 or >= 0.5")),
    Param("silence_steps", 5, "consecutive predict-only steps that trigger the silence failsafe (charge to full)",
          at_least(1), dynamic=True),
    Param("max_age", 0.0, "readings older than this many seconds on arrival are rejected as stale (0: no check)",
          non_negative),
    Param("max_gap_steps", 1000, "a reading more than this many steps ahead is rejected (out_of_range stamp)",
          at_least(1)),
    Param("battery_qos", "sensor_data", "QoS of the battery_state subscription: sensor_data (best effort) or default "
          "(reliable)", one_of("sensor_data", "default")),
    Param("qos_depth", 10, "history depth of the battery_state subscription", at_least(1)),
    Param("ocv_cells", DEFAULT_CELLS, "cells in series, for the voltage fallback", at_least(1)),
    Param("ocv_percent", list(DEFAULT_OCV_PERCENT), "open-circuit-voltage curve: charge points (%), increasing"),
    Param("ocv_cell_voltage", list(DEFAULT_OCV_CELL_VOLTAGE), "open-circuit-voltage curve: volts per cell at ocv_percent"),
    Param("ocv_margin", 0.1, "volts per cell beyond the curve's ends still accepted (clamped to 0 or 100 %)",
          non_negative),
    Param("diagnostics_period", 1.0, "seconds between /diagnostics messages", at_least(0.05), dynamic=True),
)


class BeliefNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__("belief_node", **kwargs)
        p = declare_parameters(self, PARAMETERS, on_change=self.on_parameters)
        params, self.solver_options = load_file(p["config"])
        show_readonly(self, "model", params.to_dict(), "model parameter (from `config`; read-only)")
        self.policy = policy_from_spec(p["policy"], params, self.solver_options)
        self.controller = DroneController(params, self.policy, silence_steps=p["silence_steps"], keep=False)
        self.ocv = OcvCurve(p["ocv_cells"], tuple(p["ocv_percent"]), tuple(p["ocv_cell_voltage"]), p["ocv_margin"])
        period = p["step_period"]
        start = p["mission_start"]
        self.steps = StepClock(int(round(period * 1e9)), int(round(start * 1e9)) if start >= 0 else None,
                               max_gap=p["max_gap_steps"])
        self.miss_after = p["miss_after"]
        self.max_age_ns = int(round(p["max_age"] * 1e9))
        self._reset_counters()

        qos_name = p["battery_qos"]
        if qos_name == "sensor_data":
            qos = QoSProfile(depth=p["qos_depth"], reliability=qos_profile_sensor_data.reliability,
                             durability=qos_profile_sensor_data.durability, history=qos_profile_sensor_data.history)
        else:
            qos = QoSProfile(depth=p["qos_depth"])
        self.cmd_pub = self.create_publisher(Float32, "recharge_cmd", 10)
        self.belief_pub = self.create_publisher(Float64MultiArray, "belief", 50)
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_subscription(BatteryState, "battery_state", self.on_battery, qos)
        self.create_service(Trigger, "reset_mission", self.on_reset)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.steady = steady
        # One-shot style: armed to the current step's deadline after every decision, so the executor does
        # not wake up between readings (a polling watchdog put its wake-ups into the reading-to-command tail).
        self.watchdog = self.create_timer(period, self.on_watchdog, clock=steady)
        self.watchdog.cancel()
        # Never re-armed sooner than the old polling period: steps long past (e.g. virtual stamps with
        # miss_after > 0) are caught up max_gap_steps per wake-up at that pace, not in a busy loop.
        self.watchdog_min_wait_ns = int(round(min(0.05, period / 4) * 1e9))
        self.diag_timer = self.create_timer(p["diagnostics_period"], self.publish_diagnostics, clock=steady)
        self._arm_watchdog(self.get_clock().now().nanoseconds)  # a fixed mission_start has deadlines already
        self.get_logger().info(
            f"policy {self.policy.name}, step_period {period} s, battery_qos {qos_name}; waiting for battery_state"
        )

    def on_parameters(self, changed: dict[str, object]) -> None:
        """The run-time changeable parameters (PARAMETERS with dynamic=True); raising refuses the change."""
        if "policy" in changed:
            policy = policy_from_spec(str(changed["policy"]), self.controller.params, self.solver_options)
            self.policy = policy
            self.controller.set_policy(policy)
        if "silence_steps" in changed:
            self.controller.silence_steps = int(changed["silence_steps"])
        if "diagnostics_period" in changed:
            self.destroy_timer(self.diag_timer)
            self.diag_timer = self.create_timer(float(changed["diagnostics_period"]), self.publish_diagnostics,
                                                clock=self.steady)

    def _reset_counters(self) -> None:
        self.received = 0
        self.accepted = 0
        self.rejected = dict.fromkeys(REJECT_REASONS, 0)
        self.missed_steps = 0  # predict-only steps with no reading at all (gaps, watchdog)
        self.last: Decision | None = None
        self.last_reading_ns: int | None = None

    # ------------------------------------------------------------ callbacks

    def on_battery(self, msg: BatteryState) -> None:
        now = self.get_clock().now().nanoseconds
        for d in self.process(msg, now):
            self.publish_decision(d)
        self._arm_watchdog(now)

    def _arm_watchdog(self, now_ns: int) -> None:
        """Wake at the deadline of the step we wait for (none before the step clock has a start)."""
        deadline = self.steps.deadline_ns(self.controller.step, self.miss_after) if self.miss_after > 0 else None
        if deadline is None:
            self.watchdog.cancel()
            return
        self.watchdog.timer_period_ns = max(self.watchdog_min_wait_ns, deadline - now_ns)
        self.watchdog.reset()

    def process(self, msg: BatteryState, now_ns: int) -> list[Decision]:
        """The callback's computation: adapt, validate, step; the decisions to publish, in order."""
        self.received += 1
        self.last_reading_ns = now_ns
        r = read_battery_state(msg, self.ocv, now_ns, self.max_age_ns)
        step, why = self.steps.step_of(r.stamp_ns, self.controller.step)
        if step is None:
            self.rejected[why] += 1  # its step is past (or absurd): no step is taken
            return []
        out = []
        while self.controller.step < step:
            self.missed_steps += 1
            out.append(self.controller.decide(None))
        if r.reason is not None:
            self.rejected[r.reason] += 1
        else:
            self.accepted += 1
        out.append(self.controller.decide(r.percent))
        return out

    def publish_decision(self, d: Decision) -> None:
        self.last = d
        self.cmd_pub.publish(Float32(data=d.charge))  # the command first: it is what the bridge waits for
        self.belief_pub.publish(belief_msg(d))

    def on_watchdog(self) -> None:
        now = self.get_clock().now().nanoseconds
        for _ in range(self.steps.max_gap):
            deadline = self.steps.deadline_ns(self.controller.step, self.miss_after)
            if deadline is None or now < deadline:
                break
            self.missed_steps += 1
            self.publish_decision(self.controller.decide(None))
        self._arm_watchdog(now)

    def on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        was = self.controller.step
        self.controller.reset()
        self.steps.reset()
        self._reset_counters()
        self._arm_watchdog(self.get_clock().now().nanoseconds)
        response.success = True
        response.message = f"mission reset (was at step {was}); the next reading is step 0"
        self.get_logger().info(response.message)
        return response

    # ------------------------------------------------------------ diagnostics

    def publish_diagnostics(self) -> None:
        d = self.last
        values: dict[str, object] = {"policy": self.policy.name, "step": self.controller.step,
                                     "readings": self.received, "accepted": self.accepted,
                                     "missed_steps": self.missed_steps}
        values.update({f"rejected_{k}": v for k, v in self.rejected.items()})
        if d is None:
            level, message = "WARN", "waiting for battery readings"
        else:
            values.update({"mean": d.mean, "variance": d.var, "charge": d.charge,
                           "missed_in_a_row": d.missed_in_a_row, "failsafe": d.failsafe})
            thresholds = getattr(self.policy, "thresholds", None)
            if thresholds is not None:
                s, S = thresholds(d.step, d.var)
                values.update({"s": float(s), "S": float(S)})
            x_safe = self.controller.params.x_safe
            if d.failsafe:
                level, message = "ERROR", f"silence failsafe: {d.missed_in_a_row} steps without a usable reading"
            elif not d.accepted:
                level, message = "WARN", f"step {d.step} predict-only (reading missing or rejected)"
            elif d.mean < x_safe:
                level, message = "WARN", f"belief mean {d.mean:.1f} % below x_safe {x_safe:g} %"
            else:
                level, message = "OK", f"step {d.step}: belief {d.mean:.1f} % (var {d.var:.2f})"
        ns = self.get_namespace()
        array = DiagnosticArray()
        array.header.stamp = self.get_clock().now().to_msg()
        array.status = [diagnostic_status(f"{self.get_fully_qualified_name()}: battery belief", ns, level, message, values)]
        self.diag_pub.publish(array)


def main(argv: list[str] | None = None) -> int:
    return run_node(BeliefNode, "belief_node", argv, PARAMETERS, __doc__)


if __name__ == "__main__":
    sys.exit(main())
