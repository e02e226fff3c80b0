"""sim_node's start-up and gauge parameters change what docs/guide/runtime.md says, on a real SimNode.

The node is built in-process (its own rclpy context) beside a helper node in the same context that plays
the drones' side (belief publisher, reset service, extra subscribers): start-up readiness is then the real
DDS matching, waited for with a timeout. The mission parameters (mode, rate, steps, step_timeout,
silent_timeout, result_file, ...) are run end to end in test_ros_runtime.py.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
import rclpy
import rclpy.task
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from ros_probe import spin_until
from sensor_msgs.msg import BatteryState
from std_msgs.msg import Empty, Float64MultiArray
from std_srvs.srv import Trigger

from drone_energy.config import load_file
from drone_energy.evaluate import Plant, draw
from drone_energy.pads.client import PAD_STEP, PadMission
from drone_energy.pads.onboard import PadDecision
from msg_adapters.battery import OcvCurve, gauge_fraction
from msg_adapters.qos import START_QOS
from msg_adapters.runtime import belief_msg
from sim.sim_node import RESET_RESEND_S, SimNode

SEC = 1_000_000_000


class World:
    """A SimNode and a helper node on one executor (one context)."""

    def __init__(self, wait_until) -> None:
        self._wait_until = wait_until  # conftest's, spinning the executor between checks
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.helper = rclpy.create_node("helper", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.helper)
        self.nodes = [self.helper]

    def sim(self, **params) -> SimNode:
        node = SimNode(context=self.context, parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])
        self.executor.add_node(node)
        self.nodes.append(node)
        return node

    def drone(self, ns: str, battery_readers: int = 1, truth_readers: int = 0, reset: bool = True) -> None:
        """The drone side of `ns`: its belief publisher, reset service and subscribers."""
        h = self.helper
        h.create_publisher(Float64MultiArray, f"{ns}/belief", 10)
        for _ in range(battery_readers):
            h.create_subscription(BatteryState, f"{ns}/battery_state", lambda m: None, 10)
        for _ in range(truth_readers):
            h.create_subscription(Float64MultiArray, f"{ns}/true_level", lambda m: None, 10)
        if reset:
            h.create_service(Trigger, f"{ns}/reset_mission", lambda req, res: setattr(res, "success", True) or res)

    def wait(self, cond, timeout: float = 20.0, what: str = "condition"):
        return spin_until(self.executor, self._wait_until, cond, timeout, what)

    def close(self) -> None:
        self.executor.shutdown()
        for n in self.nodes:
            n.destroy_node()
        rclpy.shutdown(context=self.context)


@pytest.fixture
def world(wait_until):
    w = World(wait_until)
    try:
        yield w
    finally:
        w.close()


def _matched(sim: SimNode, i: int = 0) -> bool:
    """Every endpoint the helper offers is matched at the sim (so a readiness answer is final)."""
    return sim.belief_subs[i].get_publisher_count() >= 1 and sim.reset_clients[i].service_is_ready()


def stamp_ns(msg: BatteryState) -> int:
    return msg.header.stamp.sec * SEC + msg.header.stamp.nanosec


@pytest.mark.parametrize(("extra", "extra_battery", "battery_readers", "truth_readers", "ready"), [
    (0, -1, 1, 0, True),   # the belief node alone
    (1, -1, 1, 1, False),  # extra_subscribers 1: battery_state needs 2 too
    (1, -1, 2, 1, True),
    (1, 0, 1, 1, True),    # extra_battery_subscribers 0: battery_state needs the belief node only
    (0, 2, 2, 0, False),   # 2 more battery_state readers wanted, 1 there
    (0, 2, 3, 0, True),
    (2, -1, 3, 1, False),  # true_level needs 2
])
def test_extra_subscribers_and_extra_battery_subscribers_hold_step_0(world, extra, extra_battery, battery_readers,
                                                                     truth_readers, ready):
    sim = world.sim(drones=1, extra_subscribers=extra, extra_battery_subscribers=extra_battery)
    world.drone("/drone_0", battery_readers, truth_readers)
    world.wait(lambda: _matched(sim) and sim.battery_pubs[0].get_subscription_count() >= battery_readers
               and sim.truth_pubs[0].get_subscription_count() >= truth_readers, what="the helper's endpoints matched")
    assert sim._ready(0) == ready
    if ready:  # and the mission starts (reset, then step 0)
        world.wait(lambda: sim.state == "running", what="step 0")
    else:
        assert sim.state == "waiting"


@pytest.mark.parametrize("reset_nodes", [True, False])
def test_reset_nodes_calls_each_drones_reset_mission_before_step_0(world, reset_nodes):
    calls = []
    sim = world.sim(drones=1, reset_nodes=reset_nodes)
    world.drone("/drone_0", reset=False)
    world.helper.create_service(Trigger, "/drone_0/reset_mission",
                                lambda req, res: calls.append(1) or setattr(res, "success", True) or res)
    world.wait(lambda: sim.state == "running", what="step 0")
    assert len(calls) == (1 if reset_nodes else 0)
    # Without it, a drone with no reset service at all is ready.
    other = world.sim(drones=1, reset_nodes=reset_nodes, namespace_prefix="/noreset_")
    world.drone("/noreset_0", reset=False)
    world.wait(lambda: other.belief_subs[0].get_publisher_count() and other.battery_pubs[0].get_subscription_count(),
               what="the second drone's endpoints")
    assert other._ready(0) == (not reset_nodes)


def test_a_lost_reset_mission_answer_is_asked_again(world):
    """A drone that handled the reset but whose answer never reached the sim (a reply writer not matched yet,
    "failed to send response (timeout)" over a discovery server) must not hold start-up for good: the sim asks
    again after RESET_RESEND_S and starts on the second answer."""
    calls = []
    never = rclpy.task.Future()  # the first request's answer is never sent

    async def reset(req, res):
        calls.append(time.monotonic())
        if len(calls) == 1:
            await never
        res.success = True
        return res

    sim = world.sim(drones=1)
    world.drone("/drone_0", reset=False)
    # reentrant: the second request runs while the first still waits (a mutually exclusive group would hold it)
    world.helper.create_service(Trigger, "/drone_0/reset_mission", reset, callback_group=ReentrantCallbackGroup())
    world.wait(lambda: sim.state == "running", timeout=18.0, what="step 0 after a lost answer")
    assert len(calls) == 2 and calls[1] - calls[0] >= RESET_RESEND_S * 0.9
    assert sim.reset_resent == 1


def test_start_topic_holds_step_0_until_its_message(world):
    sim = world.sim(drones=1, start_topic="/go_now")
    world.drone("/drone_0")
    world.wait(lambda: _matched(sim) and not sim._not_ready(), what="the drone matched")
    for _ in range(20):  # ready, but no start message: still waiting (20 spins, no fixed sleep)
        world.executor.spin_once(timeout_sec=0.01)
    assert sim.state == "waiting" and not sim.go
    pub = world.helper.create_publisher(Empty, "/go_now", START_QOS)
    world.wait(lambda: pub.get_subscription_count(), what="the start topic matched")
    pub.publish(Empty())
    world.wait(lambda: sim.state == "running", what="step 0 after the start message")


def test_without_start_topic_step_0_goes_when_the_drones_are_there(world):
    sim = world.sim(drones=1)
    assert sim.go
    world.drone("/drone_0")
    world.wait(lambda: sim.state == "running", what="step 0")


def test_wait_for_nodes_is_how_long_start_up_waits(world):
    t0 = time.monotonic()
    sim = world.sim(drones=1, wait_for_nodes=0.3)  # no drone comes
    world.wait(lambda: sim.done, timeout=10, what="the start-up to give up")
    assert sim.exit_code == 1 and time.monotonic() - t0 >= 0.3
    patient = world.sim(drones=1, wait_for_nodes=60.0)
    assert 59.0 < patient.deadline - time.monotonic() <= 60.0


@pytest.mark.parametrize(("drones", "prefix"), [(1, "/drone_"), (3, "/uav")])
def test_drones_and_namespace_prefix_name_the_topics(world, drones, prefix):
    sim = world.sim(drones=drones, namespace_prefix=prefix)
    assert [p.topic_name for p in sim.battery_pubs] == [f"{prefix}{i}/battery_state" for i in range(drones)]
    assert [p.topic_name for p in sim.truth_pubs] == [f"{prefix}{i}/true_level" for i in range(drones)]
    assert [c.srv_name for c in sim.reset_clients] == [f"{prefix}{i}/reset_mission" for i in range(drones)]


@pytest.mark.parametrize(("start_stamp", "period"), [(1234.5, 1.0), (50.0, 0.25), (-1.0, 2.0)])
def test_start_stamp_and_step_period_stamp_the_readings(world, start_stamp, period):
    sim = world.sim(drones=1, start_stamp=start_stamp, step_period=period, reset_nodes=False)
    before = time.time()
    sim._start()  # what on_tick does once the drones are there
    first = stamp_ns(sim.messages[0])
    if start_stamp >= 0:
        assert first == int(round(start_stamp * 1e9))
    else:  # negative: the system time when the mission starts
        assert before - 0.01 <= first / 1e9 <= time.time() + 0.01
    sim._advance()  # step 1 (no decision: a straggler charging 0)
    assert stamp_ns(sim.messages[0]) - first == int(round(period * 1e9))


@pytest.mark.parametrize("seed", [0, 5])
def test_seed_and_steps_choose_the_draws(world, seed):
    params, _ = load_file(None)
    sim = world.sim(drones=2, seed=seed, steps=7, reset_nodes=False)
    assert sim.plant.steps == 7
    sim._start()
    want = gauge_fraction(Plant(params, draw(params, 2, seed, steps=7)).reading())
    assert [m.percentage for m in sim.messages] == pytest.approx(want.tolist(), abs=0)
    assert world.sim(drones=1, steps=0).plant.steps == params.horizon  # 0: the model horizon


def test_config_sets_the_model(world, tmp_path):
    cfg = tmp_path / "model.yaml"
    cfg.write_text("model:\n  horizon: 12\n  sd_observation: 3.5\n")
    sim = world.sim(drones=1, config=str(cfg))
    assert sim.params == load_file(cfg)[0] and sim.plant.steps == 12
    assert sim.get_parameter("model.sd_observation").value == 3.5


@pytest.mark.parametrize(("cells", "percent", "volts"), [
    (4, None, None),
    (6, None, None),
    (3, [0.0, 50.0, 100.0], [3.0, 3.6, 4.1]),
])
def test_ocv_parameters_give_the_voltage_field(world, cells, percent, volts):
    extra = {} if percent is None else {"ocv_percent": percent, "ocv_cell_voltage": volts}
    sim = world.sim(drones=2, ocv_cells=cells, reset_nodes=False, **extra)
    sim._start()
    curve = OcvCurve(cells, *(() if percent is None else (tuple(percent), tuple(volts))))
    for m in sim.messages:
        want = float(np.float32(curve.to_voltage(m.percentage * 100)))
        assert m.voltage == pytest.approx(want, rel=1e-6) and math.isfinite(m.voltage)
    assert sim.messages[0].voltage / cells < 4.3  # per cell: the curve's, whatever the cell count


@pytest.mark.parametrize("rate", [5.0, 20.0])
def test_mode_free_steps_at_rate(world, rate):
    sim = world.sim(drones=1, mode="free", rate=rate, reset_nodes=False)
    before = {t.timer_period_ns for t in sim.timers}
    sim._start()
    added = {t.timer_period_ns for t in sim.timers} - before
    assert added == {int(round(1e9 / rate))}  # one step every 1/rate s
    sim.on_rate()
    assert sim.plant.t == 1  # a step with no decision: the drone charges 0 (a straggler)
    lockstep = world.sim(drones=1, mode="lockstep", rate=rate, reset_nodes=False, namespace_prefix="/ls_")
    before = {t.timer_period_ns for t in lockstep.timers}
    lockstep._start()
    assert {t.timer_period_ns for t in lockstep.timers} == before  # lockstep: steps follow the decisions


@pytest.mark.parametrize("resend", [0.0, 0.1])
def test_resend_after_re_sends_a_silent_drones_reading(world, resend):
    sim = world.sim(drones=1, resend_after=resend, step_timeout=30.0, reset_nodes=False)
    sim._start()  # lockstep; the drone never decides
    start = time.monotonic()
    world.wait(lambda: time.monotonic() - start > 0.8, what="0.8 s of silence")
    # 0.1 s, then twice as long each time up to 0.4 s: at 0.1, 0.3, 0.7 s
    assert sim.resent == 0 if resend == 0 else 2 <= sim.resent <= 4
    assert sim.plant.t == 0  # step_timeout (30 s) has not passed


@pytest.mark.parametrize("ack", [0.5, 3.0])
def test_ack_timeout_bounds_the_wait_at_the_end(world, ack):
    sim = world.sim(drones=1, steps=1, ack_timeout=ack)
    world.drone("/drone_0")
    world.wait(lambda: sim.state == "running", what="step 0")
    sim._advance()  # the last step: the drones are reset, their answers awaited at most ack_timeout
    assert sim.state == "ending" and ack - 0.1 < sim.end_deadline - time.monotonic() <= ack
    world.wait(lambda: sim.done, what="the end")


@pytest.mark.parametrize("pads", [False, True])
def test_pads_makes_the_batteries_follow_each_drones_pad_mode(world, pads):
    sim = world.sim(drones=1, pads=pads, reset_nodes=False)
    assert isinstance(sim.plant, PadMission) == pads
    sim._start()
    before = float(sim.plant.x[0])
    # The drone says it charges 10 points on a pad this step (pad_mode 3)
    d = PadDecision(0, 50.0, True, 50.0, 1.0, 10.0, 0, False, kind=PAD_STEP, bought=10.0, release=False)
    sim.on_belief(0, belief_msg(d))  # the only drone decided: the step is applied
    assert sim.plant.t == 1
    gained = float(sim.plant.x[0]) - before
    if pads:  # on the pad: the charge, and nothing consumed
        assert gained == pytest.approx(10.0, abs=1e-9)
    else:  # pad_mode ignored: a flying step, the charge less the step's consumption
        assert gained < 10.0 - 1e-6
