"""Dynamic programming for the belief MDP of docs/concepts/policy.md.

* `solve_exact`: backward induction on a fine grid of the belief mean, with the
  closed-form expected step cost and the Gaussian belief transition. Bounds:
  the grid covers [x_min, x_max] (default [-30, 130]); the value function is
  extended linearly beyond both ends, which is exact below s_t (slope -c, the
  drone charges) and a close approximation above (no charge, h linear).
  Besides the nominal variance schedule it tabulates (s, S) for inflated
  variances sigma_t^2 + j sigma_D^2 (j = 1..miss_levels), by one-step lookahead
  on the nominal continuation value, for predict-only steps.
  Two safety options (docs/guide/safety.md; `risk`): `max_risk=eps` imposes the
  per-step chance constraint as a floor y >= z_min,t on the post-decision mean
  inside the backward induction (the constrained optimum: no-charge is allowed
  only at x >= z_min,t, a charge goes to the best y in [max(x, z_min,t), 100]);
  `risk_price=lam` adds lam * P(critical) per step, undiscounted, to the step
  cost (the Lagrangian of the mission risk budget, searched in `safety`).
  `way_home` (a `way_home.WayHome`: the energy R(d_t) to get home at every
  step of a planned mission, docs/concepts/way_home.md) makes the per-step data
  time-varying: the cost and the floor are on the margin x + a - D - R(d_{t+1}),
  a charge pays 2c R(d_t) more (it buys the legs home and back), reaches at
  most 100 - R(d_t) and carries the legs' spread 2 var_R(d_t) (its own G and
  floor). Without it (or with R = 0)
  every array is the paper's, bit for bit.
* `solve_stationary`: the infinite-horizon discounted problem at the
  stationary variance, by value iteration (one (s, S) pair).
* `solve_discretized`: the paper's Approach 4, grid {D, 2D, ..., 100} with
  normal-CDF cell transitions, solved by backward induction over T steps.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from scipy.special import ndtr

from drone_energy import belief, risk
from drone_energy.model import FULL, ModelParams, expected_holding_cost
from drone_energy.way_home import WayHome


@dataclass
class Solution:
    """A solved (s_t, S_t) table and what it took to get it."""

    params: ModelParams
    method: str
    s: np.ndarray  # (T, J): reorder threshold; -inf where no charge is ever optimal
    S: np.ndarray  # (T, J): order-up-to level
    var_levels: np.ndarray  # (T, J): belief variance each column is for; column 0 nominal
    sigma2: np.ndarray  # (T,) nominal belief variances
    value: float  # E V_0 over the law of xhat_0 (model value of the method)
    solve_seconds: float
    structure_ok: np.ndarray  # (T,) the grid decision is an (s, S) rule at step t
    grid: np.ndarray | None = None
    values: np.ndarray | None = field(default=None, repr=False)  # (T+1, n) V_t on grid
    costs_to_go: np.ndarray | None = field(default=None, repr=False)  # (T, n) G_t on grid
    info: dict = field(default_factory=dict)

    def thresholds(self) -> list[dict]:
        """Nominal (s_t, S_t) as a list of {"t", "s", "S"} (s None: never charge)."""
        return [
            {"t": t, "s": _finite_or_none(self.s[t, 0]), "S": float(self.S[t, 0])}
            for t in range(self.s.shape[0])
        ]


def _finite_or_none(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


def make_grid(x_min: float, x_max: float, dx: float) -> np.ndarray:
    if not dx > 0:
        raise ValueError(f"grid step must be > 0, got {dx}")
    if not x_min < FULL < x_max:
        raise ValueError(f"the grid [{x_min}, {x_max}] must contain {FULL} strictly inside")
    n = int(round((x_max - x_min) / dx)) + 1
    grid = x_min + dx * np.arange(n)
    # Put 100 exactly on the grid when dx divides it, so that "charge to full" is representable.
    i100 = int(round((FULL - x_min) / dx))
    if abs(grid[i100] - FULL) < 1e-9 * max(1.0, dx):
        grid[i100] = FULL
    return grid


def _extend_linear(f: np.ndarray, pad: int) -> np.ndarray:
    """Pad f on both sides by linear extrapolation of its end slopes."""
    if pad <= 0:
        return f
    k = np.arange(1, pad + 1)
    left = f[0] - (f[1] - f[0]) * k[::-1]
    right = f[-1] + (f[-1] - f[-2]) * k
    return np.concatenate([left, f, right])


def _interp_linear(xq: np.ndarray, x: np.ndarray, f: np.ndarray) -> np.ndarray:
    """np.interp with linear extrapolation beyond both ends (uniform grid x)."""
    out = np.interp(xq, x, f)
    lo, hi = xq < x[0], xq > x[-1]
    if lo.any():
        out[lo] = f[0] + (f[1] - f[0]) / (x[1] - x[0]) * (xq[lo] - x[0])
    if hi.any():
        out[hi] = f[-1] + (f[-1] - f[-2]) / (x[-1] - x[-2]) * (xq[hi] - x[-1])
    return out


def gaussian_smooth(f: np.ndarray, dx: float, var: float) -> np.ndarray:
    """E f(x + w), w ~ N(0, var), on a uniform grid, with linear extension at the ends."""
    if var <= 0:
        return f.copy()
    sd = math.sqrt(var)
    half = max(1, int(math.ceil(7.0 * sd / dx)))
    offsets = dx * np.arange(-half, half + 1)
    kernel = np.exp(-0.5 * (offsets / sd) ** 2)
    kernel /= kernel.sum()
    return np.convolve(_extend_linear(f, half), kernel, mode="valid")


@dataclass
class _Decision:
    value: np.ndarray  # V on the grid
    s: float
    S: float
    structure_ok: bool
    # With a floor f: V(x) = level - c x exactly for x < f (a forced charge to the best feasible
    # level) and V jumps by `jump` <= 0 at f; `expected_next` integrates that jump exactly.
    floor: float = -math.inf
    level: float = math.nan
    jump: float = 0.0


def _decide(p: ModelParams, grid: np.ndarray, g: np.ndarray, i100: int, floor: float = -math.inf,
            fixed_cost: float | None = None, cap: float = FULL, g_charge: np.ndarray | None = None,
            floor_charge: float | None = None) -> _Decision:
    """V(x) = -c x + min(G(x), K + min_{x < y <= grid[i100]} G(y)) and the (s, S) it implies.

    With a floor (z_min of the chance constraint) every post-decision level y must
    be >= floor: no-charge is ruled out below it and a charge goes to the best y
    in [max(x, floor), 100]. The floor itself is a candidate (G interpolated
    there), else it would be met only to within one grid step.
    The way home: `fixed_cost` (default K) is K + 2c R(d_t), `i100` the last grid
    point at or below `cap` = 100 - R(d_t). A charge still ends above x (it buys its
    legs and more): a landing only to burn energy is ruled out (docs/concepts/way_home.md).
    A charge's legs add their spread: `g_charge` is G of a charged step and
    `floor_charge` (>= floor) its floor; by default those of no charge.
    """
    n = grid.size
    fixed = p.fixed_cost if fixed_cost is None else fixed_cost
    gc = g if g_charge is None else g_charge
    fc = floor if floor_charge is None else floor_charge
    constrained = floor > -math.inf
    if constrained:
        g_floor = float(np.interp(floor, grid, g))  # no charge, just above its floor: V's jump there
        gc_floor = g_floor if g_charge is None and fc == floor else float(np.interp(fc, grid, gc))
        masked = np.where(grid >= floor, g, np.inf)
        masked_c = masked if g_charge is None and fc == floor else np.where(grid >= fc, gc, np.inf)
    else:
        masked = g
        masked_c = gc
    reachable = masked_c[: i100 + 1]
    # best_after[i] = min_{i < j <= i100} G[j]
    suffix = np.minimum.accumulate(reachable[::-1])[::-1]
    best_after = np.full(n, np.inf)
    best_after[:i100] = suffix[1:]
    j_star = int(np.argmin(reachable))
    g_min = float(reachable[j_star])
    if constrained:
        below = grid < fc
        best_after[below] = np.minimum(best_after[below], gc_floor)
        if gc_floor <= g_min:
            S, g_min = fc, gc_floor
        else:
            # refine on the unmasked G, then keep S feasible
            S = max(fc, min(_refine_min(grid, gc[: i100 + 1], j_star), cap))
    else:
        S = min(_refine_min(grid, reachable, j_star), cap)  # the refinement may not pass the cap (no-op at 100)
    charge = fixed + best_after < masked
    value = -p.unit_cost * grid + np.minimum(masked, fixed + best_after)
    # (s, S) structure on [x_min, 100]: charging exactly on a prefix of the grid.
    c = charge[: i100 + 1]
    n_charge = int(c.sum())
    structure_ok = bool(c[:n_charge].all()) if n_charge else True
    if n_charge == 0:
        s = -math.inf
    else:
        last = int(np.flatnonzero(c)[-1])
        structure_ok = structure_ok and grid[last] < S
        if constrained and grid[last] < floor:
            s = floor  # only the constraint forces charges: s is the floor itself
        elif last + 1 <= i100:
            # crossing of G(x) = K + min G between grid[last] and grid[last + 1]
            f0 = masked[last] - (fixed + g_min)
            f1 = masked[last + 1] - (fixed + g_min)
            frac = f0 / (f0 - f1) if f0 != f1 else 0.5
            s = float(grid[last] + np.clip(frac, 0.0, 1.0) * (grid[last + 1] - grid[last]))
        else:
            s = FULL
    if not constrained:
        return _Decision(value, s, S, structure_ok)
    level = fixed + g_min
    return _Decision(value, max(s, floor), S, structure_ok, floor, level, min(g_floor - level, 0.0))


def expected_next(grid: np.ndarray, dx: float, d: _Decision, unit_cost: float, var: float) -> np.ndarray:
    """E V(x + w), w ~ N(0, var), on the grid, for the V of a decision.

    Without a floor V is continuous: a Gaussian smoothing. With one, V = line +
    jump 1{x >= f} + R with R continuous (0 below f): the line's expectation is
    itself, the jump's is jump * Phi((x - f)/sd) in closed form and only R is
    smoothed on the grid -- smoothing the jump there would cost O(dx).
    """
    if not d.floor > -math.inf or var <= 0:
        return gaussian_smooth(d.value, dx, var)
    line = d.level - unit_cost * grid
    rest = np.where(grid >= d.floor, d.value - line - d.jump, 0.0)
    return line + d.jump * ndtr((grid - d.floor) / math.sqrt(var)) + gaussian_smooth(rest, dx, var)


def _refine_min(grid: np.ndarray, g: np.ndarray, j: int) -> float:
    """Parabolic refinement of a grid argmin, kept within its neighbours and <= 100."""
    if 0 < j < g.size - 1:
        denom = g[j - 1] - 2 * g[j] + g[j + 1]
        if denom > 0:
            shift = 0.5 * (g[j - 1] - g[j + 1]) / denom
            return float(min(FULL, grid[j] + np.clip(shift, -0.5, 0.5) * (grid[1] - grid[0])))
    return float(grid[j])


def _cost_to_go(
    p: ModelParams,
    grid: np.ndarray,
    var: float,
    w_next: np.ndarray,
    cache: dict | None = None,
    price: float = 0.0,
    ret_mean: float = 0.0,
    ret_var: float = 0.0,
) -> np.ndarray:
    """G(y) = c y + L(y) + alpha E V_{t+1}(y - Dbar + w); w_next = E V_{t+1}(. + w) on the grid.

    `price` > 0 adds price * P(critical | y) to L (the Lagrangian's risk term).
    `cache` maps a belief variance to c y + L(y): the variance schedule reaches its
    fixed point within a few steps, so most steps reuse the same array.
    With the way home L is E h of the margin y - D - R, R ~ N(ret_mean, ret_var) the
    energy to get home from where the step ends (0, 0: the paper's L).
    """
    key = (var, ret_mean, ret_var)
    immediate = cache.get(key) if cache is not None else None
    if immediate is None:
        immediate = p.unit_cost * grid + expected_holding_cost(
            p, grid - p.mean_consumption - ret_mean, var + p.sd_consumption**2 + ret_var)
        if cache is not None:
            cache[key] = immediate
    if price:
        crit = cache.get(("critical", key)) if cache is not None else None
        if crit is None:
            crit = risk.below_probability(p, p.x_safe + ret_mean, grid, var + ret_var, 0.0)
            if cache is not None:
                cache[("critical", key)] = crit
        immediate = immediate + price * crit
    return immediate + p.discount * _interp_linear(grid - p.mean_consumption, grid, w_next)


def expected_initial_value(p: ModelParams, grid: np.ndarray, v0: np.ndarray) -> float:
    """E V_0(xhat_0), xhat_0 ~ N(xbar0, k0^2 (sx0^2 + se^2)), by quadrature on a fine grid."""
    m, var = belief.initial_mean_law(p)
    if var <= 0:
        return float(_interp_linear(np.array([m]), grid, v0)[0])
    sd = math.sqrt(var)
    # Gauss-Hermite on the piecewise-smooth V_0 is poor at the kink s_0: use a dense rule.
    xs = m + sd * np.linspace(-9.0, 9.0, 36001)
    w = np.exp(-0.5 * ((xs - m) / sd) ** 2)
    return float(np.sum(w * _interp_linear(xs, grid, v0)) / np.sum(w))


def solve_exact(
    p: ModelParams,
    dx: float = 0.05,
    x_min: float = -30.0,
    x_max: float = 130.0,
    miss_levels: int = 6,
    keep_arrays: bool = False,
    max_risk: float | None = None,
    risk_price: float = 0.0,
    way_home: WayHome | None = None,
    unmet: str = "raise",
) -> Solution:
    """Backward induction on the belief mean (docs/concepts/policy.md).

    `max_risk` (eps): the per-step chance constraint on every column (raises
    risk.InfeasibleRisk where z_min > 100). `risk_price` (lambda >= 0): price per
    expected critical event, counted undiscounted, so step t's G carries
    lambda * alpha^-t * P(critical) (V_t is in step-t units). `way_home`: the
    planned mission's energy to get home per step (p.horizon + 1 entries), see the
    module docstring; z_min then raises where it lies above 100 - R(d_t).
    `unmet="cap"` instead meets eps where it can: where z_min,t lies above the cap the
    floor becomes the cap (below it a charge to the cap, the safest action, is forced),
    and info["unmet_steps"] lists those steps (column 0).
    """
    if unmet not in ("raise", "cap"):
        raise ValueError(f"unmet must be 'raise' or 'cap', got {unmet!r}")
    start = time.perf_counter()
    if not (math.isfinite(risk_price) and risk_price >= 0):
        raise ValueError(f"risk_price must be a finite number >= 0, got {risk_price}")
    grid = make_grid(x_min, x_max, dx)
    i100 = int(np.searchsorted(grid, FULL + 1e-9) - 1)
    T = p.horizon
    sigma2 = belief.nominal_variances(p)
    J = 1 + max(0, int(miss_levels))
    s = np.empty((T, J))
    S = np.empty((T, J))
    var_levels = sigma2[:, None] + p.sd_consumption**2 * np.arange(J)[None, :]
    # Per-step data of the way home; all zeros (and i100, K) for the paper's model.
    if way_home is not None and way_home.steps != T:
        raise ValueError(f"way_home covers {way_home.steps} steps, the model's horizon is {T}")
    ret_mean = way_home.ret_mean if way_home is not None else np.zeros(T + 1)
    ret_var = way_home.ret_var if way_home is not None else np.zeros(T + 1)
    caps = FULL - ret_mean[:T]
    i_caps = np.searchsorted(grid, caps + 1e-9) - 1 if way_home is not None else np.full(T, i100)
    fixed = p.fixed_cost + 2.0 * p.unit_cost * ret_mean[:T]
    legs_var = 2.0 * ret_var[:T]  # a charge's legs home and back: their spread joins the step's
    if max_risk is not None:
        ret = {"ret_mean": ret_mean[1:, None], "ret_var": ret_var[1:, None]}
        # the charge's floor is the higher one: it is the one a charge must reach (and the one that can be unmet)
        floors_c = risk.z_min(p, max_risk, var_levels + legs_var[:, None], **ret,
                              cap=caps[:, None] if unmet == "raise" else math.inf)
        floors = risk.z_min(p, max_risk, var_levels, **ret, cap=math.inf) if legs_var.any() else floors_c
    else:
        floors = floors_c = np.full((T, J), -math.inf)
    unmet_steps = [int(t) for t in np.flatnonzero(floors_c[:, 0] > caps)]
    # a no-op unless unmet="cap" (z_min raised otherwise); where unmet, no charge is allowed above the cap
    floors, floors_c = np.minimum(floors, caps[:, None]), np.minimum(floors_c, caps[:, None])
    ok = np.empty(T, dtype=bool)
    values = np.empty((T + 1, grid.size)) if keep_arrays else None
    gs = np.empty((T, grid.size)) if keep_arrays else None
    nxt: _Decision | None = None  # the nominal decision of step t + 1 (V_{t+1} and its floor)
    immediate: dict = {}
    if keep_arrays:
        values[T] = 0.0
    for t in range(T - 1, -1, -1):
        for j in range(J):
            var = float(var_levels[t, j])
            q = float(belief.transition_variance(p, var))
            w_next = expected_next(grid, dx, nxt, p.unit_cost, q) if nxt is not None else np.zeros(grid.size)
            price = risk_price * p.discount ** (-t) if risk_price else 0.0
            ret = (float(ret_mean[t + 1]), float(ret_var[t + 1]))
            g = _cost_to_go(p, grid, var, w_next, immediate, price, *ret)
            g_c = None
            if legs_var[t] > 0:
                # a charged step: the next belief mean spreads more, the margin too (V_{t+1} stays nominal)
                var_c = var + float(legs_var[t])
                q_c = float(belief.transition_variance(p, var_c))
                w_c = expected_next(grid, dx, nxt, p.unit_cost, q_c) if nxt is not None else np.zeros(grid.size)
                g_c = _cost_to_go(p, grid, var_c, w_c, immediate, price, *ret)
            d = _decide(p, grid, g, int(i_caps[t]), float(floors[t, j]), float(fixed[t]), float(caps[t]), g_c,
                        float(floors_c[t, j]))
            s[t, j], S[t, j] = d.s, d.S
            if j == 0:
                ok[t] = d.structure_ok
                nominal = d
                if keep_arrays:
                    gs[t] = g
        nxt = nominal
        if keep_arrays:
            values[t] = nominal.value
    if nominal.floor > -math.inf:
        m0, v0 = belief.initial_mean_law(p)
        value = float(np.interp(m0, grid, expected_next(grid, dx, nominal, p.unit_cost, v0)))
    else:
        value = expected_initial_value(p, grid, nominal.value)
    info: dict = {"dx": dx, "x_min": x_min, "x_max": x_max}
    method = f"exact dx={dx:g}"
    if max_risk is not None:
        info["max_risk"] = float(max_risk)
        info["z_min"] = floors
        method += f" max_risk={max_risk:g}"
        if legs_var.any():
            info["z_min_charge"] = floors_c
        if unmet_steps:
            info["unmet_steps"] = unmet_steps
    if risk_price:
        info["risk_price"] = float(risk_price)
        method += f" risk_price={risk_price:g}"
    if way_home is not None:
        info["way_home"] = way_home
        method += " way-home"
    return Solution(
        params=p,
        method=method,
        s=s,
        S=S,
        var_levels=var_levels,
        sigma2=sigma2,
        value=value,
        solve_seconds=time.perf_counter() - start,
        structure_ok=ok,
        grid=grid if keep_arrays else None,
        values=values,
        costs_to_go=gs,
        info=info,
    )


def solve_stationary(
    p: ModelParams,
    dx: float = 0.05,
    x_min: float = -30.0,
    x_max: float = 130.0,
    tol: float = 1e-9,
    max_iter: int = 20000,
) -> Solution:
    """Infinite-horizon discounted (s, S) at the stationary belief variance.

    For missions longer than T: value iteration on V = min(...) with the
    stationary sigma^2 (the filter reaches it within a few steps). The table
    has one row per step of p.horizon, all equal, so it plugs into the same
    policy class; a policy built from it clamps t to the last row.
    """
    start = time.perf_counter()
    grid = make_grid(x_min, x_max, dx)
    i100 = int(np.searchsorted(grid, FULL + 1e-9) - 1)
    var = belief.stationary_variance(p)
    q = float(belief.transition_variance(p, var))
    v = np.zeros(grid.size)
    immediate: dict[float, np.ndarray] = {}
    iterations = 0
    converged = False
    # Convergence of the sup-norm change is geometric with ratio alpha.
    while iterations < max_iter and not converged:
        iterations += 1
        g = _cost_to_go(p, grid, var, gaussian_smooth(v, dx, q), immediate)
        d = _decide(p, grid, g, i100)
        delta = float(np.max(np.abs(d.value - v)))
        v = d.value
        converged = delta < tol * max(1.0, float(np.max(np.abs(v))))
    T = p.horizon
    value = expected_initial_value(p, grid, v)
    return Solution(
        params=p,
        method=f"stationary dx={dx:g}",
        s=np.full((T, 1), d.s),
        S=np.full((T, 1), d.S),
        var_levels=np.full((T, 1), var),
        sigma2=np.full(T, var),
        value=value,
        solve_seconds=time.perf_counter() - start,
        structure_ok=np.full(T, d.structure_ok),
        grid=grid,
        values=v[None, :],
        info={"dx": dx, "iterations": iterations, "stationary_variance": var, "converged": converged},
    )


def solve_discretized(p: ModelParams, cell: float = 0.5) -> Solution:
    """The paper's Approach 4: belief means on {D, 2D, ..., 100}, normal-CDF transitions.

    A state is a grid level; charging moves to a higher grid level; the next
    belief mean y - Dbar + w falls in a cell [x_k - D/2, x_k + D/2) (the end
    cells absorb the tails). The step cost is the same closed form as the
    exact solver. The policy for a continuous belief mean is that of the
    nearest level, i.e. s_t is the midpoint between the last charging level
    and the next one.
    """
    if not cell > 0 or cell > FULL / 2:
        raise ValueError(f"cell size D must lie in (0, 50], got {cell}")
    start = time.perf_counter()
    n = int(math.floor(FULL / cell + 1e-9))
    levels = cell * np.arange(1, n + 1)
    edges = np.concatenate([[-np.inf], levels[:-1] + cell / 2, [np.inf]])
    T = p.horizon
    sigma2 = belief.nominal_variances(p)
    s = np.empty((T, 1))
    S = np.empty((T, 1))
    ok = np.empty(T, dtype=bool)
    v_next = np.zeros(n)
    upper = np.triu(np.ones((n, n), dtype=bool), k=1)  # j > i
    for t in range(T - 1, -1, -1):
        var = float(sigma2[t])
        q = float(belief.transition_variance(p, var))
        mean_next = levels - p.mean_consumption
        cdf = ndtr((edges[None, :] - mean_next[:, None]) / math.sqrt(q))
        trans = np.diff(cdf, axis=1)  # (n from, n to)
        step = expected_holding_cost(p, mean_next, var + p.sd_consumption**2)
        cont = trans @ v_next if t < T - 1 else np.zeros(n)
        g = p.unit_cost * levels + step + p.discount * cont
        best_after = np.where(upper, g[None, :], np.inf).min(axis=1)
        charge = p.fixed_cost + best_after < g
        v_next = -p.unit_cost * levels + np.minimum(g, p.fixed_cost + best_after)
        j_star = int(np.argmin(g))
        S[t, 0] = levels[j_star]
        n_charge = int(charge.sum())
        ok[t] = bool(charge[:n_charge].all()) if n_charge else True
        if n_charge == 0:
            s[t, 0] = -math.inf
        else:
            last = int(np.flatnonzero(charge)[-1])
            ok[t] = ok[t] and levels[last] < S[t, 0]
            s[t, 0] = levels[last] + cell / 2 if last + 1 < n else FULL
    m0, var0 = belief.initial_mean_law(p)
    p0 = np.diff(ndtr((edges - m0) / math.sqrt(max(var0, 1e-300))))
    return Solution(
        params=p,
        method=f"discretized D={cell:g}",
        s=s,
        S=S,
        var_levels=sigma2[:, None].copy(),
        sigma2=sigma2,
        value=float(p0 @ v_next),
        solve_seconds=time.perf_counter() - start,
        structure_ok=ok,
        grid=levels,
        info={"cell": cell, "levels": n},
    )
