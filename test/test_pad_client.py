"""The drones' pad client (pads/onboard.py) and the lockstep rounds (pads/rounds.py), without ROS: N
PadControllers talking to a PadAllocator through LockstepRounds, messages in a shuffled order,
grant exactly what the offline simulator grants on the same draws."""

import math

import numpy as np
import pytest
import test_pads

from drone_energy.errors import ConfigError
from drone_energy.pads.allocator import PadAllocator
from drone_energy.pads.client import GROUND_STEP, HOVER_STEP, PAD_STEP, TAKEOFF_STEP, PadPlant, PadStep
from drone_energy.pads.onboard import PadController
from drone_energy.pads.params import PadParams
from drone_energy.pads.policies import TableRequests
from drone_energy.pads.rounds import LockstepRounds
from drone_energy.pads.sim import PadSim, draw_swarms
from drone_energy.policies import FailsafePolicy, StaticPolicy

# the model and its table: test_pads' fixtures
p, table = test_pads.p, test_pads.table


def name(i: int) -> str:
    return f"/drone_{i}"


def run_protocol(p, pp, policy, allocator, d, seed=0):
    """What the swarm does over ROS, message by message: (charge, kind, bought) (N, T) and the costs."""
    rng = np.random.default_rng(seed)
    N, T = d.drones, d.steps
    ctl = [PadController(p, pp, policy) for _ in range(N)]
    rounds = LockstepRounds(PadAllocator(p, pp.pads, allocator, 1e9, 1e9), N)
    plant = PadPlant(p, pp, d.x0[0])
    out = {k: np.zeros((N, T)) for k in ("charge", "kind", "bought")}
    for t in range(T):
        y = plant.x + d.noise[0, :, t]
        verbs = [c.begin(float(v)) for c, v in zip(ctl, y, strict=True)]
        decisions: dict[int, object] = {}
        events = []
        for i in rng.permutation(N):  # arrival order is the network's
            c = ctl[i]
            events += rounds.report(verbs[i], name(i), t, float(c.c.mean[0]), float(c.c.var[0]), float(t))
            if verbs[i] != "request":  # flying or on a pad: no answer needed, decided at once
                decisions[i] = c.finish()
                if decisions[i].release:  # a take-off: may arrive before the round closes
                    events += rounds.report("release", name(i), t, math.nan, math.nan, float(t))
        answer = {e.drone: e.kind for e in events if e.step == t}
        for i in range(N):
            if i not in decisions:
                assert answer[name(i)] in ("grant", "queued")
                decisions[i] = ctl[i].finish(answer[name(i)] == "grant")
                if decisions[i].release:
                    rounds.report("release", name(i), t, math.nan, math.nan, float(t))
        step = PadStep(*(np.array([getattr(decisions[i], k) for i in range(N)]) for k in ("charge", "kind", "bought")))
        plant.apply(step, d.consumption[0, :, t])
        for k in out:
            out[k][:, t] = getattr(step, k)
    return out, plant, rounds


@pytest.mark.parametrize("allocator,wait_mode", [("fifo", "air"), ("priority", "air"), ("priority", "ground")])
def test_the_protocol_grants_what_the_simulator_grants(p, table, allocator, wait_mode):
    pp = PadParams(pads=2, charge_rate=4.0, wait_mode=wait_mode)
    d = draw_swarms(p, 1, 6, seed=11)
    out, plant, rounds = run_protocol(p, pp, table, allocator, d)
    sim = PadSim(p, pp, d, keep=True)
    pol = TableRequests(table, allocator=allocator)
    while not sim.done:
        sim.step(pol)
    for k in out:
        np.testing.assert_array_equal(out[k], sim.trajectory[k][0], err_msg=k)
    np.testing.assert_array_equal(plant.discounted, sim.discounted[0])
    assert (out["kind"] == HOVER_STEP).sum() + (out["kind"] == GROUND_STEP).sum() > 0  # someone queued
    assert rounds.closed == d.steps and rounds.timed_out == 0


def test_a_charge_runs_ceil_a_over_r_steps_then_releases(p):
    pp = PadParams(pads=1, charge_rate=10.0)
    c = PadController(p, pp, StaticPolicy(90.0, 100.0))
    assert c.begin(60.0) == "request"
    d = c.finish(granted=True)
    bought = d.bought
    k = math.ceil(bought / 10.0)
    assert d.charge == 10.0 and d.kind == PAD_STEP and not d.release
    kinds = [d.kind]
    for _ in range(k - 1):
        assert c.begin(60.0) == "alive"
        d = c.finish()
        kinds.append(d.kind)
    assert kinds == [PAD_STEP] * (k - 1) + [TAKEOFF_STEP] and d.release
    assert 10.0 * (k - 1) + d.charge == pytest.approx(bought) and d.bought == 0.0  # paid once, at the grant


def test_no_answer_lands_the_queued_drone_and_a_revoke_queues_again(p):
    pp = PadParams(pads=1, charge_rate=10.0, wait_mode="air")
    c = PadController(p, pp, StaticPolicy(90.0, 100.0))
    assert c.begin(50.0) == "request"
    assert c.finish(land=True).kind == GROUND_STEP  # the charger is unreachable: land, consume nothing
    assert c.begin(50.0) == "request"
    assert c.finish().kind == GROUND_STEP  # stays landed while it waits
    c.begin(50.0)
    assert c.finish(granted=True).kind == PAD_STEP
    assert c.revoke() and c.begin(50.0) == "request"


def test_the_failsafe_asks_for_a_full_charge(p):
    pp = PadParams(pads=1, charge_rate=100.0)
    c = PadController(p, pp, StaticPolicy(10.0, 50.0), silence_steps=2)
    c.begin(80.0)
    c.finish()
    c.begin(None)
    c.finish()
    assert c.begin(None) == "request"  # two predict-only steps: failsafe
    d = c.finish(granted=True)
    assert d.failsafe and d.mean + d.bought == pytest.approx(100.0)


def test_policies_without_thresholds_are_refused(p):
    with pytest.raises(ConfigError, match="thresholds"):
        PadController(p, PadParams(), FailsafePolicy(30.0))


def test_a_round_waits_for_every_drone_and_times_out_without_the_dead(p):
    a = PadAllocator(p, 1, "fifo", 1e9, 1e9)
    r = LockstepRounds(a, 3, timeout=2.0)
    assert r.report("request", "/drone_1", 0, 20.0, 1.0, 0.0) == []
    assert r.report("none", "/drone_0", 0, 80.0, 1.0, 0.1) == []
    ev = r.report("request", "/drone_2", 0, 10.0, 1.0, 0.2)  # all three: the round closes
    # FIFO, both asked at step 0: the lower belief mean first
    assert [(e.kind, e.drone, e.step) for e in ev] == [("grant", "/drone_2", 0), ("queued", "/drone_1", 0)]
    r.report("release", "/drone_2", 1, math.nan, math.nan, 0.3)  # a take-off at step 1: after its grants
    r.report("alive", "/drone_2", 1, 30.0, 1.0, 0.3)
    r.report("request", "/drone_1", 1, 19.0, 1.0, 0.3)
    assert r.expire(1.0) == []  # drone_0 is late, not yet taken for dead
    ev = r.expire(2.5)
    assert [(e.kind, e.drone) for e in ev] == [("queued", "/drone_1")] and r.timed_out == 1
    assert a.holder(0) is None  # released after round 1's grants
    r.report("none", "/drone_2", 2, 27.0, 1.0, 2.6)
    ev = r.report("request", "/drone_1", 2, 18.0, 1.0, 2.6)  # drone_0 is no longer waited for
    assert [(e.kind, e.drone, e.step) for e in ev] == [("grant", "/drone_1", 2)]
    r.report("none", "/drone_0", 3, 70.0, 1.0, 2.7)  # back: waited for again
    r.report("alive", "/drone_1", 3, 28.0, 1.0, 2.7)
    assert r.step == 3
    r.report("none", "/drone_2", 3, 24.0, 1.0, 2.7)
    assert r.step == 4


def test_a_pad_out_of_service_revokes_and_the_drone_queues_until_it_is_back(p):
    pp = PadParams(pads=1, charge_rate=5.0)
    a = PadAllocator(p, 1, "fifo", 1e9, 1e9)
    rounds = LockstepRounds(a, 1)
    c = PadController(p, pp, StaticPolicy(90.0, 100.0))

    def step(t: int, reading: float = 60.0):
        verb = c.begin(reading)
        ev = rounds.report(verb, "/drone_0", t, float(c.c.mean[0]), float(c.c.var[0]), float(t))
        answer = {e.kind for e in ev if e.step == t}
        return c.finish("grant" in answer), verb

    d, verb = step(0)
    assert verb == "request" and d.kind == PAD_STEP
    (revoke,) = a.set_in_service(0, False, 0.5, grant=False)  # lockstep: grants only at the rounds
    assert revoke.kind == "revoke" and revoke.reason == "out of service" and c.revoke()
    for t in (1, 2):
        d, verb = step(t)
        assert verb == "request" and d.kind == HOVER_STEP  # queued: the only pad is out of service
    assert a.set_in_service(0, True, 2.5, grant=False) == [] and a.holder(0) is None
    d, verb = step(3)
    assert d.kind == PAD_STEP and d.bought > 0 and a.holder(0) == "/drone_0"  # granted at the next round
