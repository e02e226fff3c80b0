"""Policies: one vectorized interface, step t and belief -> charge amount.

`Policy.act(t, mean, var, reading)` takes arrays of the same shape (one entry
per drone or episode) and returns the charge a >= 0 with mean + a <= 100.
`reading` is the raw gauge reading of this step (NaN if missed); only the
autopilot-style failsafe looks at it.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from drone_energy.actor_runtime import load_spec as actor_spec
from drone_energy.errors import ConfigError, PolicyFileError
from drone_energy.model import FULL, ModelParams, clip_action, clip_one
from drone_energy.policy_files import document_params, read_document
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
    """The `constraint` record of a table file, from the solver's info (docs/guide/safety.md)."""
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

    def thresholds(self, t: np.ndarray | int, var: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(s, S) = (low, high) at every step and variance (the pad client asks with them)."""
        shape = np.shape(var)
        return np.full(shape, float(self.low)), np.full(shape, float(self.high))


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


def _static(arg: str, params: ModelParams) -> StaticPolicy:
    low, high = (float(v) for v in arg.split(","))
    return StaticPolicy(low, high)


def _failsafe(arg: str, params: ModelParams) -> FailsafePolicy:
    return FailsafePolicy(float(arg))


def _risk(arg: str, params: ModelParams) -> TablePolicy:
    """The exact table under the per-step chance constraint at eps (docs/guide/safety.md)."""
    from drone_energy.risk import check_eps
    from drone_energy.solver import solve_exact

    eps = float(arg)
    try:
        check_eps(eps)
    except ConfigError as exc:
        raise ValueError(str(exc)) from None
    return TablePolicy.from_solution(solve_exact(params, max_risk=eps), name=f"risk:{arg}")


def _budget(arg: str, params: ModelParams) -> TablePolicy:
    """The cheapest table with at most K expected critical events per mission (Lagrangian search)."""
    from drone_energy.safety import solve_budget

    result = solve_budget(params, float(arg), policy_of=TablePolicy.from_solution)
    table = TablePolicy.from_solution(result.feasible.solution, name=f"budget:{arg}")
    table.value = result.feasible.cost
    return table


@dataclass(frozen=True)
class PolicyKind:
    """Specs "KIND:ARG": `loader(arg, params) -> Policy`; a ValueError from it is reported with
    `form` and `detail`."""

    loader: Callable[[str, ModelParams], Policy]
    form: str  # e.g. "static:LOW,HIGH"
    detail: str = ""


#: The "KIND:ARG" specs; every kind, built in or added by `register_policy_kind`, is looked up here.
POLICY_KINDS: dict[str, PolicyKind] = {
    "static": PolicyKind(_static, "static:LOW,HIGH", "with LOW <= HIGH <= 100"),
    "failsafe": PolicyKind(_failsafe, "failsafe:PCT", "with PCT in [0, 100]"),
    "risk": PolicyKind(_risk, "risk:EPS", "(the exact table under P(critical) <= EPS per step)"),
    "budget": PolicyKind(_budget, "budget:K", "(the cheapest table with <= K expected critical events)"),
    "actor": PolicyKind(actor_spec, "actor:DIR", "(a trained actor artifact)"),
}


def register_policy_kind(kind: str, loader: Callable[[str, ModelParams], Policy], form: str = "",
                         detail: str = "") -> None:
    """Add (or replace) the loader of specs 'KIND:ARG'."""
    POLICY_KINDS[kind] = PolicyKind(loader, form or f"{kind}:ARG", detail)


def policy_from_spec(spec: str, params: ModelParams, solver_options: dict | None = None) -> Policy:
    """Build a policy from a CLI/parameter spec.

    `dp` (solve now), a path to a table JSON, or a registered kind: `static:LOW,HIGH`,
    `failsafe:PCT`, `actor:DIR`.
    """
    from drone_energy.solver import solve_exact

    spec = spec.strip()
    if spec == "dp":
        return TablePolicy.from_solution(solve_exact(params, **(solver_options or {})), name="dp")
    kind, sep, arg = spec.partition(":")
    if sep and kind in POLICY_KINDS:
        try:
            return POLICY_KINDS[kind].loader(arg, params)
        except ValueError as exc:
            known = POLICY_KINDS[kind]
            raise PolicyFileError(f"policy {spec!r}: expected {known.form} {known.detail} ({exc})") from None
    if Path(spec).exists() or spec.endswith(".json"):
        return TablePolicy.load(spec, expect=params)
    forms = ", ".join(k.form for k in POLICY_KINDS.values())
    raise PolicyFileError(f"policy {spec!r}: expected dp, a table file, {forms}")
