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


def consumption_plot(flights: list, params, path: Path, show: int = 3) -> Path:
    """Readings, smoothed levels and charges of the first flights; the per-step consumption against N(Dbar, sigma_D)."""
    from drone_energy.fit import smooth

    plt = _plt()
    fig, ax = plt.subplots(1, 2, figsize=(13, 4))
    drops: list[np.ndarray] = []
    for k, f in enumerate(flights):
        y, a = f.readings(), f.estimated
        x = smooth(params, y, a)[0]
        d = x[:-1] + a[:-1] - x[1:]
        # a detected charge's amount is an estimate: its step's consumption is not a measurement
        measured = np.array([i not in f.kinds or f.known[i] for i in range(f.steps - 1)], dtype=bool)
        drops.append(d[measured])
        if k < show:
            t = np.arange(f.steps) * f.step_seconds / 60
            ax[0].plot(t, y, ".", ms=3, color=f"C{k}", alpha=0.6)
            ax[0].plot(t, x, "-", lw=1, color=f"C{k}", label=f"{f.name} #{f.index}")
            for i in f.kinds:
                ax[0].axvline(t[i], color=f"C{k}", lw=0.5, ls=":")
    ax[0].axhline(params.x_safe, color="r", lw=1, ls="--", label="x_safe")
    ax[0].set(title="readings (dots), smoothed level (line), charges (dotted)", xlabel="minutes", ylabel="%")
    ax[0].legend(fontsize=7)
    dd = np.concatenate(drops) if drops else np.empty(0)
    if dd.size:
        ax[1].hist(dd, bins=40, density=True, alpha=0.7, label=f"{dd.size} steps (smoothed)")
    sd = max(params.sd_consumption, 1e-6)
    z = np.linspace(params.mean_consumption - 4 * sd - 1, params.mean_consumption + 4 * sd + 1, 200)
    ax[1].plot(z, np.exp(-((z - params.mean_consumption) / sd) ** 2 / 2) / (sd * np.sqrt(2 * np.pi)), "k--",
               label=f"fitted N({params.mean_consumption:.2f}, {params.sd_consumption:.2f}^2)")
    ax[1].set(title="consumption per step", xlabel="% per step")
    ax[1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def noise_plot(flights: list, params, path: Path) -> Path:
    """Reading minus smoothed level against the fitted gauge noise N(0, sigma_eta)."""
    from drone_energy.fit import smooth

    plt = _plt()
    err = []
    for f in flights:
        y = f.readings()
        x = smooth(params, y, f.estimated)[0]
        err.append((y - x)[np.isfinite(y)])
    e = np.concatenate(err) if err else np.empty(0)
    fig, ax = plt.subplots(figsize=(6, 4))
    if e.size:
        ax.hist(e, bins=50, density=True, alpha=0.7, label=f"{e.size} readings")
    s = max(params.sd_observation, 1e-6)
    z = np.linspace(-4 * s, 4 * s, 200)
    ax.plot(z, np.exp(-(z / s) ** 2 / 2) / (s * np.sqrt(2 * np.pi)), "k--", label=f"fitted N(0, {params.sd_observation:.2f}^2)")
    ax.set(title="gauge noise: reading - smoothed level", xlabel="% points")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def table_plot(sol, path: Path, title: str) -> Path:
    plt = _plt()
    rows = sol.thresholds()
    t = [r["t"] for r in rows]
    s = [np.nan if r["s"] is None else r["s"] for r in rows]
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(t, s, label="s_t (charge below)")
    ax.plot(t, [r["S"] for r in rows], label="S_t (charge up to)")
    ax.set(title=title, xlabel="step t", ylabel="belief mean (%)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
