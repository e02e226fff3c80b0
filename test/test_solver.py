import math

import numpy as np
import pytest

from drone_energy.evaluate import evaluate
from drone_energy.model import ModelParams, holding_cost
from drone_energy.policies import TablePolicy
from drone_energy.solver import gaussian_smooth, solve_discretized, solve_exact, solve_stationary


@pytest.fixture(scope="module")
def exact():
    return solve_exact(ModelParams(), dx=0.05, keep_arrays=True)


def test_value_converges_in_dx(exact):
    fine = solve_exact(ModelParams(), dx=0.02, miss_levels=0)
    assert abs(fine.value - exact.value) < 1e-3
    assert np.max(np.abs(fine.S[:, 0] - exact.S[:, 0])) < 0.05
    assert np.max(np.abs(fine.s[:, 0] - exact.s[:, 0])) < 0.05


def test_value_matches_monte_carlo(exact):
    p = exact.params
    ev = evaluate(p, TablePolicy.from_solution(exact), episodes=100_000, seed=123)
    assert abs(ev.mean - exact.value) < 3 * ev.stderr, (ev.mean, ev.stderr, exact.value)


def test_sS_structure_on_the_grid(exact):
    """At every t the grid decision charges exactly below s_t and always to S_t."""
    p = exact.params
    grid = exact.grid
    assert exact.structure_ok.all()
    for t in range(p.horizon):
        g = exact.costs_to_go[t]
        reach = grid <= 100
        gmin = g[reach].min()
        s, S = exact.s[t, 0], exact.S[t, 0]
        assert s < S <= 100
        # V_t from the grid: charging below s, not above
        below = (grid < s - 0.05) & reach
        above = (grid > s + 0.05) & reach
        assert np.all(g[below] > p.fixed_cost + gmin - 1e-9)
        # strictly above s (and below S) no charge helps: G(x) <= K + min_{y > x} G(y)
        suffix = np.minimum.accumulate(g[reach][::-1])[::-1]
        after = np.append(suffix[1:], np.inf)
        assert np.all(g[reach][above[reach]] <= p.fixed_cost + after[above[reach]] + 1e-9)
        assert abs(grid[reach][np.argmin(g[reach])] - S) <= 0.05


def test_sS_structure_other_parameters():
    p = ModelParams(fixed_cost=20.0, beta_h=0.05, sd_observation=4.0, horizon=20)
    sol = solve_exact(p, dx=0.1)
    assert sol.structure_ok.all()
    base = solve_exact(ModelParams(horizon=20), dx=0.1)
    # a larger fixed cost widens the (s, S) band early in the mission
    assert np.all((sol.S - sol.s)[:10, 0] > (base.S - base.s)[:10, 0] + 5)


def _normal_pdf(z, m, sd):
    return np.exp(-0.5 * ((z - m) / sd) ** 2) / (sd * math.sqrt(2 * math.pi))


def _brute_expected_h(p, means, sd, nodes=48):
    """E h(Z), Z ~ N(means, sd^2), by Gauss-Legendre on each smooth piece of h (it jumps at 0 and
    bends at x_safe), over +-12 sd: quadrature of `model.holding_cost`, not the solver's closed form."""
    x, w = np.polynomial.legendre.leggauss(nodes)
    out = np.zeros(means.size)
    for a, b in ((-np.inf, 0.0), (0.0, p.x_safe), (p.x_safe, np.inf)):
        lo, hi = np.maximum(means - 12 * sd, a), np.minimum(means + 12 * sd, b)
        half, mid = (hi - lo) / 2, (hi + lo) / 2
        z = mid[:, None] + half[:, None] * x[None, :]
        out += np.where(hi > lo, half * ((holding_cost(p, z) * _normal_pdf(z, means[:, None], sd)) @ w), 0.0)
    return out


def brute_force_dp(p: ModelParams, dx: float):
    """The belief MDP of docs/concepts/model.md solved by brute force, written here from the model's
    definition alone: the Kalman variances by their recursion, every state on a grid of step dx
    against every charge-to level on it (no (s, S) structure assumed), E V by dense quadrature.
    Returns E V_0 and the (s_t, S_t) read off the decisions (s_t to within one grid step)."""
    grid = np.arange(-40.0, 130.0 + dx / 2, dx)
    r, v, var = p.sd_observation**2, p.initial_sd**2, []
    for _ in range(p.horizon):
        v = v * r / (v + r)
        var.append(v)
        v += p.sd_consumption**2
    u = np.linspace(-8, 8, 321)
    wu = np.exp(-0.5 * u * u) / np.exp(-0.5 * u * u).sum()
    allowed = (grid[None, :] > grid[:, None]) & (grid[None, :] <= 100.0)  # charge to y > x, y <= 100
    V, s, S = np.zeros(grid.size), np.empty(p.horizon), np.empty(p.horizon)
    for t in range(p.horizon - 1, -1, -1):
        prior = var[t] + p.sd_consumption**2  # of x + a - D given the belief; the next mean moves by q
        q = prior**2 / (prior + r) if t + 1 < p.horizon else 0.0
        ev = np.interp((grid - p.mean_consumption)[:, None] + math.sqrt(q) * u[None, :], grid, V) @ wu
        after = _brute_expected_h(p, grid - p.mean_consumption, math.sqrt(prior)) + p.discount * ev
        charge = p.fixed_cost + p.unit_cost * (grid[None, :] - grid[:, None]) + after[None, :]
        best = np.where(allowed, charge, np.inf).min(axis=1)
        V = np.minimum(after, best)
        s[t] = grid[(best < after) & (grid > 0)].max() + dx  # the first state that keeps flying
        S[t] = grid[np.argmin(np.where(grid <= 100.0, after + p.unit_cost * grid, np.inf))]
    v0 = p.initial_sd**2
    m0_sd = math.sqrt((v0 / (v0 + r)) ** 2 * (v0 + r))  # xhat_0 = xbar0 + k0 (y_0 - xbar0)
    return float(np.interp(p.initial_mean + m0_sd * u, grid, V) @ wu), s, S


def test_default_thresholds_match_an_independent_brute_force_solver(exact):
    # Tolerances: the brute force's own grid error. Its E V_0 moves by 0.019 from dx 0.5 to 0.25 and by
    # 0.007 from 0.25 to 0.1 (88.0270, 88.0460, 88.0389 against the solver's 88.0387); its s_t is only
    # known to one grid step (the last charging state + dx), its S_t to the grid (measured max 0.12).
    dx = 0.25
    value, s, S = brute_force_dp(exact.params, dx)
    assert value == pytest.approx(exact.value, abs=0.02)
    assert np.max(np.abs(s - exact.s[:, 0])) <= dx
    assert np.max(np.abs(S - exact.S[:, 0])) <= dx
    # the figures the docs quote (docs/concepts/policy.md, results/paper_comparison.md)
    assert round(exact.value, 2) == 88.04 and (round(exact.s[0, 0]), round(exact.S[0, 0])) == (23, 36)


def test_inflated_variance_columns_are_more_conservative(exact):
    # a more uncertain belief must charge at a higher mean
    assert np.all(np.diff(exact.s[:-1], axis=1) > 0)
    assert np.all(np.diff(exact.var_levels, axis=1) > 0)


def test_discretization_approaches_exact(exact):
    gaps = [abs(solve_discretized(exact.params, d).value - exact.value) for d in (2.0, 1.0, 0.5)]
    assert gaps[-1] < 0.05
    assert gaps[-1] < gaps[0]
    coarse = solve_discretized(exact.params, 2.0)
    assert coarse.grid[0] == 2.0 and coarse.grid[-1] == 100.0 and coarse.structure_ok.all()


def test_stationary_matches_mid_horizon_of_long_mission():
    p = ModelParams()
    st = solve_stationary(p, dx=0.05)
    assert st.info["converged"]
    long = solve_exact(p.replace(horizon=200), dx=0.05, miss_levels=0)
    assert st.s[0, 0] == pytest.approx(long.s[50, 0], abs=0.02)
    assert st.S[0, 0] == pytest.approx(long.S[50, 0], abs=0.05)
    # value of the infinite horizon exceeds the 50-step value by the discounted tail
    assert st.value > solve_exact(p, miss_levels=0).value


def test_gaussian_smooth_is_exact_on_linear_and_quadratic():
    dx = 0.05
    x = np.arange(-10, 10 + dx / 2, dx)
    np.testing.assert_allclose(gaussian_smooth(3 * x + 1, dx, 1.3), 3 * x + 1, atol=1e-9)
    inner = slice(200, -200)
    np.testing.assert_allclose(gaussian_smooth(x**2, dx, 1.3)[inner], (x**2 + 1.3)[inner], rtol=1e-6)


def test_thresholds_list(exact):
    rows = exact.thresholds()
    assert len(rows) == exact.params.horizon and set(rows[0]) == {"t", "s", "S"}
    assert all(r["s"] is None or math.isfinite(r["s"]) for r in rows)
