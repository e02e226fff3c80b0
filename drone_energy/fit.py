"""Maximum-likelihood estimates of the model's noise parameters from missions.

Data: per drone, the readings y_t (NaN where missed or rejected) and the
charges a_t actually commanded, on the step grid of docs/concepts/model.md. In the
linear-Gaussian model (the floor at 0 ignored: a mission whose battery hits 0
violates it)

    x_0 ~ N(xbar0, sigma_x0^2),  x_{t+1} = x_t + a_t - D_t,  D_t ~ N(Dbar, sigma_D^2),
    y_t = x_t + eta_t,           eta_t ~ N(0, sigma_eta^2),

the core's Kalman filter (`belief.predict` / `belief.correct`) gives the
one-step predictive law N(m_t, P_t + sigma_eta^2) of each reading, hence the
exact log-likelihood as a sum over readings. `fit` maximizes it over
theta = (Dbar, sigma_D, sigma_eta, xbar0, sigma_x0) (L-BFGS on log standard
deviations) from moment-based starting values, and reports standard errors
from the inverse of the observed information (a finite-difference Hessian of
the negative log-likelihood at the optimum).

A charge of unknown amount (NaN in `actions`: a recharge detected in a log,
not commanded) restarts that drone's filter from a flat prior: the first
reading after it carries no information on theta (its term is left out),
the next ones are predicted from it as usual (exact diffuse initialization).

`goodness` checks the fit on its standardized innovations
e_t = (y_t - m_t) / sqrt(P_t + sigma_eta^2), independent N(0, 1) when the
model holds: their mean, variance, lag-1 autocorrelation, skewness, excess
kurtosis and trend over the flight, each with its sampling SE, and a plain
warning for each clear departure.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

from drone_energy import belief
from drone_energy.errors import DroneEnergyError
from drone_energy.model import FULL, ModelParams

#: The fitted parameters: (ModelParams field, symbol).
FIELDS = (
    ("mean_consumption", "Dbar"),
    ("sd_consumption", "sigma_D"),
    ("sd_observation", "sigma_eta"),
    ("initial_mean", "xbar0"),
    ("initial_sd", "sigma_x0"),
)
_LOG = (False, True, True, False, True)  # optimized on the log scale
_TINY = 1e-6
#: A fitted standard deviation below this (% points) counts as at its bound 0.
_BOUND = 1e-3


class FitError(DroneEnergyError):
    """The missions do not determine the parameters (too little data, no readings)."""


@dataclass
class Fit:
    params: ModelParams  # base parameters with the five estimates put in
    estimates: dict[str, float]  # field -> estimate
    stderr: dict[str, float]  # field -> standard error (NaN if not identified)
    log_likelihood: float
    drones: int
    readings: int
    steps: int
    converged: bool
    message: str
    fixed: tuple[str, ...] = ()  # fields kept at their configured values (not identified by the data)
    at_bound: tuple[str, ...] = ()  # standard deviations fitted at 0 (no SE; the others' SEs hold them there)

    def interval(self, key: str, z: float = 1.96) -> tuple[float, float]:
        """The Wald interval estimate +/- z SE (a standard deviation's kept >= 0)."""
        e, se = self.estimates[key], self.stderr[key]
        lo = e - z * se
        return (max(lo, 0.0) if key.startswith(("sd_", "initial_sd")) else lo), e + z * se

    def summary(self) -> dict:
        return {
            "estimates": self.estimates,
            "stderr": self.stderr,
            "interval95": {k: list(self.interval(k)) for k in self.estimates},
            "log_likelihood": self.log_likelihood,
            "drones": self.drones,
            "readings": self.readings,
            "steps": self.steps,
            "converged": self.converged,
            "fixed": list(self.fixed),
            "at_bound": list(self.at_bound),
        }


def _check(readings: np.ndarray, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    y = np.atleast_2d(np.asarray(readings, dtype=float))
    a = np.atleast_2d(np.asarray(actions, dtype=float))
    if y.shape != a.shape:
        raise FitError(f"readings {y.shape} and actions {a.shape} must have the same shape (drones, steps)")
    if np.isinf(a).any():
        raise FitError("charges must be finite (NaN: a charge of unknown amount)")
    return y, a


def with_values(base: ModelParams, values: np.ndarray) -> ModelParams:
    """base with the five fitted fields replaced (xbar0 kept inside [0, 100])."""
    v = dict(zip((f for f, _ in FIELDS), (float(x) for x in values), strict=True))
    v["initial_mean"] = min(FULL, max(0.0, v["initial_mean"]))
    return base.replace(**v)


def _filter(p: ModelParams, y: np.ndarray, a: np.ndarray, keep: bool = False
            ) -> tuple[float, np.ndarray | None]:
    """Log-likelihood and (keep) the standardized innovations (NaN where no reading counts)."""
    r = p.sd_observation**2
    b = belief.prior(p, (y.shape[0],))
    diffuse = np.zeros(y.shape[0], dtype=bool)  # after a charge of unknown amount, until a reading
    innov = np.full(y.shape, math.nan) if keep else None
    total = 0.0
    for t in range(y.shape[1]):
        if t > 0:
            unknown = np.isnan(a[:, t - 1])
            b = belief.predict(p, b, np.where(unknown, 0.0, a[:, t - 1]))
            diffuse |= unknown
        seen = np.isfinite(y[:, t])
        use = seen & ~diffuse
        s = b.var[use] + r
        v = y[use, t] - b.mean[use]
        total += float(-0.5 * np.sum(np.log(2 * math.pi * s) + v * v / s))
        if innov is not None:
            innov[use, t] = v / np.sqrt(s)
        b = belief.correct(b.mean, b.var, y[:, t], p.sd_observation)
        restart = seen & diffuse  # the posterior from a flat prior and y_t: N(y_t, sigma_eta^2)
        b = belief.Belief(np.where(restart, y[:, t], b.mean), np.where(restart, r, b.var))
        diffuse &= ~seen
    return total, innov


def log_likelihood(p: ModelParams, readings: np.ndarray, actions: np.ndarray) -> float:
    """Exact Gaussian log-likelihood of the readings given the charges, by the core Kalman filter."""
    y, a = _check(readings, actions)
    return _filter(p, y, a)[0]


def innovations(p: ModelParams, readings: np.ndarray, actions: np.ndarray) -> np.ndarray:
    """Standardized one-step prediction errors (drones, steps); NaN where no reading counts."""
    y, a = _check(readings, actions)
    out = _filter(p, y, a, keep=True)[1]
    assert out is not None
    return out


def _start(y: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Moment estimates: differences dy_t - a_{t-1} = -D + eta_t - eta_{t-1} are MA(1)."""
    d = y[:, 1:] - y[:, :-1] - a[:, :-1]
    ok = np.isfinite(d)
    dbar = float(-np.mean(d[ok]))
    c = d - (-dbar)
    g0 = float(np.mean(c[ok] ** 2))
    both = ok[:, 1:] & ok[:, :-1]
    g1 = float(np.mean((c[:, 1:] * c[:, :-1])[both])) if both.any() else -g0 / 3
    r = max(-g1, 0.05 * g0)
    q = max(g0 - 2 * r, 0.05 * g0)
    y0 = y[np.isfinite(y[:, 0]), 0]
    x0 = float(np.mean(y0)) if y0.size else float(np.nanmean(y))
    v0 = float(np.var(y0)) - r if y0.size > 1 else r
    return np.array([dbar, math.sqrt(q), math.sqrt(r), x0, math.sqrt(max(v0, 0.05 * r))])


def _to_free(v: np.ndarray) -> np.ndarray:
    return np.array([math.log(max(x, _TINY)) if lg else x for x, lg in zip(v, _LOG, strict=True)])


def _from_free(z: np.ndarray) -> np.ndarray:
    return np.array([math.exp(x) if lg else x for x, lg in zip(z, _LOG, strict=True)])


def _hessian(f, x: np.ndarray) -> np.ndarray:
    """Central finite-difference Hessian of f at x."""
    n = x.size
    h = 1e-4 * np.maximum(1.0, np.abs(x))
    hess = np.empty((n, n))
    def at(i: int, j: int, si: float, sj: float) -> float:
        z = x.copy()
        z[i] += si * h[i]
        z[j] += sj * h[j]
        return f(z)

    for i in range(n):
        for j in range(i, n):
            val = (at(i, j, 1, 1) - at(i, j, 1, -1) - at(i, j, -1, 1) + at(i, j, -1, -1)) / (4 * h[i] * h[j])
            hess[i, j] = hess[j, i] = val
    return hess


#: Fewer missions than this: sigma_x0 (the spread of the start level between missions) is not
#: identified and keeps its configured value (one flight has one start level).
MIN_MISSIONS_X0 = 5


def fit(readings: np.ndarray, actions: np.ndarray, base: ModelParams | None = None,
        fixed: tuple[str, ...] | None = None) -> Fit:
    """MLE of (Dbar, sigma_D, sigma_eta, xbar0, sigma_x0) from (drones, steps) arrays.

    `fixed`: fields kept at their `base` values (SE NaN); default: sigma_x0 when there are
    fewer than MIN_MISSIONS_X0 missions, else none.
    """
    y, a = _check(readings, actions)
    if y.shape[1] < 3 or np.isfinite(y).sum() < 10:
        raise FitError(f"too little data to fit: {int(np.isfinite(y).sum())} readings over {y.shape[1]} steps")
    base = base or ModelParams()
    names = [f for f, _ in FIELDS]
    if fixed is None:
        fixed = ("initial_sd",) if y.shape[0] < MIN_MISSIONS_X0 else ()
    unknown = set(fixed) - set(names)
    if unknown:
        raise FitError(f"cannot fix {', '.join(sorted(unknown))}: the fitted fields are {', '.join(names)}")
    free = np.array([n not in fixed for n in names])
    start = _start(y, a)
    start[~free] = [getattr(base, n) for n, f in zip(names, free, strict=True) if not f]

    def full(v_free: np.ndarray) -> np.ndarray:
        v = start.copy()
        v[free] = v_free
        return v

    def nll_natural(v_free: np.ndarray) -> float:
        v = full(v_free)
        if v[1] < 0 or v[2] <= 0 or v[4] < 0 or v[1] + v[4] <= 0:
            return math.inf
        return -log_likelihood(with_values(base, v), y, a)

    def nll_free(z: np.ndarray) -> float:
        return nll_natural(_from_free(full_z(z))[free])

    z_start = _to_free(start)

    def full_z(z: np.ndarray) -> np.ndarray:
        out = z_start.copy()
        out[free] = z
        return out

    res = minimize(nll_free, z_start[free], method="L-BFGS-B")
    # A second pass from the first optimum tightens the finite-difference gradient's stopping point.
    res = minimize(nll_free, res.x, method="Nelder-Mead", options={"xatol": 1e-7, "fatol": 1e-9, "maxiter": 4000})
    est = _from_free(full_z(res.x))
    est[~free] = start[~free]
    est[3] = min(FULL, max(0.0, est[3]))  # xbar0 is a level: the model clamps it to [0, 100]
    # A standard deviation at its bound 0 has no Hessian there (a smooth gauge's sigma_eta, a steady
    # consumption's sigma_D): the others' SEs come from the Hessian with it held at 0.
    at_bound = free & np.array([lg and v < _BOUND for v, lg in zip(est, _LOG, strict=True)])
    inner = free & ~at_bound

    def nll_inner(v_inner: np.ndarray) -> float:
        v = est.copy()
        v[inner] = v_inner
        return nll_natural(v[free])

    se = np.full(est.size, np.nan)
    if inner.any():
        try:
            cov = np.linalg.inv(_hessian(nll_inner, est[inner]))
            se[inner] = np.sqrt(np.where(np.diag(cov) > 0, np.diag(cov), np.nan))
        except np.linalg.LinAlgError:
            pass
    return Fit(
        params=with_values(base, est),
        estimates=dict(zip(names, map(float, est), strict=True)),
        stderr=dict(zip(names, map(float, se), strict=True)),
        log_likelihood=-float(res.fun),
        drones=y.shape[0],
        readings=int(np.isfinite(y).sum()),
        steps=y.shape[1],
        converged=bool(res.success),
        message=str(res.message),
        fixed=tuple(fixed),
        at_bound=tuple(n for n, b in zip(names, at_bound, strict=True) if b),
    )


def smooth(p: ModelParams, readings: np.ndarray, actions: np.ndarray) -> np.ndarray:
    """Smoothed levels E[x_t | all readings] (Rauch-Tung-Striebel on the core filter); actions finite."""
    y, a = _check(readings, actions)
    if np.isnan(a).any():
        raise FitError("smoothing needs every charge's amount (estimate the detected ones)")
    n, steps = y.shape
    mf, pf, mp, pp = (np.empty((n, steps)) for _ in range(4))
    b = belief.prior(p, (n,))
    for t in range(steps):
        if t > 0:
            b = belief.predict(p, belief.Belief(mf[:, t - 1], pf[:, t - 1]), a[:, t - 1])
        mp[:, t], pp[:, t] = b.mean, b.var
        b = belief.correct(b.mean, b.var, y[:, t], p.sd_observation)
        mf[:, t], pf[:, t] = b.mean, b.var
    ms = mf.copy()
    for t in range(steps - 2, -1, -1):
        gain = np.divide(pf[:, t], pp[:, t + 1], out=np.zeros(n), where=pp[:, t + 1] > 0)
        ms[:, t] = mf[:, t] + gain * (ms[:, t + 1] - mp[:, t + 1])
    return ms
