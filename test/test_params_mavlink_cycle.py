"""Each recharge-cycle parameter of mavlink_bridge changes what docs/guide/mavlink.md says it does.

The cycle is built the way the bridge builds it: `mavlink_bridge.cycle_config` of the node's parameters
(every default, with the one under test set by its declared name), then the ROS-free state machine
(drone_energy/autopilot/recharge_cycle.py) is driven on a clock of our own. Each test runs two values of
one parameter and checks the documented difference, so it fails if the parameter stops reaching the cycle
(a renamed field is dropped silently by cycle_config) or stops doing what it says. The node-level
parameters (link, telemetry) are test_params_mavlink_node.py's.
"""

from __future__ import annotations

import pytest

from drone_energy.autopilot import vehicle as v
from drone_energy.autopilot.recharge_cycle import CHARGING, HELD, IDLE, LANDING, RESUMING, RETURNING, RechargeCycle
from drone_energy.nodes.mavlink_bridge import PARAMETERS, cycle_config

DEFAULTS = {p.name: p.default for p in PARAMETERS}
HOME = v.Position(-35.363262, 149.165237)
AWAY = v.Position(-35.363262, 149.167237)  # about 180 m east of HOME


def hb(armed: bool, mode: str = "AUTO") -> v.Heartbeat:
    return v.Heartbeat(armed, mode, "ACTIVE" if armed else "STANDBY", v.ARDUPILOT)


class Flight:
    """A cycle from the bridge's parameters, flying in AUTO at 30 % (mission item 4), home known, 180 m out."""

    def __init__(self, **params) -> None:
        unknown = set(params) - set(DEFAULTS)
        assert not unknown, f"not a mavlink_bridge parameter: {unknown}"
        self.m = RechargeCycle(cycle_config({**DEFAULTS, "cooldown": 0.0, "charge_method": "reset", **params}))
        self.m.on_heartbeat(hb(True), 0.0)
        self.m.on_battery(30.0, "OK", 0.0)
        self.m.on_home(HOME)
        self.m.on_position(AWAY)
        self.m.on_mission_current(4)
        self.boot_ms = 100_000.0

    def start(self, add: float = 50.0, now: float = 0.0) -> bool:
        return self.m.request(add, now)[0]

    def accept(self, now: float) -> v.Request:
        req = self.m.tick(now)
        assert req is not None, self.m.state
        self.m.on_ack(req.kind, v.ACCEPTED, now)
        return req

    def land(self, now: float, where: v.Position = HOME) -> None:
        self.m.on_position(where, altitude=0.0)
        self.m.on_heartbeat(hb(False, "RTL"), now)
        self.boot_ms += 100.0
        self.m.on_boot_ms(self.boot_ms, now + 0.05)

    def to_charging(self, where: v.Position = HOME) -> None:
        """Started at 0 (target 80 %), returned, landed at `where` at t = 2."""
        assert self.start()
        self.accept(0.0)
        self.land(2.0, where)
        self.m.tick(2.1)

    def to_resuming(self) -> v.Request | None:
        """Charged at t = 3 (reset: BATTERY_RESET accepted, reading 80 %), ready to arm: the next request."""
        self.to_charging()
        self.m.on_ack(v.BATTERY_RESET, v.ACCEPTED, 2.2)
        self.m.on_battery(80.0, "OK", 3.0)
        self.m.on_ready(True)
        return self.m.tick(3.0)

    def to_takeoff(self) -> v.Request:
        """Through resume_mode and ARM (accepted, armed): the TAKEOFF request, accepted at t = 3.3."""
        req = self.to_resuming()
        self.m.on_ack(req.kind, v.ACCEPTED, 3.1)
        assert self.accept(3.2).kind == v.ARM
        self.m.on_heartbeat(hb(True, "GUIDED"), 3.25)
        return self.accept(3.3)

    def sent_until(self, until: float, reply: str | None = None, start: float = 0.0) -> list[v.Request]:
        """Requests from tick() every 0.05 s up to `until`, each answered with `reply` (None: no ACK)."""
        out = []
        for k in range(int(round((until - start) / 0.05)) + 1):
            now = start + k * 0.05
            req = self.m.tick(now)
            if req is not None:
                out.append(req)
                if reply is not None:
                    self.m.on_ack(req.kind, reply, now)
        return out


# ------------------------------------------------------------------ what is sent


@pytest.mark.parametrize("mask", [1, 6])
def test_battery_mask_is_battery_reset_param1(mask):
    f = Flight(battery_mask=mask)
    f.to_charging()
    req = f.m.in_flight
    assert req.kind == v.BATTERY_RESET and req.args == (mask, 80.0)  # param1 the mask, param2 the target


@pytest.mark.parametrize(("method", "kind", "args"), [("rtl", v.RETURN_TO_LAUNCH, ()), ("land", v.LAND, ()),
                                                      ("mode", v.SET_MODE, ("SMART_RTL",))])
def test_return_method_and_return_mode_choose_the_return_command(method, kind, args):
    f = Flight(return_method=method, return_mode="SMART_RTL")
    f.start()
    req = f.m.tick(0.0)
    assert f.m.state == RETURNING and (req.kind, req.args) == (kind, args)


@pytest.mark.parametrize("mode", ["SMART_RTL", "LAND"])
def test_return_mode_is_the_mode_set_with_return_method_mode(mode):
    f = Flight(return_method="mode", return_mode=mode)
    f.start()
    assert f.m.tick(0.0).args == (mode,)


@pytest.mark.parametrize(("method", "first"), [("reset", v.BATTERY_RESET), ("wait", None), ("external", None)])
def test_charge_method_decides_how_the_charge_comes(method, first):
    f = Flight(charge_method=method)
    f.to_charging()
    assert f.m.state == CHARGING
    req = f.m.in_flight
    assert (req.kind if req else None) == first
    f.m.on_battery(80.0, "OK", 3.0)  # the autopilot's own reading reaches the target
    f.m.tick(3.0)
    if method == "external":  # only a confirmation ends it
        assert f.m.state == CHARGING and f.m.confirm_charged(3.1) == "charge confirmed"
        f.m.tick(3.2)
    elif method == "reset":  # the reset is acknowledged, then the reading counts
        assert f.m.state == CHARGING
        f.m.on_ack(v.BATTERY_RESET, v.ACCEPTED, 3.1)
        f.m.tick(3.2)
    assert f.m.state == IDLE and f.m.counters.completed == 1


@pytest.mark.parametrize(("tolerance", "done"), [(2.0, False), (5.0, True)])
def test_charge_tolerance_is_how_far_below_the_target_counts_as_charged(tolerance, done):
    f = Flight(charge_method="wait", charge_tolerance=tolerance)
    f.to_charging()
    f.m.on_battery(76.5, "OK", 3.0)  # 3.5 points below the 80 % target
    f.m.tick(3.0)
    assert (f.m.state == IDLE and f.m.counters.completed == 1) if done else f.m.state == CHARGING


@pytest.mark.parametrize(("resume", "state"), [("none", IDLE), ("takeoff", RESUMING)])
def test_resume_takeoff_flies_again_after_the_charge(resume, state):
    f = Flight(resume=resume)
    f.to_resuming()
    assert f.m.state == state


@pytest.mark.parametrize("mode", ["GUIDED", "LOITER"])
def test_resume_mode_is_set_before_arming(mode):
    f = Flight(resume="takeoff", resume_mode=mode)
    req = f.to_resuming()
    assert (req.kind, req.args) == (v.SET_MODE, (mode,))
    f.m.on_ack(req.kind, v.ACCEPTED, 3.1)
    assert f.accept(3.2).kind == v.ARM


@pytest.mark.parametrize("altitude", [10.0, 25.0])
def test_takeoff_altitude_is_nav_takeoff_param7_and_the_climb_target(altitude):
    f = Flight(resume="takeoff", takeoff_altitude=altitude, after_takeoff_mode="AUTO")
    req = f.to_takeoff()
    assert (req.kind, req.args) == (v.TAKEOFF, (altitude,))
    f.m.on_position(HOME, altitude=0.79 * altitude)
    assert f.m.tick(3.4) is None  # below 80 %: not yet
    f.m.on_position(HOME, altitude=0.81 * altitude)
    assert f.m.tick(3.5) is not None


def _after_takeoff(f: Flight) -> list[v.Request]:
    """Through ARM and TAKEOFF, climbed to the takeoff altitude: the requests sent after it, each accepted."""
    f.to_takeoff()
    f.m.on_position(HOME, altitude=10.0)
    out = []
    for k in range(10):
        req = f.m.tick(4.0 + k / 10)
        if req is None:
            break
        out.append(req)
        f.m.on_ack(req.kind, v.ACCEPTED, 4.0 + k / 10)
    return out


@pytest.mark.parametrize(("mode", "sent"), [("", []), ("AUTO", [(v.SET_MISSION_CURRENT, (4,)), (v.SET_MODE, ("AUTO",))]),
                                            ("LOITER", [(v.SET_MODE, ("LOITER",))])])
def test_after_takeoff_mode_is_set_after_the_climb(mode, sent):
    f = Flight(resume="takeoff", after_takeoff_mode=mode)
    assert [(r.kind, r.args) for r in _after_takeoff(f)] == sent
    assert f.m.state == IDLE and f.m.counters.completed == 1


@pytest.mark.parametrize(("resume_mission", "first"), [(True, v.SET_MISSION_CURRENT), (False, v.SET_MODE)])
def test_resume_mission_sets_the_interrupted_item_first(resume_mission, first):
    f = Flight(resume="takeoff", after_takeoff_mode="AUTO", resume_mission=resume_mission)
    assert _after_takeoff(f)[0].kind == first


@pytest.mark.parametrize(("mission_mode", "resume_seq"), [("", 4), ("AUTO", 4), ("GUIDED", None)])
def test_mission_mode_is_the_mode_whose_item_is_resumed(mission_mode, resume_seq):
    f = Flight(mission_mode=mission_mode)  # flying in AUTO, item 4; empty: AUTO on ArduPilot
    f.start()
    assert f.m.resume_seq == resume_seq


def test_vehicle_chooses_the_mode_map_every_mode_is_checked_against():
    assert cycle_config({**DEFAULTS, "vehicle": "px4", "resume_mode": "LOITER"}).mission_mode == "MISSION"
    assert cycle_config({**DEFAULTS, "vehicle": "arducopter"}).mission_mode == "AUTO"
    with pytest.raises(ValueError, match="resume_mode"):
        cycle_config({**DEFAULTS, "vehicle": "px4", "resume_mode": "GUIDED"})  # not a PX4 mode
    cycle_config({**DEFAULTS, "vehicle": "arducopter", "resume_mode": "GUIDED"})


# ------------------------------------------------------------------ where it charges


@pytest.mark.parametrize(("radius", "state"), [(15.0, HELD), (500.0, CHARGING)])
def test_site_radius_is_how_close_to_home_counts_as_the_site(radius, state):
    f = Flight(site_radius=radius)
    f.to_charging(where=AWAY)  # landed 180 m from home
    assert f.m.state == state


@pytest.mark.parametrize(("home_is_site", "state"), [(True, CHARGING), (False, HELD)])
def test_home_is_site_makes_home_a_charging_site(home_is_site, state):
    f = Flight(home_is_site=home_is_site, charging_pads=[f"{AWAY.lat},{AWAY.lon}"])  # a site is needed
    f.to_charging(where=HOME)
    assert f.m.state == state


@pytest.mark.parametrize(("pads", "state"), [([""], HELD), ([f"{AWAY.lat},{AWAY.lon}"], CHARGING)])
def test_charging_pads_are_more_charging_sites(pads, state):
    f = Flight(charging_pads=pads)
    f.to_charging(where=AWAY)
    assert f.m.state == state


# ------------------------------------------------------------------ screening


@pytest.mark.parametrize(("minimum", "started"), [(1.0, True), (2.0, False)])
def test_min_charge_ignores_smaller_commands(minimum, started):
    f = Flight(min_charge=minimum)
    assert f.start(add=1.5) == started


@pytest.mark.parametrize(("cooldown", "started"), [(5.0, True), (60.0, False)])
def test_cooldown_ignores_commands_after_a_completed_cycle(cooldown, started):
    f = Flight(cooldown=cooldown, charge_method="wait")
    f.to_charging()
    f.m.on_battery(80.0, "OK", 3.0)
    f.m.tick(3.0)
    assert f.m.state == IDLE
    f.m.on_battery(30.0, "OK", 12.0)
    assert f.start(now=13.0) == started  # 10 s after the cycle completed


# ------------------------------------------------------------------ timing and retries


@pytest.mark.parametrize("ack_timeout", [0.5, 1.5])
def test_ack_timeout_is_the_wait_before_a_re_send(ack_timeout):
    f = Flight(ack_timeout=ack_timeout, max_attempts=2)
    f.start()
    sent = f.sent_until(ack_timeout + 0.2)
    assert [r.attempt for r in sent] == [1, 2]
    f2 = Flight(ack_timeout=ack_timeout, max_attempts=2)
    f2.start()
    assert len(f2.sent_until(ack_timeout - 0.1)) == 1


@pytest.mark.parametrize("attempts", [1, 3])
def test_max_attempts_bounds_the_sends_of_one_command(attempts):
    f = Flight(max_attempts=attempts, ack_timeout=0.5)
    f.start()
    sent = f.sent_until(5.0)
    assert len(sent) == attempts and f.m.state == IDLE and f"no ACK after {attempts} attempts" in f.m.last_outcome


@pytest.mark.parametrize("delay", [0.3, 1.0])
def test_retry_delay_is_the_wait_after_temporarily_rejected(delay):
    f = Flight(retry_delay=delay, ack_timeout=5.0)
    f.start()
    f.m.tick(0.0)
    f.m.on_ack(v.RETURN_TO_LAUNCH, v.TEMPORARILY_REJECTED, 0.0)
    assert f.m.tick(delay - 0.05) is None and f.m.tick(delay + 0.05).attempt == 2


def _arm_rounds(**params) -> list[float]:
    """When ARM is sent, every ARM answered FAILED: the send times, until the cycle gives up."""
    f = Flight(resume="takeoff", ack_timeout=100.0, **params)
    req = f.to_resuming()
    f.m.on_ack(req.kind, v.ACCEPTED, 3.1)  # resume_mode
    times = []
    for k in range(2000):
        now = 3.2 + k * 0.05
        req = f.m.tick(now)
        if req is not None:
            assert req.kind == v.ARM
            times.append(round(now - 3.2, 2))
            f.m.on_ack(v.ARM, v.FAILED, now)
        if f.m.state == IDLE:
            break
    assert f.m.counters.failed == 1
    return times


@pytest.mark.parametrize("rounds", [1, 4])
def test_arm_attempts_is_the_number_of_arm_rounds(rounds):
    assert len(_arm_rounds(arm_attempts=rounds, retry_delay=0.1)) == rounds


@pytest.mark.parametrize("cap", [0.3, 10.0])
def test_backoff_max_caps_the_doubling_arm_backoff(cap):
    times = _arm_rounds(arm_attempts=5, retry_delay=0.2, backoff_max=cap)
    gaps = [round(b - a, 2) for a, b in zip(times, times[1:], strict=False)]
    want = [min(cap, 0.2 * 2**k) for k in range(4)]  # 0.2, 0.4, 0.8, 1.6 s, at most backoff_max
    assert gaps == pytest.approx(want, abs=0.051)  # the ticks are 0.05 s apart


def _landing(f: Flight) -> float:
    f.start()
    f.accept(0.0)
    assert f.m.state == LANDING
    return 0.0


def _held(f: Flight) -> float:
    f.to_charging(where=AWAY)
    assert f.m.state == HELD
    return 2.1


def _charging(f: Flight) -> float:
    f.to_charging()
    f.m.on_ack(v.BATTERY_RESET, v.ACCEPTED, 2.1)
    assert f.m.state == CHARGING
    return 2.1


def _not_ready(f: Flight) -> float:
    f.to_charging()
    f.m.on_ack(v.BATTERY_RESET, v.ACCEPTED, 2.2)
    f.m.on_battery(80.0, "OK", 3.0)
    f.m.on_ready(False)
    f.m.tick(3.0)
    assert f.m.state == RESUMING
    return 3.0


def _climbing(f: Flight) -> float:
    f.to_takeoff()  # TAKEOFF accepted; the vehicle stays at 3 m
    f.m.on_position(HOME, altitude=3.0)
    return 3.3


@pytest.mark.parametrize("seconds", [20.0, 60.0])
@pytest.mark.parametrize(("param", "reach", "what", "extra"), [
    ("land_timeout", _landing, "landed and disarmed", {}),
    ("decision_timeout", _held, "operator decision", {}),
    ("charge_timeout", _charging, "charged reading", {}),
    ("ready_timeout", _not_ready, "ready to arm", {"resume": "takeoff"}),
    ("climb_timeout", _climbing, "climbed", {"resume": "takeoff", "after_takeoff_mode": "AUTO"}),
])
def test_each_wait_fails_after_its_timeout(param, reach, what, extra, seconds):
    f = Flight(**{param: seconds, **extra, "ack_timeout": 1e6})
    began = reach(f)
    now = began
    while f.m.state != IDLE and now < began + 10 * seconds:
        now += 0.5
        f.m.tick(now)
    assert f"timed out after {seconds:.0f} s waiting: {what}" in f.m.last_outcome, f.m.last_outcome
    assert seconds < now - began <= seconds + 0.5  # the first tick past the deadline
