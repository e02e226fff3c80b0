"""Scalar Kalman filter of docs/concepts/belief.md, vectorized over drones or episodes.

A belief is a pair (mean, var) of arrays of the same shape. The reading at
step t arrives, the belief is updated, the decision a_t is taken; the next
step's prior is then mean + a_t - Dbar with variance var + sigma_D^2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from drone_energy.model import ModelParams


@dataclass
class Belief:
    """Gaussian belief N(mean, var) for one or many drones."""

    mean: np.ndarray
    var: np.ndarray

    def copy(self) -> Belief:
        return Belief(np.array(self.mean, dtype=float), np.array(self.var, dtype=float))


def gain(prior_var: np.ndarray | float, sd_observation: float) -> np.ndarray:
    """Kalman gain k = P / (P + sigma_eta^2)."""
    prior_var = np.asarray(prior_var, dtype=float)
    return prior_var / (prior_var + sd_observation**2)


def _updated(mean, var, reading, r):
    """The measurement update's formulas, on floats or arrays: k = P/(P + r), posterior mean and variance."""
    k = var / (var + r)
    return mean + k * (reading - mean), var * r / (var + r)


def _predicted(p: ModelParams, mean, var, action):
    """The time update's formulas, on floats or arrays: mean + a - Dbar, var + sigma_D^2."""
    return _predicted_with(mean, var, action, p.mean_consumption, p.sd_consumption**2)


def _predicted_with(mean, var, action, consumption_mean, consumption_var):
    """The time update for a step whose consumption has its own law (e.g. a drone on a charging pad)."""
    return mean + action - consumption_mean, var + consumption_var


def correct(mean: np.ndarray, var: np.ndarray, reading: np.ndarray, sd_observation: float) -> Belief:
    """Measurement update of N(mean, var) with reading y = x + eta.

    Where `reading` is NaN the step is predict-only: the prior is kept.
    """
    mean = np.asarray(mean, dtype=float)
    var = np.asarray(var, dtype=float)
    reading = np.asarray(reading, dtype=float)
    seen = np.isfinite(reading)
    new_mean, new_var = _updated(mean, var, np.where(seen, reading, 0.0), sd_observation**2)
    return Belief(np.where(seen, new_mean, mean), np.where(seen, new_var, var))


def prior(p: ModelParams, shape: tuple[int, ...] = ()) -> Belief:
    """The belief before the first reading: N(xbar0, sigma_x0^2)."""
    return Belief(np.full(shape, p.initial_mean), np.full(shape, p.initial_sd**2))


def predict(p: ModelParams, b: Belief, action: np.ndarray) -> Belief:
    """Time update after action a: mean + a - Dbar, var + sigma_D^2."""
    return Belief(*_predicted(p, b.mean, b.var, np.asarray(action, dtype=float)))


def predict_consuming(b: Belief, action: np.ndarray, consumption_mean, consumption_var) -> Belief:
    """Time update when this step's consumption is N(consumption_mean, consumption_var), per drone.

    `predict` is the case of the model's law (Dbar, sigma_D^2); drones on a charging pad
    (drone_energy.pads) consume nothing, and hovering drones a documented fraction.
    """
    return Belief(*_predicted_with(b.mean, b.var, np.asarray(action, dtype=float), consumption_mean, consumption_var))


def initial(p: ModelParams, reading: np.ndarray) -> Belief:
    """Belief at t = 0: the prior updated with y_0 (NaN: the prior alone)."""
    reading = np.asarray(reading, dtype=float)
    b = prior(p, reading.shape)
    return correct(b.mean, b.var, reading, p.sd_observation)


def step(p: ModelParams, b: Belief, action: np.ndarray, reading: np.ndarray) -> Belief:
    """Belief at t >= 1 from the belief at t-1, the action a_{t-1} and y_t (NaN: missed)."""
    pr = predict(p, b, action)
    return correct(pr.mean, pr.var, reading, p.sd_observation)


# One drone, plain floats: the same formulas without numpy's per-call overhead
# (the belief node's per-reading path); bit-identical to the array versions.


def correct_one(mean: float, var: float, reading: float, sd_observation: float) -> tuple[float, float]:
    """`correct` for one drone: (mean, var) after reading (NaN or inf: predict-only)."""
    if not math.isfinite(reading):
        return mean, var
    return _updated(mean, var, reading, sd_observation**2)


def initial_one(p: ModelParams, reading: float) -> tuple[float, float]:
    """`initial` for one drone."""
    return correct_one(float(p.initial_mean), float(p.initial_sd**2), reading, p.sd_observation)


def predict_one(p: ModelParams, mean: float, var: float, action: float) -> tuple[float, float]:
    """`predict` for one drone: (mean + a - Dbar, var + sigma_D^2), also the law of x + a - D."""
    return _predicted(p, mean, var, action)


def step_one(p: ModelParams, mean: float, var: float, action: float, reading: float) -> tuple[float, float]:
    """`step` for one drone: from (mean, var) at t-1, a_{t-1} and y_t."""
    mean, var = _predicted(p, mean, var, action)
    return correct_one(mean, var, reading, p.sd_observation)


def nominal_variances(p: ModelParams, steps: int | None = None) -> np.ndarray:
    """sigma_t^2 for t = 0 .. steps-1 when every reading arrives."""
    n = p.horizon if steps is None else steps
    out = np.empty(n)
    v = p.initial_sd**2
    r = p.sd_observation**2
    for t in range(n):
        out[t] = v * r / (v + r)
        v = out[t] + p.sd_consumption**2
    return out


def stationary_variance(p: ModelParams) -> float:
    """Fixed point of the variance recursion: s = (s + sD^2) r / (s + sD^2 + r)."""
    d, r = p.sd_consumption**2, p.sd_observation**2
    # s^2 + d s - d r = 0
    return float((-d + np.sqrt(d * d + 4.0 * d * r)) / 2.0)


def transition_variance(p: ModelParams, var: np.ndarray | float, consumption_var: float | None = None) -> np.ndarray:
    """q = (var + sD^2)^2 / (var + sD^2 + sigma_eta^2): variance of the next belief mean.

    `consumption_var` replaces sigma_D^2 for a step with another consumption law (a pad, a hover).
    """
    dv = p.sd_consumption**2 if consumption_var is None else consumption_var
    pv = np.asarray(var, dtype=float) + dv
    return pv**2 / (pv + p.sd_observation**2)


def initial_mean_law(p: ModelParams) -> tuple[float, float]:
    """Mean and variance of xhat_0 before y_0 is seen: N(xbar0, k0^2 (sx0^2 + se^2))."""
    v0, r = p.initial_sd**2, p.sd_observation**2
    k0 = v0 / (v0 + r)
    return p.initial_mean, k0**2 * (v0 + r)
