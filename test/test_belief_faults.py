"""belief_node against the faults of a real drone's battery driver, on real rclpy.

The test plays the driver: an rclpy publisher sends BatteryState once per step
period of the wall clock (waiting on the clock, not sleeping a fixed time),
stamped with its own clock (skewed, jumping, oversampling, ...), and checks the
node's beliefs, /diagnostics and log against docs/guide/runtime.md.
"""

from __future__ import annotations

import math
import signal
import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import QoSProfile
from ros_probe import BELIEF_READER_QOS, exe
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import BatteryState
from std_msgs.msg import Float64MultiArray

from drone_energy.config import load_file
from drone_energy.onboard import DroneController
from drone_energy.policies import TablePolicy
from drone_energy.risk import step_risk_one
from drone_energy.solver import solve_exact, solve_stationary
from msg_adapters.battery import fill_battery_state
from msg_adapters.runtime import parse_belief

SEC = 1_000_000_000
PERIOD = 0.1  # s: the tests' step period (fast, and well above the node's latency)


class Driver:
    """A battery driver on the probe: one reading per step period, stamped by `stamp(k, now)`."""

    def __init__(self, probe, procs, ns: str, *params: str) -> None:
        self.probe = probe
        args = [exe("belief_node"), "--ros-args", "-r", f"__ns:={ns}", "-p", "battery_qos:=default",
                "-p", f"step_period:={PERIOD}", "-p", "policy:=static:30,80", "-p", "diagnostics_period:=0.1"]
        for p in params:
            args += ["-p", p]
        self.node = procs.start(args)
        self.pub = probe.node.create_publisher(BatteryState, f"{ns}/battery_state", QoSProfile(depth=100))
        self.beliefs = probe.collect(Float64MultiArray, f"{ns}/belief", BELIEF_READER_QOS)
        self.diags = probe.collect(DiagnosticArray, "/diagnostics")
        probe.wait(lambda: self.pub.get_subscription_count() and probe.node.count_publishers(f"{ns}/belief"), 30,
                   "belief_node to come up")
        self.t0 = time.time_ns()
        self.k = 0

    def send(self, stamp_ns: int, fraction: float = 0.6, **fields) -> None:
        msg = BatteryState()
        fill_battery_state(msg, stamp_ns, fraction, math.nan)
        for name, value in fields.items():
            setattr(msg, name, value)
        self.pub.publish(msg)

    def run(self, n: int, stamp=lambda k, now: now, per_step: int = 1, **fields) -> None:
        """n step periods of readings; `per_step` readings in each (oversampling)."""
        for _ in range(n):
            for j in range(per_step):
                due = self.t0 + int((self.k + j / per_step) * PERIOD * SEC)
                self.probe.wait(lambda due=due: time.time_ns() >= due, 5, "the driver's next period")
                now = time.time_ns()
                self.send(stamp(self.k, now), **fields)
            self.k += 1
        # A loaded machine may bunch the driver's readings up: the last step is within a few of k.
        self.probe.wait(lambda: self.got() and self.got()[-1]["step"] >= self.k - 4, 10, "the last decisions")

    def got(self) -> list[dict]:
        return [parse_belief(m) for m in self.beliefs]

    def during(self) -> list[dict]:
        """The decisions of the steps the driver sent readings for (after the last one the watchdog goes on)."""
        return [b for b in self.got() if b["step"] < self.k]

    def status(self, cond=lambda level, message, values: True, what="a matching /diagnostics status"):
        def find():
            for m in reversed(self.diags):
                s = m.status[0]
                values = {kv.key: kv.value for kv in s.values}
                if cond(s.level, s.message, values):
                    return s.level, s.message, values
            return None

        return self.probe.wait(find, 10, what)

    def stop(self, procs) -> str:
        code = procs.stop(self.node, signal.SIGINT)
        out = self.node.stdout.read()
        assert code == 0, out
        return out


def consecutive(beliefs: list[dict]) -> bool:
    return [int(b["step"]) for b in beliefs] == list(range(len(beliefs)))


@pytest.mark.parametrize("skew", [-30.0, -3.0, 30.0])
def test_a_constant_stamp_offset_is_absorbed(probe, procs, skew):
    d = Driver(probe, procs, "/skew")
    d.run(30, stamp=lambda k, now: now + int(skew * SEC))
    got = d.during()
    assert consecutive(d.got()) and len(got) >= 28
    assert sum(b["accepted"] for b in got) >= len(got) - 2 and not any(b["failsafe"] for b in got)
    # The status right after an accepted reading (later ones see the watchdog's predict-only steps).
    level, _, values = d.status(lambda lv, m, v: int(v["step"]) >= 28 and v.get("missed_in_a_row") == "0")
    assert level == DiagnosticStatus.OK and abs(float(values["stamp_offset"]) + skew) < 0.5
    d.stop(procs)


def test_isolated_future_and_past_stamps_are_rejected_and_named_without_a_jump(probe, procs):
    d = Driver(probe, procs, "/glitch")
    glitch = {5: 60 * SEC, 12: -60 * SEC}
    d.run(20, stamp=lambda k, now: now + glitch.get(k, 0))
    got = d.got()
    assert consecutive(got) and max(b["step"] for b in got) < 45  # no jump to step 60 (the watchdog goes on after)
    _, _, values = d.status(lambda lv, m, v: int(v["step"]) >= 19)
    assert (values["rejected_future_stamp"], values["rejected_past_stamp"], values["resyncs"]) == ("1", "1", "0")
    log = d.stop(procs)
    assert "reading rejected (future_stamp" in log and "reading rejected (past_stamp" in log


def test_a_stamp_clock_jump_re_syncs_after_readings_in_a_row_and_diagnostics_say_so(probe, procs):
    d = Driver(probe, procs, "/jump", "resync_after:=3")
    d.run(10)
    d.run(15, stamp=lambda k, now: now + 60 * SEC)  # the autopilot's clock jumped 60 s ahead
    got = d.got()
    assert consecutive(got) and max(b["step"] for b in got) < 50  # not 600 steps ahead
    assert all(b["accepted"] for b in d.during()[-8:])  # in step again
    d.status(lambda lv, m, v: lv == DiagnosticStatus.WARN and "readings not used: future_stamp" in m,
             what="a WARN naming future_stamp while the readings were refused")
    _, _, values = d.status(lambda lv, m, v: int(v["step"]) >= 24)
    assert values["resyncs"] == "1" and values["rejected_future_stamp"] == "2"
    assert "re-sync at step" in d.stop(procs)


def test_oversampling_takes_one_reading_per_step_and_counts_the_rest_as_extra(probe, procs):
    d = Driver(probe, procs, "/fast", "miss_after:=0.0")  # the watchdog is not under test: a loaded machine's gaps
    d.run(10, per_step=8)  # 80 Hz readings, 10 Hz steps
    got = d.got()
    assert consecutive(got) and all(b["accepted"] for b in got)
    _, _, values = d.status(lambda lv, m, v: int(v["step"]) == len(d.got()) >= 10)
    assert int(values["extra"]) >= 50 and values["rejected_out_of_order"] == "0"
    assert int(values["accepted"]) == int(values["step"])
    d.stop(procs)


def test_present_false_is_rejected_and_an_unhealthy_battery_forces_the_failsafe(probe, procs):
    d = Driver(probe, procs, "/health")
    d.run(3)
    d.run(2, present=False)
    d.run(2, power_supply_health=BatteryState.POWER_SUPPLY_HEALTH_DEAD)
    d.run(3)
    got = d.got()
    by_step = {int(b["step"]): b for b in got}
    k = [s for s in by_step if not by_step[s]["accepted"]]
    assert len(k) >= 4
    dead = [b for b in got if b["failsafe"] and b["missed_in_a_row"] < 5]  # failsafe long before silence_steps
    assert dead and all(b["charge"] == 100.0 - b["mean"] for b in dead)
    assert d.during()[-1]["accepted"] and not d.during()[-1]["failsafe"]
    _, _, values = d.status(lambda lv, m, v: int(v["step"]) >= 10)
    # Two of each sent; a loaded machine may put two into one step (the second is then `extra`).
    assert values["rejected_not_present"] in ("1", "2") and values["rejected_unhealthy"] in ("1", "2")
    log = d.stop(procs)
    assert "failsafe ON" in log and "unhealthy battery" in log and "failsafe OFF" in log


def sim_clock(probe, d: Driver):
    """tick(sim_ns, n): publish /clock at sim_ns and a reading stamped so, until n decisions are in."""
    pub = probe.node.create_publisher(Clock, "/clock", 10)

    def tick(sim_ns: int, n: int) -> None:
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(sim_ns, SEC)

        def sent() -> bool:  # /clock is volatile: re-sent until the node has it and has decided
            pub.publish(msg)
            d.send(sim_ns)
            return len(d.beliefs) >= n

        probe.wait(lambda: probe.wait(lambda: True) and sent(), 10, f"decision {n} on sim time")

    return tick


def test_sim_time_without_a_clock_refuses_loudly_then_steps_with_clock(probe, procs):
    d = Driver(probe, procs, "/sim", "use_sim_time:=true", "miss_after:=0.0")
    d.send(time.time_ns())
    level, message, _ = d.status(lambda lv, m, v: lv == DiagnosticStatus.ERROR and "/clock" in m,
                                 what="ERROR naming the missing /clock")
    assert not d.beliefs
    tick = sim_clock(probe, d)
    for k in range(5):
        tick(1000 * SEC + k * int(PERIOD * SEC), k + 1)
    assert consecutive(d.got())
    log = d.stop(procs)
    assert "use_sim_time is true and no /clock has arrived" in log


def test_switching_use_sim_time_off_re_syncs_without_an_avalanche(probe, procs):
    d = Driver(probe, procs, "/switch", "use_sim_time:=true", "max_catchup_steps:=10")
    sim_clock(probe, d)(1000 * SEC, 1)
    client = AsyncParameterClient(probe.node, "/switch/belief_node")
    probe.wait(client.services_are_ready, 10, "parameter services")
    future = client.set_parameters([Parameter("use_sim_time", value=False)])
    probe.wait(future.done, 10, "use_sim_time:=false")
    switched = time.monotonic()
    probe.wait(lambda: time.monotonic() > switched + 1.0, 5, "one second on the wall clock")
    # ~1.8e9 s of node-clock jump: the watchdog goes on at one step per period, never thousands at once.
    assert len(d.beliefs) <= 1 + 10 + int(1.0 / PERIOD) + 3
    assert "re-sync at step" in d.stop(procs)


def test_after_the_horizon_stationary_or_idle(probe, procs):
    params, _ = load_file(None)
    T = params.horizon
    stationary = solve_stationary(params)
    d = Driver(probe, procs, "/long", "policy:=dp", "after_horizon:=stationary", "miss_after:=0.0",
               "max_lead_steps:=0.0", "qos_depth:=1000")
    for k in range(T + 5):
        d.send(d.t0 + k * int(PERIOD * SEC), 0.30 if k % 2 else 0.6)
    probe.wait(lambda: len(d.beliefs) >= T + 5, 20, "decisions beyond the horizon")
    late = d.got()[T:]
    s, S = float(stationary.s[0, 0]), float(stationary.S[0, 0])
    assert all(b["charge"] == (max(0.0, S - b["mean"]) if b["mean"] < s else 0.0) for b in late)
    assert not any(b["failsafe"] for b in late)
    d.stop(procs)
    idle = Driver(probe, procs, "/idle", "after_horizon:=idle", "miss_after:=0.0", "max_lead_steps:=0.0",
                  "qos_depth:=1000")
    for k in range(T + 5):
        idle.send(idle.t0 + k * int(PERIOD * SEC))
    # belief and /diagnostics are separate topics: the status may arrive before the last decision does
    probe.wait(lambda: len(idle.beliefs) >= T, 20, "the decisions up to the horizon")
    level, message, values = idle.status(lambda lv, m, v: int(v["after_horizon_readings"]) == 5)
    assert level == DiagnosticStatus.WARN and "mission complete" in message and len(idle.beliefs) == T
    idle.stop(procs)


def test_each_step_publishes_its_risk_and_warns_above_max_risk(probe, procs):
    params, _ = load_file(None)
    d = Driver(probe, procs, "/risk", "max_risk:=0.01", "miss_after:=0.0", "max_lead_steps:=0.0",
               "policy:=static:5,10")
    for k, f in enumerate([0.5, 0.4, 0.3, 0.26, 0.25]):
        d.send(d.t0 + k * int(PERIOD * SEC), f)
    probe.wait(lambda: len(d.beliefs) >= 5, 10, "five decisions")
    for b in d.got():
        assert (b["risk_critical"], b["risk_failure"]) == step_risk_one(params, b["mean"], b["variance"], b["charge"])
    assert d.got()[-1]["risk_critical"] > 0.01
    k = iter(range(5, 10**6))

    def warned() -> bool:  # more low readings while waiting: a status long after the last says "no reading"
        d.send(d.t0 + next(k) * int(PERIOD * SEC), 0.25)
        return any(m.status[0].level == DiagnosticStatus.WARN and "above max_risk" in m.status[0].message
                   for m in d.diags)

    probe.wait(warned, 20, "a risk WARN in /diagnostics")
    assert "above max_risk 0.01" in d.stop(procs)


def test_max_risk_with_dp_solves_the_table_under_that_constraint(probe, procs):
    params, options = load_file(None)
    constrained = TablePolicy.from_solution(solve_exact(params, max_risk=0.05, **options))
    d = Driver(probe, procs, "/safe", "policy:=dp", "max_risk:=0.05", "miss_after:=0.0", "max_lead_steps:=0.0")
    fractions = [0.5, 0.45, 0.4, 0.34, 0.3, 0.27, 0.25, 0.6]
    for k, f in enumerate(fractions):
        d.send(d.t0 + k * int(PERIOD * SEC), f)
    probe.wait(lambda: len(d.beliefs) >= len(fractions), 10, "the decisions")
    ctl = DroneController(params, constrained)
    want = [ctl.decide(float(np.float32(f)) * 100.0).charge for f in fractions]
    assert [b["charge"] for b in d.got()] == want and any(want)
    _, _, values = d.status(lambda lv, m, v: "max_risk" in v)
    assert float(values["max_risk"]) == 0.05
    d.stop(procs)
