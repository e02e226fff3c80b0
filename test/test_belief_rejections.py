"""A rejected reading never reaches the filter: its step is predict-only (docs/guide/runtime.md).

* End to end on real rclpy: a belief_node child process with `max_age:=1` gets a reading 5 s late
  for its next step; the belief it publishes for that step is the core filter's predict-only step,
  computed here from the readings sent (belief.initial_one / step_one and the policy), not from the
  node's messages.
* A seeded sweep over belief_node's input handling, on a real BeliefNode object (in-process, its own
  rclpy context; `process()` called with the arrival time, so the sweep needs no waiting): every
  rejection reason the node has (REJECT_REASONS), alone and in random sequences. The expected
  decisions come from the core controller (onboard.DroneController) fed what the test injected:
  the reading for a good one, None for a rejected one (with the failsafe for `unhealthy`). The
  node's rejection counts must name the injected reasons, so each fault really exercises its path.
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
import pytest
from belief_harness import SEC, battery
from belief_harness import belief_node as in_process
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.qos import QoSProfile
from ros_probe import BELIEF_READER_QOS, exe
from sensor_msgs.msg import BatteryState
from std_msgs.msg import Float64MultiArray

from drone_energy import belief
from drone_energy.config import load_file
from drone_energy.nodes.belief_node import REJECT_REASONS, BeliefNode
from drone_energy.onboard import DroneController
from drone_energy.policies import policy_from_spec
from msg_adapters.battery import OcvCurve
from msg_adapters.runtime import parse_belief

POLICY = "static:30,80"
PARAMS, _ = load_file(None)


# ------------------------------------------------------------------ end to end


def test_a_stale_reading_over_ros_leaves_its_step_predict_only(probe, procs):
    # step_period 1 s; miss_after 0: no watchdog step while the late reading is on its way; max_lead_steps 10:
    # a stamp 5 periods behind is not past_stamp, so the stale check is what decides.
    node = procs.start([exe("belief_node"), "--ros-args", "-r", "__ns:=/stale", "-p", f"policy:={POLICY}",
                        "-p", "battery_qos:=default", "-p", "step_period:=1.0", "-p", "max_age:=1.0",
                        "-p", "miss_after:=0.0", "-p", "max_lead_steps:=10.0", "-p", "diagnostics_period:=0.2"])
    pub = probe.node.create_publisher(BatteryState, "/stale/battery_state", QoSProfile(depth=10))
    beliefs = probe.collect(Float64MultiArray, "/stale/belief", BELIEF_READER_QOS)
    diags = probe.collect(DiagnosticArray, "/diagnostics")
    probe.wait(lambda: pub.get_subscription_count() and probe.node.count_publishers("/stale/belief"), 30,
               "belief_node to come up")
    fractions = [0.625, 0.5, 0.5625, 0.25]  # exact in float32: the node reads exactly these * 100
    t0 = time.time_ns()
    for k in range(3):  # steps 0..2, stamped one period apart, sent at once (ahead of real time)
        pub.publish(battery(t0 + k * SEC, fractions[k]))
        probe.wait(lambda k=k: len(beliefs) > k, 20, f"the belief of step {k}")
    sent = time.time_ns()
    # Step 3's reading, stamped one period after step 2's but sent 6 s after it: 5 s later than a prompt
    # one would be (the node's offset is at most step 2's delay), so its excess delay is >= 5 s > max_age.
    probe.wait(lambda: time.time_ns() >= sent + 6 * SEC, 20, "the late reading's send time")
    pub.publish(battery(t0 + 3 * SEC, fractions[3]))
    probe.wait(lambda: len(beliefs) > 3, 20, "the belief of step 3")
    got = [parse_belief(m) for m in beliefs]

    policy = policy_from_spec(POLICY, PARAMS, {})
    mean, var = belief.initial_one(PARAMS, fractions[0] * 100)
    expected = [(mean, var)]
    for k in (1, 2, 3):
        charge = policy.act_one(k - 1, mean, var)
        reading = fractions[k] * 100 if k < 3 else math.nan  # step 3: predict-only
        used = belief.step_one(PARAMS, mean, var, charge, fractions[k] * 100)  # what the bug did
        mean, var = belief.step_one(PARAMS, mean, var, charge, reading)
        expected.append((mean, var))
    assert abs(used[0] - mean) > 5.0  # the reading would have moved the belief: the test can tell
    assert [int(b["step"]) for b in got] == [0, 1, 2, 3]
    assert [bool(b["accepted"]) for b in got] == [True, True, True, False] and math.isnan(got[3]["reading"])
    for b, (m, v) in zip(got, expected, strict=True):  # the same float operations: 1e-9 covers any reordering
        assert abs(b["mean"] - m) <= 1e-9 and abs(b["variance"] - v) <= 1e-9, (b, m, v)

    def stale_count():
        for msg in reversed(diags):
            values = {kv.key: kv.value for kv in msg.status[0].values}
            if values.get("step") == "4":
                return values
        return None

    values = probe.wait(stale_count, 10, "a /diagnostics status after step 3")
    assert values["rejected_stale"] == "1" and values["accepted"] == "3"
    assert procs.stop(node) == 0
    assert "reading rejected (stale" in node.stdout.read()


# ------------------------------------------------------------------ in-process sweep

PERIOD = 10.0  # s: a stale reading (3 s old) still falls in its own step
T0 = 1_000 * SEC
#: The node under the sweep: every rejection reachable with distinct stamps (see `inject`).
SWEEP_PARAMS = {"policy": POLICY, "step_period": PERIOD, "max_age": 1.0, "max_lead_steps": 8.0, "max_gap_steps": 4,
                "resync_after": 1000, "silence_steps": 3, "use_sim_time": True}
#: The stamp reasons take no step at all; the step is predict-only once a later reading comes.
STAMP_FAULTS = ("future_stamp", "past_stamp", "out_of_order", "out_of_range_stamp", "no_clock")
CONTENT_FAULTS = ("nan", "nan_voltage", "inf", "inf_voltage", "out_of_range", "out_of_range_voltage",
                  "not_present", "unhealthy", "stale")
FAULTS = CONTENT_FAULTS + STAMP_FAULTS
OCV = OcvCurve()


@pytest.fixture
def belief_node():
    with in_process(**SWEEP_PARAMS) as node:
        yield node


class Sweep:
    """Feeds a BeliefNode one event per step period of arrival time and keeps the expected decisions."""

    def __init__(self, node: BeliefNode, rng: np.random.Generator) -> None:
        self.node, self.rng = node, rng
        self.slot = 0  # arrival slot: one step period of the node clock each
        self.next_step = 0  # the step the node waits for (the test's own bookkeeping)
        self.pending = 0  # slots whose step the node has not taken yet (stamp faults)
        self.got: list = []
        self.inputs: list[tuple[float | None, bool]] = []  # what the core controller gets, step by step
        self.injected: dict[str, int] = dict.fromkeys(REJECT_REASONS, 0)
        self.good = 0

    def fraction(self) -> float:
        return float(np.float32(self.rng.uniform(0.05, 1.0)))  # exact in float32, as the message carries it

    def jitter(self) -> int:
        return int(self.rng.uniform(-0.2, 0.2) * SEC)

    def good_reading(self, now: int) -> tuple[BatteryState, float]:
        if self.rng.random() < 0.3:  # the voltage fallback (percentage unknown)
            volts = float(np.float32(OCV.to_voltage(self.rng.uniform(1.0, 99.0))))
            return battery(now + self.jitter(), math.nan, volts), OCV.to_percent(volts)[0]
        f = self.fraction()
        return battery(now + self.jitter(), f), f * 100.0

    def send(self, msg: BatteryState, now: int) -> None:
        self.got += self.node.process(msg, now)

    def take(self, reading: float | None, failsafe: bool = False) -> None:
        """The slot's step is taken now: first the predict-only steps of the slots the node skipped."""
        self.inputs += [(None, False)] * self.pending + [(reading, failsafe)]
        self.next_step += self.pending + 1
        self.pending = 0

    def event(self, kind: str) -> None:
        now = T0 + int(self.slot * PERIOD * SEC)
        self.slot += 1
        if kind == "good":
            msg, percent = self.good_reading(now)
            self.send(msg, now)
            self.take(percent)
            self.good += 1
            return
        if kind == "extra":  # one more reading for the step just taken (oversampling): not a rejection
            self.slot -= 1  # it arrives 1 s after the last slot's reading, within that slot
            stamp = T0 + int((self.next_step - 1) * PERIOD * SEC) + self.jitter()
            self.send(battery(stamp, self.fraction()), now - int(PERIOD * SEC) + SEC)
            return
        reason = "out_of_range" if kind.startswith("out_of_range") else kind.removesuffix("_voltage")
        self.injected[reason] += 1
        f = self.fraction()
        stamp = now + self.jitter()
        msg = {
            "nan": lambda: battery(stamp, math.nan, math.nan),
            "nan_voltage": lambda: battery(stamp, -0.01, 0.0),  # MAVROS "unknown", 0 V: nothing usable
            "inf": lambda: battery(stamp, math.inf),
            "inf_voltage": lambda: battery(stamp, math.nan, math.inf),
            "out_of_range": lambda: battery(stamp, 1.5),
            "out_of_range_voltage": lambda: battery(stamp, math.nan, OCV.cells * 5.0),  # 5 V per cell
            "not_present": lambda: battery(stamp, f, present=False),
            "unhealthy": lambda: battery(stamp, f, power_supply_health=int(self.rng.choice(
                [BatteryState.POWER_SUPPLY_HEALTH_DEAD, BatteryState.POWER_SUPPLY_HEALTH_OVERHEAT,
                 BatteryState.POWER_SUPPLY_HEALTH_COLD, BatteryState.POWER_SUPPLY_HEALTH_UNSPEC_FAILURE]))),
            "stale": lambda: battery(now - 3 * SEC, f),  # its own step, 3 s later than a prompt one
            "future_stamp": lambda: battery(now + 120 * SEC, f),  # 12 periods ahead: beyond max_lead_steps 8
            "past_stamp": lambda: battery(now - 120 * SEC, f),
            "out_of_order": lambda: battery(T0 + int((self.next_step - 2) * PERIOD * SEC) + self.jitter(), f),
            "out_of_range_stamp": lambda: battery(T0 + int((self.next_step + 5) * PERIOD * SEC), f),  # > max_gap 4
            "no_clock": lambda: battery(stamp, f),
        }[kind]()
        self.send(msg, 0 if kind == "no_clock" else now)  # node time 0: sim time without /clock
        if kind in STAMP_FAULTS:
            self.pending += 1
        else:
            self.take(None, failsafe=kind == "unhealthy")

    def expected(self) -> list:
        core = DroneController(PARAMS, policy_from_spec(POLICY, PARAMS, {}), silence_steps=SWEEP_PARAMS["silence_steps"])
        return [core.decide(reading, failsafe=failsafe) for reading, failsafe in self.inputs]

    def check(self) -> None:
        want = self.expected()
        assert [d.step for d in self.got] == list(range(len(want)))
        # The node runs the core's float operations on the same inputs: equal to the last bit (NaN: NaN).
        for got, exp in zip(self.got, want, strict=True):
            assert _fields(got) == _fields(exp), (got, exp)
        assert self.node.rejected == self.injected and self.node.accepted == self.good


def _fields(d) -> tuple:
    return tuple("nan" if isinstance(x, float) and math.isnan(x) else x for x in dataclasses.astuple(d))


def _allowed(kind: str, sweep: Sweep) -> bool:
    if kind == "out_of_order":
        return sweep.next_step >= 2  # a step two behind exists (one behind is `extra`)
    if kind in STAMP_FAULTS:
        return sweep.pending < 3  # the next good reading stays within max_gap_steps (4) of the node's step
    return kind != "extra" or sweep.next_step > 0


@pytest.mark.parametrize("kind", FAULTS)
def test_each_rejection_reason_leaves_the_step_predict_only(belief_node, kind):
    sweep = Sweep(belief_node, np.random.default_rng(7))
    for event in ["good"] * 3 + [kind, "good", "good"]:
        sweep.event(event)
    sweep.check()
    assert not sweep.got[3].accepted and math.isnan(sweep.got[3].reading)
    assert sweep.got[3].failsafe == (kind == "unhealthy")


@pytest.mark.parametrize("seed", range(12))
def test_random_sequences_of_rejections_leave_exactly_the_predict_only_beliefs(belief_node, seed):
    rng = np.random.default_rng(seed)
    sweep = Sweep(belief_node, rng)
    kinds = [*FAULTS, "extra", *["good"] * 6]
    sweep.event("good")  # the first reading anchors the stamp timeline (no stamp is wrong before it)
    for _ in range(60):
        kind = str(rng.choice(kinds))
        while not _allowed(kind, sweep):
            kind = str(rng.choice(kinds))
        sweep.event(kind)
    sweep.event("good")  # the last slots' steps are taken
    sweep.check()
    assert sum(sweep.injected.values()) >= 10
