"""The actors shipped under config/policies/ load by spec and stay near the exact optimum."""

from __future__ import annotations

import numpy as np
import pytest

from drone_energy.evaluate import compare, draw, evaluate
from drone_energy.model import ModelParams
from drone_energy.onboard import DroneController
from drone_energy.policies import TablePolicy, policy_from_spec
from drone_energy.solver import solve_exact

P = ModelParams()


@pytest.fixture(scope="module")
def dp_on_draws():
    d = draw(P, 20_000, seed=4242)
    return d, evaluate(P, TablePolicy.from_solution(solve_exact(P)), draws=d)


@pytest.mark.parametrize("mode, band", [("mean_time", 0.01), ("mean", 0.02)])
def test_shipped_actor_is_near_the_optimum(mode, band, dp_on_draws):
    d, dp = dp_on_draws
    policy = policy_from_spec(f"actor:config/policies/ddpg-{mode}", P)
    assert policy.actor.obs_mode == mode and policy.actor.manifest["model_hash"] == P.hash()
    pair = compare(evaluate(P, policy, draws=d), dp)
    # 20,000 paired episodes: the gap's SE is about 0.01, far below the band
    assert pair.diff_mean < band * dp.mean, (pair.diff_mean, pair.diff_stderr)


def test_shipped_actor_runs_in_the_onboard_controller():
    """The belief node's loop (DroneController) drives the actor one drone at a time."""
    ctl = DroneController(P, policy_from_spec("actor:config/policies/ddpg-mean_time", P))
    rng = np.random.default_rng(0)
    x, charges = 50.0, []
    for _ in range(P.horizon):
        dec = ctl.decide(x + 2.0 * rng.standard_normal())
        charges.append(dec.charge)
        x = max(0.0, x + dec.charge - 3.0 - rng.standard_normal())
    assert charges.count(0.0) > 30 and 0 < sum(c > 0 for c in charges) < 20
