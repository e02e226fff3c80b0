"""Replay-buffer seeding from recorded missions (`drone-energy train --seed-from-bag BAG...`).

Each drone mission of a bag (`drone_energy.mission`, read through `bag.BagReader`)
becomes the transitions the training loop would have stored had it flown
that mission: the observations come from `env.Observer` (the env's own filter
and observation code) fed the recorded readings (NaN where the node took
none) and charges; the action is a network output that the trainer's action
mapping turns back into the recorded charge (`actor_runtime.output_for_charge`);
the cost is `model.step_cost` on the recorded true levels (`replay.step_costs`),
or the recorded cost where the consumption is not recoverable (the last step, a
level floored at 0).

Missions are skipped, and counted, when they cannot give exact transitions:
no ground truth (`true_level`) recorded, steps missing from the recording, a
charge the mapping cannot express, or more steps than the model's horizon.
A mission shorter than the horizon gives the transitions it completes (none
past its last recorded step).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from drone_energy.actor_runtime import charge_from_output, output_for_charge
from drone_energy.errors import ConfigError
from drone_energy.learn.env import Observer
from drone_energy.mission import Mission, load, missions
from drone_energy.model import FULL, ModelParams
from drone_energy.replay import step_costs

#: Charges must come back from the mapping to within this (floating-point round trip).
ROUND_TRIP = 1e-9


@dataclass
class Episodes:
    """Recorded episodes of one length L, in lockstep: what the trainer stores, step by step.

    `obs` (N, L, n_obs), `u` (N, L, k), `cost` (N, L), `ref` (N, L) = xhat/100, `charge` (N, L);
    `complete`: the episodes run the whole horizon (their last step ends them).
    """

    obs: np.ndarray
    u: np.ndarray
    cost: np.ndarray
    ref: np.ndarray
    charge: np.ndarray
    complete: bool

    @property
    def transitions(self) -> int:
        n, L = self.cost.shape
        return n * (L if self.complete else L - 1)


@dataclass
class Seeding:
    episodes: list[Episodes] = field(default_factory=list)
    used: list[str] = field(default_factory=list)  # "ns#index" of the missions used
    skipped: dict[str, str] = field(default_factory=dict)  # "ns#index" -> why

    @property
    def transitions(self) -> int:
        return sum(e.transitions for e in self.episodes)


def _why_not(m: Mission, p: ModelParams) -> str | None:
    if not m.truth:
        return "no ground truth (true_level) recorded: the costs are unknown"
    if m.gaps():
        return f"steps missing from the recording: {m.gaps()[:5]}"
    if m.steps > p.horizon:
        return f"{m.steps} steps, more than the horizon T = {p.horizon}"
    if m.steps < 2:
        return "fewer than 2 steps"
    return None


def episodes_from_missions(ms: list[Mission], p: ModelParams, obs_mode: str, mapping: str) -> Seeding:
    """Transitions of the usable missions, grouped by length."""
    out = Seeding()
    usable: dict[int, list[tuple[Mission, np.ndarray]]] = {}  # length -> (mission, its per-step costs)
    for m in ms:
        key = f"{m.namespace}#{m.index}"
        why = _why_not(m, p)
        if why is None:
            recorded, model = step_costs(m, p)
            if np.isnan(recorded).any():
                why = "a step without its true_level message"
        if why is not None:
            out.skipped[key] = why
        else:
            usable.setdefault(m.steps, []).append((m, np.where(np.isnan(model), recorded, model)))
    for length, group in sorted(usable.items()):
        ep = _lockstep(group, p, obs_mode, mapping)
        bad = ~np.all(np.abs(charge_from_output(mapping, ep.ref * FULL, ep.u) - ep.charge) <= ROUND_TRIP, axis=1)
        for (m, _), b in zip(group, bad, strict=True):
            key = f"{m.namespace}#{m.index}"
            if b:
                out.skipped[key] = f"a recorded charge the {mapping!r} mapping cannot express"
            else:
                out.used.append(key)
        if (~bad).any():
            keep = ~bad
            out.episodes.append(Episodes(ep.obs[keep], ep.u[keep], ep.cost[keep], ep.ref[keep], ep.charge[keep],
                                         length == p.horizon))
    return out


def _lockstep(group: list[tuple[Mission, np.ndarray]], p: ModelParams, obs_mode: str, mapping: str) -> Episodes:
    readings = np.array([m.readings() for m, _ in group])
    charges = np.array([m.charges() for m, _ in group])
    costs = np.array([c for _, c in group])
    return episodes_from_arrays(readings, charges, costs, p, obs_mode, mapping)


def episodes_from_arrays(readings: np.ndarray, charges: np.ndarray, costs: np.ndarray, p: ModelParams,
                         obs_mode: str, mapping: str) -> Episodes:
    """Episodes from per-step arrays (N, L): the reading each step used (NaN: none), charge, cost."""
    n, L = readings.shape
    observer = Observer(p, obs_mode, n)
    obs, u, ref = [], [], []
    for t in range(L):
        obs.append(observer.see(t, readings[:, t], charges[:, t - 1] if t else np.zeros(n)))
        mean = observer.belief.mean
        ref.append(mean / FULL)
        u.append(output_for_charge(mapping, mean, charges[:, t]))
        observer.acted(t, charges[:, t])
    stack = lambda xs: np.stack(xs, axis=1)  # noqa: E731  (N, L, ...)
    return Episodes(stack(obs), stack(u), costs, stack(ref), charges, L == p.horizon)


class _RandomRules:
    """A random (s, S) rule per episode, applied through the `threshold` mapping itself."""

    name = "random (s, S) rules"

    def __init__(self, p: ModelParams, episodes: int, rng: np.random.Generator) -> None:
        s = rng.uniform(0.5 * p.x_safe, min(FULL, 2.0 * p.x_safe), episodes)
        S = np.minimum(FULL, s + rng.uniform(0.0, 2.0 * p.x_safe, episodes))
        self.u = np.stack([s, S], axis=-1) / FULL

    def act(self, t, mean, var, reading=None) -> np.ndarray:
        return charge_from_output("threshold", mean, self.u)


def heuristic_episodes(p: ModelParams, obs_mode: str, mapping: str, episodes: int, seed: int) -> Episodes:
    """Warm start: `episodes` episodes flown by random (s, S) rules (s in [x_safe/2, 2 x_safe],
    S - s in [0, 2 x_safe]) on `evaluate.draw` draws, through `evaluate.simulate`."""
    from drone_energy.evaluate import draw, simulate

    rng = np.random.default_rng(seed)
    d = draw(p, episodes, int(rng.integers(2**62)))
    _, _, traj = simulate(p, _RandomRules(p, episodes, rng), d, keep=True)
    return episodes_from_arrays(traj.reading, traj.action, traj.cost, p, obs_mode, mapping)


def seeding_from_bags(paths: Iterable[str | Path], p: ModelParams, obs_mode: str, mapping: str) -> Seeding:
    """Read the bags and build their transitions; a bag with no usable mission is a ConfigError."""
    paths = list(paths)
    ms = [m for log in load(paths).values() for m in missions(log)]
    seeding = episodes_from_missions(ms, p, obs_mode, mapping)
    if not seeding.episodes:
        why = "; ".join(f"{k}: {v}" for k, v in list(seeding.skipped.items())[:3]) or "no drone missions in them"
        raise ConfigError(f"--seed-from-bag {' '.join(map(str, paths))}: no usable mission ({why})")
    return seeding


def describe(seeding: Seeding) -> str:
    skipped = "".join(f"\n  skipped {k}: {v}" for k, v in seeding.skipped.items())
    return (f"replay buffer seeded with {seeding.transitions} transitions from {len(seeding.used)} recorded "
            f"missions{skipped}")

