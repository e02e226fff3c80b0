"""The training environments step the core: same costs as the evaluator, gymnasium-valid."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from drone_energy.actor_runtime import Actor, ActorPolicy, Network, charge_from_output
from drone_energy.evaluate import draw, evaluate
from drone_energy.learn import ENV_ID, register
from drone_energy.learn.env import BatchEnv, DroneBatteryEnv
from drone_energy.model import ModelParams

P = ModelParams()


def random_net(n_obs: int, n_act: int, seed: int = 0) -> Network:
    rng = np.random.default_rng(seed)
    sizes = [n_obs, 16, 8, n_act]
    return Network([(rng.normal(0, 1, (a, b)).astype(np.float32), rng.normal(0, 0.5, b).astype(np.float32))
                    for a, b in zip(sizes[:-1], sizes[1:], strict=True)])


@pytest.mark.parametrize("mode", ["history", "belief", "mean", "mean_time"])
@pytest.mark.parametrize("mapping", ["target", "threshold", "sS"])
def test_gymnasium_env_checker(mode, mapping):
    env = DroneBatteryEnv(mode, mapping)
    check_env(env, skip_render_check=True)
    obs, _ = env.reset(seed=3)
    assert env.observation_space.contains(obs)
    steps, done = 0, False
    while not done:
        obs, reward, done, truncated, info = env.step(env.action_space.sample())
        assert env.observation_space.contains(obs) and not truncated and reward <= 0
        steps += 1
    assert steps == P.horizon


def test_registered_id_makes_the_env():
    register()
    register()  # idempotent
    env = gym.make(ENV_ID, obs_mode="belief")
    assert env.observation_space.shape == (2,)
    env.close()


@pytest.mark.parametrize("mode", ["history", "mean_time"])
def test_batch_env_costs_equal_the_evaluator(mode):
    """Stepping BatchEnv with an actor gives the evaluator's discounted cost on the same draws."""
    from drone_energy.actor_runtime import obs_size

    mapping = "threshold"
    actor = Actor(random_net(obs_size(mode, P), 2, seed=4), mode, mapping, P)
    env = BatchEnv(P, mode, mapping)
    obs = env.reset(200, seed=11)
    total, weight = np.zeros(200), 1.0
    while obs is not None:
        obs, cost, _ = env.step(actor.net(obs))
        total += weight * cost
        weight *= P.discount
    ev = evaluate(P, ActorPolicy(actor), draws=draw(P, 200, 11))
    np.testing.assert_allclose(total, ev.episode_costs, rtol=1e-12)


def test_mappings_say_exactly_zero():
    mean = np.array([10.0, 30.0, 50.0, 99.0])
    a = charge_from_output("target", mean, np.array([[0.4], [0.29], [0.6], [1.0]]))
    np.testing.assert_allclose(a, [30.0, 0.0, 10.0, 1.0])
    b = charge_from_output("threshold", mean, np.array([[0.2, 0.4], [0.2, 0.4], [0.9, 0.4], [1.0, 1.0]]))
    np.testing.assert_allclose(b, [30.0, 0.0, 0.0, 1.0])
    assert (a == 0).sum() == 1 and (b == 0).sum() == 2


def test_importing_learn_registers_nothing():
    """No import side effect: the env id exists only after an explicit register()."""
    import subprocess
    import sys

    code = ("import gymnasium as gym, drone_energy.learn, drone_energy.learn.ddpg, drone_energy.learn.env as e;"
            "print(e.ENV_ID in gym.registry); e.register(); print(e.ENV_ID in gym.registry)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["False", "True"]
