"""Calibration plots and report: what a user looks at to judge a fit of their own drone.

* `goodness_plot`: QQ plot of the standardized innovations against N(0, 1),
  their autocorrelation by lag with the +/- 2/sqrt(n) band, and their values
  over the flight;
* `consumption_plot`: each flight's readings, smoothed levels and charges,
  and the per-step consumption (smoothed) against the fitted Dbar +/- 2 sigma_D;
* `table_plot`: the solved (s, S) thresholds by step;
* `write_report`: a markdown page with the estimates, their intervals, the
  checks and warnings, the plots, and the files written.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from drone_energy.gof import Goodness, normal_quantiles


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def goodness_plot(good: Goodness, path: Path, innov: np.ndarray | None = None) -> Path:
    plt = _plt()
    e = np.sort(good.standardized)
    fig, ax = plt.subplots(1, 3 if innov is not None else 2, figsize=(13 if innov is not None else 9, 4))
    if e.size:
        q = normal_quantiles(e.size)
        ax[0].plot(q, e, ".", ms=3, alpha=0.6)
        lim = max(abs(q).max(), abs(e).max())
        ax[0].plot([-lim, lim], [-lim, lim], "k--", lw=1, label="N(0, 1)")
    ax[0].set(title=f"QQ plot, {good.n} standardized innovations", xlabel="normal quantile", ylabel="innovation")
    ax[0].legend(loc="upper left")
    if innov is not None:
        lags = np.arange(1, 11)
        acf = [_acf(innov, k) for k in lags]
        ax[1].bar(lags, acf, color="C1")
        band = 2 / np.sqrt(max(good.n, 1))
        ax[1].axhspan(-band, band, color="grey", alpha=0.3, label="+/- 2/sqrt(n)")
        ax[1].set(title="autocorrelation within missions", xlabel="lag (steps)", ylim=(-1, 1))
        ax[1].legend()
        t = np.broadcast_to(np.arange(innov.shape[1]), innov.shape)
        ok = np.isfinite(innov)
        ax[2].plot(t[ok], innov[ok], ".", ms=2, alpha=0.4)
        ax[2].axhline(0, color="k", lw=1)
        ax[2].set(title="innovations over the mission", xlabel="step", ylabel="innovation")
    else:
        ax[1].hist(good.standardized, bins=40, density=True, alpha=0.7)
        x = np.linspace(-4, 4, 200)
        ax[1].plot(x, np.exp(-x * x / 2) / np.sqrt(2 * np.pi), "k--")
        ax[1].set(title="histogram against N(0, 1)", xlabel="innovation")
    fig.suptitle("fit check: " + ("no departure found" if good.ok else "; ".join(w.split(":")[0] for w in good.warnings))[:120],
                 fontsize=9)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _acf(innov: np.ndarray, lag: int) -> float:
    a, b = innov[:, lag:], innov[:, :-lag]
    ok = np.isfinite(a) & np.isfinite(b)
    e = innov[np.isfinite(innov)]
    if not ok.any() or e.var() == 0:
        return 0.0
    m = e.mean()
    return float(np.mean((a[ok] - m) * (b[ok] - m)) / e.var())
