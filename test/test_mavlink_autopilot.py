"""The bridge as a good citizen of the autopilot (issue 13), one test per finding, on the emulator.

The emulator follows ArduCopter on each point (sim/emulated_copter.py): its own battery
failsafe, mission reset on disarm, pre-arm delay after boot, reboots, an analog monitor.
"""

from __future__ import annotations

import math

from mavlink_harness import (  # noqa: F401 (fixtures)
    SHORT,
    bridge_args,
    emulators_fixture,
    free_port,
    probe_fixture,
    start_bridge,
)
from std_srvs.srv import SetBool, Trigger

from msg_adapters.mavlink_wire import mavlink2

EMULATOR_DEFAULTS = {**SHORT, "step_period": 100.0}
RTL, RESET, ARM = mavlink2.MAV_CMD_NAV_RETURN_TO_LAUNCH, mavlink2.MAV_CMD_BATTERY_RESET, mavlink2.MAV_CMD_COMPONENT_ARM_DISARM


start = start_bridge


def test_finding1_the_autopilots_critical_failsafe_wins(procs, probe, emulators, wait_until):
    # BATT_CRT_MAH 750 of 5000 -> LAND, far from home; the landing takes long enough to command during it.
    port = free_port()
    emu = emulators(tcp_port=port, seed=31, initial_level=25.0, crt_mah=750.0, land_duration=6.0)
    start(procs, probe, wait_until, f"tcp:127.0.0.1:{port}")
    emu.set_level(14.0)  # the pack sags below BATT_CRT_MAH
    wait_until(lambda: emu.snapshot()["failsafe"] == "CRITICAL", timeout=20, what="the autopilot's failsafe")
    assert emu.snapshot()["mode"] == "LAND" and emu.snapshot()["airborne"]
    wait_until(lambda: probe.diag().get("autopilot_failsafe"), what="the bridge sees the failsafe")
    probe.command_until(40.0, lambda: int(probe.diag().get("recharge_cmd_failsafe", 0)) >= 3, every=0.2)
    d = probe.diag()
    assert emu.commands_of(RTL) == [] and emu.snapshot()["battery_resets"] == []  # nothing sent against it
    assert d["_level"] == "2" and "autopilot failsafe" in d["_message"] and d["cycles_started"] == "0"
    assert "battery CRITICAL" in d["autopilot_failsafe"] and d["autopilot_system_status"] == "CRITICAL"
    assert "Battery" in d["autopilot_last_warning"]  # "Battery 1 is critical ...", then "Battery failsafe: LAND"
    late = [m for m in probe.battery if m.present][-1]
    assert late.power_supply_health == 3  # DEAD: the autopilot's critical state in battery_state too
    wait_until(lambda: not emu.snapshot()["armed"], timeout=15, what="the failsafe landing")
    assert not emu.snapshot()["at_home"] and emu.commands_of(RTL) == []


def test_finding1_a_cycle_yields_when_the_failsafe_starts(procs, probe, emulators, wait_until):
    port = free_port()
    emu = emulators(tcp_port=port, seed=32, initial_level=40.0, crt_mah=1000.0, rtl_duration=30.0)
    start(procs, probe, wait_until, f"tcp:127.0.0.1:{port}")
    probe.command_until(30.0, lambda: emu.commands_of(RTL))
    wait_until(lambda: "LANDING" in probe.states, what="LANDING")
    emu.set_level(19.0)  # on the way home the pack reaches BATT_CRT_MAH
    wait_until(lambda: emu.snapshot()["failsafe"] == "CRITICAL", timeout=30, what="the failsafe during the return")
    d = wait_until(lambda: probe.diag().get("cycles_yielded") == "1" and probe.diag(), what="yield")
    assert "yielded in LANDING" in d["last_outcome"] and probe.states[-1] == "IDLE"
    sent = len(emu.snapshot()["commands"])
    wait_until(lambda: not emu.snapshot()["armed"], timeout=15, what="the failsafe landing")
    assert len(emu.snapshot()["commands"]) == sent and emu.snapshot()["battery_resets"] == []


def test_finding2_landed_away_waits_for_an_operator_decision(procs, probe, emulators, wait_until):
    port = free_port()
    emu = emulators(tcp_port=port, seed=33, initial_level=30.0, mission_items=4)
    start(procs, probe, wait_until, f"tcp:127.0.0.1:{port}", return_method="land")
    probe.command_until(40.0, lambda: "HELD" in probe.states)
    d = wait_until(lambda: probe.diag().get("cycle_state") == "HELD" and probe.diag(), what="HELD diagnostics")
    assert d["_level"] == "1" and "m from home" in d["charging_site"] and emu.snapshot()["battery_resets"] == []
    assert not emu.snapshot()["at_home"] and not emu.snapshot()["armed"]
    response = probe.call(SetBool, "charge_site_decision", SetBool.Request(data=True))
    assert response.success, response.message
    wait_until(lambda: len(emu.snapshot()["battery_resets"]) == 1 and probe.states[-1] == "IDLE", what="charged")
    assert probe.diag().get("cycles_completed") == "1" or wait_until(lambda: probe.diag()["cycles_completed"] == "1")


def test_finding2_a_reboot_is_not_a_landing(procs, probe, emulators, wait_until):
    port = free_port()
    emu = emulators(tcp_port=port, seed=34, initial_level=30.0, rtl_duration=30.0, arm_delay=20.0)
    start(procs, probe, wait_until, f"tcp:127.0.0.1:{port}", resume="takeoff")
    probe.command_until(40.0, lambda: emu.commands_of(RTL))
    wait_until(lambda: "LANDING" in probe.states, what="LANDING")
    emu.reboot()  # mid-return: the first HEARTBEAT after it reads disarmed
    d = wait_until(lambda: probe.diag().get("cycle_state") == "HELD" and probe.diag(), timeout=20, what="HELD")
    assert d["autopilot_reboots"] == "1" and "rebooted during LANDING" in d["_message"]
    assert emu.snapshot()["battery_resets"] == [] and emu.commands_of(ARM) == []
    response = probe.call(SetBool, "charge_site_decision", SetBool.Request(data=False))
    assert response.success
    d = wait_until(lambda: "aborted by the operator" in probe.diag().get("last_outcome", "") and probe.diag())
    assert emu.snapshot()["battery_resets"] == [] and emu.commands_of(ARM) == []


def test_finding3_resume_waits_for_pre_arm_and_goes_on_at_the_interrupted_item(procs, probe, emulators, wait_until):
    port = free_port()
    emu = emulators(tcp_port=port, seed=35, initial_level=30.0, mission_items=8, item_duration=1.0, arm_delay=8.0)
    start(procs, probe, wait_until, f"tcp:127.0.0.1:{port}", resume="takeoff", after_takeoff_mode="AUTO")
    wait_until(lambda: probe.diag().get("mission_seq") not in (None, "", "0", "1"), timeout=20, what="item 2 or later")
    probe.command_until(40.0, lambda: emu.commands_of(RTL))
    interrupted = int(wait_until(lambda: probe.diag().get("resume_seq"), what="the interrupted item"))
    assert interrupted >= 2
    wait_until(lambda: "RESUMING" in probe.states, timeout=20, what="RESUMING")
    wait_until(lambda: probe.states[-1] == "IDLE", timeout=30, what="cycle end")
    snap = emu.snapshot()
    assert probe.diag()["last_outcome"] == "completed" or wait_until(lambda: probe.diag()["last_outcome"] == "completed")
    assert [c[2] for c in emu.commands_of(ARM)] == [mavlink2.MAV_RESULT_ACCEPTED]  # armed once ready, not before
    assert snap["mission_sets"][-1][1] == interrupted and snap["mode"] == "AUTO" and snap["airborne"]
    assert snap["mission_seq"] >= interrupted
    texts = [t for _, t in emu.events if t.startswith("STATUSTEXT Mission")]
    # After the landing (disarm resets ArduCopter's mission) the mission goes on at the interrupted
    # item and then item by item: the first text after it is that item, the rest follow in order.
    landed = max(i for i, (_, t) in enumerate(emu.events) if t == "landed and disarmed")
    resumed = [t for _, t in emu.events[landed:] if t.startswith("STATUSTEXT Mission")]
    assert resumed, "no mission item after the resume"
    assert resumed == [f"STATUSTEXT Mission: {k} WP" for k in range(interrupted, interrupted + len(resumed))]
    assert "STATUSTEXT Mission: 1 Takeoff" not in texts  # the mission did not start over


def test_finding4_external_is_the_default_and_waits_for_a_confirmation(procs, probe, emulators, wait_until):
    port = free_port()
    emu = emulators(tcp_port=port, seed=36, initial_level=30.0)
    start(procs, probe, wait_until, f"tcp:127.0.0.1:{port}", charge_method="external", charge_timeout=30.0)
    probe.command_until(40.0, lambda: "CHARGING" in probe.states)
    assert emu.snapshot()["battery_resets"] == []  # no gauge rewrite
    response = probe.call(Trigger, "charge_confirm", Trigger.Request())
    assert response.success, response.message
    wait_until(lambda: probe.states[-1] == "IDLE", what="cycle end")
    assert wait_until(lambda: probe.diag().get("cycles_completed") == "1", what="completed")
    assert emu.snapshot()["battery_resets"] == []


def test_finding4_reset_on_a_real_vehicle_warns(procs, probe, emulators, wait_until):
    port = free_port()
    emulators(tcp_port=port, seed=37, initial_level=60.0)
    start(procs, probe, wait_until, f"tcp:127.0.0.1:{port}", charge_method="reset", simulator=False)
    d = wait_until(lambda: "not marked as a simulator" in probe.diag().get("_message", "") and probe.diag(), what="warning")
    assert d["_level"] == "1" and d["link_state"] == "UP"


def test_finding4_wait_on_an_analog_monitor_finishes_with_a_battery_swap(procs, probe, emulators, wait_until):
    port = free_port()
    emu = emulators(tcp_port=port, seed=38, initial_level=30.0, monitor="analog", pad_rate=20.0)
    start(procs, probe, wait_until, f"tcp:127.0.0.1:{port}", charge_method="wait", charge_timeout=60.0)
    d = wait_until(lambda: "analog monitor" in probe.diag().get("_message", "") and probe.diag(), what="the warning")
    assert d["_level"] == "1" and "BATT_MONITOR 4" in d["_message"]  # read from the autopilot at link-up
    probe.command_until(40.0, lambda: "CHARGING" in probe.states)
    wait_until(lambda: emu.snapshot()["level"] >= 80.0, timeout=20, what="the pad charged the pack")
    assert emu.snapshot()["gauge"] < 40.0 and probe.states[-1] == "CHARGING"  # the analog gauge never rises
    emu.reboot(level=100.0)  # a battery swap power-cycles the autopilot; the new boot reads full
    wait_until(lambda: probe.states[-1] == "IDLE", timeout=30, what="charged after the swap")
    d = wait_until(lambda: probe.diag().get("cycles_completed") == "1" and probe.diag(), what="completed")
    assert d["autopilot_reboots"] == "1" and emu.snapshot()["battery_resets"] == []


def test_finding5_commands_are_screened(procs, probe, emulators, wait_until):
    port = free_port()
    emu = emulators(tcp_port=port, seed=39, initial_level=30.0)
    start(procs, probe, wait_until, f"tcp:127.0.0.1:{port}", cooldown=30.0, min_charge=1.0)
    for bad in (math.nan, math.inf, -5.0, 1e-6):
        probe.send(bad)
    d = wait_until(lambda: probe.diag().get("recharge_cmd_invalid") == "3" and probe.diag(), what="counted")
    assert d["recharge_cmd_below_minimum"] == "1" and emu.commands_of(RTL) == []
    probe.command_until(1e9, lambda: emu.commands_of(RTL))
    d = wait_until(lambda: probe.diag().get("recharge_cmd_clipped") == "1" and probe.diag(), what="clipped")
    assert float(d["cycle_target_pct"]) == 100.0
    wait_until(lambda: probe.states[-1] == "IDLE" and "CHARGING" in probe.states, timeout=20, what="cycle end")
    emu.set_level(30.0)
    for _ in range(5):
        probe.send(40.0)  # just after a completed cycle: the cool-down
    d = wait_until(lambda: int(probe.diag().get("recharge_cmd_cooldown", 0)) >= 5 and probe.diag(), what="cool-down")
    assert len(emu.commands_of(RTL)) == 1 and d["cycles_started"] == "1"


def test_finding6_modes_by_name_and_checked_at_start(procs, probe, emulators, wait_until):
    port = free_port()
    emu = emulators(tcp_port=port, seed=40, initial_level=30.0)
    start(procs, probe, wait_until, f"tcp:127.0.0.1:{port}", return_method="mode", return_mode="smart_rtl")
    probe.command_until(40.0, lambda: emu.commands_of(mavlink2.MAV_CMD_DO_SET_MODE))
    wait_until(lambda: emu.snapshot()["mode"] == "SMART_RTL", what="SMART_RTL")
    wait_until(lambda: len(emu.snapshot()["battery_resets"]) == 1, timeout=20, what="the cycle")
    bad = procs.start(bridge_args("/drone_badmode", f"tcp:127.0.0.1:{port}", resume="takeoff", resume_mode="WARP"))
    assert bad.wait(timeout=30) == 2
    out = bad.stdout.read()
    assert "resume_mode: unknown arducopter mode 'WARP'" in out and len(out.strip().splitlines()) == 1


def test_a_pilots_mode_switch_during_the_return_wins(procs, probe, emulators, wait_until):
    """The bridge's return is under way; the pilot flips to LOITER: the cycle stops, nothing more is sent."""
    port = free_port()
    emu = emulators(tcp_port=port, seed=41, initial_level=40.0, rtl_duration=30.0)
    start(procs, probe, wait_until, f"tcp:127.0.0.1:{port}")
    probe.command_until(30.0, lambda: emu.commands_of(RTL))
    wait_until(lambda: emu.snapshot()["mode"] == "RTL", what="RTL")
    wait_until(lambda: "LANDING" in probe.states, what="LANDING")
    emu.pilot_mode("LOITER")
    d = wait_until(lambda: probe.diag().get("cycles_overridden") == "1" and probe.diag(), what="the override")
    assert d["last_outcome"].startswith("overridden in LANDING: mode LOITER") and probe.states[-1] == "IDLE"
    assert d["_level"] == "2" and "overridden" in d["_message"]
    probe.command_until(40.0, lambda: int(probe.diag().get("recharge_cmd_pilot", 0)) >= 3, every=0.2)
    snap = emu.snapshot()  # the belief node asked again and again: refused while the pilot flies
    assert len(emu.commands_of(RTL)) == 1 and snap["airborne"] and not snap["at_home"] and snap["mode"] == "LOITER"
    assert probe.diag()["cycles_started"] == "1" and snap["battery_resets"] == []
