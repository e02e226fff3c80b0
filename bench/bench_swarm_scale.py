"""Swarms of 200, 500 and 1,000 drones on one machine: where the time goes, and whether every decision matches.

    .venv/bin/python bench/bench_swarm_scale.py [--sizes 200,500,1000] [--groups 50,50,100] [--steps 50]
        [--write results/scaling.md]

Runs `drone-energy swarm --json --no-record --group G` (G from --groups, one per size; real
processes, each mission in a fresh runner
process, lockstep, policy dp, seed 0) once per size and prints, per size: wall, graph (launch until the
monitor matched every drone's belief publisher), sim ready (the sim's start, beside the drones', until
the first reading), mission (first reading to the sim's exit) and teardown seconds, CPU seconds of all
processes and of the sim and the monitor, PSS per drone (the belief processes' peak PSS over N), the
readings the sim had to re-send, and whether every decision and cost matched the offline evaluator; then
the ratios of each size to the first (wall, mission per drone-step). `--write FILE` puts the table into
FILE's section between SCALE_MARKERS (`drone-energy experiment scaling` keeps that section when it
rewrites the file) and draws FILE's folder/scaling_large.png. The design behind the numbers:
docs/guide/swarm.md "Scaling".
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from drone_energy.experiments.scaling import SCALE_MARKERS, replace_marked

#: Measured with the design before docs/guide/swarm.md "Scaling" (commit 44f2812, same command, same machine):
#: N -> (group, wall s, graph s, mission s, CPU s) or a note; kept beside the new rows for comparison.
BEFORE = {200: (50, 40.98, 11.76, 13.66, 80.0),
          500: (50, "never got past the graph wait (stopped after 2.5 min here, 10 min in issue 16)")}


def mission(n: int, group: int, args: argparse.Namespace, tmp: Path) -> dict:
    cmd = [sys.executable, "-m", "drone_energy.cli", "swarm", "--json", "--no-record", "--drones", str(n),
           "--group", str(group), "--steps", str(args.steps), "--seed", "0", "--timeout", str(args.timeout),
           "--run-dir", str(tmp / f"n{n}")]
    print(f"N={n}: {' '.join(cmd[3:])}", file=sys.stderr, flush=True)
    t = time.monotonic()
    out = subprocess.run(cmd, capture_output=True, text=True, check=False)
    lines = out.stdout.strip().splitlines()
    if not lines:
        raise SystemExit(f"N={n}: no summary; {out.stderr[-1500:]}")
    s = json.loads(lines[-1])
    sim = json.loads((tmp / f"n{n}" / "sim_result.json").read_text()) if (tmp / f"n{n}" / "sim_result.json").is_file() \
        else {}
    p = s["processes"]
    by_name = {c["name"]: c for c in p["children"]}
    row = {
        "drones": n, "group": group, "processes": s["belief_processes"], "discovery": s["discovery"],
        "wall_s": round(s["wall_seconds"], 1), "graph_s": round(s.get("graph_seconds") or float("nan"), 1),
        "sim_ready_s": round(s.get("sim_ready_seconds") or float("nan"), 1),
        "mission_s": round(s.get("mission_seconds") or float("nan"), 1),
        "teardown_s": round(s.get("teardown_seconds") or float("nan"), 1),
        "cpu_s": round(p["total_cpu_seconds"] + p["runner"]["cpu_seconds"], 1),
        "cpu_sim_s": round(by_name.get("sim_node", {}).get("cpu_seconds") or 0.0, 1),
        "cpu_monitor_s": round(by_name.get("swarm_monitor", {}).get("cpu_seconds") or 0.0, 1),
        "cpu_belief_s": round(p["belief_cpu_seconds"], 1), "cpu_runner_s": round(p["runner"]["cpu_seconds"], 1),
        "pss_per_drone_mib": round(p["belief_peak_pss_mib"] / n, 2), "pss_total_mib": round(p["total_peak_pss_mib"]),
        "resent": sim.get("resent_readings", ""), "resent_steps": sim.get("resent_steps", ""),
        "sigkilled": sum(1 for c in p["children"] if c["sigkilled"]),
        "match": bool(s["decisions_match"]), "ok": bool(s["ok"]), "errors": s["errors"][:2],
        "runner_wall_s": round(time.monotonic() - t, 1),
    }
    print(json.dumps(row), file=sys.stderr, flush=True)
    return row


def table(rows: list[dict], steps: int) -> str:
    head = ("| N | drones/process (processes) | discovery | wall (s) | graph (s) | sim ready (s) | mission (s) "
            "| teardown (s) | CPU all / sim / monitor / belief / runner (s) | PSS/drone (MiB) | PSS total (MiB) "
            "| re-sent readings (steps) | decisions match |")
    out = [head, "|" + "---|" * (head.count("|") - 1)]
    for r in rows:
        out.append(f"| {r['drones']} | {r['group']} ({r['processes']}) | {r['discovery']} | {r['wall_s']} "
                   f"| {r['graph_s']} | {r['sim_ready_s']} | {r['mission_s']} | {r['teardown_s']} "
                   f"| {r['cpu_s']} / {r['cpu_sim_s']} / {r['cpu_monitor_s']} / {r['cpu_belief_s']} / "
                   f"{r['cpu_runner_s']} | {r['pss_per_drone_mib']} | {r['pss_total_mib']} "
                   f"| {r['resent']} ({r['resent_steps']}) | {'yes' if r['match'] else 'NO'} |")
    base = rows[0]
    ratios = [f"* N = {r['drones']} against N = {base['drones']}: wall x{r['wall_s'] / base['wall_s']:.2f}, "
              f"mission per drone-step x{(r['mission_s'] / r['drones']) / (base['mission_s'] / base['drones']):.2f} "
              f"(drones x{r['drones'] / base['drones']:.1f})" for r in rows[1:]]
    before = []
    for n, b in BEFORE.items():
        if isinstance(b[1], str):
            before.append(f"* N = {n}, {b[0]} per process: {b[1]}.")
        else:
            before.append(f"* N = {n}, {b[0]} per process: wall {b[1]} s, graph {b[2]} s, mission {b[3]} s, "
                          f"CPU {b[4]} s.")
    return (f"Lockstep missions of {steps} steps, policy dp, seed 0, no recorder, one run per size, on this 2-core "
            "machine while other jobs ran on it (times are indicative); made by `bench/bench_swarm_scale.py`. "
            "graph: launch until the monitor matched every drone's belief publisher; sim ready: the sim's start "
            "(beside the drones') until the first reading; mission: first reading to the sim's exit.\n\n"
            + "\n".join(out) + "\n\n" + "\n".join(ratios)
            + "\n\nBefore the design change (docs/guide/swarm.md \"Scaling\"), same command:\n\n" + "\n".join(before))


def plot(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = [r["drones"] for r in rows]
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.3))
    for key, label in (("wall_s", "wall"), ("graph_s", "graph"), ("sim_ready_s", "sim ready"), ("mission_s", "mission")):
        axes[0].plot(n, [r[key] for r in rows], "o-", label=label)
    for key, label in (("cpu_s", "all"), ("cpu_belief_s", "belief processes"), ("cpu_sim_s", "sim"),
                       ("cpu_monitor_s", "monitor"), ("cpu_runner_s", "runner")):
        axes[1].plot(n, [r[key] for r in rows], "s-", label=label)
    axes[2].plot(n, [r["pss_per_drone_mib"] for r in rows], "^-", label="belief PSS per drone")
    for ax, title, unit in zip(axes, ("time", "CPU", "memory"), ("seconds", "CPU seconds", "MiB"), strict=True):
        ax.set_xlabel("drones N (lockstep, 50 steps, grouped: " + ", ".join(f"{r['group']}" for r in rows)
                      + " per process)")
        ax.set_ylabel(unit)
        ax.set_title(title)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", default="200,500,1000")
    ap.add_argument("--groups", default="50,50,100", help="drones per process, one per size (or one for all)")
    ap.add_argument("--steps", type=int, default=50)
    ap.add_argument("--timeout", type=float, default=600.0)
    ap.add_argument("--write", metavar="FILE", help="put the table into FILE's scale section")
    args = ap.parse_args()
    sizes = [int(x) for x in args.sizes.split(",") if x.strip()]
    groups = [int(x) for x in args.groups.split(",") if x.strip()]
    groups = groups * len(sizes) if len(groups) == 1 else groups
    if len(groups) != len(sizes):
        raise SystemExit("--groups: one per size, or one for all")
    with tempfile.TemporaryDirectory(prefix="bench_swarm_scale_") as tmp:
        rows = [mission(n, g, args, Path(tmp)) for n, g in zip(sizes, groups, strict=True)]
    text = table(rows, args.steps)
    print(text)
    if args.write:
        path = Path(args.write)
        png = path.parent / "scaling_large.png"
        plot(rows, png)
        path.write_text(replace_marked(path.read_text() if path.exists() else "", SCALE_MARKERS,
                                       "## 200 to 1,000 drones on one machine\n\n" + text + f"\n\n![large swarms]({png.name})"))
    return 0 if all(r["ok"] for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
