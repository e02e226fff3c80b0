"""belief_node: one drone's Kalman belief and recharge policy over ROS 2.

A thin shell: BatteryState -> msg_adapters.battery (percent or reject) ->
drone_energy.step_clock (which step) -> onboard.DroneController (belief +
policy) -> recharge_cmd, belief (with the step's risk), /diagnostics.
Topics, parameters, the step clock and what each fault does are in docs/guide/runtime.md.
"""

from __future__ import annotations

import functools
import math
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock, ClockChange, ClockType, JumpThreshold
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import QoSProfile, qos_profile_sensor_data
from sensor_msgs.msg import BatteryState
from std_msgs.msg import Float32, Float64MultiArray
from std_srvs.srv import Trigger

from drone_energy.config import load_file
from drone_energy.nodes.belief_status import Throttle, Window, verdict
from drone_energy.nodes.pad_link import PadLink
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
from drone_energy.pads.onboard import PadController
from drone_energy.pads.params import load_pads
from drone_energy.policies import FailsafePolicy, StaticPolicy, TablePolicy, policy_from_spec
from drone_energy.risk import step_risk_one
from drone_energy.solver import solve_stationary
from drone_energy.step_clock import StepClock
from msg_adapters.battery import (
    DEFAULT_CELLS,
    DEFAULT_OCV_CELL_VOLTAGE,
    DEFAULT_OCV_PERCENT,
    READING_REASONS,
    OcvCurve,
    read_battery_state,
)
from msg_adapters.qos import BELIEF_QOS
from msg_adapters.runtime import belief_msg, diagnostic_status

#: Every parameter, typed by its default; config/belief_node.yaml is generated from it
#: (python -m drone_energy.nodes.params_files). `dynamic` ones accept `ros2 param set`.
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
    Param("max_lead_steps", 3.0, "a stamp more than this many step periods ahead of (behind) the stamp clock, as "
          "estimated from the readings, is rejected as future_stamp (past_stamp); 0: no check (stamps only number "
          "the steps, e.g. a replay faster than real time)", non_negative),
    Param("resync_after", 3, "that many future_stamp (past_stamp) readings in a row that agree mean the stamp clock "
          "jumped: re-sync on the last one", at_least(1)),
    Param("max_catchup_steps", 10, "most predict-only steps the watchdog takes at once; more overdue means the node "
          "clock jumped: re-sync", at_least(1)),
    Param("after_horizon", "policy", "from step T (the model horizon) on: policy (the policy goes on; a table uses its "
          "last row, as evaluate.simulate does, so long missions equal the offline evaluator), stationary (the "
          "infinite-horizon (s, S) of solve_stationary; static and failsafe policies go on unchanged; use this on a "
          "drone) or idle (no more steps until reset_mission)", one_of("policy", "stationary", "idle")),
    Param("max_risk", 0.001, "eps: WARN (log and /diagnostics) when a step's P(level < x_safe) exceeds it; with policy "
          "dp the table is solved under that per-step chance constraint (default 1e-3: the shipped onboard objective); "
          "0: the paper's objective with dp, and for a table the eps it records, else no warning. At run time only "
          "the warning level changes (set policy to re-solve)",
          either(equal_to(0.0), lambda v: None if 0 < v < 1 else "", message="must be 0 or in (0, 1)"),
          dynamic=True),
    Param("battery_qos", "sensor_data", "QoS of the battery_state subscription: sensor_data (best effort) or default "
          "(reliable)", one_of("sensor_data", "default")),
    Param("qos_depth", 10, "history depth of the battery_state subscription", at_least(1)),
    Param("ocv_cells", DEFAULT_CELLS, "cells in series, for the voltage fallback", at_least(1)),
    Param("ocv_percent", list(DEFAULT_OCV_PERCENT), "open-circuit-voltage curve: charge points (%), increasing"),
    Param("ocv_cell_voltage", list(DEFAULT_OCV_CELL_VOLTAGE), "open-circuit-voltage curve: volts per cell at ocv_percent"),
    Param("ocv_margin", 0.1, "volts per cell beyond the curve's ends still accepted (clamped to 0 or 100 %)",
          non_negative),
    Param("diagnostics_period", 1.0, "seconds between /diagnostics messages", at_least(0.05), dynamic=True),
    Param("pad_client", False, "share charging pads through charger_node (docs/guide/pads.md): ask for a pad when the "
          "policy wants a charge, wait, charge at the config's pads.charge_rate, release; needs a threshold policy"),
    Param("pad_timeout", 5.0, "pad client: seconds a queued drone waits for the charger's answer (real time: for its "
          "pads/status) before its fallback (land on the waiting spot, keep asking)", positive),
    Param("pad_rounds", False, "pad client: lockstep, wait for each step's grant round (a charger_node with drones: N, "
          "as drone-energy swarm --pads runs it); false: real time, a grant applies from the next step"),
)

#: Rejection reasons counted in /diagnostics (`rejected_<reason>`): the reading's content, its stamp, the node.
REJECT_REASONS = (*READING_REASONS, "future_stamp", "past_stamp", "out_of_order", "stale", "no_clock")

#: A node clock jump of more than this many steps (sim time restarted, use_sim_time switched) re-syncs.
JUMP_STEPS = 5

#: Short explanations for the first log line of each rejection kind.
WHY = {
    "nan": "no usable percentage or voltage", "inf": "an infinite field",
    "out_of_range": "a value off the scale or a stamp beyond max_gap_steps", "not_present": "present is false",
    "unhealthy": "power_supply_health is not GOOD: failsafe at once",
    "future_stamp": "its stamp runs ahead of the stamp clock (max_lead_steps)",
    "past_stamp": "its stamp lags behind the stamp clock (max_lead_steps)",
    "out_of_order": "its step was taken already", "stale": "it arrived later than max_age",
    "no_clock": "use_sim_time is true and no /clock has arrived",
}


@functools.lru_cache(maxsize=8)
def _load_config(path: str):
    """load_file, once per path and process: a belief_group builds 50 nodes from one config, and parsing the
    YAML was a third of building one (docs/guide/swarm.md "Scaling"). The node copies the solver options."""
    return load_file(path)


class BeliefNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__("belief_node", **kwargs)
        p = declare_parameters(self, PARAMETERS, on_change=self.on_parameters)
        params, solver_options = _load_config(p["config"])
        self.solver_options = dict(solver_options)
        if kwargs.get("start_parameter_services", True):  # only `ros2 param` reads them (belief_group --lean)
            show_readonly(self, "model", params.to_dict(), "model parameter (from `config`; read-only)")
        self.max_risk_param = p["max_risk"]
        self.policy = self._load_policy(p["policy"], params)
        self.idle_after_horizon = p["after_horizon"] == "idle"
        self.stationary = TablePolicy.from_solution(solve_stationary(params), name="stationary") \
            if p["after_horizon"] == "stationary" else None
        self.pad: PadLink | None = None
        if p["pad_client"]:
            # the pad client's belief and policy (pads/onboard.py); `after_horizon` does not apply: a table
            # goes on with its last row, as in the offline simulator
            self.controller = PadController(params, load_pads(p["config"]), self.policy, p["silence_steps"])
        else:
            self.controller = DroneController(params, self.policy, silence_steps=p["silence_steps"], keep=False,
                                              after_horizon=self._after_horizon(self.policy))
        self.ocv = OcvCurve(p["ocv_cells"], tuple(p["ocv_percent"]), tuple(p["ocv_cell_voltage"]), p["ocv_margin"])
        period = p["step_period"]
        self.period_ns = int(round(period * 1e9))
        start = p["mission_start"]
        self.steps = StepClock(self.period_ns, int(round(start * 1e9)) if start >= 0 else None,
                               max_gap=p["max_gap_steps"], max_lead=p["max_lead_steps"], confirm=p["resync_after"])
        self.miss_after = p["miss_after"]
        self.max_age_ns = int(round(p["max_age"] * 1e9))
        self.max_catchup = p["max_catchup_steps"]
        self.max_risk = self._risk_level()
        self.log_once = Throttle(time.monotonic)
        self._reset_counters()

        qos_name = p["battery_qos"]
        if qos_name == "sensor_data":
            qos = QoSProfile(depth=p["qos_depth"], reliability=qos_profile_sensor_data.reliability,
                             durability=qos_profile_sensor_data.durability, history=qos_profile_sensor_data.history)
        else:
            qos = QoSProfile(depth=p["qos_depth"])
        self.cmd_pub = self.create_publisher(Float32, "recharge_cmd", 10)
        self.belief_pub = self.create_publisher(Float64MultiArray, "belief", BELIEF_QOS)
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_subscription(BatteryState, "battery_state", self.on_battery, qos)
        self.create_service(Trigger, "reset_mission", self.on_reset)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.steady = steady
        # One-shot style: armed to the current step's deadline after every decision, so the executor does
        # not wake up between readings (a polling watchdog put its wake-ups into the reading-to-command tail).
        self.watchdog = self.create_timer(period, self.on_watchdog, clock=steady)
        self.watchdog.cancel()
        # Never re-armed sooner than the old polling period: steps long past are caught up
        # max_catchup_steps per wake-up at that pace, not in a busy loop.
        self.watchdog_min_wait_ns = int(round(min(0.05, period / 4) * 1e9))
        self.diag_timer = self.create_timer(p["diagnostics_period"], self.publish_diagnostics, clock=steady)
        if p["pad_client"]:
            self.pad = PadLink(self, self.controller, p["pad_timeout"], self._publish_late, steady, p["pad_rounds"])
        # use_sim_time switched, sim time restarted, a jump of more than JUMP_STEPS steps: deadlines restart from now.
        self._jump = self.get_clock().create_jump_callback(
            JumpThreshold(min_forward=Duration(nanoseconds=JUMP_STEPS * self.period_ns),
                          min_backward=Duration(nanoseconds=-JUMP_STEPS * self.period_ns), on_clock_change=True),
            post_callback=self.on_clock_jump)
        self._arm_watchdog(self.get_clock().now().nanoseconds)  # a fixed mission_start has deadlines already
        self.get_logger().info(
            f"policy {self.policy.name}, step_period {period} s, battery_qos {qos_name}, after the horizon "
            f"{p['after_horizon']}; waiting for battery_state"
        )

    def _load_policy(self, spec: str, params):
        """The policy of `spec`; `dp` with max_risk > 0 is solved under that chance constraint (a table solved for it)."""
        options = dict(self.solver_options)
        if spec.strip() == "dp" and self.max_risk_param > 0:
            options["max_risk"] = self.max_risk_param
        return policy_from_spec(spec, params, options)

    def _risk_level(self) -> float:
        """The eps the WARN uses: max_risk, else the eps the policy table was solved for (0: none)."""
        table_eps = getattr(self.policy, "max_risk", None)
        eps = self.max_risk_param or float(table_eps or 0.0)
        if self.max_risk_param and table_eps not in (None, self.max_risk_param):
            self.get_logger().warning(f"policy {self.policy.name} was solved for max_risk {table_eps:g}, not "
                                      f"{self.max_risk_param:g}: it does not aim at the level warned about")
        elif self.max_risk_param and table_eps is None and self.max_risk_param > 0:
            self.get_logger().warning(f"policy {self.policy.name} is not risk-constrained: max_risk "
                                      f"{self.max_risk_param:g} is a warning level only")
        return eps

    def _after_horizon(self, policy):
        # Time-invariant rules go on as they are; a time-dependent policy hands over to the stationary table.
        return None if isinstance(policy, (StaticPolicy, FailsafePolicy)) else self.stationary  # None: unchanged

    def on_parameters(self, changed: dict[str, object]) -> None:
        """The run-time changeable parameters (PARAMETERS with dynamic=True); raising refuses the change."""
        if "max_risk" in changed:
            self.max_risk_param = float(changed["max_risk"])
        if "policy" in changed:
            policy = self._load_policy(str(changed["policy"]), self.controller.params)
            self.policy = policy
            self.controller.set_policy(policy)
            self.controller.after_horizon = self._after_horizon(policy)
        if "silence_steps" in changed:
            self.controller.silence_steps = int(changed["silence_steps"])
        if "max_risk" in changed or "policy" in changed:
            self.max_risk = self._risk_level()
        if "diagnostics_period" in changed:
            self.destroy_timer(self.diag_timer)
            self.diag_timer = self.create_timer(float(changed["diagnostics_period"]), self.publish_diagnostics,
                                                clock=self.steady)

    def _reset_counters(self) -> None:
        self.received = 0
        self.accepted = 0
        self.extra = 0  # more readings for a step already taken (oversampling): not rejections
        self.after_horizon_readings = 0
        self.rejected = dict.fromkeys(REJECT_REASONS, 0)
        self.window = Window()
        self.last_reason: str | None = None  # why the last step was predict-only
        self.missed_steps = 0  # predict-only steps with no reading at all (gaps, watchdog)
        self.last: Decision | None = None
        self.last_risk = (math.nan, math.nan)
        self.last_reading_ns: int | None = None  # node time of the last reading
        self.in_failsafe = False
        self.unhealthy = False
        self.no_clock = False
        self.resyncs_seen = self.steps.resyncs

    # ------------------------------------------------------------ callbacks

    def on_battery(self, msg: BatteryState) -> None:
        now = self.get_clock().now().nanoseconds
        for d in self.process(msg, now):
            self.publish_decision(d)
        self._arm_watchdog(now)

    def _arm_watchdog(self, now_ns: int) -> None:
        """Wake at the deadline of the step we wait for (none before the step clock has a start)."""
        deadline = self.steps.deadline_ns(self.controller.step, self.miss_after) if self.miss_after > 0 else None
        if deadline is None or self._idle():
            self.watchdog.cancel()
            return
        self.watchdog.timer_period_ns = max(self.watchdog_min_wait_ns, deadline - now_ns)
        self.watchdog.reset()

    def _idle(self) -> bool:
        return self.idle_after_horizon and self.controller.step >= self.controller.params.horizon

    def _sim_time_without_clock(self, now_ns: int) -> bool:
        clock = self.get_clock()
        missing = now_ns == 0 and clock.ros_time_is_active
        if missing and not self.no_clock:
            self.get_logger().error("use_sim_time is true and no /clock has arrived: not stepping until it does")
        elif self.no_clock and not missing:
            self.get_logger().info("/clock arrived: stepping again")
        self.no_clock = missing
        return missing

    def _reject(self, reason: str) -> None:
        self.rejected[reason] += 1
        self.window.rejected[reason] += 1
        self.log_once(reason, self.get_logger().warning,
                      f"reading rejected ({reason}: {WHY[reason]}); {self.rejected[reason]} so far")

    def process(self, msg: BatteryState, now_ns: int) -> list[Decision]:
        """The callback's computation: adapt, validate, step; the decisions to publish, in order."""
        self.received += 1
        self.window.received += 1
        self.last_reading_ns = now_ns
        if (now_ns == 0 or self.no_clock) and self._sim_time_without_clock(now_ns):  # node time 0: sim time, no /clock
            self._reject("no_clock")
            return []
        if self.idle_after_horizon and self._idle():
            self.after_horizon_readings += 1
            return []
        if self.pad is not None and self.pad.busy:
            self.extra += 1  # the step waits for the charger's answer (at most pad_timeout)
            return []
        r = read_battery_state(msg, self.ocv, now_ns)
        step, why = self.steps.place(r.stamp_ns, now_ns, self.controller.step)
        if self.steps.resyncs != self.resyncs_seen:
            self.resyncs_seen = self.steps.resyncs
            self.get_logger().warning(f"re-sync at step {self.controller.step}: {self.steps.last_resync}; this "
                                      "reading takes the step")
        if step is None:
            if why == "extra":
                self.extra += 1
            else:
                self._reject(why)
            return []
        reason = r.reason
        if reason is None and self.max_age_ns and self.steps.excess_delay_ns(r.stamp_ns, now_ns) > self.max_age_ns:
            reason = "stale"
        out = []
        while self.controller.step < step:
            self.missed_steps += 1
            self.last_reason = None
            out.append(self._decide(None))
            if out[-1] is None:  # waits for the charger: this reading is not used
                return out[:-1]
        self.last_reason = reason
        self.unhealthy = reason == "unhealthy"
        if reason is not None:
            # Every rejected reading leaves its step predict-only (docs/guide/runtime.md): its value never reaches
            # the filter, even when it has one (a stale reading does). An unhealthy battery also forces the failsafe.
            self._reject(reason)
            reading = None
        else:
            self.accepted += 1
            self.window.accepted += 1
            reading = r.percent
        out.append(self._decide(reading, failsafe=self.unhealthy))
        return [d for d in out if d is not None]

    def _decide(self, reading: float | None, failsafe: bool = False) -> Decision | None:
        """The step's decision; None when the pad client waits for the charger (published by _publish_late)."""
        if self.pad is not None:
            return self.pad.step(reading, failsafe)
        return self.controller.decide(reading, failsafe=failsafe)

    def _publish_late(self, d: Decision) -> None:
        """A pad client's decision once the charger answered (or the fallback): published, watchdog re-armed."""
        self.publish_decision(d)
        self._arm_watchdog(self.get_clock().now().nanoseconds)

    def publish_decision(self, d: Decision) -> None:
        self.last = d
        self.cmd_pub.publish(Float32(data=d.charge))  # the command first: it is what the bridge waits for
        risk = self.last_risk = step_risk_one(self.controller.params, d.mean, d.var, d.charge)
        self.belief_pub.publish(belief_msg(d, *risk))
        if d.failsafe != self.in_failsafe:
            self.in_failsafe = d.failsafe
            if d.failsafe:
                why = "unhealthy battery" if self.unhealthy else f"{d.missed_in_a_row} steps without a usable reading"
                self.get_logger().warning(f"failsafe ON at step {d.step} ({why}): charging to full")
            else:
                self.get_logger().info(f"failsafe OFF at step {d.step}: reading accepted")
        if self.max_risk > 0 and risk[0] > self.max_risk:
            self.log_once("risk", self.get_logger().warning,
                          f"step {d.step}: risk P(level < x_safe) = {risk[0]:.3g} above max_risk {self.max_risk:g}"
                          + ("" if d.accepted else " (predict-only step)"))

    def on_watchdog(self) -> None:
        now = self.get_clock().now().nanoseconds
        if self._sim_time_without_clock(now):
            self.watchdog.cancel()  # the jump callback re-arms it when /clock comes
            return
        for k in range(self.max_catchup + 1):
            deadline = self.steps.deadline_ns(self.controller.step, self.miss_after)
            if deadline is None or now < deadline or self._idle():
                break
            if k == self.max_catchup:  # still overdue: the node clock jumped ahead
                self.steps.resync(now, self.controller.step, self.miss_after)
                self.resyncs_seen = self.steps.resyncs
                self.get_logger().warning(
                    f"re-sync at step {self.controller.step}: the node clock is {(now - deadline) / 1e9:.1f} s past "
                    f"the step deadline; took {self.max_catchup} predict-only steps at once (max_catchup_steps), "
                    "the next reading takes the next step")
                break
            if self.pad is not None and self.pad.busy:
                break
            self.missed_steps += 1
            self.last_reason = None
            d = self._decide(None)
            if d is not None:
                self.publish_decision(d)
        self._arm_watchdog(now)

    def on_clock_jump(self, jump) -> None:
        now = self.get_clock().now().nanoseconds
        if not self.steps.resync(now, self.controller.step, self.miss_after):
            self._arm_watchdog(now)
            return  # no mission yet: nothing to re-sync
        self.resyncs_seen = self.steps.resyncs
        changed = jump.clock_change in (ClockChange.ROS_TIME_ACTIVATED, ClockChange.ROS_TIME_DEACTIVATED)
        what = "time source changed (use_sim_time)" if changed else f"jumped {jump.delta.nanoseconds / 1e9:+.1f} s"
        self.get_logger().warning(f"re-sync at step {self.controller.step}: the node clock {what}; the next reading "
                                  "takes the next step")
        self._arm_watchdog(now)

    def on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        was = self.controller.step
        if self.pad is not None:
            self.pad.reset()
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
        if self.diag_pub.get_subscription_count() == 0:
            # Nobody listens: building the DiagnosticArray was a third of a 50-drone group's busy time
            # (docs/guide/swarm.md "Scaling"). The window still restarts, as if the message had gone out.
            self.window = Window()
            return
        d = self.last
        values: dict[str, object] = {"policy": self.policy.name, "step": self.controller.step,
                                     "readings": self.received, "accepted": self.accepted, "extra": self.extra,
                                     "missed_steps": self.missed_steps, "resyncs": self.steps.resyncs,
                                     "after_horizon_readings": self.after_horizon_readings}
        values.update({f"rejected_{k}": v for k, v in self.rejected.items()})
        if self.pad is not None:
            values.update({"pad_mode": ("fly", "queued", "on_pad")[self.controller.mode],
                           "pad_granted": self.controller.grant_ready,  # real time: used by the next step
                           **{f"pad_{k}": v for k, v in self.pad.counts.items()}})
        if self.steps.offset_ns is not None:
            values["stamp_offset"] = self.steps.offset_ns / 1e9  # node clock - stamp of a prompt reading (s)
        if d is not None:
            values.update({"mean": d.mean, "variance": d.var, "charge": d.charge,
                           "missed_in_a_row": d.missed_in_a_row, "failsafe": d.failsafe,
                           "risk_critical": self.last_risk[0], "risk_failure": self.last_risk[1],
                           "max_risk": self.max_risk})
            thresholds = getattr(self.controller.policy_at(d.step), "thresholds", None)
            if thresholds is not None:
                s, S = thresholds(d.step, d.var)
                values.update({"s": float(s), "S": float(S)})
        now = self.get_clock().now().nanoseconds
        silent = (now - self.last_reading_ns) / 1e9 if self.last_reading_ns is not None else 0.0
        horizon = self.controller.params.horizon
        level, message = verdict(
            no_clock=self.no_clock, decided=d is not None, step=d.step if d else 0, accepted=bool(d and d.accepted),
            failsafe=bool(d and d.failsafe), missed_in_a_row=d.missed_in_a_row if d else 0,
            unhealthy=self.unhealthy, last_reason=self.last_reason, window=self.window,
            idle_at=horizon if self._idle() else None, silent_for=silent,
            silent_limit=max(2.0 * self.period_ns / 1e9, 2.0), mean=d.mean if d else math.nan,
            x_safe=self.controller.params.x_safe, risk=self.last_risk[0], max_risk=self.max_risk)
        self.window = Window()
        ns = self.get_namespace()
        array = DiagnosticArray()
        array.header.stamp.sec, array.header.stamp.nanosec = divmod(now, 1_000_000_000)
        array.status = [diagnostic_status(f"{self.get_fully_qualified_name()}: battery belief", ns, level, message, values)]
        self.diag_pub.publish(array)


def main(argv: list[str] | None = None) -> int:
    return run_node(BeliefNode, "belief_node", argv, PARAMETERS, __doc__)


if __name__ == "__main__":
    sys.exit(main())
