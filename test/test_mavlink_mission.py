"""A full mission: the belief_node decides, the bridge carries it out, the emulator flies,
with a link drop and garbage on the way.

    emulator (MAVLink 2, TCP) <-> mavlink_bridge -> battery_state -> belief_node
                                       ^---------------- recharge_cmd ---------'

Every positive recharge_cmd of the belief node either starts exactly one
cycle (RTL, landed, BATTERY_RESET to reading + charge, takeoff) or arrives
while one runs (or in the cool-down after it) and is ignored; the emulator's
battery resets are those cycles.
"""

from __future__ import annotations

import math
import threading
import time

from mavlink_harness import Probe, bridge_args
from ros_probe import exe
from sensor_msgs.msg import BatteryState
from std_msgs.msg import Float32, Float64MultiArray

from msg_adapters.mavlink_wire import mavlink2
from msg_adapters.runtime import parse_belief
from sim.autopilot_emulator import Emulator, EmulatorConfig

PERIOD = 0.5  # s per model step, for the emulator, the bridge and the belief node alike
STEPS = 36


def test_belief_node_decides_and_the_emulator_executes_through_faults(procs, wait_until, dp_table):
    from mavlink_harness import free_port

    ns = "/drone_mission"
    probe = Probe(ns)
    lock = threading.Lock()
    commands: list[tuple[float, float]] = []  # (arrival, % to add), every recharge_cmd
    beliefs: list[dict[str, float]] = []

    def on_cmd(msg: Float32) -> None:
        with lock:
            commands.append((time.monotonic(), float(msg.data)))

    def on_belief(msg: Float64MultiArray) -> None:
        with lock:
            beliefs.append(parse_belief(msg))

    readings: list[tuple[float, float]] = []  # (arrival, %), every reading the bridge published

    def on_battery(msg: BatteryState) -> None:
        if math.isfinite(msg.percentage):
            with lock:
                readings.append((time.monotonic(), round(msg.percentage * 100)))  # whole percents on the wire

    probe.node.create_subscription(Float32, f"{ns}/recharge_cmd", on_cmd, 100)
    probe.node.create_subscription(Float64MultiArray, f"{ns}/belief", on_belief, 100)
    probe.node.create_subscription(BatteryState, f"{ns}/battery_state", on_battery, 100)
    port = free_port()
    emu = Emulator(EmulatorConfig(tcp_port=port, seed=21, initial_level=50.0, step_period=PERIOD, rtl_duration=0.3,
                                  land_duration=0.3, takeoff_duration=0.3, heartbeat_period=0.2)).start()
    try:
        belief_node = procs.start([exe("belief_node"), "--ros-args", "-r", f"__ns:={ns}", "-p", f"policy:={dp_table}",
                     "-p", f"step_period:={PERIOD}", "-p", "battery_qos:=default"])
        wait_until(lambda: probe.node.count_subscribers(f"{ns}/battery_state") > 0, timeout=20, what="belief_node")
        procs.start(bridge_args(ns, f"tcp:127.0.0.1:{port}", step_period=PERIOD, resume="takeoff",
                                takeoff_altitude=5.0, land_timeout=10.0,
                                # a decision taken on a reading from before a cycle's charge can arrive just
                                # after the cycle: the cool-down (6 steps) keeps it from starting a second one
                                cooldown=3.0))
        # Faults mid-mission: the link drops (the TCP client is cut) and, later, garbage arrives.
        wait_until(lambda: len(beliefs) >= 12, timeout=STEPS * PERIOD * 3 + 20, what="step 12")
        emu.drop_link(1.2)
        wait_until(lambda: len(beliefs) >= 22, timeout=STEPS * PERIOD * 3, what="step 22")
        emu.send_garbage(3000)
        emu.send_malformed()
        wait_until(lambda: len(beliefs) >= STEPS, timeout=STEPS * PERIOD * 3, what=f"{STEPS} steps")
        assert procs.stop(belief_node) == 0  # the mission ends; the bridge finishes its cycle
        with lock:
            positive = [(t, a) for t, a in commands if a > 0]
            decided = list(beliefs)
            heard = list(readings)

        def settled():
            x = probe.diag()
            if not x or x["cycle_state"] != "IDLE":
                return None
            started = int(x["cycles_started"])
            done = int(x["cycles_completed"]) + int(x["cycles_failed"]) == started
            return x if done and started + int(x["recharge_cmd_ignored"]) == len(positive) else None

        d = wait_until(settled, timeout=15, what="every command accounted for, the last cycle done")
        snap = emu.snapshot()
    finally:
        emu.stop()
        probe.close()

    started, completed = int(d["cycles_started"]), int(d["cycles_completed"])
    assert int(d["link_losses"]) >= 1 and int(d["bad_data"]) > 0 and d["callback_errors"] == "0"
    print(f"mission: {len(decided)} steps, {len(positive)} positive recharge_cmd, {started} cycles, "
          f"{d['recharge_cmd_ignored']} ignored during cycles, resets {[round(p, 1) for _, p in snap['battery_resets']]}")
    assert started >= 1, "the mission should need at least one recharge"
    assert d["cycles_failed"] == "0" and completed == started
    resets = snap["battery_resets"]
    assert len(resets) == started  # one BATTERY_RESET per cycle: no duplicates
    assert len(emu.commands_of(mavlink2.MAV_CMD_NAV_RETURN_TO_LAUNCH)) == started
    assert len(emu.commands_of(mavlink2.MAV_CMD_NAV_TAKEOFF)) == started
    # Each reset is a positive recharge_cmd of the belief node added to the bridge's latest reading
    # when it arrived (BATTERY_RESET carries it rounded to 0.01, as a float32 param: within 1e-5 below
    # 100). The true level is no yardstick (gauge noise sd 2 % per message: about 10 points at 4 sd
    # with rounding and drain); the readings are: whole percents on the wire, so the target is exact
    # for one of the readings the probe heard around the command (from 2 s before to 1 s after: the
    # bridge may take a reading that arrives after the command's publication, and the probe hears
    # each topic with its own delay on a loaded machine; the value, not the time, is what is tight).
    def targets(arrival: float, add: float) -> set[float]:
        return {round(min(100.0, r + add), 2) for t, r in heard if arrival - 2.0 <= t <= arrival + 1.0}

    for _, percent in resets:
        assert any(abs(percent - t) < 1e-5 for at, add in positive for t in targets(at, add)), (percent, resets)
    # the drone flew the mission: most readings were accepted, and it is back in the air
    accepted = sum(b["accepted"] for b in decided)
    assert accepted >= 0.7 * len(decided)
    assert snap["airborne"] and snap["armed"]  # every cycle ended with the takeoff
    assert snap["level"] > 0.0
