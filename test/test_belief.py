import numpy as np
import pytest

from drone_energy import belief
from drone_energy.model import ModelParams


def direct_posterior(p: ModelParams, actions, readings, t):
    """Posterior of x_t given y_0..y_t by conditioning the joint Gaussian directly.

    x_k = x_0 + sum_{j<k} (a_j - D_j) (no floor), y_k = x_k + eta_k; NaN readings are absent.
    """
    n = t + 1
    # Covariance of x_0..x_t: Var x_0 + sD^2 * min(i, k)
    idx = np.arange(n)
    cov_x = p.initial_sd**2 + p.sd_consumption**2 * np.minimum.outer(idx, idx)
    mean_x = p.initial_mean + np.concatenate([[0.0], np.cumsum(np.asarray(actions[:t]) - p.mean_consumption)])
    seen = [k for k in range(n) if np.isfinite(readings[k])]
    if not seen:
        return mean_x[t], cov_x[t, t]
    s = np.array(seen)
    cov_yy = cov_x[np.ix_(s, s)] + p.sd_observation**2 * np.eye(len(s))
    cov_xy = cov_x[t, s]
    resid = np.asarray(readings)[s] - mean_x[s]
    gain = np.linalg.solve(cov_yy, cov_xy)
    return mean_x[t] + gain @ resid, cov_x[t, t] - gain @ cov_xy


def test_filter_matches_direct_bayes_with_missing_readings():
    p = ModelParams()
    rng = np.random.default_rng(3)
    T = 12
    actions = rng.uniform(0, 10, T) * (rng.random(T) < 0.3)
    readings = 50 + rng.normal(0, 5, T)
    readings[[4, 5, 9]] = np.nan  # predict-only steps
    b = belief.initial(p, np.array(readings[0]))
    for t in range(T):
        if t > 0:
            b = belief.step(p, b, np.array(actions[t - 1]), np.array(readings[t]))
        m, v = direct_posterior(p, actions, readings, t)
        assert float(b.mean) == pytest.approx(m, rel=1e-10, abs=1e-9)
        assert float(b.var) == pytest.approx(v, rel=1e-10)


def test_vectorized_over_drones():
    p = ModelParams()
    y = np.array([48.0, np.nan, 55.0])
    b = belief.initial(p, y)
    assert b.mean.shape == (3,)
    assert b.mean[1] == p.initial_mean and b.var[1] == p.initial_sd**2
    b2 = belief.step(p, b, np.array([0.0, 10.0, 0.0]), np.array([45.0, 56.0, np.nan]))
    assert b2.var[2] == pytest.approx(b.var[2] + p.sd_consumption**2)


def test_nominal_and_stationary_variances():
    p = ModelParams()
    sig = belief.nominal_variances(p)
    assert sig[0] == pytest.approx(16 * 4 / 20)
    b = belief.initial(p, np.array(50.0))
    for t in range(1, p.horizon):
        b = belief.step(p, b, np.array(0.0), np.array(47.0))
        assert float(b.var) == pytest.approx(sig[t], rel=1e-12)
    s = belief.stationary_variance(p)
    assert sig[-1] == pytest.approx(s, rel=1e-9)
    assert float(belief.nominal_variances(p, 200)[-1]) == pytest.approx(s, rel=1e-12)


def test_transition_variance_by_simulation():
    """Var(xhat_{t+1} | xhat_t, a) = q_t, with the true level drawn from the belief."""
    p = ModelParams()
    rng = np.random.default_rng(11)
    n = 400_000
    var_t = 1.9
    x = 40.0 + np.sqrt(var_t) * rng.standard_normal(n)
    nxt = x - p.mean_consumption - p.sd_consumption * rng.standard_normal(n) + p.sd_observation * rng.standard_normal(n)
    b = belief.step(p, belief.Belief(np.full(n, 40.0), np.full(n, var_t)), np.zeros(n), nxt)
    assert b.mean.mean() == pytest.approx(40.0 - p.mean_consumption, abs=0.01)
    assert b.mean.var() == pytest.approx(float(belief.transition_variance(p, var_t)), rel=0.01)


def test_initial_mean_law():
    p = ModelParams()
    rng = np.random.default_rng(5)
    x0 = p.initial_mean + p.initial_sd * rng.standard_normal(300_000)
    b = belief.initial(p, x0 + p.sd_observation * rng.standard_normal(x0.size))
    m, v = belief.initial_mean_law(p)
    assert b.mean.mean() == pytest.approx(m, abs=0.02)
    assert b.mean.var() == pytest.approx(v, rel=0.01)
