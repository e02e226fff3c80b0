"""The ROS 2 runtime on real rclpy: belief_node and sim_node as separate processes.

Each test runs nodes through lib/drone_energy/<exe> (what `ros2 run` starts),
on the session's own ROS_DOMAIN_ID with localhost discovery, and waits on
conditions, never fixed sleeps.
"""

from __future__ import annotations

import json
import math
import signal
import time
from pathlib import Path

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.qos import QoSProfile
from ros_probe import BELIEF_READER_QOS, exe
from sensor_msgs.msg import BatteryState
from std_msgs.msg import Float32, Float64MultiArray
from std_srvs.srv import Trigger

from drone_energy.config import load_file
from drone_energy.evaluate import Plant, draw, simulate
from drone_energy.onboard import Decision, DroneController, missions_with_late_steps
from drone_energy.policies import TablePolicy, policy_from_spec
from msg_adapters.battery import DEFAULT_OCV_CELL_VOLTAGE, DEFAULT_OCV_PERCENT, fill_battery_state, gauge_channel
from msg_adapters.runtime import belief_msg, parse_belief

NAN, INF = math.nan, math.inf
SEC = 1_000_000_000


@pytest.fixture
def table(dp_table):
    return dp_table


def diag_values(msg: DiagnosticArray) -> tuple[bytes, dict[str, str]]:
    status = msg.status[0]
    return status.level, {kv.key: kv.value for kv in status.values}


def start_belief_node(procs, ns: str, *params: str):
    args = [exe("belief_node"), "--ros-args", "-r", f"__ns:={ns}"]
    for p in params:
        args += ["-p", p]
    return procs.start(args)


def battery(stamp_ns: int, percentage: float, voltage: float) -> BatteryState:
    msg = BatteryState()
    fill_battery_state(msg, stamp_ns, percentage, voltage)
    return msg


def test_decisions_equal_the_core_bit_for_bit_and_every_bad_reading_is_counted(probe, procs):
    # Published in a burst, like a replay faster than real time: stamps only number the steps (max_lead_steps 0).
    node = start_belief_node(procs, "/drone_0", "battery_qos:=default", "miss_after:=0.0", "max_lead_steps:=0.0",
                             "diagnostics_period:=0.2")
    pub = probe.node.create_publisher(BatteryState, "/drone_0/battery_state", QoSProfile(depth=100))
    beliefs = probe.collect(Float64MultiArray, "/drone_0/belief", BELIEF_READER_QOS)
    cmds = probe.collect(Float32, "/drone_0/recharge_cmd")
    diags = probe.collect(DiagnosticArray, "/diagnostics")
    probe.wait(lambda: pub.get_subscription_count() and probe.node.count_publishers("/drone_0/belief")
               and probe.node.count_publishers("/drone_0/recharge_cmd"), 30, "belief_node to come up")

    def ocv(v: float) -> float:
        return float(np.interp(float(np.float32(v)) / 4, DEFAULT_OCV_CELL_VOLTAGE, DEFAULT_OCV_PERCENT))

    # (step, percentage, voltage, what the node must make of it)
    sequence = [
        (0, 0.52, NAN, "ok"),  # 20 s old: its stamp starts the mission and its delay is the stamp clock's offset
        (1, 0.50, NAN, "ok"),
        (12, 0.47, NAN, "ok"),  # steps 2..11 never came: predict-only (and the silence failsafe)
        (13, 0.4433, NAN, "ok"),
        (14, NAN, 4 * 3.80, "volt"),  # percentage unknown: the OCV curve
        (15, -0.01, 4 * 3.77, "volt"),  # MAVROS "unknown"
        (16, NAN, NAN, "nan"),
        (17, -0.01, 0.0, "nan"),
        (18, INF, 15.0, "inf"),
        (19, NAN, INF, "inf"),
        (20, 1.2, 15.0, "out_of_range"),
        (21, NAN, 30.0, "out_of_range"),
        (21, 0.30, NAN, "extra"),  # another reading for the step just taken: not used, not a rejection
        (19, 0.30, NAN, "out_of_order"),  # an older step: dropped
        (21 + 5000, 0.30, NAN, "out_of_range"),  # absurd stamp, beyond max_gap_steps: dropped
        (22, 0.31, NAN, "ok"),
        (25, 0.29, NAN, "ok"),  # steps 23, 24 missing
        (26, 1.0, NAN, "ok"),
        (27, 0.0, NAN, "ok"),
    ] + [(28 + k, 0.40 - 0.035 * k, NAN, "ok") for k in range(12)]

    params, options = load_file(None)
    # The node's defaults: dp solved under the shipped per-step chance constraint (max_risk 1e-3).
    controller = DroneController(params, policy_from_spec("dp", params, {**options, "max_risk": 0.001}))
    base = time.time_ns() - 20 * SEC
    taken = 0
    for step, pct, volt, kind in sequence:
        stamp = base + step * SEC + (SEC // 4 if step % 3 == 1 else 0)  # off-grid stamps round to the step
        pub.publish(battery(stamp, pct, volt))
        if kind in ("out_of_order", "extra") or step > 1000:
            continue
        while controller.step < step:
            controller.decide(None)
        value = float(np.float32(pct)) * 100.0 if kind == "ok" else ocv(volt) if kind == "volt" else None
        controller.decide(value)
        taken = step + 1
        probe.wait(lambda n=taken: len(beliefs) >= n, 20, f"the decision of step {step}")

    got = [parse_belief(m) for m in beliefs]
    assert [int(b["step"]) for b in got] == list(range(taken))
    for b, d in zip(got, controller.decisions, strict=True):
        assert (b["mean"], b["variance"], b["charge"]) == (d.mean, d.var, d.charge)  # exact
        assert (bool(b["accepted"]), int(b["missed_in_a_row"]), bool(b["failsafe"])) == (
            d.accepted, d.missed_in_a_row, d.failsafe)
        assert b["reading"] == d.reading or (math.isnan(b["reading"]) and math.isnan(d.reading))
    assert any(d.failsafe for d in controller.decisions) and any(d.charge > 0 for d in controller.decisions)
    probe.wait(lambda: len(cmds) >= taken, 10, "every recharge_cmd")
    assert [m.data for m in cmds] == [float(np.float32(d.charge)) for d in controller.decisions]

    def final_diag():
        for m in reversed(diags):
            level, values = diag_values(m)
            if values.get("step") == str(taken):
                return level, values
        return None

    level, values = probe.wait(final_diag, 10, "diagnostics of the last step")
    assert {k: int(values[f"rejected_{k}"]) for k in ("nan", "inf", "out_of_range", "stale", "out_of_order")} == {
        "nan": 2, "inf": 2, "out_of_range": 3, "stale": 0, "out_of_order": 1}
    assert int(values["extra"]) == 1
    assert int(values["missed_steps"]) == 12 and int(values["accepted"]) == sum(
        k in ("ok", "volt") for _, _, _, k in sequence)
    assert float(values["mean"]) == controller.decisions[-1].mean and "s" in values and "S" in values
    assert level in (DiagnosticStatus.OK, DiagnosticStatus.WARN)
    assert procs.stop(node, signal.SIGTERM) == 0


def test_silence_failsafe_watchdog_and_reset_service(probe, procs):
    node = start_belief_node(procs, "/drone_3", "battery_qos:=default", "step_period:=0.1", "miss_after:=1.5", "silence_steps:=4",
                             "policy:=static:30,80", "diagnostics_period:=0.1")
    pub = probe.node.create_publisher(BatteryState, "/drone_3/battery_state", 10)
    beliefs = probe.collect(Float64MultiArray, "/drone_3/belief", BELIEF_READER_QOS)
    diags = probe.collect(DiagnosticArray, "/diagnostics")
    reset = probe.node.create_client(Trigger, "/drone_3/reset_mission")
    probe.wait(lambda: pub.get_subscription_count() and reset.service_is_ready(), 30, "belief_node to come up")

    pub.publish(battery(time.time_ns(), 0.6, NAN))
    probe.wait(lambda: len(beliefs) >= 6, 20, "predict-only steps from the watchdog")
    got = [parse_belief(m) for m in beliefs[:6]]
    params, _ = load_file(None)
    controller = DroneController(params, policy_from_spec("static:30,80", params), silence_steps=4)
    expected = [controller.decide(float(np.float32(0.6)) * 100.0)] + [controller.decide(None) for _ in range(5)]
    assert [(b["step"], b["charge"], b["variance"]) for b in got] == [(d.step, d.charge, d.var) for d in expected]
    assert [bool(b["failsafe"]) for b in got] == [False, False, False, False, True, True]
    assert got[4]["charge"] == 100.0 - got[4]["mean"]  # the failsafe charges to full
    probe.wait(lambda: any(m.status[0].level == DiagnosticStatus.ERROR for m in diags), 10, "an ERROR diagnostic")

    future = reset.call_async(Trigger.Request())
    probe.wait(future.done, 10, "reset_mission")
    assert future.result().success
    beliefs.clear()
    pub.publish(battery(time.time_ns(), 0.55, NAN))
    probe.wait(lambda: any(parse_belief(m)["accepted"] for m in beliefs), 10, "the first step of the new mission")
    first = next(parse_belief(m) for m in beliefs if parse_belief(m)["accepted"])
    assert first["step"] == 0.0 and first["reading"] == float(np.float32(0.55)) * 100.0
    assert procs.stop(node, signal.SIGINT) == 0


def test_bad_parameters_fail_with_a_clear_error(procs):
    proc = start_belief_node(procs, "/drone_9", "policy:=static:90,10")
    out, _ = proc.communicate(timeout=30)
    assert proc.returncode == 2 and "belief_node: error: policy 'static:90,10'" in out


def test_lockstep_mission_costs_equal_the_offline_evaluator(procs, table, tmp_path):
    """One sim_node and 3 belief_nodes, separate processes: the costs are the evaluator's, exactly."""
    seed, drones = 11, 3
    nodes = [start_belief_node(procs, f"/drone_{i}", f"policy:={table}") for i in range(drones)]
    result = tmp_path / "result.json"
    sim = procs.start([exe("sim_node"), "--ros-args", "-p", f"drones:={drones}", "-p", f"seed:={seed}",
                       "-p", f"result_file:={result}", "-p", "step_timeout:=30.0"])
    out, _ = sim.communicate(timeout=180)
    assert sim.returncode == 0, out
    got = json.loads(result.read_text())
    params, _ = load_file(None)
    costs, counters, _ = simulate(params, TablePolicy.load(table, expect=params), draw(params, drones, seed),
                                  channel=gauge_channel)
    assert [d["discounted_cost"] for d in got["per_drone"]] == costs.tolist()
    assert [d["recharges"] for d in got["per_drone"]] == counters["recharges"].tolist()
    assert all(d["stragglers"] == 0 for d in got["per_drone"])
    assert "mission done: 3 drones, 50 steps, seed 11" in out
    for n in nodes:
        assert procs.stop(n, signal.SIGINT) == 0


def test_lockstep_reports_a_straggler_and_never_misattributes_its_late_decisions(procs, table, tmp_path, probe):
    """drone_1 (played by the test) skips step 3 and answers it late: the sim times out, charges it 0,
    counts the straggler and the late decision, and applies nothing of it to step 4."""
    seed, drones, steps, period = 5, 2, 8, SEC
    node0 = start_belief_node(procs, "/drone_0", f"policy:={table}")
    readings = probe.collect(BatteryState, "/drone_1/battery_state", QoSProfile(depth=50))
    belief_pub = probe.node.create_publisher(Float64MultiArray, "/drone_1/belief", 50)
    probe.node.create_service(Trigger, "/drone_1/reset_mission", lambda req, res: setattr(res, "success", True) or res)
    result = tmp_path / "result.json"
    sim = procs.start([exe("sim_node"), "--ros-args", "-p", f"drones:={drones}", "-p", f"seed:={seed}",
                       "-p", f"steps:={steps}", "-p", "step_timeout:=1.0", "-p", "resend_after:=0.2",
                       "-p", f"result_file:={result}"])
    charges = {t: 0.0 for t in range(steps)} | {5: 10.0}

    def decide(step: int, charge: float) -> None:
        d = Decision(step, 50.0, True, 50.0, 1.0, charge, 0, False)
        belief_pub.publish(belief_msg(d))

    def step_of(m: BatteryState) -> int:
        return round((m.header.stamp.sec * SEC + m.header.stamp.nanosec - start) / period)

    probe.wait(lambda: readings, 60, "the sim's first reading")
    start = readings[0].header.stamp.sec * SEC + readings[0].header.stamp.nanosec
    for t in range(steps):
        probe.wait(lambda t=t: any(step_of(m) == t for m in readings), 30, f"the reading of step {t}")
        if t == 3:
            continue  # a straggler: the sim must time out on this step
        if t == 4:
            decide(3, 50.0)  # late: step 3 is already applied; must not become step 4's charge
        decide(t, charges[t])
    out, _ = sim.communicate(timeout=60)
    assert sim.returncode == 0, out
    got = json.loads(result.read_text())["per_drone"]
    assert (got[1]["stragglers"], got[1]["late_decisions"], got[1]["recharges"]) == (1, 1, 1)
    assert got[0]["stragglers"] == 0 and "step 3: no decision from /drone_1" in out
    params, _ = load_file(None)
    d = draw(params, drones, seed, steps=steps)
    _, _, traj = simulate(params, TablePolicy.load(table, expect=params), d, keep=True, channel=gauge_channel)
    plant = Plant(params, d)
    for t in range(steps):
        plant.apply(np.array([traj.action[0, t], charges[t] if t != 3 else 0.0]))
    assert [g["discounted_cost"] for g in got] == plant.discounted.tolist()
    assert procs.stop(node0, signal.SIGINT) == 0


def test_free_running_mission(procs, table, tmp_path):
    """Free-running at 5 Hz: the costs are those of the drones' decisions, with 0 at each straggler step."""
    seed, drones, steps = 3, 2, 15
    nodes = [start_belief_node(procs, f"/drone_{i}", f"policy:={table}", "battery_qos:=default") for i in range(drones)]
    result = tmp_path / "result.json"
    sim = procs.start([exe("sim_node"), "--ros-args", "-p", f"drones:={drones}", "-p", f"seed:={seed}",
                       "-p", "mode:=free", "-p", "rate:=5.0", "-p", f"steps:={steps}", "-p", f"result_file:={result}"])
    out, _ = sim.communicate(timeout=120)
    assert sim.returncode == 0, out
    got = json.loads(result.read_text())
    assert got["mode"] == "free" and got["steps"] == steps
    params, _ = load_file(None)
    policy = TablePolicy.load(table, expect=params)
    late = [set(d["straggler_steps"]) for d in got["per_drone"]]
    costs, _ = missions_with_late_steps(params, policy, draw(params, drones, seed, steps=steps), late,
                                        channel=gauge_channel)
    assert [d["discounted_cost"] for d in got["per_drone"]] == costs.tolist()
    assert [d["stragglers"] for d in got["per_drone"]] == [len(s) for s in late]
    for n in nodes:
        assert procs.stop(n, signal.SIGTERM) == 0


def catches_sigterm(pid: int) -> bool:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("SigCgt:"):
            return bool(int(line.split()[1], 16) & (1 << (signal.SIGTERM - 1)))
    return False


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_nodes_exit_0_on_a_signal_while_starting_and_while_waiting(procs, probe, sig):
    early = [procs.start([exe(name), "--ros-args", "-r", "__ns:=/early"]) for name in ("sim_node", "belief_node")]
    # Signalled while still importing: once the entry point catches SIGTERM (before that the
    # interpreter itself is starting and no Python code can help).
    probe.wait(lambda: all(catches_sigterm(p.pid) for p in early), 10, "the entry points' signal handlers")
    codes = [procs.stop(p, sig) for p in early]
    assert codes == [0, 0], [p.stdout.read() for p in early]
    sim = procs.start([exe("sim_node"), "--ros-args", "-p", "drones:=2", "-p", "namespace_prefix:=/nobody_"])
    probe.wait(lambda: "sim_node" in probe.node.get_node_names(), 30, "sim_node in the graph")
    assert procs.stop(sim, sig) == 0


def test_a_silent_drone_stalls_each_step_only_for_silent_timeout(procs, table, tmp_path, probe):
    """drone_1 (played by the test) is silent for steps 2-5, as out of radio range: the sim waits the full
    step_timeout for step 2, then only silent_timeout for each step it stays silent; from step 6 it answers."""
    drones, steps = 2, 9
    # As the swarm runner starts it in lockstep: no wall-clock watchdog while the sim waits 3 s for drone_1.
    node0 = start_belief_node(procs, "/drone_0", f"policy:={table}", "miss_after:=0.0", "max_lead_steps:=0.0")
    readings = probe.collect(BatteryState, "/drone_1/battery_state", QoSProfile(depth=50))
    belief_pub = probe.node.create_publisher(Float64MultiArray, "/drone_1/belief", 50)
    probe.node.create_service(Trigger, "/drone_1/reset_mission", lambda req, res: setattr(res, "success", True) or res)
    result = tmp_path / "result.json"
    sim = procs.start([exe("sim_node"), "--ros-args", "-p", f"drones:={drones}", "-p", f"steps:={steps}",
                       "-p", "step_timeout:=3.0", "-p", "silent_timeout:=0.3", "-p", "resend_after:=0.1",
                       "-p", f"result_file:={result}"])
    probe.wait(lambda: readings, 60, "the sim's first reading")
    start = readings[0].header.stamp.sec * SEC + readings[0].header.stamp.nanosec
    first_seen: dict[int, float] = {}

    def seen(t: int) -> bool:
        for m in readings:
            k = round((m.header.stamp.sec * SEC + m.header.stamp.nanosec - start) / SEC)
            first_seen.setdefault(k, time.monotonic())
        return t in first_seen

    for t in range(steps):
        probe.wait(lambda t=t: seen(t), 30, f"the reading of step {t}")
        if not 2 <= t <= 5:
            belief_pub.publish(belief_msg(Decision(t, 50.0, True, 50.0, 1.0, 0.0, 0, False)))
    out, _ = sim.communicate(timeout=60)
    assert sim.returncode == 0, out
    got = json.loads(result.read_text())["per_drone"]
    assert got[1]["straggler_steps"] == [2, 3, 4, 5] and got[0]["stragglers"] == 0, out
    assert first_seen[3] - first_seen[2] > 2.5  # step 2: drone_1 answered step 1, so the full step_timeout
    assert first_seen[6] - first_seen[3] < 6.0  # steps 3-5: 3 x silent_timeout, not 3 x step_timeout (9 s)
    assert procs.stop(node0, signal.SIGINT) == 0
