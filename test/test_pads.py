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
