"""Goodness of fit of the linear-Gaussian battery model, on standardized innovations.

When the model of docs/concepts/model.md holds with the fitted parameters, the
standardized one-step prediction errors e_t (`fit.innovations`) are
independent N(0, 1). Each statistic below has a known sampling SE under that
hypothesis; a statistic is flagged when it is both clearly significant
(|z| > Z) and large enough to matter (its own threshold), so a big data set
does not raise warnings for negligible departures. Each flag comes with the
plain reason it usually has for a battery gauge:

* lag-1 autocorrelation: a coulomb-counting (or filtered) gauge: smooth
  readings whose errors persist from step to step;
* variance != 1 or mean != 0: the noise levels or the consumption are off
  (e.g. fitted on other flights);
* excess kurtosis: heavy tails (spikes, voltage sag under load), or light
  tails (rounding: a uniform error has excess kurtosis -1.2);
* a trend over the flight: consumption that changes as the flight goes on;
* sigma_eta small next to sigma_D (from the fit, below `SMOOTH` times it):
  readings smoother than the consumption they follow, the coulomb counter's
  signature: its error is a slow drift, which the fit takes for consumption
  noise (the innovations then look white; the belief trusts a gauge that
  drifts away from the true level);
* readings in whole percents (from the readings): a rounded gauge, whose
  error is rounding, uniform and correlated along a smooth discharge.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

#: |z| above this counts as significant.
Z = 4.0
#: sigma_eta below this times sigma_D: a smooth (coulomb-counting) gauge.
SMOOTH = 0.25
#: this share of readings on whole percents: a rounded gauge.
ROUNDED = 0.9


@dataclass
class Stat:
    name: str
    value: float
    expected: float
    se: float
    threshold: float  # |value - expected| must also exceed this to be flagged

    @property
    def z(self) -> float:
        return (self.value - self.expected) / self.se if self.se > 0 else math.nan

    @property
    def flagged(self) -> bool:
        return abs(self.z) > Z and abs(self.value - self.expected) > self.threshold


@dataclass
class Goodness:
    n: int  # innovations used
    stats: dict[str, Stat]
    warnings: list[str] = field(default_factory=list)
    standardized: np.ndarray = field(default_factory=lambda: np.empty(0), repr=False)  # the e_t, flattened

    @property
    def ok(self) -> bool:
        return not self.warnings

    def summary(self) -> dict:
        return {"n": self.n, "ok": self.ok, "warnings": self.warnings,
                "stats": {k: {"value": s.value, "expected": s.expected, "se": s.se, "z": s.z, "flagged": s.flagged}
                          for k, s in self.stats.items()}}


WHY = {
    "autocorrelation": ("consecutive errors are correlated (lag-1 autocorrelation {v:+.2f}, z = {z:+.1f}): the gauge "
                        "is smooth, like a coulomb counter, and its errors are not independent readings; the filter "
                        "will be overconfident and sigma_eta, sigma_D are not what they claim"),
    "variance": ("the errors' variance is {v:.2f} times what the fitted noise levels predict (z = {z:+.1f}): the "
                 "noise is not Gaussian with a constant level"),
    "mean": "the errors have mean {v:+.2f} sd (z = {z:+.1f}): the mean consumption does not fit the readings",
    "kurtosis": ("heavy tails (excess kurtosis {v:+.1f}, z = {z:+.1f}): outlying readings (spikes, voltage sag) "
                 "that a Gaussian gauge would not give"),
    "kurtosis-": ("light tails (excess kurtosis {v:+.1f}, z = {z:+.1f}): bounded errors, as rounding gives (a uniform "
                  "error has -1.2), not Gaussian ones"),
    "skewness": "skewed errors (skewness {v:+.2f}, z = {z:+.1f}): readings off in one direction more than the other",
    "trend": ("the errors drift over the flight (correlation with time {v:+.2f}, z = {z:+.1f}): the consumption "
              "changes as the flight goes on, the model's Dbar is constant"),
}


def check(innov: np.ndarray, sd_observation: float | None = None, sd_consumption: float | None = None,
          readings: np.ndarray | None = None) -> Goodness:
    """Statistics of the standardized innovations (missions, steps) and the warnings they raise.

    With the fitted sigma_eta and sigma_D, a smooth gauge is flagged; with the readings, a rounded one.
    """
    e2 = np.atleast_2d(np.asarray(innov, dtype=float))
    seen = np.isfinite(e2)
    e = e2[seen]
    n = int(e.size)
    if n < 8:
        return Goodness(n, {}, [f"only {n} innovations: too few to check the fit"], e)
    mean, var = float(e.mean()), float(e.var())
    c = e - mean
    skew = float(np.mean(c**3) / var**1.5) if var > 0 else 0.0
    kurt = float(np.mean(c**4) / var**2 - 3.0) if var > 0 else 0.0
    # lag 1 within missions, only where both steps have an innovation
    both = seen[:, 1:] & seen[:, :-1]
    pairs = int(both.sum())
    prod = ((e2[:, 1:] - mean) * (e2[:, :-1] - mean))[both]
    rho = float(prod.mean() / var) if pairs and var > 0 else 0.0
    # trend: correlation of e_t with the step's position in its mission (0..1)
    steps = e2.shape[1]
    last = np.array([np.flatnonzero(row)[-1] if row.any() else 0 for row in seen])
    pos = np.where(seen, np.arange(steps)[None, :] / np.maximum(last[:, None], 1), np.nan)[seen]
    trend = float(np.corrcoef(pos, e)[0, 1]) if pos.std() > 0 and e.std() > 0 else 0.0
    stats = {
        "mean": Stat("mean", mean, 0.0, 1 / math.sqrt(n), 0.2),
        "variance": Stat("variance", var, 1.0, math.sqrt(2 / n), 0.3),
        "autocorrelation": Stat("autocorrelation", rho, 0.0, 1 / math.sqrt(max(pairs, 1)), 0.1),
        "skewness": Stat("skewness", skew, 0.0, math.sqrt(6 / n), 0.5),
        "kurtosis": Stat("kurtosis", kurt, 0.0, math.sqrt(24 / n), 0.5),
        "trend": Stat("trend", trend, 0.0, 1 / math.sqrt(n), 0.2),
    }
    warnings = [WHY[k + ("-" if k == "kurtosis" and s.value < 0 else "")].format(v=s.value, z=s.z)
                for k, s in stats.items() if s.flagged]
    if sd_observation is not None and sd_consumption is not None and sd_observation < SMOOTH * sd_consumption:
        warnings.insert(0, f"sigma_eta = {sd_observation:.3g} is small next to sigma_D = {sd_consumption:.3g}: the "
                           "readings are smoother than the consumption they follow, as a coulomb-counting gauge's; "
                           "such a gauge's error is a slow drift, which the fit takes for consumption noise and the "
                           "Gaussian reading model does not describe (the belief will trust a drifting gauge)")
    if readings is not None:
        y = np.asarray(readings, dtype=float)
        y = y[np.isfinite(y)]
        whole = float(np.mean(np.abs(y - np.round(y)) < 1e-4)) if y.size else 0.0
        if y.size >= 8 and whole >= ROUNDED:
            warnings.insert(0, f"{whole:.0%} of the readings are whole percents: the gauge rounds, so its error is "
                               "rounding (uniform, +/- 0.5, and correlated along a smooth discharge), not independent "
                               "Gaussian noise")
    return Goodness(n, stats, warnings, e)


def normal_quantiles(n: int) -> np.ndarray:
    """Expected N(0, 1) order statistics (Blom's plotting positions) for a QQ plot."""
    from scipy.stats import norm

    return norm.ppf((np.arange(1, n + 1) - 0.375) / (n + 0.25))
