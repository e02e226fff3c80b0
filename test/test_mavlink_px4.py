"""PX4 as measured in a real PX4 v1.15.2 SITL (issue 23), one test per finding, on the emulator's PX4
personality (sim/emulated_px4.py), so CI catches a regression without PX4.

Findings: NAV_TAKEOFF's altitude is AMSL; current_battery -100 means "not measured"; SET_MESSAGE_INTERVAL
for MISSION_CURRENT is refused (PX4 streams it itself); BATTERY_RESET is UNSUPPORTED; the pre-arm bit is
only in SYS_STATUS health; AUTO.MISSION without a mission is TEMPORARILY_REJECTED; mission items take
*_INT frames only; PX4's own battery failsafe wins over a recharge_cmd.
"""

from __future__ import annotations

import json
import math
import signal
import socket
import time

import pytest
from mavlink_harness import BIN, SHORT, emulators_fixture, free_port, probe_fixture  # noqa: F401 (fixtures)
from mavlink_harness import start_bridge as start

from drone_energy.autopilot import vehicle as v
from drone_energy.autopilot.recharge_cycle import CycleConfig, RechargeCycle
from drone_energy.autopilot.streams import StreamRequests
from drone_energy.nodes.mavlink_bridge import PARAMETERS, cycle_config
from msg_adapters import mavlink as mav
from msg_adapters import mavlink_vehicle as mv
from msg_adapters.mavlink_wire import mavlink2, mavutil
from sim.autopilot_emulator import PX4_DEFAULTS, Emulator, EmulatorConfig

M = mavlink2
EMULATOR_DEFAULTS = {**SHORT, **PX4_DEFAULTS, "step_period": 100.0}
HOME_ALT = PX4_DEFAULTS["home_alt"]
TAKEOFF, RTL, ARM = M.MAV_CMD_NAV_TAKEOFF, M.MAV_CMD_NAV_RETURN_TO_LAUNCH, M.MAV_CMD_COMPONENT_ARM_DISARM
#: The bridge as docs/guide/mavlink.md configures it for PX4.
PX4_BRIDGE = dict(vehicle="px4", charge_method="wait", return_method="rtl", resume="takeoff", resume_mode="LOITER",
                  after_takeoff_mode="MISSION", takeoff_altitude=5.0)


def defaults(**kw):
    return {p.name: p.default for p in PARAMETERS} | kw


# ---------------------------------------------------------------------- adapters and the cycle, no ROS


def battery_status(current: int, charge_state: int = M.MAV_BATTERY_CHARGE_STATE_OK):
    return M.MAVLink_battery_status_message(
        id=0, battery_function=0, type=1, temperature=32767, voltages=[4050] * 4 + [65535] * 6,
        current_battery=current, current_consumed=-1, energy_consumed=-1, battery_remaining=78, time_remaining=0,
        charge_state=charge_state, voltages_ext=[0] * 4, mode=0, fault_bitmask=0)


def test_current_unknown_stays_unknown_and_a_wrong_sign_never_reads_as_a_charge():
    assert math.isnan(mav.from_battery_status(battery_status(-100)).current)  # PX4 SIH: its -1 A "not measured"
    assert math.isnan(mav.from_battery_status(battery_status(-1)).current)  # MAVLink's unknown
    wrong_sign = mav.from_battery_status(battery_status(-1500))  # a discharge sent with the wrong sign
    assert math.isnan(wrong_sign.current) and wrong_sign.status == mav.STATUS_UNKNOWN
    charging = mav.from_battery_status(battery_status(-1500, M.MAV_BATTERY_CHARGE_STATE_CHARGING))
    assert charging.current == pytest.approx(15.0, abs=1e-9) and charging.status == mav.STATUS_CHARGING
    flying = mav.from_battery_status(battery_status(1500))
    assert flying.current == pytest.approx(-15.0, abs=1e-9) and flying.status == mav.STATUS_DISCHARGING
    sys_status = M.MAVLink_sys_status_message(0, 0, 0, 0, 16200, -100, 78, 0, 0, 0, 0, 0, 0)
    assert math.isnan(mav.from_sys_status(sys_status).current)


def test_prearm_bit_only_in_health_is_read_for_px4():
    bit = M.MAV_SYS_STATUS_PREARM_CHECK
    ready = M.MAVLink_sys_status_message(0, 0, bit, 0, 16200, -100, 78, 0, 0, 0, 0, 0, 0)
    not_ready = M.MAVLink_sys_status_message(0, 0, 0, 0, 16200, -100, 78, 0, 0, 0, 0, 0, 0)
    assert mv.prearm_ready(ready) is None  # the ArduPilot reading: not reported
    assert mv.prearm_ready(ready, health_only=True) is True
    assert mv.prearm_ready(not_ready, health_only=True) is False


def test_home_amsl_from_home_position_or_the_position():
    home = M.MAVLink_home_position_message(473977420, 85455940, 32340, 0, 0, 0, [1, 0, 0, 0], 0, 0, 0, 0)
    pos = M.MAVLink_global_position_int_message(1000, 473977420, 85455940, 47340, 15000, 0, 0, 0, 0)
    assert mv.home_amsl(home) == pytest.approx(32.34, abs=1e-9)
    assert mv.home_amsl(pos) == pytest.approx(32.34, abs=1e-9)  # alt - relative_alt


def test_px4_takeoff_altitude_is_home_amsl_plus_the_relative_one():
    m = RechargeCycle(CycleConfig(takeoff_amsl=True, takeoff_altitude=15.0))
    m.on_home(v.Position(47.397742, 8.545594), amsl=32.34)
    assert m._takeoff_param() == pytest.approx(47.34, abs=0.01)
    m.on_position(v.Position(47.397742, 8.545594), 0.0, home_amsl=99.0)  # HOME_POSITION wins
    assert m._takeoff_param() == pytest.approx(47.34, abs=0.01)
    relative = RechargeCycle(CycleConfig(takeoff_altitude=15.0))  # ArduPilot: relative
    relative.on_home(v.Position(47.397742, 8.545594), amsl=32.34)
    assert relative._takeoff_param() == 15.0
    unknown = RechargeCycle(CycleConfig(takeoff_amsl=True))
    with pytest.raises(ValueError, match="AMSL"):
        unknown._takeoff_param()


def test_px4_takeoff_goes_up_where_it_is():
    cmd, params = mv.encode(v.Request(v.TAKEOFF, (47.34,)), "px4")
    assert cmd == M.MAV_CMD_NAV_TAKEOFF and params[6] == pytest.approx(47.34, abs=1e-6)
    assert all(math.isnan(p) for p in params[3:6])  # yaw, latitude, longitude: NaN is "keep" / "here" for PX4
    _, ardupilot = mv.encode(v.Request(v.TAKEOFF, (15.0,)), "arducopter")
    assert ardupilot[4:6] == (0.0, 0.0)


def test_px4_configuration_rules():
    assert cycle_config(defaults(vehicle="px4", resume_mode="LOITER")).takeoff_amsl
    assert not cycle_config(defaults()).takeoff_amsl
    with pytest.raises(ValueError, match="UNSUPPORTED"):
        cycle_config(defaults(vehicle="px4", charge_method="reset"))


def test_an_expected_stream_refusal_is_a_note_not_a_warning():
    warned, noted = [], []
    s = StreamRequests(1.0, 3, report=warned.append, expected=v.EXPECTED_STREAM_REFUSALS[v.PX4], note=noted.append)
    s.request({"MISSION_CURRENT": 2.0, "HOME_POSITION": 2.0})
    for name in ("MISSION_CURRENT", "HOME_POSITION"):
        assert s.tick(0.0).args[0] == name
        s.on_ack(v.FAILED, 0.0)
    assert len(noted) == 1 and "as expected" in noted[0] and "streams MISSION_CURRENT" in noted[0]
    assert warned == ["SET_MESSAGE_INTERVAL for HOME_POSITION refused: FAILED"]


def test_temporarily_rejected_to_the_end_says_so():
    m = RechargeCycle(CycleConfig(ack_timeout=1.0, max_attempts=2, retry_delay=0.5))
    m.on_heartbeat(v.Heartbeat(True, "MISSION", "ACTIVE", v.PX4), 0.0)
    m.request(30.0, 0.0)
    for t in (0.0, 0.5):
        req = m.tick(t)
        m.on_ack(req.kind, v.TEMPORARILY_REJECTED, t)
    m.tick(1.0)
    assert "RETURN_TO_LAUNCH: TEMPORARILY_REJECTED after 2 attempts" in m.last_outcome


# ---------------------------------------------------------------------- the emulator's PX4 personality


class Gcs:
    """A pymavlink client of the emulator's UDP port."""

    def __init__(self, emu: Emulator) -> None:
        self.m = mavutil.mavlink_connection(f"udpout:127.0.0.1:{emu.udp_sock.getsockname()[1]}", source_system=255)
        self.m.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)

    def recv(self, kind: str, timeout: float = 5.0, cond=lambda m: True):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            msg = self.m.recv_match(type=kind, blocking=True, timeout=0.2)
            if msg is not None and cond(msg):
                return msg
        raise TimeoutError(kind)

    def command(self, cmd: int, *params: float) -> str:
        p = list(params) + [0.0] * (7 - len(params))
        self.m.mav.command_long_send(1, 1, cmd, 0, *p)
        return mv.reply_name(self.recv("COMMAND_ACK", cond=lambda a: a.command == cmd).result)


@pytest.fixture(name="px4")
def px4_fixture():
    started = []

    def make(**kw):
        emu = Emulator(EmulatorConfig.px4(**{**SHORT, "udp_port": 0, **kw})).start()
        started.append(emu)
        return emu, Gcs(emu)

    yield make
    for emu in started:
        emu.stop()


def test_emulated_px4_answers_as_the_real_one(px4):
    emu, gcs = px4(start_flying=False)
    hb = gcs.recv("HEARTBEAT")
    assert hb.autopilot == M.MAV_AUTOPILOT_PX4 and mv.heartbeat(hb) == v.Heartbeat(False, "LOITER", "STANDBY", v.PX4)
    assert gcs.recv("MISSION_CURRENT", timeout=3).seq == 0  # streamed unasked
    assert gcs.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_MISSION_CURRENT, 5e5) == v.FAILED
    for name in ("BATTERY_STATUS", "SYS_STATUS", "GLOBAL_POSITION_INT", "HOME_POSITION"):
        assert gcs.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, getattr(M, f"MAVLINK_MSG_ID_{name}"), 2e5) == v.ACCEPTED
    assert gcs.command(M.MAV_CMD_BATTERY_RESET, 1, 90) == v.UNSUPPORTED
    assert gcs.command(M.MAV_CMD_DO_SET_MISSION_CURRENT, 2) == v.UNSUPPORTED
    assert gcs.command(M.MAV_CMD_DO_SET_MODE, 1, 4, 4) == v.TEMPORARILY_REJECTED  # AUTO.MISSION, no mission
    sys_status = gcs.recv("SYS_STATUS")
    bit = M.MAV_SYS_STATUS_PREARM_CHECK
    assert not sys_status.onboard_control_sensors_present & bit and sys_status.onboard_control_sensors_health & bit
    battery = gcs.recv("BATTERY_STATUS", cond=lambda b: b.battery_remaining >= 0)
    assert battery.current_battery == -100 and sys_status.current_battery in (-1, -100)
    assert gcs.recv("HOME_POSITION").altitude == round(HOME_ALT * 1000)


def test_emulated_px4_takes_off_to_an_amsl_altitude_and_disarms_on_a_relative_one(px4):
    emu, gcs = px4(start_flying=False, preflight_disarm=1.0, takeoff_duration=0.5)
    assert gcs.command(ARM, 1) == v.ACCEPTED
    assert gcs.command(TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, 15.0) == v.ACCEPTED  # 15 m AMSL: underground
    text = gcs.recv("STATUSTEXT", cond=lambda t: "Disarmed" in t.text, timeout=5)
    assert text.text == "Disarmed by auto preflight disarming" and not emu.snapshot()["airborne"]
    assert any("Already higher than takeoff altitude" in t for _, t in emu.events)
    assert gcs.command(ARM, 1) == v.ACCEPTED
    assert gcs.command(TAKEOFF, 0, 0, 0, math.nan, 0, 0, HOME_ALT + 15.0) == v.ACCEPTED  # to latitude 0, longitude 0
    gcs.recv("STATUSTEXT", cond=lambda t: "Disarmed" in t.text, timeout=5)
    assert not emu.snapshot()["airborne"] and any("is not here: no climb" in t for _, t in emu.events)
    assert gcs.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 1e5) == v.ACCEPTED
    assert gcs.command(ARM, 1) == v.ACCEPTED
    assert gcs.command(TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, HOME_ALT + 15.0) == v.ACCEPTED
    pos = gcs.recv("GLOBAL_POSITION_INT", cond=lambda p: p.relative_alt >= 14_900, timeout=5)
    assert pos.alt == pytest.approx((HOME_ALT + 15.0) * 1000, abs=2)
    hb = gcs.recv("HEARTBEAT", cond=lambda h: mv.heartbeat(h).mode == "LOITER")  # PX4's takeoff ends in Hold
    assert mv.heartbeat(hb).armed and emu.snapshot()["airborne"]


def test_emulated_px4_takes_int_frames_only_and_refills_on_disarm(px4):
    emu, gcs = px4(start_flying=False)

    def upload(frame: int) -> int:
        gcs.m.mav.mission_count_send(1, 1, 2, 0)
        while True:
            msg = gcs.recv(["MISSION_REQUEST_INT", "MISSION_ACK"])
            if msg.get_type() == "MISSION_ACK":
                return msg.type
            gcs.m.mav.mission_item_int_send(1, 1, msg.seq, frame, M.MAV_CMD_NAV_WAYPOINT, 0, 1, 0, 0, 0, 0,
                                            473977420, 85455940, 15.0, 0)

    assert upload(M.MAV_FRAME_GLOBAL_RELATIVE_ALT) == M.MAV_MISSION_UNSUPPORTED
    assert any("IGN MISSION_ITEM: Invalid item" in t for _, t in emu.events)
    assert upload(M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT) == M.MAV_MISSION_ACCEPTED
    assert gcs.command(M.MAV_CMD_DO_SET_MODE, 1, 4, 4) == v.ACCEPTED  # a mission now
    emu.set_level(78.0)  # disarmed: PX4's simulated pack is full again within seconds
    deadline = time.monotonic() + 5
    while emu.snapshot()["level"] < 98.0 and time.monotonic() < deadline:
        time.sleep(0.1)
    assert emu.snapshot()["level"] >= 98.0


def test_emulator_command_line_speaks_px4(procs):
    port = free_port(socket.SOCK_DGRAM)
    emu = procs.start([str(BIN / "autopilot_emulator"), "--autopilot", "px4", "--udp", str(port), "--on-ground"])
    m = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=255)
    hb = None
    for _ in range(40):  # the emulator replies to the last sender: say hello until it answers
        m.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        hb = m.recv_match(type="HEARTBEAT", blocking=True, timeout=0.5)
        if hb is not None:
            break
    assert hb is not None and mv.heartbeat(hb) == v.Heartbeat(False, "LOITER", "STANDBY", v.PX4)
    assert procs.stop(emu, signal.SIGINT) == 0
    assert json.loads(emu.stdout.read().strip().splitlines()[-1])["mode"] == "LOITER"


# ---------------------------------------------------------------------- the bridge against it (ROS)




def test_px4_cycle_takes_off_amsl_and_resumes_the_interrupted_item(procs, probe, emulators, wait_until):
    port = free_port()
    emu = emulators(tcp_port=port, seed=41, initial_level=40.0, mission_items=8, item_duration=1.0)
    bridge = start(procs, probe, wait_until, f"tcp:127.0.0.1:{port}", **PX4_BRIDGE)
    wait_until(lambda: probe.diag().get("mission_seq") not in (None, "", "0", "1"), timeout=20, what="item 2 or later")
    probe.command_until(40.0, lambda: emu.commands_of(RTL))
    interrupted = int(wait_until(lambda: probe.diag().get("resume_seq"), what="the interrupted item"))
    wait_until(lambda: "RESUMING" in probe.states, timeout=30, what="RESUMING")
    wait_until(lambda: probe.states[-1] == "IDLE", timeout=30, what="cycle end")
    # the next /diagnostics after the cycle: 10 s was too short once under a 3-worker suite
    d = wait_until(lambda: probe.diag().get("last_outcome") == "completed" and probe.diag(), timeout=40.0,
                   what="completed")
    snap = emu.snapshot()
    assert [c[2] for c in emu.commands_of(TAKEOFF)] == [M.MAV_RESULT_ACCEPTED]
    assert float(d["home_amsl_m"]) == pytest.approx(HOME_ALT, abs=0.01)
    # home 32.34 m AMSL + takeoff_altitude 5 m: PX4 climbs 5 m (a relative 5 would be below the ground)
    assert any("param7 37.34 m AMSL = 5.00 m above home" in t for _, t in emu.events)
    assert snap["mission_sets"][-1][1] == interrupted and snap["mode"] == "MISSION" and snap["airborne"]
    assert snap["battery_resets"] == [] and "MISSION_CURRENT:FAILED" in d["streams_refused"]
    assert all(math.isnan(m.current) for m in probe.battery if m.present)  # -100 cA: unknown, never +1 A
    procs.stop(bridge)
    lines = bridge.stdout.read().splitlines()
    refusals = [line for line in lines if "SET_MESSAGE_INTERVAL for MISSION_CURRENT" in line]
    assert refusals and all("as expected" in line and "WARN" not in line for line in refusals)


def test_px4_own_battery_failsafe_wins_and_a_recharge_cmd_sends_nothing(procs, probe, emulators, wait_until):
    # COM_LOW_BAT_ACT 3 with BAT_CRIT_THR 0.20 of 5000 mAh: PX4 returns at critical by itself.
    port = free_port()
    emu = emulators(tcp_port=port, seed=42, initial_level=25.0, crt_mah=1000.0, low_mah=1500.0, rtl_duration=8.0,
                    mission_items=6)
    start(procs, probe, wait_until, f"tcp:127.0.0.1:{port}", **PX4_BRIDGE)
    emu.set_level(18.0)
    wait_until(lambda: emu.snapshot()["failsafe"] == "CRITICAL", timeout=20, what="PX4's failsafe")
    assert emu.snapshot()["mode"] == "RTL" and emu.snapshot()["airborne"]
    wait_until(lambda: probe.diag().get("autopilot_failsafe"), what="the bridge sees the failsafe")
    sent = len(emu.snapshot()["commands"])
    probe.command_until(40.0, lambda: int(probe.diag().get("recharge_cmd_failsafe", 0)) >= 3, every=0.2)
    d = probe.diag()
    assert len(emu.snapshot()["commands"]) == sent and emu.commands_of(RTL) == []
    assert d["_level"] == "2" and d["autopilot_failsafe"] == "battery CRITICAL, system CRITICAL, mode RTL"
    assert d["cycles_started"] == "0" and emu.snapshot()["mode"] == "RTL"
