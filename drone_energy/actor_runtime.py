"""Numpy-only runtime for trained actors (no torch on the drone).

An actor artifact is a directory with

* `actor.json`: format, version, observation mode, action mapping, the model
  parameters and their hash, layer shapes, the SHA-256 of the weights file,
  and how it was trained;
* `actor.npz`: the weights (`w0, b0, w1, b1, ...`, float32);
* `actor.onnx`: the same network for other runtimes (not read here).

The observation and action mappings live here, once, and the training
environment (learn/env.py) calls them, so the drone feeds the network exactly
what it was trained on.

Observation modes (all scaled to O(1)):
  * `mean`: [xhat/100]  (the paper's belief-mean variant)
  * `mean_time`: [xhat/100, t/T]
  * `belief`: [xhat/100, sigma^2/sigma_x0^2]
  * `history`: [t/T, y_0/100, a_0/100, ..., y_t/100, 0, ...] padded to 2T+2
    (the a_t slot is 0: a_t is not yet taken)

Action mappings (the network ends in a sigmoid, u in (0, 1)):
  * `target`: one output; target level L = 100 u; charge a = L - xhat when
    L > xhat, else exactly 0. The paper's single-output actor.
  * `threshold`: two outputs (u_s, u_S); if xhat < 100 u_s charge up to
    100 u_S, else exactly 0: an (s, S) rule whose thresholds the network sets
    per observation. Needs no steep output to say "no charge".
  * `sS`: two outputs (u_s, u_S); if xhat < 100 u_s charge up to
    100 max(u_s, u_S), else exactly 0. The same (s, S) rule, but only u_s
    decides whether to charge: with `threshold`, u_S below the mean also means
    "no charge", a second step in Q that pulls u_S down to the mean (tiny
    charges that pay K); here the charge is continuous in u_S.
Either way the charge is then clipped to 0 <= a <= 100 - xhat.
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from drone_energy.config import share_dir
from drone_energy.errors import PolicyFileError
from drone_energy.model import FULL, ModelParams, clip_action, clip_one
from drone_energy.policy_files import document_params, read_document

ACTOR_FORMAT = "drone_energy/actor"
ACTOR_VERSION = 1
MANIFEST = "actor.json"
WEIGHTS = "actor.npz"
ONNX = "actor.onnx"

OBS_MODES = ("history", "belief", "mean", "mean_time")
ACTION_MAPPINGS = {"target": 1, "threshold": 2, "sS": 2}
#: Observations are clipped to this box (the gymnasium observation space).
OBS_LOW, OBS_HIGH = -1.0, 2.0
VAR_HIGH = 50.0


def obs_size(mode: str, p: ModelParams) -> int:
    if mode not in OBS_MODES:
        raise ValueError(f"observation mode {mode!r}: expected one of {', '.join(OBS_MODES)}")
    return {"mean": 1, "mean_time": 2, "belief": 2, "history": 2 * p.horizon + 2}[mode]


@functools.lru_cache(maxsize=64)
def obs_bounds(mode: str, p: ModelParams) -> tuple[np.ndarray, np.ndarray]:
    """Per-component (low, high) of the observation vector (cached: do not modify)."""
    n = obs_size(mode, p)
    low, high = np.full(n, OBS_LOW), np.full(n, OBS_HIGH)
    if mode == "belief":
        low[1], high[1] = 0.0, VAR_HIGH
    if mode in ("mean_time", "history"):
        i = 1 if mode == "mean_time" else 0
        low[i], high[i] = 0.0, 1.0
    return low, high


class History:
    """Padded reading/action histories of a batch of episodes in lockstep."""

    def __init__(self, p: ModelParams, episodes: int) -> None:
        self.p = p
        self.data = np.zeros((episodes, 2 * p.horizon + 2))

    def record_reading(self, t: int, reading: np.ndarray) -> None:
        if t < self.p.horizon:
            # A missed reading (NaN) is stored as 0, the padding value.
            self.data[:, 1 + 2 * t] = np.nan_to_num(np.asarray(reading, dtype=float) / FULL, nan=0.0)

    def record_action(self, t: int, action: np.ndarray) -> None:
        if t < self.p.horizon:
            self.data[:, 2 + 2 * t] = np.asarray(action, dtype=float) / FULL


def features(mode: str, p: ModelParams, t, mean, var) -> list:
    """The components of a belief-based observation, before clipping; arrays or plain floats."""
    if mode == "mean":
        return [mean / FULL]
    if mode == "mean_time":
        return [mean / FULL, t / p.horizon]
    if mode == "belief":
        return [mean / FULL, var / max(p.initial_sd**2, 1e-9)]
    raise ValueError(f"observation mode {mode!r}: expected one of {', '.join(OBS_MODES)}")


def observe(mode: str, p: ModelParams, t: np.ndarray | int, mean: np.ndarray, var: np.ndarray,
            history: History | None = None) -> np.ndarray:
    """The network input (N, obs_size) for beliefs (N,) at step t."""
    mean = np.atleast_1d(np.asarray(mean, dtype=float))
    low, high = obs_bounds(mode, p)
    if mode == "history":
        if history is None:
            raise ValueError("history observations need a History")
        out = history.data.copy()
        out[:, 0] = np.asarray(t, dtype=float) / p.horizon
        return _clip(out, low, high)
    tt = np.broadcast_to(np.asarray(t, dtype=float), mean.shape)
    var = np.broadcast_to(np.asarray(var, dtype=float), mean.shape)
    return _clip(np.stack(features(mode, p, tt, mean, var), axis=-1), low, high)


def _clip(x: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    # np.clip's values, at a fraction of its per-call overhead (the onboard path is one row).
    return np.minimum(np.maximum(x, low), high)


def raw_charge(mapping: str, mean, u0, u1=None):
    """Charge from the outputs u0 (, u1) before the action bound; arrays or plain floats.

    `target`: 100 u0 - mean (negative: no charge). `threshold`: 100 u1 - mean if
    mean < 100 u0, else 0. `sS`: 100 max(u0, u1) - mean if mean < 100 u0, else 0.
    The bound (clip_action / clip_one) then makes every non-positive value exactly 0.
    """
    if mapping == "target":
        return FULL * u0 - mean
    if mapping == "threshold":
        return (mean < FULL * u0) * (FULL * u1 - mean)
    if mapping == "sS":
        return (mean < FULL * u0) * (FULL * np.maximum(u0, u1) - mean)
    raise ValueError(f"action mapping {mapping!r}: expected one of {', '.join(ACTION_MAPPINGS)}")


def charge_from_output(mapping: str, mean: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Charge amount from the network output u (N, k) in [0, 1]; exactly 0 means keep flying."""
    mean = np.asarray(mean, dtype=float)
    u = np.asarray(u, dtype=float).reshape(mean.shape + (-1,))
    return clip_action(mean, raw_charge(mapping, mean, u[..., 0], u[..., -1]))


def output_for_charge(mapping: str, mean: np.ndarray, charge: np.ndarray) -> np.ndarray:
    """A network output u (N, k) that `charge_from_output` maps to `charge` (e.g. a recorded one).

    Every component is the level after the charge, (mean + charge) / 100, nudged by a few ulps
    so that the comparison with the mean comes out right in floating point: `target` charges
    100 u - mean, exactly 0 when that is <= 0; `threshold` charges iff mean < 100 u_s, up to
    100 u_S. Not every charge has one: with mean < 0 both mappings charge at least -mean (u is
    clipped to [0, 1]); callers check the round trip.
    """
    if mapping not in ACTION_MAPPINGS:
        raise ValueError(f"action mapping {mapping!r}: expected one of {', '.join(ACTION_MAPPINGS)}")
    mean = np.asarray(mean, dtype=float)
    charge = np.asarray(charge, dtype=float)
    level = np.clip((mean + charge) / FULL, 0.0, 1.0)
    for _ in range(4):  # one or two ulps suffice; bounded, not a search
        low = (charge <= 0) & (FULL * level > mean) & (level > 0)  # must not charge
        high = (charge > 0) & (FULL * level <= mean) & (level < 1)  # must charge
        if not (low.any() or high.any()):
            break
        level = np.where(low, np.nextafter(level, -np.inf), np.where(high, np.nextafter(level, np.inf), level))
    return np.repeat(level[..., None], ACTION_MAPPINGS[mapping], axis=-1)


# ------------------------------------------------------------------ the network


@dataclass
class Network:
    """ReLU MLP with a sigmoid output; `weights` = [(W, b), ...], W of shape (in, out)."""

    weights: list[tuple[np.ndarray, np.ndarray]]

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        h = np.asarray(obs, dtype=np.float32)
        for w, b in self.weights[:-1]:
            h = h @ w
            h += b
            np.maximum(h, 0.0, out=h)
        w, b = self.weights[-1]
        z = (h @ w + b).astype(np.float64)
        # sigmoid(z) = (1 + tanh(z/2)) / 2: no overflow in the tails
        z *= 0.5
        np.tanh(z, out=z)
        z += 1.0
        z *= 0.5
        return z

    @property
    def sizes(self) -> list[int]:
        return [self.weights[0][0].shape[0]] + [w.shape[1] for w, _ in self.weights]


def save_weights(path: Path, net: Network) -> str:
    """Write the .npz and return its SHA-256."""
    arrays = {}
    for i, (w, b) in enumerate(net.weights):
        arrays[f"w{i}"] = np.asarray(w, dtype=np.float32)
        arrays[f"b{i}"] = np.asarray(b, dtype=np.float32)
    with open(path, "wb") as f:
        np.savez(f, **arrays)
    return hashlib.sha256(path.read_bytes()).hexdigest()


# ------------------------------------------------------------------- artifacts


@dataclass
class Actor:
    """A loaded artifact: network, mappings and the model it was trained for."""

    net: Network
    obs_mode: str
    mapping: str
    params: ModelParams
    manifest: dict[str, Any] = field(default_factory=dict)
    path: Path | None = None

    def output(self, t, mean, var, history: History | None = None) -> np.ndarray:
        return self.net(observe(self.obs_mode, self.params, t, mean, var, history))


def write_actor(directory: str | Path, net: Network, obs_mode: str, mapping: str, params: ModelParams,
                extra: dict[str, Any] | None = None) -> Path:
    """Write actor.npz and actor.json (the ONNX file is written by learn/export.py)."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    digest = save_weights(directory / WEIGHTS, net)
    manifest = {
        "format": ACTOR_FORMAT,
        "version": ACTOR_VERSION,
        "obs_mode": obs_mode,
        "action_mapping": mapping,
        "layers": net.sizes,
        "activation": "relu, sigmoid output",
        "model": params.to_dict(),
        "model_hash": params.hash(),
        "weights_file": WEIGHTS,
        "weights_sha256": digest,
        **(extra or {}),
    }
    tmp = directory / (MANIFEST + ".tmp")
    tmp.write_text(json.dumps(manifest, indent=1))
    tmp.replace(directory / MANIFEST)
    return directory


def load_actor(directory: str | Path, expect: ModelParams | None = None) -> Actor:
    """Load and verify an artifact; any defect is a PolicyFileError naming the problem."""
    directory = Path(directory)
    where = str(directory)
    if not (directory / MANIFEST).is_file():
        raise PolicyFileError(f"{where}: not an actor artifact (no {MANIFEST} in it)")
    doc = read_document(directory / MANIFEST, ACTOR_FORMAT, ACTOR_VERSION, "actor artifact", "actor")
    params = document_params(doc, where, expect, "actor artifact", "actor trained")
    try:
        obs_mode, mapping = doc["obs_mode"], doc["action_mapping"]
        layers = [int(n) for n in doc["layers"]]
        digest = str(doc["weights_sha256"])
    except (KeyError, TypeError, ValueError) as exc:
        raise PolicyFileError(f"{where}: corrupted actor artifact ({type(exc).__name__}: {exc})") from None
    if obs_mode not in OBS_MODES or mapping not in ACTION_MAPPINGS:
        raise PolicyFileError(f"{where}: unknown observation mode {obs_mode!r} or action mapping {mapping!r}")
    wpath = directory / WEIGHTS
    try:
        raw = wpath.read_bytes()
    except OSError as exc:
        raise PolicyFileError(f"{where}: cannot read {WEIGHTS} ({exc.strerror or exc})") from None
    if hashlib.sha256(raw).hexdigest() != digest:
        raise PolicyFileError(f"{where}: corrupted actor artifact ({WEIGHTS} does not match its SHA-256)")
    with np.load(wpath) as z:
        n = len(layers) - 1
        try:
            weights = [(z[f"w{i}"].astype(np.float32), z[f"b{i}"].astype(np.float32)) for i in range(n)]
        except KeyError as exc:
            raise PolicyFileError(f"{where}: corrupted actor artifact (missing array {exc})") from None
    net = Network(weights)
    if net.sizes != layers or layers[0] != obs_size(obs_mode, params) or layers[-1] != ACTION_MAPPINGS[mapping]:
        raise PolicyFileError(f"{where}: corrupted actor artifact (layer shapes {net.sizes} do not match {layers}, "
                              f"obs mode {obs_mode} and mapping {mapping})")
    if not all(np.isfinite(w).all() and np.isfinite(b).all() for w, b in weights):
        raise PolicyFileError(f"{where}: corrupted actor artifact (non-finite weights)")
    return Actor(net, obs_mode, mapping, params, doc, directory)


class ActorPolicy:
    """A trained actor as a `Policy`: vectorized `act(t, mean, var, reading)`.

    Belief-based modes are stateless. A `history` actor keeps the histories of
    the batch it is called on, in lockstep from t = 0 (as `evaluate` does); it
    is not meant for the onboard node, which calls one drone at a time.
    """

    def __init__(self, actor: Actor, name: str | None = None) -> None:
        self.actor = actor
        self.name = name or f"actor:{actor.path or actor.obs_mode}"
        self._history: History | None = None

    def act(self, t, mean, var, reading=None) -> np.ndarray:
        mean = np.asarray(mean, dtype=float)
        a = self.actor
        if a.obs_mode == "history":
            if reading is None:
                raise ValueError("a history actor needs the raw reading")
            n = mean.size
            step = int(np.max(t))
            if step == 0 or self._history is None or self._history.data.shape[0] != n:
                self._history = History(a.params, n)
            self._history.record_reading(step, np.reshape(reading, n))
            u = a.net(observe("history", a.params, step, mean.reshape(n), var, self._history))
            charge = charge_from_output(a.mapping, mean.reshape(n), u)
            self._history.record_action(step, charge)
            return charge.reshape(mean.shape)
        u = a.net(observe(a.obs_mode, a.params, t, mean, var))
        return charge_from_output(a.mapping, mean, u)

    def act_one(self, t: int, mean: float, var: float, reading: float = math.nan) -> float:
        """`act` for one drone's floats, bit for bit (the onboard controller's path)."""
        a = self.actor
        if a.obs_mode == "history":
            return float(self.act(np.array(t), np.array(mean), np.array(var), np.array(reading)))
        low, high = obs_bounds(a.obs_mode, a.params)
        # A (1, k) row, as `act` builds for one drone, so that BLAS takes the same path.
        x = _clip(np.array([features(a.obs_mode, a.params, float(t), mean, var)]), low, high)
        u = a.net(x)[0]
        return clip_one(mean, float(raw_charge(a.mapping, mean, float(u[0]), float(u[-1]))))


def resolve(arg: str) -> Path:
    """An artifact path as given, else relative to the package's share directory.

    So `actor:config/policies/ddpg-mean_time` finds the shipped actor both in a
    checkout and in an installed (colcon / pip) package.
    """
    path = Path(arg).expanduser()
    if not path.exists() and not path.is_absolute() and (share_dir() / path).exists():
        return share_dir() / path
    return path


def load_spec(arg: str, params: ModelParams) -> ActorPolicy:
    """The policy of spec `actor:ARG` (`policies.POLICY_KINDS`)."""
    return ActorPolicy(load_actor(resolve(arg), expect=params), name=f"actor:{arg}")
