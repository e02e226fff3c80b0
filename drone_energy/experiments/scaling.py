"""`drone-energy experiment scaling`: swarm missions over ROS 2 for growing N, beside the paper's table.

Each row is one real `drone-energy swarm` mission (drone_energy.swarm.run_swarm):
wall time, time until the ROS graph was complete, mission time, per-drone
and total cost (checked against the offline evaluator), CPU seconds and
peak RSS/PSS of every process. One process per drone for N = 1..50; grouped
rows (`N:K`, K drones per process on a shared executor) for 100 drones and
for comparing the two modes at the same N. Writes results/scaling.md, .csv, .png.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import re
import subprocess
import sys
import tempfile
from pathlib import Path

from drone_energy.errors import ConfigError

#: The paper's Table "Scaling with Swarm Size" (DDPG on belief means): N -> (training s, cost per drone, total).
PAPER = {1: (1238.5, 235.4, 235.4), 5: (1241.2, 235.7, 1178.5), 10: (1246.8, 236.1, 2361.0),
         20: (1254.3, 236.4, 4728.0), 50: (1268.9, 236.8, 11840.0)}


#: results/scaling.md's multi-host section (bench/bench_multihost.py writes it): kept when the table is rewritten.
MULTIHOST_MARKERS = ("<!-- multihost:begin (bench/bench_multihost.py) -->", "<!-- multihost:end -->")
#: results/scaling.md's 200-1,000-drone section (bench/bench_swarm_scale.py writes it): kept likewise.
SCALE_MARKERS = ("<!-- scale:begin (bench/bench_swarm_scale.py) -->", "<!-- scale:end -->")


def replace_marked(text: str, markers: tuple[str, str], section: str) -> str:
    """`text` with the part between `markers` (inclusive) set to `section`; appended if absent."""
    begin, end = markers
    block = f"{begin}\n{section.strip()}\n{end}\n"
    if begin in text and end in text.split(begin, 1)[1]:
        head, rest = text.split(begin, 1)
        return head + block + rest.split(end, 1)[1].lstrip("\n")
    return text.rstrip("\n") + "\n\n" + block


#: Any section a command wrote into results/scaling.md: `<!-- NAME:begin (COMMAND) -->` .. `<!-- NAME:end -->`.
SECTION = re.compile(r"^<!-- ([a-z-]+):begin \(.+\) -->\n.*?^<!-- \1:end -->\n?", re.M | re.S)


def marked_sections(text: str) -> list[str]:
    """Every marked section of `text` (each ending with a newline), in order: what a rewrite keeps."""
    return [m.group(0).rstrip("\n") + "\n" for m in SECTION.finditer(text)]


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("scaling", help="swarm missions for N = 1..50 (and 100 grouped): time, cost, CPU, memory")
    p.add_argument("--sizes", default="1,5,10,20,50", help="swarm sizes with one process per drone (default 1,5,10,20,50)")
    p.add_argument("--grouped", default="50:10,100:10",
                   help="N:K rows with K drones per process (default 50:10,100:10; '' for none)")
    p.add_argument("--config", metavar="F", help="YAML config with a model: section (default: embedded defaults)")
    p.add_argument("--policy", default="dp")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--steps", type=int, default=0, help="mission length (default: the model horizon)")
    p.add_argument("--no-record", action="store_true", help="run without the recorder_node")
    p.add_argument("--out", default="results", help="output directory (default results/)")
    p.set_defaults(func=run)


def _plan(args: argparse.Namespace) -> list[tuple[int, int]]:
    try:
        rows = [(int(n), 1) for n in args.sizes.split(",") if n.strip()]
        for item in (args.grouped or "").split(","):
            if item.strip():
                n, k = item.split(":")
                rows.append((int(n), int(k)))
    except ValueError:
        raise ConfigError("--sizes is N,N,... and --grouped is N:K,N:K,...") from None
    if not rows or any(n < 1 or k < 1 for n, k in rows):
        raise ConfigError("swarm sizes and group sizes must be >= 1")
    return rows


def _mission(n: int, k: int, args: argparse.Namespace, tmp: Path) -> dict:
    """One `drone-energy swarm --json` mission in its own process (a fresh rclpy and Fast DDS every row)."""
    tag = f"n{n}_g{k}"
    cmd = [sys.executable, "-m", "drone_energy.cli", "swarm", "--json", "--drones", str(n), "--group", str(k),
           "--policy", args.policy, "--seed", str(args.seed), "--steps", str(args.steps),
           "--run-dir", str(tmp / tag)]
    cmd += ["--no-record"] if args.no_record else ["--record-dir", str(tmp / f"bag_{tag}")]
    if args.config:
        cmd += ["--config", args.config]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode == 130:
        raise KeyboardInterrupt
    lines = proc.stdout.strip().splitlines()
    if proc.returncode == 2 or not lines:
        raise ConfigError(f"swarm N={n} group={k}: {proc.stderr.strip()[-500:]}")
    return json.loads(lines[-1])


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    plan = _plan(args)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    failed = []
    with tempfile.TemporaryDirectory(prefix="drone_energy_scaling_") as tmp:
        bar = tqdm(plan, desc="scaling", unit="mission")
        for n, k in bar:
            bar.set_postfix_str(f"N={n} group={k}")
            s = _mission(n, k, args, Path(tmp))
            rows.append(_row(s))
            if not s["ok"]:
                failed.append(f"N={n} group={k}: {'; '.join(s['errors'])[:300]}")
    fields = list(rows[0])
    with open(out / "scaling.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields)
        w.writeheader()
        w.writerows(rows)
    _plot(rows, out / "scaling.png")
    old = (out / "scaling.md").read_text() if (out / "scaling.md").exists() else ""
    kept = "\n".join(marked_sections(old))  # the benches' sections (and notes on their runs) outlive a rewrite
    (out / "scaling.md").write_text(_markdown(args, rows, failed) + (f"\n{kept}" if kept else ""))
    print((out / "scaling.md").read_text())
    return 1 if failed else 0


def _row(s: dict) -> dict:
    p = s["processes"]
    belief = [c for c in p["children"] if c["name"].startswith("belief")]
    per = s.get("per_drone") or []
    costs = [r["cost"] for r in per]
    mean = s.get("mean_cost")
    se = (math.sqrt(sum((c - mean) ** 2 for c in costs) / (len(costs) - 1)) / math.sqrt(len(costs))
          if len(costs) > 1 else float("nan"))
    return {
        "drones": s["drones"], "group": s["group"], "belief_processes": s["belief_processes"],
        "participants": s["participants"], "discovery": s["discovery"], "ok": s["ok"],
        "decisions_match": s["decisions_match"],
        "wall_s": round(s["wall_seconds"], 2), "graph_s": round(s.get("graph_seconds") or float("nan"), 2),
        "sim_ready_s": round(s.get("sim_ready_seconds") or float("nan"), 2),
        "mission_s": round(s.get("mission_seconds") or float("nan"), 2),
        "teardown_s": round(s.get("teardown_seconds") or float("nan"), 2),
        "cost_per_drone": round(mean, 3) if mean is not None else "", "cost_se": round(se, 3) if costs else "",
        "total_cost": round(s["total_cost"], 3) if s.get("total_cost") is not None else "",
        "offline_total_cost": round(s["offline_total_cost"], 3) if s.get("offline_total_cost") is not None else "",
        "cpu_total_s": round(p["total_cpu_seconds"] + p["runner"]["cpu_seconds"], 1),
        "cpu_per_belief_process_s": round(p["belief_cpu_seconds"] / max(1, len(belief)), 2),
        "cpu_per_drone_s": round(p["belief_cpu_seconds"] / s["drones"], 2),
        "rss_per_belief_process_mib": round(p["belief_peak_rss_mib"] / max(1, len(belief)), 1),
        "pss_per_drone_mib": round(p["belief_peak_pss_mib"] / s["drones"], 1),
        "rss_total_mib": round(p["total_peak_rss_mib"] + p["runner"]["peak_rss_mib"], 0),
        "pss_total_mib": round(p["total_peak_pss_mib"], 0),
    }


def _plot(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(15, 4.3))
    for group, marker in ((False, "o-"), (True, "s--")):
        sel = sorted((r for r in rows if (r["group"] > 1) == group and r["cost_per_drone"] != ""),
                     key=lambda r: r["drones"])
        if not sel:
            continue
        n = [r["drones"] for r in sel]
        label = "grouped" if group else "1 process/drone"
        axes[0].plot(n, [r["wall_s"] for r in sel], marker, label=f"wall ({label})")
        axes[0].plot(n, [r["graph_s"] for r in sel], marker, alpha=0.6, label=f"graph complete ({label})")
        axes[0].plot(n, [r["mission_s"] for r in sel], marker, alpha=0.6, label=f"mission ({label})")
        axes[1].plot(n, [r["pss_total_mib"] for r in sel], marker, label=f"total PSS MiB ({label})")
        axes[1].plot(n, [r["cpu_total_s"] * 10 for r in sel], marker, alpha=0.6, label=f"total CPU s x10 ({label})")
        axes[2].errorbar(n, [r["cost_per_drone"] for r in sel], yerr=[r["cost_se"] or 0 for r in sel], fmt=marker,
                         capsize=3, label=f"ours, ROS mission ({label})")
    pn = sorted(PAPER)
    axes[2].plot(pn, [PAPER[k][1] for k in pn], "r^:", label="paper (Table: Scaling with Swarm Size)")
    axes[0].set_ylabel("seconds")
    axes[1].set_ylabel("MiB / CPU s x10")
    axes[2].set_ylabel("discounted cost per drone")
    for ax, title in zip(axes, ("time", "memory and CPU (all processes)", "cost per drone"), strict=True):
        ax.set_xlabel("drones N")
        ax.set_xscale("log")
        ax.set_title(title)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _markdown(args: argparse.Namespace, rows: list[dict], failed: list[str]) -> str:
    head = ("| N | drones/process | processes (DDS participants) | discovery | wall (s) | graph complete (s) "
            "| mission (s) | cost/drone (SE) | total system cost | offline total | decisions match "
            "| CPU total (s) | CPU/drone (s) | RSS/belief process (MiB) | PSS/drone (MiB) | PSS total (MiB) |")
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for r in rows:
        lines.append(
            f"| {r['drones']} | {r['group']} | {r['belief_processes']} ({r['participants']}) | {r['discovery']} "
            f"| {r['wall_s']} | {r['graph_s']} | {r['mission_s']} | {r['cost_per_drone']} ({r['cost_se']}) "
            f"| {r['total_cost']} | {r['offline_total_cost']} | {'yes' if r['decisions_match'] else 'NO'} "
            f"| {r['cpu_total_s']} | {r['cpu_per_drone_s']} | {r['rss_per_belief_process_mib']} "
            f"| {r['pss_per_drone_mib']} | {r['pss_total_mib']} |")
    paper = ["| N | training time (s) | avg cost per drone | total system cost |", "|---|---|---|---|"]
    paper += [f"| {n} | {t:,} | {c} | {tot:,} |" for n, (t, c, tot) in PAPER.items()]
    cmd = "drone-energy experiment scaling" + "".join(
        f" --{k.replace('_', '-')} {v}" for k, v in (("sizes", args.sizes), ("grouped", args.grouped),
                                                     ("seed", args.seed), ("steps", args.steps)) if v)
    fail = "\n".join(f"* FAILED {f}" for f in failed) or "Every mission completed and every decision matched."
    return f"""# Scaling with swarm size: real ROS 2 missions beside the paper's table

Made by `{cmd}`{' --no-record' if args.no_record else ''} on this machine (2 cores, shared
with other jobs while it ran: times are indicative). Each row is one lockstep
mission of `drone-energy swarm`: a sim_node, N belief_nodes (one process each,
or K per process on one executor), {'no' if args.no_record else 'a'} recorder_node and the runner's
monitor, each an OS process; policy `{args.policy}`, seed {args.seed}, drone i = episode i of the
seed's draws. "graph complete": from launching the belief processes until the
monitor saw every publisher and subscriber; "mission": first reading to the
sim's exit. CPU is user+system seconds of every process over the run; RSS and
PSS are each process's peak (PSS shares the common libraries fairly, so it is
the one to add up). Cost: discounted, per drone, equal bit for bit to the
offline evaluator on the same draws (column "offline total").

{chr(10).join(lines)}

{fail}

![scaling](scaling.png)

The paper's table (DDPG on belief means), for comparison:

{chr(10).join(paper)}

## What we find

{_findings(rows)}
"""


def _findings(rows: list[dict]) -> str:
    """The observations, computed from this run's rows."""
    ok = [r for r in rows if r["cost_per_drone"] != ""]
    out = []
    if ok:
        costs = [r["cost_per_drone"] for r in ok]
        exact = all(r["total_cost"] == r["offline_total_cost"] and r["decisions_match"] for r in ok)
        out.append(
            f"* **Per-drone cost does not depend on N** ({min(costs):.2f} to {max(costs):.2f} over these rows), as the "
            "paper says, and for a plainer reason: the drones are independent (nothing couples them), so a swarm of N "
            "is N single-drone problems. "
            + ("Every mission's decisions and costs equal the offline evaluator's exactly. " if exact else
               "NOT every mission matched the offline evaluator: see the table. ")
            + "The level differs from the paper's 235-237: the optimal discounted cost of the stated model is about 88 "
            "(E V_0, results/paper_comparison.md), and the mean over N drones scatters around it with the SE shown.")
    single = sorted((r for r in rows if r["group"] == 1), key=lambda r: r["drones"])
    if len(single) >= 2:
        a, b = single[0], single[-1]
        out.append(
            f"* **What grows with N is start-up, not solving**: the table is solved once and shared, so the paper's "
            f"'training time' has no counterpart; from N = {a['drones']} to {b['drones']} the wall time goes from "
            f"{a['wall_s']} s to {b['wall_s']} s, of which {b['graph_s']} s until the graph was complete (Python + "
            f"rclpy start-up of {b['belief_processes']} processes on 2 cores) and {b['mission_s']} s of mission. Rows "
            "with more than 30 DDS participants use a discovery server (localhost discovery finds about 32).")
    for r in sorted((r for r in rows if r["group"] > 1), key=lambda r: r["drones"]):
        same = next((x for x in single if x["drones"] == r["drones"]), None)
        if same:
            out.append(
                f"* **Grouping {r['group']} drones per process at N = {r['drones']}**: total PSS {r['pss_total_mib']:.0f} "
                f"MiB against {same['pss_total_mib']:.0f} MiB with one process per drone, CPU {r['cpu_total_s']} s "
                f"against {same['cpu_total_s']} s, wall {r['wall_s']} s against {same['wall_s']} s; a one-drone process "
                f"takes {same['rss_per_belief_process_mib']} MiB RSS ({same['pss_per_drone_mib']} MiB PSS), a "
                f"{r['group']}-drone process {r['rss_per_belief_process_mib']} MiB RSS "
                f"({r['pss_per_drone_mib']} MiB PSS per drone).")
        else:
            out.append(f"* **N = {r['drones']}, {r['group']} drones per process** ({r['belief_processes']} processes): "
                       f"wall {r['wall_s']} s, total PSS {r['pss_total_mib']:.0f} MiB, CPU {r['cpu_total_s']} s.")
    return "\n".join(out)
