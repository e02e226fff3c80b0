import math

import numpy as np
import pytest

from drone_energy.errors import ConfigError
from drone_energy.evaluate import draw, simulate
from drone_energy.model import ModelParams, charge_cost, holding_cost
from drone_energy.pads.params import PadParams
from drone_energy.pads.policies import TableRequests
from drone_energy.pads.sim import FLY, PAD, WAIT, PadSim, compare_pads, draw_swarms, run_pads
from drone_energy.policies import TablePolicy
from drone_energy.solver import solve_exact


@pytest.fixture(scope="module")
def p():
    return ModelParams()


@pytest.fixture(scope="module")
def table(p):
    return TablePolicy.from_solution(solve_exact(p, dx=0.1))


def constant_table(p, s, S):
    """An (s, S) rule with the same thresholds at every step."""
    T = p.horizon
    return TablePolicy(np.full((T, 1), float(s)), np.full((T, 1), float(S)), np.full((T, 1), 1.0), p, name="const")


def test_enough_pads_and_instant_charging_is_the_single_drone_model(p, table):
    d = draw_swarms(p, 300, 4, seed=3)
    costs, counters, _ = simulate(p, table, draw(p, 1200, 3))
    r, _ = run_pads(p, PadParams(pads=4, charge_rate=100.0), TableRequests(table), d)
    np.testing.assert_array_equal(r.drone_cost.ravel(), costs)  # bit for bit
    assert r.critical.sum() * 4 == counters["critical"].sum()
    assert r.charges.sum() * 4 == counters["recharges"].sum()
    assert r.wait_steps.max() == 0


def test_a_charge_takes_ceil_a_over_r_steps_on_the_pad(p):
    pp = PadParams(pads=1, charge_rate=10.0)
    pol = TableRequests(constant_table(p, 60, 100))  # asks at once, charges to full
    sim = PadSim(p, pp, draw_swarms(p, 1, 1, seed=5))
    sim.observe()
    m0, x0 = float(sim.mean[0, 0]), float(sim.x[0, 0])
    a = 100.0 - m0
    k = math.ceil(a / 10.0)
    sim.act(pol.request(sim), pol)
    levels = [x0]
    modes = []
    while sim.t < k:
        modes.append(int(sim.mode[0, 0]))
        levels.append(float(sim.x[0, 0]))
        if sim.t < k:
            sim.observe()
            sim.act(pol.request(sim), pol)
    assert modes == [PAD] * (k - 1)
    assert int(sim.mode[0, 0]) == FLY  # took off on the k-th step
    np.testing.assert_allclose(np.diff(levels[:k]), 10.0)  # r per ground step, no consumption
    d0 = sim.d.consumption[0, 0, k - 1]
    assert sim.x[0, 0] == pytest.approx(x0 + a - d0)
    # cost: K + c a at the start, h + w on the ground steps, h after the take-off step
    w = pp.wait_cost
    expect = float(charge_cost(p, a))
    for j in range(1, k):
        expect += p.discount ** (j - 1) * (float(holding_cost(p, x0 + 10.0 * j)) + w)
    expect += p.discount ** (k - 1) * float(holding_cost(p, x0 + a - d0))
    assert sim.discounted[0, 0] == pytest.approx(expect, rel=1e-12)


@pytest.mark.parametrize("mode", ["air", "ground"])
def test_queued_drone_hovers_or_waits_on_the_ground(p, mode):
    pp = PadParams(pads=1, charge_rate=5.0, wait_mode=mode, hover_factor=0.5)
    pol = TableRequests(constant_table(p, 70, 100))
    sim = PadSim(p, pp, draw_swarms(p, 1, 2, seed=8))
    sim.observe()
    sim.act(pol.request(sim), pol)
    assert sorted(sim.mode[0].tolist()) == [WAIT, PAD]
    i = int(np.flatnonzero(sim.mode[0] == WAIT)[0])
    before = float(sim.d.x0[0, i])
    hover = 0.5 * sim.d.consumption[0, i, 0] if mode == "air" else 0.0
    assert sim.x[0, i] == pytest.approx(before - hover)
    assert sim.wait_steps[0, i] == 1
    assert sim.critical[0, i] == 0  # well above x_safe


def test_pads_are_never_over_booked_and_priority_serves_the_riskiest(p, table):
    pp = PadParams(pads=2, charge_rate=5.0)
    d = draw_swarms(p, 200, 6, seed=11)
    for allocator in ("fifo", "priority"):
        pol = TableRequests(table, allocator)
        sim = PadSim(p, pp, d)
        while not sim.done:
            sim.observe()
            waiting_before = (sim.mode == WAIT) | ((sim.mode == 0) & pol.request(sim))
            score = np.where(waiting_before, sim.mean, np.inf)
            sim.act(pol.request(sim), pol)
            assert (sim.mode == PAD).sum(axis=1).max() <= 2
            if allocator == "priority":
                # no drone left queued holds a lower mean than one granted this step (same variance)
                new_pad = waiting_before & (sim.mode == PAD)
                left = waiting_before & (sim.mode == WAIT)
                both = new_pad.any(axis=1) & left.any(axis=1)
                v = sim.b.var
                same_var = (np.where(waiting_before, v, -np.inf).max(axis=1)
                            - np.where(waiting_before, v, np.inf).min(axis=1)) < 1e-9
                ok = np.where(new_pad, score, -np.inf).max(axis=1) <= np.where(left, score, np.inf).min(axis=1)
                assert ok[both & same_var].all()
        assert sim.hazard_num.sum() >= sim.charges.sum()  # grants (a few may be declined)
        assert (sim.hazard_num <= sim.hazard_den).all()


def test_common_random_numbers_pair_policies(p, table):
    pp = PadParams(pads=1, charge_rate=10.0)
    d = draw_swarms(p, 400, 3, seed=2)
    fifo, _ = run_pads(p, pp, TableRequests(table, "fifo"), d)
    again, _ = run_pads(p, pp, TableRequests(table, "fifo"), d)
    prio, _ = run_pads(p, pp, TableRequests(table, "priority"), d)
    np.testing.assert_array_equal(fifo.cost, again.cost)
    pair = compare_pads(prio, fifo)
    assert pair.cost == pytest.approx(prio.cost.mean() - fifo.cost.mean())
    assert pair.cost_se < max(prio.summary()["cost_se"], fifo.summary()["cost_se"])  # pairing removes noise
    s = fifo.summary()
    assert 0 < s["utilization"] <= 1 and s["mean_wait"] > 0 and s["wait_steps"] > 0


def test_bad_pad_parameters_are_one_line_errors():
    with pytest.raises(ConfigError, match="pads.pads"):
        PadParams(pads=0)
    with pytest.raises(ConfigError, match="pads.wait_mode"):
        PadParams(wait_mode="sea")
    with pytest.raises(ConfigError, match="pads.charge_rate"):
        PadParams.from_mapping({"charge_rate": 0})
    with pytest.raises(ConfigError, match="pads.speed: unknown key"):
        PadParams.from_mapping({"speed": 1})
    assert PadParams.from_mapping({"pads": 3.0}).pads == 3
    np.testing.assert_array_equal(PadParams(charge_rate=10).charge_steps([0.5, 10.0, 10.0 + 1e-12, 25.0]), [1, 1, 1, 3])


# ------------------------------------------------------------------ policies (b)-(d)

from drone_energy.pads.meanfield import (  # noqa: E402
    MeanFieldPolicy,
    estimate_hazard,
    solve_mean_field,
    solve_queue_aware,
)
from drone_energy.pads.rollout import RolloutPolicy  # noqa: E402


def test_free_pads_and_instant_charging_give_the_solvers_table(p):
    q = solve_queue_aware(p, PadParams(charge_rate=100.0))
    e = solve_exact(p, dx=0.25)
    assert q.value == pytest.approx(e.value, abs=1e-6)
    for row in q.thresholds():
        t = row["t"]
        assert abs(row["s"] - e.s[t, 0]) <= 0.25 + 1e-9  # the highest asking grid point sits below s_t
        assert abs(row["S"] - e.S[t, 0]) <= 0.25 + 1e-9


def test_queue_aware_dp_value_is_what_the_simulator_measures(p):
    pp = PadParams(pads=3, charge_rate=10.0)  # as many pads as drones: no queue, but charging takes time
    q = solve_queue_aware(p, pp)
    r, _ = run_pads(p, pp, MeanFieldPolicy(q), draw_swarms(p, 1500, 3, seed=4))
    s = r.summary()
    assert s["wait_steps"] == 0
    assert abs(s["cost"] - q.value) < 3 * s["cost_se"]  # the DP's model is the simulator's
    assert q.value > solve_exact(p, dx=0.25).value + 1.0  # slow charging costs


def test_hazard_estimate_leans_on_pooled_rates_where_few_drones_waited():
    num = np.zeros((3, 4))
    den = np.zeros((3, 4))
    num[0, 0], den[0, 0] = 50, 100  # j = 0: half are granted at once
    num[1, 1], den[1, 1] = 1, 1  # one drone at j = 1, granted
    g = estimate_hazard(num, den, shrink=20)
    assert g[0, 0] == pytest.approx((50 + 20 * 0.5) / 120)
    assert g[2, 0] == pytest.approx(0.5)  # never seen at t = 2: the pooled rate
    assert g[1, 1] == pytest.approx((1 + 20 * 0.5) / 21)  # j = 1 too rare to pool: carries j = 0's rate
    assert g[0, 3] == pytest.approx(0.5)


@pytest.fixture(scope="module")
def congested(p):
    pp = PadParams(pads=2, charge_rate=5.0)  # 4 drones need 12 %/step of 10 available: long queues
    mf = solve_mean_field(p, pp, draw_swarms(p, 200, 4, seed=99), allocator="priority", max_iterations=4)
    return pp, mf


def test_mean_field_table_beats_the_queue_blind_one_on_test_draws(p, table, congested):
    pp, mf = congested
    assert 1 <= mf.iterations <= 4 and len(mf.history) == mf.iterations
    assert mf.history[0]["queued_drone_steps"] > 0
    d = draw_swarms(p, 300, 4, seed=7)  # not the training draws
    blind, _ = run_pads(p, pp, TableRequests(table), d)
    aware, _ = run_pads(p, pp, mf.policy, d)
    pair = compare_pads(aware, blind)
    assert pair.cost < -5 * pair.cost_se
    assert pair.critical < -5 * pair.critical_se  # it asks before the queue makes it fly low


def test_fork_continues_exactly_like_the_original(p, table):
    pp = PadParams(pads=1, charge_rate=5.0)
    pol = TableRequests(table, "priority")
    d = draw_swarms(p, 20, 3, seed=12)
    sim = PadSim(p, pp, d)
    for _ in range(15):
        sim.step(pol)
    sim.observe()
    twin = sim.fork(np.arange(20), sim.x, d)
    before = sim.discounted.copy()
    for s in (sim, twin):
        s.act(pol.request(s), pol)
        while not s.done:
            s.step(pol)
    np.testing.assert_allclose(sim.discounted - before, twin.discounted, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(sim.mode, twin.mode)


def test_rollout_improves_on_its_base_in_a_congested_swarm(p, table, congested):
    pp, _ = congested
    d = draw_swarms(p, 30, 4, seed=21)
    blind = TableRequests(table, "priority")
    base, _ = run_pads(p, pp, blind, d)
    ro = RolloutPolicy(blind, samples=8, seed=1)
    ref, _ = run_pads(p, pp, ro, d)
    pair = compare_pads(ref, base)
    assert ro.decisions_changed > 0
    assert pair.cost < -2 * pair.cost_se
    assert pair.critical < -3 * pair.critical_se
