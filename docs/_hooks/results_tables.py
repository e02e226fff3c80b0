"""Docs snippets made from the committed results files at every build (`<!-- generated: NAME -->`).

A figure quoted in the docs is read here from results/*.csv, *.json or a generated results/*.md
section, never typed into a page: rerunning the command that made a results file updates every page
that quotes it. Each snippet says which file it reads and which command wrote that file.
"""

from __future__ import annotations

import csv
import json
import re
from pathlib import Path

RESULTS = Path(__file__).resolve().parents[2] / "results"


def read_csv(name: str) -> list[dict[str, str]]:
    with open(RESULTS / name, newline="") as f:
        return list(csv.DictReader(f))


def read_json(name: str) -> dict:
    return json.loads((RESULTS / name).read_text())


def section(name: str, begin: str, end: str) -> str:
    """The text of results/NAME between the line starting with `begin` and the line `end`."""
    text = (RESULTS / name).read_text()
    if begin not in text or end not in text.split(begin, 1)[1]:
        raise KeyError(f"results/{name}: no section {begin!r} .. {end!r}")
    return text.split(begin, 1)[1].split("\n", 1)[1].split(end, 1)[0].strip("\n")


def tables(markdown: str) -> list[list[dict[str, str]]]:
    """Every Markdown table in `markdown`, each as dicts (header -> cell text)."""
    out, block = [], []
    for ln in markdown.splitlines() + [""]:
        if ln.startswith("|"):
            block.append([c.strip() for c in ln.strip().strip("|").split("|")])
        elif block:
            out.append([dict(zip(block[0], row, strict=True)) for row in block[2:]])
            block = []
    return out


def table_rows(markdown: str) -> list[dict[str, str]]:
    """The first Markdown table in `markdown`."""
    return tables(markdown)[0]


def _row(rows: list[dict[str, str]], **match: str) -> dict[str, str]:
    found = [r for r in rows if all(r[k] == v for k, v in match.items())]
    if len(found) != 1:
        raise KeyError(f"expected one row with {match}, found {len(found)}")
    return found[0]


def _made_by(name: str) -> str:
    """The `Made by ...` command a results markdown file names in its first lines."""
    for line in (RESULTS / name).read_text().splitlines()[:6]:
        if "Made by `" in line:
            return line.split("Made by `", 1)[1].split("`", 1)[0]
    raise KeyError(f"results/{name} names no command")


def summary() -> str:
    """The headline figures of the Results page, each from its results file."""
    exact = _row(read_csv("paper_comparison.csv"), approach="Exact DP dx=0.05 (ours)")
    s0, S0 = (round(float(v)) for v in exact["sS_t0"].strip("()").split(","))
    actors = read_json("shipped_actors.json")["actors"]
    gap = {n: 100 * a["difference"]["mean"] / a["against"]["mean"] for n, a in actors.items()}
    frontier = read_csv("safety_frontier.csv")
    base, one = _row(frontier, policy="unconstrained optimum"), _row(frontier, policy="max-risk 0.01")
    pads = [r for r in read_csv("pads.csv") if (r["drones"], r["pads"], r["rate"]) == ("4", "2", "5.0")]
    blind, field = _row(pads, policy="a"), _row(pads, policy="b")
    home = [r for r in read_csv("way_home.csv") if r["mission"] == "square patrol"]
    px4 = _row(home, policy="PX4 flight-time failsafe (1.1x + 100 s)")
    ours1, ours3 = _row(home, policy="way-home eps 0.1"), _row(home, policy="way-home eps 0.001")
    blind_t = _row(home, policy="paper table (distance-blind)")
    large = table_rows(section("scaling.md", "<!-- scale:begin", "<!-- scale:end -->"))
    top = max(large, key=lambda r: int(r["N"]))
    per = top["drones/process (processes)"].split()[0]
    every = "every decision matching" if all(r["decisions match"] == "yes" for r in large) else \
        "NOT every decision matching (see the table)"
    hosts = section("scaling.md", "<!-- multihost:begin", "<!-- multihost:end -->")
    command = re.search(r"`(bench/bench_multihost\.py [^`]+)`", hosts).group(1)
    flags = dict(re.findall(r"--([a-z-]+) (\S+)", command))
    runs = [r for t in tables(hosts) for r in t]
    n_max = max(int(size.split(":")[0]) for size in flags["sizes"].split(","))
    hosts_ok = "every decision still matches offline" if all(r["decisions match"] == "yes" for r in runs) else \
        "NOT every decision matches offline (see the tables)"
    return f"""* The exact optimum of the stated model is **E V_0 = {float(exact['model_value']):.2f}** with `(s_t, S_t)`
  about **({s0}, {S0})** at `t = 0`, not the paper's 235 and (28, 85); the paper's cost figures are close
  to our *undiscounted* 50-step cost ({float(exact['undiscounted_cost']):.0f}).
  [Paper comparison](paper_comparison.md).
* DDPG on the belief mean and `t/T` gets within **{gap['ddpg-mean_time']:.2f} %** of the exact optimum (the shipped
  actor, [shipped actors](shipped_actors.md)); [Table 2](table2.md) puts the paper's six rows beside ours,
  and the [DDPG benchmarks](ddpg_benchmarks.md) time training to the 1 % band.
* Safety costs little: a per-step chance constraint of 1 % raises the optimal cost from
  {float(base['exact_cost']):.1f} to {float(one['exact_cost']):.1f} and cuts the expected critical events per mission from
  {float(base['exact_critical_per_mission']):.2f} to {float(one['exact_critical_per_mission']):.2f}; the
  [safety frontier](safety_frontier.md) puts every policy family (constrained tables, risk budgets,
  Lagrangian prices, static rules, failsafes, DDPG actors) on one cost-risk plot.
* With the way home ([the model](../concepts/way_home.md)), on the square patrol PX4's flight-time failsafe
  costs {float(px4['cost']):.1f} at P(critical event in the mission) {float(px4['p_mission_critical']):.3f}, ours
  {float(ours1['cost']):.1f} at {float(ours1['p_mission_critical']):.3f} (eps 0.1) or {float(ours3['cost']):.1f} at
  {float(ours3['p_mission_critical']):.3f} (eps 1e-3); the distance-blind paper table has a critical event in
  {100 * float(blind_t['p_mission_critical']):.0f} % of the missions. [The way home](way_home.md).
* With pads shared and charging that takes time, a table that knows the queue (mean-field) beats the
  queue-blind one by more as the load grows (at 4 drones, 2 pads, 5 % per step: {float(field['cost']):.1f} against
  {float(blind['cost']):.1f} per drone, {float(field['critical']):.2f} critical events against {float(blind['critical']):.2f});
  [shared charging pads](pads.md) has every setting and the priority and centralized variants.
* A swarm mission over ROS matches the offline evaluator bit for bit up to {int(top['N']):,} drones ({per} per
  process: {float(top['wall (s)']):.0f} s wall on 2 shared cores, {every}); [Scaling](scaling.md) has wall
  time, CPU and memory per size.
* One swarm over {flags['hosts']} simulated hosts (network namespaces, UDP over veths), up to {n_max} drones, with a
  drone host's radio cut for {flags['down-seconds']} s or {flags['loss']} % of its packets lost: {hosts_ok};
  [Scaling](scaling.md), section "One swarm over several hosts", and the [guide](../guide/multihost.md).

(From results/paper_comparison.csv, shipped_actors.json, safety_frontier.csv, way_home.csv, pads.csv and the
200-1,000-drone and multi-host sections of scaling.md, read at every docs build.)
"""


def scaling_summary() -> str:
    """Rows of results/scaling.csv that compare one process per drone with grouped processes."""
    rows = read_csv("scaling.csv")
    lines = ["| N | drones/process | wall (s) | graph complete (s) | mission (s) | CPU total (s) | PSS total (MiB) "
             "| decisions match |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['drones']} | {r['group']} | {r['wall_s']} | {r['graph_s']} | {r['mission_s']} "
                     f"| {r['cpu_total_s']} | {float(r['pss_total_mib']):.0f} "
                     f"| {'yes' if r['decisions_match'] == 'True' else 'NO'} |")
    return (f"From `results/scaling.csv`, made by `{_made_by('scaling.md')}`:\n\n" + "\n".join(lines) + "\n")


def ddpg_summary() -> str:
    """The DDPG figures: shipped actors, time to band, peers, Table 2's DDPG rows, decision time."""
    actors = read_json("shipped_actors.json")
    band, peers = read_json("bench_ddpg.json"), read_json("peer_sb3.json")
    table2 = read_csv("table2.csv")
    rows = ["| what | figure | made by |", "|---|---|---|"]
    for name, a in actors["actors"].items():
        d, dp = a["difference"], a["against"]
        rows.append(f"| shipped `{name}`, {actors['episodes']:,} episodes | {a['mean']:.3f} +/- {a['stderr']:.3f} "
                    f"vs exact DP {dp['mean']:.3f}: gap **{d['mean']:.3f} +/- {d['stderr']:.3f} "
                    f"({100 * d['mean'] / dp['mean']:.2f}%)** | `bench/shipped_actors.py` |")
    budget = band["budget_s"]
    for obs, s in band["summary"].items():
        hit = [f"{v:.1f}" for v in s["seconds_to_band"] if v is not None]
        median = f"; median {s['median_seconds_to_band']:.1f} s" if s["median_seconds_to_band"] is not None else ""
        rows.append(f"| `{obs}` time to the 1% band ({budget:g} s budget) | **{s['reached']} of {s['runs']} seeds"
                    f"{median}**: {', '.join(hit)} s | `bench/ddpg_time_to_band.py` |")
    gaps = "; ".join(f"{'ours' if a == 'ours' else 'SB3 ' + a} {', '.join(f'{g:.2f}' for g in v['gaps_percent'])}% "
                     f"(median {v['median_gap_percent']:.2f})" for a, v in peers["summary"].items())
    rows.append(f"| ours vs SB3, {peers['budget_s']:g} s each, `mean_time`, gap per seed | {gaps} "
                f"| `bench/peer_sb3.py` |")
    fast = [r for r in table2 if r["approach"].startswith("DDPG") and r["preset"] == "fast"]
    rows.append("| Table 2, DDPG rows, `fast` preset | " + ", ".join(
        f"{r['approach'].removeprefix('DDPG ')} {float(r['gap_percent']):.2f}%" for r in fast)
        + f" | `{_made_by('table2.md')}` |")
    dec = band["decision"]
    rows.append(f"| numpy actor decision time | {dec['per_call_us']:.1f} us per call (`act_one`), "
                f"{dec['per_batch50_us']:.1f} us per batch of 50 | `bench/ddpg_time_to_band.py --decision-only` |")
    return ("From `results/shipped_actors.json`, `bench_ddpg.json`, `peer_sb3.json` and `table2.csv` (each row "
            "names the command that wrote its file; loads and every run in `results/ddpg_benchmarks.md`):\n\n"
            + "\n".join(rows) + "\n")


def swarm_modes() -> str:
    """The table of results/swarm_modes.md (bench/bench_swarm_modes.py)."""
    return (f"From `results/swarm_modes.md`, made by `{_made_by('swarm_modes.md')}`:\n\n"
            + section("swarm_modes.md", "<!-- swarm-modes:begin", "<!-- swarm-modes:end -->") + "\n")


def core_bench() -> str:
    """The table of results/bench_core.md (bench/bench_core.py)."""
    lines = [ln for ln in (RESULTS / "bench_core.md").read_text().splitlines() if ln.startswith("|")]
    return f"From `results/bench_core.md`, made by `{_made_by('bench_core.md')}`:\n\n" + "\n".join(lines) + "\n"


#: Rows of docs/guide/safety.md's table: (label, policy in safety_frontier.csv).
SAFETY_ROWS = (("unconstrained optimum", "unconstrained optimum"),
               ("`--risk-budget 1`", "budget 1 (lambda 1.23, 13 solves)"),
               ("`--risk-budget 0.1`", "budget 0.1 (lambda 13.3, 15 solves)"),
               ("`--max-risk 0.05`", "max-risk 0.05"), ("`--max-risk 0.01`", "max-risk 0.01"),
               ("`--max-risk 1e-3`", "max-risk 0.001"), ("`--max-risk 1e-4`", "max-risk 0.0001"))


def safety_table() -> str:
    """Exact cost and expected critical events of the safety options, from results/safety_frontier.csv."""
    rows = read_csv("safety_frontier.csv")
    lines = ["| defaults | cost E V_0 | E critical events / mission |", "|---|---|---|"]
    for label, policy in SAFETY_ROWS:
        r = _row(rows, policy=policy)
        extra = f" ({policy.split('(')[1].split(',')[0]})" if "(" in policy else ""
        lines.append(f"| {label}{extra} | {float(r['exact_cost']):.2f} | {float(r['critical_per_mission']):.3g} |")
    return f"From `results/safety_frontier.csv`, made by `{_made_by('safety_frontier.md')}`:\n\n" + "\n".join(lines) + "\n"


#: `<!-- generated: NAME -->` -> function giving the Markdown (merged with docgen.SNIPPETS by hooks.py).
SNIPPETS = {"results-summary": summary, "scaling-summary": scaling_summary, "ddpg-summary": ddpg_summary,
            "swarm-modes": swarm_modes, "safety-table": safety_table, "core-bench": core_bench}
