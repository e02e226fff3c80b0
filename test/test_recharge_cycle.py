"""The recharge state machine on its own (no ROS, no MAVLink): transitions, ACKs, retries,
refusals, request screening, the autopilot's failsafe, charging sites, reboots, resume."""

from __future__ import annotations

import math

import pytest

from drone_energy.autopilot import vehicle as v
from drone_energy.autopilot.recharge_cycle import (
    CHARGING,
    HELD,
    IDLE,
    LANDING,
    RESUMING,
    RETURNING,
    CycleConfig,
    RechargeCycle,
)
from drone_energy.autopilot.site import SiteCheck, distance_m, parse_pads

AP = v.ARDUPILOT
HOME = v.Position(-35.363262, 149.165237)
AWAY = v.Position(-35.363262, 149.167237)  # about 180 m east


def hb(armed: bool, mode: str = "AUTO", state: str = "", autopilot: str = AP) -> v.Heartbeat:
    return v.Heartbeat(armed, mode, state or ("ACTIVE" if armed else "STANDBY"), autopilot)


class Drive:
    """A cycle with a clock of boot samples: landing needs a time_boot_ms sample after the disarm."""

    def __init__(self, **kw) -> None:
        kw = {"ack_timeout": 1.0, "max_attempts": 3, "retry_delay": 0.5, "land_timeout": 30, "charge_timeout": 10,
              "charge_method": "reset", "cooldown": 0.0, **kw}
        self.m = RechargeCycle(CycleConfig(**kw))
        self.m.on_heartbeat(hb(True), 0.0)
        self.m.on_battery(30.0, "OK", 0.0)
        self.m.on_home(HOME)
        self.m.on_position(AWAY)
        self.boot_ms = 100_000.0

    def sample(self, now: float) -> None:
        self.boot_ms += 100.0
        self.m.on_boot_ms(self.boot_ms, now)

    def land(self, now: float, where: v.Position = HOME) -> None:
        self.m.on_position(where)
        self.m.on_heartbeat(hb(False, "RTL"), now)
        self.sample(now + 0.05)

    def accept(self, now: float) -> v.Request:
        req = self.m.tick(now)
        assert req is not None, self.m.state
        self.m.on_ack(req.kind, v.ACCEPTED, now)
        return req


def test_full_cycle_resumes_the_interrupted_mission_item():
    d = Drive(resume="takeoff", after_takeoff_mode="AUTO")
    m = d.m
    m.on_mission_current(4)
    started, _, _ = m.request(50.0, 0.0)
    assert started and m.state == RETURNING and m.target == 80.0 and m.resume_seq == 4
    req = m.tick(0.0)
    assert req.kind == v.RETURN_TO_LAUNCH and req.attempt == 1
    assert m.tick(0.1) is None  # nothing re-sent while in flight
    m.on_ack(v.RETURN_TO_LAUNCH, v.ACCEPTED, 0.2)
    assert m.state == LANDING
    m.on_heartbeat(hb(False, "RTL"), 5.0)  # disarmed, but no boot-time sample after it yet
    assert m.tick(5.0) is None and m.state == LANDING
    m.on_mission_current(0)  # ArduCopter resets the mission on disarm
    d.land(5.1)
    req = m.tick(5.2)
    assert m.state == CHARGING and req.kind == v.BATTERY_RESET and req.args == (1, 80.0)
    m.on_ack(v.BATTERY_RESET, v.ACCEPTED, 5.3)
    assert m.tick(5.4) is None and m.state == CHARGING  # waits for the autopilot's own reading
    m.on_battery(79.0, "OK", 5.5)  # within the 2 % tolerance
    assert m.tick(5.5) is None and m.state == RESUMING  # ready to arm: not reported yet
    m.on_ready(True)
    assert [d.accept(6.0 + i / 10).kind for i in range(3)] == [v.SET_MODE, v.ARM, v.TAKEOFF]
    m.on_position(HOME, altitude=3.0)
    assert m.tick(6.5) is None  # ArduCopter refuses AUTO on the ground: the climb comes first
    m.on_position(HOME, altitude=8.5)  # 80 % of the 10 m takeoff
    req = m.tick(7.0)
    assert req.kind == v.SET_MISSION_CURRENT and req.args == (4,)
    m.on_ack(req.kind, v.ACCEPTED, 7.1)
    req = m.tick(7.2)
    assert req.kind == v.SET_MODE and req.args == ("AUTO",)
    m.on_ack(req.kind, v.ACCEPTED, 7.3)
    assert m.state == IDLE and m.counters.completed == 1 and m.last_outcome == "completed"
    texts = " | ".join(e.text for e in m.events)
    assert "CHARGED" in texts and "mission item 4" in texts and "landed at a charging site" in texts


def test_px4_resumes_the_mission_item_without_an_ack():
    """PX4 takes MISSION_SET_CURRENT as a message: no ACK, MISSION_CURRENT shows the effect."""
    d = Drive(resume="takeoff", resume_mode="LOITER", after_takeoff_mode="MISSION", mission_mode="MISSION")
    m = d.m
    m.on_heartbeat(hb(True, "MISSION", autopilot=v.PX4), 0.0)
    m.on_mission_current(5)
    m.request(40.0, 0.0)
    d.accept(0.0)
    d.land(1.0)
    d.accept(1.1)
    m.on_battery(70.0, "OK", 1.2)
    m.on_ready(True)
    assert [d.accept(2.0 + i / 10).kind for i in range(3)] == [v.SET_MODE, v.ARM, v.TAKEOFF]
    m.on_position(HOME, altitude=9.0)
    req = m.tick(3.0)
    assert req.kind == v.SET_MISSION_CURRENT and req.args == (5,)
    m.on_mission_current(5)  # no ACK comes; the next MISSION_CURRENT shows it
    req = m.tick(4.1)  # after ack_timeout: the effect counts as the ACK
    assert req.kind == v.SET_MODE and req.args == ("MISSION",)


def test_ack_timeout_retries_then_fails():
    m = Drive().m
    m.request(10.0, 0.0)
    sent = [r for r in (m.tick(t / 10) for t in range(100)) if r is not None]
    assert [r.attempt for r in sent] == [1, 2, 3]  # one per ack_timeout, bounded
    assert m.state == IDLE and m.counters.failed == 1 and "no ACK after 3 attempts" in m.last_outcome
    assert m.counters.resends == 2


@pytest.mark.parametrize("reply", [v.DENIED, v.FAILED, v.UNSUPPORTED, v.CANCELLED])
def test_refusal_is_final(reply):
    m = Drive().m
    m.request(10.0, 0.0)
    m.tick(0.0)
    m.on_ack(v.RETURN_TO_LAUNCH, reply, 0.1)
    assert m.state == IDLE and m.counters.failed == 1 and reply in m.last_outcome
    assert all(m.tick(t) is None for t in (1.0, 5.0, 50.0))  # not retried


def test_temporarily_rejected_and_in_progress():
    m = Drive().m
    m.request(10.0, 0.0)
    m.tick(0.0)
    m.on_ack(v.RETURN_TO_LAUNCH, v.TEMPORARILY_REJECTED, 0.1)
    assert m.tick(0.5) is None  # retry_delay 0.5 from 0.1
    assert m.tick(0.7).attempt == 2
    m.on_ack(v.RETURN_TO_LAUNCH, v.IN_PROGRESS, 0.8)
    assert m.tick(1.7) is None  # IN_PROGRESS restarted the ACK timer
    m.on_ack(v.RETURN_TO_LAUNCH, v.ACCEPTED, 1.75)
    assert m.state == LANDING


def test_commands_are_screened_and_counted():
    """Finding 5: NaN/inf/negative counted, tiny ignored, huge clipped, one cycle at a time, a cool-down."""
    d = Drive(cooldown=30.0, min_charge=1.0)
    m, r = d.m, d.m.counters.requests
    for bad in (math.nan, math.inf, -math.inf, -3.0):
        started, note, level = m.request(bad, 0.0)
        assert not started and level == "warn" and "not a finite charge" in note
    assert r.invalid == 4
    assert m.request(0.0, 0.0) == (False, "", "")  # "keep flying": not counted at all
    assert not m.request(1e-6, 0.0)[0] and r.below_minimum == 1
    started, note, level = m.request(1e9, 0.0)
    assert started and r.clipped == 1 and level == "warn" and m.target == 100.0  # 30 % + the 70 % room
    for t in range(5):
        assert not m.request(40.0, 0.1 * t)[0]
    assert r.busy == 5 and m.counters.started == 1
    d.accept(1.0)
    d.land(2.0)
    d.accept(2.1)
    m.on_battery(99.0, "OK", 2.2)
    m.tick(2.2)
    assert m.state == IDLE and m.counters.completed == 1
    assert not m.request(40.0, 3.0)[0] and r.cooldown == 1  # just after a cycle
    m.on_battery(99.5, "OK", 40.0)
    assert not m.request(40.0, 40.0)[0] and r.below_minimum == 2  # 0.5 % room: not worth a landing
    m.on_battery(50.0, "OK", 40.0)
    assert m.request(40.0, 40.0)[0] and m.counters.started == 2
    assert r.ignored == r.busy + r.cooldown + r.below_minimum + r.failsafe == 8


def test_failsafe_refuses_requests_and_a_flying_cycle_yields():
    """Finding 1: a critical battery (or a CRITICAL system state) wins; the bridge only observes."""
    d = Drive()
    m = d.m
    m.on_battery(15.0, "CRITICAL", 0.0)
    m.on_heartbeat(hb(True, "LAND", "CRITICAL"), 0.0)
    started, note, _ = m.request(40.0, 0.0)
    assert not started and "failsafe" in note and m.counters.requests.failsafe == 1
    assert m.tick(0.1) is None and m.state == IDLE
    # the failsafe starts while the bridge's return is on its way: the cycle yields, no command after
    d = Drive()
    m = d.m
    m.request(40.0, 0.0)
    d.accept(0.0)
    m.on_battery(25.0, "OK", 1.0)
    m.on_heartbeat(hb(True, "LAND", "CRITICAL"), 1.0)  # ArduPilot: any latched failsafe reads CRITICAL
    assert m.tick(1.1) is None and m.state == IDLE and m.counters.yielded == 1
    assert "yielded in LANDING" in m.last_outcome and "system CRITICAL" in m.last_outcome
    # LOW alone is a warning: a cycle may start
    d = Drive()
    d.m.on_battery(22.0, "LOW", 0.0)
    assert d.m.failsafe.level == "warn" and d.m.request(40.0, 0.0)[0]


def test_landing_away_from_a_site_waits_for_the_operator():
    """Finding 2: a LAND 180 m out is not a charging site."""
    d = Drive(return_method="land", decision_timeout=50.0)
    m = d.m
    m.request(40.0, 0.0)
    d.accept(0.0)
    d.land(3.0, where=AWAY)
    assert m.tick(3.2) is None and m.state == HELD and m.counters.held == 1
    assert "away from any charging site" in m.events[-1].text and "m from home" in m.site_text
    assert all(m.tick(t) is None for t in (4.0, 20.0))  # no BATTERY_RESET: it waits
    assert m.decide(True, 21.0) == "decision taken: charge here"
    assert m.tick(21.1).kind == v.BATTERY_RESET
    # an abort ends the cycle; a decision with nothing pending is refused
    d = Drive(return_method="land")
    d.m.request(40.0, 0.0)
    d.accept(0.0)
    d.land(3.0, where=AWAY)
    d.m.tick(3.1)
    d.m.decide(False, 4.0)
    d.m.tick(4.1)
    assert d.m.state == IDLE and "aborted by the operator" in d.m.last_outcome
    assert d.m.decide(True, 5.0).startswith("no decision pending")
    # and no decision in time fails the cycle, leaving the vehicle where it is
    d = Drive(return_method="land", decision_timeout=5.0)
    d.m.request(40.0, 0.0)
    d.accept(0.0)
    d.land(3.0, where=AWAY)
    d.m.tick(3.1)
    d.m.tick(9.0)
    assert d.m.state == IDLE and "timed out after 5 s waiting: operator decision" in d.m.last_outcome


def test_pads_and_radius():
    sites = SiteCheck(radius=10.0, home_is_site=False, pads=parse_pads(["-35.363262,149.167237"]))
    assert sites.check(AWAY, HOME)[0] and not sites.check(HOME, HOME)[0]
    assert not SiteCheck().check(None, HOME)[0] and not SiteCheck().check(AWAY, None)[0]
    assert 175 < distance_m(HOME, AWAY) < 185
    with pytest.raises(ValueError, match="not 'lat,lon'"):
        parse_pads(["12.5"])
    with pytest.raises(ValueError, match="no charging site"):
        SiteCheck(home_is_site=False)


def test_a_reboot_is_never_a_landing():
    """Finding 2: after a reboot during the return, the first (disarmed) heartbeat is not a landing."""
    d = Drive()
    m = d.m
    m.request(40.0, 0.0)
    d.accept(0.0)
    d.sample(1.0)
    m.on_heartbeat(hb(False, "STABILIZE"), 2.0)  # the rebooted autopilot's first HEARTBEAT
    m.on_boot_ms(1500.0, 2.1)  # time_boot_ms went back: a new boot
    assert m.tick(2.2) is None and m.state == HELD and m.counters.reboots_in_cycle == 1
    assert "rebooted during LANDING" in m.hold_reason and m.boot.reboots == 1
    assert all(m.tick(t) is None for t in (3.0, 10.0))  # no BATTERY_RESET
    m.decide(True, 11.0)
    assert m.tick(11.1).kind == v.BATTERY_RESET


def test_arm_waits_for_ready_then_retries_with_backoff():
    """Finding 3 (and the SITL ARM FAILED of finding 2): pre-arm, then a doubling backoff, bounded."""
    d = Drive(resume="takeoff", arm_attempts=3, retry_delay=2.0, ready_timeout=100.0)
    m = d.m
    m.request(40.0, 0.0)
    d.accept(0.0)
    d.land(1.0)
    d.accept(1.1)
    m.on_battery(70.0, "OK", 1.2)
    m.on_ready(False)
    assert m.tick(1.3) is None and m.state == RESUMING
    assert all(m.tick(t) is None for t in (5.0, 30.0))  # pre-arm checks fail: nothing sent
    m.on_ready(True)
    d.accept(31.0)  # GUIDED
    req = m.tick(31.1)
    assert req.kind == v.ARM
    m.on_ack(v.ARM, v.FAILED, 31.2)
    assert m.tick(33.0) is None and m.tick(33.3).kind == v.ARM  # after 2 s
    m.on_ack(v.ARM, v.FAILED, 33.4)
    assert m.tick(37.0) is None and m.tick(37.5).kind == v.ARM  # after 4 s
    m.on_ack(v.ARM, v.FAILED, 37.6)
    assert m.state == IDLE and "ARM FAILED" in m.last_outcome  # 3 rounds in all


def test_analog_monitor_battery_swap_is_a_reboot_while_charging():
    """Finding 4: with wait, the reading rises only after a swap (a new boot reads full)."""
    d = Drive(charge_method="wait", charge_timeout=100.0)
    m = d.m
    m.request(40.0, 0.0)
    d.accept(0.0)
    d.land(1.0)
    assert m.tick(1.1) is None and m.state == CHARGING
    m.on_battery(30.0, "OK", 20.0)  # on the pad, the analog gauge does not move
    assert m.tick(20.0) is None and m.state == CHARGING
    m.on_boot_ms(800.0, 30.0)  # the pack swapped: a new boot
    assert m.state == CHARGING and math.isnan(m.level)
    m.on_battery(100.0, "OK", 32.0)
    m.tick(32.0)
    assert m.state == IDLE and m.counters.completed == 1


def test_external_charge_needs_a_confirmation_or_times_out():
    d = Drive(charge_method="external", charge_timeout=20.0)
    m = d.m
    m.request(40.0, 0.0)
    d.accept(0.0)
    d.land(1.0)
    assert m.tick(1.1) is None and m.state == CHARGING
    m.on_battery(100.0, "OK", 2.0)  # a rising gauge alone is not the confirmation
    assert m.tick(2.0) is None and m.state == CHARGING
    assert m.confirm_charged(3.0) == "charge confirmed"
    m.tick(3.1)
    assert m.state == IDLE and m.counters.completed == 1
    d = Drive(charge_method="external", charge_timeout=20.0)
    d.m.request(40.0, 0.0)
    d.accept(0.0)
    d.land(1.0)
    d.m.tick(1.1)
    d.m.tick(22.0)
    assert d.m.state == IDLE and "timed out after 20 s waiting: charge confirmed" in d.m.last_outcome


def test_unexpected_ack_is_counted():
    m = Drive().m
    m.on_ack(v.LAND, v.ACCEPTED, 0.0)
    m.request(10.0, 0.0)
    m.tick(0.0)
    m.on_ack(v.LAND, v.ACCEPTED, 0.1)
    assert m.state == RETURNING and m.counters.unexpected_acks == 2


def test_wait_timeouts():
    d = Drive()
    d.m.request(10.0, 0.0)
    d.accept(0.0)
    d.m.tick(29.0)
    assert d.m.state == LANDING
    d.m.tick(30.5)
    assert d.m.state == IDLE and "timed out after 30 s" in d.m.last_outcome


def test_link_loss_freezes_timers_and_resends_once_back():
    d = Drive()
    m = d.m
    m.request(10.0, 0.0)
    m.tick(0.0)
    m.on_link(False, 0.5)
    assert all(m.tick(t) is None for t in (1.0, 10.0, 100.0))  # nothing sent, no retries burnt
    assert m.state == RETURNING
    m.on_link(True, 100.0)
    req = m.tick(100.0)
    assert req.kind == v.RETURN_TO_LAUNCH and req.attempt == 2
    m.on_ack(req.kind, v.ACCEPTED, 100.1)
    m.on_link(False, 101.0)
    m.on_link(True, 200.0)
    m.tick(200.0)
    assert m.state == LANDING  # the land timeout (30 s) was frozen during the outage
    assert m.counters.started == 1


def test_effect_in_heartbeat_counts_as_ack():
    d = Drive(return_method="mode", return_mode="LAND")
    d.m.request(10.0, 0.0)
    req = d.m.tick(0.0)
    assert req.kind == v.SET_MODE and req.args == ("LAND",)
    d.m.on_heartbeat(hb(True, "LAND"), 0.5)  # the ACK got lost, the mode is set
    assert d.m.tick(1.1) is None and d.m.state == LANDING


def test_unknown_level_targets_full():
    m = RechargeCycle(CycleConfig())
    m.on_heartbeat(hb(True, "MISSION", autopilot=v.PX4), 0.0)
    m.request(20.0, 0.0)
    assert m.target == 100.0


def test_config_validation():
    with pytest.raises(ValueError, match="return_method"):
        CycleConfig(return_method="teleport")
    with pytest.raises(ValueError, match="charge_method"):
        CycleConfig(charge_method="battery_reset")
    with pytest.raises(ValueError, match="ack_timeout"):
        CycleConfig(ack_timeout=0)
    with pytest.raises(ValueError, match="max_attempts"):
        CycleConfig(max_attempts=0)
    with pytest.raises(ValueError, match="min_charge"):
        CycleConfig(min_charge=0)
    assert CycleConfig().charge_method == "external"  # the safe default for a real vehicle


def test_boot_watch_sees_a_reboot_early_in_a_boot_but_not_an_out_of_order_sample():
    early = v.BootWatch(slack_ms=1000.0)
    early.on_boot_ms(1500.0, 10.0)
    # back by less than the slack, but below the 0.6 s of wall time since the last sample
    assert early.on_boot_ms(400.0, 10.6) and early.reboots == 1
    jitter = v.BootWatch(slack_ms=1000.0)
    jitter.on_boot_ms(500.0, 10.0)
    assert not jitter.on_boot_ms(480.0, 10.02) and jitter.reboots == 0  # one boot, out of order
    assert not jitter.on_boot_ms(520.0, 10.04)


def test_a_pilots_mode_change_during_the_return_stops_the_cycle():
    d = Drive()
    m = d.m
    m.request(50.0, 0.0)
    d.accept(0.0)  # RETURN_TO_LAUNCH
    m.on_heartbeat(hb(True, "AUTO"), 0.3)  # a HEARTBEAT from before the change: not an override
    assert m.state == LANDING
    m.on_heartbeat(hb(True, "RTL"), 1.0)
    m.on_heartbeat(hb(True, "LAND"), 2.0)  # ArduCopter's own fallback (SMART_RTL -> LAND): not an override
    assert m.state == LANDING and m.counters.overridden == 0
    m.on_heartbeat(hb(True, "LOITER"), 3.0)  # the pilot's mode switch
    assert m.state == IDLE and m.counters.overridden == 1
    assert m.last_outcome.startswith("overridden in LANDING: mode LOITER") and "had set RTL" in m.last_outcome
    assert m.tick(3.5) is None  # nothing more is sent
    started, note, _ = m.request(50.0, 4.0)  # the belief node asks again: the pilot still has the vehicle
    assert not started and "override to LOITER" in note and m.counters.requests.pilot == 1
    m.on_heartbeat(hb(True, "AUTO"), 5.0)  # handed back to the mission
    assert m.request(50.0, 5.0)[0] and m.state == RETURNING


def test_the_failsafe_and_the_ground_are_not_overrides():
    d = Drive()
    m = d.m
    m.request(50.0, 0.0)
    d.accept(0.0)
    m.on_heartbeat(hb(True, "RTL"), 1.0)
    m.on_heartbeat(hb(True, "LOITER", state="CRITICAL"), 2.0)  # a failsafe's own mode: the failsafe path yields
    assert m.counters.overridden == 0
    assert m.tick(2.1) is None and m.counters.yielded == 1
    d = Drive(resume="takeoff", charge_method="reset")
    m = d.m
    m.request(50.0, 0.0)
    d.accept(0.0)
    m.on_heartbeat(hb(True, "RTL"), 1.0)
    d.land(2.0)
    m.on_heartbeat(hb(False, "STABILIZE"), 2.5)  # on the ground: anyone may change the mode
    assert m.tick(2.6).kind == v.BATTERY_RESET and m.counters.overridden == 0 and m.state == CHARGING


def test_px4_takeoff_mode_and_hold_are_its_own_but_a_pilot_after_takeoff_is_not():
    d = Drive(resume="takeoff", resume_mode="LOITER", after_takeoff_mode="MISSION", mission_mode="MISSION")
    m = d.m
    px4 = {"autopilot": v.PX4}
    m.on_heartbeat(hb(True, "MISSION", **px4), 0.0)
    m.request(50.0, 0.0)
    d.accept(0.0)
    m.on_heartbeat(hb(True, "RTL", **px4), 1.0)
    m.on_position(HOME)
    m.on_heartbeat(hb(False, "RTL", **px4), 2.0)
    d.sample(2.1)
    d.accept(2.2)  # BATTERY_RESET
    m.on_battery(80.0, "OK", 2.3)
    m.on_ready(True)
    req = d.accept(2.5)
    assert m.state == RESUMING and req.kind == v.SET_MODE and req.args == ("LOITER",)
    m.on_heartbeat(hb(False, "LOITER", **px4), 2.6)
    d.accept(2.7)  # ARM
    m.on_heartbeat(hb(True, "LOITER", **px4), 2.8)
    req = d.accept(2.9)
    assert req.kind == v.TAKEOFF
    m.on_heartbeat(hb(True, "TAKEOFF", **px4), 3.0)  # PX4's own takeoff mode, then Hold
    m.on_heartbeat(hb(True, "LOITER", **px4), 4.0)
    assert m.state == RESUMING and m.counters.overridden == 0
    m.on_heartbeat(hb(True, "POSCTL", **px4), 5.0)  # the pilot takes the sticks
    assert m.state == IDLE and m.counters.overridden == 1 and "mode POSCTL" in m.last_outcome
