import math

import numpy as np
import pytest
from scipy import integrate

from drone_energy.config import load_params
from drone_energy.errors import ConfigError
from drone_energy.model import (
    ModelParams,
    clip_action,
    expected_holding_cost,
    holding_cost,
    next_level,
    step_cost,
)


def test_defaults_match_spec():
    p = load_params()
    assert p == ModelParams()
    assert (p.fixed_cost, p.unit_cost, p.x_safe, p.horizon, p.discount) == (5.0, 0.5, 20.0, 50, 0.95)


@pytest.mark.parametrize(
    "section, key",
    [
        ({"fixed_costs": 1.0}, "fixed_costs"),
        ({"unit_cost": "cheap"}, "unit_cost"),
        ({"sd_consumption": -1.0}, "sd_consumption"),
        ({"horizon": 0}, "horizon"),
        ({"horizon": 2.5}, "horizon"),
        ({"discount": 1.0}, "discount"),
        ({"discount": -0.1}, "discount"),
        ({"x_safe": 0.0}, "x_safe"),
        ({"x_safe": 100.0}, "x_safe"),
        ({"beta_c": float("nan")}, "beta_c"),
        ({"sd_observation": 0.0}, "sd_observation"),
        ({"initial_mean": True}, "initial_mean"),
    ],
)
def test_bad_values_name_the_key(section, key):
    with pytest.raises(ConfigError) as err:
        ModelParams.from_mapping(section)
    message = str(err.value)
    assert key in message and "\n" not in message


def test_bad_yaml_file(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("model: [1, 2\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_params(bad)
    with pytest.raises(ConfigError, match="cannot read"):
        load_params(tmp_path / "missing.yaml")


def test_hash_changes_with_parameters():
    p = ModelParams()
    assert p.hash() == ModelParams().hash()
    assert p.hash() != p.replace(fixed_cost=5.5).hash()


def test_holding_cost_pieces_and_jumps():
    p = ModelParams()
    z = np.array([-0.001, 0.0, 10.0, 19.999, 20.0, 50.0])
    h = holding_cost(p, z)
    assert h[0] == p.failure_penalty
    assert h[1] == pytest.approx(p.beta_c * 400)
    assert h[2] == pytest.approx(p.beta_c * 100)
    assert h[3] == pytest.approx(p.beta_c * 0.001**2)
    assert h[4] == pytest.approx(p.beta_h * 20)  # jumps up at x_safe
    assert h[5] == pytest.approx(5.0)


def test_step_cost_and_dynamics():
    p = ModelParams()
    x, a, d = np.array([30.0, 30.0, 2.0]), np.array([0.0, 10.0, 0.0]), np.array([3.0, 3.0, 3.0])
    np.testing.assert_allclose(step_cost(p, x, a, d), [0.1 * 27, 5 + 5 + 0.1 * 37, 100.0])
    np.testing.assert_allclose(next_level(x, a, d), [27.0, 37.0, 0.0])
    np.testing.assert_allclose(clip_action(np.array([95.0, 20.0, 101.0]), np.array([10.0, -1.0, 5.0])), [5.0, 0.0, 0.0])


@pytest.mark.parametrize("mean, var", [(25.0, 2.5), (18.0, 4.0), (1.0, 3.0), (-2.0, 1.0), (60.0, 0.5)])
def test_expected_holding_cost_matches_quadrature(mean, var):
    p = ModelParams()
    sd = math.sqrt(var)

    def integrand(z):
        return float(holding_cost(p, z)) * math.exp(-0.5 * ((z - mean) / sd) ** 2) / (sd * math.sqrt(2 * math.pi))

    # integrate piecewise so quad sees the discontinuities at 0 and x_safe
    edges = [mean - 12 * sd, 0.0, p.x_safe, mean + 12 * sd]
    edges = sorted(e for e in edges if mean - 12 * sd <= e <= mean + 12 * sd)
    total = sum(integrate.quad(integrand, lo, hi, limit=200)[0] for lo, hi in zip(edges[:-1], edges[1:], strict=True))
    assert float(expected_holding_cost(p, np.array(mean), var)) == pytest.approx(total, rel=1e-7, abs=1e-9)


def test_expected_holding_cost_zero_variance_is_h():
    p = ModelParams()
    z = np.array([-1.0, 5.0, 30.0])
    np.testing.assert_allclose(expected_holding_cost(p, z, 0.0), holding_cost(p, z))
