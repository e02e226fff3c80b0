"""The paper's figures from our own runs: policy structure and a mission trajectory.

* `policy_structure`: the charge a policy commands against the belief mean at
  chosen steps (nominal belief variance), for the exact DP table and any DDPG
  actors, with the DP's s_t and S_t marked (and the paper's reported values).
* `mission_trajectory`: one drone of a recorded swarm mission (the runner's
  mission.json): true level, belief mean with its 95% band, readings, x_safe,
  the s_t threshold of the policy the mission flew and the recharge events.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from drone_energy import belief
from drone_energy.errors import DroneEnergyError
from drone_energy.model import FULL, ModelParams
from drone_energy.policies import Policy, TablePolicy, policy_from_spec

STEPS = (0, 25, 45)


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def charge_curve(policy: Policy, t: int, means: np.ndarray, var: float) -> np.ndarray:
    """Charge commanded at step t for each belief mean (variance `var`; reading = mean)."""
    v = np.full(means.shape, var)
    return np.asarray(policy.act(t, means, v, means.copy()), dtype=float)


def policy_structure(params: ModelParams, dp: TablePolicy, actors: Sequence[tuple[str, Policy]], path: Path,
                     steps: Sequence[int] = STEPS, paper: dict[int, tuple[float, float]] | None = None,
                     note: str = "") -> dict:
    """Plot charge vs belief mean at each step; returns the DP thresholds shown."""
    plt = _pyplot()
    sigma2 = belief.nominal_variances(params)
    means = np.linspace(0.0, FULL, 1001)
    fig, axes = plt.subplots(1, len(steps), figsize=(4.6 * len(steps), 4.2), sharey=True)
    axes = np.atleast_1d(axes)
    shown = {}
    for ax, t in zip(axes, steps, strict=True):
        var = float(sigma2[min(t, sigma2.size - 1)])
        ax.plot(means, charge_curve(dp, t, means, var), "b-", lw=2, label="exact DP")
        s_arr, S_arr = dp.thresholds(t, np.array(var))
        s, S = float(s_arr), float(S_arr)
        shown[t] = (s if math.isfinite(s) else None, S)
        if math.isfinite(s):
            ax.axvline(s, color="b", ls=":", lw=1)
            ax.annotate(f"s_{t} = {s:.1f}", (s, 0), xytext=(4, 6), textcoords="offset points", color="b", fontsize=8)
        ax.plot([0, S], [S, 0], color="b", ls="--", lw=0.8, alpha=0.6, label=f"charge to S_{t} = {S:.1f}")
        ax.plot([S], [0], "b^", ms=7)
        for (name, actor), style in zip(actors, ("r-", "m-", "g-", "c-", "y-"), strict=False):
            try:
                ax.plot(means, charge_curve(actor, t, means, var), style, lw=1.3, label=name)
            except Exception as exc:  # an actor that needs more than (t, mean, var) is named, not hidden
                ax.text(0.02, 0.9, f"{name}: cannot plot ({type(exc).__name__})", transform=ax.transAxes, fontsize=7)
        if paper and t in paper:
            ps, pS = paper[t]
            ax.axvline(ps, color="gray", ls="-.", lw=0.8)
            ax.plot([ps], [pS - ps], "kv", ms=6, label=f"paper (s, S) = ({ps:g}, {pS:g})")
        ax.set_title(f"t = {t}  (belief var {var:.2f})")
        ax.set_xlabel("belief mean (%)")
        ax.set_xlim(0, FULL)
        ax.legend(fontsize=7, loc="upper right")
    axes[0].set_ylabel("charge commanded (% points)")
    fig.suptitle("Policy structure: charge vs belief mean" + (f" — {note}" if note else ""), fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return shown


MISSION_FORMAT = "drone_energy/mission"


def mission_record(params: ModelParams, policy: str, seed: int, reading: np.ndarray, mean: np.ndarray, var: np.ndarray,
                   charge: np.ndarray, cost: Sequence[float], level: np.ndarray | None = None, **extra) -> dict:
    """A mission record (JSON-ready): per-drone arrays of shape (N, T); NaN readings become null."""
    def rows(a: np.ndarray | None) -> list:
        return [None] * len(reading) if a is None else [[None if not math.isfinite(v) else float(v) for v in r] for r in a]

    drones = []
    for i, (r, m, v, c, lv) in enumerate(zip(rows(reading), rows(mean), rows(var), rows(charge), rows(level), strict=True)):
        drones.append({"drone": i, "reading": r, "mean": m, "var": v, "charge": c, "level": lv, "cost": float(cost[i])})
    return {"format": MISSION_FORMAT, "model": params.to_dict(), "policy": policy, "seed": seed, "drones": drones, **extra}


def load_mission(path: str | Path) -> dict:
    """A mission record written by the swarm runner (mission.json)."""
    path = Path(path)
    doc = json.loads(path.read_text())
    if doc.get("format") != MISSION_FORMAT:
        raise ValueError(f"{path}: not a drone_energy mission record")
    return doc


def flown_thresholds(doc: dict, fallback: TablePolicy | None = None) -> tuple[Policy | None, str]:
    """The policy whose threshold s_t the trajectory shows, and its label: the one the mission flew
    (its `policy` spec, rebuilt on the record's model) when it has (s_t, S_t), else `fallback`."""
    spec = str(doc.get("policy") or "")
    try:
        flown = policy_from_spec(spec, ModelParams.from_mapping(doc["model"])) if spec else None
    except DroneEnergyError:
        flown = None  # e.g. an actor directory of another machine: say what is shown instead
    if flown is not None and hasattr(flown, "thresholds"):
        return flown, spec
    return fallback, (f"{fallback.name}; {spec or 'the flown policy'} has no s_t" if fallback is not None else "")


def mission_trajectory(doc: dict, path: Path, drone: int = 0, dp: TablePolicy | None = None) -> np.ndarray | None:
    """Plot one drone of a mission record; returns the threshold s_t drawn (NaN where none), or None.

    The threshold is that of the policy the mission flew (`flown_thresholds`), so a mission flown
    with `risk:0.001` shows the constrained table's s_t, not the paper objective's; `dp` is drawn
    only when the flown policy has no thresholds (a DDPG actor).
    """
    plt = _pyplot()
    params = ModelParams.from_mapping(doc["model"])
    d = doc["drones"][drone]
    steps = np.arange(len(d["reading"]))
    reading = np.array([np.nan if v is None else v for v in d["reading"]], dtype=float)
    mean = np.asarray(d["mean"], dtype=float)
    sd = np.sqrt(np.asarray(d["var"], dtype=float))
    charge = np.asarray(d["charge"], dtype=float)
    fig, ax = plt.subplots(figsize=(10, 4.8))
    if d.get("level") is not None:
        ax.plot(steps, d["level"], "k-", lw=1.6, label="true level x_t")
    ax.fill_between(steps, mean - 1.96 * sd, mean + 1.96 * sd, color="b", alpha=0.15, label="95% band")
    ax.plot(steps, mean, "b-", lw=1.2, label="belief mean")
    ax.plot(steps, reading, "o", color="orange", ms=3, label="readings y_t")
    ax.axhline(params.x_safe, color="gray", ls=":", label="x_safe")
    shown, label = flown_thresholds(doc, dp)
    threshold = None
    if shown is not None:
        s, _ = shown.thresholds(steps, np.asarray(d["var"], dtype=float))
        threshold = np.where(np.isfinite(s), s, np.nan)
        ax.step(steps, threshold, where="mid", color="r", ls="--", lw=1, label=f"threshold s_t ({label})")
    events = np.flatnonzero(charge > 0)
    for i, t in enumerate(events):
        ax.annotate("", (t, mean[t] + charge[t]), (t, mean[t]),
                    arrowprops={"arrowstyle": "->", "color": "g", "lw": 1.4})
        ax.plot([], [], "g-", label="recharge" if i == 0 else None)
    ax.set_xlabel("step t")
    ax.set_ylabel("battery (%)")
    ax.set_ylim(-5, 105)
    ax.set_title(f"Mission trajectory, drone {drone} of {len(doc['drones'])} ({doc.get('policy', '')}, seed {doc.get('seed')}, "
                 f"{len(events)} recharges, cost {d.get('cost', float('nan')):.2f})")
    ax.legend(fontsize=7, ncol=4, loc="upper right")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return threshold
