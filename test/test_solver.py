import math

import numpy as np
import pytest

from drone_energy.evaluate import evaluate
from drone_energy.model import ModelParams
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


def test_default_thresholds_near_independent_solver(exact):
    assert exact.value == pytest.approx(88.04, abs=0.01)
    assert exact.s[0, 0] == pytest.approx(23, abs=1)
    assert exact.S[0, 0] == pytest.approx(36, abs=1)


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
