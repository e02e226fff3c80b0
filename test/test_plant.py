"""evaluate.Plant and the reading channel of evaluate.simulate."""

from __future__ import annotations

import numpy as np
import pytest

from drone_energy import belief
from drone_energy.evaluate import Plant, draw, simulate
from drone_energy.model import ModelParams, clip_action, next_level, step_cost
from drone_energy.onboard import DroneController, missions_with_late_steps
from drone_energy.policies import FailsafePolicy, StaticPolicy, TablePolicy
from drone_energy.solver import solve_exact


def test_plant_steps_the_core_dynamics_and_costs():
    p = ModelParams(horizon=4)
    d = draw(p, 2, seed=5)
    plant = Plant(p, d)
    x = d.x0.copy()
    total = np.zeros(2)
    for t in range(4):
        assert plant.reading().tolist() == (x + d.noise[:, t]).tolist()
        a = np.array([0.0, 10.0])
        cost, z = plant.apply(a)
        assert cost.tolist() == step_cost(p, x, a, d.consumption[:, t]).tolist()
        assert z.tolist() == (x + a - d.consumption[:, t]).tolist()
        total += p.discount**t * cost
        x = next_level(x, a, d.consumption[:, t])
    assert plant.done and plant.recharges.tolist() == [0, 4]
    assert plant.discounted == pytest.approx(total, rel=1e-15)
    with pytest.raises(RuntimeError):
        plant.apply(np.zeros(2))


@pytest.fixture(scope="module")
def dp_table():
    p = ModelParams()
    return TablePolicy.from_solution(solve_exact(p, dx=0.1))


@pytest.mark.parametrize("kind", ["dp", "static", "failsafe"])
def test_simulate_equals_per_drone_controllers_through_a_channel(kind, dp_table):
    """The offline evaluator and DroneController (float fast path) agree bit for bit, also on a lossy channel."""
    p = ModelParams()
    policy = {"dp": dp_table, "static": StaticPolicy(30.0, 80.0), "failsafe": FailsafePolicy(30.0)}[kind]
    d = draw(p, 3, seed=9)

    def channel(y):  # drop every 4th step's reading of drone 1, round the rest to 0.1 %
        out = np.round(y, 1)
        if channel.t % 4 == 0:
            out[1] = np.nan
        channel.t += 1
        return out

    channel.t = 0
    costs, _, traj = simulate(p, policy, d, keep=True, channel=channel)
    plant = Plant(p, d)
    controllers = [DroneController(p, policy, silence_steps=100) for _ in range(3)]
    for t in range(p.horizon):
        y = np.round(plant.reading(), 1)
        if t % 4 == 0:
            y[1] = np.nan
        a = np.array([c.decide(None if np.isnan(v) else v).charge for c, v in zip(controllers, y, strict=True)])
        assert a.tolist() == traj.action[:, t].tolist()
        plant.apply(a)
    assert plant.discounted.tolist() == costs.tolist()


def test_act_one_equals_act_on_zero_d_arrays(dp_table):
    rng = np.random.default_rng(4)
    levels = dp_table.var_levels
    for policy in (dp_table, StaticPolicy(25.0, 75.0), FailsafePolicy(30.0)):
        for _ in range(2000):
            t = int(rng.integers(-2, 60))
            mean = float(rng.uniform(-5, 105))
            var = float(levels[min(max(t, 0), 49), int(rng.integers(0, levels.shape[1]))] * rng.choice([1.0, 1.0 + 1e-12, 1.3]))
            y = float(rng.choice([np.nan, rng.uniform(0, 100)]))
            want = float(policy.act(t, np.array(mean), np.array(var), np.array(y)))
            assert policy.act_one(t, mean, var, y) == want, (policy.name, t, mean, var, y)


def test_missions_with_late_steps(dp_table):
    """No late step: the offline evaluator exactly. A late recharge: not applied, the drone's belief goes on."""
    p = ModelParams()
    d = draw(p, 4, seed=3)
    costs, _, traj = simulate(p, dp_table, d, keep=True)
    same, commanded = missions_with_late_steps(p, dp_table, d, [set() for _ in range(4)])
    assert same.tolist() == costs.tolist() and commanded.tolist() == traj.action.tolist()

    t = int(np.flatnonzero(traj.action[0] > 0)[0])  # drone 0's first recharge comes too late
    late_costs, late_commanded = missions_with_late_steps(p, dp_table, d, [{t}, set(), set(), set()])
    assert late_commanded[0, t] == traj.action[0, t]  # it was decided, just not applied
    assert late_costs[0] != costs[0] and late_costs[1:].tolist() == costs[1:].tolist()
    # The same mission by hand, from the model and the filter alone (no DroneController, nothing of
    # the function's output fed back): the array filter and `policy.act` decide, the true level follows
    # `next_level` and pays `step_cost`, with drone 0's charge at t not applied but believed.
    # Tolerance 1e-9: the controller takes the scalar path (step_one, act_one), the same formulas.
    x, b, believed = d.x0.copy(), None, np.zeros(4)
    cost, want = np.zeros(4), np.zeros((4, p.horizon))
    for step in range(p.horizon):
        y = x + d.noise[:, step]
        b = belief.initial(p, y) if step == 0 else belief.step(p, b, believed, y)
        believed = clip_action(b.mean, dp_table.act(step, b.mean, b.var, y))
        want[:, step] = believed
        applied = np.where(np.arange(4) == 0, 0.0, 1.0) * believed if step == t else believed
        cost += p.discount**step * step_cost(p, x, applied, d.consumption[:, step])
        x = next_level(x, applied, d.consumption[:, step])
    assert late_commanded == pytest.approx(want, abs=1e-9)
    assert late_costs == pytest.approx(cost, abs=1e-9)
    assert np.any(want[0, t + 1:] != traj.action[0, t + 1:])  # the late step changed what drone 0 did next
