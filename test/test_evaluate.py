import numpy as np
import pytest

from drone_energy.evaluate import compare, draw, evaluate, simulate
from drone_energy.model import ModelParams, step_cost
from drone_energy.onboard import DroneController
from drone_energy.policies import FailsafePolicy, StaticPolicy, TablePolicy
from drone_energy.solver import solve_exact


def test_same_seed_same_numbers():
    p = ModelParams()
    a = evaluate(p, StaticPolicy(25, 40), episodes=500, seed=9)
    b = evaluate(p, StaticPolicy(25, 40), episodes=500, seed=9)
    c = evaluate(p, StaticPolicy(25, 40), episodes=500, seed=10)
    np.testing.assert_array_equal(a.episode_costs, b.episode_costs)
    assert a.mean != c.mean


def test_paired_comparison_on_common_draws():
    p = ModelParams()
    d = draw(p, 4000, 1)
    dp = evaluate(p, TablePolicy.from_solution(solve_exact(p, dx=0.1)), draws=d)
    fs = evaluate(p, FailsafePolicy(30), draws=d)
    pair = compare(fs, dp)
    assert pair.diff_mean == pytest.approx(fs.mean - dp.mean, rel=1e-12)
    assert pair.diff_mean > 10 * pair.diff_stderr  # the optimum is clearly better
    assert pair.diff_stderr < fs.stderr + dp.stderr  # pairing removes common noise


def test_costs_and_counters_recomputed_by_hand():
    p = ModelParams()
    d = draw(p, 20, 4)
    pol = StaticPolicy(30, 45)
    costs, counters, tr = simulate(p, pol, d, keep=True)
    for i in range(20):
        x = d.x0[i]
        total = 0.0
        for t in range(p.horizon):
            assert tr.level[i, t] == x
            a = tr.action[i, t]
            total += p.discount**t * float(step_cost(p, x, a, d.consumption[i, t]))
            x = max(0.0, x + a - d.consumption[i, t])
        assert abs(total - costs[i]) < 1e-9
    assert counters["critical"].sum() == (tr.post < p.x_safe).sum()
    assert counters["failures"].sum() == (tr.post < 0).sum()


def test_onboard_controller_equals_vectorized_evaluator():
    p = ModelParams()
    pol = TablePolicy.from_solution(solve_exact(p, dx=0.1))
    d = draw(p, 5, 77)
    _, _, tr = simulate(p, pol, d, keep=True)
    for i in range(5):
        ctl = DroneController(p, pol)
        decisions = [ctl.decide(tr.reading[i, t]) for t in range(p.horizon)]
        np.testing.assert_array_equal([x.charge for x in decisions], tr.action[i])
        np.testing.assert_array_equal([x.mean for x in decisions], tr.mean[i])


def test_controller_silence_failsafe():
    p = ModelParams()
    pol = StaticPolicy(10, 20)
    ctl = DroneController(p, pol, silence_steps=3)
    first = ctl.decide(60.0)
    assert first.accepted and first.charge == 0.0
    missed = [ctl.decide(None) for _ in range(3)]
    assert [m.failsafe for m in missed] == [False, False, True]
    assert missed[-1].charge == 100.0 - missed[-1].mean
    assert missed[1].var > missed[0].var > first.var
    back = ctl.decide(float("nan"))
    assert back.failsafe
    ok = ctl.decide(99.0)
    assert ok.accepted and not ok.failsafe


def test_filter_params_drive_the_belief_only():
    """A drone whose filter believes other parameters: true dynamics and cost stay those of p."""
    p = ModelParams()
    q = p.replace(mean_consumption=3.3, sd_observation=1.5)
    pol = StaticPolicy(30, 45)
    d = draw(p, 6, 5)
    costs, _, tr = simulate(p, pol, d, keep=True, filter_params=q)
    _, _, same = simulate(p, pol, d, keep=True)
    np.testing.assert_array_equal(tr.level[:, 0], same.level[:, 0])  # same true start
    assert not np.array_equal(tr.mean, same.mean)
    for i in range(6):
        ctl = DroneController(q, pol)
        decisions = [ctl.decide(tr.reading[i, t]) for t in range(p.horizon)]
        np.testing.assert_array_equal([x.mean for x in decisions], tr.mean[i])
        x, total = d.x0[i], 0.0
        for t in range(p.horizon):
            total += p.discount**t * float(step_cost(p, x, tr.action[i, t], d.consumption[i, t]))
            x = max(0.0, x + tr.action[i, t] - d.consumption[i, t])
        assert abs(total - costs[i]) < 1e-9
    assert evaluate(p, pol, draws=d, filter_params=q).mean == costs.mean()
