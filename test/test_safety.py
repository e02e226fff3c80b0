"""The constrained DP, its exact risk and the mission-budget search (issue 11)."""

import json
import math

import numpy as np
import pytest
from scipy.stats import norm

from drone_energy import risk, safety
from drone_energy.cli import main
from drone_energy.evaluate import draw, simulate
from drone_energy.model import ModelParams
from drone_energy.policies import StaticPolicy, TablePolicy
from drone_energy.solver import solve_exact


def brute_force_constrained(p: ModelParams, eps: float, dx: float = 0.1, lo: float = -15.0):
    """An independent constrained DP: every (x, y) pair, cell transitions, quadrature step cost.

    Shares nothing with the solver but the parameters: the floor comes from
    scipy.stats.norm, E h(z) from a trapezoid rule on h, the belief transition from
    normal-CDF cells, the minimum over post-decision levels y by enumeration.
    V_t jumps at the floor z_min,t (a forced charge below it), so step t's cells
    are laid out with an edge on z_min,t: no cell straddles the jump.
    Returns E V_0 and, per step, (cell centres, charge?, post-decision level).
    """
    sd_d2, r = p.sd_consumption**2, p.sd_observation**2

    def h(z):
        return np.where(z >= p.x_safe, p.beta_h * z, np.where(z >= 0, p.beta_c * (p.x_safe - z) ** 2, p.failure_penalty))

    u = np.linspace(-10, 10, 4001)
    wq = np.exp(-0.5 * u * u)
    wq /= np.trapezoid(wq, u)
    var, v = [], p.initial_sd**2
    for _ in range(p.horizon):
        var.append(v * r / (v + r))
        v = var[-1] + sd_d2
    floors = [p.x_safe + p.mean_consumption + norm.ppf(1 - eps) * math.sqrt(vt + sd_d2) for vt in var]

    def cells(f):
        k = np.arange(math.floor((lo - f) / dx), math.ceil((100.0 - f) / dx))
        centres = f + dx * (k + 0.5)
        centres = centres[centres <= 100.0]
        edges = np.concatenate([[-np.inf], centres[:-1] + dx / 2, [np.inf]])
        return centres, edges

    V, next_edges = None, None
    decisions = []
    memo: dict = {}  # the variance schedule converges: later steps reuse L and the transition matrix
    for t in range(p.horizon - 1, -1, -1):
        tot = var[t] + sd_d2
        floor = floors[t]
        xs, edges = cells(floor if floor > lo else lo)
        n = xs.size
        ys = np.concatenate([xs, [floor]]) if lo < floor <= 100 else xs
        # keys rounded to 1e-7: closer steps differ by far less than the 1e-3 the check asks for
        key = (round(tot, 7), round(floor, 7), None if next_edges is None else round(float(next_edges[1]), 7))
        if key not in memo:
            L = np.trapezoid(h(ys[:, None] - p.mean_consumption + math.sqrt(tot) * u[None, :]) * wq, u, axis=1)
            trans = None
            if next_edges is not None:
                q = tot**2 / (tot + r)
                trans = np.diff(norm.cdf((next_edges[None, :] - (ys[:, None] - p.mean_consumption)) / math.sqrt(q)),
                                axis=1)
            memo[key] = (L, trans)
        L, trans = memo[key]
        G = L if V is None else L + p.discount * (trans @ V)  # without c y
        cost = np.where(ys[None, :] > xs[:, None], p.fixed_cost + p.unit_cost * (ys[None, :] - xs[:, None]), np.inf)
        cost[np.arange(n), np.arange(n)] = 0.0
        total = cost + np.where(ys >= floor, G, np.inf)[None, :]
        best = np.argmin(total, axis=1)
        V = total[np.arange(n), best]
        next_edges = edges
        decisions.append((xs, best != np.arange(n), ys[best]))
    decisions.reverse()
    v0 = (p.initial_sd**2 / (p.initial_sd**2 + r)) ** 2 * (p.initial_sd**2 + r)
    w0 = np.diff(norm.cdf(next_edges, p.initial_mean, math.sqrt(v0)))
    return float(w0 @ V), decisions


CASES = [
    (ModelParams(), 0.01),
    (ModelParams(fixed_cost=20.0, beta_h=0.05, sd_observation=4.0, horizon=20), 0.05),
    (ModelParams(sd_consumption=2.0, x_safe=30.0, mean_consumption=4.0, horizon=15), 1e-3),
]


@pytest.mark.parametrize(("p", "eps"), CASES)
def test_constrained_dp_agrees_with_brute_force(p, eps):
    sol = solve_exact(p, max_risk=eps, dx=0.05, miss_levels=0)
    assert sol.structure_ok.all()
    value, decisions = brute_force_constrained(p, eps)
    # as close as the unconstrained solver agrees with its own finer grids (test_solver: 1e-3)
    assert abs(value - sol.value) < 1e-3, (value, sol.value)
    unconstrained = solve_exact(p, dx=0.05, miss_levels=0)
    assert sol.value > unconstrained.value  # the constraint binds and costs
    for t, (xs, charge, target) in enumerate(decisions):
        s, S = sol.s[t, 0], sol.S[t, 0]
        clear = np.abs(xs - s) > 0.15
        np.testing.assert_array_equal(charge[clear], (xs < s)[clear], err_msg=f"t={t}")
        assert np.all(np.abs(target[charge & clear] - S) < 0.15), t


def test_thresholds_sit_on_or_above_the_floor():
    p = ModelParams()
    for eps in (0.2, 1e-4):
        sol = solve_exact(p, max_risk=eps)
        floors = risk.z_min(p, eps, sol.var_levels)
        assert np.all(sol.s >= floors - 1e-12) and np.all(sol.S >= floors - 1e-12)
        assert np.all(sol.S <= 100)


def test_tiny_and_loose_eps():
    p = ModelParams()
    base = solve_exact(p, miss_levels=0)
    loose = solve_exact(p, max_risk=1 - 1e-6, miss_levels=0)
    np.testing.assert_allclose(loose.s, base.s)
    assert loose.value == pytest.approx(base.value)
    tight = solve_exact(p, max_risk=1e-9, miss_levels=0)
    assert tight.structure_ok.all() and tight.value > solve_exact(p, max_risk=1e-4, miss_levels=0).value


def test_infeasible_eps_is_a_one_line_error(capsys, tmp_path):
    cfg = tmp_path / "c.yaml"
    cfg.write_text("model:\n  sd_consumption: 25.0\n")
    assert main(["solve", "--config", str(cfg), "--max-risk", "1e-3"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "eps=0.001 is infeasible at t=0" in err


@pytest.fixture(scope="module")
def constrained():
    p = ModelParams()
    return p, solve_exact(p, max_risk=0.01)


def test_exact_count_and_worst_step_risk_match_monte_carlo(constrained):
    p, sol = constrained
    table = TablePolicy.from_solution(sol)
    exact = safety.propagate(p, table)
    assert exact.discounted_cost == pytest.approx(sol.value, abs=5e-4)
    assert exact.lost_mass < 1e-9
    d = draw(p, 40_000, seed=11)
    costs, counters, traj = simulate(p, table, d, keep=True)
    crit = traj.post < p.x_safe
    n = crit.shape[0]
    per_mission = crit.sum(axis=1)
    se = per_mission.std(ddof=1) / math.sqrt(n)
    assert abs(per_mission.mean() - exact.expected_critical_events) < 4 * se + 1e-4
    step_rate = crit.mean(axis=0)
    step_se = np.sqrt(np.maximum(step_rate * (1 - step_rate), 1e-12) / n)
    assert np.all(step_rate <= 0.01 + 3 * step_se)  # worst step within eps
    assert abs(costs.mean() - sol.value) < 3 * costs.std(ddof=1) / math.sqrt(n)


def test_propagation_of_the_unconstrained_optimum_and_a_static_rule():
    p = ModelParams()
    sol = solve_exact(p, miss_levels=0)
    exact = safety.propagate(p, TablePolicy.from_solution(sol))
    assert exact.discounted_cost == pytest.approx(sol.value, abs=1e-3)
    d = draw(p, 20_000, seed=5)
    for pol in (TablePolicy.from_solution(sol), StaticPolicy(30, 80)):
        ex = safety.propagate(p, pol)
        _, c, _ = simulate(p, pol, d)
        crit = c["critical"]
        assert abs(crit.mean() - ex.expected_critical_events) < 4 * crit.std(ddof=1) / math.sqrt(crit.size) + 1e-3


def test_budget_search_meets_the_budget_within_20_solves():
    p = ModelParams()
    r = safety.solve_budget(p, 0.2, {"miss_levels": 2}, policy_of=TablePolicy.from_solution)
    assert r.solves <= 20
    assert r.feasible.critical <= 0.2
    assert r.feasible.price > 0
    s = r.summary()
    assert 0 <= s["duality_gap"] < 5e-3
    exact = safety.propagate(p, TablePolicy.from_solution(r.feasible.solution))
    assert exact.expected_critical_events == pytest.approx(r.feasible.critical, rel=1e-9)
    assert r.feasible.solution.s.shape[1] == 3
    # a looser budget costs less; one met by the unconstrained optimum needs no price
    loose = safety.solve_budget(p, 1.0, {"miss_levels": 0}, policy_of=TablePolicy.from_solution)
    assert loose.feasible.cost < r.feasible.cost
    free = safety.solve_budget(p, 5.0, {"miss_levels": 0}, policy_of=TablePolicy.from_solution)
    assert free.feasible.price == 0 and free.solves == 1 and free.exact


def test_budget_bracket_and_mixture_when_the_search_is_cut_short():
    p = ModelParams(horizon=20)
    r = safety.solve_budget(p, 0.05, {"miss_levels": 0}, policy_of=TablePolicy.from_solution, max_solves=4)
    assert r.solves <= 4 and not r.exact
    lo, hi = r.feasible, r.infeasible
    assert lo.critical < 0.05 < hi.critical and hi.cost < lo.cost
    w = r.mixture_weight
    assert (1 - w) * lo.critical + w * hi.critical == pytest.approx(0.05)
    assert hi.cost <= r.mixture_cost <= lo.cost
    assert r.summary()["mixture"]["duality_gap"] <= r.summary()["duality_gap"]


def test_table_files_with_and_without_a_constraint(tmp_path, constrained):
    p, sol = constrained
    TablePolicy.from_solution(sol).save(tmp_path / "safe.json")
    back = TablePolicy.load(tmp_path / "safe.json", expect=p)
    assert back.max_risk == 0.01 and back.constraint["kind"] == "per-step chance constraint"
    assert len(back.constraint["z_min"]) == p.horizon
    TablePolicy.from_solution(solve_exact(p, miss_levels=0)).save(tmp_path / "plain.json")
    plain = TablePolicy.load(tmp_path / "plain.json", expect=p)
    assert plain.constraint is None and plain.max_risk is None
    doc = json.loads((tmp_path / "safe.json").read_text())
    doc["constraint"]["max_risk"] = 3
    (tmp_path / "bad.json").write_text(json.dumps(doc))
    with pytest.raises(Exception, match="constraint must be null or a mapping"):
        TablePolicy.load(tmp_path / "bad.json")


def test_cli_solve_max_risk_and_budget_json(tmp_path, capsys):
    out = tmp_path / "t.json"
    assert main(["solve", "--max-risk", "0.05", "--dx", "0.1", "--json", "--out", str(out)]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["max_risk"] == 0.05 and doc["expected_critical_events"] < 0.2
    assert len(doc["thresholds"]) == 50 and doc["value"] > 88
    assert TablePolicy.load(out).max_risk == 0.05
    assert main(["solve", "--risk-budget", "0.3", "--dx", "0.1", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["risk_budget"]["solves"] <= 20 and doc["expected_critical_events"] <= 0.3
    assert doc["value"] == pytest.approx(doc["risk_budget"]["value"])


def test_evaluator_risk_figures_and_pairing(constrained):
    from drone_energy.evaluate import compare, evaluate

    p, sol = constrained
    d = draw(p, 5000, seed=3)
    a = evaluate(p, TablePolicy.from_solution(sol), draws=d)
    b = evaluate(p, StaticPolicy(22, 36), draws=d)
    ra = a.risk()
    assert ra["critical_per_mission"] * a.episodes == pytest.approx(a.critical_events)
    assert ra["critical_per_step"] == pytest.approx(ra["critical_per_mission"] / p.horizon)
    assert ra["p_mission_failure"] == a.episodes_with_failure / a.episodes
    assert ra["worst_step_risk"] <= 0.01 + 3 * max(ra["worst_step_risk_se"], math.sqrt(0.01 * 0.99 / a.episodes))
    rb = b.risk()
    assert rb["p_mission_critical"] > 0.5 and rb["worst_step_risk"] > 0.1
    pair = compare(a, b)
    assert pair.risk["critical_per_mission"] == pytest.approx(ra["critical_per_mission"] - rb["critical_per_mission"])
    assert pair.risk["p_mission_critical_se"] > 0


def test_cli_evaluate_reports_risk_and_pairs_it(capsys):
    assert main(["evaluate", "--policy", "risk:0.05", "--against", "failsafe:30", "--episodes", "400", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["policy"] == "risk:0.05"
    for key in ("critical_per_mission_se", "p_mission_critical", "p_step_failure", "worst_step_risk"):
        assert key in doc["risk"] and key in doc["against"]["risk"]
    assert "critical_per_mission_se" in doc["difference"]["risk"]
    assert main(["evaluate", "--policy", "risk:0", "--episodes", "10"]) == 2
    assert "risk:EPS" in capsys.readouterr().err


def test_experiment_safety_quick(tmp_path, capsys):
    assert main(["experiment", "safety", "--quick", "--out", str(tmp_path)]) == 0
    md = (tmp_path / "safety_frontier.md").read_text()
    assert (tmp_path / "safety_frontier.png").stat().st_size > 10_000
    rows = list(__import__("csv").DictReader((tmp_path / "safety_frontier.csv").open()))
    fams = {r["family"] for r in rows}
    assert {"max-risk", "lambda", "budget", "baseline", "failsafe", "static", "ddpg"} <= fams
    by = {r["policy"]: r for r in rows}
    # the risk falls and the cost rises along the eps curve
    assert float(by["max-risk 0.2"]["critical_per_mission"]) > float(by["max-risk 0.0001"]["critical_per_mission"])
    assert float(by["max-risk 0.2"]["cost"]) < float(by["max-risk 0.0001"]["cost"])
    assert "**failsafe:20**" in md and "**failsafe:50**" in md and "not dominated" in md
    assert "within eps (3 SE) for every max-risk table:\n  yes" in md


def test_shipped_onboard_table_is_the_constrained_optimum_of_the_defaults():
    from drone_energy.config import share_dir

    p = ModelParams()
    shipped = TablePolicy.load(share_dir() / "config" / "policies" / "dp-risk-0.001.json", expect=p)
    assert shipped.max_risk == 0.001
    fresh = solve_exact(p, max_risk=0.001)
    np.testing.assert_allclose(shipped.s, fresh.s, atol=1e-9)
    np.testing.assert_allclose(shipped.S, fresh.S, atol=1e-9)


def test_shipped_safe_actor_meets_its_budget_near_the_budget_dp():
    """config/policies/ddpg-safe-mean_time (primal-dual DDPG, budget 0.1) on 20,000 paired missions."""
    from drone_energy.evaluate import compare, evaluate
    from drone_energy.policies import policy_from_spec

    p = ModelParams()
    actor = policy_from_spec("actor:config/policies/ddpg-safe-mean_time", p)
    d = draw(p, 20_000, seed=77)
    a = evaluate(p, actor, draws=d)
    dp = evaluate(p, policy_from_spec("budget:0.1", p), draws=d)
    r = a.risk()
    assert r["critical_per_mission"] <= 0.1 + 3 * r["critical_per_mission_se"]
    gap = compare(a, dp)
    assert 0 < gap.diff_mean < 0.02 * dp.mean  # measured: +0.91 (1%) at 0.086 events against the DP's 0.099
