"""The swarm check's offline side without ROS: the vectorized evaluator with a mission's faults, and the
expected steps of a fault schedule (swarm/expected.py)."""

from __future__ import annotations

import threading
from dataclasses import dataclass, field

import numpy as np
import pytest

from drone_energy.evaluate import Plant, draw, simulate
from drone_energy.model import ModelParams
from drone_energy.onboard import DroneController
from drone_energy.policies import StaticPolicy, TablePolicy
from drone_energy.solver import solve_exact
from drone_energy.swarm.expected import EDGE, FREE_SHARE, NEIGH_HOLD, REPAIR, Schedule, Timeline, Window, expect, judge
from drone_energy.swarm.options import SwarmOptions
from drone_energy.swarm.report import DroneResult
from drone_energy.swarm.verify import verify
from msg_adapters.battery import gauge_channel


@pytest.fixture(scope="module")
def table():
    return TablePolicy.from_solution(solve_exact(ModelParams(), dx=0.1))


@pytest.mark.parametrize("kind", ["dp", "static"])
def test_simulate_with_faults_equals_per_drone_controllers(kind, table):
    """The faults of a mission in the vectorized evaluator (predict-only steps, uncharged steps, the silence
    failsafe) against DroneController driven step by step by hand: bit for bit. Drone 1 goes silent for 7
    steps (failsafe after 3), drone 2's decisions come late at random."""
    p = ModelParams()
    policy = table if kind == "dp" else StaticPolicy(30.0, 80.0)
    n, T = 4, p.horizon
    d = draw(p, n, seed=11)
    rng = np.random.default_rng(3)
    predict_only = np.zeros((n, T), dtype=bool)
    predict_only[1, 10:17] = True
    predict_only[3] = rng.random(T) < 0.2
    unapplied = np.zeros((n, T), dtype=bool)
    unapplied[2] = rng.random(T) < 0.3
    unapplied[1, 12] = True
    costs, counters, traj = simulate(p, policy, d, keep=True, predict_only=predict_only, unapplied=unapplied,
                                     silence_steps=3)
    plant = Plant(p, d)
    ctl = [DroneController(p, policy, silence_steps=3) for _ in range(n)]
    failsafe_steps = []
    for t in range(T):
        y = plant.reading()
        decided = [c.decide(None if predict_only[i, t] else float(y[i])) for i, c in enumerate(ctl)]
        failsafe_steps += [(i, t) for i, dd in enumerate(decided) if dd.failsafe]
        a = np.array([dd.charge for dd in decided])
        assert a.tolist() == traj.action[:, t].tolist(), t
        plant.apply(np.where(unapplied[:, t], 0.0, a))
    assert plant.discounted.tolist() == costs.tolist()
    assert (1, 12) in failsafe_steps and (1, 17) not in failsafe_steps  # the failsafe, ended by a reading
    # without the faults the same draws give another mission (the masks are not ignored)
    assert simulate(p, policy, d)[0].tolist() != costs.tolist()
    with pytest.raises(ValueError, match="shape"):
        simulate(p, policy, d, predict_only=predict_only[:, :5])


def _timeline(steps: int, period: float = 1.0, start: float = 100.0) -> Timeline:
    """A sim that opened step t at start + t * period, sent its readings within 1 ms, closed it a period later."""
    opened = [start + t * period for t in range(steps)]
    return Timeline(opened, [o + 0.001 for o in opened], [o + period for o in opened], period)


def test_lockstep_without_faults_expects_nothing_and_flags_any_straggler_or_missed_step():
    (e,) = expect("lockstep", 1, Schedule(), _timeline(20))
    assert judge(e, set(), set()) == (set(), [])
    model, problems = judge(e, {7}, set())
    assert model == set() and problems == ["predict-only steps no fault explains: 7"]
    model, problems = judge(e, set(), {3, 4})
    assert problems == ["stragglers no fault explains: steps 3, 4"]


def test_a_link_down_fixes_every_step_but_its_edges():
    """Host down from 105.5 to 114.5 s over steps of 1 s: steps 6..10 opened and closed inside, their last
    re-send more than NEIGH_HOLD before the end (a later packet may wait in the kernel's queue and be read
    after the cut). Step 5 was open when it went down (heard: its reading went out at 105.001); 11..14 may go
    either way; decisions may come late until REPAIR after the end."""
    tl = _timeline(20)
    sched = Schedule(windows=[Window(frozenset({0}), 105.5, 114.5)])
    e, other = expect("lockstep", 2, sched, tl)
    assert NEIGH_HOLD == 3.0 and REPAIR == 3.5
    assert e.missed_required == {6, 7, 8, 9, 10} == e.late_required
    assert e.missed_allowed == set(range(6, 15))
    assert e.late_allowed == set(range(5, 18))  # 17 opened at 117 < 114.5 + 3.5
    assert other.missed_allowed == set() and other.late_allowed == set()  # drone 1 is on another host
    assert judge(e, {6, 7, 8, 9, 10}, {5, 6, 7, 8, 9, 10}) == ({6, 7, 8, 9, 10}, [])
    assert judge(e, set(range(6, 15)), set(range(6, 15))) == (set(range(6, 15)), [])
    model, problems = judge(e, {6, 7, 9, 10}, {6, 7, 8, 9, 10})  # a node that "heard" step 8 through a dead link
    assert model == {6, 7, 8, 9, 10} and problems == ["steps no reading could reach, reported as heard: 8"]
    model, problems = judge(e, {3, 6, 7, 8, 9, 10}, {6, 7, 8, 9, 10})  # a node that dropped a good reading
    assert model == {6, 7, 8, 9, 10} and problems == ["predict-only steps no fault explains: 3"]
    model, problems = judge(e, {6, 7, 8, 9, 10}, {6, 7, 8, 9})
    assert problems == ["no straggler at steps the fault schedule cut off: 10"]
    # a reading sent within EDGE of the cut may or may not have crossed it
    tl.published[5] = 105.5 - EDGE / 2
    assert 5 in expect("lockstep", 1, sched, tl)[0].missed_allowed
    # the cut took effect while `ip` ran (from 104.7 to 105.5 s; back between 111.5 and 114.5 s): step 5 may have
    # missed it, only steps 6 and 7 (closed before 111.5 - NEIGH_HOLD - EDGE) surely did
    slow = Schedule(windows=[Window(frozenset({0}), 105.5, 114.5, down_from=104.7, up_from=111.5)])
    e = expect("lockstep", 1, slow, _timeline(20))[0]
    assert e.missed_required == {6, 7} and e.missed_allowed == set(range(5, 15))


def test_a_lossy_link_allows_its_window_and_requires_nothing():
    (e,) = expect("lockstep", 1, Schedule(windows=[Window(frozenset({0}), 103.5, 106.5, loss=0.4)]), _timeline(12))
    assert e.missed_required == set() == e.late_required
    assert e.missed_allowed == {4, 5, 6} and e.late_allowed == {3, 4, 5, 6, 7, 8, 9}
    assert judge(e, {5}, {3, 5}) == ({5}, [])
    assert judge(e, {8}, set())[1] == ["predict-only steps no fault explains: 8"]


def test_a_killed_drone_is_expected_silent_from_the_next_step():
    e, mate = expect("lockstep", 2, Schedule(killed={0: 4}, killed_with={1: 4}), _timeline(8))
    assert e.late_required == e.late_allowed == {5, 6, 7}
    assert mate.late_required == {5, 6, 7} and mate.late_allowed == {4, 5, 6, 7}
    assert judge(e, set(), {5, 6, 7}) == (set(), [])


def test_free_mode_allows_a_few_late_steps_and_predict_only_only_where_the_plant_was_disturbed():
    steps = 50
    tl = _timeline(steps, period=0.2)
    tl.opened[20] += 0.15  # the sim published step 20 three quarters of a period late
    (e,) = expect("free", 1, Schedule(), tl)
    assert e.free_limit == int(FREE_SHARE * steps) == 5 and e.disturbed == {20}
    assert judge(e, {20, 31}, {31, 40}) == ({20, 31}, [])  # 31: its decision came late too (the watchdog's)
    model, problems = judge(e, {12}, set())
    assert model == set() and problems == ["predict-only steps no fault explains: 12"]
    _, problems = judge(e, set(), set(range(10, 16)))
    assert problems == ["stragglers no fault explains: steps 10, 11, 12, 13, 14, 15 (6 > the free-mode allowance 5)"]
    # free mode sends a step's reading once: a step opened inside an outage is missed even if it closes after it
    # and a reading held in the kernel past the cut is of use only within the watchdog's 1.5 periods (0.3 s)
    window = Schedule(windows=[Window(frozenset({0}), 102.05, 103.05)])
    (w,) = expect("free", 1, window, tl)
    assert w.missed_required == {11, 12, 13} and w.missed_allowed == set(range(10, 16)) and w.late_required == set()
    assert expect("lockstep", 1, window, tl)[0].missed_required == set()  # lockstep uses a late reading


def test_a_drone_result_is_ok_only_with_the_expected_missed_steps():
    def row(missed, expected, unexpected=()):
        return DroneResult(0, 1.0, 1.0, True, True, True, 0, 0, 10, 0, missed_steps=missed, expected_missed=expected,
                           unexpected=list(unexpected))

    assert row([], []).ok and row([3, 4], [3, 4]).ok
    assert not row([3], []).ok and not row([], [3]).ok
    assert not row([], [], ["stragglers no fault explains: steps 2"]).ok


@dataclass
class Record:
    """What the runner's monitor keeps of a mission (swarm/monitor_link.py): every drone's beliefs and true
    levels by step. Here filled from a mission flown by DroneControllers offline, as the belief nodes fly it."""

    beliefs: list[dict[int, dict[str, float]]]
    truth: list[dict[int, dict[str, float]]]
    lock: threading.Lock = field(default_factory=threading.Lock)


def _flown(p: ModelParams, policy, n: int, seed: int, steps: int, dropped: dict[int, set[int]],
           late: dict[int, set[int]] | None = None):
    """Fly a lockstep mission with the node's class, drone i taking steps `dropped[i]` without a reading and the
    plant charging it nothing at `late[i]`; the monitor's record and the sim's result of it."""
    late = late or {}
    plant = Plant(p, draw(p, n, seed, steps=steps))
    ctl = [DroneController(p, policy, silence_steps=5) for _ in range(n)]
    rec = Record([{} for _ in range(n)], [{} for _ in range(n)])
    while not plant.done:
        t = plant.t
        y = gauge_channel(plant.reading())
        decided = [c.decide(None if t in dropped.get(i, ()) else float(y[i])) for i, c in enumerate(ctl)]
        for i, dd in enumerate(decided):
            rec.beliefs[i][t] = {"step": t, "mean": dd.mean, "variance": dd.var, "charge": dd.charge,
                                 "reading": dd.reading}
            rec.truth[i][t] = {"step": t, "level": float(plant.x[i])}
        plant.apply(np.array([0.0 if t in late.get(i, ()) else dd.charge for i, dd in enumerate(decided)]))
    tl = _timeline(steps)
    sim = {"per_drone": [{"discounted_cost": float(plant.discounted[i]), "recharges": int(plant.recharges[i]),
                          "stragglers": len(late.get(i, ())), "straggler_steps": sorted(late.get(i, ())),
                          "failures": int(plant.failures[i])} for i in range(n)],
           "step_opened": tl.opened, "step_published": tl.published, "step_closed": tl.closed, "step_period": 1.0}
    return rec, sim


def test_verify_fails_a_node_that_drops_readings_no_fault_explains(tmp_path, table):
    """The old check took the predict-only steps from the node's own messages, so a node that dropped good
    readings still matched. Now the offline mission is the evaluator's on the schedule's steps: drone 1
    dropping steps 7..9 fails, though its decisions are exactly what its DroneController makes of them."""
    p = ModelParams()
    opts = SwarmOptions(drones=3, seed=4, steps=30, run_dir=str(tmp_path))
    rec, sim = _flown(p, table, 3, 4, 30, {})
    ok = verify(opts, p, table, 30, rec, sim, tmp_path)
    assert ok.decisions_match and ok.total_cost == ok.offline_total_cost and all(r.ok for r in ok.per_drone)

    rec, sim = _flown(p, table, 3, 4, 30, {1: {7, 8, 9}})
    bad = verify(opts, p, table, 30, rec, sim, tmp_path)
    assert not bad.decisions_match and bad.mismatched_drones == [1]
    r = bad.per_drone[1]
    assert r.replay_match  # its decisions are its controller's on what it used: only the schedule catches it
    assert r.missed_steps == [7, 8, 9] and r.expected_missed == []
    assert r.unexpected == ["predict-only steps no fault explains: 7, 8, 9"] and not r.ok
    # Host 1's link down from 106.5 to 112.5 s: steps 7 and 8 (opened and closed inside, long enough before the
    # end) reach no drone there, and the sim gets their decisions late. A drone that takes them predict-only is
    # right; one that "heard" 8 not.
    cut = Schedule(windows=[Window(frozenset({1}), 106.5, 112.5)])
    rec, sim = _flown(p, table, 3, 4, 30, {1: {7, 8}}, {1: {7, 8}})
    right = verify(opts, p, table, 30, rec, sim, tmp_path, cut)
    assert right.decisions_match and right.per_drone[1].expected_missed == [7, 8] and right.per_drone[1].ok
    assert right.total_cost == right.offline_total_cost
    rec, sim = _flown(p, table, 3, 4, 30, {1: {7}}, {1: {7, 8}})
    wrong = verify(opts, p, table, 30, rec, sim, tmp_path, cut).per_drone[1]
    assert not wrong.ok and wrong.unexpected == ["steps no reading could reach, reported as heard: 8"]
