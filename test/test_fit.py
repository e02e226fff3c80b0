"""drone_energy.fit: exact likelihood, recovery of known parameters, and the cost of the fitted policy."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import multivariate_normal

from drone_energy import evaluate, fit
from drone_energy.model import ModelParams
from drone_energy.policies import TablePolicy
from drone_energy.solver import solve_exact


def test_log_likelihood_equals_the_joint_gaussian_density():
    """Independent check: y of one drone is jointly normal with a closed-form mean and covariance."""
    p = ModelParams(mean_consumption=2.5, sd_consumption=1.3, sd_observation=1.7, initial_mean=60.0, initial_sd=3.0)
    y = np.array([[61.0, 57.5, np.nan, 52.0, 60.0], [58.0, 56.0, 54.5, 51.0, 49.0]])
    a = np.array([[0.0, 0.0, 0.0, 12.0, 0.0], [0.0, 0.0, 0.0, 0.0, 0.0]])
    want = 0.0
    t = np.arange(y.shape[1])
    for i in range(2):
        mean = p.initial_mean + np.concatenate([[0.0], np.cumsum(a[i])[:-1]]) - t * p.mean_consumption
        cov = p.initial_sd**2 + np.minimum.outer(t, t) * p.sd_consumption**2 + np.eye(t.size) * p.sd_observation**2
        seen = np.isfinite(y[i])
        want += multivariate_normal(mean[seen], cov[np.ix_(seen, seen)]).logpdf(y[i, seen])
    assert fit.log_likelihood(p, y, a) == pytest.approx(want, rel=1e-12)


def test_recovers_known_parameters_and_the_fitted_policy_is_near_optimal():
    """50 drones x 50 steps under the optimal policy (done-when of issue 5)."""
    true = ModelParams(mean_consumption=3.0, sd_consumption=1.0, sd_observation=2.0, initial_mean=50.0, initial_sd=4.0)
    opt = TablePolicy.from_solution(solve_exact(true))
    _, _, tr = evaluate.simulate(true, opt, evaluate.draw(true, 50, seed=2026), keep=True)
    f = fit.fit(tr.reading, tr.action, base=true.replace(mean_consumption=9.0, sd_observation=9.0))
    assert f.converged and f.readings == 2500
    want = {"mean_consumption": 3.0, "sd_consumption": 1.0, "sd_observation": 2.0, "initial_mean": 50.0, "initial_sd": 4.0}
    err = {k: f.estimates[k] / want[k] - 1 for k in want}
    assert abs(err["mean_consumption"]) < 0.02
    assert abs(err["sd_consumption"]) < 0.15 and abs(err["sd_observation"]) < 0.15
    # and each estimate is within 4 of its own standard errors (bench/fit_accuracy.py checks coverage)
    for k, v in want.items():
        assert abs(f.estimates[k] - v) < 4 * f.stderr[k], k
    assert f.stderr["mean_consumption"] < 0.03 and f.stderr["sd_consumption"] < 0.06

    # The drone running the fitted config (its filter and its table) on the true model,
    # against the true optimum, on common random numbers.
    fitted = TablePolicy.from_solution(solve_exact(f.params))
    test = evaluate.draw(true, 20000, seed=7)
    got = evaluate.evaluate(true, fitted, draws=test, filter_params=f.params)
    best = evaluate.evaluate(true, opt, draws=test)
    pair = evaluate.compare(got, best)
    assert pair.diff_mean / best.mean < 0.005
    assert pair.diff_mean > -3 * pair.diff_stderr  # not better than the optimum beyond noise


def test_missed_readings_and_errors():
    true = ModelParams()
    opt = TablePolicy.from_solution(solve_exact(true, dx=0.1))
    _, _, tr = evaluate.simulate(true, opt, evaluate.draw(true, 30, seed=3), keep=True)
    y = tr.reading.copy()
    y[np.random.default_rng(0).random(y.shape) < 0.2] = np.nan  # a fifth of the readings lost
    f = fit.fit(y, tr.action)
    assert abs(f.estimates["mean_consumption"] / 3.0 - 1) < 4 * f.stderr["mean_consumption"] / 3.0
    with pytest.raises(fit.FitError, match="same shape"):
        fit.fit(y, tr.action[:, :-1])
    with pytest.raises(fit.FitError, match="too little data"):
        fit.fit(np.full((2, 3), 50.0), np.zeros((2, 3)))
