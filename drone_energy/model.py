"""The per-drone model of docs/concepts/model.md: parameters, cost and true dynamics.

Every formula here exists once and is vectorized over numpy arrays; the solver,
the evaluator, the trainer and the nodes all call these functions.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields
from typing import Any

import numpy as np

from drone_energy.errors import ConfigError

#: Upper bound on the battery level (%); the action bound is mean + a <= FULL.
FULL = 100.0


@dataclass(frozen=True)
class ModelParams:
    """Model parameters; the field names are the `model:` keys of the config."""

    fixed_cost: float = 5.0  # K
    unit_cost: float = 0.5  # c
    x_safe: float = 20.0
    beta_h: float = 0.1
    beta_c: float = 2.0
    failure_penalty: float = 100.0  # M
    mean_consumption: float = 3.0  # Dbar
    sd_consumption: float = 1.0  # sigma_D
    sd_observation: float = 2.0  # sigma_eta
    initial_mean: float = 50.0  # xbar0
    initial_sd: float = 4.0  # sigma_x0
    horizon: int = 50  # T
    discount: float = 0.95  # alpha

    def __post_init__(self) -> None:
        _validate(self)

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any] | None, where: str = "model") -> ModelParams:
        """Build from a `model:` mapping; missing keys take the defaults."""
        if data is None:
            data = {}
        if not isinstance(data, Mapping):
            raise ConfigError(f"{where}: expected a mapping of parameters, got {type(data).__name__}")
        known = {f.name: f for f in fields(cls)}
        values: dict[str, Any] = {}
        for key, raw in data.items():
            if key not in known:
                raise ConfigError(f"{where}.{key}: unknown key (known: {', '.join(known)})")
            values[key] = _number(raw, f"{where}.{key}", integer=key == "horizon")
        return cls(**values)

    def to_dict(self) -> dict[str, float | int]:
        return asdict(self)

    def hash(self) -> str:
        """A stable hash of the parameters, stored in every policy artifact."""
        canon = json.dumps({k: float(v) for k, v in self.to_dict().items()}, sort_keys=True)
        return hashlib.sha256(canon.encode()).hexdigest()[:16]

    def replace(self, **changes: Any) -> ModelParams:
        return ModelParams(**{**self.to_dict(), **changes})


def _number(raw: Any, where: str, integer: bool = False) -> float | int:
    if isinstance(raw, bool) or not isinstance(raw, (int, float)):
        raise ConfigError(f"{where}: expected a number, got {raw!r}")
    value = float(raw)
    if not math.isfinite(value):
        raise ConfigError(f"{where}: expected a finite number, got {raw!r}")
    if integer:
        if value != int(value):
            raise ConfigError(f"{where}: expected an integer, got {raw!r}")
        return int(value)
    return value


def _validate(p: ModelParams) -> None:
    def fail(key: str, why: str) -> None:
        raise ConfigError(f"model.{key}: {why} (got {getattr(p, key)!r})")

    for f in fields(p):
        v = getattr(p, f.name)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            fail(f.name, "expected a finite number")
    for key in ("fixed_cost", "unit_cost", "beta_h", "beta_c", "failure_penalty", "mean_consumption"):
        if getattr(p, key) < 0:
            fail(key, "must be >= 0")
    for key in ("sd_consumption", "sd_observation", "initial_sd"):
        if getattr(p, key) < 0:
            fail(key, "a standard deviation must be >= 0")
    if p.sd_observation <= 0:
        fail("sd_observation", "must be > 0 (a noiseless gauge needs no filter)")
    if p.sd_consumption + p.initial_sd <= 0:
        fail("sd_consumption", "sd_consumption and initial_sd cannot both be 0")
    if not 0 < p.x_safe < FULL:
        fail("x_safe", "must lie in (0, 100)")
    if not 0 <= p.initial_mean <= FULL:
        fail("initial_mean", "must lie in [0, 100]")
    if int(p.horizon) != p.horizon or p.horizon < 1:
        fail("horizon", "must be an integer >= 1")
    if not 0 <= p.discount < 1:
        fail("discount", "must lie in [0, 1)")


# --------------------------------------------------------------------------- cost


def holding_cost(p: ModelParams, z: np.ndarray | float) -> np.ndarray:
    """h(z): linear above x_safe, quadratic in [0, x_safe), M below 0.

    Discontinuous at x_safe (jumps up by beta_h*x_safe) and at 0 (jumps down to M).
    """
    z = np.asarray(z, dtype=float)
    return np.where(
        z >= p.x_safe,
        p.beta_h * z,
        np.where(z >= 0.0, p.beta_c * (p.x_safe - z) ** 2, p.failure_penalty),
    )


def charge_cost(p: ModelParams, a: np.ndarray | float) -> np.ndarray:
    """K * 1{a > 0} + c * a."""
    a = np.asarray(a, dtype=float)
    return np.where(a > 0.0, p.fixed_cost, 0.0) + p.unit_cost * a


def step_cost(p: ModelParams, x: np.ndarray, a: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Realized cost of one step: K 1{a>0} + c a + h(x + a - D)."""
    return charge_cost(p, a) + holding_cost(p, np.asarray(x) + np.asarray(a) - np.asarray(d))


def next_level(x: np.ndarray, a: np.ndarray, d: np.ndarray) -> np.ndarray:
    """True dynamics: x_{t+1} = max(0, x_t + a_t - D_t)."""
    return np.maximum(0.0, np.asarray(x) + np.asarray(a) - np.asarray(d))


def clip_action(mean: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Enforce the action bound 0 <= a <= 100 - mean (on the belief mean)."""
    a = np.asarray(a, dtype=float)
    upper = np.maximum(0.0, FULL - np.asarray(mean, dtype=float))
    return np.clip(np.nan_to_num(a, nan=0.0), 0.0, upper)


def clip_one(mean: float, a: float) -> float:
    """`clip_action` for one drone's floats (the onboard per-reading path)."""
    if math.isnan(a):
        return 0.0
    return min(max(a, 0.0), max(0.0, FULL - mean))


def discount_weights(p: ModelParams, steps: int | None = None) -> np.ndarray:
    """alpha^t for t = 0 .. steps-1."""
    n = p.horizon if steps is None else steps
    return p.discount ** np.arange(n, dtype=float)


def _partial_moments(m: np.ndarray, s: np.ndarray, lo: float, hi: float) -> tuple[np.ndarray, ...]:
    """For z ~ N(m, s^2): P(lo <= z < hi), E[z; lo <= z < hi], E[z^2; lo <= z < hi]."""
    from scipy.special import ndtr

    a = (lo - m) / s
    b = (hi - m) / s
    pdf_a = np.exp(-0.5 * a * a) / math.sqrt(2 * math.pi) if math.isfinite(lo) else 0.0
    pdf_b = np.exp(-0.5 * b * b) / math.sqrt(2 * math.pi) if math.isfinite(hi) else 0.0
    prob = ndtr(b) - ndtr(a)
    t1 = pdf_a - pdf_b  # int t phi(t) dt over (a, b)
    a_pdf = a * pdf_a if math.isfinite(lo) else 0.0
    b_pdf = b * pdf_b if math.isfinite(hi) else 0.0
    t2 = prob + a_pdf - b_pdf  # int t^2 phi(t) dt over (a, b)
    e1 = m * prob + s * t1
    e2 = m * m * prob + 2 * m * s * t1 + s * s * t2
    return prob, e1, e2


def expected_holding_cost(p: ModelParams, mean: np.ndarray, var: np.ndarray | float) -> np.ndarray:
    """E h(z) for z ~ N(mean, var), in closed form from the normal pdf and cdf.

    With var = 0 it is h(mean). This is L_t of docs/concepts/policy.md when
    mean = y - Dbar and var = sigma_t^2 + sigma_D^2.
    """
    mean = np.asarray(mean, dtype=float)
    var = np.broadcast_to(np.asarray(var, dtype=float), mean.shape)
    sd = np.sqrt(np.maximum(var, 1e-300))
    p_hi, e1_hi, _ = _partial_moments(mean, sd, p.x_safe, math.inf)
    p_mid, e1_mid, e2_mid = _partial_moments(mean, sd, 0.0, p.x_safe)
    p_lo, _, _ = _partial_moments(mean, sd, -math.inf, 0.0)
    xs = p.x_safe
    value = (
        p.beta_h * e1_hi
        + p.beta_c * (xs * xs * p_mid - 2 * xs * e1_mid + e2_mid)
        + p.failure_penalty * p_lo
    )
    return np.where(var > 0, value, holding_cost(p, mean))
