"""Policies: one vectorized interface, step t and belief -> charge amount.

`Policy.act(t, mean, var, reading)` takes arrays of the same shape (one entry
per drone or episode) and returns the charge a >= 0 with mean + a <= 100.
`reading` is the raw gauge reading of this step (NaN if missed); only the
autopilot-style failsafe looks at it.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from drone_energy.errors import PolicyFileError
from drone_energy.model import FULL, ModelParams, clip_action, clip_one
from drone_energy.solver import Solution

TABLE_FORMAT = "drone_energy/sS-table"
TABLE_VERSION = 1


class Policy(Protocol):
    name: str

    def act(self, t: np.ndarray | int, mean: np.ndarray, var: np.ndarray, reading: np.ndarray) -> np.ndarray:
        """Charge amount (% points) for each drone at step t."""
        ...


# A policy may also offer `act_one(t, mean, var, reading) -> float` for one
# drone's plain floats, equal bit for bit to `act` on 0-d arrays; the onboard
# controller uses it when present (numpy's per-call overhead dominates there).


@dataclass
class TablePolicy:
    """Time-dependent (s_t, S_t): if mean < s_t charge up to S_t, else nothing.

    Rows are steps (t beyond the table uses the last row, as the stationary
    solution intends); columns are belief-variance levels, column 0 the
    nominal schedule. A belief whose variance lies above the nominal one (after
    predict-only steps) uses the first column whose variance is at least as
    large (the last column beyond that): the more uncertain the belief, the
    more conservative the thresholds.
    """

    s: np.ndarray  # (T, J)
    S: np.ndarray  # (T, J)
    var_levels: np.ndarray  # (T, J)
    params: ModelParams
    name: str = "dp"
    value: float | None = None
    method: str = ""
    #: The safety constraint the table was solved under (None: the paper's objective), see `constraint_of`.
    constraint: dict | None = None

    @classmethod
    def from_solution(cls, sol: Solution, name: str = "dp") -> TablePolicy:
        return cls(np.array(sol.s), np.array(sol.S), np.array(sol.var_levels), sol.params, name, sol.value,
                   sol.method, constraint_of(sol))

    def thresholds(self, t: np.ndarray | int, var: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(s, S) that apply at step t to beliefs of variance var."""
        var = np.asarray(var, dtype=float)
        t = np.clip(np.asarray(t, dtype=int), 0, self.s.shape[0] - 1)
        t = np.broadcast_to(t, var.shape)
        J = self.s.shape[1]
        if J == 1:
            col = np.zeros(var.shape, dtype=int)
        else:
            above = var[..., None] > self._cuts[t]
            col = np.minimum(above.sum(axis=-1), J - 1)
        return self.s[t, col], self.S[t, col]

    @cached_property
    def _cuts(self) -> np.ndarray:
        # Column j applies above var_levels[:, j-1], with a tolerance: float noise in
        # the filter must not push a nominal belief up a column.
        return self.var_levels * (1 + 1e-9) + 1e-12

    @cached_property
    def _rows(self) -> list[tuple[list[float], list[float], list[float]]]:
        return [(c, s, S) for c, s, S in zip(self._cuts.tolist(), self.s.tolist(), self.S.tolist(), strict=True)]

    def thresholds_one(self, t: int, var: float) -> tuple[float, float]:
        """`thresholds` for one drone's floats."""
        cuts, s, S = self._rows[min(max(int(t), 0), len(self._rows) - 1)]
        col = min(sum(var > c for c in cuts), len(cuts) - 1) if len(cuts) > 1 else 0
        return s[col], S[col]

    def act(self, t, mean, var, reading=None) -> np.ndarray:
        mean = np.asarray(mean, dtype=float)
        s, S = self.thresholds(t, np.broadcast_to(np.asarray(var, dtype=float), mean.shape))
        return clip_action(mean, np.where(mean < s, S - mean, 0.0))

    def act_one(self, t: int, mean: float, var: float, reading: float = math.nan) -> float:
        s, S = self.thresholds_one(t, var)
        return clip_one(mean, S - mean if mean < s else 0.0)

    # ------------------------------------------------------------------ files

    def to_json(self) -> dict[str, Any]:
        def enc(a: np.ndarray) -> list:
            return [[None if not math.isfinite(v) else float(v) for v in row] for row in a]

        return {
            "format": TABLE_FORMAT,
            "version": TABLE_VERSION,
            "method": self.method,
            "model": self.params.to_dict(),
            "model_hash": self.params.hash(),
            "value": self.value,
            "constraint": self.constraint,
            "s": enc(self.s),
            "S": enc(self.S),
            "var_levels": enc(self.var_levels),
        }

    def save(self, path: str | Path) -> None:
        path = Path(path)
        tmp = path.with_suffix(path.suffix + ".tmp")
        tmp.write_text(json.dumps(self.to_json(), indent=1))
        tmp.replace(path)  # atomic: never leave a half-written table

    @classmethod
    def load(cls, path: str | Path, expect: ModelParams | None = None) -> TablePolicy:
        """Load a table; with `expect`, refuse one solved for other parameters."""
        path = Path(path)
        doc = read_document(path, TABLE_FORMAT, TABLE_VERSION, "policy file", "(s,S) table")
        params = document_params(doc, str(path), expect, "policy file", "solved")
        try:
            s, S, v = (np.array([[np.nan if x is None else x for x in row] for row in doc[k]], dtype=float)
                       for k in ("s", "S", "var_levels"))
        except (KeyError, TypeError, ValueError) as exc:
            raise PolicyFileError(f"{path}: corrupted policy file ({type(exc).__name__}: {exc})") from None
        if not (s.ndim == 2 and s.shape == S.shape == v.shape and s.shape[0] >= 1):
            raise PolicyFileError(f"{path}: corrupted policy file (s, S, var_levels shapes differ)")
        if not (np.isfinite(S).all() and np.isfinite(v).all() and (S <= FULL + 1e-9).all()):
            raise PolicyFileError(f"{path}: corrupted policy file (S or var_levels not finite or above 100)")
        s = np.where(np.isnan(s), -np.inf, s)
        value = doc.get("value")
        constraint = doc.get("constraint")
        eps = constraint.get("max_risk") if isinstance(constraint, dict) else None
        if not (constraint is None or isinstance(constraint, dict)) or not (
                eps is None or (isinstance(eps, (int, float)) and 0 < eps < 1)):
            raise PolicyFileError(f"{path}: corrupted policy file (constraint must be null or a mapping "
                                  "with max_risk in (0, 1))")
        return cls(s, S, v, params, name=path.name, value=value, method=str(doc.get("method", "")),
                   constraint=constraint)

    @property
    def max_risk(self) -> float | None:
        """The per-step chance-constraint level eps the table was solved for (None: unconstrained)."""
        return None if not self.constraint else self.constraint.get("max_risk")


def constraint_of(sol: Solution) -> dict | None:
    """The `constraint` record of a table file, from the solver's info (README "Safety")."""
    info = sol.info
    if "max_risk" in info:
        return {
            "kind": "per-step chance constraint",
            "definition": "P(x_t + a_t - D_t < x_safe | belief N(m_t, sigma_t^2)) <= max_risk at every step",
            "max_risk": info["max_risk"],
            "z_min": [float(v) for v in np.asarray(info["z_min"])[:, 0]],
        }
    if "risk_price" in info:
        return {
            "kind": "mission risk budget (Lagrangian)",
            "definition": "E[critical events per mission] <= risk_budget; step cost + risk_price * P(critical)",
            "risk_price": info["risk_price"],
            **{k: info[k] for k in ("risk_budget", "expected_critical_events") if k in info},
        }
    return None


def read_document(path: Path, fmt: str, version: int, what: str, kind: str) -> dict[str, Any]:
    """A versioned JSON policy document (a table, an actor manifest); any defect is a PolicyFileError."""
    try:
        doc = json.loads(path.read_text())
    except OSError as exc:
        raise PolicyFileError(f"{path}: cannot read {what} ({exc.strerror or exc})") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise PolicyFileError(f"{path}: corrupted {what} (not JSON: {exc})") from None
    if not isinstance(doc, dict) or doc.get("format") != fmt:
        raise PolicyFileError(f"{path}: not a drone_energy {kind} (format must be {fmt!r})")
    if doc.get("version") != version:
        raise PolicyFileError(f"{path}: {kind} format version {doc.get('version')!r}, this build reads {version}")
    return doc


def document_params(doc: dict[str, Any], where: str, expect: ModelParams | None, what: str, verb: str) -> ModelParams:
    """The `model` of a policy document, checked against its `model_hash` and, if given, `expect`."""
    try:
        params = ModelParams.from_mapping(doc["model"], where=f"{where}: model")
    except (KeyError, TypeError, ValueError) as exc:
        raise PolicyFileError(f"{where}: corrupted {what} ({type(exc).__name__}: {exc})") from None
    if params.hash() != doc.get("model_hash"):
        raise PolicyFileError(f"{where}: corrupted {what} (model_hash does not match its parameters)")
    if expect is not None and expect.hash() != params.hash():
        diff = [k for k, val in expect.to_dict().items() if params.to_dict()[k] != val]
        raise PolicyFileError(f"{where}: {verb} for other model parameters (differ in: {', '.join(diff)})")
    return params


@dataclass
class StaticPolicy:
    """A constant (s, S) rule at every step."""

    low: float
    high: float
    name: str = ""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.low) and math.isfinite(self.high)) or not self.low <= self.high <= FULL:
            raise ValueError(f"static policy needs low <= high <= 100, got {self.low}, {self.high}")
        self.name = self.name or f"static:{self.low:g},{self.high:g}"

    def act(self, t, mean, var, reading=None) -> np.ndarray:
        mean = np.asarray(mean, dtype=float)
        return clip_action(mean, np.where(mean < self.low, self.high - mean, 0.0))

    def act_one(self, t: int, mean: float, var: float, reading: float = math.nan) -> float:
        return clip_one(mean, self.high - mean if mean < self.low else 0.0)


@dataclass
class FailsafePolicy:
    """Autopilot-style battery failsafe: charge to full when the raw reading drops below PCT.

    This is what PX4's BAT_LOW_THR / ArduPilot's BATT_LOW_MAH-style failsafes
    do: they act on the gauge itself, with no filter and no cost model. A
    missed reading (NaN) triggers nothing.
    """

    threshold: float
    name: str = ""

    def __post_init__(self) -> None:
        if not math.isfinite(self.threshold) or not 0 <= self.threshold <= FULL:
            raise ValueError(f"failsafe threshold must lie in [0, 100], got {self.threshold}")
        self.name = self.name or f"failsafe:{self.threshold:g}"

    def act(self, t, mean, var, reading=None) -> np.ndarray:
        mean = np.asarray(mean, dtype=float)
        if reading is None:
            raise ValueError("the failsafe policy needs the raw reading")
        reading = np.asarray(reading, dtype=float)
        low = np.where(np.isfinite(reading), reading, np.inf) < self.threshold
        return clip_action(mean, np.where(low, FULL - mean, 0.0))

    def act_one(self, t: int, mean: float, var: float, reading: float = math.nan) -> float:
        low = math.isfinite(reading) and reading < self.threshold
        return clip_one(mean, FULL - mean if low else 0.0)


# ---------------------------------------------------------------- policy specs

#: Loaders for "KIND:ARG" specs beyond the built-in ones, e.g. "actor" (learn/).
POLICY_KINDS: dict[str, Any] = {}


def register_policy_kind(kind: str, loader: Any) -> None:
    """Register `loader(arg: str, params: ModelParams) -> Policy` for specs 'KIND:ARG'."""
    POLICY_KINDS[kind] = loader


def policy_from_spec(spec: str, params: ModelParams, solver_options: dict | None = None) -> Policy:
    """Build a policy from a CLI/parameter spec.

    `dp` (solve now), a path to a table JSON, `static:LOW,HIGH`, `failsafe:PCT`,
    or a registered kind such as `actor:DIR`.
    """
    from drone_energy.solver import solve_exact

    spec = spec.strip()
    if spec == "dp":
        return TablePolicy.from_solution(solve_exact(params, **(solver_options or {})), name="dp")
    kind, sep, arg = spec.partition(":")
    if sep and kind == "static":
        try:
            low, high = (float(v) for v in arg.split(","))
            return StaticPolicy(low, high)
        except ValueError as exc:
            raise PolicyFileError(f"policy {spec!r}: expected static:LOW,HIGH with LOW <= HIGH <= 100 ({exc})") from None
    if sep and kind == "failsafe":
        try:
            return FailsafePolicy(float(arg))
        except ValueError as exc:
            raise PolicyFileError(f"policy {spec!r}: expected failsafe:PCT with PCT in [0, 100] ({exc})") from None
    if sep and kind in POLICY_KINDS:
        return POLICY_KINDS[kind](arg, params)
    if sep and kind == "actor":
        # learn/ registers itself on import; import lazily so the core stays torch-free.
        try:
            import drone_energy.actor_runtime  # noqa: F401
        except ImportError:
            raise PolicyFileError(f"policy {spec!r}: the actor runtime is not available in this build") from None
        if kind in POLICY_KINDS:
            return POLICY_KINDS[kind](arg, params)
    if Path(spec).exists() or spec.endswith(".json"):
        return TablePolicy.load(spec, expect=params)
    raise PolicyFileError(
        f"policy {spec!r}: expected dp, a table file, static:LOW,HIGH, failsafe:PCT"
        + (", " + ", ".join(f"{k}:..." for k in POLICY_KINDS) if POLICY_KINDS else "")
    )
