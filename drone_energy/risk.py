"""Per-step risk of a decision and the chance-constraint floor (issue 11).

Definitions (docs/guide/safety.md): at step t with belief N(m, var) and decision a,
the level after this step's consumption is x + a - D with x ~ N(m, var) and
D ~ N(Dbar, sigma_D^2) independent, i.e. N(m + a - Dbar, var + sigma_D^2) --
exactly the belief's time update (`belief.predict`), so the law is taken from
there rather than written again. A *critical event* is x + a - D < x_safe, a
*failure* x + a - D < 0.

The per-step chance constraint P(critical) <= eps is, in this Gaussian model, a
floor on the post-decision mean y = m + a:
    y >= z_min = x_safe + Dbar + Phi^-1(1 - eps) sqrt(var + sigma_D^2).
Where z_min > 100 no charge can meet it: `z_min` raises a one-line
InfeasibleRisk naming eps and the step.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.special import ndtr, ndtri

from drone_energy import belief
from drone_energy.errors import ConfigError
from drone_energy.model import FULL, ModelParams


class InfeasibleRisk(ConfigError):
    """The per-step chance constraint cannot be met at some step (z_min > 100)."""


def check_eps(eps: float, what: str = "max_risk") -> float:
    """eps as a float in (0, 1), else a one-line ConfigError."""
    if isinstance(eps, bool) or not isinstance(eps, (int, float)) or not 0.0 < float(eps) < 1.0:
        raise ConfigError(f"{what}: a probability in (0, 1) is needed, got {eps!r}")
    return float(eps)


def _post_law(p: ModelParams, mean, var, action):
    """Mean and variance of x + a - D: the belief's time update."""
    return belief._predicted(p, mean, var, action)


def below_probability(p: ModelParams, level: float, mean, var, action) -> np.ndarray:
    """P(x + a - D < level) for beliefs N(mean, var) and decisions a (arrays broadcast)."""
    mu, v = _post_law(p, np.asarray(mean, dtype=float), np.asarray(var, dtype=float), np.asarray(action, dtype=float))
    # v >= sigma_D^2 > 0 unless sigma_D = 0 and var = 0: then the event is deterministic.
    sd = np.sqrt(np.maximum(v, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        prob = ndtr((level - mu) / sd)
    return np.where(sd > 0, prob, (mu < level).astype(float))


def step_risk(p: ModelParams, mean, var, action) -> tuple[np.ndarray, np.ndarray]:
    """(P(critical), P(failure)) of this step: P(x + a - D < x_safe), P(x + a - D < 0)."""
    return below_probability(p, p.x_safe, mean, var, action), below_probability(p, 0.0, mean, var, action)


def _phi_one(u: float) -> float:
    """Standard normal cdf for a float (math.erfc: no numpy overhead on the onboard path)."""
    return 0.5 * math.erfc(-u / math.sqrt(2.0))


def step_risk_one(p: ModelParams, mean: float, var: float, action: float) -> tuple[float, float]:
    """`step_risk` for one drone's floats (the belief node's per-reading path)."""
    mu, v = belief.predict_one(p, mean, var, action)
    if v <= 0:
        return float(mu < p.x_safe), float(mu < 0.0)
    sd = math.sqrt(v)
    return _phi_one((p.x_safe - mu) / sd), _phi_one(-mu / sd)


def quantile_factor(eps: float) -> float:
    """Phi^-1(1 - eps), computed as -Phi^-1(eps) so that tiny eps keep their precision."""
    return float(-ndtri(check_eps(eps)))


def z_min(p: ModelParams, eps: float, var, t: int | None = None, ret_mean=0.0, ret_var=0.0,
          cap=FULL) -> np.ndarray | float:
    """Floor on the post-decision mean m + a that keeps P(critical) <= eps.

    `var` is the belief variance sigma_t^2: a float (then `t` names the step in
    the error) or an array whose first axis is the step t. With the way home
    (docs/concepts/way_home.md) the event is x + a - D - R < x_safe, R ~ N(ret_mean,
    ret_var) the energy to get home from where the step ends, so the floor moves up
    by ret_mean and its spread includes ret_var; `cap` is the highest post-decision
    mean a charge reaches (100 - R(d_t) there; arrays broadcast against `var`).
    Raises InfeasibleRisk where the floor lies above the cap (without the way home,
    above 100). With ret_mean = ret_var = 0 this is the paper's floor, bit for bit.
    """
    zq = quantile_factor(eps)
    scalar = np.ndim(var) == 0 and np.ndim(ret_mean) == 0 and np.ndim(ret_var) == 0 and np.ndim(cap) == 0
    v = np.asarray(var, dtype=float)
    # The floor is where the post-decision law's x_safe-quantile sits: mean - Dbar at y = floor.
    _, post_var = _post_law(p, 0.0, v, 0.0)
    floor = p.x_safe + p.mean_consumption + ret_mean + zq * np.sqrt(post_var + ret_var)
    cap_b = np.broadcast_to(np.asarray(cap, dtype=float), np.shape(floor))
    bad = floor > cap_b + 1e-12
    if np.any(bad):
        if scalar:
            where = f"t={t}" if t is not None else "this step"
            worst, var_bad, cap_bad = float(floor), float(v), float(cap)
        else:
            idx = np.argwhere(bad)[0]
            where = f"t={int(idx[0])}" + (f" (variance column {int(idx[1])})" if idx.size > 1 else "")
            worst = float(floor[tuple(idx)])
            var_bad = float(np.broadcast_to(v, np.shape(floor))[tuple(idx)])
            cap_bad = float(cap_b[tuple(idx)])
        reach = "100" if cap_bad == FULL else f"{cap_bad:.2f}, what a charge there can reach (100 - the way home)"
        raise InfeasibleRisk(
            f"max_risk eps={eps:g} is infeasible at {where}: it needs m + a >= {worst:.2f} > {reach} "
            f"(belief variance {var_bad:.3g}); raise eps or lower sd_consumption"
            + ("" if cap_bad == FULL else ", or bring the mission closer to home")
        )
    return float(floor) if scalar else floor
