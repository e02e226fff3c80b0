"""`drone-energy experiment way-home`: cost against mission risk with the way home (issue 25).

Writes results/way_home.{md,csv,png}. On three planned missions (out-and-back,
square patrol, a far leg late; `mission_plan`), every rule flies the same
Monte-Carlo missions (`way_home_eval`, seeded, common random numbers):

* the paper's distance-blind table and the distance-blind chance-constrained
  table (eps 1e-3, the nodes' shipped default), as they command today;
* the autopilots' distance-aware failsafes (`way_home_rules.ReturnRule`): Solo's
  position-based reserve, PX4's flight-time rule with its default margin, DJI's
  needed-to-go-home + 10 %;
* ours: the planned-mission optimum, unconstrained and at several eps.

Risk is P(any critical event in the mission, return legs included); the md says,
per mission, which failsafe or blind rule a point of ours dominates (lower cost by
more than 2 paired SEs at equal or lower risk) and plainly where none does.
"""

from __future__ import annotations

import argparse
import csv
import math
from dataclasses import dataclass
from pathlib import Path

from drone_energy import mission_plan, way_home_eval
from drone_energy.commands.common import add_config_option, load
from drone_energy.commands.vehicle_options import add_vehicle_options, vehicle_flags, vehicle_of
from drone_energy.evaluate import Evaluation, compare
from drone_energy.policies import TablePolicy
from drone_energy.solver import solve_exact
from drone_energy.way_home import WayHome
from drone_energy.way_home_rules import ReturnRule, WayHomeTable

EPS = (0.3, 0.2, 0.1, 0.05, 0.02, 0.01, 1e-3, 1e-4, 1e-6)
BLIND_EPS = 1e-3  # the nodes' shipped default (belief_node max_risk)
QUICK = {"eps": (0.1, 1e-3), "episodes": 400}
SHAPES = (mission_plan.out_and_back(500.0, 3), mission_plan.square_patrol(), mission_plan.far_leg_late())
FAILSAFE_FAMILIES = ("blind", "failsafe")


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("way-home", help="cost against mission risk with the way home (results/way_home.md)")
    add_config_option(p)
    p.add_argument("--episodes", type=int, default=20000)
    p.add_argument("--seed", type=int, default=2026)
    p.add_argument("--quick", action="store_true", help="two eps and 400 missions (the CI variant)")
    p.add_argument("--out", default="results", help="output directory (default results/)")
    add_vehicle_options(p)
    p.set_defaults(func=run)


@dataclass
class Point:
    mission: str
    family: str  # "blind", "failsafe", "ours"
    label: str
    ev: Evaluation
    charge_distance: float

    @property
    def risk(self) -> float:
        return self.ev.risk()["p_mission_critical"]

    def row(self) -> dict:
        r = self.ev.risk()
        return {
            "mission": self.mission, "family": self.family, "policy": self.label,
            "cost": round(self.ev.mean, 4), "cost_se": round(self.ev.stderr, 4),
            "p_mission_critical": f"{r['p_mission_critical']:.5g}",
            "p_mission_critical_se": f"{r['p_mission_critical_se']:.3g}",
            "p_mission_failure": f"{r['p_mission_failure']:.5g}",
            "critical_per_mission": f"{r['critical_per_mission']:.5g}",
            "worst_step_risk": f"{r['worst_step_risk']:.4g}",
            "charges_per_mission": round(self.ev.recharges_per_episode, 3),
            "mean_charge_distance_m": "" if math.isnan(self.charge_distance) else round(self.charge_distance, 1),
            "missions": self.ev.episodes,
        }


def _progress(msg: str) -> None:
    print(msg, flush=True)


def rules(params, wh: WayHome, vehicle, eps_list, options: dict, unmet: list[str] | None = None,
          mission: str = "") -> list[tuple[str, object]]:
    """(family, rule) for one mission, in the order of the table. Where an eps cannot be met (a floor
    above what a charge reaches) ours charges to full there (`solve_exact(unmet="cap")`), said in `unmet`."""
    nominal = {**options, "miss_levels": 0}  # every reading arrives in these missions: column 0 is all that acts
    paper = TablePolicy.from_solution(solve_exact(params, **nominal), "paper table (distance-blind)")
    blind = TablePolicy.from_solution(solve_exact(params, max_risk=BLIND_EPS, **nominal),
                                      f"distance-blind risk {BLIND_EPS:g}")
    out: list[tuple[str, object]] = [("blind", paper), ("blind", blind)]
    out += [("failsafe", make(params, wh, vehicle)) for make in (ReturnRule.solo, ReturnRule.px4, ReturnRule.dji)]
    out.append(("ours", WayHomeTable.solve(params, wh, None, **nominal)))
    for eps in eps_list:
        rule = WayHomeTable.solve(params, wh, eps, unmet="cap", **nominal)
        if rule.unmet_steps:
            steps = rule.unmet_steps
            note = (f"{mission}: eps {eps:g} cannot be met at {len(steps)} steps (t = {steps[0]}..{steps[-1]}, "
                    f"up to {wh.distance[list(steps)].max():.0f} m out): a charge there cannot reach the floor, "
                    "so the table charges to full")
            rule.name += f" (unmet at {len(steps)} steps)"
            _progress(f"  {note}")
            if unmet is not None:
                unmet.append(note)
        out.append(("ours", rule))
    return out


def collect(params, vehicle, options: dict, episodes: int, seed: int, eps_list,
            unmet: list[str] | None = None) -> list[Point]:
    points: list[Point] = []
    for shape in SHAPES:
        wh = WayHome.from_distances(params, shape.distances(vehicle, params.horizon), vehicle)
        draws = way_home_eval.draw(params, wh, episodes, seed)
        _progress(f"{shape.name}: {params.horizon} steps, farthest {wh.distance.max():.0f} m "
                  f"(R = {wh.ret_mean.max():.1f} %), {episodes} missions")
        for family, rule in rules(params, wh, vehicle, eps_list, options, unmet, shape.name):
            ev, dist = way_home_eval.evaluate(params, wh, rule, draws)
            points.append(Point(shape.name, family, rule.name, ev, dist))
            _progress(f"  {rule.name:<42} cost {ev.mean:9.2f}  P(critical in mission) {points[-1].risk:.4g}")
    return points


def dominance(points: list[Point]) -> list[str]:
    """Per mission and per failsafe or blind rule: the cheapest point of ours that dominates it, or why none does.

    Dominates: paired cost difference below -2 SE and P(any critical) no higher.
    """
    lines = []
    for mission in dict.fromkeys(p.mission for p in points):
        ours = [p for p in points if p.mission == mission and p.family == "ours"]
        for f in (p for p in points if p.mission == mission and p.family in FAILSAFE_FAMILIES):
            dom = []
            for o in ours:
                d = compare(o.ev, f.ev)
                if d.diff_mean < -2 * d.diff_stderr and o.risk <= f.risk:
                    dom.append((o, d))
            head = f"* {mission}: **{f.label}** ({f.ev.mean:.2f}, P {f.risk:.3g})"
            if dom:
                o, d = min(dom, key=lambda od: od[0].ev.mean)
                lines.append(f"{head} is dominated by **{o.label}**: {o.ev.mean:.2f} "
                             f"({-d.diff_mean:.2f} cheaper, SE {d.diff_stderr:.2f}) at P {o.risk:.3g}.")
                continue
            safer = [o for o in ours if o.risk <= f.risk]
            if safer:
                o = min(safer, key=lambda p: p.ev.mean)
                d = compare(o.ev, f.ev)
                why = (f"the cheapest of ours at no more risk, **{o.label}**, costs {o.ev.mean:.2f} "
                       f"({d.diff_mean:+.2f}, SE {d.diff_stderr:.2f}) at P {o.risk:.3g}")
            else:
                why = "no point of ours computed is as safe"
            lines.append(f"{head} is **not dominated**: {why}.")
    return lines


def run(args: argparse.Namespace) -> int:
    params, options = load(args)
    vehicle = vehicle_of(args)
    episodes = QUICK["episodes"] if args.quick else args.episodes
    eps_list = QUICK["eps"] if args.quick else EPS
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    _progress(f"way home: {episodes} missions per mission shape, seed {args.seed}")
    unmet: list[str] = []
    points = collect(params, vehicle, options, episodes, args.seed, eps_list, unmet)
    rows = [p.row() for p in points]
    with open(out / "way_home.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    _plot(points, out / "way_home.png")
    md = _markdown(args, params, vehicle, episodes, points, rows, unmet)
    (out / "way_home.md").write_text(md)
    print(md)
    return 0


STYLE = {"blind": ("k", "s"), "failsafe": ("r", "^"), "ours": ("b", "o-")}


def _plot(points: list[Point], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    missions = list(dict.fromkeys(p.mission for p in points))
    fig, axes = plt.subplots(1, len(missions), figsize=(5 * len(missions), 4.8), squeeze=False)
    for ax, mission in zip(axes[0], missions, strict=True):
        pts = [p for p in points if p.mission == mission]
        floor = 0.5 / pts[0].ev.episodes  # P = 0 seen: drawn at half a mission in N, with an arrow
        for family, (color, style) in STYLE.items():
            fam = [p for p in pts if p.family == family]
            if not fam:
                continue
            fam.sort(key=lambda p: p.risk)
            xs = [max(p.risk, floor) for p in fam]
            ys = [p.ev.mean for p in fam]
            ax.plot(xs, ys, style[0], color=color, ms=6, ls="-" if style.endswith("-") else "none", label=family)
            for p, x, y in zip(fam, xs, ys, strict=True):
                ax.annotate(p.label.replace("way-home ", ""), (x, y), fontsize=6, xytext=(3, 3),
                            textcoords="offset points")
                if p.risk == 0:
                    ax.annotate("", xy=(x * 0.5, y), xytext=(x, y), arrowprops={"arrowstyle": "->", "color": color})
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_title(mission)
        ax.set_xlabel("P(a critical event in the mission, return legs included)")
        ax.grid(True, which="both", alpha=0.3)
    axes[0][0].set_ylabel(f"mean discounted cost ({points[0].ev.episodes} missions, same draws)")
    axes[0][0].legend(fontsize=8)
    fig.suptitle("The way home: planned-mission optimum against distance-blind tables and failsafes")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _markdown(args, params, vehicle, episodes: int, points: list[Point], rows: list[dict],
              unmet: list[str]) -> str:
    head = ("| mission | family | policy | cost (SE) | P(critical in mission) (SE) | P(failure in mission) "
            "| critical / mission | worst step | charges | mean charge distance (m) |")
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for r in rows:
        lines.append(f"| {r['mission']} | {r['family']} | {r['policy']} | {r['cost']} ({r['cost_se']}) "
                     f"| {r['p_mission_critical']} ({r['p_mission_critical_se']}) | {r['p_mission_failure']} "
                     f"| {r['critical_per_mission']} | {r['worst_step_risk']} | {r['charges_per_mission']} "
                     f"| {r['mean_charge_distance_m']} |")
    cmd = "drone-energy experiment way-home" + (" --quick" if args.quick else f" --episodes {episodes}") + \
        f" --seed {args.seed}" + vehicle_flags(vehicle) + (f" --config {args.config}" if args.config else "")
    dom = dominance(points)
    not_dom = [d for d in dom if "not dominated" in d]
    verdict = ("The planned optimum dominates every failsafe and distance-blind rule on every mission."
               if not not_dom else
               f"The planned optimum does **not** dominate {len(not_dom)} of {len(dom)} (rule, mission) pairs: "
               "see the list above.")
    eps_pts = [p for p in points if p.family == "ours" and p.label.startswith("way-home eps") and "unmet" not in p.label]
    worst_ok = all(p.ev.risk()["worst_step_risk"] <= float(p.label.split()[2])
                   + 3 * max(p.ev.risk()["worst_step_risk_se"], 1 / episodes) for p in eps_pts)
    v = vehicle
    rate = v.rate(params)
    return f"""# The way home: cost against mission risk

Made by `{cmd}` (model hash `{params.hash()}`; vehicle: step period {v.step_period:g} s,
mission speed {v.mission_speed:g} m/s, return speed {v.return_speed:g} m/s, descent {v.descent_time:g} s,
{rate:.4g} % of the pack per second). The model is docs/concepts/way_home.md: the energy to get
home from d metres is R(d) = rate x (d / v_return + t_descent) % with variance sigma_D^2 x (its
seconds) / step period; a charge flies home, charges, flies back (both legs paid); the cost and the
critical event are on the margin x + a - D - R(d_{{t+1}}), what would be left on landing at home.

Every rule flies the same {episodes} missions per shape (common random numbers; `way_home_eval`).
A **critical event** is a step whose margin falls below x_safe = {params.x_safe:g}: this counts the legs
flown (a charge's leg home lands with the margin of the step before, the same draw; the flight home at
the mission's end is the last step's margin) and the return that was not flown but had to be possible.
The risk is **P(any critical event in the mission)**. All rules see the same Kalman belief, which
knows the legs: they differ only in their decisions. The failsafes send the drone home to charge
to full and let the mission go on (the autopilots would end it; here every rule flies the whole
mission). Distance-blind tables command what they command today (charge to S_t, then fly back).

{chr(10).join(lines)}
{"" if not unmet else chr(10) + "Where eps cannot be met:" + chr(10) + chr(10)
 + chr(10).join(f"* {m}" for m in unmet) + chr(10)}
![frontier](way_home.png)

## Does the planned optimum dominate?

{chr(10).join(dom)}

{verdict}

## What we find

{chr(10).join(_findings(points))}
* The evaluator's worst-step risk is within eps (3 SE) for every eps of ours: {'yes' if worst_ok else 'NO'}.

## What this does not show

* The failsafes here charge to full and resume the mission; on an autopilot they end it (RTL and
  land). Their cost is that of the same mission, flown to the end.
* "Dominates" compares point estimates of P(critical in mission) (SE in the table) and needs the
  paired cost difference below -2 SE. Which eps dominates a failsafe depends on the eps computed:
  the `--quick` run (two eps) can leave a failsafe undominated that the full sweep dominates.
* The numbers hold for this vehicle and these shapes; the DP plans with the nominal belief
  variance, the evaluator draws the legs at random (docs/concepts/way_home.md). No autopilot was
  flown for this table.
"""


def _findings(points: list[Point]) -> list[str]:
    """Computed statements: how the blind tables fare, and where each family charges."""
    out = []
    for mission in dict.fromkeys(p.mission for p in points):
        pts = [p for p in points if p.mission == mission]
        blind = [p for p in pts if p.family == "blind"]
        low = min(blind, key=lambda p: p.risk)
        fails = max(p.ev.risk()["p_mission_failure"] for p in blind)
        ours = [p for p in pts if p.family == "ours"]
        fs = [p for p in pts if p.family == "failsafe"]

        def span(ps: list[Point]) -> str:
            d = [p.charge_distance for p in ps if not math.isnan(p.charge_distance)]
            return f"{min(d):.0f}-{max(d):.0f} m" if d else "no charge"

        out.append(f"* {mission}: the distance-blind tables have a critical event in at least {low.risk:.3g} of "
                   f"the missions (up to {fails:.3g} with a failure): they charge at thresholds that ignore "
                   f"the way home, and come back R(d) lower than they planned. Mean distance from home of a "
                   f"charge: ours {span(ours)}, the failsafes {span(fs)}.")
    return out
