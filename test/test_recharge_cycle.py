"""The recharge state machine on its own: transitions, ACK timeouts, retries, refusals."""

from __future__ import annotations

import pytest

from msg_adapters import mavlink as mav
from msg_adapters.recharge_cycle import CHARGING, IDLE, LANDING, RESUMING, RETURNING, CycleConfig, RechargeCycle

AP = mav.MAV_AUTOPILOT_ARDUPILOTMEGA


def hb(armed: bool, mode: str = "AUTO", autopilot: int = AP) -> mav.Heartbeat:
    custom = mav.ARDUCOPTER_MODES[mode] if autopilot == AP else 0
    return mav.Heartbeat(armed, custom, 1 | (128 if armed else 0), 4 if armed else 3, autopilot, 2)


def machine(**kw) -> RechargeCycle:
    cfg = CycleConfig(ack_timeout=1.0, max_attempts=3, retry_delay=0.5, land_timeout=30, charge_timeout=10, **kw)
    m = RechargeCycle(cfg)
    m.on_heartbeat(hb(True), 0.0)
    m.on_level(30.0, 0.0)
    return m


def test_full_cycle_with_takeoff():
    m = machine(resume="takeoff", after_takeoff_mode="AUTO")
    assert m.request(50.0, 0.0) and m.state == RETURNING and m.target == 80.0
    cmd = m.tick(0.0)
    assert cmd.command == mav.CMD_NAV_RETURN_TO_LAUNCH and cmd.attempt == 1
    assert m.tick(0.1) is None  # nothing re-sent while in flight
    m.on_ack(mav.CMD_NAV_RETURN_TO_LAUNCH, mav.RESULT_ACCEPTED, 0.2)
    assert m.state == LANDING and m.tick(1.0) is None
    m.on_heartbeat(hb(False, "RTL"), 5.0)
    cmd = m.tick(5.0)
    assert m.state == CHARGING and cmd.command == mav.CMD_BATTERY_RESET and cmd.params[:2] == (1.0, 80.0)
    m.on_ack(mav.CMD_BATTERY_RESET, mav.RESULT_ACCEPTED, 5.1)
    assert m.tick(5.2) is None and m.state == CHARGING  # waits for the autopilot's own reading
    m.on_level(79.0, 5.5)  # within the 2 % tolerance
    cmd = m.tick(5.5)
    assert m.state == RESUMING and cmd.command == mav.CMD_DO_SET_MODE and cmd.params[1] == 4.0  # GUIDED
    m.on_ack(mav.CMD_DO_SET_MODE, mav.RESULT_ACCEPTED, 5.6)
    cmd = m.tick(5.6)
    assert cmd.command == mav.CMD_COMPONENT_ARM_DISARM and cmd.params[0] == 1.0
    m.on_ack(mav.CMD_COMPONENT_ARM_DISARM, mav.RESULT_ACCEPTED, 5.7)
    cmd = m.tick(5.7)
    assert cmd.command == mav.CMD_NAV_TAKEOFF and cmd.params[6] == 10.0
    m.on_ack(mav.CMD_NAV_TAKEOFF, mav.RESULT_ACCEPTED, 5.8)
    cmd = m.tick(5.8)
    assert cmd.command == mav.CMD_DO_SET_MODE and cmd.params[1] == 3.0  # AUTO
    m.on_ack(mav.CMD_DO_SET_MODE, mav.RESULT_ACCEPTED, 5.9)
    assert m.state == IDLE and m.counters.completed == 1 and m.last_outcome == "completed"
    texts = " | ".join(e.text for e in m.events)
    assert "CHARGED" in texts and "completed" in texts


def test_ack_timeout_retries_then_fails():
    m = machine()
    m.request(10.0, 0.0)
    sends = [m.tick(t / 10) for t in range(0, 100)]
    sent = [c for c in sends if c is not None]
    assert [c.attempt for c in sent] == [1, 2, 3]  # one per ack_timeout, bounded
    assert m.state == IDLE and m.counters.failed == 1 and "no ACK after 3 attempts" in m.last_outcome
    assert m.counters.resends == 2


@pytest.mark.parametrize("result", [mav.RESULT_DENIED, mav.RESULT_FAILED, mav.RESULT_UNSUPPORTED, mav.RESULT_CANCELLED])
def test_refusal_is_final(result):
    m = machine()
    m.request(10.0, 0.0)
    m.tick(0.0)
    m.on_ack(mav.CMD_NAV_RETURN_TO_LAUNCH, result, 0.1)
    assert m.state == IDLE and m.counters.failed == 1 and mav.result_name(result) in m.last_outcome
    assert all(m.tick(t) is None for t in (1.0, 5.0, 50.0))  # not retried


def test_temporarily_rejected_and_in_progress():
    m = machine()
    m.request(10.0, 0.0)
    m.tick(0.0)
    m.on_ack(mav.CMD_NAV_RETURN_TO_LAUNCH, mav.RESULT_TEMPORARILY_REJECTED, 0.1)
    assert m.tick(0.5) is None  # retry_delay 0.5 from 0.1
    assert m.tick(0.7).attempt == 2
    m.on_ack(mav.CMD_NAV_RETURN_TO_LAUNCH, mav.RESULT_IN_PROGRESS, 0.8)
    assert m.tick(1.7) is None  # IN_PROGRESS restarted the ACK timer
    m.on_ack(mav.CMD_NAV_RETURN_TO_LAUNCH, mav.RESULT_ACCEPTED, 1.75)
    assert m.state == LANDING


def test_requests_during_a_cycle_are_ignored():
    m = machine()
    assert m.request(10.0, 0.0)
    for t in range(5):
        assert not m.request(40.0, 0.1 * t)
    assert m.counters.started == 1 and m.counters.ignored_requests == 5 and m.target == 40.0
    assert not m.request(0.0, 1.0) and not m.request(float("nan"), 1.0) and not m.request(-3.0, 1.0)
    assert m.counters.ignored_requests == 5  # zero / invalid commands are not requests at all


def test_unexpected_ack_is_counted():
    m = machine()
    m.on_ack(mav.CMD_NAV_LAND, mav.RESULT_ACCEPTED, 0.0)
    m.request(10.0, 0.0)
    m.tick(0.0)
    m.on_ack(mav.CMD_NAV_LAND, mav.RESULT_ACCEPTED, 0.1)
    assert m.state == RETURNING and m.counters.unexpected_acks == 2


def test_wait_timeouts():
    m = machine()
    m.request(10.0, 0.0)
    m.tick(0.0)
    m.on_ack(mav.CMD_NAV_RETURN_TO_LAUNCH, mav.RESULT_ACCEPTED, 0.0)
    m.tick(29.0)
    assert m.state == LANDING
    m.tick(30.5)
    assert m.state == IDLE and "timed out after 30 s" in m.last_outcome


def test_link_loss_freezes_timers_and_resends_once_back():
    m = machine()
    m.request(10.0, 0.0)
    m.tick(0.0)
    m.on_link(False, 0.5)
    assert all(m.tick(t) is None for t in (1.0, 10.0, 100.0))  # nothing sent, no retries burnt
    assert m.state == RETURNING
    m.on_link(True, 100.0)
    cmd = m.tick(100.0)
    assert cmd.command == mav.CMD_NAV_RETURN_TO_LAUNCH and cmd.attempt == 2
    m.on_ack(cmd.command, mav.RESULT_ACCEPTED, 100.1)
    m.on_link(False, 101.0)
    m.on_link(True, 200.0)
    m.tick(200.0)
    assert m.state == LANDING  # the land timeout (30 s) was frozen during the outage
    assert m.counters.started == 1


def test_effect_in_heartbeat_counts_as_ack():
    m = machine(return_method="mode", return_mode="LAND")
    m.request(10.0, 0.0)
    cmd = m.tick(0.0)
    assert cmd.command == mav.CMD_DO_SET_MODE and cmd.params[1] == 9.0
    m.on_heartbeat(hb(True, "LAND"), 0.5)  # the ACK got lost, the mode is set
    assert m.tick(1.1) is None and m.state == LANDING


def test_charging_pad_waits_for_reading():
    m = machine(charge_method="wait")
    m.request(40.0, 0.0)
    m.tick(0.0)
    m.on_ack(mav.CMD_NAV_RETURN_TO_LAUNCH, mav.RESULT_ACCEPTED, 0.1)
    m.on_heartbeat(hb(False), 1.0)
    assert m.tick(1.0) is None and m.state == CHARGING  # no command: the pad charges
    m.on_level(50.0, 3.0)
    assert m.tick(3.0) is None and m.state == CHARGING
    m.on_level(69.0, 6.0)
    m.tick(6.0)
    assert m.state == IDLE and m.counters.completed == 1


def test_unknown_level_targets_full_and_px4_modes():
    m = RechargeCycle(CycleConfig(return_method="mode", return_mode="AUTO.RTL"))
    m.on_heartbeat(hb(True, autopilot=mav.MAV_AUTOPILOT_PX4), 0.0)
    m.request(20.0, 0.0)
    assert m.target == 100.0
    cmd = m.tick(0.0)
    assert cmd.params[:3] == (1.0, 4.0, 5.0)


def test_bad_mode_fails_cleanly():
    m = machine(return_method="mode", return_mode="WARP")
    m.request(10.0, 0.0)
    assert m.tick(0.0) is None and m.state == IDLE and "unknown ArduCopter mode" in m.last_outcome


def test_config_validation():
    with pytest.raises(ValueError, match="return_method"):
        CycleConfig(return_method="teleport")
    with pytest.raises(ValueError, match="ack_timeout"):
        CycleConfig(ack_timeout=0)
    with pytest.raises(ValueError, match="max_attempts"):
        CycleConfig(max_attempts=0)
