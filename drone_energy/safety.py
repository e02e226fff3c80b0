"""Exact risk of an (s, S) table and the mission risk budget (issue 11).

* `propagate`: pushes the law of the belief mean forward on a fine grid under a
  belief-mean policy (a table or a static rule) with every reading present, and
  gives per step the exact expected critical events, failures, recharges and
  cost -- no Monte Carlo. Given xhat_t the true level is N(xhat_t, sigma_t^2),
  so a step's risk is `risk.step_risk` of the belief and the decision, and the
  next belief mean is y - Dbar + w, w ~ N(0, q_t) (docs/concepts/policy.md). The
  floor of the true level at 0 is ignored, as in the belief MDP.
* `solve_budget`: E[critical events per mission] <= k by Lagrangian relaxation:
  a price lambda per expected critical event (solver `risk_price`), bisection
  on lambda, the exact count of each solve from `propagate`, the dual bound and
  the duality gap, and, when no deterministic policy meets the budget exactly,
  the two bracketing policies and the mixture that does (constrained-MDP
  practice: draw one of the two tables at mission start).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from drone_energy import belief, risk
from drone_energy.model import ModelParams, charge_cost, expected_holding_cost
from drone_energy.solver import Solution, make_grid, solve_exact


@dataclass
class Propagation:
    """Exact per-step expectations of a policy over one mission (arrays of length T)."""

    critical: np.ndarray  # P(x_t + a_t - D_t < x_safe)
    failure: np.ndarray  # P(x_t + a_t - D_t < 0)
    recharge: np.ndarray  # P(a_t > 0)
    cost: np.ndarray  # E cost_t (undiscounted)
    discount: float
    lost_mass: float  # probability that left the grid (should be ~0)

    @property
    def expected_critical_events(self) -> float:
        return float(self.critical.sum())

    @property
    def expected_failures(self) -> float:
        return float(self.failure.sum())

    @property
    def discounted_cost(self) -> float:
        return float(np.sum(self.cost * self.discount ** np.arange(self.cost.size)))

    def summary(self) -> dict:
        return {
            "expected_critical_events": self.expected_critical_events,
            "expected_failures": self.expected_failures,
            "worst_step_risk": float(self.critical.max()),
            "worst_step": int(np.argmax(self.critical)),
            "expected_cost": self.discounted_cost,
            "recharges_per_mission": float(self.recharge.sum()),
        }


def _deposit(grid: np.ndarray, where: np.ndarray, mass: np.ndarray) -> np.ndarray:
    """Mass at off-grid points split linearly onto the two neighbouring grid points."""
    dx = grid[1] - grid[0]
    u = (where - grid[0]) / dx
    i = np.floor(u).astype(np.int64)
    f = u - i
    n = grid.size
    out = np.zeros(n)
    for idx, w in ((i, mass * (1.0 - f)), (i + 1, mass * f)):
        ok = (idx >= 0) & (idx < n)
        out += np.bincount(idx[ok], weights=w[ok], minlength=n)
    return out


def _smooth_mass(mass: np.ndarray, dx: float, var: float) -> np.ndarray:
    """Convolve a mass vector with N(0, var) (mass leaving the ends is lost)."""
    if var <= 0:
        return mass
    sd = math.sqrt(var)
    half = max(1, int(math.ceil(7.0 * sd / dx)))
    kernel = np.exp(-0.5 * (dx * np.arange(-half, half + 1) / sd) ** 2)
    kernel /= kernel.sum()
    return np.convolve(mass, kernel, mode="same")


SPLIT = 64  # sub-points of a grid cell that straddles a threshold


def _decisions(policy, t: int, xs: np.ndarray, w: np.ndarray, var: float, dx: float):
    """The policy's actions on mass points; cells whose two edges decide differently are split.

    A grid point's mass stands for its cell [x - dx/2, x + dx/2). Where a
    threshold cuts the cell (the charge decision differs at its edges), giving
    the whole cell one decision errs by O(dx) when V jumps there (at a floor);
    SPLIT evenly weighted sub-points bring that down to O(dx / SPLIT).
    """
    def act(x: np.ndarray) -> np.ndarray:
        return np.asarray(policy.act(t, x, np.full(x.shape, var), np.full(x.shape, np.nan)), dtype=float)

    a = act(xs)
    mixed = (act(xs - dx / 2) > 0) != (act(xs + dx / 2) > 0)
    if not mixed.any():
        return xs, w, a
    offsets = dx * ((np.arange(SPLIT) + 0.5) / SPLIT - 0.5)
    sub_x = (xs[mixed, None] + offsets[None, :]).ravel()
    sub_w = np.repeat(w[mixed] / SPLIT, SPLIT)
    keep = ~mixed
    return (np.concatenate([xs[keep], sub_x]), np.concatenate([w[keep], sub_w]),
            np.concatenate([a[keep], act(sub_x)]))


def propagate(p: ModelParams, policy, dx: float = 0.05, x_min: float = -30.0, x_max: float = 130.0,
              steps: int | None = None) -> Propagation:
    """Exact expectations of `policy` (a function of t, belief mean and variance) over T steps.

    The policy sees the nominal belief variances (every reading arrives). A
    policy that reads the raw gauge (the failsafe) has no such law: use the
    Monte-Carlo evaluator for it.
    """
    T = p.horizon if steps is None else steps
    grid = make_grid(x_min, x_max, dx)
    sigma2 = belief.nominal_variances(p, T)
    m0, v0 = belief.initial_mean_law(p)
    mass = np.exp(-0.5 * (grid - m0) ** 2 / v0) if v0 > 0 else _deposit(grid, np.array([m0]), np.ones(1))
    mass /= mass.sum()
    out = {k: np.zeros(T) for k in ("critical", "failure", "recharge", "cost")}
    for t in range(T):
        live = mass > 1e-15
        var = float(sigma2[t])
        xs, w, a = _decisions(policy, t, grid[live], mass[live], var, dx)
        y = xs + a
        crit, fail = risk.step_risk(p, xs, var, a)
        step_cost = charge_cost(p, a) + expected_holding_cost(p, y - p.mean_consumption, var + p.sd_consumption**2)
        out["critical"][t] = w @ crit
        out["failure"][t] = w @ fail
        out["recharge"][t] = w[a > 0].sum()
        out["cost"][t] = w @ step_cost
        nxt = _deposit(grid, y - p.mean_consumption, w)
        mass = _smooth_mass(nxt, dx, float(belief.transition_variance(p, var)))
    return Propagation(**out, discount=p.discount, lost_mass=float(1.0 - mass.sum()))


@dataclass
class Bracket:
    """One Lagrangian solve: its price, exact count and cost, and the solution."""

    price: float
    critical: float
    cost: float
    solution: Solution = field(repr=False)

    def dual(self, budget: float) -> float:
        """The Lagrangian dual function at this price: min_pi J + lambda (C - k)."""
        return self.cost + self.price * (self.critical - budget)

    def summary(self) -> dict:
        return {"lambda": self.price, "expected_critical_events": self.critical, "value": self.cost,
                "thresholds": self.solution.thresholds()}


@dataclass
class BudgetResult:
    budget: float
    feasible: Bracket  # the cheapest deterministic policy found that meets the budget
    infeasible: Bracket | None  # the bracketing cheaper policy above the budget (None if lambda = 0 meets it)
    dual_bound: float  # max over the tried prices of the dual function
    solves: int
    tolerance: float

    @property
    def exact(self) -> bool:
        """The feasible deterministic policy spends the budget to within the tolerance (or lambda = 0 suffices)."""
        return self.infeasible is None

    @property
    def mixture_weight(self) -> float:
        """Probability of the infeasible table in the mixture that spends the budget exactly."""
        if self.exact:
            return 0.0
        lo, hi = self.feasible, self.infeasible
        return (self.budget - lo.critical) / (hi.critical - lo.critical)

    @property
    def mixture_cost(self) -> float:
        w = self.mixture_weight
        return self.feasible.cost if w == 0.0 else (1 - w) * self.feasible.cost + w * self.infeasible.cost

    def summary(self) -> dict:
        out = {
            "risk_budget": self.budget,
            "lambda": self.feasible.price,
            "expected_critical_events": self.feasible.critical,
            "value": self.feasible.cost,
            "dual_bound": self.dual_bound,
            "duality_gap": self.feasible.cost - self.dual_bound,
            "solves": self.solves,
            "deterministic_meets_budget_exactly": self.exact,
        }
        if not self.exact:
            out["bracket"] = {"feasible": self.feasible.summary(), "infeasible": self.infeasible.summary()}
            out["mixture"] = {
                "weight_infeasible": self.mixture_weight,
                "expected_critical_events": self.budget,
                "value": self.mixture_cost,
                "duality_gap": self.mixture_cost - self.dual_bound,
            }
        return out


def solve_budget(
    p: ModelParams,
    budget: float,
    solver_options: dict | None = None,
    *,
    policy_of: Callable[[Solution], object],
    max_solves: int = 20,
    tolerance: float = 1e-3,
    progress=None,
) -> BudgetResult:
    """The cheapest policy with E[critical events per mission] <= budget, by a search on lambda.

    `policy_of` turns a solution into the policy whose exact count is taken
    (`TablePolicy.from_solution`; passed in so that this module stays below the
    policies module, which offers the budget:K spec).

    The search solves the nominal table only (the count is a property of the
    nominal schedule); the returned brackets are then re-solved with the
    inflated-variance columns asked for. `solves` counts every backward
    induction, the re-solves included, and never exceeds `max_solves`.
    """
    if not (math.isfinite(budget) and budget >= 0):
        raise risk.ConfigError(f"risk budget: expected a number of critical events >= 0, got {budget!r}")
    opts = dict(solver_options or {})
    grid_opts = {k: opts[k] for k in ("dx", "x_min", "x_max") if k in opts}
    columns = int(opts.get("miss_levels", 6))
    search_opts = {**opts, "miss_levels": 0}
    reserve = 2 if columns > 0 else 0
    solves = 0

    def attempt(price: float) -> Bracket:
        nonlocal solves
        solves += 1
        sol = solve_exact(p, risk_price=price, **search_opts)
        prop = propagate(p, policy_of(sol), **grid_opts)
        b = Bracket(price, prop.expected_critical_events, prop.discounted_cost, sol)
        if progress:
            progress(f"lambda={price:.6g}: E critical events {b.critical:.5f}, cost {b.cost:.4f}")
        return b

    tried = [attempt(0.0)]
    lo: Bracket | None = None
    hi = tried[0]
    slack = tolerance * max(budget, 1e-12)
    if hi.critical > budget:
        lo, hi = hi, None
        price = 10.0
        while hi is None:
            if solves >= max_solves - reserve:
                raise risk.ConfigError(
                    f"risk budget {budget:g}: not met even at lambda={lo.price:g} "
                    f"({lo.critical:.4g} expected critical events); the budget may be below what any policy achieves")
            b = attempt(price)
            tried.append(b)
            if b.critical <= budget:
                hi = b
            else:
                lo, price = b, price * 10.0
        # geometric bisection between an infeasible and a feasible price
        while solves < max_solves - reserve and hi.critical < budget - slack:
            mid = math.sqrt(max(lo.price, 1e-3) * hi.price) if lo.price > 0 else hi.price / 10.0
            if not lo.price < mid < hi.price or hi.price / max(lo.price, 1e-300) < 1 + 1e-9:
                break
            b = attempt(mid)
            tried.append(b)
            if b.critical <= budget:
                hi = b
            else:
                lo = b
    dual = max(b.dual(budget) for b in tried)

    def final(b: Bracket | None) -> Bracket | None:
        nonlocal solves
        if b is None or columns == 0:
            return b
        solves += 1
        return Bracket(b.price, b.critical, b.cost, solve_exact(p, risk_price=b.price, **opts))

    feasible = final(hi)
    # the table file's constraint record (policies.constraint_of) names the budget it meets
    feasible.solution.info.update(risk_budget=float(budget), expected_critical_events=feasible.critical)
    # A bracket is only reported where the feasible policy leaves budget unspent.
    infeasible = None if lo is None or hi.critical >= budget - slack else final(lo)
    return BudgetResult(budget, feasible, infeasible, dual, solves, tolerance)
