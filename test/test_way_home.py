"""The way home on a planned mission (issue 25): model, exact DP, brute-force check, files, rules, evaluator."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest
from scipy.special import ndtr, ndtri

from drone_energy import belief, mission_plan, risk, way_home_eval
from drone_energy.model import ModelParams, expected_holding_cost
from drone_energy.policies import TablePolicy
from drone_energy.solver import solve_exact
from drone_energy.way_home import Vehicle, WayHome
from drone_energy.way_home_rules import ReturnRule, WayHomeTable

P = ModelParams()
V = Vehicle()
SHAPES = {
    "out-and-back": mission_plan.out_and_back(500.0, 3),
    "square patrol": mission_plan.square_patrol(),
    "far leg late": mission_plan.far_leg_late(),
}


def mission(name: str, p: ModelParams = P) -> WayHome:
    return WayHome.from_distances(p, SHAPES[name].distances(V, p.horizon), V)


def brute_force(p: ModelParams, wh: WayHome, eps: float | None, h: float = 0.1, lo: float = -30.0) -> float:
    """E V_0 by enumeration over (level, step): belief means on a grid of step h, every charge to every grid
    level tried, next-step means by normal-CDF cells (end cells absorb the tails). Written from the model
    (docs/concepts/way_home.md), not from the solver: no floor or cap interpolation, no (s, S) structure.
    A charged step adds the legs' variance 2 var_R(d_t) to the margin and to the next mean's spread."""
    x = lo + h * np.arange(int(round((100.0 - lo) / h)) + 1)
    edges = np.concatenate([[-np.inf], x[:-1] + h / 2, [np.inf]])
    T = p.horizon
    sig2 = belief.nominal_variances(p)
    v = np.zeros(x.size)
    cells: dict[float, np.ndarray] = {}  # the variance schedule settles: one cell matrix per distinct q

    def after(t: int, extra: float) -> tuple[np.ndarray, np.ndarray]:
        """(cost after the decision at post-decision mean x, allowed by the constraint) with `extra` variance."""
        r_next, rv_next = wh.ret_mean[t + 1], wh.ret_var[t + 1]
        step_var = sig2[t] + p.sd_consumption**2 + extra
        q = step_var**2 / (step_var + p.sd_observation**2)
        if q not in cells:
            cells[q] = np.diff(ndtr((edges[None, :] - (x - p.mean_consumption)[:, None]) / math.sqrt(q)), axis=1)
        cost = expected_holding_cost(p, x - p.mean_consumption - r_next, step_var + rv_next) + p.discount * (cells[q] @ v)
        ok = np.ones(x.size, dtype=bool)
        if eps is not None:
            ok = x >= p.x_safe + p.mean_consumption + r_next - ndtri(eps) * math.sqrt(step_var + rv_next)
        return cost, ok

    for t in range(T - 1, -1, -1):
        r_now = wh.ret_mean[t]
        stay, ok = after(t, 0.0)
        stay = np.where(ok, stay, np.inf)
        cost_c, ok_c = after(t, 2 * wh.ret_var[t])
        # charge from x_i to y_j > x_i, y_j <= 100 - R(d_t): K + c (y_j - x_i + 2 R(d_t)) + cost_c(y_j)
        target = np.where(ok_c & (x <= 100.0 - r_now + 1e-9), p.unit_cost * x + cost_c, np.inf)
        # min over j > i of target[j], every pair (as a running minimum from the top: the same enumeration)
        best = np.append(np.minimum.accumulate(target[::-1])[::-1][1:], np.inf)
        charge = p.fixed_cost + 2 * p.unit_cost * r_now - p.unit_cost * x + best
        v = np.minimum(stay, charge)
    m0, var0 = belief.initial_mean_law(p)
    w = np.diff(ndtr((edges - m0) / math.sqrt(var0)))
    return float(w @ v)


@pytest.mark.parametrize("name", list(SHAPES))
@pytest.mark.parametrize("eps", [None, 1e-3])
def test_exact_mission_dp_agrees_with_brute_force(name, eps):
    wh = mission(name)
    exact = solve_exact(P, miss_levels=0, max_risk=eps, way_home=wh).value
    brute = brute_force(P, wh, eps)
    assert exact == pytest.approx(brute, rel=1e-3), (name, eps, exact, brute)


@pytest.mark.parametrize("eps", [None, 1e-3])
def test_at_home_is_the_papers_table_bit_for_bit(eps):
    """d = 0 with no descent: R = 0, and the generalised solver gives today's table exactly."""
    a = solve_exact(P, max_risk=eps)
    b = solve_exact(P, max_risk=eps, way_home=WayHome.at_home(P.horizon))
    assert a.value == b.value
    assert np.array_equal(a.s, b.s) and np.array_equal(a.S, b.S)
    wh = WayHome.from_distances(P, np.zeros(P.horizon + 1), Vehicle(descent_time=0.0))
    assert np.array_equal(wh.ret_mean, np.zeros(P.horizon + 1))


def test_floor_and_charge_cost_move_with_the_distance():
    wh = mission("out-and-back")
    sol = solve_exact(P, miss_levels=0, max_risk=1e-3, way_home=wh)
    z = sol.info["z_min"][:, 0]
    zq = risk.quantile_factor(1e-3)
    want = P.x_safe + P.mean_consumption + wh.ret_mean[1:] + zq * np.sqrt(
        sol.sigma2 + P.sd_consumption**2 + wh.ret_var[1:])
    np.testing.assert_allclose(z, want, rtol=1e-12)
    # the floor is highest where the mission is farthest from home
    assert int(np.argmax(z)) + 1 in np.flatnonzero(wh.distance == wh.distance.max())
    assert (sol.S[:, 0] <= 100.0 - wh.ret_mean[:-1] + 1e-9).all()


def test_infeasible_far_mission_names_the_step():
    far = WayHome.from_distances(P, np.full(P.horizon + 1, 2500.0), V)  # R = 70 %: nothing gets home with x_safe
    with pytest.raises(risk.InfeasibleRisk, match=r"infeasible at t=0.*closer to home"):
        solve_exact(P, miss_levels=0, max_risk=1e-3, way_home=far)


def test_return_energy_is_the_models_consumption_per_second():
    mean, var = V.return_energy(P, np.array([0.0, 1000.0]))
    seconds = np.array([V.descent_time, 1000.0 / V.return_speed + V.descent_time])
    np.testing.assert_allclose(mean, P.mean_consumption / V.step_period * seconds)
    np.testing.assert_allclose(var, P.sd_consumption**2 * seconds / V.step_period)
    assert Vehicle(rate_per_second=0.2).return_energy(P, 0.0)[0] == pytest.approx(0.2 * V.descent_time)


# ------------------------------------------------------------------ files


def _wpl(tmp_path, rows):
    path = tmp_path / "m.waypoints"
    path.write_text("QGC WPL 110\n" + "\n".join("\t".join(str(v) for v in r) for r in rows) + "\n")
    return path


HOME = (47.397742, 8.545594)
EAST_500 = HOME[1] + math.degrees(500.0 / (mission_plan.EARTH_RADIUS * math.cos(math.radians(HOME[0]))))


def test_wpl_file_gives_distances_per_step(tmp_path):
    rows = [
        (0, 1, 0, 16, 0, 0, 0, 0, *HOME, 488, 1),
        (1, 0, 3, 22, 0, 0, 0, 0, 0, 0, 20, 1),  # takeoff here
        (2, 0, 3, 178, 1, 5, -1, 0, 0, 0, 0, 1),  # DO_CHANGE_SPEED: no position, skipped
        (3, 0, 3, 16, 24, 0, 0, 0, HOME[0], EAST_500, 20, 1),  # 500 m east, hold 24 s
        (4, 0, 3, 20, 0, 0, 0, 0, 0, 0, 0, 1),  # RTL
    ]
    plan = mission_plan.load(_wpl(tmp_path, rows), V)
    d = plan.distances(V)
    # 100 s out at 5 m/s, 24 s hold, 50 s home at 10 m/s: 174 s = 15 steps of 12 s
    assert plan.steps(V) == 15 and d.size == 16
    assert d[0] == 0.0 and d[5] == pytest.approx(300.0, abs=0.5) and d[9] == pytest.approx(500.0, abs=0.5)
    assert d[-1] == pytest.approx(0.0, abs=1e-6)


def test_plan_json_matches_the_wpl_file(tmp_path):
    items = [{"type": "SimpleItem", "command": 22, "frame": 3, "params": [0, 0, 0, None, 0, 0, 20]},
             {"type": "SimpleItem", "command": 16, "frame": 3, "params": [24, 0, 0, None, HOME[0], EAST_500, 20]},
             {"type": "SimpleItem", "command": 20, "frame": 2, "params": [0, 0, 0, 0, 0, 0, 0]}]
    doc = {"fileType": "Plan", "version": 1, "mission": {"items": items, "plannedHomePosition": [*HOME, 488]}}
    path = tmp_path / "m.plan"
    path.write_text(json.dumps(doc))
    plan = mission_plan.load(path, V)
    rows = [(0, 1, 0, 16, 0, 0, 0, 0, *HOME, 488, 1), (1, 0, 3, 22, 0, 0, 0, 0, 0, 0, 20, 1),
            (2, 0, 3, 16, 24, 0, 0, 0, HOME[0], EAST_500, 20, 1), (3, 0, 3, 20, 0, 0, 0, 0, 0, 0, 0, 1)]
    np.testing.assert_allclose(plan.distances(V), mission_plan.load(_wpl(tmp_path, rows), V).distances(V))


@pytest.mark.parametrize("text, match", [
    ("QGC WPL 120\n", "only version 110"),
    ("QGC WPL 110\n0\t1\t0\t16\n", "has 4 fields"),
    ("QGC WPL 110\n0 1 0 16 0 0 0 0 47.3 8.5 0 1\n1 0 3 17 0 0 0 0 47.3 8.5 10 1\n", "NAV command 17"),
    ("QGC WPL 110\n0 1 0 16 0 0 0 0 47.3 8.5 0 1\n", "no waypoint"),
    ("{not json", "not valid .plan JSON"),
    ('{"mission": {"items": [{"type": "ComplexItem", "complexItemType": "survey"}], '
     '"plannedHomePosition": [47, 8, 0]}}', "only SimpleItem"),
    ('{"mission": {"items": []}}', "plannedHomePosition"),
])
def test_bad_mission_files_get_one_line_errors(tmp_path, text, match):
    path = tmp_path / "bad.plan"
    path.write_text(text)
    with pytest.raises(mission_plan.MissionFileError, match=match) as err:
        mission_plan.load(path, V)
    assert "\n" not in str(err.value) and str(path) in str(err.value)


# ------------------------------------------------------------------ rules and evaluator


def test_evaluator_with_no_distance_is_the_papers_plant():
    """R = 0: the way-home evaluator reproduces `evaluate.evaluate` on the same draws (float tolerance)."""
    from drone_energy.evaluate import evaluate

    wh = WayHome.at_home(P.horizon)
    d = way_home_eval.draw(P, wh, 500, 7)
    table = TablePolicy.from_solution(solve_exact(P, miss_levels=0))
    ours, _ = way_home_eval.evaluate(P, wh, table, d)
    base = evaluate(P, table, draws=d.base)
    assert ours.mean == pytest.approx(base.mean, rel=1e-12)
    assert ours.critical_events == base.critical_events and ours.recharges_per_episode == base.recharges_per_episode


def test_planned_optimum_meets_eps_and_beats_the_blind_table_far_out():
    wh = mission("square patrol")
    d = way_home_eval.draw(P, wh, 2000, 3)
    ours, _ = way_home_eval.evaluate(P, wh, WayHomeTable.solve(P, wh, 1e-2, miss_levels=0), d)
    blind, _ = way_home_eval.evaluate(P, wh, TablePolicy.from_solution(solve_exact(P, miss_levels=0, max_risk=1e-2)), d)
    r = ours.risk()
    assert r["worst_step_risk"] <= 1e-2 + 3 * math.sqrt(1e-2 / 2000)
    assert blind.risk()["p_mission_critical"] > 0.5 > r["p_mission_critical"]
    assert ours.mean < blind.mean


def test_failsafe_thresholds_follow_their_rules():
    wh = mission("out-and-back")
    t_rtl = V.return_time(wh.distance[:-1])
    rate = V.rate(P)
    np.testing.assert_allclose(ReturnRule.px4(P, wh, V).threshold, rate * (1.1 * t_rtl + 100.0))
    np.testing.assert_allclose(ReturnRule.dji(P, wh, V).threshold, rate * t_rtl + 10.0)
    np.testing.assert_allclose(ReturnRule.solo(P, wh, V).threshold,
                               P.x_safe + wh.distance[:-1] * rate * (3.0 + 2.0) / 3.0 / V.return_speed)
    rule = ReturnRule.dji(P, wh, V)
    a = rule.act(3, np.array([50.0, 50.0]), np.array([1.0, 1.0]), np.array([rule.threshold[3] - 0.1, np.nan]))
    np.testing.assert_allclose(a, [50.0, 0.0])  # below: charge to full; a missed reading triggers nothing


def test_experiment_way_home_quick_writes_table_plot_and_verdict(tmp_path, capsys):
    from drone_energy.cli import main
    from drone_energy.experiments import way_home as exp

    assert main(["experiment", "way-home", "--quick", "--out", str(tmp_path)]) == 0
    rows = list(csv.DictReader(open(tmp_path / "way_home.csv")))
    per_mission = 2 + 3 + 1 + len(exp.QUICK["eps"])
    assert len(rows) == len(exp.SHAPES) * per_mission
    assert {r["mission"] for r in rows} == {s.name for s in exp.SHAPES}
    md = (tmp_path / "way_home.md").read_text()
    assert "Made by `drone-energy experiment way-home --quick --seed 2026`" in md
    assert md.count("dominated") >= len(exp.SHAPES) * 5  # one verdict per (failsafe or blind rule, mission)
    assert (tmp_path / "way_home.png").stat().st_size > 10_000
    assert "way-home eps 0.001" in capsys.readouterr().out  # progress and the table on stdout
    blind = [r for r in rows if r["family"] == "blind"]
    ours = [r for r in rows if r["policy"] == "way-home eps 0.001"]
    assert min(float(r["p_mission_critical"]) for r in blind) > max(float(r["p_mission_critical"]) for r in ours)


def test_solve_mission_cli_json_and_errors(tmp_path, capsys):
    from drone_energy.cli import main

    rows = [(0, 1, 0, 16, 0, 0, 0, 0, *HOME, 488, 1), (1, 0, 3, 16, 0, 0, 0, 0, HOME[0], EAST_500, 20, 1),
            (2, 0, 3, 20, 0, 0, 0, 0, 0, 0, 0, 1)]
    path = _wpl(tmp_path, rows)
    assert main(["solve", "--mission", str(path), "--max-risk", "1e-3", "--json", "--episodes", "200"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["steps"] == len(doc["thresholds"]) == len(doc["distance_m"]) == 13  # 100 s out, 50 s back
    assert doc["distance_m"][0] == 0.0 and max(doc["distance_m"]) == pytest.approx(480.0, abs=1.0)
    assert all(row["S"] <= 100 - r + 1e-9 for row, r in zip(doc["thresholds"], doc["return_energy"], strict=True))
    assert doc["monte_carlo"]["worst_step_risk"] <= 1e-3 + 3 * math.sqrt(1e-3 / 200) + 1 / 200
    for args, needle in ((["--mission", str(tmp_path / "none.plan")], "cannot read"),
                         (["--mission", str(path), "--out", str(tmp_path / "t.json")], "--out cannot"),
                         (["--mission", str(path), "--return-speed", "0"], "return_speed"),
                         (["--steps", "5"], "--steps needs --mission")):
        assert main(["solve", *args]) == 2
        err = capsys.readouterr().err
        assert needle in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("name", list(SHAPES))
def test_mission_tables_are_s_S_rules_within_the_cap(name):
    wh = mission(name)
    for eps in (None, 1e-2):
        sol = solve_exact(P, miss_levels=0, max_risk=eps, way_home=wh)
        assert sol.structure_ok.all(), (name, eps)
        assert (sol.S[:, 0] <= 100.0 - wh.ret_mean[:-1] + 1e-12).all()


def test_way_home_table_commands_the_pack_level_at_the_pad():
    """A charge's command a leaves the pad at mean + a: post-decision mean + R(d_t), at least the floor with the
    legs' variance; no charge at or above both s_t and the floor at the actual variance."""
    wh = mission("out-and-back")
    eps = 1e-3
    rule = WayHomeTable.solve(P, wh, eps, miss_levels=0)
    t = int(np.argmax(wh.distance[:-1]))
    var = float(belief.nominal_variances(P)[t])
    s, S = rule.table.thresholds_one(t, var)
    floor_c = float(wh.floor(P, eps, t, var, charging=True))
    low = np.array([s - 1.0])
    a = rule.act(t, low, np.array([var]))
    post = low + a - wh.ret_mean[t]
    assert post[0] == pytest.approx(min(max(S, floor_c), 100.0 - wh.ret_mean[t]))
    assert floor_c > float(wh.floor(P, eps, t, var))  # the legs' spread raises the floor of a charge
    high = np.array([max(s, float(wh.floor(P, eps, t, 4 * var))) + 0.5])
    assert rule.act(t, high, np.array([var]))[0] == 0.0
    # a belief much less certain than the nominal one meets the floor at its own variance: it charges
    at_floor = np.array([float(wh.floor(P, eps, t, var)) + 0.01])
    assert at_floor[0] >= s  # at eps 1e-3 the floor is what sets s_t here
    assert rule.act(t, at_floor, np.array([var]))[0] == 0.0
    assert rule.act(t, at_floor, np.array([var + 5.0]))[0] > 0.0


def test_example_plan_is_the_square_patrol():
    """docs/examples/square_patrol.plan is the experiment's square patrol (2 laps, then RTL) at the PX4 SITL home."""
    from pathlib import Path

    plan = mission_plan.load(Path(__file__).resolve().parent.parent / "docs/examples/square_patrol.plan", V)
    shape = mission_plan.square_patrol(laps=2)
    n = shape.steps(V)
    # up to the last step that starts within the patrol (the plan then flies its RTL)
    np.testing.assert_allclose(plan.distances(V, n)[:n], shape.distances(V, n)[:n], atol=0.05)
    assert plan.distances(V)[-1] == pytest.approx(0.0, abs=1e-6)  # RTL: it ends at home


def test_unmet_eps_charges_to_the_cap_where_told_and_raises_by_default():
    # 50 steps at home, then 10 steps out at 1500 m (R = 45 %): eps 1e-3 cannot be met out there
    d = np.concatenate([np.zeros(41), np.full(10, 1500.0)])
    wh = WayHome.from_distances(P, d, V)
    with pytest.raises(risk.InfeasibleRisk, match=r"infeasible at t=4\d"):
        solve_exact(P, miss_levels=0, max_risk=1e-3, way_home=wh)
    sol = solve_exact(P, miss_levels=0, max_risk=1e-3, way_home=wh, unmet="cap")
    steps = sol.info["unmet_steps"]
    assert steps == list(range(41, 50))  # from the first step that starts out there
    caps = 100.0 - wh.ret_mean[:-1]
    np.testing.assert_allclose(sol.S[steps, 0], caps[steps])
    assert (sol.info["z_min_charge"][:, 0] >= sol.info["z_min"][:, 0]).all()
    assert sol.info["z_min_charge"][40, 0] > sol.info["z_min"][40, 0]  # the legs' spread raises a charge's floor
    np.testing.assert_allclose(sol.info["z_min_charge"][steps, 0], caps[steps])  # unmet: the cap stands in
    with pytest.raises(ValueError, match="unmet"):
        solve_exact(P, miss_levels=0, max_risk=1e-3, way_home=wh, unmet="ignore")
