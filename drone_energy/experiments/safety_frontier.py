"""`drone-energy experiment safety`: the cost-against-risk frontier (issue 11).

Writes results/safety_frontier.{md,csv,png}: mean discounted cost against the
expected number of critical events per mission (log axis) for
* the exact DP under the per-step chance constraint, eps from 0.2 down to 1e-4;
* the mission risk budget (Lagrangian): a sweep of the price lambda -- each
  point is the cheapest policy for a budget equal to its own count -- and the
  budget search for a few round budgets;
* the unconstrained optimum, the paper's thresholds, failsafe:PCT for PCT from
  20 to 50, a few static (s, S) rules and the shipped DDPG actors.
Every policy is evaluated on the same Monte-Carlo draws (cost with SE and the
evaluator's risk figures); tables and static rules also get their exact count
(`safety.propagate`), which the frontier uses: Monte Carlo cannot resolve 1e-4
events per mission. A point with no critical event in N missions is drawn at
1/N with a left arrow (its 95% upper bound is 3/N), as is an exact count below 1e-7.
"""

from __future__ import annotations

import argparse
import csv
import math
from dataclasses import dataclass
from pathlib import Path

from drone_energy import safety
from drone_energy.commands.common import add_config_option, load
from drone_energy.errors import PolicyFileError
from drone_energy.evaluate import Evaluation, draw, evaluate
from drone_energy.experiments.paper_comparison import paper_threshold_policy
from drone_energy.policies import FailsafePolicy, StaticPolicy, TablePolicy, policy_from_spec
from drone_energy.solver import solve_exact

# eps 1e-5 and 1e-6 go beyond the issue's range: they are what it takes to approach the failsafes' risk
EPS = (0.2, 0.1, 0.05, 0.02, 0.01, 5e-3, 2e-3, 1e-3, 5e-4, 2e-4, 1e-4, 1e-5, 1e-6)
PRICES = (0.3, 1.0, 3.0, 10.0, 30.0, 100.0, 300.0, 1000.0, 3000.0, 1e4, 3e4, 1e5)
BUDGETS = (1.0, 0.1, 0.01)
FAILSAFES = (20, 25, 30, 35, 40, 45, 50)
STATIC = ((25, 40), (30, 60), (28, 85), (40, 80))
ACTORS = ("config/policies/ddpg-mean", "config/policies/ddpg-mean_time", "config/policies/ddpg-safe-mean_time")
QUICK = {"eps": (0.2, 0.01, 1e-4), "prices": (1.0, 100.0), "budgets": (0.1,), "failsafes": (20, 50),
         "static": ((30, 60),), "episodes": 1000, "risk_episodes": 5000}


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("safety", help="cost against critical events per mission (results/safety_frontier.md)")
    add_config_option(p)
    p.add_argument("--episodes", type=int, default=20000)
    p.add_argument("--risk-episodes", type=int, default=200_000,
                   help="missions (other draws) for the failsafes' risk, which lies below what --episodes resolves")
    p.add_argument("--seed", type=int, default=2026)
    p.add_argument("--quick", action="store_true", help="a few points and 1000 episodes (the CI variant)")
    p.add_argument("--out", default="results", help="output directory (default results/)")
    p.set_defaults(func=run)


@dataclass
class Point:
    family: str  # "max-risk", "budget", "lambda", "baseline", "failsafe", "static", "ddpg"
    label: str
    ev: Evaluation
    exact_critical: float | None = None  # from safety.propagate (tables and static rules)
    exact_cost: float | None = None
    risk_ev: Evaluation | None = None  # a larger Monte Carlo for the risk alone (the failsafes)

    @property
    def critical(self) -> float:
        """Expected critical events per mission: exact where known, else Monte Carlo (the larger one if run)."""
        if self.exact_critical is not None:
            return self.exact_critical
        return (self.risk_ev or self.ev).risk()["critical_per_mission"]

    @property
    def risk_missions(self) -> tuple[int, int]:
        """(critical events seen, missions) of the Monte Carlo the risk comes from."""
        ev = self.risk_ev or self.ev
        return ev.critical_events, ev.episodes

    def row(self) -> dict:
        r = (self.risk_ev or self.ev).risk()
        return {
            "family": self.family, "policy": self.label,
            "cost": round(self.ev.mean, 4), "cost_se": round(self.ev.stderr, 4),
            "exact_cost": "" if self.exact_cost is None else round(self.exact_cost, 4),
            "critical_per_mission": f"{self.critical:.6g}",
            "exact_critical_per_mission": "" if self.exact_critical is None else f"{self.exact_critical:.6g}",
            "mc_critical_per_mission": f"{r['critical_per_mission']:.6g}",
            "mc_critical_se": f"{r['critical_per_mission_se']:.3g}",
            "p_mission_critical": f"{r['p_mission_critical']:.4g}",
            "p_mission_failure": f"{r['p_mission_failure']:.4g}",
            "worst_step_risk": f"{r['worst_step_risk']:.4g}",
            "mc_critical_events": self.risk_missions[0],
            "mc_missions": self.risk_missions[1],
        }


def _progress(msg: str) -> None:
    print(msg, flush=True)


def _exact(params, policy, point: Point, options: dict) -> Point:
    grid = {k: options[k] for k in ("dx", "x_min", "x_max") if k in options}
    prop = safety.propagate(params, policy, **grid)
    point.exact_critical, point.exact_cost = prop.expected_critical_events, prop.discounted_cost
    return point


def collect(params, options: dict, draws, cfg: dict, risk_draws=None) -> list[Point]:
    """Solve and evaluate every point of the frontier on `draws`."""
    nominal = {**options, "miss_levels": 0}  # every reading arrives in these missions: column 0 is all that acts
    points: list[Point] = []

    def table(family: str, label: str, sol) -> None:
        pol = TablePolicy.from_solution(sol, label)
        points.append(_exact(params, pol, Point(family, label, evaluate(params, pol, draws=draws)), options))
        p = points[-1]
        _progress(f"  {label:<26} cost {p.ev.mean:8.3f}  E critical/mission {p.critical:.3g}")

    table("baseline", "unconstrained optimum", solve_exact(params, **nominal))
    for eps in cfg["eps"]:
        table("max-risk", f"max-risk {eps:g}", solve_exact(params, max_risk=eps, **nominal))
    for price in cfg["prices"]:
        table("lambda", f"lambda {price:g}", solve_exact(params, risk_price=price, **nominal))
    for k in cfg["budgets"]:
        r = safety.solve_budget(params, k, nominal, policy_of=TablePolicy.from_solution)
        table("budget", f"budget {k:g} (lambda {r.feasible.price:.3g}, {r.solves} solves)", r.feasible.solution)
        points[-1].exact_cost = r.feasible.cost
    pol = paper_threshold_policy(params)
    points.append(_exact(params, pol, Point("baseline", "paper thresholds", evaluate(params, pol, draws=draws)),
                         options))
    for low, high in cfg["static"]:
        pol = StaticPolicy(low, high)
        points.append(_exact(params, pol, Point("static", pol.name, evaluate(params, pol, draws=draws)), options))
    for pct in cfg["failsafes"]:
        pol = FailsafePolicy(float(pct))
        risk_ev = evaluate(params, pol, draws=risk_draws) if risk_draws is not None else None
        points.append(Point("failsafe", pol.name, evaluate(params, pol, draws=draws), risk_ev=risk_ev))
    for path in cfg.get("actors", ACTORS):
        try:
            pol = policy_from_spec(f"actor:{path}", params)
        except PolicyFileError as exc:  # an actor for other parameters, or none installed: say so, go on
            _progress(f"  skipping {path}: {exc}")
            continue
        points.append(Point("ddpg", Path(path).name, evaluate(params, pol, draws=draws)))
    return points


def poisson_lower(k: int, n: int) -> float:
    """One-sided 95% lower bound on the events per mission from k events in n missions (exact Poisson)."""
    from scipy.stats import chi2

    return 0.0 if k == 0 else float(chi2.ppf(0.05, 2 * k) / 2 / n)


def dominance(points: list[Point]) -> list[str]:
    """For each failsafe, the cheapest constrained point that dominates it (cost and risk), or why none does.

    A failsafe's risk is a Monte-Carlo count: a constrained point dominates it only
    if its exact count lies below the failsafe's 95% lower bound, not just below
    the estimate.
    """
    constrained = [p for p in points if p.family in ("max-risk", "budget", "lambda")]
    lines = []
    for f in (p for p in points if p.family == "failsafe"):
        seen, n = f.risk_missions
        fc = poisson_lower(seen, n)
        risk_txt = f"{f.critical:.3g} critical events per mission ({seen} in {n}, 95% lower bound {fc:.3g})" if seen else \
            f"no critical event in {n} missions (95% upper bound {3 / n:.2g} per mission)"
        cheaper = [c for c in constrained if c.ev.mean < f.ev.mean]
        dom = [c for c in cheaper if c.critical <= fc]
        if dom:
            best = min(dom, key=lambda c: c.ev.mean)
            lines.append(f"* **{f.label}** ({f.ev.mean:.2f}, {risk_txt}) is dominated by **{best.label}**: "
                         f"{best.ev.mean:.2f} ({f.ev.mean - best.ev.mean:.1f} cheaper) at {best.critical:.3g} events.")
        else:
            safest = min(cheaper, key=lambda c: c.critical) if cheaper else None
            tail = (f"the safest constrained point, **{safest.label}**, costs {safest.ev.mean:.2f} "
                    f"({f.ev.mean - safest.ev.mean:.1f} less) but has {safest.critical:.3g} expected events"
                    if safest else "no constrained point is cheaper")
            safer = ""
            if safest and not seen:
                safer = (" -- the failsafe is the safer policy" if 3 / n < safest.critical else
                         " -- at this many missions the Monte Carlo cannot tell which of the two is safer")
            lines.append(f"* **{f.label}** ({f.ev.mean:.2f}, {risk_txt}) is **not dominated** by any constrained "
                         f"point computed: {tail}{safer}.")
    return lines


def _findings(points: list[Point]) -> tuple[str, str]:
    """The frontier's cost per decade of risk, and the budget curve against the per-step one (computed)."""
    import numpy as np

    lam = sorted((p for p in points if p.family in ("lambda", "baseline") and p.label != "paper thresholds"),
                 key=lambda p: p.critical)
    lam = [p for p in lam if p.critical > 0]
    eps = [p for p in points if p.family == "max-risk"]
    if len(lam) < 3:
        return "Too few lambda points to describe the frontier.", "Too few points to compare the two curves."
    x = np.log10([p.critical for p in lam])
    y = np.array([p.exact_cost if p.exact_cost is not None else p.ev.mean for p in lam])
    low = x < np.log10(0.5)
    slope = float(np.polyfit(x[low], y[low], 1)[0]) if low.sum() >= 2 else float("nan")
    per_decade = (f"Along the budget (lambda) frontier, each tenfold cut in expected critical events below 0.5 "
                  f"per mission costs about {-slope:.2f} (least-squares slope on the log axis)."
                  if math.isfinite(slope) else "Too few lambda points below 0.5 events to fit the frontier's slope.")
    gaps = []
    for p in eps:
        xc = math.log10(p.critical) if p.critical > 0 else None
        if xc is None or not x[0] <= xc <= x[-1]:
            continue
        gaps.append((float(np.interp(xc, x, y)) - p.exact_cost, p.label))
    if not gaps:
        return per_decade, "No max-risk point lies within the lambda curve's range."
    worst = max(gaps)
    best = min(gaps)
    verdict = "below" if worst[0] <= 0 else "not everywhere below"
    return per_decade, (
        f"At the same expected count the budget curve is {verdict} the per-step chance-constraint curve: "
        f"it is cheaper by {-best[0]:.2f} at {best[1]} and by {-worst[0]:.2f} at {worst[1]} (log-linear interpolation "
        f"between lambda points). The budget spends its risk where it is cheapest; the per-step constraint caps "
        f"every step alike.")


def run(args: argparse.Namespace) -> int:
    params, options = load(args)
    cfg = dict(QUICK) if args.quick else {"eps": EPS, "prices": PRICES, "budgets": BUDGETS,
                                          "failsafes": FAILSAFES, "static": STATIC, "episodes": args.episodes}
    episodes = cfg["episodes"] if args.quick else args.episodes
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    _progress(f"safety frontier: {episodes} episodes, seed {args.seed}")
    draws = draw(params, episodes, args.seed)
    risk_episodes = cfg["risk_episodes"] if args.quick else args.risk_episodes
    risk_draws = draw(params, risk_episodes, args.seed + 1) if risk_episodes > 0 else None
    points = collect(params, options, draws, cfg, risk_draws)
    rows = [p.row() for p in points]
    with open(out / "safety_frontier.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    _plot(points, episodes, out / "safety_frontier.png")
    md = _markdown(args, params, episodes, points, rows)
    (out / "safety_frontier.md").write_text(md)
    print(md)
    return 0


AXIS_FLOOR = 1e-7  # the plot's left end; an exact count below it is drawn there, with an arrow
STYLE = {"max-risk": ("b", "o-"), "lambda": ("g", "s-"), "budget": ("g", "D"), "baseline": ("k", "*"),
         "failsafe": ("r", "^"), "static": ("m", "x"), "ddpg": ("c", "P")}


def _plot(points: list[Point], episodes: int, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    def where(p: Point) -> tuple[float, bool]:
        """x of a point and whether it is a bound drawn with an arrow: an exact count below the axis
        (1e-7), or a Monte Carlo that saw no event (drawn at 1/missions)."""
        if p.exact_critical is not None:
            return max(p.critical, AXIS_FLOOR), p.critical < AXIS_FLOOR
        if p.risk_missions[0] == 0:
            return 1.0 / p.risk_missions[1], True
        return p.critical, False

    fig, ax = plt.subplots(figsize=(9, 5.5))
    for family, (color, style) in STYLE.items():
        fam = [p for p in points if p.family == family]
        if not fam:
            continue
        xs = [where(p)[0] for p in fam]
        ys = [p.ev.mean for p in fam]
        if style.endswith("-"):
            order = sorted(range(len(fam)), key=lambda i: xs[i])
            ax.plot([xs[i] for i in order], [ys[i] for i in order], style, color=color, ms=5, label=family)
        else:
            ax.plot(xs, ys, style, color=color, ms=8, ls="none", label=family)
        for p, x, y in zip(fam, xs, ys, strict=True):
            if where(p)[1]:
                ax.annotate("", xy=(x * 0.6, y), xytext=(x, y), arrowprops={"arrowstyle": "->", "color": color})
            if family in ("failsafe", "static", "ddpg", "baseline"):
                ax.annotate(p.label, (x, y), fontsize=6, xytext=(3, 3), textcoords="offset points")
    ax.set_xscale("log")
    ax.set_xlabel("expected critical events per mission (exact for tables; Monte Carlo otherwise; log)")
    ax.set_ylabel(f"mean discounted cost ({episodes} missions, same draws)")
    ax.set_title("Cost against risk: chance-constrained and risk-budget (s_t,S_t) vs failsafes and the rest")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _markdown(args, params, episodes: int, points: list[Point], rows: list[dict]) -> str:
    head = ("| family | policy | cost (SE) | exact cost | E critical / mission | MC critical / mission (SE) "
            "| P(mission critical) | P(mission failure) | worst step's risk |")
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for r in rows:
        lines.append(f"| {r['family']} | {r['policy']} | {r['cost']} ({r['cost_se']}) | {r['exact_cost']} "
                     f"| {r['critical_per_mission']} | {r['mc_critical_per_mission']} ({r['mc_critical_se']}) "
                     f"| {r['p_mission_critical']} | {r['p_mission_failure']} | {r['worst_step_risk']} |")
    cmd = "drone-energy experiment safety" + (" --quick" if args.quick else f" --episodes {episodes}") + \
        f" --seed {args.seed}"
    opt = next(p for p in points if p.label == "unconstrained optimum")
    per_decade, saving = _findings(points)
    risk_n = next((p.risk_missions[1] for p in points if p.family == "failsafe"), episodes)
    eps_pts = [p for p in points if p.family == "max-risk"]
    worst_ok = all(p.ev.risk()["worst_step_risk"] <= float(p.label.split()[-1])
                   + 3 * max(p.ev.risk()["worst_step_risk_se"], 1 / episodes) for p in eps_pts)
    return f"""# Cost against risk: the safety frontier

Made by `{cmd}` (model hash `{params.hash()}`). Every policy runs on the same
{episodes} missions (common random numbers); cost is the mean discounted cost with its
SE. "E critical / mission" is exact for tables and static rules (the law of the
belief mean pushed forward on the grid, `safety.propagate`) and Monte Carlo for the
failsafes ({risk_n} other missions) and the DDPG actors, which act on the raw reading or a network. A critical
event is a step with x + a - D < x_safe (docs/guide/safety.md).

{chr(10).join(lines)}

![frontier](safety_frontier.png)

## Failsafes against the constrained policies

{chr(10).join(dominance(points))}

## What we find

* The unconstrained optimum costs {opt.ev.mean:.2f} with {opt.critical:.2f} expected critical
  events per mission. {per_decade}
* {saving}
* The evaluator's worst-step risk is within eps (3 SE) for every max-risk table:
  {'yes' if worst_ok else 'NO'}.
"""
