import math

import numpy as np
import pytest

from drone_energy import risk
from drone_energy.errors import ConfigError
from drone_energy.model import ModelParams


def test_step_risk_matches_monte_carlo():
    p = ModelParams()
    rng = np.random.default_rng(7)
    mean, var, a = 24.0, 1.7, 2.5
    n = 400_000
    x = mean + math.sqrt(var) * rng.standard_normal(n)
    d = p.mean_consumption + p.sd_consumption * rng.standard_normal(n)
    z = x + a - d
    crit, fail = risk.step_risk(p, mean, var, a)
    for prob, emp in ((crit, np.mean(z < p.x_safe)), (fail, np.mean(z < 0))):
        se = math.sqrt(max(prob * (1 - prob), 1e-12) / n)
        assert abs(emp - prob) < 4 * se + 1e-6


def test_scalar_path_equals_vector_path():
    p = ModelParams(sd_consumption=1.5)
    means = np.linspace(-5, 105, 57)
    vars_ = np.linspace(0.3, 12.0, 57)
    acts = np.linspace(0, 30, 57)[::-1]
    crit, fail = risk.step_risk(p, means, vars_, acts)
    for i in range(means.size):
        c1, f1 = risk.step_risk_one(p, float(means[i]), float(vars_[i]), float(acts[i]))
        assert c1 == pytest.approx(crit[i], rel=1e-12, abs=1e-15)
        assert f1 == pytest.approx(fail[i], rel=1e-12, abs=1e-15)


def test_floor_puts_the_risk_exactly_at_eps():
    p = ModelParams()
    for eps in (0.2, 0.05, 1e-3, 1e-4, 1e-8):
        for var in (0.5, 1.6, 7.0):
            y = risk.z_min(p, eps, var)
            crit, _ = risk.step_risk(p, y, var, 0.0)
            assert crit == pytest.approx(eps, rel=1e-6)
            assert risk.step_risk(p, y + 0.01, var, 0.0)[0] < eps < risk.step_risk(p, y - 0.01, var, 0.0)[0]


def test_z_min_vectorized_over_steps_and_columns():
    p = ModelParams()
    v = np.array([[0.5, 1.5], [2.0, 3.0]])
    out = risk.z_min(p, 0.01, v)
    assert out.shape == (2, 2)
    assert out[1, 1] == pytest.approx(risk.z_min(p, 0.01, 3.0))
    assert np.all(np.diff(out, axis=1) > 0)  # more variance, higher floor


def test_infeasible_eps_names_eps_and_step():
    p = ModelParams(sd_consumption=15.0)
    v = np.array([0.5, 0.5, 400.0])
    with pytest.raises(risk.InfeasibleRisk, match=r"eps=0\.001 is infeasible at t=2"):
        risk.z_min(p, 1e-3, v)
    with pytest.raises(risk.InfeasibleRisk, match=r"eps=1e-06 .* t=4"):
        risk.z_min(p, 1e-6, 400.0, t=4)
    assert isinstance(risk.InfeasibleRisk("x"), ConfigError)


@pytest.mark.parametrize("bad", [0.0, 1.0, -0.1, 1.5, float("nan"), True, "0.1"])
def test_eps_out_of_range_is_a_one_line_error(bad):
    with pytest.raises(ConfigError, match="probability in"):
        risk.z_min(ModelParams(), bad, 1.0)


def test_eps_extremes():
    p = ModelParams()
    # eps close to 1: the floor drops far below x_safe + Dbar (any decision meets it)
    assert risk.z_min(p, 1 - 1e-9, 1.0) < p.x_safe
    # eps tiny but representable: still finite and below 100 at the default variances
    assert p.x_safe + p.mean_consumption < risk.z_min(p, 1e-12, 1.0) < 100
